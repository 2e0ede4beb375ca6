#!/usr/bin/env python3
"""Cooperative search against the lawnmower ("Z") search, as in the paper's §5.1 and Fig. 7.

Both trees (and optionally a designed one) run the same seeded worlds of a
scenario for the same horizon, in batched rollouts:

- coverage and overlap at the horizon, the time at which the team's map
  first reaches 90 % and 95 % (runs that never do are counted apart), and
  the unsafe events (collisions, leaving the area);
- the same worlds with one vehicle lost at a third of the horizon
  (`--loss-vehicle`), and the coverage then as a fraction of the full
  team's;
- a Fig.-7 map of one run (`--map-run`), one panel per tree side by side:
  cells searched once and searched again, obstacles, the moored threats,
  every vehicle's track from its start.

Prints the table, writes it as JSON and the map as PNG into --out
(atomically). The physical limit printed is the time the team needs to
sweep the area with no turn, transit or overlap: area / (swath x speed x
vehicles).

    scripts/compare_search.py --runs 16 --seed 1000 --out compare_out
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.rollout import Rollout, load_team_trees, world_seeds
from bt_synth.scenario import load_scenario, resolve_scenario, world_module

SEARCH_SPEED = 2.0  # m/s, the speed both searches are given


def run_tree(scenario, tree, library, *, runs, seed, horizon, loss=None, map_run=0):
    """(per-run coverage, overlap, t90, t95, unsafe, tracks of map_run, final grid of map_run)."""
    trees = load_team_trees(scenario, tree, library.catalogue)
    times, fractions, tracks = [], [], []
    grid = {}
    designed = scenario.require_mission().team

    def on_tick(k, now, snap, groups):
        group = next(g for g in groups if g.name == designed)
        obs = group.observation
        times.append(now)
        fractions.append(np.array(obs.covered_fraction_run, dtype=float))
        tracks.append(np.stack([snap.x[map_run, group.vehicles], snap.y[map_run, group.vehicles],
                                snap.alive[map_run, group.vehicles]]))
        grid["last"] = obs.coverage[map_run].copy()

    rollout = Rollout(scenario, trees, library.catalogue, runs=runs, seed=seed, time_budget=horizon, on_tick=on_tick,
                      loss=loss)
    result = rollout.run()
    m = result.metrics
    frac = np.array(fractions)                       # (ticks, S)
    t = np.array(times)

    def first_time(level):
        reached = frac >= level
        return np.where(reached.any(axis=0), t[np.argmax(reached, axis=0)], np.nan)

    return {
        "coverage": m.coverage, "overlap": m.overlap, "t90": first_time(0.90), "t95": first_time(0.95),
        "unsafe": m.unsafe_runs(), "disabled": m.disabled,
        "tracks": np.array(tracks), "grid": grid.get("last"),
    }


def summarise(name, full, lost):
    def mean_time(x):
        ok = np.isfinite(x)
        return (float(np.mean(x[ok])) if ok.any() else None), int(ok.sum())

    t90, n90 = mean_time(full["t90"])
    t95, n95 = mean_time(full["t95"])
    row = {
        "tree": name, "coverage": float(full["coverage"].mean()), "coverage_sd": float(full["coverage"].std()),
        "coverage_min": float(full["coverage"].min()), "overlap": float(full["overlap"].mean()),
        "t90": t90, "runs_reaching_90": n90, "t95": t95, "runs_reaching_95": n95,
        "unsafe_runs": int(full["unsafe"].sum()),
    }
    if lost is not None:
        row["coverage_one_lost"] = float(lost["coverage"].mean())
        row["lost_over_full"] = float(np.mean(lost["coverage"] / np.maximum(full["coverage"], 1e-9)))
    return row


def print_table(rows, runs, horizon, limit):
    print(f"{runs} runs, horizon {horizon:g} s; physical limit (area / (swath x speed x vehicles)): {limit:.0f} s")
    head = f"{'tree':<28} {'coverage':>15} {'overlap':>8} {'t90 s (runs)':>13} {'t95 s (runs)':>13} " \
           f"{'unsafe':>6} {'1 lost':>7} {'lost/full':>9}"
    print(head)
    for r in rows:
        def t(v, n):
            return f"{v:7.0f} ({n:2d})" if v is not None else f"{'-':>7} ({n:2d})"
        lost = (f"{100 * r['coverage_one_lost']:6.1f}% {100 * r['lost_over_full']:8.1f}%"
                if "coverage_one_lost" in r else f"{'-':>7} {'-':>9}")
        print(f"{r['tree']:<28} {100 * r['coverage']:6.1f}% ±{100 * r['coverage_sd']:4.1f} "
              f"{100 * r['overlap']:7.1f}% {t(r['t90'], r['runs_reaching_90'])} "
              f"{t(r['t95'], r['runs_reaching_95'])} {r['unsafe_runs']:6d} {lost}")


def draw_map(path, scenario, world, panels):
    """Fig.-7 map: one panel per tree of the same run, side by side (atomic PNG write)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    a = scenario.area
    fig, axes = plt.subplots(1, len(panels), figsize=(7.0 * len(panels), 4.6), squeeze=False)
    cmap = ListedColormap(["white", "#9ecae1", "#fd8d3c"])
    designed = scenario.require_mission().team
    blue = [v.index for v in scenario.vehicles if v.team != designed]
    for ax, (title, res) in zip(axes[0], panels):
        grid = res["grid"]
        level = np.where(grid >= 2, 2, np.where(grid >= 1, 1, 0))
        ax.imshow(level, origin="lower", extent=(a.x_min, a.x_max, a.y_min, a.y_max), cmap=cmap,
                  vmin=0, vmax=2, interpolation="nearest")
        for ox, oy, r in world["obstacles"]:
            ax.add_patch(plt.Circle((ox, oy), r, color="0.25"))
        for b in blue:
            ax.plot(world["x"][b], world["y"][b], marker="X", color="crimson", markersize=10, linestyle="none")
            ax.add_patch(plt.Circle((world["x"][b], world["y"][b]), scenario.engagement.strike_range, fill=False,
                                    color="crimson", linestyle="--"))
        tr = res["tracks"]                              # (ticks, 3, Vt)
        colours = plt.cm.tab10(np.arange(tr.shape[2]) % 10)
        for v in range(tr.shape[2]):
            alive = tr[:, 2, v] > 0
            ax.plot(tr[alive, 0, v], tr[alive, 1, v], color=colours[v], linewidth=1.0)
            ax.plot(tr[0, 0, v], tr[0, 1, v], marker="o", color=colours[v], markersize=6)
            if not alive.all():
                last = np.flatnonzero(alive)[-1] if alive.any() else 0
                ax.plot(tr[last, 0, v], tr[last, 1, v], marker="x", color="k", markersize=9)
        cov = (grid > 0).mean()
        ovl = (grid > 1).sum() / max((grid > 0).sum(), 1)
        ax.set_title(f"{title}: coverage {100 * cov:.1f} %, searched again {100 * ovl:.1f} %")
        ax.set_xlim(a.x_min, a.x_max)
        ax.set_ylim(a.y_min, a.y_max)
        ax.set_aspect("equal")
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
    fig.suptitle(f"{scenario.name}: white unsearched, blue searched once, orange searched again; "
                 "o start, x lost, X moored threat (strike range dashed), grey obstacles")
    fig.tight_layout()
    _atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="coop_search_random")
    p.add_argument("--runs", type=int, default=16)
    p.add_argument("--seed", type=int, default=1000, help="seed of the runs (default 1000: unseen by synthesis)")
    p.add_argument("--horizon", type=float, default=None, help="s (default: the scenario's time budget)")
    p.add_argument("--coop", default=None, help="cooperative tree (default: the scenario's manual tree)")
    p.add_argument("--z", default=str(paths.TREES_DIR / "z_search.xml"), help="lawnmower tree")
    p.add_argument("--designed", default=None, help="a designed tree to compare as well")
    p.add_argument("--loss-vehicle", type=int, default=0, help="team vehicle lost at a third of the horizon")
    p.add_argument("--no-loss", action="store_true", help="skip the runs with a lost vehicle")
    p.add_argument("--map-run", type=int, default=0, help="run drawn on the map")
    p.add_argument("--out", default="compare_search_out")
    args = p.parse_args(argv)
    try:
        scenario = load_scenario(resolve_scenario(args.scenario))
        library = load_library(paths.DEFAULT_LIBRARY)
        mission = scenario.require_mission()
        horizon = float(args.horizon or scenario.time_budget)
        coop = Path(args.coop) if args.coop else paths.TREES_DIR / mission.manual_tree
        trees = [("cooperative (" + coop.stem + ")", coop), ("Z (" + Path(args.z).stem + ")", Path(args.z))]
        if args.designed:
            trees.append(("designed (" + Path(args.designed).stem + ")", Path(args.designed)))
        loaded = [(name, read_tree_file(path, library.catalogue)) for name, path in trees]
        if not 0 <= args.map_run < args.runs:
            raise ValueError(f"--map-run {args.map_run} is not one of the {args.runs} runs")
    except (OSError, ValueError, InputError) as e:
        print(f"compare_search: {e}", file=sys.stderr)
        return 2
    rows, panels = [], []
    for name, tree in loaded:
        print(f"compare_search: {name} ...", file=sys.stderr, flush=True)
        full = run_tree(scenario, tree, library, runs=args.runs, seed=args.seed, horizon=horizon,
                        map_run=args.map_run)
        lost = None if args.no_loss else run_tree(scenario, tree, library, runs=args.runs, seed=args.seed,
                                                  horizon=horizon, loss=(horizon / 3.0, args.loss_vehicle),
                                                  map_run=args.map_run)
        rows.append(summarise(name, full, lost))
        panels.append((name, full))
    team = scenario.team_vehicles(mission.team)
    a = scenario.area
    swept_per_second = 2 * scenario.sensors.swath_half_width * SEARCH_SPEED * len(team)
    limit = (a.x_max - a.x_min) * (a.y_max - a.y_min) / swept_per_second
    print_table(rows, args.runs, horizon, limit)
    coop_row, z_row = rows[0], rows[1]
    gain = coop_row["coverage"] / max(z_row["coverage"], 1e-9) - 1.0
    less_overlap = z_row["overlap"] - coop_row["overlap"]
    print(f"cooperative vs Z: coverage {100 * gain:+.2f} % relative; overlap {100 * coop_row['overlap']:.1f} % "
          f"against {100 * z_row['overlap']:.1f} % ({100 * less_overlap:+.2f} points less)")
    out = Path(args.out)
    seed = world_seeds(args.seed, scenario.seed, args.runs)[args.map_run]
    batch = world_module().Batch(str(scenario.path), [seed])
    st = batch.states()
    world = {"obstacles": np.asarray(batch.obstacles)[0], "x": st["x"][0], "y": st["y"][0]}
    draw_map(out / "fig7_map.png", scenario, world, panels)
    report = {"scenario": scenario.name, "runs": args.runs, "seed": args.seed, "horizon": horizon,
              "physical_limit_s": limit, "rows": rows, "coverage_gain_relative": gain,
              "overlap_less_points": less_overlap, "map_run": args.map_run}
    _atomic(out / "compare_search.json", lambda tmp: Path(tmp).write_text(json.dumps(report, indent=2) + "\n"))
    print(f"compare_search: wrote {out / 'compare_search.json'} and {out / 'fig7_map.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
