"""Local search around the incumbent: the step MCTS-QPSO takes after each fusion phase.

MCTS proposes subtrees by random completion from its search tree and QPSO
fuses the top few; neither is good at the last small corrections a design
needs (one condition too few in one branch, two slots in the wrong order),
because a random completion rarely lands on the one subtree that differs
from the incumbent's by a single condition, and a swarm of a few particles
rarely lands on the one swap. So after each fusion phase the incumbent is
improved by first-improvement hill climbing over a neighbourhood of
designs one edit away (`neighbourhood`):

- order, omission and fusion (`order_neighbours`): every slot moved to
  every other rank, every slot left out (while two or more remain), the
  fusion of every slot but the first switched (Sequence <-> Fallback);
- subtree edits (`subtree_edits`), one grammar edit of one slot's subtree:
  a branch dropped or moved one place up, a branch's action changed to
  another of its group, one of its conditions dropped or negated, one more
  condition of its group added (plain or negated, where the grammar puts
  it), and a new one-condition branch (every condition of the branch's
  group, both signs, with the branch's action) added in front of it;
- subtasks missing from the incumbent joined with their MCTS candidates at
  every rank (`insertions`);
- port steps (`port_steps`, with `ports`): every tunable port of a leaf
  the design holds (and of the guard condition) moved up and down by a
  quarter and by a twelfth of its range, the rest of the design kept.

- revivals (`revivals`, with `revive` and an evaluation that says which
  actions ran, `Evaluation.acted`): for every shadowed branch (its
  action never ran, the action of a branch before it did), the design
  with it moved to the front of its subtree, or with the branches before
  it that ran dropped; a slot holding a branch whose action never ran
  also moved before each slot whose action ran; then the MCTS candidates
  of missing subtasks revived the same way (`revived_subtrees`, from what
  their own evaluations in MCTS ran) joined at every rank. At most
  `chunk` of them, nearest first, are evaluated once the climb has
  ended, as a batch of their own and without plateau moves.

Subtree edits go through the grammar (moves replayed with `Grammar.play`),
so every neighbour is a tree of the search space; port values stay, and
with `inherit_ports` a leaf an edit, an insertion or a revival brings into a
slot starts at the incumbent's tuned values (`SearchSession.inherited`).

Why port steps. On a scenario the income is mostly a few continuous ports
(coop_search: the search speed, the margins of the security domain), and
within the default budget of 200 evaluations a run has one or two fusion
phases, whose swarm redraws structure and ports together: the incumbent's
structure was tuned only by the particles that kept it. From nothing the
first structures run the library's defaults (`Search` at 1.5 m/s where
the hand-designed tree runs 2.0), and that is where the search ended. A
step of each port from the incumbent is what a coordinate search does;
when a step was the better move, the same step from the new incumbent
leads the first chunk of the next scan (an extrapolation), so a port far
from its best value moves on within one chunk a step instead of waiting
for its turn in a shuffled scan. The guard condition's margins matter as
much as the speed: on coop_search the library's default edge margin
(20 m) sends `Search` to cells in the margin band and out of the security
domain, where a tree without a way back stalls (coverage 0.52 against
0.79 at 15 m or less, 16 runs). Decision problems have no tunable ports:
their neighbourhood, and so their run, is unchanged.

Why revivals. A branch whose action never ran cannot change what the
tree does by any edit of its own: it is shadowed (an earlier branch, or
an earlier slot, always acts first) or its conditions never held. On
coop_search the runs that end near 0.6 of the hand-designed tree hold a
tree that runs no action at all (f from T_r and S_r alone), while the
subtree that would search was an MCTS candidate of the missing subtask,
judged at 0.6 because its first branch `Inverter(ObstacleAhead) -> Hold`
always holds the vehicles (dev seed 23). The edits that let it run (the branch first,
the branches that shadow it gone, its slot earlier, or both at once) are
a handful among the 150 or more neighbours of a shuffled scan, and the
climb of one round at a budget of 200 evaluates some 70; some need two
edits at once, and the subtree that would run may be an MCTS candidate
of a subtask the incumbent lacks. Which actions ran costs the rollouts
one boolean write a vehicle and tick (`RolloutResult.actions_run`); no
simulation is spent on finding out. Revivals come after the climb, as
one batch, so that the climb is the climb without them: tried before
each scan (or in its first chunk) they cost the scans evaluations, and a
revival that paid a little sent the first-improvement climb down a path
that ended lower, on 10 dev seeds of coop_search (docs/SEARCH.md). A
revival that only ties is no plateau move: it let nothing new run. Only
shadowed branches count: a branch whose action never ran while nothing
before it ran either is gated by its own conditions, and moving it
changes nothing (on the dev seeds, reviving every branch whose action
never ran cost more than it found: docs/SEARCH.md). Objectives that do
not report what ran (decision problems) get no revivals and the run they
had.

The neighbourhood is shuffled (the session's own random stream, so the
seed fixes the run) and evaluated `chunk` designs at a time; the first
chunk holding a better design moves the incumbent to the best of it and
the climb goes on from there. With plateau moves on (`SearchSession.
sideways`), every evaluated design as good as the incumbent and never an
incumbent before moves the incumbent as soon as it is met
(`SearchSession._keep`; in every phase, not only here): a decision list
with one wrong assignment often needs two or three changes that are each
neutral alone (make a rule more specific, then let a later rule take what
it released), and a strict climb stops on the first of them. A scan that
found nothing better still runs over the whole neighbourhood of the design
it started from; if the incumbent moved meanwhile, that scan counts as one
plateau move and the next scan starts from where it moved to. Waiting for
the end of the scan before moving was tried and was worse (docs/SEARCH.md).
A climb ends when a whole neighbourhood holds nothing better and nothing
equal and new, after `sideways_steps` plateau moves in a row, or once it
has charged its limit of evaluations.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from bt_synth.search.assembly import FALLBACK, GUARD_SCOPE, SEQUENCE, Design, Slot
from bt_synth.search.budget import BudgetExhausted, Evaluation
from bt_synth.search.grammar import (
    ACTION_MOVE,
    CONDITION_MOVE,
    END,
    GROUP,
    STOP,
    BranchChoice,
    Grammar,
    Move,
    TunablePort,
)
from bt_synth.tree import Node

if TYPE_CHECKING:                                  # the session imports this module's callers
    from bt_synth.search.session import SearchSession


def reordered(design: Design, order: list[Slot]) -> Design:
    """`design` with its slots standing in `order` (priorities renumbered, fusions kept)."""
    count = len(order)
    return replace(design, slots=tuple(replace(slot, priority=float(count - k)) for k, slot in enumerate(order)))


def order_neighbours(design: Design) -> list[Design]:
    """Designs one step from `design` in slot order, omission and fusion (subtrees and ports kept)."""
    order = design.ordered()
    out: list[Design] = []
    for k, slot in enumerate(order):
        rest = order[:k] + order[k + 1:]
        for rank in range(len(order)):
            if rank != k:
                out.append(reordered(design, rest[:rank] + [slot] + rest[rank:]))
        if len(order) > 1:
            out.append(reordered(design, rest))
        if k > 0:
            switched = replace(slot, fusion=FALLBACK if slot.fusion == SEQUENCE else SEQUENCE)
            out.append(reordered(design, order[:k] + [switched] + order[k + 1:]))
    return out


def _moves_of(branches: list[BranchChoice], grammar: Grammar) -> list[Move]:
    moves: list[Move] = []
    for branch in branches:
        moves += [Move(GROUP, branch.pool), Move(ACTION_MOVE, branch.action)]
        moves += [Move(CONDITION_MOVE, c, negated) for c, negated in branch.conditions]
        moves.append(Move(END))
    if branches and branches[-1].conditions and len(branches) < grammar.max_branches:
        moves.append(Move(STOP))
    return moves


def _with_condition(branch: BranchChoice, condition: int, negated: bool, ordered: bool) -> BranchChoice:
    conditions = branch.conditions + ((condition, negated),)
    if ordered:
        conditions = tuple(sorted(conditions))
    return replace(branch, conditions=conditions)


def subtree_edits(grammar: Grammar, subtask: str, subtree: Node) -> list[Node]:
    """Subtrees of `subtask` one edit from `subtree` (module docstring), each once, in a fixed order."""
    branches = _branches(grammar, subtask, subtree)
    if branches is None:
        return []                                           # not a subtree of this grammar: no edits
    pools = grammar.pools(subtask)
    ordered = grammar.config.ordered_conditions
    variants: list[list[BranchChoice]] = []
    for i, branch in enumerate(branches):
        pool = pools[branch.pool]
        before, after = branches[:i], branches[i + 1:]
        if len(branches) > 1:
            variants.append(before + after)
        if i > 0:
            variants.append(before[:-1] + [branch, before[-1]] + after)
        for a in range(len(pool.actions)):
            if a != branch.action:
                variants.append(before + [replace(branch, action=a)] + after)
        for j, (c, negated) in enumerate(branch.conditions):
            rest = branch.conditions[:j] + branch.conditions[j + 1:]
            variants.append(before + [replace(branch, conditions=rest)] + after)
            flipped = branch.conditions[:j] + ((c, not negated),) + branch.conditions[j + 1:]
            variants.append(before + [replace(branch, conditions=flipped)] + after)
        used = {pool.conditions[c].id for c, _ in branch.conditions}
        for c, leaf in enumerate(pool.conditions):
            for negated in (False, True) if grammar.config.inverters else (False,):
                if leaf.id not in used:
                    variants.append(before + [_with_condition(branch, c, negated, ordered)] + after)
                single = BranchChoice(branch.pool, branch.action, ((c, negated),))
                variants.append(before + [single, branch] + after)
    out: list[Node] = []
    seen = {subtree.canonical()}
    for variant in variants:
        try:
            node = grammar.decode(grammar.play(subtask, _moves_of(variant, grammar)))
        except ValueError:
            continue                                        # outside the grammar's limits
        key = node.canonical()
        if key not in seen:
            seen.add(key)
            out.append(node)
    return out


def _branch_action(grammar: Grammar, subtask: str, branch: BranchChoice) -> str:
    """The library id of the action `branch` ends in."""
    return grammar.pools(subtask)[branch.pool].actions[branch.action].id


def revived_subtrees(grammar: Grammar, subtask: str, subtree: Node, acted: frozenset[str]) -> list[Node]:
    """Subtrees in which a shadowed branch of `subtree` may run, each once.

    A branch is shadowed when its action is not in `acted` and the action
    of a branch before it is (one whose action did not run either is gated
    by its own conditions, and moving it changes nothing). For each, in
    order: the subtree with it moved first, and the subtree with the
    earlier branches whose action did run dropped (each when the grammar
    allows it and it differs from `subtree`).
    """
    branches = _branches(grammar, subtask, subtree)
    if branches is None:
        return []                                       # not a subtree of this grammar
    ran = [_branch_action(grammar, subtask, b) in acted for b in branches]
    out: list[Node] = []
    seen = {subtree.canonical()}
    for i, branch in enumerate(branches):
        if ran[i] or not any(ran[:i]):
            continue
        for variant in ([branch] + branches[:i] + branches[i + 1:],
                        [b for b, r in zip(branches[:i], ran[:i]) if not r] + branches[i:]):
            try:
                node = grammar.decode(grammar.play(subtask, _moves_of(variant, grammar)))
            except ValueError:
                continue                                # outside the grammar's limits
            if node.canonical() not in seen:
                seen.add(node.canonical())
                out.append(node)
    return out


def revivals(design: Design, grammar: Grammar, acted: frozenset[str],
             revived: dict[str, list[Node]] | None = None) -> list[Design]:
    """Designs in which an action `design` did not run may run (module docstring), nearest first, each once.

    For every slot with a branch whose action is not in `acted`: the slot
    with each of its `revived_subtrees` at its rank, then with those or its
    own subtree at every earlier rank that puts it before a slot whose
    action ran (sorted by ranks moved). Then every subtree of `revived`
    (subtrees of subtasks the design lacks whose branch was shadowed where
    MCTS tried them, revived the same way) joined at every rank, front first.
    """
    order = design.ordered()
    found: list[tuple[int, Design]] = []
    seen: set[tuple] = {_design_key(design)}

    def add(distance: int, candidate: Design) -> None:
        key = _design_key(candidate)
        if key not in seen:
            seen.add(key)
            found.append((distance, candidate))

    ran = [[_branch_action(grammar, s.subtask, b) in acted for b in _branches(grammar, s.subtask, s.subtree) or []]
           for s in order]
    acting = [any(r) for r in ran]
    for rank, slot in enumerate(order):
        if all(ran[rank]):
            continue
        revived_here = revived_subtrees(grammar, slot.subtask, slot.subtree, acted)
        rest = order[:rank] + order[rank + 1:]
        for subtree in revived_here:
            add(0, reordered(design, order[:rank] + [replace(slot, subtree=subtree)] + order[rank + 1:]))
        for to in range(rank - 1, -1, -1):
            if not any(acting[to:rank]):
                continue                                # no slot that acts stands between: nothing to pass
            for subtree in revived_here + [slot.subtree]:
                add(rank - to, reordered(design, rest[:to] + [replace(slot, subtree=subtree)] + rest[to:]))
    found.sort(key=lambda item: item[0])
    joined = [d for subtask, subtrees in (revived or {}).items() if design.slot(subtask) is None
              for subtree in subtrees
              for d in insertions(design, {subtask: [subtree]})]
    for candidate in joined:
        add(len(order) + 1, candidate)
    return [d for _, d in found]


def _branches(grammar: Grammar, subtask: str, subtree: Node) -> list[BranchChoice] | None:
    """The grammar's branches of a subtree of `subtask` (None when it is not a subtree of the grammar)."""
    try:
        return list(grammar.play(subtask, grammar.encode(subtask, subtree)).branches)
    except ValueError:
        return None


