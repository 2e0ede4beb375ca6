"""The tree plan: uids and full paths as BehaviorTree.CPP v4 hands them out, ports and checks once.

The reference is the real BT.CPP (`behaviortreepy`): the XML its
FileLogger2 writes carries every node's `_uid`, every SubTree node's and
every tree instance's `_fullpath`, and a leaf's `full_path()` is read while
it ticks. Random documents of nested, reused SubTrees, named and unnamed
(and named after their tree, where BT.CPP's two kinds of path differ), must
give the same numbers and paths in the plan.
"""

from __future__ import annotations

import os
import struct
import tempfile

import defusedxml.ElementTree as SafeET
import numpy as np
import pytest

from bt_synth.engine import SUCCESS, LeafRegistry, compile_tree
from bt_synth.errors import InputError
from bt_synth.groot import read_tree_text, write_tree
from bt_synth.nodes import ACTION, NodeCatalogue, NodeSpec, PortSpec
from bt_synth.plan import TreeLimits, build_plan
from bt_synth.tree import BehaviorTree, Node

LEAF = "Leaf"
CATALOGUE = NodeCatalogue([
    NodeSpec(id=LEAF, category=ACTION, description="succeeds"),
    NodeSpec(id="Go", category=ACTION, ports=(PortSpec("speed", "double", "1.5"),
                                              PortSpec("goal", "string", None))),
])
# Controls and decorators under which every leaf is ticked in the first tick (each leaf succeeds).
CONTROLS = ("Sequence", "ReactiveSequence", "SequenceWithMemory", "Parallel")
DECORATORS = ("ForceSuccess", "Inverter")


def random_document(rng: np.random.Generator) -> BehaviorTree:
    """Trees T0 (main) .. Tk, each referring only to later ones, some several times, some by name."""
    n_trees = int(rng.integers(2, 5))
    names = iter(range(10_000))

    def name_of(default: str) -> str:
        roll = rng.random()
        if roll < 0.4:
            return ""
        if roll < 0.6:
            return default                              # a name equal to the type (or tree) ID
        return f"n{next(names)}"

    def grow(tree_index: int, depth: int) -> Node:
        roll = rng.random()
        later = n_trees - tree_index - 1
        if depth > 0 and later and roll < 0.25:
            target = f"T{tree_index + 1 + int(rng.integers(later))}"
            return Node.make("SubTree", subtree=target, name=name_of(target))
        if depth >= 3 or (depth > 0 and roll < 0.45):
            return Node.make(LEAF, name=name_of(LEAF))
        if roll < 0.8:
            kind = CONTROLS[int(rng.integers(len(CONTROLS)))]
            children = [grow(tree_index, depth + 1) for _ in range(int(rng.integers(1, 4)))]
            return Node.make(kind, *children, name=name_of(kind))
        # ForceSuccess over anything, or ForceSuccess over an Inverter: the tick goes on to the next sibling.
        kind = DECORATORS[int(rng.integers(len(DECORATORS)))]
        inner = Node.make(kind, grow(tree_index, depth + 1), name=name_of(kind))
        return inner if kind == "ForceSuccess" else Node.make("ForceSuccess", inner)

    return BehaviorTree(main="T0", trees=tuple((f"T{i}", grow(i, 0)) for i in range(n_trees)))


def btcpp_run(xml: str) -> tuple[str, dict[int, str]]:
    """BT.CPP's FileLogger2 tree XML for `xml`, and `full_path()` of every leaf by uid, from one tick."""
    import behaviortreepy as bt
    paths: dict[int, str] = {}

    def tick(node):
        paths[node.uid()] = node.full_path()
        return bt.NodeStatus.SUCCESS

    factory = bt.BehaviorTreeFactory()
    factory.register_simple_action(LEAF, tick)
    tree = factory.create_tree_from_text(xml)
    with tempfile.TemporaryDirectory() as folder:
        log_path = os.path.join(folder, "tree.btlog")
        logger = bt.FileLogger(tree, log_path)
        del logger                                      # the header is written when the logger is made
        data = open(log_path, "rb").read()
    length = struct.unpack_from("<i", data, 19)[0]
    tree.tick_once()
    return data[23:23 + length].decode("utf-8"), paths


def instances_of_xml(xml: str) -> list:
    """Per `<BehaviorTree>` of a BT.CPP XML: ID, _fullpath, and (tag, uid, SubTree _fullpath / name)."""
    out = []
    for body in SafeET.fromstring(xml.encode("utf-8")).findall("BehaviorTree"):
        nodes = [(e.tag, int(e.get("_uid")), e.get("_fullpath") if e.tag == "SubTree" else e.get("name"))
                 for e in body.iter() if e is not body]
        out.append((body.get("ID"), body.get("_fullpath"), nodes))
    return out


