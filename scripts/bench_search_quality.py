"""Benchmark of search quality: how often, and how fast, each algorithm finds the best tree.

Two parts, printed as tables (nothing is asserted):

1. Decision problems with known optima (`bt_synth.search.decision`): for
   every size (default 3x5 and 5x10) and instance seed (default 0-9), each
   algorithm runs once with the same budget (default 2000 evaluations) and
   search seed = instance seed. Per algorithm and size: runs that reached
   the optimum (f = 1.0), the median evaluations to it (a run that never
   reached it counts as more than the budget, so the median is only a
   number when at least half the runs got there), the median final f, and
   the ratio of MCTS-QPSO's median to each algorithm's (below 0.5 means
   MCTS-QPSO needed fewer than half the evaluations).
2. Optionally (`--scenario S`), the real fitness at a small budget: per
   algorithm and search seed, the best tree's normalised income on the
   search's own runs and on `--unseen` unseen runs (rollout seeds the
   search never saw), against the scenario's hand-designed tree, the
   unseen runs it was unsafe in, which tree of the validated shortlist
   the search handed back (and how many of the shortlist were unsafe on
   the validation runs) and, for a scenario with confirmation runs, the
   trees confirmed and the evaluations they were charged.

With `--settings JSON` every run uses those `SearchSettings` fields (an
experiment: `--settings '{"even_ends": true}'`). For MCTS-QPSO and No-Group
a second table says where the evaluations went: per phase (MCTS, fusion,
local climb) the evaluations charged over all runs and the improvements of
the best design they made.

    python scripts/bench_search_quality.py [--sizes 3x5,5x10] [--seeds 0-9] [--budget 2000]
        [--algorithms mcts-qpso,mcts,...] [--settings JSON] [--scenario coop_search --scenario-budget 100
        --scenario-seeds 0-2 --runs 4 --unseen 16]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catkin_ws" / "src" / "bt_synth_py" / "src"))

from bt_synth.search import ALGORITHMS, SearchSettings, synthesize  # noqa: E402
from bt_synth.search.decision import parse_problem  # noqa: E402


def seeds_of(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            lo, hi = part.split("-")
            out.extend(range(int(lo), int(hi) + 1))
        else:
            out.append(int(part))
    return out


def evaluations_to(record, target: float) -> int | None:
    for point in record:
        if point.best_f >= target - 1e-12:
            return point.evaluations
    return None


def median_evaluations(values: list[int | None], budget: int) -> float:
    """Median with a miss counted as beyond the budget (inf when half or more missed)."""
    ranked = sorted(math.inf if v is None else v for v in values)
    return statistics.median(ranked) if ranked else math.inf


def decision_part(sizes: list[str], seeds: list[int], budget: int, algorithms: list[str],
                  settings: SearchSettings | None = None) -> None:
    for size in sizes:
        rows = {}
        phases: dict[str, dict[str, list[int]]] = {}
        start = time.perf_counter()
        for algorithm in algorithms:
            to_optimum, finals, walls = [], [], []
            for seed in seeds:
                problem = parse_problem(f"decision:{seed}:{size}")
                t0 = time.perf_counter()
                result = synthesize(problem.library, problem, algorithm=algorithm, budget=budget, seed=seed,
                                    settings=settings)
                for name, spent in result.stats.get("phases", {}).items():
                    total = phases.setdefault(algorithm, {}).setdefault(name, [0, 0])
                    total[0] += spent["evaluations"]
                    total[1] += spent["improved"]
                walls.append(time.perf_counter() - t0)
                to_optimum.append(evaluations_to(result.record, problem.optimum_f))
                finals.append(result.evaluation.f)
            rows[algorithm] = (to_optimum, finals, walls)
        print(f"Decision problems {size} (instances {seeds[0]}-{seeds[-1]}), budget {budget}, "
              f"{time.perf_counter() - start:.0f} s")
        header = (f"  {'algorithm':<11} {'optimum':>8} {'median evals':>12} {'mean evals*':>11} "
                  f"{'median f':>8} {'mcts-qpso/this':>14} {'s/run':>6}")
        print(header)
        print("  " + "-" * (len(header) - 2))
        reference = median_evaluations(rows[algorithms[0]][0], budget) if algorithms else math.inf
        for algorithm, (to_optimum, finals, walls) in rows.items():
            solved = sum(v is not None for v in to_optimum)
            med = median_evaluations(to_optimum, budget)
            capped = statistics.mean(budget if v is None else v for v in to_optimum)
            ratio = reference / med if math.isfinite(med) and math.isfinite(reference) else math.nan
            print(f"  {algorithm:<11} {solved:>4}/{len(to_optimum):<3} {_n(med):>12} {capped:>11.0f} "
                  f"{statistics.median(finals):>8.3f} {_n(ratio, 2):>14} {statistics.mean(walls):>6.1f}")
        print("  (* misses counted as the full budget; ratio: MCTS-QPSO's median / this algorithm's;"
              f" {algorithms[0]} is the first row)")
        for algorithm, split in phases.items():
            text = ", ".join(f"{name} {spent} evaluations / {better} improvements"
                             for name, (spent, better) in split.items())
            print(f"  {algorithm} phases over all runs: {text}")
        print()


def scenario_part(scenario: str, seeds: list[int], budget: int, runs: int, unseen: int,
                  algorithms: list[str], settings: SearchSettings | None = None) -> None:
    from bt_synth.fitness import FitnessEvaluator
    from bt_synth.library import load_library
    from bt_synth.scenario import load_scenario, resolve_scenario
    from bt_synth.search.objective import ScenarioObjective

    loaded = load_scenario(resolve_scenario(scenario))
    library = load_library(loaded.require_mission().library)
    judge = FitnessEvaluator(loaded, runs=unseen, seed=10_000, library=library)
    manual_unseen = judge.manual().f
    print(f"Scenario {scenario}: budget {budget}, {runs} runs per evaluation, judged on {unseen} unseen runs "
          f"(manual tree f = {manual_unseen:.4f} there)")
    header = (f"  {'algorithm':<11} {'seed':>4} {'income (search runs)':>21} {'income (unseen)':>16} "
              f"{'unsafe unseen':>13} {'validation':>18} {'confirmed (charged)':>19} {'s':>6}")
    print(header)
    print("  " + "-" * (len(header) - 2))
    for algorithm in algorithms:
        for seed in seeds:
            t0 = time.perf_counter()
            objective = ScenarioObjective(FitnessEvaluator(loaded, runs=runs, seed=seed, library=library))
            result = synthesize(library, objective, algorithm=algorithm, budget=budget, seed=seed,
                                settings=settings)
            fitness = judge.evaluate(result.tree)
            income = judge.normalised_income(fitness)
            check = result.stats.get("validation")
            picked = (f"#{check['chosen'] + 1} of {check['shortlist']}, "
                      f"{sum(not s for s in check['validation_safe'])} unsafe"
                      if check and "chosen" in check else "-")
            confirmation = result.stats.get("confirmation")
            confirmed = f"{confirmation['confirmed']} ({confirmation['charged']})" if confirmation else "-"
            print(f"  {algorithm:<11} {seed:>4} {_n(result.evaluation.income, 3):>21} {_n(income, 3):>16} "
                  f"{fitness.unsafe_runs:>13} {picked:>18} {confirmed:>19} {time.perf_counter() - t0:>6.0f}",
                  flush=True)
    print()


def _n(value, digits: int = 0) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return ">budget" if value > 0 else "-inf"
    return f"{value:.{digits}f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="3x5,5x10")
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--algorithms", default=",".join(ALGORITHMS))
    parser.add_argument("--settings", default=None, help="SearchSettings fields as JSON, for every run")
    parser.add_argument("--scenario", default=None)
    parser.add_argument("--scenario-budget", type=int, default=100)
    parser.add_argument("--scenario-seeds", default="0-2")
    parser.add_argument("--scenario-algorithms", default="mcts-qpso")
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--unseen", type=int, default=16)
    args = parser.parse_args()
    algorithms = [a for a in args.algorithms.split(",") if a]
    unknown = [a for a in algorithms if a not in ALGORITHMS]
    if unknown:
        parser.error(f"unknown algorithm(s) {', '.join(unknown)}; choose from {', '.join(ALGORITHMS)}")
    settings = None
    if args.settings:
        try:
            settings = SearchSettings(**json.loads(args.settings))
        except (ValueError, TypeError) as exc:
            parser.error(f"--settings: {exc}")
    if args.sizes:
        decision_part([s for s in args.sizes.split(",") if s], seeds_of(args.seeds), args.budget, algorithms,
                      settings)
    if args.scenario:
        scenario_part(args.scenario, seeds_of(args.scenario_seeds), args.scenario_budget, args.runs,
                      args.unseen, [a for a in args.scenario_algorithms.split(",") if a], settings)


if __name__ == "__main__":
    main()
