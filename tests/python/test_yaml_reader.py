"""The typed-mapping reader shared by the library and scenario readers: every problem is
`file:line: field.path: message`, defaults come from the field table, and one pass reports
every independent problem."""

from __future__ import annotations

import pytest

from bt_synth.errors import InputError, InputErrors
from bt_synth.yaml_reader import REQUIRED, YamlReader

FIELDS = {"speed": REQUIRED, "count": 3, "mode": "fast", "loud": False, "items": None, "name": ""}


def read(text: str, step):
    """Compose `text` as file f.yaml, read its top mapping against FIELDS, apply `step`."""
    reader = YamlReader("f.yaml")
    value = reader.soft(lambda: step(reader.mapping(reader.compose(text, "file"), "top", FIELDS)), None)
    reader.finish()
    return value


def error_of(text: str, step=lambda e: e.number("speed")) -> str:
    with pytest.raises(InputError) as caught:
        read(text, step)
    assert "Traceback" not in str(caught.value)
    return str(caught.value)


def test_absent_optional_fields_take_the_default_of_the_field_table():
    entries = read("speed: 1.5\n", lambda e: e)
    assert (entries.number("speed"), entries.integer("count"), entries.choice("mode", ("fast", "slow")),
            entries.boolean("loud"), entries.string("name")) == (1.5, 3, "fast", False, "")


def test_written_fields_are_read_with_their_type():
    entries = read("speed: 2\ncount: 7\nmode: slow\nloud: yes\nitems: [a, b]\n", lambda e: e)
    assert entries.number("speed") == 2.0 and isinstance(entries.number("speed"), float)
    assert entries.integer("count") == 7 and entries.choice("mode", ("fast", "slow")) == "slow"
    assert entries.boolean("loud") is True and [n.value for n in entries.sequence("items")] == ["a", "b"]


@pytest.mark.parametrize("text, step, message", [
    ("speed: fast\n", lambda e: e.number("speed"), "f.yaml:1: top.speed: expected a number, got a string"),
    ("speed: '1.0'\n", lambda e: e.number("speed"), "f.yaml:1: top.speed: expected a number, got a string"),
    ("speed: .inf\n", lambda e: e.number("speed"), "f.yaml:1: top.speed: expected a finite number, got .inf"),
    ("speed: -1\n", lambda e: e.number("speed", above=0.0), "f.yaml:1: top.speed: must be > 0 (got -1)"),
    ("speed: 1\n\ncount: 0\n", lambda e: e.integer("count", minimum=1),
     "f.yaml:3: top.count: must be >= 1 (got 0)"),
    ("speed: 1\ncount: 9\n", lambda e: e.integer("count", minimum=1, maximum=5),
     "f.yaml:2: top.count: must be in [1, 5] (got 9)"),
    ("speed: 1\ncount: 2.5\n", lambda e: e.integer("count"), "f.yaml:2: top.count: expected an integer, got a number"),
    ("speed: 1\nloud: 1\n", lambda e: e.boolean("loud"), "f.yaml:2: top.loud: expected true or false, got an integer"),
    ("speed: 1\nmode: fsat\n", lambda e: e.choice("mode", ("fast", "slow")),
     "f.yaml:2: top.mode: 'fsat' is not one of fast, slow (did you mean 'fast'?)"),
    ("speed: 1\nitems: a\n", lambda e: e.sequence("items"), "f.yaml:2: top.items: expected a list, got a string"),
    ("speed: 1\nitems: []\n", lambda e: e.sequence("items", non_empty=True), "f.yaml:2: top.items: must not be empty"),
    ("speed: 1\nname: '  '\n", lambda e: e.string("name"), "f.yaml:2: top.name: must not be empty"),
], ids=["number", "quoted number", "infinite", "above", "minimum", "range", "integer", "bool", "choice",
        "list", "empty list", "blank string"])
def test_a_bad_value_names_file_line_and_field(text, step, message):
    assert error_of(text, step) == message


def test_unknown_duplicate_and_missing_fields_are_named_at_their_lines():
    assert error_of("speed: 1\nsped: 2\n") == (
        "f.yaml:2: top.sped: unknown field (did you mean 'speed'?); allowed here: speed, count, mode, loud, "
        "items, name")
    assert error_of("speed: 1\ncount: 2\ncount: 3\n") == "f.yaml:3: top.count: appears twice (first at line 2)"
    assert error_of("\ncount: 2\n") == "f.yaml:2: top.speed: missing required field"
    assert error_of("- 1\n") == "f.yaml:1: top: expected a mapping, got a list"


def test_a_misspelt_required_field_is_reported_once():
    assert error_of("sped: 1\n") == ("f.yaml:1: top.sped: unknown field (did you mean 'speed'?); allowed here: "
                                     "speed, count, mode, loud, items, name")


def test_independent_problems_are_reported_together_in_file_order():
    def step(entries):
        reader = entries.reader
        return (reader.soft(lambda: entries.number("speed"), None),
                reader.soft(lambda: entries.integer("count"), None))
    with pytest.raises(InputErrors) as caught:
        read("speed: x\ncount: y\nextra: 1\n", step)
    assert str(caught.value).splitlines() == [
        "f.yaml:3: top.extra: unknown field; allowed here: speed, count, mode, loud, items, name",
        "f.yaml:1: top.speed: expected a number, got a string",
        "f.yaml:2: top.count: expected an integer, got a string",
    ]


@pytest.mark.parametrize("text, message", [
    ("", "f.yaml:1: the file is empty"),
    ("a: [1\n", "f.yaml:2: YAML syntax error: expected ',' or ']', but got '<stream end>'"),
])
def test_the_document_itself_is_checked(text, message):
    reader = YamlReader("f.yaml")
    reader.soft(lambda: reader.compose(text, "file"), None)
    with pytest.raises(InputError) as caught:
        reader.finish()
    assert str(caught.value) == message


def test_library_and_scenario_readers_word_their_errors_alike(tmp_path):
    """The same kind of mistake reads the same in a library and in a scenario's mission."""
    from bt_synth import paths
    from bt_synth.library import parse_library
    from bt_synth.scenario import load_scenario
    library = (paths.DEFAULT_LIBRARY.read_text().replace("t_c: 0.005", "t_c: 0.005\nhorizon: 3")
               .replace("../trees/reference_fig8.xml", str(paths.REFERENCE_TREE)))
    with pytest.raises(InputError) as lib_error:
        parse_library(library, path="lib.yaml")
    scenario = tmp_path / "s.yaml"
    text = (paths.SCENARIOS_DIR / "coop_search.yaml").read_text().replace("  runs: 16", "  runs: 16\n  horizon: 3")
    for name in ("coop_search_manual.xml", "moored_threat.xml"):
        text = text.replace(f" {name}", f" {paths.TREES_DIR / name}")
    scenario.write_text(text)
    with pytest.raises(InputError) as scenario_error:
        load_scenario(scenario)
    assert str(lib_error.value).split(";")[0].endswith(": horizon: unknown field")
    assert str(scenario_error.value).split(";")[0].endswith(": mission.horizon: unknown field")
    assert lib_error.value.line is not None and scenario_error.value.line is not None
