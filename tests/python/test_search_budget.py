"""The evaluation budget: each distinct tree charged once, never N + 1, and the convergence record."""

from __future__ import annotations

import math

import pytest

from bt_synth.search.budget import BudgetExhausted, Evaluation, EvaluationBudget
from bt_synth.tree import BehaviorTree, Node


def tree(action: str, speed: str = "1.0") -> BehaviorTree:
    return BehaviorTree.single(Node.make(action, ports={"speed": speed}))


class Counting:
    """An evaluator that scores by the speed port and records its calls."""

    def __init__(self, income_scale: float | None = 2.0):
        self.calls = []
        self.income_scale = income_scale

    def evaluate(self, t: BehaviorTree):
        self.calls.append(t.canonical())
        f = float(t.root.port("speed"))
        if t.root.id == "Crash":
            return Evaluation(f=-math.inf, reward=0.0, safe=False)
        income = None if self.income_scale is None else f / self.income_scale
        return Evaluation(f=f, reward=f / 10.0, safe=True, income=income)


def test_a_tree_seen_before_is_answered_from_the_cache_free_of_charge_and_counted_as_a_hit():
    evaluator = Counting()
    budget = EvaluationBudget(evaluator, 5)
    first = budget.evaluate(tree("Go", "1.0"))
    again = budget.evaluate(tree("Go", "1.0"))
    renamed = budget.evaluate(BehaviorTree.single(Node.make("Go", name="Other", ports={"speed": "1.0"})))
    assert first is again is renamed
    assert budget.used == 1 and budget.cache_hits == 2 and len(evaluator.calls) == 1


def test_the_budget_refuses_evaluation_n_plus_one_before_calling_the_evaluator():
    evaluator = Counting()
    budget = EvaluationBudget(evaluator, 3)
    for speed in ("1.0", "2.0", "3.0"):
        budget.evaluate(tree("Go", speed))
    assert budget.exhausted and budget.remaining == 0
    with pytest.raises(BudgetExhausted):
        budget.evaluate(tree("Go", "4.0"))
    assert len(evaluator.calls) == 3
    assert budget.evaluate(tree("Go", "2.0")).f == 2.0                   # a cached tree is still answered


def test_the_record_holds_the_best_f_and_its_income_after_every_charged_evaluation():
    budget = EvaluationBudget(Counting(), 10)
    for speed in ("2.0", "1.0", "2.0", "5.0", "3.0"):
        budget.evaluate(tree("Go", speed))
    budget.evaluate(tree("Crash"))
    assert [(p.evaluations, p.best_f, p.best_income, p.f) for p in budget.record] == [
        (1, 2.0, 1.0, 2.0), (2, 2.0, 1.0, 1.0), (3, 5.0, 2.5, 5.0), (4, 5.0, 2.5, 3.0), (5, 5.0, 2.5, -math.inf)]
    assert budget.best.f == 5.0 and budget.best_tree == tree("Go", "5.0")
    assert budget.record[-1].to_dict()["f"] == "-inf"


def test_ties_keep_the_tree_found_first():
    budget = EvaluationBudget(Counting(), 10)
    budget.evaluate(tree("Go", "2.0"))
    budget.evaluate(tree("Run", "2.0"))
    assert budget.best_tree == tree("Go", "2.0")


def test_an_unsafe_first_tree_is_the_best_until_a_safe_one_arrives():
    budget = EvaluationBudget(Counting(), 10)
    budget.evaluate(tree("Crash"))
    assert budget.best.f == -math.inf and budget.record[0].best_f == -math.inf
    budget.evaluate(tree("Go", "0.5"))
    assert budget.best.f == 0.5


def test_time_spent_in_the_evaluator_is_told_apart_from_the_search_overhead():
    now = [0.0]

    def slow(t):
        now[0] += 2.0                                     # two seconds inside the evaluator
        return Evaluation(f=1.0, reward=0.1, safe=True)

    budget = EvaluationBudget(slow, 5, clock=lambda: now[0])
    now[0] += 3.0                                         # three seconds of search before asking
    budget.evaluate(tree("Go", "1.0"))
    assert (budget.elapsed, budget.fitness_seconds, budget.search_seconds) == (5.0, 2.0, 3.0)
    assert budget.record[0].elapsed == 5.0


