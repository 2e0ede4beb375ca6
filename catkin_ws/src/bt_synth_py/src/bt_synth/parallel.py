"""Every core busy: fitness batches spread over worker processes on Dask distributed.

A `ParallelEvaluator` is a `FitnessEvaluator` (same cache, counters,
yardstick and rewards, kept in the calling process) whose rollouts run on
Dask workers: a `LocalCluster` of `jobs` single-threaded worker processes
by default (all cores), or the workers of an existing scheduler given by
its address (more machines). What crosses to a worker is small and
picklable: an `EvaluatorSpec` (scenario and library paths, runs, seed,
horizon, ...) from which each worker builds its own evaluator once, and
the trees themselves (frozen values). Each batch of distinct uncached
trees is cut into as many contiguous chunks as there are workers; every
worker simulates its chunk as one population rollout and the results are
gathered back in order.

Determinism. A tree's fitness does not depend on the batch it was
simulated in (`FitnessEvaluator.evaluate_many`), and the results are
reassembled in the order of the trees, so the same seed gives the same
numbers, and a search the same tree, whatever the number of workers.

Why Dask rather than a process pool: the same code runs on one machine or
many (`--scheduler ADDRESS`), and the campaigns of `bt-synth compare` use
the same cluster.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

from bt_synth.fitness import Fitness, FitnessEvaluator
from bt_synth.tree import BehaviorTree


@dataclass(frozen=True)
class EvaluatorSpec:
    """What a worker needs to build the same `FitnessEvaluator` as the caller's."""

    scenario: str                      # path of the scenario YAML
    library: str | None = None         # path of the library YAML (None: the scenario's)
    runs: int | None = None
    seed: int = 0
    time_budget: float | None = None
    simulate_unsafe: bool = False
    control_period: float | None = None
    physics_dt: float | None = None
    population: int = 32
    role: str | None = None            # the role the trees play (scenarios with roles)
    role_trees: tuple = ()             # ((role, Groot XML text), ...) of every other role

    def evaluator_options(self) -> dict:
        return {"runs": self.runs, "seed": self.seed, "time_budget": self.time_budget,
                "simulate_unsafe": self.simulate_unsafe, "control_period": self.control_period,
                "physics_dt": self.physics_dt, "population": self.population}

    def build(self) -> FitnessEvaluator:
        from bt_synth.library import load_library
        from bt_synth.scenario import load_scenario

        scenario = load_scenario(Path(self.scenario))
        library = load_library(Path(self.library) if self.library else scenario.require_mission().library)
        return FitnessEvaluator(scenario, library=library, **self.role_options(library), **self.evaluator_options())

    def role_options(self, library) -> dict:
        """`role` and `role_trees` (read against `library`) for the evaluator."""
        from bt_synth.groot import read_tree_text

        role_trees = {role: read_tree_text(text, library.catalogue) for role, text in self.role_trees}
        return {"role": self.role, "role_trees": role_trees or None}


_worker = threading.local()


def compute_on_worker(spec: EvaluatorSpec, trees: Sequence[BehaviorTree]) -> list[Fitness]:
    """The task a worker runs: `compute` with the worker's evaluator for `spec` (built on first use)."""
    evaluators = getattr(_worker, "evaluators", None)
    if evaluators is None:
        evaluators = _worker.evaluators = {}
    evaluator = evaluators.get(spec)
    if evaluator is None:
        evaluator = evaluators[spec] = spec.build()
    return evaluator.compute(list(trees))


class ParallelEvaluator(FitnessEvaluator):
    """A `FitnessEvaluator` whose rollouts run on Dask workers (see the module docstring).

    `jobs` worker processes of a local cluster (default: every core), or
    the cluster behind `scheduler` (an address such as tcp://host:8786;
    `jobs` is then not used). `processes=False` runs local workers as
    threads of this process (for tests: the same results, no speed-up).
    Close it (or use it as a context manager) to stop a local cluster.
    """

    def __init__(self, spec: EvaluatorSpec, *, jobs: int | None = None, scheduler: str | None = None,
                 processes: bool = True):
        from distributed import Client, LocalCluster

        from bt_synth.library import load_library
        from bt_synth.scenario import load_scenario

        spec = replace(spec, scenario=str(Path(spec.scenario).resolve()),
                       library=str(Path(spec.library).resolve()) if spec.library else None)
        scenario = load_scenario(Path(spec.scenario))
        library = load_library(Path(spec.library) if spec.library else scenario.require_mission().library)
        super().__init__(scenario, library=library, **spec.role_options(library), **spec.evaluator_options())
        self.spec = spec
        self._cluster = None
        if scheduler:
            self.client = Client(scheduler)
        else:
            if jobs is None:
                jobs = os.cpu_count() or 1
            if jobs < 1:
                raise ValueError(f"jobs must be at least 1, got {jobs}")
            # Workers start with SIGINT ignored (they inherit it): a Ctrl-C reaches this process
            # only, which stops the search and then the cluster, rather than killing workers
            # under a search that would wait for them to come back.
            quiet = threading.current_thread() is threading.main_thread()
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if quiet else None
            try:
                # On this machine only, with the scheduler's HTTP routes on a free port (not 8787,
                # which another cluster may hold); no dashboard.
                where = {"host": "127.0.0.1"} if processes else {}
                self._cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=processes,
                                             dashboard_address=None, silence_logs=logging.ERROR,
                                             scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, **where)
            finally:
                if previous is not None:
                    signal.signal(signal.SIGINT, previous)
            self.client = Client(self._cluster)
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))

    def compute(self, trees: list[BehaviorTree]) -> list[Fitness]:
        trees = list(trees)
        if not trees:
            return []
        parts = min(self.workers, len(trees))
        size, extra = divmod(len(trees), parts)
        chunks, start = [], 0
        for p in range(parts):
            stop = start + size + (1 if p < extra else 0)
            chunks.append(trees[start:stop])
            start = stop
        futures = [self.client.submit(compute_on_worker, self.spec, chunk, pure=False) for chunk in chunks]
        # Wait here rather than inside the client's gather: a Ctrl-C then interrupts this wait,
        # the batch is cancelled on the workers and the client is left in order.
        pending = len(futures)
        all_done = threading.Event()
        lock = threading.Lock()

        def one_done(_future) -> None:
            nonlocal pending
            with lock:
                pending -= 1
                if pending == 0:
                    all_done.set()

        for future in futures:
            future.add_done_callback(one_done)
        try:
            all_done.wait()
        except BaseException:
            self.client.cancel(futures)
            raise
        parts = self.client.gather(futures)
        results = [fitness for part in parts for fitness in part]
        self.rollouts += sum(1 for fitness in results if fitness.simulated)
        return results

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self) -> "ParallelEvaluator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_evaluator(spec: EvaluatorSpec, *, jobs: int | None = None, scheduler: str | None = None) -> FitnessEvaluator:
    """In this process for one job and no scheduler, else a `ParallelEvaluator` (close it when done)."""
    if scheduler is None and jobs == 1:
        return spec.build()
    return ParallelEvaluator(spec, jobs=jobs, scheduler=scheduler)
