"""Fitness on Dask workers: the same numbers and the same designed tree whatever the number of workers."""

from __future__ import annotations

import math

from bt_synth import paths
from bt_synth.fitness import FitnessEvaluator
from bt_synth.groot import read_tree_file
from bt_synth.parallel import EvaluatorSpec, ParallelEvaluator, make_evaluator
from bt_synth.scenario import load_scenario
from bt_synth.search.synth import synth_scenario
from bt_synth.tree import BehaviorTree

SCENARIO = paths.SCENARIOS_DIR / "adversarial.yaml"


def variants(tree: BehaviorTree, count: int) -> list[BehaviorTree]:
    def speed(node, value):
        if "speed" in node.port_map and not node.port("speed").startswith("{"):
            node = node.with_ports({**node.port_map, "speed": value})
        return node.with_children(tuple(speed(c, value) for c in node.children)) if node.children else node
    return [BehaviorTree(main=tree.main, trees=tuple((tid, speed(root, f"{2.0 - 0.1 * k:.1f}"))
                                                     for tid, root in tree.trees)) for k in range(count)]


def test_workers_give_what_the_evaluator_gives_in_process_in_order_with_the_same_counts():
    spec = EvaluatorSpec(scenario=str(SCENARIO), runs=2, seed=4, time_budget=40.0)
    local = spec.build()
    manual = read_tree_file(local.mission.manual_tree, local.library.catalogue)
    trees = variants(manual, 5) + [manual, variants(manual, 2)[1]]
    expected = local.evaluate_many(trees)
    with ParallelEvaluator(spec, jobs=2, processes=False) as pooled:
        assert pooled.workers == 2
        got = pooled.evaluate_many(trees)
        assert pooled.stats() == local.stats()
        assert pooled.manual().f == local.manual().f
    for a, b in zip(expected, got):
        assert (a.f, a.T_r, a.unsafe_runs, a.metrics) == (b.f, b.T_r, b.unsafe_runs, b.metrics)
        assert a.M_r == b.M_r or (math.isnan(a.M_r) and math.isnan(b.M_r))


def test_one_job_evaluates_in_this_process():
    spec = EvaluatorSpec(scenario=str(SCENARIO), runs=1)
    evaluator = make_evaluator(spec, jobs=1)
    assert type(evaluator) is FitnessEvaluator and evaluator.runs == 1
    assert evaluator.scenario.name == load_scenario(SCENARIO).name


def test_the_same_seed_designs_the_same_tree_with_one_worker_process_or_two(tmp_path):
    reports = []
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}.xml"
        reports.append((out, synth_scenario("coop_search", output=out, algorithm="random", budget=8, seed=3,
                                            runs=2, horizon=30.0, jobs=jobs)))
    (one, a), (two, b) = reports
    assert one.read_bytes() == two.read_bytes()
    assert [(p.evaluations, p.best_f, p.f) for p in a.result.record] == \
        [(p.evaluations, p.best_f, p.f) for p in b.result.record]


def test_the_command_line_passes_jobs_to_the_workers(tmp_path, capsys, monkeypatch):
    import bt_synth.parallel as parallel
    from bt_synth.cli import main

    made = []
    real = parallel.make_evaluator
    monkeypatch.setattr(parallel, "make_evaluator",
                        lambda spec, jobs=None, scheduler=None: made.append((jobs, scheduler)) or real(
                            spec, jobs=jobs, scheduler=scheduler))
    outputs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"cli{jobs}.xml"
        assert main(["synth", "--scenario", "coop_search", "--runs", "1", "--horizon", "20", "--budget", "3",
                     "--algorithm", "random", "--jobs", jobs, "-o", str(out)]) == 0
        outputs.append(out.read_bytes())
    capsys.readouterr()
    assert made == [(1, None), (2, None)]
    assert outputs[0] == outputs[1]


def test_a_batch_is_dealt_out_by_shape_so_every_worker_gets_about_the_same_simulation_cost():
    from bt_synth.parallel import SAME_SHAPE_COST, balanced_chunks

    def cost(chunk, shapes):
        kinds = [shapes[i] for i in chunk]
        return sum(1.0 + SAME_SHAPE_COST * (kinds.count(k) - 1) for k in set(kinds))

    distinct = list("abcdefgh")
    assert [len(c) for c in balanced_chunks(distinct, 2)] == [4, 4]
    swarm = ["a"] * 6 + ["b", "c"]              # one shape worth more than a worker's share is cut
    chunks = balanced_chunks(swarm, 2)
    assert sorted(i for c in chunks for i in c) == list(range(8))
    assert abs(cost(chunks[0], swarm) - cost(chunks[1], swarm)) < 0.5
    assert balanced_chunks(swarm, 2) == chunks   # deterministic
    assert balanced_chunks(["a"], 2) == [[0]] and balanced_chunks(distinct, 1) == [list(range(8))]


def test_a_batch_goes_out_in_one_chunk_per_worker_however_many_shapes_it_holds():
    from bt_synth.parallel import balanced_chunks

    for shapes in (list("abcdefgh"), list("abcdefghijkl"), list("abcdefghijklmnop"), [chr(65 + k) for k in range(48)]):
        chunks = balanced_chunks(shapes, 2)
        assert len(chunks) == 2 and sorted(i for c in chunks for i in c) == list(range(len(shapes)))
        assert abs(len(chunks[0]) - len(chunks[1])) <= 1
    assert [len(c) for c in balanced_chunks(["a"] * 16, 2)] == [8, 8]       # one shape: one chunk a worker