def test_results_of_other_evaluators_are_converted_and_nan_is_refused():
    class Result:
        f, reward, safe = 1.5, 1.7, True

    budget = EvaluationBudget(lambda t: Result(), 5)
    evaluation = budget.evaluate(tree("Go"))
    assert evaluation.reward == 1.0 and evaluation.income is None          # reward clipped into [0, 1]

    class Broken:
        f, reward, safe = math.nan, 0.5, True

    with pytest.raises(ValueError, match="NaN"):
        EvaluationBudget(lambda t: Broken(), 5).evaluate(tree("Go"))


def test_a_budget_below_one_is_refused():
    with pytest.raises(ValueError):
        EvaluationBudget(Counting(), 0)


class Batching(Counting):
    """`Counting` with an evaluate_many that records the batches it was handed."""

    def __init__(self):
        super().__init__()
        self.batches = []

    def evaluate_many(self, trees):
        self.batches.append([t.canonical() for t in trees])
        return [self.evaluate(t) for t in trees]


def batch_of(*speeds):
    return [tree("Go", s) for s in speeds]


def test_evaluate_many_charges_caches_and_records_as_evaluate_in_order_would():
    speeds = ("2.0", "1.0", "2.0", "5.0", "1.0", "3.0", "4.0", "6.0")
    sequential = EvaluationBudget(Counting(), 6)
    expected = []
    for t in batch_of(*speeds):
        try:
            expected.append(sequential.evaluate(t))
        except BudgetExhausted:
            expected.append(None)
    batched = EvaluationBudget(Batching(), 6)
    batched.evaluate(tree("Go", "3.0"))                     # already known before the batch
    sequential_pre = EvaluationBudget(Counting(), 6)
    sequential_pre.evaluate(tree("Go", "3.0"))
    expected_pre = []
    for t in batch_of(*speeds):
        try:
            expected_pre.append(sequential_pre.evaluate(t))
        except BudgetExhausted:
            expected_pre.append(None)
    got = batched.evaluate_many(batch_of(*speeds))
    assert [None if e is None else e.f for e in got] == [None if e is None else e.f for e in expected_pre]
    assert batched.used == sequential_pre.used == 6 and batched.cache_hits == sequential_pre.cache_hits
    assert [(p.evaluations, p.best_f, p.f) for p in batched.record] == \
        [(p.evaluations, p.best_f, p.f) for p in sequential_pre.record]
    assert batched._evaluate.__self__.batches == [[tree("Go", s).canonical() for s in ("2.0", "1.0", "5.0",
                                                                                       "4.0", "6.0")]]
    assert expected[-1] is not None and got[-1] is not None       # 6 distinct fit the fresh budget of 6


def test_evaluate_many_answers_none_beyond_the_budget_and_never_calls_the_evaluator_for_them():
    evaluator = Batching()
    budget = EvaluationBudget(evaluator, 2)
    got = budget.evaluate_many(batch_of("1.0", "2.0", "3.0", "1.0"))
    assert [None if e is None else e.f for e in got] == [1.0, 2.0, None, 1.0]
    assert budget.used == 2 and budget.exhausted and len(evaluator.calls) == 2
    assert budget.evaluate_many(batch_of("4.0")) == [None]


def test_evaluate_many_without_a_batch_evaluator_evaluates_one_by_one():
    evaluator = Counting()
    budget = EvaluationBudget(evaluator, 10)
    got = budget.evaluate_many(batch_of("1.0", "1.0", "2.0"))
    assert [e.f for e in got] == [1.0, 1.0, 2.0] and evaluator.calls == [tree("Go", s).canonical()
                                                                         for s in ("1.0", "2.0")]
    assert budget.cache_hits == 1


# --------------------------------------------------------------------------- hooks: on_record, target_income


def test_on_record_sees_every_charged_evaluation_once_and_never_a_cache_hit():
    seen = []
    budget = EvaluationBudget(Counting(), 10, on_record=seen.append)
    for speed in ("1.0", "3.0", "1.0", "2.0", "3.0"):
        budget.evaluate(tree("Go", speed))
    assert seen == budget.record and [p.evaluations for p in seen] == [1, 2, 3]
    assert [p.best_income for p in seen] == [0.5, 1.5, 1.5]


