"""The team's view of the fleet topics, as the `WorldSnapshot` the leaves read.

The leaves of the default library never see ROS. In a rollout they see a
`bt_synth.observation.Observation` filled from the batch world's arrays;
here the same `WorldSnapshot` (S = 1 run) is filled from the latest
messages of the fleet topics, so one leaf implementation serves both.

Design choices:

- ROS-free. `FleetView` takes plain values (`OdomReading`,
  `StatusReading`, `ContactReading`, a coverage grid as a flat list) that
  the rospy node copies out of `nav_msgs/Odometry`,
  `auv_dynamics_cpp/VehicleStatus`, `ContactArray` and
  `nav_msgs/OccupancyGrid`; the tests drive it directly.
- What the rollout gives the leaves, from the topics a vehicle of the team
  would have: its own odometry, status and sonar contacts; its teammates'
  positions (the acoustic comms of a real team; the observation itself
  applies the comms range); the team's coverage map
  (`/fleet/coverage/<team>`, visit counts clamped to 100 by the simulator,
  which changes nothing for the leaves: they read `count > 0`). Vehicles of
  other teams appear only as contacts, exactly as in the rollout's
  `Observation`.
- Contacts are named on the wire (`red_3`, `obstacle_2`); the snapshot wants
  indices, so vehicle names are looked up in the scenario and `obstacle_<k>`
  gives obstacle k. An unknown name is a contact the leaves cannot act on
  by identity: it keeps its geometry and kind with no index (-1, -1).
- A vehicle the view has never heard from is not alive in the snapshot
  (teammates neither count it nor link to it); its pose is its nominal
  start so that no NaN reaches a leaf.
- Staleness is measured in sim time on the odometry's arrival time: a
  vehicle whose last odometry is older than `odom_timeout` (0.5 s, docs/ARCHITECTURE.md,
  runtime graph) is stale, and the executive commands it zero speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bt_synth.observation import WorldSnapshot

DEFAULT_ODOM_TIMEOUT = 0.5   # s of sim time without odometry before a vehicle counts as stale


@dataclass(frozen=True)
class OdomReading:
    """One odometry message: pose in the ENU map frame, surge speed, depth (positive down)."""

    x: float
    y: float
    yaw: float
    speed: float
    depth: float


@dataclass(frozen=True)
class StatusReading:
    """One vehicle status message."""

    alive: bool
    survival: float
    capacity: int
    energy: float


@dataclass(frozen=True)
class ContactReading:
    """One sonar contact: `name` is the wire id (`blue_0`, `obstacle_3`), `bearing` absolute (ENU)."""

    name: str
    kind: int
    range: float
    bearing: float
    x: float
    y: float
    radius: float


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad, counter-clockwise from +x) of an orientation quaternion, in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class FleetView:
    """The latest fleet messages a team's executive has received, turned into snapshots."""

    def __init__(self, scenario, team: str, *, odom_timeout: float = DEFAULT_ODOM_TIMEOUT,
                 max_contacts: int | None = None):
        members = scenario.team_vehicles(team)
        if not members:
            raise ValueError(f"team '{team}' has no vehicles in scenario '{scenario.name}'")
        self.scenario = scenario
        self.team = team
        self.odom_timeout = float(odom_timeout)
        self.names = [v.name for v in members]
        self.member_index = np.array([v.index for v in members], dtype=np.int64)
        self._position_in_team = {v.name: k for k, v in enumerate(members)}
        self._vehicle_index = {v.name: v.index for v in scenario.vehicles}
        self.n_vehicles = len(scenario.vehicles)
        self.n_obstacles = len(scenario.obstacles)
        self.max_contacts = int(max_contacts or scenario.sensors.max_contacts)
        self.forget()

    def forget(self) -> None:
        """Drop every reading (a restarted simulator): back to the scenario's start, nothing heard."""
        scenario = self.scenario
        V, K = self.n_vehicles, self.max_contacts
        self.x = np.array([v.start[0] for v in scenario.vehicles], dtype=float)
        self.y = np.array([v.start[1] for v in scenario.vehicles], dtype=float)
        self.yaw = np.array([v.start[2] for v in scenario.vehicles], dtype=float)
        self.speed = np.zeros(V)
        self.depth = np.zeros(V)
        self.alive = np.zeros(V, dtype=bool)            # True once odometry and an alive status arrived
        self.status_alive = np.ones(V, dtype=bool)
        self.heard = np.zeros(V, dtype=bool)
        self.survival = np.array([v.survival for v in scenario.vehicles], dtype=float)
        self.capacity = np.array([v.capacity for v in scenario.vehicles], dtype=np.int64)
        self.energy = np.ones(V)
        self.odom_time = np.full(V, -math.inf)
        self.contact_count = np.zeros(V, dtype=np.int64)
        self.contact_kind = np.zeros((V, K), dtype=np.uint8)
        self.contact_range = np.zeros((V, K))
        self.contact_bearing = np.zeros((V, K))
        self.contact_x = np.zeros((V, K))
        self.contact_y = np.zeros((V, K))
        self.contact_radius = np.zeros((V, K))
        self.contact_vehicle = np.full((V, K), -1, dtype=np.int64)
        self.contact_obstacle = np.full((V, K), -1, dtype=np.int64)
        self.coverage: np.ndarray | None = None   # (1, ny, nx) uint16 visit counts of the team, once received
        self.coverage_time = -math.inf

    # -- input ----------------------------------------------------------------------------

    def _column(self, name: str) -> int:
        index = self._vehicle_index.get(name)
        if index is None:
            raise KeyError(f"vehicle '{name}' is not in scenario '{self.scenario.name}'")
        return index

    def update_odom(self, name: str, time: float, reading: OdomReading) -> None:
        i = self._column(name)
        self.x[i], self.y[i], self.yaw[i] = reading.x, reading.y, reading.yaw
        self.speed[i], self.depth[i] = reading.speed, reading.depth
        self.odom_time[i] = float(time)
        self.heard[i] = True
        self.alive[i] = self.status_alive[i]

    def update_status(self, name: str, reading: StatusReading) -> None:
        i = self._column(name)
        self.status_alive[i] = bool(reading.alive)
        self.alive[i] = self.heard[i] and bool(reading.alive)
        self.survival[i] = reading.survival
        self.capacity[i] = int(reading.capacity)
        self.energy[i] = reading.energy

    def update_contacts(self, name: str, contacts) -> None:
        """Replace the vehicle's contact list (nearest first); beyond `max_contacts` are dropped."""
        i = self._column(name)
        K = self.max_contacts
        contacts = list(contacts)[:K]
        n = len(contacts)
        self.contact_count[i] = n
        self.contact_kind[i] = 0
        self.contact_vehicle[i] = -1
        self.contact_obstacle[i] = -1
        for k, c in enumerate(contacts):
            self.contact_kind[i, k] = int(c.kind)
            self.contact_range[i, k] = c.range
            self.contact_bearing[i, k] = c.bearing
            self.contact_x[i, k] = c.x
            self.contact_y[i, k] = c.y
            self.contact_radius[i, k] = c.radius
            vehicle, obstacle = self.identify(c.name)
            self.contact_vehicle[i, k] = vehicle
            self.contact_obstacle[i, k] = obstacle

    def identify(self, wire_name: str) -> tuple[int, int]:
        """(vehicle index, obstacle index) of a contact id; -1 where it is not one."""
        index = self._vehicle_index.get(wire_name)
        if index is not None:
            return index, -1
        if wire_name.startswith("obstacle_"):
            tail = wire_name[len("obstacle_"):]
            if tail.isdigit() and int(tail) < self.n_obstacles:
                return -1, int(tail)
        return -1, -1

    def update_coverage(self, time: float, *, width: int, height: int, data) -> None:
        """The team's coverage grid: `data` row-major (row j = y cell j from y_min), as OccupancyGrid."""
        values = np.asarray(data, dtype=np.int16)
        if values.size != width * height:
            raise ValueError(f"coverage grid has {values.size} cells, expected {width} x {height}")
        grid = np.clip(values, 0, None).astype(np.uint16).reshape(1, height, width)
        self.coverage = grid
        self.coverage_time = float(time)

    # -- output ---------------------------------------------------------------------------

    def stale(self, now: float) -> np.ndarray:
        """(Vt,) True for the team's vehicles without odometry for more than `odom_timeout` s."""
        age = float(now) - self.odom_time[self.member_index]
        return ~(age <= self.odom_timeout)

    def team_positions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, yaw) of the team's vehicles as last heard."""
        idx = self.member_index
        return self.x[idx].copy(), self.y[idx].copy(), self.yaw[idx].copy()

    def snapshot(self, now: float) -> WorldSnapshot:
        """A one-run `WorldSnapshot` of the latest readings (arrays copied: later messages do not leak in)."""
        def row(a):
            return a[None, ...].copy()

        fraction = None
        if self.coverage is not None:
            fraction = np.array([float(np.count_nonzero(self.coverage)) / max(self.coverage[0].size, 1)])
        return WorldSnapshot(
            time=float(now), x=row(self.x), y=row(self.y), yaw=row(self.yaw), speed=row(self.speed),
            depth=row(self.depth), alive=row(self.alive), survival=row(self.survival),
            capacity=row(self.capacity), energy=row(self.energy),
            contact_count=row(self.contact_count), contact_kind=row(self.contact_kind),
            contact_range=row(self.contact_range), contact_bearing=row(self.contact_bearing),
            contact_x=row(self.contact_x), contact_y=row(self.contact_y),
            contact_radius=row(self.contact_radius), contact_vehicle=row(self.contact_vehicle),
            contact_obstacle=row(self.contact_obstacle),
            coverage=None if self.coverage is None else self.coverage.copy(), coverage_fraction=fraction)
