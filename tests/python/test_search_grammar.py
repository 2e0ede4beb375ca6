"""The subtree grammar: only valid trees, pre-grouping, No-Group, moves, decoding and encoding."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.groot import check_tree
from bt_synth.library import load_library, parse_library
from bt_synth.search.grammar import (
    ACTION_MOVE,
    CONDITION_MOVE,
    END,
    GROUP,
    STOP,
    Grammar,
    GrammarConfig,
    Move,
    TunablePort,
)
from bt_synth.tree import BehaviorTree, Node

LIBRARY = load_library(paths.DEFAULT_LIBRARY)


def branches_of(grammar: Grammar, subtree: Node) -> list[tuple[list[tuple[str, bool]], str]]:
    """(conditions with their Inverter flag, action) per branch of a decoded subtree."""
    nodes = subtree.children if subtree.id == grammar.fallback_id else (subtree,)
    out = []
    for branch in nodes:
        parts = branch.children if branch.id == grammar.sequence_id else (branch,)
        *conditions, action = parts
        out.append(([(c.children[0].id, True) if c.id == "Inverter" else (c.id, False) for c in conditions],
                    action.id))
    return out


def random_subtrees(grammar: Grammar, count: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for k in range(count):
        subtask = grammar.subtasks[k % len(grammar.subtasks)]
        state = grammar.random_subtree(subtask, rng)
        yield subtask, state, grammar.decode(state)


def test_every_random_subtree_is_a_valid_tree_of_the_library_catalogue():
    for config in (GrammarConfig(), GrammarConfig(grouped=False), GrammarConfig(reactive=False)):
        grammar = Grammar(LIBRARY, config=config)
        for _, _, subtree in random_subtrees(grammar, 300):
            check_tree(BehaviorTree.single(subtree), LIBRARY.catalogue)


def test_every_port_of_every_leaf_is_written_explicitly():
    grammar = Grammar(LIBRARY)
    for _, _, subtree in random_subtrees(grammar, 200):
        for node in subtree.walk():
            if not node.children and node.id != "Inverter":
                spec = LIBRARY.catalogue.get(node.id)
                assert {k for k, _ in node.ports} == {p.name for p in spec.ports}


def test_pre_grouping_takes_each_branch_action_and_its_conditions_from_one_group_of_the_subtask():
    grammar = Grammar(LIBRARY)
    for subtask, _, subtree in random_subtrees(grammar, 400, seed=3):
        groups = LIBRARY.subtask_groups(subtask)
        for conditions, action in branches_of(grammar, subtree):
            assert any(action in g.actions and all(c in g.conditions for c, _ in conditions) for g in groups), \
                (subtask, conditions, action)


def test_no_group_mode_draws_branches_from_the_whole_library():
    grammar = Grammar(LIBRARY, config=GrammarConfig(grouped=False))
    (pool,) = grammar.pools("ME")
    assert {leaf.id for leaf in pool.actions} == {s.id for s in LIBRARY.actions} - {"GoTo"}
    assert {leaf.id for leaf in pool.conditions} == {s.id for s in LIBRARY.conditions}
    me_actions = {a for g in LIBRARY.subtask_groups("ME") for a in g.actions}
    seen = {action for _, _, subtree in random_subtrees(grammar, 200) for _, action in branches_of(grammar, subtree)}
    assert seen - me_actions, "no branch ever used an action outside ME's groups"


def test_branch_limits_hold_and_conditions_are_not_repeated_within_a_branch():
    grammar = Grammar(LIBRARY, config=GrammarConfig(max_branches=2, max_conditions=3))
    for _, state, subtree in random_subtrees(grammar, 300, seed=5):
        assert 1 <= len(state.branches) <= 2
        for conditions, _ in branches_of(grammar, subtree):
            assert len(conditions) <= 3
            assert len({c for c, _ in conditions}) == len(conditions)


def test_moves_follow_group_then_action_then_conditions_then_end_and_stop_needs_a_branch():
    grammar = Grammar(LIBRARY)
    state = grammar.initial_state("PT")
    first = grammar.moves(state)
    assert [m.kind for m in first] == [GROUP] * len(grammar.pools("PT"))          # no stop before a branch
    state = grammar.apply(state, Move(GROUP, 0))                                  # pursue
    assert {m.kind for m in grammar.moves(state)} == {ACTION_MOVE}
    state = grammar.apply(state, Move(ACTION_MOVE, 0))                            # Pursue
    kinds = [m.kind for m in grammar.moves(state)]
    assert kinds.count(CONDITION_MOVE) == 2 * len(grammar.pools("PT")[0].conditions) and kinds[-1] == END
    state = grammar.apply(state, Move(CONDITION_MOVE, 0, True))                   # !InPursueRange
    state = grammar.apply(state, Move(END))
    assert Move(STOP) in grammar.moves(state)
    state = grammar.apply(state, Move(STOP))
    assert state.done and grammar.moves(state) == ()
    subtree = grammar.decode(state)
    assert subtree.canonical() == ("ReactiveSequence(Inverter(InPursueRange[range=120.0]) "
                                   "Pursue[guidance=pure,lead_time=5.0,nav_gain=3.0,speed=2.0,standoff=25.0])")
    assert subtree.name == "PT"


def test_an_illegal_move_is_refused():
    grammar = Grammar(LIBRARY)
    state = grammar.initial_state("TS")
    with pytest.raises(ValueError, match="not legal"):
        grammar.apply(state, Move(STOP))
    with pytest.raises(ValueError, match="not legal"):
        grammar.apply(state, Move(GROUP, 99))


def test_single_child_controls_are_not_written():
    grammar = Grammar(LIBRARY)
    state = grammar.play("ME", [Move(GROUP, 0), Move(ACTION_MOVE, 1), Move(END)])   # a bare action ends it
    assert grammar.decode(state).canonical() == "AvoidObstacle[clearance=40.0,speed=1.0,turn_angle=0.8]"


def test_plain_mode_writes_the_papers_sequence_and_fallback():
    grammar = Grammar(LIBRARY, config=GrammarConfig(reactive=False))
    state = grammar.play("ME", [Move(GROUP, 0), Move(ACTION_MOVE, 0), Move(CONDITION_MOVE, 0), Move(END),
                                Move(GROUP, 1), Move(ACTION_MOVE, 1), Move(END)])
    subtree = grammar.decode(state)
    assert subtree.id == "Fallback" and subtree.children[0].id == "Sequence"


def test_encoding_a_decoded_subtree_rebuilds_the_same_subtree():
    for config in (GrammarConfig(), GrammarConfig(grouped=False)):
        grammar = Grammar(LIBRARY, config=config)
        for subtask, _, subtree in random_subtrees(grammar, 300, seed=7):
            moves = grammar.encode(subtask, subtree)
            assert grammar.decode(grammar.play(subtask, moves)) == subtree


def test_encoding_refuses_a_subtree_outside_the_grammar():
    grammar = Grammar(LIBRARY)
    foreign = Node.make("ReactiveSequence", grammar.leaf_node(grammar.pools("TS")[0].conditions[0]),
                        Node.make("Strike"))
    with pytest.raises(ValueError, match="no group of subtask TS"):
        grammar.encode("TS", foreign)


def test_a_leaf_with_an_unbounded_required_port_is_excluded_and_reported():
    grammar = Grammar(LIBRARY)
    assert dict(grammar.excluded) == {"GoTo": "required ports x, y have no default and no bounds"}
    assert any("group transit of subtask TS is not used" in note for note in grammar.notes)
    assert all(pool.id != "transit" for pool in grammar.pools("TS"))


def test_a_string_port_with_choices_makes_one_variant_per_choice():
    grammar = Grammar(LIBRARY)
    (judge,) = [p for p in grammar.pools("TE") if p.id == "judge_threat"]
    variants = [leaf.key for leaf in judge.conditions if leaf.id == "JudgeTargetType"]
    assert variants == ["JudgeTargetType[type=enemy]", "JudgeTargetType[type=friend]",
                        "JudgeTargetType[type=obstacle]"]


def test_tunable_ports_come_from_the_library_bounds_and_untunable_ones_are_left_alone():
    grammar = Grammar(LIBRARY)
    keys = [p.key for p in grammar.tunable_ports("PT")]
    assert "Pursue.speed" in keys and "InPursueRange.range" in keys
    assert "CapacityLeft.min_strikes" not in keys                    # tunable: false in the library
    speed = next(p for p in grammar.tunable_ports("PT") if p.key == "Pursue.speed")
    assert (speed.minimum, speed.maximum, speed.default) == (0.5, 2.5, 2.0)
    assert [p.key for p in grammar.guard_ports()] == ["InSafeDomain.boundary_margin", "InSafeDomain.clearance"]


def test_tuned_values_are_clipped_rounded_to_the_range_resolution_and_keep_the_default_spelling():
    port = TunablePort("Pursue", "speed", "double", 0.5, 2.5, 2.0, "2.0")
    assert port.text(1.23456) == "1.23"                 # 2.0 / 200 = 0.01: two decimals
    assert port.text(7.0) == "2.50" and port.text(-1.0) == "0.50"
    assert port.text(2.001) == "2.0"                     # rounds to the default: written as the library does
    strikes = TunablePort("CapacityLeft", "min_strikes", "int", 1, 10, 1, "1")
    assert strikes.text(3.6) == "4"


def test_the_guard_is_the_first_safety_condition_that_guards_by_succeeding():
    grammar = Grammar(LIBRARY)
    assert [(leaf.id, negated) for leaf, negated in grammar.guard] == [("InSafeDomain", False)]


MINIMAL = """
name: tiny
t_c: 0.01
conditions:
  - {id: Clear, description: nothing ahead, judgment_time: 0.1}
