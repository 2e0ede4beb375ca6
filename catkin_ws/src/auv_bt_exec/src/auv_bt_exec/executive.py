"""The executive's decision step: one team's tree ticked once for all its vehicles.

One executive per team, ticking the team's vehicles as one engine batch
(S = 1 run, one agent per vehicle), exactly as a rollout ticks a team: the
same compiled tree, the same `Observation`, the same
`bt_synth.leaves.finish_commands` after the tick. The team runs one tree,
as in the rollouts and in what the synthesizer designs; a new tree (from a
file or the `/<v>/bt/xml` topic) replaces it for the whole team.

Trees per vehicle (roles). The vehicles of a team may run different
trees (a scenario's roles: patrol and trap). `TeamTrees` groups the team's
vehicles by the tree they run (by its canonical text) and keeps one
`TeamExecutive` per distinct tree, made with the agent mask of its
vehicles (`members`): it ticks only them, over its own observation of the
whole team (teammates, shared coverage), and commands only them, so every
vehicle gets its own tree's commands and a group's tree runs once for all
its vehicles. A tree sent for some vehicles moves them to that tree's
group (made when new, starting from IDLE for them); a group left without
vehicles is dropped.

`TeamExecutive.tick(now)` is ROS-free; the rospy node feeds a
`FleetView` from the topics, calls `tick` every control period and
publishes what it returns. Each tick:

1. the team's vehicles whose odometry is stale (no message for
   `odom_timeout` s of sim time) or who are disabled are *not* ticked: their
   nodes keep their statuses, and they are commanded zero speed, holding
   their last heading and depth set-points. When odometry returns they are
   ticked again and the tree resumes where it was;
2. the other vehicles are ticked (`tick_once`), their collision avoidance
   and bounded turns applied (`finish_commands`);
3. every vehicle gets a finite `Command`: the simulator refuses NaN, so a
   heading or depth the tree left unset keeps the last set-point sent (the
   current heading / depth before the first). A vehicle for which no action
   set a speed this tick gets no command at all (`None`), as in the
   rollout: the simulator's 1 s command-hold limit then stops it.

What a tick reports. BehaviorTree.CPP resets a node to IDLE when its
parent completes, and the whole tree when the root completes, so the
statuses *after* a tick of a reactive tree whose root returns SUCCESS or
FAILURE every tick (a fallback ending in `Hold`, an `Accelerate` that
reached its speed) are all IDLE: they say nothing about what ran. What
the executive publishes (`TeamTick.tick_statuses`, the BTStatus message)
is, per node, the status it returned when it was ticked in this tick, and
for a node not ticked this tick its status after the tick (a
SequenceWithMemory's completed children keep SUCCESS). So the root shows
what the tree returned, every tick. This is also what Groot2 shows: its
monitor keeps the last status a node had before it was reset to IDLE. A
vehicle that was not ticked repeats the statuses of its last tick (IDLE
before its first).

Strikes. A Strike leaf's request (shooter: a team vehicle, target: a
scenario vehicle index) goes to `strike_service(shooter_name,
target_name)`, which returns the world's result code; the rospy node
passes a call of fleet_sim's `/fleet/strike` service, so the simulator's
engagement rules (range, capacity, reload, hit draw) decide, as the batch
world's do in a rollout. Without a service (none given, or the call
fails) a request is answered STRIKE_UNAVAILABLE, the world's code for a
shot it refuses, and the Strike leaf fails. `strike_requests` counts
requests, `strike_results` the codes returned.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from auv_bt_exec.snapshot_from_topics import FleetView
from bt_synth.engine import CompiledTree, compile_tree
from bt_synth.leaves import finish_commands
from bt_synth.leaves.registry import default_registry
from bt_synth.observation import Observation, StrikeChannel, TeamLayout
from bt_synth.tree import BehaviorTree
from bt_synth.world_codes import StrikeResult

STRIKE_UNAVAILABLE = int(StrikeResult.INVALID_TARGET)   # the world's code for a request it cannot serve


@dataclass(frozen=True)
class Command:
    """Set-points for one vehicle, all finite (VehicleCommand)."""

    speed: float
    heading: float
    depth: float


@dataclass
class TeamTick:
    """What one tick of the team's tree produced."""

    tick: int
    time: float
    commands: list            # per team vehicle: Command or None (no command this tick)
    statuses: np.ndarray      # (n_nodes, Vt) uint8 node statuses after the tick (BT.CPP's status()), uid = row + 1
    # (n_nodes, Vt) uint8 what the tick showed (module docstring): returned if ticked, else statuses
    tick_statuses: np.ndarray
    returned: np.ndarray      # (n_nodes, Vt) uint8 what each node returned when ticked this tick
    node_ticked: np.ndarray   # (n_nodes, Vt) bool: the node was ticked this tick
    root_status: np.ndarray   # (Vt,) uint8
    ticked: np.ndarray        # (Vt,) bool: vehicles whose tree was ticked
    stale: np.ndarray         # (Vt,) bool: vehicles without fresh odometry
    action_code: np.ndarray   # (Vt,) the `code` of the library action that ran, 0: none


