"""The compiled kernels of the hot paths give what their numpy formulations give, to the bit and dtype.

Each test states the array formulation a kernel replaced (as the code ran
before it was compiled) and compares the two on random input shaped like a
rollout's: several runs, a team that is not the first in the vehicle list,
contacts of every kind, empty slots, friends and ties.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from bt_synth.leaves import search
from bt_synth.leaves.search import COVERED, SearchCells
from bt_synth.observation import COMPILED_FROM, Observation, TeamLayout, WorldSnapshot


def random_snapshot(rng: np.random.Generator, runs: int, vehicles: int, slots: int, *, ties: bool) -> WorldSnapshot:
    def state():
        return rng.normal(size=(runs, vehicles)) * 100.0

    def contact():
        return rng.normal(size=(runs, vehicles, slots)) * 100.0

    ranges = np.abs(contact())
    if ties:      # equal keys in one row: the first slot must win, as numpy's argmin takes it
        ranges = np.round(ranges / 50.0) * 50.0
    big = np.abs(contact())
    return WorldSnapshot(
        time=1.0, x=state(), y=state(), yaw=state(), speed=state(), depth=state(),
        alive=rng.random((runs, vehicles)) < 0.8, survival=rng.random((runs, vehicles)),
        capacity=rng.integers(0, 3, (runs, vehicles)).astype(np.int32), energy=rng.random((runs, vehicles)),
        contact_count=rng.integers(0, slots + 1, (runs, vehicles)).astype(np.int32),
        contact_kind=rng.integers(0, 4, (runs, vehicles, slots)).astype(np.uint8),
        contact_range=ranges, contact_bearing=contact(), contact_x=contact(), contact_y=contact(),
        contact_radius=np.where(big > 100.0, big, 0.0),
        contact_vehicle=rng.integers(-1, vehicles, (runs, vehicles, slots)).astype(np.int32),
        contact_obstacle=rng.integers(-1, 3, (runs, vehicles, slots)).astype(np.int32),
        coverage_fraction=rng.random(runs))


def two_vehicle_red_team(runs: int, vehicles: int) -> TeamLayout:
    """Team red = vehicles 1 and 2 of `vehicles`, in a 1 km square, with 3 obstacles."""
    return TeamLayout(team="red", n_runs=runs, vehicle_indices=np.arange(1, 3), n_vehicles=vehicles,
                      n_obstacles=3, home_x=np.zeros(2), home_y=np.zeros(2), max_speed=np.full(2, 2.5),
                      x_min=-500.0, x_max=500.0, y_min=-500.0, y_max=500.0, sonar_range=1.0, strike_range=1.0,
                      comms_range=150.0, swath_half_width=1.0, cell_size=1.0,
                      target_kinds=np.zeros(vehicles + 3, dtype=np.uint8))


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_observation_update_equals_the_array_formulation(seed):
    rng = np.random.default_rng(seed)
    runs, vehicles, team, slots = 20, 7, (2, 6), 1 + seed % 5
    assert runs * (team[1] - team[0]) >= COMPILED_FROM      # the update runs compiled
    snap = random_snapshot(rng, runs, vehicles, slots, ties=seed % 2 == 0)
    # A NaN range in a valid slot: numpy's argmin takes the first NaN.
    snap.contact_range[1, 3, slots - 1] = np.nan
    snap.contact_count[1, 3] = slots
    layout = TeamLayout(team="red", n_runs=runs, vehicle_indices=np.arange(*team), n_vehicles=vehicles,
                        n_obstacles=3, home_x=np.zeros(4), home_y=np.zeros(4), max_speed=np.full(4, 2.5),
                        x_min=0.0, x_max=1.0, y_min=0.0, y_max=1.0, sonar_range=1.0, strike_range=1.0,
                        comms_range=1.0, swath_half_width=1.0, cell_size=1.0,
                        target_kinds=np.zeros(vehicles + 3, dtype=np.uint8))
    compiled = Observation(layout)
    compiled.update(snap)
    arrays = Observation(layout)
    arrays.update(snap)
    arrays._update_arrays(snap, slots)
    fields = ("x", "y", "yaw", "speed", "depth", "alive", "survival", "capacity", "energy", "contact_valid",
              "contact_kind", "contact_range", "contact_bearing", "contact_x", "contact_y", "contact_radius",
              "contact_vehicle", "contact_obstacle", "has_focus", "focus_slot", "focus_range", "focus_bearing",
              "focus_kind", "focus_x", "focus_y", "focus_radius", "focus_vehicle")
    for name in fields:
        got, value = getattr(compiled, name), getattr(arrays, name)
        assert got.dtype == value.dtype and got.shape == value.shape, name
        np.testing.assert_array_equal(got, value, err_msg=name)
    np.testing.assert_array_equal(compiled._focus_take[1], arrays._focus_take[1])


def pooled_open_cells(cells: SearchCells, obs, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The array formulation: covered map cells pooled by 0/1 matrices, over float32 map cells per cell."""
    S, ny, nx = cov.shape
    fx = obs.x_min + (np.arange(nx) + 0.5) * obs.cell_size
    fy = obs.y_min + (np.arange(ny) + 0.5) * obs.cell_size
    lane = np.minimum(((fx - obs.x_min) / cells.lane_width).astype(np.int64), cells.lanes - 1)
    row = np.minimum(((fy - obs.y_min) / cells.row_height).astype(np.int64), cells.rows - 1)
    pool_rows = (row[None, :] == np.arange(cells.rows)[:, None]).astype(np.float32)
    pool_lanes = (lane[:, None] == np.arange(cells.lanes)[None, :]).astype(np.float32)
    per = pool_lanes.sum(axis=0)[:, None] * pool_rows.sum(axis=1)[None, :]
    cells_per = np.maximum(per.reshape(cells.count), 1.0)
    counts = pool_rows @ (cov > 0).view(np.uint8).astype(np.float32) @ pool_lanes
    frac = counts.transpose(0, 2, 1).reshape(S, cells.count) / cells_per
    open_cells = (frac < COVERED).reshape(S, cells.lanes, cells.rows)
    return open_cells, open_cells.reshape(S, -1).any(axis=1)


