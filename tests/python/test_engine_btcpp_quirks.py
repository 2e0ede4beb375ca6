"""Where BehaviorTree.CPP 4.8 behaves differently from what its documentation suggests.

The engine follows the library, not the prose, so that a tree designed
here does the same thing when loaded into BT.CPP. Each test names one such
behaviour and checks it on both the engine and real BT.CPP.
"""

from __future__ import annotations

import time

import pytest

from bt_synth.engine import RUNNING, SUCCESS, compile_tree
from bt_synth.tree import Node
from btcpp_reference import (
    SCRIPTED_ACTION,
    SCRIPTED_CONDITION,
    A,
    BtcppRunner,
    C,
    Tick,
    check_trace,
    scripted_catalogue,
    scripted_registry,
)


@pytest.fixture(scope="module")
def btcpp():
    return BtcppRunner()


def node(kind: str, name: str, *children: Node, **ports) -> Node:
    return Node.make(kind, *children, name=name, ports=ports)


def test_btcpp_sequence_with_memory_keeps_its_child_index_when_halted(btcpp):
    # The docs describe halting as a restart; BT.CPP's SequenceWithMemory::halt
    # leaves current_child_idx_ alone, so after a halt it resumes where it was.
    tree = node("ReactiveSequence", "rs", C("guard"),
                node("SequenceWithMemory", "swm", A("a"), A("b")))
    check_trace(tree, {"guard": "SSFS", "a": "S", "b": "R"}, [
        Tick("R", "rs=R guard=- swm=R a=S b=-", ticked="guard a"),
        Tick("R", "rs=R guard=- swm=R a=S b=R", ticked="guard b"),
        Tick("F", "rs=- guard=- swm=- a=- b=-", ticked="guard", halted="b"),
        Tick("R", "rs=R guard=- swm=R a=- b=R", ticked="guard b"),
    ], btcpp=btcpp)


def test_btcpp_sequence_with_memory_children_before_a_failure_keep_success_status(btcpp):
    # After a FAILURE only the failed child and those after it are reset; the
    # earlier children still show SUCCESS while the sequence itself is IDLE.
    tree = node("Sequence", "seq", node("SequenceWithMemory", "swm", A("a"), A("b")), C("never"))
    check_trace(tree, {"a": "RS", "b": "F", "never": "S"}, [
        Tick("R", "seq=R swm=R a=R b=- never=-", ticked="a"),
        Tick("F", "seq=- swm=- a=S b=- never=-", ticked="a b"),
    ], btcpp=btcpp)


def test_btcpp_repeat_yields_running_after_each_cycle_that_completes_at_once(btcpp):
    # The docs say Repeat ticks its child num_cycles times; in a factory-built
    # tree every node can wake the tree up, so a cycle that completes in the
    # tick it started ends the tick with RUNNING (tickExactlyOnce) ...
    tree = node("Repeat", "rep", C("c"), num_cycles=2)
    check_trace(tree, {"c": "S"}, [
        Tick("R", "rep=R c=-", ticked="c"),
        Tick("S", "rep=- c=-", ticked="c"),
    ], btcpp=btcpp)
    # ... and tickOnce ticks the whole tree again at once.
    check_trace(tree, {"c": "S"}, [
        Tick("S", "rep=- c=-", ticked="c c"),
    ], btcpp=btcpp, once=True)


def test_btcpp_retry_yields_running_after_each_attempt_that_fails_at_once(btcpp):
    tree = node("RetryUntilSuccessful", "retry", C("c"), num_attempts=2)
    check_trace(tree, {"c": "F"}, [
        Tick("R", "retry=R c=-", ticked="c"),
        Tick("F", "retry=- c=-", ticked="c"),
    ], btcpp=btcpp)


def test_btcpp_wake_up_left_pending_by_tick_exactly_once_reticks_the_next_tick_once(btcpp):
    # tickExactlyOnce does not consume the wake-up signal; the next tickOnce
    # finds it after its first root tick and ticks the root again.
    tree = node("Sequence", "seq", node("SequenceWithMemory", "swm", C("c1"), C("c2")), A("a"))
    check_trace(tree, {"c1": "S", "c2": "S", "a": "RS"}, [
        Tick("R", "seq=R swm=R c1=S c2=- a=-", ticked="c1"),
        Tick("S", "seq=- swm=- c1=- c2=- a=-", ticked="c2 a a"),
    ], btcpp=btcpp, once=[False, True])


