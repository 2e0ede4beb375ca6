"""Vehicles of one team on different trees (roles): `TeamTrees`, one engine instance per distinct tree.

On the batch world (one run) standing in for the topics, as in
test_exec_executive: hunting_roles' patrol vehicles run the patrol tree and
the trap vehicle a tree of its own; each vehicle must get its own tree's
commands only, a group ticks its tree once for all its vehicles, and
sending a vehicle another tree moves it between groups.
"""


import numpy as np
from test_exec_executive import apply_both, feed

from auv_bt_exec.executive import TeamExecutive, TeamTrees
from auv_bt_exec.snapshot_from_topics import FleetView
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario, resolve_scenario, world_module

SCENARIO = load_scenario(resolve_scenario("hunting_roles"))
CATALOGUE = load_library(SCENARIO.mission.library).catalogue
PATROL = read_tree_file(SCENARIO.mission.roles["patrol"].manual_tree, CATALOGUE)
HOLD = read_tree_text('<root BTCPP_format="4"><BehaviorTree ID="MainTree"><Hold/></BehaviorTree></root>', CATALOGUE)


def closed_loop(trees: TeamTrees, red_view, ticks: int, start: int = 0):
    blue_view = FleetView(SCENARIO, "blue", odom_timeout=0.5)
    blue = TeamExecutive(scenario=SCENARIO, catalogue=CATALOGUE, team="blue", view=blue_view,
                         tree=read_tree_file(SCENARIO.mission.opponent_trees["blue"], CATALOGUE))
    batch = world_module().Batch(str(SCENARIO.path), [5], dt=0.05)
    positions = []
    for k in range(start, start + ticks):
        feed(red_view, batch, float(k))
        feed(blue_view, batch, float(k))
        outs = trees.tick(float(k))
        for n in range(len(red_view.names)):          # every vehicle is commanded by its own group only
            owners = [ex for ex, out in outs if ex.members[n]]
            assert len(owners) == 1
            assert all(out.commands[n] is None and not out.ticked[n] for ex, out in outs if not ex.members[n])
        apply_both(batch, *[(out, red_view.member_index) for _, out in outs],
                   (blue.tick(float(k)), blue_view.member_index))
        batch.step(20)
        positions.append(np.stack([batch.states()["x"][0], batch.states()["y"][0]]))
    return positions


def test_each_role_runs_its_own_tree_in_one_instance_per_tree():
    red_view = FleetView(SCENARIO, "red", odom_timeout=0.5)
    trees = TeamTrees(scenario=SCENARIO, catalogue=CATALOGUE, team="red", view=red_view)
    assert trees.assign(["red_0", "red_1"], PATROL) and trees.assign(["red_2"], HOLD)
    assert not trees.assign(["red_1"], PATROL)            # the same tree again: nothing to do
    assert len(trees.groups) == 2
    assert trees.executive_of("red_0") is trees.executive_of("red_1") is not trees.executive_of("red_2")
    positions = closed_loop(trees, red_view, 40)
    moved = np.hypot(*(positions[-1] - positions[-11]))   # the last 10 s
    columns = {name: int(red_view.member_index[k]) for k, name in enumerate(red_view.names)}
    assert moved[columns["red_2"]] < 0.5                  # the trap's tree holds it
    assert min(moved[columns["red_0"]], moved[columns["red_1"]]) > 10.0   # the patrol's tree searches


def test_a_tree_sent_to_a_vehicle_moves_it_and_an_empty_group_is_dropped():
    red_view = FleetView(SCENARIO, "red", odom_timeout=0.5)
    trees = TeamTrees(scenario=SCENARIO, catalogue=CATALOGUE, team="red", view=red_view)
    trees.assign(red_view.names, HOLD)
    assert len(trees.groups) == 1 and trees.executive_of("red_2").members.all()
    closed_loop(trees, red_view, 3)
    hold = trees.executive_of("red_0")
    trees.assign(["red_0"], PATROL)
    assert len(trees.groups) == 2 and trees.executive_of("red_1") is hold
    assert hold.members.tolist() == [False, True, True]
    trees.assign(["red_1", "red_2"], PATROL)
    assert len(trees.groups) == 1 and trees.executive_of("red_2").tree.canonical() == PATROL.canonical()
    assert trees.executive_of("red_0").members.all()
    closed_loop(trees, red_view, 3, start=3)
