"""One call of an action for every shape of a population that asks for it in the same tick.

A population rollout (`bt_synth.rollout`) ticks one tree instance per tree
shape, each on the window of its own runs of the team's observation. The
engine ticks a tree node by node, and most of what a tick costs is the
fixed cost of the leaves' numpy calls, which is the same for the 24
agents of one shape as for the 384 of sixteen: ticked one shape after the
other, sixteen shapes pay sixteen times for every action they share (a
Search, a ZSearch), though they differ in a subtree or two.

`LeafPool` makes each action's work be done once per tick for all the
shapes that ask for it. The shapes tick side by side, each in a greenlet
(a coroutine with its own stack, so the engine, which ticks a node by
calling its children, runs unchanged): when a shape's tree ticks a pooled
action, the action's stand-in (`PooledAction`) hands its agents over to
the pool and the shape waits. When every shape waits (or is done), the
pool takes the largest group of waiting requests for one and the same
action object, calls it once with the union of their agents on the pool's
view (`ObservationWindow` over the pooled shapes' runs, which come first
in the team's), gives each shape its rows of the answer, and lets those
shapes go on until they wait again. Each shape's own order of node ticks
is kept; only ticks of different shapes are interleaved, and those touch
different runs.

What makes one call equal to the calls it replaces. An action computes
agent by agent and run by run (a run's search cells, a run's strip
layout): a batch of runs already gives every run what it gets alone, and
the shapes' windows are runs of one batch. Its memory is per agent (or
per run), so one object of the pool's size serves, for each shape, the
node it stands for: the pool keeps one object per action ID and rank
among the shape's nodes of that ID (a tree with two Search nodes has two
objects). Port values may differ between the shapes: a port on which
the requesters of a call disagree is handed over as a per-agent array
(`combined_ports`), as a group of one shape's trees already has it. The
shared memory of the searches (lanes held, the map's last exchange) lives
in the pool view's `static`, by agent and run, where each window kept its
own.

Which nodes (`LeafPool.choose`). An action pools when its ports are
literals (no blackboard reference) and another shape has one of the same
ID and rank: a pooled call computes for every pooled shape's agents, so
it pays only when shared. The searches, whose memory lives in the
observation, pool all or none in a shape, so that they go on sharing it.
The other nodes tick on the shape's window as before. Conditions need
none of this: they keep no state, and their answers are shared through
the team's per-tick cache (`leaves.conditions.judged_once_per_tick`).
Halting a pooled action (none of the library's actions has a halt hook)
runs at once, for the shape's agents only.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, cast

import numpy as np
from greenlet import getcurrent, greenlet

from bt_synth.engine.blackboard import BlackboardScope
from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.leaves import LeafRegistry, LeafSetup, Ports
from bt_synth.nodes import ACTION
from bt_synth.observation import Observation, ObservationWindow


class PooledAction:
    """What one shape's instance ticks for an action node: its requests go to the pool's shared object."""

    def __init__(self, pool: LeafPool, key: tuple, shared: object, rows: slice, label: str):
        self.pool = pool
        self.label = label
        self.key = key
        self.rows = rows
        if callable(getattr(shared, "on_start", None)) and callable(getattr(shared, "on_running", None)):
            self.on_start = self._on_start
            self.on_running = self._on_running
        else:
            self.tick = self._tick
        if callable(getattr(shared, "halt", None)):
            self.halt = self._halt

    def _tick(self, agents: np.ndarray, ctx, ports: Ports):
        return self.pool.ask(self, "tick", agents, ctx, ports)

    def _on_start(self, agents: np.ndarray, ctx, ports: Ports):
        return self.pool.ask(self, "on_start", agents, ctx, ports)

    def _on_running(self, agents: np.ndarray, ctx, ports: Ports):
        return self.pool.ask(self, "on_running", agents, ctx, ports)

    def _halt(self, agents: np.ndarray, ctx, ports: Ports) -> None:
        self.pool.halt(self, agents, ctx, ports)


class LeafPool:
    """The pooled actions of one team's population (module docstring).

    The pooled shapes' windows come first in the team's runs: the pool's
    view is the window of runs 0..`runs`-1, so that a pooled call computes
    for the pooled shapes' agents and no others.
    """

    def __init__(self, team: Observation, registry: LeafRegistry, runs: int):
        self.team = team
        self.view = ObservationWindow(team, slice(0, runs))
        self.registry = registry
        self._shared: dict[tuple, object] = {}
        self._scheduler = None
        self._waiting: dict[tuple, list] = {}
        self._ports: dict[tuple, Ports] = {}     # the requesters of a call -> its ports (`combined_ports`)

    # -- building ---------------------------------------------------------------------------

    @staticmethod
    def choose(shapes: list, registry: LeafRegistry) -> list[frozenset]:
        """Per compiled tree of `shapes`, the indices of its action nodes that pool (module docstring).

        A node pools when its ports are literals and a pooling node of
        another shape has its key (`action_keys`); the actions that keep
        memory in the observation (`LeafRegistry.keeps_observation_state`)
        pool all or none in a shape. Fewer than two shapes with a pooled
        node: none pools.
        """
        def state(node_id: str) -> bool:
            return registry.keeps_observation_state(node_id)

        keys = [action_keys(compiled) for compiled in shapes]
        chosen = []
        for compiled, k in zip(shapes, keys):
            nodes = set(k)
            if any(node.kind == "leaf" and state(node.id) and node.index not in k for node in compiled.nodes):
                nodes = {index for index in nodes if not state(k[index][0])}   # one of them cannot pool
            chosen.append(nodes)
        while True:
            seen: dict[tuple, int] = {}
            for k, nodes in zip(keys, chosen):
                for index in nodes:
                    seen[k[index]] = seen.get(k[index], 0) + 1
            changed = False
            for k, nodes in zip(keys, chosen):
                keep = {index for index in nodes if seen[k[index]] >= 2}
                if any(state(k[index][0]) for index in nodes - keep):
                    keep = {index for index in keep if not state(k[index][0])}
                if keep != nodes:
                    nodes &= keep
                    changed = True
            if not changed:
                break
        if sum(1 for nodes in chosen if nodes) < 2:
            return [frozenset()] * len(shapes)
        return [frozenset(nodes) for nodes in chosen]

    def binder(self, window: ObservationWindow, compiled, nodes: frozenset):
        """The instance hook of one shape on `window`: its pooled action nodes `nodes` -> stand-ins."""
        keys = action_keys(compiled)
        rows = window.window_agents

        def bind(node: CompiledNode, ports: Ports, scope: BlackboardScope) -> object | None:
            if node.index not in nodes:
                return None
            key = keys[node.index]
            shared = self._shared.get(key)
            if shared is None:
                shared = self._shared[key] = self.registry.create(
                    LeafSetup(node=node, n_agents=self.view.n_agents, blackboard=scope))
            return PooledAction(self, key, shared, rows, node.label)

        return bind

    # -- ticking ----------------------------------------------------------------------------

    def tick(self, shapes: list) -> None:
        """Tick `shapes` ([(callable ticking one shape's instance once)]) side by side to the end."""
        self.view.refresh()
        self._scheduler = getcurrent()
        waiting = self._waiting
        waiting.clear()
        try:
            for run in shapes:
                shape = greenlet(run)
                self._wait(shape, shape.switch())
            while waiting:
                key = max(waiting, key=lambda k: len(waiting[k]))
                self._serve(key, waiting.pop(key))
        finally:
            self._scheduler = None
            waiting.clear()

    def ask(self, stand_in: PooledAction, method: str, agents: np.ndarray, ctx, ports: Ports):
        """From a shape's greenlet: wait for the pooled call of `method` and return its rows."""
        scheduler = self._scheduler
        if scheduler is None:
            raise RuntimeError("a pooled action was ticked outside LeafPool.tick")
        return scheduler.switch((stand_in, method, agents, ctx, ports))

    def halt(self, stand_in: PooledAction, agents: np.ndarray, ctx, ports: Ports) -> None:
        mask = np.zeros(self.view.n_agents, dtype=bool)
        mask[stand_in.rows] = agents
        shared = cast(Any, self._shared[stand_in.key])     # a stand-in has halt only when its object has
        shared.halt(mask, replace(ctx, observations=self.view, n_agents=self.view.n_agents),
                    combined_ports(stand_in.label, self.view.n_agents, [(stand_in.rows, ports)]))

    def _wait(self, shape: greenlet, request) -> None:
        """File the request a shape switched back with, unless it has finished its tick."""
        if not shape.dead:
            stand_in, method = request[0], request[1]
            self._waiting.setdefault((stand_in.key, method), []).append((shape, request))

    def _serve(self, key: tuple, group: list) -> None:
        shared_key, method = key
        n = self.view.n_agents
        union = np.zeros(n, dtype=bool)
        for _, (stand_in, _, agents, _, _) in group:
            union[stand_in.rows] = agents
        _, (_, _, _, ctx, _) = group[0]
        ctx = replace(ctx, observations=self.view, n_agents=n)
        asked = tuple(id(request[0]) for _, request in group)
        ports = self._ports.get(asked)
        if ports is None:
            ports = self._ports[asked] = combined_ports(group[0][1][0].label, n, [
                (request[0].rows, request[4]) for _, request in group])
        ports.agents = union
        answer = getattr(self._shared[shared_key], method)(union, ctx, ports)
        sliced = isinstance(answer, np.ndarray) and answer.shape == (n,)
        for shape, (stand_in, *_) in group:
            self._wait(shape, shape.switch(answer[stand_in.rows] if sliced else answer))



def action_keys(compiled) -> dict[int, tuple]:
    """{node index: (action ID, rank)} of the tree's actions that could pool (no blackboard port).

    The rank, in pre-order among the tree's actions of that ID, tells
    apart the nodes of one tree with the same ID, so each has an object of
    its own.
    """
    keys: dict[int, tuple] = {}
    ranks: dict[str, int] = {}
    for node in compiled.nodes:
        if node.kind != "leaf" or node.spec.category != ACTION:
            continue
        if any(binding.key is not None for binding in node.ports):
            continue
        rank = ranks[node.id] = ranks.get(node.id, -1) + 1
        keys[node.index] = (node.id, rank)
    return keys


def combined_ports(label: str, n_agents: int, asked: list) -> Ports:
    """The literal ports of one pooled call: [(rows, the requester's Ports)] -> `Ports` for the pool's agents.

    A port every requester gives the same plain value keeps it; otherwise
    it becomes a read-only per-agent array with each requester's value (a
    per-agent array of its own, or its literal) on its rows, as a group of
    one shape's trees has (the agents of no requester get the first one's).
    """
    first = asked[0][1]
    literals: dict[str, object] = {}
    for name in first:
        values = [(rows, ports[name]) for rows, ports in asked]
        v0 = values[0][1]
        if all(not isinstance(v, np.ndarray) and type(v) is type(v0) and v == v0 for _, v in values):
            literals[name] = v0
            continue
        given = [np.asarray(v) for _, v in values]
        column = np.empty(n_agents, dtype=np.result_type(*given))
        column[:] = given[0] if given[0].ndim == 0 else given[0][0]
        for (rows, _), value in zip(values, given):
            column[rows] = value
        column.flags.writeable = False
        literals[name] = column
    return Ports(label, literals, {}, {})
