"""Mission libraries: the YAML format, its located errors and the shipped default library."""

from __future__ import annotations

from pathlib import Path

import pytest

from bt_synth import paths
from bt_synth.errors import InputError, InputErrors
from bt_synth.library import FAILURE, SUCCESS, load_library, parse_library
from bt_synth.nodes import ACTION, CONDITION, PortValueError

DATA = Path(__file__).parent / "data" / "library"


def errors_of(name: str) -> list[str]:
    """Every message loading a fixture produces, as `path:line: message`."""
    path = DATA / name
    with pytest.raises(InputError) as info:
        load_library(path)
    err = info.value
    found = err.errors if isinstance(err, InputErrors) else [err]
    return [str(e).replace(str(path), name) for e in found]


# --------------------------------------------------------------------------- the format


def test_minimal_library_loads_leaves_as_node_specs_with_times_ports_and_bounds():
    lib = load_library(DATA / "minimal.yaml")
    assert lib.name == "minimal"
    assert lib.t_c == 0.01
    assert [s.id for s in lib.conditions] == ["Near", "Armed", "Hostile", "Safe", "Blocked"]
    assert [s.id for s in lib.actions] == ["Chase", "Flee", "Patrol", "Wait"]
    near = lib.catalogue.get("Near")
    assert near.category == CONDITION and near.time == 1.0 and near.line == 6
    (port,) = near.ports
    assert (port.name, port.type, port.default, port.minimum, port.maximum, port.tunable) == \
        ("range", "double", "50.0", 10.0, 100.0, True)
    chase = lib.catalogue.get("Chase")
    assert chase.category == ACTION and chase.time == 10.0 and chase.needs_safety
    assert not lib.catalogue.get("Flee").needs_safety
    assert lib.time_of("Hostile") == 4.0


def test_catalogue_holds_the_builtins_next_to_the_library_leaves():
    lib = load_library(DATA / "minimal.yaml")
    assert lib.catalogue.get("ReactiveSequence").builtin
    assert lib.catalogue.get("SequenceStar").id == "SequenceWithMemory"
    assert {s.id for s in lib.catalogue.custom} == {"Near", "Armed", "Hostile", "Safe", "Blocked",
                                                    "Chase", "Flee", "Patrol", "Wait"}
    with pytest.raises(KeyError):
        lib.leaf("Sequence")


def test_safety_conditions_record_the_status_that_establishes_the_security_domain():
    lib = load_library(DATA / "minimal.yaml")
    assert lib.safety_conditions == {"Safe": SUCCESS, "Blocked": FAILURE}
    assert lib.guards_when("Safe", SUCCESS) and not lib.guards_when("Safe", FAILURE)
    assert lib.guards_when("Blocked", FAILURE) and not lib.guards_when("Blocked", SUCCESS)
    assert not lib.guards_when("Near", SUCCESS)


def test_groups_and_subtasks_keep_file_order_and_lines():
    lib = load_library(DATA / "minimal.yaml")
    assert list(lib.groups) == ["chase", "flee"]
    assert lib.groups["chase"].conditions == ("Near", "Armed", "Safe")
    assert lib.groups["chase"].actions == ("Chase",)
    assert lib.groups["flee"].description == "a hostile contact -> flee"
    assert lib.groups["chase"].line == 54
    assert list(lib.subtasks) == ["PT", "ME"]
    assert lib.subtasks["PT"].name == "pursuing target"
    assert [g.id for g in lib.subtask_groups("ME")] == ["flee"]


def test_reference_trees_resolve_relative_to_the_library_file():
    lib = load_library(paths.DEFAULT_LIBRARY)
    assert lib.reference_trees == {"adversarial": paths.REFERENCE_TREE.resolve()}


