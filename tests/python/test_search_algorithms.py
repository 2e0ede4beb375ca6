"""MCTS-QPSO and the baselines on a synthetic objective: budgets, seeds, validity, who wins."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.analysis import analyze
from bt_synth.groot import check_tree, read_tree_file, write_tree
from bt_synth.library import load_library, parse_library
from bt_synth.search import ALGORITHMS, SearchInterrupted, SearchSettings, synthesize
from bt_synth.search.baselines import GeneticProgramming
from bt_synth.search.grammar import GrammarConfig
from bt_synth.search.mcts import SubtreeSearch
from bt_synth.search.mcts_qpso import fusion_candidates, fusion_phase, mcts_phase
from bt_synth.search.qpso import FusionSpace
from bt_synth.search.session import SearchSession
from bt_synth.search.synthetic import SyntheticObjective

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
MANUAL = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)
OBJECTIVE = SyntheticObjective.coop_search_like(LIBRARY, manual=MANUAL)


class Counting:
    def __init__(self, inner):
        self.inner = inner
        self.calls = 0

    def evaluate(self, tree):
        self.calls += 1
        return self.inner.evaluate(tree)


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_the_same_seed_gives_the_same_xml(algorithm):
    texts = [write_tree(synthesize(LIBRARY, OBJECTIVE, algorithm=algorithm, budget=70, seed=5).tree,
                        LIBRARY.catalogue) for _ in range(2)]
    assert texts[0] == texts[1]


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_algorithm_spends_exactly_its_budget_and_each_charge_reaches_the_evaluator_once(algorithm):
    evaluator = Counting(OBJECTIVE)
    result = synthesize(LIBRARY, evaluator, algorithm=algorithm, budget=60, seed=2)
    assert result.evaluations == 60 == evaluator.calls == len(result.record)
    assert [p.evaluations for p in result.record] == list(range(1, 61))
    assert result.evaluation.f == max(p.f for p in result.record) == result.record[-1].best_f


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_evaluated_tree_is_a_valid_and_statically_safe_tree_of_the_library(algorithm):
    class Checking:
        def evaluate(self, tree):
            check_tree(tree, LIBRARY.catalogue)
            assert analyze(tree, LIBRARY).safe
            return OBJECTIVE.evaluate(tree)

    result = synthesize(LIBRARY, Checking(), algorithm=algorithm, budget=60, seed=3)
    assert result.tree.main == "MainTree"


def test_different_seeds_search_differently():
    trees = {synthesize(LIBRARY, OBJECTIVE, algorithm="mcts-qpso", budget=60, seed=s).tree.canonical()
             for s in range(3)}
    assert len(trees) > 1


def test_mcts_qpso_beats_random_search_at_equal_budget():
    incomes = {alg: [synthesize(LIBRARY, OBJECTIVE, algorithm=alg, budget=200, seed=s).evaluation.income
                     for s in range(5)] for alg in ("mcts-qpso", "random")}
    assert statistics.median(incomes["mcts-qpso"]) > statistics.median(incomes["random"]) + 0.1
    assert sum(a > b for a, b in zip(incomes["mcts-qpso"], incomes["random"])) >= 4


def test_the_fused_trees_result_is_backed_up_into_the_mcts_statistics_of_its_subtrees():
    session = SearchSession(LIBRARY, OBJECTIVE, budget=200, seed=4)
    search = SubtreeSearch(session.grammar, session.stream("mcts"))
    mcts_phase(session, search, 40)
    space = FusionSpace(session.grammar, fusion_candidates(session, search))
    before = {(s, c.subtree.canonical()): c.visits for s in search.subtasks for c in search.top(s, 100)}
    root_before = search.root.visits
    charged = fusion_phase(session, search, space, session.stream("qpso"), updates=2)
    assert 0 < charged <= session.settings.particles * 3
    best = session.incumbent
    assert search.root.visits == root_before + len(best.slots)          # one visit per subtask credited
    for subtask, subtree in best.subtrees():
        candidate = search._find(subtask, subtree)
        assert candidate.visits == before.get((subtask, subtree.canonical()), 0) + 1
        assert candidate.best_f >= session.incumbent_f


def test_a_fusion_phase_never_loses_the_incumbent():
    session = SearchSession(LIBRARY, OBJECTIVE, budget=300, seed=6)
    search = SubtreeSearch(session.grammar, session.stream("mcts"))
    rng = session.stream("qpso")
    for _ in range(4):
        mcts_phase(session, search, 20)
        best_before = session.incumbent_f
        fusion_phase(session, search, FusionSpace(session.grammar, fusion_candidates(session, search)), rng,
                     updates=2)
        assert session.incumbent_f >= best_before


TINY = """
name: tiny
t_c: 0.01
conditions:
  - {id: Clear, description: nothing ahead, judgment_time: 0.1}
actions:
  - {id: Wait, description: stops, execution_time: 1.0, needs_safety: false, code: 1}
safety_conditions: []
groups:
  - {id: stay, conditions: [Clear], actions: [Wait]}
