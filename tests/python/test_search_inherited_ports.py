"""Tuned port values carried to subtrees new to the context (`SearchSettings.inherit_ports`)."""

from __future__ import annotations

from bt_synth import paths
from bt_synth.library import load_library
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.assembly import Design, Slot
from bt_synth.search.budget import Evaluation
from bt_synth.search.decision import parse_problem
from bt_synth.search.grammar import ACTION_MOVE, END, GROUP, Grammar, Move
from bt_synth.search.session import SearchSession

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
GRAMMAR = Grammar(LIBRARY)


def _alone(subtask: str, action: str, nth: int = 0):
    """A subtree of `subtask` holding one branch: `action` alone (the `nth` pool item of that id)."""
    pools = GRAMMAR.pools(subtask)
    items = [(g, k) for g, pool in enumerate(pools) for k, a in enumerate(pool.actions) if a.id == action]
    group, index = items[nth]
    return GRAMMAR.decode(GRAMMAR.play(subtask, [Move(GROUP, group), Move(ACTION_MOVE, index), Move(END)]))


class Recording:
    """Scores the first tree 1.0 (the incumbent), every later one 0.5, and keeps the trees it was asked about."""

    def __init__(self):
        self.trees = []

    def evaluate(self, tree):
        self.trees.append(tree)
        return Evaluation(f=1.0 if len(self.trees) == 1 else 0.5, reward=0.5, safe=True)


def _speeds(tree, leaf: str) -> list[float]:
    return [float(dict(n.ports)["speed"]) for n in tree.root.walk() if n.id == leaf]


def _session(mode: str) -> tuple[SearchSession, Recording]:
    objective = Recording()
    session = SearchSession(LIBRARY, objective, budget=50, seed=0, settings=SearchSettings(inherit_ports=mode))
    incumbent = Design(slots=(Slot("TS", _alone("TS", "ZSearch"), 2.0), Slot("PT", _alone("PT", "Pursue"), 1.0)),
                       ports=(("TS", "ZSearch", "speed", "1.75"),))
    session.evaluate_design(incumbent)
    return session, objective


def test_a_search_action_new_to_the_slot_takes_the_tuned_speed_of_the_search_it_replaces():
    for mode, partition, pursue in (("quantity", 1.75, 2.0), ("id", 2.0, 2.0), ("off", 2.0, 2.0)):
        session, objective = _session(mode)
        session.evaluate_subtree("TS", _alone("TS", "PartitionSearch"))       # an MCTS simulation in context
        tree = objective.trees[-1]
        assert _speeds(tree, "PartitionSearch") == [partition], mode
        assert _speeds(tree, "Pursue") == [pursue], mode       # a pursuit speed is another quantity


def test_a_leaf_id_the_incumbent_tuned_in_one_slot_starts_at_that_value_in_another():
    for mode, carried in (("id", 2.0), ("off", 2.5)):
        objective = Recording()
        session = SearchSession(LIBRARY, objective, budget=50, seed=0, settings=SearchSettings(inherit_ports=mode))
        session.evaluate_design(Design(slots=(Slot("TS", _alone("TS", "Accelerate"), 1.0),),
                                       ports=(("TS", "Accelerate", "max_speed", "2.0"),)))
        session.evaluate_subtree("PT", _alone("PT", "Accelerate"))
        values = [float(dict(n.ports)["max_speed"]) for n in objective.trees[-1].root.walk() if n.id == "Accelerate"]
        assert sorted(values) == sorted([2.0, carried]), mode


def test_the_incumbents_own_leaves_and_values_a_design_sets_are_kept():
    session, _ = _session("quantity")
    stepped = Design(slots=session.context.slots, ports=(("TS", "ZSearch", "speed", "1.5"),))
    assert session.inherited(stepped) == stepped          # a port step back to the default is not undone
    untuned = Design(slots=session.context.slots)
    assert session.inherited(untuned) == untuned          # the leaves the incumbent holds are not new
    both = Design(slots=(Slot("TS", _alone("TS", "PartitionSearch"), 2.0),), ports=(("TS", "PartitionSearch",
                                                                                    "speed", "2.25"),))
    assert session.inherited(both) == both


def test_inherited_ports_leave_a_decision_run_unchanged():
    problem = parse_problem("decision:5:4x8")              # a library without tunable ports
    runs = [synthesize(problem.library, problem, algorithm="mcts-qpso", budget=300, seed=1,
                       settings=SearchSettings(inherit_ports=mode)) for mode in ("quantity", "off")]
    assert runs[0].tree.canonical() == runs[1].tree.canonical()
    assert [p.f for p in runs[0].record] == [p.f for p in runs[1].record]
