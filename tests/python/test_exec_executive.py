"""The executive's ROS-free core: FleetView snapshots, TeamExecutive ticks, stale-odometry faults.

The fleet topics are stood in for by the C++ batch world (one run): every
tick its states, contacts and coverage are copied into a FleetView as the
rospy node copies messages, and the executive's commands are sent back.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from auv_bt_exec.executive import STRIKE_UNAVAILABLE, TeamExecutive
from auv_bt_exec.snapshot_from_topics import (
    ContactReading,
    FleetView,
    OdomReading,
    StatusReading,
    yaw_from_quaternion,
)
from bt_synth import paths
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario, resolve_scenario, world_module

TOP = Path(__file__).resolve().parents[2]

RUNNING, SUCCESS, FAILURE = 1, 2, 3


@pytest.fixture(scope="module")
def coop():
    scenario = load_scenario(resolve_scenario("coop_search"))
    library = load_library(scenario.mission.library)
    return scenario, library


def make_executive(coop, tree=None, team="red", timeout=0.5):
    scenario, library = coop
    tree = tree or read_tree_file(scenario.mission.manual_tree, library.catalogue)
    view = FleetView(scenario, team, odom_timeout=timeout)
    return TeamExecutive(scenario=scenario, catalogue=library.catalogue, team=team, tree=tree, view=view), view


def feed(view, batch, now, *, skip=()):
    """Copy one batch world's state into the view as the topics would deliver it."""
    st, ct = batch.states(), batch.contacts()
    for i, name in enumerate(batch.names):
        if name in skip:
            continue
        view.update_odom(name, now, OdomReading(x=st["x"][0, i], y=st["y"][0, i], yaw=st["yaw"][0, i],
                                                speed=st["u"][0, i], depth=st["depth"][0, i]))
        view.update_status(name, StatusReading(alive=bool(st["alive"][0, i]), survival=st["survival"][0, i],
                                               capacity=int(st["capacity"][0, i]), energy=st["energy"][0, i]))
        contacts = []
        for c in range(int(ct["count"][0, i])):
            v, o = int(ct["vehicle"][0, i, c]), int(ct["obstacle"][0, i, c])
            contacts.append(ContactReading(name=batch.names[v] if v >= 0 else f"obstacle_{o}",
                                           kind=int(ct["kind"][0, i, c]), range=ct["range"][0, i, c],
                                           bearing=ct["bearing"][0, i, c], x=ct["x"][0, i, c],
                                           y=ct["y"][0, i, c], radius=ct["radius"][0, i, c]))
        view.update_contacts(name, contacts)
    grid = np.asarray(batch.coverage())[0, 0]
    view.update_coverage(now, width=grid.shape[1], height=grid.shape[0], data=np.minimum(grid, 100).ravel())


def apply_both(batch, *ticks):
    """Send the commands of one or more team ticks (tick, world columns) to the batch world."""
    speed = np.full(batch.num_vehicles, np.nan)
    heading, depth = speed.copy(), speed.copy()
    for out, columns in ticks:
        for k, command in zip(columns, out.commands):
            if command is not None:
                speed[k], heading[k], depth[k] = command.speed, command.heading, command.depth
    batch.set_commands(speed, heading, depth)


def apply(batch, out, columns):
    apply_both(batch, (out, columns))


def test_yaw_from_quaternion_is_the_enu_yaw():
    for yaw in (0.0, 0.5, -2.0, math.pi - 1e-9):
        assert yaw_from_quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)


def test_fleet_view_names_contacts_by_scenario_index_and_marks_unheard_vehicles_dead(coop):
    scenario, _ = coop
    view = FleetView(scenario, "red")
    assert view.identify("blue_1") == (scenario.vehicle("blue_1").index, -1)
    assert view.identify("obstacle_2") == (-1, 2)
    assert view.identify("obstacle_99") == (-1, -1)
    assert view.identify("whale") == (-1, -1)
    view.update_contacts("red_0", [ContactReading("blue_0", 3, 80.0, 0.3, 10.0, 20.0, 0.0),
                                   ContactReading("obstacle_1", 1, 90.0, 1.0, 30.0, 40.0, 25.0)])
    snap = view.snapshot(0.0)
    assert snap.contact_count[0, 0] == 2
    assert snap.contact_vehicle[0, 0, :2].tolist() == [scenario.vehicle("blue_0").index, -1]
    assert snap.contact_obstacle[0, 0, :2].tolist() == [-1, 1]
    assert not snap.alive.any()                      # nobody has sent odometry yet
    assert np.isfinite(snap.x).all()
    view.update_odom("red_2", 1.0, OdomReading(5.0, 6.0, 0.1, 1.5, 0.0))
    assert view.snapshot(1.0).alive[0].tolist() == [v.name == "red_2" for v in scenario.vehicles]
    with pytest.raises(KeyError):
        view.update_odom("green_0", 1.0, OdomReading(0, 0, 0, 0, 0))
    with pytest.raises(ValueError):
        view.update_coverage(0.0, width=3, height=2, data=[0] * 5)


