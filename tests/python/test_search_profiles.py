"""Case profiles of subtrees, the placements they predict, and the rule phase of MCTS-QPSO."""

from __future__ import annotations

import math

import numpy as np

from bt_synth import paths
from bt_synth.groot import read_tree_file, write_tree
from bt_synth.library import load_library
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.assembly import FALLBACK, SEQUENCE, Design, Slot
from bt_synth.search.decision import DecisionProblem, parse_problem
from bt_synth.search.mcts_qpso import RuleSweep, rule_phase
from bt_synth.search.profiles import ANSWERED, PASSED, CaseProfiles, one_branch_subtrees, placed, profiled_placements
from bt_synth.search.session import SearchSession
from bt_synth.search.synthetic import SyntheticObjective
from bt_synth.tree import Node

LIBRARY = load_library(paths.DEFAULT_LIBRARY)


def design_of(nodes: list[Node]) -> Design:
    return Design(slots=tuple(Slot(node.name, node, float(-k)) for k, node in enumerate(nodes)))


def rule_of(problem: DecisionProblem, subtree: Node) -> tuple[np.ndarray, int]:
    """(assignments on which a one-branch subtree's conditions hold, the index of its action)."""
    parts = subtree.children if subtree.children else (subtree,)
    *conditions, action = parts
    holds = np.ones(problem.truth.shape[0], dtype=bool)
    for condition in conditions:
        negated = condition.id == "Inverter"
        index = int((condition.children[0] if negated else condition).id[1:])
        holds &= ~problem.truth[:, index] if negated else problem.truth[:, index]
    return holds, int(action.id[1:])


def test_one_branch_subtrees_are_every_action_with_every_ordered_set_of_literals_fewest_first():
    problem = parse_problem("decision:7:5x10")
    session = SearchSession(problem.library, problem, budget=10, seed=0)
    grammar = session.grammar
    for subtask in grammar.subtasks:
        (pool,) = grammar.pools(subtask)
        k = len(pool.conditions)
        expected = len(pool.actions) * sum(math.comb(k, j) * 2 ** j for j in range(min(k, grammar.max_conditions) + 1))
        subtrees = one_branch_subtrees(grammar, subtask)
        assert len(subtrees) == expected
        assert len({s.canonical() for s in subtrees}) == expected
        lengths = [len(s.children) - 1 if s.children else 0 for s in subtrees]
        assert lengths == sorted(lengths)
        for subtree in subtrees:
            assert len(grammar.play(subtask, grammar.encode(subtask, subtree)).branches) == 1


def test_a_profile_learnt_in_front_says_where_the_subtree_answers_and_how_each_case_scores():
    problem = parse_problem("decision:3:5x10")
    session = SearchSession(problem.library, problem, budget=10 ** 6, seed=0)
    session.profiles = CaseProfiles()
    context = design_of(list(problem.optimal_tree().root.children))
    rng = np.random.default_rng(0)
    for subtask in session.grammar.subtasks:
        subtrees = one_branch_subtrees(session.grammar, subtask)
        for k in rng.choice(len(subtrees), size=min(5, len(subtrees)), replace=False):
            subtree = subtrees[int(k)]
            session.evaluate_designs([placed(context, subtask, subtree, 0)])
            profile = session.profiles.get(subtask, subtree)
            assert profile is not None and profile.complete
            holds, action = rule_of(problem, subtree)
            assert ((profile.answered == ANSWERED) == holds).all()
            assert ((profile.answered == PASSED) == ~holds).all()
            assert (profile.score[holds] == (problem.answer[holds] == action)).all()


