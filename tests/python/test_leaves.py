"""The default library's leaves on constructed observations (no simulator).

Each test builds a small batch of agents in different situations, ticks one
leaf through the engine (the same registry the rollouts and the executive
use) and checks every agent's status and set-points. Agents of one batch are
independent, so one batch can hold the "yes", the "no" and the edge case.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.engine import FAILURE, RUNNING, SUCCESS, compile_tree
from bt_synth.leaves import default_registry, finish_commands, missing_leaves
from bt_synth.library import load_library
from bt_synth.observation import (
    ENEMY,
    FRIEND,
    MAX_TURN_COMMAND,
    OBSTACLE,
    UNKNOWN,
    Observation,
    StrikeChannel,
    TeamLayout,
    WorldSnapshot,
    wrap_angle,
)
from bt_synth.tree import BehaviorTree, Node

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
K = 8


def layout(team_size: int, runs: int = 1, *, others: int = 0, obstacles: int = 0,
           area=(0.0, 1000.0, 0.0, 1000.0), homes=None) -> TeamLayout:
    """A team of `team_size` vehicles (indices 0..) followed by `others` vehicles of another team."""
    homes = homes or [(100.0 * (k + 1), 50.0) for k in range(team_size)]
    kinds = [FRIEND] * team_size + [ENEMY] * others + [OBSTACLE] * obstacles
    return TeamLayout(team="red", n_runs=runs, vehicle_indices=np.arange(team_size), n_vehicles=team_size + others,
                      n_obstacles=obstacles, home_x=np.array([h[0] for h in homes]),
                      home_y=np.array([h[1] for h in homes]), max_speed=np.full(team_size, 2.5),
                      x_min=area[0], x_max=area[1], y_min=area[2], y_max=area[3], sonar_range=150.0,
                      strike_range=30.0, comms_range=500.0, swath_half_width=50.0, cell_size=10.0,
                      target_kinds=np.array(kinds, dtype=np.uint8))


def snapshot(states, contacts=None, *, time=0.0, runs=1, coverage=None, coverage_fraction=None) -> WorldSnapshot:
    """states: per vehicle (x, y, yaw, speed[, alive, capacity, energy]); contacts: {vehicle: [contact]}.

    A contact is (kind, x, y, radius, vehicle, obstacle); range and bearing are
    computed from the observer's position (to the edge for an obstacle).
    """
    contacts = contacts or {}
    V = len(states)
    arrays = {name: np.zeros((runs, V)) for name in ("x", "y", "yaw", "speed", "depth", "survival", "energy")}
    alive = np.ones((runs, V), dtype=bool)
    capacity = np.zeros((runs, V), dtype=np.int32)
    count = np.zeros((runs, V), dtype=np.int32)
    c = {name: np.zeros((runs, V, K)) for name in ("range", "bearing", "x", "y", "radius")}
    kind = np.zeros((runs, V, K), dtype=np.uint8)
    vehicle = np.full((runs, V, K), -1, dtype=np.int32)
    obstacle = np.full((runs, V, K), -1, dtype=np.int32)
    for s in range(runs):
        for v, st in enumerate(states):
            x, y, yaw, speed = st[:4]
            arrays["x"][s, v], arrays["y"][s, v], arrays["yaw"][s, v], arrays["speed"][s, v] = x, y, yaw, speed
            alive[s, v] = st[4] if len(st) > 4 else True
            capacity[s, v] = st[5] if len(st) > 5 else 2
            arrays["energy"][s, v] = st[6] if len(st) > 6 else 1.0
            arrays["survival"][s, v] = 1.0
            held = sorted(contacts.get(v, []), key=lambda ct: math.hypot(ct[1] - x, ct[2] - y) - ct[3])
            count[s, v] = len(held)
            for k, (kd, cx, cy, radius, veh, obst) in enumerate(held):
                c["range"][s, v, k] = max(0.0, math.hypot(cx - x, cy - y) - radius)
                c["bearing"][s, v, k] = math.atan2(cy - y, cx - x)
                c["x"][s, v, k], c["y"][s, v, k], c["radius"][s, v, k] = cx, cy, radius
                kind[s, v, k], vehicle[s, v, k], obstacle[s, v, k] = kd, veh, obst
    return WorldSnapshot(time=time, x=arrays["x"], y=arrays["y"], yaw=arrays["yaw"], speed=arrays["speed"],
                         depth=arrays["depth"], alive=alive, survival=arrays["survival"], capacity=capacity,
                         energy=arrays["energy"], contact_count=count, contact_kind=kind,
                         contact_range=c["range"], contact_bearing=c["bearing"], contact_x=c["x"],
                         contact_y=c["y"], contact_radius=c["radius"], contact_vehicle=vehicle,
                         contact_obstacle=obstacle, coverage=coverage, coverage_fraction=coverage_fraction)


def observe(lay, snap, fire=None) -> Observation:
    obs = Observation(lay, StrikeChannel(fire))
    obs.update(snap)
    return obs


class Leaf:
    """One leaf node compiled and instantiated for the observation's batch."""

    def __init__(self, node_id: str, obs: Observation, **ports):
        tree = BehaviorTree.single(Node.make(node_id, ports=ports))
        self.instance = compile_tree(tree, catalogue=LIBRARY.catalogue, leaves=default_registry()).instantiate(
            obs.n_agents)
        self.obs = obs

    def tick(self, snap: WorldSnapshot | None = None) -> list[int]:
        if snap is not None:
            self.obs.update(snap)
        else:
            self.obs.cmd_speed.fill(np.nan)
            self.obs.cmd_heading.fill(np.nan)
        result = self.instance.tick_once(time=self.obs.time, observations=self.obs)
        finish_commands(self.obs)
        return [int(v) for v in result.root_status]


