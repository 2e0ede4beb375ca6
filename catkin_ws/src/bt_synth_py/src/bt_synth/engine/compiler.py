"""From a tree plan to the engine's node table: which built-in or leaf ticks each row.

`bt_synth.plan.build_plan` has already expanded the tree in BT.CPP uid
order, resolved its ports and made every structural check, so row `i` here
is the node BT.CPP numbers `uid = i + 1`, and a status message, a Groot2
monitor or a BT.CPP trace can be matched node by node. `compile_nodes`
adds what only the engine needs, and refuses what only the engine cannot
do, as `InputError` naming the node and its source line: node types the
engine does not implement, leaves without an implementation, built-in ports
given as blackboard references. Ticking a compiled tree never has to check
the tree again.

Ports of the built-in controls and decorators (`num_cycles`, `msec`, ...)
must be literals: their values shape per-node memory, and taking them from
a per-agent blackboard would make the batch lose its common structure.
Leaf ports may be literals or `{key}` references (`{=}`: the port's own
name), bound by the plan.

This module knows nothing of instances: `bt_synth.engine.instance` puts the
table, the plan and the leaf registry together (`compile_tree`), so the
node builders (controls, decorators, leaves) import the table's row type
from here without an import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Protocol

from bt_synth.engine.script import ScriptSyntaxError, compile_script
from bt_synth.engine.status import FAILURE, RUNNING, SKIPPED, SUCCESS
from bt_synth.errors import InputError
from bt_synth.nodes import ACTION, CONDITION, CONDITION_ATTRIBUTES, CONTROL, DECORATOR, SUBTREE
from bt_synth.plan import PlanRow, PortBinding, TreePlan, describe, parallel_required

SWITCH_TYPES = tuple(f"Switch{cases}" for cases in range(2, 7))
# Built-in leaves (BT.CPP registers them itself; no LeafRegistry entry needed).
SCRIPT_TYPES = ("Script", "ScriptCondition", "AlwaysSuccess", "AlwaysFailure")
# Ports of built-in nodes that may name a blackboard key (read per agent at each tick).
_REFERENCE_PORTS = {kind: ("variable", *(f"case_{i}" for i in range(1, 7))) for kind in SWITCH_TYPES}
# Ports holding scripts, parsed when the tree is compiled.
_SCRIPT_PORTS = {"Script": "code", "ScriptCondition": "code", "Precondition": "if"}
_STATUS_CODES = {"SUCCESS": SUCCESS, "FAILURE": FAILURE, "RUNNING": RUNNING, "SKIPPED": SKIPPED}


class Implemented(Protocol):
    """What the compiler asks of a leaf registry: whether a node ID has an implementation."""

    def __contains__(self, node_id: str) -> bool: ...


@dataclass(frozen=True)
class CompiledNode(PlanRow):
    """A plan row and how the engine ticks it.

    - `kind`: the built-in type that ticks it, or "leaf";
    - `params`: parsed ports of built-in nodes (e.g. `{"num_cycles": 3}`);
    - `ports`: bindings of a leaf's ports (empty for the others: their values are `params`);
    - `can_skip`: the node can return SKIPPED (a RunOnce below it, say), so its
      parent must handle that status; trees without such nodes tick exactly
      the code they did before SKIPPED existed;
    - `conditions`: its pre/post-condition scripts, (attribute, Script) pairs.

    Everything else (index, uid, path, scope, children, ...) is the plan's.
    """

    kind: str = ""
    params: dict = field(default_factory=dict, compare=False)
    can_skip: bool = False
    conditions: tuple = ()

    @property
    def path(self) -> str:
        """BT.CPP's full path (`Avoid::4/IsObstacle::6`), for messages."""
        return self.fullpath

    @property
    def label(self) -> str:
        """`Sequence 'engage' (uid 3, line 12)` for messages."""
        text = self.id + (f" '{self.name}'" if self.name and self.name != self.id else "")
        where = f"uid {self.uid}" + (f", line {self.line}" if self.line is not None else "")
        return f"{text} ({where})"


def compile_nodes(plan: TreePlan, leaves: Implemented) -> tuple[CompiledNode, ...]:
    """The engine's row for every plan row; `leaves` holds the IDs with an implementation."""
    nodes = [_compile_row(row, leaves) for row in plan.rows]
    # Children follow their parent: whether a node can skip is known bottom-up.
    can_skip = [False] * len(nodes)
    for node in reversed(nodes):
        can_skip[node.index] = _can_skip(node, can_skip)
    return tuple(replace(node, can_skip=can_skip[node.index]) if can_skip[node.index] else node
                 for node in nodes)


