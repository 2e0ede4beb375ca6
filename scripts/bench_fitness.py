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
   designs), on one core, with where the time goes;
4. J worker processes on a local Dask cluster (`bt_synth.parallel`), each
   simulating a population of P one-shape trees (a batch of J x P trees),
   against 2;
5. the synth command itself (`synth_scenario`: MCTS-QPSO with its 4 runs
   per evaluation, validation, writing) for a budget of B evaluations on J
   workers, by phase (start-up, search, validation, writing, closing the
   cluster): evaluations per second as the search gets them (its own
   batches, the cache, the cluster), how busy each worker was over the
   batches and where the idle time went (waiting for the other worker's
   chunk, or for this process between batches), how much CPU the workers
   spent beyond their tasks' threads (their event loops), and the time a
   budget of 1000 would take at that rate with the fixed phases as measured.

Making each batch world is timed on its own line: a population's batch
world holds tens of megabytes of coverage grids, and one made after
smaller ones takes that memory fresh from the system (page faults), which
one made right after another of its size mostly does not.

The end of the output lists every target of the issue with the figure
measured here, as a ratio against part 1 where the target is one. One core
means one thread for the world and one for numpy in this process and in each
worker. On a machine shared with other work the wall-clock figures move with
its load: parts 1-3 also give evaluations per CPU second of this process,
which move much less.

    python scripts/bench_fitness.py [--evaluations N] [--population P] [--jobs J] [--runs S] [--seed K]
                                    [--physics-dt DT] [--search-budget B] [--search-only]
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
from bt_synth import rollout as rollout_module  # noqa: E402
from bt_synth.engine import instance as engine_instance  # noqa: E402
from bt_synth.groot import read_tree_file  # noqa: E402
from bt_synth.observation import Observation  # noqa: E402
from bt_synth.parallel import EvaluatorSpec, ParallelEvaluator  # noqa: E402
from bt_synth.scenario import world_module  # noqa: E402
from bt_synth.tree import BehaviorTree  # noqa: E402

STEP = "world: physics + sonar + coverage (step)"
BUILD = "world: making the batch (worlds, grids)"


class Stopwatch:
    """Accumulates the wall time and this thread's CPU time spent in wrapped callables."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self.cpu: dict[str, float] = {}

    def wrap(self, label, fn):
        def timed(*args, **kwargs):
            start, cpu = time.perf_counter(), time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[label] = self.seconds.get(label, 0.0) + time.perf_counter() - start
                self.cpu[label] = self.cpu.get(label, 0.0) + time.thread_time() - cpu
        return timed


def instrument(watch: Stopwatch):
    """Time the world, the observation updates, the tree ticks and the command finishing; returns the undo."""
    auv_world = world_module()
    original_batch = auv_world.Batch
    original_update = Observation.update
    original_tick = engine_instance.TreeInstance.tick_once
    original_finish = rollout_module.finish_commands

    class TimedBatch:
        def __init__(self, *a, **k):
            self._batch = watch.wrap(BUILD, original_batch)(*a, **k)

        def __getattr__(self, name):
            value = getattr(self._batch, name)
            if not callable(value):
                return value
            return watch.wrap(STEP if name == "step" else "world: reading it out, commands", value)

    auv_world.Batch = TimedBatch
    Observation.update = watch.wrap("observations (update)", original_update)
    engine_instance.TreeInstance.tick_once = watch.wrap("trees (engine + leaves)", original_tick)
    rollout_module.finish_commands = watch.wrap("collision avoidance, turn bounds (finish)", original_finish)

    def undo():
        auv_world.Batch = original_batch
        Observation.update = original_update
        engine_instance.TreeInstance.tick_once = original_tick
        rollout_module.finish_commands = original_finish
    return undo


class WorkerClock:
    """CPU seconds (user + system) of each worker process of a `ParallelEvaluator` since it was made."""

    def __init__(self, pool: ParallelEvaluator):
        import psutil  # comes with Dask distributed

        self.processes = [psutil.Process(pid) for pid in pool.client.run(os.getpid).values()]
        self.start = [self._cpu(p) for p in self.processes]

    @staticmethod
    def _cpu(process) -> float:
        times = process.cpu_times()
        return times.user + times.system

    def seconds(self) -> list[float]:
        return [self._cpu(p) - s for p, s in zip(self.processes, self.start)]


def _tasks_thread_cpu(dask_worker) -> float:
    """CPU seconds of the threads that ran this worker's tasks so far (Dask's own per-task measure)."""
    return sum(value for key, value in dask_worker.digests_total.items()
               if isinstance(key, tuple) and key[0] == "execute" and key[-2:] == ("thread-cpu", "seconds"))


def tasks_thread_cpu(pool: ParallelEvaluator) -> list[float]:
    """`_tasks_thread_cpu` of each worker, in the order of `WorkerClock`'s processes."""
    return list(pool.client.run(_tasks_thread_cpu).values())