class TeamExecutive:
    """A team's tree, its observation and its command memory (see the module docstring)."""

    def __init__(self, *, scenario, catalogue, team: str, tree: BehaviorTree, view: FleetView,
                 registry=None, strike_service=None, members: np.ndarray | None = None):
        self.scenario = scenario
        self.catalogue = catalogue
        self.team = team
        self.view = view
        self.registry = registry or default_registry()
        self.layout = TeamLayout.from_scenario(scenario, team, 1)
        self.names = list(view.names)
        n = self.layout.team_size
        self.members = np.ones(n, dtype=bool) if members is None else np.array(members, dtype=bool)
        if self.members.shape != (n,):
            raise ValueError(f"members must be a ({n},) mask of the team's vehicles, got {self.members.shape}")
        self.strike_service = strike_service
        self.strike_requests = 0
        self.strike_results: Counter = Counter()
        self.tick_count = 0
        self.last_heading = np.full(n, np.nan)
        self.last_depth = np.full(n, np.nan)
        self.tree_version = 0
        self._install(tree, compile_tree(tree, catalogue=self.catalogue, leaves=self.registry))

    @property
    def team_size(self) -> int:
        return self.layout.team_size

    def load_tree(self, tree: BehaviorTree) -> None:
        """Compile `tree` (raises InputError if it does not fit the catalogue or leaves) and run it from now.

        The running tree is halted first; the new one starts from IDLE with a
        fresh observation (leaf memory such as search lanes belongs to a tree).
        """
        compiled = compile_tree(tree, catalogue=self.catalogue, leaves=self.registry)
        self.instance.halt()
        self._install(tree, compiled)

    def _install(self, tree: BehaviorTree, compiled: CompiledTree) -> None:
        self.tree = tree
        self.compiled = compiled
        self.instance = compiled.instantiate(self.team_size)
        self.last_tick_statuses: np.ndarray = np.zeros((compiled.size, self.team_size), dtype=np.uint8)
        self.observation = Observation(self.layout, StrikeChannel(self._fire))
        self.tree_version += 1

    def restart(self) -> None:
        """Run the current tree from IDLE with fresh memory, as after a simulator restart (the
        tick count goes on, so published ticks stay in order)."""
        self.load_tree(self.tree)
        self.last_heading[:] = np.nan
        self.last_depth[:] = np.nan

    def _fire(self, agents: np.ndarray, targets: np.ndarray) -> np.ndarray:
        self.strike_requests += int(len(agents))
        codes = np.full(len(agents), STRIKE_UNAVAILABLE, dtype=np.int64)
        if self.strike_service is not None:
            vehicles = self.scenario.vehicles
            for k, (agent, target) in enumerate(zip(agents.tolist(), targets.tolist())):
                if 0 <= target < len(vehicles):
                    codes[k] = int(self.strike_service(self.names[agent], vehicles[target].name))
        self.strike_results.update(codes.tolist())
        return codes

    @property
    def uids(self) -> np.ndarray:
        """Node uids in depth-first order (BT.CPP's numbering of the tree's XML)."""
        return np.arange(1, self.compiled.size + 1, dtype=np.uint16)

    def tick(self, now: float) -> TeamTick:
        view = self.view
        obs = self.observation
        stale = view.stale(now)
        alive = view.alive[view.member_index]
        ticked = ~stale & alive & self.members
        obs.update(view.snapshot(now))
        n = self.team_size
        if ticked.any():
            result = self.instance.tick_once(time=now, observations=obs, agents=ticked)
            root = result.root_status.copy()
            returned = result.returned
            node_ticked = result.node_ticks > 0
            finish_commands(obs)
        else:
            root = np.zeros(n, dtype=np.uint8)
            returned = np.zeros((self.compiled.size, n), dtype=np.uint8)
            node_ticked = np.zeros((self.compiled.size, n), dtype=bool)
        statuses = self.instance.status()
        shown = np.where(node_ticked, returned, statuses).astype(np.uint8)
        tick_statuses = np.where(ticked[None, :], shown, self.last_tick_statuses)
        self.last_tick_statuses = tick_statuses
        _, _, yaw = view.team_positions()
        depth_now = view.depth[view.member_index]
        commands: list = []
        for k in range(n):
            if not self.members[k]:
                commands.append(None)         # another tree's vehicle (TeamTrees)
                continue
            if not ticked[k]:
                heading = self.last_heading[k] if np.isfinite(self.last_heading[k]) else yaw[k]
                depth = self.last_depth[k] if np.isfinite(self.last_depth[k]) else depth_now[k]
                commands.append(Command(speed=0.0, heading=float(heading), depth=float(depth)))
                continue
            speed = obs.cmd_speed[k]
            if not math.isfinite(speed):
                commands.append(None)
                continue
            heading = obs.cmd_heading[k]
            if not math.isfinite(heading):
                heading = self.last_heading[k] if np.isfinite(self.last_heading[k]) else yaw[k]
            depth = obs.cmd_depth[k]
            if not math.isfinite(depth):
                depth = self.last_depth[k] if np.isfinite(self.last_depth[k]) else depth_now[k]
            self.last_heading[k] = heading
            self.last_depth[k] = depth
            commands.append(Command(speed=float(speed), heading=float(heading), depth=float(depth)))
        out = TeamTick(tick=self.tick_count, time=float(now), commands=commands, statuses=statuses,
                       tick_statuses=tick_statuses,
                       returned=returned, node_ticked=node_ticked, root_status=root, ticked=ticked, stale=stale,
                       action_code=np.where(ticked, obs.action_code, 0).astype(np.int16))
        self.tick_count += 1
        return out