def statuses(node_id: str, obs: Observation, **ports) -> list[int]:
    return Leaf(node_id, obs, **ports).tick()


# --------------------------------------------------------------------------- registry


def test_every_leaf_of_the_default_library_has_an_implementation_and_no_other():
    assert missing_leaves(LIBRARY) == ([], [])


# --------------------------------------------------------------------------- conditions


def test_target_detected_within_range_and_friends_come_last_in_the_focus():
    lay = layout(3, others=2, obstacles=1)
    snap = snapshot(
        [(0, 0, 0, 1), (500, 500, 0, 1), (900, 900, 0, 1), (0, 90, 0, 1), (600, 600, 0, 1)],
        {0: [(FRIEND, 20, 0, 0, 1, -1), (ENEMY, 0, 90, 0, 3, -1)],    # friend nearer, enemy at 90 m
         1: [(FRIEND, 510, 500, 0, 0, -1)],                           # only a friend
         2: []})
    obs = observe(lay, snap)
    assert statuses("TargetDetected", obs, range=100.0) == [SUCCESS, SUCCESS, FAILURE]
    assert statuses("TargetDetected", obs, range=50.0) == [FAILURE, SUCCESS, FAILURE]
    assert list(obs.focus_vehicle) == [3, 0, -1]          # the enemy, not the nearer friend
    assert statuses("IsEnemy", obs) == [SUCCESS, FAILURE, FAILURE]
    assert statuses("IsFriend", obs) == [FAILURE, SUCCESS, FAILURE]


def test_judge_target_type_takes_a_teammates_classification_only_within_comms_range():
    lay = layout(3, others=1)
    target = (UNKNOWN, 100, 60, 0, 3, -1)
    snap = snapshot([(100, 0, 0, 1), (100, 120, 0, 1), (900, 900, 0, 1), (100, 60, 0, 1)],
                    {0: [target], 1: [(ENEMY, 100, 60, 0, 3, -1)], 2: [(UNKNOWN, 900, 960, 0, 3, -1)]})
    obs = observe(lay, snap)
    # Agent 0 is told by agent 1 (120 m away); agent 2 is 1100 m from both: out of comms.
    assert statuses("JudgeTargetType", obs, type="enemy") == [SUCCESS, SUCCESS, FAILURE]
    assert statuses("IsEnemy", obs) == [FAILURE, SUCCESS, FAILURE]     # own sonar only
    assert statuses("JudgeTargetType", obs, type="obstacle") == [FAILURE, FAILURE, FAILURE]


def test_is_obstacle_needs_the_own_classification():
    lay = layout(2, obstacles=1)
    snap = snapshot([(0, 0, 0, 1), (0, 300, 0, 1)],
                    {0: [(OBSTACLE, 60, 0, 10, -1, 0)], 1: [(UNKNOWN, 60, 300, 10, -1, 0)]})
    assert statuses("IsObstacle", observe(lay, snap)) == [SUCCESS, FAILURE]


