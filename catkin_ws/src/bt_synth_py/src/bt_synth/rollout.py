"""Batched rollouts: a tree ticked for every vehicle of S seeded scenario runs at once.

A rollout answers "what does this tree make the team do in this scenario?"
with numbers. It builds one C++ batch world of S independent runs
(`auv_world.Batch`, one seed each), one engine batch per team (all the
team's vehicles of all runs: S x V_team agents, so every leaf runs once
per tick for the whole team of every run) and then repeats, every
`control_period` seconds of sim time until the time budget:

1. read the world (states, contacts, coverage) into each team's
   `Observation` (one `WorldSnapshot`, numpy in, numpy out);
2. tick each team's tree once (the designed team runs the tree under test,
   every other team the tree the scenario gives it); strikes are fired
   during the tick through the observation's strike channel, teams taking
   turns at going first so neither gets the first shot every tick;
3. apply the vehicles' own collision avoidance and bounded turns
   (`leaves.finish_commands`) and send every commanded set-point to the
   world (NaN speed = no command: the world's 1 s command-hold limit then
   stops the vehicle);
4. step the physics `control_period / physics_dt` times.

A hunting run ends at the interception: from then on its vehicles are
stopped and its safety counts are frozen, and the rollout ends when every
run has ended.

Every world operation of 2-4 can be recorded (`record=True`) and replayed
on a fresh batch with `replay(...)`: the world alone, given the same
commands and strikes, must give the same coverage and events, which pins
down that the rollout measures the world and nothing else.

Seeds. Run k of a rollout with seed K uses world seed
`SeedSequence([K, scenario.seed]).generate_state(S)[k]`: the same (K, S)
give the same worlds, bit for bit, and different K give unrelated worlds.

Population. The designed team may run K trees at once, each on its own
S runs of one batch world of K x S runs (`Rollout`'s class docstring):
every tree gets the results it gets alone, bit for bit, because nothing in
a run depends on another run of the batch.

Roles. When the mission declares roles (`mission.roles`), `role=R`
makes the designed team's trees (one or a population) the trees of role R
only: they tick R's vehicles, and every other role's vehicles tick that
role's tree from `role_trees` in the same runs, the same observation and
the same tick (one tree instance per role, and per group of the
population's trees, ticked with the agent mask of its role's vehicles; the
leaves write commands only for the agents ticked, so the roles' commands
never mix). The metrics are the
whole team's: the roles are evaluated jointly. Without `role` the whole
team runs the designed tree, roles or not.

A lost vehicle. `loss=(t, k)` loses vehicle k of the designed team in
every run at the first tick at or after t seconds (`Batch.lose`: disabled
as a destroyed vehicle is, a failure rather than a strike), to measure how
a team copes with losing a member.

`on_tick(k, time, snapshot, teams)`, if given, is called after the trees
have been ticked and before the world steps (plots, traces, debugging).

Per-run metrics (`RunMetrics`, arrays of shape (S,)), all of the designed
team: coverage and overlap of its map, the paper's Eq. 2 value, the
fraction of ticks in which it holds the target on sonar, contacts it
acquired and classified (seen at the control rate), strikes fired and hits
(from the world's strike results), mean survival, vehicles disabled on
each side, collisions and out-of-bounds exits (the world's counters), the
clearance (the smallest distance, over the run's control ticks, from a live
vehicle of the team to the area's edge or to an obstacle's edge: how near
it came to a collision or an exit; negative once outside), the
interception time, closest approach and initial distance to the target,
and the response time: from the tick in which a vehicle first sees a
contact classified as an enemy to the first tick in which it runs a
reacting action (one whose library entry says `reacts: true`: in the
default library Pursue, Strike, Track and EvadeThreat; AvoidObstacle
answers an obstacle, not the enemy, and does not count), averaged over the
classifications answered (`reactions` counts them).

Actions run (`RolloutResult.actions_run`): the codes of the actions a
vehicle of the designed team ran in some control tick of some run, per
tree of the population. Search uses it to tell a branch whose action never
ran (shadowed by an earlier branch that always acts, or gated by a
condition that never held) from one that did (`bt_synth.search.local`,
revivals); it costs one boolean write per vehicle and tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypeVar, cast

import numpy as np

from bt_synth.compiled import kernel
from bt_synth.engine import compile_tree
from bt_synth.groot import read_tree_file
from bt_synth.leaves import finish_commands
from bt_synth.leaves.registry import default_registry
from bt_synth.observation import (
    COMPILED_FROM,
    ENEMY,
    STRIKE_DESTROYED,
    STRIKE_HIT,
    STRIKE_MISS,
    Observation,
    ObservationWindow,
    StrikeChannel,
    TeamLayout,
    WorldSnapshot,
)
from bt_synth.scenario import Scenario, world_module
from bt_synth.tree import BehaviorTree

_SET_NAMES = ("held_set", "classified_set", "enemy_set")


_T = TypeVar("_T")


def filled(slots: list[_T | None], what: str) -> list[_T]:
    """`slots` once every one holds its value; an empty one is a bug, reported as such."""
    values = [value for value in slots if value is not None]
    if len(values) != len(slots):
        raise RuntimeError(f"{len(slots) - len(values)} of {len(slots)} {what} were never computed")
    return values


def world_seeds(seed: int, scenario_seed: int, runs: int) -> list[int]:
    """The world seed of each run (see the module docstring)."""
    state = np.random.SeedSequence([int(seed), int(scenario_seed)]).generate_state(runs, dtype=np.uint64)
    return [int(s) for s in state]


@dataclass
class RunMetrics:
    """Per-run outcomes of a rollout; every field is an (S,) array."""

    coverage: np.ndarray
    overlap: np.ndarray
    eq2: np.ndarray
    target_held: np.ndarray
    detections: np.ndarray
    classifications: np.ndarray
    strikes: np.ndarray
    hits: np.ndarray
    survival: np.ndarray
    disabled: np.ndarray
    enemies_disabled: np.ndarray
    collisions: np.ndarray
    out_of_bounds: np.ndarray
    intercept_time: np.ndarray
    closest_approach: np.ndarray
    initial_distance: np.ndarray
    response_time: np.ndarray
    reactions: np.ndarray
    duration: np.ndarray
    clearance: np.ndarray

    def unsafe_runs(self, margin: float = 0.0) -> np.ndarray:
        """Runs with a collision or an exit; with `margin` > 0 also those whose clearance fell below it."""
        touched = (self.collisions > 0) | (self.out_of_bounds > 0)
        return touched | (self.clearance < margin) if margin > 0 else touched

    def summary(self) -> dict:
        """Mean (and for counts, total) over runs, as plain floats for printing and JSON."""
        out = {}
        for name, values in self.__dict__.items():
            finite = values[np.isfinite(values)] if values.dtype.kind == "f" else values
            out[name] = float(np.mean(finite)) if len(finite) else None
        out["unsafe_runs"] = int(self.unsafe_runs().sum())
        return out


@dataclass
class RolloutResult:
    """A rollout's metrics, its world seeds and size; with `record=True` also every world
    operation in order and the batch world itself (to compare a replay with)."""

    metrics: RunMetrics
    seeds: list[int]
    ticks: int
    vehicle_steps: int
    operations: list = field(default_factory=list, repr=False)
    batch: object = field(default=None, repr=False)
    actions_run: frozenset[int] = frozenset()       # codes of the actions the designed team ran (module docstring)


@dataclass
class TeamRun:
    """One team over every run of the batch world: its observation and the tree instances it ticks.

    `instances` lists (instance, agents, view): each instance is ticked
    with its agent mask (None: all its agents) on `view`, the team's one
    observation or a window of it. A team running one tree has one entry;
    the designed team of a population has one per group of trees of one
    shape, each on the window of the group's runs
    (`observation.ObservationWindow`, an instance for the group's agents
    only) and, with roles, one per other role (masked to that role's
    vehicles, on the whole observation), so the observation, the command
    finishing and the read-out are paid once per tick for all of them.
    `vehicles` are the team's columns in (R, V) world arrays.
    """

    name: str
    team_index: int
    vehicles: slice               # the team's columns in (R, V) world arrays
    observation: Observation
    instances: list               # [(TreeInstance, agent mask or None, observation or window)], in order
    strikes: np.ndarray           # (R,) strikes fired by the team, per world run
    hits: np.ndarray

    def tick(self, now: float) -> None:
        """Tick the team's tree instances once on its observation (updated by the caller) or their windows."""
        observation = self.observation
        for instance, agents, view in self.instances:
            if view is not observation:
                view.refresh()
            instance.tick_once(time=now, observations=view, agents=agents)