def _design_key(design: Design) -> tuple:
    """What tells two designs apart: slots in order (subtask, subtree, fusion) and port values."""
    return (tuple((s.subtask, s.subtree.canonical(), s.fusion) for s in design.ordered()),
            tuple(sorted(design.ports)))


def insertions(design: Design, candidates: dict[str, list[Node]]) -> list[Design]:
    """`design` with one missing subtask joined, each of its candidates at every rank (by Fallback)."""
    order = design.ordered()
    out = []
    for subtask, subtrees in candidates.items():
        if design.slot(subtask) is not None:
            continue
        for subtree in subtrees:
            for rank in range(len(order) + 1):
                slots = order[:rank] + [Slot(subtask, subtree, 0.0, FALLBACK)] + order[rank:]
                out.append(reordered(design, slots))
    return out


PORT_STEPS = (0.25, 1.0 / 12.0)        # port steps, as fractions of the port's range

PortMove = tuple[str, str, str, float]   # (scope, leaf, port, signed step as a fraction of the range)


def with_port(design: Design, scope: str, leaf: str, port: str, text: str) -> Design:
    """`design` with one port value set (the other values kept, in their order)."""
    ports = [p for p in design.ports if p[:3] != (scope, leaf, port)]
    return replace(design, ports=tuple(ports) + ((scope, leaf, port, text),))