def test_defaults_are_written_as_xml_text_of_their_type(tmp_path):
    text = (DATA / "minimal.yaml").read_text().replace(
        '      speed: {type: double, default: 2.0, min: 0.5, max: 2.5, description: "m/s"}',
        '      speed: {type: double, default: 2, min: 0.5, max: 2.5, description: "m/s"}\n'
        '      hops: {type: unsigned, default: 3, description: "count"}\n'
        '      loud: {type: bool, default: false, description: "flag"}\n'
        '      target: {type: string, default: "{enemy}", direction: inout, description: "key"}\n'
        '      mode: {type: string, default: fast, choices: [fast, slow], description: "mode"}')
    lib = parse_library(text, path=tmp_path / "lib.yaml")
    chase = lib.catalogue.get("Chase")
    defaults = {p.name: p.default for p in chase.ports}
    assert defaults == {"speed": "2.0", "hops": "3", "loud": "false", "target": "{enemy}", "mode": "fast"}
    assert chase.port_spec("hops").tunable is False          # no bounds: not tuned
    assert chase.port_spec("target").direction == "inout"
    with pytest.raises(PortValueError):
        chase.port_spec("mode").parse("medium")


# --------------------------------------------------------------------------- located errors


def test_unknown_ids_in_groups_subtasks_and_safety_conditions_are_named_with_their_line():
    assert errors_of("unknown_ids.yaml") == [
        "unknown_ids.yaml:12: safety_conditions[0]: unknown condition 'Safe'",
        "unknown_ids.yaml:15: groups.chase.conditions[0]: unknown condition 'Nearr' (did you mean 'Near'?)",
        "unknown_ids.yaml:16: groups.chase.actions[1]: 'Near' is a condition, not an action",
        "unknown_ids.yaml:20: subtasks.PT.groups[1]: unknown group 'flee'",
    ]


def test_duplicate_ids_ports_group_members_and_subtasks_point_at_the_first_definition():
    assert errors_of("duplicate_ids.yaml") == [
        "duplicate_ids.yaml:8: conditions.Near.ports.range: duplicate port (first at line 7)",
        "duplicate_ids.yaml:13: actions.Chase.id: duplicate id 'Chase' (first defined as a condition at line 9)",
        "duplicate_ids.yaml:21: groups.chase.conditions[2]: 'Chase' is listed twice",
        "duplicate_ids.yaml:22: groups.chase.actions[0]: 'Chase' is a condition, not an action",
        "duplicate_ids.yaml:23: groups.chase.id: duplicate group id (first at line 20)",
        "duplicate_ids.yaml:30: subtasks.PT.id: duplicate subtask id (first at line 27)",
    ]


def test_bad_bounds_are_rejected_min_above_max_default_outside_non_numeric():
    assert errors_of("bad_bounds.yaml") == [
        "bad_bounds.yaml:7: conditions.Near.ports.range.max: 10.0 is less than min 100.0",
        "bad_bounds.yaml:12: conditions.Far.ports.range.default: 200.0 is outside the port's bounds [10, 150]",
        "bad_bounds.yaml:20: actions.Chase.ports.speed.min: expected a number, got a string",
        "bad_bounds.yaml:21: actions.Chase.ports.label.min: only allowed on numeric ports, not on string",
        "bad_bounds.yaml:22: actions.Chase.ports.count.default: expected an integer, got a number",
    ]


def test_unknown_keys_are_named_with_a_spelling_hint():
    assert errors_of("unknown_keys.yaml") == [
        "unknown_keys.yaml:2: horizon: unknown field; allowed here: t_c, conditions, actions, "
        "safety_conditions, groups, subtasks, name, description, reference_trees",
        "unknown_keys.yaml:6: conditions.Near.judgement_time: unknown field (did you mean "
        "'judgment_time'?); allowed here: id, description, judgment_time, ports, safety",
        "unknown_keys.yaml:14: actions.Chase.ports.speed.minimum: unknown field (did you mean "
        "'min'?); allowed here: type, description, default, min, max, tunable, choices, direction",
    ]


def test_negative_times_and_a_non_positive_t_c_are_rejected():
    assert errors_of("negative_times.yaml") == [
        "negative_times.yaml:1: t_c: must be > 0 (got -0.01)",
        "negative_times.yaml:5: conditions.Near.judgment_time: must be >= 0 (got -1.0)",
        "negative_times.yaml:9: actions.Chase.execution_time: must be >= 0 (got -10)",
    ]


