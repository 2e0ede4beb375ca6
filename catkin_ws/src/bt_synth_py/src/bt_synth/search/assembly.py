"""The root scaffold: how subtask subtrees become one full, statically safe tree.

Search works on `Design`s: which subtree fills each subtask's slot, in which
order the slots stand under the root, how each slot is fused with the one
before it (paper Def. 1 Sequence or Def. 2 Fallback), and the tuned port
values. `Assembler.tree(design)` turns a design into the `BehaviorTree`
that is evaluated and written. Every algorithm (MCTS, QPSO, MCTS-QPSO and
the baselines) goes through this one scaffold, so they search the same
space of trees and differ only in how they search it.

How the tree is formed:

1. Slots are ordered by priority, highest first; ties keep subtask order.
2. Fusion (Def. 1, 2): a slot whose fusion is `sequence` is joined to the
   slot before it under a plain `Sequence` (a sequential task: the second
   runs once the first has succeeded, as in search-calibrate-strike); a
   slot whose fusion is `fallback` starts a new alternative. The result is
   an ordered list of items, each a subtree or a `Sequence` of subtrees,
   combined by Fallback: Sequence binds tighter, like AND before OR.
3. The security domain (paper Def. 4). An item that is safe on its own
   (every `needs_safety` action in it is guarded inside it, or it has none:
   the manoeuvres that restore safety) stands as it is. Consecutive items
   that are not are grouped under one guard block,
   `ReactiveSequence(guard, body)`, where the guard is the library's
   security-domain condition (`InSafeDomain` in the default library: the
   first safety condition that guards by succeeding, else the first that
   guards by failing, under an `Inverter`) and the body is the item or a
   `ReactiveFallback` of the items. Guards are re-judged on every tick;
   reflexes before a guard block still run outside the domain, which is
   what lets a vehicle that has left it steer back.
4. The root is a `ReactiveFallback` of the items and guard blocks in order
   (higher priority pre-empts lower), or the single one of them.
5. Committed manoeuvres. In a library with a security domain, a branch
   whose action needs no guard (the manoeuvres that restore safety,
   `AvoidObstacle` and `EvadeThreat` in the default library) is written as
   a plain `Sequence`, whatever the
   grammar's node shape: its conditions start the manoeuvre and the
   manoeuvre then runs to its own end (clearance reached), while the
   reactive parents above it still let a higher-priority item pre-empt it.
   Defect seen: with the grammar's `ReactiveSequence` the trigger
   (`ObstacleAhead`, a cone ahead of the bow) was judged again on every
   tick, so avoidance stopped as soon as the turn took the obstacle out of
   the cone; the next item (search, or ReturnHome once the security domain
   was left) turned the bow back at it, and the vehicle chattered between
   the two until it touched the obstacle. The hand-designed coop_search
   tree with only its two reflex branches made reactive collided in 39 of
   64 runs (seed 1000) against 0 of 64 as written. Actions that never
   return RUNNING (`Strike`, `Hold`) behave the same either way.

A known design as the start. `Assembler.design_of(tree)` is the inverse
of `tree`: the design this scaffold assembles into the given tree (a
hand-designed one, or one a previous search wrote), or None when there is
none (a branch no group admits, more branches than the grammar allows, a
port that is not tunable set to another value than the library's, a
nesting the scaffold does not make). The root's children are split into
consecutive runs, each run one subtask's subtree, guard blocks opened
or not; a committed manoeuvre is read back in the grammar's node shape
wherever it stands (a branch under the root, or inside a subtree written
whole: a PT subtree whose `Strike` branch is a plain `Sequence`, which had
no design before); a candidate counts only if it assembles into the tree given
(canonical form, committed manoeuvres applied, unwritten ports at their
defaults), up to a fallback written directly under a fallback of the same
kind, which ticks the same (the hand-designed trees list a subtask's
branches directly under the root). So a start design is the tree given,
not an approximation of it.

So every tree search produces passes the static half of S_r by
construction (when the library declares a safety condition); the dynamic
half, no collision and no exit from the area in any rollout, is what the
fitness measures. Port values are applied per slot: scope `TS`, leaf
`Search`, port `speed` tunes every Search of the TS subtree; scope `guard`
tunes the guard condition.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, replace

from bt_synth.analysis import analyze
from bt_synth.nodes import ACTION, CONDITION
from bt_synth.search.grammar import STOP, Grammar, Move
from bt_synth.tree import BehaviorTree, Node

SEQUENCE = "sequence"
FALLBACK = "fallback"
FUSIONS = (SEQUENCE, FALLBACK)
GUARD_SCOPE = "guard"
MAIN_TREE = "MainTree"


@dataclass(frozen=True)
class Slot:
    """One subtask's place in a design.

    - `subtree`: the grammar's subtree (ports at their defaults).
    - `priority`: higher stands earlier under the root.
    - `fusion`: how the slot joins the slot before it in priority order
      (`sequence` or `fallback`; ignored for the first slot).
    """

    subtask: str
    subtree: Node
    priority: float
    fusion: str = FALLBACK

    def __post_init__(self) -> None:
        if self.fusion not in FUSIONS:
            raise ValueError(f"fusion must be one of {FUSIONS}, got {self.fusion!r}")


@dataclass(frozen=True)
class Design:
    """A full tree before assembly: slots plus tuned port values.

    `ports` holds `(scope, leaf, port, text)`; scope is a subtask id or
    `guard`. A slot that is absent means the subtask is left out.
    """

    slots: tuple[Slot, ...] = ()
    ports: tuple[tuple[str, str, str, str], ...] = ()

    def slot(self, subtask: str) -> Slot | None:
        for slot in self.slots:
            if slot.subtask == subtask:
                return slot
        return None

    def ordered(self) -> list[Slot]:
        """Slots in priority order (stable: equal priorities keep their order)."""
        return sorted(self.slots, key=lambda s: -s.priority)

    def with_subtree(self, subtask: str, subtree: Node) -> Design:
        """This design with `subtask`'s slot holding `subtree`.

        A subtask that has no slot yet joins last, by Fallback, so the
        existing slots keep their precedence.
        """
        if self.slot(subtask) is not None:
            slots = tuple(replace(s, subtree=subtree) if s.subtask == subtask else s for s in self.slots)
        else:
            lowest = min((s.priority for s in self.slots), default=1.0)
            slots = self.slots + (Slot(subtask, subtree, lowest - 1.0, FALLBACK),)
        return replace(self, slots=slots)

    def port_values(self, scope: str) -> dict[str, dict[str, str]]:
        """Tuned values of one scope: leaf -> port -> text."""
        out: dict[str, dict[str, str]] = {}
        for s, leaf, port, text in self.ports:
            if s == scope:
                out.setdefault(leaf, {})[port] = text
        return out

    def subtrees(self) -> list[tuple[str, Node]]:
        return [(s.subtask, s.subtree) for s in self.slots]


class Assembler:
    """Builds trees from designs under the scaffold of the module docstring."""

    def __init__(self, grammar: Grammar):
        self.grammar = grammar
        self.library = grammar.library
        self._safe_alone: dict[str, bool] = {}

    def tree(self, design: Design) -> BehaviorTree:
        if not design.slots:
            raise ValueError("a design needs at least one slot")
        return self.wrap(self.items(design), guard_values=design.port_values(GUARD_SCOPE))

    def items(self, design: Design) -> list[Node]:
        """The fused items in order (step 2 of the module docstring)."""
        runs: list[list[Node]] = []
        names: list[list[str]] = []
        for k, slot in enumerate(design.ordered()):
            subtree = apply_ports(slot.subtree, design.port_values(slot.subtask))
            if k > 0 and slot.fusion == SEQUENCE:
                runs[-1].append(subtree)
                names[-1].append(slot.subtask)
            else:
                runs.append([subtree])
                names.append([slot.subtask])
        items = []
        for run, run_names in zip(runs, names):
            if len(run) == 1:
                items.append(run[0])
            else:
                items.append(Node.make("Sequence", *run, name="_then_".join(run_names)))
        return items

    def wrap(self, items: Iterable[Node], *,
             guard_values: Mapping[str, Mapping[str, str]] | None = None) -> BehaviorTree:
        """Steps 3 and 4: guard blocks over the items that need them, under the root."""
        items = list(items)
        if not items:
            raise ValueError("a tree needs at least one item")
        guard = self.grammar.guard_nodes(guard_values)
        elements: list[Node] = []
        pending: list[Node] = []

        def flush() -> None:
            if not pending:
                return
            body = pending[0] if len(pending) == 1 else Node.make("ReactiveFallback", *pending,
                                                                  name="GuardedTasks")
            elements.append(Node.make("ReactiveSequence", *guard, body, name="SecurityDomain"))
            pending.clear()

        for item in items:
            if guard and not self.safe_alone(item):
                pending.append(item)
            else:
                flush()
                elements.append(item)
        flush()
        root = elements[0] if len(elements) == 1 else Node.make("ReactiveFallback", *elements, name="Mission")
        return BehaviorTree.single(self.commit_manoeuvres(root), MAIN_TREE)

    def design_of(self, tree: BehaviorTree) -> Design | None:
        """The design that assembles into `tree` (module docstring, "a known design"), or None."""
        if len(tree.trees) != 1:
            return None
        root = tree.tree_map[tree.main]
        target = _flat(self.commit_manoeuvres(self._with_defaults(root))).canonical()
        guard_ids = [n.children[0].id if n.id == "Inverter" else n.id for n in self.grammar.guard_nodes()]
        top = list(root.children if root.id == "ReactiveFallback" and root.children else (root,))
        blocks = [k for k, e in enumerate(top) if self._open_guard_block(e, guard_ids, {}) is not None]
        for opened in range(1 << len(blocks)):           # each guard-block-like item read as one or not
            elements: list[Node] = []
            guard_ports: dict[tuple[str, str], str] = {}
            for k, element in enumerate(top):
                items = self._open_guard_block(element, guard_ids, guard_ports) \
                    if k in blocks and opened >> blocks.index(k) & 1 else None
                elements.extend(items if items is not None else [element])
            ports = tuple((GUARD_SCOPE, leaf, port, text) for (leaf, port), text in guard_ports.items())
            for segments in _consecutive_runs(elements):
                for slots in self._assignments(segments, set()):
                    count = len(slots)
                    design = Design(slots=tuple(Slot(subtask, subtree, float(count - k))
                                                for k, (subtask, subtree, _) in enumerate(slots)),
                                    ports=ports + tuple(p for _, _, tuned in slots for p in tuned))
                    try:
                        if _flat(self.tree(design).root).canonical() == target:
                            return design
                    except ValueError:
                        continue
        return None

    def _open_guard_block(self, node: Node, guard_ids: list[str],
                          guard_ports: dict[tuple[str, str], str]) -> list[Node] | None:
        """The items under a guard block the scaffold writes (ReactiveSequence(guard, body)), else None."""
        if node.id != "ReactiveSequence" or len(node.children) != len(guard_ids) + 1 or not guard_ids:
            return None
        *guard, body = node.children
        leaves = [g.children[0] if g.id == "Inverter" and g.children else g for g in guard]
        if [g.id for g in leaves] != guard_ids:
            return None
        for leaf in leaves:
            for port, text in leaf.ports:
                guard_ports[(leaf.id, port)] = text
        return list(body.children) if body.id == "ReactiveFallback" and body.children else [body]

    def _assignments(self, segments: list[list[Node]], used: set[str]) -> Iterator[list[tuple[str, Node, tuple]]]:
        """Every way of reading the segments, in order, as subtrees of distinct subtasks."""
        if not segments:
            yield []
            return
        first, rest = segments[0], segments[1:]
        for subtask in self.grammar.subtasks:
            if subtask in used:
                continue
            read = self._read_subtree(subtask, first)
            if read is None:
                continue
            for tail in self._assignments(rest, used | {subtask}):
                yield [(subtask, *read)] + tail

    def _read_subtree(self, subtask: str, branches: list[Node]) -> tuple[Node, tuple] | None:
        """(the grammar's subtree at default ports, its tuned port values) for `branches` in `subtask`."""
        grammar = self.grammar
        branches = [self._reactive(b) for b in branches]
        node = branches[0] if len(branches) == 1 else Node.make(grammar.fallback_id, *branches)
        if node.id == grammar.fallback_id and node.children:      # a subtree written whole: its branches too
            node = node.with_children(tuple(self._reactive(c) for c in node.children))
        try:
            state = grammar.play(subtask, grammar.encode(subtask, node))
            if not state.done:
                state = grammar.apply(state, Move(STOP))
            subtree = grammar.decode(state)
        except (ValueError, KeyError):
            return None
        tuned: dict[tuple[str, str], str] = {}
        for given, default in zip(_leaves(node), _leaves(subtree)):
            if given.id != default.id:
                return None
            written = dict(given.ports)
            for port, default_text in default.ports:
                text = written.get(port, default_text)
                if text != default_text:
                    tuned.setdefault((given.id, port), text)
        return subtree, tuple((subtask, leaf, port, text) for (leaf, port), text in tuned.items())

    def _with_defaults(self, node: Node) -> Node:
        """`node` with every library leaf's unwritten ports at their defaults (as BT.CPP reads them)."""
        if node.children:
            return node.with_children(tuple(self._with_defaults(c) for c in node.children))
        if node.id not in self.library.catalogue:
            return node
        spec = self.library.catalogue.get(node.id)
        if spec.builtin:
            return node
        ports = dict(node.ports)
        missing = {p.name: p.default for p in spec.ports if p.name not in ports and p.default is not None}
        return node.with_ports({**ports, **missing}) if missing else node

    def _reactive(self, branch: Node) -> Node:
        """A committed branch (step 5) in the grammar's own node shape."""
        if branch.id == "Sequence" and len(branch.children) > 1 and self._unguarded_action(branch.children[-1]) \
                and all(self._is_condition(c) for c in branch.children[:-1]):
            return Node(id=self.grammar.sequence_id, name=branch.name, ports=branch.ports,
                        children=branch.children, subtree=branch.subtree)
        return branch

    def commit_manoeuvres(self, node: Node) -> Node:
        """`node` with every branch whose action needs no guard written as a plain Sequence (step 5)."""
        if not node.children:
            return node
        children = tuple(self.commit_manoeuvres(c) for c in node.children)
        if node.id == "ReactiveSequence" and len(children) > 1 and self._unguarded_action(children[-1]) and \
                all(self._is_condition(c) for c in children[:-1]):
            return Node(id="Sequence", name=node.name, ports=node.ports, children=children, subtree=node.subtree)
        return node if children == node.children else node.with_children(children)

    def _unguarded_action(self, node: Node) -> bool:
        """A library action that needs no guard, in a library with a security domain (a safety manoeuvre)."""
        if not self.grammar.guard or node.children or node.id not in self.library.catalogue:
            return False
        spec = self.library.catalogue.get(node.id)
        return spec.category == ACTION and not spec.builtin and not spec.needs_safety

    def _is_condition(self, node: Node) -> bool:
        if node.id == "Inverter" and len(node.children) == 1:
            node = node.children[0]
        if node.children or node.id not in self.library.catalogue:
            return False
        return self.library.catalogue.get(node.id).category == CONDITION

    def safe_alone(self, node: Node) -> bool:
        """Whether every needs_safety action of `node` is guarded inside it (port values aside)."""
        key = shape(node)
        if key not in self._safe_alone:
            self._safe_alone[key] = analyze(BehaviorTree.single(node, MAIN_TREE), self.library).safe
        return self._safe_alone[key]


def _consecutive_runs(items: list[Node]) -> Iterator[list[list[Node]]]:
    """Every split of `items` into consecutive non-empty runs, fewest runs first."""
    n = len(items)
    cuts = sorted(range(1 << max(n - 1, 0)), key=lambda mask: (bin(mask).count("1"), mask))
    for mask in cuts:
        runs: list[list[Node]] = []
        current = [items[0]]
        for k in range(1, n):
            if mask >> (k - 1) & 1:
                runs.append(current)
                current = []
            current.append(items[k])
        runs.append(current)
        yield runs


def _flat(node: Node) -> Node:
    """`node` with every fallback written directly under a fallback of its kind spliced into it (ticks the same)."""
    if not node.children:
        return node
    children: list[Node] = []
    for child in (_flat(c) for c in node.children):
        if node.id in ("ReactiveFallback", "Fallback") and child.id == node.id and not child.subtree:
            children.extend(child.children)
        else:
            children.append(child)
    return node.with_children(tuple(children))


def _leaves(node: Node) -> list[Node]:
    return [n for n in node.walk() if not n.children and n.id not in ("Inverter",)]


def apply_ports(node: Node, values: Mapping[str, Mapping[str, str]]) -> Node:
    """`node` with the tuned port values of each leaf id applied (unknown ports are an error)."""
    if not values:
        return node
    if not node.children:
        tuned = values.get(node.id)
        if not tuned:
            return node
        ports = dict(node.ports)
        for port, text in tuned.items():
            if port not in ports:
                raise ValueError(f"leaf {node.id} has no port '{port}' to tune")
            ports[port] = text
        return Node(id=node.id, name=node.name, ports=tuple(sorted(ports.items())), subtree=node.subtree)
    return node.with_children(tuple(apply_ports(c, values) for c in node.children))


def shape(node: Node) -> str:
    """The canonical form without port values: what guard recognition depends on."""
    if not node.children:
        return node.id
    return node.id + "(" + " ".join(shape(c) for c in node.children) + ")"
