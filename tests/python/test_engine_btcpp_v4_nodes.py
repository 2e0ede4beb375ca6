"""The rest of BehaviorTree.CPP v4's node set against real BT.CPP, tick by tick, on random trees.

Random trees mix the classic controls with IfThenElse, WhileDoElse,
Switch2..Switch6, ParallelAll, RunOnce, Precondition, Script,
ScriptCondition, AlwaysSuccess and AlwaysFailure, and put pre/post-condition attributes (`_skipIf`,
`_while`, `_onHalted`, ...) on any node; scripts read and write the
blackboard variables `a`, `b` and `m`. Per tick the root status, every node's status, each leaf's
returned status, tick and halt counts, and the variables' values must be
the same in the engine (one batch, one agent per script set) and in BT.CPP.
Where BT.CPP throws (a SKIPPED condition of IfThenElse, say), the engine
must raise at the same tick.
"""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth.engine import EngineError, compile_tree
from bt_synth.nodes import CONDITION_ATTRIBUTES
from btcpp_reference import (
    VARIABLES,
    BtcppRunner,
    random_scripts,
    random_tree,
    run_engine,
    scripted_catalogue,
    scripted_registry,
)

N_TICKS = 10
AGENTS_PER_TREE = 2
FIELDS = ("root", "status_after", "leaf_returned", "leaf_ticks", "leaf_halts", "variables")


@pytest.fixture(scope="module")
def btcpp():
    return BtcppRunner()


def _engine_trace(tree, scripts, once):
    try:
        return run_engine(tree, [scripts], N_TICKS, once=once, variables=VARIABLES)[0], None
    except EngineError as exc:
        # Find the tick that raised: run again one tick fewer at a time.
        for ticks in range(N_TICKS - 1, -1, -1):
            try:
                trace = run_engine(tree, [scripts], ticks, once=once,
                                   variables=VARIABLES)[0]
            except EngineError:
                continue
            trace.error_at = ticks
            return trace, exc
        raise AssertionError("unreachable") from exc


def _compare(btcpp, seed: int, n_trees: int, *, once: bool) -> dict:
    rng = np.random.default_rng(seed)
    registry, _ = scripted_registry([{}])
    counts = {"agents": 0, "errors": 0, "kinds": {}}
    for number in range(n_trees):
        tree = random_tree(rng, v4=True)
        compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
        for node in compiled.nodes:
            counts["kinds"][node.id] = counts["kinds"].get(node.id, 0) + 1
            for name, _ in node.conditions:
                counts["kinds"][name] = counts["kinds"].get(name, 0) + 1
        scripts = [random_scripts(rng, compiled) for _ in range(AGENTS_PER_TREE)]
        try:
            batch = run_engine(tree, scripts, N_TICKS, once=once, variables=VARIABLES)
        except EngineError:
            batch = None
        for agent in range(AGENTS_PER_TREE):
            mine, error = (batch[agent], None) if batch is not None else \
                _engine_trace(tree, scripts[agent], once)
            if once and error is not None and "without settling" in str(error):
                continue   # BT.CPP would loop forever on the same tree
            reference = btcpp.run(compiled, scripts[agent], N_TICKS, once=once,
                                  variables=VARIABLES)
            where = (f"seed {seed}, tree {number}, agent {agent}\ntree: {tree.canonical()}\n"
                     f"scripts: {scripts[agent]}")
            assert mine.error_at == reference.error_at, (
                f"{where}\nengine raised at {mine.error_at} ({error}), BT.CPP at "
                f"{reference.error_at}")
            counts["errors"] += reference.error_at is not None
            for name in FIELDS:
                assert getattr(mine, name) == getattr(reference, name), (
                    f"{where}\n'{name}' differs\nengine: {getattr(mine, name)}\n"
                    f"BT.CPP: {getattr(reference, name)}")
            counts["agents"] += 1
    return counts


V4_KINDS = ("IfThenElse", "WhileDoElse", "Switch2", "Switch3", "Switch4", "Switch5", "Switch6",
            "ParallelAll", "RunOnce",
            "Precondition", "Script", "ScriptCondition", "AlwaysSuccess", "AlwaysFailure",
            *CONDITION_ATTRIBUTES)


def test_random_trees_with_the_v4_node_set_match_behaviortree_cpp_tick_exactly_once(btcpp):
    counts = _compare(btcpp, seed=4802, n_trees=600, once=False)
    assert counts["agents"] == 600 * AGENTS_PER_TREE
    for kind in V4_KINDS:
        assert counts["kinds"].get(kind, 0) >= 30, (kind, counts["kinds"])


def test_random_trees_with_the_v4_node_set_match_behaviortree_cpp_tick_once(btcpp):
    counts = _compare(btcpp, seed=4803, n_trees=200, once=True)
    assert counts["agents"] >= 180 * AGENTS_PER_TREE