def load_team_trees(scenario: Scenario, tree: BehaviorTree, catalogue) -> dict[str, BehaviorTree]:
    """The designed team's tree plus every other team's tree from the scenario's mission."""
    mission = scenario.require_mission()
    trees = {mission.team: tree}
    for team, path in mission.opponent_trees.items():
        trees[team] = read_tree_file(path, catalogue)
    return trees


def tree_shape(compiled) -> tuple:
    """What two compiled trees must share to run as one instance: everything but leaf literal values.

    Node types, structure, built-in parameters, SubTree scopes and blackboard
    references; the literal values of leaf ports may differ (they become
    per-agent values, `TreeInstance`).
    """
    nodes = tuple((n.id, n.kind, n.children, n.scope, n.subtree, repr(sorted(n.params.items())),
                   tuple((b.name, b.key) for b in n.ports)) for n in compiled.nodes)
    return nodes, compiled.scopes


class Rollout:
    """S seeded runs of a scenario with the given trees (see the module docstring).

    Population. The designed team's entry of `trees` (and of `compiled`)
    may be a sequence of K trees: the rollout then runs the S seeded runs
    for each of them in one batch world of K x S runs (tree k's runs have
    the same seeds as when it runs alone), with one world step, one read-out
    and one tally per tick for all. The designed team's trees are grouped
    by `tree_shape`; a group of trees differing only in leaf literals ticks
    as one tree instance with per-agent port values, so its leaves run once
    per tick for the whole group. The team's one observation of all K x S
    runs is updated once per tick, and the command finishing is paid once,
    for the population whatever its shapes; with several groups each ticks
    on the window of its own runs (`observation.ObservationWindow`), so its
    leaves work on its agents' arrays only and the leaf work of a tick
    grows with the population's agents, not with the agents times the
    shapes. The other teams' trees tick once for all K x S runs.
    `run_population()`
    returns one `RolloutResult` per tree, in order, each equal bit for bit
    to what that tree gives alone: every leaf, observation and tally works
    run by run, and a hunting tree's rollout ends when all of its own runs
    have ended (its metrics are taken then; the world goes on for the
    others). `run()` is the case K = 1.
    """

    def __init__(self, scenario: Scenario, trees: dict, catalogue, *, runs: int, seed: int,
                 control_period: float | None = None, physics_dt: float | None = None,
                 time_budget: float | None = None, registry=None, record: bool = False,
                 compiled: dict | None = None, on_tick=None, loss: tuple[float, int] | None = None,
                 role: str | None = None, role_trees: dict | None = None):
        mission = scenario.require_mission()
        self.scenario = scenario
        self.mission = mission
        self.runs = int(runs)
        self.seed = int(seed)
        self.control_period = float(control_period or mission.control_period)
        self.physics_dt = float(physics_dt or mission.physics_dt)
        self.time_budget = float(time_budget or scenario.time_budget)
        steps = self.control_period / self.physics_dt
        if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
            raise ValueError(f"control period {self.control_period:g} s is not a whole multiple of the "
                             f"physics step {self.physics_dt:g} s")
        self.steps_per_tick = int(round(steps))
        self.n_ticks = int(math.ceil(self.time_budget / self.control_period - 1e-9))
        self.record = record
        self.on_tick = on_tick
        self.loss = None
        if loss is not None:
            at, vehicle = float(loss[0]), int(loss[1])
            members = scenario.team_vehicles(mission.team)
            if not 0 <= vehicle < len(members) or not math.isfinite(at) or at < 0.0:
                raise ValueError(f"loss: vehicle {vehicle} of team '{mission.team}' ({len(members)} vehicles) "
                                 f"at {at:g} s is not a vehicle and a time >= 0")
            self.loss = (at, members[vehicle].index)
        self.registry = registry or default_registry()
        missing = [t for t in scenario.teams if t not in trees]
        if missing:
            raise ValueError("no tree for team(s) " + ", ".join(missing))
        self.trees = trees
        self.catalogue = catalogue
        compiled = dict(compiled or {})
        for team, t in trees.items():
            if team not in compiled:
                compiled[team] = ([compile_tree(x, catalogue=catalogue, leaves=self.registry) for x in t]
                                  if isinstance(t, (list, tuple)) else
                                  compile_tree(t, catalogue=catalogue, leaves=self.registry))
        self.compiled = compiled
        population = compiled[mission.team]
        self.population = list(population) if isinstance(population, (list, tuple)) else [population]
        if not self.population:
            raise ValueError("a rollout needs at least one tree for the designed team")
        for team, c in compiled.items():
            if team != mission.team and isinstance(c, (list, tuple)):
                raise ValueError(f"team '{team}': only the designed team ('{mission.team}') runs a population")
        if len(self.population) > 1 and (record or on_tick is not None):
            raise ValueError("record and on_tick work on a rollout of one tree")
        self.role = role
        self.role_members: dict[str, np.ndarray] = {}
        self.role_compiled: dict = {}
        if role is not None:
            roles = mission.roles
            if role not in roles:
                raise ValueError(f"role '{role}': not a role of the mission "
                                 f"({', '.join(roles) or 'it declares no roles'})")
            others = {r: t for r, t in (role_trees or {}).items()}
            if sorted(others) != sorted(r for r in roles if r != role):
                raise ValueError(f"role_trees must give a tree for every role but '{role}' "
                                 f"({', '.join(r for r in roles if r != role) or 'none'}), got "
                                 f"{', '.join(sorted(others)) or 'none'}")
            names = [v.name for v in scenario.team_vehicles(mission.team)]
            self.role_members = {r: np.array([m in roles[r].vehicles for m in names]) for r in roles}
            self.role_compiled = {r: (t if not isinstance(t, BehaviorTree) else
                                      compile_tree(t, catalogue=catalogue, leaves=self.registry))
                                  for r, t in others.items()}
        elif role_trees:
            raise ValueError("role_trees needs the role the designed trees play (role=...)")

    # -- running ----------------------------------------------------------------------------

    def run(self) -> RolloutResult:
        """The rollout of the designed team's one tree."""
        if len(self.population) != 1:
            raise ValueError(f"run() is for one tree; this rollout has {len(self.population)}: "
                             "use run_population()")
        return self.run_population()[0]

    def run_population(self) -> list[RolloutResult]:
        """One `RolloutResult` per designed-team tree, in order (see the class docstring)."""
        auv_world = world_module()
        sc = self.scenario
        S, K = self.runs, len(self.population)
        R = K * S
        seeds = world_seeds(self.seed, sc.seed, S)
        designed = sc.teams.index(self.mission.team)
        # Trees of one shape side by side: block b of S world runs holds tree order[b].
        shapes: dict = {}
        for k, c in enumerate(self.population):
            shapes.setdefault(tree_shape(c), []).append(k)
        order = [k for members in shapes.values() for k in members]
        batch = auv_world.Batch(str(sc.path), seeds * K, dt=self.physics_dt)
        ops: list = []
        V = batch.num_vehicles
        teams: list[TeamRun] = []
        for index, name in enumerate(sc.teams):
            if index != designed:
                teams.append(self._team(batch, name, index, [[self.compiled[name]]], R, ops))
            else:
                teams.append(self._team(batch, name, index,
                                        [[self.population[k] for k in members] for members in shapes.values()],
                                        R, ops))
        own = teams[designed]
        tally = _Tally(sc, self.mission, R, own.vehicles, self.catalogue, obstacles=np.asarray(batch.obstacles))
        speed = np.full((R, V), np.nan)
        heading = np.full((R, V), np.nan)
        depth = np.full((R, V), np.nan)
        teams_reversed = teams[::-1]
        results: list[RolloutResult | None] = [None] * K
        ticks = 0
        lost = False
        for k in range(self.n_ticks):
            now = k * self.control_period
            if self.loss is not None and not lost and now >= self.loss[0] - 1e-9:
                which = np.zeros((R, V), dtype=bool)
                which[:, self.loss[1]] = True
                batch.lose(which)
                lost = True
                if self.record:
                    ops.append(("lose", which))
            states = batch.states()
            snap = self._snapshot(batch, now, states)
            tally.observe(snap, states, now)
            coverage = _CoverageReader(batch)
            for team in (teams if k % 2 == 0 else teams_reversed):
                team.observation.update(self._team_snapshot(snap, coverage, team))
                team.tick(now)
                finish_commands(team.observation)
            for team in teams:
                obs, columns = team.observation, team.vehicles
                speed[:, columns] = obs.cmd_speed.reshape(R, -1)
                heading[:, columns] = obs.cmd_heading.reshape(R, -1)
                depth[:, columns] = obs.cmd_depth.reshape(R, -1)
            tally.actions(own.observation.action_code, now)
            speed[tally.finished] = 0.0     # a run that has ended (interception) is stopped
            if self.on_tick is not None:
                self.on_tick(k, now, snap, teams)
            batch.set_commands(speed, heading, depth)
            batch.step(self.steps_per_tick)
            if self.record:
                ops.append(("commands", speed.copy(), heading.copy(), depth.copy()))
                ops.append(("step", self.steps_per_tick))
            ticks += 1
            finished = cast(np.ndarray, tally.finished.reshape(K, S).all(axis=1))   # (K,), not a scalar
            ended = [b for b, done in enumerate(finished) if done and results[order[b]] is None]
            if ended:
                self._collect(results, ended, order, batch, tally, own.strikes, own.hits, designed,
                              ticks, seeds, ops)
                if all(r is not None for r in results):
                    break
        left = [b for b in range(K) if results[order[b]] is None]
        if left:
            self._collect(results, left, order, batch, tally, own.strikes, own.hits, designed,
                          ticks, seeds, ops)
        return filled(results, "rollout results")

    def _collect(self, results, blocks, order, batch, tally, strikes, hits, designed, ticks, seeds, ops) -> None:
        """The results of the trees in `blocks` (block b: world runs b*S..(b+1)*S-1) as the world is now."""
        S = self.runs
        cov, ovl = batch.coverage_fractions()
        metrics = tally.metrics(batch.states(), np.asarray(cov)[:, designed], np.asarray(ovl)[:, designed],
                                strikes, hits, ticks * self.control_period, ticks)
        V = batch.num_vehicles
        for b in blocks:
            part = RunMetrics(**{name: np.array(values[b * S:(b + 1) * S])
                                 for name, values in metrics.__dict__.items()})
            ran = tally.ran[b * S:(b + 1) * S].any(axis=0)
            ran[0] = False                                   # code 0: no action this tick
            results[order[b]] = RolloutResult(metrics=part, seeds=list(seeds), ticks=ticks,
                                              vehicle_steps=ticks * self.steps_per_tick * S * V,
                                              operations=ops, batch=batch if self.record else None,
                                              actions_run=frozenset(int(c) for c in np.flatnonzero(ran)))

    def _team(self, batch, name: str, index: int, groups: list, total_runs: int, ops: list) -> TeamRun:
        """The team `name` over all `total_runs` world runs; `groups` lists its trees, one shape per group.

        Group g's trees take the next len(groups[g]) blocks of S runs (tree j
        of the group block j of them) and tick as one instance for the
        agents of those runs, on the window of them (when there are several
        groups), with per-agent values for the leaf literals its trees
        disagree on.
        """
        sc = self.scenario
        layout = TeamLayout.from_scenario(sc, name, total_runs)
        V = len(sc.vehicles)
        indices = layout.vehicle_indices
        vehicles = slice(int(indices[0]), int(indices[-1]) + 1)   # the C++ parser lists vehicles team by team
        record = self.record
        strikes, hits = np.zeros(total_runs), np.zeros(total_runs)

        def fire(agents: np.ndarray, targets: np.ndarray) -> np.ndarray:
            run = agents // layout.team_size
            shooters = indices[agents % layout.team_size]
            grid = np.full((total_runs, V), -1, dtype=np.int64)
            grid[run, shooters] = targets
            result = np.asarray(batch.strike(grid))
            if record:
                ops.append(("strike", grid))
            mine = result[run, shooters]
            np.add.at(strikes, run, (mine >= STRIKE_MISS) & (mine <= STRIKE_DESTROYED))
            np.add.at(hits, run, (mine == STRIKE_HIT) | (mine == STRIKE_DESTROYED))
            return mine

        obs = Observation(layout, StrikeChannel(fire), compiled=True)
        N, Vt, S = layout.n_agents, layout.team_size, self.runs
        role = self.role if name == self.mission.team else None
        roles = role is not None
        members = np.tile(self.role_members[role], total_runs) if role is not None else None
        instances: list = []
        start = 0
        for trees in groups:
            runs = slice(start * S, (start + len(trees)) * S) if len(groups) > 1 else slice(0, total_runs)
            view: Observation | ObservationWindow = obs if len(groups) == 1 else ObservationWindow(obs, runs)
            n = view.n_agents
            agents: np.ndarray | None = None
            if roles:
                assert members is not None   # the role's vehicles, tiled over every run
                agents = members[runs.start * Vt:runs.stop * Vt].copy()
                agents.flags.writeable = False
            ports = _per_agent_ports(trees, S * Vt, 0, n)
            instances.append((trees[0].instantiate(n, port_values=ports), agents, view))
            start += len(trees)
        if roles:
            for r, tree in self.role_compiled.items():
                role_agents = np.tile(self.role_members[r], total_runs)
                role_agents.flags.writeable = False
                instances.append((tree.instantiate(N), role_agents, obs))
        return TeamRun(name=name, team_index=index, vehicles=vehicles, observation=obs, instances=instances,
                       strikes=strikes, hits=hits)

    @staticmethod
    def _snapshot(batch, now: float, st: dict) -> WorldSnapshot:
        """This tick's world facts; contact arrays cut to the slots some vehicle fills.

        The world reports a fixed number of contact slots per vehicle (16),
        nearest first, and rarely more than a few are filled: the world cuts
        its contact arrays to the slots the fullest vehicle fills
        (`contacts(trim=True)`), so every contact computation of the tick
        (observations, leaves, tallies) works on the filled slots only and
        the world fills no more than those. The slots cut off are invalid
        for every vehicle, so no result depends on the cut. The world's
        bit-set summary of the contacts (`contact_sets`) comes along when it
        has one, so the tallies need no pass over the slots.
        """
        ct = batch.contacts(trim=True)
        return WorldSnapshot(
            time=now, x=st["x"], y=st["y"], yaw=st["yaw"], speed=st["u"], depth=st["depth"],
            alive=st["alive"], survival=st["survival"], capacity=st["capacity"], energy=st["energy"],
            contact_count=ct["count"], contact_kind=ct["kind"], contact_range=ct["range"],
            contact_bearing=ct["bearing"], contact_x=ct["x"], contact_y=ct["y"],
            contact_radius=ct["radius"], contact_vehicle=ct["vehicle"],
            contact_obstacle=ct["obstacle"], coverage=None,
            contact_sets={name: ct[name] for name in _SET_NAMES} if "held_set" in ct else None)

    @staticmethod
    def _team_snapshot(snap: WorldSnapshot, coverage: _CoverageReader, team: TeamRun) -> WorldSnapshot:
        """The snapshot with the team's coverage.

        A shallow copy (what dataclasses.replace gives, without running
        __init__ again: this is done for every team in every tick).
        """
        view = WorldSnapshot.__new__(WorldSnapshot)
        view.__dict__.update(snap.__dict__)
        view.coverage = coverage.team(team.team_index)
        view.coverage_fraction = coverage.fractions[:, team.team_index]
        return view


