"""The scenario fitness as the search sees it.

`bt_synth.fitness.FitnessEvaluator` answers f = M_r + T_r + S_r with its
components; search needs, per tree, f for ranking, the [0, 1] reward for
MCTS statistics and the normalised income f / f_manual for the convergence
record. `ScenarioObjective` asks the evaluator for all three and returns
them as one `Evaluation`, with the components for reports and the
actions the runs ran (`Evaluation.acted`, for the local climb's revivals).

The manual tree is evaluated once, in the same batch as the first trees
the search asks for (the evaluator does not count it as an evaluation;
`FitnessEvaluator.evaluate_many`, yardstick), so that it costs no round
of the workers of its own; the validation runs' yardstick likewise rides
with the shortlist. If it is unsafe or has
f <= 0 there is no meaningful income; the objective then reports none
(`income` None) and says why in `income_note`, rather than a made-up number.

Validation runs. A tree chosen as the best of many on R seeded runs is
partly chosen for its luck on those runs: on coop_search_random a tree
that beat the manual tree on its 4 runs collided in 2 of 16 unseen runs.
`validate_many(trees, V)` scores a shortlist on V other seeded runs of
the same scenario (a second evaluator with rollout seed
`validation_seed(seed)`, a hash of the search's rollout seed: never the
search's own runs, nor the small seeds unseen judges use). One validated
tree costs V / R evaluations (`validation_cost`); the search charges it to
its budget (`SearchSession.validate`).

Confirmation runs. On a scenario whose runs disagree (adversarial: own-run
income 1.02-1.15 against 0.76-0.96 on unseen runs in 6 of 10 campaign
seeds) the search's own climb chases lucky trees: every design better on
the R search runs moves the incumbent. The mission may ask for
`confirmation_runs` C (`scenarios/FORMAT.md`; default 0, none):
`confirm_many(trees, C)` scores trees on C more runs (rollout seed
`confirmation_seed(seed)`, neither the search's, the validation's nor the
judges'), so that the search moves its incumbent only on a gain that
holds on R + C runs (`SearchSession`, confirmation). Each confirmed tree
costs C / R evaluations, charged like validation.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from bt_synth.search.budget import Evaluation
from bt_synth.tree import BehaviorTree

if TYPE_CHECKING:                                  # the rollout stack is imported only when validating
    from bt_synth.fitness import Fitness, FitnessEvaluator


def _other_runs_seed(purpose: str, seed: int) -> int:
    """The rollout seed of a search's `purpose` runs when its own runs use rollout seed `seed`."""
    return 1_000_000 + zlib.crc32(f"{purpose}:{int(seed)}".encode()) % 1_000_000_000


def validation_seed(seed: int) -> int:
    """The rollout seed of the validation runs of a search whose runs use rollout seed `seed`."""
    return _other_runs_seed("validation", seed)


def confirmation_seed(seed: int) -> int:
    """The rollout seed of the confirmation runs of a search whose runs use rollout seed `seed`."""
    return _other_runs_seed("confirmation", seed)


