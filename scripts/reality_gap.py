"""The reality gap: how well the rollouts predict the closed loop over ROS, tree by tree.

    .venv/bin/python scripts/reality_gap.py [TREE.xml ...] [--scenario coop_search] [--seeds 1 2]
        [--rtf 8] [--horizon S] [--out out/reality_gap]

For every tree (default: the scenario's shipped trees for its mission team:
the hand-designed one, the Z search, the default library's reference tree)
and every seed K, the same world is run twice:

- in a rollout, as `bt-synth evaluate TREE --scenario S --runs 1 --seed K`
  does (the batch world at the mission's physics step, ticked from t = 0);
- in closed loop, with `scripts/run_mission.sh --seed K --red-tree TREE`
  (fleet_sim at the scenario's step, one bt_executive per team, the
  opponents' shipped trees), for the scenario's time budget of sim time.
  Its coverage is the last `/fleet/state` figure at or before the horizon,
  its overlap the world's (cells swept twice over cells swept) from the
  last coverage grid at or before it.

It prints, per tree and seed, both figures and their difference in points,
the per-tree means, and Spearman's rank correlation of the per-tree means
across trees (ties get their mean rank). Each closed-loop result is stored
in OUT/runs/<tree>_seed<K>.json as it completes (atomically), and a rerun
with the same settings reuses it: an interrupted measurement resumes.
OUT/reality_gap.md holds the last table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TOP = Path(__file__).resolve().parents[1]


def spearman(a, b) -> float:
    """Spearman's rank correlation of two equal-length sequences (average ranks for ties)."""
    def ranks(values):
        values = np.asarray(values, dtype=float)
        order = np.argsort(values, kind="mergesort")
        r = np.empty(len(values))
        r[order] = np.arange(1, len(values) + 1)
        for v in np.unique(values):
            tie = values == v
            r[tie] = r[tie].mean()
        return r
    if len(a) != len(b) or len(a) < 2:
        raise ValueError("spearman needs two sequences of the same length >= 2")
    ra, rb = ranks(a), ranks(b)
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def write_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name, dir=path.parent)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def rollout_figures(tree: Path, scenario: str, seed: int) -> dict:
    from bt_synth.fitness import evaluate_file  # noqa: PLC0415
    metrics = evaluate_file(tree, scenario, runs=1, seed=seed).to_dict()["metrics"]
    return {"coverage": float(metrics["coverage"]), "overlap": float(metrics["overlap"])}


def closed_loop_figures(bag: Path, team: str, horizon: float) -> dict:
    """Coverage (FleetState) and overlap (the team's grid) of `team` at the last message <= horizon."""
    from rosbags.highlevel import AnyReader  # noqa: PLC0415
    coverage = grid = None
    reached = 0.0
    with AnyReader([bag]) as reader:
        wanted = [c for c in reader.connections if c.topic in ("/fleet/state", f"/fleet/coverage/{team}")]
        for conn, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if t > horizon + 1e-6:
                continue
            if conn.topic == "/fleet/state":
                if team in msg.teams:
                    coverage = float(msg.coverage[list(msg.teams).index(team)])
                    reached = max(reached, t)
            else:
                grid = np.asarray(msg.data, dtype=np.int16)
    if coverage is None or grid is None:
        raise RuntimeError(f"{bag}: no /fleet/state or /fleet/coverage/{team} up to t = {horizon:g} s")
    covered = int((grid >= 1).sum())
    return {"coverage": coverage, "overlap": float((grid >= 2).sum()) / covered if covered else 0.0,
            "sim_time": reached}


