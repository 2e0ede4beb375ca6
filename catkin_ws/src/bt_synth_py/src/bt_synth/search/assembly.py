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
5. Committed manoeuvres. A branch whose action needs no guard (the
   manoeuvres that restore safety, `AvoidObstacle` and `EvadeThreat` in the
   default library) is written as a plain `Sequence`, whatever the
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

So every tree search produces passes the static half of S_r by
construction (when the library declares a safety condition); the dynamic
half, no collision and no exit from the area in any rollout, is what the
fitness measures. Port values are applied per slot: scope `TS`, leaf
`Search`, port `speed` tunes every Search of the TS subtree; scope `guard`
tunes the guard condition.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

from bt_synth.analysis import analyze
from bt_synth.nodes import ACTION, CONDITION
from bt_synth.search.grammar import Grammar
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
        if node.children or node.id not in self.library.catalogue:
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