def test_stale_is_more_than_the_timeout_without_odometry(coop):
    scenario, _ = coop
    view = FleetView(scenario, "red", odom_timeout=0.5)
    assert view.stale(0.0).all()                     # never heard
    for v in scenario.team_vehicles("red"):
        view.update_odom(v.name, 10.0, OdomReading(0, 0, 0, 0, 0))
    assert not view.stale(10.5).any()
    assert view.stale(10.51).all()


def test_search_tree_covers_area_in_closed_loop_and_every_root_runs(coop):
    scenario, _ = coop
    aw = world_module()
    red, red_view = make_executive(coop)
    blue, blue_view = make_executive(coop, tree=read_tree_file(scenario.mission.opponent_trees["blue"],
                                                               coop[1].catalogue), team="blue")
    batch = aw.Batch(str(scenario.path), [3], dt=0.05)
    red_cols = red_view.member_index
    blue_cols = blue_view.member_index
    start = batch.states()
    for k in range(60):
        feed(red_view, batch, float(k))
        feed(blue_view, batch, float(k))
        r = red.tick(float(k))
        b = blue.tick(float(k))
        assert r.tick == k and r.statuses.shape == (red.compiled.size, 6)
        assert r.ticked.all() and not r.stale.any()
        apply_both(batch, (r, red_cols), (b, blue_cols))
        for cmd in r.commands:
            assert cmd is None or all(math.isfinite(v) for v in (cmd.speed, cmd.heading, cmd.depth))
        batch.step(20)
    cov = np.asarray(batch.coverage_fractions()[0])[0, 0]
    moved = np.hypot(batch.states()["x"][0, red_cols] - start["x"][0, red_cols],
                     batch.states()["y"][0, red_cols] - start["y"][0, red_cols])
    assert cov > 0.05, cov
    assert (moved > 30.0).all(), moved
    assert (r.statuses[0] == RUNNING).all()          # the search's root keeps running
    assert red.uids.tolist() == list(range(1, red.compiled.size + 1))


def test_vehicle_with_stale_odometry_is_stopped_not_ticked_and_resumes(coop):
    scenario, _ = coop
    aw = world_module()
    red, view = make_executive(coop)
    batch = aw.Batch(str(scenario.path), [5], dt=0.05)
    cols = view.member_index
    for k in range(10):
        feed(view, batch, float(k))
        out = red.tick(float(k))
        apply(batch, out, cols)
        batch.step(20)
    before = out.statuses[:, 0].copy()
    assert out.commands[0] is not None and out.commands[0].speed > 0
    # red_0's odometry stops arriving; the others keep coming.
    for k in range(10, 14):
        feed(view, batch, float(k), skip=("red_0",))
        out = red.tick(float(k))
        assert out.stale.tolist() == [True] + [False] * 5
        assert not out.ticked[0] and out.ticked[1:].all()
        assert out.commands[0].speed == 0.0
        assert math.isfinite(out.commands[0].heading) and math.isfinite(out.commands[0].depth)
        assert out.statuses[:, 0].tolist() == before.tolist()    # its tree is frozen, not halted
        assert out.root_status[0] == 0
        apply(batch, out, cols)
        batch.step(20)
    feed(view, batch, 14.0)
    out = red.tick(14.0)
    assert out.ticked.all() and not out.stale.any()
    assert out.commands[0] is not None and out.commands[0].speed > 0


def test_a_new_tree_replaces_the_running_one_for_the_whole_team(coop):
    scenario, library = coop
    red, view = make_executive(coop)
    for v in scenario.team_vehicles("red"):
        view.update_odom(v.name, 0.0, OdomReading(v.start[0], v.start[1], v.start[2], 0.0, 0.0))
        view.update_status(v.name, StatusReading(True, 1.0, v.capacity, 1.0))
    assert red.tick(0.0).statuses[0].tolist() == [RUNNING] * 6
    hold = read_tree_text('<root BTCPP_format="4"><BehaviorTree ID="Stop"><Hold/></BehaviorTree></root>',
                          library.catalogue)
    red.load_tree(hold)
    assert red.compiled.size == 1 and red.tree_version == 2
    out = red.tick(1.0)
    assert out.commands[0].speed == 0.0
    assert out.statuses.shape == (1, 6)


def test_strike_requests_are_answered_unavailable_without_a_strike_service(coop):
    red, _ = make_executive(coop)
    codes = red.observation.effectors.strike(np.array([0, 2]), np.array([6, 7]))
    assert codes.tolist() == [STRIKE_UNAVAILABLE] * 2
    assert red.strike_requests == 2


