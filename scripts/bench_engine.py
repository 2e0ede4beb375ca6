#!/usr/bin/env python3
"""Benchmark of the batched behavior-tree engine (prints figures, asserts nothing).

Two figures, the ones the engine is designed for:

1. Microseconds per tick of a 100-node tree for one agent (the executive's
   case). The tree is a ReactiveFallback of 11 branches, each a
   ReactiveSequence of 7 conditions and an action; every branch's action
   fails except the last one's, which runs, so every one of the 100 nodes is
   ticked every tick.
   Measured with constant-status leaves (the engine's own cost) and with
   vectorised numpy leaves (what a mission model costs on top). If py_trees
   can be imported (it is not a project dependency), the same tree is
   ticked with py_trees' built-in Success/Failure/Running behaviours as a
   baseline.
2. Node ticks per second for a 31-node reactive tree over 1024 agents (the
   rollout case): a ReactiveFallback of 6 ReactiveSequences of 3 conditions
   and an action, with vectorised leaves on random per-agent observations,
   so agents take different paths through the tree.

Usage: bench_engine.py [--seed S] [--ticks N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catkin_ws/src/bt_synth_py/src"))

from bt_synth.engine import FAILURE, RUNNING, SUCCESS, LeafRegistry, compile_tree  # noqa: E402
from bt_synth.nodes import NodeCatalogue, NodeSpec, PortSpec  # noqa: E402
from bt_synth.tree import Node  # noqa: E402

CATALOGUE = NodeCatalogue([
    NodeSpec(id="Above", category="condition",
             ports=(PortSpec("slot", "int", None), PortSpec("level", "double", "0.5"))),
    NodeSpec(id="Track", category="action",
             ports=(PortSpec("slot", "int", None), PortSpec("low", "double", "0.2"),
                    PortSpec("high", "double", "0.8"))),
    NodeSpec(id="Yes", category="condition"),
    NodeSpec(id="Fail", category="action"),
    NodeSpec(id="Busy", category="action"),
])


def hundred_node_tree(*, vectorised: bool) -> Node:
    branches = []
    slot = 0
    for b in range(11):
        last = b == 10
        kids = []
        for _ in range(7):
            kids.append(Node.make("Above", ports={"slot": slot, "level": -1.0}) if vectorised
                        else Node.make("Yes"))
            slot += 1
        if vectorised:
            # Observations are in [0, 1): the last action always runs, the others fail.
            kids.append(Node.make("Track", ports={"slot": slot, "low": -1.0 if last else 2.0,
                                                  "high": 2.0}))
            slot += 1
        else:
            kids.append(Node.make("Busy" if last else "Fail"))
        branches.append(Node.make("ReactiveSequence", *kids))
    return Node.make("ReactiveFallback", *branches)


def reactive_tree() -> Node:
    branches = []
    slot = 0
    for _ in range(6):
        kids = []
        for _ in range(3):
            kids.append(Node.make("Above", ports={"slot": slot, "level": 0.15}))
            slot += 1
        kids.append(Node.make("Track", ports={"slot": slot, "low": 0.1, "high": 0.8}))
        slot += 1
        branches.append(Node.make("ReactiveSequence", *kids))
    return Node.make("ReactiveFallback", *branches)


def registry() -> LeafRegistry:
    leaves = LeafRegistry()
    # Vectorised leaves: a condition is "observation above level"; an action
    # fails below `low`, succeeds above `high` and runs in between.
    leaves.register("Above", tick=lambda agents, ctx, ports:
                    ctx.observations[ports["slot"]] > ports["level"])

    def track(agents, ctx, ports):
        value = ctx.observations[ports["slot"]]
        out = np.full(value.shape, RUNNING, dtype=np.uint8)
        out[value < ports["low"]] = FAILURE
        out[value > ports["high"]] = SUCCESS
        return out

    leaves.register("Track", tick=track)
    leaves.register("Yes", tick=lambda agents, ctx, ports: SUCCESS)
    leaves.register("Fail", tick=lambda agents, ctx, ports: FAILURE)
    leaves.register("Busy", tick=lambda agents, ctx, ports: RUNNING)
    return leaves


def time_ticks(instance, observations, n_ticks: int, repeats: int = 5) -> tuple[float, int]:
    """Best-of-`repeats` mean seconds per tick, and node ticks per tick."""
    per_tick = []
    node_ticks = 0
    for _ in range(repeats):
        start = time.perf_counter()
        for k in range(n_ticks):
            instance.tick_exactly_once(time=k * 0.1, observations=observations[k % len(observations)])
        per_tick.append((time.perf_counter() - start) / n_ticks)
    result = instance.tick_exactly_once(time=0.0, observations=observations[0])
    node_ticks = result.total_node_ticks
    return min(per_tick), node_ticks


def bench_single_agent(n_ticks: int, rng: np.random.Generator) -> None:
    leaves = registry()
    print("1) 100-node tree, one agent (all 100 nodes ticked per tick)")
    for vectorised in (False, True):
        compiled = compile_tree(hundred_node_tree(vectorised=vectorised), catalogue=CATALOGUE,
                                leaves=leaves)
        assert compiled.size == 100
        instance = compiled.instantiate(1)
        observations = [rng.random((88, 1)) for _ in range(16)]
        seconds, node_ticks = time_ticks(instance, observations, n_ticks)
        kind = "vectorised numpy leaves" if vectorised else "constant-status leaves "
        print(f"   engine, {kind}: {seconds * 1e6:8.1f} us per tick "
              f"({node_ticks} node ticks per tick)")
    baseline = py_trees_baseline(n_ticks)
    if baseline is None:
        print("   py_trees baseline: not measured (py_trees is not importable here)")
    else:
        version, seconds = baseline
        print(f"   py_trees {version} (Success/Failure/Running behaviours): "
              f"{seconds * 1e6:8.1f} us per tick")


def py_trees_baseline(n_ticks: int):
    try:
        import py_trees
    except ImportError:
        return None
    branches = []
    for b in range(11):
        kids = [py_trees.behaviours.Success(name=f"c{b}_{i}") for i in range(7)]
        if b == 10:
            kids.append(py_trees.behaviours.Running(name=f"a{b}"))
        else:
            kids.append(py_trees.behaviours.Failure(name=f"a{b}"))
        seq = py_trees.composites.Sequence(name=f"s{b}", memory=False, children=kids)
        branches.append(seq)
    root = py_trees.composites.Selector(name="root", memory=False, children=branches)
    assert sum(1 for _ in root.iterate()) == 100
    tree = py_trees.trees.BehaviourTree(root)
    for _ in range(10):
        tree.tick()
    best = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(n_ticks):
            tree.tick()
        best.append((time.perf_counter() - start) / n_ticks)
    return py_trees.version.__version__, min(best)


def bench_batch(n_ticks: int, rng: np.random.Generator, n_agents: int = 1024) -> None:
    compiled = compile_tree(reactive_tree(), catalogue=CATALOGUE, leaves=registry())
    assert compiled.size == 31
    instance = compiled.instantiate(n_agents)
    observations = [rng.random((24, n_agents)) for _ in range(16)]
    for k in range(5):
        instance.tick_exactly_once(time=0.0, observations=observations[k])
    runs = []
    for _ in range(5):
        ticks = 0
        start = time.perf_counter()
        for k in range(n_ticks):
            result = instance.tick_exactly_once(time=k * 0.1, observations=observations[k % 16])
            ticks += result.total_node_ticks
        runs.append((time.perf_counter() - start, ticks))
    elapsed, ticks = min(runs, key=lambda r: r[0] / r[1])
    per_tick = elapsed / n_ticks
    print(f"2) 31-node reactive tree, {n_agents} agents")
    print(f"   {per_tick * 1e6:8.1f} us per batch tick, {ticks / n_ticks:8.0f} node ticks per batch "
          f"tick (of {31 * n_agents} if every node ran for every agent)")
    print(f"   {ticks / elapsed / 1e6:8.1f} M node ticks per second")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=1, help="seed of the random observations")
    parser.add_argument("--ticks", type=int, default=2000, help="ticks per timed run")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}")
    bench_single_agent(args.ticks, rng)
    bench_batch(max(args.ticks // 4, 50), rng)
    return 0


if __name__ == "__main__":
    sys.exit(main())
