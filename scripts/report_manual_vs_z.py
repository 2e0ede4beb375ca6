"""Prints the hand-designed tree's and the Z search's metrics on every shipped mission scenario.

    .venv/bin/python scripts/report_manual_vs_z.py [--runs 16] [--seed 0]

One row per (scenario, tree): the fitness components, the scenario's key
metrics and the unsafe runs, as a Markdown table. Seeded: the same runs and
seed print the same numbers.
"""

from __future__ import annotations

import argparse

from bt_synth import paths
from bt_synth.fitness import evaluate_file
from bt_synth.scenario import load_scenario, resolve_scenario

SCENARIOS = ("coop_search", "adversarial", "tracking", "hunting")
KEY_METRICS = {
    "search": ("coverage", "overlap"),
    "adversarial": ("eq2", "strikes", "hits", "enemies_disabled", "disabled"),
    "tracking": ("target_held",),
    "hunting": ("intercept_time", "closest_approach"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"runs {args.runs}, seed {args.seed}\n")
    print("| scenario | tree | M_r | T_r | f | f/f_manual | key metrics (means over runs) | unsafe runs |")
    print("|---|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        scenario = load_scenario(resolve_scenario(name))
        trees = (("manual", scenario.mission.manual_tree), ("Z search", paths.TREES_DIR / "z_search.xml"))
        for label, tree in trees:
            report = evaluate_file(tree, name, runs=args.runs, seed=args.seed).to_dict()
            metrics = report["metrics"]
            keys = KEY_METRICS[report["metric"]]
            shown = ", ".join(f"{k} {_fmt(metrics.get(k))}" for k in keys)
            print(f"| {name} | {label} | {report['M_r']:.3f} | {report['T_r']:.3f} | {report['f']:.3f} "
                  f"| {report['normalised_income']:.3f} | {shown} | {report['unsafe_runs']} |")


def _fmt(value) -> str:
    if value is None:
        return "-"
    return f"{value:.3f}" if isinstance(value, float) else str(value)


if __name__ == "__main__":
    main()
