"""One checked, flat plan of a tree: every node instance in BT.CPP's uid order.

A `BehaviorTree` value is a set of named trees that refer to each other
through `SubTree` nodes. Everything that runs, analyses, logs or monitors a
tree needs the same expansion of it: each SubTree replaced by a fresh copy
of its body, each copy with its own blackboard scope, each node instance
with a uid and a path. `build_plan(tree, catalogue)` computes that
expansion once and hands out a `TreePlan`; the engine binds its leaves to
the plan's rows, the static analysis walks them, and the `.btlog` writer
and the Groot2 server take every `_uid` and `_fullpath` from them. No
other module expands SubTrees, so the numbering, the paths and the checks
cannot drift apart between them.

Numbering and paths follow BehaviorTree.CPP v4's `XMLParser` (checked
against the real library in the tests):

- uids are handed out depth-first, pre-order, from 1, a SubTree's body
  right after the SubTree node: row `i` of the plan is `uid = i + 1`;
- every SubTree instance has an instance path: the path of the instance it
  sits in, `/`, then the SubTree's `name` if it has one, else
  `<tree ID>::<uid>`; the main tree's instance path is empty. Two instances
  with the same path are refused, as BT.CPP (since 4.8.4) refuses them;
- a node's full path is its instance's path and `/` (nothing in the main
  tree), then its instance name (its `name`, else its type ID; for a SubTree
  node the tree ID), with `::<uid>` appended when that name is the type ID.
  So in Main -> SubTree Mid -> SubTree Inner, with no names, the Inner
  SubTree node is `Mid::2/Inner::4` and a leaf inside Inner's body reads
  `Mid::2/Inner::4/Hold::6`.

Ports are resolved here as well: each row carries one `PortBinding` per
declared port (given or defaulted), either a parsed literal or a blackboard
key (`{key}`, `{=}` meaning the port's own name); each SubTree instance is a
`PlanScope` with its remappings, literals and `_autoremap`, and
`TreePlan.resolve` follows a key out through the scopes to where it lives.

Every structural problem is an `InputError` naming the node and its line,
found before anything runs: the document's references (a SubTree naming a
missing tree, recursion, a missing main tree), the size of the expanded
tree against `TreeLimits` (measured without expanding, so a chain of small
trees standing for a huge one is refused cheaply), and per node: unknown
types, child counts, unknown, missing or badly typed ports, literal values
for output ports, Parallel thresholds the children cannot reach, scripts
(pre/post-condition attributes, Script code) that do not parse, SubTree
remaps to `{@key}`. The per-node check is the same function the
XML reader applies to every element, so a file and a tree built in code
get the same words for the same mistake. What only one consumer cares
about (leaves without an implementation for the engine, node types without
analysed semantics) stays with that consumer.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any

from bt_synth.errors import InputError
from bt_synth.nodes import (
    CONDITION_ATTRIBUTES,
    SUBTREE,
    NodeCatalogue,
    NodeSpec,
    PortSpec,
    PortValueError,
    UnknownNodeError,
    blackboard_key,
)
from bt_synth.tree import BehaviorTree, Node

MAX_DEPTH = 128
"""Deepest element nesting accepted (root and BehaviorTree included)."""

AUTOREMAP_PORT = "_autoremap"
SCRIPT_ATTRIBUTES = frozenset(CONDITION_ATTRIBUTES)
# Built-in ports that hold scripts.
SCRIPT_PORTS = frozenset({("Script", "code"), ("ScriptCondition", "code"), ("Precondition", "if")})


# --------------------------------------------------------------------------- limits


@dataclass(frozen=True)
class TreeLimits:
    """How large a tree may be.

    - `max_bytes`: bytes of XML text (UTF-8), checked by the reader before parsing;
    - `max_nodes`: elements of a file, and nodes of the main tree with every
      SubTree expanded;
    - `max_depth`: element nesting (root and BehaviorTree included), also of
      the expanded tree.
    """

    max_bytes: int = 1 << 20
    max_nodes: int = 10_000
    max_depth: int = MAX_DEPTH

    def __post_init__(self):
        for name in ("max_bytes", "max_nodes", "max_depth"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"tree limit {name} must be a whole number >= 1, not {value!r}")
        if self.max_depth < 3:
            raise ValueError("tree limit max_depth must be >= 3 (root, BehaviorTree and one node)")


DEFAULT_LIMITS = TreeLimits()
_default_limits = DEFAULT_LIMITS


def set_default_limits(limits: TreeLimits) -> None:
    """The limits every read or plan without explicit `limits` applies (the CLI's --max-tree-* options)."""
    global _default_limits
    _default_limits = limits


def default_limits() -> TreeLimits:
    return _default_limits


# --------------------------------------------------------------------------- the plan


@dataclass(frozen=True, slots=True)
class PortBinding:
    """One declared port of a node: either a parsed literal or a blackboard key."""

    name: str
    spec: PortSpec
    key: str | None = None
    value: Any = None

    @property
    def is_reference(self) -> bool:
        return self.key is not None


@dataclass(frozen=True)
class PlanScope:
    """The blackboard scope of the main tree (index 0) or of one SubTree instance.

    - `path`: BT.CPP's instance path (`""` for the main tree, `Mid::2`,
      `Mid::2/named`), the `_fullpath` of its `<BehaviorTree>` in BT.CPP's XML;
    - `row`: the SubTree row that opens it (None for the main tree);
    - `remap`: `(port, key)` remappings, `literals`: `(port, text)` values.
    """

    index: int
    tree_id: str
    path: str
    parent: int | None
    row: int | None = None
    remap: tuple[tuple[str, str], ...] = ()
    literals: tuple[tuple[str, str], ...] = ()
    autoremap: bool = False

    @property
    def name(self) -> str:
        """How Groot2 names the instance's blackboard: the main tree by its ID, others by path."""
        return self.path or self.tree_id


@dataclass(frozen=True)
class PlanRow:
    """One node instance of the expanded tree.

    - `index`: the row; `uid = index + 1` is BT.CPP's uid;
    - `id`: the node type (v3 spellings resolved to the v4 ID), `spec` its spec;
    - `fullpath`: BT.CPP's full path of the node (see the module docstring);
    - `scope`: the scope its ports read and write; for a SubTree row the
      scope it sits in, `body_scope` the one it opens;
    - `ports`: a `PortBinding` per declared port, in declaration order
      (empty for SubTree rows: their remappings are the body scope's);
    - `node`: the tree value it was made from.
    """

    index: int
    id: str
    name: str
    category: str
    spec: NodeSpec = field(repr=False)
    fullpath: str
    line: int | None
    parent: int | None
    children: tuple[int, ...]
    scope: int
    ports: tuple[PortBinding, ...] = ()
    subtree: str = ""
    body_scope: int | None = None
    node: Node = field(repr=False, compare=False, default=None)  # type: ignore[assignment]

    @property
    def uid(self) -> int:
        return self.index + 1

    @property
    def instance_name(self) -> str:
        """BT.CPP's name of the node: its `name`, else its type ID (a SubTree's tree ID)."""
        return self.name or (self.subtree if self.category == SUBTREE else self.id)

    def port(self, name: str) -> PortBinding:
        for binding in self.ports:
            if binding.name == name:
                return binding
        raise KeyError(name)


@dataclass(frozen=True)
class TreePlan:
    """The checked expansion of a tree: rows in uid order and the scopes of its instances."""

    tree: BehaviorTree
    rows: tuple[PlanRow, ...]
    scopes: tuple[PlanScope, ...]

    @property
    def size(self) -> int:
        return len(self.rows)

    def row_by_uid(self, uid: int) -> PlanRow:
        return self.rows[uid - 1]

    def depth(self) -> int:
        """Levels of the expanded tree (a SubTree node and its body's root are two levels)."""
        levels = [0] * len(self.rows)
        for row in self.rows:
            levels[row.index] = 1 if row.parent is None else levels[row.parent] + 1
        return max(levels, default=0)

    def resolve(self, scope: int, key: str) -> tuple[str, bool, int]:
        """Follow blackboard `key` of `scope` out through the remappings.

        Returns `(key, False, scope)` for the key and the scope that stores it,
        or `(text, True, scope)` when a SubTree on the way sets it to the
        literal `text`.
        """
        at = self.scopes[scope]
        while at.parent is not None:
            outer = self.scopes[at.parent]
            remapped = dict(at.remap).get(key)
            if remapped is not None:
                key, at = remapped, outer
                continue
            literal = dict(at.literals).get(key)
            if literal is not None:
                return literal, True, at.index
            if not at.autoremap:
                break
            at = outer
        return key, False, at.index


def build_plan(tree: BehaviorTree | Node, catalogue: NodeCatalogue, *, limits: TreeLimits | None = None,
               path: str | None = None, origin: str | None = None) -> TreePlan:
    """Check `tree` against `catalogue` and expand it into a `TreePlan`.

    `limits` None means `default_limits()`; `path` names the tree file in
    errors; `origin` says where unknown node types were looked for.
    """
    if isinstance(tree, Node):
        tree = BehaviorTree.single(tree)
    check_references(tree, path=path)
    return _Expansion(tree, catalogue, limits or _default_limits, path, origin).run()


class _Expansion:
    def __init__(self, tree: BehaviorTree, catalogue: NodeCatalogue, limits: TreeLimits, path: str | None,
                 origin: str | None):
        self.tree = tree
        self.trees = tree.tree_map
        self.catalogue = catalogue
        self.limits = limits
        self.path = path
        self.origin = origin
        self.scopes: list[PlanScope] = []
        # id(node) -> (spec, port bindings): a node value is checked and bound once, however often it is used.
        self.checked: dict[int, tuple[NodeSpec, tuple[PortBinding, ...]]] = {}
        self.paths: set[str] = set()

    def run(self) -> TreePlan:
        self.scopes.append(PlanScope(index=0, tree_id=self.tree.main, path="", parent=None))
        max_nodes, max_depth = self.limits.max_nodes, self.limits.max_depth - 2
        # Iterative pre-order: (node, parent row, scope, prefix, depth). Children are pushed in reverse so
        # that they pop in order. Rows are made once their children are known, at the end.
        made: list[tuple] = []
        children: list[list[int]] = []
        pending: list[tuple[Node, int | None, int, str, int]] = [(self.trees[self.tree.main], None, 0, "", 1)]
        while pending:
            node, parent, scope, prefix, depth = pending.pop()
            index = len(made)
            if index >= max_nodes or depth > max_depth:
                # Over a limit: the figures of the whole expansion, measured without expanding, say by how much.
                check_expanded_extent(self.tree, self.limits, path=self.path)
            spec, ports = self.check(node)
            if parent is not None:
                children[parent].append(index)
            children.append([])
            subtree = spec.category == SUBTREE
            type_id = node.subtree if subtree else spec.id
            fullpath = prefix + (node.name or type_id)
            if not node.name or node.name == type_id:
                fullpath += f"::{index + 1}"
            body_scope = None
            if subtree:
                body_scope = self.open_scope(node, index, scope)
                pending.append((self.trees[node.subtree], index, body_scope, self.scopes[body_scope].path + "/",
                                depth + 1))
            elif node.children:
                pending.extend((child, index, scope, prefix, depth + 1) for child in reversed(node.children))
            made.append((index, spec, fullpath, node, parent, scope, ports, body_scope))
        rows = tuple(PlanRow(index=index, id=spec.id, name=node.name, category=spec.category, spec=spec,
                             fullpath=fullpath, line=node.line, parent=parent, children=tuple(kids), scope=scope,
                             ports=ports, subtree=node.subtree, body_scope=body_scope, node=node)
                     for (index, spec, fullpath, node, parent, scope, ports, body_scope), kids
                     in zip(made, children, strict=True))
        return TreePlan(tree=self.tree, rows=rows, scopes=tuple(self.scopes))

    def error(self, message: str, line: int | None) -> InputError:
        return InputError(message, self.path, line)

    def check(self, node: Node) -> tuple[NodeSpec, tuple[PortBinding, ...]]:
        """The node's spec and port bindings, after the per-node checks."""
        known = self.checked.get(id(node))
        if known is not None:
            return known
        try:
            spec = self.catalogue.get(node.id)
        except UnknownNodeError:
            where = f" ({self.origin})" if self.origin else ""
            raise self.error(f"unknown node type '{node.id}'{where}", node.line) from None
        if spec.category == SUBTREE and not node.subtree:
            raise self.error("a SubTree node needs the ID of the BehaviorTree it refers to", node.line)
        for key, text in node.ports:
            if key in SCRIPT_ATTRIBUTES:
                check_script(text, f"{describe(spec.id, node.name)}: {key}", self.path, node.line)
        # Values are parsed once, by bind_ports, with the same words check_node_fields would use.
        given = dict(node.ports)
        check_node_fields(spec, name=node.name, ports=given, child_count=len(node.children),
                          path=self.path, line=node.line, subtree=node.subtree, values=False)
        ports = () if spec.category == SUBTREE else self.bind_ports(node, spec, given)
        if spec.id == "Parallel":
            self.check_parallel(node, ports, describe(spec.id, node.name))
        self.checked[id(node)] = (spec, ports)
        return spec, ports

    def check_parallel(self, node: Node, ports: tuple[PortBinding, ...], who: str) -> None:
        n_children = len(node.children)
        for binding in ports:
            if binding.name not in ("success_count", "failure_count") or binding.key is not None:
                continue
            required = parallel_required(binding.value, n_children)
            if required > n_children:
                raise self.error(f"{who}: {binding.name}={binding.value} needs {required} children, it has "
                                 f"{n_children}", node.line)

    def bind_ports(self, node: Node, spec: NodeSpec, given: dict[str, str]) -> tuple[PortBinding, ...]:
        bindings = []
        for port in spec.ports:
            text = given.get(port.name, port.default)
            assert text is not None                     # check_node_fields refused missing required ports
            key = reference_key(text, port.name)
            if key is not None:
                if port.type != "string" and text != text.strip():
                    raise self.error(f"{describe(spec.id, node.name)}: port '{port.name}' = '{text}': BT.CPP "
                                     f"refuses blanks around a {{key}} reference on a {port.type} port",
                                     node.line)
                bindings.append(PortBinding(name=port.name, spec=port, key=key))
                continue
            if port.direction in ("output", "inout"):
                raise self.error(f"{describe(spec.id, node.name)}: {port.direction} port '{port.name}' must "
                                 f"name a blackboard key like {{{port.name}}}, got '{text}'", node.line)
            try:
                value = port.parse(text)
            except PortValueError as err:
                raise self.error(f"{describe(spec.id, node.name)}: {err}", node.line) from None
            bindings.append(PortBinding(name=port.name, spec=port, value=value))
        return tuple(bindings)

    def open_scope(self, node: Node, row: int, parent: int) -> int:
        uid = row + 1
        outer = self.scopes[parent].path
        path = (outer + "/" if outer else "") + (node.name or f"{node.subtree}::{uid}")
        if path in self.paths:
            raise self.error(f"{describe('SubTree', node.name)} of '{node.subtree}': another SubTree "
                             f"instance already has the path '{path}' (BT.CPP refuses duplicate SubTree "
                             "paths: give SubTrees under one parent different names)", node.line)
        self.paths.add(path)
        remap, literals = [], []
        autoremap = False
        for port, text in node.ports:
            if port in SCRIPT_ATTRIBUTES:
                continue
            if port == AUTOREMAP_PORT:
                autoremap = bool(PortSpec(AUTOREMAP_PORT, "bool").parse(text))
                continue
            key = reference_key(text, port)
            if key is not None:
                remap.append((port, key))
            else:
                literals.append((port, text))
        index = len(self.scopes)
        self.scopes.append(PlanScope(index=index, tree_id=node.subtree, path=path, parent=parent, row=row,
                                     remap=tuple(remap), literals=tuple(literals), autoremap=autoremap))
        return index


def reference_key(text: str, port_name: str) -> str | None:
    """The blackboard key of `{key}` / `{=}` port text, None for a literal."""
    if text.strip() == "{=}":
        return port_name
    return blackboard_key(text)


def parallel_required(count: int, n_children: int) -> int:
    """How many children a Parallel's success/failure count asks for (negative: from the end)."""
    return max(n_children + count + 1, 0) if count < 0 else count


# --------------------------------------------------------------------------- checks


def describe(node_id: str, name: str) -> str:
    """How messages name a node: its type, and its instance name if it has one."""
    return f"{node_id} \"{name}\"" if name else node_id


def article(category: str) -> str:
    return "an" if category[0] in "aeiou" else "a"


def check_node_fields(spec: NodeSpec, *, name: str, ports: dict[str, str], child_count: int,
                      path: str | None, line: int | None, subtree: str = "", values: bool = True) -> None:
    """Check one node's ports and child count against its spec (raises InputError).

    `values` False leaves the literal values of a leaf's or a built-in's ports to the caller.
    """
    who = describe(spec.id, name)
    if spec.category == SUBTREE:
        who = f"{who} of '{subtree}'"
        if child_count:
            raise InputError(f"{who} takes no children (its body is the BehaviorTree '{subtree}')",
                             path, line)
        for key, value in ports.items():
            autoremap = spec.port_spec(key) if key == AUTOREMAP_PORT else None
            if autoremap is not None:
                _check_port(autoremap, value, who, path, line)
            elif key in SCRIPT_ATTRIBUTES:
                check_script(value, f"{who}: {key}", path, line)
            elif key.startswith("_") or key in ("ID", "name"):
                raise InputError(f"{who}: '{key}' cannot be remapped (ID, name and names starting "
                                 "with '_' are reserved)", path, line)
            else:
                refuse_root_remap(key, value, who, path, line)
        return

    if spec.max_children == 0 and child_count:
        raise InputError(f"{who} is {article(spec.category)} {spec.category} and takes no children, "
                         f"found {child_count}", path, line)
    if spec.max_children == 1 and spec.min_children == 1 and child_count != 1:
        found = "none" if not child_count else str(child_count)
        raise InputError(f"{who} is a decorator and takes exactly 1 child, found {found}", path, line)
    if child_count < spec.min_children:
        raise InputError(f"{who} is a control node and needs at least {spec.min_children} "
                         f"child{'ren' if spec.min_children > 1 else ''}, found none", path, line)
    if spec.max_children is not None and child_count > spec.max_children:
        raise InputError(f"{who} takes at most {spec.max_children} children, found {child_count}",
                         path, line)
    for key, value in ports.items():
        if key in SCRIPT_ATTRIBUTES:
            check_script(value, f"{who}: {key}", path, line)
            continue
        port = spec.port_spec(key)
        if port is None:
            known = ", ".join(spec.port_names) if spec.ports else "none"
            message = f"{who}: unknown port '{key}' (its ports: {known})"
            close = difflib.get_close_matches(key, spec.port_names, n=1, cutoff=0.7)
            if close:
                message += f"; did you mean '{close[0]}'?"
            raise InputError(message, path, line)
        if values:
            _check_port(port, value, who, path, line)
        if spec.builtin and (spec.id, key) in SCRIPT_PORTS:
            check_script(value, f"{who}: port '{key}'", path, line)
    missing = [p.name for p in spec.ports if p.required and p.name not in ports]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        raise InputError(f"{who}: missing required port{plural} " + ", ".join(f"'{m}'" for m in missing),
                         path, line)


def check_script(text: str, who: str, path: str | None, line: int | None) -> None:
    """A script (a pre/post-condition, Script's code, ...) must parse, as BT.CPP requires at load."""
    from bt_synth.engine.script import ScriptSyntaxError, parse_script
    try:
        parse_script(text)
    except ScriptSyntaxError as exc:
        raise InputError(f"{who}: the script '{text}' does not parse: {exc}", path, line) from None


def refuse_root_remap(port: str, value: str, who: str, path: str | None, line: int | None) -> None:
    """A SubTree remapping to `{@key}` is refused: BT.CPP 4.8 splits it in two keys.

    BT.CPP reads such a port from the root blackboard's `key` when that key
    exists, but creates the entry (when the subtree's ports are declared or
    first written) as a key literally named `@key` in the parent's
    blackboard, so reads and writes can reach different keys.
    """
    key = blackboard_key(value)
    if key is not None and key.startswith("@"):
        raise InputError(f"{who}: remapping '{port}' to '{value}' is refused: BT.CPP reads it from "
                         f"the root's '{key[1:]}' but creates a key literally named '{key}' in the "
                         f"parent tree, so reads and writes would differ; remap to a key of the "
                         f"parent (or use _autoremap) instead", path, line)


def _check_port(port: PortSpec, value: str, who: str, path: str | None, line: int | None) -> None:
    if reference_key(value, port.name) is not None:
        if port.type != "string" and value != value.strip():
            raise InputError(f"{who}: port '{port.name}' = '{value}': BT.CPP refuses blanks around a "
                             f"{{key}} reference on a {port.type} port", path, line)
        return
    try:
        port.check(value)
    except PortValueError as err:
        raise InputError(f"{who}: {err}", path, line) from None


def check_references(tree: BehaviorTree, *, path: str | None = None) -> None:
    """Main tree present, every SubTree names a tree of the document, no recursion."""
    trees = tree.tree_map
    if len(trees) != len(tree.trees):
        seen: set[str] = set()
        for tid, root in tree.trees:
            if tid in seen:
                raise InputError(f"BehaviorTree ID '{tid}' is defined twice", path, root.line)
            seen.add(tid)
    if tree.main not in trees:
        raise InputError(f"missing main tree: no BehaviorTree '{tree.main}' (defined: "
                         f"{', '.join(trees) or 'none'})", path, None)
    references = {tid: [n for n in root.walk() if n.id == "SubTree"] for tid, root in tree.trees}
    for nodes in references.values():
        for missing in nodes:
            if missing.subtree not in trees:
                raise InputError(f"{describe('SubTree', missing.name)} names the BehaviorTree "
                                 f"'{missing.subtree}', which the document does not define (defined: "
                                 f"{', '.join(trees)})", path, missing.line)

    # Depth-first over SubTree references, iteratively: a long chain of trees must not exhaust the stack.
    done: set[str] = set()
    for start, _ in tree.trees:
        if start in done:
            continue
        path_ids = [start]
        pending = [iter(references[start])]
        while pending:
            node: Node | None = next(pending[-1], None)
            if node is None:
                done.add(path_ids.pop())
                pending.pop()
                continue
            if node.subtree in path_ids:
                cycle = path_ids[path_ids.index(node.subtree):] + [node.subtree]
                if len(cycle) > 8:
                    cycle = cycle[:3] + [f"... {len(cycle) - 6} more ..."] + cycle[-3:]
                raise InputError("recursive SubTree: " + " -> ".join(cycle) + " (a tree cannot contain "
                                 "itself)", path, node.line)
            if node.subtree not in done:
                path_ids.append(node.subtree)
                pending.append(iter(references[node.subtree]))


def expanded_extent(tree: BehaviorTree) -> tuple[int, int]:
    """(nodes, depth) of the main tree with every SubTree expanded, without expanding it.

    Trees are visited dependencies first, iteratively (a long chain of trees must not exhaust the
    stack); each tree's figures count a SubTree node as itself plus its tree's. The tree must have
    passed `check_references` (no cycles, no missing trees).
    """
    trees = tree.tree_map
    nodes: dict[str, int] = {}
    depth: dict[str, int] = {}

    def measure(root: Node) -> tuple[int, int]:
        total, deepest = 0, 0
        pending = [(root, 1)]
        while pending:
            node, level = pending.pop()
            total += 1
            below = level
            if node.id == "SubTree":
                total += nodes[node.subtree]
                below = level + depth[node.subtree]
            deepest = max(deepest, below)
            pending.extend((child, level + 1) for child in node.children)
        return total, deepest

    for start in trees:
        if start in nodes:
            continue
        stack = [(start, False)]
        while stack:
            tid, ready = stack.pop()
            if tid in nodes:
                continue
            subtrees = {n.subtree for n in trees[tid].walk() if n.id == "SubTree"} - nodes.keys()
            if ready or not subtrees:
                nodes[tid], depth[tid] = measure(trees[tid])
            else:
                stack.append((tid, True))
                stack.extend((sub, False) for sub in subtrees)
    return nodes[tree.main], depth[tree.main]


def check_expanded_extent(tree: BehaviorTree, limits: TreeLimits, *, path: str | None = None) -> None:
    """The expanded main tree must fit `limits` (nodes, and depth below root and BehaviorTree)."""
    nodes, depth = expanded_extent(tree)
    if nodes > limits.max_nodes:
        raise InputError(f"the main tree '{tree.main}' has {nodes:,} nodes with its SubTrees expanded, more than "
                         f"the limit of {limits.max_nodes:,} (see TreeLimits: --max-tree-nodes, ~max_tree_nodes)",
                         path, None)
    if depth > limits.max_depth - 2:
        raise InputError(f"the main tree '{tree.main}' is {depth} levels deep with its SubTrees expanded, more than "
                         f"the limit of {limits.max_depth - 2} (see TreeLimits: --max-tree-depth, ~max_tree_depth)",
                         path, None)
