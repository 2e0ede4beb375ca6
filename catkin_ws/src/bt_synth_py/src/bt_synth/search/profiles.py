"""Case profiles: what a subtree answers on each case, and the placements of it they predict.

Defect seen (5x10 decision problems, docs/SEARCH.md "Case profiles, measured"): the
final designs of failed runs lack one rule, a one-branch subtree such as
`c1 and c3 and not c4 -> a9` that must stand between two slots. The
search met it rarely (a random completion of its subtask lands on it with
odds of 1 in 60 or less, and MCTS runs some 60 simulations a subtask), and
when the local climb could build it, it took two or three edits that are
each worth nothing where the subtree stands (its slot is shadowed), so the
climb crossed that plateau only by chance. What the subtree would be worth
at each rank was never asked.

With per-case scores and per-case reach (`Evaluation.cases`,
`Evaluation.case_reached`, reported by decision problems; the scenario
fitness reports neither, and nothing here runs for it) one evaluation of a
design says, for every item of the root Fallback that has an item after
it, on which of the cases that reached it the item answered (the next
item was not ticked) and the score of those cases. In a tick, whether a
subtree answers a case and what the case then scores depends on the
subtree and the case, not on what stands around it. So a profile per
subtree (`CaseProfiles`: answered or passed, and the score when answered,
per case; unknown where it was never reached) is learnt from every
evaluation the search makes, and fully from one evaluation with the
subtree standing first.

From the incumbent's evaluation and the profiles, the case vector of the
incumbent with subtask t's slot holding a profiled subtree R at rank k
of the order without t follows (`profiled_placements`): a case that does
not reach rank k keeps its score; one that does is R's where R answers
it; where R passes it, it keeps its score unless t's old slot answered
it: its slot is gone, so the case goes on through the items after it as
their profiles say (R standing before t's old rank), or counts as lost
(R after it). Cases a profile never saw, and cases no item answers,
count as lost too, so the prediction is a lower bound. A case reaches
the end of the incumbent (rank k past the last item) when it reached the
last item and that item's profile says it passed.

The prediction chooses what to evaluate; the designs are evaluated like
any other. Exact for an objective that scores each case in one tick
(decision problems: a test checks the predictions against evaluations);
for others it is a guess, which is why only objectives reporting per-case
reach get it.

`one_branch_subtrees` lists what a rule sweep profiles: every subtree of
one branch (every action of every group of the subtask, every set of up to
`max_conditions` of the group's conditions, each plain or negated, in the
grammar's order).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bt_synth.search.assembly import FALLBACK, SEQUENCE, Design, Slot
from bt_synth.search.budget import Evaluation
from bt_synth.search.grammar import ACTION_MOVE, CONDITION_MOVE, END, GROUP, STOP, Grammar, Move, Pool
from bt_synth.tree import Node

ProfileKey = tuple[str, str]          # (subtask, canonical subtree)

UNSEEN = -1                            # `Profile.answered`: the subtree was never ticked on this case
PASSED = 0
ANSWERED = 1


@dataclass
class Profile:
    """Per case: whether the subtree answered it (`ANSWERED`, `PASSED`, `UNSEEN`) and the case's score then."""

    subtask: str
    subtree: Node
    answered: np.ndarray               # int8
    score: np.ndarray                  # float, NaN where not answered or unseen

    @property
    def complete(self) -> bool:
        return bool((self.answered != UNSEEN).all())


def _mask(cases: frozenset[int] | None, n: int) -> np.ndarray:
    out = np.zeros(n, dtype=bool)
    if cases:
        out[np.fromiter(cases, dtype=np.int64, count=len(cases))] = True
    return out


