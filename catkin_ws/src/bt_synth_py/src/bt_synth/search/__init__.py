"""Automatic design of behavior trees: MCTS-QPSO and the baselines it is compared with.

The modules, one concept each:

- `grammar`: the subtree grammar over a library's pre-groups, as moves.
- `assembly`: designs (slots, order, fusion, ports) and the root scaffold
  that makes every designed tree statically safe.
- `budget`: the evaluation budget, cache and convergence record.
- `mcts`: subtree search (paper Alg. 4, Eq. 1).
- `qpso`: subtree fusion (paper Eq. 8-11).
- `mcts_qpso`: the two alternating, with feedback.
- `baselines`: MCTS only, QPSO only, No-Group, genetic programming, random.
- `session`: one run's settings, seeds, budget, incumbent and result.
- `synthetic`: a rollout-free objective for tests and benchmarks.

`synthesize(library, evaluator, algorithm=..., budget=..., seed=...)` runs
one of `ALGORITHMS` and returns a `SearchResult`; the same arguments give
the same tree. `on_record` is called after every charged evaluation (a
progress bar), `target_income` ends the run once the best income reaches
it. A KeyboardInterrupt during the run (Ctrl-C, or SIGTERM turned into
one) comes out as `SearchInterrupted` carrying the best result so far, or
as the KeyboardInterrupt itself when no tree was evaluated yet.

`start` trees (a hand-designed tree, a tree of an earlier search) are
read back into designs of the search space (`Assembler.design_of`) and
evaluated first, through the budget, before the algorithm runs: the best
of them is the first incumbent, the context MCTS learns in and the
particle a fusion starts from, so the search improves a known-good design
instead of starting from nothing; the first safe start tree is also kept in
the validated shortlist (`EvaluationBudget.pin`), so a run whose better
trees all prove unsafe on the validation runs hands back the start tree.
A start tree the space cannot express is skipped with a note in the result.

With an evaluator that can validate (the scenario objective) the run keeps
a reserve of its budget to re-score its best few trees on other seeded
runs at the end and hands back the best of them there
(`SearchSession.validate`, `SearchSettings.validation_runs`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from bt_synth.library import Library
from bt_synth.search import baselines, mcts_qpso
from bt_synth.search.budget import BudgetExhausted, Evaluation, EvaluationBudget, RecordPoint, TreeEvaluator
from bt_synth.search.session import SearchResult, SearchSession, SearchSettings
from bt_synth.tree import BehaviorTree

# name -> (run function, pre-grouping on?)
ALGORITHMS = {
    "mcts-qpso": (mcts_qpso.run, True),
    "mcts": (baselines.run_mcts, True),
    "qpso": (baselines.run_qpso, True),
    "no-group": (mcts_qpso.run, False),
    "gp": (baselines.run_gp, False),
    "random": (baselines.run_random, True),
    "random-flat": (baselines.run_random, False),
}


class SearchInterrupted(Exception):
    """The run was interrupted; `result` is the best found so far (`result.stop == "interrupted"`)."""

    def __init__(self, result: SearchResult):
        super().__init__(f"interrupted after {result.evaluations} evaluations")
        self.result = result


def synthesize(library: Library, evaluator: TreeEvaluator, *, algorithm: str = "mcts-qpso", budget: int,
               seed: int, settings: SearchSettings | None = None,
               on_record: Callable[[RecordPoint], None] | None = None,
               target_income: float | None = None, start: Sequence[BehaviorTree] = ()) -> SearchResult:
    """Run one algorithm with an evaluation budget; see `SearchResult` for what comes back."""
    try:
        run, grouped = ALGORITHMS[algorithm]
    except KeyError:
        raise ValueError(f"unknown algorithm '{algorithm}'; choose one of {', '.join(ALGORITHMS)}") from None
    session = SearchSession(library, evaluator, budget=budget, seed=seed, settings=settings, grouped=grouped,
                            on_record=on_record, target_income=target_income)
    try:
        begin(session, start)
        run(session)
        session.validate()
    except KeyboardInterrupt:
        if session.budget.best_tree is None:
            raise
        raise SearchInterrupted(session.result(algorithm, interrupted=True)) from None
    return session.result(algorithm)


def begin(session: SearchSession, start: Sequence[BehaviorTree]) -> None:
    """Evaluate the start trees that are designs of the session's space (module docstring)."""
    pinned = False
    for k, tree in enumerate(start):
        design = session.assembler.design_of(tree)
        if design is None:
            session.warnings.append(f"start tree {k + 1} is not a design of this library's search space "
                                    "(grammar and scaffold); the search did not start from it")
            continue
        try:
            evaluation = session.evaluate_design(design)
        except BudgetExhausted:
            return
        if not pinned and evaluation.safe:
            session.budget.pin(session.assembler.tree(design))
            pinned = True


__all__ = ["ALGORITHMS", "BudgetExhausted", "Evaluation", "EvaluationBudget", "RecordPoint", "SearchInterrupted",
           "SearchResult", "SearchSession", "SearchSettings", "TreeEvaluator", "synthesize"]
