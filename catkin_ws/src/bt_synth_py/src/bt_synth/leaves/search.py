"""Area search: the cooperative searches and the lawnmower ("Z") search they are compared with.

Both sweep the operating area with the sonar swath (2 x `swath_half_width`)
along north-south lanes one swath wide, with line-of-sight guidance (aim
`LOS_AHEAD` metres down the lane, so a lane stays straight after a
disturbance), and both are actions of the library, so a tree may use
either; the paper's §5.1 compares them at equal time and swath. They differ
in who decides which water is swept next.

Cooperative search (`Search`). The team shares its coverage map (visit
counts per map cell, exchanged every `MAP_SHARE_PERIOD` seconds, as an
acoustic modem would) and each vehicle's current lane over acoustic comms.
The map is read in *search cells*: one swath wide (a lane) and half a swath
long. A vehicle that holds a lane sweeps it toward the nearest uncovered
search cell ahead of it, and gives the lane up when no uncovered cell is
left ahead. A vehicle without a lane picks the uncovered search cell that
minimises

    distance + TURN_COST * |heading change|  (+ a penalty beyond `lookahead`)

among the cells of lanes no teammate in comms holds, more than `separation`
from every teammate, outside obstacles and away from enemies it holds on
sonar, and takes that cell's lane in the direction with more uncovered
cells. The turn cost makes it take the neighbouring lane at the end of one
(a lawnmower turn) rather than cross the area. Two vehicles taking the same
lane in one tick: the one with the lower index in the team keeps it and the
other chooses again at once. If the separation rule leaves no cell it is
relaxed. So lanes are never swept
twice on purpose ("no two vehicles on the same cells"), and the pattern
adapts: water left by a vehicle that was slowed down, diverted or lost is
taken up by the others. All agents that choose in a tick do so in one
(agents x cells) array operation. SUCCESS only when no uncovered search cell
is left at all.

Cooperative search by partition (`PartitionSearch`). Instead of each
vehicle picking its next lane greedily, the team's uncovered search cells
are split into balanced shares, one per live vehicle
(`bt_synth.coverage_allocation`: a power diagram whose weights equalise
the shares' sweep time), and each vehicle sweeps its own share lane
segment by lane segment. The split is made again every `replan_period`,
when a teammate is lost, when an obstacle or threat the team now holds
takes cells out, or when a vehicle has swept its share: water left by a
vehicle lost or slowed is taken up by the others. The split and the
routes depend only on what the team shares (map, positions, liveness),
so every vehicle would compute the same plan.

Z search (`ZSearch`). The area is cut into as many vertical strips as the
team has vehicles, each mowed with north-south legs about `lane_spacing`
apart (the strip width divided evenly). Strips are assigned once, at the
first tick of a run, from where the vehicles actually began: the
assignment minimises the longest transit from a start to its strip's
nearest corner (then the total; `coverage_allocation.assign_strips`), and
each vehicle mows its strip from that corner, west to east or east to
west. This is the fairest lawnmower start there is. The pattern does not
adapt: a teammate lost or a detour leaves its gap. Progress survives a
halt, so after an avoidance manoeuvre the vehicle resumes the leg it was
on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar, cast

import numpy as np

from bt_synth import coverage_allocation
from bt_synth.compiled import kernel
from bt_synth.leaves.actions import ArrayOrScalar, distance_to, drive, per_agent, status
from bt_synth.observation import COMPILED_FROM as OBSERVATION_COMPILED_FROM
from bt_synth.observation import ENEMY, Observation, row_any

if TYPE_CHECKING:
    from bt_synth.engine.leaves import LeafSetup, Ports, TickContext

# ZSearch's strip assignment per agent: (strip, reverse, first_end).
StripLayout = tuple[np.ndarray, np.ndarray, np.ndarray]
# ZSearch's lanes per agent: (lanes, spacing, x0, y_lo, y_hi, first_end, reverse).
LaneGeometry = tuple[np.ndarray, np.ndarray, np.ndarray, float, float, np.ndarray, np.ndarray]

COVERED = 0.5           # a search cell counts as covered at this fraction of its map cells
TURN_COST = 60.0        # m per rad of heading change when choosing the next search cell
BEYOND_LOOKAHEAD = 1.0e4
MIN_GOAL_DISTANCE = 20.0  # m; a new goal is never chosen nearer than this
OBSTACLE_MARGIN = 30.0  # m around a held obstacle in which no goal is chosen
THREAT_MARGIN = 90.0    # m around a held enemy in which no goal is chosen
LOS_AHEAD = 30.0        # m, line-of-sight aim distance down a lane
REJOIN_AHEAD = 60.0     # m down the lane at which a vehicle pushed off it aims to rejoin it
LEG_ACCEPT = 10.0       # m, a leg end counts as reached this close (or once passed)
ON_LANE = 0.5           # a vehicle within this many lane widths of the centre line follows it
END_MARGIN = 0.25       # lanes end this many swath widths short of the area edge (room to turn)
EAST_BIAS = 2.0         # m of cost taken off per lane eastward: near-ties go east, consistently
MAP_SHARE_PERIOD = 5.0  # s between two exchanges of the team's coverage map over acoustic comms
START_WAIT = 10.0       # s ZSearch waits at most for every teammate's start position
# Map cells (runs refreshed x map cells) from which search cells are counted compiled
# (`_count_search_cells`), and always on a compiled observation (a rollout's); fewer (the executive's
# one map, small tests) are counted with numpy.
COMPILED_FROM = 50_000


class SearchCells:
    """The search-cell layout over an observation's area and map (made once per run).

    Lanes (columns) are one swath wide, rows half a swath long, both
    stretched slightly so that they tile the area exactly; cell k is
    lane k // rows, row k % rows.
    """

    def __init__(self, obs: Observation) -> None:
        swath = 2.0 * obs.swath_half_width
        width, height = obs.x_max - obs.x_min, obs.y_max - obs.y_min
        self.lanes = max(1, int(np.ceil(width / swath - 1e-9)))
        self.rows = max(1, int(np.ceil(height / (0.5 * swath) - 1e-9)))
        self.lane_width = width / self.lanes
        self.row_height = height / self.rows
        self.lane_x = obs.x_min + (np.arange(self.lanes) + 0.5) * self.lane_width
        self.row_y = obs.y_min + (np.arange(self.rows) + 0.5) * self.row_height
        self.x = np.repeat(self.lane_x, self.rows)
        self.y = np.tile(self.row_y, self.lanes)
        self.lane = np.repeat(np.arange(self.lanes), self.rows)
        self.row = np.tile(np.arange(self.rows), self.lanes)
        self.count = self.lanes * self.rows
        self.end_margin = END_MARGIN * swath
        # Which search-cell row each map row falls in, where each lane's map columns begin, and the
        # map cells of each search cell: made on the first map (_layout_on_map).
        self._map_rows: np.ndarray | None = None
        self._lane_start: np.ndarray | None = None
        self._cells_per: np.ndarray | None = None

    def refresh(self, obs: Observation, runs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((S, lanes, rows) uncovered search cells, (S,) runs with any, as of each run's last map exchange).

        The team's map is exchanged every MAP_SHARE_PERIOD seconds, so a
        run's search cells are worked out from the coverage map only that
        often: when a Search leaf of that run asks (`runs`, bool (S,)) and
        the run's last exchange is at least MAP_SHARE_PERIOD old. Each run
        keeps its own exchange times, so a run's search never depends on the
        other runs of the batch (a run simulated alone or beside others
        searches alike). Rows of runs not asked for may be stale.

        A search cell's fraction is its covered map cells (each map cell
        counted in the search cell its centre falls in) over its map cells,
        in single precision; it is uncovered below COVERED. One compiled
        pass over the map's visit counts does all of it
        (`_count_search_cells`), instead of a boolean copy of the map and a
        dozen array reductions.
        """
        state = obs.static.get("search_cell_state")
        if state is None:
            state = obs.static["search_cell_state"] = (
                np.full(obs.n_runs, -np.inf), np.zeros((obs.n_runs, self.lanes, self.rows), dtype=bool),
                np.zeros(obs.n_runs, dtype=bool))
        times, open_cells, open_runs = state
        now = obs.time
        stale = runs & ~((now - times < MAP_SHARE_PERIOD - 1e-9) & (now >= times))
        which = np.flatnonzero(stale)
        if not len(which):
            return open_cells, open_runs
        cov = obs.coverage
        if cov is None:
            open_cells[which] = True
            open_runs[which] = True
        else:
            if self._map_rows is None:
                self._layout_on_map(obs, cov.shape[1], cov.shape[2])
            assert self._map_rows is not None and self._lane_start is not None and self._cells_per is not None
            if getattr(obs, "compiled", False) or len(which) * cov.shape[1] * cov.shape[2] >= COMPILED_FROM:
                flat, run_stride = _flat_map(cov)
                kernel(_count_search_cells)(flat, run_stride, cov.shape[1], cov.shape[2], which, self._map_rows,
                                            self._lane_start, self.rows, self._cells_per, COVERED, open_cells,
                                            open_runs)
            else:
                self._count_with_arrays(cov, which, open_cells, open_runs)
        times[which] = now
        return open_cells, open_runs

    def _layout_on_map(self, obs: Observation, ny: int, nx: int) -> None:
        """Each map cell (by its centre) in its search-cell row and lane; the map cells per search cell."""
        fx = obs.x_min + (np.arange(nx) + 0.5) * obs.cell_size
        fy = obs.y_min + (np.arange(ny) + 0.5) * obs.cell_size
        lane = np.minimum(((fx - obs.x_min) / self.lane_width).astype(np.int64), self.lanes - 1)
        row = np.minimum(((fy - obs.y_min) / self.row_height).astype(np.int64), self.rows - 1)
        self._map_rows = row
        # Lanes grow with the column (centres left to right): lane l is columns lane_start[l]..lane_start[l+1]-1.
        self._lane_start = np.searchsorted(lane, np.arange(self.lanes + 1), side="left").astype(np.int64)
        per_lane = np.bincount(lane, minlength=self.lanes).astype(np.float32)
        per_row = np.bincount(row, minlength=self.rows).astype(np.float32)
        self._cells_per = np.maximum((per_lane[:, None] * per_row[None, :]).reshape(self.count), np.float32(1.0))

    def _count_with_arrays(self, cov: np.ndarray, which: np.ndarray, open_cells: np.ndarray,
                           open_runs: np.ndarray) -> None:
        """The array formulation of `_count_search_cells` (maps too small for the compiled pass to pay).

        Covered map cells are summed per search cell with 0/1 pooling
        matrices, (rows x ny) @ covered (ny x nx) @ (nx x lanes), in float32:
        integer counts, exactly.
        """
        nx = cov.shape[2]
        assert self._map_rows is not None and self._lane_start is not None and self._cells_per is not None
        pool_rows = (self._map_rows[None, :] == np.arange(self.rows)[:, None]).astype(np.float32)
        lane = np.searchsorted(self._lane_start, np.arange(nx), side="right") - 1
        pool_lanes = (lane[:, None] == np.arange(self.lanes)[None, :]).astype(np.float32)
        counts = pool_rows @ (cov[which] > 0).view(np.uint8).astype(np.float32) @ pool_lanes   # (n, rows, lanes)
        fraction = counts.transpose(0, 2, 1).reshape(len(which), self.count) / self._cells_per
        fresh = (fraction < COVERED).reshape(len(which), self.lanes, self.rows)
        open_cells[which] = fresh
        open_runs[which] = fresh.reshape(len(which), -1).any(axis=1)

    def row_of(self, obs: Observation, y: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(((y - obs.y_min) / self.row_height).astype(np.int64), 0), self.rows - 1)