def _can_skip(node: CompiledNode, can_skip: list[bool]) -> bool:
    """Whether the node can return SKIPPED (see CompiledNode.can_skip)."""
    if any(name in ("_skipIf", "_while") for name, _ in node.conditions):
        return True
    kind, params = node.kind, node.params
    below = any(can_skip[c] for c in node.children)
    if kind == "RunOnce":
        return params["then_skip"] or below
    if kind == "Precondition":
        return params["else"] == SKIPPED or below
    if kind in ("leaf", "KeepRunningUntilFailure") or kind in SCRIPT_TYPES:
        return False
    if kind in ("IfThenElse", "WhileDoElse"):
        return any(can_skip[c] for c in node.children[1:])
    return below


def _conditions(row: PlanRow) -> tuple:
    out = []
    for name, text in row.node.ports:
        if name in CONDITION_ATTRIBUTES:
            try:
                out.append((name, compile_script(text)))
            except ScriptSyntaxError as exc:
                raise InputError(f"{describe(row.id, row.name)}: the script in {name} does not parse: "
                                 f"{exc}", line=row.line) from None
    return tuple(out)


def _compile_row(row: PlanRow, leaves: Implemented) -> CompiledNode:
    spec = row.spec
    params: dict = {}
    ports: tuple[PortBinding, ...] = ()
    if spec.category == SUBTREE:
        kind = "SubTree"
    elif spec.id in SCRIPT_TYPES and spec.builtin:
        kind = spec.id
        params = _builtin_params(row)
    elif spec.category in (CONTROL, DECORATOR):
        kind = spec.id
        if not spec.builtin:
            raise InputError(f"{describe(spec.id, row.name)}: the engine implements only the built-in "
                             f"{spec.category} nodes",
                             line=row.line)
        params = _builtin_params(row)
        if kind == "Parallel":
            for port in ("success_count", "failure_count"):
                params[port + "_required"] = parallel_required(params[port], len(row.children))
        if kind == "ParallelAll":
            value = params["max_failures"]
            required = parallel_required(value, len(row.children))
            if required > len(row.children):
                raise InputError(f"{describe(spec.id, row.name)}: max_failures={value} needs {required} "
                                 f"children, it has {len(row.children)}", line=row.line)
            params["max_failures_required"] = required
    elif spec.category in (CONDITION, ACTION):
        kind = "leaf"
        if spec.id not in leaves:
            raise InputError(f"{describe(spec.id, row.name)}: no implementation registered for "
                             f"{spec.category} '{spec.id}'",
                             line=row.line)
        ports = row.ports
    else:
        raise InputError(f"{describe(spec.id, row.name)}: unsupported node category '{spec.category}'",
                         line=row.line)
    return CompiledNode(**{f.name: getattr(row, f.name) for f in _ROW_FIELDS}, kind=kind, params=params,
                        ports=ports, conditions=_conditions(row))


_ROW_FIELDS = [f for f in fields(PlanRow) if f.name != "ports"]


def _builtin_params(row: PlanRow) -> dict:
    params: dict = {}
    references = _REFERENCE_PORTS.get(row.id, ())
    for binding in row.ports:
        if binding.name in references:
            # ("key", name) or ("text", literal): read per agent when ticked.
            params[binding.name] = ("key", binding.key) if binding.is_reference else ("text", binding.value)
            continue
        if row.id in _SCRIPT_PORTS and binding.name == _SCRIPT_PORTS[row.id]:
            if binding.is_reference:
                raise InputError(f"{describe(row.id, row.name)}: port '{binding.name}' must be a script, "
                                 f"got the blackboard reference '{{{binding.key}}}'", line=row.line)
            try:
                params[binding.name] = compile_script(binding.value)
            except ScriptSyntaxError as exc:
                raise InputError(f"{describe(row.id, row.name)}: the script in port '{binding.name}' does "
                                 f"not parse: {exc}", line=row.line) from None
            continue
        if binding.is_reference:
            raise InputError(f"{describe(row.id, row.name)}: port '{binding.name}' must be a literal for the "
                             f"engine, got the blackboard reference '{{{binding.key}}}'", line=row.line)
        params[binding.name] = binding.value
        if row.id == "Precondition" and binding.name == "else":
            params["else"] = _STATUS_CODES[binding.value]
    return params
