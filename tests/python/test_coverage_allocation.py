"""The cooperative search's allocation of the uncovered area, the lawnmower's strip assignment and a
vehicle's route through its share (bt_synth.coverage_allocation)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from bt_synth import coverage_allocation as ca

LANES, ROWS = 12, 12                        # a 1200 m x 600 m area in 100 m x 50 m search cells
LANE_X = 50.0 + 100.0 * np.arange(LANES)
ROW_EDGES = 50.0 * np.arange(ROWS + 1)
CELL_X = np.repeat(LANE_X, ROWS)
CELL_Y = np.tile(25.0 + 50.0 * np.arange(ROWS), LANES)


def split(open_cells, vx, vy, live, **kw):
    return ca.allocate(open_cells, CELL_X, CELL_Y, vx, vy, live, cell_length=50.0, **kw)


def random_team(rng, S, V, spread=1.0):
    vx = rng.uniform(-200.0 * spread, 1200.0 + 200.0 * spread, (S, V))
    vy = rng.uniform(-100.0 * spread, 600.0 + 100.0 * spread, (S, V))
    return vx, vy


def test_every_open_cell_has_exactly_one_live_owner_and_no_other_cell_has_one():
    rng = np.random.default_rng(1)
    S, V = 8, 6
    open_cells = rng.random((S, LANES * ROWS)) < 0.7
    live = rng.random((S, V)) < 0.8
    live[:, 0] = True
    vx, vy = random_team(rng, S, V)
    owner, _ = split(open_cells, vx, vy, live)
    assert np.all((owner >= 0) == open_cells)
    runs, cells = np.nonzero(open_cells)
    assert live[runs, owner[runs, cells]].all(), "a disabled vehicle was given cells"
    # One owner per cell means the shares are disjoint: no two vehicles are sent to the same cells.
    mine = owner[:, None, :] == np.arange(V)[None, :, None]
    assert (mine.sum(axis=1) == open_cells).all()


@pytest.mark.parametrize("seed", range(5))
def test_shares_are_balanced_from_start_positions_anywhere(seed):
    """Starts in a corner, in a line, outside the area or scattered: every share is near the mean."""
    rng = np.random.default_rng(seed)
    S, V = 4, 6
    open_cells = np.ones((S, LANES * ROWS), dtype=bool)
    vx, vy = random_team(rng, S, V, spread=1.0)
    vx[0], vy[0] = rng.uniform(0, 60, V), rng.uniform(0, 60, V)          # all in the south-west corner
    vx[1], vy[1] = np.linspace(0, 1200, V), np.full(V, 300.0)           # a line across the middle
    owner, _ = split(open_cells, vx, vy, np.ones((S, V), dtype=bool), strip_bias=2.0)
    counts = ca.shares(owner, V)
    assert counts.sum(axis=1).tolist() == [LANES * ROWS] * S
    mean = LANES * ROWS / V
    assert counts.min() >= 0.6 * mean and counts.max() <= 1.4 * mean, counts


def test_a_lost_vehicles_share_goes_to_the_others():
    rng = np.random.default_rng(7)
    S, V = 3, 6
    open_cells = rng.random((S, LANES * ROWS)) < 0.8
    vx, vy = random_team(rng, S, V, spread=0.0)
    live = np.ones((S, V), dtype=bool)
    before, weights = split(open_cells, vx, vy, live)
    lost = 2
    live[:, lost] = False
    after, _ = split(open_cells, vx, vy, live, weights=weights)
    was_its = before == lost
    assert was_its.any()
    assert (after[was_its] >= 0).all() and (after != lost).all()
    assert np.all((after >= 0) == open_cells)
    # The survivors share its cells out among several of them, not one takes all.
    for s in range(S):
        takers = set(after[s][was_its[s]].tolist())
        assert len(takers) >= 2 or was_its[s].sum() <= 4


def test_the_sweep_bonus_keeps_a_lane_with_its_sweeper():
    S, V = 1, 2
    open_cells = np.ones((S, LANES * ROWS), dtype=bool)
    vx, vy = np.array([[590.0, 610.0]]), np.array([[300.0, 300.0]])
    lane6 = (np.arange(LANES * ROWS) // ROWS) == 6
    bonus = np.zeros((S, V, LANES * ROWS))
    bonus[0, 1, lane6] = 150.0
    owner, _ = split(open_cells, vx, vy, np.ones((S, V), dtype=bool), bonus=bonus)
    assert (owner[0, lane6] == 1).all()


def test_no_open_cell_or_no_live_vehicle_gives_no_owner():
    S, V = 2, 3
    open_cells = np.zeros((S, LANES * ROWS), dtype=bool)
    open_cells[1, :10] = True
    live = np.array([[True, True, True], [False, False, False]])
    owner, _ = split(open_cells, np.zeros((S, V)), np.zeros((S, V)), live)
    assert (owner == -1).all()


def test_strip_assignment_minimises_the_longest_then_the_total_transit():
    rng = np.random.default_rng(3)
    S, V = 20, 5
    cost = rng.uniform(0, 1000, (S, V, V))
    strips = ca.assign_strips(cost)
    for s in range(S):
        assert sorted(strips[s].tolist()) == list(range(V))
        best = min(itertools.permutations(range(V)),
                   key=lambda p: (max(cost[s, v, p[v]] for v in range(V)), sum(cost[s, v, p[v]] for v in range(V))))
        got = cost[s, np.arange(V), strips[s]]
        want = cost[s, np.arange(V), list(best)]
        assert got.max() == pytest.approx(want.max()) and got.sum() == pytest.approx(want.sum())


def test_strip_assignment_of_vehicles_at_their_strip_mouths_is_theirs():
    V = 6
    x = 50.0 + 200.0 * np.arange(V)
    corner = 50.0 + 200.0 * np.arange(V)
    cost = np.abs(x[None, :, None] - corner[None, None, :]) + 5.0
    assert ca.assign_strips(cost)[0].tolist() == list(range(V))
    assert ca.assign_strips(np.repeat(cost, 9 // V + 1, axis=0)[:1, ::-1, :])[0].tolist() == list(range(V))[::-1]


def test_greedy_strip_assignment_for_large_teams_is_a_permutation():
    rng = np.random.default_rng(4)
    strips = ca.assign_strips(rng.uniform(0, 1, (2, 10, 10)))
    assert all(sorted(row.tolist()) == list(range(10)) for row in strips)


def test_route_sweeps_every_cell_of_the_share_along_lane_lines():
    rng = np.random.default_rng(5)
    own = rng.random((LANES, ROWS)) < 0.3
    route = ca.plan_route(own, LANE_X, ROW_EDGES, 333.0, 222.0, 0.4, 25.0, 575.0)
    assert len(route) % 2 == 0 and len(route) > 0
    legs = route.reshape(-1, 2, 2)                               # (legs, entry/exit, x/y)
    assert np.all(legs[:, 0, 0] == legs[:, 1, 0]), "a sweep leg that is not along a lane"
    lanes, rows = np.nonzero(own)
    for lane, row in zip(lanes, rows):
        on = legs[np.isclose(legs[:, 0, 0], LANE_X[lane])]
        lo, hi = np.minimum(on[:, 0, 1], on[:, 1, 1]), np.maximum(on[:, 0, 1], on[:, 1, 1])
        centre = 25.0 + 50.0 * row
        assert np.any((lo <= max(centre, 25.0) + 1e-9) & (hi >= min(centre, 575.0) - 1e-9)), (lane, row)
    assert np.all((route[:, 1] >= 25.0) & (route[:, 1] <= 575.0))


def test_route_from_inside_a_segment_sweeps_on_the_way_the_vehicle_heads():
    own = np.zeros((LANES, ROWS), dtype=bool)
    own[3, :] = True
    route = ca.plan_route(own, LANE_X, ROW_EDGES, 352.0, 300.0, np.pi / 2, 25.0, 575.0)
    assert route[0].tolist() == [350.0, 300.0] and route[1].tolist() == [350.0, 575.0]
    assert route[2:].tolist() == [[350.0, 300.0], [350.0, 25.0]] or route[3, 1] == 25.0


def test_empty_share_gives_no_route():
    assert ca.plan_route(np.zeros((LANES, ROWS), dtype=bool), LANE_X, ROW_EDGES, 0, 0, 0, 25, 575).shape == (0, 2)


def lane_segments(own: np.ndarray, max_gap: int = ca.MAX_GAP_ROWS) -> list[tuple[int, int, int]]:
    """(lane, first row, last row) of each run of the share's cells along a lane (own: (lanes, rows) bool),
    as plan_route worked its segments out before they were compiled (`coverage_allocation._route_starts`).

    Runs separated by at most `max_gap` rows that are not in the share are
    joined: sweeping through a short gap is cheaper than turning twice.
    """
    lane, row = np.nonzero(own)                 # lane by lane, rows ascending
    if not len(lane):
        return []
    new = np.empty(len(lane), dtype=bool)        # a run begins here (np.r_ costs more than the work)
    new[0] = True
    np.logical_or(lane[1:] != lane[:-1], row[1:] - row[:-1] > max_gap + 1, out=new[1:])
    starts = np.flatnonzero(new)
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:] - 1
    ends[-1] = len(lane) - 1
    return list(zip(lane[starts].tolist(), row[starts].tolist(), row[ends].tolist(), strict=True))


def _route_start_as_arrays(own: np.ndarray, lane_x: np.ndarray, row_edges: np.ndarray, x: float, y: float,
                           yaw: float, y_low: float, y_high: float) -> tuple | None:
    """Where one vehicle's greedy sweep of its share begins, as plan_route worked it out before it was
    compiled: None for an empty share, else (points so far, segment x, (n, 2) segment ends south/north,
    x, y, heading after them).

    A vehicle already on a segment (within half a lane of its line, between
    its ends) sweeps on from there the way it is heading; those two points
    are the route's first, and the part behind it stays a segment of its own.
    """
    segments = lane_segments(np.asarray(own, dtype=bool))
    if not segments:
        return None
    seg = np.array(segments, dtype=np.int64)
    sx = lane_x[seg[:, 0]]
    south = np.clip(row_edges[seg[:, 1]], y_low, y_high)
    north = np.clip(row_edges[seg[:, 2] + 1], y_low, y_high)
    px, py, heading = float(x), float(y), float(yaw)
    points: list = []
    half = 0.5 * (lane_x[1] - lane_x[0]) if len(lane_x) > 1 else np.inf
    on = np.flatnonzero((np.abs(sx - px) < half) & (south <= py) & (py <= north))
    if len(on):
        k = on[np.argmin(np.abs(sx[on] - px))]
        up = np.sin(heading) >= 0
        points += [(sx[k], py), (sx[k], north[k] if up else south[k])]
        if up:
            north[k] = py
        else:
            south[k] = py
        px, py = points[-1]
        heading = np.pi / 2 if up else -np.pi / 2
        keep = north - south > 0.5 * (row_edges[1] - row_edges[0])
        sx, south, north = sx[keep], south[keep], north[keep]
    return points, sx, np.stack([south, north], axis=1), px, py, heading


def _route_alone(own, lane_x, row_edges, x, y, yaw, y_low, y_high):
    """One vehicle's route as plan_route made it before routes were planned together: a loop of its own."""
    start = _route_start_as_arrays(own, lane_x, row_edges, x, y, yaw, y_low, y_high)
    if start is None:
        return np.zeros((0, 2))
    points, sx, ends, px, py, heading = start
    left = np.ones(len(sx), dtype=bool)
    for _ in range(len(sx)):
        dx = sx[:, None] - px
        dy = ends - py
        dist = np.hypot(dx, dy)
        turn = np.abs(np.angle(np.exp(1j * (np.arctan2(dy, dx) - heading))))
        cost = np.where(left[:, None], dist + ca.TURN_COST * np.where(dist > 1.0, turn, 0.0), np.inf)
        k, end = np.unravel_index(np.argmin(cost), cost.shape)
        entry, exit_ = ends[k, end], ends[k, 1 - end]
        points.append((sx[k], entry))
        points.append((sx[k], exit_))
        left[k] = False
        px, py = sx[k], exit_
        heading = np.pi / 2 if exit_ >= entry else -np.pi / 2
    return np.array(points, dtype=float)


