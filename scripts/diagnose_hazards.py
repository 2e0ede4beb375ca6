#!/usr/bin/env python3
"""Where a tree's hazards come from: near misses per run, and what touched what, when, doing what.

Runs a tree (for the scenario's designed team) on seeded runs of a scenario
and prints, per run, the nearest approach of a live vehicle of the team to
the area's edge, to an obstacle's edge and to another vehicle, with the
run's coverage / Eq. 2 value and its collisions and exits; then every
collision or exit of the team: the vehicle, what it touched (an obstacle or
another vehicle), the sim time and place, and the actions the vehicle ran
in the ticks before. For an obstacle touch also the distance to it, its
bearing off the bow and the speed in those ticks. Printed figures only; the
same seed gives the same lines.

    python scripts/diagnose_hazards.py TREE.xml --scenario coop_search --runs 16 --seed 1000
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.rollout import Rollout, load_team_trees
from bt_synth.scenario import load_scenario, resolve_scenario
from bt_synth.world_codes import EventType


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("trees", nargs="+", metavar="TREE.xml")
    parser.add_argument("--scenario", required=True, metavar="S", help="a shipped scenario name or a path")
    parser.add_argument("--runs", type=int, default=16, metavar="N", help="seeded runs (default 16)")
    parser.add_argument("--seed", type=int, default=1000, metavar="K", help="seed of the runs (default 1000)")
    parser.add_argument("--window", type=int, default=6, metavar="T", help="ticks shown before an event")
    args = parser.parse_args(argv)
    scenario = load_scenario(resolve_scenario(args.scenario))
    mission = scenario.require_mission()
    library = load_library(mission.library)
    names = {spec.code: spec.id for spec in library.actions}
    own = [v.index for v in scenario.team_vehicles(mission.team)]
    area = scenario.area
    for path in args.trees:
        tree = read_tree_file(path, library.catalogue)
        ticks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

        def on_tick(k, now, snap, teams, ticks=ticks) -> None:
            team = next(t for t in teams if t.name == mission.team)
            ticks.append((snap.x.copy(), snap.y.copy(), snap.yaw.copy(), snap.speed.copy(), snap.alive.copy(),
                          team.observation.action_code.copy()))

        result = Rollout(scenario, load_team_trees(scenario, tree, library.catalogue), library.catalogue,
                         runs=args.runs, seed=args.seed, record=True, on_tick=on_tick).run()
        m = result.metrics
        x, y, yaw, speed, alive, codes = (np.array([t[i] for t in ticks]) for i in range(6))
        obstacles = np.asarray(result.batch.obstacles)
        print(f"== {path} on {scenario.name}, {args.runs} runs of seed {args.seed}: "
              f"unsafe (touch or exit) in {int(m.unsafe_runs().sum())}, nearest approach {m.clearance.min():.1f} m")
        for s in range(args.runs):
            xs, ys, live = x[:, s, own], y[:, s, own], alive[:, s, own]
            edge = np.minimum(np.minimum(xs - area.x_min, area.x_max - xs),
                              np.minimum(ys - area.y_min, area.y_max - ys))
            gap = (np.hypot(xs[..., None] - obstacles[s, :, 0], ys[..., None] - obstacles[s, :, 1])
                   - obstacles[s, :, 2]).min(axis=-1) if obstacles.shape[1] else np.full_like(xs, np.inf)
            others = np.hypot(xs[..., None] - x[:, s, None, :], ys[..., None] - y[:, s, None, :])
            others[:, np.arange(len(own)), own] = np.inf
            print(f"  run {s:2d}: edge {np.where(live, edge, np.inf).min():6.1f} m, obstacle "
                  f"{np.where(live, gap, np.inf).min():6.1f} m, vehicle {others.min():6.1f} m; coverage "
                  f"{m.coverage[s]:.3f}, Eq. 2 {m.eq2[s]:+.3f}; collisions {int(m.collisions[s])}, "
                  f"exits {int(m.out_of_bounds[s])}")
        for event in result.batch.events():
            kind = int(event["type"])
            if kind not in (EventType.COLLISION, EventType.OUT_OF_BOUNDS):
                continue
            s, vehicle, other = int(event["world"]), int(event["vehicle"]), int(event["other_vehicle"])
            if vehicle not in own and other not in own:
                continue
            if vehicle not in own:
                vehicle, other = other, vehicle
            j = own.index(vehicle)
            t = float(event["time"])
            k = min(int(t // mission.control_period), len(ticks) - 1)
            agent = s * len(own) + j
            window = range(max(0, k - args.window), k + 1)
            actions = " ".join(names.get(int(codes[q, agent]), "-") for q in window)
            what = (f"vehicle {scenario.vehicles[other].name}" if other >= 0 else
                    f"obstacle {int(event['other_obstacle'])}")
            print(f"  run {s} t={t:.1f} s: {scenario.vehicles[vehicle].name} "
                  f"{'left the area at' if kind == EventType.OUT_OF_BOUNDS else 'touched ' + what + ' at'} "
                  f"({float(event['x']):.0f}, {float(event['y']):.0f}); actions before: {actions}")
            if kind == EventType.COLLISION and int(event["other_obstacle"]) >= 0:
                ox, oy, r = obstacles[s, int(event["other_obstacle"])]
                for q in window:
                    off = np.arctan2(oy - y[q, s, vehicle], ox - x[q, s, vehicle]) - yaw[q, s, vehicle]
                    print(f"      tick {q}: {np.hypot(x[q, s, vehicle] - ox, y[q, s, vehicle] - oy) - r:6.1f} m "
                          f"from it, {(off + np.pi) % (2 * np.pi) - np.pi:+.2f} rad off the bow, speed "
                          f"{speed[q, s, vehicle]:.2f} m/s, {names.get(int(codes[q, agent]), '-')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