@pytest.mark.parametrize("area, cell", [((0.0, 1200.0, 0.0, 600.0), 10.0),     # search cells tile the map
                                        ((0.0, 1130.0, 0.0, 575.0), 10.0),     # they do not
                                        ((-50.0, 415.0, 20.0, 333.0), 7.0)])
def test_search_cells_counted_compiled_or_with_arrays_equal_the_pooling_matrices(area, cell, monkeypatch):
    rng = np.random.default_rng(7)
    x_min, x_max, y_min, y_max = area
    ny, nx = int(np.ceil((y_max - y_min) / cell)), int(np.ceil((x_max - x_min) / cell))
    runs = 6
    # Visit counts thick and thin in patches, and fully covered and empty runs, so cells land on both sides.
    density = rng.random((runs, 1, 1)) * rng.random((runs, ny, nx))
    cov = np.where(rng.random((runs, ny, nx)) < density * 1.6, rng.integers(1, 40, (runs, ny, nx)), 0)
    cov[0] = 0
    cov[1] = 3
    grids = np.stack([cov[:, ::-1], cov], axis=1).astype(np.uint16)       # (S, teams, ny, nx): a strided team view
    obs = SimpleNamespace(swath_half_width=25.0, x_min=x_min, x_max=x_max, y_min=y_min, y_max=y_max,
                          cell_size=cell, n_runs=runs, static={}, time=0.0, coverage=grids[:, 1])
    asked = np.array([True, True, True, False, True, True])
    expected_cells, expected_runs = pooled_open_cells(SearchCells(obs), obs, grids[:, 1])
    # Compiled on the team's view, compiled on a map laid out column by column (copied first), with numpy arrays.
    for compiled_from, coverage in ((0, grids[:, 1]), (0, np.asfortranarray(grids[:, 1])), (10**9, grids[:, 1])):
        monkeypatch.setattr(search, "COMPILED_FROM", compiled_from)
        obs.static.clear()
        obs.coverage = coverage
        open_cells, open_runs = SearchCells(obs).refresh(obs, asked)
        np.testing.assert_array_equal(open_cells[asked], expected_cells[asked])
        np.testing.assert_array_equal(open_runs[asked], expected_runs[asked])
        assert not open_cells[3].any() and not open_runs[3]             # not asked for: not worked out
    assert open_runs[0] and not open_runs[1]
    assert 0 < expected_cells[asked].mean() < 1


