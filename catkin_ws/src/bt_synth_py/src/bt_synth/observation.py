"""What a team's leaves know about the world: per-agent observation arrays.

Leaves (conditions and actions) never see the simulator. They see an
`Observation`: flat numpy arrays with one entry per *agent*, an agent being
one vehicle of the team in one of S independent runs (agent `a` is vehicle
`a % team_size` of the team in run `a // team_size`). The same leaves then
serve the batched rollouts (S runs of one scenario, built here from the
batch world's numpy outputs) and the rospy executive (S = 1, built from the
fleet topics), because both fill the same `WorldSnapshot`.

What an agent observes, and nothing more:

- its own state (pose, speed, depth, survival, strikes left, energy), its
  home point (the scenario's start pose) and where it actually began
  (`start_x`, `start_y`: its position in the first update in which it is
  alive, NaN before; it differs from home when the scenario randomises
  the starts);
- its sonar contacts, nearest first (kind, range, bearing, position,
  radius), with the velocity of vehicle contacts estimated by differencing
  consecutive observations of the same contact;
- its team over acoustic comms (range `comms_range`): teammates' positions
  and search goals, and their classifications of the contacts it holds
  (`contact_shared_kind`, what JudgeTargetType reads). The team's coverage
  map is treated as shared knowledge (each vehicle's swath record is small
  and is relayed through the team);
- the operating area (a mission fact, not a sensor reading).

The focus contact. The default library's leaves act on one contact, "the
nearest contact the sonar holds". Teammates are known over comms and would
otherwise mask every real target in a formation, so friends come last:
the focus is the nearest held contact not classified FRIEND, and only when
every held contact is a friend, the nearest friend. All focus quantities
are precomputed once per tick here, so a leaf costs a few array operations.

Commands. An observation also carries the team's command channel for this
tick: `cmd_speed`, `cmd_heading`, `cmd_depth` start as NaN ("no command")
and the actions that run write their agents' set-points into them; NaN
speed means the vehicle gets no command this tick, so the simulator's
command-hold limit applies (it stops a vehicle left without commands for
1 s), exactly as on the ROS side. Heading or depth NaN keep the current
set-point. Whoever ticks the tree calls `bt_synth.leaves.finish_commands`
after the tick and before sending the set-points: it applies the vehicles'
own collision avoidance and bounds the turns, once for all agents. Strikes
go through `effectors.strike(agents, targets)`, which the rollout (or the
executive) connects to the world and which answers with the world's strike
result codes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from bt_synth.compiled import kernel
from bt_synth.world_codes import ContactKind, StrikeResult

# The world's codes (bt_synth.world_codes) as plain ints for the array code.
UNKNOWN = int(ContactKind.UNKNOWN)
OBSTACLE = int(ContactKind.OBSTACLE)
FRIEND = int(ContactKind.FRIEND)
ENEMY = int(ContactKind.ENEMY)
KIND_NAMES = {kind.name.lower(): int(kind) for kind in ContactKind}
STRIKE_MISS = int(StrikeResult.MISS)
STRIKE_HIT = int(StrikeResult.HIT)
STRIKE_DESTROYED = int(StrikeResult.DESTROYED)

_FAR = 1.0e9
MAX_TURN_COMMAND = 2.4   # rad: a heading set-point is never farther than this from the current heading
REVERSAL = 2.6           # rad: a turn this large keeps the direction it was started in
# Agents from which an observation runs its compiled passes by default (`Observation.compiled`): below,
# numpy's array formulation, which needs no compilation (the executive's few vehicles, small tests).
# A rollout's observations run them whatever their size.
COMPILED_FROM = 64


def wrap_angle(a):
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def row_min(values: np.ndarray) -> np.ndarray:
    """values.min(axis=1) for a 2-D array (argmin and a gather: about twice as fast on small rows)."""
    return values[np.arange(values.shape[0]), np.argmin(values, axis=1)]


def row_any(flags: np.ndarray) -> np.ndarray:
    """flags.any(axis=1) for a 2-D bool array, the same way."""
    return flags[np.arange(flags.shape[0]), np.argmax(flags, axis=1)]


def _observe_team(x, y, yaw, speed, depth, alive, survival, capacity, energy, count, kind, rng, bearing,
                  cx, cy, radius, vehicle, obstacle, members, friend, unknown, far):
    """The team's per-agent fields of an update, and its focus contacts, in one compiled pass.

    The inputs are the snapshot's (S, V) and (S, V, K) arrays; agent
    s * Vt + v is member v of the team in run s. Every output is what the
    array formulation gives, dtype included: own-state copies, `alive` as
    bool, `valid` = slot < count, ranges of the slots past count set to
    `far`, and the focus slot: the first slot with the smallest key (range,
    + 2 far for a friend, 4 far past count), NaN first as numpy's argmin
    takes it. Returns the fields in the order `Observation.update` unpacks.
    """
    S = x.shape[0]
    Vt = members.shape[0]
    K = kind.shape[2]
    N = S * Vt
    o_x = np.empty(N, dtype=x.dtype)
    o_y = np.empty(N, dtype=y.dtype)
    o_yaw = np.empty(N, dtype=yaw.dtype)
    o_speed = np.empty(N, dtype=speed.dtype)
    o_depth = np.empty(N, dtype=depth.dtype)
    o_survival = np.empty(N, dtype=survival.dtype)
    o_energy = np.empty(N, dtype=energy.dtype)
    o_alive = np.empty(N, dtype=np.bool_)
    o_capacity = np.empty(N, dtype=capacity.dtype)
    valid = np.empty((N, K), dtype=np.bool_)
    o_kind = np.empty((N, K), dtype=kind.dtype)
    o_range = np.empty((N, K), dtype=rng.dtype)
    o_bearing = np.empty((N, K), dtype=bearing.dtype)
    o_cx = np.empty((N, K), dtype=cx.dtype)
    o_cy = np.empty((N, K), dtype=cy.dtype)
    o_radius = np.empty((N, K), dtype=radius.dtype)
    o_vehicle = np.empty((N, K), dtype=vehicle.dtype)
    o_obstacle = np.empty((N, K), dtype=obstacle.dtype)
    slot = np.empty(N, dtype=np.int64)
    has = np.empty(N, dtype=np.bool_)
    f_slot = np.empty(N, dtype=np.int64)
    f_range = np.empty(N, dtype=rng.dtype)
    f_bearing = np.empty(N, dtype=bearing.dtype)
    f_kind = np.empty(N, dtype=kind.dtype)
    f_x = np.empty(N, dtype=cx.dtype)
    f_y = np.empty(N, dtype=cy.dtype)
    f_radius = np.empty(N, dtype=radius.dtype)
    f_vehicle = np.empty(N, dtype=vehicle.dtype)
    for s in range(S):
        for m in range(Vt):
            v = members[m]
            a = s * Vt + m
            o_x[a] = x[s, v]
            o_y[a] = y[s, v]
            o_yaw[a] = yaw[s, v]
            o_speed[a] = speed[s, v]
            o_depth[a] = depth[s, v]
            o_alive[a] = alive[s, v] != 0
            o_survival[a] = survival[s, v]
            o_capacity[a] = capacity[s, v]
            o_energy[a] = energy[s, v]
            n = count[s, v]
            best = 0
            best_key = 0.0
            for k in range(K):
                ok = k < n
                valid[a, k] = ok
                kd = kind[s, v, k]
                o_kind[a, k] = kd
                r = rng[s, v, k] if ok else far
                o_range[a, k] = r
                o_bearing[a, k] = bearing[s, v, k]
                o_cx[a, k] = cx[s, v, k]
                o_cy[a, k] = cy[s, v, k]
                o_radius[a, k] = radius[s, v, k]
                o_vehicle[a, k] = vehicle[s, v, k]
                o_obstacle[a, k] = obstacle[s, v, k]
                key = (r + 2.0 * far if kd == friend else r) if ok else 4.0 * far
                if k == 0 or (key < best_key and not np.isnan(best_key)) or (np.isnan(key) and not np.isnan(best_key)):
                    best = k
                    best_key = key
            slot[a] = best
            h = valid[a, best]
            has[a] = h
            f_slot[a] = best if h else -1
            f_range[a] = o_range[a, best]
            f_bearing[a] = o_bearing[a, best]
            f_kind[a] = o_kind[a, best] if h else unknown
            f_x[a] = o_cx[a, best]
            f_y[a] = o_cy[a, best]
            f_radius[a] = o_radius[a, best]
            f_vehicle[a] = o_vehicle[a, best] if h else -1
    return (o_x, o_y, o_yaw, o_speed, o_depth, o_alive, o_survival, o_capacity, o_energy, valid, o_kind, o_range,
            o_bearing, o_cx, o_cy, o_radius, o_vehicle, o_obstacle, slot, has, f_slot, f_range, f_bearing, f_kind,
            f_x, f_y, f_radius, f_vehicle)


def _contact_velocity_pass(prev_vehicle, prev_x, prev_y, vehicle, cx, cy, dt, n_vehicles):
    """`Observation._contact_velocities`' (N, K) velocity arrays in one compiled pass, agent by agent.

    Each agent's table of where its sonar put each vehicle last update (one
    entry more for the slots of no vehicle, the last such slot's position
    kept, as numpy's assignment keeps it; NaN: not held), then each slot's
    change over `dt` where the table has its vehicle: the array
    formulation's operations, so the same numbers to the bit.
    """
    N, K = vehicle.shape
    vx = np.zeros((N, K))
    vy = np.zeros((N, K))
    bx = np.empty(n_vehicles + 1)
    by = np.empty(n_vehicles + 1)
    for a in range(N):
        bx[:] = np.nan
        by[:] = np.nan
        for k in range(prev_vehicle.shape[1]):
            v = prev_vehicle[a, k]
            i = v if v >= 0 else n_vehicles
            bx[i] = prev_x[a, k]
            by[i] = prev_y[a, k]
        for k in range(K):
            v = vehicle[a, k]
            i = v if v >= 0 else n_vehicles
            if not np.isnan(bx[i]):
                vx[a, k] = (cx[a, k] - bx[i]) / dt
                vy[a, k] = (cy[a, k] - by[i]) / dt
    return vx, vy


@dataclass
class WorldSnapshot:
    """The raw world facts one observation is built from, for all S runs.

    Vehicle arrays are (S, V) over every vehicle of the scenario; contact
    arrays are (S, V, K), nearest first, `contact_count` (S, V) of them
    valid; `coverage` is the team's visit-count grid (S, ny, nx), row j
    covering y in [y_min + j c, y_min + (j+1) c), or an object whose
    `grid()` returns it (read only if a leaf needs the map this tick);
    `coverage_fraction` (S,) the team's covered fraction, computed from the
    grid when not given.

    `contact_sets`, optional, is the world's own summary of the same
    contacts: a dict of (S, V) uint64 bit sets `held_set`,
    `classified_set`, `enemy_set` (bit v: vehicle v, bit V + o: obstacle
    o), as the C++ batch world reports them. Readers that can use it (the
    rollout's tallies) fall back to the contact arrays when it is None.
    """

    time: float
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    depth: np.ndarray
    alive: np.ndarray
    survival: np.ndarray
    capacity: np.ndarray
    energy: np.ndarray
    contact_count: np.ndarray
    contact_kind: np.ndarray
    contact_range: np.ndarray
    contact_bearing: np.ndarray
    contact_x: np.ndarray
    contact_y: np.ndarray
    contact_radius: np.ndarray
    contact_vehicle: np.ndarray
    contact_obstacle: np.ndarray
    coverage: object = None
    coverage_fraction: np.ndarray | None = None
    contact_sets: dict | None = None


@dataclass(frozen=True)
class TeamLayout:
    """Which vehicles of the scenario the team's agents are, and the mission facts they know."""

    team: str
    n_runs: int
    vehicle_indices: np.ndarray      # (Vt,) indices into the scenario's vehicle list
    n_vehicles: int                  # V, all vehicles of the scenario
    n_obstacles: int
    home_x: np.ndarray               # (Vt,)
    home_y: np.ndarray
    max_speed: np.ndarray            # (Vt,)
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    sonar_range: float
    strike_range: float
    comms_range: float
    swath_half_width: float
    cell_size: float
    target_kinds: np.ndarray         # (V + O,) what this team's sonar classifies each target as

    @property
    def team_size(self) -> int:
        return int(len(self.vehicle_indices))

    @property
    def n_agents(self) -> int:
        return self.n_runs * self.team_size

    @staticmethod
    def from_scenario(scenario, team: str, n_runs: int) -> TeamLayout:
        members = scenario.team_vehicles(team)
        if not members:
            raise ValueError(f"team '{team}' has no vehicles")
        n_obstacles = len(scenario.obstacles)
        a = scenario.area
        kinds = [FRIEND if v.team == team else ENEMY for v in scenario.vehicles] + [OBSTACLE] * n_obstacles
        return TeamLayout(
            team=team, n_runs=n_runs,
            vehicle_indices=np.array([v.index for v in members], dtype=np.int64),
            n_vehicles=len(scenario.vehicles), n_obstacles=n_obstacles,
            home_x=np.array([v.start[0] for v in members]), home_y=np.array([v.start[1] for v in members]),
            max_speed=np.array([v.max_speed for v in members]),
            x_min=a.x_min, x_max=a.x_max, y_min=a.y_min, y_max=a.y_max,
            sonar_range=scenario.sensors.sonar_range, strike_range=scenario.engagement.strike_range,
            comms_range=scenario.sensors.comms_range, swath_half_width=scenario.sensors.swath_half_width,
            cell_size=scenario.coverage.cell_size, target_kinds=np.array(kinds, dtype=np.uint8))


class StrikeChannel:
    """The effector interface: how a Strike leaf asks the world to fire.

    The rollout or the executive supplies `fire(agent_indices, target_vehicles)`
    returning the world's result code per request. Without a world (a leaf
    test) `fire` is a callable the test provides.
    """

    def __init__(self, fire=None):
        self._fire = fire

    def strike(self, agents: np.ndarray, targets: np.ndarray) -> np.ndarray:
        if self._fire is None:
            raise RuntimeError("no strike effector is connected to this observation")
        return np.asarray(self._fire(agents, targets), dtype=np.int64)


class Observation:
    """Per-agent observation arrays of one team for one tick (see the module doc).

    One object lives for a whole run: `update(snapshot)` refreshes the
    sensor fields in place and clears the command channel, while the
    memory that outlives a tick (last commanded speed, navigation goals,
    the previous tick's contacts for velocity estimates) stays.

    Own state, contacts and the focus contact are computed on every
    update. Everything else (teammates and comms links, shared
    classifications, contact velocities, the obstacle-like contacts, the
    coverage map) is worked out the first time a leaf reads it in a tick
    and kept until the next update, so a tree pays only for what its
    leaves look at.

    `compiled`: the update and the leaves use the compiled passes
    (`bt_synth.compiled`) instead of their array formulations, which give
    the same numbers to the bit. By default from `COMPILED_FROM` agents; a
    rollout asks for them at any size (its workers load the kernels once,
    and a population's one-tree windows and small teams tick thousands of
    times), the executive keeps the default, so its few vehicles never wait
    for a compiler.
    """

    # Derived fields computed on first access in a tick: field -> method that sets it.
    _LAZY = {
        "team_x": "_teammates", "team_y": "_teammates", "team_alive": "_teammates", "comms": "_teammates",
        "contact_target": "_shared_kinds", "contact_shared_kind": "_shared_kinds",
        "focus_shared_kind": "_shared_kinds",
        "contact_vx": "_contact_velocities", "contact_vy": "_contact_velocities",
        "focus_vx": "_contact_velocities", "focus_vy": "_contact_velocities",
        "obstacle_like": "_obstacles", "nearest_enemy_range": "_enemies",
        "coverage": "_coverage_grid",
        "boundary_gap": "_boundary_gap", "obstacle_gap": "_obstacle_gap",
    }

    # (N, K) contact fields set by update(), which also keeps the previous tick's.
    contact_vehicle: np.ndarray
    contact_x: np.ndarray
    contact_y: np.ndarray

    def __init__(self, layout: TeamLayout, effectors: StrikeChannel | None = None, *,
                 compiled: bool | None = None):
        self.layout = layout
        lay = layout
        S, Vt = lay.n_runs, lay.team_size
        N = S * Vt
        self.n_agents = N
        self.compiled = N >= COMPILED_FROM if compiled is None else bool(compiled)
        self.n_runs = S
        self.team_size = Vt
        self.agent_run = np.repeat(np.arange(S), Vt)
        self.index_in_team = np.tile(np.arange(Vt), S)
        self.vehicle_index = np.tile(lay.vehicle_indices, S)
        self.home_x = np.tile(lay.home_x, S)
        self.home_y = np.tile(lay.home_y, S)
        self.max_speed = np.tile(lay.max_speed, S)
        self.x_min, self.x_max, self.y_min, self.y_max = lay.x_min, lay.x_max, lay.y_min, lay.y_max
        self.sonar_range = lay.sonar_range
        self.strike_range = lay.strike_range
        self.comms_range = lay.comms_range
        self.swath_half_width = lay.swath_half_width
        self.cell_size = lay.cell_size
        self.effectors = effectors or StrikeChannel()
        idx = lay.vehicle_indices
        contiguous = len(idx) > 0 and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx)))
        self._select = slice(int(idx[0]), int(idx[0]) + len(idx)) if contiguous else idx
        self._members = np.ascontiguousarray(idx, dtype=np.int64)
        self.time = 0.0
        self.dt = 0.0  # time since the previous update
        # Command channel (cleared by update()).
        self.cmd_speed = np.full(N, np.nan)
        self.cmd_heading = np.full(N, np.nan)
        self.cmd_depth = np.full(N, np.nan)
        self.cmd_exempt = np.full(N, -1, dtype=np.int64)  # vehicle an action means to approach
        self.action_code = np.zeros(N, dtype=np.int16)   # which action ran this tick (0: none)
        # Memory across ticks.
        self.last_speed_cmd = np.zeros(N)
        self.turn_side = np.zeros(N)       # sign of the last commanded turn (0: none to speak of)
        self.goal_x = np.full(N, np.nan)
        self.goal_y = np.full(N, np.nan)
        # Search goals, shared with the team (the cooperative search's intent messages).
        self.search_goal_x = np.full(N, np.nan)
        self.search_goal_y = np.full(N, np.nan)
        self.start_x = np.full(N, np.nan)   # where each vehicle began (update())
        self.start_y = np.full(N, np.nan)
        self._unstarted = True              # some vehicle has not begun yet (start_x NaN)
        self.cache: dict = {}   # per-tick derived data leaves share (cleared by update())
        self.static: dict = {}  # derived data that never changes during a run (layouts)
        self._rows = np.arange(N)
        # (contact_vehicle, contact_x, contact_y) of the last update
        self._previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._snapshot: WorldSnapshot | None = None
        self.started = False

    def __getattr__(self, name: str):
        method = Observation._LAZY.get(name)
        if method is None or "_snapshot" not in self.__dict__ or self.__dict__["_snapshot"] is None:
            raise AttributeError(f"'Observation' has no attribute '{name}'")
        getattr(self, method)()
        return self.__dict__[name]

    # -- building -------------------------------------------------------------------------

    def update(self, snap: WorldSnapshot) -> None:
        """Refresh every sensor field from `snap` and clear this tick's commands."""
        for name in Observation._LAZY:
            self.__dict__.pop(name, None)
        if self.started:
            self._previous = (self.contact_vehicle, self.contact_x, self.contact_y)
        self.dt = snap.time - self.time if self.started else 0.0
        self.time = float(snap.time)
        self._snapshot = snap
        K = snap.contact_kind.shape[2]
        self.n_slots = K
        if K and self.compiled:
            (self.x, self.y, self.yaw, self.speed, self.depth, self.alive, self.survival, self.capacity,
             self.energy, valid, self.contact_kind, self.contact_range, self.contact_bearing, self.contact_x,
             self.contact_y, self.contact_radius, self.contact_vehicle, self.contact_obstacle, slot, has,
             self.focus_slot, self.focus_range, self.focus_bearing, self.focus_kind, self.focus_x, self.focus_y,
             self.focus_radius, self.focus_vehicle) = kernel(_observe_team)(
                snap.x, snap.y, snap.yaw, snap.speed, snap.depth, snap.alive, snap.survival, snap.capacity,
                snap.energy, snap.contact_count, snap.contact_kind, snap.contact_range, snap.contact_bearing,
                snap.contact_x, snap.contact_y, snap.contact_radius, snap.contact_vehicle, snap.contact_obstacle,
                self._members, FRIEND, UNKNOWN, _FAR)
            self.contact_valid = valid
            self.has_focus = has
            self._focus_take = (self._rows, slot)
        else:
            self._update_arrays(snap, K)
        if not self.started:
            self.last_speed_cmd = self.speed.copy()
            self.started = True
        # Where each vehicle began: its position in the first update in which it is alive (the
        # executive's view holds a vehicle it has not heard from yet as not alive).
        if self._unstarted:
            first = self.alive & np.isnan(self.start_x)
            if first.any():
                self.start_x[first] = self.x[first]
                self.start_y[first] = self.y[first]
                self._unstarted = bool(np.isnan(self.start_x).any())
        if snap.coverage_fraction is not None:
            self.covered_fraction_run = np.asarray(snap.coverage_fraction, dtype=float)
        elif snap.coverage is None:
            self.covered_fraction_run = np.zeros(self.n_runs)
        else:
            cov = self.coverage
            assert cov is not None   # the snapshot has a coverage grid
            self.covered_fraction_run = (cov > 0).reshape(self.n_runs, -1).mean(axis=1)
        self.covered_fraction = self.covered_fraction_run[self.agent_run]
        self.cmd_speed.fill(np.nan)
        self.cmd_heading.fill(np.nan)
        self.cmd_depth.fill(np.nan)
        self.cmd_exempt.fill(-1)
        self.action_code.fill(0)
        self.cache.clear()

    def _update_arrays(self, snap: WorldSnapshot, K: int) -> None:
        """The array formulation of `_observe_team` (batches too small for the compiled pass to pay)."""
        N, sel = self.n_agents, self._select
        self.x = snap.x[:, sel].reshape(N)
        self.y = snap.y[:, sel].reshape(N)
        self.yaw = snap.yaw[:, sel].reshape(N)
        self.speed = snap.speed[:, sel].reshape(N)
        self.depth = snap.depth[:, sel].reshape(N)
        self.alive = snap.alive[:, sel].reshape(N).astype(bool, copy=False)
        self.survival = snap.survival[:, sel].reshape(N)
        self.capacity = snap.capacity[:, sel].reshape(N)
        self.energy = snap.energy[:, sel].reshape(N)
        count = snap.contact_count[:, sel].reshape(N)
        valid = np.arange(K)[None, :] < count[:, None]
        self.contact_valid = valid
        self.contact_kind = snap.contact_kind[:, sel].reshape(N, K)          # UNKNOWN past count
        self.contact_range = np.where(valid, snap.contact_range[:, sel].reshape(N, K), _FAR)
        self.contact_bearing = snap.contact_bearing[:, sel].reshape(N, K)
        self.contact_x = snap.contact_x[:, sel].reshape(N, K)
        self.contact_y = snap.contact_y[:, sel].reshape(N, K)
        self.contact_radius = snap.contact_radius[:, sel].reshape(N, K)
        self.contact_vehicle = snap.contact_vehicle[:, sel].reshape(N, K)    # -1 past count
        self.contact_obstacle = snap.contact_obstacle[:, sel].reshape(N, K)
        if K == 0:
            self.has_focus = np.zeros(N, dtype=bool)
            self.focus_slot = np.full(N, -1)
            self.focus_range = np.full(N, _FAR)
            zeros = np.zeros(N)
            self.focus_bearing = self.focus_x = self.focus_y = self.focus_radius = zeros
            self.focus_kind = np.zeros(N, dtype=np.int64)
            self.focus_vehicle = np.full(N, -1)
            return
        rng = self.contact_range
        key = np.where(self.contact_kind == FRIEND, rng + 2.0 * _FAR, rng)
        key = np.where(valid, key, 4.0 * _FAR)
        slot = np.argmin(key, axis=1)
        # The focus slot's entries gathered by flat index into the (N, K) arrays.
        flat = self._rows * K + slot
        has = valid.take(flat)
        self.has_focus = has
        self.focus_slot = np.where(has, slot, -1)
        self._focus_take = (self._rows, slot)
        self.focus_range = rng.take(flat)
        self.focus_bearing = self.contact_bearing.take(flat)
        self.focus_kind = np.where(has, self.contact_kind.take(flat), UNKNOWN)
        self.focus_x = self.contact_x.take(flat)
        self.focus_y = self.contact_y.take(flat)
        self.focus_radius = self.contact_radius.take(flat)
        self.focus_vehicle = np.where(has, self.contact_vehicle.take(flat), -1)

    # -- derived on first use -------------------------------------------------------------

    def _teammates(self) -> None:
        snap = self._snapshot
        assert snap is not None   # lazy fields are derived only after an update
        sel = self._select
        self.team_x = snap.x[:, sel]                     # (S, Vt)
        self.team_y = snap.y[:, sel]
        self.team_alive = snap.alive[:, sel].astype(bool, copy=False)
        dx = self.team_x[:, :, None] - self.team_x[:, None, :]
        dy = self.team_y[:, :, None] - self.team_y[:, None, :]
        link = (dx * dx + dy * dy) <= self.comms_range * self.comms_range
        link &= self.team_alive[:, :, None] & self.team_alive[:, None, :]
        self.comms = link                                  # (S, Vt, Vt), diagonal: alive

    def _shared_kinds(self) -> None:
        """contact_shared_kind: own classification, else a teammate's (in comms) of the same target.

        A classification depends only on the target (an obstacle, a vehicle
        of this team or of another), so a teammate that has classified a
        contact knows its kind; what is shared is *whether* a teammate in
        comms has classified it.
        """
        lay = self.layout
        S, Vt, N, K = self.n_runs, self.team_size, self.n_agents, self.n_slots
        n_targets = lay.n_vehicles + lay.n_obstacles
        target = np.where(self.contact_vehicle >= 0, self.contact_vehicle,
                          np.where(self.contact_obstacle >= 0, lay.n_vehicles + self.contact_obstacle, -1))
        target = np.where(self.contact_valid, target, -1)
        self.contact_target = target
        own = self.contact_kind
        unknown = self.contact_valid & (own == UNKNOWN)
        if n_targets == 0 or K == 0 or not unknown.any():
            self.contact_shared_kind: np.ndarray = own
        else:
            classified: np.ndarray = np.zeros((N, n_targets + 1), dtype=bool)   # last column: no target
            cols = np.where(self.contact_valid & (own != UNKNOWN), target, n_targets)
            classified[np.broadcast_to(self._rows[:, None], (N, K)), cols] = True
            classified = classified[:, :n_targets].reshape(S, Vt, n_targets)
            known = (self.comms[:, :, :, None] & classified[:, None, :, :]).any(axis=2).reshape(N, n_targets)
            told = unknown & known[self._rows[:, None], np.maximum(target, 0)]
            self.contact_shared_kind = np.where(told, lay.target_kinds[np.maximum(target, 0)], own)
        if K:
            self.focus_shared_kind = np.where(self.has_focus, self.contact_shared_kind[self._focus_take], UNKNOWN)
        else:
            self.focus_shared_kind = np.zeros(N, dtype=np.int64)

    def _contact_velocities(self) -> None:
        """Velocity of vehicle contacts: the change since the same contact was seen last update."""
        N, K = self.n_agents, self.n_slots
        vx = np.zeros((N, K))
        vy = np.zeros((N, K))
        if self._previous is not None and self.dt > 0 and K and self.compiled:
            vx, vy = kernel(_contact_velocity_pass)(*self._previous, self.contact_vehicle, self.contact_x,
                                                    self.contact_y, float(self.dt), self.layout.n_vehicles)
        elif self._previous is not None and self.dt > 0 and K:
            # Where each agent's sonar put each vehicle last update (NaN: not held), then a gather.
            V = self.layout.n_vehicles
            prev_vehicle, prev_x, prev_y = self._previous
            table = np.full((2, N, V + 1), np.nan)
            rows = self._rows[:, None]
            prev_held = np.where(prev_vehicle >= 0, prev_vehicle, V)
            table[0, rows, prev_held] = prev_x
            table[1, rows, prev_held] = prev_y
            held = np.where(self.contact_vehicle >= 0, self.contact_vehicle, V)
            before_x = table[0][rows, held]
            before_y = table[1][rows, held]
            seen = ~np.isnan(before_x)
            vx = np.where(seen, (self.contact_x - np.where(seen, before_x, 0.0)) / self.dt, 0.0)
            vy = np.where(seen, (self.contact_y - np.where(seen, before_y, 0.0)) / self.dt, 0.0)
        self.contact_vx = vx
        self.contact_vy = vy
        if K:
            self.focus_vx = np.where(self.has_focus, vx[self._focus_take], 0.0)
            self.focus_vy = np.where(self.has_focus, vy[self._focus_take], 0.0)
        else:
            self.focus_vx = self.focus_vy = np.zeros(N)

    def _obstacles(self) -> None:
        # Contacts that may be obstacles: classified obstacles, and unclassified echoes with an
        # extent (the sonar reports a radius for them; a vehicle is a point echo): an unknown
        # solid object is treated as an obstacle before the dwell has classified it.
        kind = self.contact_kind
        self.obstacle_like = self.contact_valid & ((kind == OBSTACLE)
                                                   | ((kind == UNKNOWN) & (self.contact_radius > 0.0)))

    def _enemies(self) -> None:
        enemy = self.contact_valid & (self.contact_kind == ENEMY)
        self.nearest_enemy_range = (row_min(np.where(enemy, self.contact_range, _FAR)) if self.n_slots
                                    else np.full(self.n_agents, _FAR))

    def _boundary_gap(self) -> None:
        """boundary_gap (N,): distance to the nearest edge of the operating area (negative outside)."""
        self.boundary_gap = np.minimum(np.minimum(self.x - self.x_min, self.x_max - self.x),
                                       np.minimum(self.y - self.y_min, self.y_max - self.y))

    def _obstacle_gap(self) -> None:
        """obstacle_gap (N,): distance to the edge of the nearest obstacle-like contact (far if none)."""
        self.obstacle_gap = (row_min(np.where(self.obstacle_like, self.contact_range, _FAR)) if self.n_slots
                             else np.full(self.n_agents, _FAR))

    def _coverage_grid(self) -> None:
        snap = self._snapshot
        assert snap is not None   # lazy fields are derived only after an update
        source = snap.coverage
        if source is None:
            self.coverage: np.ndarray | None = None
        else:
            self.coverage = source.grid() if hasattr(source, "grid") else np.asarray(source)

    # -- helpers for leaves ---------------------------------------------------------------

    def obstacle_ahead(self, distance, half_angle) -> np.ndarray:
        """(N,) True where an obstacle-like contact's edge is within `distance` inside the sector."""
        solid = self.obstacle_like
        if not np.count_nonzero(solid):
            return np.zeros(self.n_agents, dtype=bool)
        rel = np.abs(wrap_angle(self.contact_bearing - self.yaw[:, None]))
        centre = self.contact_range + self.contact_radius
        widen = np.arctan2(self.contact_radius, np.maximum(centre, 1e-6))
        dist = np.asarray(distance)
        half = np.asarray(half_angle)
        if dist.ndim:
            dist = dist[:, None]
        if half.ndim:
            half = half[:, None]
        hit = solid & (self.contact_range <= dist) & (rel <= half + widen)
        return row_any(hit)


    def command(self, agents: np.ndarray, *, speed=None, heading=None, depth=None, code: int = 0,
                exempt=None) -> None:
        """Write set-points for `agents` (bool (N,)); scalars or (N,) arrays; None leaves a field.

        `exempt` names, per agent, a vehicle the action means to approach (a
        pursuit or tracking target) for the collision avoidance applied when
        the tick is finished (`bt_synth.leaves.finish_commands`).
        """
        if speed is not None:
            np.copyto(self.cmd_speed, speed, where=agents)
            np.copyto(self.last_speed_cmd, speed, where=agents)
        if heading is not None:
            np.copyto(self.cmd_heading, heading, where=agents)
            np.copyto(self.cmd_exempt, -1 if exempt is None else exempt, where=agents)
        if depth is not None:
            np.copyto(self.cmd_depth, depth, where=agents)
        if code:
            self.action_code[agents] = code

    def bound_turns(self) -> None:
        """Make every heading set-point of this tick a bounded turn that keeps its direction.

        A set-point is given as a turn from the current heading of at most
        MAX_TURN_COMMAND, and a turn of more than REVERSAL keeps the direction
        it was started in: a heading loop that wraps its error to (-pi, pi]
        cannot tell which way to turn for a set-point behind the vehicle, and
        a set-point that jitters across the stern would make it hesitate
        between the two.
        """
        given = ~np.isnan(self.cmd_heading)
        if not np.count_nonzero(given):
            return
        turn = wrap_angle(np.where(given, self.cmd_heading, self.yaw) - self.yaw)
        keep_side = (np.abs(turn) > REVERSAL) & (self.turn_side != 0) & (np.sign(turn) != self.turn_side)
        turn = np.where(keep_side, turn - np.sign(turn) * 2.0 * np.pi, turn)
        np.copyto(self.turn_side, np.where(np.abs(turn) > 0.1, np.sign(turn), 0.0), where=given)
        bounded = wrap_angle(self.yaw + np.minimum(np.maximum(turn, -MAX_TURN_COMMAND), MAX_TURN_COMMAND))
        np.copyto(self.cmd_heading, bounded, where=given)


