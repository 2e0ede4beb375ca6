"""Batched ticking: a batch of N agents behaves as N independent single-agent trees."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth.engine import FAILURE, IDLE, RUNNING, SUCCESS, EngineError, LeafRegistry, compile_tree
from bt_synth.nodes import NodeCatalogue, NodeSpec
from bt_synth.tree import Node
from btcpp_reference import random_scripts, random_tree, run_engine, scripted_catalogue, scripted_registry

FIELDS = ("root", "status_after", "leaf_returned", "leaf_ticks", "leaf_halts")


def test_each_agent_of_a_batch_gets_the_trace_it_gets_when_ticked_alone():
    rng = np.random.default_rng(7)
    registry, _ = scripted_registry([{}])
    for _ in range(60):
        tree = random_tree(rng)
        compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
        scripts = [random_scripts(rng, compiled) for _ in range(5)]
        for once in (False, True):
            try:
                batch = run_engine(tree, scripts, 8, once=once)
            except Exception as exc:  # only tick_once can fail to settle
                assert once and "without settling" in str(exc)
                continue
            for agent, script in enumerate(scripts):
                alone = run_engine(tree, [script], 8, once=once)[0]
                for name in FIELDS:
                    assert getattr(batch[agent], name) == getattr(alone, name), (name, agent)


def test_a_batch_wider_than_a_machine_word_keeps_agents_apart():
    rng = np.random.default_rng(11)
    registry, _ = scripted_registry([{}])
    tree = random_tree(rng, max_depth=4)
    while compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry).size < 10:
        tree = random_tree(rng, max_depth=4)
    compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
    scripts = [random_scripts(rng, compiled) for _ in range(130)]
    batch = run_engine(tree, scripts, 6)
    for agent in (0, 63, 64, 65, 129):
        alone = run_engine(tree, [scripts[agent]], 6)[0]
        for name in FIELDS:
            assert getattr(batch[agent], name) == getattr(alone, name), (name, agent)


def _counting_tree(n_agents: int):
    calls = []
    registry = LeafRegistry()
    registry.register("Step", tick=lambda agents, ctx, ports: (calls.append(agents.copy()),
                                                               RUNNING)[1])
    catalogue = NodeCatalogue([NodeSpec(id="Step", category="action")])
    tree = Node.make("Sequence", Node.make("Step"))
    compiled = compile_tree(tree, catalogue=catalogue, leaves=registry)
    return compiled.instantiate(n_agents, count_ticks=True), calls


def test_ticking_a_subset_of_agents_leaves_the_others_untouched():
    instance, calls = _counting_tree(4)
    result = instance.tick_exactly_once(time=0.0, agents=np.array([True, False, True, False]))
    assert calls[-1].tolist() == [True, False, True, False]
    assert result.root_status.tolist() == [RUNNING, IDLE, RUNNING, IDLE]
    assert instance.status().tolist() == [[RUNNING, IDLE, RUNNING, IDLE]] * 2
    instance.tick_exactly_once(time=1.0, agents=np.array([False, True, False, False]))
    assert instance.status().tolist() == [[RUNNING, RUNNING, RUNNING, IDLE]] * 2
    assert instance.node_tick_counts().tolist() == [[1, 1, 1, 0], [1, 1, 1, 0]]


def test_halting_some_agents_halts_only_those():
    halted = []
    registry = LeafRegistry()
    registry.register("Step", tick=lambda agents, ctx, ports: RUNNING,
                      halt=lambda agents, ctx, ports: halted.append(agents.copy()))
    catalogue = NodeCatalogue([NodeSpec(id="Step", category="action")])
    instance = compile_tree(Node.make("Inverter", Node.make("Step")), catalogue=catalogue,
                            leaves=registry).instantiate(3)
    instance.tick_exactly_once(time=0.0)
    instance.halt(agents=np.array([False, True, False]))
    assert [h.tolist() for h in halted] == [[False, True, False]]
    assert instance.status().tolist() == [[RUNNING, IDLE, RUNNING]] * 2


def test_cumulative_tick_counts_are_the_sum_of_the_per_tick_counts():
    rng = np.random.default_rng(3)
    registry, _ = scripted_registry([{}])
    tree = random_tree(rng)
    compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
    scripts = [random_scripts(rng, compiled) for _ in range(3)]
    registry, _ = scripted_registry(scripts)
    instance = compile_tree(tree, catalogue=scripted_catalogue(),
                            leaves=registry).instantiate(3, count_ticks=True)
    total = np.zeros((compiled.size, 3), dtype=np.int64)
    node_ticks = 0
    for k in range(12):
        result = instance.tick_exactly_once(time=float(k))
        total += result.node_ticks
        node_ticks += result.total_node_ticks
    assert np.array_equal(instance.node_tick_counts(), total)
    assert int(total.sum()) == node_ticks


def test_running_tick_counts_are_only_kept_when_asked_for():
    instance, _ = _counting_tree(2)
    uncounted = instance.compiled.instantiate(2)
    uncounted.tick_exactly_once(time=0.0)
    with pytest.raises(EngineError, match="count_ticks=True"):
        uncounted.node_tick_counts()


def test_root_status_reports_success_failure_and_running_per_agent():
    registry = LeafRegistry()
    registry.register("Pick", tick=lambda agents, ctx, ports: ctx.observations)
    catalogue = NodeCatalogue([NodeSpec(id="Pick", category="action")])
    instance = compile_tree(Node.make("Pick"), catalogue=catalogue,
                            leaves=registry).instantiate(3)
    result = instance.tick_exactly_once(
        time=0.0, observations=np.array([SUCCESS, FAILURE, RUNNING], dtype=np.uint8))
    assert result.root_status.tolist() == [SUCCESS, FAILURE, RUNNING]
    # The root is reset to IDLE where it completed, as Tree::tickRoot does.
    assert result.status.tolist() == [[IDLE, IDLE, RUNNING]]
    assert result.returned.tolist() == [[SUCCESS, FAILURE, RUNNING]]
