"""From a tree value to a flat, checked node table the engine can tick.

`compile_tree` walks the main tree depth-first, pre-order, inlining every
`SubTree` (the SubTree node stays, with the subtree's root as its one
child). That is the order in which BehaviorTree.CPP hands out node uids, so
row `i` of every status array is the node BT.CPP numbers `uid = i + 1`, and
a status message, a Groot2 monitor or a BT.CPP trace can be matched node by
node.

Everything that can be wrong with a tree is found here, once, and reported
as `InputError` naming the node and its source line: unknown node types,
wrong child counts, unknown or missing ports, literals that do not parse,
unknown or recursive subtrees, Parallel thresholds the children cannot
reach, leaves without an implementation. Ticking a compiled tree never has
to check the tree again.

Ports of the built-in controls and decorators (`num_cycles`, `msec`, ...)
must be literals: their values shape per-node memory, and taking them from
a per-agent blackboard would make the batch lose its common structure.
Leaf ports may be literals or `{key}` references; `{=}` means the key with
the port's own name, as in BT.CPP.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from bt_synth.errors import InputError
from bt_synth.nodes import (ACTION, CONDITION, CONTROL, DECORATOR, SUBTREE, NodeCatalogue,
                            NodeSpec, PortSpec, PortValueError, blackboard_key)
from bt_synth.tree import BehaviorTree, Node

if TYPE_CHECKING:  # the instance module imports this one
    from bt_synth.engine.instance import TreeInstance

AUTOREMAP_PORT = "_autoremap"


@dataclass(frozen=True)
class PortBinding:
    """One port of a leaf node: either a parsed literal or a blackboard key."""

    name: str
    spec: PortSpec
    key: str | None = None
    value: object = None

    @property
    def is_reference(self) -> bool:
        return self.key is not None


@dataclass(frozen=True)
class CompiledNode:
    """One node of the flattened tree.

    - `index`: row in the engine's arrays; `uid = index + 1` is BT.CPP's uid.
    - `kind`: the built-in type that ticks it, or "leaf".
    - `path`: BT.CPP-style full path (`Avoid::4/IsObstacle`), for messages.
    - `scope`: index of the blackboard scope its ports read and write.
    - `params`: parsed ports of built-in nodes (e.g. `{"num_cycles": 3}`).
    - `ports`: bindings of a leaf's ports.
    - `subtree`: for a SubTree node, the ID of the tree it runs.
    """

    index: int
    id: str
    name: str
    category: str
    kind: str
    path: str
    line: int | None
    parent: int | None
    children: tuple[int, ...]
    scope: int
    spec: NodeSpec = field(repr=False)
    params: dict = field(default_factory=dict, compare=False)
    ports: tuple[PortBinding, ...] = ()
    subtree: str = ""

    @property
    def uid(self) -> int:
        return self.index + 1

    @property
    def label(self) -> str:
        """`Sequence 'engage' (uid 3, line 12)` for messages."""
        text = self.id + (f" '{self.name}'" if self.name and self.name != self.id else "")
        where = f"uid {self.uid}" + (f", line {self.line}" if self.line is not None else "")
        return f"{text} ({where})"


@dataclass(frozen=True)
class ScopeSpec:
    """The blackboard scope of the main tree (index 0) or of one SubTree node."""

    index: int
    name: str
    parent: int | None
    remap: tuple[tuple[str, str], ...] = ()
    literals: tuple[tuple[str, str], ...] = ()
    autoremap: bool = False


@dataclass(frozen=True)
class CompiledTree:
    """A checked, flattened tree plus the leaf implementations it will run with.

    Immutable and shareable; `instantiate(n_agents)` makes a `TreeInstance`
    with its own state, blackboard and leaf objects.
    """

    tree: BehaviorTree
    nodes: tuple[CompiledNode, ...]
    scopes: tuple[ScopeSpec, ...]
    leaves: object = field(repr=False)  # LeafRegistry (kept untyped to avoid an import cycle)

    @property
    def size(self) -> int:
        return len(self.nodes)

    def node_by_uid(self, uid: int) -> CompiledNode:
        return self.nodes[uid - 1]

    def instantiate(self, n_agents: int, *, count_ticks: bool = False,
                    port_values: dict | None = None) -> "TreeInstance":
        """A `TreeInstance` for `n_agents`; `count_ticks` keeps running tick totals.

        `port_values` ({node index: {port: (n_agents,) array}}) gives literal
        leaf ports a value per agent instead of the tree's own literal (see
        `TreeInstance`).
        """
        from bt_synth.engine.instance import TreeInstance
        return TreeInstance(self, n_agents=n_agents, count_ticks=count_ticks, port_values=port_values)


def compile_tree(tree: BehaviorTree | Node, *, catalogue: NodeCatalogue, leaves) -> CompiledTree:
    """Check `tree` against `catalogue` and `leaves` (a LeafRegistry) and flatten it."""
    if isinstance(tree, Node):
        tree = BehaviorTree.single(tree)
    trees = tree.tree_map
    if tree.main not in trees:
        raise InputError(f"the main tree '{tree.main}' is not defined")
    builder = _Builder(catalogue=catalogue, leaves=leaves, trees=trees)
    builder.scopes.append(ScopeSpec(index=0, name=tree.main, parent=None))
    builder.add(trees[tree.main], parent=None, scope=0, prefix="", stack=(tree.main,))
    return CompiledTree(tree=tree, nodes=tuple(builder.nodes), scopes=tuple(builder.scopes),
                        leaves=leaves)


class _Builder:
    def __init__(self, *, catalogue: NodeCatalogue, leaves, trees: dict[str, Node]):
        self.catalogue = catalogue
        self.leaves = leaves
        self.trees = trees
        self.nodes: list[CompiledNode] = []
        self.scopes: list[ScopeSpec] = []

    def add(self, node: Node, *, parent: int | None, scope: int, prefix: str,
            stack: tuple[str, ...]) -> int:
        try:
            spec = self.catalogue.get(node.id)
        except KeyError:
            raise InputError(f"unknown node type '{node.id}'", line=node.line) from None
        index = len(self.nodes)
        uid = index + 1
        path = prefix + (node.name or node.id)
        describe = f"{spec.id}" + (f" '{node.name}'" if node.name else "")
        self._check_children(node, spec, describe)
        self._check_port_names(node, spec, describe)
        # Reserve the row now so that children get the following uids.
        self.nodes.append(None)  # type: ignore[arg-type]
        children: list[int] = []
        params: dict = {}
        ports: tuple[PortBinding, ...] = ()
        if spec.category == SUBTREE:
            kind = "SubTree"
            target = node.subtree
            if not target:
                raise InputError(f"{describe}: SubTree without an ID", line=node.line)
            if target not in self.trees:
                raise InputError(f"{describe}: no BehaviorTree with ID '{target}'", line=node.line)
            if target in stack:
                raise InputError(f"{describe}: recursive SubTree: " + " -> ".join(stack + (target,)),
                                 line=node.line)
            sub_scope = self._subtree_scope(node, describe, parent_scope=scope,
                                            name=f"{target}::{uid}")
            children.append(self.add(self.trees[target], parent=index, scope=sub_scope,
                                     prefix=f"{target}::{uid}/", stack=stack + (target,)))
        else:
            if spec.category in (CONTROL, DECORATOR):
                kind = spec.id
                if not spec.builtin:
                    raise InputError(f"{describe}: the engine implements only the built-in "
                                     f"{spec.category} nodes", line=node.line)
                params = self._builtin_params(node, spec, describe)
            elif spec.category in (CONDITION, ACTION):
                kind = "leaf"
                if spec.id not in self.leaves:
                    raise InputError(f"{describe}: no implementation registered for "
                                     f"{spec.category} '{spec.id}'", line=node.line)
                ports = self._leaf_ports(node, spec, describe)
            else:
                raise InputError(f"{describe}: unsupported node category '{spec.category}'",
                                 line=node.line)
            for child in node.children:
                children.append(self.add(child, parent=index, scope=scope, prefix=prefix,
                                         stack=stack))
        if kind == "Parallel":
            self._check_parallel(params, len(children), describe, node.line)
        self.nodes[index] = CompiledNode(
            index=index, id=spec.id, name=node.name, category=spec.category, kind=kind,
            path=path, line=node.line, parent=parent, children=tuple(children), scope=scope,
            spec=spec, params=params, ports=ports, subtree=node.subtree)
        return index

    # -- checks --------------------------------------------------------------------------

    @staticmethod
    def _check_children(node: Node, spec: NodeSpec, describe: str) -> None:
        count = len(node.children)
        if spec.category == SUBTREE:
            if count:
                raise InputError(f"{describe}: a SubTree node takes no children (got {count})",
                                 line=node.line)
            return
        if count < spec.min_children:
            need = "exactly one child" if spec.max_children == 1 else \
                f"at least {spec.min_children} child{'ren' if spec.min_children > 1 else ''}"
            raise InputError(f"{describe} needs {need}, got {count}", line=node.line)
        if spec.max_children is not None and count > spec.max_children:
            allowed = "no children" if spec.max_children == 0 else \
                ("exactly one child" if spec.max_children == 1 else f"at most {spec.max_children}")
            raise InputError(f"{describe} takes {allowed}, got {count}", line=node.line)

    @staticmethod
    def _check_port_names(node: Node, spec: NodeSpec, describe: str) -> None:
        for name, _ in node.ports:
            if spec.category == SUBTREE:
                if name.startswith("_") and name != AUTOREMAP_PORT:
                    raise InputError(f"{describe}: attribute '{name}' (pre/post-conditions) is "
                                     f"not supported by the engine", line=node.line)
                continue
            if name.startswith("_"):
                raise InputError(f"{describe}: attribute '{name}' (pre/post-conditions) is not "
                                 f"supported by the engine", line=node.line)
            if spec.port_spec(name) is None:
                known = ", ".join(spec.port_names) or "none"
                raise InputError(f"{describe} has no port '{name}' (its ports: {known})",
                                 line=node.line)

    @staticmethod
    def _builtin_params(node: Node, spec: NodeSpec, describe: str) -> dict:
        given = node.port_map
        params = {}
        for port in spec.ports:
            text = given.get(port.name, port.default)
            if text is None:
                raise InputError(f"{describe}: missing required port '{port.name}'", line=node.line)
            if _reference_key(text, port.name) is not None:
                raise InputError(f"{describe}: port '{port.name}' must be a literal for the engine, "
                                 f"got the blackboard reference '{text}'", line=node.line)
            try:
                params[port.name] = port.parse(text)
            except PortValueError as exc:
                raise InputError(f"{describe}: {exc}", line=node.line) from None
        return params

    @staticmethod
    def _check_parallel(params: dict, n_children: int, describe: str, line: int | None) -> None:
        for port in ("success_count", "failure_count"):
            value = params[port]
            required = max(n_children + value + 1, 0) if value < 0 else value
            if required > n_children:
                raise InputError(f"{describe}: {port}={value} needs {required} children, "
                                 f"it has {n_children}", line=line)
            params[port + "_required"] = required

    @staticmethod
    def _leaf_ports(node: Node, spec: NodeSpec, describe: str) -> tuple[PortBinding, ...]:
        given = node.port_map
        bindings = []
        for port in spec.ports:
            text = given.get(port.name, port.default)
            if text is None:
                raise InputError(f"{describe}: missing required port '{port.name}'", line=node.line)
            key = _reference_key(text, port.name)
            if key is not None:
                bindings.append(PortBinding(name=port.name, spec=port, key=key))
                continue
            if port.direction in ("output", "inout"):
                raise InputError(f"{describe}: {port.direction} port '{port.name}' must name a "
                                 f"blackboard key like {{{port.name}}}, got '{text}'", line=node.line)
            try:
                value = port.parse(text)
            except PortValueError as exc:
                raise InputError(f"{describe}: {exc}", line=node.line) from None
            bindings.append(PortBinding(name=port.name, spec=port, value=value))
        return tuple(bindings)

    def _subtree_scope(self, node: Node, describe: str, *, parent_scope: int, name: str) -> int:
        remap, literals = [], []
        autoremap = False
        for port, text in node.ports:
            if port == AUTOREMAP_PORT:
                try:
                    autoremap = bool(PortSpec(AUTOREMAP_PORT, "bool").parse(text))
                except PortValueError as exc:
                    raise InputError(f"{describe}: {exc}", line=node.line) from None
                continue
            key = _reference_key(text, port)
            if key is not None:
                remap.append((port, key))
            else:
                literals.append((port, text))
        index = len(self.scopes)
        self.scopes.append(ScopeSpec(index=index, name=name, parent=parent_scope,
                                     remap=tuple(remap), literals=tuple(literals),
                                     autoremap=autoremap))
        return index


def _reference_key(text: str, port_name: str) -> str | None:
    """The blackboard key of `{key}` / `{=}` port text, None for a literal."""
    if text.strip() == "{=}":
        return port_name
    return blackboard_key(text)