def run_closed_loop(tree: Path, scenario: str, seed: int, horizon: float, rtf: float, out: Path) -> None:
    command = [str(TOP / "scripts" / "run_mission.sh"), "-s", scenario, "-t", f"{horizon:g}", "-r", f"{rtf:g}",
               "-o", str(out), "--red-tree", str(tree), "--seed", str(seed)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"run_mission.sh failed ({done.returncode}) for {tree.name} seed {seed}:\n"
                           + done.stderr[-2000:] + done.stdout[-1000:])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("trees", nargs="*", type=Path, help="trees of the mission team (default: the shipped ones)")
    parser.add_argument("--scenario", default="coop_search")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--rtf", type=float, default=8.0, help="real-time factor of the closed loop (default 8)")
    parser.add_argument("--horizon", type=float, default=None, help="s of sim time (default: the time budget)")
    parser.add_argument("--out", type=Path, default=TOP / "out" / "reality_gap")
    args = parser.parse_args()

    from bt_synth import paths  # noqa: PLC0415
    from bt_synth.errors import InputError  # noqa: PLC0415
    from bt_synth.scenario import load_scenario, resolve_scenario  # noqa: PLC0415
    try:
        scenario = load_scenario(resolve_scenario(args.scenario))
    except InputError as err:
        print(f"reality_gap: {err}", file=sys.stderr)
        return 2
    if scenario.mission is None or scenario.mission.metric != "search":
        print(f"reality_gap: scenario {args.scenario} is not a search mission (coverage is its metric)",
              file=sys.stderr)
        return 2
    team = scenario.mission.team
    horizon = args.horizon or scenario.time_budget
    trees = args.trees or [Path(scenario.mission.manual_tree), paths.TREES_DIR / "z_search.xml",
                           paths.TREES_DIR / "reference_fig8.xml"]
    trees = [(t if t.is_absolute() or t.exists() else paths.TREES_DIR / t).resolve() for t in trees]
    for tree in trees:
        if not tree.is_file():
            print(f"reality_gap: {tree}: no such tree file", file=sys.stderr)
            return 2
    settings = {"scenario": scenario.name, "horizon": horizon, "rtf": args.rtf}
    rows = []
    print(f"reality gap: {scenario.name}, team {team}, {horizon:g} s, seeds {args.seeds}, "
          f"closed loop at {args.rtf:g}x; results in {args.out}", flush=True)
    for tree in trees:
        for seed in args.seeds:
            key = f"{tree.stem}_seed{seed}"
            stored = args.out / "runs" / f"{key}.json"
            record = json.loads(stored.read_text()) if stored.exists() else None
            if record is None or record.get("settings") != settings or record.get("tree") != str(tree):
                start = time.time()
                rollout = rollout_figures(tree, scenario.name, seed)
                mission_dir = args.out / "missions" / key
                run_closed_loop(tree, scenario.name, seed, horizon, args.rtf, mission_dir)
                closed = closed_loop_figures(mission_dir / "mission.bag", team, horizon)
                record = {"settings": settings, "tree": str(tree), "seed": seed, "rollout": rollout,
                          "closed_loop": closed, "wall_seconds": time.time() - start}
                write_atomically(stored, json.dumps(record, indent=2))
            r, c = record["rollout"], record["closed_loop"]
            rows.append((tree.stem, seed, r, c))
            print(f"  {tree.stem} seed {seed}: coverage rollout {100 * r['coverage']:.2f} %, closed loop "
                  f"{100 * c['coverage']:.2f} % ({100 * (c['coverage'] - r['coverage']):+.2f} points); overlap "
                  f"{100 * r['overlap']:.2f} % / {100 * c['overlap']:.2f} %", flush=True)

    lines = [f"Reality gap on {scenario.name} (team {team}, {horizon:g} s of sim time, seeds "
             f"{', '.join(map(str, args.seeds))}; closed loop at {args.rtf:g}x real time)", "",
             "| tree | seed | coverage rollout % | coverage closed loop % | difference (points) "
             "| overlap rollout % | overlap closed loop % |", "|---|---|---|---|---|---|---|"]
    for name, seed, r, c in rows:
        lines.append(f"| {name} | {seed} | {100 * r['coverage']:.2f} | {100 * c['coverage']:.2f} | "
                     f"{100 * (c['coverage'] - r['coverage']):+.2f} | {100 * r['overlap']:.2f} | "
                     f"{100 * c['overlap']:.2f} |")
    names = list(dict.fromkeys(name for name, *_ in rows))
    means = {n: [np.mean([x[k]["coverage"] for x in rows if x[0] == n]) for k in (2, 3)] for n in names}
    overlaps = {n: [np.mean([x[k]["overlap"] for x in rows if x[0] == n]) for k in (2, 3)] for n in names}
    lines += ["", "| tree | mean coverage rollout % | mean coverage closed loop % | difference (points) |",
              "|---|---|---|---|"]
    for n in names:
        lines.append(f"| {n} | {100 * means[n][0]:.2f} | {100 * means[n][1]:.2f} | "
                     f"{100 * (means[n][1] - means[n][0]):+.2f} |")
    worst = max(abs(c["coverage"] - r["coverage"]) for _, _, r, c in rows)
    lines.append("")
    lines.append(f"largest |difference| of one run: {100 * worst:.2f} points")
    if len(names) >= 2:
        rho_cov = spearman([means[n][0] for n in names], [means[n][1] for n in names])
        rho_ovl = spearman([overlaps[n][0] for n in names], [overlaps[n][1] for n in names])
        lines.append(f"Spearman rank correlation across {len(names)} trees: coverage {rho_cov:.3f}, "
                     f"overlap {rho_ovl:.3f}")
    text = "\n".join(lines)
    print()
    print(text)
    write_atomically(args.out / "reality_gap.md", text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