def _flat_map(cov: np.ndarray) -> tuple[np.ndarray, int]:
    """The (S, ny, nx) map as one contiguous run of cells (a view) and the cells from one run to the next.

    A team's map is a view of the batch's grids, every run's rows whole and
    contiguous, the runs apart by the other teams' grids; seen as one flat
    array the compiled count reads each row as contiguous memory (which a
    strided three-dimensional view does not tell the compiler). A map laid
    out otherwise is copied first.
    """
    S, ny, nx = cov.shape
    size = cov.itemsize
    if (cov.strides[2] != size or cov.strides[1] != nx * size or cov.strides[0] % size
            or cov.strides[0] < ny * nx * size):
        cov = np.ascontiguousarray(cov)
    run_stride = cov.strides[0] // size
    flat = np.lib.stride_tricks.as_strided(cov, shape=((S - 1) * run_stride + ny * nx,), strides=(size,),
                                           writeable=False)
    return flat, run_stride


def _count_search_cells(flat: np.ndarray, run_stride: int, ny: int, nx: int, which: np.ndarray,
                        map_rows: np.ndarray, lane_start: np.ndarray, rows: int, cells_per: np.ndarray,
                        covered_at: float, open_cells: np.ndarray, open_runs: np.ndarray) -> None:
    """For runs `which` of the map (`_flat_map`): open_cells[run, lane, row] and open_runs[run] (compiled).

    The covered map cells are counted column by column over the map rows of
    one search-cell row, then summed over each lane's columns. A search
    cell's covered fraction is float32(covered map cells) / float32(its map
    cells), the single-precision quotient the array formulation (0/1
    pooling matrices) gave; it is open below `covered_at`.
    """
    lanes = lane_start.shape[0] - 1
    counts = np.zeros(lanes * rows, dtype=np.int64)
    column = np.zeros(nx, dtype=np.int32)
    for w in range(which.shape[0]):
        run = which[w]
        counts[:] = 0
        j = 0
        while j < ny:
            row = map_rows[j]
            column[:] = 0
            while j < ny and map_rows[j] == row:
                start = run * run_stride + j * nx
                line = flat[start:start + nx]
                for i in range(nx):
                    column[i] += line[i] > 0
                j += 1
            for lane in range(lanes):
                covered = 0
                for i in range(lane_start[lane], lane_start[lane + 1]):
                    covered += column[i]
                counts[lane * rows + row] += covered
        any_open = False
        for k in range(lanes * rows):
            fraction = np.float32(counts[k]) / cells_per[k]
            is_open = fraction < covered_at
            open_cells[run, k // rows, k % rows] = is_open
            any_open = any_open or is_open
        open_runs[run] = any_open


def _lane_work_left(y, agent_run, lane, direction, open_cells, y_min, y_max, row_height, rows, end_margin,
                    leg_accept):
    """`Search._work_left` agent by agent (compiled): the same row, comparisons and products as its arrays.

    The row is numpy's: the quotient truncated (a value beyond int64, or NaN, as numpy's conversion makes
    it, the smallest int64), then clamped to the rows.
    """
    N = y.shape[0]
    out = np.empty(N, dtype=np.bool_)
    for a in range(N):
        q = (y[a] - y_min) / row_height
        row = int(q) if -9.2e18 < q < 9.2e18 else 0
        row = min(max(row, 0), rows - 1)
        d = direction[a]
        held = max(lane[a], 0)
        run = agent_run[a]
        ahead = False
        for k in range(rows):
            if open_cells[run, held, k] and (k - row) * d > 0:
                ahead = True
                break
        end_y = y_max - end_margin if d > 0 else y_min + end_margin
        at_end = (end_y - y[a]) * d <= leg_accept
        out[a] = ahead or (open_cells[run, held, row] and not at_end)
    return out


def _crowded_cells(cell_x, cell_y, team_x, team_y, run, mates, separation):
    """(M, C): cells nearer than `separation` to a teammate in comms (`mates`, (M, Vt)) of each chooser.

    `Search._choose`'s array formulation agent by agent (compiled), with the C library's hypot as
    numpy's, so the same cells.
    """
    M, Vt = mates.shape
    C = cell_x.shape[0]
    out = np.zeros((M, C), dtype=np.bool_)
    for m in range(M):
        r = run[m]
        limit = separation[m]
        for v in range(Vt):
            if not mates[m, v]:
                continue
            tx, ty = team_x[r, v], team_y[r, v]
            for c in range(C):
                if math.hypot(cell_x[c] - tx, cell_y[c] - ty) < limit:
                    out[m, c] = True
    return out


def _cells(obs: Observation) -> SearchCells:
    """The observation's search-cell layout, made on first use (the area never changes)."""
    cells = obs.static.get("search_cells")
    if cells is None:
        cells = obs.static["search_cells"] = SearchCells(obs)
        n = obs.n_agents
        obs.static["search_lane"] = np.full(n, -1, dtype=np.int64)     # lane held, -1 none
        obs.static["search_dir"] = np.ones(n, dtype=np.int64)          # +1 north, -1 south
        obs.static["search_joined"] = np.zeros(n, dtype=bool)          # the lane held was reached
    return cells


class Search:
    """Search: cooperative search over the team's shared coverage map.

    - Holds a lane and sweeps it, or picks one, as the module docstring
      says; steers at `speed` along the lane (or straight to it).
    - RUNNING while an uncovered search cell remains in the team's map.
    - SUCCESS when none remains (no command is given then).
    - FAILURE for a disabled vehicle.

        <Search speed="2.0" separation="100.0" lookahead="150.0"/>
    """

    code = 0

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        cells = _cells(obs)
        lane, direction = obs.static["search_lane"], obs.static["search_dir"]
        asking = (agents & obs.alive).reshape(obs.n_runs, obs.team_size).any(axis=1)
        open_cells, open_runs = self._open(obs, cells, asking)
        run = obs.agent_run
        any_open = open_runs[run]
        live = agents & obs.alive & any_open
        lane[~obs.alive] = -1
        keeps = live & (lane >= 0) & self._work_left(obs, cells, open_cells, lane, direction)
        lane[live & ~keeps] = -1
        choose = live & (lane < 0)
        if choose.any():
            separation = per_agent(ports["separation"], obs.n_agents)
            for _ in range(obs.team_size):
                # Vehicles that lost a lane to a teammate choose again, knowing its choice.
                self._choose(obs, cells, open_cells, np.flatnonzero(choose), separation, ports["lookahead"])
                lost = self._resolve(obs, choose) & choose
                if not lost.any():
                    break
                choose = lost
        sweeping = live & (lane >= 0)
        # Steer down the lane (line of sight) to its end. Before the lane is first reached,
        # straight to the chosen cell; pushed off it later (an avoidance), back onto it ahead.
        held = np.maximum(lane, 0)
        gx = cells.lane_x[held]
        end_y = np.where(direction > 0, obs.y_max - cells.end_margin, obs.y_min + cells.end_margin)
        on_lane = np.abs(obs.x - gx) <= ON_LANE * cells.lane_width
        joined = obs.static["search_joined"]
        joined |= sweeping & on_lane
        low, high = obs.y_min + cells.end_margin, obs.y_max - cells.end_margin
        along = np.minimum(np.maximum(obs.y + direction * np.where(on_lane, LOS_AHEAD, REJOIN_AHEAD), low), high)
        entry_y = np.where(np.isfinite(obs.search_goal_y), obs.search_goal_y, end_y)
        aim_y = np.where(joined, along, entry_y)
        heading = np.arctan2(aim_y - obs.y, gx - obs.x)
        np.copyto(obs.search_goal_x, np.where(sweeping, gx, np.nan), where=agents)
        np.copyto(obs.search_goal_y, np.where(sweeping & joined, end_y, obs.search_goal_y), where=agents)
        np.copyto(obs.search_goal_y, np.nan, where=agents & ~sweeping)
        drive(obs, sweeping, speed=ports["speed"], heading=heading, code=self.code,
              goal=(gx, np.where(joined, end_y, entry_y)))
        return status(obs.alive & ~any_open, running=obs.alive & any_open)

    @staticmethod
    def _open(obs: Observation, cells: SearchCells, runs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, lanes, rows) uncovered search cells and (S,) runs with any, as of each run's last map exchange."""
        return cells.refresh(obs, runs)

    @staticmethod
    def _work_left(obs: Observation, cells: SearchCells, open_cells: np.ndarray, lane: np.ndarray,
                   direction: np.ndarray) -> np.ndarray:
        """(N,) the lane held still has an uncovered cell ahead, or its current one, short of the end.

        Compiled (`_lane_work_left`) from `observation.COMPILED_FROM` agents, with numpy's arrays below.
        """
        if obs.n_agents >= OBSERVATION_COMPILED_FROM:
            return kernel(_lane_work_left)(obs.y, obs.agent_run, lane, direction, open_cells, obs.y_min, obs.y_max,
                                           cells.row_height, cells.rows, cells.end_margin, LEG_ACCEPT)
        row = cells.row_of(obs, obs.y)
        lane_open = open_cells[obs.agent_run, np.maximum(lane, 0), :]         # (N, rows)
        step = (np.arange(cells.rows)[None, :] - row[:, None]) * direction[:, None]
        end_y = np.where(direction > 0, obs.y_max - cells.end_margin, obs.y_min + cells.end_margin)
        at_end = (end_y - obs.y) * direction <= LEG_ACCEPT
        ahead = row_any(lane_open & (step > 0))
        here = lane_open[np.arange(obs.n_agents), row]
        return ahead | (here & ~at_end)

    @staticmethod
    def _choose(obs: Observation, cells: SearchCells, open_cells: np.ndarray, who: np.ndarray,
                separation: np.ndarray, lookahead: ArrayOrScalar) -> None:
        S, Vt = obs.n_runs, obs.team_size
        M = len(who)
        lane, direction = obs.static["search_lane"], obs.static["search_dir"]
        run = obs.agent_run[who]
        px, py = obs.x[who, None], obs.y[who, None]
        dx = cells.x[None, :] - px
        dy = cells.y[None, :] - py
        dist = np.hypot(dx, dy)                                        # (M, C)
        turn = np.abs(np.angle(np.exp(1j * (np.arctan2(dy, dx) - obs.yaw[who, None]))))
        look = per_agent(lookahead, obs.n_agents)[who, None]
        cost = (dist + TURN_COST * turn + np.where(dist > look, BEYOND_LOOKAHEAD, 0.0)
                - EAST_BIAS * cells.lane[None, :])
        allowed = open_cells[run].reshape(M, cells.count) & (dist > MIN_GOAL_DISTANCE)
        # Lanes held by teammates in comms, and cells near teammates, are left to them.
        slot = obs.index_in_team[who]
        mates = obs.comms[run, slot, :].copy()                         # (M, Vt)
        mates[np.arange(M), slot] = False
        team_lanes = lane.reshape(S, Vt)[run]                          # (M, Vt)
        taken_lane = np.zeros((M, cells.lanes + 1), dtype=bool)
        rows_m = np.repeat(np.arange(M), Vt)
        cols = np.where(mates & (team_lanes >= 0), team_lanes, cells.lanes).ravel()
        taken_lane[rows_m, cols] = True
        taken = taken_lane[:, cells.lane]                              # (M, C)
        sep = separation[who, None]
        if obs.n_agents >= OBSERVATION_COMPILED_FROM:
            crowded = kernel(_crowded_cells)(cells.x, cells.y, obs.team_x, obs.team_y, run, mates, sep[:, 0])
        else:
            near = np.hypot(cells.x[None, None, :] - obs.team_x[run][:, :, None],
                            cells.y[None, None, :] - obs.team_y[run][:, :, None]) < sep[:, :, None]
            crowded = (near & mates[:, :, None]).any(axis=1)
        # Cells inside obstacles held on sonar, and cells near held enemies, are not goals.
        avoid = obs.obstacle_like[who] | (obs.contact_valid[who] & (obs.contact_kind[who] == ENEMY))
        rows, slots = np.nonzero(avoid)
        if len(rows):
            ox = obs.contact_x[who][rows, slots]
            oy = obs.contact_y[who][rows, slots]
            enemy = obs.contact_kind[who][rows, slots] == ENEMY
            limit = np.where(enemy, THREAT_MARGIN, obs.contact_radius[who][rows, slots] + OBSTACLE_MARGIN)
            inside = np.hypot(cells.x[None, :] - ox[:, None], cells.y[None, :] - oy[:, None]) < limit[:, None]
            blocked = np.zeros((M, cells.count), dtype=bool)
            np.logical_or.at(blocked, rows, inside)
            allowed &= ~blocked
        strict = allowed & ~taken & ~crowded
        loose = allowed & ~taken
        pick = np.where(strict.any(axis=1, keepdims=True), strict,
                        np.where(loose.any(axis=1, keepdims=True), loose, allowed))
        best = np.argmin(np.where(pick, cost, np.inf), axis=1)
        found = pick[np.arange(M), best]
        chosen_lane = cells.lane[best]
        chosen_row = cells.row[best]
        # Sweep toward the side of the chosen cell with more uncovered cells (ties: keep going).
        lane_open = open_cells[run, chosen_lane, :]                    # (M, rows)
        north = (lane_open & (np.arange(cells.rows)[None, :] > chosen_row[:, None])).sum(axis=1)
        south = (lane_open & (np.arange(cells.rows)[None, :] < chosen_row[:, None])).sum(axis=1)
        heading_north = np.sin(obs.yaw[who]) >= 0
        go_north = (north > south) | ((north == south) & heading_north)
        lane[who] = np.where(found, chosen_lane, -1)
        direction[who] = np.where(go_north, 1, -1)
        obs.static["search_joined"][who] = False
        # Until the lane is reached the goal is the chosen cell itself; the sweep starts from it.
        obs.search_goal_x[who] = np.where(found, cells.x[best], np.nan)
        obs.search_goal_y[who] = np.where(found, cells.y[best], np.nan)

    @staticmethod
    def _resolve(obs: Observation, choosing: np.ndarray) -> np.ndarray:
        """Two vehicles of a run on one lane: the one with the lower index keeps it; (N,) losers.

        Only runs in which some vehicle is choosing (`choosing`, bool (N,))
        are resolved: a run's lanes change only through its own choices.
        """
        S, Vt = obs.n_runs, obs.team_size
        lane = obs.static["search_lane"].reshape(S, Vt)
        same = (lane[:, :, None] == lane[:, None, :]) & (lane[:, :, None] >= 0)
        lower = np.tril(np.ones((Vt, Vt), dtype=bool), k=-1)           # [i, j]: j < i
        lose = cast(np.ndarray, (same & lower[None] & obs.comms).any(axis=2))   # (S, Vt), not a scalar
        lose &= cast(np.ndarray, choosing.reshape(S, Vt).any(axis=1))[:, None]
        lane[lose] = -1
        return lose.reshape(S * Vt)


class ZSearch:
    """ZSearch: lawnmower search of the vehicle's own strip of the area.

    - Legs run north-south, about `lane_spacing` apart, in the strip of
      the area assigned from the start positions (module docstring).
    - RUNNING while legs remain, at `speed`; SUCCESS after the last leg.
    - FAILURE for a disabled vehicle.

        <ZSearch speed="2.0" lane_spacing="100.0"/>
    """

    code = 0

    def __init__(self, setup: LeafSetup) -> None:
        n = setup.n_agents
        self.waypoint = np.full(n, -1, dtype=np.int64)
        self.from_x = np.zeros(n)
        self.from_y = np.zeros(n)
        self._strip: np.ndarray | None = None   # (N,) strip per agent, once assigned (_layout)
        self._first_seen: float | None = None

    def _layout(self, obs: Observation, lanes: np.ndarray, spacing: np.ndarray,
                x0_of: Callable[[np.ndarray], np.ndarray], y_lo: float, y_hi: float) -> StripLayout | None:
        """(strip, reverse, first_end) per agent, assigned once per run from the start positions.

        The assignment waits until every vehicle of the team has a start
        position (None until then: in the executive, a vehicle not heard
        from yet has none), for at most START_WAIT seconds.
        """
        if self._strip is None:
            S, Vt = obs.n_runs, obs.team_size
            if self._first_seen is None:
                self._first_seen = obs.time
            known = np.isfinite(obs.start_x)
            if not known.all() and obs.time - self._first_seen < START_WAIT:
                return None
            far = 1.0e9                                                       # never heard: any strip
            sx = np.where(known, obs.start_x, far).reshape(S, Vt, 1)
            sy = np.where(known, obs.start_y, far).reshape(S, Vt, 1)
            k = np.arange(Vt)[None, None, :]
            lanes3 = lanes.reshape(S, Vt)[:, :1, None]
            spacing3 = spacing.reshape(S, Vt)[:, :1, None]
            west = x0_of(k) + 0.5 * spacing3
            east = x0_of(k) + (lanes3 - 0.5) * spacing3
            corner = np.stack([np.hypot(sx - cx, sy - cy) for cx in (west, east) for cy in (y_lo, y_hi)])
            best = np.argmin(corner, axis=0)                                # (S, Vt, Vt): 0 WS 1 WN 2 ES 3 EN
            strip = coverage_allocation.assign_strips(corner.min(axis=0))    # (S, Vt)
            pick = np.take_along_axis(best, strip[:, :, None], axis=2)[:, :, 0]
            self._strip = strip.reshape(-1)
            self._reverse = (pick >= 2).reshape(-1)
            self._first_end = (pick % 2).reshape(-1).astype(np.int64)
        return self._strip, self._reverse, self._first_end

    def _geometry(self, obs: Observation, lane_spacing: ArrayOrScalar) -> LaneGeometry | None:
        width = (obs.x_max - obs.x_min) / obs.team_size
        spacing_wanted = per_agent(lane_spacing, obs.n_agents)
        lanes = np.maximum(1, np.ceil(width / spacing_wanted - 1e-9)).astype(np.int64)
        spacing = width / lanes
        end = END_MARGIN * 2.0 * obs.swath_half_width
        y_lo = obs.y_min + end
        y_hi = obs.y_max - end
        layout = self._layout(obs, lanes, spacing, lambda k: obs.x_min + k * width, y_lo, y_hi)
        if layout is None:
            return None
        strip, reverse, first_end = layout
        x0 = obs.x_min + strip * width
        return lanes, spacing, x0, y_lo, y_hi, first_end, reverse

    @staticmethod
    def _point(w: np.ndarray, lanes: np.ndarray, spacing: np.ndarray, x0: np.ndarray, y_lo: float, y_hi: float,
               first_end: np.ndarray, reverse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lane = np.minimum(w // 2, lanes - 1)
        entry = first_end ^ (lane % 2)
        end = np.where(w % 2 == 0, entry, 1 - entry)
        x = x0 + (np.where(reverse, lanes - 1 - lane, lane) + 0.5) * spacing
        y = np.where(end == 0, y_lo, y_hi)
        return x, y

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        geometry = self._geometry(obs, ports["lane_spacing"])
        if geometry is None:                               # waiting for the team's start positions
            return status(np.zeros(obs.n_agents, dtype=bool), running=obs.alive)
        lanes = geometry[0]
        live = agents & obs.alive
        starting = live & (self.waypoint < 0)
        if starting.any():
            # Start at the first lane end, or on the first leg if the vehicle is already on it.
            ex, ey = self._point(np.zeros_like(self.waypoint), *geometry)
            nx, ny = self._point(np.ones_like(self.waypoint), *geometry)
            leg = np.maximum(np.hypot(nx - ex, ny - ey), 1e-9)
            along = ((obs.x - ex) * (nx - ex) + (obs.y - ey) * (ny - ey)) / leg
            lateral = np.abs((obs.x - ex) * (ny - ey) - (obs.y - ey) * (nx - ex)) / leg
            on_leg = (along > -LEG_ACCEPT) & (lateral < 0.5 * geometry[1])
            self.waypoint[starting] = np.where(on_leg, 1, 0)[starting]
            self.from_x[starting] = np.where(on_leg, ex, obs.x)[starting]
            self.from_y[starting] = np.where(on_leg, ey, obs.y)[starting]
        total = 2 * lanes
        w = self.waypoint
        bx, by = self._point(w, *geometry)
        ax, ay = self.from_x, self.from_y
        seg = np.maximum(np.hypot(bx - ax, by - ay), 1e-9)
        ux, uy = (bx - ax) / seg, (by - ay) / seg
        along = (obs.x - ax) * ux + (obs.y - ay) * uy
        arrived = live & (w < total) & ((along >= seg - LEG_ACCEPT) | (distance_to(obs, bx, by) < LEG_ACCEPT))
        if arrived.any():
            self.from_x[arrived] = bx[arrived]
            self.from_y[arrived] = by[arrived]
            self.waypoint[arrived] += 1
            w = self.waypoint
            bx, by = self._point(w, *geometry)
            ax, ay = self.from_x, self.from_y
            seg = np.maximum(np.hypot(bx - ax, by - ay), 1e-9)
            ux, uy = (bx - ax) / seg, (by - ay) / seg
            along = (obs.x - ax) * ux + (obs.y - ay) * uy
        done = w >= total
        aim = np.minimum(np.maximum(along, 0.0) + LOS_AHEAD, seg)
        tx, ty = ax + aim * ux, ay + aim * uy
        heading = np.arctan2(ty - obs.y, tx - obs.x)
        drive(obs, live & ~done, speed=ports["speed"], heading=heading, code=self.code, goal=(bx, by))
        return status(obs.alive & done, running=obs.alive & ~done)



STICKY = 150.0          # m off the allocation cost of the cells ahead on the lane a vehicle sweeps
BLOCK_OBSTACLE = 20.0   # m beyond a held obstacle's radius in which cells are left out of the shares
BLOCK_THREAT = 70.0     # m around a held enemy in which cells are left out of the shares
MAX_WAYPOINTS = 64      # route length kept per vehicle (32 lane segments)


class PartitionSearch:
    """PartitionSearch: cooperative search by a partition of the uncovered area.

    - The team's uncovered search cells (shared map, as for Search) are
      split into one share per live vehicle (`bt_synth.coverage_allocation`,
      a balanced power diagram stretched `strip_bias` times along the
      lanes); each vehicle sweeps its own share, lane segment after lane
      segment (`coverage_allocation.plan_route`), at `speed`, with
      line-of-sight guidance along each leg.
    - The split (and every route) is made again every `replan_period`
      seconds, when a teammate is lost, or when a vehicle has finished its
      route while water is left: a lost or slowed vehicle's share goes to
      the others. Cells near obstacles and enemies held on sonar by the team
      are left out of the shares; cells a teammate is sweeping along a lane
      line count as done before the next map exchange.
    - RUNNING while an uncovered search cell remains; SUCCESS when none
      remains; FAILURE for a disabled vehicle.

    The split and the routes are made for a whole run at once from what the
    team shares (map, positions, liveness), so every vehicle computes the
    same plan; routes are built per vehicle at a replanning only (a short
    loop over lane segments), the legs are followed for all agents in
    array operations.

        <PartitionSearch speed="2.0" replan_period="30.0" strip_bias="2.0"/>
    """

    code = 0

    def __init__(self, setup: LeafSetup) -> None:
        n = setup.n_agents
        self.route = np.full((n, MAX_WAYPOINTS, 2), np.nan)
        self.length = np.zeros(n, dtype=np.int64)
        self.waypoint = np.zeros(n, dtype=np.int64)
        self.from_x = np.zeros(n)
        self.from_y = np.zeros(n)
        self._plan: dict[str, np.ndarray] | None = None

    def _state(self, obs: Observation, cells: SearchCells) -> dict[str, np.ndarray]:
        if self._plan is None:
            S, Vt = obs.n_runs, obs.team_size
            self._plan = {
                "owner": np.full((S, cells.count), -1, dtype=np.int64),
                "weights": np.zeros((S, Vt)),
                "time": np.full(S, -np.inf),
                "live": np.zeros((S, Vt), dtype=bool),
                "blocked": np.zeros((S, cells.count), dtype=bool),
                "swept": np.zeros((S, cells.count), dtype=bool),
            }
            self._edges = obs.y_min + np.arange(cells.rows + 1) * cells.row_height
        return self._plan

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        cells = _cells(obs)
        plan = self._state(obs, cells)
        S, Vt, N = obs.n_runs, obs.team_size, obs.n_agents
        asking = (agents & obs.alive).reshape(S, Vt).any(axis=1)
        open_view, open_runs = Search._open(obs, cells, asking)
        newly = self._block(obs, cells, plan["blocked"], open_view.reshape(S, cells.count))
        self._sweep(obs, cells, plan["swept"])
        work = open_view.reshape(S, cells.count) & ~plan["blocked"] & ~plan["swept"]
        run = obs.agent_run
        live = agents & obs.alive & open_runs[run]
        first = np.argmax(agents.reshape(S, Vt), axis=1) + np.arange(S) * Vt     # a ticked agent of each run
        period = per_agent(ports["replan_period"], N)[first]
        done = self.waypoint >= self.length
        idle = (live & done).reshape(S, Vt).any(axis=1) & work.any(axis=1)
        due = asking & ((obs.time - plan["time"] >= period - 1e-9) | (obs.team_alive != plan["live"]).any(axis=1)
                        | idle | newly)
        if due.any():
            self._replan(obs, cells, plan, np.flatnonzero(due), work, ports)
        self._follow(obs, live, ports)
        any_open = open_runs[run]
        return status(obs.alive & ~any_open, running=obs.alive & any_open)

    def _follow(self, obs: Observation, live: np.ndarray, ports: Ports) -> None:
        """Line-of-sight guidance along the current leg of each live agent's route.

        On a compiled observation (`Observation.compiled`) the legs are
        followed in one compiled pass (`_follow_pass`) and only the
        headings' arctangents are numpy's.
        """
        if obs.compiled:
            bx, by, going, east, north = kernel(_follow_pass)(self.route, self.waypoint, self.length, self.from_x,
                                                              self.from_y, obs.x, obs.y, live, LEG_ACCEPT,
                                                              LOS_AHEAD)
            heading = np.arctan2(north, east)
            np.copyto(obs.search_goal_x, np.where(going, bx, np.nan), where=live)
            np.copyto(obs.search_goal_y, np.where(going, by, np.nan), where=live)
            drive(obs, going, speed=ports["speed"], heading=heading, code=self.code, goal=(bx, by))
            return
        rows = np.arange(obs.n_agents)
        for _ in range(2):
            w = np.minimum(self.waypoint, MAX_WAYPOINTS - 1)
            bx, by = self.route[rows, w, 0], self.route[rows, w, 1]
            ax, ay = self.from_x, self.from_y
            seg = np.maximum(np.hypot(bx - ax, by - ay), 1e-9)
            ux, uy = (bx - ax) / seg, (by - ay) / seg
            along = (obs.x - ax) * ux + (obs.y - ay) * uy
            active = live & (self.waypoint < self.length)
            arrived = active & ((along >= seg - LEG_ACCEPT) | (distance_to(obs, bx, by) < LEG_ACCEPT))
            if not arrived.any():
                break
            self.from_x[arrived] = bx[arrived]
            self.from_y[arrived] = by[arrived]
            self.waypoint[arrived] += 1
        going = live & (self.waypoint < self.length)
        aim = np.minimum(np.maximum(along, 0.0) + LOS_AHEAD, seg)
        tx, ty = ax + aim * ux, ay + aim * uy
        heading = np.arctan2(ty - obs.y, tx - obs.x)
        np.copyto(obs.search_goal_x, np.where(going, bx, np.nan), where=live)
        np.copyto(obs.search_goal_y, np.where(going, by, np.nan), where=live)
        drive(obs, going, speed=ports["speed"], heading=heading, code=self.code, goal=(bx, by))

    @staticmethod
    def _block(obs: Observation, cells: SearchCells, blocked: np.ndarray, open_cells: np.ndarray) -> np.ndarray:
        """Leave out of the shares, for good, the cells near obstacles and enemies the team holds.

        Returns (S,) runs in which an uncovered cell was newly left out (their routes are replanned).
        The cells each run's holdings cover this tick depend on the observation only, so they are
        worked out once per tick for every PartitionSearch node ticking on it (`_held_cells`).
        """
        held = _held_cells(obs, cells)
        newly = np.zeros(obs.n_runs, dtype=bool)
        if held is None:
            return newly
        runs, inside = held
        before = blocked[runs]
        after = before | inside
        blocked[runs] = after
        newly[runs] = ((after & ~before) & open_cells[runs]).any(axis=1)
        return newly

    @staticmethod
    def _sweep(obs: Observation, cells: SearchCells, swept: np.ndarray) -> None:
        """Mark the cells the team's vehicles are sweeping now (on a lane's centre line) as done.

        The shared map lags (it is exchanged every MAP_SHARE_PERIOD s), but
        every vehicle knows where its teammates are: a cell a vehicle runs
        through along its lane's centre is swept whole by its swath, so it
        is nobody's goal any more, even before the next map exchange.
        Which cells those are depends on the observation only: worked out
        once per tick for every PartitionSearch node (`_swept_cells`).
        """
        runs, cell = _swept_cells(obs, cells)
        if len(runs):
            swept[runs, cell] = True

    def _replan(self, obs: Observation, cells: SearchCells, plan: dict[str, np.ndarray], runs: np.ndarray,
                work: np.ndarray, ports: Ports) -> None:
        """A new split of the uncovered cells among the live vehicles of `runs`, and new routes."""
        Vt = obs.team_size
        agents = (runs[:, None] * Vt + np.arange(Vt)[None, :])                 # (R, Vt)
        R = len(runs)
        # The rest of the lane segment a vehicle is sweeping stays with it (cells ahead on its leg).
        bonus = np.zeros((R, Vt, cells.count))
        rows_ = np.arange(obs.n_agents)
        w = np.minimum(self.waypoint, MAX_WAYPOINTS - 1)
        sweeping = (self.waypoint < self.length) & (self.waypoint % 2 == 1)
        bx, by = self.route[rows_, w, 0], self.route[rows_, w, 1]
        lo, hi = np.minimum(obs.y, by), np.maximum(obs.y, by)
        ahead = (sweeping[:, None] & (np.abs(cells.x[None, :] - bx[:, None]) < 0.5 * cells.lane_width)
                 & (cells.y[None, :] >= lo[:, None]) & (cells.y[None, :] <= hi[:, None]))
        bonus[ahead[agents]] = STICKY
        bias = per_agent(ports["strip_bias"], obs.n_agents)[agents]
        owner, weights = coverage_allocation.allocate(
            work[runs], cells.x, cells.y, obs.team_x[runs], obs.team_y[runs], obs.team_alive[runs],
            cell_length=cells.row_height, strip_bias=bias, weights=plan["weights"][runs], bonus=bonus)
        plan["owner"][runs] = owner
        plan["weights"][runs] = weights
        plan["time"][runs] = obs.time
        plan["live"][runs] = obs.team_alive[runs]
        low, high = obs.y_min + cells.end_margin, obs.y_max - cells.end_margin
        shares = [((owner[r] == v) & work[s]).reshape(cells.lanes, cells.rows)
                  for r, s in enumerate(runs) for v in range(Vt)]
        routed = agents.reshape(-1)
        routes = coverage_allocation.plan_routes(shares, cells.lane_x, self._edges, obs.x[routed], obs.y[routed],
                                                 obs.yaw[routed], low, high)
        self.route[routed] = np.nan
        for a, route in zip(routed.tolist(), routes, strict=True):
            route = route[:MAX_WAYPOINTS]
            self.route[a, :len(route)] = route
            self.length[a] = len(route)
        self.waypoint[routed] = 0
        self.from_x[routed], self.from_y[routed] = obs.x[routed], obs.y[routed]


def _held_cells(obs: Observation, cells: SearchCells) -> tuple[np.ndarray, np.ndarray] | None:
    """(runs, (len(runs), C) bool): this tick, the search cells near an obstacle or enemy held in each run.

    Only runs holding one are listed (ascending); None when no run does.
    Kept in the observation's per-tick cache; on a window of a team's
    observation, worked out once per tick for the whole team
    (`_team_wide`) and cut to the window's runs.
    """
    def cut(found, runs: slice):
        if found is None:
            return None
        part = _cut_to_runs(found, runs)
        return part if len(part[0]) else None

    return _team_wide(obs, "partition_held_cells", lambda team: _held_cells_of(team, cells), cut)


def _held_cells_of(obs: Observation, cells: SearchCells) -> tuple[np.ndarray, np.ndarray] | None:
    """The team's held cells (`_held_cells`); compiled (`_held_cells_pass`) on a compiled observation."""
    if obs.compiled:
        runs, inside = kernel(_held_cells_pass)(obs.obstacle_like, obs.contact_valid, obs.contact_kind, obs.alive,
                                                obs.contact_radius, obs.contact_x, obs.contact_y, obs.agent_run,
                                                cells.x, cells.y, ENEMY, BLOCK_THREAT, BLOCK_OBSTACLE)
        return (runs, inside) if len(runs) else None
    avoid = obs.obstacle_like | (obs.contact_valid & (obs.contact_kind == ENEMY))
    rows, slots = np.nonzero(avoid & obs.alive[:, None])
    if not len(rows):
        return None
    enemy = obs.contact_kind[rows, slots] == ENEMY
    limit = np.where(enemy, BLOCK_THREAT, obs.contact_radius[rows, slots] + BLOCK_OBSTACLE)
    dx = cells.x[None, :] - obs.contact_x[rows, slots][:, None]
    dy = cells.y[None, :] - obs.contact_y[rows, slots][:, None]
    # hypot(dx, dy) < limit needs |dx| < limit and |dy| < limit (numpy's hypot is never below the larger
    # of the two, which is a float), so only the few cells in that box around each holding are measured:
    # the same answers as measuring all of them, at a fraction of the hypots.
    inside = (np.abs(dx) < limit[:, None]) & (np.abs(dy) < limit[:, None])
    near_row, near_cell = np.nonzero(inside)
    inside[near_row, near_cell] = np.hypot(dx[near_row, near_cell], dy[near_row, near_cell]) < limit[near_row]
    run = obs.agent_run[rows]                       # ascending: np.nonzero lists rows in order
    new = np.empty(len(run), dtype=bool)
    new[0] = True
    np.not_equal(run[1:], run[:-1], out=new[1:])
    first = np.flatnonzero(new)
    return run[first], np.logical_or.reduceat(inside, first, axis=0)


def _follow_pass(route, waypoint, length, from_x, from_y, x, y, live, accept, ahead):
    """`PartitionSearch._follow`'s array formulation up to the arctangent, agent by agent, in place.

    The formulation looks at the leg ahead of every agent, moves the
    live agents that reached its end on to the next leg, and looks once
    more if any did; an agent that did not reach its end gets the same
    numbers again, so each agent is looked at once more only if it moved
    on. Its leg's end (bx, by), length and direction and the distance
    along it are those of the last look; the start of the leg is its
    start as it is now (the formulation reads it after the moves, as this
    does). Returns bx, by, going (live with route left), and the aim
    point minus the position (east, north) for numpy's arctan2. Maxima and
    minima keep a NaN as numpy's do; `math.hypot` is the C library's, as
    numpy's hypot.
    """
    N = x.shape[0]
    last = route.shape[1] - 1
    out_bx = np.empty(N)
    out_by = np.empty(N)
    going = np.empty(N, dtype=np.bool_)
    east = np.empty(N)
    north = np.empty(N)
    for a in range(N):
        bx = by = seg = ux = uy = along = 0.0
        for _ in range(2):
            w = waypoint[a] if waypoint[a] <= last else last
            bx, by = route[a, w, 0], route[a, w, 1]
            ax, ay = from_x[a], from_y[a]
            h = math.hypot(bx - ax, by - ay)
            seg = h if h >= 1e-9 or h != h else 1e-9
            ux, uy = (bx - ax) / seg, (by - ay) / seg
            along = (x[a] - ax) * ux + (y[a] - ay) * uy
            arrived = (live[a] and waypoint[a] < length[a]
                       and (along >= seg - accept or math.hypot(bx - x[a], by - y[a]) < accept))
            if not arrived:
                break
            from_x[a] = bx
            from_y[a] = by
            waypoint[a] += 1
        going[a] = live[a] and waypoint[a] < length[a]
        m = along if along >= 0.0 or along != along else 0.0
        m = m + ahead
        aim = m if m <= seg or m != m else seg
        east[a] = (from_x[a] + aim * ux) - x[a]
        north[a] = (from_y[a] + aim * uy) - y[a]
        out_bx[a] = bx
        out_by[a] = by
    return out_bx, out_by, going, east, north


def _held_cells_pass(obstacle_like, valid, kind, alive, radius, contact_x, contact_y, agent_run, cell_x, cell_y,
                     enemy, threat_limit, obstacle_margin):
    """`_held_cells_of`'s array formulation in one compiled pass: (runs, (len(runs), C) bool), runs ascending.

    A holding is a live agent's obstacle-like or enemy slot; its limit is
    `threat_limit` for an enemy, else the radius plus `obstacle_margin`; a
    cell is near it when |dx| and |dy| are below the limit and then
    `math.hypot(dx, dy)` (the C library's, which numpy's hypot calls) is,
    dx and dy being the cell's centre minus the contact's position, as in
    the formulation. The runs listed are those holding something.
    """
    N, K = kind.shape
    C = cell_x.shape[0]
    holds = np.zeros(N, dtype=np.bool_)
    for a in range(N):
        if alive[a]:
            for k in range(K):
                if obstacle_like[a, k] or (valid[a, k] and kind[a, k] == enemy):
                    holds[a] = True
                    break
    n_runs = 0
    last = -1
    for a in range(N):
        if holds[a] and agent_run[a] != last:
            last = agent_run[a]
            n_runs += 1
    runs = np.empty(n_runs, dtype=agent_run.dtype)
    inside = np.zeros((n_runs, C), dtype=np.bool_)
    i = -1
    last = -1
    for a in range(N):
        if not holds[a]:
            continue
        if agent_run[a] != last:
            last = agent_run[a]
            i += 1
            runs[i] = last
        for k in range(K):
            if not (obstacle_like[a, k] or (valid[a, k] and kind[a, k] == enemy)):
                continue
            limit = threat_limit if kind[a, k] == enemy else radius[a, k] + obstacle_margin
            px, py = contact_x[a, k], contact_y[a, k]
            for c in range(C):
                dx = cell_x[c] - px
                dy = cell_y[c] - py
                if abs(dx) < limit and abs(dy) < limit and math.hypot(dx, dy) < limit:
                    inside[i, c] = True
    return runs, inside


def _swept_cells(obs: Observation, cells: SearchCells) -> tuple[np.ndarray, np.ndarray]:
    """(runs, cells): the search cells a vehicle sweeps along its lane's centre this tick, runs ascending.

    Per-tick cache; on a window, worked out once for the whole team (`_team_wide`).
    """
    return _team_wide(obs, "partition_swept_cells", lambda team: _swept_cells_of(team, cells), _cut_to_runs)


def _swept_cells_of(obs: Observation, cells: SearchCells) -> tuple[np.ndarray, np.ndarray]:
    lane = np.minimum(np.maximum(((obs.x - obs.x_min) / cells.lane_width).astype(np.int64), 0), cells.lanes - 1)
    centred = np.abs(obs.x - cells.lane_x[lane]) <= 0.15 * cells.lane_width
    along = np.abs(np.sin(obs.yaw)) > 0.9
    inside = (obs.y >= obs.y_min) & (obs.y <= obs.y_max)
    rows = np.flatnonzero(obs.alive & centred & along & inside & (obs.speed > 0.5))
    return obs.agent_run[rows], lane[rows] * cells.rows + cells.row_of(obs, obs.y[rows])


_T = TypeVar("_T")


def _team_wide(obs, key: str, compute: Callable[[Observation], _T], cut: Callable[[_T, slice], _T]) -> _T:
    """What `compute` derives from a team's observation this tick, kept in the per-tick cache under `key`.

    On a window of the team's observation (`observation.ObservationWindow`,
    one shape of a population on its block of runs), it is computed once
    per tick on the team's observation, for every run, and cut to the
    window's runs (`cut`), so the shapes of a population that ask for it
    in a tick share one computation. Every run's part depends on that
    run's agents alone, so the window gets what it would compute itself.
    """
    cache = obs.cache
    if key in cache:
        return cache[key]
    team = getattr(obs, "parent", None)
    if team is None:
        found = compute(obs)
    else:
        whole = team.cache[key] if key in team.cache else team.cache.setdefault(key, compute(team))
        found = cut(whole, obs.window_runs)
    cache[key] = found
    return found


def _cut_to_runs(found: tuple[np.ndarray, np.ndarray], runs: slice) -> tuple[np.ndarray, np.ndarray]:
    """(run, rows) of the whole team (run ascending, a row per entry) cut to `runs`, numbered from its first."""
    run, rows = found
    lo, hi = np.searchsorted(run, [runs.start, runs.stop])
    return run[lo:hi] - runs.start, rows[lo:hi]