actions:
  - id: Goto
    description: drives to a point
    execution_time: 1.0
    needs_safety: false
    code: 1
    ports:
      x: {type: double, description: east}
  - {id: Wait, description: stops, execution_time: 1.0, needs_safety: false, code: 2}
safety_conditions:
  - {id: Clear, safe_when: failure}
groups:
  - {id: go, conditions: [Clear], actions: [Goto]}
  - {id: stay, conditions: [Clear], actions: [Wait]}
subtasks:
  - {id: MOVE, name: move, groups: [go]}
  - {id: STAY, name: stay, groups: [stay]}
"""


def test_a_subtask_with_no_usable_group_is_an_error_naming_the_library_line():
    library = parse_library(MINIMAL, path="tiny.yaml")
    with pytest.raises(InputError) as info:
        Grammar(library)
    assert str(info.value) == "tiny.yaml:21: subtask 'MOVE' has no group with an action search can use"
    grammar = Grammar(library, subtasks=["STAY"])
    assert [(leaf.id, negated) for leaf, negated in grammar.guard] == [("Clear", True)]   # guards by failing


def test_a_repeated_branch_is_dropped_and_a_branch_without_conditions_ends_the_subtree():
    grammar = Grammar(LIBRARY)
    gated = [Move(GROUP, 0), Move(ACTION_MOVE, 0), Move(CONDITION_MOVE, 0), Move(END)]
    state = grammar.play("ME", gated + gated)
    assert len(state.branches) == 1 and not state.done
    state = grammar.play("ME", gated + [Move(GROUP, 1), Move(ACTION_MOVE, 0), Move(END)])
    assert state.done and len(state.branches) == 2
    assert Move(STOP) not in grammar.moves(grammar.play("ME", gated[:3])) and grammar.moves(state) == ()