class CaseProfiles:
    """The profiles learnt so far, by (subtask, canonical subtree) (module docstring)."""

    def __init__(self) -> None:
        self.profiles: dict[ProfileKey, Profile] = {}

    def __len__(self) -> int:
        return len(self.profiles)

    def get(self, subtask: str, subtree: Node) -> Profile | None:
        return self.profiles.get((subtask, subtree.canonical()))

    def learn(self, design: Design, evaluation: Evaluation) -> None:
        """Add what `evaluation` of `design` shows about the items standing alone with an item after them.

        Nothing is learnt from a design with tuned ports (a profile is of
        the grammar's subtree) or an evaluation without per-case scores and reach.
        """
        cases, reach = evaluation.cases, evaluation.case_reached
        if cases is None or reach is None or design.ports:
            return
        scores = np.asarray(cases, dtype=float)
        n = scores.size
        order = design.ordered()
        for k, slot in enumerate(order[:-1]):
            if k > 0 and slot.fusion == SEQUENCE:
                continue                                # a later member of a Sequence item
            after = order[k + 1]
            if after.fusion == SEQUENCE:
                continue                                # heads a Sequence item: its answers are the item's
            here = _mask(reach.get(slot.subtask), n)
            if not here.any():
                continue
            passed = here & _mask(reach.get(after.subtask), n)
            answered = here & ~passed
            profile = self._profile(slot.subtask, slot.subtree, n)
            profile.answered[passed] = PASSED
            profile.answered[answered] = ANSWERED
            profile.score[answered] = scores[answered]

    def _profile(self, subtask: str, subtree: Node, n: int) -> Profile:
        key = (subtask, subtree.canonical())
        profile = self.profiles.get(key)
        if profile is None:
            profile = Profile(subtask, subtree, np.full(n, UNSEEN, dtype=np.int8), np.full(n, np.nan))
            self.profiles[key] = profile
        return profile


def _literal_sets(pool: Pool, longest: int, signs: tuple[bool, ...]) -> list[tuple[tuple[int, bool], ...]]:
    """Every set of up to `longest` conditions of `pool` in pool order (one variant of a leaf each), with signs."""
    sets: list[tuple[tuple[int, bool], ...]] = [()]
    frontier = list(sets)
    for _ in range(longest):
        longer = []
        for chosen in frontier:
            used = {pool.conditions[i].id for i, _ in chosen}
            for c in range(chosen[-1][0] + 1 if chosen else 0, len(pool.conditions)):
                if pool.conditions[c].id not in used:
                    longer += [chosen + ((c, negated),) for negated in signs]
        sets += longer
        frontier = longer
    return sets


def one_branch_subtrees(grammar: Grammar, subtask: str) -> list[Node]:
    """Every subtree of one branch the grammar allows for `subtask` (module docstring), fewest conditions first."""
    signs = (False, True) if grammar.config.inverters else (False,)
    found: list[tuple[int, int, Node]] = []
    seen: set[str] = set()
    for p, pool in enumerate(grammar.pools(subtask)):
        sets = _literal_sets(pool, grammar.max_conditions, signs)
        for a in range(len(pool.actions)):
            for chosen in sets:
                moves = [Move(GROUP, p), Move(ACTION_MOVE, a)]
                moves += [Move(CONDITION_MOVE, c, negated) for c, negated in chosen]
                moves.append(Move(END))
                if chosen and grammar.max_branches > 1:
                    moves.append(Move(STOP))
                try:
                    node = grammar.decode(grammar.play(subtask, moves))
                except ValueError:
                    continue                            # outside the grammar's limits
                if node.canonical() not in seen:
                    seen.add(node.canonical())
                    found.append((len(chosen), len(found), node))
    return [node for _, _, node in sorted(found, key=lambda item: item[:2])]


def placed(design: Design, subtask: str, subtree: Node, rank: int) -> Design:
    """`design` with `subtask`'s slot holding `subtree` at `rank` of the order without it, as an item of its own.

    The slot it displaces from the front keeps standing alone: the first
    slot's fusion is not used, and once second a `sequence` there would
    join it to the subtree. Every placement of the search goes through
    here (the rule phase's, and MCTS's placements: `SearchSession.placed`).
    """
    order = [s for s in design.ordered() if s.subtask != subtask]
    if order and order[0].fusion == SEQUENCE:
        order[0] = replace(order[0], fusion=FALLBACK)
    order.insert(min(rank, len(order)), Slot(subtask, subtree, 0.0, FALLBACK))
    count = len(order)
    return replace(design, slots=tuple(replace(s, priority=float(count - k)) for k, s in enumerate(order)))


def _item_heads(order: list[Slot]) -> list[bool]:
    return [k == 0 or slot.fusion != SEQUENCE for k, slot in enumerate(order)]


def _walk(order: list[Slot], heads: list[bool], start: int, cases: np.ndarray, profiles: CaseProfiles) -> np.ndarray:
    """A lower bound of the score of `cases` (a mask) passed on to the items from `start` on, from their profiles.

    Each case goes through the items in order: the first whose profile
    says it answers gives the score; an item that was never seen on it,
    a Sequence item, or the end (no answer) gives 0.
    """
    out = np.zeros(cases.size)
    open_ = cases.copy()
    for k in range(start, len(order)):
        if not open_.any():
            break
        if not heads[k]:
            continue
        if k + 1 < len(order) and not heads[k + 1]:
            break                                       # a Sequence item: no profile of it
        profile = profiles.get(order[k].subtask, order[k].subtree)
        if profile is None:
            break
        answers = open_ & (profile.answered == ANSWERED)
        out[answers] = profile.score[answers]
        open_ &= profile.answered == PASSED
    return out