def test_btcpp_parallel_failure_count_zero_fails_only_while_no_child_has_failed(btcpp):
    # BT.CPP compares the failure count with failure_count using ==, so with
    # failure_count="0" a Parallel fails right after a RUNNING first child,
    # but goes on after a first child that failed.
    tree = node("Parallel", "par", A("a"), A("b"), success_count=1, failure_count=0)
    check_trace(tree, {"a": "RF", "b": "S"}, [
        Tick("F", "par=- a=- b=-", ticked="a", halted="a"),
        Tick("S", "par=- a=- b=-", ticked="a b"),
    ], btcpp=btcpp)


def test_btcpp_reactive_sequence_resets_children_that_succeeded_to_idle_while_one_runs(btcpp):
    # A RUNNING child makes ReactiveSequence "halt" every other child, which
    # resets the conditions that just succeeded to IDLE.
    tree = node("ReactiveSequence", "rs", C("c1"), C("c2"), A("a"))
    check_trace(tree, {"c1": "S", "c2": "S", "a": "R"}, [
        Tick("R", "rs=R c1=- c2=- a=R", ticked="c1 c2 a"),
    ], btcpp=btcpp)


def test_btcpp_halt_tree_keeps_the_sequence_with_memory_index(btcpp):
    tree = node("SequenceWithMemory", "swm", C("c1"), A("a"))
    registry, _ = scripted_registry([{1: [SUCCESS], 2: [RUNNING]}])
    compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
    instance = compiled.instantiate(1)
    instance.tick_exactly_once(time=0.0)               # c1 succeeds: RUNNING, index 1
    instance.halt()
    assert instance.status().ravel().tolist() == [0, 0, 0]
    assert instance.child_indices()[0].tolist() == [1]
    after = instance.tick_exactly_once(time=1.0)
    assert after.node_ticks[:, 0].tolist() == [1, 0, 1]  # resumes at a, c1 not ticked

    bt = btcpp.bt
    factory = bt.BehaviorTreeFactory()
    ticked = []
    factory.register_simple_condition(SCRIPTED_CONDITION,
                                      lambda n: (ticked.append("c1"), bt.NodeStatus.SUCCESS)[1])
    factory.register_simple_stateful_action(
        SCRIPTED_ACTION, lambda n: (ticked.append("a"), bt.NodeStatus.RUNNING)[1],
        lambda n: (ticked.append("a"), bt.NodeStatus.RUNNING)[1], lambda n: None)
    reference = factory.create_tree_from_text(
        '<root BTCPP_format="4"><BehaviorTree ID="M"><SequenceWithMemory>'
        f'<{SCRIPTED_CONDITION}/><{SCRIPTED_ACTION}/></SequenceWithMemory></BehaviorTree></root>')
    assert reference.tick_exactly_once() == bt.NodeStatus.RUNNING
    reference.halt_tree()
    ticked.clear()
    assert reference.tick_exactly_once() == bt.NodeStatus.RUNNING
    assert ticked == ["a"]


def test_btcpp_timeout_with_zero_msec_never_times_out(btcpp):
    # BT.CPP only starts a timer when msec > 0.
    check_trace(node("Timeout", "to", A("a"), msec=0), {"a": "R"}, [
        Tick("R", "to=R a=R", ticked="a"),
        Tick("R", "to=R a=R", ticked="a"),
    ], times=[0.0, 3600.0])
    bt = btcpp.bt
    factory = bt.BehaviorTreeFactory()
    factory.register_simple_stateful_action("Busy", lambda n: bt.NodeStatus.RUNNING,
                                            lambda n: bt.NodeStatus.RUNNING, lambda n: None)
    statuses = {}
    for msec in (0, 1):
        tree = factory.create_tree_from_text(
            f'<root BTCPP_format="4"><BehaviorTree ID="M"><Timeout msec="{msec}"><Busy/>'
            '</Timeout></BehaviorTree></root>')
        tree.tick_exactly_once()
        time.sleep(0.25)            # BT.CPP's timer thread fires after 1 ms; wide margin for a loaded host
        statuses[msec] = tree.tick_exactly_once()
    assert statuses[0] == bt.NodeStatus.RUNNING
    assert statuses[1] == bt.NodeStatus.FAILURE
