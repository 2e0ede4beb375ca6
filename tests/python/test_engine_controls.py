"""Control nodes against hand-written traces, tick by tick, every node's status.

Each expected trace is checked three times: the engine with one agent, the
engine with a batch of three identical agents, and real BehaviorTree.CPP v4.
In a `Tick`, `status` is every node's status *after* the tick (`-` is
IDLE); BT.CPP resets children to IDLE when their parent completes and the
root when the tree completes, which is why a completed tick shows dashes.
"""

from __future__ import annotations

import pytest

from bt_synth.tree import Node
from btcpp_reference import A, BtcppRunner, C, Tick, check_trace


@pytest.fixture(scope="module")
def btcpp():
    return BtcppRunner()


def node(kind: str, name: str, *children: Node, **ports) -> Node:
    return Node.make(kind, *children, name=name, ports=ports)


# -- Sequence ------------------------------------------------------------------------------

def test_sequence_resumes_at_running_child_without_reticking_earlier_children(btcpp):
    tree = node("Sequence", "seq", C("c"), A("a"), A("b"))
    check_trace(tree, {"c": "S", "a": "RRS", "b": "S"}, [
        Tick("R", "seq=R c=S a=R b=-", ticked="c a"),
        Tick("R", "seq=R c=S a=R b=-", ticked="a"),
        Tick("S", "seq=- c=- a=- b=-", ticked="a b"),
        Tick("R", "seq=R c=S a=R b=-", ticked="c a"),
    ], btcpp=btcpp)


def test_sequence_fails_on_child_failure_resets_children_and_restarts_from_first(btcpp):
    tree = node("Sequence", "seq", A("a"), A("b"), A("c"))
    check_trace(tree, {"a": "S", "b": "RF", "c": "S"}, [
        Tick("R", "seq=R a=S b=R c=-", ticked="a b"),
        Tick("F", "seq=- a=- b=- c=-", ticked="b"),
        Tick("R", "seq=R a=S b=R c=-", ticked="a b"),
    ], btcpp=btcpp)


def test_sequence_halted_by_its_parent_halts_running_child_and_restarts_from_first(btcpp):
    tree = node("ReactiveSequence", "rs", C("guard"), node("Sequence", "seq", A("a"), A("b")))
    check_trace(tree, {"guard": "SSFS", "a": "S", "b": "R"}, [
        Tick("R", "rs=R guard=- seq=R a=S b=R", ticked="guard a b"),
        Tick("R", "rs=R guard=- seq=R a=S b=R", ticked="guard b"),
        Tick("F", "rs=- guard=- seq=- a=- b=-", ticked="guard", halted="b"),
        Tick("R", "rs=R guard=- seq=R a=S b=R", ticked="guard a b"),
    ], btcpp=btcpp)


# -- SequenceWithMemory --------------------------------------------------------------------

def test_sequence_with_memory_retries_failed_child_without_reticking_succeeded_ones(btcpp):
    tree = node("SequenceWithMemory", "swm", A("a"), A("b"), A("c"))
    check_trace(tree, {"a": "RS", "b": "FRS", "c": "RS"}, [
        Tick("R", "swm=R a=R b=- c=-", ticked="a"),
        # b fails: b and the children after it are reset, a keeps SUCCESS.
        Tick("F", "swm=- a=S b=- c=-", ticked="a b"),
        Tick("R", "swm=R a=S b=R c=-", ticked="b"),
        Tick("R", "swm=R a=S b=S c=R", ticked="b c"),
        Tick("S", "swm=- a=- b=- c=-", ticked="c"),
    ], btcpp=btcpp)


def test_sequence_with_memory_returns_running_after_a_child_succeeds_in_the_tick_it_started(btcpp):
    tree = node("SequenceWithMemory", "swm", C("c1"), C("c2"))
    check_trace(tree, {"c1": "S", "c2": "S"}, [
        Tick("R", "swm=R c1=S c2=-", ticked="c1"),
        Tick("S", "swm=- c1=- c2=-", ticked="c2"),
    ], btcpp=btcpp)


def test_sequence_with_memory_wake_up_makes_tick_once_tick_again_at_once(btcpp):
    tree = node("SequenceWithMemory", "swm", C("c1"), C("c2"))
    check_trace(tree, {"c1": "S", "c2": "S"}, [
        Tick("S", "swm=- c1=- c2=-", ticked="c1 c2"),
        Tick("S", "swm=- c1=- c2=-", ticked="c1 c2"),
    ], btcpp=btcpp, once=True)


# -- ReactiveSequence ----------------------------------------------------------------------

def test_reactive_sequence_halts_running_child_when_condition_fails(btcpp):
    tree = node("ReactiveSequence", "rs", C("c"), A("a"))
    check_trace(tree, {"c": "SSF", "a": "R"}, [
        # The RUNNING child halts every other child: c is reset to IDLE.
        Tick("R", "rs=R c=- a=R", ticked="c a"),
        Tick("R", "rs=R c=- a=R", ticked="c a"),
        Tick("F", "rs=- c=- a=-", ticked="c", halted="a"),
    ], btcpp=btcpp)


def test_reactive_sequence_reticks_every_child_from_the_first_and_succeeds_when_all_do(btcpp):
    tree = node("ReactiveSequence", "rs", C("c"), A("a"))
    check_trace(tree, {"c": "S", "a": "RRS"}, [
        Tick("R", "rs=R c=- a=R", ticked="c a"),
        Tick("R", "rs=R c=- a=R", ticked="c a"),
        Tick("S", "rs=- c=- a=-", ticked="c a"),
    ], btcpp=btcpp)