class ScenarioObjective:
    """Adapts a `FitnessEvaluator` to the search's evaluator protocol (optionally with validation runs)."""

    def __init__(self, evaluator: FitnessEvaluator) -> None:
        self.evaluator = evaluator
        self._validators: dict[int, FitnessEvaluator] = {}        # validation runs -> their evaluator
        self._confirmers: dict[int, FitnessEvaluator] = {}        # confirmation runs -> their evaluator

    @property
    def manual(self) -> Fitness:
        """The hand-designed tree's fitness on the search's runs (worked out with the first batch)."""
        return self.evaluator.manual()

    @property
    def income_note(self) -> str:
        """Why there is no normalised income ("" when there is one)."""
        manual = self.manual
        if math.isfinite(manual.f) and manual.f > 0:
            return ""
        return (f"no normalised income: the manual tree has f = {manual.f}, "
                "income needs a safe manual tree with f > 0")

    def evaluate(self, tree: BehaviorTree) -> Evaluation:
        return self.evaluate_many([tree])[0]

    def evaluate_many(self, trees: Sequence[BehaviorTree]) -> list[Evaluation]:
        """`[self.evaluate(t) for t in trees]`, the rollouts of the batch (and of the yardstick) run together."""
        return [self._evaluation(fitness) for fitness in self.evaluator.evaluate_many(trees, yardstick=True)]

    @property
    def runs(self) -> int:
        return self.evaluator.runs

    def validation_cost(self, runs: int) -> float:
        """Evaluations one tree validated on `runs` runs costs: runs / the search's runs."""
        return runs / self.evaluator.runs

    def validate_many(self, trees: Sequence[BehaviorTree], runs: int) -> list[Evaluation]:
        """The trees scored on `runs` validation runs (module docstring), as one batch."""
        return self._scored(trees, runs, purpose="validation", evaluators=self._validators, seed=validation_seed)

    @property
    def confirmation_runs(self) -> int:
        """Runs on which the search confirms a better design before it moves on (the mission's; 0: none)."""
        return self.evaluator.mission.confirmation_runs

    def confirm_many(self, trees: Sequence[BehaviorTree], runs: int) -> list[Evaluation]:
        """The trees scored on `runs` confirmation runs (module docstring), as one batch."""
        return self._scored(trees, runs, purpose="confirmation", evaluators=self._confirmers,
                            seed=confirmation_seed)

    def _scored(self, trees: Sequence[BehaviorTree], runs: int, *, purpose: str,
                evaluators: dict[int, FitnessEvaluator], seed: Callable[[int], int]) -> list[Evaluation]:
        """The trees scored on `runs` other runs: the evaluator of that many runs in `evaluators` (made on first
        use, with rollout seed `seed(search's seed)`), `purpose` naming them in an error."""
        if runs < 1:
            raise ValueError(f"{purpose} needs at least one run")
        evaluator = evaluators.get(runs)
        if evaluator is None:          # on the search's own workers when it has them (bt_synth.parallel)
            evaluator = evaluators[runs] = self.evaluator.with_runs(runs, seed(self.evaluator.seed))
        return [self._evaluation(fitness, evaluator)
                for fitness in evaluator.evaluate_many(trees, yardstick=not self.income_note)]

    def validation_income_note(self, runs: int) -> str:
        """Why the trees validated on `runs` runs have no normalised income ("" when they have one).

        The validation runs have a yardstick of their own, the hand-designed
        tree on those runs; when it is unsafe there (or scores f <= 0) the
        validated trees' incomes are None, and this says so. Only meaningful
        after `validate_many` on `runs` runs.
        """
        if self.income_note:
            return self.income_note
        validator = self._validators.get(runs)
        if validator is None:
            return ""
        manual = validator.manual()
        if math.isfinite(manual.f) and manual.f > 0:
            return ""
        unsafe = f", unsafe in {manual.unsafe_runs} of them" if manual.unsafe_runs else ""
        return (f"no normalised income on the {runs} validation runs: the manual tree has f = {manual.f} "
                f"there{unsafe}")

    def _evaluation(self, fitness: Fitness, evaluator: FitnessEvaluator | None = None) -> Evaluation:
        evaluator = evaluator or self.evaluator
        income = None
        if not self.income_note:
            try:
                income = evaluator.normalised_income(fitness)
            except ValueError:
                income = None                     # the manual tree is unsafe on the validation runs
        components = {"M_r": fitness.M_r, "T_r": fitness.T_r, "S_r": fitness.S_r,
                      "statically_safe": fitness.statically_safe, "unsafe_runs": fitness.unsafe_runs,
                      "unguarded": list(fitness.unguarded), "metrics": dict(fitness.metrics)}
        return Evaluation(f=fitness.f, reward=evaluator.reward(fitness), safe=fitness.safe,
                          income=income, components=components, acted=fitness.actions_run)