def profiled_placements(design: Design, evaluation: Evaluation, profiles: CaseProfiles, *,
                         ties: bool = False) -> list[tuple[float, str, Node, int]]:
    """(predicted case total, subtask, subtree, rank) of every profiled placement predicted to beat `design`.

    A placement is `design` with `subtask`'s slot holding `subtree` at
    `rank` of the order without that slot (`placed`). Predictions as in the module docstring (a
    lower bound); best first, ties in profile order, then rank order.
    With `ties`, also the placements predicted to be as good, where the
    subtree answers some case that reaches it (it changes what answers).
    """
    cases, reach = evaluation.cases, evaluation.case_reached
    if cases is None or reach is None or design.ports or not profiles.profiles:
        return []
    scores = np.asarray(cases, dtype=float)
    n = scores.size
    total = float(scores.sum())
    order = design.ordered()
    heads = _item_heads(order)
    reached = {s.subtask: _mask(reach.get(s.subtask), n) for s in order}
    nothing = np.zeros(n, dtype=bool)
    end = _end_reach(order, heads, reached, profiles, n)
    out: list[tuple[float, int, int, str, Node]] = []
    by_subtask: dict[str, list[tuple[int, Profile]]] = {}
    for index, profile in enumerate(profiles.profiles.values()):
        by_subtask.setdefault(profile.subtask, []).append((index, profile))
    for subtask, members in by_subtask.items():
        own = next((k for k, s in enumerate(order) if s.subtask == subtask), None)
        rest = [s for s in order if s.subtask != subtask]
        rest_heads = _item_heads(rest)
        if own is None:
            before = after = scores                     # nothing is taken out
        else:
            if own + 1 < len(order) and not heads[own + 1]:
                continue                                # it heads a Sequence item: taking it out changes that item
            nxt = next((j for j in range(own + 1, len(order)) if heads[j]), None)
            lost = reached[subtask] & ~(reached[order[nxt].subtask] if nxt is not None else nothing) \
                if heads[own] else reached[subtask]
            # what its old slot answered goes on to the items after it (placed before it) or is lost (after)
            before = np.where(lost, _walk(order, heads, own + 1, lost, profiles), scores) if heads[own] else \
                np.where(lost, 0.0, scores)
            after = np.where(lost, 0.0, scores)
        ranks: list[tuple[int, np.ndarray, np.ndarray]] = []
        for rank in range(len(rest) + 1):
            if own is not None and rank == own and heads[own]:
                at = reached[subtask]
            elif rank < len(rest):
                if not rest_heads[rank]:
                    continue                            # inside a Sequence item: no place of its own
                at = reached[rest[rank].subtask]
            elif end is not None:
                at = end
            else:
                continue
            if at.any():
                ranks.append((rank, at, before if own is None or rank <= own else after))
        if not ranks:
            continue
        answered = np.stack([p.answered for _, p in members])
        score = np.nan_to_num(np.stack([p.score for _, p in members]), nan=0.0)
        for rank, at, base in ranks:
            kept = np.where(answered == ANSWERED, score, np.where(answered == PASSED, base, 0.0))
            predicted = np.where(at, kept, base).sum(axis=1)
            wanted = predicted > total + 1e-9
            if ties:
                wanted |= (predicted > total - 1e-9) & ((answered == ANSWERED) & at).any(axis=1)
            for m in np.flatnonzero(wanted):
                index, profile = members[int(m)]
                out.append((float(predicted[m]), index, rank, subtask, profile.subtree))
    out.sort(key=lambda item: (-item[0], item[1], item[2]))
    return [(value, subtask, subtree, rank) for value, _, rank, subtask, subtree in out]


def _end_reach(order: list[Slot], heads: list[bool], reached: dict[str, np.ndarray], profiles: CaseProfiles,
               n: int) -> np.ndarray | None:
    """The cases no item of the design answers, when the last item's profile says so on all it reached."""
    last = max(k for k, head in enumerate(heads) if head)
    if last != len(order) - 1:
        return None                                     # the last item is a Sequence: no profile of it
    slot = order[last]
    profile = profiles.get(slot.subtask, slot.subtree)
    here = reached[slot.subtask]
    if profile is None or (profile.answered[here] == UNSEEN).any():
        return None
    return here & (profile.answered == PASSED)


__all__ = ["CaseProfiles", "Profile", "one_branch_subtrees", "placed", "profiled_placements"]
