"""A map of where a recorded mission went, in the style of the paper's Fig. 7 (cooperative search).

Yu et al. (MCTS-QPSO AUV behavior trees, J. Mar. Sci. Eng. 2024) judge a
search by an x-y map: the area, the obstacles, the threats, each vehicle's
track, and which cells were searched once and which more than once
(overlap, wasted effort). `read_map(bag)` gathers that from a bag recorded
by `launch/mission.launch record:=true` (with `rosbags`, no ROS):

- the area and the obstacles from the last `/fleet/markers` (the world's
  own geometry, obstacles as randomised for this seed);
- every vehicle's track, team and whether it ended disabled from
  `/fleet/state` (10 Hz);
- each team's coverage grid, as the world counts it, from the last
  `/fleet/coverage/<team>` (nav_msgs/OccupancyGrid, visits per cell capped
  at 100): a cell swept once shows 1, a cell swept again by another vehicle
  or by the same one after the world's revisit time shows 2 or more. The
  figures printed with the map are the world's: covered = cells visited at
  least once over all cells, overlap = cells visited at least twice over
  the covered cells.

`plot_maps([map_a, map_b, ...], png)` draws one panel per bag side by side
(the same axes), so two searches on the same seed (say a designed tree
and the Z lawnmower) compare at a glance. The searching team is the
scenario's mission team when the bag has several: by default the team
with the most covered cells. Vehicles of the other teams are drawn as
threats (their tracks too, if they move).

Command line: `python -m auv_bt_exec.mission_map BAG [BAG ...] -o map.png
[--team red] [--title TEXT ...]`.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

MARKERS = "/fleet/markers"
STATE = "/fleet/state"
TEAM_COVERAGE = "/fleet/coverage/"


@dataclass
class CoverageCounts:
    """One team's coverage grid: visits per cell, row-major from (x_min, y_min)."""

    counts: np.ndarray            # (ny, nx) int
    cell: float
    x_min: float
    y_min: float

    @property
    def covered_fraction(self) -> float:
        return float((self.counts >= 1).sum()) / self.counts.size if self.counts.size else 0.0

    @property
    def overlap_fraction(self) -> float:
        covered = int((self.counts >= 1).sum())
        return float((self.counts >= 2).sum()) / covered if covered else 0.0


@dataclass
class MissionMap:
    """What `read_map` found in one bag (see the module docstring)."""

    path: str
    area: tuple | None = None                                  # (x_min, x_max, y_min, y_max)
    obstacles: list = field(default_factory=list)              # (x, y, radius)
    tracks: dict = field(default_factory=dict)                 # vehicle -> (n, 2) array of x, y
    teams: dict = field(default_factory=dict)                  # vehicle -> team
    alive: dict = field(default_factory=dict)                  # vehicle -> alive at the end
    coverage: dict = field(default_factory=dict)               # team -> CoverageCounts
    duration: float = 0.0

    def search_team(self, team: str | None = None) -> str:
        """`team` if given (it must have a coverage grid), else the team that covered most cells."""
        if team is not None:
            if team not in self.coverage:
                raise ValueError(f"{self.path}: no coverage grid of team '{team}' in the bag "
                                 f"(teams with one: {', '.join(sorted(self.coverage)) or 'none'}; "
                                 f"the bag needs {TEAM_COVERAGE}<team>)")
            return team
        if not self.coverage:
            raise ValueError(f"{self.path}: the bag has no {TEAM_COVERAGE}<team> coverage grid")
        return max(sorted(self.coverage), key=lambda t: int((self.coverage[t].counts >= 1).sum()))


