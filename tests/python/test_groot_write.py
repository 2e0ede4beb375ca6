"""Writing Groot / BT.CPP XML: exact layout of both formats, escaping, atomic files, BT.CPP acceptance."""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

import behaviortreepy
import pytest

from bt_synth import atomic
from bt_synth.groot import (
    catalogue_from_model,
    parse_document,
    read_provenance,
    read_tree_file,
    read_tree_text,
    write_nodes_model,
    write_tree,
    write_tree_file,
)
from bt_synth.nodes import NodeCatalogue, NodeSpec, PortSpec
from bt_synth.tree import BehaviorTree, Node

DATA = Path(__file__).parent / "data" / "xml"


def catalogue() -> NodeCatalogue:
    return NodeCatalogue([
        NodeSpec(id="InPursueRange", category="condition", time=0.2, description="Enemy within pursue range",
                 ports=(PortSpec("range", "double", "30.0", "pursue range, m", minimum=5.0, maximum=150.0,
                                 tunable=True),)),
        NodeSpec(id="Pursue", category="action", time=3.0, needs_safety=True,
                 ports=(PortSpec("speed", "double", None, "pursuit speed, m/s"),
                        PortSpec("target", "string", "{enemy}", "contact to pursue", direction="inout"))),
        NodeSpec(id="ObstacleDetected", category="condition"),
    ])


def engagement() -> BehaviorTree:
    main = Node.make(
        "ReactiveFallback",
        Node.make("Sequence", Node.make("InPursueRange", ports={"range": "40"}),
                  Node.make("Pursue", ports={"speed": "2.5"}), name="pursue enemy"),
        Node.make("Parallel", Node.make("SubTree", subtree="Loiter", ports={"area": "{patrol_area}"}),
                  ports={"success_count": "1"}),
        Node.make("SequenceWithMemory",
                  Node.make("RetryUntilSuccessful", Node.make("SubTree", subtree="Loiter",
                                                              ports={"_autoremap": "true"}),
                            ports={"num_attempts": "2"})))
    loiter = Node.make("Inverter", Node.make("ObstacleDetected"))
    return BehaviorTree(main="Engagement", trees=(("Engagement", main), ("Loiter", loiter)))


def test_v4_output_has_the_documented_layout():
    assert write_tree(engagement(), catalogue()) == (DATA / "written_engagement_v4.xml").read_text()


def test_v3_output_uses_groot1_spellings_explicit_leaves_and_plain_key_remaps():
    text = write_tree(engagement(), catalogue(), format=3)
    assert text == (DATA / "written_engagement_v3.xml").read_text()
    assert '<root BTCPP_format="3" main_tree_to_execute="Engagement">' in text
    assert '<Condition ID="InPursueRange" range="40"/>' in text
    assert '<Action ID="Pursue" speed="2.5"/>' in text
    assert "<SequenceStar>" in text and '<RetryUntilSuccesful num_attempts="2">' in text
    assert '<Parallel failure_threshold="1" success_threshold="1">' in text
    assert '<SubTree ID="Loiter" area="patrol_area"/>' in text
    assert '<SubTreePlus ID="Loiter" __autoremap="true"/>' in text
    assert '<input_port default="30.0" name="range" type="double">pursue range, m</input_port>' in text


def test_v3_subtree_with_a_literal_remap_is_written_as_subtree_plus():
    tree = BehaviorTree(main="A", trees=(("A", Node.make("SubTree", subtree="B", ports={"area": "north"})),
                                         ("B", Node.make("ObstacleDetected"))))
    text = write_tree(tree, catalogue(), format=3)
    assert '<SubTreePlus ID="B" area="north"/>' in text
    assert read_tree_text(text, catalogue()) == tree


def test_v3_parallel_without_thresholds_gets_the_v4_defaults_written_out():
    tree = BehaviorTree.single(Node.make("Parallel", Node.make("ObstacleDetected")))
    text = write_tree(tree, catalogue(), format=3)
    assert '<Parallel failure_threshold="1" success_threshold="-1">' in text
    back = read_tree_text(text, catalogue())
    assert back.root.port_map == {"success_count": "-1", "failure_count": "1"}


def test_written_files_read_back_as_the_same_tree_in_both_formats():
    assert read_tree_file(DATA / "written_engagement_v4.xml", catalogue()) == engagement()
    assert read_tree_file(DATA / "written_engagement_v4.xml") == engagement()
    v3 = read_tree_file(DATA / "written_engagement_v3.xml", catalogue())
    assert v3.subtree("Loiter") == engagement().subtree("Loiter")
    assert v3.root.children[1].port_map == {"success_count": "1", "failure_count": "1"}


