"""Compiling trees: node order, and one clear InputError (with line) per kind of bad tree."""

from __future__ import annotations

import pytest

from bt_synth.engine import SUCCESS, LeafRegistry, compile_tree
from bt_synth.errors import InputError
from bt_synth.nodes import NodeCatalogue, NodeSpec, PortSpec
from bt_synth.tree import BehaviorTree, Node

CATALOGUE = NodeCatalogue([
    NodeSpec(id="Check", category="condition", ports=(PortSpec("limit", "double", "1.0"),)),
    NodeSpec(id="Go", category="action",
             ports=(PortSpec("speed", "double", None, minimum=0.0, maximum=2.7),
                    PortSpec("done", "bool", "{done}", direction="output"))),
    NodeSpec(id="Unimplemented", category="action"),
])
LEAVES = LeafRegistry()
LEAVES.register("Check", tick=lambda agents, ctx, ports: SUCCESS)
LEAVES.register("Go", tick=lambda agents, ctx, ports: SUCCESS)


def compile_(tree) -> object:
    return compile_tree(tree, catalogue=CATALOGUE, leaves=LEAVES)


def rejects(tree, message: str, line: int | None) -> None:
    with pytest.raises(InputError, match=message) as caught:
        compile_(tree)
    assert caught.value.line == line
    assert "Traceback" not in str(caught.value)


def test_nodes_are_numbered_depth_first_preorder_with_subtrees_inlined_like_btcpp_uids():
    tree = BehaviorTree(main="Main", trees=(
        ("Main", Node.make("Sequence", Node.make("Check", name="a"),
                           Node.make("SubTree", name="sub", subtree="Sub"),
                           Node.make("Check", name="d"))),
        ("Sub", Node.make("Fallback", Node.make("Check", name="b"), Node.make("Check", name="c"),
                          name="fb")),
    ))
    compiled = compile_(tree)
    assert [(n.uid, n.name or n.id) for n in compiled.nodes] == [
        (1, "Sequence"), (2, "a"), (3, "sub"), (4, "fb"), (5, "b"), (6, "c"), (7, "d")]
    # BT.CPP's paths: the SubTree's name opens its instance, a node without a name gets ::uid.
    assert compiled.node_by_uid(5).path == "sub/b"
    assert compiled.node_by_uid(1).path == "Sequence::1"
    assert compiled.nodes[3].parent == 2 and compiled.nodes[2].children == (3,)


def test_v3_spellings_compile_to_their_v4_node_types():
    compiled = compile_(Node.make("SequenceStar", Node.make("Check")))
    assert compiled.nodes[0].kind == "SequenceWithMemory"


def test_unknown_node_type_names_the_type_and_line():
    rejects(Node.make("Sequence", Node.make("Hover", line=4), line=3),
            "unknown node type 'Hover'", 4)


def test_decorator_with_two_children_is_refused():
    rejects(Node.make("Inverter", Node.make("Check"), Node.make("Check"), line=2),
            "Inverter is a decorator and takes exactly 1 child, found 2", 2)


def test_control_without_children_is_refused():
    rejects(Node.make("Fallback", line=9), "Fallback is a control node and needs at least 1 child, found none", 9)


def test_leaf_with_children_is_refused():
    rejects(Node.make("Check", Node.make("Check"), line=5), "Check is a condition and takes no children, found 1", 5)


def test_missing_required_port_is_refused():
    rejects(Node.make("Repeat", Node.make("Check"), line=6), "missing required port 'num_cycles'", 6)
    rejects(Node.make("Go", line=8), "missing required port 'speed'", 8)


def test_literal_that_does_not_parse_or_is_out_of_bounds_is_refused():
    rejects(Node.make("Repeat", Node.make("Check"), ports={"num_cycles": "three"}, line=3),
            "expects an integer, got 'three'", 3)
    rejects(Node.make("Go", ports={"speed": "3.5"}, line=4), "above its maximum 2.7", 4)


