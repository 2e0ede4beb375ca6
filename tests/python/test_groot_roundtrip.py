"""Property tests: random catalogues and trees survive write -> read, in both formats.

Format 4 round-trips exactly, with the library's catalogue and with the
file's own TreeNodesModel. Format 3 round-trips exactly up to the Parallel
thresholds, which the v3 writer always writes out (BT.CPP v3 requires
`success_threshold`). Port-free random trees are also loaded by real
BehaviorTree.CPP v4. Hypothesis runs derandomized, so every run checks the
same examples.
"""

from __future__ import annotations

import functools
import string

import behaviortreepy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bt_synth.groot import catalogue_from_model, read_tree_text, write_tree
from bt_synth.groot_read import RESERVED_TAGS
from bt_synth.nodes import BUILTIN_NODES, PORT_TYPES, V3_ALIASES, NodeCatalogue, NodeSpec, PortSpec
from bt_synth.tree import BehaviorTree, Node

SETTINGS = settings(max_examples=100, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# Text XML 1.0 can hold: no surrogates, no C0/C1 controls except tab, newline, carriage return.
XML_CHARS = st.characters(exclude_categories=("Cs", "Cc", "Cn")) | st.sampled_from("\t\n\r &<>\"'{}")
XML_TEXT = st.text(alphabet=XML_CHARS, max_size=12)
STRIPPED_TEXT = XML_TEXT.map(str.strip)


def identifiers(first: str, rest: str, max_size: int) -> st.SearchStrategy[str]:
    return st.builds(str.__add__, st.sampled_from(first), st.text(alphabet=rest, max_size=max_size))


KEYS = identifiers(string.ascii_letters + "_", string.ascii_letters + string.digits + "_", 6)
# "name" is the instance-name attribute, never a port.
PORT_NAMES = identifiers(string.ascii_lowercase, string.ascii_lowercase + string.digits + "_", 6).filter(
    "name".__ne__)
NODE_IDS = identifiers(string.ascii_uppercase, string.ascii_letters + string.digits + "_", 8).filter(
    lambda name: _not_reserved_node_id(name))
TREE_IDS = identifiers(string.ascii_uppercase, string.ascii_letters + string.digits + "_", 8).filter(
    lambda name: _not_builtin(name))

NODE_ID_LISTS = st.lists(NODE_IDS, min_size=2, max_size=6, unique=True)
PORT_NAME_LISTS = st.lists(PORT_NAMES, max_size=3, unique=True)
TIMES = st.floats(0, 60, allow_nan=False)


def _not_reserved_node_id(name: str) -> bool:
    return name not in BUILTIN_NODES and name not in V3_ALIASES and name not in RESERVED_TAGS


def _not_builtin(name: str) -> bool:
    return name not in BUILTIN_NODES and name not in V3_ALIASES


@st.composite
def port_specs(draw, name: str) -> PortSpec:
    kind = draw(TYPES)
    minimum = maximum = None
    choices: tuple[str, ...] = ()
    if kind in ("double", "int", "unsigned") and draw(st.booleans()):
        low, high = sorted(draw(st.lists(st.integers(0 if kind == "unsigned" else -100, 100),
                                         min_size=2, max_size=2)))
        minimum, maximum = float(low), float(high)
    if kind == "string" and draw(st.booleans()):
        choices = tuple(draw(st.lists(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=6),
                                      min_size=1, max_size=3, unique=True)))
    spec = PortSpec(name=name, type=kind, description=draw(STRIPPED_TEXT), direction=draw(DIRECTIONS),
                    minimum=minimum, maximum=maximum,
                    tunable=minimum is not None and draw(st.booleans()), choices=choices)
    default = draw(st.none() | literal_values(spec))
    return PortSpec(**{**spec.__dict__, "default": default})


