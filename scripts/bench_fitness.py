"""Benchmark of the fitness evaluator: full evaluations per second on one core.

A full evaluation is what search pays for one new tree: a rollout of the
coop_search scenario with 16 seeded runs over the whole time budget (6 red
vehicles ticking the tree under test, 2 blue ones theirs, the C++ batch world
stepping all of them), plus the static analysis for T_r. Each evaluated tree
differs from the others in one port value, so none is answered from the
cache. Everything runs on one core: one thread for the world, one for numpy.

The report gives evaluations per second, vehicle-steps per second inside
them (physics steps times vehicles, the simulator's unit), and where the time
goes: the world's physics and sensing, reading it, ticking the trees (engine
plus leaves) and the rest of the rollout loop.

    python scripts/bench_fitness.py [--evaluations N] [--runs S] [--seed K] [--physics-dt DT]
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
from bt_synth.fitness import FitnessEvaluator  # noqa: E402
from bt_synth.groot import read_tree_file  # noqa: E402
from bt_synth.observation import Observation  # noqa: E402
from bt_synth.scenario import load_scenario, world_module  # noqa: E402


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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--evaluations", type=int, default=6, help="distinct trees to evaluate (default 6)")
    parser.add_argument("--runs", type=int, default=16, help="seeded runs per evaluation (default 16)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--physics-dt", type=float, default=None,
                        help="override the scenario's rollout physics step (s), to see the trade-off")
    args = parser.parse_args()

    scenario = load_scenario(paths.SCENARIOS_DIR / "coop_search.yaml")
    mission = scenario.require_mission()
    evaluator = FitnessEvaluator(scenario, runs=args.runs, seed=args.seed, physics_dt=args.physics_dt)
    physics_dt = args.physics_dt or mission.physics_dt
    manual = read_tree_file(mission.manual_tree, evaluator.library.catalogue)
    trees = [_with_search_speed(manual, 2.0 - 0.01 * k) for k in range(args.evaluations)]

    # Instrument the world, the observation updates and the tree ticks (wall time, one core).
    watch = Stopwatch()
    auv_world = world_module()
    original_batch = auv_world.Batch

    class TimedBatch:
        def __init__(self, *a, **k):
            self._batch = original_batch(*a, **k)

        def __getattr__(self, name):
            value = getattr(self._batch, name)
            if not callable(value):
                return value
            label = "world: physics + sonar + coverage (step)" if name == "step" else "world: reading it out"
            return watch.wrap(label, value)

    auv_world.Batch = TimedBatch
    Observation.update = watch.wrap("observations (update)", Observation.update)
    engine_instance.TreeInstance.tick_once = watch.wrap("trees (engine + leaves)", engine_instance.TreeInstance.tick_once)

    evaluator.evaluate(_with_search_speed(manual, 1.5))      # warm-up: imports, layouts, caches
    watch.seconds.clear()
    vehicles = len(scenario.vehicles)
    steps_per_eval = int(round(scenario.time_budget / physics_dt)) * args.runs * vehicles
    start = time.perf_counter()
    results = [evaluator.evaluate(t) for t in trees]
    elapsed = time.perf_counter() - start
    auv_world.Batch = original_batch

    assert evaluator.cache_hits == 0 and evaluator.rollouts == args.evaluations + 1
    step_time = watch.seconds.get("world: physics + sonar + coverage (step)", 0.0)
    print(f"coop_search: {args.runs} runs x {scenario.time_budget:g} s, {vehicles} vehicles, control period "
          f"{mission.control_period:g} s, physics step {physics_dt:g} s, one core")
    print(f"  full evaluations per second:   {args.evaluations / elapsed:.2f}   "
          f"({elapsed / args.evaluations:.3f} s each, {args.evaluations} trees)")
    print(f"  vehicle-steps per second:      {steps_per_eval * args.evaluations / elapsed / 1e6:.2f} M overall, "
          f"{steps_per_eval * args.evaluations / max(step_time, 1e-9) / 1e6:.2f} M in the world's step alone")
    print(f"  vehicle-steps per evaluation:  {steps_per_eval / 1e6:.3f} M")
    print("  time per evaluation:")
    accounted = 0.0
    for label, seconds in sorted(watch.seconds.items(), key=lambda kv: -kv[1]):
        accounted += seconds
        print(f"    {label:42s} {seconds / args.evaluations:.3f} s  ({100 * seconds / elapsed:.0f} %)")
    rest = elapsed - accounted
    print(f"    {'rollout loop, metrics, analysis (rest)':42s} {rest / args.evaluations:.3f} s  "
          f"({100 * rest / elapsed:.0f} %)")
    print(f"  M_r of the trees: {', '.join(f'{r.M_r:.3f}' for r in results)}")
    return 0


def _with_search_speed(tree, speed: float):
    """The tree with the Search action's speed port set to `speed` (a distinct tree for the cache)."""
    from bt_synth.tree import BehaviorTree

    def rewrite(node):
        if node.id == "Search":
            ports = node.port_map
            ports["speed"] = f"{speed:.2f}"
            return node.with_ports(ports)
        if not node.children:
            return node
        return node.with_children(tuple(rewrite(c) for c in node.children))

    return BehaviorTree(main=tree.main, trees=tuple((tid, rewrite(root)) for tid, root in tree.trees))


if __name__ == "__main__":
    sys.exit(main())