def test_unknown_port_is_refused_with_the_known_ones_listed():
    rejects(Node.make("Check", ports={"range": "5"}, line=2),
            r"Check: unknown port 'range' \(its ports: limit\)", 2)


def test_builtin_port_from_the_blackboard_is_refused():
    rejects(Node.make("Timeout", Node.make("Check"), ports={"msec": "{budget}"}, line=11),
            "port 'msec' must be a literal", 11)


def test_output_port_given_a_literal_is_refused():
    rejects(Node.make("Go", ports={"speed": "1", "done": "true"}, line=12),
            "output port 'done' must name a blackboard key", 12)


def test_leaf_without_an_implementation_is_refused():
    rejects(Node.make("Unimplemented", line=13),
            "no implementation registered for action 'Unimplemented'", 13)


def test_unknown_and_recursive_subtrees_are_refused():
    rejects(Node.make("SubTree", subtree="Nowhere", line=14),
            "names the BehaviorTree 'Nowhere', which the document does not define", 14)
    loop = BehaviorTree(main="A", trees=(
        ("A", Node.make("SubTree", subtree="B", line=1)),
        ("B", Node.make("Sequence", Node.make("SubTree", subtree="A", line=2))),
    ))
    rejects(loop, "recursive SubTree: A -> B -> A", 2)


def test_parallel_count_larger_than_its_children_is_refused():
    rejects(Node.make("Parallel", Node.make("Check"), Node.make("Check"),
                      ports={"success_count": "3"}, line=15),
            "success_count=3 needs 3 children, it has 2", 15)


def test_pre_and_post_condition_scripts_that_do_not_parse_are_refused_with_their_line():
    rejects(Node.make("Check", ports={"_skipIf": "x >"}, line=17),
            r"_skipIf: the script 'x >' does not parse", 17)


def test_every_builtin_control_and_decorator_has_an_engine_implementation():
    from bt_synth.engine.instance import _BUILDERS
    from bt_synth.engine.script_nodes import BUILDERS as SCRIPT_BUILDERS
    from bt_synth.nodes import BUILTIN_NODES
    assert sorted(s.id for s in BUILTIN_NODES.values() if s.category != "subtree") == \
        sorted(k for k in {**_BUILDERS, **SCRIPT_BUILDERS} if k != "SubTree")


def test_a_custom_control_is_refused_because_only_builtins_have_an_implementation():
    catalogue = NodeCatalogue([NodeSpec(id="MyControl", category="control", min_children=1,
                                        max_children=None, family="sequence"),
                               NodeSpec(id="Check", category="condition")])
    with pytest.raises(InputError, match="implements only the built-in control") as caught:
        compile_tree(Node.make("MyControl", Node.make("Check"), line=4), catalogue=catalogue,
                     leaves=LEAVES)
    assert caught.value.line == 4


def test_control_families_say_how_the_children_outcomes_combine():
    from bt_synth.nodes import BUILTIN_NODES, FALLBACK, PARALLEL, SEQUENCE
    families = {s.id: (s.family, s.reactive) for s in BUILTIN_NODES.values() if s.category == "control"}
    assert families == {
        "Sequence": (SEQUENCE, False), "SequenceWithMemory": (SEQUENCE, False),
        "ReactiveSequence": (SEQUENCE, True), "Fallback": (FALLBACK, False),
        "ReactiveFallback": (FALLBACK, True), "Parallel": (PARALLEL, False),
        # BT.CPP v4's other controls follow rules of their own.
        "ParallelAll": ("", False), "IfThenElse": ("", False), "WhileDoElse": ("", False),
        **{f"Switch{cases}": ("", False) for cases in range(2, 7)}}
    assert all(not s.family for s in BUILTIN_NODES.values() if s.category != "control")
    with pytest.raises(ValueError, match="cannot have family"):
        NodeCatalogue([NodeSpec(id="Odd", category="action", family="sequence")])
