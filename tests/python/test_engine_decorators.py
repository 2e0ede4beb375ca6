"""Decorators and SubTree against hand-written traces, tick by tick, every node's status.

Clock-free traces are also checked against real BehaviorTree.CPP v4;
Timeout traces run on the engine's clock only (BT.CPP's Timeout uses a
timer thread and wall time).
"""

from __future__ import annotations

import pytest

from bt_synth.tree import BehaviorTree, Node
from btcpp_reference import A, BtcppRunner, C, Tick, check_trace


@pytest.fixture(scope="module")
def btcpp():
    return BtcppRunner()


def node(kind: str, name: str, *children: Node, **ports) -> Node:
    return Node.make(kind, *children, name=name, ports=ports)


# -- Inverter, ForceSuccess, ForceFailure, KeepRunningUntilFailure ------------------------

def test_inverter_swaps_success_and_failure_and_passes_running(btcpp):
    check_trace(node("Inverter", "inv", A("a")), {"a": "SFRS"}, [
        Tick("F", "inv=- a=-", ticked="a"),
        Tick("S", "inv=- a=-", ticked="a"),
        Tick("R", "inv=R a=R", ticked="a"),
        Tick("F", "inv=- a=-", ticked="a"),
    ], btcpp=btcpp)


def test_force_success_returns_success_whenever_the_child_completed(btcpp):
    check_trace(node("ForceSuccess", "fs", A("a")), {"a": "FRS"}, [
        Tick("S", "fs=- a=-", ticked="a"),
        Tick("R", "fs=R a=R", ticked="a"),
        Tick("S", "fs=- a=-", ticked="a"),
    ], btcpp=btcpp)


def test_force_failure_returns_failure_whenever_the_child_completed(btcpp):
    check_trace(node("ForceFailure", "ff", A("a")), {"a": "SRF"}, [
        Tick("F", "ff=- a=-", ticked="a"),
        Tick("R", "ff=R a=R", ticked="a"),
        Tick("F", "ff=- a=-", ticked="a"),
    ], btcpp=btcpp)


def test_keep_running_until_failure_runs_while_child_succeeds_and_fails_with_it(btcpp):
    check_trace(node("KeepRunningUntilFailure", "keep", A("a")), {"a": "SRSF"}, [
        Tick("R", "keep=R a=-", ticked="a"),
        Tick("R", "keep=R a=R", ticked="a"),
        Tick("R", "keep=R a=-", ticked="a"),
        Tick("F", "keep=- a=-", ticked="a"),
    ], btcpp=btcpp)


def test_decorator_halted_by_its_parent_halts_its_running_child(btcpp):
    tree = node("ReactiveSequence", "rs", C("guard"), node("Inverter", "inv", A("a")))
    check_trace(tree, {"guard": "SF", "a": "R"}, [
        Tick("R", "rs=R guard=- inv=R a=R", ticked="guard a"),
        Tick("F", "rs=- guard=- inv=- a=-", ticked="guard", halted="a"),
    ], btcpp=btcpp)


# -- Repeat --------------------------------------------------------------------------------

def test_repeat_returns_running_between_cycles_when_the_child_completes_in_the_tick_it_started(btcpp):
    check_trace(node("Repeat", "rep", C("c"), num_cycles=3), {"c": "S"}, [
        Tick("R", "rep=R c=-", ticked="c"),
        Tick("R", "rep=R c=-", ticked="c"),
        Tick("S", "rep=- c=-", ticked="c"),
        Tick("R", "rep=R c=-", ticked="c"),
    ], btcpp=btcpp)


def test_repeat_ticks_the_child_again_in_the_same_tick_after_a_running_child_succeeds(btcpp):
    check_trace(node("Repeat", "rep", A("a"), num_cycles=2), {"a": "RSS"}, [
        Tick("R", "rep=R a=R", ticked="a"),
        Tick("S", "rep=- a=-", ticked="a a"),
    ], btcpp=btcpp)


