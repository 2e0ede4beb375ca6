"""Decision problems: seeded instances, their libraries, scoring by ticking, the optimal tree."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth.errors import InputError
from bt_synth.groot import write_tree
from bt_synth.library import parse_library
from bt_synth.search import ALGORITHMS, synthesize
from bt_synth.search.assembly import Assembler
from bt_synth.search.budget import Evaluation
from bt_synth.search.decision import parse_problem
from bt_synth.search.grammar import Grammar
from bt_synth.search.mcts import SubtreeSearch
from bt_synth.tree import BehaviorTree, Node

SPECS = [f"decision:{seed}" for seed in range(5)] + [f"decision:{seed}:5x10" for seed in range(5)] + \
    ["decision:3:6x12", "decision:1:3x4", "decision:2:4x7"]


@pytest.mark.parametrize("spec", SPECS)
def test_the_optimal_tree_answers_every_assignment_and_lies_in_the_grouped_grammar(spec):
    problem = parse_problem(spec)
    tree = problem.optimal_tree()
    evaluation = problem.evaluate(tree)
    assert evaluation.f == problem.optimum_f == 1.0 and evaluation.income == 1.0 and evaluation.safe
    grammar = Grammar(problem.library)
    for item in tree.root.children:
        grammar.encode(item.name, item)                    # raises if the grammar cannot build it
    assert Assembler(grammar).wrap(tree.root.children).canonical() == tree.canonical()


def test_the_same_spec_gives_the_same_instance_and_different_seeds_differ():
    a, b = parse_problem("decision:4:5x10"), parse_problem("decision:4:5x10")
    assert a.library_yaml == b.library_yaml and a.describe() == b.describe()
    assert len({parse_problem(f"decision:{s}:5x10").describe() for s in range(10)}) == 10


@pytest.mark.parametrize("spec", ["decision:0", "decision:6:5x10", "decision:2:6x12"])
def test_instances_have_distractors_a_default_and_groups_that_hide_the_answer(spec):
    problem = parse_problem(spec)
    library = problem.library
    assert problem.distractors and set(problem.answer) <= {r.action for r in problem.rules} | {problem.default}
    assert not set(problem.distractors) & set(problem.answer)              # a distractor is never right
    assert (problem.answer == problem.default).any()
    assert any(not group.conditions for group in library.groups.values())  # the default branch group
    in_groups = {a for g in library.groups.values() for a in g.actions}
    assert {problem.action_id(d) for d in problem.distractors} <= in_groups
    assert all(len(rule.literals) >= 1 for rule in problem.rules)


def test_a_tree_is_scored_by_the_first_action_it_runs_on_each_assignment():
    problem = parse_problem("decision:0")
    default_only = BehaviorTree.single(Node.make(problem.action_id(problem.default)))
    share = float((problem.answer == problem.default).mean())
    assert problem.evaluate(default_only).f == pytest.approx(share)
    distractor = BehaviorTree.single(Node.make(problem.action_id(problem.distractors[0])))
    assert problem.evaluate(distractor).f == 0.0
    nothing = BehaviorTree.single(Node.make("ReactiveSequence", Node.make("c0"), Node.make("Inverter", Node.make("c0")),
                                            Node.make(problem.action_id(problem.default))))
    evaluation = problem.evaluate(nothing)
    assert evaluation.f == 0.0 and evaluation.components["answered"] == 0


def test_evaluations_report_which_named_subtrees_the_tick_reached():
    problem = parse_problem("decision:0")
    tree = problem.optimal_tree()
    first = tree.root.children[0]
    shadowing = Node.make(problem.action_id(problem.default), name="Shadow")
    shadowed = BehaviorTree.single(Node.make("ReactiveFallback", shadowing, first, name="Mission"))
    evaluation = problem.evaluate(shadowed)
    assert evaluation.ran("Shadow") and not evaluation.ran(first.name)
    assert problem.evaluate_many([tree, shadowed])[1].f == evaluation.f


@pytest.mark.parametrize("spec, message", [
    ("decision:x", "unknown problem 'decision:x': expected decision:SEED or decision:SEED:CxA"),
    ("decision:1:9x5", "problem 'decision:1:9x5': 9 conditions; a decision problem has 3 to 6"),
    ("decision:1:4x20", "problem 'decision:1:4x20': 20 actions; a decision problem has 4 to 12"),
    ("maze:1", "unknown problem 'maze:1'"),
])
def test_a_bad_spec_is_an_input_error_naming_it(spec, message):
    with pytest.raises(InputError) as info:
        parse_problem(spec)
    assert message in str(info.value)


# --------------------------------------------------------------------------- search on decision problems


class OneByOne:
    """The problem without its evaluate_many: the budget must fall back to evaluate, one by one."""

    def __init__(self, problem):
        self.problem = problem

    def evaluate(self, tree):
        return self.problem.evaluate(tree)


def evaluations_to_optimum(result, optimum):
    return next((p.evaluations for p in result.record if p.best_f >= optimum), None)


def test_mcts_qpso_finds_the_optimum_of_small_random_instances():
    found = []
    for seed in range(3):
        problem = parse_problem(f"decision:{seed}:3x4")
        result = synthesize(problem.library, problem, algorithm="mcts-qpso", budget=1000, seed=seed)
        found.append(evaluations_to_optimum(result, problem.optimum_f))
        assert result.evaluations <= 1000
    assert sum(n is not None for n in found) >= 2, found


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_a_run_is_the_same_whether_the_evaluator_takes_batches_or_single_trees(algorithm):
    problem = parse_problem("decision:5:4x6")
    batched = synthesize(problem.library, problem, algorithm=algorithm, budget=150, seed=3)
    single = synthesize(problem.library, OneByOne(problem), algorithm=algorithm, budget=150, seed=3)
    assert write_tree(batched.tree, problem.library.catalogue) == write_tree(single.tree, problem.library.catalogue)
    assert [(p.evaluations, p.best_f, p.f) for p in batched.record] == \
        [(p.evaluations, p.best_f, p.f) for p in single.record]
    assert batched.evaluations == single.evaluations <= 150 and batched.cache_hits == single.cache_hits


def test_random_search_runs_on_the_flat_grammar_of_a_library_without_groups():
    problem = parse_problem("decision:2")
    flat = parse_library("\n".join(line for line in problem.library_yaml.split("groups:")[0].splitlines()) + "\n")
    assert not flat.groups
    result = synthesize(flat, problem, algorithm="random-flat", budget=60, seed=1)
    assert result.evaluations == 60 and result.evaluation.f > 0
    with pytest.raises(InputError, match="no groups and subtasks"):
        synthesize(flat, problem, algorithm="random", budget=60, seed=1)


def test_an_unreached_subtree_gets_neither_credit_nor_blame_in_the_mcts_statistics():
    problem = parse_problem("decision:0")
    grammar = Grammar(problem.library)
    search = SubtreeSearch(grammar, np.random.default_rng(0))
    for _ in range(5):
        search.iterate(lambda st, sub: Evaluation(f=0.5, reward=0.5, safe=True))
    means = {k: (c.visits, c.mean) for k, c in search.root.children.items()}
    (simulation,) = search.ask(1)
    search.tell(simulation, Evaluation(f=0.0, reward=0.0, safe=True, reached=frozenset({"Mission"})))
    node = simulation.path[1]
    assert node.visits == means.get(node.key, (0, 0.5))[0] + 1 and node.mean == pytest.approx(0.5)
    assert search.unreached == 1