subtasks:
  - {id: STAY, name: stay, groups: [stay]}
"""


@pytest.mark.parametrize("algorithm", ["mcts", "random", "mcts-qpso"])
def test_a_search_with_nothing_new_to_evaluate_stops_before_its_budget(algorithm):
    library = parse_library(TINY, path="tiny.yaml")

    class Size:
        def evaluate(self, tree):
            size = tree.root.size()
            return type("R", (), {"f": float(size), "reward": size / 10.0, "safe": True})()

    settings = SearchSettings(grammar=GrammarConfig(max_branches=1), idle_limit=30)
    result = synthesize(library, Size(), algorithm=algorithm, budget=500, seed=0, settings=settings)
    assert result.evaluations == 3                    # Wait, Sequence(Clear, Wait), Sequence(!Clear, Wait)
    assert result.evaluation.f == 4.0 and result.cache_hits > 0


def test_gp_operators_keep_genomes_valid_trees_within_the_size_limits():
    session = SearchSession(LIBRARY, OBJECTIVE, budget=10, seed=7, grouped=False)
    gp = GeneticProgramming(session, np.random.default_rng(0))
    population = [gp.random_genome() for _ in range(8)]
    kept = 0
    for step in range(300):
        a = population[step % len(population)]
        b = population[(3 * step + 1) % len(population)]
        child = gp.mutate(gp.crossover(a, b)) if step % 2 else gp.mutate(a)
        if gp.valid(child):
            kept += 1
            population[step % len(population)] = child
            tree = session.assembler.wrap(list(child.children))
            check_tree(tree, LIBRARY.catalogue)
            assert child.size() <= session.settings.gp_max_nodes
    assert kept > 150


def test_gp_mutations_add_delete_and_replace_nodes():
    session = SearchSession(LIBRARY, OBJECTIVE, budget=10, seed=8, grouped=False)
    gp = GeneticProgramming(session, np.random.default_rng(1))
    genome = gp.random_genome()
    sizes = {gp.mutate(genome).size() - genome.size() for _ in range(200)}
    assert any(d > 0 for d in sizes) and any(d < 0 for d in sizes) and 0 in sizes


def test_the_result_reports_the_cost_and_the_search_statistics():
    result = synthesize(LIBRARY, OBJECTIVE, algorithm="mcts-qpso", budget=240, seed=1)
    report = result.to_dict()
    assert report["evaluations"] == 240 and report["budget"] == 240
    assert report["stats"]["rounds"] >= 2 and report["stats"]["mcts_iterations"] > 0
    phases = report["stats"]["phases"]
    assert sum(p["evaluations"] for p in phases.values()) == 240 and phases["local"]["evaluations"] > 0
    assert len(report["convergence"]) == 240 and report["fitness_time_s"] <= report["time_s"]
    assert math.isfinite(report["f"]) and report["components"]["S_r"] == 1.0
    assert any("GoTo" in note for note in report["notes"])


def test_an_unknown_algorithm_is_refused():
    with pytest.raises(ValueError, match="unknown algorithm 'sa'"):
        synthesize(LIBRARY, OBJECTIVE, algorithm="sa", budget=10, seed=0)


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_algorithm_stops_at_the_target_income_as_at_the_end_of_its_budget(algorithm):
    full = synthesize(LIBRARY, OBJECTIVE, algorithm=algorithm, budget=60, seed=2)
    safe = [p.best_income for p in full.record if p.best_income is not None and math.isfinite(p.best_income)]
    target = safe[len(safe) // 2]                                         # reached somewhere in the run
    first = next(p.evaluations for p in full.record if p.best_income is not None and p.best_income >= target)
    seen = []
    result = synthesize(LIBRARY, OBJECTIVE, algorithm=algorithm, budget=60, seed=2, target_income=target,
                        on_record=seen.append)
    assert result.stop == "target" and result.target_income == target
    def trace(record):
        return [(p.evaluations, p.best_f, p.f) for p in record]

    assert result.evaluations == first == len(seen) and seen == result.record
    assert trace(result.record) == trace(full.record[:first])
    assert full.stop == "budget"


def test_an_interrupted_search_hands_back_its_best_so_far():
    calls = []

    class Interrupting:
        def evaluate(self, tree):
            calls.append(tree)
            if len(calls) == 5:
                raise KeyboardInterrupt
            return OBJECTIVE.evaluate(tree)

    with pytest.raises(SearchInterrupted) as info:
        synthesize(LIBRARY, Interrupting(), algorithm="mcts-qpso", budget=60, seed=2)
    result = info.value.result
    assert result.stop == "interrupted" and len(result.record) == 4
    assert result.evaluation.f == max(p.f for p in result.record)
    with pytest.raises(KeyboardInterrupt):                    # nothing evaluated yet: nothing to hand back
        synthesize(LIBRARY, type("Stop", (), {"evaluate": lambda self, t: (_ for _ in ()).throw(KeyboardInterrupt)})(),
                   algorithm="random", budget=5, seed=0)