class ObservationWindow:
    """Runs r0..r1-1 of a team's `Observation`, seen by a tree instance as an observation of its own.

    A rollout of a population of trees of several shapes ticks one tree
    instance per shape, each on its own block of runs. Ticked on the whole
    observation with a mask, every leaf of every instance would compute
    its arrays for all the population's agents and keep its own; on a
    window it computes them for its block only, so the leaf work of a tick
    is shared out among the shapes instead of multiplied by their number.

    The team's observation is still updated once per tick for everyone;
    `refresh()` (after each update) forgets what the window has read. An
    attribute is read from the observation on first use in a tick (its
    lazy fields are then derived once for all windows) and cut to the
    window: (N,) and (N, K) arrays to the window's agents, (S, ...) arrays
    to its runs, as views, so the set-points and memory an action writes
    land in the team's arrays. What is the window's own: `agent_run`
    (numbered from the window's first run), the per-tick `cache` of the
    conditions, the `static` state of the searches (a run's state is its
    own, so a block of runs keeps it apart) and the strike channel, which
    numbers the window's agents as the team's. The agents never interact
    across runs, so every agent gets the numbers it gets on the whole
    observation, bit for bit.
    """

    # Until __init__ gives the window its own (a read-only default, so that a read before then fails
    # plainly instead of looking itself up again).
    _cuts: Mapping[str, slice] = MappingProxyType({})

    def __init__(self, parent: Observation, runs: slice):
        r0, r1 = int(runs.start), int(runs.stop)
        if not 0 <= r0 < r1 <= parent.n_runs:
            raise ValueError(f"runs {r0}..{r1 - 1} are not runs of an observation of {parent.n_runs}")
        Vt = parent.team_size
        first = r0 * Vt
        self.parent = parent
        self.layout = parent.layout
        self.n_runs = r1 - r0
        self.team_size = Vt
        self.n_agents = self.n_runs * Vt
        self._agents = self.window_agents = slice(first, r1 * Vt)
        self._runs = self.window_runs = slice(r0, r1)
        self._parent_agents = parent.n_agents
        self._parent_runs = parent.n_runs
        self.agent_run = np.repeat(np.arange(self.n_runs), Vt)
        self.x_min, self.x_max, self.y_min, self.y_max = parent.x_min, parent.x_max, parent.y_min, parent.y_max
        self.sonar_range = parent.sonar_range
        self.strike_range = parent.strike_range
        self.comms_range = parent.comms_range
        self.swath_half_width = parent.swath_half_width
        self.cell_size = parent.cell_size
        self.compiled = parent.compiled
        self.effectors = StrikeChannel(lambda agents, targets: parent.effectors.strike(agents + first, targets))
        self.cache: dict = {}
        self.static: dict = {}
        # The cut of each array field read so far (its rows of agents or of runs): the same every tick.
        self._cuts: dict[str, slice] = {}
        self._kept = frozenset(self.__dict__) | {"_kept"}

    def refresh(self) -> None:
        """Forget this tick's reads (call after every update of the team's observation).

        The array fields the window has cut before and the team's
        observation already holds this tick (every field but the lazy ones
        not yet derived) are cut again at once, as their first read would
        cut them: the same views, without a look-up through `__getattr__`
        for each of them in every tick.
        """
        mine, kept, cuts = self.__dict__, self._kept, self._cuts
        for name in [n for n in mine if n not in kept and n not in cuts]:
            del mine[name]
        held = self.parent.__dict__
        for name, cut in cuts.items():
            value = held.get(name)
            if type(value) is np.ndarray:
                mine[name] = value[cut]
            else:
                mine.pop(name, None)
        self.cache.clear()

    def __getattr__(self, name: str):
        cut = self._cuts.get(name)
        if cut is not None:
            value = getattr(self.parent, name)
            if type(value) is np.ndarray:
                value = value[cut]
                self.__dict__[name] = value
                return value
        return self._first_read(name)

    def _first_read(self, name: str):
        """A field read from the team's observation, cut to the window; an array's cut is kept for the next reads."""
        if name.startswith("__"):
            raise AttributeError(name)
        value = getattr(self.parent, name)
        if callable(value):
            # A method of the team's observation would work on all its agents, not the window's.
            raise AttributeError(f"'ObservationWindow' has no method '{name}' (the team's observation's would "
                                 f"work on every agent of the team)")
        if isinstance(value, np.ndarray) and value.ndim:
            cuts: dict[str, slice] = self.__dict__["_cuts"]   # the window's own (read-only before __init__)
            if value.shape[0] == self._parent_agents:
                value = value[self._agents]
                cuts[name] = self._agents
            elif value.shape[0] == self._parent_runs:
                value = value[self._runs]
                cuts[name] = self._runs
            else:
                raise AttributeError(f"observation field '{name}' of shape {value.shape} is neither per agent "
                                     f"nor per run")
        self.__dict__[name] = value
        return value

    obstacle_ahead = Observation.obstacle_ahead
    command = Observation.command
    bound_turns = Observation.bound_turns
