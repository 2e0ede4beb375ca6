"""What a recorded mission did, read from its bag without ROS (the `rosbags` package).

`analyse_bag(path)` reads a bag recorded by `launch/mission.launch
record:=true` and returns a `MissionSummary`: coverage over time per team
(`/fleet/state`), world events by type (`/fleet/events`), and per vehicle
the BT ticks (`/<v>/bt/status`: how many, how often the root returned
RUNNING / SUCCESS / FAILURE, and showed IDLE, so that the four add up to
the ticks; how many were not ticked for stale odometry; which nodes were
RUNNING most), the commands
(`/<v>/cmd`: how many, mean commanded speed, how many were zero-speed
stops) and the distance travelled (`/<v>/odom`). `plot_summary` writes a
PNG with the coverage curves and the per-vehicle root statuses over time.

Message definitions come from the bag itself (ROS 1 bags carry them), so
the project's messages need no registration here.
"""

from __future__ import annotations

import math
import re
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader

from bt_synth.world_codes import EventType

EVENT_NAMES = {int(event): event.name.lower() for event in EventType}
STATUS_NAMES = {0: "IDLE", 1: "RUNNING", 2: "SUCCESS", 3: "FAILURE", 4: "SKIPPED"}
_VEHICLE_TOPIC = re.compile(r"^/([a-z]+_[0-9]+)/(odom|cmd|bt/status)$")


@dataclass
class VehicleRecord:
    ticks: int = 0
    root: Counter = field(default_factory=Counter)            # root status name -> ticks (sums to ticks)
    not_ticked: int = 0                                       # BTStatus with ticked false (frozen tree)
    running: Counter = field(default_factory=Counter)         # uid -> ticks it showed RUNNING
    root_series: list = field(default_factory=list)           # (time, root status)
    commands: int = 0
    zero_speed_commands: int = 0
    speed_sum: float = 0.0
    distance: float = 0.0
    last_xy: tuple | None = None


@dataclass
class MissionSummary:
    duration: float
    teams: list
    coverage: dict            # team -> [(time, covered fraction)]
    events: Counter           # event name -> count
    vehicles: dict            # name -> VehicleRecord

    def text(self) -> str:
        lines = [f"mission: {self.duration:.1f} s of sim time"]
        for team in self.teams:
            series = self.coverage.get(team, [])
            final = series[-1][1] if series else float("nan")
            lines.append(f"  coverage {team}: {100 * final:.1f} % at the end")
        lines.append("  events: " + (", ".join(f"{k} {v}" for k, v in sorted(self.events.items())) or "none"))
        lines.append(f"  {'vehicle':<8} {'ticks':>5} {'root RUNNING/SUCCESS/FAILURE/IDLE':>34} {'frozen':>6} "
                     f"{'cmds':>5} {'stops':>5} {'mean v':>7} {'dist m':>7}")
        for name in sorted(self.vehicles):
            r = self.vehicles[name]
            roots = f"{r.root['RUNNING']}/{r.root['SUCCESS']}/{r.root['FAILURE']}/{r.root['IDLE']}"
            mean = r.speed_sum / r.commands if r.commands else float("nan")
            lines.append(f"  {name:<8} {r.ticks:>5} {roots:>34} {r.not_ticked:>6} {r.commands:>5} "
                         f"{r.zero_speed_commands:>5} {mean:>7.2f} {r.distance:>7.0f}")
        return "\n".join(lines)


def analyse_bag(path: str | Path) -> MissionSummary:
    path = Path(path)
    coverage: dict = defaultdict(list)
    events: Counter = Counter()
    vehicles: dict = defaultdict(VehicleRecord)
    teams: list = []
    t0 = None
    t_end = 0.0
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            topic = conn.topic
            if topic == "/clock":
                continue
            vehicle_topic = _VEHICLE_TOPIC.match(topic)
            if topic not in ("/fleet/state", "/fleet/events") and vehicle_topic is None:
                continue
            msg: Any = reader.deserialize(raw, conn.msgtype)
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            t0 = t if t0 is None else min(t0, t)
            t_end = max(t_end, t)
            if topic == "/fleet/state":
                teams = list(msg.teams)
                for team, fraction in zip(msg.teams, msg.coverage):
                    coverage[team].append((t, float(fraction)))
                continue
            if topic == "/fleet/events":
                events[EVENT_NAMES.get(int(msg.type), str(msg.type))] += 1
                continue
            assert vehicle_topic is not None
            name, kind = vehicle_topic.groups()
            rec = vehicles[name]
            if kind == "bt/status":
                statuses = bytes(msg.statuses)
                rec.ticks += 1
                root = STATUS_NAMES.get(statuses[0], str(statuses[0])) if statuses else "IDLE"
                rec.root[root] += 1
                rec.not_ticked += not getattr(msg, "ticked", True)
                rec.root_series.append((t, statuses[0] if statuses else 0))
                for uid, s in zip(msg.uids, statuses):
                    if s == 1:
                        rec.running[int(uid)] += 1
            elif kind == "cmd":
                rec.commands += 1
                rec.speed_sum += float(msg.speed)
                rec.zero_speed_commands += msg.speed == 0.0
            else:
                p = msg.pose.pose.position
                if rec.last_xy is not None:
                    rec.distance += math.hypot(p.x - rec.last_xy[0], p.y - rec.last_xy[1])
                rec.last_xy = (p.x, p.y)
    start = t0 or 0.0
    shifted = {team: [(t - start, c) for t, c in series] for team, series in coverage.items()}
    for rec in vehicles.values():
        rec.root_series = [(t - start, s) for t, s in rec.root_series]
    return MissionSummary(duration=t_end - start, teams=teams or sorted(shifted), coverage=shifted,
                          events=events, vehicles=dict(vehicles))


def plot_summary(summary: MissionSummary, png: str | Path, *, title: str = "") -> None:
    """Coverage per team over time (top) and each vehicle's root status per tick (bottom)."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, (ax_cov, ax_bt) = plt.subplots(2, 1, figsize=(9, 7), sharex=True,
                                        gridspec_kw={"height_ratios": [1, 1.2]})
    for team in summary.teams:
        series = summary.coverage.get(team, [])
        if series:
            ax_cov.plot([t for t, _ in series], [100 * c for _, c in series], label=team)
    ax_cov.set_ylabel("covered area (%)")
    ax_cov.legend(loc="upper left")
    ax_cov.grid(alpha=0.3)
    ax_cov.set_title(title or "closed-loop mission")
    colours = {0: "#cccccc", 1: "#f0a030", 2: "#40a040", 3: "#d04040", 4: "#8080ff"}
    names = sorted(summary.vehicles)
    for row, name in enumerate(names):
        series = summary.vehicles[name].root_series
        if series:
            ax_bt.scatter([t for t, _ in series], [row] * len(series), s=6, marker="s",
                          c=[colours.get(s, "k") for _, s in series])
    ax_bt.set_yticks(range(len(names)), names)
    ax_bt.set_xlabel("sim time (s)")
    ax_bt.set_ylabel("root status per tick")
    handles = [plt.Line2D([], [], marker="s", ls="", color=colours[k], label=STATUS_NAMES[k]) for k in (1, 2, 3)]
    ax_bt.legend(handles=handles, loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
