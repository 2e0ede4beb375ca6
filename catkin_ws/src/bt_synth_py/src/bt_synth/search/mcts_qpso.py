"""MCTS-QPSO: subtree search and subtree fusion, alternating (paper §4.3-4.4).

One round is the paper's method:

1. an MCTS phase (`mcts.py`): simulations of selection, expansion,
   simulation and backup over the subtask subtrees, each simulated
   subtree evaluated in the context of the incumbent (the best full design
   so far), until `mcts_per_round` evaluations have been charged;
2. a fusion phase (`qpso.py`): the top-K subtrees of every subtask are the
   candidates of a `FusionSpace`; a swarm searches candidate choice,
   order, Sequence / Fallback fusion and port values for `qpso_updates`
   generations. One particle starts at the incumbent, half of the others
   near it (each coordinate redrawn with probability 0.3), the rest
   uniformly: the swarm refines what MCTS found and still explores;
3. feedback: the fused tree, the best the swarm found, has its reward
   backed up into the MCTS statistics of each subtree it was built from
   (along the subtree's moves, as far as the search tree reaches), so the
   next MCTS phase leans toward subtrees that fuse well; and the best
   design so far becomes the context of the next phase. Only the swarm's
   best is backed up: the other particles are trial combinations, and
   their rewards say little about the subtrees in them.

Improvements on top of the paper (each a fix of a defect seen on decision
problems with known optima, `decision.py`; docs/SEARCH.md has the figures):

- Credit only where a subtree ran. Evaluators may say which named nodes a
  tick reached (`Evaluation.reached`); a subtree whose slot no placement
  ticked (shadowed by an earlier slot that always acts) is tried once more
  in first place, and if it still did not run its simulation backs up a
  neutral visit (no credit, no blame). The feedback of step 3 skips slots
  that did not run.
- Placement of a subtask new to the context: first only if its subtree
  declines (every branch gated) and is safe alone, and also just before
  the first slot that always acts; the better of the two is its answer
  (`SearchSession.placements`).
- Deterministic evaluations: a complete subtree simulated once is never
  selected again (`mcts.py`, exhausted nodes), and the UCT value is the
  mean rescaled to the range of rewards seen in that subtask, so that
  exploitation still means something when all rewards lie close together.
- A local climb after each fusion (`local.py`, `local_phase`):
  first-improvement hill climbing over the incumbent's slot order,
  omissions and fusions, one-edit changes of its subtrees and the MCTS
  candidates of missing subtasks, at most `local_per_round` evaluations a
  round, because a swarm of a few particles rarely lands on the one swap
  that is still wrong and a random completion rarely on the subtree one
  condition away. With `local_ports` the climb also steps each tunable
  port of the incumbent (a coordinate search on the ports of the structure
  in hand; the swarm tunes ports only together with structure). With
  `local_revivals` and an objective that says which actions ran
  (`Evaluation.acted`), the designs that let a shadowed branch run are
  tried once the climb has ended (`local.revivals`), and so are the MCTS
  candidates of missing subtasks revived where their own evaluations did
  not run an action of theirs (`revived_candidates`).
- Tuned ports carried to new structures (`inherit_ports`): a subtree
  evaluated in the incumbent's context (an MCTS simulation, a neighbour
  or revival of the climb, a candidate in the fusion's incumbent particle)
  whose leaf the incumbent's slot does not hold starts that leaf's ports at
  the incumbent's tuned values of the same leaf id, or of a port declaring
  the same quantity (`SearchSession.inherited`), instead of the library's
  defaults: a structure found after the climb tuned another is otherwise
  judged, and handed back, untuned.
- Plateau moves (`sideways`): a design as good as the incumbent and never
  an incumbent before becomes the incumbent (`SearchSession._keep`), so
  changes that are each neutral alone can follow one another; a tie that
  did exactly what the incumbent did on every run (the scenario
  objective's behaviour) is its twin and no plateau move.
- Front placements: a subtree that declines and is safe alone is also
  tried in front of every slot (`SearchSession.placements`); with
  per-case scores and reach (`Evaluation.case_reached`) also at the rank
  between slots that this evaluation in front predicts to be best
  (`predicted_placements`, `SearchSession.predicted_rank`). A placement
  is an item of its own: a first slot whose stored fusion is `sequence`
  is not fused to a subtree placed before it (`profiles.placed`).
- Balanced subtasks: MCTS's root takes the least visited subtask, not the
  best by Eq. 1, whose means mostly measure the context and starved the
  subtasks whose right subtree was still missing (`mcts.py`).
- Per-case credit (`archive_climb`, 64 evaluations a round): objectives
  that score a tree on several cases (a decision problem on each truth
  assignment, `Evaluation.cases`) feed a case
  archive of the designs no other is as good as on every case
  (`SearchSession.archive`); after the climb from the incumbent, a second
  climb starts from an archived design chosen by lexicase selection
  (`archive_phase`), so a design that holds a partial answer (right on
  cases the incumbent misses, wrong on others, no better in total) is
  climbed from instead of forgotten. Without per-case scores the archive
  stays empty and the run is unchanged.
- Case profiles (`rule_sweep`, 256 evaluations a round; `profiles.py`,
  `rule_phase`): with per-case scores and reach every evaluation says on
  which cases each item of the root answered and how they scored, so a
  profile per subtree is learnt from every evaluation, and the score of
  the incumbent with any profiled subtree at any rank is predicted
  without evaluating it. Each round evaluates the placements predicted to
  beat the incumbent, profiles the next one-branch subtrees of every
  subtask (each standing first once), and takes predicted ties that
  change what answers some case as plateau moves; a rule that must stand
  between two slots, two neutral edits away from what its slot holds, is
  found by its prediction instead of by chance. Without per-case reach
  (the scenario fitness) the phase charges nothing.
- The whole budget is used: a phase that only meets known trees ends
  early, but the run goes on; after `restart_after` rounds without a
  better incumbent the MCTS statistics start afresh (a new tree, its own
  random stream) and, with `fresh_restarts`, so does the context (the
  best design so far is kept). The run stops before the budget only when
  `stale_rounds` rounds in a row charge nothing at all (the space is
  spent). Swarms have two particles per slot when that is more than
  `particles`.
- Batches: MCTS simulations are asked `batch` at a time (pending visits
  spread a batch over the tree), QPSO generations are synchronous and
  evaluated as one batch, local-climb neighbours 16 at a time; the budget hands a
  batch to a batching evaluator in one call. The same seed gives the same
  run whatever the evaluator does with a batch.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from bt_synth.search import local, profiles
from bt_synth.search.assembly import Design
from bt_synth.search.budget import BudgetExhausted, Evaluation
from bt_synth.search.mcts import SubtreeSearch
from bt_synth.search.qpso import FusionSpace, QuantumSwarm
from bt_synth.search.session import SearchSession
from bt_synth.tree import Node

REDRAW_NEAR_INCUMBENT = 0.3        # chance that a particle started near the incumbent redraws a coordinate


def mcts_phase(session: SearchSession, search: SubtreeSearch, evaluations: int | None) -> int:
    """MCTS simulations, `batch` at a time, until `evaluations` are charged (None: the whole budget).

    Returns the evaluations charged. The phase also ends when `idle_limit`
    simulations in a row were answered from the cache (nothing new to
    learn in this context); it raises BudgetExhausted once the budget
    refused a simulation, after backing up every one that was evaluated.
    """
    budget = session.budget
    start = budget.used
    target = budget.limit if evaluations is None else min(budget.limit, start + evaluations)
    idle = 0
    while budget.used < target and idle < session.settings.idle_limit:
        before = budget.used
        count = max(1, min(session.settings.batch, target - budget.used))
        simulations = search.ask(count, baseline=session.incumbent_reward if session.settings.advantage else 0.0)
        if not simulations:
            break                                        # every subtree of the search tree is known
        answers = session.evaluate_subtrees([(sim.subtask, sim.subtree) for sim in simulations])
        for simulation, evaluation in zip(simulations, answers):
            if evaluation is None:
                search.cancel(simulation)
            else:
                search.tell(simulation, evaluation)
        if any(evaluation is None for evaluation in answers):
            raise BudgetExhausted(f"the budget of {budget.limit} evaluations is spent")
        idle = idle + count if budget.used == before else 0
    return budget.used - start


def fusion_candidates(session: SearchSession, search: SubtreeSearch) -> dict:
    """The top-K subtrees of each subtask, with the incumbent's subtrees always included."""
    k = session.settings.top_k
    candidates = {s: [c.subtree for c in search.top(s, k)] for s in search.subtasks}
    if session.incumbent is not None:
        for subtask, subtree in session.incumbent.subtrees():
            options = candidates.setdefault(subtask, [])
            if subtree.canonical() not in {c.canonical() for c in options}:
                options.insert(0, subtree)
    return {s: c for s, c in candidates.items() if c}