def test_threat_in_range_looks_at_every_classified_enemy_not_only_the_focus():
    lay = layout(3, others=2, obstacles=1)
    snap = snapshot([(0, 0, 0, 1), (300, 0, 0, 1), (600, 0, 0, 1), (0, 0, 0, 0), (0, 0, 0, 0)],
                    {0: [(OBSTACLE, 20, 0, 5, -1, 0), (ENEMY, 80, 0, 0, 3, -1)],   # focus is the obstacle
                     1: [(UNKNOWN, 380, 0, 0, 3, -1)],                            # not classified yet
                     2: [(ENEMY, 720, 0, 0, 4, -1)]})                             # 120 m
    assert statuses("ThreatInRange", observe(lay, snap), range=100.0) == [SUCCESS, FAILURE, FAILURE]


def test_in_pursue_and_strike_range_measure_the_focus_and_the_weapon_caps_the_strike_range():
    lay = layout(3, others=1)
    snap = snapshot([(0, 0, 0, 1), (300, 0, 0, 1), (600, 0, 0, 1), (0, 0, 0, 0)],
                    {0: [(ENEMY, 25, 0, 0, 3, -1)], 1: [(ENEMY, 335, 0, 0, 3, -1)], 2: [(ENEMY, 700, 0, 0, 3, -1)]})
    obs = observe(lay, snap)
    assert statuses("InPursueRange", obs, range=120.0) == [SUCCESS, SUCCESS, SUCCESS]
    assert statuses("InPursueRange", obs, range=50.0) == [SUCCESS, SUCCESS, FAILURE]
    assert statuses("InStrikeRange", obs, range=30.0) == [SUCCESS, FAILURE, FAILURE]
    assert statuses("InStrikeRange", obs, range=20.0) == [FAILURE, FAILURE, FAILURE]


def test_heading_satisfied_uses_the_focus_bearing_else_the_goal_else_fails():
    lay = layout(3, others=1)
    snap = snapshot([(0, 0, 0.05, 1), (0, 300, math.pi / 2 - 0.2, 1), (0, 600, 0.0, 1), (0, 0, 0, 0)],
                    {0: [(ENEMY, 100, 0, 0, 3, -1)]})
    obs = observe(lay, snap)
    obs.goal_x[1], obs.goal_y[1] = 0.0, 400.0          # agent 1: goal due north, heading 0.2 rad off it
    assert statuses("HeadingSatisfied", obs, tolerance=0.1) == [SUCCESS, FAILURE, FAILURE]
    assert statuses("HeadingSatisfied", obs, tolerance=0.3) == [SUCCESS, SUCCESS, FAILURE]


def test_speed_capacity_and_energy_thresholds():
    lay = layout(3)
    snap = snapshot([(0, 0, 0, 1.0, True, 0, 0.5), (0, 0, 0, 2.5, True, 1, 0.1), (0, 0, 0, 2.0, True, 3, 0.3)])
    obs = observe(lay, snap)
    assert statuses("BelowMaxVelocity", obs, max_speed=2.0) == [SUCCESS, FAILURE, FAILURE]
    assert statuses("CapacityLeft", obs, min_strikes=1) == [FAILURE, SUCCESS, SUCCESS]
    assert statuses("CapacityLeft", obs, min_strikes=2) == [FAILURE, FAILURE, SUCCESS]
    assert statuses("EnergyLow", obs, threshold=0.2) == [FAILURE, SUCCESS, FAILURE]


def test_area_covered_reads_the_teams_covered_fraction_per_run():
    lay = layout(2, runs=2)
    snap = snapshot([(0, 0, 0, 1), (10, 0, 0, 1)], runs=2, coverage_fraction=np.array([0.97, 0.5]))
    assert statuses("AreaCovered", observe(lay, snap), fraction=0.95) == [SUCCESS, SUCCESS, FAILURE, FAILURE]


def test_obstacle_ahead_sees_solid_echoes_in_the_sector_but_not_vehicles_or_echoes_abeam():
    lay = layout(5, others=1, obstacles=1)
    snap = snapshot([(0, 0, 0, 1), (0, 200, 0, 1), (0, 400, 0, 1), (0, 600, 0, 1), (0, 800, 0, 1), (0, 0, 0, 0)],
                    {0: [(OBSTACLE, 40, 0, 10, -1, 0)],          # dead ahead, 30 m to its edge
                     1: [(UNKNOWN, 40, 200, 10, -1, 0)],         # not classified yet, but an extended echo
                     2: [(UNKNOWN, 35, 400, 0, 5, -1)],          # a vehicle: a point echo
                     3: [(OBSTACLE, 0, 640, 10, -1, 0)],         # abeam (90 deg)
                     4: [(OBSTACLE, 120, 800, 10, -1, 0)]})      # ahead but 110 m away
    assert statuses("ObstacleAhead", observe(lay, snap), range=40.0, half_angle=0.6) == [
        SUCCESS, SUCCESS, FAILURE, FAILURE, FAILURE]