def test_a_worker_error_reaches_the_caller_and_the_workers_stay_usable(monkeypatch):
    import bt_synth.parallel as parallel

    spec = EvaluatorSpec(scenario=str(SCENARIO), runs=1, seed=1, time_budget=10.0)
    local = spec.build()
    manual = read_tree_file(local.mission.manual_tree, local.library.catalogue)
    trees = variants(manual, 3)
    with ParallelEvaluator(spec, jobs=2, processes=False) as pooled:
        real = parallel.compute_on_worker

        def failing(spec, batch):
            raise RuntimeError("a worker failed")

        monkeypatch.setattr(parallel, "compute_on_worker", failing)
        try:
            pooled.compute(trees)
        except RuntimeError as err:
            assert "a worker failed" in str(err)
        else:
            raise AssertionError("the worker's error did not reach the caller")
        monkeypatch.setattr(parallel, "compute_on_worker", real)
        assert [f.f for f in pooled.compute(trees)] == [f.f for f in local.compute(trees)]


def test_the_chunks_shape_key_groups_trees_as_the_compiled_shape_does():
    from bt_synth.engine import compile_tree
    from bt_synth.parallel import shape_key
    from bt_synth.rollout import tree_shape
    from bt_synth.search import synthesize
    from bt_synth.search.budget import Evaluation

    spec = EvaluatorSpec(scenario=str(paths.SCENARIOS_DIR / "coop_search.yaml"), runs=1)
    evaluator = spec.build()
    catalogue = evaluator.library.catalogue
    designs: list[BehaviorTree] = []

    class Collect:
        def evaluate(self, tree):
            designs.append(tree)
            return Evaluation(f=0.0, reward=0.0, safe=True)

    synthesize(evaluator.library, Collect(), algorithm="random", budget=12, seed=5)
    manual = read_tree_file(evaluator.mission.manual_tree, catalogue)
    trees = designs + variants(manual, 3) + [d for t in designs[:4] for d in variants(t, 2)]
    keys = [shape_key(t, catalogue) for t in trees]
    shapes = [tree_shape(compile_tree(t, catalogue=catalogue, leaves=evaluator.registry)) for t in trees]
    pairs = set(zip(keys, shapes))
    assert len(pairs) == len(set(keys)) == len(set(shapes))        # one key per shape, one shape per key
    assert len(set(keys)) < len(trees)                              # port variants share their shape


def test_validation_runs_go_to_the_same_workers_and_score_as_in_process():
    from bt_synth.search.objective import ScenarioObjective

    spec = EvaluatorSpec(scenario=str(SCENARIO), runs=1, seed=2, time_budget=30.0)
    local = ScenarioObjective(spec.build())
    manual = read_tree_file(local.evaluator.mission.manual_tree, local.evaluator.library.catalogue)
    trees = variants(manual, 3)
    expected = local.validate_many(trees, 2)
    with ParallelEvaluator(spec, jobs=2, processes=False) as pooled:
        objective = ScenarioObjective(pooled)
        got = objective.validate_many(trees, 2)
        validator = objective._validators[2]
        assert isinstance(validator, ParallelEvaluator) and validator.client is pooled.client
        assert (validator.runs, validator.seed) == (2, local._validators[2].seed)
        assert validator.rollouts == 4                 # the three trees and the manual tree (the income)
        assert validator.manual().f == local._validators[2].manual().f
        validator.close()                             # the workers stay with the search's evaluator
        assert pooled.evaluate(trees[0]).f == local.evaluator.evaluate(trees[0]).f
    assert [(e.f, e.reward, e.income) for e in got] == [(e.f, e.reward, e.income) for e in expected]


def test_local_worker_processes_keep_the_system_allocator_threshold_and_no_profiler(monkeypatch):
    """Dask would start workers with MALLOC_TRIM_THRESHOLD_=65536 (about 1.6 x the CPU time per rollout
    in page faults) and a stack sampler every 10 ms; ours run with neither."""
    import os

    import dask

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    spec = EvaluatorSpec(scenario=str(SCENARIO), runs=1, time_budget=5.0)
    with ParallelEvaluator(spec, jobs=1) as pooled:
        assert list(pooled.client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_").values()) == [None]
        assert list(pooled.client.run(lambda: dask.config.get("distributed.worker.profile.enabled")).values()) \
            == [False]


def test_the_local_clusters_processes_wake_their_event_loops_seldom_and_steal_no_work():
    """Every 20 ms, 100 ms and 500 ms by Dask's defaults (about 3 % of a worker's CPU over its rollouts);
    once a second or less here, in the workers and in the scheduler and nannies of this process."""
    import dask

    def wake_ups():
        return (dask.config.get("distributed.admin.tick.interval"),
                dask.config.get("distributed.admin.system-monitor.interval"),
                dask.config.get("distributed.worker.memory.monitor-interval"))

    spec = EvaluatorSpec(scenario=str(SCENARIO), runs=1, time_budget=5.0)
    with ParallelEvaluator(spec, jobs=1) as pooled:
        assert list(pooled.client.run(wake_ups).values()) == [("1s", "5s", "1s")]
        scheduler = pooled._cluster.scheduler
        assert "stealing" not in scheduler.extensions
        assert scheduler.periodic_callbacks["tick"].callback_time == 1000
