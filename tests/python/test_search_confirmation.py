"""Confirmation runs: on an objective whose runs disagree, the incumbent moves only on a gain that holds on more runs.

A synthetic objective stands in for such a scenario: on the search's runs
every tree has a bonus of luck (a hash of the tree), on the confirmation
and validation runs it has none, so a design that is better only on the
search's runs is what the confirmation must stop.
"""

from __future__ import annotations

import math
import zlib
from types import SimpleNamespace

import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.budget import Evaluation
from bt_synth.search.objective import ScenarioObjective, confirmation_seed, validation_seed
from bt_synth.search.session import SearchSession
from bt_synth.search.synthetic import SyntheticObjective

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
MANUAL = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)


class Lucky:
    """The synthetic objective plus luck on the search's runs only; it can validate and confirm."""

    runs = 4

    def __init__(self, confirmation_runs: int = 4):
        self.inner = SyntheticObjective.coop_search_like(LIBRARY, manual=MANUAL)
        self.confirmation_runs = confirmation_runs
        self.confirmed: list[str] = []
        self.validated: list[str] = []

    @staticmethod
    def luck(tree) -> float:
        return 0.3 * (zlib.crc32(tree.canonical().encode()) % 1000) / 1000

    def evaluate(self, tree):
        e = self.inner.evaluate(tree)
        if not math.isfinite(e.f):
            return e
        return Evaluation(e.f + self.luck(tree), e.reward, e.safe, e.income)

    def truth(self, tree) -> float:
        return self.inner.evaluate(tree).f

    def validation_cost(self, runs):
        return runs / self.runs

    def validate_many(self, trees, runs):
        self.validated.extend(t.canonical() for t in trees)
        return [self.inner.evaluate(t) for t in trees]

    def confirm_many(self, trees, runs):
        self.confirmed.extend(t.canonical() for t in trees)
        return [self.inner.evaluate(t) for t in trees]


def adopted_incumbents(monkeypatch):
    """(tree, f) of every incumbent a session adopts from now on (None, -inf for a restart)."""
    seen: list = []
    adopt = SearchSession.adopt

    def spy(self, design, evaluation):
        seen.append((None if design is None else self.assembler.tree(design),
                     -math.inf if evaluation is None else evaluation.f))
        adopt(self, design, evaluation)

    monkeypatch.setattr(SearchSession, "adopt", spy)
    return seen


def test_a_design_becomes_the_incumbent_only_when_its_gain_holds_on_the_confirmation_runs(monkeypatch):
    objective = Lucky()
    seen = adopted_incumbents(monkeypatch)
    result = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=200, seed=3)
    adopted = [(tree, f) for tree, f in seen if tree is not None]
    assert len(adopted) >= 3
    for tree, f in adopted:
        if not math.isfinite(f):
            continue
        # every incumbent was confirmed, and its f is the mean over the 4 + 4 runs, not its lucky f
        assert tree.canonical() in objective.confirmed
        assert f == pytest.approx((objective.evaluate(tree).f + objective.truth(tree)) / 2)
    info = result.stats["confirmation"]
    assert info["runs"] == 4 and info["confirmed"] == len(set(objective.confirmed)) == len(objective.confirmed)
    assert info["adopted"] == len([f for _, f in adopted if math.isfinite(f)])


def test_between_restarts_the_incumbent_only_climbs_in_pooled_f(monkeypatch):
    seen = adopted_incumbents(monkeypatch)
    synthesize(LIBRARY, Lucky(), algorithm="mcts-qpso", budget=200, seed=1)
    runs: list[list[float]] = [[]]
    for tree, f in seen:
        if tree is None:
            runs.append([])
        else:
            runs[-1].append(f)
    for fs in runs:
        assert all(later > earlier for earlier, later in zip(fs, fs[1:]))


def test_every_confirmation_is_charged_to_the_budget_and_the_run_keeps_within_it():
    objective = Lucky(confirmation_runs=8)                 # 8 runs of 4: 2 evaluations a confirmed tree
    result = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=200, seed=3)
    info = result.stats["confirmation"]
    assert info["charged"] == 2 * info["confirmed"] > 0
    distinct = len({p.evaluations for p in result.record})
    assert distinct + info["charged"] + result.stats["validation"]["charged"] == result.evaluations <= 200


def test_the_validated_shortlist_holds_confirmed_trees_and_the_result_reports_its_search_runs():
    objective = Lucky()
    result = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=200, seed=3)
    assert objective.validated and set(objective.validated) <= set(objective.confirmed)
    assert result.evaluation.f == objective.evaluate(result.tree).f


def test_without_confirmation_runs_the_run_is_the_same_as_with_an_objective_that_cannot_confirm():
    class Plain(Lucky):
        confirm_many = None                                 # type: ignore[assignment]

    runs = [synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=200, seed=5,
                       settings=settings)
            for objective, settings in ((Lucky(confirmation_runs=0), None), (Plain(), None),
                                        (Lucky(), SearchSettings(confirmation_runs=0)))]
    for other in runs[1:]:
        assert other.tree.canonical() == runs[0].tree.canonical()
        assert [(p.evaluations, p.best_f, p.f) for p in other.record] == \
            [(p.evaluations, p.best_f, p.f) for p in runs[0].record]
        assert "confirmation" not in other.stats and other.stats["validation"] == runs[0].stats["validation"]


def test_the_confirmation_runs_are_neither_the_search_runs_nor_the_validation_runs():
    made = []

    class Evaluator:
        runs, seed = 4, 7
        mission = SimpleNamespace(confirmation_runs=4)

        def manual(self):
            return SimpleNamespace(f=1.0)

        def with_runs(self, runs, seed):
            made.append((runs, seed))
            return self

        def evaluate_many(self, trees, yardstick=False):
            return []

    objective = ScenarioObjective(Evaluator())             # type: ignore[arg-type]
    assert objective.confirmation_runs == 4
    objective.confirm_many([], 4)
    objective.validate_many([], 16)
    objective.confirm_many([], 4)                          # the confirmation evaluator is made once
    assert made == [(4, confirmation_seed(7)), (16, validation_seed(7))]
    assert len({7, confirmation_seed(7), validation_seed(7)}) == 3


def test_the_mission_reads_confirmation_runs_default_none_and_refuses_a_negative_count(tmp_path):
    assert load_scenario(paths.SCENARIOS_DIR / "coop_search.yaml").require_mission().confirmation_runs == 0
    assert load_scenario(paths.SCENARIOS_DIR / "adversarial.yaml").require_mission().confirmation_runs == 8
    text = (paths.SCENARIOS_DIR / "coop_search.yaml").read_text()
    for name in ("coop_search_manual.xml", "moored_threat.xml"):
        text = text.replace(f" {name}", f" {paths.TREES_DIR / name}")
    bad = tmp_path / "variant.yaml"
    bad.write_text(text.replace("safety_margin: 5.0", "safety_margin: 5.0\n  confirmation_runs: -1"))
    with pytest.raises(InputError, match=r"mission.confirmation_runs: must be >= 0"):
        load_scenario(bad)
