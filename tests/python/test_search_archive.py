"""Per-case scores, the case archive and lexicase selection, and the climb from an archived design."""

from __future__ import annotations

import numpy as np

from bt_synth import paths
from bt_synth.groot import read_tree_file, write_tree
from bt_synth.library import load_library
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.assembly import Design, Slot
from bt_synth.search.budget import Evaluation
from bt_synth.search.decision import parse_problem
from bt_synth.search.session import SearchSession
from bt_synth.search.synthetic import SyntheticObjective
from bt_synth.tree import BehaviorTree, Node

PROBLEM = parse_problem("decision:4:5x10")
LIBRARY = load_library(paths.DEFAULT_LIBRARY)


def slots_of(nodes: list[Node]) -> Design:
    return Design(slots=tuple(Slot(node.name, node, float(-k)) for k, node in enumerate(nodes)))


def test_a_decision_problem_scores_each_assignment_and_f_is_their_mean():
    problem = parse_problem("decision:0")
    default_only = BehaviorTree.single(Node.make(problem.action_id(problem.default)))
    evaluation = problem.evaluate(default_only)
    assert evaluation.cases is not None and len(evaluation.cases) == 2 ** problem.n_conditions
    assert list(evaluation.cases) == [1.0 if a == problem.default else 0.0 for a in problem.answer]
    assert float(np.mean(evaluation.cases)) == evaluation.f
    assert Evaluation.of(evaluation).cases == evaluation.cases


def test_the_archive_keeps_designs_no_other_is_as_good_as_on_every_case():
    session = SearchSession(PROBLEM.library, PROBLEM, budget=50, seed=0)
    session.archiving = True
    items = list(PROBLEM.optimal_tree().root.children)
    designs = [slots_of(items[:k]) for k in range(1, len(items) + 1)]       # each a prefix of the next
    designs.append(slots_of(items[1:]))                                    # the first rule left out
    evaluations = session.evaluate_designs(designs)
    kept = [e for _, _, e in session.archive]
    vectors = [np.asarray(e.cases) for e in kept]
    for i, v in enumerate(vectors):
        for j, w in enumerate(vectors):
            assert i == j or not (w >= v).all()                            # none dominated by another
    assert evaluations[-2] in kept and evaluations[-2].f == 1.0            # the optimum dominates all
    assert len(kept) == 1


def test_lexicase_picks_the_design_alone_right_on_a_case_whatever_its_total():
    def evaluation(cases):
        return Evaluation(f=float(np.mean(cases)), reward=float(np.mean(cases)), safe=True, cases=tuple(cases))

    wide = evaluation([1.0, 1.0, 1.0, 0.0])          # f 0.75
    narrow = evaluation([0.0, 0.0, 0.0, 1.0])        # f 0.25, alone right on the last case
    picks = set()
    for seed in range(20):
        session = SearchSession(PROBLEM.library, PROBLEM, budget=10, seed=seed)
        session.archiving = True
        session._archive(Design(), wide)
        session._archive(Design(), narrow)
        session._archive(Design(), evaluation([1.0, 0.0, 0.0, 0.0]))        # dominated: not kept
        assert [e for _, _, e in session.archive] == [wide, narrow]
        chosen = session.lexicase()
        assert chosen is not None
        picks.add(chosen[1].f)
        assert session.lexicase(exclude=wide.cases)[1] is narrow
    assert picks == {0.25, 0.75}


def test_the_archive_climb_changes_nothing_for_an_objective_without_per_case_scores():
    manual = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)
    objective = SyntheticObjective.coop_search_like(LIBRARY, manual=manual)
    plain = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=240, seed=2,
                       settings=SearchSettings(archive_climb=0))
    archived = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=240, seed=2,
                          settings=SearchSettings(archive_climb=64))
    assert write_tree(plain.tree, LIBRARY.catalogue) == write_tree(archived.tree, LIBRARY.catalogue)
    assert [p.f for p in plain.record] == [p.f for p in archived.record]
    assert archived.stats["rounds"] >= 2 and archived.stats["phases"]["archive"]["evaluations"] == 0


def test_the_archive_climb_spends_evaluations_and_the_same_seed_gives_the_same_run():
    problem = parse_problem("decision:5:4x6")

    class OneByOne:
        def evaluate(self, tree):
            return problem.evaluate(tree)

    settings = SearchSettings(archive_climb=32, rule_sweep=0)      # the rule phase would solve it before the climb
    batched = synthesize(problem.library, problem, algorithm="mcts-qpso", budget=400, seed=3, settings=settings)
    single = synthesize(problem.library, OneByOne(), algorithm="mcts-qpso", budget=400, seed=3, settings=settings)
    catalogue = problem.library.catalogue
    assert write_tree(batched.tree, catalogue) == write_tree(single.tree, catalogue)
    assert [(p.evaluations, p.best_f, p.f) for p in batched.record] == \
        [(p.evaluations, p.best_f, p.f) for p in single.record]
    assert batched.stats["phases"]["archive"]["evaluations"] > 0