def test_in_safe_domain_fails_near_the_area_edge_or_an_obstacle():
    lay = layout(3, obstacles=1)
    snap = snapshot([(500, 500, 0, 1), (10, 500, 0, 1), (500, 200, 0, 1)],
                    {2: [(OBSTACLE, 520, 200, 10, -1, 0)]})
    assert statuses("InSafeDomain", observe(lay, snap), boundary_margin=20.0, clearance=15.0) == [
        SUCCESS, FAILURE, FAILURE]


def test_a_disabled_vehicle_fails_every_condition_and_action_and_gets_no_command():
    lay = layout(2, others=1)
    snap = snapshot([(500, 500, 0, 1, True), (500, 500, 0, 1, False), (520, 500, 0, 0)],
                    {0: [(ENEMY, 520, 500, 0, 2, -1)], 1: [(ENEMY, 520, 500, 0, 2, -1)]})
    obs = observe(lay, snap)
    assert statuses("TargetDetected", obs, range=150.0) == [SUCCESS, FAILURE]
    assert statuses("InSafeDomain", obs, boundary_margin=20.0, clearance=15.0) == [SUCCESS, FAILURE]
    assert statuses("GoTo", obs, x=900.0, y=500.0) == [RUNNING, FAILURE]
    assert np.isfinite(obs.cmd_speed[0]) and np.isnan(obs.cmd_speed[1])


# --------------------------------------------------------------------------- transit and speed


def test_goto_heads_for_the_waypoint_and_succeeds_within_the_acceptance_radius():
    lay = layout(3)
    snap = snapshot([(0, 0, 0, 1), (100, 95, 0, 1), (0, 200, 1.0, 1)])
    obs = observe(lay, snap)
    assert statuses("GoTo", obs, x=100.0, y=100.0, speed=1.5, acceptance_radius=10.0) == [RUNNING, SUCCESS, RUNNING]
    assert obs.cmd_speed[0] == 1.5 and np.isnan(obs.cmd_speed[1])
    assert obs.cmd_heading[0] == pytest.approx(math.pi / 4)
    assert obs.cmd_heading[2] == pytest.approx(math.atan2(-100, 100))
    assert (obs.goal_x[0], obs.goal_y[0]) == (100.0, 100.0)


def test_return_home_drives_to_the_start_position():
    lay = layout(2, homes=[(100.0, 50.0), (300.0, 50.0)])
    obs = observe(lay, snapshot([(100, 250, 0, 1), (305, 50, 0, 1)]))
    assert statuses("ReturnHome", obs, speed=1.5, acceptance_radius=10.0) == [RUNNING, SUCCESS]
    assert obs.cmd_heading[0] == pytest.approx(-math.pi / 2)


def test_hold_stops_the_vehicle_and_keeps_its_heading_set_point():
    obs = observe(layout(2), snapshot([(0, 0, 0.3, 2), (10, 0, 0, 1)]))
    assert statuses("Hold", obs) == [SUCCESS, SUCCESS]
    assert list(obs.cmd_speed) == [0.0, 0.0] and np.isnan(obs.cmd_heading).all()


def test_accelerate_raises_the_commanded_speed_by_step_each_tick_until_max_speed():
    obs = observe(layout(1), snapshot([(0, 0, 0, 1.0)]))
    leaf = Leaf("Accelerate", obs, step=0.5, max_speed=2.2)
    seen = []
    for _ in range(4):
        seen.append((leaf.tick()[0], float(obs.cmd_speed[0])))
    assert seen == [(RUNNING, 1.5), (RUNNING, 2.0), (SUCCESS, 2.2), (SUCCESS, 2.2)]
    assert np.isnan(obs.cmd_heading[0])


def test_adjust_heading_turns_to_the_focus_until_within_tolerance():
    lay = layout(3, others=1)
    snap = snapshot([(0, 0, 0.0, 1), (0, 300, math.pi / 2, 1), (0, 600, 0, 1), (0, 100, 0, 0)],
                    {0: [(ENEMY, 0, 100, 0, 3, -1)], 1: [(ENEMY, 0, 400, 0, 3, -1)]})
    obs = observe(lay, snap)
    assert statuses("AdjustHeading", obs, tolerance=0.1, speed=1.0) == [RUNNING, SUCCESS, FAILURE]
    assert obs.cmd_heading[0] == pytest.approx(math.pi / 2) and obs.cmd_speed[0] == 1.0


# --------------------------------------------------------------------------- engagement


