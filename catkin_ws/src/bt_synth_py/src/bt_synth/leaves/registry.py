"""The default library's node IDs bound to their implementations.

`default_registry()` returns an engine `LeafRegistry` in which every
condition and action of `library/auv_default.yaml` is registered: the
conditions as plain functions (they keep no state), the actions through
factories, so each action node of a tree gets its own object with its own
per-agent memory (BT.CPP makes one object per XML element too).

Action codes. Each action has a small integer code; an action that runs
for an agent writes it into `Observation.action_code`, so a rollout knows
what every vehicle was doing in every tick without looking into the tree.
`REACTING_ACTIONS` are those that answer a classified contact (pursue,
strike, track, evade, avoid): the rollout's response time runs from a
classification to the first of them.

`missing_leaves(library)` names library leaves without an implementation
(and the other way round), so a library and this package cannot drift apart
unnoticed.
"""

from __future__ import annotations

from bt_synth.engine import LeafRegistry
from bt_synth.leaves import actions, search
from bt_synth.leaves.conditions import CONDITIONS

ACTION_CLASSES = {
    "Search": search.Search,
    "ZSearch": search.ZSearch,
    "GoTo": actions.GoTo,
    "Pursue": actions.Pursue,
    "Strike": actions.Strike,
    "EvadeThreat": actions.EvadeThreat,
    "AvoidObstacle": actions.AvoidObstacle,
    "Accelerate": actions.Accelerate,
    "AdjustHeading": actions.AdjustHeading,
    "Track": actions.Track,
    "ReturnHome": actions.ReturnHome,
    "Hold": actions.Hold,
    "PartitionSearch": search.PartitionSearch,
}
ACTION_CODES = {action_id: code for code, action_id in enumerate(ACTION_CLASSES, start=1)}
ACTION_NAMES = {code: action_id for action_id, code in ACTION_CODES.items()}
for _id, _cls in ACTION_CLASSES.items():
    _cls.code = ACTION_CODES[_id]
REACTING_ACTIONS = frozenset({"Pursue", "Strike", "Track", "EvadeThreat", "AvoidObstacle"})
REACTING_CODES = frozenset(ACTION_CODES[a] for a in REACTING_ACTIONS)


def default_registry() -> LeafRegistry:
    """A fresh registry with every condition and action of the default library."""
    registry = LeafRegistry()
    for node_id, fn in CONDITIONS.items():
        registry.register(node_id, tick=fn)
    for node_id, cls in ACTION_CLASSES.items():
        registry.register_factory(node_id, cls)
    return registry


def missing_leaves(library) -> tuple[list[str], list[str]]:
    """(library leaves without an implementation, implementations the library does not declare)."""
    declared = {spec.id for spec in library.conditions} | {spec.id for spec in library.actions}
    implemented = set(CONDITIONS) | set(ACTION_CLASSES)
    return sorted(declared - implemented), sorted(implemented - declared)
