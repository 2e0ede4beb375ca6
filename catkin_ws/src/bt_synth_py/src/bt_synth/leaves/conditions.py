"""Conditions of the default AUV library: observation arrays -> SUCCESS/FAILURE per agent.

A condition is a pure function of the tick's `Observation` and its ports:
it never commands anything and keeps no state, so it can be judged any
number of times in a tick (reactive nodes re-judge it every tick) with the
same answer. Each returns a bool array of shape (N,), True being SUCCESS;
the engine reads the entries of the agents it ticked. Port values are
scalars (XML literals) or (N,) arrays (`{blackboard}` references), and
numpy broadcasting treats both alike.

A disabled vehicle (destroyed in an engagement) fails every condition
except `EnergyLow`, which is about its battery: it observes nothing.

Ranges compare with `<=`; a contact at exactly the range is in range.

Judged once per tick. Every condition but `HeadingSatisfied` reads only
what the tick's observation update set (the snapshot and what is derived
from it), never what actions write during the tick, so its answer for all
agents is the same at every node with the same port values, in every
tree instance ticking on the observation (the groups of a population
rollout, the roles of a team). `judged_once_per_tick` keeps that answer in
the observation's per-tick cache, keyed by the function and the node's
literal port values: a guard re-judged by reactive nodes, or asked by
sixteen trees, costs one computation per tick. `HeadingSatisfied` reads
the navigation goal, which motion actions set during the tick, so it is
judged afresh each time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from bt_synth.observation import ENEMY, FRIEND, KIND_NAMES, OBSTACLE, Observation, wrap_angle

if TYPE_CHECKING:
    from bt_synth.engine.leaves import Ports, TickContext

# A condition of the library: the agents ticked, the tick's context, the node's ports -> bool (N,).
ConditionFn = Callable[[np.ndarray, "TickContext", "Ports"], np.ndarray]


def target_detected(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """TargetDetected: is there a focus contact within `range`?

    - SUCCESS when the sonar holds a contact within `range` m; the focus
      contact is the nearest held contact, friends last (see observation).
    - FAILURE otherwise.

        <TargetDetected range="150.0"/>
    """
    obs = ctx.observations
    return obs.alive & obs.has_focus & (obs.focus_range <= ports["range"])


def judge_target_type(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """JudgeTargetType: is the focus contact judged to be of `type`?

    - The judgment is the own sonar classification, or, while that is
      still UNKNOWN, a classification of the same contact by a teammate
      within acoustic comms range.
    - SUCCESS when the judged type equals `type` (enemy, friend, obstacle).
    - FAILURE while the contact is unknown, of another type, or absent.

        <JudgeTargetType type="enemy"/>
    """
    obs = ctx.observations
    wanted = ports["type"]
    if isinstance(wanted, str):
        code = KIND_NAMES[wanted]
    else:
        names, where = np.unique(np.asarray(wanted, dtype=str), return_inverse=True)
        code = np.array([KIND_NAMES[str(w)] for w in names])[where.reshape(-1)]
    return obs.alive & obs.has_focus & (obs.focus_shared_kind == code)


def _focus_kind_is(kind: int) -> ConditionFn:
    def condition(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        return obs.alive & obs.has_focus & (obs.focus_kind == kind)
    return condition


is_obstacle = _focus_kind_is(OBSTACLE)
is_obstacle.__doc__ = """IsObstacle: has the own sonar classified the focus contact as an obstacle?

    - SUCCESS when the focus contact is classified OBSTACLE (after the dwell).
    - FAILURE when it is unknown, a vehicle, or there is no focus contact.

        <IsObstacle/>
    """
is_enemy = _focus_kind_is(ENEMY)
is_enemy.__doc__ = """IsEnemy: has the own sonar classified the focus contact as an enemy vehicle?

    - SUCCESS when the focus contact is classified ENEMY.
    - FAILURE otherwise (unknown, friend, obstacle, no contact).

        <IsEnemy/>
    """
is_friend = _focus_kind_is(FRIEND)
is_friend.__doc__ = """IsFriend: is the focus contact a classified friendly vehicle?

    - SUCCESS when the focus contact is classified FRIEND (which, friends
      coming last in the focus, means every held contact is a friend).
    - FAILURE otherwise.

        <IsFriend/>
    """


def threat_in_range(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """ThreatInRange: is any contact classified as an enemy within `range`?

    - Looks at every held contact, not only the focus.
    - SUCCESS when the nearest classified enemy is within `range` m.
    - FAILURE otherwise.

        <ThreatInRange range="100.0"/>
    """
    obs = ctx.observations
    return obs.alive & (obs.nearest_enemy_range <= ports["range"])


def in_pursue_range(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """InPursueRange: is the focus contact close enough to start a pursuit?

    - SUCCESS when the focus contact is within `range` m.
    - FAILURE otherwise or without a focus contact.

        <InPursueRange range="120.0"/>
    """
    obs = ctx.observations
    return obs.alive & obs.has_focus & (obs.focus_range <= ports["range"])


def in_strike_range(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """InStrikeRange: is the focus contact within `range` and the weapon's strike range?

    - SUCCESS when the focus contact is within min(`range`, strike range) m.
    - FAILURE otherwise or without a focus contact.

        <InStrikeRange range="30.0"/>
    """
    obs = ctx.observations
    limit = np.minimum(ports["range"], obs.strike_range)
    return obs.alive & obs.has_focus & (obs.focus_range <= limit)


def heading_reference(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """(bearing, known): the bearing to the focus contact, else to the current goal."""
    to_goal = np.arctan2(obs.goal_y - obs.y, obs.goal_x - obs.x)
    has_goal = np.isfinite(obs.goal_x)
    bearing = np.where(obs.has_focus, obs.focus_bearing, to_goal)
    return bearing, obs.has_focus | has_goal


def heading_satisfied(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """HeadingSatisfied: is the vehicle pointing at the focus contact (or its goal)?

    - The reference is the bearing of the focus contact, or, without one,
      of the current navigation goal (set by the last motion action).
    - SUCCESS when |heading error| <= `tolerance` rad.
    - FAILURE when the error is larger or there is no reference.

        <HeadingSatisfied tolerance="0.1"/>
    """
    obs = ctx.observations
    bearing, known = heading_reference(obs)
    error = np.abs(wrap_angle(bearing - obs.yaw))
    return obs.alive & known & (error <= ports["tolerance"])


def below_max_velocity(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """BelowMaxVelocity: can the vehicle still accelerate?

    - SUCCESS when the surge speed is below `max_speed` m/s (and below the
      vehicle's own limit).
    - FAILURE at or above it.

        <BelowMaxVelocity max_speed="2.5"/>
    """
    obs = ctx.observations
    limit = np.minimum(ports["max_speed"], obs.max_speed)
    return obs.alive & (obs.speed < limit - 1e-3)


def capacity_left(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """CapacityLeft: are at least `min_strikes` strikes left?

    - SUCCESS when the remaining capacity >= `min_strikes`.
    - FAILURE otherwise.

        <CapacityLeft min_strikes="1"/>
    """
    obs = ctx.observations
    return obs.alive & (obs.capacity >= ports["min_strikes"])


def area_covered(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """AreaCovered: does the team's shared coverage map show the area covered?

    - SUCCESS when the covered fraction of the area >= `fraction`.
    - FAILURE otherwise.

        <AreaCovered fraction="0.95"/>
    """
    obs = ctx.observations
    return obs.alive & (obs.covered_fraction >= ports["fraction"])


def obstacle_ahead(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """ObstacleAhead: does an obstacle lie ahead within `range`?

    - Obstacles are contacts classified OBSTACLE, and unclassified
      echoes with an extent (the sonar reports their radius; a vehicle is
      a point echo): an unknown solid object counts before the dwell.
    - SUCCESS when such a contact's edge is within `range` m and its
      bearing within `half_angle` rad of the heading (widened by the
      angle the obstacle's radius subtends).
    - FAILURE when the way ahead is clear: `Inverter(ObstacleAhead)` is a
      safety guard (library safety_conditions).

        <ObstacleAhead range="40.0" half_angle="0.6"/>
    """
    obs = ctx.observations
    return obs.alive & obs.obstacle_ahead(ports["range"], ports["half_angle"])


def energy_low(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """EnergyLow: is the remaining energy below `threshold` (fraction of a full battery)?

    - SUCCESS when energy < `threshold`.
    - FAILURE otherwise.

        <EnergyLow threshold="0.2"/>
    """
    obs = ctx.observations
    return obs.energy < ports["threshold"]


def in_safe_domain(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
    """InSafeDomain: is the vehicle inside the security domain (paper Def. 4)?

    - SUCCESS when the vehicle is inside the operating area at least
      `boundary_margin` m from its edge, and at least `clearance` m from
      the edge of every obstacle it holds on sonar.
    - FAILURE otherwise. It is the library's safety condition: motion
      actions that need safety run only after it succeeded.

        <InSafeDomain boundary_margin="20.0" clearance="15.0"/>
    """
    obs = ctx.observations
    inside = obs.boundary_gap >= ports["boundary_margin"]
    clear = obs.obstacle_gap >= ports["clearance"]
    return obs.alive & inside & clear


def judged_once_per_tick(condition: ConditionFn) -> ConditionFn:
    """`condition` with its answer kept for the tick (module docstring); ports reading the blackboard:
    judged afresh.

    On a window of a team's observation (a population's shape ticking on
    its own runs) the answer is worked out once for the whole team, on the
    team's observation and in its cache, when the node's literals are plain
    values (no per-agent array of the window's own): every shape asking for
    it in the tick then reads its rows (kept, for the tick, in the window's
    cache), so sixteen shapes asking cost one computation, not sixteen. The
    agents never interact, so the rows are what the window would compute.
    """
    def judge(obs, ctx: TickContext, agents: np.ndarray, ports: Ports, key) -> np.ndarray:
        cache = obs.cache
        answer = cache.get(key)
        if answer is None:
            if ctx.observations is not obs:     # the team's: judged for all of its agents
                ctx, agents = _team_context(obs, ctx)
            answer = np.asarray(condition(agents, ctx, ports))
            answer.flags.writeable = False
            cache[key] = answer
        return answer

    def tick(agents: np.ndarray, ctx: TickContext, ports: Ports) -> np.ndarray:
        obs = ctx.observations
        cache = getattr(obs, "cache", None)
        key = getattr(ports, "literal_key", None)
        if key is None or type(cache) is not dict:
            return condition(agents, ctx, ports)
        key = (condition, key)
        answer = cache.get(key)
        if answer is None:
            team = getattr(obs, "parent", None)
            if team is None or ports.scalar_key is None:
                answer = judge(obs, ctx, agents, ports, key)
            else:
                answer = judge(team, ctx, agents, ports, key)[obs.window_agents].copy()
                answer.flags.writeable = False
                cache[key] = answer
        return answer

    tick.__doc__ = condition.__doc__
    tick.__name__ = condition.__name__
    return tick


_TEAM_CONTEXT = "judged_once_per_tick: team context"


def _team_context(team, ctx: TickContext) -> tuple[TickContext, np.ndarray]:
    """(context, agents) to judge a condition for every agent of the team's observation this tick.

    Made once per tick and kept in the team's per-tick cache: the shapes of
    a population ask for several conditions each, and a condition judged
    once per tick reads nothing of the context but the observation (its
    ports are plain literals), so one context serves them all.
    """
    made = team.cache.get(_TEAM_CONTEXT)
    if made is None:
        everyone = np.ones(team.n_agents, dtype=bool)
        everyone.flags.writeable = False
        made = team.cache[_TEAM_CONTEXT] = (replace(ctx, observations=team, n_agents=team.n_agents), everyone)
    return made


CONDITIONS = {
    "TargetDetected": target_detected,
    "JudgeTargetType": judge_target_type,
    "IsObstacle": is_obstacle,
    "IsEnemy": is_enemy,
    "IsFriend": is_friend,
    "ThreatInRange": threat_in_range,
    "InPursueRange": in_pursue_range,
    "InStrikeRange": in_strike_range,
    "HeadingSatisfied": heading_satisfied,
    "BelowMaxVelocity": below_max_velocity,
    "CapacityLeft": capacity_left,
    "AreaCovered": area_covered,
    "ObstacleAhead": obstacle_ahead,
    "EnergyLow": energy_low,
    "InSafeDomain": in_safe_domain,
}

# Conditions that read nothing an action writes during a tick (module docstring).
TICK_INVARIANT = frozenset(CONDITIONS) - {"HeadingSatisfied"}