class Measured:
    """One part's wall and CPU seconds (this process) for `count` evaluations."""

    def __init__(self, count: int, fn):
        start, cpu = time.perf_counter(), time.process_time()
        fn()
        self.elapsed = time.perf_counter() - start
        self.cpu = time.process_time() - cpu
        self.count = count

    @property
    def rate(self) -> float:
        return self.count / self.elapsed

    @property
    def cpu_rate(self) -> float:
        return self.count / max(self.cpu, 1e-9)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--evaluations", type=int, default=6, help="trees evaluated one at a time (default 6)")
    parser.add_argument("--population", type=int, default=16, help="trees per batch (default 16)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes for parts 4-5 (default 2; 0 skips 4)")
    parser.add_argument("--runs", type=int, default=16, help="seeded runs per evaluation (default 16)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--physics-dt", type=float, default=None,
                        help="override the scenario's rollout physics step (s), to see the trade-off")
    parser.add_argument("--search-budget", type=int, default=120,
                        help="evaluations of the search in part 5 (default 120; 0 skips it)")
    parser.add_argument("--search-only", action="store_true", help="run part 5 alone")
    args = parser.parse_args()
    if args.search_only:
        print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
        rate, projected, free = _search(args, None)
        print(f"  synth --budget 1000 --runs 4: about {projected:.0f} s at {rate:.2f} evaluations/s, "
              f"about {free:.0f} s from its CPU seconds on free cores (target <= 90 s)")
        return 0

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
          f"{mission.control_period:g} s, physics step {physics_dt:g} s; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")

    # 1. One tree at a time.
    watch_one = Stopwatch()
    undo = instrument(watch_one)
    trees = [_with_search_speed(manual, next(speeds)) for _ in range(args.evaluations)]
    one = Measured(args.evaluations, lambda: [evaluator.evaluate(t) for t in trees])
    undo()
    print(f"1. one tree at a time, one core:         {one.rate:6.2f} evaluations/s   ({one.elapsed / one.count:.3f} s "
          f"each, {one.count} trees; {one.cpu_rate:.2f} per CPU second; "
          f"{steps_per_eval * one.rate / 1e6:.2f} M vehicle-steps/s)")
    _breakdown(watch_one, one)

    # 2. A population of one shape.
    watch = Stopwatch()
    undo = instrument(watch)
    trees = [_with_search_speed(manual, next(speeds)) for _ in range(P)]
    same = Measured(P, lambda: evaluator.evaluate_many(trees))
    undo()
    step_rate = steps_per_eval * P / max(watch.cpu.get(STEP, 0.0), 1e-9)
    print(f"2. population of {P} trees, one shape:    {same.rate:6.2f} evaluations/s   = {same.rate / one.rate:.2f} x "
          f"part 1 ({same.elapsed:.2f} s; {same.cpu_rate:.2f} per CPU second = {same.cpu_rate / one.cpu_rate:.2f} x; "
          f"{steps_per_eval * same.rate / 1e6:.2f} M vehicle-steps/s overall, {step_rate / 1e6:.2f} M per CPU "
          f"second of the world's step)")
    _breakdown(watch, same)

    # 3. A population of different shapes.
    designs = _random_designs(evaluator.library, P, args.seed)
    before = evaluator.rollouts
    watch_mixed = Stopwatch()
    undo = instrument(watch_mixed)
    mixed = Measured(len(designs), lambda: evaluator.evaluate_many(designs))
    undo()
    print(f"3. population of {len(designs)} random designs:      {mixed.rate:6.2f} evaluations/s   "
          f"= {mixed.rate / one.rate:.2f} x part 1 ({mixed.elapsed:.2f} s; {mixed.cpu_rate:.2f} per CPU second "
          f"= {mixed.cpu_rate / one.cpu_rate:.2f} x; {evaluator.rollouts - before} simulated, "
          f"{len({_shape(evaluator, t) for t in designs})} shapes)")
    _breakdown(watch_mixed, mixed)

    # 4. Worker processes.
    workers = None
    if args.jobs > 0:
        start = time.perf_counter()
        with ParallelEvaluator(spec, jobs=args.jobs) as pool:
            pool.evaluate_many([_with_search_speed(manual, next(speeds)) for _ in range(pool.workers)])  # warm-up
            ready = time.perf_counter() - start
            trees = [_with_search_speed(manual, next(speeds)) for _ in range(P * pool.workers)]
            busy = WorkerClock(pool)
            workers = Measured(len(trees), lambda: pool.evaluate_many(trees))
            spent = busy.seconds()
            print(f"4. {pool.workers} workers, {len(trees)} trees ({P} each):     {workers.rate:6.2f} evaluations/s   "
                  f"= {workers.rate / same.rate:.2f} x part 2, {workers.rate / one.rate:.2f} x part 1 "
                  f"({workers.elapsed:.2f} s; cluster start and warm-up {ready:.1f} s)")
            per_eval, alone = sum(spent) / len(trees), same.cpu / same.count
            print(f"   the workers' CPU: {per_eval:.3f} s per evaluation (part 2: {alone:.3f} s in one process "
                  f"= {per_eval / alone:.2f} x); each worker busy "
                  f"{', '.join(f'{100 * s / workers.elapsed:.0f} %' for s in spent)} of the wall time; "
                  f"the caller {workers.cpu:.2f} CPU s (analysis, shapes, chunks)")
        ceiling = _parallel_ceiling(args.jobs)
        print(f"   what {args.jobs} processes get here now: {args.jobs} copies of a fixed Python + small-array task "
              f"run {ceiling:.2f} x as fast as one (the ceiling of part 4 on this machine under its present load)")

    # 5. The search.
    search = None
    if args.search_budget > 0:
        search = _search(args, one)

    print("targets (issue 'Fitness throughput'):")
    print(f"  population of {P}, one shape, one core: {same.rate:.2f} evaluations/s (target >= 6), "
          f"{same.rate / one.rate:.2f} x part 1 (per CPU second {same.cpu_rate:.2f}, "
          f"{same.cpu_rate / one.cpu_rate:.2f} x)  {_verdict(same.rate >= 6.0)}")
    if workers is not None:
        print(f"  {args.jobs} workers: {workers.rate / same.rate:.2f} x the population on one core (target >= 1.8 x), "
              f"{workers.rate / one.rate:.2f} x part 1  {_verdict(workers.rate / same.rate >= 1.8)}")
    world = max(_world_step_rate() for _ in range(3))
    print(f"  world step, sonar and coverage on (bench_sim.py's batch: 64 worlds x 12 vehicles, best of 3): "
          f"{world / 1e6:.2f} M vehicle-steps per CPU second (target >= 20 M)  {_verdict(world >= 20e6)}; "
          f"in part 2's rollouts {step_rate / 1e6:.2f} M (its 0.05 s physics step runs sonar and coverage "
          "2.5 times as often per vehicle-step)")
    if search is not None:
        rate, projected, free = search
        print(f"  synth --budget 1000 --runs 4: about {projected:.0f} s at part 5's {rate:.2f} evaluations/s, "
              f"about {free:.0f} s from its CPU seconds on free cores (target <= 90 s; time the command itself)  "
              f"{_verdict(projected <= 90.0)}")
    return 0


