"""The default library's node IDs bound to their implementations.

`default_registry()` returns an engine `LeafRegistry` in which every
condition and action of `library/auv_default.yaml` is registered: the
conditions as plain functions (they keep no state), the actions through
factories, so each action node of a tree gets its own object with its own
per-agent memory (BT.CPP makes one object per XML element too).

Action codes. Each action of a library declares a small integer `code`
(and whether it `reacts` to a classified enemy) on its `NodeSpec`; an
action object takes the code of the node it is made for, and writes it into
`Observation.action_code` whenever it runs, so a rollout or the executive
knows what every vehicle was doing in every tick without looking into the
tree.

`missing_leaves(library)` names library leaves without an implementation
(and the other way round), so a library and this package cannot drift apart
unnoticed.
"""

from __future__ import annotations

from functools import partial

from bt_synth.engine import LeafRegistry
from bt_synth.engine.leaves import LeafSetup
from bt_synth.leaves import actions, search
from bt_synth.leaves.conditions import CONDITIONS, TICK_INVARIANT, judged_once_per_tick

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


def default_registry() -> LeafRegistry:
    """A fresh registry with every condition and action of the default library."""
    registry = LeafRegistry()
    for node_id, fn in CONDITIONS.items():
        registry.register(node_id, tick=judged_once_per_tick(fn) if node_id in TICK_INVARIANT else fn)
    for node_id, cls in ACTION_CLASSES.items():
        registry.register_factory(node_id, partial(_coded_action, cls))
    return registry


def _coded_action(cls: type, setup: LeafSetup) -> object:
    """An action object that writes its node's library code when it runs."""
    action = cls(setup)
    action.code = setup.node.spec.code
    return action


def missing_leaves(library) -> tuple[list[str], list[str]]:
    """(library leaves without an implementation, implementations the library does not declare)."""
    declared = {spec.id for spec in library.conditions} | {spec.id for spec in library.actions}
    implemented = set(CONDITIONS) | set(ACTION_CLASSES)
    return sorted(declared - implemented), sorted(implemented - declared)
