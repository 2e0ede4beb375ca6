"""Benchmark of the fitness evaluator: full evaluations per second, one tree at a time, batched, on workers.

A full evaluation is what search pays for one new tree: a rollout of the
coop_search scenario with 16 seeded runs over the whole time budget (6 red
vehicles ticking the tree under test, 2 blue ones theirs, the C++ batch world
stepping all of them), plus the static analysis for T_r. No tree is answered
from the cache. Measured in one run, each figure beside the one it improves on:

1. one tree at a time (`evaluate`, the unbatched path): the baseline;
2. a population of P trees of one shape (the manual tree with P values of
   its Search speed, as a QPSO swarm varies ports) in one `evaluate_many`,
   on one core, with where the time goes;
3. a population of P trees of P different shapes (the random search's
   designs), on one core;
4. J worker processes on a local Dask cluster (`bt_synth.parallel`), each
   simulating a population of P one-shape trees (a batch of J x P trees),
   against 2.

One core means one thread for the world and one for numpy in this process
and in each worker. On a machine shared with other work the absolute
figures move with its load; the ratios are measured minutes apart.

    python scripts/bench_fitness.py [--evaluations N] [--population P] [--jobs J] [--runs S] [--seed K]
                                    [--physics-dt DT]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catkin_ws" / "src" / "bt_synth_py" / "src"))

from bt_synth import paths  # noqa: E402
from bt_synth.engine import instance as engine_instance  # noqa: E402
from bt_synth.groot import read_tree_file  # noqa: E402
from bt_synth.observation import Observation  # noqa: E402
from bt_synth.parallel import EvaluatorSpec, ParallelEvaluator  # noqa: E402
from bt_synth.scenario import world_module  # noqa: E402
from bt_synth.tree import BehaviorTree  # noqa: E402

STEP = "world: physics + sonar + coverage (step)"


class Stopwatch:
    """Accumulates the time spent in wrapped callables."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    def wrap(self, label, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[label] = self.seconds.get(label, 0.0) + time.perf_counter() - start
        return timed