@pytest.mark.parametrize("seed", range(4))
def test_routes_planned_together_are_each_the_route_the_vehicle_gets_alone(seed):
    rng = np.random.default_rng(seed)
    for trial in range(60):
        V = int(rng.integers(1, 9))
        density = rng.choice([0.02, 0.1, 0.3, 0.7])
        shares = [rng.random((LANES, ROWS)) < density for _ in range(V)]
        if trial % 5 == 0:
            shares[0][:] = False                                      # an empty share beside others
        if trial % 6 == 0:
            shares[-1][:] = False
            shares[-1][4, 2:9] = True                                  # one segment, the vehicle on it
        x = rng.choice(LANE_X, V) + rng.normal(size=V) * rng.choice([0.0, 10.0, 80.0])
        y = rng.uniform(-20.0, 620.0, V)
        yaw = rng.uniform(-4.0, 4.0, V)
        if trial % 7 == 0:
            yaw[:] = np.pi / 2
        together = ca.plan_routes(shares, LANE_X, ROW_EDGES, x, y, yaw, 25.0, 575.0)
        assert len(together) == V
        for v in range(V):
            alone = _route_alone(shares[v], LANE_X, ROW_EDGES, x[v], y[v], yaw[v], 25.0, 575.0)
            assert together[v].dtype == alone.dtype and together[v].shape == alone.shape, (trial, v)
            np.testing.assert_array_equal(together[v], alone, err_msg=f"trial {trial}, vehicle {v}")


