"""Static tree analysis on small hand-built trees: τ, guards, checks, counts, T_r.

The library is tests/python/data/library/minimal.yaml: t_c = 0.01 s;
conditions Near (T = 1), Armed (2), Hostile (4), Safe (0.5, safe when it
succeeds), Blocked (0.25, safe when it fails); actions Chase (t = 10, needs
safety), Flee (8), Patrol (20, needs safety), Wait (1).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bt_synth.analysis import analyze, time_benefit
from bt_synth.errors import InputError
from bt_synth.library import load_library
from bt_synth.tree import BehaviorTree, Node

DATA = Path(__file__).parent / "data" / "library"
T_C = 0.01


@pytest.fixture(scope="module")
def lib():
    return load_library(DATA / "minimal.yaml")


def n(node_id: str, *children: Node, **ports) -> Node:
    name = ports.pop("name", "")
    return Node.make(node_id, *children, name=name, ports=ports)


def run(lib, root: Node, *subtrees: tuple[str, Node]):
    tree = BehaviorTree(main="Main", trees=(("Main", root),) + subtrees)
    return analyze(tree, lib)


# --------------------------------------------------------------------------- τ


def test_sequence_charges_every_condition_before_the_action_and_one_tick_per_control_node(lib):
    result = run(lib, n("Sequence", n("Near"), n("Armed"), n("Chase")))
    chase = result.action("Chase")
    assert chase.tau.expression == "T[Near] + T[Armed] + t_c + t[Chase]"
    assert chase.tau.value == pytest.approx(1 + 2 + T_C + 10)
    assert chase.tau.control_ticks == 1
    assert [c.condition for c in chase.condition_checks] == ["Near", "Armed"]
    assert [c.status for c in chase.condition_checks] == ["success", "success"]


def test_fallback_reaches_a_later_branch_after_the_earlier_one_fails_on_its_condition(lib):
    result = run(lib, n("Fallback",
                        n("Sequence", n("Hostile"), n("Flee")),
                        n("Sequence", n("Safe"), n("Chase"))))
    flee, chase = result.actions
    assert flee.tau.expression == "T[Hostile] + 2*t_c + t[Flee]"
    assert chase.tau.expression == "T[Hostile] + T[Safe] + 3*t_c + t[Chase]"
    assert chase.tau.value == pytest.approx(4 + 0.5 + 3 * T_C + 10)
    assert [(c.condition, c.status) for c in chase.condition_checks] == [("Hostile", "failure"),
                                                                          ("Safe", "success")]
    assert not chase.tau.assumes_action_failure


def test_worst_case_takes_the_costlier_way_a_skipped_branch_can_fail(lib):
    # The first branch fails either at Near (1 s) or at Hostile after Near succeeded (5 s).
    result = run(lib, n("Fallback", n("Sequence", n("Near"), n("Hostile"), n("Flee")), n("Wait")))
    wait = result.action("Wait")
    assert wait.tau.expression == "T[Near] + T[Hostile] + 2*t_c + t[Wait]"
    assert wait.tau.value == pytest.approx(1 + 4 + 2 * T_C + 1)


def test_branches_are_skipped_by_conditions_not_by_an_action_failing(lib):
    # Flee failing (8 s) would cost more than Hostile failing (4 s), but a branch
    # whose condition holds commits the tick to its action.
    result = run(lib, n("Fallback", n("Sequence", n("Hostile"), n("Flee")), n("Wait")))
    assert result.action("Wait").tau.expression == "T[Hostile] + 2*t_c + t[Wait]"


def test_a_bare_action_before_the_action_is_skipped_only_by_failing(lib):
    result = run(lib, n("Fallback", n("Patrol"), n("Wait")))
    wait = result.action("Wait")
    assert wait.tau.expression == "t[Patrol] + t_c + t[Wait]"
    assert wait.tau.value == pytest.approx(20 + T_C + 1)
    assert wait.tau.assumes_action_failure


def test_actions_that_must_finish_first_are_part_of_tau(lib):
    result = run(lib, n("Sequence", n("Safe"), n("Patrol"), n("Chase")))
    assert result.action("Chase").tau.expression == "T[Safe] + t[Patrol] + t_c + t[Chase]"
    result = run(lib, n("Sequence", n("Safe"), n("Chase", name="first"), n("Chase", name="second")))
    assert result.action("Chase", "second").tau.expression == "T[Safe] + t_c + 2*t[Chase]"


def test_decorators_and_nested_controls_each_cost_one_tick(lib):
    result = run(lib, n("ReactiveSequence",
                        n("Inverter", n("Blocked")),
                        n("Sequence", n("Timeout", n("Chase"), msec=5000))))
    chase = result.action("Chase")
    assert chase.tau.expression == "T[Blocked] + 4*t_c + t[Chase]"
    assert [(c.condition, c.status) for c in chase.condition_checks] == [("Blocked", "failure")]


def test_subtree_nodes_are_expanded_ticked_and_give_a_tau_of_their_own(lib):
    result = run(lib,
                 n("Sequence", n("Safe"), Node.make("SubTree", subtree="Engage")),
                 ("Engage", n("Fallback", n("Sequence", n("Hostile"), n("Flee")),
                              n("Sequence", n("Near"), n("Chase")))))
    chase = result.action("Chase")
    assert [s.label for s in chase.path] == ["Sequence", "SubTree Engage", "Fallback", "Sequence", "Chase"]
    assert chase.tau.expression == "T[Safe] + T[Hostile] + T[Near] + 5*t_c + t[Chase]"
    ((start, inner),) = chase.tau_from
    assert start.subtree == "Engage"
    assert inner.expression == "T[Hostile] + T[Near] + 4*t_c + t[Chase]"
    assert inner.value == pytest.approx(4 + 1 + 4 * T_C + 10)


def test_parallel_charges_earlier_children_with_their_costlier_outcome(lib):
    result = run(lib, n("Parallel", n("Sequence", n("Near"), n("Flee")), n("Wait"), success_count=1))
    assert result.action("Wait").tau.expression == "T[Near] + t[Flee] + 2*t_c + t[Wait]"


def test_force_failure_before_an_action_in_a_sequence_leaves_it_unreachable(lib):
    result = run(lib, n("Sequence", n("ForceFailure", n("Near")), n("Chase")))
    chase = result.action("Chase")
    assert not chase.tau.bounded
    assert chase.tau.expression == "unbounded"
    assert chase.tau.to_dict()["value"] is None
    assert time_benefit(result) == 0.0


def test_force_success_skips_either_way_and_charges_the_costlier(lib):
    result = run(lib, n("Sequence", n("ForceSuccess", n("Sequence", n("Near"), n("Hostile"))), n("Wait")))
    assert result.action("Wait").tau.expression == "T[Near] + T[Hostile] + 3*t_c + t[Wait]"


def test_repeat_charges_every_cycle_and_an_endless_one_has_no_bound(lib):
    result = run(lib, n("Sequence", n("Repeat", n("Near"), num_cycles=3), n("Wait")))
    assert result.action("Wait").tau.expression == "3*T[Near] + 2*t_c + t[Wait]"
    result = run(lib, n("Sequence", n("Repeat", n("Near"), num_cycles=-1), n("Wait")))
    assert not result.action("Wait").tau.bounded
    result = run(lib, n("Fallback", n("RetryUntilSuccessful", n("Near"), num_attempts=2), n("Wait")))
    assert result.action("Wait").tau.expression == "2*T[Near] + 2*t_c + t[Wait]"


def test_a_timeout_that_must_fail_may_do_so_by_expiring(lib):
    result = run(lib, n("Fallback", n("Timeout", n("Patrol"), msec=30000), n("Wait")))
    wait = result.action("Wait")
    assert wait.tau.expression == "30 + 2*t_c + t[Wait]"
    assert wait.tau.value == pytest.approx(30 + 2 * T_C + 1)
    assert wait.tau.assumes_action_failure


# --------------------------------------------------------------------------- safety (Def. 4)


def test_a_safety_condition_before_the_action_in_a_sequence_guards_it(lib):
    result = run(lib, n("Sequence", n("Safe"), n("Chase")))
    chase = result.action("Chase")
    assert chase.guarded and not chase.unguarded
    (guard,) = chase.guards
    assert (guard.condition, guard.safe_when, guard.at, guard.rechecked) == ("Safe", "success", "Sequence",
                                                                            False)
    assert result.safe and result.unguarded == []


def test_a_guard_under_a_reactive_sequence_is_rechecked_every_tick(lib):
    (guard,) = run(lib, n("ReactiveSequence", n("Safe"), n("Chase"))).action("Chase").guards
    assert guard.rechecked


def test_an_action_without_a_safety_condition_on_its_way_is_named_unguarded(lib):
    result = run(lib, n("Fallback", n("Sequence", n("Near"), n("Chase", name="chase it")),
                        n("Sequence", n("Safe"), n("Patrol"))))
    assert not result.safe
    assert [(a.action, a.name) for a in result.unguarded] == [("Chase", "chase it")]
    assert "UNSAFE, unguarded: chase it" in result.format_text()
    assert result.to_dict()["safety"]["unguarded"][0]["action"] == "Chase"


def test_inverter_flips_the_sense_a_guard_needs(lib):
    # Blocked establishes the security domain when it fails.
    assert run(lib, n("Sequence", n("Inverter", n("Blocked")), n("Chase"))).safe
    assert not run(lib, n("Sequence", n("Blocked"), n("Chase"))).safe
    assert not run(lib, n("Sequence", n("Inverter", n("Safe")), n("Chase"))).safe
    assert run(lib, n("Sequence", n("Inverter", n("Inverter", n("Safe"))), n("Chase"))).safe


def test_a_condition_that_failed_before_the_action_in_a_fallback_is_a_guard_in_its_failing_sense(lib):
    assert run(lib, n("Fallback", n("Blocked"), n("Chase"))).safe
    assert not run(lib, n("Fallback", n("Safe"), n("Chase"))).safe


def test_a_guard_must_hold_on_every_way_an_earlier_sibling_can_succeed(lib):
    assert run(lib, n("Sequence", n("Sequence", n("Safe"), n("Near")), n("Chase"))).safe
    assert not run(lib, n("Sequence", n("Fallback", n("Safe"), n("Near")), n("Chase"))).safe
    # Both ways of the Fallback pass through Safe succeeding:
    assert run(lib, n("Sequence", n("Fallback", n("Sequence", n("Safe"), n("Near")),
                                    n("Sequence", n("Safe"), n("Armed"))), n("Chase"))).safe
    # ForceSuccess proves nothing about its child.
    assert not run(lib, n("Sequence", n("ForceSuccess", n("Safe")), n("Chase"))).safe


def test_a_parallel_sibling_or_a_later_sibling_does_not_guard(lib):
    assert not run(lib, n("Parallel", n("Safe"), n("Chase"))).safe
    assert not run(lib, n("Sequence", n("Chase"), n("Safe"))).safe


def test_a_guard_above_a_subtree_guards_the_actions_inside(lib):
    result = run(lib, n("ReactiveSequence", n("Safe"), Node.make("SubTree", subtree="Go")),
                 ("Go", n("Fallback", n("Patrol"), n("Chase"))))
    assert result.safe
    assert all(a.guards[0].at == "ReactiveSequence" for a in result.actions)


def test_actions_that_need_no_safety_are_never_unguarded(lib):
    result = run(lib, n("Fallback", n("Flee"), n("Wait")))
    assert result.safe and all(not a.guards for a in result.actions)


# --------------------------------------------------------------------------- condition checks


def test_the_same_condition_with_the_same_ports_judged_twice_is_a_redundant_check(lib):
    result = run(lib, n("Sequence", n("Near", range="50"), n("Safe"),
                        n("Sequence", n("Near"), n("Chase"))))          # default range is 50.0
    chase = result.action("Chase")
    assert len(chase.condition_checks) == 3
    ((check, count),) = chase.redundant_checks
    assert (check.condition, check.ports, count) == ("Near", (("range", "50.0"),), 2)
    assert chase.tau.expression == "2*T[Near] + T[Safe] + 2*t_c + t[Chase]"
    assert "redundant: Near(range=50.0) judged 2 times" in result.format_text()


def test_the_same_condition_with_other_ports_is_not_redundant(lib):
    result = run(lib, n("Sequence", n("Near", range="50"), n("Safe"),
                        n("Sequence", n("Near", range="80"), n("Chase"))))
    assert result.action("Chase").redundant_checks == []


def test_blackboard_ports_are_compared_after_subtree_remapping(lib):
    engage = ("Engage", n("Sequence", n("Near", range="{r}"), n("Safe"), n("Chase")))
    same = run(lib, n("Sequence", n("Near", range="{radius}"),
                      Node.make("SubTree", subtree="Engage", ports={"r": "{radius}"})), engage)
    assert len(same.action("Chase").redundant_checks) == 1
    private = run(lib, n("Sequence", n("Near", range="{r}"), Node.make("SubTree", subtree="Engage")), engage)
    assert private.action("Chase").redundant_checks == []
    shared = run(lib, n("Sequence", n("Near", range="{r}"),
                        Node.make("SubTree", subtree="Engage", ports={"_autoremap": "true"})), engage)
    assert len(shared.action("Chase").redundant_checks) == 1
    literal = run(lib, n("Sequence", n("Near", range="60"),
                         Node.make("SubTree", subtree="Engage", ports={"r": "60.0"})), engage)
    assert len(literal.action("Chase").redundant_checks) == 1


# --------------------------------------------------------------------------- counts, T_r, output


def test_node_counts_by_type_and_category_cover_the_expanded_tree(lib):
    result = run(lib, n("Fallback", Node.make("SubTree", subtree="Go"), Node.make("SubTree", subtree="Go")),
                 ("Go", n("Sequence", n("Inverter", n("Blocked")), n("Chase"))))
    assert result.node_count == 1 + 2 * 5
    assert dict(result.counts_by_category) == {"control": 3, "decorator": 2, "subtree": 2,
                                               "condition": 2, "action": 2}
    assert dict(result.counts_by_type)["Chase"] == 2
    assert result.depth == 5
    assert len(result.actions) == 2                  # one report per occurrence


def test_time_benefit_is_the_mean_share_of_tau_spent_executing_the_action(lib):
    result = run(lib, n("Fallback", n("Sequence", n("Hostile"), n("Flee")),
                        n("Sequence", n("Safe"), n("Chase"))))
    flee = 8 / (4 + 2 * T_C + 8)
    chase = 10 / (4 + 0.5 + 3 * T_C + 10)
    assert time_benefit(result) == pytest.approx((flee + chase) / 2)
    redundant = run(lib, n("Fallback", n("Sequence", n("Hostile"), n("Flee")),
                           n("Sequence", n("Safe"), n("Safe"), n("Chase"))))
    assert time_benefit(redundant) < time_benefit(result)
    assert 0 < time_benefit(result) <= 1


def test_to_dict_is_json_and_carries_the_terms_of_tau(lib):
    result = run(lib, n("Sequence", n("Safe"), n("Armed"), n("Armed"), n("Chase")))
    data = json.loads(json.dumps(result.to_dict()))
    (action,) = data["actions"]
    assert action["tau"]["terms"] == {"conditions": {"Safe": 1, "Armed": 2}, "actions": {},
                                      "control_ticks": 1, "waits": 0.0, "action": "Chase"}
    assert action["tau"]["value"] == pytest.approx(0.5 + 4 + T_C + 10)
    assert action["check_count"] == 3
    assert action["redundant_checks"][0]["condition"] == "Armed"
    assert action["redundant_checks"][0]["count"] == 2
    assert data["times"] == {"T": {"Armed": 2.0, "Safe": 0.5}, "t": {"Chase": 10.0}}
    assert data["safety"] == {"safe": True, "unguarded": []}


def test_format_text_has_a_table_row_and_a_detail_block_per_action(lib):
    text = run(lib, n("Sequence", n("Safe", name="in domain"), n("Chase", name="go"))).format_text()
    assert "Safety (Def. 4): SAFE" in text
    assert "tau = T[Safe] + t_c + t[Chase] = 10.510 s" in text
    assert "guard: Safe succeeds, under Sequence, judged when the action starts" in text
    assert "  1  go" in text


# --------------------------------------------------------------------------- bad input


def test_unknown_node_types_missing_subtrees_and_bad_ports_are_input_errors(lib):
    with pytest.raises(InputError) as info:
        analyze(BehaviorTree.single(Node.make("Sequence", Node.make("Nope", line=4), line=3)), lib,
                source="t.xml")
    assert str(info.value) == "t.xml:4: unknown node type 'Nope' (not a built-in and not in library 'minimal')"
    with pytest.raises(InputError, match="SubTree names the BehaviorTree 'Gone', which the document does not define"):
        run(lib, Node.make("SubTree", subtree="Gone"))
    with pytest.raises(InputError, match="recursive SubTree: Loop -> Loop"):
        run(lib, Node.make("SubTree", subtree="Loop"), ("Loop", n("Sequence", Node.make("SubTree", subtree="Loop"))))
    with pytest.raises(InputError, match="port 'range' = 500 is above its maximum 100"):
        run(lib, n("Sequence", n("Near", range="500"), n("Wait")))
    with pytest.raises(InputError, match="Near: unknown port 'radius'"):
        run(lib, n("Sequence", n("Near", radius="5"), n("Wait")))
    with pytest.raises(InputError, match="Repeat: missing required port 'num_cycles'"):
        run(lib, n("Sequence", n("Repeat", n("Near")), n("Wait")))


def test_v3_spellings_are_analysed_as_their_v4_node_types(lib):
    result = run(lib, n("SequenceStar", n("Safe"), n("Chase")))
    assert result.action("Chase").tau.expression == "T[Safe] + t_c + t[Chase]"
    assert result.safe
    assert dict(result.counts_by_type) == {"Chase": 1, "Safe": 1, "SequenceWithMemory": 1}


def test_a_tree_that_is_a_single_action_has_tau_t_a_and_no_guard(lib):
    result = run(lib, n("Chase"))
    chase = result.action("Chase")
    assert chase.tau.expression == "t[Chase]" and chase.tau.value == 10.0
    assert chase.unguarded and not result.safe
    assert time_benefit(result) == 1.0