def instrument(watch: Stopwatch):
    """Time the world, the observation updates and the tree ticks; returns the undo."""
    auv_world = world_module()
    original_batch = auv_world.Batch
    original_update = Observation.update
    original_tick = engine_instance.TreeInstance.tick_once

    class TimedBatch:
        def __init__(self, *a, **k):
            self._batch = original_batch(*a, **k)

        def __getattr__(self, name):
            value = getattr(self._batch, name)
            if not callable(value):
                return value
            return watch.wrap(STEP if name == "step" else "world: reading it out", value)

    auv_world.Batch = TimedBatch
    Observation.update = watch.wrap("observations (update)", original_update)
    engine_instance.TreeInstance.tick_once = watch.wrap("trees (engine + leaves)", original_tick)

    def undo():
        auv_world.Batch = original_batch
        Observation.update = original_update
        engine_instance.TreeInstance.tick_once = original_tick
    return undo


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--evaluations", type=int, default=6, help="trees evaluated one at a time (default 6)")
    parser.add_argument("--population", type=int, default=16, help="trees per batch (default 16)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes for part 4 (default 2; 0 skips it)")
    parser.add_argument("--runs", type=int, default=16, help="seeded runs per evaluation (default 16)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--physics-dt", type=float, default=None,
                        help="override the scenario's rollout physics step (s), to see the trade-off")
    args = parser.parse_args()

    spec = EvaluatorSpec(scenario=str(paths.SCENARIOS_DIR / "coop_search.yaml"), runs=args.runs, seed=args.seed,
                         physics_dt=args.physics_dt, population=max(args.population, 1))
    evaluator = spec.build()
    scenario, mission = evaluator.scenario, evaluator.mission
    physics_dt = args.physics_dt or mission.physics_dt
    manual = read_tree_file(mission.manual_tree, evaluator.library.catalogue)
    P = args.population
    speeds = iter(2.0 - 0.001 * k for k in range(100000))     # every tree below is new to the cache
    evaluator.evaluate(_with_search_speed(manual, 1.5))       # warm-up: imports, layouts, caches
    vehicles = len(scenario.vehicles)
    steps_per_eval = int(round(scenario.time_budget / physics_dt)) * args.runs * vehicles
    print(f"coop_search: {args.runs} runs x {scenario.time_budget:g} s, {vehicles} vehicles, control period "
          f"{mission.control_period:g} s, physics step {physics_dt:g} s")

    # 1. One tree at a time.
    watch_one = Stopwatch()
    undo = instrument(watch_one)
    trees = [_with_search_speed(manual, next(speeds)) for _ in range(args.evaluations)]
    elapsed = _timed(lambda: [evaluator.evaluate(t) for t in trees])
    undo()
    one = args.evaluations / elapsed
    print(f"1. one tree at a time, one core:         {one:6.2f} evaluations/s   ({elapsed / args.evaluations:.3f} s "
          f"each, {args.evaluations} trees; {steps_per_eval * one / 1e6:.2f} M vehicle-steps/s)")
    _breakdown(watch_one, elapsed, args.evaluations)

    # 2. A population of one shape.
    watch = Stopwatch()
    undo = instrument(watch)
    trees = [_with_search_speed(manual, next(speeds)) for _ in range(P)]
    elapsed = _timed(lambda: evaluator.evaluate_many(trees))
    undo()
    same = P / elapsed
    print(f"2. population of {P} trees, one shape:    {same:6.2f} evaluations/s   = {same / one:.2f} x part 1 "
          f"({elapsed:.2f} s; {steps_per_eval * same / 1e6:.2f} M vehicle-steps/s overall, "
          f"{steps_per_eval * P / max(watch.seconds.get(STEP, 0.0), 1e-9) / 1e6:.2f} M in the world's step)")
    _breakdown(watch, elapsed, P)

    # 3. A population of different shapes.
    designs = _random_designs(evaluator.library, P, args.seed)
    before = evaluator.rollouts
    elapsed = _timed(lambda: evaluator.evaluate_many(designs))
    mixed = len(designs) / elapsed
    print(f"3. population of {len(designs)} random designs:      {mixed:6.2f} evaluations/s   "
          f"= {mixed / one:.2f} x part 1 ({elapsed:.2f} s; {evaluator.rollouts - before} simulated, "
          f"{len({_shape(evaluator, t) for t in designs})} shapes)")

    # 4. Worker processes.
    if args.jobs > 0:
        start = time.perf_counter()
        with ParallelEvaluator(spec, jobs=args.jobs) as pool:
            pool.evaluate_many([_with_search_speed(manual, next(speeds)) for _ in range(pool.workers)])  # warm-up
            ready = time.perf_counter() - start
            trees = [_with_search_speed(manual, next(speeds)) for _ in range(P * pool.workers)]
            elapsed = _timed(lambda: pool.evaluate_many(trees))
            rate = len(trees) / elapsed
            print(f"4. {pool.workers} workers, {len(trees)} trees ({P} each):     {rate:6.2f} evaluations/s   "
                  f"= {rate / same:.2f} x part 2, {rate / one:.2f} x part 1 ({elapsed:.2f} s; cluster start and "
                  f"warm-up {ready:.1f} s)")
    return 0


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _breakdown(watch: Stopwatch, elapsed: float, evaluations: int) -> None:
    print("   time per evaluation:")
    accounted = 0.0
    for label, seconds in sorted(watch.seconds.items(), key=lambda kv: -kv[1]):
        accounted += seconds
        print(f"     {label:42s} {seconds / evaluations:.3f} s  ({100 * seconds / elapsed:.0f} %)")
    rest = elapsed - accounted
    print(f"     {'rollout loop, metrics, analysis (rest)':42s} {rest / evaluations:.3f} s  "
          f"({100 * rest / elapsed:.0f} %)")


def _shape(evaluator, tree):
    from bt_synth.engine import compile_tree
    from bt_synth.rollout import tree_shape
    return tree_shape(compile_tree(tree, catalogue=evaluator.library.catalogue, leaves=evaluator.registry))


def _random_designs(library, count: int, seed: int) -> list[BehaviorTree]:
    """The first `count` trees the random search designs (statically safe or not, as it makes them)."""
    from bt_synth.search import synthesize
    from bt_synth.search.budget import Evaluation

    designs: list[BehaviorTree] = []

    class Collect:
        def evaluate(self, tree):
            designs.append(tree)
            return Evaluation(f=0.0, reward=0.0, safe=True)

    synthesize(library, Collect(), algorithm="random", budget=count, seed=seed)
    return designs


def _with_search_speed(tree, speed: float):
    """The tree with the Search action's speed port set to `speed` (a distinct tree for the cache)."""
    def rewrite(node):
        if node.id == "Search":
            ports = node.port_map
            ports["speed"] = f"{speed:.3f}"
            return node.with_ports(ports)
        if not node.children:
            return node
        return node.with_children(tuple(rewrite(c) for c in node.children))

    return BehaviorTree(main=tree.main, trees=tuple((tid, rewrite(root)) for tid, root in tree.trees))


if __name__ == "__main__":
    sys.exit(main())
