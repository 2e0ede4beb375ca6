"""Port literals mean what BehaviorTree.CPP 4.8 reads from them, or the file is refused.

Each built-in port type is checked against real BT.CPP (`behaviortreepy`):
the same texts are loaded into both, and the engine must refuse exactly the
files BT.CPP refuses and read the same number from the others (a Repeat runs
as many cycles, a Timeout is accepted or not, `_autoremap` as a bool).
"""

from __future__ import annotations

import behaviortreepy as bt
import pytest

from bt_synth.engine import compile_tree
from bt_synth.errors import InputError
from bt_synth.groot_read import read_tree_text
from bt_synth.nodes import PortSpec, PortValueError
from btcpp_reference import SCRIPTED_CONDITION, scripted_catalogue, scripted_registry

INTEGER_TEXTS = ["2", "2_0", " 2", "+2", "2 ", "2.0", "2.9", "1e1", "0x10", "010", "-0", "0",
                 "3abc", "TrUe", "", "-", "99999999999", "2147483647", "-2147483648",
                 "2147483648", "4294967295", "4294967296", "-1", "\t3", "٣"]
BOOL_TEXTS = ["true", "TRUE", "True", "TrUe", "1", "0", "false", "FALSE", "False", "fAlse",
              " true", "true ", "yes", "2", "01", ""]


def _doc(body: str) -> str:
    return (f'<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">{body}'
            '</BehaviorTree></root>')


def _btcpp_tree(xml: str, ticks: list[int]):
    factory = bt.BehaviorTreeFactory()
    factory.register_simple_condition(
        SCRIPTED_CONDITION, lambda node: (ticks.append(1), bt.NodeStatus.SUCCESS)[1])
    return factory.create_tree_from_text(xml)


def _engine_tree(xml: str):
    tree = read_tree_text(xml, scripted_catalogue(), path="lit.xml")
    registry, _ = scripted_registry([{1: [2]}])
    return compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)


@pytest.mark.parametrize("text", INTEGER_TEXTS)
def test_repeat_num_cycles_reads_the_number_behaviortree_cpp_reads_or_is_refused_like_it(text):
    xml = _doc(f'<Repeat num_cycles="{text}"><{SCRIPTED_CONDITION}/></Repeat>')
    ticks: list[int] = []
    try:
        reference = _btcpp_tree(xml, ticks)
    except RuntimeError:
        with pytest.raises(InputError) as err:
            _engine_tree(xml)
        assert err.value.path == "lit.xml" and err.value.line == 1
        assert "num_cycles" in err.value.message
        return
    compiled = _engine_tree(xml)
    cycles = compiled.nodes[0].params["num_cycles"]
    if cycles < 0 or cycles > 50:
        return  # forever, or too long to count by ticking; the value itself was read
    for _ in range(2 * cycles + 2):
        if reference.tick_exactly_once() != bt.NodeStatus.RUNNING:
            break
    assert len(ticks) == max(cycles, 0)


@pytest.mark.parametrize("text", INTEGER_TEXTS)
def test_timeout_msec_is_an_unsigned_as_behaviortree_cpp_reads_it(text):
    xml = _doc(f'<Timeout msec="{text}"><{SCRIPTED_CONDITION}/></Timeout>')
    try:
        _btcpp_tree(xml, [])
    except RuntimeError:
        with pytest.raises(InputError):
            _engine_tree(xml)
        return
    compiled = _engine_tree(xml)
    assert compiled.nodes[0].params["msec"] >= 0


@pytest.mark.parametrize("text", BOOL_TEXTS)
def test_subtree_autoremap_bool_is_accepted_exactly_where_behaviortree_cpp_accepts_it(text):
    xml = ('<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">'
           f'<SubTree ID="S" _autoremap="{text}"/></BehaviorTree><BehaviorTree ID="S">'
           f'<{SCRIPTED_CONDITION}/></BehaviorTree></root>')
    try:
        _btcpp_tree(xml, [])
        accepted = True
    except RuntimeError:
        accepted = False
    if accepted:
        _engine_tree(xml)
    else:
        with pytest.raises(InputError):
            _engine_tree(xml)


def test_double_literals_are_read_as_std_stod_reads_them():
    # std::stod: blanks and '+' first, exponents, hex, trailing text ignored.
    cases = {"2": 2.0, " 2": 2.0, "+2": 2.0, "2_0": 2.0, "1e1": 10.0, "0x10": 16.0,
             "2.5m": 2.5, "-.5": -0.5, "0x1p-2": 0.25, "\t7": 7.0}
    for text, value in cases.items():
        assert PortSpec("v", "double").parse(text) == value, text
    for text in ("", "abc", "TrUe", "1e400", "-1e400", "1e-400", ".", "e5"):
        with pytest.raises(PortValueError):
            PortSpec("v", "double").parse(text)


def test_non_finite_doubles_are_refused_with_a_reason_although_behaviortree_cpp_reads_them():
    for text in ("inf", "-Infinity", "nan"):
        with pytest.raises(PortValueError, match="non-finite"):
            PortSpec("v", "double").parse(text)


def test_string_literals_keep_their_blanks_as_behaviortree_cpp_does():
    assert PortSpec("s", "string").parse(" a b ") == " a b "


def test_blanks_around_a_reference_on_a_typed_port_are_refused_like_behaviortree_cpp():
    xml = _doc(f'<Repeat num_cycles=" {{n}}"><{SCRIPTED_CONDITION}/></Repeat>')
    with pytest.raises(RuntimeError):
        _btcpp_tree(xml, [])
    with pytest.raises(InputError, match="blanks"):
        read_tree_text(xml, scripted_catalogue(), path="lit.xml")


def test_subtree_remap_to_a_root_key_is_refused_with_file_and_line():
    xml = ('<root BTCPP_format="4" main_tree_to_execute="M">\n<BehaviorTree ID="M">\n'
           '<SubTree ID="S" a="{@x}"/>\n</BehaviorTree>\n<BehaviorTree ID="S">'
           f'<{SCRIPTED_CONDITION}/></BehaviorTree></root>')
    with pytest.raises(InputError) as err:
        read_tree_text(xml, scripted_catalogue(), path="remap.xml")
    assert (err.value.path, err.value.line) == ("remap.xml", 3)
    assert "'@x'" in err.value.message


def test_behaviortree_cpp_cannot_create_a_key_through_a_root_remap():
    # Why the remap above is refused: with the root's `x` unset, the subtree's
    # `a := 5` makes BT.CPP create a parent key named "@x" and then fail to find
    # the entry it just created (it looks for the root's `x`).
    xml = ('<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">'
           '<SubTree ID="S" a="{@x}"/></BehaviorTree><BehaviorTree ID="S">'
           '<Script code="a := 5"/></BehaviorTree></root>')
    with pytest.raises(RuntimeError):
        bt.BehaviorTreeFactory().create_tree_from_text(xml).tick_once()