def instances_of_plan(plan) -> list:
    out = []
    for scope in plan.scopes:
        rows = [r for r in plan.rows if r.scope == scope.index]
        out.append((scope.tree_id, scope.path,
                    [(r.id, r.uid, r.fullpath if r.subtree else r.instance_name) for r in rows]))
    return out


def test_main_mid_inner_paths_are_btcpps_with_and_without_subtree_names():
    def document(mid_name: str, inner_name: str) -> BehaviorTree:
        return BehaviorTree(main="Main", trees=(
            ("Main", Node.make("Sequence", Node.make("SubTree", subtree="Mid", name=mid_name), Node.make(LEAF))),
            ("Mid", Node.make("Sequence", Node.make("SubTree", subtree="Inner", name=inner_name))),
            ("Inner", Node.make("Sequence", Node.make(LEAF, name="probe"), Node.make(LEAF))),
        ))

    plan = build_plan(document("", ""), CATALOGUE)
    assert [(r.uid, r.fullpath) for r in plan.rows] == [
        (1, "Sequence::1"), (2, "Mid::2"), (3, "Mid::2/Sequence::3"), (4, "Mid::2/Inner::4"),
        (5, "Mid::2/Inner::4/Sequence::5"), (6, "Mid::2/Inner::4/probe"), (7, "Mid::2/Inner::4/Leaf::7"),
        (8, "Leaf::8")]
    assert [s.path for s in plan.scopes] == ["", "Mid::2", "Mid::2/Inner::4"]
    named = build_plan(document("leg", "Inner"), CATALOGUE)
    assert [s.path for s in named.scopes] == ["", "leg", "leg/Inner"]
    # A SubTree named after its tree: the node's path still gets ::uid, its instance's does not (BT.CPP).
    assert named.rows[3].fullpath == "leg/Inner::4" and named.rows[5].fullpath == "leg/Inner/probe"
    for tree in (document("", ""), document("leg", "Inner")):
        xml, leaf_paths = btcpp_run(write_tree(tree, CATALOGUE))
        plan = build_plan(tree, CATALOGUE)
        assert instances_of_plan(plan) == instances_of_xml(xml)
        assert leaf_paths == {r.uid: r.fullpath for r in plan.rows if r.id == LEAF}


def test_uids_and_fullpaths_of_random_nested_subtrees_equal_btcpps():
    rng = np.random.default_rng(13)
    compared = refused = 0
    for _ in range(60):
        tree = random_document(rng)
        xml = write_tree(tree, CATALOGUE)
        try:
            plan = build_plan(read_tree_text(xml, CATALOGUE), CATALOGUE)
        except InputError as err:
            # Two SubTree instances with one path (named alike under one instance): BT.CPP refuses them
            # since 4.8.4 ("Duplicate SubTree path detected"); the older BT.CPP in behaviortreepy 0.1.4
            # still loads them, with both instances under one path.
            assert "another SubTree instance already has the path" in str(err)
            refused += 1
            continue
        their_xml, leaf_paths = btcpp_run(xml)
        assert instances_of_plan(plan) == instances_of_xml(their_xml)
        assert leaf_paths == {r.uid: r.fullpath for r in plan.rows if r.id == LEAF}
        compared += 1
    assert compared >= 40 and refused >= 1


def test_the_log_xml_and_the_engine_take_uids_and_paths_from_the_plan():
    from auv_bt_exec.btlog import tree_xml_with_uids
    rng = np.random.default_rng(5)
    leaves = LeafRegistry()
    leaves.register(LEAF, tick=lambda agents, ctx, ports: SUCCESS)
    for _ in range(10):
        tree = random_document(rng)
        try:
            plan = build_plan(tree, CATALOGUE)
        except InputError:
            continue
        assert instances_of_xml(tree_xml_with_uids(plan, CATALOGUE)) == instances_of_plan(plan)
        compiled = compile_tree(tree, catalogue=CATALOGUE, leaves=leaves)
        assert [(n.uid, n.path, n.parent, n.children, n.scope) for n in compiled.nodes] == \
               [(r.uid, r.fullpath, r.parent, r.children, r.scope) for r in plan.rows]


