"""Population-batched evaluation: many trees in one batch world give what each gives alone, bit for bit.

`FitnessEvaluator.evaluate_many` simulates the distinct uncached trees of
a batch together (K trees x S runs worlds, trees of one shape as one
instance with per-agent port values). Everything it reports must be what
`evaluate` gives tree by tree: f, the components, every per-run metric and
the counters. The trees mix shapes, port values (numbers and strings),
duplicates, a cached tree and unsafe ones; hunting runs end early at an
interception, so one tree's rollout ends while others go on.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.engine import compile_tree
from bt_synth.fitness import FitnessEvaluator
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.leaves import default_registry
from bt_synth.library import load_library
from bt_synth.rollout import Rollout, load_team_trees
from bt_synth.scenario import load_scenario
from bt_synth.search.objective import ScenarioObjective
from bt_synth.tree import BehaviorTree

CATALOGUE = load_library(paths.DEFAULT_LIBRARY).catalogue
BUDGETS = {"coop_search": 60.0, "adversarial": 60.0, "hunting": 200.0}


def body_tree(body: str) -> BehaviorTree:
    return read_tree_text(f'<root BTCPP_format="4"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>',
                          CATALOGUE)


def with_ports(tree: BehaviorTree, change) -> BehaviorTree:
    """The tree with every node's ports passed through `change(node_id, ports) -> ports`."""
    def rewrite(node):
        node = node.with_ports(change(node.id, node.port_map)) if node.ports else node
        return node.with_children(tuple(rewrite(c) for c in node.children)) if node.children else node
    return BehaviorTree(main=tree.main, trees=tuple((tid, rewrite(root)) for tid, root in tree.trees))


def slower(factor: float):
    def change(node_id, ports):
        if "speed" in ports and not ports["speed"].startswith("{"):
            ports["speed"] = f"{float(ports['speed']) * factor:.3f}"
        return ports
    return change


def pn_guidance(node_id, ports):
    if node_id == "Pursue":
        ports["guidance"] = "pn"
        ports["nav_gain"] = "3.0"
    return ports


def population(scenario) -> list[BehaviorTree]:
    manual = read_tree_file(scenario.require_mission().manual_tree, CATALOGUE)
    z_search = read_tree_file(paths.TREES_DIR / "z_search.xml", CATALOGUE)
    unguarded = body_tree('<GoTo x="600.0" y="300.0" speed="2.0"/>')              # statically unsafe
    rammer = body_tree('<ReactiveSequence><InSafeDomain boundary_margin="5.0" clearance="5.0"/>'
                       '<GoTo x="400.0" y="330.0" speed="2.5" acceptance_radius="2.0"/></ReactiveSequence>')
    return [manual, with_ports(manual, slower(0.8)), z_search, unguarded, with_ports(manual, slower(0.6)),
            manual, with_ports(manual, pn_guidance), rammer, with_ports(z_search, slower(0.9)), z_search]