def test_placing_before_a_first_slot_fused_by_sequence_keeps_that_slot_an_item_of_its_own():
    problem = parse_problem("decision:3:5x10")
    items = list(problem.optimal_tree().root.children)
    context = design_of(items[1:])
    first = context.ordered()[0]
    context = Design(slots=tuple(Slot(s.subtask, s.subtree, s.priority, SEQUENCE if s is first else s.fusion)
                                 for s in context.slots))
    moved = placed(context, items[0].name, items[0], 0)
    order = moved.ordered()
    assert order[0].subtask == items[0].name and order[1].subtask == first.subtask
    assert all(slot.fusion == FALLBACK for slot in order)
    assert problem.evaluate(SearchSession(problem.library, problem, budget=10, seed=0).assembler.tree(moved)).f == 1.0


def test_profiled_placements_are_lower_bounds_of_their_evaluations_and_exact_for_a_new_subtask():
    problem = parse_problem("decision:13:5x10")
    session = SearchSession(problem.library, problem, budget=10 ** 6, seed=0)
    session.profiles = CaseProfiles()
    grammar = session.grammar
    rng = np.random.default_rng(2)
    compared = exact = 0
    for _ in range(12):
        subtasks = [str(s) for s in rng.permutation(list(grammar.subtasks))]
        count = int(rng.integers(3, len(subtasks)))
        context = Design(slots=tuple(Slot(s, grammar.decode(grammar.random_subtree(s, rng)), float(count - k))
                                     for k, s in enumerate(subtasks[:count])))
        here = session.evaluate_designs([context])[0]
        for subtask in subtasks:
            subtrees = one_branch_subtrees(grammar, subtask)
            probes = [placed(context, subtask, subtrees[int(k)], 0)
                      for k in rng.choice(len(subtrees), size=min(6, len(subtrees)), replace=False)]
            session.evaluate_designs(probes)
        for value, subtask, subtree, rank in profiled_placements(context, here, session.profiles, ties=True)[:30]:
            evaluation = problem.evaluate(session.assembler.tree(placed(context, subtask, subtree, rank)))
            assert sum(evaluation.cases) >= value - 1e-9
            if context.slot(subtask) is None:
                assert sum(evaluation.cases) == value
                exact += 1
            compared += 1
    assert compared > 100 and exact > 10


def test_the_rule_phase_puts_back_a_rule_missing_from_the_optimum_where_it_belongs():
    restored = 0
    for seed in range(6):
        problem = parse_problem(f"decision:{seed}:5x10")
        items = list(problem.optimal_tree().root.children)
        for missing in range(1, len(items) - 1):
            session = SearchSession(problem.library, problem, budget=10 ** 6, seed=0,
                                    settings=SearchSettings(rule_sweep=10 ** 5))
            session.profiles = CaseProfiles()
            held = design_of(items[:missing] + items[missing + 1:])
            if session.evaluate_designs([held])[0].f == 1.0:
                continue                                       # the rule decides nothing the others leave
            rule_phase(session, None, RuleSweep(session))
            assert session.best_f == 1.0
            restored += 1
    assert restored >= 10


def test_the_rule_phase_changes_nothing_for_an_objective_without_per_case_reach():
    manual = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)
    objective = SyntheticObjective.coop_search_like(LIBRARY, manual=manual)
    without = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=240, seed=2,
                         settings=SearchSettings(rule_sweep=0))
    with_rules = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=240, seed=2)
    assert write_tree(without.tree, LIBRARY.catalogue) == write_tree(with_rules.tree, LIBRARY.catalogue)
    assert [(p.evaluations, p.f) for p in without.record] == [(p.evaluations, p.f) for p in with_rules.record]
    assert without.stats == with_rules.stats and "rules" not in with_rules.stats["phases"]


def test_the_rule_phase_spends_evaluations_on_a_decision_problem_and_the_same_seed_gives_the_same_run():
    problem = parse_problem("decision:2:5x10")
    runs = [synthesize(problem.library, problem, algorithm="mcts-qpso", budget=600, seed=4) for _ in range(2)]
    assert runs[0].stats["phases"]["rules"]["evaluations"] > 0
    assert [(p.evaluations, p.f) for p in runs[0].record] == [(p.evaluations, p.f) for p in runs[1].record]
    assert runs[0].tree.canonical() == runs[1].tree.canonical()