def _allocate_as_arrays(open_cells, cell_x, cell_y, vx, vy, live, *, cell_length, strip_bias=1.0, weights=None,
                        bonus=None, iterations=ca.ITERATIONS):
    """The balanced power diagram as numpy array expressions over all runs at once (the reference)."""
    S, C = open_cells.shape
    V = live.shape[1]
    bias = np.broadcast_to(np.asarray(strip_bias, dtype=float), (S, V))
    dx = cell_x[None, None, :] - vx[:, :, None]
    dy = cell_y[None, None, :] - vy[:, :, None]
    plain = np.hypot(dx, dy)
    base = np.sqrt((bias[:, :, None] * dx) ** 2 + dy ** 2) - (0.0 if bonus is None else bonus)
    base = np.where(live[:, :, None], base, np.inf)
    w = np.zeros((S, V)) if weights is None else np.where(live, weights, 0.0)
    n_live = live.sum(axis=1)
    active = (open_cells.sum(axis=1) > 0) & (n_live > 0)
    best_owner, best_spread, best_w = np.full((S, C), -1), np.full(S, np.inf), w.copy()
    step, last_sign = np.full((S, V), ca.STEP_START * cell_length), np.zeros((S, V))
    for _ in range(iterations):
        owner = np.argmin(base - w[:, :, None], axis=1)
        mine = (owner[:, None, :] == np.arange(V)[None, :, None]) & open_cells[:, None, :]
        count = mine.sum(axis=2)
        transit = np.where(count > 0, np.where(mine, plain, np.inf).min(axis=2), 0.0)
        load = np.where(live, count * cell_length + transit, 0.0)
        mean = np.where(live, load, 0.0).sum(axis=1) / np.maximum(n_live, 1)
        spread = np.where(live, np.abs(load - mean[:, None]), -np.inf).max(axis=1)
        better = active & (spread < best_spread)
        best_spread = np.where(better, spread, best_spread)
        best_owner[better] = owner[better]
        best_w[better] = w[better]
        sign = np.sign(mean[:, None] - load)
        step = np.where(sign * last_sign < 0, step * 0.5, np.minimum(step * 1.2, ca.STEP_MAX * cell_length))
        w = np.where(live, w + sign * step, 0.0)
        last_sign = sign
    return np.where(open_cells & active[:, None], best_owner, -1), best_w