def test_a_window_reads_its_runs_of_the_team_writes_into_the_teams_arrays_and_strikes_as_its_agents():
    from bt_synth.observation import ObservationWindow, StrikeChannel

    rng = np.random.default_rng(3)
    runs, vehicles = 4, 5
    snap = random_snapshot(rng, runs, vehicles, 3, ties=False)
    layout = two_vehicle_red_team(runs, vehicles)
    fired = []
    team = Observation(layout, StrikeChannel(lambda agents, targets: fired.append((agents, targets)) or agents))
    team.update(snap)
    window = ObservationWindow(team, slice(1, 3))                      # runs 1 and 2: the team's agents 2..5
    assert (window.n_agents, window.n_runs) == (4, 2)
    np.testing.assert_array_equal(window.x, team.x[2:6])
    np.testing.assert_array_equal(window.contact_range, team.contact_range[2:6])
    np.testing.assert_array_equal(window.comms, team.comms[1:3])        # a lazy field, derived for the team
    np.testing.assert_array_equal(window.agent_run, [0, 0, 1, 1])
    np.testing.assert_array_equal(window.boundary_gap, team.boundary_gap[2:6])     # lazy, for the team
    window.command(np.array([True, False, False, True]), speed=1.5, code=7)
    np.testing.assert_array_equal(team.cmd_speed, [np.nan, np.nan, 1.5, np.nan, np.nan, 1.5, np.nan, np.nan])
    np.testing.assert_array_equal(team.action_code, [0, 0, 7, 0, 0, 7, 0, 0])
    np.testing.assert_array_equal(window.effectors.strike(np.array([0, 3]), np.array([4, 0])), [2, 5])
    window.static["mine"] = 1
    window.cache["tick"] = 1
    team.update(snap)
    window.refresh()                                                  # the next tick: fresh reads, same state
    assert window.static == {"mine": 1} and window.cache == {}
    # A field cut before is cut again at once from the team's array of this tick; a lazy one waits for its read.
    assert "x" in window.__dict__ and np.shares_memory(window.x, team.x) and np.array_equal(window.x, team.x[2:6])
    assert "comms" not in window.__dict__ and "comms" not in team.__dict__
    np.testing.assert_array_equal(window.comms, team.comms[1:3])
    later = random_snapshot(rng, runs, vehicles, 3, ties=False)
    team.update(later)
    window.refresh()                                                  # the cuts learned, the values this tick's
    np.testing.assert_array_equal(window.x, team.x[2:6])
    np.testing.assert_array_equal(window.comms, team.comms[1:3])
    np.testing.assert_array_equal(window.covered_fraction_run, team.covered_fraction_run[1:3])
    with pytest.raises(AttributeError, match="no method 'update'"):
        window.update(snap)
    with pytest.raises(ValueError, match="not runs"):
        ObservationWindow(team, slice(3, 5))


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_tally_counts_contacts_and_clearance_as_the_array_formulation(seed, monkeypatch):
    from bt_synth import paths, rollout
    from bt_synth.library import load_library
    from bt_synth.scenario import load_scenario

    coop = load_scenario(paths.SCENARIOS_DIR / "coop_search.yaml")
    catalogue = load_library(coop.mission.library).catalogue
    rng = np.random.default_rng(seed)
    runs, vehicles, own = 24, len(coop.vehicles), slice(2, 7)           # not the first vehicles
    assert runs * (own.stop - own.start) >= rollout.COMPILED_FROM
    a = coop.area
    # Obstacles of each run's own (as a scenario with random obstacles has), a few runs without any near.
    obstacles = np.stack([rng.uniform(a.x_min, a.x_max, (runs, 4)), rng.uniform(a.y_min, a.y_max, (runs, 4)),
                          rng.uniform(10.0, 40.0, (runs, 4))], axis=2)
    tallies = {}
    for compiled_from in (0, 10**9):                                    # compiled, then with numpy arrays
        monkeypatch.setattr(rollout, "COMPILED_FROM", compiled_from)
        tally = rollout._Tally(coop, coop.mission, runs, own, catalogue, obstacles=obstacles)
        ticks = np.random.default_rng(seed + 100)
        def sets(draw=ticks):
            bits = draw.integers(0, 2**12, (runs, vehicles), dtype=np.uint64)
            return bits & draw.integers(0, 2**12, (runs, vehicles), dtype=np.uint64)

        for k in range(6):
            held = sets()
            classified = held & sets()
            # Vehicles inside, on the edge and outside the area, some on an obstacle's edge.
            x = ticks.uniform(a.x_min - 30.0, a.x_max + 30.0, (runs, vehicles))
            y = ticks.uniform(a.y_min - 30.0, a.y_max + 30.0, (runs, vehicles))
            x[0, 3], y[1, 4] = a.x_min, a.y_max
            x[2, 2], y[2, 2] = obstacles[2, 1, 0] + obstacles[2, 1, 2], obstacles[2, 1, 1]
            snap = WorldSnapshot(
                time=2.0 * k, x=x, y=y, yaw=x, speed=x, depth=x, alive=ticks.random((runs, vehicles)) < 0.85,
                survival=x, capacity=x, energy=x, contact_count=x, contact_kind=x, contact_range=x,
                contact_bearing=x, contact_x=x, contact_y=x, contact_radius=x, contact_vehicle=x,
                contact_obstacle=x, contact_sets={"held_set": held, "classified_set": classified,
                                                  "enemy_set": classified & sets()})
            if k == 3:
                tally.finished[ticks.random(runs) < 0.3] = True             # ended runs keep their clearance
            tally.observe(snap, {}, 2.0 * k)
        tallies[compiled_from] = tally
    compiled, arrays = tallies[0], tallies[10**9]
    for name in ("detections", "classifications", "pending", "clearance", "was_held", "was_classified"):
        got, value = getattr(compiled, name), getattr(arrays, name)
        assert got.dtype == value.dtype and got.shape == value.shape, name
        np.testing.assert_array_equal(got, value, err_msg=name)
    assert np.isfinite(compiled.pending).any() and np.isnan(compiled.pending).any()
    assert (compiled.clearance < 0).any() and np.isfinite(compiled.clearance).all()


