"""The grammar of subtask subtrees, as a sequence of decisions search can make.

A subtask's subtree (paper §4.2-4.3) is built from

    subtree -> Fallback(branch+)
    branch  -> Sequence(condition*, action)
    condition -> Cond | Inverter(Cond)

where the action and the conditions of one branch are taken from one
pre-group g = [a_g, c_g] of the subtask (paper Table 2). With groups off
(the No-Group ablation) every branch draws from the whole library instead,
which is exactly the larger search space pre-grouping is meant to avoid.

Why a decision process and not a generator of whole trees: MCTS (paper
Alg. 4) needs states, legal moves and a way to finish a partial state at
random. So a subtree is the end of a short walk of moves:

1. choose a group for the next branch (or `stop`, once one branch exists);
2. choose the branch's action from that group;
3. add conditions of the group one at a time, plain or inverted, then `end`
   (a condition appears at most once in a branch). A branch equal to an
   earlier one of the subtree is dropped (it could never run), and a
   branch without conditions ends the subtree (it always acts, so any
   branch after it would be dead code: a default branch stands last). With
   `ordered_conditions` (the default) they are added in the group's
   order: a branch's conditions are a set whose order means little (it
   changes only which condition is judged first), and without the rule
   every set of k conditions would be searched k! times over. A tree with
   conditions in another order still encodes if some group lists them in
   that order; otherwise `encode` refuses it like any tree outside the
   grammar.

Moves are small values (`Move(kind, index, negated)`, indices into the
subtask's pools), states are frozen (`BuildState`), so search trees can key
children by move and equal walks give equal trees. `decode` turns a
finished state into a `Node`; `encode` parses a node back into the walk
that builds it (the first group that admits each branch), which lets
fused trees found by QPSO be backed up into MCTS statistics.

Shape of the nodes written (BehaviorTree.CPP v4 semantics):

- With `reactive=True` (the default) branches are `ReactiveSequence` and
  subtrees `ReactiveFallback`: conditions are judged again on every tick
  while the action runs, and an earlier branch pre-empts a later running
  one. This is what hand-written AUV trees do (the shipped manual trees);
  with plain `Sequence`/`Fallback` a RUNNING search would never let a
  threat check run again. `reactive=False` writes the paper's plain nodes.
- A control node with a single child is not written: a branch without
  conditions is its bare action, a subtree of one branch is that branch.
  The tree means the same and every action path is one t_c shorter.
- Every port is written explicitly: the library default, or the value
  search tuned (`TunablePort`). Equal choices give byte-equal XML and
  equal cache keys.

Limits: `GrammarConfig.max_branches` and `max_conditions` are derived from
the library unless given (`derived_limits`: as many conditions as a group
holds, up to 3; one branch more than a subtask has groups, 3 to 6), so the
grammar admits the answers a library's groups describe. A library without
groups and subtasks has one implicit subtask (`Main`) for the flat grammar;
the grouped grammar refuses it with a message naming the flat algorithms.
A group without conditions gives bare-action branches (a default branch).

Leaves that search cannot instantiate are left out and reported in
`Grammar.excluded`: a required port with no default is given the middle of
its bounds when it has bounds; without bounds (e.g. `GoTo`'s waypoint) no
value is right for every scenario, so the leaf is excluded. A string port
with `choices` and no tuning makes one variant of the leaf per choice
(`JudgeTargetType[type=obstacle]`), each a separate item of the pool.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from bt_synth.errors import InputError
from bt_synth.library import FAILURE, SUCCESS, Library
from bt_synth.nodes import NodeSpec, PortSpec
from bt_synth.tree import Node

GROUP = "group"
ACTION_MOVE = "action"
CONDITION_MOVE = "condition"
END = "end"
STOP = "stop"

NO_GROUP_POOL = "library"


@dataclass(frozen=True)
class Leaf:
    """A library leaf with its choice ports fixed: one item of a pool."""

    id: str
    fixed: tuple[tuple[str, str], ...] = ()

    @property
    def key(self) -> str:
        if not self.fixed:
            return self.id
        return self.id + "[" + ",".join(f"{k}={v}" for k, v in self.fixed) + "]"


@dataclass(frozen=True)
class Pool:
    """What one branch may draw from: a pre-group, or the whole library."""

    id: str
    conditions: tuple[Leaf, ...]
    actions: tuple[Leaf, ...]


@dataclass(frozen=True)
class Move:
    """One decision: `kind` is group / action / condition / end / stop."""

    kind: str
    index: int = -1
    negated: bool = False

    def __str__(self) -> str:
        if self.kind in (END, STOP):
            return self.kind
        return f"{self.kind}:{'!' if self.negated else ''}{self.index}"


@dataclass(frozen=True)
class BranchChoice:
    pool: int
    action: int
    conditions: tuple[tuple[int, bool], ...]


@dataclass(frozen=True)
class BuildState:
    """A partial subtree: finished branches plus the branch being built."""

    subtask: str
    branches: tuple[BranchChoice, ...] = ()
    pool: int = -1
    action: int = -1
    conditions: tuple[tuple[int, bool], ...] = ()
    done: bool = False
    moves: tuple[Move, ...] = ()


@dataclass(frozen=True)
class TunablePort:
    """A port search may set: a numeric port of a leaf with both bounds and `tunable`."""

    leaf: str
    port: str
    type: str
    minimum: float
    maximum: float
    default: float
    default_text: str = ""

    @property
    def key(self) -> str:
        return f"{self.leaf}.{self.port}"

    @property
    def integer(self) -> bool:
        return self.type in ("int", "unsigned")

    def text(self, value: float) -> str:
        """The XML text of `value`, clipped to the bounds and rounded to the port's resolution.

        Integers are rounded to the nearest integer. Doubles keep enough
        decimals to resolve 1/200 of the range (and at least one), so tuned
        values read well in Groot and nearby values share a cache entry. A
        value that rounds to the default is written as the library writes
        the default, so an untuned leaf and a leaf tuned back to its
        default are the same tree.
        """
        value = min(max(float(value), self.minimum), self.maximum)
        if self.integer:
            text = str(int(round(value)))
            return self.default_text if self.default_text and int(text) == round(self.default) else text
        span = self.maximum - self.minimum
        digits = 1 if span <= 0 else max(1, math.ceil(-math.log10(span / 200.0)))
        text = f"{round(value, digits):.{digits}f}"
        if self.default_text and float(text) == round(self.default, digits):
            return self.default_text              # the library's spelling of the same value
        return text


@dataclass(frozen=True)
class GrammarConfig:
    """Limits and shape of the subtrees (see the module docstring).

    `max_branches` (branches of one subtask's subtree) and `max_conditions`
    (conditions of one branch) default to None: derived from the library
    (`derived_limits`), so that the grammar admits what the library's
    groups can say. A number given here overrides the library.
    """

    grouped: bool = True
    max_branches: int | None = None
    max_conditions: int | None = None
    reactive: bool = True
    inverters: bool = True
    ordered_conditions: bool = True

    def __post_init__(self) -> None:
        if self.max_branches is not None and self.max_branches < 1:
            raise ValueError("max_branches must be at least 1")
        if self.max_conditions is not None and self.max_conditions < 0:
            raise ValueError("max_conditions must not be negative")


MAX_DERIVED_CONDITIONS = 3
MAX_DERIVED_BRANCHES = 6
MIN_DERIVED_BRANCHES = 3


def derived_limits(library: Library, grouped: bool) -> tuple[int, int]:
    """(max_branches, max_conditions) a library's structure calls for.

    Conditions: as many as the largest group has (grouped) or the library
    has (flat), at most 3 — a branch gated by more is rare and costly to
    search. Branches: one more than the largest subtask has groups, so a
    subtree can use every group and still add a default branch, at least 3
    and at most 6.
    """
    if grouped and library.groups:
        conditions = max(len(g.conditions) for g in library.groups.values())
        branches = max((len(t.groups) for t in library.subtasks.values()), default=1) + 1
    else:
        conditions = len(library.conditions)
        branches = MIN_DERIVED_BRANCHES
    return (min(max(branches, MIN_DERIVED_BRANCHES), MAX_DERIVED_BRANCHES),
            min(conditions, MAX_DERIVED_CONDITIONS))


IMPLICIT_SUBTASK = "Main"


class Grammar:
    """Subtree grammar of one library: pools per subtask, moves, decoding and encoding."""

    def __init__(self, library: Library, *, config: GrammarConfig | None = None,
                 subtasks: Iterable[str] | None = None):
        self.library = library
        config = config or GrammarConfig()
        where = str(library.path) if library.path else "<library>"
        if config.grouped and not library.subtasks:
            raise InputError("the library declares no groups and subtasks, which pre-grouped search needs; "
                             "use an algorithm that ignores them (no-group, gp, random-flat)", where)
        derived_branches, derived_conditions = derived_limits(library, config.grouped)
        # The limits in force, never None (the config's None means "derived from the library").
        self.max_branches: int = derived_branches if config.max_branches is None else config.max_branches
        self.max_conditions: int = (derived_conditions if config.max_conditions is None
                                    else config.max_conditions)
        self.config = replace(config, max_branches=self.max_branches, max_conditions=self.max_conditions)
        self.catalogue = library.catalogue
        self.excluded: tuple[tuple[str, str], ...] = ()
        variants, excluded = self._variants()
        self.excluded = tuple(excluded)
        if subtasks is not None:
            self.subtasks: tuple[str, ...] = tuple(subtasks)
        else:
            self.subtasks = tuple(library.subtasks) or (IMPLICIT_SUBTASK,)
        self._pools: dict[str, tuple[Pool, ...]] = {}
        self.notes: list[str] = [f"leaf {leaf} is not used by search: {why}" for leaf, why in excluded]
        for subtask_id in self.subtasks:
            if subtask_id not in library.subtasks and not (subtask_id == IMPLICIT_SUBTASK and
                                                           not library.subtasks and not config.grouped):
                raise InputError(f"the library has no subtask '{subtask_id}'", where)
            if self.config.grouped:
                pools: list[Pool] = []
                for group in library.subtask_groups(subtask_id):
                    actions = tuple(v for a in group.actions for v in variants.get(a, ()))
                    conditions = tuple(v for c in group.conditions for v in variants.get(c, ()))
                    if not actions:
                        self.notes.append(f"group {group.id} of subtask {subtask_id} is not used: "
                                          "none of its actions can be instantiated")
                        continue
                    pools.append(Pool(group.id, conditions, actions))
            else:
                pools = [Pool(NO_GROUP_POOL,
                              tuple(v for s in library.conditions for v in variants.get(s.id, ())),
                              tuple(v for s in library.actions for v in variants.get(s.id, ())))]
                if not pools[0].actions:
                    pools = []
            if not pools:
                line = library.subtasks[subtask_id].line if subtask_id in library.subtasks else None
                raise InputError(f"subtask '{subtask_id}' has no group with an action search can use",
                                 where, line)
            self._pools[subtask_id] = tuple(pools)
        self._ports_of_leaf: dict[str, tuple[TunablePort, ...]] = {}
        for spec in library.conditions + library.actions:
            self._ports_of_leaf[spec.id] = tuple(_tunable(spec))
        self.guard: tuple[tuple[Leaf, bool], ...] = self._guard()

    # -- leaves ----------------------------------------------------------------

    def _variants(self) -> tuple[dict[str, tuple[Leaf, ...]], list[tuple[str, str]]]:
        variants: dict[str, tuple[Leaf, ...]] = {}
        excluded: list[tuple[str, str]] = []
        for spec in self.library.conditions + self.library.actions:
            choice_ports = [p for p in spec.ports if p.type == "string" and p.choices and not p.tunable
                            and p.direction == "input"]
            blocked = [p.name for p in spec.ports if p.required and p not in choice_ports
                       and not _has_bounds(p)]
            if blocked:
                plural = len(blocked) > 1
                excluded.append((spec.id, f"required port{'s' if plural else ''} {', '.join(blocked)} "
                                 f"{'have' if plural else 'has'} no default and no bounds"))
                continue
            combos: list[tuple[tuple[str, str], ...]] = [()]
            for port in choice_ports:
                combos = [c + ((port.name, choice),) for c in combos for choice in port.choices]
            variants[spec.id] = tuple(Leaf(spec.id, combo) for combo in combos)
        return variants, excluded

    def _guard(self) -> tuple[tuple[Leaf, bool], ...]:
        """The condition that establishes the security domain above unguarded items.

        The first safety condition of the library that guards by succeeding
        (written plain); failing that, the first that guards by failing
        (written under an Inverter). None if the library declares none.
        """
        safety = self.library.safety_conditions
        for wanted in (SUCCESS, FAILURE):
            for cid, status in safety.items():
                if status == wanted:
                    return ((Leaf(cid), wanted == FAILURE),)
        return ()

    def spec(self, leaf_id: str) -> NodeSpec:
        return self.catalogue.get(leaf_id)

    def leaf_node(self, leaf: Leaf, values: Mapping[str, str] | None = None) -> Node:
        """The node of a leaf with every port written out (tuned values override defaults)."""
        spec = self.spec(leaf.id)
        fixed = dict(leaf.fixed)
        ports: dict[str, str] = {}
        for port in spec.ports:
            if port.name in fixed:
                ports[port.name] = fixed[port.name]
            elif values is not None and port.name in values:
                ports[port.name] = values[port.name]
            elif port.default is not None:
                ports[port.name] = port.default
            else:                                   # required with bounds: the middle of the range
                assert port.minimum is not None and port.maximum is not None, \
                    f"{spec.id}.{port.name}: a required port without bounds cannot be a search leaf"
                ports[port.name] = TunablePort(spec.id, port.name, port.type, port.minimum, port.maximum,
                                               0.0).text((port.minimum + port.maximum) / 2.0)
        return Node.make(leaf.id, ports=ports)

    def tunable_ports(self, subtask: str) -> tuple[TunablePort, ...]:
        """Tunable ports of every leaf a subtree of `subtask` may contain, in pool order."""
        seen: dict[str, None] = {}
        for pool in self._pools[subtask]:
            for leaf in pool.conditions + pool.actions:
                seen.setdefault(leaf.id, None)
        return tuple(p for leaf_id in seen for p in self._ports_of_leaf[leaf_id])

    def guard_ports(self) -> tuple[TunablePort, ...]:
        return tuple(p for leaf, _ in self.guard for p in self._ports_of_leaf[leaf.id])

    def ports_of(self, leaf_id: str) -> tuple[TunablePort, ...]:
        return self._ports_of_leaf.get(leaf_id, ())

    # -- the decision process -----------------------------------------------------

    def pools(self, subtask: str) -> tuple[Pool, ...]:
        return self._pools[subtask]

    def initial_state(self, subtask: str) -> BuildState:
        return BuildState(subtask=subtask)

    def moves(self, state: BuildState) -> tuple[Move, ...]:
        """The legal moves from `state`, in a fixed order; () when it is complete."""
        if state.done:
            return ()
        pools = self._pools[state.subtask]
        if state.pool < 0:
            out = [Move(GROUP, i) for i in range(len(pools))]
            if state.branches:
                out.append(Move(STOP))
            return tuple(out)
        pool = pools[state.pool]
        if state.action < 0:
            return tuple(Move(ACTION_MOVE, i) for i in range(len(pool.actions)))
        out = []
        if len(state.conditions) < self.max_conditions:
            used = {pool.conditions[i].id for i, _ in state.conditions}      # one variant of a leaf per branch
            after = state.conditions[-1][0] if state.conditions and self.config.ordered_conditions else -1
            signs = (False, True) if self.config.inverters else (False,)
            out = [Move(CONDITION_MOVE, i, neg) for i, leaf in enumerate(pool.conditions)
                   if leaf.id not in used and i > after for neg in signs]
        out.append(Move(END))
        return tuple(out)

    def apply(self, state: BuildState, move: Move) -> BuildState:
        """The state after `move` (ValueError if the move is not legal there)."""
        if move not in self.moves(state):
            raise ValueError(f"move {move} is not legal in this state of subtask {state.subtask}")
        moves = state.moves + (move,)
        if move.kind == STOP:
            return replace(state, done=True, moves=moves)
        if move.kind == GROUP:
            return replace(state, pool=move.index, moves=moves)
        if move.kind == ACTION_MOVE:
            return replace(state, action=move.index, moves=moves)
        if move.kind == CONDITION_MOVE:
            return replace(state, conditions=state.conditions + ((move.index, move.negated),), moves=moves)
        branch = BranchChoice(state.pool, state.action, state.conditions)
        leaves = self._branch_key(state.subtask, branch)
        if any(self._branch_key(state.subtask, b) == leaves for b in state.branches):
            return BuildState(subtask=state.subtask, branches=state.branches, moves=moves)   # a repeat: dropped
        branches = state.branches + (branch,)
        return BuildState(subtask=state.subtask, branches=branches, moves=moves,
                          done=len(branches) >= self.max_branches or not branch.conditions)

    def _branch_key(self, subtask: str, branch: BranchChoice) -> tuple:
        pool = self._pools[subtask][branch.pool]
        return (pool.actions[branch.action], tuple((pool.conditions[i], neg) for i, neg in branch.conditions))

    def play(self, subtask: str, moves: Iterable[Move]) -> BuildState:
        state = self.initial_state(subtask)
        for move in moves:
            state = self.apply(state, move)
        return state

    def random_completion(self, state: BuildState, rng: np.random.Generator, *, even_ends: bool = False) -> BuildState:
        """Finish `state` with random legal moves (the MCTS simulation policy).

        Uniform over the legal moves by default. With `even_ends`, where a
        move may end something (`end` a branch's conditions, `stop` the
        subtree), ending and going on are first chosen with equal odds, then
        a move among those that go on: uniform over moves, a branch of a group
        with four conditions ends at once with odds 1 in 9, so nearly every
        random branch is as long as allowed and a subtree as wide.
        """
        while not state.done:
            legal = self.moves(state)
            if even_ends and len(legal) > 1 and legal[-1].kind in (END, STOP):
                if rng.random() < 0.5:
                    state = self.apply(state, legal[-1])
                    continue
                legal = legal[:-1]
            state = self.apply(state, legal[int(rng.integers(len(legal)))])
        return state

    def random_subtree(self, subtask: str, rng: np.random.Generator) -> BuildState:
        return self.random_completion(self.initial_state(subtask), rng)

    # -- decoding and encoding -------------------------------------------------------

    def decode(self, state: BuildState) -> Node:
        """The subtree of a complete state (ports at their defaults), named after its subtask."""
        if not state.done:
            raise ValueError("only a complete state decodes to a subtree")
        pools = self._pools[state.subtask]
        branches = []
        for choice in state.branches:
            pool = pools[choice.pool]
            children = [self._condition_node(pool.conditions[i], neg) for i, neg in choice.conditions]
            children.append(self.leaf_node(pool.actions[choice.action]))
            branches.append(self._control(self.sequence_id, children))
        root = self._control(self.fallback_id, branches)
        return Node(id=root.id, name=state.subtask, ports=root.ports, children=root.children)

    def encode(self, subtask: str, node: Node) -> tuple[Move, ...]:
        """The moves that build `node` (port values aside); ValueError if it is not in the grammar."""
        pools = self._pools[subtask]
        if node.id == self.fallback_id and node.children:
            branches = node.children
        else:
            branches = (node,)
        if len(branches) > self.max_branches:
            raise ValueError(f"{len(branches)} branches, more than the {self.max_branches} allowed")
        moves: list[Move] = []
        for branch in branches:
            if branch.id == self.sequence_id and branch.children:
                parts = branch.children
            else:
                parts = (branch,)
            *conditions, action = parts
            if len(conditions) > self.max_conditions:
                raise ValueError(f"a branch with {len(conditions)} conditions, more than the "
                                 f"{self.max_conditions} allowed")
            found = None
            for p, pool in enumerate(pools):
                a = _leaf_index(pool.actions, action)
                if a is None:
                    continue
                picked: list[tuple[int, bool]] = []
                for cond in conditions:
                    negated = cond.id == "Inverter" and len(cond.children) == 1
                    leaf_node = cond.children[0] if negated else cond
                    c = _leaf_index(pool.conditions, leaf_node)
                    if c is None or (negated and not self.config.inverters) or \
                            pool.conditions[c].id in [pool.conditions[i].id for i, _ in picked] or \
                            (self.config.ordered_conditions and picked and c <= picked[-1][0]):
                        break
                    picked.append((c, negated))
                else:
                    found = (p, a, picked)
                    break
            if found is None:
                raise ValueError(f"no group of subtask {subtask} admits the branch {branch.canonical()}")
            p, a, picked = found
            moves.append(Move(GROUP, p))
            moves.append(Move(ACTION_MOVE, a))
            moves.extend(Move(CONDITION_MOVE, c, neg) for c, neg in picked)
            moves.append(Move(END))
            if not picked and branch is not branches[-1]:
                raise ValueError(f"a branch without conditions ({branch.canonical()}) must be the last")
        if len(branches) < self.max_branches and moves[-2].kind == CONDITION_MOVE:
            moves.append(Move(STOP))
        return tuple(moves)

    @property
    def sequence_id(self) -> str:
        return "ReactiveSequence" if self.config.reactive else "Sequence"

    @property
    def fallback_id(self) -> str:
        return "ReactiveFallback" if self.config.reactive else "Fallback"

    def _condition_node(self, leaf: Leaf, negated: bool) -> Node:
        node = self.leaf_node(leaf)
        return Node.make("Inverter", node) if negated else node

    def guard_nodes(self, values: Mapping[str, Mapping[str, str]] | None = None) -> list[Node]:
        """The guard conditions (with tuned port values by leaf id, if given)."""
        out = []
        for leaf, negated in self.guard:
            node = self.leaf_node(leaf, (values or {}).get(leaf.id))
            out.append(Node.make("Inverter", node) if negated else node)
        return out

    @staticmethod
    def _control(kind: str, children: list[Node]) -> Node:
        if len(children) == 1:
            return children[0]
        return Node.make(kind, *children)


def _has_bounds(port: PortSpec) -> bool:
    return port.type in ("int", "unsigned", "double") and port.minimum is not None and port.maximum is not None


def _tunable(spec: NodeSpec) -> list[TunablePort]:
    out = []
    for port in spec.ports:
        if port.tunable and _has_bounds(port) and port.direction == "input":
            assert port.minimum is not None and port.maximum is not None     # _has_bounds
            default = float(port.default) if port.default is not None else (port.minimum + port.maximum) / 2.0
            out.append(TunablePort(spec.id, port.name, port.type, float(port.minimum), float(port.maximum),
                                   default, port.default or ""))
    return out


def _leaf_index(leaves: tuple[Leaf, ...], node: Node) -> int | None:
    """Index of the pool item `node` is an instance of (choice ports must match)."""
    ports = dict(node.ports)
    for i, leaf in enumerate(leaves):
        if leaf.id == node.id and not node.children and all(ports.get(k) == v for k, v in leaf.fixed):
            return i
    return None


__all__ = ["BranchChoice", "BuildState", "Grammar", "GrammarConfig", "Leaf", "Move",
           "Pool", "TunablePort"]
