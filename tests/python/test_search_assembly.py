"""The root scaffold: fusion by Sequence / Fallback, guard blocks, reflexes first, per-slot ports."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.analysis import analyze
from bt_synth.groot import check_tree
from bt_synth.library import load_library
from bt_synth.search.assembly import FALLBACK, GUARD_SCOPE, SEQUENCE, Assembler, Design, Slot, apply_ports
from bt_synth.search.grammar import ACTION_MOVE, CONDITION_MOVE, END, GROUP, STOP, Grammar, Move
from bt_synth.tree import Node

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
GRAMMAR = Grammar(LIBRARY)
ASSEMBLER = Assembler(GRAMMAR)


def subtree(subtask: str, *moves: Move) -> Node:
    state = GRAMMAR.play(subtask, moves)
    return GRAMMAR.decode(state if state.done else GRAMMAR.apply(state, Move(STOP)))


# ME: Sequence(ObstacleAhead, AvoidObstacle) -- needs no guard (a reflex)
AVOID = subtree("ME", Move(GROUP, 0), Move(ACTION_MOVE, 1), Move(CONDITION_MOVE, 1), Move(END))
# TS: Sequence(!AreaCovered, Search) -- Search needs the security domain
SEARCH = subtree("TS", Move(GROUP, 0), Move(ACTION_MOVE, 0), Move(CONDITION_MOVE, 0, True), Move(END))
# PT: Pursue alone -- needs the security domain
PURSUE = subtree("PT", Move(GROUP, 0), Move(ACTION_MOVE, 0), Move(END))
# TS: Sequence(InSafeDomain, Search) -- guarded inside itself
SAFE_SEARCH = subtree("TS", Move(GROUP, 0), Move(ACTION_MOVE, 0), Move(CONDITION_MOVE, 2), Move(END))


def committed(branch: Node) -> Node:
    """A grammar branch as the scaffold writes a manoeuvre that needs no guard: a plain Sequence."""
    assert branch.id == "ReactiveSequence"
    return Node(id="Sequence", name=branch.name, ports=branch.ports, children=branch.children)


def test_a_branch_whose_action_needs_no_guard_is_committed_and_the_others_stay_reactive():
    # Evade (no guard needed) runs to its end once started; Search stays re-judged on every tick.
    evade = subtree("ME", Move(GROUP, 0), Move(ACTION_MOVE, 0), Move(CONDITION_MOVE, 1), Move(END))
    design = Design(slots=(Slot("ME", evade, 3.0), Slot("TS", SAFE_SEARCH, 2.0)))
    root = ASSEMBLER.tree(design).root
    reflex, search = root.children
    assert reflex == committed(evade) and [c.id for c in reflex.children] == ["ObstacleAhead", "EvadeThreat"]
    assert search == SAFE_SEARCH and search.id == "ReactiveSequence"
    assert analyze(ASSEMBLER.tree(design), LIBRARY).safe


def test_a_committed_branch_keeps_its_inverted_conditions_and_a_bare_action_stays_bare():
    inverted = subtree("ME", Move(GROUP, 0), Move(ACTION_MOVE, 1), Move(CONDITION_MOVE, 0, True), Move(END))
    assert ASSEMBLER.tree(Design(slots=(Slot("ME", inverted, 1.0),))).root == committed(inverted)
    bare = subtree("ME", Move(GROUP, 0), Move(ACTION_MOVE, 1), Move(END))
    assert ASSEMBLER.tree(Design(slots=(Slot("ME", bare, 1.0),))).root == bare


def test_a_reflex_stands_before_the_guard_block_that_holds_the_unguarded_subtrees():
    design = Design(slots=(Slot("ME", AVOID, 3.0), Slot("TS", SEARCH, 2.0), Slot("PT", PURSUE, 1.0)))
    root = ASSEMBLER.tree(design).root
    assert root.id == "ReactiveFallback" and root.name == "Mission"
    reflex, block = root.children
    assert reflex == committed(AVOID)
    assert block.id == "ReactiveSequence" and block.name == "SecurityDomain"
    guard, body = block.children
    assert guard.id == "InSafeDomain"
    assert body.id == "ReactiveFallback" and body.children == (SEARCH, PURSUE)


def test_guard_blocks_cover_runs_of_consecutive_unguarded_items_only():
    design = Design(slots=(Slot("TS", SEARCH, 3.0), Slot("ME", AVOID, 2.0), Slot("PT", PURSUE, 1.0)))
    root = ASSEMBLER.tree(design).root
    assert [c.name or c.id for c in root.children] == ["SecurityDomain", "ME", "SecurityDomain"]
    assert root.children[0].children[1] == SEARCH and root.children[2].children[1] == PURSUE


def test_a_subtree_guarded_inside_itself_gets_no_second_guard():
    tree = ASSEMBLER.tree(Design(slots=(Slot("TS", SAFE_SEARCH, 1.0),)))
    assert tree.root == SAFE_SEARCH
    assert analyze(tree, LIBRARY).safe


def test_sequence_fusion_joins_a_slot_to_the_one_before_it_and_fallback_starts_a_new_alternative():
    te = subtree("TE", Move(GROUP, 0), Move(ACTION_MOVE, 0), Move(CONDITION_MOVE, 4), Move(END))  # ThreatInRange
    design = Design(slots=(Slot("ME", AVOID, 4.0), Slot("TE", te, 3.0, FALLBACK),
                           Slot("PT", PURSUE, 2.0, SEQUENCE), Slot("TS", SEARCH, 1.0, FALLBACK)))
    items = ASSEMBLER.items(design)
    assert items[0] == AVOID
    assert items[1].id == "Sequence" and items[1].children == (te, PURSUE)         # Def. 1: TE then PT
    assert items[1].name == "TE_then_PT"
    assert items[2] == SEARCH                                                       # Def. 2: an alternative


def test_the_first_slots_fusion_is_ignored_and_priorities_order_the_slots():
    design = Design(slots=(Slot("TS", SEARCH, 1.0, SEQUENCE), Slot("ME", AVOID, 5.0, SEQUENCE)))
    items = ASSEMBLER.items(design)
    assert len(items) == 1 and items[0].children == (AVOID, SEARCH)


def test_every_assembled_random_design_is_valid_and_statically_safe():
    rng = np.random.default_rng(11)
    for _ in range(150):
        slots = []
        for subtask in GRAMMAR.subtasks:
            if rng.random() < 0.7:
                slots.append(Slot(subtask, GRAMMAR.decode(GRAMMAR.random_subtree(subtask, rng)),
                                  float(rng.random()), SEQUENCE if rng.random() < 0.5 else FALLBACK))
        if not slots:
            continue
        tree = ASSEMBLER.tree(Design(slots=tuple(slots)))
        check_tree(tree, LIBRARY.catalogue)
        assert analyze(tree, LIBRARY).safe


def test_port_values_apply_to_their_slot_scope_and_the_guard_scope_only():
    design = Design(slots=(Slot("TS", SEARCH, 2.0), Slot("PT", PURSUE, 1.0)),
                    ports=(("TS", "Search", "speed", "2.2"), ("PT", "Pursue", "speed", "1.1"),
                           ("PT", "Search", "speed", "0.7"), (GUARD_SCOPE, "InSafeDomain", "clearance", "30.0")))
    root = ASSEMBLER.tree(design).root
    leaves = {n.id: n for n in root.walk() if not n.children}
    assert leaves["Search"].port("speed") == "2.2"
    assert leaves["Pursue"].port("speed") == "1.1"
    assert leaves["InSafeDomain"].port("clearance") == "30.0"
    assert leaves["InSafeDomain"].port("boundary_margin") == "20.0"


def test_tuning_a_port_a_leaf_does_not_have_is_an_error():
    with pytest.raises(ValueError, match="no port 'depth'"):
        apply_ports(PURSUE, {"Pursue": {"depth": "3"}})


def test_a_new_subtask_joins_a_design_last_by_fallback_and_an_existing_one_is_replaced_in_place():
    design = Design(slots=(Slot("TS", SEARCH, 0.5),))
    grown = design.with_subtree("PT", PURSUE)
    assert [s.subtask for s in grown.ordered()] == ["TS", "PT"] and grown.slot("PT").fusion == FALLBACK
    swapped = grown.with_subtree("TS", SAFE_SEARCH)
    assert swapped.slot("TS").subtree == SAFE_SEARCH and swapped.slot("TS").priority == 0.5


def test_an_empty_design_is_refused():
    with pytest.raises(ValueError, match="at least one slot"):
        ASSEMBLER.tree(Design())