@functools.cache
def literal_values(port: PortSpec) -> st.SearchStrategy[str]:
    """Texts that are valid literals for `port` (cached: building strategies is the slow part)."""
    if port.type == "bool":
        return st.sampled_from(("true", "false", "1", "0", "True"))
    if port.type == "double":
        low = port.minimum if port.minimum is not None else -1e6
        high = port.maximum if port.maximum is not None else 1e6
        # Subnormal doubles are out of std::stod's range: BT.CPP refuses them, and so does the reader.
        return st.floats(min_value=low, max_value=high, allow_nan=False,
                         allow_subnormal=False).map(float.__repr__)
    if port.type in ("int", "unsigned"):
        low = int(port.minimum) if port.minimum is not None else (0 if port.type == "unsigned" else -10**6)
        high = int(port.maximum) if port.maximum is not None else 10**6
        return st.integers(low, high).map(str)
    if port.choices:
        return st.sampled_from(port.choices)
    return XML_TEXT


@st.composite
def catalogues(draw, *, with_ports: bool = True) -> NodeCatalogue:
    ids = draw(NODE_ID_LISTS)
    specs = []
    for index, node_id in enumerate(ids):
        names = draw(PORT_NAME_LISTS) if with_ports else []
        specs.append(NodeSpec(
            id=node_id, category="condition" if index % 2 else "action",
            ports=tuple(draw(port_specs(name)) for name in names),
            description=draw(STRIPPED_TEXT), time=draw(TIMES),
            needs_safety=draw(st.booleans())))
    return NodeCatalogue(specs)


def port_values(draw, spec: NodeSpec) -> dict[str, str]:
    values = {}
    for port in spec.ports:
        if port.required or draw(st.booleans()):
            values[port.name] = draw(literal_values(port) | KEY_REFERENCES)
    return values


CONTROLS = ("Sequence", "SequenceWithMemory", "ReactiveSequence", "Fallback", "ReactiveFallback", "Parallel")
DECORATORS = ("Inverter", "ForceSuccess", "ForceFailure", "Repeat", "RetryUntilSuccessful", "Timeout",
              "KeepRunningUntilFailure")
CONTROL_IDS = st.sampled_from(CONTROLS)
DECORATOR_IDS = st.sampled_from(DECORATORS)
NODE_KINDS = {(deep_ok, subtrees): st.sampled_from(["leaf"] * 3 + (["control", "decorator"] if deep_ok else [])
                                                   + (["subtree"] if subtrees else []))
              for deep_ok in (True, False) for subtrees in (True, False)}
NAMES = st.just("") | XML_TEXT
KEY_REFERENCES = KEYS.map("{{{}}}".format)
REMAPS = st.dictionaries(PORT_NAMES, KEY_REFERENCES | XML_TEXT, max_size=3)
BOOL_TEXTS = st.sampled_from(("true", "false"))
TYPES = st.sampled_from(PORT_TYPES)
DIRECTIONS = st.sampled_from(("input", "output", "inout"))
BUILTIN_PORT_VALUES = {
    "success_count": st.integers(-3, 3).map(str), "failure_count": st.integers(-3, 3).map(str),
    "num_cycles": st.integers(-1, 5).map(str), "num_attempts": st.integers(-1, 5).map(str),
    "msec": st.integers(0, 100000).map(str),
}


def random_node(draw, catalogue: NodeCatalogue, later_trees: list[str], depth: int) -> Node:
    kind = draw(NODE_KINDS[(depth < 4, bool(later_trees))])
    name = draw(NAMES)
    if kind == "leaf":
        customs = catalogue.custom
        spec = customs[draw(st.integers(0, len(customs) - 1))]
        return Node(id=spec.id, name=name, ports=tuple(sorted(port_values(draw, spec).items())))
    if kind == "subtree":
        remaps = draw(REMAPS)
        if draw(st.booleans()):
            remaps["_autoremap"] = draw(BOOL_TEXTS)
        return Node(id="SubTree", name=name, subtree=later_trees[draw(st.integers(0, len(later_trees) - 1))],
                    ports=tuple(sorted(remaps.items())))
    node_id = draw(CONTROL_IDS if kind == "control" else DECORATOR_IDS)
    spec = BUILTIN_NODES[node_id]
    ports = {p.name: draw(BUILTIN_PORT_VALUES[p.name]) for p in spec.ports
             if p.required or draw(st.booleans())}
    count = draw(st.integers(1, 3)) if kind == "control" else 1
    children = tuple(random_node(draw, catalogue, later_trees, depth + 1) for _ in range(count))
    return Node(id=node_id, name=name, ports=tuple(sorted(ports.items())), children=children)


