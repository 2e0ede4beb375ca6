"""MCTS-QPSO: subtree search and subtree fusion, alternating (paper §4.3-4.4, DESIGN §7).

One round is

1. an MCTS phase (`mcts.py`): iterations of selection, expansion,
   simulation and backup over the subtask subtrees, each simulated
   subtree evaluated in the context of the incumbent (the best full design
   so far), until `mcts_per_round` evaluations have been charged;
2. a fusion phase (`qpso.py`): the top-K subtrees of every subtask are the
   candidates of a `FusionSpace`; a swarm of `particles` searches
   candidate choice, order, Sequence / Fallback fusion and port values for
   `qpso_updates` updates. One particle starts at the incumbent, half of
   the others near it (each coordinate redrawn with probability 0.3), the
   rest uniformly: the swarm refines what MCTS found and still explores;
3. feedback: the fused tree, the best the swarm found, has its reward
   backed up into the MCTS statistics of each subtree it was built from
   (along the subtree's moves, as far as the search tree reaches), so the
   next MCTS phase leans toward subtrees that fuse well; and the best
   design so far becomes the context of the next phase. Only the swarm's
   best is backed up: the other particles are trial combinations (wrong
   orders, subtasks left out), and their rewards say little about the
   subtrees in them; averaged in, they would drag every subtree's mean
   toward the swarm's exploration noise.

Rounds repeat until the evaluation budget is spent or a round charges no
evaluation at all (everything it proposed was already known: converged).

The incumbent's subtrees are always among the fusion candidates and the
incumbent is a particle, so a fusion phase can only keep or improve the
best tree.
"""

from __future__ import annotations

from bt_synth.search.budget import BudgetExhausted
from bt_synth.search.mcts import SubtreeSearch
from bt_synth.search.qpso import FusionSpace, QuantumSwarm
from bt_synth.search.session import SearchSession

REDRAW_NEAR_INCUMBENT = 0.3        # chance that a particle started near the incumbent redraws a coordinate


def mcts_phase(session: SearchSession, search: SubtreeSearch, evaluations: int | None) -> int:
    """MCTS iterations until `evaluations` are charged (None: the whole budget) or it is idle.

    Returns the evaluations charged. Idle means `idle_limit` iterations in
    a row answered from the cache.
    """
    budget = session.budget
    start = budget.used
    target = budget.limit if evaluations is None else min(budget.limit, start + evaluations)
    idle = 0
    while budget.used < target and idle < session.settings.idle_limit:
        before = budget.used
        search.iterate(session.evaluate_subtree)
        idle = idle + 1 if budget.used == before else 0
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


def fusion_phase(session: SearchSession, search: SubtreeSearch | None, space: FusionSpace, rng, *,
                 updates: int) -> int:
    """One QPSO run over `space` (incumbent as the first particle); returns evaluations charged."""
    budget = session.budget
    start = budget.used
    seeds = []
    if session.incumbent is not None:
        try:
            home = space.encode(session.incumbent)
        except ValueError:
            home = None                            # the incumbent is not expressible in this space
        if home is not None:
            seeds.append(home)
            for _ in range(session.settings.particles // 2):
                x = home.copy()
                mask = rng.random(space.dimension) < REDRAW_NEAR_INCUMBENT
                x[mask] = space.random_position(rng)[mask]
                seeds.append(x)

    best: list = []

    def objective(x):
        design = space.decode(x)
        evaluation = session.evaluate_design(design)
        if not best or evaluation.f > best[1].f:
            best[:] = [design, evaluation]
        return evaluation.f

    swarm = QuantumSwarm(space.lower, space.upper, rng, particles=session.settings.particles)
    try:
        swarm.run(objective, updates, initial=seeds)
    finally:
        if search is not None and best:
            design, evaluation = best
            for subtask, subtree in design.subtrees():
                search.back_up(subtask, subtree, evaluation)
    return budget.used - start


def run(session: SearchSession) -> None:
    """MCTS-QPSO rounds until the budget is spent or a round charges nothing."""
    settings = session.settings
    search = SubtreeSearch(session.grammar, session.stream("mcts"), exploration=settings.exploration)
    fusion_rng = session.stream("qpso")
    rounds = 0
    try:
        while not session.budget.exhausted:
            rounds += 1
            charged = mcts_phase(session, search, settings.mcts_per_round)
            candidates = fusion_candidates(session, search)
            space = FusionSpace(session.grammar, candidates)
            charged += fusion_phase(session, search, space, fusion_rng, updates=settings.qpso_updates)
            if charged == 0:
                break
    except BudgetExhausted:
        pass
    finally:
        session.stats.update(rounds=rounds, mcts_iterations=search.iterations, mcts_nodes=search.size)
