"""Scenario files on the Python side: the world through the C++ parser, the mission strictly.

Every problem names the file, the line and the field; the shipped mission
scenarios load and validate; a world-only scenario loads without a mission.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.scenario import load_scenario, resolve_scenario
from bt_synth.validate import validate_path

MISSIONS = ("coop_search", "adversarial", "tracking", "hunting")
SHIPPED = [paths.SCENARIOS_DIR / f"{name}.yaml" for name in MISSIONS]
COOP = paths.SCENARIOS_DIR / "coop_search.yaml"


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    """A copy of coop_search.yaml with one text replacement (tree paths made absolute)."""
    text = COOP.read_text()
    assert old in text, old
    text = text.replace(old, new)
    for name in ("coop_search_manual.xml", "moored_threat.xml"):
        text = text.replace(f" {name}", f" {paths.TREES_DIR / name}")
    target = tmp_path / "variant.yaml"
    target.write_text(text)
    return target


def _line_of(path: Path, needle: str) -> int:
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if needle in line:
            return number
    raise AssertionError(f"{needle!r} not in {path}")


@pytest.mark.parametrize("path", SHIPPED, ids=MISSIONS)
def test_shipped_mission_scenarios_load_with_their_trees(path):
    scenario = load_scenario(path)
    mission = scenario.require_mission()
    assert mission.team in scenario.teams
    assert mission.manual_tree.is_file()
    assert set(mission.opponent_trees) == set(scenario.teams) - {mission.team}
    assert all(tree.is_file() for tree in mission.opponent_trees.values())
    steps = mission.control_period / mission.physics_dt
    assert abs(steps - round(steps)) < 1e-9
    assert validate_path(path, library_path=None) == "scenario"


def test_coop_search_world_fields_come_from_the_cpp_parser():
    scenario = load_scenario(COOP)
    assert scenario.area.width == 1200.0 and scenario.area.height == 600.0
    assert [v.name for v in scenario.team_vehicles("red")] == [f"red_{k}" for k in range(6)]
    assert scenario.sensors.sonar_range == 150.0 and scenario.sensors.swath_half_width == 50.0
    assert scenario.world.sensors.classification_dwell == 5.0   # a default-filled C++ field
    assert scenario.vehicle("red_1").index == 1 and scenario.vehicle("red_1").start[:2] == (250.0, 30.0)
    assert scenario.mission.metric == "search" and scenario.mission.overlap_penalty == 0.5


def test_world_only_scenario_loads_without_a_mission_and_refuses_evaluation():
    scenario = load_scenario(paths.SCENARIOS_DIR / "test_six.yaml")
    assert scenario.mission is None
    with pytest.raises(InputError, match="no mission: section"):
        scenario.require_mission()


def test_unknown_mission_field_is_named_with_its_line(tmp_path):
    path = _variant(tmp_path, "  overlap_penalty: 0.5", "  overlap_penalty: 0.5\n  overlap_weight: 2.0")
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert err.value.path == str(path)
    assert err.value.line == _line_of(path, "overlap_weight")
    assert "mission.overlap_weight: unknown field" in str(err.value)


def test_missing_required_mission_field_points_at_the_mission_section(tmp_path):
    path = _variant(tmp_path, "  weights: {task: 1.0, time: 0.1}\n", "")
    with pytest.raises(InputError, match=r"mission.weights: missing required field") as err:
        load_scenario(path)
    assert err.value.line == _line_of(path, "metric: search")


def test_metric_specific_field_is_required_and_foreign_ones_refused(tmp_path):
    with pytest.raises(InputError, match="mission.overlap_penalty: required for metric 'search'"):
        load_scenario(_variant(tmp_path, "  overlap_penalty: 0.5\n", ""))
    with pytest.raises(InputError, match="mission.target: has no meaning for metric 'search'"):
        load_scenario(_variant(tmp_path, "  overlap_penalty: 0.5", "  overlap_penalty: 0.5\n  target: blue_0"))


def test_negative_weight_and_unknown_metric_are_rejected(tmp_path):
    with pytest.raises(InputError, match=r"mission.weights.time: must be >= 0"):
        load_scenario(_variant(tmp_path, "time: 0.1}", "time: -0.1}"))
    with pytest.raises(InputError, match="'patrol' is not one of search, adversarial, tracking, hunting"):
        load_scenario(_variant(tmp_path, "metric: search", "metric: patrol"))


def test_every_other_team_needs_a_tree(tmp_path):
    path = _variant(tmp_path, "  opponent_trees: {blue: moored_threat.xml}\n", "")
    with pytest.raises(InputError, match="every other team needs a tree; missing: blue"):
        load_scenario(path)


def test_missing_tree_file_is_named(tmp_path):
    with pytest.raises(InputError, match="mission.manual_tree: no such file"):
        load_scenario(_variant(tmp_path, "manual_tree: coop_search_manual.xml", "manual_tree: nowhere.xml"))


def test_control_period_must_be_a_whole_number_of_physics_steps(tmp_path):
    path = _variant(tmp_path, "control_period: 1.0", "control_period: 1.03")
    with pytest.raises(InputError, match="not a whole multiple of the rollout physics step") as err:
        load_scenario(path)
    assert err.value.line == _line_of(path, "control_period")


def test_world_error_from_cpp_gets_the_line_of_its_field(tmp_path):
    path = _variant(tmp_path, "{start: [250.0, 30.0, 1.5707963]", "{start: [250.0, -30.0, 1.5707963]")
    with pytest.raises(InputError, match=r"teams.red.vehicles\[1\].start: start position is outside") as err:
        load_scenario(path)
    assert err.value.path == str(path)
    assert err.value.line == _line_of(path, "[250.0, -30.0")


def test_yaml_syntax_error_has_a_line(tmp_path):
    path = _variant(tmp_path, "runs: 16", "runs: [16")
    with pytest.raises(InputError, match="YAML syntax error") as err:
        load_scenario(path)
    assert err.value.line is not None


def test_scenario_names_resolve_to_shipped_files():
    assert resolve_scenario("coop_search") == COOP
    with pytest.raises(InputError, match="no scenario named 'nowhere'"):
        resolve_scenario("nowhere")


def test_a_scenario_name_means_the_shipped_file_even_beside_a_folder_of_that_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "coop_search").mkdir()
    (tmp_path / "runs").mkdir()
    assert resolve_scenario("coop_search") == COOP
    with pytest.raises(InputError, match="is a directory, not a scenario file"):
        resolve_scenario("./runs")


def test_cli_validate_accepts_the_shipped_scenarios_and_reports_a_bad_one(tmp_path):
    bad = _variant(tmp_path, "metric: search", "metric: patrol")
    good = subprocess.run([sys.executable, "-m", "bt_synth.cli", "validate", *map(str, SHIPPED)],
                          capture_output=True, text=True)
    assert good.returncode == 0, good.stderr
    assert good.stdout.count("valid scenario") == len(SHIPPED)
    failed = subprocess.run([sys.executable, "-m", "bt_synth.cli", "validate", str(bad)],
                            capture_output=True, text=True)
    assert failed.returncode == 1
    assert failed.stderr.startswith(f"{bad}:{_line_of(bad, 'metric: patrol')}: mission.metric:")
    assert "Traceback" not in failed.stderr
