"""The evaluation budget: every algorithm pays for fitness evaluations from one account.

The paper compares algorithms by convergence against the number of fitness
evaluations (Fig. 9-11), and auv-bt puts every baseline on the same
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

`evaluate_many(trees)` is the batched form (an algorithm's ask/tell step: a
swarm generation, a batch of MCTS simulations, a GP generation): it charges,
caches and records exactly as `evaluate` called on each tree in order would,
cached and repeated trees free, but hands the distinct uncached trees to the
evaluator's own `evaluate_many` in one call when it has one (a population
evaluated in one batch world), else to `evaluate` one by one. A tree beyond
the remaining budget is answered None instead of raising mid-batch, so the
caller keeps every answer that was paid for.

The evaluator is anything with `evaluate(tree) -> result` whose result has
`f` (float, -inf when unsafe), `reward` (f mapped to [0, 1] for MCTS
statistics, unsafe -> 0, see `bt_synth.fitness`), `safe` and optionally `income`
(f / f_manual), `components` (a mapping for reports) and `reached` (the
names of the named nodes the evaluation ticked, None when the evaluator
does not say; search uses it to tell a subtree that ran from one that was
shadowed) and `cases` (a score per case the objective is made of, e.g.
per truth assignment of a decision problem, None when it does not say;
search keeps designs that are better on some case, `SearchSession.archive`)
and `case_reached` (for each named node the evaluation ticked, the indices
of the cases on which it was ticked, None when the evaluator does not say;
search uses it to tell from one evaluation where else a subtree would pay,
`SearchSession.predicted_ranks`) and `acted` (the ids of the actions the
evaluation ran, None when the evaluator does not say; the local climb
tries first to revive a branch whose action never ran, `local.revivals`).
`Evaluation` is the project's own form of it; `Evaluation.of`
converts any such result.

Two hooks for the people and programs watching a run: `on_record` is
called with each new `RecordPoint` (a progress bar, a live plot), and
`target_income` ends the search once the best income reaches it: from
then on the budget counts as spent (`exhausted`, `BudgetExhausted` for any
new tree, cached ones still answered), so every algorithm stops as it does
at the end of its budget, and `stop_reason` says "target" instead of
"budget". A batch (`evaluate_many`) that crosses the target is charged in
full: its trees were evaluated.

Ranking uses f with -inf kept (an unsafe tree is never preferred to a safe
one); ties keep the tree found first, so the record is reproducible. With
`leaders=N` the budget also keeps the N best safe trees evaluated
(`leaders`, best first, first found first on ties), at most one per
`leader_key(tree, evaluation)` (the session's, `SearchSession.leader_key`:
what the tree did on the runs, or its shape without port values): the
shortlist a final validation re-scores (`SearchSession.validate`), whose
cost is charged with `charge`.

`pin(tree)` keeps a tree in that shortlist whatever it ranks: a safe start
tree (the hand-designed one, `synthesize(start=...)`) is then always
validated beside the search's best, taking the last place when its
key is not among the best N (the shortlist, and so the validation's
cost, stays N trees). Defect seen: started from the manual tree on
coop_search, the search's best four structures were all faster variants
of one design; had all four been unsafe on the validation runs, the tree
handed back would have been one of them although a tree known to be safe
was at hand. With the pin, validation picks the safe one.

With `lead_on_charge=False` the shortlist is not fed by the charged
evaluations: the caller offers trees with `lead(tree, evaluation)`, with
an evaluation of its own (the session's confirmed trees, scored on more
runs than the search's; `SearchSession`, confirmation).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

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
    reached: frozenset[str] | None = None
    cases: tuple[float, ...] | None = None
    case_reached: Mapping[str, frozenset[int]] | None = None
    acted: frozenset[str] | None = None

    @staticmethod
    def of(result: Any) -> Evaluation:
        if isinstance(result, Evaluation):
            return result
        f = float(result.f)
        reward = float(result.reward)
        if math.isnan(f) or math.isnan(reward):
            raise ValueError("an evaluator returned NaN")
        income = getattr(result, "income", None)
        components = getattr(result, "components", None) or {}
        reached = getattr(result, "reached", None)
        cases = getattr(result, "cases", None)
        case_reached = getattr(result, "case_reached", None)
        acted = getattr(result, "acted", None)
        return Evaluation(f=f, reward=min(max(reward, 0.0), 1.0), safe=bool(result.safe),
                          income=None if income is None else float(income), components=dict(components),
                          reached=None if reached is None else frozenset(reached),
                          cases=None if cases is None else tuple(float(c) for c in cases),
                          case_reached=None if case_reached is None else
                          {str(name): frozenset(int(k) for k in ks) for name, ks in case_reached.items()},
                          acted=None if acted is None else frozenset(str(a) for a in acted))

    def ran(self, name: str) -> bool:
        """Whether the node named `name` was ticked (True when the evaluator does not report it)."""
        return self.reached is None or name in self.reached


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
                 clock: Callable[[], float] = time.perf_counter,
                 on_record: Callable[[RecordPoint], None] | None = None, target_income: float | None = None,
                 leaders: int = 0, leader_key: Callable[[BehaviorTree, Evaluation], str] | None = None,
                 lead_on_charge: bool = True):
        if limit < 1:
            raise ValueError("the evaluation budget must be at least 1")
        if target_income is not None and not math.isfinite(target_income):
            raise ValueError("the target income must be a finite number")
        self._evaluate = evaluator.evaluate if hasattr(evaluator, "evaluate") else evaluator
        self._evaluate_many = getattr(evaluator, "evaluate_many", None)
        self.limit = int(limit)
        self.clock = clock
        self.used = 0
        self.cache_hits = 0
        self.fitness_seconds = 0.0
        self.record: list[RecordPoint] = []
        self.best_tree: BehaviorTree | None = None
        self.best: Evaluation | None = None
        self._cache: dict[str, Evaluation] = {}
        self.leader_count = int(leaders)
        self._ranked: list[tuple[BehaviorTree, Evaluation]] = []
        self._pinned: tuple[str, BehaviorTree, Evaluation] | None = None
        self._leader_key = leader_key or (lambda tree, result: tree.canonical())
        self._leader_keys: list[str] = []
        self._lead_on_charge = bool(lead_on_charge)
        self.on_record = on_record
        self.target_income = None if target_income is None else float(target_income)
        self.target_reached_at: int | None = None
        self._started = clock()

    @property
    def remaining(self) -> int:
        return 0 if self.target_reached_at is not None else self.limit - self.used

    @property
    def exhausted(self) -> bool:
        return self.target_reached_at is not None or self.used >= self.limit

    @property
    def stop_reason(self) -> str | None:
        """"target" once the target income is reached, "budget" once every evaluation is used, else None."""
        if self.target_reached_at is not None:
            return "target"
        return "budget" if self.used >= self.limit else None

    @property
    def elapsed(self) -> float:
        return self.clock() - self._started

    def evaluate(self, tree: BehaviorTree) -> Evaluation:
        key = tree.canonical()
        cached = self._cache.get(key)
        if cached is not None:
            self.cache_hits += 1
            return cached
        if self.target_reached_at is not None:
            raise BudgetExhausted(f"the target income {self.target_income:g} was reached after "
                                  f"{self.target_reached_at} evaluations")
        if self.exhausted:
            raise BudgetExhausted(f"the budget of {self.limit} evaluations is spent")
        self.used += 1
        start = self.clock()
        result = Evaluation.of(self._evaluate(tree))
        self.fitness_seconds += self.clock() - start
        return self._charge(key, tree, result)

    def _charge(self, key: str, tree: BehaviorTree, result: Evaluation) -> Evaluation:
        self._cache[key] = result
        if self.best is None or result.f > self.best.f:
            self.best, self.best_tree = result, tree
        if self._lead_on_charge:
            self.lead(tree, result)
        point = RecordPoint(self.used, self.best.f, self.best.income, result.f, self.elapsed)
        self.record.append(point)
        if (self.target_income is not None and self.target_reached_at is None and point.best_income is not None
                and point.best_income >= self.target_income):
            self.target_reached_at = self.used
        if self.on_record is not None:
            self.on_record(point)
        return result

    @property
    def leaders(self) -> list[tuple[BehaviorTree, Evaluation]]:
        """The shortlist: the best safe tree of each of the best `leader_count` leader keys, best first;
        a pinned tree (`pin`) takes the last place when its key is not among them."""
        out = list(self._ranked)
        if self._pinned is not None and self.leader_count:
            key, tree, result = self._pinned
            if key not in self._leader_keys:
                out = out[:self.leader_count - 1] + [(tree, result)]
        return out

    def pin(self, tree: BehaviorTree) -> None:
        """Keep `tree` (evaluated, safe) in the shortlist whatever it ranks; an unsafe or unknown tree is not pinned."""
        result = self._cache.get(tree.canonical())
        if result is not None and math.isfinite(result.f):
            self._pinned = (self._leader_key(tree, result), tree, result)

    def known(self, tree: BehaviorTree) -> Evaluation | None:
        """The charged evaluation of `tree` (None if it was never evaluated); no cache hit is counted."""
        return self._cache.get(tree.canonical())

    def lead(self, tree: BehaviorTree, result: Evaluation) -> None:
        """Keep `tree` (evaluated as `result`) among the leaders if safe and one of the best, one per leader key."""
        if not self.leader_count or not math.isfinite(result.f):
            return
        key = self._leader_key(tree, result)
        ranked = self._ranked
        if key in self._leader_keys:
            k = self._leader_keys.index(key)
            if result.f <= ranked[k][1].f:
                return
            del ranked[k], self._leader_keys[k]
        elif len(ranked) >= self.leader_count and result.f <= ranked[-1][1].f:
            return
        rank = next((k for k, (_, e) in enumerate(ranked) if result.f > e.f), len(ranked))
        ranked.insert(rank, (tree, result))
        self._leader_keys.insert(rank, key)
        del ranked[self.leader_count:], self._leader_keys[self.leader_count:]

    def evaluate_many(self, trees: Iterable[BehaviorTree]) -> list[Evaluation | None]:
        """`evaluate` for each tree in order, the new ones in one batch (see the module docstring)."""
        trees = list(trees)
        keys = [tree.canonical() for tree in trees]
        fresh: dict[str, BehaviorTree] = {}           # key -> first tree with it, in order
        for key, tree in zip(keys, trees):
            if key not in self._cache and key not in fresh and len(fresh) < self.remaining:
                fresh[key] = tree
        answers: dict[str, Evaluation] = {}
        share = 0.0
        if fresh and self._evaluate_many is not None:
            batch = list(fresh.values())
            start = self.clock()
            results = list(self._evaluate_many(batch))
            if len(results) != len(batch):
                raise ValueError(f"evaluate_many answered {len(results)} results for {len(batch)} trees")
            # the batch's time is shared evenly, so the record's clock stays monotone
            share = (self.clock() - start) / len(batch)
            answers = dict(zip(fresh, (Evaluation.of(r) for r in results)))
        elif fresh:
            # one by one, each charged as it is answered (an interrupt keeps what was paid for)
            one_by_one: list[Evaluation | None] = []
            for key, tree in zip(keys, trees):
                if key in self._cache or key not in fresh:
                    cached = self._cache.get(key)
                    if cached is not None:
                        self.cache_hits += 1
                    one_by_one.append(cached)
                elif self.target_reached_at is not None:
                    one_by_one.append(None)                   # as `evaluate` would refuse it
                else:
                    self.used += 1
                    start = self.clock()
                    result = Evaluation.of(self._evaluate(tree))
                    self.fitness_seconds += self.clock() - start
                    one_by_one.append(self._charge(key, tree, result))
            return one_by_one
        out: list[Evaluation | None] = []
        for key, tree in zip(keys, trees):
            cached = self._cache.get(key)
            if cached is not None:
                self.cache_hits += 1
                out.append(cached)
            elif key in fresh and self.target_reached_at is None:      # as `evaluate` would refuse it
                self.used += 1
                self.fitness_seconds += share
                out.append(self._charge(key, tree, answers[key]))
            else:
                out.append(None)                      # beyond the budget
        return out

    def charge(self, count: int, seconds: float = 0.0) -> None:
        """Charge `count` evaluations of work done outside `evaluate` (a final validation), `seconds` long."""
        if count < 0 or count > self.limit - self.used:
            raise ValueError(f"cannot charge {count} evaluations: {self.limit - self.used} remain")
        self.used += count
        self.fitness_seconds += seconds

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