def test_wrong_value_types_are_rejected_one_message_per_value():
    assert errors_of("wrong_types.yaml") == [
        "wrong_types.yaml:1: t_c: expected a number, got a string",
        "wrong_types.yaml:5: conditions.Near.judgment_time: expected a number, got a string",
        "wrong_types.yaml:6: conditions.Near.safety: expected true or false, got a string",
        "wrong_types.yaml:11: actions.Chase.needs_safety: expected true or false, got an integer",
        "wrong_types.yaml:14: actions.Chase.ports.speed.type: 'float' is not one of int, unsigned, "
        "double, bool, string",
        "wrong_types.yaml:15: safety_conditions: expected a list, got a string",
        "wrong_types.yaml:18: groups.chase.conditions: expected a list, got a string",
        "wrong_types.yaml:21: subtasks[0]: expected a mapping, got a string",
    ]


def test_groups_without_actions_and_subtasks_without_groups_are_rejected_groups_without_conditions_are_not():
    assert errors_of("empty_group.yaml") == [
        "empty_group.yaml:16: groups.chase.actions: must not be empty: a group needs at least one action",
        "empty_group.yaml:23: subtasks.PT.groups: must not be empty",
    ]


def test_safety_declarations_must_agree_and_name_conditions_and_reference_trees_must_exist():
    found = errors_of("safety_conflict.yaml")
    assert found[:3] == [
        "safety_conflict.yaml:17: safety_conditions[0]: 'Safe' is listed with safe_when failure but "
        "marked 'safety: true' (safe when it succeeds) at line 6",
        "safety_conflict.yaml:18: safety_conditions[1].safe_when: 'never' is not one of success, failure",
        "safety_conflict.yaml:19: safety_conditions[2]: 'Chase' is an action, not a condition",
    ]
    assert found[3].startswith("safety_conflict.yaml:29: reference_trees.adversarial: "
                               "no file no_such_tree.xml")
    assert len(found) == 4


def test_yaml_syntax_error_is_one_located_message():
    assert errors_of("syntax_error.yaml") == [
        "syntax_error.yaml:6: YAML syntax error: expected ',' or ']', but got ':'"]


def test_a_single_problem_is_a_plain_input_error_and_several_are_input_errors():
    with pytest.raises(InputError) as one:
        load_library(DATA / "syntax_error.yaml")
    assert not isinstance(one.value, InputErrors)
    with pytest.raises(InputErrors) as many:
        load_library(DATA / "wrong_types.yaml")
    assert len(many.value.errors) == 8


@pytest.mark.parametrize("text, message", [
    ("", "<library>:1: the library is empty"),
    ("- a\n- b\n", "<library>:1: expected a mapping at the top level, got a list"),
    ("t_c: 0.01\n", "<library>:1: conditions: missing required field\n"
                    "<library>:1: actions: missing required field\n"
                    "<library>:1: safety_conditions: missing required field"),
    ("a: 1\n---\nb: 2\n", "<library>:2: YAML syntax error: expected a single document in the stream, "
                           "but found another document"),
])
def test_degenerate_documents_give_one_clear_error(text, message):
    with pytest.raises(InputError) as info:
        parse_library(text)
    assert str(info.value) == message


def test_missing_and_non_utf8_files_are_input_errors(tmp_path):
    with pytest.raises(InputError) as info:
        load_library(tmp_path / "absent.yaml")
    assert str(info.value).startswith(f"{tmp_path / 'absent.yaml'}: cannot read the library")
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"t_c: 0.01\nname: caf\xe9\n")
    with pytest.raises(InputError) as info:
        load_library(bad)
    assert str(info.value) == f"{bad}:2: the library is not UTF-8 text"


@pytest.mark.parametrize("port, message", [
    ('{type: double, default: 1.0, min: 0, max: 2, tunable: maybe, description: "x"}',
     "p.tunable: expected true or false, got a string"),
    ('{type: double, default: 1.0, min: 0, tunable: true, description: "x"}',
     "p.tunable: a tunable port needs both min and max"),
    ('{type: string, default: fast, choices: [slow], description: "x"}',
     "p.default: 'fast' is not one of the choices slow"),
    ('{type: int, default: 1, min: 0.5, description: "x"}',
     "p.min: expected an integer, got a number"),
    ('{type: double, default: "{key}", direction: sideways, description: "x"}',
     "p.direction: 'sideways' is not one of input, output, inout"),
    ('{type: double, default: 3.0, direction: output, description: "x"}',
     "p.default: the default of an output port must be a blackboard key such as '{p}'"),
    ('{type: double, default: .nan, description: "x"}',
     "p.default: expected a finite number, got .nan"),
    ('{type: bool, default: 1, description: "x"}',
     "p.default: expected true or false, got an integer"),
    ('{type: double, description: ""}', "p.description: must not be empty"),
])
def test_port_declarations_are_checked(port, message):
    text = (DATA / "minimal.yaml").read_text().replace(
        '      speed: {type: double, default: 2.0, min: 0.5, max: 2.5, description: "m/s"}',
        f"      p: {port}")
    with pytest.raises(InputError) as info:
        parse_library(text, path="lib.yaml")
    assert str(info.value) == f"lib.yaml:32: actions.Chase.ports.{message}"


