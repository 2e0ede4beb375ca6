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
  every rank (`insertions`).

Subtree edits go through the grammar (moves replayed with `Grammar.play`),
so every neighbour is a tree of the search space; port values stay.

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

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from bt_synth.search.assembly import FALLBACK, SEQUENCE, Design, Slot
from bt_synth.search.budget import BudgetExhausted, Evaluation
from bt_synth.search.grammar import ACTION_MOVE, CONDITION_MOVE, END, GROUP, STOP, BranchChoice, Grammar, Move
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
    try:
        state = grammar.play(subtask, grammar.encode(subtask, subtree))
    except ValueError:
        return []                                           # not a subtree of this grammar: no edits
    branches = list(state.branches)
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


def neighbourhood(design: Design, grammar: Grammar, candidates: dict[str, list[Node]] | None = None, *,
                  edits: bool = True) -> list[Design]:
    """Every design one edit from `design`: order, subtree edits, insertions (module docstring)."""
    out = order_neighbours(design)
    if not edits:
        return out
    for slot in design.ordered():
        out += [design.with_subtree(slot.subtask, node) for node in subtree_edits(grammar, slot.subtask,
                                                                                     slot.subtree)]
    out += insertions(design, candidates or {})
    return out


def climb(session: SearchSession, rng: np.random.Generator, *, chunk: int, sideways_steps: int,
          candidates: dict[str, list[Node]] | None = None,
          on_better: Callable[[Design, Evaluation], None] | None = None, edits: bool = True,
          limit: int | None = None) -> int:
    """First-improvement hill climbing from the incumbent (module docstring); returns evaluations charged.

    `on_better(design, evaluation)` is called for each strictly better
    incumbent (MCTS-QPSO backs its subtrees up). The climb also ends once
    it has charged `limit` evaluations (None: no limit), so that a round
    keeps its share for MCTS and fusion. Raises BudgetExhausted when the
    budget refused a neighbour.
    """
    budget = session.budget
    start = budget.used
    plateau = 0
    while session.incumbent is not None and plateau <= sideways_steps and \
            (limit is None or budget.used - start < limit):
        here, here_f = session.incumbent, session.incumbent_f
        designs = neighbourhood(here, session.grammar, candidates, edits=edits)
        if not designs:
            break
        order = rng.permutation(len(designs))
        better = False
        for first in range(0, len(designs), chunk):
            batch = [designs[int(k)] for k in order[first:first + chunk]]
            evaluations = session.evaluate_designs(batch)
            if session.incumbent_f > here_f:
                if on_better is not None:
                    best = max((e.f, -k) for k, e in enumerate(evaluations) if e is not None)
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
    return budget.used - start