def test_repeat_fails_with_its_child_and_restarts_its_cycle_count(btcpp):
    check_trace(node("Repeat", "rep", A("a"), num_cycles=2), {"a": "SFSS"}, [
        Tick("R", "rep=R a=-", ticked="a"),
        Tick("F", "rep=- a=-", ticked="a"),
        Tick("R", "rep=R a=-", ticked="a"),
        Tick("S", "rep=- a=-", ticked="a"),
    ], btcpp=btcpp)


def test_repeat_with_zero_cycles_succeeds_without_ticking_its_child(btcpp):
    check_trace(node("Repeat", "rep", A("a"), num_cycles=0), {"a": "F"}, [
        Tick("S", "rep=- a=-"),
    ], btcpp=btcpp)


def test_repeat_forever_keeps_running_while_the_child_succeeds(btcpp):
    check_trace(node("Repeat", "rep", C("c"), num_cycles=-1), {"c": "SSSF"}, [
        Tick("R", "rep=R c=-", ticked="c"),
        Tick("R", "rep=R c=-", ticked="c"),
        Tick("R", "rep=R c=-", ticked="c"),
        Tick("F", "rep=- c=-", ticked="c"),
    ], btcpp=btcpp)


def test_repeat_halted_by_its_parent_restarts_its_cycle_count(btcpp):
    tree = node("ReactiveSequence", "rs", C("guard"), node("Repeat", "rep", A("a"), num_cycles=2))
    check_trace(tree, {"guard": "SFSS", "a": "S"}, [
        Tick("R", "rs=R guard=- rep=R a=-", ticked="guard a"),
        Tick("F", "rs=- guard=- rep=- a=-", ticked="guard"),
        # The halt reset the count: two more cycles are needed.
        Tick("R", "rs=R guard=- rep=R a=-", ticked="guard a"),
        Tick("S", "rs=- guard=- rep=- a=-", ticked="guard a"),
    ], btcpp=btcpp)


# -- RetryUntilSuccessful ------------------------------------------------------------------

def test_retry_returns_running_between_attempts_when_the_child_fails_in_the_tick_it_started(btcpp):
    check_trace(node("RetryUntilSuccessful", "retry", C("c"), num_attempts=3), {"c": "F"}, [
        Tick("R", "retry=R c=-", ticked="c"),
        Tick("R", "retry=R c=-", ticked="c"),
        Tick("F", "retry=- c=-", ticked="c"),
        Tick("R", "retry=R c=-", ticked="c"),
    ], btcpp=btcpp)


def test_retry_succeeds_with_its_child_and_restarts_its_attempt_count(btcpp):
    check_trace(node("RetryUntilSuccessful", "retry", A("a"), num_attempts=2), {"a": "FSFF"}, [
        Tick("R", "retry=R a=-", ticked="a"),
        Tick("S", "retry=- a=-", ticked="a"),
        Tick("R", "retry=R a=-", ticked="a"),
        Tick("F", "retry=- a=-", ticked="a"),
    ], btcpp=btcpp)


def test_retry_retries_in_the_same_tick_after_a_running_child_fails(btcpp):
    check_trace(node("RetryUntilSuccessful", "retry", A("a"), num_attempts=2), {"a": "RFS"}, [
        Tick("R", "retry=R a=R", ticked="a"),
        Tick("S", "retry=- a=-", ticked="a a"),
    ], btcpp=btcpp)


def test_retry_with_zero_attempts_fails_without_ticking_its_child(btcpp):
    check_trace(node("RetryUntilSuccessful", "retry", A("a"), num_attempts=0), {"a": "S"}, [
        Tick("F", "retry=- a=-"),
    ], btcpp=btcpp)


# -- Timeout (engine clock) ----------------------------------------------------------------

