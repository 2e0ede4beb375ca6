"""bt_synth.reconstruction: who is lost, the mission that is left, and the re-plan on it."""

from __future__ import annotations

import json
import math

import pytest
import yaml

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.library import load_library
from bt_synth.reconstruction import MissionWatch, Pose, derived_scenario, reconstruct
from bt_synth.scenario import load_scenario, resolve_scenario

WORLD = paths.PACKAGE_ROOT / "test" / "synth_reconstruct_world.yaml"


def test_watch_reports_each_disabled_or_silent_vehicle_once():
    watch = MissionWatch(["red_0", "red_1", "red_2"], lost_timeout=2.0)
    for name in ("red_0", "red_1", "red_2"):
        watch.status(name, True, 0.0)
    assert watch.changes(1.0) == {}
    watch.status("red_1", False, 1.5)
    watch.status("red_0", True, 1.5)
    watch.disabled("blue_0")                        # not of the team: ignored
    assert watch.changes(1.6) == {"red_1": "disabled"}
    assert watch.changes(1.7) == {}
    watch.status("red_0", True, 3.0)
    assert watch.changes(4.1) == {"red_2": "silent"}      # last heard at 0.0
    watch.status("red_1", True, 5.0)                # a lost vehicle stays lost
    assert watch.survivors == ("red_0",)


def test_the_mission_left_has_the_survivors_where_they_are_and_the_time_left(tmp_path):
    scenario = load_scenario(WORLD)
    survivors = {"red_2": Pose(480.0, 90.0, 0.5, 9.0), "red_1": Pose(310.0, 70.0, 1.0, 1.2)}
    text, renamed, horizon = derived_scenario(scenario, "red", survivors, elapsed=100.0)
    assert renamed == {"red_1": "red_0", "red_2": "red_1"}
    assert horizon == scenario.time_budget - 100.0
    data = yaml.safe_load(text)
    starts = [v["start"] for v in data["teams"]["red"]["vehicles"]]
    assert starts == [[310.0, 70.0, 1.0], [480.0, 90.0, 0.5]]
    speeds = [v["speed"] for v in data["teams"]["red"]["vehicles"]]
    assert speeds == [1.2, scenario.vehicle("red_2").max_speed]      # clamped to the vehicle's limit
    path = tmp_path / "elsewhere.yaml"                  # absolute paths: loads from any directory
    path.write_text(text)
    derived = load_scenario(path)
    assert [v.name for v in derived.team_vehicles("red")] == ["red_0", "red_1"]
    assert derived.mission.manual_tree == scenario.mission.manual_tree
    assert derived.time_budget == horizon
    assert derived_scenario(scenario, "red", survivors, elapsed=290.0, min_horizon=30.0)[2] == 30.0


def test_the_mission_left_refuses_strangers_and_an_empty_team():
    scenario = load_scenario(WORLD)
    with pytest.raises(InputError, match="blue_0"):
        derived_scenario(scenario, "red", {"blue_0": Pose(1, 1, 0, 0)}, elapsed=0.0)
    with pytest.raises(InputError, match="no vehicle"):
        derived_scenario(scenario, "red", {}, elapsed=0.0)


def test_a_replan_keeps_the_running_tree_unless_the_redesign_beats_it(tmp_path):
    scenario = load_scenario(resolve_scenario(str(WORLD)))
    catalogue = load_library(scenario.mission.library).catalogue
    survivors = {"red_1": Pose(300.0, 60.0, 1.57, 1.5), "red_2": Pose(500.0, 60.0, 1.57, 1.5)}
    kwargs = dict(lost=["red_0"], elapsed=10.0, budget=3, runs=1, seed=0, horizon=30.0)
    unsafe = read_tree_file(paths.TREES_DIR / "target_patrol.xml", catalogue)
    first = reconstruct(scenario, "red", survivors, out_dir=tmp_path / "a", running_tree=unsafe, **kwargs)
    assert first.running_f == -math.inf and first.chosen == "redesign"
    again = reconstruct(scenario, "red", survivors, out_dir=tmp_path / "b", running_tree=unsafe, **kwargs)
    assert again.xml == first.xml                           # seeded: the same loss gives the same tree
    good = read_tree_text(first.xml, catalogue)
    kept = reconstruct(scenario, "red", survivors, out_dir=tmp_path / "c", running_tree=good, **kwargs)
    assert kept.chosen == "running" and kept.running_f == first.redesign_f
    assert read_tree_text(kept.xml, catalogue).canonical() == good.canonical()
    saved = json.loads((tmp_path / "c" / "reconstruction.json").read_text())
    assert saved["lost"] == ["red_0"] and saved["chosen"] == "running" and "xml" not in saved
