"""What arrived on ROS topics, and when: the record an integration check asserts on.

A rostest check of the fleet subscribes to a topic or two per vehicle
(odometry, commands, BTStatus, the tree XML), lets the mission run, and then
asserts on what arrived. Each check needs the same three things, so they
live here once:

- `TopicRecord.follow(topic, type, keep)` keeps every message as
  `(sim time of arrival, keep(msg))`, one list per topic, appended under the
  record's lock by rospy's callback threads; `keep` picks the fields a check
  needs, so the record holds plain values, not messages;
- `series`, `latest`, `since` hand out copies taken under that lock, so an
  assertion never reads a list that a callback is appending to;
- `wait_until` and `wait_sim` wait bounded twice: in sim time (the
  condition's own deadline) and in wall time (a stalled simulator fails the
  check instead of hanging it until rostest's time limit).

Only rospy is needed; the record is made after `rospy.init_node`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import rospy


def sim_now() -> float:
    """The ROS clock (sim time under use_sim_time) in seconds."""
    return rospy.Time.now().to_sec()


class TopicRecord:
    """Every message of the followed topics, stamped with its sim time of arrival."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self._series: dict[str, list[tuple[float, Any]]] = {}
        self._subscribers: list = []

    def follow(self, topic: str, msg_type: type, keep: Callable[[Any], Any] | None = None) -> None:
        """Subscribe to `topic`; keep `keep(msg)` (the message itself by default) for every message."""
        series = self._series.setdefault(topic, [])
        pick = keep if keep is not None else (lambda msg: msg)

        def on_message(msg: Any) -> None:
            value = pick(msg)
            with self.lock:
                series.append((sim_now(), value))

        self._subscribers.append(rospy.Subscriber(topic, msg_type, on_message))

    def series(self, topic: str) -> list[tuple[float, Any]]:
        """A copy of what arrived on `topic`: (sim time, value) in arrival order."""
        with self.lock:
            return list(self._series[topic])

    def values(self, topic: str) -> list[Any]:
        return [value for _, value in self.series(topic)]

    def since(self, topic: str, start: float) -> list[Any]:
        """The values that arrived on `topic` after sim time `start`."""
        return [value for t, value in self.series(topic) if t > start]

    def latest(self, topic: str, default: Any = None) -> Any:
        """The last value that arrived on `topic`, or `default` when none did."""
        with self.lock:
            series = self._series[topic]
            return series[-1][1] if series else default

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self._series[topic])


def wait_until(what: str, predicate: Callable[[], bool], *, wall_seconds: float,
               sim_seconds: float | None = None, poll: float = 0.05) -> None:
    """Return once `predicate()` holds; AssertionError naming `what` when a deadline passes first.

    `sim_seconds` bounds the wait in sim time (None: no sim-time deadline), `wall_seconds` in wall time.
    """
    start_wall, start_sim = time.time(), sim_now()
    while not predicate():
        if sim_seconds is not None and sim_now() - start_sim > sim_seconds:
            raise AssertionError(f"{what}: not within {sim_seconds:.1f} s of sim time")
        if time.time() - start_wall > wall_seconds:
            raise AssertionError(f"{what}: not within {wall_seconds:.1f} s of wall time (sim time "
                                 f"advanced {sim_now() - start_sim:.1f} s)")
        time.sleep(poll)


def wait_sim(seconds: float, *, wall_seconds: float) -> None:
    """Let `seconds` of sim time pass; AssertionError when that takes more than `wall_seconds` of wall time."""
    start = sim_now()
    wait_until(f"{seconds:.1f} s of sim time to pass (sim time stalled?)", lambda: sim_now() - start >= seconds,
               wall_seconds=wall_seconds)


def odom_xy(msg: Any) -> tuple[float, float]:
    """The position of a nav_msgs/Odometry, as (x, y)."""
    p = msg.pose.pose.position
    return p.x, p.y


def distance_moved(points: list[tuple[float, float]]) -> float:
    """Straight-line distance from the first to the last (x, y) point; 0 for fewer than two."""
    if len(points) < 2:
        return 0.0
    return math.hypot(points[-1][0] - points[0][0], points[-1][1] - points[0][1])
