"""The bag's topics named from the scenario: every one the launch's regex would have recorded, none lost."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from auv_bt_exec.mission_topics import MISSION_TOPIC, main, mission_topics
from bt_synth.scenario import load_scenario, resolve_scenario

LAUNCH = Path(__file__).resolve().parents[2] / "launch" / "mission.launch"


def test_the_launch_regex_is_the_one_the_module_mirrors():
    text = LAUNCH.read_text()
    found = re.search(r"-e '([^']+)'", text)
    assert found is not None, "mission.launch has no recorder regex"
    assert found.group(1) == MISSION_TOPIC.pattern


@pytest.mark.parametrize("name", ["coop_search_random", "adversarial"])
def test_every_vehicle_and_team_of_the_scenario_has_its_topics_named_and_the_regex_agrees(name):
    scenario = load_scenario(resolve_scenario(name))
    topics = mission_topics(scenario)
    assert len(topics) == len(set(topics))
    assert all(MISSION_TOPIC.fullmatch(t) for t in topics)
    for vehicle in scenario.world.vehicles:
        assert {f"/{vehicle.name}/bt/status", f"/{vehicle.name}/cmd", f"/{vehicle.name}/odom"} <= set(topics)
    for team in {v.team for v in scenario.world.vehicles}:
        assert f"/fleet/coverage/{team}" in topics


def test_the_command_prints_the_list_and_names_a_bad_scenario(capsys, tmp_path):
    assert main(["coop_search"]) == 0
    assert "/red_0/bt/status" in capsys.readouterr().out.split()
    bad = tmp_path / "broken.yaml"
    bad.write_text("world: [\n")
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert "broken.yaml" in err and "Traceback" not in err
