"""SubTree blackboard scopes and port remapping, as BT.CPP v4 defines them."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth.engine import SUCCESS, EngineError, LeafRegistry, compile_tree
from bt_synth.nodes import NodeCatalogue, NodeSpec, PortSpec
from bt_synth.tree import BehaviorTree, Node

CATALOGUE = NodeCatalogue([
    NodeSpec(id="Read", category="condition", ports=(PortSpec("value", "double", None),)),
    NodeSpec(id="ReadInt", category="condition", ports=(PortSpec("value", "int", None),)),
    NodeSpec(id="Write", category="action",
             ports=(PortSpec("value", "double", None, direction="output"),
                    PortSpec("amount", "double", "1.0"))),
])


def make_fleet(trees: dict[str, Node], main: str, n_agents: int = 2):
    """Compile with Read (records what it reads) and Write (writes `amount` + agent index)."""
    reads = []
    registry = LeafRegistry()
    registry.register("Read", tick=lambda agents, ctx, ports: (
        reads.append(np.asarray(ports["value"]).tolist()), SUCCESS)[1])
    registry.register("ReadInt", tick=lambda agents, ctx, ports: (
        reads.append(np.asarray(ports["value"]).tolist()), SUCCESS)[1])

    def write(agents, ctx, ports):
        ports.write("value", ports["amount"] + np.arange(ctx.n_agents), agents=agents)
        return SUCCESS

    registry.register("Write", tick=write)
    tree = BehaviorTree(main=main, trees=tuple(trees.items()))
    fleet = compile_tree(tree, catalogue=CATALOGUE, leaves=registry).instantiate(n_agents)
    return fleet, reads


def subtree(tree_id: str, **ports) -> Node:
    return Node.make("SubTree", subtree=tree_id, ports=ports)


def test_subtree_port_remapped_to_a_parent_key_reads_and_writes_that_key():
    fleet, reads = make_fleet({
        "Main": Node.make("Sequence", subtree("Inner", out="{speed}"),
                          Node.make("Read", ports={"value": "{speed}"})),
        "Inner": Node.make("Write", ports={"value": "{out}", "amount": "2.5"}),
    }, "Main")
    fleet.tick_exactly_once(time=0.0)
    assert fleet.blackboard.get("speed").tolist() == [2.5, 3.5]
    assert reads == [[2.5, 3.5]]


def test_subtree_literal_remap_is_parsed_by_the_port_that_reads_it():
    fleet, reads = make_fleet({
        "Main": Node.make("Sequence", subtree("Inner", limit="12.5"),
                          subtree("InnerInt", count="7")),
        "Inner": Node.make("Read", ports={"value": "{limit}"}),
        "InnerInt": Node.make("ReadInt", ports={"value": "{count}"}),
    }, "Main")
    fleet.tick_exactly_once(time=0.0)
    assert reads == [[12.5, 12.5], [7, 7]]
    assert not fleet.blackboard.has("limit")


def test_subtree_without_remapping_keeps_its_keys_private():
    fleet, reads = make_fleet({
        "Main": Node.make("Sequence", subtree("Inner"),
                          Node.make("Read", ports={"value": "{speed}"})),
        "Inner": Node.make("Write", ports={"value": "{speed}"}),
    }, "Main")
    with pytest.raises(EngineError, match="blackboard key 'speed' has no value yet"):
        fleet.tick_exactly_once(time=0.0)
    inner = fleet.scopes[1]
    assert inner.get("speed").tolist() == [1.0, 2.0]


def test_subtree_autoremap_shares_every_key_with_the_parent_except_private_ones():
    fleet, reads = make_fleet({
        "Main": Node.make("Sequence", subtree("Inner", _autoremap="true"),
                          Node.make("Read", ports={"value": "{speed}"})),
        "Inner": Node.make("Sequence", Node.make("Write", ports={"value": "{speed}"}),
                           Node.make("Write", ports={"value": "{_scratch}", "amount": "9"})),
    }, "Main")
    fleet.tick_exactly_once(time=0.0)
    assert reads == [[1.0, 2.0]]
    assert not fleet.blackboard.has("_scratch")
    assert fleet.scopes[1].get("_scratch").tolist() == [9.0, 10.0]


def test_at_prefixed_key_refers_to_the_root_blackboard_from_any_depth():
    fleet, reads = make_fleet({
        "Main": subtree("Outer"),
        "Outer": subtree("Inner"),
        "Inner": Node.make("Write", ports={"value": "{@shared}", "amount": "4"}),
    }, "Main")
    fleet.tick_exactly_once(time=0.0)
    assert fleet.blackboard.get("shared").tolist() == [4.0, 5.0]


def test_equals_shorthand_remaps_a_port_to_the_key_of_the_same_name():
    fleet, reads = make_fleet({
        "Main": Node.make("Sequence", subtree("Inner", value="{=}"),
                          Node.make("Read", ports={"value": "{value}"})),
        "Inner": Node.make("Write", ports={"value": "{=}"}),
    }, "Main")
    fleet.tick_exactly_once(time=0.0)
    assert reads == [[1.0, 2.0]]


def test_remapping_chains_through_nested_subtrees():
    fleet, reads = make_fleet({
        "Main": subtree("Outer", goal="{target_depth}"),
        "Outer": subtree("Inner", depth="{goal}"),
        "Inner": Node.make("Read", ports={"value": "{depth}"}),
    }, "Main", n_agents=3)
    fleet.blackboard.set("target_depth", np.array([5.0, 10.0, 15.0]))
    fleet.tick_exactly_once(time=0.0)
    assert reads == [[5.0, 10.0, 15.0]]


def test_each_subtree_instance_gets_its_own_scope():
    fleet, reads = make_fleet({
        "Main": Node.make("Sequence", subtree("Inner", amount="1"), subtree("Inner", amount="5")),
        "Inner": Node.make("Write", ports={"value": "{mine}", "amount": "{amount}"}),
    }, "Main")
    fleet.tick_exactly_once(time=0.0)
    assert fleet.scopes[1].get("mine").tolist() == [1.0, 2.0]
    assert fleet.scopes[2].get("mine").tolist() == [5.0, 6.0]
    assert [s.name for s in fleet.scopes] == ["Main", "Inner::2", "Inner::4"]


def test_blackboard_values_are_per_agent_and_writes_can_be_masked():
    fleet, reads = make_fleet({"Main": Node.make("Read", ports={"value": "{x}"})}, "Main", 3)
    fleet.blackboard.set("x", 1.0)
    fleet.blackboard.set("x", np.array([7.0, 8.0, 9.0]), agents=np.array([False, True, False]))
    fleet.tick_exactly_once(time=0.0)
    assert reads == [[1.0, 8.0, 1.0]]
    with pytest.raises(EngineError, match=r"shape \(3,\)"):
        fleet.blackboard.set("x", np.zeros(2))