def read_map(path: str | Path) -> MissionMap:
    path = Path(path)
    out = MissionMap(path=str(path))
    tracks: dict = {}
    t_first = t_last = None
    with AnyReader([path]) as reader:
        wanted = [c for c in reader.connections
                  if c.topic in (MARKERS, STATE) or c.topic.startswith(TEAM_COVERAGE)]
        for conn, _, raw in reader.messages(connections=wanted):
            msg: Any = reader.deserialize(raw, conn.msgtype)
            if conn.topic == STATE:
                t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                t_first = t if t_first is None else t_first
                t_last = t
                for k, name in enumerate(msg.names):
                    if k < len(msg.poses):
                        tracks.setdefault(name, []).append((msg.poses[k].x, msg.poses[k].y))
                    if k < len(msg.statuses):
                        out.teams[name] = msg.statuses[k].team
                        out.alive[name] = bool(msg.statuses[k].alive)
            elif conn.topic == MARKERS:
                obstacles = []
                for m in msg.markers:
                    if m.ns == "area" and m.points:
                        xs = [p.x for p in m.points]
                        ys = [p.y for p in m.points]
                        out.area = (min(xs), max(xs), min(ys), max(ys))
                    elif m.ns == "obstacles":
                        obstacles.append((m.pose.position.x, m.pose.position.y, 0.5 * m.scale.x))
                out.obstacles = obstacles
            else:
                team = conn.topic[len(TEAM_COVERAGE):]
                info = msg.info
                counts = np.asarray(msg.data, dtype=np.int16).reshape(info.height, info.width)
                out.coverage[team] = CoverageCounts(counts=np.maximum(counts, 0), cell=float(info.resolution),
                                                    x_min=info.origin.position.x, y_min=info.origin.position.y)
    out.tracks = {name: np.array(points, dtype=float) for name, points in tracks.items()}
    out.duration = (t_last - t_first) if t_first is not None else 0.0
    if out.area is None and out.coverage:
        grid = next(iter(out.coverage.values()))
        ny, nx = grid.counts.shape
        out.area = (grid.x_min, grid.x_min + nx * grid.cell, grid.y_min, grid.y_min + ny * grid.cell)
    return out


# Colours: cells searched once, searched again (overlap); the searchers' tracks, in name order, in
# colours that stand out from both (no orange, no threat red).
ONCE = "#b9d7ea"
AGAIN = "#f4a261"
TRACK_COLOURS = ["#1f4e9c", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f00", "#000000",
                 "#bcbd22", "#5f9ea0"]


