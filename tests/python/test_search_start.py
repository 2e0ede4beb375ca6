"""Start designs: a known tree read back into the search space and evaluated before the search runs."""

from __future__ import annotations

from dataclasses import replace

import pytest

from bt_synth import paths
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.search import ALGORITHMS, synthesize
from bt_synth.search.assembly import Assembler, Design, Slot, _flat
from bt_synth.search.grammar import ACTION_MOVE, CONDITION_MOVE, END, GROUP, STOP, Grammar, Move
from bt_synth.search.synthetic import SyntheticObjective
from bt_synth.tree import BehaviorTree, Node

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
ASSEMBLER = Assembler(Grammar(LIBRARY))
MANUAL = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)
OBJECTIVE = SyntheticObjective.coop_search_like(LIBRARY, manual=MANUAL)


def test_the_hand_designed_coop_search_tree_is_read_back_into_the_design_that_assembles_into_it():
    design = ASSEMBLER.design_of(MANUAL)
    assert design is not None
    assert [s.subtask for s in design.ordered()] == ["ME", "TE", "TS"]
    # its port values are the tree's: the search speed, the look-ahead, the guard's clearance
    assert ("TS", "Search", "speed", "2.0") in design.ports and ("ME", "ObstacleAhead", "range", "50.0") in design.ports
    assembled = ASSEMBLER.tree(design)
    assert _flat(assembled.root).canonical() == _flat(MANUAL.root).canonical()


def test_a_designed_tree_is_read_back_with_its_guard_block_and_tuned_ports():
    design = ASSEMBLER.design_of(MANUAL)
    assert design is not None
    faster = {("Search", "speed"): "2.4"}
    tuned = replace(design, ports=tuple((s, leaf, port, faster.get((leaf, port), text))
                                        for s, leaf, port, text in design.ports))
    tree = ASSEMBLER.tree(tuned)
    again = ASSEMBLER.design_of(tree)
    assert again is not None and ASSEMBLER.tree(again).canonical() == tree.canonical()


def _subtree(subtask: str, branches: list[tuple[str, str, list[str]]]) -> Node:
    """The grammar's subtree of `subtask` with the given (group, action, conditions) branches ('!' inverts)."""
    grammar = ASSEMBLER.grammar
    pools = grammar.pools(subtask)
    state = grammar.initial_state(subtask)
    for group, action, conditions in branches:
        index = next(i for i, pool in enumerate(pools) if pool.id == group)
        pool = pools[index]
        state = grammar.apply(state, Move(GROUP, index))
        state = grammar.apply(state, Move(ACTION_MOVE, next(i for i, a in enumerate(pool.actions) if a.key == action)))
        for condition in conditions:
            key = condition.lstrip("!")
            state = grammar.apply(state, Move(CONDITION_MOVE, next(i for i, c in enumerate(pool.conditions)
                                                                   if c.key == key), condition.startswith("!")))
        state = grammar.apply(state, Move(END))
    if not state.done:
        state = grammar.apply(state, Move(STOP))
    return grammar.decode(state)


def test_a_subtree_whose_committed_branch_stands_among_others_is_read_back_under_the_root():
    # PT's strike branch is written as a plain Sequence (committed: Strike needs no guard) inside PT's own
    # ReactiveFallback, which stands under the root beside other slots; reading it back must undo the
    # commitment there too (it did only for branches directly under the root, so such a tree had no design)
    slots = [("ME", [("evade_obstacle", "AvoidObstacle", ["ObstacleAhead"])]),
             ("PT", [("strike", "Strike", ["InStrikeRange", "CapacityLeft", "IsEnemy"]),
                     ("pursue", "Pursue[guidance=pure]", ["InPursueRange", "CapacityLeft", "InSafeDomain"])]),
             ("TE", [("judge_threat", "EvadeThreat", ["JudgeTargetType[type=enemy]", "!CapacityLeft"])]),
             ("TS", [("return_home", "Hold", [])])]
    design = Design(slots=tuple(Slot(subtask, _subtree(subtask, branches), float(len(slots) - k))
                                for k, (subtask, branches) in enumerate(slots)),
                    ports=(("PT", "Pursue", "lead_time", "3.0"),))
    tree = ASSEMBLER.tree(design)
    assert any(n.id == "Sequence" and n.children[-1].id == "Strike" for n in tree.root.walk())
    again = ASSEMBLER.design_of(tree)
    assert again is not None
    assert [s.subtask for s in again.ordered()] == ["ME", "PT", "TE", "TS"]
    assert ("PT", "Pursue", "lead_time", "3.0") in again.ports
    assert ASSEMBLER.tree(again).canonical() == tree.canonical()


def test_a_tree_the_grammar_cannot_express_has_no_design():
    # the adversarial tree nests a Fallback of pursuit and evasion inside a branch: no grammar branch does that
    adversarial = read_tree_file(paths.TREES_DIR / "adversarial_manual.xml", LIBRARY.catalogue)
    assert ASSEMBLER.design_of(adversarial) is None
    # a non-tunable port at another value than the library's is not a port search can set
    capacity = BehaviorTree.single(Node.make("ReactiveSequence", Node.make("CapacityLeft", ports={"min_strikes": "2"}),
                                             Node.make("Hold")))
    assert ASSEMBLER.design_of(capacity) is None


@pytest.mark.parametrize("algorithm", ["mcts-qpso", "random"])
def test_a_search_from_a_start_tree_evaluates_it_first_and_never_hands_back_worse(algorithm):
    start = ASSEMBLER.tree(ASSEMBLER.design_of(MANUAL))
    result = synthesize(LIBRARY, OBJECTIVE, algorithm=algorithm, budget=30, seed=1, start=[MANUAL])
    assert result.record[0].f == OBJECTIVE.evaluate(start).f
    assert result.evaluation.f >= OBJECTIVE.evaluate(start).f
    assert result.evaluations == 30
    again = synthesize(LIBRARY, OBJECTIVE, algorithm=algorithm, budget=30, seed=1, start=[MANUAL])
    assert again.tree.canonical() == result.tree.canonical()


def test_a_start_tree_outside_the_space_is_skipped_with_a_note():
    adversarial = read_tree_file(paths.TREES_DIR / "adversarial_manual.xml", LIBRARY.catalogue)
    result = synthesize(LIBRARY, OBJECTIVE, algorithm="mcts-qpso", budget=20, seed=0, start=[adversarial])
    plain = synthesize(LIBRARY, OBJECTIVE, algorithm="mcts-qpso", budget=20, seed=0)
    assert any("start tree 1 is not a design" in note for note in result.notes)
    assert result.tree.canonical() == plain.tree.canonical()


def test_every_algorithm_accepts_a_start_tree():
    for algorithm in ALGORITHMS:
        result = synthesize(LIBRARY, OBJECTIVE, algorithm=algorithm, budget=12, seed=0, start=[MANUAL])
        assert result.evaluations <= 12 and result.record[0].f == result.record[0].best_f