@st.composite
def trees(draw, catalogue: NodeCatalogue) -> BehaviorTree:
    # BT.CPP refuses a tree named like a node type.
    tree_ids = draw(st.lists(TREE_IDS.filter(lambda n: n not in catalogue), min_size=1, max_size=3,
                             unique=True))
    # A tree refers only to trees after it: SubTree references never form a cycle.
    bodies = tuple((tid, random_node(draw, catalogue, tree_ids[i + 1:], depth=0))
                   for i, tid in enumerate(tree_ids))
    return BehaviorTree(main=tree_ids[0], trees=bodies)


@st.composite
def catalogue_and_tree(draw, *, with_ports: bool = True) -> tuple[NodeCatalogue, BehaviorTree]:
    catalogue = draw(catalogues(with_ports=with_ports))
    return catalogue, draw(trees(catalogue))


def with_v3_explicit_ports(tree: BehaviorTree) -> BehaviorTree:
    """The tree as a v3 file carries it: built-in ports with defaults written out."""

    def fill(node: Node) -> Node:
        spec = BUILTIN_NODES.get(node.id)
        ports = dict(node.ports)
        if spec is not None and node.id != "SubTree":
            for port in spec.ports:
                if port.default is not None:
                    ports.setdefault(port.name, port.default)
        return Node(id=node.id, name=node.name, ports=tuple(sorted(ports.items())),
                    children=tuple(fill(c) for c in node.children), subtree=node.subtree)

    return BehaviorTree(main=tree.main, trees=tuple((tid, fill(root)) for tid, root in tree.trees))


@SETTINGS
@given(catalogue_and_tree())
def test_v4_round_trip_is_exact_and_the_file_describes_its_own_nodes(case):
    catalogue, tree = case
    text = write_tree(tree, catalogue)
    assert read_tree_text(text, catalogue) == tree
    assert read_tree_text(text) == tree
    by_id = lambda spec: spec.id  # noqa: E731
    assert sorted(catalogue_from_model(text).custom, key=by_id) == sorted(catalogue.custom, key=by_id)
    assert write_tree(read_tree_text(text), catalogue) == text


@SETTINGS
@given(catalogue_and_tree())
def test_v3_round_trip_is_exact_up_to_the_written_out_parallel_thresholds(case):
    catalogue, tree = case
    text = write_tree(tree, catalogue, format=3)
    back = read_tree_text(text, catalogue)
    assert back == with_v3_explicit_ports(tree)
    assert read_tree_text(text) == back
    assert write_tree(back, catalogue, format=3) == text
    # The same tree written as v4 reads back identically: the formats agree.
    assert read_tree_text(write_tree(back, catalogue, format=4), catalogue) == back


@settings(max_examples=100, deadline=None, derandomize=True, database=None)
@given(catalogue_and_tree(with_ports=False))
def test_v4_output_of_port_free_random_trees_loads_in_behaviortree_cpp(case):
    catalogue, tree = case
    factory = behaviortreepy.BehaviorTreeFactory()
    for spec in catalogue.custom:
        if spec.category == "condition":
            factory.register_simple_condition(spec.id, lambda *args: behaviortreepy.NodeStatus.SUCCESS)
        else:
            factory.register_simple_action(spec.id, lambda *args: behaviortreepy.NodeStatus.SUCCESS)
    factory.register_behavior_tree_from_text(write_tree(tree, catalogue))
    factory.create_tree(tree.main)