def swarm_size(session: SearchSession, space: FusionSpace) -> int:
    """Particles of a fusion phase: `particles`, or two per slot when the space has more slots."""
    return max(session.settings.particles, 2 * len(space.slots))


def fusion_phase(session: SearchSession, search: SubtreeSearch | None, space: FusionSpace,
                 rng: np.random.Generator, *,
                 updates: int, particles: int | None = None) -> int:
    """One QPSO run over `space` (incumbent as the first particle); returns evaluations charged.

    Each generation is evaluated as one batch. Raises BudgetExhausted when
    the budget refused a particle, after backing up the swarm's best.
    """
    budget = session.budget
    if budget.exhausted:                           # an MCTS phase may end exactly at the end of the budget
        raise BudgetExhausted(f"the budget of {budget.limit} evaluations is spent")
    start = budget.used
    baseline = session.incumbent_reward if session.settings.advantage else 0.0
    particles = swarm_size(session, space) if particles is None else particles
    seeds: list[np.ndarray] = []
    if session.incumbent is not None:
        try:
            home = space.encode(session.incumbent, session.inherited_text)
        except ValueError:
            home = None                            # the incumbent is not expressible in this space
        if home is not None:
            seeds.append(home)
            for _ in range(particles // 2):
                x = home.copy()
                mask = rng.random(space.dimension) < REDRAW_NEAR_INCUMBENT
                x[mask] = space.random_position(rng)[mask]
                seeds.append(x)

    best: list = []                                # [design, evaluation] of the swarm's best so far
    refused: list[Design] = []

    def many(positions: list[np.ndarray]) -> list[float | None]:
        designs = [space.decode(x) for x in positions]
        evaluations = session.evaluate_designs(designs)
        for design, evaluation in zip(designs, evaluations):
            if evaluation is None:
                refused.append(design)
            elif not best or evaluation.f > best[1].f:
                best[:] = [design, evaluation]
        return [None if e is None else e.f for e in evaluations]

    swarm = QuantumSwarm(space.lower, space.upper, rng, particles=particles)
    try:
        swarm.run(None, updates, initial=seeds, many=many)
    finally:
        if search is not None and best:
            design, evaluation = best
            for subtask, subtree in design.subtrees():
                search.back_up(subtask, subtree, evaluation, baseline)
    if refused:
        raise BudgetExhausted(f"the budget of {budget.limit} evaluations is spent")
    return budget.used - start


def revived_candidates(session: SearchSession, search: SubtreeSearch) -> dict[str, list[Node]]:
    """For each subtask the incumbent lacks: its top-K subtrees revived where an action of theirs never ran.

    What ran is what the subtree's evaluations in MCTS ran (`Candidate.acted`);
    `local.revived_subtrees` moves such a branch first or drops the branches
    that shadowed it. Empty when the objective does not say which actions ran.
    """
    held = session.incumbent
    out: dict[str, list[Node]] = {}
    for subtask in search.subtasks:
        if held is not None and held.slot(subtask) is not None:
            continue
        subtrees: dict[str, Node] = {}
        for candidate in search.top(subtask, session.settings.top_k):
            if candidate.acted is not None:
                for node in local.revived_subtrees(session.grammar, subtask, candidate.subtree, candidate.acted):
                    subtrees.setdefault(node.canonical(), node)
        if subtrees:
            out[subtask] = list(subtrees.values())
    return out


def _climber(session: SearchSession, search: SubtreeSearch | None):
    """A local climb as this round sets it up: `climb(rng, limit)` returns evaluations charged.

    What it needs is fixed when it is made: the MCTS candidates of missing
    subtasks, and the back-up of each strictly better design against the
    reward of the incumbent of that moment.
    """
    settings = session.settings
    candidates = fusion_candidates(session, search) if search is not None else {}
    revived = revived_candidates(session, search) if search is not None and settings.local_revivals else {}
    baseline = session.incumbent_reward if settings.advantage else 0.0

    def better(design: Design, evaluation: Evaluation) -> None:
        if search is not None:
            for subtask, subtree in design.subtrees():
                search.back_up(subtask, subtree, evaluation, baseline)

    def climb(rng: np.random.Generator, limit: int) -> int:
        return local.climb(session, rng, chunk=settings.local_chunk, sideways_steps=settings.sideways_steps,
                           candidates=candidates, on_better=better, edits=settings.local_edits,
                           ports=settings.local_ports, revive=settings.local_revivals, revived=revived,
                           limit=limit)

    return climb


def local_phase(session: SearchSession, search: SubtreeSearch | None, rng: np.random.Generator) -> int:
    """The local climb after a fusion phase (`local.climb`); returns evaluations charged.

    Missing subtasks may join with their MCTS candidates; each strictly
    better incumbent's result is backed up like a fused tree's.
    """
    return _climber(session, search)(rng, session.settings.local_per_round)


def archive_phase(session: SearchSession, search: SubtreeSearch | None, rng: np.random.Generator) -> int:
    """A local climb from a design of the case archive (`archive_climb` evaluations); returns evaluations charged.

    The start is chosen by lexicase selection among the archived designs
    whose case vector differs from the incumbent's (`SearchSession.lexicase`),
    so it is a design right on some case the incumbent is not. The climb
    from it runs like the one from the incumbent (`local_phase`); if it
    ends no higher than the incumbent it started beside, the incumbent is
    put back. Nothing happens without an incumbent or another archived design.
    """
    settings = session.settings
    held, held_evaluation = session.incumbent, session.incumbent_evaluation
    if held is None or held_evaluation is None:
        return 0
    pick = session.lexicase(exclude=held_evaluation.cases)
    if pick is None:
        return 0
    climb = _climber(session, search)       # set up beside the incumbent, before the archived design is adopted
    session.adopt(*pick)
    try:
        return climb(rng, settings.archive_climb)
    finally:
        if session.incumbent_f <= held_evaluation.f:
            session.adopt(held, held_evaluation)


class RuleSweep:
    """The one-branch subtrees still to be profiled, every subtask in turn, fewest conditions first (`rule_phase`).

    Listed on the first `take`, not before: on a flat grammar the list runs to hundreds of thousands of
    subtrees (No-Group on the coop_search library: about 300 000, half a minute of CPU), and a search whose
    objective reports no per-case reach never asks for it.
    """

    def __init__(self, session: SearchSession):
        self._grammar = session.grammar
        self._pending: list[tuple[str, Node]] | None = None

    def _listed(self) -> list[tuple[str, Node]]:
        if self._pending is None:
            subtasks = self._grammar.subtasks
            queues = [profiles.one_branch_subtrees(self._grammar, s) for s in subtasks]
            pending: list[tuple[str, Node]] = []
            for k in range(max((len(q) for q in queues), default=0)):
                pending += [(s, q[k]) for s, q in zip(subtasks, queues) if k < len(q)]
            pending.reverse()                            # popped from the end: the first subtask's first
            self._pending = pending
        return self._pending

    def take(self, session: SearchSession, count: int) -> list[tuple[str, Node]]:
        """Up to `count` subtrees whose profile is not complete yet."""
        known = session.profiles
        pending = self._listed()
        out: list[tuple[str, Node]] = []
        while pending and len(out) < count:
            subtask, subtree = pending.pop()
            profile = known.get(subtask, subtree) if known is not None else None
            if profile is None or not profile.complete:
                out.append((subtask, subtree))
        return out


def _new_placements(session: SearchSession, room: int, *, ties: bool) -> list[Design]:
    """Up to `room` placements the profiles predict for the incumbent (`profiles.profiled_placements`), never
    evaluated before, best first."""
    held, evaluation, known = session.incumbent, session.incumbent_evaluation, session.profiles
    assert held is not None and evaluation is not None and known is not None
    out: list[Design] = []
    seen: set[str] = set()
    for _, subtask, subtree, rank in profiles.profiled_placements(held, evaluation, known, ties=ties):
        design = profiles.placed(held, subtask, subtree, rank)
        tree = session.assembler.tree(design)
        key = tree.canonical()
        if key in seen or session.budget.known(tree) is not None:
            continue
        seen.add(key)
        out.append(design)
        if len(out) >= room:
            break
    return out


def rule_phase(session: SearchSession, search: SubtreeSearch | None, sweep: RuleSweep) -> int:
    """Placements predicted by case profiles, and profiling of one-branch subtrees; returns evaluations charged.

    Only with an incumbent whose evaluation reports per-case scores and
    reach (`profiles`: decision problems; the scenario fitness does not,
    and the phase charges nothing there). At most `rule_sweep`
    evaluations a round, `local_chunk` at a time, each batch the first
    of: the placements the profiles predict to beat the incumbent (best
    first, never evaluated before); the next one-branch subtrees of the
    sweep, each standing first in the incumbent (their profile is then
    complete), without plateau moves (they are probes, not steps); the
    placements predicted to be as good that change what answers some
    case, as plateau moves (a rule made more specific, which releases
    cases a rule still missing will take). A strictly better incumbent is
    backed up into the MCTS statistics like the climb's.
    """
    settings = session.settings
    budget = session.budget
    start = budget.used
    baseline = session.incumbent_reward if settings.advantage else 0.0

    def reports_cases() -> bool:
        held = session.incumbent_evaluation
        return session.profiles is not None and session.incumbent is not None and held is not None and \
            held.cases is not None and held.case_reached is not None

    while reports_cases() and budget.used - start < settings.rule_sweep:
        room = min(settings.local_chunk, settings.rule_sweep - (budget.used - start))
        held = session.incumbent
        assert held is not None
        batch = _new_placements(session, room, ties=False)
        probing = not batch
        if probing:
            batch = [profiles.placed(held, subtask, subtree, 0) for subtask, subtree in sweep.take(session, room)]
        if not batch:
            batch, probing = _new_placements(session, room, ties=True), False
        if not batch:
            break                                       # every one-branch subtree profiled, nothing new predicted
        before = session.incumbent_f
        sideways, session.sideways = session.sideways, session.sideways and not probing
        try:
            evaluations = session.evaluate_designs(batch)
        finally:
            session.sideways = sideways
        if session.incumbent_f > before and search is not None:
            best = max((e.f, -k) for k, e in enumerate(evaluations) if e is not None)
            chosen = evaluations[-best[1]]
            assert chosen is not None                   # best is one of the answered designs
            for subtask, subtree in batch[-best[1]].subtrees():
                search.back_up(subtask, subtree, chosen, baseline)
        if any(e is None for e in evaluations):
            raise BudgetExhausted(f"the budget of {budget.limit} evaluations is spent")
    return budget.used - start


def run(session: SearchSession) -> None:
    """MCTS-QPSO rounds until the budget is spent (see the module docstring for restarts and the stop)."""
    settings = session.settings
    session.sideways = settings.sideways              # plateau moves are MCTS-QPSO's (and No-Group's)
    session.archiving = settings.archive_climb > 0
    if settings.rule_sweep:
        session.profiles = profiles.CaseProfiles()
    sweep = RuleSweep(session) if settings.rule_sweep else None
    restarts = 0
    search = SubtreeSearch(session.grammar, session.stream("mcts"), exploration=settings.exploration,
                           best_weight=settings.best_weight, balanced=settings.balanced_subtasks,
                           even_ends=settings.even_ends)
    fusion_rng = session.stream("qpso")
    local_rng = session.stream("local")
    rounds = 0
    iterations = 0
    phases = {"mcts": [0, 0], "fusion": [0, 0], "local": [0, 0]}     # evaluations, improvements of the best
    if settings.archive_climb:
        phases["archive"] = [0, 0]
    if settings.rule_sweep:
        phases["rules"] = [0, 0]

    def phase(name: str, work: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        used, best = session.budget.used, session.best_f
        try:
            return work(*args, **kwargs)
        finally:
            phases[name][0] += session.budget.used - used
            phases[name][1] += int(session.best_f > best)

    stale = flat = 0
    try:
        while not session.budget.exhausted:
            rounds += 1
            before = session.incumbent_f
            charged = phase("mcts", mcts_phase, session, search, settings.mcts_per_round)
            candidates = fusion_candidates(session, search)
            space = FusionSpace(session.grammar, candidates)
            charged += phase("fusion", fusion_phase, session, search, space, fusion_rng,
                             updates=settings.qpso_updates)
            if settings.local_search:
                charged += phase("local", local_phase, session, search, local_rng)
            if sweep is not None:
                charged += phase("rules", rule_phase, session, search, sweep)
            if settings.archive_climb:
                charged += phase("archive", archive_phase, session, search, local_rng)
            stale = stale + 1 if charged == 0 else 0
            if stale >= settings.stale_rounds:
                break                                       # nothing new even after restarts: spent
            flat = 0 if session.incumbent_f > before else flat + 1
            if flat >= settings.restart_after:
                restarts += 1
                iterations += search.iterations
                search = SubtreeSearch(session.grammar, session.stream(f"mcts-restart-{restarts}"),
                                       exploration=settings.exploration, best_weight=settings.best_weight,
                                       balanced=settings.balanced_subtasks, even_ends=settings.even_ends)
                if settings.fresh_restarts:
                    session.restart()
                flat = 0
    except BudgetExhausted:
        pass
    finally:
        session.stats.update(rounds=rounds, restarts=restarts, mcts_iterations=iterations + search.iterations,
                             mcts_nodes=search.size,
                             phases={k: {"evaluations": v[0], "improved": v[1]} for k, v in phases.items()
                                     if k != "rules" or v[0]})          # objectives without per-case reach: none
