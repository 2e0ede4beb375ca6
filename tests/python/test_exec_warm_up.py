"""The executive's warm-up: a tree's first ticks taken on a scratch copy before the mission starts.

What it must do: load, in this process, the compiled kernels the tree's
first tick needs (so the mission's first tick loads none), and leave
everything the mission uses untouched (the running tree, the real
FleetView, the strike service).
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_bt_exec.executive import TeamExecutive
from auv_bt_exec.snapshot_from_topics import FleetView, OdomReading
from auv_bt_exec.warm_up import warm_up
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario, resolve_scenario

TOP = Path(__file__).resolve().parents[2]

# A fresh process: warm a PartitionSearch tree up, then tick it for real on its own view; print how many
# compiled-kernel signatures each step loaded.
_FRESH_PROCESS = r"""
import json, sys
from bt_synth import compiled
from auv_bt_exec.executive import TeamExecutive
from auv_bt_exec.snapshot_from_topics import FleetView, OdomReading, StatusReading
from auv_bt_exec.warm_up import warm_up
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario, resolve_scenario

def loaded():
    return sum(len(k.signatures) for k in compiled._COMPILED.values())

scenario = load_scenario(resolve_scenario("coop_search_random"))
library = load_library(scenario.mission.library)
team = scenario.mission.team
tree = read_tree_file(scenario.mission.manual_tree, library.catalogue)
before = loaded()
warm_up(scenario=scenario, catalogue=library.catalogue, team=team, tree=tree, period=scenario.mission.control_period)
warmed = loaded()
view = FleetView(scenario, team)
executive = TeamExecutive(scenario=scenario, catalogue=library.catalogue, team=team, tree=tree, view=view)
for v in scenario.vehicles:
    view.update_odom(v.name, 0.0, OdomReading(x=v.start[0], y=v.start[1], yaw=v.start[2], speed=0.0, depth=0.0))
    view.update_status(v.name, StatusReading(alive=True, survival=v.survival, capacity=v.capacity, energy=1.0))
executive.tick(0.0)
print(json.dumps({"before": before, "warmed": warmed, "after_first_tick": loaded()}))
"""


@pytest.fixture(scope="module")
def adversarial():
    scenario = load_scenario(resolve_scenario("adversarial"))
    library = load_library(scenario.mission.library)
    return scenario, library


def test_mission_first_tick_loads_no_kernel_after_warm_up():
    out = subprocess.run([sys.executable, "-c", _FRESH_PROCESS], capture_output=True, text=True, timeout=300,
                         cwd=TOP, check=True)
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    assert counts["before"] == 0
    assert counts["warmed"] > 0, "the warm-up ticked no compiled kernel of a PartitionSearch tree"
    assert counts["after_first_tick"] == counts["warmed"]


def test_warm_up_leaves_the_running_tree_and_its_view_untouched(adversarial):
    scenario, library = adversarial
    team = scenario.mission.team
    tree = read_tree_file(scenario.mission.manual_tree, library.catalogue)
    strikes = []
    view = FleetView(scenario, team)
    running = TeamExecutive(scenario=scenario, catalogue=library.catalogue, team=team, tree=tree, view=view,
                            strike_service=lambda shooter, target: strikes.append((shooter, target)) or 0)
    vehicle = scenario.vehicles[0]
    view.update_odom(vehicle.name, 3.0, OdomReading(x=1.0, y=2.0, yaw=0.5, speed=1.0, depth=4.0))
    running.tick(3.0)
    statuses, ticks, x = running.instance.status().copy(), running.tick_count, view.x.copy()
    odom_time, alive = view.odom_time.copy(), view.alive.copy()

    took = warm_up(scenario=scenario, catalogue=library.catalogue, team=team, tree=tree, period=1.0, ticks=3)

    assert took > 0
    assert strikes == []
    assert running.tick_count == ticks
    np.testing.assert_array_equal(running.instance.status(), statuses)
    np.testing.assert_array_equal(view.x, x)
    np.testing.assert_array_equal(view.odom_time, odom_time)
    np.testing.assert_array_equal(view.alive, alive)

