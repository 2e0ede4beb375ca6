"""Every core busy: fitness batches spread over worker processes on Dask distributed.

A `ParallelEvaluator` is a `FitnessEvaluator` (same cache, counters,
yardstick and rewards, kept in the calling process) whose rollouts run on
Dask workers: a `LocalCluster` of `jobs` single-threaded worker processes
by default (all cores), or the workers of an existing scheduler given by
its address (more machines). What crosses to a worker is small and
picklable: an `EvaluatorSpec` (scenario and library paths, runs, seed,
horizon, ...) from which each worker builds its own evaluator once, and
the trees themselves (frozen values). Each worker builds its evaluator
and loads the coverage leaves' compiled kernel when the cluster starts (a
warm-up task the first batch waits for, so it overlaps the caller's own
set-up), so the first batch finds every worker ready.

Spreading a batch. A batch of distinct uncached trees is cut into one
chunk per worker, balanced by what a chunk costs to simulate: a
population rollout pays most of its time per distinct tree shape (the
engine and the leaves tick once per shape and tick), so a tree whose shape
is already in the chunk counts `SAME_SHAPE_COST` of a new one, and the
groups of one shape are dealt out largest first to the least loaded worker
(a group worth more than a worker's share is cut). No finer than that: a
chunk also pays about a quarter of a second of per-tick costs that do not
grow with its trees (the other team, the world, the read-out, the command
finishing), as much as two trees, and cutting a batch into three pieces
for two workers left one worker idle for a third of the batch
(scripts/bench_fitness.py, part 5). The shape is read off
the tree's text (`shape_key`), not compiled, and the static analysis is
left to the workers too: what this process does between two batches is
kept small, because the workers wait for it. Every worker simulates its
chunk as one population rollout (a statically unsafe tree is answered
from its analysis, unsimulated) and the results are put back in the order
of the trees.

Determinism. A tree's fitness does not depend on the batch it was
simulated in (`FitnessEvaluator.evaluate_many`), and the results are
reassembled in the order of the trees, so the same seed gives the same
numbers, and a search the same tree, whatever the number of workers.

Why Dask rather than a process pool: the same code runs on one machine or
many (`--scheduler ADDRESS`), and the campaigns of `bt-synth compare` use
the same cluster.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import queue
import signal
import threading
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import dask

from bt_synth.fitness import Fitness, FitnessEvaluator
from bt_synth.rollout import filled
from bt_synth.tree import BehaviorTree, Node

if TYPE_CHECKING:
    from distributed import LocalCluster

    from bt_synth.nodes import NodeCatalogue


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

# How the local cluster runs. Dask starts workers with glibc told to hand freed memory back to the
# system at once (MALLOC_TRIM_THRESHOLD_=65536): a rollout frees and allocates its arrays every tick,
# so a worker then takes about ten times the page faults of the same rollout in one process and about
# 1.6 times its CPU time (scripts/bench_fitness.py, part 4). Workers keep glibc's own threshold, like
# any process. Their statistical profiler (a stack sample every 10 ms) serves the dashboard, which a
# local cluster here does not have. Every process of the cluster (the scheduler and the nannies in
# this one, the workers) also wakes its event loop every 20 ms to time it, samples its system load
# every 0.5 s, the scheduler looks for work to steal every 0.1 s and the nannies and workers measure
# each worker's memory as often: on a worker those wake-ups take the interpreter from the rollout
# 60 times a second, about 3 % of its CPU time, and they cost this process twice what its own work
# between batches does. Here they come once a second or more seldom (the workers 1 % over their
# rollouts' CPU), and nothing is stolen: a batch hands each worker one task and no more.
# Workers of a cluster given by its scheduler's address run as that cluster was started.
CLUSTER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                  "distributed.worker.profile.enabled": False,
                  "distributed.admin.tick.interval": "1s",
                  "distributed.admin.system-monitor.interval": "5s",
                  "distributed.worker.memory.monitor-interval": "1s",
                  "distributed.scheduler.work-stealing": False}


def start_local_cluster(jobs: int, *, processes: bool = True) -> LocalCluster:
    """A LocalCluster of `jobs` single-threaded workers on this machine (the evaluator's and the campaigns').

    Workers start with SIGINT ignored (they inherit it): a Ctrl-C reaches the
    calling process only, which stops its work and then the cluster, rather
    than killing workers under work that would wait for them to come back.
    The scheduler's HTTP routes listen on a free localhost port (not 8787,
    which another cluster may hold); no dashboard. The cluster runs as
    CLUSTER_CONFIG says.
    """
    from distributed import LocalCluster

    quiet = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if quiet else None
    try:
        where = {"host": "127.0.0.1"} if processes else {}
        with dask.config.set(CLUSTER_CONFIG):
            return LocalCluster(n_workers=jobs, threads_per_worker=1, processes=processes, dashboard_address=None,
                                silence_logs=logging.ERROR, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                **where)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


SAME_SHAPE_COST = 0.35   # a further tree of a shape in the chunk, against a tree of a new shape


def balanced_chunks(shapes: Sequence, parts: int) -> list[list[int]]:
    """Indices of the trees (given by their shapes) in at most `parts` chunks of about equal cost.

    See the module docstring; deterministic: the same shapes give the same chunks.
    """
    def cost(n: int) -> float:
        return 1.0 + SAME_SHAPE_COST * (n - 1)

    groups: dict = {}
    for i, shape in enumerate(shapes):
        groups.setdefault(shape, []).append(i)
    share = sum(cost(len(g)) for g in groups.values()) / max(parts, 1)
    pieces = []
    for members in groups.values():
        cuts = min(len(members), max(1, math.ceil(cost(len(members)) / share - 1e-9)))
        size = math.ceil(len(members) / cuts)
        pieces += [members[k:k + size] for k in range(0, len(members), size)]
    pieces.sort(key=lambda piece: (-cost(len(piece)), piece[0]))
    loads = [0.0] * parts
    chunks: list[list[int]] = [[] for _ in range(parts)]
    for piece in pieces:
        worker = loads.index(min(loads))
        chunks[worker] += piece
        loads[worker] += cost(len(piece))
    return [sorted(chunk) for chunk in chunks if chunk]


def shape_key(tree: BehaviorTree, catalogue: NodeCatalogue) -> str:
    """The tree's text without the literal port values of its custom leaves: what chunking groups by.

    It stands in for `rollout.tree_shape` (which needs the tree compiled):
    trees of one true shape have one key, and trees with one key but
    another shape (two literal values of a built-in node's port) are rare.
    The key only steers the balance of the chunks; a rollout groups its
    trees by their true shape.
    """
    def text(node: Node) -> str:
        head = node.id + (f"@{node.subtree}" if node.subtree else "")
        if node.ports:
            literal = not node.children and node.id in catalogue and not catalogue.get(node.id).builtin
            head += "[" + ",".join(k if literal and not v.startswith("{") else f"{k}={v}"
                                   for k, v in node.ports) + "]"
        if not node.children:
            return head
        return head + "(" + " ".join(text(c) for c in node.children) + ")"

    return ";".join(f"{tid}:{text(root)}" for tid, root in tree.trees) + f"|main={tree.main}"


def compute_on_worker(spec: EvaluatorSpec, trees: Sequence[BehaviorTree]) -> list[Fitness]:
    """The task a worker runs: `compute` with the worker's evaluator for `spec` (built on first use)."""
    evaluators = getattr(_worker, "evaluators", None)
    if evaluators is None:
        evaluators = _worker.evaluators = {}
    evaluator = evaluators.get(spec)
    if evaluator is None:
        evaluator = evaluators[spec] = spec.build()
    return evaluator.compute(list(trees)) if trees else []


def warm_up_worker(spec: EvaluatorSpec) -> None:
    """The first task of every worker: its evaluator for `spec`, and the coverage kernel loaded.

    The kernel of the coverage leaves (numba, cached on disk) takes about a
    second to import and load on first use; here it is paid while the
    caller sets up its search, not inside the first batch that meets it.
    """
    import numpy as np

    from bt_synth import coverage_allocation

    compute_on_worker(spec, [])
    coverage_allocation.allocate(np.ones((1, 2), dtype=bool), np.array([0.0, 1.0]), np.zeros(2), np.zeros((1, 1)),
                                 np.zeros((1, 1)), np.ones((1, 1), dtype=bool), cell_length=1.0)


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
        from distributed import Client

        from bt_synth.library import load_library
        from bt_synth.scenario import load_scenario

        spec = replace(spec, scenario=str(Path(spec.scenario).resolve()),
                       library=str(Path(spec.library).resolve()) if spec.library else None)
        scenario = load_scenario(Path(spec.scenario))
        library = load_library(Path(spec.library) if spec.library else scenario.require_mission().library)
        super().__init__(scenario, library=library, **spec.role_options(library), **spec.evaluator_options())
        self.spec = spec
        self._cluster = None
        self._owns_client = True
        if scheduler:
            self.client = Client(scheduler)
        else:
            if jobs is None:
                jobs = os.cpu_count() or 1
            if jobs < 1:
                raise ValueError(f"jobs must be at least 1, got {jobs}")
            self._cluster = start_local_cluster(jobs, processes=processes)
            self.client = Client(self._cluster)
        addresses = sorted(self.client.scheduler_info().get("workers", {}))
        self.workers = max(1, len(addresses))
        # Warm-up: every worker builds its evaluator now, all at once, while this process goes on
        # setting up its search; the first batch waits for it (and raises what it raised).
        self._warming = [self.client.submit(warm_up_worker, self.spec, workers=[address], pure=False)
                         for address in addresses]

    def with_runs(self, runs: int, seed: int) -> ParallelEvaluator:
        """`FitnessEvaluator.with_runs` on the same workers: the same client, a spec with the other runs.

        Each worker builds its evaluator for the new spec on first use.
        Closing it leaves the workers to this evaluator.
        """
        other = ParallelEvaluator.__new__(ParallelEvaluator)
        spec = replace(self.spec, runs=runs, seed=seed)
        FitnessEvaluator.__init__(other, self.scenario, library=self.library, **spec.role_options(self.library),
                                  **spec.evaluator_options())
        other.spec = spec
        other._cluster = None
        other._owns_client = False
        other.client = self.client
        other.workers = self.workers
        other._warming = self._warming
        return other

    def compute(self, trees: list[BehaviorTree]) -> list[Fitness]:
        """`FitnessEvaluator.compute` on the workers: every tree goes there, in balanced chunks.

        This process neither analyses nor compiles the trees (the workers
        do, and a statically unsafe tree costs them its analysis only), so
        nothing of that stands between two batches.
        """
        trees = list(trees)
        results: list[Fitness | None] = [None] * len(trees)
        if not trees:
            return []
        if self._warming:
            warming, self._warming = self._warming, []
            self.client.gather(warming)
        catalogue = self.library.catalogue
        chunks = balanced_chunks([shape_key(tree, catalogue) for tree in trees], self.workers)
        futures = [self.client.submit(compute_on_worker, self.spec, [trees[i] for i in chunk], pure=False)
                   for chunk in chunks]
        done: queue.Queue[int] = queue.Queue()
        for k, future in enumerate(futures):
            future.add_done_callback(lambda _future, k=k: done.put(k))
        # Wait here rather than inside the client's gather: a Ctrl-C then interrupts this wait, the batch
        # is cancelled on the workers and the client is left in order.
        try:
            for _ in futures:
                k = done.get()
                if futures[k].status != "finished":             # the worker's error, raised here
                    self.client.cancel([f for j, f in enumerate(futures) if j != k])
                    futures[k].result()
        except BaseException:
            self.client.cancel(futures)
            raise
        for chunk, part in zip(chunks, self.client.gather(futures), strict=True):
            for i, fitness in zip(chunk, part, strict=True):
                results[i] = fitness
                self.rollouts += 1 if fitness.simulated else 0
        return filled(results, "fitness values")

    def close(self) -> None:
        if not self._owns_client:
            return
        if self._cluster is None:
            self.client.close()
            return
        close_quietly(self.client, self._cluster)
        self._cluster = None

    def __enter__(self) -> ParallelEvaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def close_quietly(client: Any, cluster: Any) -> None:
    """Close a client and the local cluster it runs on without the workers' dying words.

    Closing races the workers' heartbeats: a heartbeat that meets the closed
    scheduler logs a traceback at ERROR in the worker's process, which a
    user would read after a finished search or a Ctrl-C. The work is over,
    so the cluster's processes go quiet first, then close.
    """
    with contextlib.suppress(Exception):
        client.run(_quiet_dask_logs)
    with _dask_logs_quiet():
        client.close()
        cluster.close()


def _quiet_dask_logs() -> None:
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


@contextlib.contextmanager
def _dask_logs_quiet():
    logger = logging.getLogger("distributed")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(level)


def make_evaluator(spec: EvaluatorSpec, *, jobs: int | None = None, scheduler: str | None = None) -> FitnessEvaluator:
    """In this process for one job and no scheduler, else a `ParallelEvaluator` (close it when done)."""
    if scheduler is None and jobs == 1:
        return spec.build()
    return ParallelEvaluator(spec, jobs=jobs, scheduler=scheduler)
