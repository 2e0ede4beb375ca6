#!/usr/bin/env python3
"""The cooperative-against-Z comparison in closed loop over ROS, beside the rollouts of the same worlds.

For each seed K and each tree (cooperative, Z), runs the mission headless
through ROS (`scripts/run_mission.sh --seed K`: fleet_sim and the team
executives, the world of run 0 of `evaluate --seed K`) for the horizon,
reads the world's coverage grid from the bag (`auv_bt_exec.mission_map`),
and runs the batched rollout of the same world (run 0 of seed K) in this
process. Prints per seed and tree: coverage and overlap in closed loop and
in the rollout, and their difference; writes the table as JSON and the
Fig.-7 map of every closed-loop mission of the first seed side by side.

    scripts/compare_search_closed_loop.py --seeds 1000 1001 1002 --out out/compare_closed_loop
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compare_search import _atomic, run_tree  # noqa: E402

from bt_synth import paths  # noqa: E402
from bt_synth.errors import InputError  # noqa: E402
from bt_synth.groot import read_tree_file  # noqa: E402
from bt_synth.library import load_library  # noqa: E402
from bt_synth.scenario import load_scenario, resolve_scenario  # noqa: E402

TOP = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="coop_search_random")
    p.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002])
    p.add_argument("--horizon", type=float, default=None, help="s of sim time (default: the time budget)")
    p.add_argument("--rtf", type=float, default=10.0, help="real-time factor of the closed loop")
    p.add_argument("--coop", default=None, help="cooperative tree (default: the scenario's manual tree)")
    p.add_argument("--z", default=str(paths.TREES_DIR / "z_search.xml"))
    p.add_argument("--out", default=str(TOP / "out" / "compare_closed_loop"))
    args = p.parse_args(argv)
    try:
        scenario = load_scenario(resolve_scenario(args.scenario))
        library = load_library(paths.DEFAULT_LIBRARY)
        horizon = float(args.horizon or scenario.time_budget)
        coop = Path(args.coop) if args.coop else paths.TREES_DIR / scenario.require_mission().manual_tree
        trees = [("cooperative", coop.resolve()), ("Z", Path(args.z).resolve())]
        loaded = {name: read_tree_file(path, library.catalogue) for name, path in trees}
    except (OSError, ValueError, InputError) as e:
        print(f"compare_search_closed_loop: {e}", file=sys.stderr)
        return 2
    from auv_bt_exec.mission_map import plot_maps, read_map

    out = Path(args.out)
    rows, first_maps, first_titles = [], [], []
    for seed in args.seeds:
        for name, path in trees:
            run_dir = out / f"{name.lower()}_seed{seed}"
            print(f"compare_search_closed_loop: {name}, seed {seed}: closed loop ...", file=sys.stderr, flush=True)
            done = subprocess.run(["bash", str(TOP / "scripts" / "run_mission.sh"), "-s", args.scenario,
                                   "-t", f"{horizon:g}", "-r", f"{args.rtf:g}", "--seed", str(seed),
                                   "--red-tree", str(path), "-o", str(run_dir)],
                                  capture_output=True, text=True)
            if done.returncode != 0:
                print(done.stdout[-2000:] + done.stderr[-2000:], file=sys.stderr)
                print(f"compare_search_closed_loop: the mission of {name}, seed {seed} failed", file=sys.stderr)
                return 1
            mission = read_map(run_dir / "mission.bag")
            team = mission.search_team(scenario.require_mission().team)
            counts = mission.coverage[team]
            rollout = run_tree(scenario, loaded[name], library, runs=1, seed=seed, horizon=horizon)
            row = {"seed": seed, "tree": name, "closed_loop_coverage": counts.covered_fraction,
                   "closed_loop_overlap": counts.overlap_fraction, "closed_loop_duration": mission.duration,
                   "rollout_coverage": float(rollout["coverage"][0]), "rollout_overlap": float(rollout["overlap"][0])}
            row["coverage_difference"] = row["closed_loop_coverage"] - row["rollout_coverage"]
            rows.append(row)
            print(f"  {name:<12} seed {seed}: closed loop {100 * row['closed_loop_coverage']:.1f} % "
                  f"(overlap {100 * row['closed_loop_overlap']:.1f} %), rollout {100 * row['rollout_coverage']:.1f} % "
                  f"(overlap {100 * row['rollout_overlap']:.1f} %)", flush=True)
            if seed == args.seeds[0]:
                first_maps.append(mission)
                first_titles.append(f"{name}, closed loop, seed {seed}")
    print(f"{'tree':<12} {'seed':>5} {'closed loop':>12} {'rollout':>8} {'diff':>7} "
          f"{'CL overlap':>11} {'RO overlap':>11}")
    for r in rows:
        print(f"{r['tree']:<12} {r['seed']:>5} {100 * r['closed_loop_coverage']:11.1f}% "
              f"{100 * r['rollout_coverage']:7.1f}% "
              f"{100 * r['coverage_difference']:+6.1f} {100 * r['closed_loop_overlap']:10.1f}% "
              f"{100 * r['rollout_overlap']:10.1f}%")
    for name, _ in trees:
        mine = [r for r in rows if r["tree"] == name]
        print(f"{name}: mean closed loop {100 * np.mean([r['closed_loop_coverage'] for r in mine]):.1f} %, "
              f"rollout {100 * np.mean([r['rollout_coverage'] for r in mine]):.1f} %, largest |difference| "
              f"{100 * max(abs(r['coverage_difference']) for r in mine):.1f} points")
    plot_maps(first_maps, out / "fig7_closed_loop.png", titles=first_titles,
              team=scenario.require_mission().team)
    _atomic(out / "compare_closed_loop.json", lambda tmp: Path(tmp).write_text(json.dumps(
        {"scenario": scenario.name, "horizon": horizon, "rtf": args.rtf, "rows": rows}, indent=2) + "\n"))
    print(f"compare_search_closed_loop: wrote {out / 'compare_closed_loop.json'} and "
          f"{out / 'fig7_closed_loop.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