def test_reactive_sequence_with_two_async_children_halts_the_later_one_when_the_first_runs(btcpp):
    tree = node("ReactiveSequence", "rs", A("a"), A("b"))
    check_trace(tree, {"a": "SR", "b": "R"}, [
        Tick("R", "rs=R a=- b=R", ticked="a b"),
        Tick("R", "rs=R a=R b=-", ticked="a", halted="b"),
        Tick("R", "rs=R a=- b=R", ticked="a b"),
    ], btcpp=btcpp)


# -- Fallback ------------------------------------------------------------------------------

def test_fallback_resumes_at_running_child_and_succeeds_on_its_success(btcpp):
    tree = node("Fallback", "fb", C("c"), A("a"), A("b"))
    check_trace(tree, {"c": "F", "a": "RS", "b": "S"}, [
        Tick("R", "fb=R c=F a=R b=-", ticked="c a"),
        Tick("S", "fb=- c=- a=- b=-", ticked="a"),
        Tick("R", "fb=R c=F a=R b=-", ticked="c a"),
    ], btcpp=btcpp)


def test_fallback_fails_when_every_child_fails_and_resets_them_to_idle(btcpp):
    tree = node("Fallback", "fb", C("c1"), C("c2"))
    check_trace(tree, {"c1": "F", "c2": "F"}, [
        Tick("F", "fb=- c1=- c2=-", ticked="c1 c2"),
        Tick("F", "fb=- c1=- c2=-", ticked="c1 c2"),
    ], btcpp=btcpp)


def test_fallback_halted_by_its_parent_halts_running_child_and_restarts_from_first(btcpp):
    tree = node("ReactiveFallback", "rf", C("alarm"), node("Fallback", "fb", C("c"), A("a")))
    check_trace(tree, {"alarm": "FFS", "c": "F", "a": "R"}, [
        Tick("R", "rf=R alarm=- fb=R c=F a=R", ticked="alarm c a"),
        Tick("R", "rf=R alarm=- fb=R c=F a=R", ticked="alarm a"),
        Tick("S", "rf=- alarm=- fb=- c=- a=-", ticked="alarm", halted="a"),
        Tick("R", "rf=R alarm=- fb=R c=F a=R", ticked="alarm c a"),
    ], btcpp=btcpp)


# -- ReactiveFallback ----------------------------------------------------------------------

def test_reactive_fallback_halts_running_child_when_an_earlier_child_succeeds(btcpp):
    tree = node("ReactiveFallback", "rf", C("c"), A("a"))
    check_trace(tree, {"c": "FFS", "a": "R"}, [
        Tick("R", "rf=R c=- a=R", ticked="c a"),
        Tick("R", "rf=R c=- a=R", ticked="c a"),
        Tick("S", "rf=- c=- a=-", ticked="c", halted="a"),
    ], btcpp=btcpp)


def test_reactive_fallback_fails_when_every_child_fails(btcpp):
    tree = node("ReactiveFallback", "rf", C("c1"), A("a"))
    check_trace(tree, {"c1": "F", "a": "RF"}, [
        Tick("R", "rf=R c1=- a=R", ticked="c1 a"),
        Tick("F", "rf=- c1=- a=-", ticked="c1 a"),
    ], btcpp=btcpp)


# -- Parallel ------------------------------------------------------------------------------

def test_parallel_does_not_retick_completed_children_and_keeps_their_status(btcpp):
    tree = node("Parallel", "par", A("a"), A("b"), success_count=-1, failure_count=1)
    check_trace(tree, {"a": "S", "b": "RRS"}, [
        Tick("R", "par=R a=S b=R", ticked="a b"),
        Tick("R", "par=R a=S b=R", ticked="b"),
        Tick("S", "par=- a=- b=-", ticked="b"),
    ], btcpp=btcpp)


def test_parallel_succeeds_at_success_count_without_ticking_the_rest_and_halts_them(btcpp):
    tree = node("Parallel", "par", A("a"), A("b"), success_count=1, failure_count=1)
    check_trace(tree, {"a": "RS", "b": "R"}, [
        Tick("R", "par=R a=R b=R", ticked="a b"),
        Tick("S", "par=- a=- b=-", ticked="a", halted="b"),
    ], btcpp=btcpp)


def test_parallel_fails_as_soon_as_success_count_becomes_unreachable(btcpp):
    tree = node("Parallel", "par", A("a"), A("b"), A("c"), success_count=2, failure_count=3)
    check_trace(tree, {"a": "F", "b": "F", "c": "R"}, [
        Tick("F", "par=- a=- b=- c=-", ticked="a b"),
    ], btcpp=btcpp)


def test_parallel_negative_counts_mean_children_plus_one_plus_count(btcpp):
    # 3 children: success_count=-2 needs 2 successes, failure_count=-1 needs 3 failures.
    tree = node("Parallel", "par", A("a"), A("b"), A("c"), success_count=-2, failure_count=-1)
    check_trace(tree, {"a": "S", "b": "RS", "c": "F"}, [
        Tick("R", "par=R a=S b=R c=F", ticked="a b c"),
        Tick("S", "par=- a=- b=- c=-", ticked="b"),
    ], btcpp=btcpp)


def test_parallel_failure_count_reached_fails_and_halts_running_children(btcpp):
    tree = node("Parallel", "par", A("a"), A("b"), success_count=-1, failure_count=1)
    check_trace(tree, {"a": "R", "b": "RF"}, [
        Tick("R", "par=R a=R b=R", ticked="a b"),
        Tick("F", "par=- a=- b=-", ticked="a b", halted="a"),
    ], btcpp=btcpp)
