"""Delay on the tick clock: RUNNING until delay_msec has passed since its first tick, then the child.

BT.CPP runs the delay on a timer thread; the engine compares the clock passed
to each tick (the simulation time in rollouts) with the start of the delay.
"""

from __future__ import annotations

import time

import behaviortreepy as bt

from bt_synth.tree import Node
from btcpp_reference import SCRIPTED_CONDITION, A, C, Tick, check_trace


def delay(name: str, child: Node, msec: int) -> Node:
    return Node.make("Delay", child, name=name, ports={"delay_msec": msec})


def test_delay_runs_until_its_time_has_passed_then_ticks_the_child():
    check_trace(delay("d", A("a"), 2000), {"a": "RS"}, [
        Tick("R", "d=R a=-"),
        Tick("R", "d=R a=-"),
        Tick("R", "d=R a=R", ticked="a"),
        Tick("S", "d=- a=-", ticked="a"),
    ], times=[0.0, 1.0, 2.0, 3.0])


def test_delay_starts_again_after_its_child_completed():
    check_trace(delay("d", C("c"), 1000), {"c": "S"}, [
        Tick("R", "d=R c=-"),
        Tick("S", "d=- c=-", ticked="c"),
        Tick("R", "d=R c=-"),
        Tick("R", "d=R c=-"),
        Tick("S", "d=- c=-", ticked="c"),
    ], times=[0.0, 1.0, 5.0, 5.5, 6.0])


def test_delay_with_zero_msec_still_returns_running_at_its_first_tick():
    check_trace(delay("d", C("c"), 0), {"c": "S"}, [
        Tick("R", "d=R c=-"),
        Tick("S", "d=- c=-", ticked="c"),
    ], times=[0.0, 0.0])


def test_halting_a_delay_drops_it_and_the_next_tick_waits_again():
    tree = Node.make("ReactiveSequence", C("guard"), delay("d", A("a"), 1000), name="rs")
    check_trace(tree, {"guard": "SFS", "a": "R"}, [
        Tick("R", "rs=R guard=- d=R a=-", ticked="guard"),
        Tick("F", "rs=- guard=- d=- a=-", ticked="guard"),
        Tick("R", "rs=R guard=- d=R a=-", ticked="guard"),
    ], times=[0.0, 5.0, 5.5])


def test_behaviortree_cpp_delay_waits_its_time_then_ticks_the_child():
    ticks = []
    factory = bt.BehaviorTreeFactory()
    factory.register_simple_condition(SCRIPTED_CONDITION,
                                      lambda node: (ticks.append(1), bt.NodeStatus.SUCCESS)[1])
    tree = factory.create_tree_from_text(
        f'<root BTCPP_format="4"><BehaviorTree ID="M"><Delay delay_msec="50"><{SCRIPTED_CONDITION}/>'
        '</Delay></BehaviorTree></root>')
    assert tree.tick_exactly_once() == bt.NodeStatus.RUNNING and not ticks
    time.sleep(0.3)   # wide margin for a loaded host
    assert tree.tick_exactly_once() == bt.NodeStatus.SUCCESS and len(ticks) == 1
    check_trace(delay("d", C("c"), 50), {"c": "S"}, [
        Tick("R", "d=R c=-"),
        Tick("S", "d=- c=-", ticked="c"),
    ], times=[0.0, 0.3])