def same_fitness(a, b) -> bool:
    def equal(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
    fields = ("M_r", "T_r", "S_r", "f", "statically_safe", "unsafe_runs", "unguarded", "simulated")
    return all(equal(getattr(a, n), getattr(b, n)) for n in fields) and a.metrics == b.metrics


@pytest.mark.parametrize("name", sorted(BUDGETS))
@pytest.mark.parametrize("seed", [0, 5])
def test_evaluate_many_equals_evaluating_each_tree_alone_bit_for_bit(name, seed):
    scenario = load_scenario(paths.SCENARIOS_DIR / f"{name}.yaml")
    trees = population(scenario)
    for simulate_unsafe in (False, True):
        def evaluator(simulate_unsafe=simulate_unsafe):
            return FitnessEvaluator(scenario, runs=2, seed=seed, time_budget=BUDGETS[name],
                                    simulate_unsafe=simulate_unsafe)
        alone, together = evaluator(), evaluator()
        cached_first = trees[2]
        alone.evaluate(cached_first)
        together.evaluate(cached_first)
        expected = [alone.evaluate(t) for t in trees]
        got = together.evaluate_many(trees)
        for k, (a, b) in enumerate(zip(expected, got)):
            assert same_fitness(a, b), f"{name} seed {seed} tree {k}: {a} != {b}"
        assert together.stats() == alone.stats()
        assert got[0] is got[5] and got[2] is got[9]
    if name == "hunting":    # some runs ended early at an interception while the others went on
        caught = [f.metrics.get("intercept_time") for f in expected if f.simulated]
        assert any(c is not None for c in caught) and any(c is None for c in caught)


def test_a_population_rollout_returns_per_tree_results_in_order_with_each_trees_own_length():
    scenario = load_scenario(paths.SCENARIOS_DIR / "hunting.yaml")
    trees = population(scenario)
    simulated = [trees[i] for i in (0, 2, 4, 6)]
    registry = default_registry()
    team = scenario.require_mission().team
    others = {t: compile_tree(x, catalogue=CATALOGUE, leaves=registry)
              for t, x in load_team_trees(scenario, trees[0], CATALOGUE).items() if t != team}
    alone = []
    for t in simulated:
        compiled = {**others, team: compile_tree(t, catalogue=CATALOGUE, leaves=registry)}
        alone.append(Rollout(scenario, {k: c.tree for k, c in compiled.items()}, CATALOGUE, runs=2, seed=0,
                             time_budget=200.0, registry=registry, compiled=compiled).run())
    compiled = {**others, team: [compile_tree(t, catalogue=CATALOGUE, leaves=registry) for t in simulated]}
    together = Rollout(scenario, {k: (c.tree if not isinstance(c, list) else [x.tree for x in c])
                                  for k, c in compiled.items()}, CATALOGUE, runs=2, seed=0, time_budget=200.0,
                       registry=registry, compiled=compiled).run_population()
    assert [r.ticks for r in together] == [r.ticks for r in alone]
    assert len({r.ticks for r in alone}) > 1          # the trees' rollouts end at different ticks
    for a, b in zip(alone, together):
        assert a.seeds == b.seeds and a.vehicle_steps == b.vehicle_steps
        for field, values in a.metrics.__dict__.items():
            np.testing.assert_array_equal(values, getattr(b.metrics, field), err_msg=field)


def test_the_objective_evaluates_a_batch_as_it_evaluates_tree_by_tree():
    scenario = load_scenario(paths.SCENARIOS_DIR / "coop_search.yaml")
    trees = population(scenario)[:4]
    one = ScenarioObjective(FitnessEvaluator(scenario, runs=1, seed=2, time_budget=40.0))
    many = ScenarioObjective(FitnessEvaluator(scenario, runs=1, seed=2, time_budget=40.0))
    assert [one.evaluate(t) for t in trees] == many.evaluate_many(trees)


def test_the_yardstick_rides_with_the_first_batch_and_counts_as_if_it_had_come_first():
    scenario = load_scenario(paths.SCENARIOS_DIR / "coop_search.yaml")
    manual = read_tree_file(scenario.require_mission().manual_tree, CATALOGUE)
    trees = population(scenario)[:3] + [manual]
    distinct = len({t.canonical() for t in trees})
    first = FitnessEvaluator(scenario, runs=1, seed=2, time_budget=40.0)
    expected_manual = first.manual()
    expected = first.evaluate_many(trees)
    riding = FitnessEvaluator(scenario, runs=1, seed=2, time_budget=40.0)
    batches = []
    compute = riding.compute
    riding.compute = lambda batch: (batches.append(len(batch)) if batch else None) or compute(batch)
    objective = ScenarioObjective(riding)
    assert batches == []                                  # nothing is simulated before the search asks
    got = objective.evaluate_many(trees)
    assert batches == [distinct]                          # the new trees and the yardstick, in one batch
    assert objective.manual == expected_manual and not objective.income_note
    assert [e.f for e in got] == [f.f for f in expected]
    assert riding.stats() == first.stats()                # the manual tree in the batch: a cache hit
    objective.evaluate_many(trees[:1])
    assert batches == [distinct]


def test_per_agent_port_values_must_name_literal_ports_and_fit_the_batch():
    from bt_synth.engine import EngineError
    compiled = compile_tree(body_tree('<Hold/>'), catalogue=CATALOGUE, leaves=default_registry())
    with pytest.raises(EngineError, match="not literals"):
        compiled.instantiate(4, port_values={0: {"speed": np.zeros(4)}})
    goto = compile_tree(body_tree('<GoTo x="1.0" y="2.0"/>'), catalogue=CATALOGUE, leaves=default_registry())
    with pytest.raises(EngineError, match="shape"):
        goto.instantiate(4, port_values={0: {"x": np.zeros(3)}})


def test_partition_searches_of_several_shapes_in_one_batch_give_what_each_gives_alone():
    """PartitionSearch nodes of different trees share what they derive from the observation each tick
    (the cells near held obstacles and threats, the cells swept): each tree's numbers are still its own."""
    scenario = load_scenario(paths.SCENARIOS_DIR / "coop_search.yaml")
    partition = read_tree_file(paths.TREES_DIR / "coop_search_random_manual.xml", CATALOGUE)

    def replan(period):
        def change(node_id, ports):
            if node_id == "PartitionSearch":
                ports["replan_period"] = period
            return ports
        return change

    bare = body_tree('<ReactiveSequence><InSafeDomain boundary_margin="10.0" clearance="10.0"/>'
                     '<PartitionSearch speed="1.8" replan_period="20.0" strip_bias="1.5"/></ReactiveSequence>')
    trees = [partition, with_ports(partition, replan("12.0")), bare, with_ports(partition, slower(0.8)),
             read_tree_file(scenario.require_mission().manual_tree, CATALOGUE)]

    def evaluator():
        return FitnessEvaluator(scenario, runs=2, seed=3, time_budget=150.0)

    alone = evaluator()
    expected = [alone.evaluate(t) for t in trees]
    got = evaluator().evaluate_many(trees)
    for k, (a, b) in enumerate(zip(expected, got)):
        assert same_fitness(a, b), f"tree {k}: {a} != {b}"