def plot_maps(maps: list, png: str | Path, *, titles: list | None = None, team: str | None = None) -> list:
    """One panel per map, side by side; returns [(team, covered fraction, overlap fraction)] per map."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.colors import ListedColormap  # noqa: PLC0415
    from matplotlib.patches import Circle, Patch, Rectangle  # noqa: PLC0415

    if not maps:
        raise ValueError("plot_maps needs at least one map")
    titles = list(titles or [])
    width = max((m.area[1] - m.area[0]) / max(m.area[3] - m.area[2], 1e-9) for m in maps if m.area) \
        if any(m.area for m in maps) else 2.0
    fig, axes = plt.subplots(1, len(maps), figsize=(min(7.5 * len(maps), 22), 7.5 / max(width, 0.5) + 1.9),
                             squeeze=False)
    figures = []
    searchers = {id(m): m.search_team(team) for m in maps}
    names = sorted({n for m in maps for n in m.tracks if m.teams.get(n, searchers[id(m)]) == searchers[id(m)]})
    colour = {n: TRACK_COLOURS[k % len(TRACK_COLOURS)] for k, n in enumerate(names)}
    for k, (ax, mission) in enumerate(zip(axes[0], maps)):
        searcher = searchers[id(mission)]
        grid = mission.coverage[searcher]
        ny, nx = grid.counts.shape
        level = np.where(grid.counts >= 2, 2, np.where(grid.counts >= 1, 1, 0))
        extent = (grid.x_min, grid.x_min + nx * grid.cell, grid.y_min, grid.y_min + ny * grid.cell)
        ax.imshow(np.ma.masked_equal(level, 0), origin="lower", extent=extent, interpolation="nearest",
                  cmap=ListedColormap([ONCE, AGAIN]), vmin=1, vmax=2, zorder=1)
        if mission.area:
            x0, x1, y0, y1 = mission.area
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.5, ec="black", zorder=2))
        for x, y, r in mission.obstacles:
            ax.add_patch(Circle((x, y), r, fc="#6b5b4b", ec="black", lw=0.8, zorder=3))
        for name in sorted(mission.tracks):
            track = mission.tracks[name]
            if not len(track):
                continue
            if mission.teams.get(name, searcher) == searcher:
                ax.plot(track[:, 0], track[:, 1], lw=1.3, color=colour[name], label=name, zorder=4)
                ax.plot(*track[0], marker="o", ms=5, color=colour[name], zorder=5)
                end = "X" if not mission.alive.get(name, True) else ">"
                ax.plot(*track[-1], marker=end, ms=7, color=colour[name], mec="black", mew=0.5, zorder=5)
            else:
                ax.plot(track[:, 0], track[:, 1], lw=0.8, color="black", ls=":", zorder=4)
                ax.plot(*track[-1], marker="*", ms=14, color="#c0392b", mec="black", mew=0.6, zorder=6)
                ax.annotate(name + ("" if mission.alive.get(name, True) else " (disabled)"), track[-1],
                            xytext=(6, 6), textcoords="offset points", fontsize=8, zorder=6)
        covered, overlap = grid.covered_fraction, grid.overlap_fraction
        figures.append((searcher, covered, overlap))
        title = titles[k] if k < len(titles) else Path(mission.path).stem
        ax.set_title(f"{title}\n{searcher}: covered {100 * covered:.1f} %, overlap {100 * overlap:.1f} % "
                     f"of covered ({mission.duration:.0f} s)", fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        if mission.area:
            x0, x1, y0, y1 = mission.area
            pad = 0.03 * max(x1 - x0, y1 - y0)
            ax.set_xlim(x0 - pad, x1 + pad)
            ax.set_ylim(y0 - pad, y1 + pad)
    handles = [Patch(color=ONCE, label="searched once"), Patch(color=AGAIN, label="searched again (overlap)"),
               Patch(fc="#6b5b4b", ec="black", label="obstacle"),
               plt.Line2D([], [], marker="*", ls="", ms=12, color="#c0392b", mec="black", label="threat")]
    tracks = [plt.Line2D([], [], color=colour[n], lw=2, label=n) for n in names]
    items = handles + tracks
    ncol = min(len(items), 4 * len(maps))
    rows = -(-len(items) // ncol)
    fig.legend(handles=items, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, min(0.02 + 0.04 * rows, 0.3), 1, 1))
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=png.name, suffix=".png", dir=png.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, png)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return figures


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auv_bt_exec.mission_map",
                                     description="Draw a Fig. 7-style map (tracks, obstacles, threats, coverage "
                                                 "and overlap) of one or more mission bags, side by side.")
    parser.add_argument("bags", nargs="+", help="bags recorded by launch/mission.launch record:=true")
    parser.add_argument("-o", "--output", required=True, help="PNG file to write")
    parser.add_argument("--team", help="the searching team (default: the team that covered most cells)")
    parser.add_argument("--title", action="append", default=[],
                        help="panel title, once per bag (default: the bag name)")
    args = parser.parse_args(argv)
    maps = []
    for bag in args.bags:
        if not Path(bag).is_file():
            print(f"mission_map: {bag}: no such bag file", file=sys.stderr)
            return 2
        try:
            maps.append(read_map(bag))
        except Exception as err:   # rosbags raises its own types for a damaged bag
            print(f"mission_map: {bag}: cannot read the bag: {err}", file=sys.stderr)
            return 2
    try:
        figures = plot_maps(maps, args.output, titles=args.title, team=args.team)
    except ValueError as err:
        print(f"mission_map: {err}", file=sys.stderr)
        return 2
    for bag, (team, covered, overlap) in zip(args.bags, figures):
        print(f"{bag}: {team} covered {100 * covered:.1f} %, overlap {100 * overlap:.1f} % of covered")
    print(f"map: {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