def test_timeout_halts_the_running_child_and_fails_at_the_first_tick_past_the_deadline():
    check_trace(node("Timeout", "to", A("a"), msec=1500), {"a": "R"}, [
        Tick("R", "to=R a=R", ticked="a"),             # t=0.0: deadline 1.5
        Tick("R", "to=R a=R", ticked="a"),             # t=1.0
        Tick("F", "to=- a=-", halted="a"),             # t=2.0: past the deadline, a not ticked
        Tick("R", "to=R a=R", ticked="a"),             # t=3.0: a new deadline, 4.5
        Tick("R", "to=R a=R", ticked="a"),             # t=4.0
    ], times=[0.0, 1.0, 2.0, 3.0, 4.0])


def test_timeout_deadline_is_inclusive_and_counted_from_the_first_tick():
    check_trace(node("Timeout", "to", A("a"), msec=1000), {"a": "R"}, [
        Tick("R", "to=R a=R", ticked="a"),             # t=10.0: deadline 11.0
        Tick("F", "to=- a=-", halted="a"),             # t=11.0: at the deadline
    ], times=[10.0, 11.0])


def test_timeout_passes_the_child_status_and_drops_the_deadline_when_the_child_completes():
    check_trace(node("Timeout", "to", A("a"), msec=1500), {"a": "RSRR"}, [
        Tick("R", "to=R a=R", ticked="a"),             # t=0
        Tick("S", "to=- a=-", ticked="a"),             # t=1: done in time
        Tick("R", "to=R a=R", ticked="a"),             # t=5: new deadline 6.5
        Tick("R", "to=R a=R", ticked="a"),             # t=6
    ], times=[0.0, 1.0, 5.0, 6.0])


def test_timeout_with_zero_msec_never_times_out():
    check_trace(node("Timeout", "to", A("a"), msec=0), {"a": "R"}, [
        Tick("R", "to=R a=R", ticked="a"),
        Tick("R", "to=R a=R", ticked="a"),
    ], times=[0.0, 1e6])


def test_timeout_halted_by_its_parent_drops_the_deadline():
    tree = node("ReactiveSequence", "rs", C("guard"), node("Timeout", "to", A("a"), msec=1500))
    check_trace(tree, {"guard": "SFSS", "a": "R"}, [
        Tick("R", "rs=R guard=- to=R a=R", ticked="guard a"),   # t=0: deadline 1.5
        Tick("F", "rs=- guard=- to=- a=-", ticked="guard", halted="a"),  # t=1
        Tick("R", "rs=R guard=- to=R a=R", ticked="guard a"),   # t=2: deadline 3.5
        Tick("R", "rs=R guard=- to=R a=R", ticked="guard a"),   # t=3
    ], times=[0.0, 1.0, 2.0, 3.0])


# -- SubTree -------------------------------------------------------------------------------

def test_subtree_passes_its_child_status_through_and_numbers_its_nodes_in_preorder(btcpp):
    main = node("Sequence", "seq", C("c1"), Node.make("SubTree", name="sub", subtree="Evade"),
                C("c4"))
    body = node("Fallback", "fb", C("c2"), A("a3"))
    tree = BehaviorTree(main="Main", trees=(("Main", main), ("Evade", body)))
    check_trace(tree, {"c1": "S", "c2": "F", "a3": "RS", "c4": "S"}, [
        Tick("R", "seq=R c1=S sub=R fb=R c2=F a3=R c4=-", ticked="c1 c2 a3"),
        Tick("S", "seq=- c1=- sub=- fb=- c2=- a3=- c4=-", ticked="a3 c4"),
    ], btcpp=btcpp)


def test_subtree_halted_by_its_parent_halts_the_running_node_inside(btcpp):
    main = node("ReactiveSequence", "rs", C("guard"),
                Node.make("SubTree", name="sub", subtree="Work"))
    body = node("Sequence", "seq", A("a"), A("b"))
    tree = BehaviorTree(main="Main", trees=(("Main", main), ("Work", body)))
    check_trace(tree, {"guard": "SF", "a": "S", "b": "R"}, [
        Tick("R", "rs=R guard=- sub=R seq=R a=S b=R", ticked="guard a b"),
        Tick("F", "rs=- guard=- sub=- seq=- a=- b=-", ticked="guard", halted="b"),
    ], btcpp=btcpp)
