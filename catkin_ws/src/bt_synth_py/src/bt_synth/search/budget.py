"""The evaluation budget: every algorithm pays for fitness evaluations from one account.

The paper compares algorithms by convergence against the number of fitness
evaluations (Fig. 9-11), and DESIGN §7 puts every baseline on the same
evaluator and the same budget. So search never calls a fitness function
directly; it calls `EvaluationBudget.evaluate(tree)`, which

- answers a tree it has seen before (same canonical form) from its cache,
  free of charge, and counts the hit;
- otherwise charges one evaluation, calls the evaluator and records the
  outcome; when the budget is spent it raises `BudgetExhausted` *before*
  calling the evaluator, so an algorithm can never use N + 1;
- keeps the convergence record: after each charged evaluation, the best f
  so far and the normalised income of the tree that has it, with the time
  spent (all of it, and the part inside the evaluator).

The evaluator is anything with `evaluate(tree) -> result` whose result has
`f` (float, -inf when unsafe), `reward` (f mapped to [0, 1] for MCTS
statistics, unsafe -> 0; DESIGN §6), `safe` and optionally `income`
(f / f_manual) and `components` (a mapping for reports). `Evaluation` is
the project's own form of it; `Evaluation.of` converts any such result.

Ranking uses f with -inf kept (an unsafe tree is never preferred to a safe
one); ties keep the tree found first, so the record is reproducible.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol

from bt_synth.tree import BehaviorTree


class BudgetExhausted(Exception):
    """Raised instead of a charged evaluation once the budget is spent."""


@dataclass(frozen=True)
class Evaluation:
    """One evaluated tree: f = M_r + T_r + S_r, its [0, 1] reward, safety and income."""

    f: float
    reward: float
    safe: bool
    income: float | None = None
    components: Mapping[str, Any] = field(default_factory=dict)

    @staticmethod
    def of(result: Any) -> "Evaluation":
        if isinstance(result, Evaluation):
            return result
        f = float(result.f)
        reward = float(result.reward)
        if math.isnan(f) or math.isnan(reward):
            raise ValueError("an evaluator returned NaN")
        income = getattr(result, "income", None)
        components = getattr(result, "components", None) or {}
        return Evaluation(f=f, reward=min(max(reward, 0.0), 1.0), safe=bool(result.safe),
                          income=None if income is None else float(income), components=dict(components))


class TreeEvaluator(Protocol):
    def evaluate(self, tree: BehaviorTree) -> Any: ...


@dataclass(frozen=True)
class RecordPoint:
    """The state of the search after its `evaluations`-th charged evaluation."""

    evaluations: int
    best_f: float
    best_income: float | None
    f: float
    elapsed: float

    def to_dict(self) -> dict:
        return {"evaluations": self.evaluations, "best_f": _finite(self.best_f),
                "best_income": _finite(self.best_income), "f": _finite(self.f),
                "elapsed_s": round(self.elapsed, 6)}


class EvaluationBudget:
    """A cached, counted, bounded view of an evaluator (see the module docstring)."""

    def __init__(self, evaluator: TreeEvaluator | Callable[[BehaviorTree], Any], limit: int, *,
                 clock: Callable[[], float] = time.perf_counter):
        if limit < 1:
            raise ValueError("the evaluation budget must be at least 1")
        self._evaluate = evaluator.evaluate if hasattr(evaluator, "evaluate") else evaluator
        self.limit = int(limit)
        self.clock = clock
        self.used = 0
        self.cache_hits = 0
        self.fitness_seconds = 0.0
        self.record: list[RecordPoint] = []
        self.best_tree: BehaviorTree | None = None
        self.best: Evaluation | None = None
        self._cache: dict[str, Evaluation] = {}
        self._started = clock()

    @property
    def remaining(self) -> int:
        return self.limit - self.used

    @property
    def exhausted(self) -> bool:
        return self.used >= self.limit

    @property
    def elapsed(self) -> float:
        return self.clock() - self._started

    def evaluate(self, tree: BehaviorTree) -> Evaluation:
        key = tree.canonical()
        cached = self._cache.get(key)
        if cached is not None:
            self.cache_hits += 1
            return cached
        if self.exhausted:
            raise BudgetExhausted(f"the budget of {self.limit} evaluations is spent")
        self.used += 1
        start = self.clock()
        result = Evaluation.of(self._evaluate(tree))
        self.fitness_seconds += self.clock() - start
        self._cache[key] = result
        if self.best is None or result.f > self.best.f:
            self.best, self.best_tree = result, tree
        self.record.append(RecordPoint(self.used, self.best.f, self.best.income, result.f, self.elapsed))
        return result

    @property
    def search_seconds(self) -> float:
        """Time spent outside the evaluator: the search's own overhead."""
        return self.elapsed - self.fitness_seconds


def _finite(value: float | None) -> float | str | None:
    if value is None:
        return None
    if math.isinf(value):
        return "-inf" if value < 0 else "inf"
    return value