def _tunable_in(design: Design, grammar: Grammar) -> list[tuple[str, TunablePort]]:
    """(scope, port) of every tunable port of a leaf the design holds, then the guard's, in a fixed order."""
    out: list[tuple[str, TunablePort]] = []
    for slot in design.ordered():
        present: dict[str, None] = {}
        for node in slot.subtree.walk():
            present.setdefault(node.id, None)
        out += [(slot.subtask, p) for leaf in present for p in grammar.ports_of(leaf)]
    out += [(GUARD_SCOPE, p) for p in grammar.guard_ports()]
    return out


def stepped(design: Design, scope: str, port: TunablePort, step: float) -> Design | None:
    """`design` with `port` of `scope` moved by `step` (a fraction of its range); None if that changes nothing."""
    held = design.port_values(scope).get(port.leaf, {}).get(port.port)
    value = float(held) if held is not None else port.default
    span = port.maximum - port.minimum
    delta = step * span
    if port.integer:
        delta = math.copysign(max(1.0, round(abs(delta))), step)
    text = port.text(value + delta)
    if text == port.text(value):
        return None                                          # at its bound, or a step below the resolution
    return with_port(design, scope, port.leaf, port.port, text)


def port_steps(design: Design, grammar: Grammar) -> list[tuple[Design, PortMove]]:
    """Every tunable port of the design stepped up and down by each of `PORT_STEPS`, with the move made."""
    out: list[tuple[Design, PortMove]] = []
    for scope, port in _tunable_in(design, grammar):
        for size in PORT_STEPS:
            for step in (size, -size):
                moved = stepped(design, scope, port, step)
                if moved is not None:
                    out.append((moved, (scope, port.leaf, port.port, step)))
    return out


