"""Search settings kept for experiments (off by default): what each one changes, and that runs stay reproducible."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth.groot import write_tree
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.assembly import Design, Slot
from bt_synth.search.budget import Evaluation
from bt_synth.search.decision import parse_problem
from bt_synth.search.grammar import CONDITION_MOVE, Grammar
from bt_synth.search.mcts import SubtreeSearch
from bt_synth.search.session import SearchSession

PROBLEM = parse_problem("decision:4:5x10")
GRAMMAR = Grammar(PROBLEM.library)


def test_balanced_selection_gives_every_subtask_its_turn_whatever_its_rewards():
    search = SubtreeSearch(GRAMMAR, np.random.default_rng(0), balanced=True)
    favourite = GRAMMAR.subtasks[0]
    for _ in range(70):
        (simulation,) = search.ask(1)
        value = 1.0 if simulation.subtask == favourite else 0.0
        search.tell(simulation, Evaluation(f=value, reward=value, safe=True))
    open_children = [c for c in search.root.children.values() if not c.exhausted]      # a spent one drops out
    visits = [c.visits for c in open_children]
    assert len(open_children) >= 5 and max(visits) - min(visits) <= 1
    greedy = SubtreeSearch(GRAMMAR, np.random.default_rng(0))
    for _ in range(70):
        (simulation,) = greedy.ask(1)
        value = 1.0 if simulation.subtask == favourite else 0.0
        greedy.tell(simulation, Evaluation(f=value, reward=value, safe=True))
    assert greedy.root.children[favourite].visits > max(visits)      # Eq. 1 follows the reward


def test_even_ends_makes_random_branches_shorter_and_keeps_them_in_the_grammar():
    def conditions(even: bool) -> float:
        rng = np.random.default_rng(1)
        counts = []
        for _ in range(300):
            for subtask in GRAMMAR.subtasks:
                state = GRAMMAR.random_completion(GRAMMAR.initial_state(subtask), rng, even_ends=even)
                node = GRAMMAR.decode(state)
                GRAMMAR.encode(subtask, node)                     # raises if outside the grammar
                counts.append(sum(m.kind == CONDITION_MOVE for m in state.moves) / max(len(state.branches), 1))
        return float(np.mean(counts))

    assert conditions(True) < conditions(False)


def test_an_earlier_placement_stands_somewhere_before_the_slot_not_only_first():
    items = list(PROBLEM.optimal_tree().root.children)
    context = Design(slots=tuple(Slot(item.name, item, float(-k)) for k, item in enumerate(items)))
    rule = items[4]
    ranks = set()
    for seed in range(12):
        session = SearchSession(PROBLEM.library, PROBLEM, budget=10, seed=seed,
                                settings=SearchSettings(earlier_placements=True))
        tried = session.placements(rule.name, rule, context)
        assert len(tried) == 2 and tried[0] == context.with_subtree(rule.name, rule)
        ranks.add([s.subtask for s in tried[1].ordered()].index(rule.name))
    assert ranks <= {0, 1, 2, 3} and len(ranks) > 1


@pytest.mark.parametrize("field", ["balanced_subtasks", "even_ends", "earlier_placements"])
def test_each_experiment_gives_the_same_tree_for_the_same_seed_with_or_without_batches(field):
    problem = parse_problem("decision:5:4x6")

    class OneByOne:
        def evaluate(self, tree):
            return problem.evaluate(tree)

    settings = SearchSettings(**{field: True})
    batched = synthesize(problem.library, problem, algorithm="mcts-qpso", budget=150, seed=3, settings=settings)
    single = synthesize(problem.library, OneByOne(), algorithm="mcts-qpso", budget=150, seed=3, settings=settings)
    catalogue = problem.library.catalogue
    assert write_tree(batched.tree, catalogue) == write_tree(single.tree, catalogue)
    assert [(p.evaluations, p.best_f, p.f) for p in batched.record] == \
        [(p.evaluations, p.best_f, p.f) for p in single.record]