@pytest.mark.parametrize("leaf_id, message", [
    ("Sequence", "conditions.Sequence.id: 'Sequence' is a built-in node type of BehaviorTree.CPP"),
    ("SequenceStar", "conditions.SequenceStar.id: 'SequenceStar' is a built-in node type of BehaviorTree.CPP"),
    ("2Near", "conditions[1].id: '2Near' is not a valid name (letters, digits, '_'; starting with a letter)"),
])
def test_leaf_ids_must_be_names_that_do_not_shadow_builtins(leaf_id, message):
    text = (DATA / "minimal.yaml").read_text().replace("  - id: Armed\n", f"  - id: {leaf_id}\n")
    text = text.replace("[Near, Armed, Safe]", "[Near, Safe]")
    with pytest.raises(InputError) as info:
        parse_library(text, path="lib.yaml")
    assert str(info.value) == f"lib.yaml:11: {message}"


def test_reserved_port_names_are_refused():
    text = (DATA / "minimal.yaml").read_text().replace("      range: {", "      name: {")
    with pytest.raises(InputError) as info:
        parse_library(text, path="lib.yaml")
    assert str(info.value) == ("lib.yaml:10: conditions.Near.ports.name: 'name' is reserved by "
                               "BehaviorTree.CPP and cannot be a port")


# --------------------------------------------------------------------------- the default library


@pytest.fixture(scope="module")
def default():
    return load_library(paths.DEFAULT_LIBRARY)


def test_default_library_loads_with_the_leaves_of_search_threat_evasion_and_pursuit(default):
    conditions = {s.id for s in default.conditions}
    actions = {s.id for s in default.actions}
    assert conditions == {"TargetDetected", "JudgeTargetType", "IsObstacle", "IsEnemy", "IsFriend",
                          "ThreatInRange", "InPursueRange", "InStrikeRange", "HeadingSatisfied",
                          "BelowMaxVelocity", "CapacityLeft", "AreaCovered", "ObstacleAhead",
                          "EnergyLow", "InSafeDomain"}
    assert actions == {"Search", "ZSearch", "PartitionSearch", "GoTo", "Pursue", "Strike", "EvadeThreat",
                       "AvoidObstacle", "Accelerate", "AdjustHeading", "Track", "ReturnHome", "Hold"}
    assert set(default.subtasks) == {"TS", "TE", "ME", "PT"}


def test_default_library_times_keep_t_c_far_below_every_judgment_and_execution_time(default):
    for spec in default.conditions:
        assert 0.1 <= spec.time <= 1.0, spec.id
        assert default.t_c * 10 <= spec.time, spec.id
    for spec in default.actions:
        assert spec.time >= 1.0, spec.id


def test_default_library_bounds_respect_the_vehicle_and_sensor_limits(default):
    def bounds(node_id, port):
        p = default.catalogue.get(node_id).port_spec(port)
        return p.minimum, p.maximum, p.tunable
    assert bounds("InPursueRange", "range") == (20.0, 150.0, True)
    assert bounds("Pursue", "speed") == (0.5, 2.5, True)
    assert bounds("TargetDetected", "range")[1] == 150.0            # sonar range
    assert bounds("InStrikeRange", "range")[1] == 30.0              # strike range
    assert bounds("Pursue", "standoff")[1] <= 30.0
    for spec in default.catalogue.custom:
        for port in spec.ports:
            if port.name in ("speed", "max_speed"):
                assert port.maximum <= 2.7, spec.id                 # top speed
            if port.tunable:
                assert port.minimum < port.maximum
                assert port.minimum <= float(port.default) <= port.maximum


