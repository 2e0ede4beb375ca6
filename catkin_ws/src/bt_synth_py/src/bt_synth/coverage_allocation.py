"""Allocation of the uncovered area among the vehicles of a searching team.

The cooperative search (`bt_synth.leaves.search.PartitionSearch`) splits
the water still to be searched into one share per live vehicle and lets
each vehicle sweep its own share. The split is a *balanced power diagram*
over the uncovered search cells: cell c goes to the live vehicle v that
minimises

    d_v(c) - w_v,   d_v(c) = sqrt((strip_bias * dx)^2 + dy^2)

(dx, dy from the vehicle to the cell centre), where the weights w_v are
adjusted until every vehicle's load, its cells' sweep length plus the
transit to the nearest of them, is about the same. Why this form:

- every cell gets exactly one owner (no two vehicles are sent to the same
  water), and a cell goes to a vehicle near it, so a vehicle starts
  sweeping where it is, from any start position;
- `strip_bias` > 1 stretches the shares north-south, along the search
  lanes, so a share is a few long lane segments rather than a blob (fewer
  turns between lanes);
- the weights equalise finishing times: a vehicle that is far from
  uncovered water, or was diverted, gets less of it;
- re-run on the cells still uncovered and the vehicles still alive, it
  hands a lost vehicle's share to the others, and an early finisher's
  neighbours give it part of theirs. The weights of the last split are the
  warm start of the next, and `bonus` (metres off the cost of cells a
  vehicle is already sweeping) keeps a lane being swept with its sweeper,
  so a replanning moves the borders, not the vehicles.

The balance is found by moving each weight toward balance (a load above
the mean lowers it) with its own step, halved whenever its error changes
sign and grown while it keeps it (each share grows with its own weight, so
this brackets every weight), keeping the most balanced split seen.

The lawnmower ("Z") baseline gets its fairest start here too:
`assign_strips` gives each vehicle one strip so that the longest transit
from the actual start positions is as short as it can be (an assignment
problem, solved exactly for teams of up to eight).

Everything is vectorised over S independent runs: arrays are
(S, V) per vehicle, (S, C) per cell. Plain numpy, no ROS: the same code
serves the rollouts and the executive. The one exception is the weight
updates of a split: eighty of them on arrays of a few hundred entries cost
far more in numpy's per-call overhead than in arithmetic, so they run
compiled (numba, `_balance`), with the operations and the order of the
array formulation, so that the results are the same to the bit.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from bt_synth.compiled import kernel

ITERATIONS = 80        # weight updates per allocation
MAX_VEHICLES = 128     # vehicles of a team one allocation shares out among
STEP_START = 1.0       # first weight step, in cell lengths
STEP_MAX = 8.0         # largest weight step, in cell lengths


def allocate(open_cells: np.ndarray, cell_x: np.ndarray, cell_y: np.ndarray, vx: np.ndarray, vy: np.ndarray,
             live: np.ndarray, *, cell_length: float, strip_bias: float | np.ndarray = 1.0,
             weights: np.ndarray | None = None, bonus: np.ndarray | None = None,
             iterations: int = ITERATIONS) -> tuple[np.ndarray, np.ndarray]:
    """(owner (S, C) int, weights (S, V)): the share of each live vehicle (module docstring).

    open_cells (S, C) bool: the cells to share out; cell_x, cell_y (C,)
    their centres; vx, vy (S, V) the vehicles' positions; live (S, V)
    bool: who takes a share; cell_length: the sweep length of one cell (m);
    strip_bias: scalar or (S, V) stretch of the shares along the lanes;
    weights (S, V): warm start (zeros if None); bonus (S, V, C): metres
    taken off vehicle v's cost of cell c. owner is -1 for a cell that is
    not open or in a run without a live vehicle.
    """
    open_cells = np.asarray(open_cells, dtype=bool)
    live = np.asarray(live, dtype=bool)
    S, C = open_cells.shape
    V = live.shape[1]
    if vx.shape != (S, V) or vy.shape != (S, V):
        raise ValueError(f"vehicle positions must be (S, V) = ({S}, {V}), got {vx.shape} and {vy.shape}")
    if V > MAX_VEHICLES:
        raise ValueError(f"at most {MAX_VEHICLES} vehicles share the area, got {V}")
    bias = np.broadcast_to(np.asarray(strip_bias, dtype=float), (S, V))
    dx = cell_x[None, None, :] - vx[:, :, None]
    dy = cell_y[None, None, :] - vy[:, :, None]
    dist = np.sqrt((bias[:, :, None] * dx) ** 2 + dy ** 2)              # (S, V, C)
    plain = np.hypot(dx, dy)
    base = dist - (0.0 if bonus is None else bonus)
    base = np.where(live[:, :, None], base, np.inf)
    w: np.ndarray = np.zeros((S, V)) if weights is None else np.where(live, np.asarray(weights, dtype=float), 0.0)
    n_open = open_cells.sum(axis=1)                                      # (S,)
    n_live = live.sum(axis=1)
    active = (n_open > 0) & (n_live > 0)
    best_owner, best_w = kernel(_balance)(np.ascontiguousarray(base), np.ascontiguousarray(plain),
                                             np.ascontiguousarray(open_cells), np.ascontiguousarray(live),
                                             np.ascontiguousarray(w), n_live.astype(np.int64), active,
                                             float(cell_length), max(1, int(iterations)))
    best_owner = np.where(open_cells & active[:, None], best_owner, -1)
    return best_owner, best_w


def _balance(base: np.ndarray, plain: np.ndarray, open_cells: np.ndarray, live: np.ndarray, w0: np.ndarray,
             n_live: np.ndarray, active: np.ndarray, cell_length: float,
             iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """The weight updates of `allocate`, compiled: (best owner (S, C), best weights (S, V)).

    A run's split depends on that run alone, so runs are balanced one
    after the other. Every value is computed with the operations, in the
    order, of the array formulation (`tests/python/test_coverage_allocation.py`
    pins it bit for bit): argmin takes the first minimum, the mean load is
    summed in numpy's pairwise order.
    """
    S, V, C = base.shape
    best_owner = np.full((S, C), -1, dtype=np.int64)
    best_w = w0.copy()
    owner = np.empty(C, dtype=np.int64)
    count = np.empty(V, dtype=np.int64)
    transit = np.empty(V)
    load = np.empty(V)
    sign = np.empty(V)
    step_max = STEP_MAX * cell_length
    for s in range(S):
        w = w0[s].copy()
        step = np.full(V, STEP_START * cell_length)
        last_sign = np.zeros(V)
        best_spread = np.inf
        for _ in range(iterations):
            for c in range(C):
                best, pick = base[s, 0, c] - w[0], 0
                if best != best:
                    owner[c] = 0
                    continue
                for v in range(1, V):
                    value = base[s, v, c] - w[v]
                    if value != value:
                        pick = v
                        break
                    if value < best:
                        best, pick = value, v
                owner[c] = pick
            count[:] = 0
            transit[:] = np.inf
            for c in range(C):
                if open_cells[s, c]:
                    v = owner[c]
                    count[v] += 1
                    if plain[s, v, c] < transit[v]:
                        transit[v] = plain[s, v, c]
            for v in range(V):
                if live[s, v]:
                    load[v] = count[v] * cell_length + (transit[v] if count[v] > 0 else 0.0)
                else:
                    load[v] = 0.0
            # The loads' sum in the order of numpy's pairwise summation (V <= MAX_VEHICLES).
            if V < 8:
                total = 0.0
                for v in range(V):
                    total += load[v]
            else:
                r = load[:8].copy()
                i = 8
                while i < V - V % 8:
                    for j in range(8):
                        r[j] += load[i + j]
                    i += 8
                total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
                for k in range(i, V):
                    total += load[k]
            mean = total / max(n_live[s], 1)
            spread = -np.inf
            for v in range(V):
                if live[s, v]:
                    deviation = abs(load[v] - mean)
                    if deviation > spread:
                        spread = deviation
            if active[s] and spread < best_spread:
                best_spread = spread
                best_owner[s, :] = owner
                best_w[s, :] = w
            for v in range(V):
                d = mean - load[v]
                sign[v] = 1.0 if d > 0 else (-1.0 if d < 0 else 0.0)
                step[v] = step[v] * 0.5 if sign[v] * last_sign[v] < 0 else min(step[v] * 1.2, step_max)
                w[v] = w[v] + sign[v] * step[v] if live[s, v] else 0.0
                last_sign[v] = sign[v]
    return best_owner, best_w


def shares(owner: np.ndarray, n_vehicles: int) -> np.ndarray:
    """(S, V) number of cells each vehicle owns."""
    return (owner[:, None, :] == np.arange(n_vehicles)[None, :, None]).sum(axis=2)


# -- the lawnmower baseline's strips -----------------------------------------------------------

EXHAUSTIVE_LIMIT = 8    # teams up to this size get the exact assignment (8! = 40320 orders)


def assign_strips(cost: np.ndarray) -> np.ndarray:
    """(S, V) strip of each vehicle: the assignment minimising the longest, then the total, cost.

    cost (S, V, V): cost[s, v, k] of vehicle v taking strip k (its transit
    to the strip). This is the lawnmower ("Z") search's fair start: every
    strip gets one vehicle and the last to arrive arrives as early as
    possible. Exact (all V! orders) for V <= EXHAUSTIVE_LIMIT; beyond, a
    greedy bottleneck assignment (cheapest remaining pair first).
    """
    cost = np.asarray(cost, dtype=float)
    S, V, _ = cost.shape
    if V <= EXHAUSTIVE_LIMIT:
        orders = np.array(list(_permutations(V)), dtype=np.int64)          # (P, V): vehicle v -> strip
        picked = cost[:, np.arange(V)[None, :], orders]                     # (S, P, V)
        worst, total = picked.max(axis=2), picked.sum(axis=2)
        scale = np.maximum(np.abs(total).max(axis=1, keepdims=True), 1.0) * 4.0
        key = worst * scale + total
        return orders[np.argmin(key, axis=1)]
    out = np.full((S, V), -1, dtype=np.int64)
    for s in range(S):
        c = cost[s].copy()
        for _ in range(V):
            v, k = np.unravel_index(np.argmin(c), c.shape)
            out[s, v] = k
            c[v, :] = np.inf
            c[:, k] = np.inf
    return out


def _permutations(n: int):
    return itertools.permutations(range(n))


# -- one vehicle's route through its share ------------------------------------------------------

TURN_COST = 60.0        # m per rad of heading change when ordering the segments of a route
MAX_GAP_ROWS = 1        # runs of a share in one lane this many rows apart are swept as one segment


def plan_route(own: np.ndarray, lane_x: np.ndarray, row_edges: np.ndarray, x: float, y: float, yaw: float,
               y_low: float, y_high: float) -> np.ndarray:
    """(W, 2) waypoints sweeping a vehicle's share: entry, exit of each lane segment in turn.

    A segment is swept from the outer edge of its first cell to the outer
    edge of its last, in one direction (limited to [y_low, y_high], where
    a vehicle can still turn inside the area). Segments are taken nearest
    first, from the vehicle's pose: distance to the entry end plus
    TURN_COST per radian of turn toward it, then the exit becomes the new
    pose (heading along the lane). Empty share: no waypoint.
    """
    return plan_routes([own], lane_x, row_edges, [x], [y], [yaw], y_low, y_high)[0]


def _route_starts(shares, lane_x, row_edges, x, y, up, y_low, y_high, max_gap):
    """Where each vehicle's greedy sweep of its share begins, compiled, for all the vehicles at once.

    shares (A, lanes, rows) bool; x, y (A,) the vehicles' positions; up
    (A,) whether each one heads north (numpy's sine of its heading >= 0).
    Returns (segments, sx, south, north, on_lane, points, px, py): the
    number of lane segments left to sweep per vehicle (-1 for an empty
    share), their x and south and north ends (A, lanes * rows; zeros past
    each vehicle's count), whether the vehicle was already on a segment and
    the two points of that sweep (A, 2, 2), and where the vehicle stands
    after them. The segments are the share's runs along each lane (runs at most
    `max_gap` rows apart joined), lane by lane and
    rows ascending; a vehicle within half a lane of a segment's line and
    between its ends sweeps on from there the way it heads (the nearest
    such segment, the first of equals), the part behind it stays a segment
    of its own if longer than half a row. Only comparisons, clips and the
    four operations, as in the array formulation (the test's), so the same
    numbers.
    """
    A, L, rows = shares.shape
    cap = L * rows
    segments = np.full(A, -1, dtype=np.int64)
    sx = np.zeros((A, cap))
    south = np.zeros((A, cap))
    north = np.zeros((A, cap))
    on_lane = np.zeros(A, dtype=np.bool_)
    points = np.zeros((A, 2, 2))
    px = np.empty(A)
    py = np.empty(A)
    half = 0.5 * (lane_x[1] - lane_x[0]) if L > 1 else np.inf
    shortest = 0.5 * (row_edges[1] - row_edges[0])
    first = np.empty(cap, dtype=np.int64)
    last = np.empty(cap, dtype=np.int64)
    lane = np.empty(cap, dtype=np.int64)
    for a in range(A):
        m = 0
        for column in range(L):
            previous = -1
            for r in range(rows):
                if not shares[a, column, r]:
                    continue
                if previous >= 0 and r - previous <= max_gap + 1:
                    last[m - 1] = r
                else:
                    lane[m], first[m], last[m] = column, r, r
                    m += 1
                previous = r
        px[a], py[a] = x[a], y[a]
        if m == 0:
            continue
        for k in range(m):
            sx[a, k] = lane_x[lane[k]]
            low = row_edges[first[k]]
            low = low if low >= y_low else y_low
            south[a, k] = low if low <= y_high else y_high
            high = row_edges[last[k] + 1]
            high = high if high >= y_low else y_low
            north[a, k] = high if high <= y_high else y_high
        best, pick = np.inf, -1
        for k in range(m):
            gap = abs(sx[a, k] - x[a])
            if gap < half and south[a, k] <= y[a] and y[a] <= north[a, k] and gap < best:
                best, pick = gap, k
        if pick >= 0:
            on_lane[a] = True
            points[a, 0, 0], points[a, 0, 1] = sx[a, pick], y[a]
            points[a, 1, 0] = sx[a, pick]
            if up[a]:
                points[a, 1, 1] = north[a, pick]
                north[a, pick] = y[a]
            else:
                points[a, 1, 1] = south[a, pick]
                south[a, pick] = y[a]
            px[a], py[a] = points[a, 1, 0], points[a, 1, 1]
            kept = 0
            for k in range(m):
                if north[a, k] - south[a, k] > shortest:
                    sx[a, kept], south[a, kept], north[a, kept] = sx[a, k], south[a, k], north[a, k]
                    kept += 1
            for k in range(kept, m):
                sx[a, k] = south[a, k] = north[a, k] = 0.0
            m = kept
        segments[a] = m
    return segments, sx, south, north, on_lane, points, px, py


def plan_routes(shares: Sequence[np.ndarray], lane_x: np.ndarray, row_edges: np.ndarray, x: Sequence[float],
                y: Sequence[float], yaw: Sequence[float], y_low: float, y_high: float) -> list[np.ndarray]:
    """`plan_route` for several vehicles at once: share k swept from pose (x[k], y[k], yaw[k]).

    A replanning routes every vehicle of a run, and one vehicle's route is a
    short greedy loop (one pick per segment) of small array operations whose
    fixed cost is most of the work; here the loop runs once for all the
    vehicles, step i picking every route's i-th segment in one set of array
    operations over (vehicles, segments, 2) ends (a vehicle with fewer
    segments has the others at an infinite cost, and stops picking). Every
    cost is the same elementwise operation on the same numbers as for one
    vehicle, so each route is the one that vehicle gets alone.
    """
    routes = [np.zeros((0, 2)) for _ in shares]
    if not len(shares):
        return routes
    headings = np.asarray(yaw, dtype=float)
    up = np.sin(headings) >= 0
    segments, sx_all, south, north, on_lane, points, px, py = kernel(_route_starts)(
        np.ascontiguousarray(np.array(shares, dtype=bool)), np.asarray(lane_x, dtype=float),
        np.asarray(row_edges, dtype=float), np.asarray(x, dtype=float), np.asarray(y, dtype=float), up,
        float(y_low), float(y_high), MAX_GAP_ROWS)
    vehicles = np.flatnonzero(segments >= 0)
    if not len(vehicles):
        return routes
    A = len(vehicles)
    count = segments[vehicles]
    n = int(count.max())
    sx = sx_all[vehicles, :n]
    ends = np.stack([south[vehicles, :n], north[vehicles, :n]], axis=2)   # end 0 south, end 1 north
    left = np.arange(n)[None, :] < count[:, None]
    at_x, at_y = px[vehicles], py[vehicles]
    facing = np.where(on_lane, np.where(up, np.pi / 2, -np.pi / 2), headings)[vehicles]
    picked = np.zeros((A, n), dtype=np.int64)                    # the segment of each step
    entered = np.zeros((A, n), dtype=np.int64)                   # and the end it is entered by
    rows = np.arange(A)
    for i in range(n):
        dx = sx[:, :, None] - at_x[:, None, None]
        dy = ends - at_y[:, None, None]
        dist = np.hypot(dx, dy)
        turn = np.abs(np.angle(np.exp(1j * (np.arctan2(dy, dx) - facing[:, None, None]))))
        cost = np.where(left[:, :, None], dist + TURN_COST * np.where(dist > 1.0, turn, 0.0), np.inf)
        k, end = np.divmod(np.argmin(cost.reshape(A, 2 * n), axis=1), 2)
        going = count > i
        k, end = k[going], end[going]
        at = rows[going]
        entry, exit_ = ends[at, k, end], ends[at, k, 1 - end]
        picked[at, i], entered[at, i] = k, end
        left[at, k] = False
        at_x[at], at_y[at] = sx[at, k], exit_
        facing[at] = np.where(exit_ >= entry, np.pi / 2, -np.pi / 2)
    for a, v in enumerate(vehicles.tolist()):
        k, end = picked[a, :count[a]], entered[a, :count[a]]
        first = 2 if on_lane[v] else 0
        route = np.empty((first + 2 * len(k), 2))
        route[:first] = points[v, :first]
        swept = route[first:]
        swept[0::2, 0] = swept[1::2, 0] = sx[a, k]           # entry, then exit, of each segment in turn
        swept[0::2, 1] = ends[a, k, end]
        swept[1::2, 1] = ends[a, k, 1 - end]
        routes[v] = route
    return routes
