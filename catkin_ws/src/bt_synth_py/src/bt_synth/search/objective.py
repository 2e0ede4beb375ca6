"""The scenario fitness as the search sees it.

`bt_synth.fitness.FitnessEvaluator` answers f = M_r + T_r + S_r with its
components; search needs, per tree, f for ranking, the [0, 1] reward for
MCTS statistics and the normalised income f / f_manual for the convergence
record. `ScenarioObjective` asks the evaluator for all three and returns
them as one `Evaluation`, with the components for reports.

The manual tree is evaluated once, when the objective is made (the
evaluator does not count it as an evaluation). If it is unsafe or has
f <= 0 there is no meaningful income; the objective then reports none
(`income` None) and says why in `income_note`, rather than a made-up number.
"""

from __future__ import annotations

import math
from typing import Sequence

from bt_synth.search.budget import Evaluation
from bt_synth.tree import BehaviorTree


class ScenarioObjective:
    """Adapts a `FitnessEvaluator` to the search's evaluator protocol."""

    def __init__(self, evaluator):
        self.evaluator = evaluator
        self.manual = evaluator.manual()
        self.income_note = ""
        if not (math.isfinite(self.manual.f) and self.manual.f > 0):
            self.income_note = (f"no normalised income: the manual tree has f = {self.manual.f}, "
                                "income needs a safe manual tree with f > 0")

    def evaluate(self, tree: BehaviorTree) -> Evaluation:
        return self.evaluate_many([tree])[0]

    def evaluate_many(self, trees: Sequence[BehaviorTree]) -> list[Evaluation]:
        """`[self.evaluate(t) for t in trees]`, the rollouts of the batch run together."""
        return [self._evaluation(fitness) for fitness in self.evaluator.evaluate_many(trees)]

    def _evaluation(self, fitness) -> Evaluation:
        income = None if self.income_note else self.evaluator.normalised_income(fitness)
        components = {"M_r": fitness.M_r, "T_r": fitness.T_r, "S_r": fitness.S_r,
                      "statically_safe": fitness.statically_safe, "unsafe_runs": fitness.unsafe_runs,
                      "unguarded": list(fitness.unguarded), "metrics": dict(fitness.metrics)}
        return Evaluation(f=fitness.f, reward=self.evaluator.reward(fitness), safe=fitness.safe,
                          income=income, components=components)