def test_model_lists_every_custom_node_of_the_catalogue_sorted_even_unused():
    tree = BehaviorTree.single(Node.make("ObstacleDetected"))
    document = parse_document(write_tree(tree, catalogue()))
    assert [s.id for s in document.model] == ["InPursueRange", "ObstacleDetected", "Pursue"]


def test_model_rebuilds_the_catalogues_node_specs_exactly():
    by_id = lambda spec: spec.id  # noqa: E731
    for fmt in (3, 4):
        rebuilt = catalogue_from_model(write_tree(engagement(), catalogue(), format=fmt))
        assert sorted(rebuilt.custom, key=by_id) == sorted(catalogue().custom, key=by_id)


def test_string_port_choices_travel_in_the_model():
    with_choices = NodeCatalogue([NodeSpec(id="Classify", category="condition", ports=(
        PortSpec("kind", "string", "enemy", "expected contact type", choices=("enemy", "friend", "obstacle")),))])
    text = write_tree(BehaviorTree.single(Node.make("Classify", ports={"kind": "friend"})), with_choices)
    assert '<Metadata kind.choices="enemy;friend;obstacle"/>' in text
    assert catalogue_from_model(text).custom == with_choices.custom


def test_writing_is_deterministic():
    first = write_tree(engagement(), catalogue())
    assert all(write_tree(engagement(), catalogue()) == first for _ in range(3))
    reordered = NodeCatalogue(list(reversed(catalogue().custom)))
    assert write_tree(engagement(), reordered) == first


def test_attribute_values_are_escaped_and_read_back_exactly():
    awkward = 'say "hi" & <go>\n\tnow\r'
    tree = BehaviorTree.single(Node.make("Sequence", Node.make("Pursue", ports={"speed": "{v}",
                                                                               "target": awkward}),
                                         name=awkward))
    for fmt in (3, 4):
        text = write_tree(tree, catalogue(), format=fmt)
        assert "&quot;hi&quot; &amp; &lt;go&gt;&#10;&#9;now&#13;" in text
        assert read_tree_text(text, catalogue()) == tree


def test_characters_xml_cannot_hold_are_refused():
    tree = BehaviorTree.single(Node.make("ObstacleDetected", name="bell\x07"))
    with pytest.raises(ValueError, match="U\\+0007"):
        write_tree(tree, catalogue())


def test_invalid_tree_is_refused_with_the_reason():
    tree = BehaviorTree.single(Node.make("Inverter", Node.make("ObstacleDetected"), Node.make("ObstacleDetected")))
    with pytest.raises(ValueError, match="cannot write an invalid tree: Inverter is a decorator"):
        write_tree(tree, catalogue())
    with pytest.raises(ValueError, match="format must be 3 or 4"):
        write_tree(engagement(), catalogue(), format=2)


def test_custom_node_id_that_is_not_an_xml_name_is_refused():
    odd = NodeCatalogue([NodeSpec(id="in range?", category="condition")])
    with pytest.raises(ValueError, match="not an XML name"):
        write_tree(BehaviorTree.single(Node.make("in range?")), odd)


def test_nodes_model_document_is_a_palette_that_reads_back_as_the_catalogue():
    text = write_nodes_model(catalogue())
    assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>\n<root BTCPP_format="4">\n    <TreeNodesModel>')
    by_id = lambda spec: spec.id  # noqa: E731
    assert sorted(catalogue_from_model(text).custom, key=by_id) == sorted(catalogue().custom, key=by_id)


# --------------------------------------------------------------------------- files