def test_ports_are_bound_once_with_defaults_references_and_subtree_scopes():
    tree = BehaviorTree(main="Main", trees=(
        ("Main", Node.make("SubTree", subtree="Leg", ports={"target": "{goal}", "pace": "2.5"})),
        ("Leg", Node.make("Sequence", Node.make("Go", ports={"goal": "{target}", "speed": "{pace}"}),
                          Node.make("Go", ports={"goal": "{=}"}),
                          Node.make("SubTree", subtree="Inner", ports={"_autoremap": "true"}))),
        ("Inner", Node.make("Go", ports={"goal": "{target}"})),
    ))
    plan = build_plan(tree, CATALOGUE)
    first, second, inner = plan.rows[2], plan.rows[3], plan.rows[5]
    assert first.port("goal").key == "target" and first.port("speed").key == "pace"
    assert second.port("goal").key == "goal" and second.port("speed").value == 1.5
    leg = plan.scopes[1]
    assert (leg.remap, leg.literals, leg.autoremap) == ((("target", "goal"),), (("pace", "2.5"),), False)
    assert plan.resolve(first.scope, "target") == ("goal", False, 0)
    assert plan.resolve(first.scope, "pace") == ("2.5", True, 1)
    assert plan.resolve(second.scope, "goal") == ("goal", False, 1)        # not remapped: Leg's own key
    assert plan.resolve(inner.scope, "target") == ("goal", False, 0)       # autoremap, then Leg's remap


@pytest.mark.parametrize("tree,message", [
    (Node.make("Sequence", Node.make("Hover", line=4)), "unknown node type 'Hover'"),
    (Node.make("Inverter", Node.make(LEAF), Node.make(LEAF), line=4),
     "Inverter is a decorator and takes exactly 1 child, found 2"),
    (Node.make("Go", line=4), "Go: missing required port 'goal'"),
    (Node.make("Go", ports={"goal": "x", "speed": "fast"}, line=4), "port 'speed' expects a number"),
    (Node.make("Parallel", Node.make(LEAF), ports={"success_count": "2"}, line=4),
     "success_count=2 needs 2 children, it has 1"),
    (Node.make(LEAF, ports={"_skipIf": "x >"}, line=4), r"_skipIf: the script 'x >' does not parse"),
    (BehaviorTree(main="A", trees=(("A", Node.make("SubTree", subtree="A", line=4)),)),
     "recursive SubTree: A -> A"),
    (BehaviorTree(main="A", trees=(("A", Node.make("Sequence", Node.make("SubTree", subtree="B", name="x"),
                                                   Node.make("SubTree", subtree="B", name="x", line=4))),
                                   ("B", Node.make(LEAF)))),
     "another SubTree instance already has the path 'x'"),
])
def test_every_structural_problem_is_one_input_error_naming_the_line(tree, message):
    with pytest.raises(InputError, match=message) as caught:
        build_plan(tree, CATALOGUE, path="t.xml")
    assert caught.value.path == "t.xml" and caught.value.line == 4


def test_a_chain_of_small_trees_over_the_node_limit_is_refused_before_it_is_expanded():
    levels = 30
    trees = [(f"T{i}", Node.make("Sequence", Node.make("SubTree", subtree=f"T{i + 1}"),
                                 Node.make("SubTree", subtree=f"T{i + 1}"))) for i in range(levels)]
    tree = BehaviorTree(main="T0", trees=tuple(trees) + ((f"T{levels}", Node.make(LEAF)),))
    with pytest.raises(InputError, match="nodes with its SubTrees expanded"):
        build_plan(tree, CATALOGUE)
    deep = BehaviorTree(main="T0", trees=tuple(
        (f"T{i}", Node.make("SubTree", subtree=f"T{i + 1}")) for i in range(3000)) + (("T3000", Node.make(LEAF)),))
    plan = build_plan(deep, CATALOGUE, limits=TreeLimits(max_depth=10_000))  # expanded without recursion
    assert plan.size == 3001 and plan.rows[-1].fullpath.count("/") == 3000


def test_no_module_of_the_engine_or_the_plan_imports_one_that_imports_it_back():
    import ast
    import pathlib

    import bt_synth
    root = pathlib.Path(bt_synth.__file__).parent
    imports: dict[str, set[str]] = {}
    for path in root.rglob("*.py"):
        name = ".".join(("bt_synth",) + path.relative_to(root).with_suffix("").parts).removesuffix(".__init__")
        imports[name] = {n.module for n in ast.walk(ast.parse(path.read_text()))
                         if isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("bt_synth")}

    def reached(start: str) -> set[str]:
        seen: set[str] = set()
        pending = [start]
        while pending:
            for module in imports.get(pending.pop(), ()):
                if module not in seen:
                    seen.add(module)
                    pending.append(module)
        return seen

    layer = [m for m in imports if m.startswith("bt_synth.engine.") or m in ("bt_synth.plan", "bt_synth.tree")]
    assert len(layer) >= 10
    assert [m for m in layer if m in reached(m)] == []