def test_default_library_motion_actions_need_safety_and_recovery_actions_do_not(default):
    needs = {s.id for s in default.actions if s.needs_safety}
    assert needs == {"Search", "ZSearch", "PartitionSearch", "GoTo", "Pursue", "Accelerate", "AdjustHeading", "Track",
                     "ReturnHome"}
    assert default.safety_conditions == {"InSafeDomain": SUCCESS, "ObstacleAhead": FAILURE}


def test_default_library_has_the_table_2_groups_and_the_fig_8_checks(default):
    pairs = {(c, a) for g in default.groups.values() for c in g.conditions for a in g.actions}
    assert ("IsObstacle", "EvadeThreat") in pairs                   # obstacle -> mobile evasion
    assert ("BelowMaxVelocity", "Accelerate") in pairs              # non-maximum velocity -> accelerate
    assert ("HeadingSatisfied", "AdjustHeading") in pairs           # heading -> adjust heading
    assert ("InPursueRange", "Pursue") in pairs                     # in pursue range -> pursue
    assert ("CapacityLeft", "Pursue") in pairs                      # Fig. 8: check the capacity
    assert ("JudgeTargetType", "EvadeThreat") in pairs              # Fig. 8: judge target type
    groups_of = {t: set(s.groups) for t, s in default.subtasks.items()}
    assert "pursue" in groups_of["PT"] and "evade_obstacle" in groups_of["ME"]
    assert "search_area" in groups_of["TS"] and "judge_threat" in groups_of["TE"]


def test_every_default_leaf_belongs_to_a_group(default):
    grouped = {i for g in default.groups.values() for i in g.conditions + g.actions}
    assert grouped == {s.id for s in default.catalogue.custom}


def test_a_library_without_groups_and_subtasks_loads_and_only_the_flat_grammar_accepts_it():
    from bt_synth.search.grammar import IMPLICIT_SUBTASK, Grammar, GrammarConfig
    text = ("t_c: 0.01\nconditions:\n  - {id: Near, description: near, judgment_time: 1.0}\n"
            "actions:\n  - {id: Chase, description: chase, execution_time: 1.0, needs_safety: false, code: 1}\n"
            "safety_conditions: []\n")
    library = parse_library(text)
    assert library.groups == {} and library.subtasks == {}
    grammar = Grammar(library, config=GrammarConfig(grouped=False))
    assert grammar.subtasks == (IMPLICIT_SUBTASK,)
    with pytest.raises(InputError, match="declares no groups and subtasks"):
        Grammar(library)
    with pytest.raises(InputError, match="groups: declared but no subtasks use them"):
        parse_library(text + "groups:\n  - {id: g, conditions: [], actions: [Chase]}\n")


def test_action_codes_and_reacting_actions_are_read_from_the_library(default):
    codes = {s.id: s.code for s in default.actions}
    assert sorted(codes.values()) == list(range(1, len(codes) + 1))
    assert {s.id for s in default.actions if s.reacts} == {"Pursue", "Strike", "Track", "EvadeThreat"}
    assert all(not s.reacts and s.code == 0 for s in default.conditions)


@pytest.mark.parametrize("old, new, message", [
    ("    code: 2\n", "    code: 1\n", "lib.yaml:37: actions.Flee.code: 1 is already the code of 'Chase' (line 30)"),
    ("    code: 2\n", "    code: 0\n", "lib.yaml:37: actions.Flee.code: must be in [1, 32767] (got 0)"),
    ("    code: 2\n", "    code: two\n", "lib.yaml:37: actions.Flee.code: expected an integer, got a string"),
    ("    code: 2\n", "    code: 2\n    reacts: sometimes\n",
     "lib.yaml:38: actions.Flee.reacts: expected true or false, got a string"),
    ("    code: 2\n", "", "lib.yaml:33: actions.Flee.code: missing required field"),
])
def test_action_codes_are_required_unique_and_positive(old, new, message):
    text = (DATA / "minimal.yaml").read_text().replace(old, new, 1)
    with pytest.raises(InputError) as info:
        parse_library(text, path="lib.yaml")
    assert str(info.value) == message
