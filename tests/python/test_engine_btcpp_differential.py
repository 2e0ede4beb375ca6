"""The engine against real BehaviorTree.CPP v4 on random trees with scripted leaves.

Each random tree is ticked in BT.CPP (via behaviortreepy) once per script
set, and in the engine once, as a batch with one agent per script set, so
these tests check BT.CPP semantics and batch independence together. Per
tick they compare the root status, every node's status after the tick,
and per leaf the status it returned, its tick count and its halt count.
"""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth.engine import EngineError, compile_tree
from btcpp_reference import BtcppRunner, random_scripts, random_tree, run_engine, scripted_catalogue, scripted_registry

N_TICKS = 10
AGENTS_PER_TREE = 2
FIELDS = ("root", "status_after", "leaf_returned", "leaf_ticks", "leaf_halts")


@pytest.fixture(scope="module")
def btcpp():
    return BtcppRunner()


def _compare(btcpp: BtcppRunner, seed: int, n_trees: int, *, once: bool) -> int:
    rng = np.random.default_rng(seed)
    registry, _ = scripted_registry([{}])
    compared = 0
    for number in range(n_trees):
        tree = random_tree(rng)
        compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
        scripts = [random_scripts(rng, compiled) for _ in range(AGENTS_PER_TREE)]
        try:
            engine_traces = run_engine(tree, scripts, N_TICKS, once=once)
        except EngineError as exc:
            # Only tick_once can loop forever (Repeat/Retry -1 around a child that
            # completes at once); BT.CPP would hang on the same tree.
            assert once and "without settling" in str(exc), exc
            continue
        for agent in range(AGENTS_PER_TREE):
            reference = btcpp.run(compiled, scripts[agent], N_TICKS, once=once)
            mine = engine_traces[agent]
            for name in FIELDS:
                assert getattr(mine, name) == getattr(reference, name), (
                    f"seed {seed}, tree {number}, agent {agent}: '{name}' differs\n"
                    f"tree: {tree.canonical()}\nscripts: {scripts[agent]}\n"
                    f"engine: {getattr(mine, name)}\nBT.CPP: {getattr(reference, name)}")
            compared += 1
    return compared


def test_thousand_random_trees_tick_exactly_once_match_behaviortree_cpp(btcpp):
    compared = _compare(btcpp, seed=20240791, n_trees=1000, once=False)
    assert compared == 1000 * AGENTS_PER_TREE


def test_random_trees_tick_once_with_wake_up_reticks_match_behaviortree_cpp(btcpp):
    compared = _compare(btcpp, seed=791, n_trees=300, once=True)
    assert compared >= 250 * AGENTS_PER_TREE
