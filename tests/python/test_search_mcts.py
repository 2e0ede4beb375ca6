"""MCTS over subtask subtrees (paper Alg. 4, Eq. 1): selection, expansion, simulation, backup, top-K."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.library import load_library
from bt_synth.search.budget import BudgetExhausted, Evaluation
from bt_synth.search.grammar import Grammar
from bt_synth.search.mcts import SearchNode, SubtreeSearch
from bt_synth.tree import Node

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
GRAMMAR = Grammar(LIBRARY)


def reward_for(action: str, subtask: str | None = None):
    """A toy problem: reward 1 for a subtree holding `action` (in `subtask`), else 0.1."""

    def evaluate(st: str, subtree: Node) -> Evaluation:
        hit = any(n.id == action for n in subtree.walk()) and (subtask is None or st == subtask)
        value = 1.0 if hit else 0.1
        return Evaluation(f=value, reward=value, safe=True)

    return evaluate


def test_uct_is_the_mean_reward_plus_the_exploration_term_of_eq1():
    node = SearchNode(key="x", state=None, visits=4, total=2.0)
    assert node.uct(parent_visits=20, exploration=0.7) == pytest.approx(0.5 + 0.7 * math.sqrt(math.log(20) / 4))
    assert SearchNode(key="y", state=None).uct(20, 0.7) == math.inf


def test_the_root_expands_every_subtask_before_selecting_among_them_by_uct():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(0))
    firsts = []
    for _ in range(4):
        path = search.select()
        firsts.append(path[1].key)
        for node in path:
            node.add(0.5)
    assert sorted(firsts) == sorted(GRAMMAR.subtasks)
    path = search.select()
    assert path[1].key in GRAMMAR.subtasks and len(path) == 3          # then one grammar move below it


def test_one_iteration_backs_up_one_visit_the_reward_and_the_best_along_its_path():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(1))
    candidate, evaluation = search.iterate(lambda st, sub: Evaluation(f=2.0, reward=0.8, safe=True))
    assert search.root.visits == 1 and search.root.mean == pytest.approx(0.8) and search.root.best == 0.8
    (child,) = search.root.children.values()                     # expansion added one node: a subtask
    assert child.visits == 1 and child.total == pytest.approx(0.8) and not child.children
    assert candidate.visits == 1 and candidate.best_f == 2.0 and candidate.mean == pytest.approx(0.8)
    search.iterate(lambda st, sub: Evaluation(f=-math.inf, reward=0.0, safe=False))
    assert search.root.visits == 2 and search.root.mean == pytest.approx(0.4) and search.root.best == 0.8


def test_simulation_completes_the_partial_subtree_the_selection_reached():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(2))
    seen = []
    for _ in range(30):
        candidate, _ = search.iterate(lambda st, sub: seen.append((st, sub)) or Evaluation(0.5, 0.5, True))
        assert GRAMMAR.play(candidate.subtask, candidate.moves).done
        assert GRAMMAR.decode(GRAMMAR.play(candidate.subtask, candidate.moves)) == candidate.subtree
    assert all(sub == GRAMMAR.decode(GRAMMAR.play(st, GRAMMAR.encode(st, sub))) for st, sub in seen)


def test_visits_concentrate_on_the_subtask_and_the_moves_that_earn_reward():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(3), exploration=0.3)
    evaluate = reward_for("AvoidObstacle", subtask="ME")
    for _ in range(400):
        search.iterate(evaluate)
    visits = {k: c.visits for k, c in search.root.children.items()}
    assert max(visits, key=visits.get) == "ME" and visits["ME"] > 0.6 * sum(visits.values())
    (best,) = search.top("ME", 1)
    assert best.best_f == 1.0 and any(n.id == "AvoidObstacle" for n in best.subtree.walk())
    me = search.root.children["ME"]
    actions = {}
    for group_move, group_node in me.children.items():
        for action_move, action_node in group_node.children.items():
            leaf = GRAMMAR.pools("ME")[group_move.index].actions[action_move.index]
            actions[leaf.id] = actions.get(leaf.id, 0) + action_node.visits
    assert actions["AvoidObstacle"] > max(v for k, v in actions.items() if k != "AvoidObstacle")


def test_top_k_ranks_by_best_f_then_mean_reward_then_first_found():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(4))
    values = iter([0.2, 0.9, 0.9, 0.4] * 50)
    for _ in range(60):
        search.iterate(lambda st, sub: (lambda v: Evaluation(v, v, True))(next(values)))
    for subtask in GRAMMAR.subtasks:
        ranked = search.top(subtask, 5)
        keys = [(-c.best_f, -c.mean, c.order) for c in ranked]
        assert keys == sorted(keys)
        assert len(ranked) <= 5


def test_an_external_result_is_backed_up_along_the_subtrees_moves_as_far_as_the_tree_reaches():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(5))
    for _ in range(40):
        search.iterate(lambda st, sub: Evaluation(0.5, 0.5, True))
    candidate = search.top("TS", 1)[0]
    node = search.root.children["TS"]
    path = [node]
    for move in candidate.moves:
        if move not in node.children:
            break
        node = node.children[move]
        path.append(node)
    before = [n.visits for n in path]
    root_before = search.root.visits
    search.back_up("TS", candidate.subtree, Evaluation(f=3.0, reward=1.0, safe=True))
    assert [n.visits for n in path] == [v + 1 for v in before]
    assert search.root.visits == root_before + 1
    assert candidate.best_f == 3.0 and candidate.best_reward == 1.0


def test_backing_up_a_subtree_never_simulated_registers_it_as_a_candidate():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(6))
    subtree = GRAMMAR.decode(GRAMMAR.random_subtree("PT", np.random.default_rng(9)))
    search.back_up("PT", subtree, Evaluation(f=1.5, reward=0.7, safe=True))
    (candidate,) = search.top("PT", 3)
    assert candidate.subtree == subtree and candidate.visits == 1


def test_an_exhausted_budget_during_simulation_leaves_the_statistics_untouched():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(7))
    search.iterate(lambda st, sub: Evaluation(0.5, 0.5, True))

    def spent(st, sub):
        raise BudgetExhausted("spent")

    with pytest.raises(BudgetExhausted):
        search.iterate(spent)
    assert search.root.visits == 1 and search.iterations == 1
    assert sum(len(t) for t in search.candidates.values()) == 1


def test_the_same_seed_gives_the_same_search_tree():
    def run(seed):
        search = SubtreeSearch(GRAMMAR, np.random.default_rng(seed))
        evaluate = reward_for("Search")
        return [search.iterate(evaluate)[0].subtree.canonical() for _ in range(50)]

    assert run(8) == run(8)
    assert run(8) != run(9)