def neighbourhood(design: Design, grammar: Grammar, candidates: dict[str, list[Node]] | None = None, *,
                  edits: bool = True, ports: bool = False) -> list[Design]:
    """Every design one edit from `design`: order, subtree edits, insertions, port steps (module docstring)."""
    return _neighbourhood(design, grammar, candidates, edits=edits, ports=ports)[0]


def _neighbourhood(design: Design, grammar: Grammar, candidates: dict[str, list[Node]] | None, *,
                   edits: bool, ports: bool) -> tuple[list[Design], list[PortMove | None]]:
    """`neighbourhood`, and for each design the port move that made it (None: another edit)."""
    out = order_neighbours(design)
    if edits:
        for slot in design.ordered():
            out += [design.with_subtree(slot.subtask, node) for node in subtree_edits(grammar, slot.subtask,
                                                                                         slot.subtree)]
        out += insertions(design, candidates or {})
    moves: list[PortMove | None] = [None] * len(out)
    if ports:
        for moved, move in port_steps(design, grammar):
            out.append(moved)
            moves.append(move)
    return out, moves


def _repeated(design: Design, grammar: Grammar, move: PortMove) -> Design | None:
    """`design` with the port `move` made once more (None when the port is gone or at its bound)."""
    scope, leaf, name, step = move
    for held_scope, port in _tunable_in(design, grammar):
        if (held_scope, port.leaf, port.port) == (scope, leaf, name):
            return stepped(design, scope, port, step)
    return None