def test_pursue_aims_ahead_of_the_target_and_shadows_it_inside_the_standoff():
    lay = layout(2, others=2)
    # Agent 1's target is 22 m off: inside the standoff, and far enough that turning onto its
    # course (predicted with the turn) keeps the two clear, so no collision avoidance steps in.
    first = snapshot([(0, 0, 0, 2), (0, 500, 0, 2), (100, 0, 0, 1), (24, 500, 0, 1)],
                     {0: [(ENEMY, 100, 0, 0, 2, -1)], 1: [(ENEMY, 24, 500, 0, 3, -1)]}, time=0.0)
    obs = observe(lay, first)
    leaf = Leaf("Pursue", obs, speed=2.5, standoff=25.0, lead_time=10.0)
    # The targets move north at 1 m/s; the next tick knows their velocity.
    second = snapshot([(2, 0, 0, 2), (2, 500, 0, 2), (100, 1, 0, 1), (24, 501, 0, 1)],
                      {0: [(ENEMY, 100, 1, 0, 2, -1)], 1: [(ENEMY, 24, 501, 0, 3, -1)]}, time=1.0)
    assert leaf.tick(second) == [RUNNING, SUCCESS]
    assert obs.focus_vy[0] == pytest.approx(1.0)
    assert obs.cmd_heading[0] == pytest.approx(math.atan2(11.0, 98.0))          # 10 s ahead of the target
    assert obs.cmd_speed[0] == 2.5
    assert obs.cmd_heading[1] == pytest.approx(math.pi / 2)                      # the target's course
    assert obs.cmd_speed[1] == pytest.approx(1.0)                                # and its speed


def test_pn_pursuit_leads_a_crossing_target_where_pure_pursuit_lags_behind_it():
    # Pursuer agent 0 (pure) and agent 1 (PN, N = 3) each 200 m south of a target crossing eastwards.
    lay = layout(2, others=2)

    def crossing(t):
        own = [(0, 2 * t, math.pi / 2, 2), (0, 500 + 2 * t, math.pi / 2, 2)]
        targets = [(1.5 * t, 200, 0, 1.5), (1.5 * t, 700, 0, 1.5)]
        contacts = {0: [(ENEMY, 1.5 * t, 200, 0, 2, -1)], 1: [(ENEMY, 1.5 * t, 700, 0, 3, -1)]}
        return snapshot(own + targets, contacts, time=float(t))

    obs = observe(lay, crossing(0))
    pure = Leaf("Pursue", obs, speed=2.0, standoff=25.0, lead_time=0.0, guidance="pure")
    pn = Leaf("Pursue", obs, speed=2.0, standoff=25.0, guidance="pn", nav_gain=3.0)
    assert pure.tick() == [RUNNING, RUNNING] and pn.tick() == [RUNNING, RUNNING]
    assert obs.cmd_heading[1] == pytest.approx(math.pi / 2)          # a fresh PN pursuit starts on the LOS
    obs.update(crossing(1))
    los = math.atan2(198.0, 1.5)                                      # the LOS has turned east a little
    pure.tick()
    assert obs.cmd_heading[0] == pytest.approx(los)                   # pure pursuit: on the LOS, behind the target
    obs.update(crossing(1))
    pn.tick()
    # PN: the heading turns N times the LOS turn, ahead of the LOS toward where the target goes.
    assert obs.cmd_heading[1] == pytest.approx(math.pi / 2 + 3.0 * (los - math.pi / 2))
    assert obs.cmd_heading[1] < los < math.pi / 2


def test_pn_pursuit_of_a_crossing_target_closes_sooner_and_straighter_than_pure_pursuit():
    # A kinematic pursuer (heading follows the set-point at up to 0.15 rad/s) against a target
    # crossing at 1.5 m/s, 250 m ahead; the pursuer closes at 2.0 m/s and stops at 25 m.
    def chase(**ports):
        lay = layout(1, others=1)
        x, y, yaw, tx, ty = 0.0, 0.0, math.pi / 2, -100.0, 250.0
        obs = leaf = None
        travelled_turn = 0.0
        for t in range(400):
            snap = snapshot([(x, y, yaw, 2.0), (tx, ty, 0.0, 1.5)], {0: [(ENEMY, tx, ty, 0, 1, -1)]}, time=float(t))
            if obs is None:
                obs = observe(lay, snap)
                leaf = Leaf("Pursue", obs, speed=2.0, standoff=25.0, **ports)
                result = leaf.tick()
            else:
                result = leaf.tick(snap)
            if result == [SUCCESS]:
                return t, travelled_turn
            turn = max(-0.15, min(0.15, float(wrap_angle(obs.cmd_heading[0] - yaw))))
            yaw += turn
            travelled_turn += abs(turn)
            x, y = x + 2.0 * math.cos(yaw), y + 2.0 * math.sin(yaw)
            tx += 1.5
        raise AssertionError("the pursuit never closed")

    pure_time, pure_turn = chase(guidance="pure", lead_time=0.0)
    pn_time, pn_turn = chase(guidance="pn", nav_gain=3.0)
    assert pn_time < 0.85 * pure_time         # PN cuts across; pure pursuit ends in a tail chase
    assert pn_turn < pure_turn