class TeamTrees:
    """The team's vehicles grouped by tree: one `TeamExecutive` per distinct tree (module docstring)."""

    def __init__(self, *, scenario, catalogue, team: str, view: FleetView, registry=None, strike_service=None):
        self.scenario = scenario
        self.catalogue = catalogue
        self.team = team
        self.view = view
        self.registry = registry or default_registry()
        self.strike_service = strike_service
        self.names = list(view.names)
        self.groups: dict[str, TeamExecutive] = {}      # canonical tree text -> its executive

    def executive_of(self, name: str) -> TeamExecutive | None:
        k = self.names.index(name)
        for executive in self.groups.values():
            if executive.members[k]:
                return executive
        return None

    def assign(self, names, tree: BehaviorTree) -> bool:
        """Run `tree` on the vehicles `names` from now; False if they all run it already.

        A tree that does not fit the catalogue or the leaves raises
        InputError and changes nothing.
        """
        key = tree.canonical()
        moving = np.array([n in set(names) for n in self.names])
        unknown = sorted(set(names) - set(self.names))
        if unknown:
            raise ValueError(f"not vehicles of team {self.team}: {', '.join(unknown)}")
        target = self.groups.get(key)
        if target is not None and target.members[moving].all():
            return False
        if target is None:
            target = TeamExecutive(scenario=self.scenario, catalogue=self.catalogue, team=self.team, tree=tree,
                                   view=self.view, registry=self.registry, strike_service=self.strike_service,
                                   members=moving)
        else:
            joining = moving & ~target.members
            target.instance.halt(agents=joining)
            target.members = target.members | moving
        for other_key, executive in list(self.groups.items()):
            if other_key == key:
                continue
            executive.instance.halt(agents=executive.members & moving)
            executive.members = executive.members & ~moving
            if not executive.members.any():
                del self.groups[other_key]
        self.groups[key] = target
        return True

    def restart(self) -> None:
        for executive in self.groups.values():
            executive.restart()

    def tick(self, now: float) -> list[tuple[TeamExecutive, TeamTick]]:
        """Tick every group once; each vehicle's results are in its group's TeamTick."""
        return [(executive, executive.tick(now)) for executive in self.groups.values()]