def test_write_tree_file_writes_the_text_and_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "designed.xml"
    write_tree_file(target, engagement(), catalogue())
    assert target.read_text() == write_tree(engagement(), catalogue())
    assert os.listdir(tmp_path) == ["designed.xml"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


def test_write_tree_file_replaces_an_existing_file_keeping_its_mode(tmp_path):
    target = tmp_path / "designed.xml"
    target.write_text("old")
    target.chmod(0o640)
    write_tree_file(target, engagement(), catalogue(), format=3)
    assert target.read_text() == write_tree(engagement(), catalogue(), format=3)
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


def test_failed_write_leaves_the_old_file_intact_and_no_temporary_file(tmp_path, monkeypatch):
    target = tmp_path / "designed.xml"
    target.write_text("old tree")

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", broken_replace)
    with pytest.raises(OSError):
        write_tree_file(target, engagement(), catalogue())
    assert target.read_text() == "old tree"
    assert os.listdir(tmp_path) == ["designed.xml"]


def test_invalid_tree_never_touches_the_file(tmp_path):
    target = tmp_path / "designed.xml"
    target.write_text("old tree")
    with pytest.raises(ValueError):
        write_tree_file(target, BehaviorTree.single(Node.make("Sequence")), catalogue())
    assert target.read_text() == "old tree"


# --------------------------------------------------------------------------- BehaviorTree.CPP


def bt_cpp_factory(custom: NodeCatalogue) -> behaviortreepy.BehaviorTreeFactory:
    """Real BT.CPP v4 with every custom node registered: conditions fail, actions succeed."""
    factory = behaviortreepy.BehaviorTreeFactory()
    for spec in custom.custom:
        if spec.category == "condition":
            factory.register_simple_condition(spec.id, lambda *args: behaviortreepy.NodeStatus.FAILURE)
        else:
            factory.register_simple_action(spec.id, lambda *args: behaviortreepy.NodeStatus.SUCCESS)
    return factory


def test_v4_output_loads_in_behaviortree_cpp():
    port_free = NodeCatalogue([NodeSpec(id="ObstacleDetected", category="condition"),
                               NodeSpec(id="Evade", category="action")])
    tree = BehaviorTree(main="Main", trees=(
        ("Main", Node.make("ReactiveSequence",
                           Node.make("Inverter", Node.make("ObstacleDetected"), name='not "obstacle"'),
                           Node.make("Timeout", Node.make("SubTree", subtree="Evasion", ports={"depth": "{d}"}),
                                     ports={"msec": "2000"}),
                           Node.make("Parallel", Node.make("Evade"), Node.make("Evade"),
                                     ports={"success_count": "-1", "failure_count": "1"}))),
        ("Evasion", Node.make("Repeat", Node.make("SequenceWithMemory", Node.make("Evade")),
                              ports={"num_cycles": "2"})),
    ))
    factory = bt_cpp_factory(port_free)
    factory.register_behavior_tree_from_text(write_tree(tree, port_free))
    bt = factory.create_tree("Main")
    assert bt.tick_once() == behaviortreepy.NodeStatus.SUCCESS


# --------------------------------------------------------------------------- provenance comment

PROVENANCE = {"algorithm": "mcts-qpso", "seed": 3, "budget": 200, "f": 1.2345678901, "income": -math.inf,
              "scenario": "my scenario.yaml", "version": "0.1.0"}


def test_provenance_is_one_comment_after_the_declaration_and_reads_back():
    text = write_tree(engagement(), catalogue(), provenance=PROVENANCE)
    lines = text.splitlines()
    assert lines[0] == '<?xml version="1.0" encoding="UTF-8"?>'
    assert lines[1] == ('<!-- bt-synth provenance: algorithm=mcts-qpso seed=3 budget=200 f=1.2345678901 '
                        'income=-inf scenario="my scenario.yaml" version=0.1.0 -->')
    assert lines[2].startswith("<root ")
    assert read_provenance(text) == {k: str(v) if not isinstance(v, float) else repr(v)
                                     for k, v in PROVENANCE.items()}
    assert read_tree_text(text, catalogue()) == engagement()          # our reader skips the comment
    assert text.replace(lines[1] + "\n", "") == write_tree(engagement(), catalogue())


def test_provenance_cannot_end_the_comment_early():
    with pytest.raises(ValueError, match="cannot go into an XML comment"):
        write_tree(engagement(), catalogue(), provenance={"note": "a -- b"})
    with pytest.raises(ValueError, match="cannot go into an XML comment"):
        write_tree(engagement(), catalogue(), provenance={"bad key": 1})


def test_a_tree_with_provenance_loads_in_behaviortree_cpp():
    port_free = NodeCatalogue([NodeSpec(id="ObstacleDetected", category="condition"),
                               NodeSpec(id="Evade", category="action")])
    tree = BehaviorTree.single(Node.make("Fallback", Node.make("ObstacleDetected"), Node.make("Evade")))
    factory = bt_cpp_factory(port_free)
    factory.register_behavior_tree_from_text(write_tree(tree, port_free, provenance=PROVENANCE))
    assert factory.create_tree("MainTree").tick_once() == behaviortreepy.NodeStatus.SUCCESS