def test_pursue_fails_without_a_vehicle_to_pursue():
    lay = layout(2, obstacles=1)
    obs = observe(lay, snapshot([(0, 0, 0, 1), (0, 300, 0, 1)], {0: [(OBSTACLE, 60, 0, 10, -1, 0)]}))
    assert statuses("Pursue", obs) == [FAILURE, FAILURE]


def test_strike_fires_through_the_effector_at_the_focus_vehicle_and_succeeds_only_on_a_hit():
    lay = layout(3, others=2, obstacles=1)
    snap = snapshot([(0, 0, 0, 1), (0, 300, 0, 1), (0, 600, 0, 1), (20, 0, 0, 0), (20, 300, 0, 0)],
                    {0: [(ENEMY, 20, 0, 0, 3, -1)], 1: [(ENEMY, 20, 300, 0, 4, -1)],
                     2: [(OBSTACLE, 30, 600, 5, -1, 0)]})
    fired = []

    def fire(agents, targets):
        fired.append((list(agents), list(targets)))
        return np.array([1, 0])          # agent 0 hits, agent 1 misses

    obs = observe(lay, snap, fire)
    assert statuses("Strike", obs) == [SUCCESS, FAILURE, FAILURE]
    assert fired == [([0, 1], [3, 4])]   # no strike at an obstacle
    assert np.isnan(obs.cmd_speed).all()


def test_track_closes_when_far_keeps_the_targets_course_when_near_and_fails_when_lost():
    lay = layout(3, others=2)
    a = snapshot([(0, 0, 0, 1), (0, 500, 0, 1), (0, 900, 0, 1), (200, 0, 0, 1), (50, 500, 0, 1)],
                 {0: [(ENEMY, 200, 0, 0, 3, -1)], 1: [(ENEMY, 50, 500, 0, 4, -1)]}, time=0.0)
    obs = observe(lay, a)
    leaf = Leaf("Track", obs, distance=60.0, speed=2.0)
    b = snapshot([(0, 0, 0, 1), (0, 500, 0, 1), (0, 900, 0, 1), (200, 1, 0, 1), (50, 501, 0, 1)],
                 {0: [(ENEMY, 200, 1, 0, 3, -1)], 1: [(ENEMY, 50, 501, 0, 4, -1)]}, time=1.0)
    assert leaf.tick(b) == [RUNNING, RUNNING, FAILURE]
    assert obs.cmd_speed[0] == 2.0                                         # far: full speed toward it
    assert abs(obs.cmd_heading[0]) < 0.1
    assert obs.cmd_heading[1] == pytest.approx(math.pi / 2)                # near: the target's course
    assert obs.cmd_speed[1] < 1.0                                          # and slower than it: too close


# --------------------------------------------------------------------------- safety-restoring


def test_evade_threat_heads_away_from_the_threat_and_keeps_inside_the_area():
    lay = layout(3, others=2)
    snap = snapshot([(500, 500, 0, 2), (40, 500, math.pi, 2), (500, 800, 0, 2), (450, 500, 0, 0), (100, 500, 0, 0)],
                    {0: [(ENEMY, 450, 500, 0, 3, -1)],       # threat to the west: go east
                     1: [(ENEMY, 100, 500, 0, 4, -1)],       # threat to the east, the area edge to the west
                     2: [(ENEMY, 500, 1000, 0, 4, -1)]})     # 200 m away: beyond clearance
    obs = observe(lay, snap)
    leaf = Leaf("EvadeThreat", obs, speed=2.5, clearance=80.0)
    assert leaf.tick() == [RUNNING, RUNNING, FAILURE]
    assert abs(wrap_angle(obs.cmd_heading[0])) < 0.05
    # Agent 1 cannot go west (40 m from the edge): it turns along the edge instead.
    h = obs.cmd_heading[1]
    assert 40.0 + 60.0 * math.cos(h) >= 25.0
    assert obs.cmd_speed[0] == 2.5