@pytest.mark.parametrize("seed", range(4))
def test_compiled_contact_velocities_and_collision_avoidance_equal_the_array_formulation(seed, monkeypatch):
    from bt_synth import observation
    from bt_synth.leaves.actions import finish_commands

    rng = np.random.default_rng(seed)
    runs, vehicles, team, slots = 16, 7, (1, 6), 4
    assert runs * (team[1] - team[0]) >= COMPILED_FROM
    layout = TeamLayout(team="red", n_runs=runs, vehicle_indices=np.arange(*team), n_vehicles=vehicles,
                        n_obstacles=3, home_x=np.zeros(5), home_y=np.zeros(5), max_speed=np.full(5, 2.5),
                        x_min=-300.0, x_max=300.0, y_min=-300.0, y_max=300.0, sonar_range=150.0,
                        strike_range=10.0, comms_range=150.0, swath_half_width=10.0, cell_size=10.0,
                        target_kinds=np.zeros(vehicles + 3, dtype=np.uint8))
    first = random_snapshot(rng, runs, vehicles, slots, ties=False)
    second = random_snapshot(rng, runs, vehicles, slots, ties=False)
    second.time = 3.7
    # Contacts held on both updates, moved a little (nearby, so collision courses and the fan are met);
    # slots of no vehicle and one vehicle in two slots of an agent.
    second.contact_vehicle[:, :, :2] = first.contact_vehicle[:, :, :2]
    second.contact_x = first.contact_x + rng.normal(size=first.contact_x.shape) * 4.0
    second.contact_range = np.abs(rng.normal(size=first.contact_range.shape)) * 40.0
    second.contact_vehicle[0, 2, 3] = second.contact_vehicle[0, 2, 2] = 4
    first.contact_vehicle[0, 2, 1] = first.contact_vehicle[0, 2, 0] = 4
    second.contact_y[3, 3, :] = np.nan                                       # a NaN position kept as NaN
    headings = rng.uniform(-4.0, 4.0, runs * (team[1] - team[0]))
    headings[::7] = np.nan                                                  # agents without a heading command
    n = len(headings)
    speeds = np.where(rng.random(n) < 0.2, np.nan, 1.5)
    exempt = rng.integers(-1, vehicles, n)
    sides = rng.integers(-1, 2, n).astype(float)
    results = {}
    for compiled_from in (0, 10**9):                                        # compiled, then with numpy arrays
        monkeypatch.setattr(observation, "COMPILED_FROM", compiled_from)    # Observation.compiled's default
        obs = Observation(layout)
        obs.update(first)
        obs.turn_side[:] = sides
        obs.update(second)
        obs.cmd_heading[:] = headings
        obs.cmd_speed[:] = speeds
        obs.cmd_exempt[:] = exempt
        finish_commands(obs)
        results[compiled_from] = (obs.contact_vx, obs.contact_vy, obs.cmd_heading.copy(), obs.turn_side.copy(),
                                  obs.focus_vx, obs.focus_vy)
    for name, got, value in zip(("vx", "vy", "heading", "turn side", "focus vx", "focus vy"),
                                results[0], results[10**9]):
        assert got.dtype == value.dtype and got.shape == value.shape, name
        np.testing.assert_array_equal(got, value, err_msg=name)
    vx, heading = results[0][0], results[0][2]
    assert (vx != 0).any() and np.isnan(results[0][1]).any()
    assert (heading != np.where(np.isnan(headings), heading, headings)).any()     # some headings were changed


@pytest.mark.parametrize("seed", range(4))
def test_compiled_closest_approaches_equal_the_array_formulation_for_one_heading_and_for_the_fan(seed):
    from bt_synth.leaves.actions import _FAN, _SWING_LIMIT, _closest_approach, _closest_approaches, _turn

    rng = np.random.default_rng(seed)
    M, K = 40, 1 + seed
    px, py, cvx, cvy = (rng.normal(size=(M, K)) * scale for scale in (30.0, 30.0, 2.0, 2.0))
    py[3, 0] = np.nan                                                    # a NaN kept as numpy's minima keep it
    counted = rng.random((M, K)) < 0.7
    counted[0], counted[3, 0] = False, True                              # row 0: no contact counted, no miss
    speed, yaw = rng.uniform(0.3, 2.5, M), rng.uniform(-np.pi, np.pi, M)
    side = rng.integers(-1, 2, M).astype(float)
    wanted = rng.uniform(-4.0, 4.0, M)
    turns = _turn(wanted - yaw, side)
    # No turn, a turn of exactly a swing limit either way, a NaN: the predicted headings' edge cases.
    turns[5], turns[6], turns[7], turns[8], turns[9] = 0.0, -0.0, _SWING_LIMIT[9], -_SWING_LIMIT[0], np.nan
    counted[5:10] = True
    contacts = (px, py, cvx, cvy, np.hypot(px, py), counted)
    expected = _closest_approach(px, py, cvx, cvy, speed[:, None], yaw[:, None], turns[:, None], counted)
    got = _closest_approaches(contacts, np.arange(M), speed, yaw, turns)
    np.testing.assert_array_equal(got, expected)
    assert np.isinf(got[0]) and np.isnan(got[3]) and np.isnan(got[9]) and (got < 15.0).any()
    c = np.flatnonzero(rng.random(M) < 0.5)
    turn = _turn(wanted[c, None] - _FAN[None, :] - yaw[c, None], side[c, None])      # (C, F)
    expected = _closest_approach(px[c, None, :], py[c, None, :], cvx[c, None, :], cvy[c, None, :],
                                 speed[c, None, None], yaw[c, None, None], turn[:, :, None], counted[c, None, :])
    F = len(_FAN)
    got = _closest_approaches(contacts, np.repeat(c, F), np.repeat(speed[c], F), np.repeat(yaw[c], F),
                              turn.reshape(-1)).reshape(turn.shape)
    np.testing.assert_array_equal(got, expected)
    assert (got < 15.0).any() and (got > 15.0).any()


