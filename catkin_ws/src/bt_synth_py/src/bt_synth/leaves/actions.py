"""Actions of the default AUV library: observation arrays -> set-points and a status per agent.

An action writes speed / heading / depth set-points for the agents it is
ticked for into the observation's command channel (`Observation.command`)
and returns SUCCESS, FAILURE or RUNNING per agent as an integer array.
Set-points go to the vehicle's own speed and heading loops (the C++
incremental PIDs); an action never touches thrust or rudder.

Design choices:

- Stateful actions are objects made once per tree node (the engine's leaf
  factory, like BT.CPP's one object per XML element), with BT.CPP's
  StatefulActionNode split: `on_start` for agents where the node was IDLE,
  `on_running` where it was RUNNING, `halt` when a parent halts it.
  Stateless ones have a single `tick`.
- A finished action commands nothing more: once it returns SUCCESS or
  FAILURE and nothing else commands the vehicle, the simulator's
  command-hold limit (1 s) stops it. "Keep doing X" is the tree's job
  (a reactive parent ticks the action again).
- Actions that restore safety (`EvadeThreat`, `AvoidObstacle`) need no
  guard in the library, so they must be safe on their own: their heading
  is chosen from a fan of candidates around the one they want, the first
  whose straight run of `lookahead` metres stays inside the operating
  area and clear of every obstacle the vehicle holds on sonar
  (`clear_heading`).
- Every heading set-point is checked against the other vehicles the
  vehicle holds on sonar once the tick is done (`finish_commands`): on a
  collision course the nearest heading that keeps them clear is taken (a
  velocity obstacle), and too close the vehicle heads straight away
  (`deconflict`). This is the vehicle's own last-moment collision
  avoidance, not a tactic; trees cannot switch it off. Obstacles are the
  tree's business (ObstacleAhead, AvoidObstacle).
- A disabled vehicle fails every action and gets no command.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from bt_synth.compiled import kernel
from bt_synth.engine.status import FAILURE, RUNNING, SUCCESS
from bt_synth.leaves.conditions import heading_reference
from bt_synth.observation import (
    REVERSAL,
    STRIKE_DESTROYED,
    STRIKE_HIT,
    Observation,
    row_any,
    wrap_angle,
)

if TYPE_CHECKING:
    from bt_synth.engine.leaves import LeafSetup, Ports, TickContext

# A port value or set-point: a literal, or one value per agent.
ArrayOrScalar = float | np.ndarray

VEHICLE_CLEARANCE = 10.0     # m: nearer than this to another vehicle, head straight away
DECONFLICT_RANGE = 60.0      # m: vehicle contacts nearer than this are checked for collision courses
DECONFLICT_CPA = 15.0        # m: a closest approach nearer than this is a collision course
DECONFLICT_TIME = 20.0       # s: ... if it comes within this time
DECONFLICT_RUN_TIME = 10.0   # s of the new heading that must stay inside the area ...
DECONFLICT_EDGE = 10.0       # m ... this far from its edge
TURN_RATE = 0.3              # rad/s: the vehicles' turn rate in a hard turn (REMUS 100 at 1.5-2.5 m/s)
PREDICT_STEP = 0.5           # s between the predicted positions of a collision course
STARBOARD_BIAS = 5.0         # m of predicted miss a turn to starboard is worth when no way out is clear
ARRIVAL_SPEED_GAIN = 0.05    # 1/s, speed change per metre of distance error while tracking

# Candidate heading offsets (rad) tried by clear_heading, nearest to the wanted heading first.
_FAN = np.array([0.0, 0.3, -0.3, 0.6, -0.6, 0.9, -0.9, 1.2, -1.2, 1.5, -1.5, 1.8, -1.8,
                 2.1, -2.1, 2.4, -2.4, 2.8, -2.8, np.pi])
_PREDICT_TIMES = np.arange(1, round(DECONFLICT_TIME / PREDICT_STEP) + 1) * PREDICT_STEP   # (T,) s ahead
_SWING_LIMIT = TURN_RATE * (_PREDICT_TIMES - 0.5 * PREDICT_STEP)   # (T,) rad: the most a turn swings by then


def status(success: ArrayOrScalar, running: ArrayOrScalar | None = None,
           failure: ArrayOrScalar | None = None) -> np.ndarray:
    """An int8 status array: SUCCESS where `success`, else RUNNING where `running`, else FAILURE."""
    out = np.where(success, SUCCESS, FAILURE if running is None else np.where(running, RUNNING, FAILURE))
    if failure is not None:
        out = np.where(failure, FAILURE, out)
    return np.asarray(out, dtype=np.int8)


def per_agent(value: ArrayOrScalar, n: int, *, copy: bool = False) -> np.ndarray:
    """A scalar or (n,) port value as an (n,) float array (a fresh one with `copy`).

    The hot paths of the leaves call this many times a tick; a scalar
    becomes `np.full`, an array is used as it is, which is several times
    cheaper than broadcasting views.
    """
    if isinstance(value, np.ndarray) and value.shape == (n,):
        return np.array(value, dtype=float) if copy or value.dtype != np.float64 else value
    if isinstance(value, (float, int, np.floating, np.integer)):
        return np.full(n, float(value))
    return np.array(np.broadcast_to(np.asarray(value, dtype=float), (n,)))


def bearing_to(obs: Observation, x: ArrayOrScalar, y: ArrayOrScalar) -> np.ndarray:
    return np.arctan2(y - obs.y, x - obs.x)


def distance_to(obs: Observation, x: ArrayOrScalar, y: ArrayOrScalar) -> np.ndarray:
    return np.hypot(x - obs.x, y - obs.y)


def deconflict(obs: Observation, heading: np.ndarray, speed: ArrayOrScalar,
               exempt: np.ndarray | None = None) -> np.ndarray:
    """The heading changed where it would bring the vehicle too close to another vehicle.

    For each vehicle contact within `DECONFLICT_RANGE` the closest point of
    approach over the next `DECONFLICT_TIME` seconds is predicted from the
    contact's estimated velocity and the own motion the command asks for
    (the turn from the current heading to `heading`, then straight on, at
    `speed`; `_closest_approach`). Where some contact would come nearer than
    `DECONFLICT_CPA`, the heading is replaced by the one nearest to it, from
    a fan of candidates, that keeps every contact at least that far and
    whose next `DECONFLICT_RUN_TIME` seconds stay inside the area (or, if
    none does, the one inside that keeps them farthest): a velocity-obstacle
    manoeuvre; the fan is tried starboard side first, and when no heading is
    clear a turn to starboard is preferred (`STARBOARD_BIAS`), as the rule of
    the road has two vessels meeting head-on both alter to starboard: each
    predicts the other running straight, and without a common side both
    would swerve the same way. A vehicle nearer than `VEHICLE_CLEARANCE` makes the vehicle
    head straight away from it. `exempt` (N,) names one vehicle per agent
    (its pursuit or tracking target, -1 none) left out of the prediction; only
    the too-close rule applies to it.
    """
    near = (obs.contact_vehicle >= 0) & (obs.contact_range < DECONFLICT_RANGE)
    if not np.count_nonzero(near):
        return heading
    rows = np.flatnonzero(row_any(near))
    heading = per_agent(heading, obs.n_agents, copy=True)
    speed = np.maximum(per_agent(speed, obs.n_agents)[rows], 0.3)
    vehicle = near[rows]
    close = vehicle & (obs.contact_range[rows] < VEHICLE_CLEARANCE)
    predicted = vehicle & ~close
    if exempt is not None:
        predicted &= obs.contact_vehicle[rows] != np.asarray(exempt)[rows, None]
    px = obs.contact_x[rows] - obs.x[rows, None]                                 # (M, K)
    py = obs.contact_y[rows] - obs.y[rows, None]
    cvx, cvy = obs.contact_vx[rows], obs.contact_vy[rows]
    # First the heading asked for: only rows on a collision course try the fan.
    wanted = heading[rows]
    yaw, side = obs.yaw[rows], obs.turn_side[rows]
    compiled = obs.compiled
    if compiled:
        contacts = (px, py, cvx, cvy, np.hypot(px, py), predicted)
        miss = _closest_approaches(contacts, np.arange(len(rows)), speed, yaw, _turn(wanted - yaw, side))
    else:
        miss = _closest_approach(px, py, cvx, cvy, speed[:, None], yaw[:, None],
                                 _turn(wanted - yaw, side)[:, None], predicted)
    conflict = miss < DECONFLICT_CPA
    out = wanted.copy()
    if conflict.any():
        c = np.flatnonzero(conflict)
        cand = wanted[c, None] - _FAN[None, :]                                   # (C, F), starboard first
        turn = _turn(cand - yaw[c, None], side[c, None])
        if compiled:
            F = len(_FAN)
            fan_miss = _closest_approaches(contacts, np.repeat(c, F), np.repeat(speed[c], F),
                                           np.repeat(yaw[c], F), turn.reshape(-1)).reshape(turn.shape)
        else:
            fan_miss = _closest_approach(px[c, None, :], py[c, None, :], cvx[c, None, :], cvy[c, None, :],
                                         speed[c, None, None], yaw[c, None, None], turn[:, :, None],
                                         predicted[c, None, :])
        # A way out must not leave the operating area either.
        run = np.maximum(speed[c, None] * DECONFLICT_RUN_TIME, 20.0)
        ex = obs.x[rows[c], None] + run * np.cos(cand)
        ey = obs.y[rows[c], None] + run * np.sin(cand)
        m = DECONFLICT_EDGE
        inside = (ex >= obs.x_min + m) & (ex <= obs.x_max - m) & (ey >= obs.y_min + m) & (ey <= obs.y_max - m)
        clear = (fan_miss >= DECONFLICT_CPA) & inside
        # No way out clear: the farthest miss, a turn to starboard counted STARBOARD_BIAS farther,
        # so two vehicles closing head-on both turn to starboard instead of mirroring each other.
        starboard = turn < 0.0
        score = np.where(inside, fan_miss + STARBOARD_BIAS * starboard, -1.0)
        best = np.where(clear.any(axis=1), np.argmax(clear, axis=1), np.argmax(score, axis=1))
        out[c] = cand[np.arange(len(c)), best]
    # Too close to any vehicle (the exempt one included): head straight away from the nearest.
    if close.any():
        slot = np.argmin(np.where(close, obs.contact_range[rows], np.inf), axis=1)
        too_close = close[np.arange(len(rows)), slot]
        out = np.where(too_close, obs.contact_bearing[rows, slot] + np.pi, out)
    heading[rows] = wrap_angle(out)
    return heading


def finish_commands(obs: Observation) -> None:
    """After a tick: the vehicles' own collision avoidance on every heading set-point, then bounded turns.

    Called once per tick by whoever ticks the tree (the rollout, the
    executive), after the tree and before the set-points go to the vehicles.
    """
    given = ~np.isnan(obs.cmd_heading)
    if np.count_nonzero(given):
        speed = np.where(np.isnan(obs.cmd_speed), obs.speed, obs.cmd_speed)
        steered = deconflict(obs, np.where(given, obs.cmd_heading, obs.yaw), speed, obs.cmd_exempt)
        np.copyto(obs.cmd_heading, steered, where=given)
    obs.bound_turns()


def _turn(change: np.ndarray, side: np.ndarray) -> np.ndarray:
    """The turn a heading change becomes (`Observation.bound_turns`): a reversal keeps the side it was started on."""
    turn = wrap_angle(change)
    flip = (np.abs(turn) > REVERSAL) & (side != 0) & (np.sign(turn) != side)
    return np.where(flip, turn - np.sign(turn) * 2.0 * np.pi, turn)


def _closest_approach(px: np.ndarray, py: np.ndarray, cvx: np.ndarray, cvy: np.ndarray, speed: np.ndarray,
                      yaw: np.ndarray, turn: np.ndarray, counted: np.ndarray) -> np.ndarray:
    """Nearest predicted approach (next DECONFLICT_TIME s) over the `counted` contacts (last axis).

    The own vehicle is predicted turning from its `yaw` by `turn` (rad,
    signed, `_turn`) at `TURN_RATE`, then running straight, at `speed`; a contact runs straight at
    its estimated velocity. The turn matters: a vehicle reversing its course
    sweeps a circle about 15 m across, which a prediction on the new heading
    alone misses (two vehicles turning toward each other 20 m apart, or one
    turning away from a contact closing head-on).
    """
    turn = turn[..., None]                                                       # (..., 1, 1)
    swing = np.sign(turn) * np.minimum(np.abs(turn), _SWING_LIMIT)
    psi = yaw[..., None] + swing                                                 # (..., 1, T)
    step = (speed * PREDICT_STEP)[..., None]
    ox = np.cumsum(step * np.cos(psi), axis=-1)
    oy = np.cumsum(step * np.sin(psi), axis=-1)
    dx = px[..., None] + cvx[..., None] * _PREDICT_TIMES - ox                    # (..., K, T)
    dy = py[..., None] + cvy[..., None] * _PREDICT_TIMES - oy
    miss = np.minimum(np.sqrt(np.min(dx * dx + dy * dy, axis=-1)), np.hypot(px, py))
    miss = np.where(counted, miss, np.inf)
    return np.min(miss, axis=-1)


def _closest_approaches(contacts: tuple, rows: np.ndarray, speed: np.ndarray, yaw: np.ndarray,
                        turn: np.ndarray) -> np.ndarray:
    """`_closest_approach` for Q predicted motions, each against the contacts of one row, compiled.

    `contacts` = (px, py, cvx, cvy, hypot(px, py), counted), each (M, K);
    motion q uses row `rows[q]` of them and its own `speed`, `yaw` and
    `turn` (Q,). The predicted heading swings by `_SWING_LIMIT` until the
    turn is complete and stays there: only the headings of the times before
    (`ramp`) and the final one are distinct, and only those get a cosine
    and a sine, numpy's, as in `_closest_approach` (`_turn_headings` lays
    them out). The compiled pass (`_approach_pass`) does the rest with the
    same operations in the same order, so the misses are the same to the bit.
    """
    px, py, cvx, cvy, distance, counted = contacts
    size = np.abs(turn)
    ramp = np.searchsorted(_SWING_LIMIT, size)             # the limits below the turn's size (NaN: all of them)
    psi = kernel(_turn_headings)(yaw, np.sign(turn), size, ramp, _SWING_LIMIT)
    return kernel(_approach_pass)(px, py, cvx, cvy, distance, counted, np.ascontiguousarray(rows, dtype=np.int64),
                                  speed * PREDICT_STEP, ramp, np.cos(psi), np.sin(psi), _PREDICT_TIMES)


def _turn_headings(yaw, sign, size, ramp, limit):
    """The distinct predicted headings of each motion q, one after the other: yaw + sign * limit[t] for
    the `ramp[q]` times before the turn is complete, then yaw + sign * size (`_closest_approach`'s
    swing, sign * min(size, limit), where it is the limit, then the size)."""
    total = 0
    for q in range(yaw.shape[0]):
        total += ramp[q] + 1
    psi = np.empty(total)
    i = 0
    for q in range(yaw.shape[0]):
        for t in range(ramp[q]):
            psi[i] = yaw[q] + sign[q] * limit[t]
            i += 1
        psi[i] = yaw[q] + sign[q] * size[q]
        i += 1
    return psi


def _approach_pass(px, py, cvx, cvy, distance, counted, rows, step, ramp, cos_psi, sin_psi, times):
    """The arithmetic of `_closest_approach` after its cosines and sines, motion by motion (`_closest_approaches`).

    Motion q's headings are its ramp[q] + 1 entries of `cos_psi`, `sin_psi`
    (`_turn_headings`), the last one for every time from ramp[q] on. The
    own track is the running sum of step * (cos, sin), each contact's
    offset at time t is (p + v t) - track, and a miss is the square root of
    the smallest squared offset, or the distance now if smaller; minima keep
    a NaN, as numpy's do.
    """
    Q = rows.shape[0]
    T = times.shape[0]
    K = px.shape[1]
    out = np.empty(Q)
    ox = np.empty(T)
    oy = np.empty(T)
    first = 0
    for q in range(Q):
        r = rows[q]
        h = step[q]
        n = ramp[q]
        ax = 0.0
        ay = 0.0
        for t in range(T):
            j = first + (t if t < n else n)
            if t == 0:
                ax = h * cos_psi[j]
                ay = h * sin_psi[j]
            else:
                ax = ax + h * cos_psi[j]
                ay = ay + h * sin_psi[j]
            ox[t] = ax
            oy[t] = ay
        first += n + 1
        best = np.inf
        for k in range(K):
            if not counted[r, k]:
                continue
            x0, y0, vx, vy = px[r, k], py[r, k], cvx[r, k], cvy[r, k]
            nearest = np.inf
            for t in range(T):
                dx = x0 + vx * times[t] - ox[t]
                dy = y0 + vy * times[t] - oy[t]
                d = dx * dx + dy * dy
                nearest = nearest if nearest <= d or nearest != nearest else d
            m = np.sqrt(nearest)
            now = distance[r, k]
            m = m if m <= now or m != m else now
            best = best if best <= m or best != best else m
        out[q] = best
    return out


def clear_heading(obs: Observation, wanted: ArrayOrScalar, lookahead: ArrayOrScalar, margin: ArrayOrScalar,
                  rows: np.ndarray | None = None) -> np.ndarray:
    """From a fan around `wanted`, the nearest heading whose run of `lookahead` m stays clear.

    Clear means: the end point lies inside the operating area at least
    `margin` m from its edge, and the segment passes every obstacle-like
    contact at least `margin` m outside its radius. If no candidate is
    clear, the one that misses it by the fewest metres (`_shortfall`) is
    taken. Nearest counts the
    angle from `wanted` plus the turn from the current heading, so of two
    clear ways equally far from `wanted` (along an edge, either way) the one
    the vehicle is already turning to wins and the choice does not flip
    between them from tick to tick (an evading vehicle that did reversed
    through the edge zone until it left the area). Only `rows` (agent
    indices; all if None) are worked out; the other entries keep `wanted`.
    The fan is tried only where `wanted` itself is not clear.
    """
    N = obs.n_agents
    wanted = per_agent(wanted, N, copy=True)
    if rows is None:
        rows = np.arange(N)
    if len(rows) == 0:
        return wanted
    look = per_agent(lookahead, N)
    marg = per_agent(margin, N)
    blocked = _shortfall(obs, rows, wanted[rows, None], look, marg)[:, 0] > 0
    if blocked.any():
        rows = rows[blocked]
        cand = wanted[rows, None] + _FAN[None, :]                    # (M, F)
        short = _shortfall(obs, rows, cand, look, marg)
        cost = np.abs(_FAN)[None, :] + np.abs(wrap_angle(cand - obs.yaw[rows, None]))   # at most 2 pi
        best = np.argmin(np.where(short > 0.0, 100.0 + 10.0 * short, 0.0) + cost, axis=1)
        wanted[rows] = wrap_angle(cand[np.arange(len(rows)), best])
    return wanted


def _shortfall(obs: Observation, rows: np.ndarray, cand: np.ndarray, look: np.ndarray,
               marg: np.ndarray) -> np.ndarray:
    """(M, F): for agents `rows` and candidate headings `cand`, how many metres the run misses being clear by.

    The larger of the end point's shortfall from `marg` inside the area edge
    and the segment's deepest shortfall from `marg` outside an obstacle; 0
    when clear. In metres, so an obstacle passed too close and an edge
    approached too close are weighed alike (a count of violations had the
    edge count double, and a vehicle between an obstacle and the edge chose
    the obstacle).

    On a compiled observation (`Observation.compiled`: a rollout's, not
    the executive's few vehicles) everything after the candidates' cosines
    and sines runs as one compiled pass (`_shortfall_pass`): the fan is
    worked out on a handful of rows per call, where the array
    formulation's two dozen numpy calls cost far more than the arithmetic.
    """
    ux, uy = np.cos(cand), np.sin(cand)
    if obs.compiled:
        return kernel(_shortfall_pass)(obs.x, obs.y, np.ascontiguousarray(rows, dtype=np.int64), ux, uy, look, marg,
                                       obs.x_min, obs.x_max, obs.y_min, obs.y_max, obs.obstacle_like,
                                       obs.contact_x, obs.contact_y, obs.contact_radius)
    look = look[rows, None]
    marg = marg[rows, None]
    px, py = obs.x[rows, None], obs.y[rows, None]
    ex = px + look * ux
    ey = py + look * uy
    edge = np.minimum(np.minimum(ex - obs.x_min, obs.x_max - ex), np.minimum(ey - obs.y_min, obs.y_max - ey))
    short = np.maximum(marg - edge, 0.0)
    solid = obs.obstacle_like[rows]                                     # (M, K)
    if np.count_nonzero(solid):
        # One dense (rows x candidates x slots) block, the slots that are not obstacle-like
        # masked out: a few array operations, however many obstacles the rows hold.
        cx = (obs.contact_x[rows] - px)[:, None, :]
        cy = (obs.contact_y[rows] - py)[:, None, :]
        fx, fy = ux[:, :, None], uy[:, :, None]
        t = np.minimum(np.maximum(cx * fx + cy * fy, 0.0), look[:, :, None])
        dx, dy = cx - t * fx, cy - t * fy
        limit = obs.contact_radius[rows][:, None, :] + marg[:, :, None]
        deep = np.where(solid[:, None, :], limit - np.sqrt(dx * dx + dy * dy), 0.0)
        short = np.maximum(short, deep.max(axis=2))
    return short


def _shortfall_pass(x, y, rows, ux, uy, look, marg, x_min, x_max, y_min, y_max, solid, contact_x, contact_y,
                    contact_radius):
    """`_shortfall`'s arithmetic after the cosines `ux` and sines `uy` of the candidates (M, F), compiled.

    x, y, look, marg: (N,) of every agent; solid, contact_x, contact_y,
    contact_radius: (N, K); row m of the result is agent rows[m]. The same
    operations in the same order as the array formulation (the end point's
    edge distance, then each obstacle-like slot's projection clamped to the
    run, its distance to the run and the shortfall from its radius plus the
    margin), with minima and maxima that keep a NaN as numpy's do; slots
    that are not obstacle-like count 0, as the formulation's `where` makes
    them, and only when the rows hold some obstacle.
    """
    M, F = ux.shape
    K = solid.shape[1]
    out = np.empty((M, F))
    any_solid = False
    for m in range(M):
        for k in range(K):
            if solid[rows[m], k]:
                any_solid = True
    for m in range(M):
        a = rows[m]
        px, py, run, margin = x[a], y[a], look[a], marg[a]
        for f in range(F):
            fx, fy = ux[m, f], uy[m, f]
            ex = px + run * fx
            ey = py + run * fy
            p, q = ex - x_min, x_max - ex
            edge_x = p if p <= q or p != p else q
            p, q = ey - y_min, y_max - ey
            edge_y = p if p <= q or p != p else q
            edge = edge_x if edge_x <= edge_y or edge_x != edge_x else edge_y
            p = margin - edge
            short = p if p >= 0.0 or p != p else 0.0
            if any_solid:
                deepest = -np.inf
                for k in range(K):
                    if solid[a, k]:
                        cx = contact_x[a, k] - px
                        cy = contact_y[a, k] - py
                        t = cx * fx + cy * fy
                        t = t if t >= 0.0 or t != t else 0.0
                        t = t if t <= run or t != t else run
                        dx, dy = cx - t * fx, cy - t * fy
                        deep = (contact_radius[a, k] + margin) - np.sqrt(dx * dx + dy * dy)
                    else:
                        deep = 0.0
                    deepest = deepest if deepest >= deep or deepest != deepest else deep
                short = short if short >= deepest or short != short else deepest
            out[m, f] = short
    return out


def drive(obs: Observation, agents: np.ndarray, *, speed: ArrayOrScalar, heading: ArrayOrScalar, code: int,
          goal: tuple[ArrayOrScalar, ArrayOrScalar] | None = None, exempt: np.ndarray | None = None) -> None:
    """Command live `agents` (collision avoidance follows in `finish_commands`); remember the goal."""
    go = agents & obs.alive
    obs.command(go, speed=speed, heading=heading, code=code, exempt=exempt)
    if goal is not None:
        gx, gy = goal
        np.copyto(obs.goal_x, gx, where=go)
        np.copyto(obs.goal_y, gy, where=go)


# --------------------------------------------------------------------------- transit


class GoTo:
    """GoTo: drive to the waypoint (`x`, `y`) at `speed`.

    - RUNNING while farther than `acceptance_radius` (heading straight at it).
    - SUCCESS within `acceptance_radius`; no command is given then.
    - FAILURE for a disabled vehicle.

        <GoTo x="500.0" y="300.0" speed="1.5" acceptance_radius="10.0"/>
    """

    code = 0

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        gx, gy = ports["x"], ports["y"]
        dist = distance_to(obs, gx, gy)
        arrived = dist <= ports["acceptance_radius"]
        moving = agents & ~arrived
        drive(obs, moving, speed=ports["speed"], heading=bearing_to(obs, gx, gy), code=self.code,
              goal=(per_agent(gx, len(dist)), per_agent(gy, len(dist))))
        return status(arrived, running=True, failure=~obs.alive)


class ReturnHome:
    """ReturnHome: drive to the vehicle's home point (its start position) at `speed`.

    - RUNNING on the way; SUCCESS within `acceptance_radius`.
    - FAILURE for a disabled vehicle.

        <ReturnHome speed="1.5" acceptance_radius="10.0"/>
    """

    code = 0

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        dist = distance_to(obs, obs.home_x, obs.home_y)
        arrived = dist <= ports["acceptance_radius"]
        drive(obs, agents & ~arrived, speed=ports["speed"], heading=bearing_to(obs, obs.home_x, obs.home_y),
              code=self.code, goal=(obs.home_x, obs.home_y))
        return status(arrived, running=True, failure=~obs.alive)


class Hold:
    """Hold: command zero speed, keeping the heading and depth set-points.

    - SUCCESS always (FAILURE for a disabled vehicle).

        <Hold/>
    """

    code = 0

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        obs.command(agents & obs.alive, speed=0.0, code=self.code)
        return status(obs.alive)


class Accelerate:
    """Accelerate: raise the commanded speed by `step` per tick up to `max_speed`.

    - The heading set-point is kept.
    - RUNNING while the commanded speed is below `max_speed` (or the
      vehicle's own limit, whichever is lower); SUCCESS when it reaches it.

        <Accelerate step="0.5" max_speed="2.5"/>
    """

    code = 0

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        target = np.minimum(ports["max_speed"], obs.max_speed)
        new = np.minimum(obs.last_speed_cmd + ports["step"], target)
        obs.command(agents & obs.alive, speed=new, code=self.code)
        return status(new >= target - 1e-9, running=True, failure=~obs.alive)


class AdjustHeading:
    """AdjustHeading: turn toward the focus contact (or the current goal) at `speed`.

    - FAILURE without a reference bearing (no focus contact, no goal).
    - RUNNING while the heading error exceeds `tolerance`; SUCCESS within it.

        <AdjustHeading tolerance="0.1" speed="1.0"/>
    """

    code = 0

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        bearing, known = heading_reference(obs)
        error = np.abs(wrap_angle(bearing - obs.yaw))
        go = agents & known
        drive(obs, go, speed=ports["speed"], heading=bearing, code=self.code)
        return status(error <= ports["tolerance"], running=True, failure=~(known & obs.alive))


# --------------------------------------------------------------------------- engagement


class Pursue:
    """Pursue: close on the focus contact at `speed` by pure pursuit or proportional navigation.

    - `guidance="pure"` (the default): head for an aim point `lead_time` s
      ahead of the contact along its estimated velocity (0 s: pure pursuit
      proper; more: lead pursuit). Against a crossing target the heading
      always lags the target, and the chase ends in a tail chase.
    - `guidance="pn"`: proportional navigation. The line of sight (LOS) to
      the contact is measured every tick and the heading set-point turns by
      `nav_gain` times the LOS change since the last tick (the commanded
      turn rate is N times the LOS rate, N = `nav_gain`, 2-5). The heading
      thus leads a crossing target toward a collision course, on which the
      LOS stops turning. A fresh pursuit (the node started, or a new focus
      vehicle) starts aimed along the LOS; the set-point is kept within
      `PN_MAX_LEAD` of the LOS, so it never turns its back on the target.
      `lead_time` is not used.
    - RUNNING while farther than `standoff`.
    - SUCCESS within `standoff`; the vehicle then takes the contact's
      course and speed (it shadows rather than rams; a contact at rest
      makes it stop), and keeps clear of it like of any other vehicle.
    - FAILURE when there is no vehicle focus contact (lost, or an obstacle).

        <Pursue speed="2.0" standoff="25.0" lead_time="5.0"/>
        <Pursue speed="2.0" standoff="25.0" guidance="pn" nav_gain="3.0"/>
    """

    code = 0
    PN_MAX_LEAD = 0.5 * np.pi   # rad: largest angle between the PN heading set-point and the LOS

    def __init__(self, setup: LeafSetup | None = None) -> None:
        n = setup.n_agents if setup is not None else 0
        self.los = np.zeros(n)                        # LOS angle at the last tick (PN memory)
        self.aim = np.zeros(n)                        # PN heading set-point at the last tick
        self.target = np.full(n, -1, dtype=np.int64)  # the vehicle the PN memory is about

    def on_start(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        return self._pursue(agents, ctx.observations, ports, fresh=agents)

    def on_running(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        return self._pursue(agents, obs, ports, fresh=agents & (self.target != obs.focus_vehicle))

    def _pursue(self, agents: np.ndarray, obs: Observation, ports: Ports, fresh: np.ndarray) -> np.ndarray:
        vehicle = obs.alive & obs.has_focus & (obs.focus_vehicle >= 0)
        close = obs.focus_range <= ports["standoff"]
        target_speed = np.hypot(obs.focus_vx, obs.focus_vy)
        course = np.where(target_speed > 0.1, np.arctan2(obs.focus_vy, obs.focus_vx), obs.yaw)
        speed = np.where(close, np.minimum(target_speed, ports["speed"]), ports["speed"])
        go = agents & vehicle
        pn = np.asarray(ports["guidance"]) == "pn"
        if pn.any():
            closing = self._navigate(go & pn, obs, ports["nav_gain"], fresh)
            if not pn.all():
                lead = ports["lead_time"]
                closing = np.where(pn, closing, bearing_to(obs, obs.focus_x + lead * obs.focus_vx,
                                                           obs.focus_y + lead * obs.focus_vy))
        else:
            lead = ports["lead_time"]
            closing = bearing_to(obs, obs.focus_x + lead * obs.focus_vx, obs.focus_y + lead * obs.focus_vy)
        heading = np.where(close, course, closing)
        # Closing in, the target is left out of the collision prediction; inside the standoff
        # it is a vehicle to keep clear of like any other.
        exempt = np.where(close, -1, obs.focus_vehicle)
        drive(obs, go, speed=speed, heading=heading, code=self.code,
              goal=(obs.focus_x, obs.focus_y), exempt=exempt)
        return status(close, running=True, failure=~vehicle)

    def _navigate(self, agents: np.ndarray, obs: Observation, nav_gain: ArrayOrScalar,
                  fresh: np.ndarray) -> np.ndarray:
        """PN heading set-points (N,); the memory of `agents` moves on to this tick."""
        los = bearing_to(obs, obs.focus_x, obs.focus_y)
        turned = self.aim + nav_gain * wrap_angle(los - self.los)
        lead = np.clip(wrap_angle(np.where(fresh, los, turned) - los), -self.PN_MAX_LEAD, self.PN_MAX_LEAD)
        aim = wrap_angle(los + lead)
        np.copyto(self.aim, aim, where=agents)
        np.copyto(self.los, los, where=agents)
        np.copyto(self.target, obs.focus_vehicle, where=agents)
        return aim


class Strike:
    """Strike: fire one strike at the focus contact.

    - Fires only at a vehicle focus contact; the world decides the
      outcome (range, capacity, reload time, hit probability).
    - SUCCESS on a hit; FAILURE on a miss, out of range, without capacity,
      while reloading or without a vehicle focus contact.
    - Commands no motion.

        <Strike/>
    """

    code = 0

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        fire = agents & obs.alive & obs.has_focus & (obs.focus_vehicle >= 0)
        hit = np.zeros(obs.n_agents, dtype=bool)
        if fire.any():
            who = np.flatnonzero(fire)
            result = obs.effectors.strike(who, obs.focus_vehicle[who])
            hit[who] = (result == STRIKE_HIT) | (result == STRIKE_DESTROYED)
            obs.action_code[who] = self.code
        return status(hit)


class Track:
    """Track: shadow the focus contact at `distance`, matching its course.

    - Farther than `distance`: close on the contact (aiming a few seconds
      ahead of it) at up to `speed`; nearer: hold the contact's course,
      with the speed nudged to restore the distance.
    - RUNNING while a vehicle focus contact is held; FAILURE when it is lost.

        <Track distance="60.0" speed="2.0"/>
    """

    code = 0
    LEAD = 5.0  # s ahead of the contact when closing

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        held = obs.alive & obs.has_focus & (obs.focus_vehicle >= 0)
        gap = obs.focus_range - ports["distance"]
        v_t = np.hypot(obs.focus_vx, obs.focus_vy)
        course = np.arctan2(obs.focus_vy, obs.focus_vx)
        ax = obs.focus_x + self.LEAD * obs.focus_vx
        ay = obs.focus_y + self.LEAD * obs.focus_vy
        closing = gap > 0
        heading = np.where(closing | (v_t < 0.1), bearing_to(obs, ax, ay), course)
        speed = np.minimum(np.maximum(v_t + ARRIVAL_SPEED_GAIN * gap * 4.0, 0.0), ports["speed"])
        speed = np.where(closing & (gap > 20.0), ports["speed"], speed)
        drive(obs, agents & held, speed=speed, heading=heading, code=self.code, goal=(obs.focus_x, obs.focus_y),
              exempt=obs.focus_vehicle)
        return status(np.zeros(obs.n_agents, dtype=bool), running=held)


# --------------------------------------------------------------------------- safety-restoring


class EvadeThreat:
    """EvadeThreat: open the distance from the focus contact to `clearance` (paper Table 2).

    - FAILURE when started without a focus contact or with it already
      beyond `clearance`.
    - RUNNING while closer: heads directly away from the contact at
      `speed`, the heading corrected (`clear_heading`) so the run stays
      inside the area and clear of obstacles.
    - SUCCESS once `clearance` is reached or the contact is lost.

        <EvadeThreat speed="2.5" clearance="80.0"/>
    """

    code = 0
    LOOKAHEAD = 60.0   # m of clear water wanted on the escape heading
    MARGIN = 25.0      # m from the area edge and from obstacle edges

    def __init__(self, setup: LeafSetup | None = None) -> None:
        pass

    def _drive(self, agents: np.ndarray, obs: Observation, ports: Ports) -> None:
        away = obs.focus_bearing + np.pi
        heading = clear_heading(obs, away, self.LOOKAHEAD, self.MARGIN, rows=np.flatnonzero(agents))
        drive(obs, agents, speed=ports["speed"], heading=heading, code=self.code)

    def on_start(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        near = obs.alive & obs.has_focus & (obs.focus_range < ports["clearance"])
        self._drive(agents & near, obs, ports)
        return status(np.zeros(obs.n_agents, dtype=bool), running=near)

    def on_running(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        near = obs.alive & obs.has_focus & (obs.focus_range < ports["clearance"])
        self._drive(agents & near, obs, ports)
        return status(obs.alive & ~near, running=near)


class AvoidObstacle:
    """AvoidObstacle: steer around the obstacle ahead, then give the way back.

    - FAILURE when started with nothing within `clearance` ahead (inside
      the look-ahead sector, or on the course within its corridor).
    - On start it picks the nearest such obstacle and a side: away from
      the obstacle's side, unless the tangent run past it on the other side
      is clearer of the area edge and the obstacles held (`clear_heading`'s
      measure) and the obstacle is farther than `PASS_MARGIN`; the
      obstacle, the side and the course at the start are kept until done.
    - RUNNING until that obstacle is behind the vehicle (measured along
      the course held at the start) and the course is clear within
      `clearance`: the heading is the tangent that passes the nearest
      obstacle in the way with `PASS_MARGIN` on the chosen side, at least
      `turn_angle` from the course, corrected by `clear_heading`; at `speed`.
    - SUCCESS then (or when the obstacle is no longer held at all).

        <AvoidObstacle speed="1.0" turn_angle="0.8" clearance="40.0"/>
    """

    code = 0
    SECTOR = 0.6         # rad, half width of the "ahead" sector at the start
    PASS_MARGIN = 20.0   # m kept from the obstacle's edge when passing
    CORRIDOR = 10.0      # m beyond an obstacle's radius that still blocks a course

    def __init__(self, setup: LeafSetup) -> None:
        n = setup.n_agents
        self.side = np.zeros(n)
        self.course = np.zeros(n)
        self.obstacle = np.full(n, -1, dtype=np.int64)   # the obstacle being passed (world index)

    def _blocking(self, obs: Observation, rows: np.ndarray, clearance: ArrayOrScalar,
                  course: np.ndarray) -> np.ndarray:
        """(M, K) for agents `rows`: obstacle-like contacts within `clearance` the run on `course` would hit."""
        ux, uy = np.cos(course)[:, None], np.sin(course)[:, None]
        cx = obs.contact_x[rows] - obs.x[rows, None]
        cy = obs.contact_y[rows] - obs.y[rows, None]
        along = cx * ux + cy * uy
        lateral = np.abs(cx * uy - cy * ux)
        radius = obs.contact_radius[rows]
        return (obs.obstacle_like[rows] & (obs.contact_range[rows] <= _column(clearance, rows))
                & (along > -radius) & (lateral < radius + self.CORRIDOR))

    def _in_sector(self, obs: Observation, rows: np.ndarray, clearance: ArrayOrScalar) -> np.ndarray:
        rel = np.abs(wrap_angle(obs.contact_bearing[rows] - obs.yaw[rows, None]))
        radius = obs.contact_radius[rows]
        centre = obs.contact_range[rows] + radius
        widen = np.arctan2(radius, np.maximum(centre, 1e-6))
        return (obs.obstacle_like[rows] & (obs.contact_range[rows] <= _column(clearance, rows))
                & (rel <= self.SECTOR + widen))

    @staticmethod
    def _nearest(obs: Observation, rows: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        slot = np.argmin(np.where(mask, obs.contact_range[rows], np.inf), axis=1)
        return mask[np.arange(len(rows)), slot], slot

    def _tangent(self, obs: Observation, rows: np.ndarray, slot: np.ndarray, side: np.ndarray) -> np.ndarray:
        """For agents `rows`: the heading that passes the obstacle in `slot` with PASS_MARGIN on `side`."""
        b = obs.contact_bearing[rows, slot]
        radius = obs.contact_radius[rows, slot]
        centre = np.maximum(obs.contact_range[rows, slot] + radius, 1e-6)
        ratio = (radius + self.PASS_MARGIN) / centre
        half = np.where(ratio < 1.0, np.arcsin(np.minimum(np.maximum(ratio, 0.0), 1.0)), 0.5 * np.pi + 0.3)
        return wrap_angle(b + side * half)

    def _steer(self, obs: Observation, ports: Ports, rows: np.ndarray, slot: np.ndarray) -> None:
        """Command agents `rows` past the obstacle in contact `slot` (one per row)."""
        if len(rows) == 0:
            return
        side, course = self.side[rows], self.course[rows]
        turned = wrap_angle(self._tangent(obs, rows, slot, side) - course) * side
        wanted = np.zeros(obs.n_agents)
        wanted[rows] = course + side * np.maximum(turned, _column(ports["turn_angle"], rows)[:, 0])
        heading = clear_heading(obs, wanted, ports["clearance"], 0.5 * self.PASS_MARGIN, rows=rows)
        go = np.zeros(obs.n_agents, dtype=bool)
        go[rows] = True
        drive(obs, go, speed=ports["speed"], heading=heading, code=self.code)

    def on_start(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        out = np.full(obs.n_agents, FAILURE, dtype=np.int8)
        rows = np.flatnonzero(agents & obs.alive)
        if len(rows) == 0 or not obs.obstacle_like[rows].any():
            return out
        clearance = ports["clearance"]
        candidates = self._in_sector(obs, rows, clearance) | self._blocking(obs, rows, clearance, obs.yaw[rows])
        ahead, slot = self._nearest(obs, rows, candidates)
        if not ahead.any():
            return out
        rows, slot = rows[ahead], slot[ahead]
        rel = wrap_angle(obs.contact_bearing[rows, slot] - obs.yaw[rows])
        side = np.where(rel >= 0, -1.0, 1.0)                 # obstacle on the left -> turn right
        # The other side when its way past is clearer: the tangent run on each side, checked
        # against the area edge and every obstacle held (a narrow gap between the obstacle and
        # the edge is not a way past). Not nearer than PASS_MARGIN: the turn to the other side
        # sweeps across the obstacle's bearing, and that close it turns into the obstacle.
        look = per_agent(clearance, obs.n_agents)
        marg = np.full(obs.n_agents, 0.5 * self.PASS_MARGIN)
        here = self._tangent(obs, rows, slot, side)
        there = self._tangent(obs, rows, slot, -side)
        short_here = _shortfall(obs, rows, here[:, None], look, marg)[:, 0]
        short_there = _shortfall(obs, rows, there[:, None], look, marg)[:, 0]
        yaw = obs.yaw[rows]
        flip = (short_there + 1.0 < short_here) & (obs.contact_range[rows, slot] > self.PASS_MARGIN)
        self.side[rows] = np.where(flip, -side, side)
        self.course[rows] = yaw
        self.obstacle[rows] = obs.contact_obstacle[rows, slot]
        self._steer(obs, ports, rows, slot)
        out[rows] = RUNNING
        return out

    def on_running(self, agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        out = np.full(obs.n_agents, FAILURE, dtype=np.int8)
        rows = np.flatnonzero(agents & obs.alive)
        if len(rows) == 0:
            return out
        course = self.course[rows]
        blocked, slot = self._nearest(obs, rows, self._blocking(obs, rows, ports["clearance"], course))
        # The obstacle being passed: still ahead of the vehicle along the course?
        mine = obs.obstacle_like[rows] & (obs.contact_obstacle[rows] == self.obstacle[rows, None])
        held, mine_slot = self._nearest(obs, rows, mine)
        cx = obs.contact_x[rows, mine_slot] - obs.x[rows]
        cy = obs.contact_y[rows, mine_slot] - obs.y[rows]
        along = cx * np.cos(course) + cy * np.sin(course)
        unpassed = held & (along > -obs.contact_radius[rows, mine_slot])
        busy = blocked | unpassed
        out[rows] = np.where(busy, RUNNING, SUCCESS)
        steer_slot = np.where(blocked, slot, mine_slot)
        self._steer(obs, ports, rows[busy], steer_slot[busy])
        return out


def _column(value: ArrayOrScalar, rows: np.ndarray) -> np.ndarray:
    """A port value (scalar or (N,) array) as an (M, 1) column for agents `rows`."""
    value = np.asarray(value, dtype=float)
    return value[rows, None] if value.ndim else np.full((len(rows), 1), float(value))