def _fixed_task(_: int = 0) -> float:
    """About a second of the kind of work a rollout does (interpreter and small numpy arrays); its wall time."""
    import numpy as np

    start = time.perf_counter()
    a = np.linspace(0.0, 1.0, 1536)
    for _ in range(15000):
        a = np.abs(np.sin(np.where(a > 0.5, a * 2.0, a - 1.0)))
    return time.perf_counter() - start


def _parallel_ceiling(jobs: int) -> float:
    """Throughput of `jobs` concurrent copies of `_fixed_task` against one copy alone, in the same minute."""
    import multiprocessing

    alone = _fixed_task()
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        pool.map(_fixed_task, range(jobs))                 # start-up
        start = time.perf_counter()
        pool.map(_fixed_task, range(jobs))
        together = time.perf_counter() - start
    return jobs * alone / together


def _world_step_rate() -> float:
    """scripts/bench_sim.py's batch figure, sonar and coverage on, step only: vehicle-steps per CPU second."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_sim import measure_batch
    return measure_batch(seconds=2.0)[1]


def _verdict(met: bool) -> str:
    return "met" if met else "MISSED"


class SynthPhases:
    """Wall seconds of the phases of one `synth_scenario` call, and the worker tasks it ran (part 5).

    Wraps, for the duration of a `with` block, the functions the command
    calls for each phase: making the evaluator (cluster start and the
    workers' warm-up), the shortlist's validation, writing the files and
    closing the evaluator; the search is what `synthesize` takes beyond its
    validation. Every batch the workers get is recorded (`ParallelEvaluator
    .compute`: its wall span), and the cluster's task stream gives each
    worker task's start and end.
    """

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self.calls: list[tuple[float, float]] = []
        self.tasks: list[tuple[str, float, float]] = []
        self.evaluator = None
        self._undo: list = []

    def _wrap(self, owner, name, label=None, after=None):
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                value = original(*args, **kwargs)
            finally:
                end = time.perf_counter()
                if label is not None:
                    self.seconds[label] = self.seconds.get(label, 0.0) + end - start
                else:
                    self.calls.append((start, end))
            if after is not None:
                after(value)
            return value

        setattr(owner, name, timed)
        self._undo.append((owner, name, original))

    def __enter__(self):
        import bt_synth.parallel as parallel
        import bt_synth.search.synth as synth
        from bt_synth.search.session import SearchSession

        def made(evaluator):
            self.evaluator = evaluator
            if isinstance(evaluator, ParallelEvaluator):
                from distributed import get_task_stream
                self._stream = get_task_stream(evaluator.client)
                self._stream.__enter__()
                # The warm-up is waited for here (and counted in the start-up), so that the workers'
                # clocks and their tasks' CPU both start after it.
                start = time.perf_counter()
                warming, evaluator._warming = evaluator._warming, []
                evaluator.client.gather(warming)
                label = "start-up: cluster and warm-up"
                self.seconds[label] = self.seconds.get(label, 0.0) + time.perf_counter() - start
                self.clock = WorkerClock(evaluator)
                self.task_cpu_start = tasks_thread_cpu(evaluator)

        def closing(self_evaluator):
            if getattr(self, "_stream", None) is not None and self_evaluator is self.evaluator:
                self.worker_cpu = self.clock.seconds()
                self.task_cpu = [b - a for a, b in zip(self.task_cpu_start, tasks_thread_cpu(self_evaluator))]
                self._stream.__exit__(None, None, None)
                self.tasks = [(task["worker"], ss["start"], ss["stop"]) for task in self._stream.data
                              if "warm_up_worker" not in str(task.get("key", ""))   # waited for in made()
                              for ss in task["startstops"] if ss["action"] == "compute"]
                self._stream = None

        original_close = ParallelEvaluator.close

        def close(evaluator):
            closing(evaluator)
            start = time.perf_counter()
            original_close(evaluator)
            self.seconds["closing the cluster"] = self.seconds.get("closing the cluster", 0.0) + \
                time.perf_counter() - start

        self._wrap(parallel, "make_evaluator", "start-up: cluster and warm-up", after=made)
        self._wrap(SearchSession, "validate", "validation")
        self._wrap(synth, "synthesize", "search and validation")
        self._wrap(synth, "write_outputs", "writing the files")
        self._wrap(ParallelEvaluator, "compute")
        ParallelEvaluator.close = close
        self._undo.append((ParallelEvaluator, "close", original_close))
        return self

    def __exit__(self, *exc):
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)

    def idle(self, jobs: int) -> tuple[float, float, float, list[float]]:
        """(worker-seconds idle within batches, idle between batches, span, busy seconds per worker)."""
        per: dict[str, float] = {}
        for worker, a, b in self.tasks:
            per[worker] = per.get(worker, 0.0) + b - a
        within = sum(jobs * (b - a) for a, b in self.calls) - sum(per.values())
        span = self.calls[-1][1] - self.calls[0][0] if self.calls else 0.0
        between = jobs * (span - sum(b - a for a, b in self.calls))
        return within, between, span, sorted(per.values(), reverse=True)


def _search(args, one: Measured | None) -> tuple[float, float, float]:
    """Part 5: `bt-synth synth` (MCTS-QPSO, 4 runs, J workers) for `search_budget` evaluations, by phase.

    Returns (evaluations per second of the search phase, seconds a budget of 1000 takes: the fixed
    phases as measured plus 1000 evaluations at that rate, the same from the CPU seconds of the caller and
    the workers shared out over J free cores).
    """
    import tempfile

    from bt_synth.search.synth import synth_scenario

    runs = 4
    jobs = max(args.jobs, 1)
    with tempfile.TemporaryDirectory() as out, SynthPhases() as phases:
        begin, cpu = time.perf_counter(), time.process_time()
        report = synth_scenario("coop_search", output=Path(out) / "tree.xml", budget=args.search_budget,
                                seed=args.seed, runs=runs, jobs=jobs)
        total, caller = time.perf_counter() - begin, time.process_time() - cpu
    result, seconds = report.result, phases.seconds
    validation = seconds.get("validation", 0.0)
    searching = seconds["search and validation"] - validation
    charged = result.evaluations - int(result.stats.get("validation", {}).get("charged", 0))
    rate = charged / searching
    equivalent = rate * runs / args.runs
    versus = f" = {equivalent / one.rate:.2f} x part 1" if one is not None else ""
    print(f"5. synth, {jobs} workers, {runs} runs each: {rate:6.2f} evaluations/s in the search   ({charged} "
          f"charged by the search, {phases.evaluator.rollouts} simulated, in {searching:.1f} s; "
          f"{equivalent:.2f} {args.runs}-run equivalents/s{versus})")
    fixed = total - searching
    print(f"   the command by phase: {total:.1f} s in all = search {searching:.1f} s + "
          + " + ".join(f"{label} {value:.1f} s" for label, value in seconds.items()
                       if label != "search and validation")
          + f" + the rest {total - sum(seconds.values()) + validation:.1f} s (loading, checks, set-up)")
    spent = getattr(phases, "worker_cpu", [])
    if phases.tasks:
        within, between, span, busy = phases.idle(jobs)
        print(f"   the workers over the {len(phases.calls)} batches ({span:.1f} s from the first to the last): busy "
              f"{', '.join(f'{100 * b / span:.0f} %' for b in busy)} of it; idle {within:.1f} worker-seconds "
              f"waiting for the other's chunk, {between:.1f} between batches (the caller's work)")
    total_cpu = caller + sum(spent)
    free = max(max(spent, default=caller), total_cpu / jobs)
    print(f"   CPU seconds: the caller {caller:.1f}, the workers {', '.join(f'{x:.1f}' for x in spent) or 'none'} "
          f"({total_cpu / result.evaluations:.3f} per evaluation in all); on {jobs} free cores the evaluations "
          f"would take about {free:.1f} s (the busiest worker's CPU, or all of it shared out)")
    tasks = getattr(phases, "task_cpu", [])
    if tasks and sum(tasks) > 0:
        print(f"   the workers' CPU beyond their tasks' threads (event loops, transfers): "
              f"{100 * (sum(spent) / sum(tasks) - 1):.1f} % over the {sum(tasks):.1f} CPU s of the tasks")
    return rate, fixed + 1000.0 / rate, fixed + (1000.0 / result.evaluations) * free


def _breakdown(watch: Stopwatch, part: Measured) -> None:
    print("   time per evaluation (wall, its share; CPU seconds, which the machine's load moves less):")
    accounted = accounted_cpu = 0.0
    for label, seconds in sorted(watch.seconds.items(), key=lambda kv: -kv[1]):
        accounted += seconds
        cpu = watch.cpu.get(label, 0.0)
        accounted_cpu += cpu
        print(f"     {label:42s} {seconds / part.count:.3f} s  ({100 * seconds / part.elapsed:2.0f} %)   "
              f"CPU {cpu / part.count:.3f} s  ({100 * cpu / max(part.cpu, 1e-9):2.0f} %)")
    rest, rest_cpu = part.elapsed - accounted, part.cpu - accounted_cpu
    print(f"     {'rollout loop, tallies, analysis (rest)':42s} {rest / part.count:.3f} s  "
          f"({100 * rest / part.elapsed:2.0f} %)   CPU {rest_cpu / part.count:.3f} s  "
          f"({100 * rest_cpu / max(part.cpu, 1e-9):2.0f} %)")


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