def test_avoid_obstacle_turns_away_from_the_obstacles_side_and_succeeds_once_it_is_passed():
    lay = layout(2, obstacles=2)
    contacts = {0: [(OBSTACLE, 340, 305, 10, -1, 0)], 1: [(OBSTACLE, 340, 595, 10, -1, 1)]}
    obs = observe(lay, snapshot([(300, 300, 0, 1), (300, 600, 0, 1)], contacts))
    leaf = Leaf("AvoidObstacle", obs, speed=1.0, turn_angle=0.6, clearance=40.0)
    assert leaf.tick() == [RUNNING, RUNNING]
    assert obs.cmd_heading[0] < -0.6 + 1e-9          # obstacle slightly left: turn right
    assert obs.cmd_heading[1] > 0.6 - 1e-9           # obstacle slightly right: turn left
    # Agent 0 has gone past its obstacle; agent 1 is beside its one.
    passed = snapshot([(370, 260, 0, 1), (340, 630, 0, 1)], contacts)
    assert leaf.tick(passed) == [SUCCESS, RUNNING]


def test_a_vehicle_on_a_collision_course_makes_the_other_turn_away_but_not_the_pursuer():
    lay = layout(2, others=2)
    first = snapshot([(0, 0, 0, 2), (0, 500, 0, 2), (50, 0, 0, 1), (50, 500, 0, 1)],
                     {0: [(ENEMY, 50, 0, 0, 2, -1)], 1: [(ENEMY, 50, 500, 0, 3, -1)]}, time=0.0)
    obs = observe(lay, first)
    go = Leaf("GoTo", obs, x=500.0, y=0.0, speed=2.0)
    pursue = Leaf("Pursue", obs, speed=2.0, standoff=5.0, lead_time=0.0)
    second = snapshot([(2, 0, 0, 2), (2, 500, 0, 2), (48, 0, 0, 1), (48, 500, 0, 1)],
                      {0: [(ENEMY, 48, 0, 0, 2, -1)], 1: [(ENEMY, 48, 500, 0, 3, -1)]}, time=1.0)
    go.tick(second)
    assert abs(obs.cmd_heading[0]) > 0.2             # the GoTo leg is blocked by a vehicle head-on
    pursue.tick(second)
    assert abs(obs.cmd_heading[1]) < 1e-6           # a pursuit heads for its target


def test_collision_avoidance_predicts_the_turn_to_the_new_heading():
    # Heading south, told to come about to the north-north-west: the turn to the right sweeps
    # toward a vehicle lying 16 m off to the south-west, though the new heading itself leads away.
    lay = layout(1, others=1)
    wanted = math.pi / 2 + 0.6
    alone = observe(lay, snapshot([(100, 100, -math.pi / 2, 2), (85, 95, 0, 0)]))
    alone.command(np.array([True]), heading=np.array([wanted]))
    finish_commands(alone)
    assert wrap_angle(alone.cmd_heading[0] + math.pi / 2) < 0            # no contact held: turns right
    beside = observe(lay, snapshot([(100, 100, -math.pi / 2, 2), (85, 95, 0, 0)],
                                   {0: [(ENEMY, 85, 95, 0, 1, -1)]}))
    beside.command(np.array([True]), heading=np.array([wanted]))
    finish_commands(beside)
    assert wrap_angle(beside.cmd_heading[0] + math.pi / 2) > 0           # comes about to the left, clear of it


def test_two_vehicles_closing_head_on_both_turn_to_starboard():
    lay = layout(2)
    first = snapshot([(500, 500, 0, 2.5), (527.5, 500, math.pi, 2.5)],
                     {0: [(FRIEND, 527.5, 500, 0, 1, -1)], 1: [(FRIEND, 500, 500, 0, 0, -1)]}, time=0.0)
    obs = observe(lay, first)
    obs.update(snapshot([(502.5, 500, 0, 2.5), (525, 500, math.pi, 2.5)],
                        {0: [(FRIEND, 525, 500, 0, 1, -1)], 1: [(FRIEND, 502.5, 500, 0, 0, -1)]}, time=1.0))
    obs.command(np.array([True, True]), heading=np.array([0.0, math.pi]))     # both hold their course
    finish_commands(obs)
    assert wrap_angle(obs.cmd_heading[0] - 0.0) < -0.1                       # to its right
    assert wrap_angle(obs.cmd_heading[1] - math.pi) < -0.1                   # to its right as well