def test_reaching_the_target_income_spends_the_budget_and_the_record_says_so():
    evaluator = Counting()                                  # income = speed / 2
    budget = EvaluationBudget(evaluator, 10, target_income=1.5)
    for speed in ("1.0", "2.0"):
        budget.evaluate(tree("Go", speed))
    assert not budget.exhausted and budget.stop_reason is None and budget.remaining == 8
    budget.evaluate(tree("Go", "3.0"))                      # income 1.5 reaches the target
    assert budget.exhausted and budget.remaining == 0
    assert budget.stop_reason == "target" and budget.target_reached_at == 3
    with pytest.raises(BudgetExhausted, match="target income 1.5 was reached after 3 evaluations"):
        budget.evaluate(tree("Go", "9.0"))
    assert budget.evaluate(tree("Go", "2.0")).f == 2.0       # cached trees are still answered
    assert len(evaluator.calls) == 3 and budget.used == 3


def test_an_unsafe_tree_or_a_missing_income_never_reaches_a_target():
    budget = EvaluationBudget(Counting(income_scale=None), 5, target_income=0.0)
    budget.evaluate(tree("Go", "4.0"))
    assert budget.stop_reason is None
    budget = EvaluationBudget(Counting(), 5, target_income=-1.0)
    budget.evaluate(tree("Crash"))                           # best income None: no safe tree yet
    assert budget.stop_reason is None
    budget.evaluate(tree("Go", "0.5"))
    assert budget.stop_reason == "target"


def test_the_budget_without_a_target_stops_for_the_budget():
    budget = EvaluationBudget(Counting(), 2, target_income=100.0)
    budget.evaluate(tree("Go", "1.0"))
    budget.evaluate(tree("Go", "2.0"))
    assert budget.stop_reason == "budget"
    with pytest.raises(ValueError, match="finite"):
        EvaluationBudget(Counting(), 2, target_income=math.inf)


def test_a_batch_that_crosses_the_target_is_charged_up_to_the_target_as_one_by_one_calls_would_be():
    for evaluator in (Counting(), Batching()):
        budget = EvaluationBudget(evaluator, 10, target_income=1.0)      # income = speed / 2
        got = budget.evaluate_many(batch_of("1.0", "2.0", "3.0", "1.0"))
        assert [None if e is None else e.f for e in got] == [1.0, 2.0, None, 1.0] and budget.used == 2
        assert budget.stop_reason == "target" and budget.target_reached_at == 2
    assert budget.evaluate_many(batch_of("4.0", "2.0"))[0] is None      # nothing new after the target


def test_the_shortlist_holds_one_tree_per_structure_and_a_pinned_tree_takes_its_last_place():
    budget = EvaluationBudget(Counting(), 20, leaders=2, leader_key=lambda t, e: t.root.id)
    start = tree("Hold", "1.0")
    budget.evaluate(start)
    budget.pin(start)
    for action, speed in [("Search", "3.0"), ("Search", "4.0"), ("Track", "2.0"), ("Pursue", "5.0")]:
        budget.evaluate(tree(action, speed))
    # ranked: Pursue 5, Search 4 (one per structure); the pinned start is not among them, so it takes place 2
    assert [(t.root.id, e.f) for t, e in budget.leaders] == [("Pursue", 5.0), ("Hold", 1.0)]
    budget.evaluate(tree("Hold", "9.0"))            # the pinned structure ranks first on its own: no extra place
    assert [(t.root.id, e.f) for t, e in budget.leaders] == [("Hold", 9.0), ("Pursue", 5.0)]


def test_an_unsafe_or_unevaluated_tree_is_not_pinned():
    budget = EvaluationBudget(Counting(), 20, leaders=2, leader_key=lambda t, e: t.root.id)
    crash = BehaviorTree.single(Node.make("Crash", ports={"speed": "1.0"}))
    budget.evaluate(crash)
    budget.pin(crash)
    budget.pin(tree("Hold", "7.0"))                 # never evaluated
    for action, speed in [("Search", "3.0"), ("Track", "2.0"), ("Pursue", "5.0")]:
        budget.evaluate(tree(action, speed))
    assert [t.root.id for t, _ in budget.leaders] == ["Pursue", "Search"]