def _revived_better(session: SearchSession, lead: list[Design], here_f: float,
                    on_better: Callable[[Design, Evaluation], None] | None) -> bool:
    """Evaluate revivals as one batch without plateau moves; True when one beat `here_f` (it is the incumbent).

    A revival only as good as the incumbent let nothing new pay: taking it
    sideways would spend a plateau step on a twin of the incumbent.
    """
    sideways, session.sideways = session.sideways, False
    try:
        evaluations = session.evaluate_designs([session.inherited(d) for d in lead])
    finally:
        session.sideways = sideways
    if session.incumbent_f > here_f:
        best = max((e.f, -k) for k, e in enumerate(evaluations) if e is not None)
        chosen = evaluations[-best[1]]
        assert chosen is not None                          # best is one of the answered designs
        if on_better is not None:
            on_better(lead[-best[1]], chosen)
    if any(e is None for e in evaluations):
        raise BudgetExhausted(f"the budget of {session.budget.limit} evaluations is spent")
    return session.incumbent_f > here_f


def climb(session: SearchSession, rng: np.random.Generator, *, chunk: int, sideways_steps: int,
          candidates: dict[str, list[Node]] | None = None,
          on_better: Callable[[Design, Evaluation], None] | None = None, edits: bool = True,
          ports: bool = False, revive: bool = False, revived: dict[str, list[Node]] | None = None,
          limit: int | None = None) -> int:
    """First-improvement hill climbing from the incumbent (module docstring); returns evaluations charged.

    `on_better(design, evaluation)` is called for each strictly better
    incumbent (MCTS-QPSO backs its subtrees up). The climb ends once it
    has charged `limit` evaluations (None: no limit), so that a round
    keeps its share for MCTS and fusion. Then, with `revive` and an
    incumbent whose evaluation says which actions ran, up to `chunk`
    revivals (`revivals`: of its shadowed branches, then the `revived`
    subtrees of missing subtasks joined) are evaluated as one batch; a
    better one is the incumbent the round goes on with. Raises
    BudgetExhausted when the budget refused a neighbour.
    """
    budget = session.budget
    start = budget.used
    plateau = 0
    repeat: PortMove | None = None                 # the port move that made the incumbent, to be tried again
    while session.incumbent is not None and plateau <= sideways_steps and \
            (limit is None or budget.used - start < limit):
        here, here_f = session.incumbent, session.incumbent_f
        designs, moves = _neighbourhood(here, session.grammar, candidates, edits=edits, ports=ports)
        if not designs:
            break
        order = [int(k) for k in rng.permutation(len(designs))]
        again = _repeated(here, session.grammar, repeat) if repeat is not None else None
        if again is not None:
            designs.append(again)
            moves.append(repeat)
            order.insert(0, len(designs) - 1)      # the extrapolation first
        repeat = None
        better = False
        for first in range(0, len(designs), chunk):
            picked = order[first:first + chunk]
            batch = [session.inherited(designs[k], here) for k in picked]
            evaluations = session.evaluate_designs(batch)
            if session.incumbent_f > here_f:
                best = max((e.f, -k) for k, e in enumerate(evaluations) if e is not None)
                repeat = moves[picked[-best[1]]]
                if on_better is not None:
                    chosen = evaluations[-best[1]]
                    assert chosen is not None                  # best is one of the answered designs
                    on_better(batch[-best[1]], chosen)
                better = True
            if any(e is None for e in evaluations):
                raise BudgetExhausted(f"the budget of {budget.limit} evaluations is spent")
            if better or (limit is not None and budget.used - start >= limit):
                break
        if better:
            plateau = 0
        elif session.incumbent is not here:
            plateau += 1                       # nothing better around, but the incumbent moved sideways
        else:
            break                              # a local optimum, and no equal design new to the walk
    evaluation = session.incumbent_evaluation
    if revive and edits and session.incumbent is not None and evaluation is not None and evaluation.acted is not None:
        lead = revivals(session.incumbent, session.grammar, evaluation.acted, revived)[:chunk]
        if lead:
            _revived_better(session, lead, session.incumbent_f, on_better)
    return budget.used - start