def test_evade_threat_along_the_edge_keeps_the_way_it_is_heading():
    # 30 m from the south edge, the threat to the north: away is blocked; east and west are
    # equally far from away, and the vehicle heading west keeps going west instead of reversing.
    lay = layout(2, others=2)
    snap = snapshot([(500, 30, math.pi, 2), (500, 30, 0.0, 2), (500, 100, 0, 0), (500, 100, 0, 0)],
                    {0: [(ENEMY, 500, 100, 0, 2, -1)], 1: [(ENEMY, 500, 100, 0, 3, -1)]})
    obs = observe(lay, snap)
    assert Leaf("EvadeThreat", obs, speed=2.5, clearance=120.0).tick() == [RUNNING, RUNNING]
    assert math.cos(obs.cmd_heading[0]) < 0 and math.cos(obs.cmd_heading[1]) > 0


def test_avoid_obstacle_near_and_abeam_turns_away_from_it_even_toward_the_edge():
    # Heading west 60 m from the south edge, an obstacle 17 m off the starboard bow: turning right
    # (clear of the edge) would sweep into it; the vehicle turns left, away from it.
    lay = layout(1, obstacles=1)
    obs = observe(lay, snapshot([(500, 60, math.pi, 1.5)], {0: [(OBSTACLE, 480, 85, 15, -1, 0)]}))
    assert Leaf("AvoidObstacle", obs, speed=1.5, turn_angle=0.6, clearance=40.0).tick() == [RUNNING]
    assert wrap_angle(obs.cmd_heading[0] - math.pi) > 0


def test_a_heading_set_point_behind_the_vehicle_is_a_bounded_turn_that_keeps_its_direction():
    obs = observe(layout(1), snapshot([(500, 500, 0.0, 2)]))
    obs.command(np.array([True]), heading=np.array([math.pi - 0.05]))       # almost straight behind
    finish_commands(obs)
    assert obs.cmd_heading[0] == pytest.approx(MAX_TURN_COMMAND)              # turning left, bounded
    obs.command(np.array([True]), heading=np.array([-math.pi + 0.05]))      # the jitter across the stern
    finish_commands(obs)
    assert obs.cmd_heading[0] == pytest.approx(MAX_TURN_COMMAND)              # still turning left


# --------------------------------------------------------------------------- search


def test_z_search_mows_the_own_strip_lane_by_lane_and_succeeds_after_the_last_leg():
    lay = layout(2, area=(0.0, 400.0, 0.0, 300.0), homes=[(50.0, 25.0), (250.0, 25.0)])
    obs = observe(lay, snapshot([(50, 25, math.pi / 2, 2), (250, 25, math.pi / 2, 2)]))
    leaf = Leaf("ZSearch", obs, speed=2.0, lane_spacing=100.0)
    assert leaf.tick() == [RUNNING, RUNNING]
    # Strips 0-200 and 200-400, two lanes each, legs from y=25 to y=275.
    assert (obs.goal_x[0], obs.goal_y[0]) == (50.0, 275.0)
    assert (obs.goal_x[1], obs.goal_y[1]) == (250.0, 275.0)
    path = [(50, 275), (150, 275), (150, 25)]
    for k, (x, y) in enumerate(path):
        leaf.tick(snapshot([(x, y, 0, 2), (250, 100, math.pi / 2, 2)], time=10.0 * (k + 1)))
    assert leaf.tick(snapshot([(150, 25, -math.pi / 2, 2), (250, 120, math.pi / 2, 2)], time=50.0)) == [
        SUCCESS, RUNNING]


def test_cooperative_search_gives_vehicles_side_by_side_different_lanes_and_succeeds_when_covered():
    lay = layout(2, area=(0.0, 400.0, 0.0, 300.0), homes=[(150.0, 25.0), (160.0, 25.0)])
    coverage = np.zeros((1, 30, 40), dtype=np.uint16)
    obs = observe(lay, snapshot([(150, 25, math.pi / 2, 2), (160, 25, math.pi / 2, 2)], coverage=coverage))
    leaf = Leaf("Search", obs, speed=2.0, separation=50.0, lookahead=150.0)
    assert leaf.tick() == [RUNNING, RUNNING]
    lanes = obs.static["search_lane"]
    assert lanes[0] != lanes[1]
    assert np.isfinite(obs.cmd_heading).all()
    full = np.ones((1, 30, 40), dtype=np.uint16)
    assert leaf.tick(snapshot([(150, 25, 0, 2), (160, 25, 0, 2)], coverage=full, time=10.0)) == [SUCCESS, SUCCESS]