def test_windows_asking_a_condition_with_the_same_literals_share_one_judgment_of_the_team_per_tick():
    from bt_synth.engine.leaves import Ports
    from bt_synth.engine.runtime import TickContext
    from bt_synth.leaves.conditions import in_safe_domain, judged_once_per_tick
    from bt_synth.observation import ObservationWindow, StrikeChannel

    rng = np.random.default_rng(4)
    runs, vehicles = 4, 5
    snap = random_snapshot(rng, runs, vehicles, 3, ties=False)
    layout = two_vehicle_red_team(runs, vehicles)
    team = Observation(layout, StrikeChannel(lambda agents, targets: agents))
    team.update(snap)
    windows = [ObservationWindow(team, slice(0, 1)), ObservationWindow(team, slice(1, 4))]
    judged = []

    def counted(agents, ctx, ports):
        judged.append(ctx.observations)
        return in_safe_domain(agents, ctx, ports)

    condition = judged_once_per_tick(counted)
    literals = {"boundary_margin": 300.0, "clearance": 0.2}
    for window in windows:
        mask = np.ones(window.n_agents, dtype=bool)
        ctx = TickContext(time=0.0, observations=window, blackboard=None, n_agents=window.n_agents, tick_index=0)
        for _ in range(2):                                            # a guard re-judged in the tick
            answer = condition(mask, ctx, Ports("InSafeDomain", dict(literals), {}, {}))
            alone = in_safe_domain(mask, ctx, Ports("InSafeDomain", dict(literals), {}, {}))
            np.testing.assert_array_equal(answer, alone)
    assert judged == [team]                                           # once, for the whole team
    per_agent = {"boundary_margin": np.full(6, 300.0), "clearance": 0.2}   # a window's own values
    window = windows[1]
    ctx = TickContext(time=0.0, observations=window, blackboard=None, n_agents=6, tick_index=0)
    condition(np.ones(6, dtype=bool), ctx, Ports("InSafeDomain", per_agent, {}, {}))
    assert judged == [team, window]