@pytest.mark.parametrize("V", [1, 3, 6, 8, 11, 20])
@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_balance_gives_bit_for_bit_the_array_formulation(V, seed):
    """The weight updates run compiled, run by run; owners and weights are those of the array
    formulation exactly (rollouts must not move by a bit): losses, warm starts, bonuses, empty runs,
    and teams large enough for numpy's pairwise summation of the loads."""
    rng = np.random.default_rng(100 * V + seed)
    S = 4
    open_cells = rng.random((S, LANES * ROWS)) < rng.uniform(0.2, 1.0)
    if seed:
        open_cells[0] = False                                           # a run with nothing open
    live = rng.random((S, V)) < 0.8
    live[1] = seed != 1                                                 # a run without a live vehicle (seed 1)
    vx, vy = random_team(rng, S, V)
    weights = rng.normal(0.0, 40.0, (S, V)) if seed else None
    bonus = np.where(rng.random((S, V, LANES * ROWS)) < 0.1, 150.0, 0.0)
    bias = rng.uniform(1.0, 3.0, (S, V))
    options = {"cell_length": 50.0, "strip_bias": bias, "weights": weights, "bonus": bonus}
    got = ca.allocate(open_cells, CELL_X, CELL_Y, vx, vy, live, **options)
    want = _allocate_as_arrays(open_cells, CELL_X, CELL_Y, vx, vy, live, **options)
    assert np.array_equal(got[0], want[0])
    assert np.array_equal(got[1], want[1])


def test_lane_segments_join_runs_across_short_gaps_lane_by_lane():
    own = np.zeros((4, 12), dtype=bool)
    own[0, [0, 1, 3, 4]] = True            # a one-row gap: one segment
    own[0, [8, 9]] = True                  # a three-row gap: a new segment
    own[2, [5]] = True
    own[3, [0, 11]] = True
    assert lane_segments(own) == [(0, 0, 4), (0, 8, 9), (2, 5, 5), (3, 0, 0), (3, 11, 11)]
    assert lane_segments(own, max_gap=0) == [(0, 0, 1), (0, 3, 4), (0, 8, 9), (2, 5, 5), (3, 0, 0), (3, 11, 11)]
    assert lane_segments(np.zeros((3, 3), dtype=bool)) == []
