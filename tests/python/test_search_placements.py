"""Per-case reach and the placements of a subtree predicted from its evaluation in front."""

from __future__ import annotations

import numpy as np

from bt_synth import paths
from bt_synth.groot import read_tree_file, write_tree
from bt_synth.library import load_library
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.assembly import FALLBACK, SEQUENCE, Design, Slot
from bt_synth.search.budget import Evaluation
from bt_synth.search.decision import parse_problem
from bt_synth.search.session import SearchSession
from bt_synth.search.synthetic import SyntheticObjective
from bt_synth.tree import BehaviorTree, Node

LIBRARY = load_library(paths.DEFAULT_LIBRARY)


def design_of(nodes: list[Node]) -> Design:
    return Design(slots=tuple(Slot(node.name, node, float(-k)) for k, node in enumerate(nodes)))


def test_per_case_reach_names_the_assignments_on_which_each_named_subtree_was_ticked():
    problem = parse_problem("decision:0")
    first, second = problem.optimal_tree().root.children[:2]
    tree = BehaviorTree.single(Node.make("ReactiveFallback", first, second, name="Mission"))
    evaluation = problem.evaluate(tree)
    assert evaluation.case_reached is not None
    everything = frozenset(range(2 ** problem.n_conditions))
    assert evaluation.case_reached[first.name] == everything
    fired = frozenset(int(k) for k in np.flatnonzero(problem.rules[0].holds(problem.truth)))
    assert evaluation.case_reached[second.name] == everything - fired     # the first rule answers the rest
    assert Evaluation.of(evaluation).case_reached == evaluation.case_reached


def test_a_placement_predicted_from_the_evaluation_in_front_scores_what_its_evaluation_says():
    problem = parse_problem("decision:13:5x10")
    session = SearchSession(problem.library, problem, budget=10 ** 6, seed=0)
    grammar = session.grammar
    rng = np.random.default_rng(1)
    compared = 0
    for _ in range(40):
        subtasks = [str(s) for s in rng.permutation(list(grammar.subtasks))]
        count = int(rng.integers(3, len(subtasks)))
        context = Design(slots=tuple(Slot(s, grammar.decode(grammar.random_subtree(s, rng)), float(count - k))
                                     for k, s in enumerate(subtasks[:count])))
        here = problem.evaluate(session.assembler.tree(context))
        subtask = subtasks[int(rng.integers(len(subtasks)))]
        subtree = grammar.decode(grammar.random_subtree(subtask, rng))
        front = problem.evaluate(session.assembler.tree(session.moved_first(context, subtask, subtree)))
        order = context.ordered()
        own = next((k for k, slot in enumerate(order) if slot.subtask == subtask), len(order))
        for rank in range(1, own):
            reached = here.case_reached.get(order[rank].subtask, frozenset())
            predicted = [m if c in reached else t for c, (m, t) in enumerate(zip(front.cases, here.cases))]
            placed = problem.evaluate(session.assembler.tree(session.placed(context, subtask, subtree, rank)))
            assert list(placed.cases) == predicted
            compared += 1
    assert compared > 40


def test_a_rule_that_belongs_between_others_is_placed_there_from_its_evaluation_in_front():
    found = 0
    for seed in range(12):
        problem = parse_problem(f"decision:{seed}:5x10")
        session = SearchSession(problem.library, problem, budget=10 ** 6, seed=0)
        items = list(problem.optimal_tree().root.children)
        late = items[:1] + items[2:-1] + [items[1], items[-1]]         # the second rule moved before the default
        context = design_of(late)
        here = session.evaluate_designs([context])[0]
        session.adopt(context, here)
        moved = items[1]
        front = session.evaluate_designs([session.moved_first(context, moved.name, moved)])[0]
        if here.f == 1.0 or front.f == 1.0:
            continue                                                   # the rule's place does not matter here
        found += 1
        rank = session.predicted_rank(context, here, moved.name, front, [here, front])
        assert rank is not None
        placed = session.evaluate_designs([session.placed(context, moved.name, moved, rank)])[0]
        assert placed.f == 1.0
    assert found >= 3


def test_predicted_placements_change_nothing_for_an_objective_without_per_case_reach():
    manual = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)
    objective = SyntheticObjective.coop_search_like(LIBRARY, manual=manual)
    plain = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=240, seed=2,
                       settings=SearchSettings(predicted_placements=False))
    predicted = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=240, seed=2,
                           settings=SearchSettings(predicted_placements=True))
    assert write_tree(plain.tree, LIBRARY.catalogue) == write_tree(predicted.tree, LIBRARY.catalogue)
    assert [p.f for p in plain.record] == [p.f for p in predicted.record]


def test_mcts_placements_before_a_first_slot_fused_by_sequence_keep_that_slot_an_item_of_its_own():
    problem = parse_problem("decision:3:5x10")
    session = SearchSession(problem.library, problem, budget=10, seed=0)
    items = list(problem.optimal_tree().root.children)
    context = design_of(items[1:])
    first = context.ordered()[0]
    context = Design(slots=tuple(Slot(s.subtask, s.subtree, s.priority, SEQUENCE if s is first else s.fusion)
                                 for s in context.slots))
    moved = session.moved_first(context, items[0].name, items[0])
    assert [slot.subtask for slot in moved.ordered()[:2]] == [items[0].name, first.subtask]
    assert all(slot.fusion == FALLBACK for slot in moved.ordered())
    assert moved in session.placements(items[0].name, items[0], context)       # a new subtask that declines: first
    assert problem.evaluate(session.assembler.tree(moved)).f == 1.0