@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_lane_check_equals_the_array_formulation(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    runs, team = 20, 5
    n = runs * team
    obs = SimpleNamespace(swath_half_width=25.0, x_min=0.0, x_max=1130.0, y_min=20.0, y_max=575.0, cell_size=10.0,
                          n_runs=runs, n_agents=n, agent_run=np.repeat(np.arange(runs), team),
                          y=rng.uniform(-40.0, 640.0, n))
    cells = SearchCells(obs)
    # Vehicles on a row's edge, at a lane end, beyond the area, NaN; lanes held and not, both ways.
    obs.y[:6] = [obs.y_min + 3 * cells.row_height, obs.y_max - cells.end_margin - 10.0, -1e30, 1e30, np.nan,
                 obs.y_min]
    lane = rng.integers(-1, cells.lanes, n)
    direction = np.where(rng.random(n) < 0.5, 1, -1)
    open_cells = rng.random((runs, cells.lanes, cells.rows)) < 0.15
    found = {}
    for compiled_from in (0, 10**9):
        monkeypatch.setattr(search, "OBSERVATION_COMPILED_FROM", compiled_from)
        with np.errstate(invalid="ignore"):                              # numpy's cast of NaN and 1e30
            found[compiled_from] = search.Search._work_left(obs, cells, open_cells, lane, direction)
    assert found[0].dtype == found[10**9].dtype == np.bool_
    np.testing.assert_array_equal(found[0], found[10**9])
    assert found[0].any() and not found[0].all()


def test_the_compiled_crowded_cells_equal_the_array_formulation():
    from bt_synth.compiled import kernel

    rng = np.random.default_rng(11)
    runs, team, M, C = 9, 6, 25, 144
    cell_x, cell_y = rng.uniform(0.0, 1200.0, C), rng.uniform(0.0, 600.0, C)
    team_x = rng.uniform(0.0, 1200.0, (runs, team + 2))[:, 1:team + 1]     # a strided view, as the team's columns
    team_y = rng.uniform(0.0, 600.0, (runs, team + 2))[:, 1:team + 1]
    team_x[2, 3] = np.nan                                                   # never near
    team_x[4, 1], team_y[4, 1] = cell_x[7] + 60.0, cell_y[7]                # exactly at the separation: not near
    run = rng.integers(0, runs, M)
    run[0] = 4
    mates = rng.random((M, team)) < 0.6
    separation = np.full(M, 60.0)
    separation[1:] = rng.uniform(50.0, 200.0, M - 1)
    near = np.hypot(cell_x[None, None, :] - team_x[run][:, :, None],
                    cell_y[None, None, :] - team_y[run][:, :, None]) < separation[:, None, None]
    expected = (near & mates[:, :, None]).any(axis=1)
    got = kernel(search._crowded_cells)(cell_x, cell_y, team_x, team_y, run, mates, separation)
    np.testing.assert_array_equal(got, expected)
    assert expected.any() and not expected.all()


def search_team(runs: int, vehicles: int) -> TeamLayout:
    """`two_vehicle_red_team` with a 50 m swath: a search-cell layout of 10 lanes x 20 rows."""
    from dataclasses import replace

    return replace(two_vehicle_red_team(runs, vehicles), swath_half_width=50.0)


def _held_cells_measuring_every_cell(obs: Observation, cells: SearchCells):
    """The held cells as PartitionSearch worked them out before the box: one hypot per holding and cell."""
    avoid = obs.obstacle_like | (obs.contact_valid & (obs.contact_kind == search.ENEMY))
    rows, slots = np.nonzero(avoid & obs.alive[:, None])
    if not len(rows):
        return None
    enemy = obs.contact_kind[rows, slots] == search.ENEMY
    limit = np.where(enemy, search.BLOCK_THREAT, obs.contact_radius[rows, slots] + search.BLOCK_OBSTACLE)
    inside = np.hypot(cells.x[None, :] - obs.contact_x[rows, slots][:, None],
                      cells.y[None, :] - obs.contact_y[rows, slots][:, None]) < limit[:, None]
    run = obs.agent_run[rows]
    first = np.flatnonzero(np.r_[True, run[1:] != run[:-1]])
    return run[first], np.logical_or.reduceat(inside, first, axis=0)


@pytest.mark.parametrize("seed", range(4))
def test_held_cells_measured_in_a_box_around_each_holding_equal_measuring_every_cell(seed):
    rng = np.random.default_rng(seed)
    runs, vehicles = 6, 5
    snap = random_snapshot(rng, runs, vehicles, 4, ties=False)
    snap.contact_x[:] = rng.uniform(-600.0, 600.0, snap.contact_x.shape)
    snap.contact_y[:] = rng.uniform(-600.0, 600.0, snap.contact_y.shape)
    snap.contact_radius[:] = rng.choice([0.0, 10.0, 30.0], snap.contact_radius.shape)
    team = Observation(search_team(runs, vehicles), None)
    team.update(snap)
    cells = SearchCells(team)
    # Holdings exactly a limit away from a cell centre along a lane or a row: the box's edge and hypot's agree.
    team.contact_x[0, 0], team.contact_y[0, 0] = cells.x[7] + search.BLOCK_THREAT, cells.y[7]
    team.contact_x[1, 1], team.contact_y[1, 1] = cells.x[30], cells.y[30] - search.BLOCK_THREAT
    got = search._held_cells_of(team, cells)
    expected = _held_cells_measuring_every_cell(team, cells)
    assert expected is not None and got is not None
    np.testing.assert_array_equal(got[0], expected[0])
    np.testing.assert_array_equal(got[1], expected[1])
    assert expected[1].any() and not expected[1].all()


def test_numpys_hypot_is_never_below_the_larger_leg_which_the_held_cells_box_relies_on():
    rng = np.random.default_rng(0)
    a = rng.normal(size=200_000) * rng.choice([1e-300, 1e-3, 1.0, 70.0, 1e3, 1e300], 200_000)
    b = rng.normal(size=200_000) * rng.choice([1e-300, 0.0, 1e-3, 1.0, 70.0, 1e3], 200_000)
    assert (np.hypot(a, b) >= np.maximum(np.abs(a), np.abs(b))).all()


def test_windows_share_one_working_out_of_the_held_and_swept_cells_of_the_team_per_tick(monkeypatch):
    from bt_synth.observation import ObservationWindow

    rng = np.random.default_rng(5)
    runs, vehicles = 5, 5
    snap = random_snapshot(rng, runs, vehicles, 4, ties=False)
    snap.contact_x[:] = rng.uniform(-600.0, 600.0, snap.contact_x.shape)
    snap.contact_y[:] = rng.uniform(-600.0, 600.0, snap.contact_y.shape)
    snap.x[:] = rng.choice(np.arange(-450.0, 500.0, 100.0), snap.x.shape)      # on lane centres
    snap.yaw[:] = rng.choice([np.pi / 2, -np.pi / 2, 0.0], snap.yaw.shape)
    snap.speed[:] = 2.0
    layout = search_team(runs, vehicles)
    team = Observation(layout, None)
    team.update(snap)
    computed = []
    held_of, swept_of = search._held_cells_of, search._swept_cells_of
    monkeypatch.setattr(search, "_held_cells_of", lambda obs, cells: computed.append(obs) or held_of(obs, cells))
    monkeypatch.setattr(search, "_swept_cells_of", lambda obs, cells: computed.append(obs) or swept_of(obs, cells))
    windows = [ObservationWindow(team, slice(0, 2)), ObservationWindow(team, slice(2, 3)),
               ObservationWindow(team, slice(3, 5))]
    for window in windows:
        cells = search._cells(window)
        for _ in range(2):                                  # two PartitionSearch nodes of one shape
            held, swept = search._held_cells(window, cells), search._swept_cells(window, cells)
        alone = Observation(search_team(window.n_runs, vehicles), None)
        part = random_snapshot(rng, window.n_runs, vehicles, 4, ties=False)
        for name, values in vars(snap).items():
            if isinstance(values, np.ndarray) and values.ndim and values.shape[0] == runs:
                setattr(part, name, values[window.window_runs])
        alone.update(part)
        expected_held = held_of(alone, cells)
        expected_swept = swept_of(alone, cells)
        if expected_held is None:
            assert held is None
        else:
            np.testing.assert_array_equal(held[0], expected_held[0])
            np.testing.assert_array_equal(held[1], expected_held[1])
        np.testing.assert_array_equal(swept[0], expected_swept[0])
        np.testing.assert_array_equal(swept[1], expected_swept[1])
    assert computed == [team, team]                         # once each, for the whole team
    assert team.cache["partition_held_cells"] is not None and len(team.cache["partition_swept_cells"][0]) > 0


def _obstacle_team(rng: np.random.Generator, runs: int, vehicles: int):
    """A team of two vehicles per run holding obstacles near the area's edge, the contacts' positions
    around the vehicles (some slots not obstacle-like, some NaN), updated from a random snapshot."""
    snap = random_snapshot(rng, runs, vehicles, 4, ties=False)
    snap.x[:] = rng.uniform(-520.0, 520.0, snap.x.shape)
    snap.y[:] = rng.uniform(-520.0, 520.0, snap.y.shape)
    snap.contact_x[:] = snap.x[:, :, None] + rng.normal(size=snap.contact_x.shape) * 40.0
    snap.contact_y[:] = snap.y[:, :, None] + rng.normal(size=snap.contact_y.shape) * 40.0
    snap.contact_radius[:] = rng.choice([0.0, 10.0, 30.0], snap.contact_radius.shape)
    snap.contact_kind[:] = rng.choice([0, 1, 2, 3], snap.contact_kind.shape)     # every kind
    snap.contact_x[1, 1, 0] = np.nan
    team = Observation(search_team(runs, vehicles), None)
    team.update(snap)
    return team


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_shortfall_of_the_candidate_headings_equals_the_array_formulation(seed):
    from bt_synth.leaves import actions
    from bt_synth.observation import ObservationWindow

    rng = np.random.default_rng(seed)
    runs, vehicles = 40, 5
    team = _obstacle_team(rng, runs, vehicles)
    assert team.n_agents >= COMPILED_FROM
    window = ObservationWindow(team, slice(4, 9))               # a shape's block of runs: compiled too
    for obs in (team, window):
        N = obs.n_agents
        rows = np.sort(rng.choice(N, size=N // 2, replace=False))
        cand = rng.uniform(-4.0, 4.0, (len(rows), len(actions._FAN)))
        cand[0, 3] = np.nan
        look = rng.uniform(20.0, 80.0, N)
        marg = np.full(N, 10.0)
        results = []
        for compiled in (True, False):                          # compiled, then with numpy arrays
            team.compiled = window.compiled = compiled
            results.append(actions._shortfall(obs, rows, cand, look, marg))
        got, expected = results
        assert got.dtype == expected.dtype and got.shape == expected.shape
        np.testing.assert_array_equal(got, expected)
        assert (got > 0).any() and (got == 0).any() and np.isnan(got).any()
        # A block of rows holding no obstacle: only the area edge counts.
        clear = np.flatnonzero(~obs.obstacle_like.any(axis=1))[:4]
        results = []
        for compiled in (True, False):
            team.compiled = window.compiled = compiled
            results.append(actions._shortfall(obs, clear, cand[:len(clear)], look, marg))
        np.testing.assert_array_equal(results[0], results[1])


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_held_cells_equal_the_array_formulation(seed):
    rng = np.random.default_rng(seed)
    runs, vehicles = 40, 5
    team = _obstacle_team(rng, runs, vehicles)
    team.alive[rng.random(team.n_agents) < 0.2] = False
    team.obstacle_like[3:9] = False                             # runs 1-4 hold less, some nothing
    team.contact_valid[3:9] = False
    cells = SearchCells(team)
    results = []
    for compiled in (True, False):                              # compiled, then with numpy arrays
        team.compiled = compiled
        results.append(search._held_cells_of(team, cells))
    (runs_got, got), (runs_expected, expected) = results
    assert runs_got.dtype == runs_expected.dtype and got.dtype == expected.dtype
    np.testing.assert_array_equal(runs_got, runs_expected)
    np.testing.assert_array_equal(got, expected)
    assert len(runs_got) < runs and got.any() and not got.all()
    team.contact_valid[:] = False
    team.obstacle_like[:] = False
    for compiled in (True, False):
        team.compiled = compiled
        assert search._held_cells_of(team, cells) is None       # nothing held: None, compiled or not


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_leg_following_equals_the_array_formulation(seed):
    from bt_synth.engine.leaves import Ports
    from bt_synth.leaves.search import MAX_WAYPOINTS, PartitionSearch
    from bt_synth.observation import ObservationWindow

    rng = np.random.default_rng(seed)
    runs, vehicles = 40, 5
    team = _obstacle_team(rng, runs, vehicles)
    window = ObservationWindow(team, slice(10, 30))
    N = window.n_agents
    # Routes of legs 5-40 m long from near each vehicle: some reached at once, some two legs at once,
    # some finished, some without a route (NaN beyond its length).
    route = np.full((N, MAX_WAYPOINTS, 2), np.nan)
    length = rng.integers(0, 6, N)
    start_x = window.x + rng.normal(size=N) * 5.0
    start_y = window.y + rng.normal(size=N) * 5.0
    steps = rng.choice([3.0, 8.0, 40.0], (N, 6, 2)) * rng.choice([-1.0, 1.0], (N, 6, 2))
    legs = np.stack([start_x, start_y], axis=1)[:, None, :] + np.cumsum(steps, axis=1)
    live = window.alive & (rng.random(N) < 0.9)
    short = np.flatnonzero(live)[:4]                           # two legs of 3 m from where they are
    start_x[short], start_y[short] = window.x[short], window.y[short]
    legs[short] = np.stack([start_x[short], start_y[short]], axis=1)[:, None, :] + np.cumsum(
        np.full((len(short), 6, 2), 2.0), axis=1)
    length[short] = 5
    for a in range(N):
        route[a, :length[a]] = legs[a, :length[a]]
    waypoint = np.minimum(rng.integers(0, 3, N), length)
    waypoint[short] = 0
    results = []
    for compiled in (True, False):                              # compiled, then with numpy arrays
        team.compiled = window.compiled = compiled
        team.cmd_heading.fill(np.nan)
        team.cmd_speed.fill(np.nan)
        team.goal_x.fill(np.nan)
        team.goal_y.fill(np.nan)
        team.search_goal_x.fill(0.0)
        team.search_goal_y.fill(0.0)
        leaf = PartitionSearch.__new__(PartitionSearch)
        leaf.route, leaf.length, leaf.waypoint = route.copy(), length.copy(), waypoint.copy()
        leaf.from_x, leaf.from_y = start_x.copy(), start_y.copy()
        leaf._follow(window, live, Ports("PartitionSearch", {"speed": 2.0}, {}, {}))
        results.append((leaf.waypoint, leaf.from_x, leaf.from_y, team.cmd_heading.copy(), team.cmd_speed.copy(),
                        team.goal_x.copy(), team.goal_y.copy(), team.search_goal_x.copy(),
                        team.search_goal_y.copy()))
    names = ("waypoint", "from x", "from y", "heading", "speed", "goal x", "goal y", "search goal x", "search goal y")
    for name, got, expected in zip(names, *results, strict=True):
        assert got.dtype == expected.dtype, name
        np.testing.assert_array_equal(got, expected, err_msg=name)
    moved = results[0][0] - waypoint
    assert (moved == 0).any() and (moved == 1).any() and (moved == 2).any()


def test_an_observation_runs_compiled_from_compiled_from_agents_unless_told_and_its_windows_follow_it():
    from bt_synth.observation import ObservationWindow

    small, large = two_vehicle_red_team(2, 5), two_vehicle_red_team(COMPILED_FROM // 2, 5)
    assert not Observation(small).compiled and Observation(large).compiled          # the executive's default
    told = Observation(small, compiled=True)                                        # a rollout's
    assert told.compiled and ObservationWindow(told, slice(1, 2)).compiled
    assert not ObservationWindow(Observation(large, compiled=False), slice(0, 3)).compiled
