"""Reading Groot / BT.CPP XML: both formats, both node forms, models, and one clear error per problem."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bt_synth.errors import InputError
from bt_synth.groot import MAX_DEPTH, catalogue_from_model, check_tree, parse_document, read_tree_file, read_tree_text
from bt_synth.groot_read import port_type_from_cxx
from bt_synth.nodes import NodeCatalogue, NodeSpec, PortSpec
from bt_synth.plan import TreeLimits
from bt_synth.tree import BehaviorTree, Node

DATA = Path(__file__).parent / "data" / "xml"


def engagement_catalogue() -> NodeCatalogue:
    """The custom nodes of the engagement fixtures, as a library would declare them."""
    return NodeCatalogue([
        NodeSpec(id="ObstacleDetected", category="condition",
                 description="An obstacle contact is classified within the evasion range"),
        NodeSpec(id="InPursueRange", category="condition", time=0.2,
                 ports=(PortSpec("range", "double", "30.0", "pursue range, m", minimum=5.0, maximum=150.0,
                                 tunable=True),)),
        NodeSpec(id="Evade", category="action", time=4.0, needs_safety=True),
        NodeSpec(id="Pursue", category="action", time=3.0,
                 ports=(PortSpec("speed", "double", None, "pursuit speed, m/s"),)),
    ])


def engagement_tree() -> BehaviorTree:
    """The tree of engagement_v4.xml, built in code."""
    engagement = Node.make(
        "ReactiveFallback",
        Node.make("Sequence", Node.make("ObstacleDetected"), Node.make("Evade"), name="evade obstacle"),
        Node.make("SubTree", subtree="Pursuit", name="pursue enemy",
                  ports={"target": "{enemy}", "max_speed": "2.5"}),
        Node.make("RetryUntilSuccessful",
                  Node.make("Parallel",
                            Node.make("SequenceWithMemory",
                                      Node.make("Inverter", Node.make("ObstacleDetected")),
                                      Node.make("Pursue", ports={"speed": "1.5"})),
                            Node.make("Timeout",
                                      Node.make("KeepRunningUntilFailure", Node.make("InPursueRange")),
                                      ports={"msec": "5000"}),
                            ports={"success_count": "1", "failure_count": "-1"}),
                  ports={"num_attempts": "3"}),
        name="engagement")
    pursuit = Node.make(
        "ReactiveSequence",
        Node.make("InPursueRange", ports={"range": "{pursue_range}"}),
        Node.make("ForceSuccess", Node.make("Pursue", ports={"speed": "{max_speed}"})),
        Node.make("Repeat", Node.make("ForceFailure", Node.make("SubTree", subtree="Loiter",
                                                                ports={"_autoremap": "true"})),
                  ports={"num_cycles": "2"}))
    loiter = Node.make("Fallback", Node.make("Evade"))
    return BehaviorTree(main="Engagement", trees=(("Engagement", engagement), ("Pursuit", pursuit),
                                                  ("Loiter", loiter)))


def v4(body: str, model: str = "") -> str:
    return ('<root BTCPP_format="4" main_tree_to_execute="MainTree">\n'
            f'<BehaviorTree ID="MainTree">\n{body}\n</BehaviorTree>\n{model}</root>\n')


def error_of(text: str, catalogue: NodeCatalogue | None = None, path: str = "mission.xml") -> InputError:
    with pytest.raises(InputError) as caught:
        read_tree_text(text, catalogue if catalogue is not None else engagement_catalogue(), path=path)
    return caught.value


# --------------------------------------------------------------------------- good files


def test_v4_compact_file_reads_as_the_tree_built_in_code():
    tree = read_tree_file(DATA / "engagement_v4.xml", engagement_catalogue())
    assert tree == engagement_tree()
    assert tree.main == "Engagement"
    assert [tid for tid, _ in tree.trees] == ["Engagement", "Pursuit", "Loiter"]


def test_explicit_form_reads_as_the_same_tree_as_the_compact_form():
    compact = read_tree_file(DATA / "engagement_v4.xml", engagement_catalogue())
    explicit = read_tree_file(DATA / "engagement_v4_explicit.xml", engagement_catalogue())
    assert explicit == compact


def test_groot1_file_maps_v3_names_parallel_thresholds_and_subtree_remaps():
    tree = read_tree_file(DATA / "engagement_groot1_v3.xml", engagement_catalogue())
    assert parse_document((DATA / "engagement_groot1_v3.xml").read_bytes()).format == 3
    assert tree == engagement_tree()
    retry = tree.root.children[2]
    assert retry.id == "RetryUntilSuccessful"               # from RetryUntilSuccesful
    assert retry.children[0].port_map == {"success_count": "1", "failure_count": "-1"}
    assert retry.children[0].children[0].id == "SequenceWithMemory"   # from SequenceStar
    loiter_ref = tree.subtree("Pursuit").children[2].children[0].children[0]
    assert loiter_ref.port_map == {"_autoremap": "true"}     # from __shared_blackboard="true"


def test_v3_subtree_remapping_names_keys_without_braces():
    text = ('<root main_tree_to_execute="Main">'
            '<BehaviorTree ID="Main"><SubTree ID="Leg" goal="waypoint" out="{result}"/></BehaviorTree>'
            '<BehaviorTree ID="Leg"><Evade/></BehaviorTree></root>')
    tree = read_tree_text(text, engagement_catalogue())
    assert tree.root.port_map == {"goal": "{waypoint}", "out": "{result}"}


def test_v4_subtree_port_without_braces_is_a_literal():
    text = ('<root BTCPP_format="4" main_tree_to_execute="Main">'
            '<BehaviorTree ID="Main"><SubTree ID="Leg" goal="waypoint"/></BehaviorTree>'
            '<BehaviorTree ID="Leg"><Evade/></BehaviorTree></root>')
    assert read_tree_text(text, engagement_catalogue()).root.port_map == {"goal": "waypoint"}


def test_node_lines_come_from_the_source_file():
    tree = read_tree_file(DATA / "engagement_v4.xml", engagement_catalogue())
    root = tree.root
    assert root.line == 5
    assert [c.line for c in root.children] == [6, 10, 11]
    assert root.children[0].children[1].line == 8
    assert tree.subtree("Loiter").children[0].line == 43


def test_line_numbers_take_no_part_in_equality():
    compact = read_tree_file(DATA / "engagement_v4.xml", engagement_catalogue())
    assert compact == engagement_tree()
    assert engagement_tree().root.line is None


def test_name_attribute_becomes_the_node_name():
    tree = read_tree_file(DATA / "engagement_v4.xml", engagement_catalogue())
    assert tree.root.name == "engagement"
    assert tree.root.children[1].name == "pursue enemy"
    assert tree.root.children[2].name == ""


def test_without_a_catalogue_the_files_own_model_describes_the_nodes():
    assert read_tree_file(DATA / "engagement_v4.xml") == engagement_tree()


def test_model_gives_node_specs_with_types_defaults_descriptions_and_metadata():
    catalogue = catalogue_from_model((DATA / "engagement_v4.xml").read_bytes())
    assert sorted(s.id for s in catalogue.custom) == ["Evade", "InPursueRange", "ObstacleDetected", "Pursue"]
    expected = {s.id: s for s in engagement_catalogue().custom}
    for spec in catalogue.custom:
        assert spec == expected[spec.id]
    in_range = catalogue.get("InPursueRange")
    assert in_range.category == "condition" and in_range.time == 0.2
    assert in_range.ports == (PortSpec("range", "double", "30.0", "pursue range, m", minimum=5.0,
                                       maximum=150.0, tunable=True),)
    assert catalogue.get("Evade").needs_safety is True
    assert catalogue.get("Pursue").port_spec("speed").required


def test_model_subtree_and_builtin_entries_add_no_node_types():
    model = ('<TreeNodesModel><SubTree ID="Leg"><input_port name="goal"/></SubTree>'
             '<Decorator ID="Inverter"/><Action ID="Evade"/></TreeNodesModel>')
    document = parse_document(v4("<Evade/>", model))
    assert [s.id for s in document.catalogue_from_model().custom] == ["Evade"]


def test_model_custom_control_and_decorator_take_children():
    model = '<TreeNodesModel><Control ID="Race"/><Decorator ID="Latch"/><Action ID="Go"/></TreeNodesModel>'
    tree = read_tree_text(v4("<Race><Latch><Go/></Latch><Go/></Race>", model))
    assert tree.root.id == "Race" and tree.root.children[0].id == "Latch"


def test_given_catalogue_takes_precedence_over_the_files_model():
    model = '<TreeNodesModel><Action ID="Evade"><input_port name="mode"/></Action></TreeNodesModel>'
    text = v4('<Evade mode="hard"/>', model)
    assert read_tree_text(text).root.port_map == {"mode": "hard"}
    err = error_of(text)
    assert "unknown port 'mode'" in err.message


def test_node_declared_by_the_model_but_not_the_library_is_named_as_such():
    model = '<TreeNodesModel><Action ID="Surface"/></TreeNodesModel>'
    err = error_of(v4("<Surface/>", model))
    assert "unknown node type 'Surface'" in err.message and "declares it" in err.message


def test_cxx_type_names_map_onto_port_types():
    assert port_type_from_cxx("double") == "double"
    assert port_type_from_cxx("float") == "double"
    assert port_type_from_cxx("unsigned int") == "unsigned"
    assert port_type_from_cxx("std::uint32_t") == "unsigned"
    assert port_type_from_cxx("int") == "int"
    assert port_type_from_cxx("bool") == "bool"
    assert port_type_from_cxx("std::string") == "string"
    assert port_type_from_cxx("geometry_msgs::msg::PoseStamped") == "string"
    assert port_type_from_cxx(None) == "string"


def test_bt_cpp_run_metadata_attributes_are_ignored():
    text = v4('<Sequence _uid="1"><Evade _uid="2" _fullpath="MainTree/Evade"/></Sequence>')
    assert read_tree_text(text, engagement_catalogue()).root == Node.make("Sequence", Node.make("Evade"))


def test_bytes_are_decoded_as_the_xml_declaration_says():
    text = ('<?xml version="1.0" encoding="ISO-8859-1"?>\n' + v4('<Evade name="évasion"/>'))
    tree = read_tree_text(text.encode("latin-1"), engagement_catalogue())
    assert tree.root.name == "évasion"


def test_single_tree_without_main_tree_to_execute_is_the_main_tree():
    text = '<root BTCPP_format="4"><BehaviorTree ID="Only"><Evade/></BehaviorTree></root>'
    assert read_tree_text(text, engagement_catalogue()).main == "Only"


def test_comments_and_whitespace_are_ignored():
    text = v4("<!-- evade first -->\n   <Sequence>\n  <!-- x -->  <Evade/>\n</Sequence>  ")
    assert read_tree_text(text, engagement_catalogue()).root == Node.make("Sequence", Node.make("Evade"))


# --------------------------------------------------------------------------- bad files

BAD_FILES = [
    ("malformed.xml", 7, "malformed XML: mismatched tag"),
    ("billion_laughs.xml", 2, "document type declarations"),
    ("external_entity.xml", 2, "document type declarations"),
    ("external_dtd.xml", 2, "document type declarations"),
    ("undefined_entity.xml", 4, "malformed XML: undefined entity"),
    ("unknown_node.xml", 6, "unknown node type 'InPursuitRange'"),
    ("decorator_without_child.xml", 6, "Inverter is a decorator and takes exactly 1 child, found none"),
    ("decorator_with_two_children.xml", 5, "Inverter is a decorator and takes exactly 1 child, found 2"),
    ("leaf_with_child.xml", 5, "ObstacleDetected is a condition and takes no children, found 1"),
    ("control_without_children.xml", 5, 'Sequence "pursue enemy" is a control node and needs at least 1'),
    ("missing_required_port.xml", 7, "Pursue: missing required port 'speed'"),
    ("unknown_port.xml", 6, "InPursueRange: unknown port 'rnage' (its ports: range); did you mean 'range'?"),
    ("bad_port_value.xml", 7, "Pursue: port 'speed' expects a number, got 'fast'"),
    ("port_out_of_bounds.xml", 6, "port 'range' = 400 is above its maximum 150"),
    ("missing_subtree.xml", 6, "names the BehaviorTree 'Pursuit', which the document does not define"),
    ("recursive_subtree.xml", 15, "recursive SubTree: Patrol -> Sweep -> Patrol"),
    ("missing_main_tree.xml", 2, "missing main tree"),
    ("main_tree_not_defined.xml", 2, 'main_tree_to_execute="MainTree" names no BehaviorTree'),
    ("v3_name_in_v4.xml", 4, "'SequenceStar' is the BT.CPP v3 name; with BTCPP_format=\"4\" write "
                             "'SequenceWithMemory'"),
    ("wrong_category.xml", 5, "ObstacleDetected is a condition, not an action"),
    ("script_attribute.xml", 5, "Evade: _skipIf: the script 'safe &&' does not parse"),
]


@pytest.mark.parametrize("name,line,message", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_file_gives_one_error_naming_file_line_and_problem(name, line, message):
    path = DATA / name
    with pytest.raises(InputError) as caught:
        read_tree_file(path)
    err = caught.value
    assert err.path == str(path)
    assert err.line == line
    assert message in err.message
    assert str(err).startswith(f"{path}:{line}: ")
    assert "\n" not in str(err)


@pytest.mark.parametrize("name,line,message", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_file_gives_the_same_error_with_the_library_catalogue(name, line, message):
    with pytest.raises(InputError) as caught:
        read_tree_file(DATA / name, engagement_catalogue())
    assert caught.value.line == line and message in caught.value.message


def test_billion_laughs_is_refused_before_any_expansion():
    started = time.perf_counter()
    with pytest.raises(InputError):
        read_tree_file(DATA / "billion_laughs.xml")
    assert time.perf_counter() - started < 0.5


def test_deep_nesting_is_refused_without_exhausting_the_stack():
    depth = 5000
    text = v4("<Inverter>" * depth + "<Evade/>" + "</Inverter>" * depth)
    err = error_of(text)
    assert f"nested deeper than {MAX_DEPTH} levels" in err.message
    assert err.line == 3          # the whole body is on the line after <BehaviorTree>


def test_nesting_just_under_the_limit_is_read():
    depth = MAX_DEPTH - 3          # root, BehaviorTree and the leaf take three levels
    text = v4("<Inverter>" * depth + "<Evade/>" + "</Inverter>" * depth)
    assert read_tree_text(text, engagement_catalogue()).root.depth() == depth + 1


@pytest.mark.parametrize("text,line,message", [
    ("", 1, "malformed XML: no element found"),
    ("<tree/>", 1, "the document element must be <root>, found <tree>"),
    ('<root BTCPP_format="5"><BehaviorTree ID="A"><Evade/></BehaviorTree></root>', 1,
     'BTCPP_format must be "3" or "4", found "5"'),
    ('<root BTCPP_format="4"/>', 1, "the document has no <BehaviorTree>"),
    ('<root BTCPP_format="4">\n<BehaviorTree><Evade/></BehaviorTree></root>', 2,
     "<BehaviorTree> needs an ID attribute"),
    ('<root BTCPP_format="4" main_tree_to_execute="A">\n<BehaviorTree ID="A"><Evade/></BehaviorTree>\n'
     '<BehaviorTree ID="A"><Evade/></BehaviorTree></root>', 3, "BehaviorTree ID 'A' is defined twice"),
    ('<root BTCPP_format="4">\n<BehaviorTree ID="A"><Evade/><Evade/></BehaviorTree></root>', 2,
     'must have exactly 1 child node, found 2'),
    ('<root BTCPP_format="4">\n<BehaviorTree ID="A"></BehaviorTree></root>', 2,
     'must have exactly 1 child node, found none'),
    ('<root BTCPP_format="4">\n<include path="other.xml"/></root>', 2, "<include> is not supported"),
    ('<root BTCPP_format="4">\n<Tree ID="A"/></root>', 2, "unexpected <Tree> under <root>"),
    ('<root BTCPP_format="4"><TreeNodesModel/>\n<TreeNodesModel/>'
     '<BehaviorTree ID="A"><Evade/></BehaviorTree></root>', 2, "only one <TreeNodesModel>"),
    (v4("<Sequence>\nevade now<Evade/></Sequence>"), 3, 'unexpected text "evade now" inside <Sequence>'),
    (v4("<Action/>"), 3, "<Action> needs an ID attribute naming the node type"),
    (v4('<Condition ID="Evade"/>'), 3, "Evade is an action, not a condition"),
    (v4('<Decorator ID="SubTree"><Evade/></Decorator>'), 3, 'write a subtree reference as <SubTree ID='),
    (v4('<Evade speed="1"/>'), 3, "Evade: unknown port 'speed' (its ports: none)"),
    (v4('<Parallel success_threshold="1"><Evade/></Parallel>'), 3,
     "'success_threshold' is the BT.CPP v3 port name; with BTCPP_format=\"4\" write 'success_count'"),
    (v4('<RetryUntilSuccesful num_attempts="2"><Evade/></RetryUntilSuccesful>'), 3,
     "write 'RetryUntilSuccessful'"),
    (v4('<Repeat num_cycles="often"><Evade/></Repeat>'), 3,
     "Repeat: port 'num_cycles' expects an integer, got 'often'"),
    (v4('<Timeout msec="-5"><Evade/></Timeout>'), 3, "Timeout: port 'msec' expects an unsigned integer"),
    (v4('<Inverter name="not obstacle"/>'), 3, 'Inverter "not obstacle" is a decorator'),
    (v4('<Pursue speed="{}"/>'), 3, "port 'speed' expects a number, got '{}'"),
    (v4('<SubTree/>'), 3, "<SubTree> needs an ID attribute naming a BehaviorTree"),
    (v4('<SubTree ID="MainTree"><Evade/></SubTree>'), 3, "takes no children"),
    (v4('<SubTree ID="MainTree" _autoremap="yes"/>'), 3, "port '_autoremap' expects a bool"),
    (v4('<SubTree ID="MainTree" _secret="{x}"/>'), 3, "'_secret' cannot be remapped"),
    (v4('<SubTreePlus ID="MainTree"/>'), 3, "'SubTreePlus' is the BT.CPP v3 name"),
    (v4('<SubTree ID="MainTree" __shared_blackboard="true"/>'), 3, "'__shared_blackboard' is BT.CPP v3"),
    (v4('<SubTree ID="MainTree"/>'), 3, "recursive SubTree: MainTree -> MainTree"),
    ('<root BTCPP_format="4">\n<BehaviorTree ID="Evade"><Evade/></BehaviorTree></root>', 2,
     "BehaviorTree ID 'Evade' is also the ID of a node type"),
    (v4('<MainTree/>'), 3, "to use the BehaviorTree 'MainTree' write <SubTree ID=\"MainTree\"/>"),
    (v4('<Evade/>', '<TreeNodesModel>\n<Action/></TreeNodesModel>'), 6, "needs an ID attribute"),
    (v4('<Evade/>', '<TreeNodesModel>\n<Thing ID="X"/></TreeNodesModel>'), 6,
     "unexpected <Thing> in <TreeNodesModel>"),
    (v4('<Evade/>', '<TreeNodesModel>\n<Action ID="X"/><Action ID="X"/></TreeNodesModel>'), 6,
     "node 'X' is declared twice"),
    (v4('<Evade/>', '<TreeNodesModel>\n<Action ID="X">\n<input_port/></Action></TreeNodesModel>'), 7,
     "needs a name attribute"),
    (v4('<Evade/>', '<TreeNodesModel><Action ID="X">\n<input_port name="v" type="double" default="slow"/>'
                    '</Action></TreeNodesModel>'), 6, "default of port 'v' of 'X'"),
    (v4('<Evade/>', '<TreeNodesModel><Action ID="X"><MetadataFields>\n<Metadata time="soon"/>'
                    '</MetadataFields></Action></TreeNodesModel>'), 6, 'metadata time="soon"'),
    (v4('<Evade/>', '<TreeNodesModel><Action ID="X"><MetadataFields>\n<Metadata v.minimum="1"/>'
                    '</MetadataFields></Action></TreeNodesModel>'), 6, "'X' has no port 'v'"),
    (v4('<Evade/>', '<TreeNodesModel><Action ID="X">\n<picture/></Action></TreeNodesModel>'), 6,
     "unexpected <picture> in the model of 'X'"),
])
def test_malformed_document_gives_one_error_with_line(text, line, message):
    err = error_of(text)
    assert err.path == "mission.xml"
    assert err.line == line, str(err)
    assert message in err.message, str(err)


def test_first_problem_in_document_order_is_reported():
    text = v4('<Sequence>\n<Pursue/>\n<Evade speed="1"/>\n<Fly/>\n</Sequence>')
    err = error_of(text)
    assert err.line == 4 and "missing required port 'speed'" in err.message


def test_unknown_node_suggests_close_names_only_when_close():
    assert "did you mean 'ObstacleDetected'?" in error_of(v4("<ObstacleDetect/>")).message
    assert "did you mean" not in error_of(v4("<Surface/>")).message


def test_without_model_or_catalogue_only_builtins_are_known():
    text = '<root BTCPP_format="4"><BehaviorTree ID="A"><Evade/></BehaviorTree></root>'
    with pytest.raises(InputError) as caught:
        read_tree_text(text)
    assert "not in the built-in nodes (the file has no <TreeNodesModel>; give a library)" in caught.value.message


def test_read_tree_file_names_a_missing_file():
    with pytest.raises(InputError) as caught:
        read_tree_file(DATA / "no_such_tree.xml")
    assert caught.value.message == "no such file"


def test_a_long_chain_of_subtrees_is_checked_without_exhausting_the_stack():
    count = 3000
    chain = "".join(f'<BehaviorTree ID="T{i}"><SubTree ID="T{i + 1}"/></BehaviorTree>' for i in range(count))
    text = (f'<root BTCPP_format="4" main_tree_to_execute="T0">{chain}'
            f'<BehaviorTree ID="T{count}"><Evade/></BehaviorTree></root>')
    assert len(read_tree_text(text, engagement_catalogue(), limits=TreeLimits(max_depth=10_000)).trees) == count + 1
    assert "3001 levels deep with its SubTrees expanded" in error_of(text).message   # the default depth limit
    looped = text.replace(f'<BehaviorTree ID="T{count}"><Evade/>', f'<BehaviorTree ID="T{count}"><SubTree ID="T0"/>')
    err = error_of(looped)
    assert err.message.startswith("recursive SubTree: T0 -> T1 -> T2 -> ... 2996 more ... -> T2999 -> T3000 -> T0")


@pytest.mark.parametrize("source,message", [
    (b'<?xml version="1.0" encoding="klingon"?><root/>', "malformed XML: unknown encoding: klingon"),
    (b'<?xml version="1.0" encoding="ascii"?><root a="\xe9"/>', "malformed XML"),
    (b'<root>\x00</root>', "malformed XML: not well-formed"),
    ("<root a='\ud800'/>", "not valid Unicode"),
])
def test_undecodable_input_is_an_input_error(source, message):
    with pytest.raises(InputError) as caught:
        read_tree_text(source, engagement_catalogue())
    assert caught.value.line == 1 and message in caught.value.message


FIXTURE_TEXTS = [(DATA / name).read_text() for name in ("engagement_v4.xml", "engagement_groot1_v3.xml")]
TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*|"[^"]*"|\S')
VOCABULARY = ["Sequence", "Inverter", "SubTree", "SubTreePlus", "Action", "Condition", "ID", "name",
              "BehaviorTree", "root", "TreeNodesModel", "input_port", "Metadata", '"{x}"', '"-1"', '""',
              '"4"', '"3"', '"true"', '"Pursuit"', '"Engagement"', "<", ">", "/", "=", "&amp;", "&lol;",
              "<!DOCTYPE root>", "Evade", "Pursue", "speed", "range", "msec", "_autoremap", "success_threshold"]


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(text=st.sampled_from(FIXTURE_TEXTS),
       edits=st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(VOCABULARY)), min_size=1, max_size=4))
def test_corrupted_tree_files_give_an_input_error_or_a_tree_never_a_crash(text, edits):
    tokens = [(m.start(), m.end()) for m in TOKEN.finditer(text)]
    for position, replacement in edits:
        start, end = tokens[position % len(tokens)]
        text = text[:start] + replacement + text[end:]
        tokens = [(m.start(), m.end()) for m in TOKEN.finditer(text)]
    for catalogue in (None, engagement_catalogue()):
        try:
            tree = read_tree_text(text, catalogue)
        except InputError as err:
            assert err.path == "<string>" and (err.line is None or err.line >= 1)
            assert err.message and "\n" not in str(err)
        else:
            assert tree.main in tree.tree_map


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(source=st.sampled_from([t.encode() for t in FIXTURE_TEXTS]),
       edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 3), st.binary(max_size=3)),
                      min_size=1, max_size=4))
def test_corrupted_bytes_give_an_input_error_or_a_tree_never_a_crash(source, edits):
    data = bytearray(source)
    for position, deleted, inserted in edits:
        at = position % (len(data) + 1)
        data[at:at + deleted] = inserted
    try:
        read_tree_text(bytes(data))
    except InputError as err:
        assert err.line is None or err.line >= 1


# --------------------------------------------------------------------------- trees built in code


def test_check_tree_accepts_the_engagement_tree():
    check_tree(engagement_tree(), engagement_catalogue())


def test_check_tree_rejects_a_code_built_tree_with_a_bad_port():
    tree = BehaviorTree.single(Node.make("Sequence", Node.make("Pursue", ports={"speed": "fast"})))
    with pytest.raises(InputError) as caught:
        check_tree(tree, engagement_catalogue())
    assert caught.value.line is None and "expects a number" in caught.value.message


def test_check_tree_rejects_a_missing_main_tree_and_a_dangling_subtree():
    with pytest.raises(InputError, match="missing main tree"):
        check_tree(BehaviorTree(main="Main", trees=(("Other", Node.make("Evade")),)), engagement_catalogue())
    dangling = BehaviorTree.single(Node.make("SubTree", subtree="Nowhere"))
    with pytest.raises(InputError, match="'Nowhere', which the document does not define"):
        check_tree(dangling, engagement_catalogue())


def test_check_tree_rejects_a_tree_deeper_than_a_file_may_hold():
    node = Node.make("Evade")
    for _ in range(MAX_DEPTH):
        node = Node.make("Inverter", node)
    with pytest.raises(InputError, match=f"nested deeper than {MAX_DEPTH - 2} levels"):
        check_tree(BehaviorTree.single(node), engagement_catalogue())


def test_check_tree_rejects_v3_spellings_in_tree_values():
    tree = BehaviorTree.single(Node.make("SequenceStar", Node.make("Evade")))
    with pytest.raises(InputError, match="use 'SequenceWithMemory'"):
        check_tree(tree, engagement_catalogue())