def test_tree_completing_every_tick_reports_what_its_nodes_returned_not_the_idle_reset(coop):
    scenario, library = coop
    aw = world_module()
    blue, view = make_executive(coop, tree=read_tree_file(scenario.mission.opponent_trees["blue"],
                                                          library.catalogue), team="blue")
    batch = aw.Batch(str(scenario.path), [3], dt=0.05)
    # MooredThreat: ReactiveFallback(Sequence(TargetDetected, IsEnemy, CapacityLeft, InStrikeRange,
    # Strike), Hold). No intruder: TargetDetected fails, Hold succeeds, the root succeeds.
    for k in range(5):
        feed(view, batch, float(k))
        out = blue.tick(float(k))
        assert (out.statuses == 0).all()                 # BT.CPP reset the completed tree to IDLE
        assert out.root_status.tolist() == [SUCCESS, SUCCESS]
        for v in range(2):
            assert out.tick_statuses[:, v].tolist() == [SUCCESS, FAILURE, FAILURE, 0, 0, 0, 0, SUCCESS]
        batch.step(20)


def test_designed_tree_root_never_shows_idle_in_closed_loop(coop):
    scenario, library = coop
    aw = world_module()
    # Like a designed tree: a branch that completes (Hold at top speed), otherwise Accelerate.
    tree = read_tree_text('<root BTCPP_format="4"><BehaviorTree ID="Designed"><ReactiveFallback>'
                          '<ReactiveSequence><Inverter><BelowMaxVelocity/></Inverter><Hold/></ReactiveSequence>'
                          '<Accelerate/></ReactiveFallback></BehaviorTree></root>', library.catalogue)
    red, view = make_executive(coop, tree=tree)
    batch = aw.Batch(str(scenario.path), [1], dt=0.05)
    roots = []
    for k in range(40):
        feed(view, batch, float(k))
        out = red.tick(float(k))
        assert (out.tick_statuses[0] == out.root_status).all()
        roots.append(out.tick_statuses[0].copy())
        apply(batch, out, view.member_index)
        batch.step(20)
    roots = np.array(roots)
    assert (roots != 0).all()
    assert (roots == SUCCESS).any()                      # at top speed the Hold branch completes the tree


def test_vehicle_not_ticked_repeats_the_statuses_of_its_last_tick(coop):
    scenario, library = coop
    hold = read_tree_text('<root BTCPP_format="4"><BehaviorTree ID="Stop"><ReactiveFallback>'
                          '<Inverter><Hold/></Inverter><Hold/></ReactiveFallback></BehaviorTree></root>',
                          library.catalogue)
    red, view = make_executive(coop, tree=hold)
    for v in scenario.team_vehicles("red"):
        view.update_odom(v.name, 0.0, OdomReading(v.start[0], v.start[1], v.start[2], 0.0, 0.0))
        view.update_status(v.name, StatusReading(True, 1.0, v.capacity, 1.0))
    first = red.tick(0.0)
    assert first.tick_statuses[:, 0].tolist() == [SUCCESS, FAILURE, SUCCESS, SUCCESS]
    later = red.tick(5.0)                                # nobody's odometry is fresh any more
    assert not later.ticked.any()
    assert (later.tick_statuses == first.tick_statuses).all()
    assert (later.root_status == 0).all()


def test_strike_requests_go_to_the_strike_service_by_vehicle_name_and_return_its_codes():
    scenario = load_scenario(TOP / "catkin_ws/src/auv_bt_exec/test/exec_strike_world.yaml")
    library = load_library(paths.DEFAULT_LIBRARY)
    aw = world_module()
    batch = aw.Batch(str(scenario.path), [1], dt=0.05)
    index = {name: k for k, name in enumerate(batch.names)}
    calls = []

    def service(shooter, target):                        # what fleet_sim's /fleet/strike does
        calls.append((shooter, target))
        grid = np.full((1, batch.num_vehicles), -1, dtype=np.int64)
        grid[0, index[shooter]] = index[target]
        return int(np.asarray(batch.strike(grid))[0, index[shooter]])

    tree = read_tree_file(TOP / "catkin_ws/src/bt_synth_py/trees/moored_threat.xml", library.catalogue)
    red = TeamExecutive(scenario=scenario, catalogue=library.catalogue, team="red", tree=tree,
                        view=FleetView(scenario, "red"), strike_service=service)
    blue_0, blue_1 = scenario.vehicle("blue_0").index, scenario.vehicle("blue_1").index
    codes = red.observation.effectors.strike(np.array([0, 0]), np.array([blue_1, blue_0]))
    assert calls == [("red_0", "blue_1"), ("red_0", "blue_0")]
    assert codes.tolist() == [-4, 1]                      # out of range (300 m), then a hit (20 m)
    assert batch.states()["survival"][0, blue_0] == pytest.approx(0.5)
    assert red.strike_requests == 2 and red.strike_results == {-4: 1, 1: 1}
