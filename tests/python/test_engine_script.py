"""BT.CPP's scripting language: the engine's parser and evaluator against behaviortreepy.

Each script runs once in a `<Script>` node of real BT.CPP and once through
the engine's evaluator on a fresh blackboard; the keys it leaves (as BT.CPP
prints them: integers as integers, doubles with six decimals) must be the
same, or both must refuse the script (a syntax error when loading, a
runtime error when ticking).
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import behaviortreepy as bt
import pytest

from bt_synth.engine.blackboard import BlackboardScope
from bt_synth.engine.script import EMPTY, Evaluator, ScriptSyntaxError, compile_script, entry_value, to_string
from bt_synth.engine.status import EngineError

SCRIPTS = [
    # literals and types
    "x := 3", "x := -3", "x := 3.5", "x := 1e3", "x := 2E-2", "x := 0x1F", "x := 0XfF",
    "x := 'text'", 'x := "text"', "x := true", "x := false", "x := 007",
    # arithmetic, always double
    "x := 1 + 2", "x := 5 / 2", "x := 7 - 10", "x := 2 * 3.5", "x := 1 - -2", "x := -(2 + 3)",
    "x := 1 + 2 * 3 - 4 / 8", "x := (1 + 2) * 3", "x := 1 / 0", "x := -1 / 0",
    # bits and logic
    "x := 1 & 3 | 4", "x := 6 ^ 3", "x := ~5", "x := !0", "x := !(1 & 1)", "x := 1 ^ 3 & 2",
    "x := 1 && 0", "x := 1 || 0", "x := 2 && 3", "x := 1.5 & 1",
    "x := -1 && 1", "x := (-1) || 0",
    # comparisons, chained
    "x := 2 == 2", "x := 2 == 2 == 1", "x := 1 < 2 < 3", "x := 3 > 2 > 1", "x := 1 <= 1",
    "x := 1.0 == 1.00000001", "x := 1.0 == 1.001", "x := 'abc' < 'b'", "x := 'a' == 'a'",
    "x := 'true' == 1", "x := '3' == 3", "x := 'abc' == 3", "x := 2 != 3", "x := 3 >= 4",
    # strings
    "x := 'a' .. 'b'", "x := 'a' .. 1", "x := 1.5 .. 'a'", "x := 'a' + 'b'", "x := 'a' .. -1",
    "x := 'a' - 'b'", "x := !'a'",
    # ternary
    "x := 1 ? 2 : 3", "x := 0 ? 2 : 3", "x := (1 > 2) ? 'y' : 'n'", "x := '1' ? 2 : 3",
    "x := '' ? 1 : 2", "x := 1 ? (y := 5) : 0",
    # assignments
    "x := 3; x = 2.0", "x := 3; x = 2.5", "x := 3; x += 1", "x := 3; x -= 0.5",
    "x := 3.0; x *= 2", "x := 4; x /= 2", "x := 3; x /= 2", "x := 'a'; x += 'b'",
    "x := 'a'; x += 1", "x := 'a'; x -= 'b'", "x := 'ab'; x = 3", "x := 1; x = 'a'",
    "x := 2.5; x = '1.5'", "x = 1", "x := y", "x := x + 1", "y := (x := 2) + 1",
    "@y := 4", "x := 1; y := @x", "x := 1; x := 2", "x:=1;y:=x*2;z:=x..y",
    # syntax
    "x := 3;", "x:=1;;y:=2", "x := 1 + 2 .. 'a'", "x := 'a' .. 1 + 2", "x := !1 + 2",
    "x := 1 + 2 & 3", "x := 3.", "x := .5", "x := 1\ny := 2", "x := (1", "x = = 1",
    "x := 1 ? 2 : 3 ? 4 : 5", "3 := x", "x := 2a", "x := 1 ?? 2",
]
# Where the engine refuses earlier or more than BT.CPP, by design: an assignment to something
# that is not a key is refused when the script is read (BT.CPP fails when it runs it).
STRICTER = {"3 := x": ("syntax", "error")}


def _btcpp(script: str):
    xml = ('<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">'
           f'<Script code={quoteattr(script)}/></BehaviorTree></root>')
    try:
        tree = bt.BehaviorTreeFactory().create_tree_from_text(xml)
    except RuntimeError:
        return "syntax"
    try:
        tree.tick_once()
    except RuntimeError:
        return "error"
    board = tree.root_blackboard()
    return {key: board.get_string(key) for key in board.get_keys()}


def _engine(script: str):
    try:
        compiled = compile_script(script)
    except ScriptSyntaxError:
        return "syntax"
    board = BlackboardScope("M", 1)
    try:
        compiled.run(Evaluator(), board, 0, "Script")
    except EngineError:
        return "error"
    out = {}
    for key, entry in board.entries():
        value = entry_value(entry, 0)
        if value is not EMPTY:
            out[key] = to_string(value)
    return out


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_script_leaves_the_blackboard_behaviortree_cpp_leaves_or_is_refused_alike(script):
    expected = _btcpp(script)
    if script in STRICTER:
        assert (_engine(script), expected) == STRICTER[script]
        return
    assert _engine(script) == expected, script


def test_an_empty_script_is_valid_and_does_nothing():
    assert _engine("") == {}


def test_the_script_grammar_refuses_what_python_would_evaluate():
    for text in ("__import__('os')", "x := [1]", "x := 1 if 1 else 2", "x := 2 ** 3"):
        with pytest.raises(ScriptSyntaxError):
            compile_script(text)


def test_enum_names_read_as_doubles_and_win_over_blackboard_keys():
    board = BlackboardScope("M", 1)
    compile_script("RED := 5; x := RED + 1; y := 'GREEN' == 2").run(
        Evaluator({"RED": 1, "GREEN": 2}), board, 0, "Script")
    assert to_string(entry_value(board.find("x"), 0)) == "2.000000"
    assert to_string(entry_value(board.find("y"), 0)) == "1.000000"
