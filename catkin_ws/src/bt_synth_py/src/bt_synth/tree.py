"""Behavior trees as plain immutable values.

Everything that designs, stores, analyses or ticks a tree passes around the
same small value type: a `Node` (type ID, optional instance name, port
values as strings, children) and a `BehaviorTree` (the named subtrees of one
document and which of them is the main tree).

Why values and not live objects: search builds and compares millions of
candidate trees, the cache of evaluated trees is keyed on them, and the XML
round trip is checked by equality. Frozen dataclasses give structural
equality and hashing for free, and they cannot be mutated behind a cache's
back. A `SubTree` node only names another tree of the document; expanding
SubTrees into node instances (uids, paths, scopes) is `bt_synth.plan`'s
job, done once per tree for everything that runs or inspects it. Runtime
state (statuses, per-node memory) lives in the engine; it never lives on
the tree.

Port values are kept as the strings that appear in XML (`"30.0"`,
`"{target}"`); `nodes.py` knows the declared type of each port and parses
them. The source line of a node is carried for error messages but takes no
part in equality.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Node:
    """One node of a tree.

    - `id`: the node type (`"Sequence"`, `"InPursueRange"`, `"SubTree"`).
    - `name`: the instance name (XML `name=` attribute); empty if none.
    - `ports`: `(port, value)` pairs sorted by port name; values are the XML
      strings, either literals or `{blackboard_key}` references. For a
      `SubTree` node these are the remappings plus `_autoremap`.
    - `children`: child nodes in order.
    - `subtree`: for `SubTree` nodes, the ID of the referenced tree.
    - `line`: the source line the node was read from (not compared).
    """

    id: str
    name: str = ""
    ports: tuple[tuple[str, str], ...] = ()
    children: tuple[Node, ...] = ()
    subtree: str = ""
    line: int | None = field(default=None, compare=False, repr=False)

    @staticmethod
    def make(id: str, *children: Node, name: str = "", subtree: str = "",
             line: int | None = None, ports: Mapping[str, object] | None = None) -> Node:
        """Build a node with ports given as a mapping (values turned into strings)."""
        items = tuple(sorted((str(k), port_text(v)) for k, v in (ports or {}).items()))
        return Node(id=id, name=name, ports=items, children=tuple(children),
                    subtree=subtree, line=line)

    @property
    def port_map(self) -> dict[str, str]:
        return dict(self.ports)

    def port(self, name: str, default: str | None = None) -> str | None:
        for key, value in self.ports:
            if key == name:
                return value
        return default

    def with_children(self, children: tuple[Node, ...] | list[Node]) -> Node:
        return Node(id=self.id, name=self.name, ports=self.ports, children=tuple(children),
                    subtree=self.subtree, line=self.line)

    def with_ports(self, ports: Mapping[str, object]) -> Node:
        items = tuple(sorted((str(k), port_text(v)) for k, v in ports.items()))
        return Node(id=self.id, name=self.name, ports=items, children=self.children,
                    subtree=self.subtree, line=self.line)

    def walk(self) -> Iterator[Node]:
        """This node and its descendants, depth-first, pre-order (SubTree bodies not entered)."""
        yield self
        for child in self.children:
            yield from child.walk()

    def size(self) -> int:
        return sum(1 for _ in self.walk())

    def depth(self) -> int:
        return 1 + max((c.depth() for c in self.children), default=0)

    def canonical(self) -> str:
        """A compact, deterministic text form: equal trees give equal strings."""
        head = self.id
        if self.subtree:
            head += f"@{self.subtree}"
        if self.ports:
            head += "[" + ",".join(f"{k}={v}" for k, v in self.ports) + "]"
        if not self.children:
            return head
        return head + "(" + " ".join(c.canonical() for c in self.children) + ")"


@dataclass(frozen=True)
class BehaviorTree:
    """The trees of one document: `(ID, root)` pairs in document order.

    `main` names the tree that is ticked; the others are reachable through
    `SubTree` nodes. A single-tree document has one entry.
    """

    main: str
    trees: tuple[tuple[str, Node], ...]

    @staticmethod
    def single(root: Node, tree_id: str = "MainTree") -> BehaviorTree:
        return BehaviorTree(main=tree_id, trees=((tree_id, root),))

    @property
    def tree_map(self) -> dict[str, Node]:
        return dict(self.trees)

    @property
    def root(self) -> Node:
        return self.tree_map[self.main]

    def subtree(self, tree_id: str) -> Node:
        try:
            return self.tree_map[tree_id]
        except KeyError:
            raise KeyError(f"no BehaviorTree with ID '{tree_id}'") from None

    def canonical(self) -> str:
        return ";".join(f"{tid}:{root.canonical()}" for tid, root in self.trees) + f"|main={self.main}"


def port_text(value: object) -> str:
    """A port value as tree text: `true`/`false`, `repr` of a float, `str` of anything else."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)
