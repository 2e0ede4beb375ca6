"""Tree size limits of the XML reader: bytes before parsing, elements while parsing, nesting, and
nodes and depth with SubTrees expanded; generous defaults, changeable per read, per process (the
CLI's --max-tree-* options) and refused with a clear message."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.groot_read import read_tree_file, read_tree_text
from bt_synth.library import load_library
from bt_synth.plan import DEFAULT_LIMITS, TreeLimits, build_plan, default_limits, expanded_extent, set_default_limits

CATALOGUE = load_library(paths.DEFAULT_LIBRARY).catalogue


def flat_tree(sequences: int, leaves: int = 8) -> str:
    body = "".join("<Sequence>" + "<Hold/>" * leaves + "</Sequence>" for _ in range(sequences))
    return f'<root BTCPP_format="4"><BehaviorTree ID="M"><Sequence>{body}</Sequence></BehaviorTree></root>'


def doubling_chain(levels: int) -> str:
    """Each tree calls the next twice: `levels` small trees stand for 2**levels leaves."""
    text = '<root BTCPP_format="4" main_tree_to_execute="T0">'
    for i in range(levels):
        text += f'<BehaviorTree ID="T{i}"><Sequence><SubTree ID="T{i + 1}"/><SubTree ID="T{i + 1}"/></Sequence>' \
                "</BehaviorTree>"
    return text + f'<BehaviorTree ID="T{levels}"><Hold/></BehaviorTree></root>'


def nested_chain(levels: int) -> str:
    text = '<root BTCPP_format="4" main_tree_to_execute="T0">'
    for i in range(levels):
        text += f'<BehaviorTree ID="T{i}"><Inverter><SubTree ID="T{i + 1}"/></Inverter></BehaviorTree>'
    return text + f'<BehaviorTree ID="T{levels}"><Hold/></BehaviorTree></root>'


def test_every_shipped_tree_is_far_inside_the_default_limits():
    for path in paths.TREES_DIR.glob("*.xml"):
        assert path.stat().st_size < DEFAULT_LIMITS.max_bytes / 10
        tree = read_tree_file(path, CATALOGUE)
        nodes, depth = expanded_extent(tree)
        assert nodes < DEFAULT_LIMITS.max_nodes / 10 and depth < DEFAULT_LIMITS.max_depth / 4


def test_a_huge_valid_tree_is_refused_quickly_before_it_is_built():
    # The 5 MB, 90,911-node tree of the report, in short tags, one element per line: the reader
    # stops at the line of element 10,001 instead of building the tree (5 s and 400 MB before).
    text = flat_tree(90_911 // 9).replace("><", ">\n<")
    start = time.perf_counter()
    with pytest.raises(InputError) as caught:
        read_tree_text(text, CATALOGUE, path="/red_0/bt/xml")
    assert time.perf_counter() - start < 2.0
    element_10001 = [m.start() for m in re.finditer(r"<[A-Za-z]", text)][10_000]
    line = text.count("\n", 0, element_10001) + 1
    assert str(caught.value) == (f"/red_0/bt/xml:{line}: more than 10,000 elements, the limit of a tree file "
                                 "(see TreeLimits: --max-tree-nodes, ~max_tree_nodes)")
    big = flat_tree(200_000 // 9)
    with pytest.raises(InputError) as caught:
        read_tree_text(big, CATALOGUE, path="/red_0/bt/xml")
    assert "more than the limit of 1,048,576 bytes" in str(caught.value)


def test_subtree_chains_are_measured_expanded_without_expanding():
    with pytest.raises(InputError) as caught:
        read_tree_text(doubling_chain(40), CATALOGUE, path="chain.xml")
    assert f"has {4 * 2**40 - 3:,} nodes with its SubTrees expanded" in str(caught.value)  # N = 3 + 2 N_next
    tree = read_tree_text(doubling_chain(8), CATALOGUE, path="chain.xml")
    assert expanded_extent(tree) == (build_plan(tree, CATALOGUE).size, build_plan(tree, CATALOGUE).depth())
    with pytest.raises(InputError) as caught:
        read_tree_text(nested_chain(200), CATALOGUE, path="deep.xml")
    assert "is 401 levels deep with its SubTrees expanded, more than the limit of 126" in str(caught.value)
    tree = read_tree_text(nested_chain(30), CATALOGUE, path="deep.xml")
    assert expanded_extent(tree) == (build_plan(tree, CATALOGUE).size, build_plan(tree, CATALOGUE).depth()) == (61, 61)


def test_limits_are_parameters_per_read_and_per_process():
    text = flat_tree(20)
    small = TreeLimits(max_nodes=100)
    with pytest.raises(InputError, match="more than 100 elements"):
        read_tree_text(text, CATALOGUE, limits=small)
    read_tree_text(text, CATALOGUE)
    assert default_limits() is DEFAULT_LIMITS
    set_default_limits(small)
    try:
        with pytest.raises(InputError, match="more than 100 elements"):
            read_tree_text(text, CATALOGUE)
    finally:
        set_default_limits(DEFAULT_LIMITS)
    with pytest.raises(ValueError):
        TreeLimits(max_depth=2)
    with pytest.raises(ValueError):
        TreeLimits(max_bytes=0)


def test_cli_options_change_the_limits(tmp_path):
    tree = tmp_path / "wide.xml"
    tree.write_text(flat_tree(2000))

    def validate(*options):
        return subprocess.run([sys.executable, "-m", "bt_synth.cli", *options, "validate", str(tree)],
                              capture_output=True, text=True, timeout=120)

    refused = validate()
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    assert f"{tree}:1: more than 10,000 elements" in refused.stderr
    accepted = validate("--max-tree-nodes", "20000")
    assert accepted.returncode == 0, accepted.stderr
    too_small = validate("--max-tree-bytes", "1000")
    assert too_small.returncode == 1 and "more than the limit of 1,000 bytes" in too_small.stderr
    bad = validate("--max-tree-depth", "2")
    assert bad.returncode == 2 and "max_depth must be >= 3" in bad.stderr