def _per_agent_ports(compiled: list, agents_per_tree: int, first: int, n_agents: int) -> dict:
    """{node index: {port: (n_agents,) values}} for the leaf literals the trees `compiled` disagree on.

    Tree k's value fills agents first + k * agents_per_tree onwards; the
    agents of no tree (another group's, masked out) get tree 0's value.
    """
    if len(compiled) == 1:
        return {}
    out: dict = {}
    stop = first + len(compiled) * agents_per_tree
    for node in compiled[0].nodes:
        if node.kind != "leaf":
            continue
        for p, binding in enumerate(node.ports):
            if binding.key is not None:
                continue
            values = [c.nodes[node.index].ports[p].value for c in compiled]
            if any(v != values[0] or type(v) is not type(values[0]) for v in values[1:]):
                given = np.array(values)
                column = np.empty(n_agents, dtype=given.dtype)
                column[:] = given[0]
                column[first:stop] = np.repeat(given, agents_per_tree)
                out.setdefault(node.index, {})[binding.name] = column
    return out


class _Tally:
    """The per-run metric accumulators of a rollout (what the world and the team did)."""

    def __init__(self, scenario: Scenario, mission, runs: int, own: slice, catalogue,
                 obstacles: np.ndarray | None = None):
        S = runs
        area = scenario.area
        self.area = (area.x_min, area.x_max, area.y_min, area.y_max)
        self.obstacles = np.zeros((S, 0, 3)) if obstacles is None else np.asarray(obstacles, dtype=float)
        self.clearance: np.ndarray = np.full(S, np.inf)
        V = len(scenario.vehicles)
        self.S, self.V = S, V
        self.own = own
        self.own_mask = np.zeros(V, dtype=bool)
        self.own_mask[own] = True
        self.L = np.array([v.L for v in scenario.vehicles], dtype=float)
        self.n_targets = V + len(scenario.obstacles)
        if self.n_targets > 64:
            raise ValueError(f"the rollout tallies contacts as 64-bit sets: at most 64 vehicles and obstacles, "
                             f"scenario '{scenario.name}' has {self.n_targets}")
        Vo = own.stop - own.start
        self.was_held = np.zeros((S, Vo), dtype=np.uint64)
        self.was_classified = np.zeros((S, Vo), dtype=np.uint64)
        self.detections = np.zeros(S)
        self.classifications = np.zeros(S)
        self.pending = np.full((S, Vo), np.nan)        # time of an unanswered enemy classification
        self.response_sum = np.zeros(S)
        self.reactions = np.zeros(S)
        actions = catalogue.actions()
        reacting = np.zeros(max((a.code for a in actions), default=0) + 1, dtype=bool)
        reacting[[a.code for a in actions if a.reacts]] = True
        self.reacting = reacting
        self.ran = np.zeros((S, reacting.size), dtype=bool)   # (run, action code): some own vehicle ran it
        self.target = scenario.vehicle(mission.target).index if mission.target else -1
        self.intercept_range = mission.intercept_range
        self.held_ticks = np.zeros(S)
        self.intercept_time = np.full(S, np.nan)
        self.closest = np.full(S, np.inf)
        self.initial = np.full(S, np.nan)
        self.started = False
        # Runs that have ended early (interception): their safety counts are frozen there.
        self.finished = np.zeros(S, dtype=bool)
        self.frozen_collisions = np.zeros(S)
        self.frozen_out_of_bounds = np.zeros(S)

    def observe(self, snap: WorldSnapshot, states: dict, now: float) -> None:
        """Contacts acquired and classified since the last tick; the clearance; the target's distance.

        With the world's contact sets and at least `COMPILED_FROM` own
        vehicles over the runs, the contacts and the clearance are counted
        in one compiled pass (`_contacts_and_clearance`); otherwise by the
        array formulation (`_count_contacts`, `_clearance`), which gives
        the same numbers to the bit.
        """
        held, classified, enemy = self._contacts_seen(snap)
        if snap.contact_sets is not None and held.size >= COMPILED_FROM:
            x_min, x_max, y_min, y_max = self.area
            kernel(_contacts_and_clearance)(
                held, classified, enemy, self.was_held, self.was_classified, self.pending, float(now),
                self.detections, self.classifications, snap.x, snap.y, snap.alive, self.own.start,
                x_min, x_max, y_min, y_max, self.obstacles, self.finished, self.clearance)
        else:
            self._count_contacts(held, classified, enemy, now)
            self._clearance(snap)
        self.was_held, self.was_classified = held, classified
        target = self.target
        if target < 0:
            return
        own = self.own
        self.held_ticks += ((held & np.uint64(1 << target)) != 0).any(axis=1)
        d = np.hypot(snap.x[:, own] - snap.x[:, target:target + 1], snap.y[:, own] - snap.y[:, target:target + 1])
        d = np.where(snap.alive[:, own], d, np.inf)
        d = d[np.arange(self.S), np.argmin(d, axis=1)]
        if not self.started:
            self.initial[:] = d
            self.started = True
        self.closest = np.minimum(self.closest, d)
        if self.intercept_range > 0:
            newly = np.isnan(self.intercept_time) & (d <= self.intercept_range)
            if newly.any():
                self.intercept_time[newly] = now
                self.finished |= newly
                self.frozen_collisions[newly] = states["collisions"][newly][:, own].sum(axis=1)
                self.frozen_out_of_bounds[newly] = states["out_of_bounds"][newly][:, own].sum(axis=1)

    def _count_contacts(self, held: np.ndarray, classified: np.ndarray, enemy: np.ndarray, now: float) -> None:
        """Acquisitions and classifications since the last tick; the enemy classifications not yet answered."""
        self.detections += np.bitwise_count(held & ~self.was_held).sum(axis=1)
        self.classifications += np.bitwise_count(classified & ~self.was_classified).sum(axis=1)
        enemy_now = (enemy & ~self.was_classified) != 0
        self.pending = np.where(enemy_now & np.isnan(self.pending), now, self.pending)

    def _clearance(self, snap: WorldSnapshot) -> None:
        """The smallest distance of a live own vehicle to the area's edge or an obstacle's edge, so far."""
        own = self.own
        x, y = snap.x[:, own], snap.y[:, own]
        x_min, x_max, y_min, y_max = self.area
        near = np.minimum(np.minimum(x - x_min, x_max - x), np.minimum(y - y_min, y_max - y))
        if self.obstacles.shape[1]:
            o = self.obstacles
            gap = np.hypot(x[:, :, None] - o[:, None, :, 0], y[:, :, None] - o[:, None, :, 1]) - o[:, None, :, 2]
            near = np.minimum(near, gap.min(axis=2))
        nearest = np.where(snap.alive[:, own], near, np.inf).min(axis=1)
        self.clearance = np.where(self.finished, self.clearance, np.minimum(self.clearance, nearest))

    def actions(self, action_code: np.ndarray, now: float) -> None:
        """The actions run (per run, `ran`); response times: a reacting action run by a vehicle with an
        unanswered classification."""
        codes = action_code.reshape(self.S, -1)
        self.ran[np.arange(self.S)[:, None], codes] = True
        reacted = self.reacting[codes]
        answered = reacted & np.isfinite(self.pending)
        if answered.any():
            self.response_sum += np.where(answered, now - self.pending, 0.0).sum(axis=1)
            self.reactions += answered.sum(axis=1)
            self.pending[answered] = np.nan

    def all_intercepted(self) -> bool:
        return bool(self.finished.all())

    def metrics(self, final: dict, coverage, overlap, strikes: np.ndarray, hits: np.ndarray, elapsed: float,
                ticks: int) -> RunMetrics:
        own, mask = self.own, self.own_mask
        alive = final["alive"].astype(bool)
        v = np.where(alive, final["survival"], 0.0)
        red_value = (self.L[mask][None, :] * v[:, mask]).sum(axis=1)
        blue_value = (self.L[~mask][None, :] * v[:, ~mask]).sum(axis=1)
        eq2 = (red_value - blue_value) / max(self.L[mask].sum(), 1e-12)
        if self.intercept_range > 0:
            duration = np.where(np.isfinite(self.intercept_time), self.intercept_time, elapsed)
        else:
            duration = np.full(self.S, elapsed)
        return RunMetrics(
            coverage=np.array(coverage, dtype=float), overlap=np.array(overlap, dtype=float),
            eq2=eq2, target_held=self.held_ticks / max(ticks, 1),
            detections=self.detections, classifications=self.classifications,
            strikes=strikes.copy(), hits=hits.copy(),
            survival=final["survival"][:, own].mean(axis=1),
            disabled=(~alive[:, own]).sum(axis=1).astype(float),
            enemies_disabled=(~alive[:, ~mask]).sum(axis=1).astype(float),
            collisions=np.where(self.finished, self.frozen_collisions,
                                final["collisions"][:, own].sum(axis=1)).astype(float),
            out_of_bounds=np.where(self.finished, self.frozen_out_of_bounds,
                                   final["out_of_bounds"][:, own].sum(axis=1)).astype(float),
            intercept_time=self.intercept_time, closest_approach=self.closest, initial_distance=self.initial,
            response_time=np.where(self.reactions > 0, self.response_sum / np.maximum(self.reactions, 1), np.nan),
            reactions=self.reactions, duration=duration, clearance=self.clearance.copy())

    def _contacts_seen(self, snap: WorldSnapshot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(held, classified, classified enemy), each (S, Vo) target bit sets of the own vehicles' sonar.

        Read from the world's own summary when the snapshot has one,
        otherwise worked out from the contact arrays (the same sets).
        """
        own = self.own
        sets = snap.contact_sets
        if sets is not None:
            return sets["held_set"][:, own], sets["classified_set"][:, own], sets["enemy_set"][:, own]
        count = snap.contact_count[:, own]
        kind = snap.contact_kind[:, own]
        K = kind.shape[2]
        valid = np.arange(K)[None, None, :] < count[:, :, None]
        target = np.where(snap.contact_vehicle[:, own] >= 0, snap.contact_vehicle[:, own],
                          self.V + snap.contact_obstacle[:, own])
        bits = np.where(valid, np.left_shift(np.uint64(1), np.maximum(target, 0).astype(np.uint64)), np.uint64(0))
        held = np.bitwise_or.reduce(bits, axis=2)
        classified = np.bitwise_or.reduce(np.where(kind != 0, bits, np.uint64(0)), axis=2)
        enemy = np.bitwise_or.reduce(np.where(kind == ENEMY, bits, np.uint64(0)), axis=2)
        return held, classified, enemy


def _contacts_and_clearance(held, classified, enemy, was_held, was_classified, pending, now, detections,
                            classifications, x, y, alive, first, x_min, x_max, y_min, y_max, obstacles, finished,
                            clearance):
    """`_Tally._count_contacts` and `_Tally._clearance` in one compiled pass, in place, run by run.

    held, classified, enemy, was_held, was_classified, pending: (S, Vo), the
    own vehicles' sets; x, y, alive: (S, V) of every vehicle, the own ones
    from column `first`; obstacles (S, O, 3). The same operations as the
    array formulation (integer bit counts; hypot, the C library's in both;
    minima that keep a NaN as numpy's do), so the same numbers to the bit.
    """
    S, Vo = held.shape
    n_obstacles = obstacles.shape[1]
    one = np.uint64(1)
    for s in range(S):
        acquired = 0
        named = 0
        nearest = np.inf
        for m in range(Vo):
            fresh = held[s, m] & ~was_held[s, m]
            while fresh:
                fresh &= fresh - one
                acquired += 1
            fresh = classified[s, m] & ~was_classified[s, m]
            while fresh:
                fresh &= fresh - one
                named += 1
            if (enemy[s, m] & ~was_classified[s, m]) != 0 and np.isnan(pending[s, m]):
                pending[s, m] = now
            v = first + m
            if not alive[s, v]:
                continue
            px, py = x[s, v], y[s, v]
            a, b = px - x_min, x_max - px
            ex = a if a <= b or a != a else b
            a, b = py - y_min, y_max - py
            ey = a if a <= b or a != a else b
            near = ex if ex <= ey or ex != ex else ey
            for j in range(n_obstacles):
                gap = math.hypot(px - obstacles[s, j, 0], py - obstacles[s, j, 1]) - obstacles[s, j, 2]
                near = near if near <= gap or near != near else gap
            nearest = nearest if nearest <= near or nearest != nearest else near
        detections[s] += acquired
        classifications[s] += named
        if not finished[s]:
            c = clearance[s]
            clearance[s] = c if c <= nearest or c != c else nearest


class _CoverageReader:
    """This tick's coverage: fractions always, the grids only if a leaf asks for a map.

    The grids are the world's own counts (`coverage_view`, read-only, no
    copy): valid for this tick, which is all a reader lives for (the next
    step changes them in place).
    """

    def __init__(self, batch):
        self.batch = batch
        self.fractions = np.asarray(batch.coverage_fractions()[0])
        self._grids = None

    def grids(self) -> np.ndarray:
        if self._grids is None:
            self._grids = np.asarray(self.batch.coverage_view())
        return self._grids

    def team(self, index: int) -> _TeamCoverage:
        return _TeamCoverage(self, index)


class _TeamCoverage:
    __slots__ = ("reader", "index")

    def __init__(self, reader: _CoverageReader, index: int):
        self.reader = reader
        self.index = index

    def grid(self) -> np.ndarray:
        return self.reader.grids()[:, self.index]


def replay(scenario: Scenario, seeds: list[int], physics_dt: float, operations: list):
    """Apply recorded world operations to a fresh batch; return it (for comparison)."""
    auv_world = world_module()
    batch = auv_world.Batch(str(scenario.path), seeds, dt=physics_dt)
    for op in operations:
        if op[0] == "strike":
            batch.strike(op[1])
        elif op[0] == "commands":
            batch.set_commands(op[1], op[2], op[3])
        elif op[0] == "step":
            batch.step(op[1])
        elif op[0] == "lose":
            batch.lose(op[1])
        else:
            raise ValueError(f"unknown recorded operation {op[0]!r}")
    return batch

