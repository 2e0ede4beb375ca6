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

from dataclasses import dataclass, field, fields
from typing import Protocol

from bt_synth.errors import InputError
from bt_synth.nodes import ACTION, CONDITION, CONTROL, DECORATOR, SUBTREE
from bt_synth.plan import PlanRow, PortBinding, TreePlan, describe, parallel_required


class Implemented(Protocol):
    """What the compiler asks of a leaf registry: whether a node ID has an implementation."""

    def __contains__(self, node_id: str) -> bool: ...


@dataclass(frozen=True)
class CompiledNode(PlanRow):
    """A plan row and how the engine ticks it.

    - `kind`: the built-in type that ticks it, or "leaf";
    - `params`: parsed ports of built-in nodes (e.g. `{"num_cycles": 3}`);
    - `ports`: bindings of a leaf's ports (empty for the others: their values are `params`).

    Everything else (index, uid, path, scope, children, ...) is the plan's.
    """

    kind: str = ""
    params: dict = field(default_factory=dict, compare=False)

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
    return tuple(_compile_row(row, leaves) for row in plan.rows)


def _compile_row(row: PlanRow, leaves: Implemented) -> CompiledNode:
    spec = row.spec
    params: dict = {}
    ports: tuple[PortBinding, ...] = ()
    if spec.category == SUBTREE:
        kind = "SubTree"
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
                        ports=ports)


_ROW_FIELDS = [f for f in fields(PlanRow) if f.name != "ports"]


def _builtin_params(row: PlanRow) -> dict:
    params = {}
    for binding in row.ports:
        if binding.is_reference:
            raise InputError(f"{describe(row.id, row.name)}: port '{binding.name}' must be a literal for the "
                             f"engine, got the blackboard reference '{{{binding.key}}}'", line=row.line)
        params[binding.name] = binding.value
    return params
