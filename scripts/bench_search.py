"""Benchmark of the search: evaluations per second of every algorithm, and the search's own cost.

Two measurements, printed as tables (nothing is asserted):

1. On the real fitness (`bt_synth.fitness`, the coop_search scenario by
   default, a few runs per evaluation so the benchmark takes a minute or
   two): for each algorithm, a search with a small evaluation budget;
   evaluations per second of wall time, the time inside the fitness and the
   search overhead per evaluation (wall time minus fitness time, divided by
   the evaluations charged), the cache hits, and the best f and normalised
   income reached. Each algorithm gets its own evaluator, so no algorithm
   profits from another's cache.
2. On the synthetic objective (`bt_synth.search.synthetic`, no rollouts):
   the same overhead figure with a larger budget, where it is not lost in
   the fitness' noise.

The overhead is everything search does per evaluation: grammar moves,
MCTS selection and backup, QPSO updates and decoding, GP operators,
assembling the tree under the scaffold (with its static safety check per
item) and the cache lookup.

    python scripts/bench_search.py [--scenario S] [--budget N] [--runs R] [--horizon SECONDS]
                                   [--synthetic-budget N] [--seed K]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catkin_ws" / "src" / "bt_synth_py" / "src"))

from bt_synth import paths  # noqa: E402
from bt_synth.fitness import FitnessEvaluator  # noqa: E402
from bt_synth.groot import read_tree_file  # noqa: E402
from bt_synth.library import load_library  # noqa: E402
from bt_synth.scenario import load_scenario, resolve_scenario  # noqa: E402
from bt_synth.search import ALGORITHMS, synthesize  # noqa: E402
from bt_synth.search.objective import ScenarioObjective  # noqa: E402
from bt_synth.search.synthetic import SyntheticObjective  # noqa: E402


def number(value, digits=4) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "-inf" if value < 0 else "inf"
    return f"{value:.{digits}f}"


def table(title: str, rows: list[dict]) -> None:
    print(title)
    header = (f"  {'algorithm':<10} {'evals':>5} {'hits':>5} {'wall s':>8} {'fitness s':>9} {'evals/s':>8} "
              f"{'overhead ms/eval':>16} {'best f':>8} {'income':>7}")
    print(header)
    print("  " + "-" * (len(header) - 2))
    for r in rows:
        print(f"  {r['algorithm']:<10} {r['evaluations']:>5} {r['cache_hits']:>5} {r['wall']:>8.2f} "
              f"{r['fitness']:>9.2f} {r['rate']:>8.2f} {r['overhead_ms']:>16.3f} {number(r['f']):>8} "
              f"{number(r['income'], 3):>7}")
    print()


def measure(algorithm: str, library, objective, budget: int, seed: int) -> dict:
    start = time.perf_counter()
    result = synthesize(library, objective, algorithm=algorithm, budget=budget, seed=seed)
    wall = time.perf_counter() - start
    return {"algorithm": algorithm, "evaluations": result.evaluations, "cache_hits": result.cache_hits,
            "wall": wall, "fitness": result.fitness_seconds, "rate": result.evaluations / wall,
            "overhead_ms": 1000.0 * (wall - result.fitness_seconds) / max(result.evaluations, 1),
            "f": result.evaluation.f, "income": result.evaluation.income}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="coop_search")
    parser.add_argument("--budget", type=int, default=40, help="evaluations per algorithm on the real fitness")
    parser.add_argument("--runs", type=int, default=4, help="seeded runs per evaluation")
    parser.add_argument("--horizon", type=float, default=None, help="simulated seconds per run (default: full)")
    parser.add_argument("--synthetic-budget", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    scenario = load_scenario(resolve_scenario(args.scenario))
    library = load_library(scenario.require_mission().library)
    rows = []
    for algorithm in ALGORITHMS:
        evaluator = FitnessEvaluator(scenario, runs=args.runs, seed=args.seed, library=library,
                                     time_budget=args.horizon)
        objective = ScenarioObjective(evaluator)              # evaluates the manual tree first (not timed)
        rows.append(measure(algorithm, library, objective, args.budget, args.seed))
    horizon = args.horizon or scenario.time_budget
    table(f"Real fitness: {scenario.name}, {args.runs} runs of {horizon:g} s per evaluation, budget {args.budget}, "
          f"seed {args.seed}", rows)

    manual = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", library.catalogue)
    synthetic = SyntheticObjective.coop_search_like(library, manual=manual)
    rows = [measure(algorithm, library, synthetic, args.synthetic_budget, args.seed) for algorithm in ALGORITHMS]
    table(f"Synthetic objective (no rollouts): budget {args.synthetic_budget}, seed {args.seed}; "
          "the fitness column is the objective's own time", rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
