"""Compiled trees and their instances running for a batch of N agents.

`compile_tree(tree, catalogue=..., leaves=...)` makes a `CompiledTree`: the
tree's plan (`bt_synth.plan`: the checked expansion in BT.CPP uid order),
the engine's node table bound to it (`compiler.compile_nodes`) and the leaf
registry. It is immutable and shared; `instantiate(n_agents)` makes a
`TreeInstance` with its own state, blackboard and leaf objects. Both live
here, above the node builders, so no module of the engine imports one that
imports it back.

`TreeInstance` is to a `CompiledTree` what BT.CPP's `Tree` is to its XML:
it owns the per-node state (status sets, child indices, counters,
deadlines), the blackboard scopes and one leaf object per leaf node, all
for N agents at once. The agents never interact: ticking a batch gives, for
each agent, exactly what ticking that agent alone would give.

Ticking mirrors BT.CPP's two entry points:

- `tick_exactly_once`: one `executeTick` of the root (BT.CPP's
  `tickExactlyOnce`). A wake-up signal emitted during the tick stays
  pending.
- `tick_once`: the same, then, for agents whose root is still RUNNING and
  for which a node emitted a wake-up signal, the root is ticked again at
  once, as BT.CPP's `tickOnce` does. `wake_up_limit` re-ticks per call
  is an error (a `Repeat num_cycles="-1"` around a child that succeeds at
  once would otherwise never return, in BT.CPP too).

When the root completes, its status is reset to IDLE (`Tree::tickRoot`).

Per-agent literals. Trees that differ only in the literal values of leaf
ports (a swarm of one structure, say) can run as one instance: the caller
passes `port_values` ({node index: {port name: (N,) array}}) and each of
those ports reads as a read-only (N,) array, as a `{key}` input does, so a
leaf sees agent i's tree's value in entry i. Leaves must then accept arrays
wherever a literal is allowed, which the library's do.

Every tick returns a `TickResult` with per-tick node tick counts. Running
totals per node and agent (`node_tick_counts`) cost a little on every tick,
so an instance keeps them only when made with `count_ticks=True`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bt_synth.engine.blackboard import BlackboardScope
from bt_synth.engine.compiler import CompiledNode, compile_nodes
from bt_synth.engine.conditions import wrap_conditions
from bt_synth.engine.controls import BUILDERS as CONTROL_BUILDERS
from bt_synth.engine.decorators import BUILDERS as DECORATOR_BUILDERS
from bt_synth.engine.leaves import LeafRegistry, LeafSetup, TickContext, build_leaf, make_ports
from bt_synth.engine.results import TickResult, status_matrix
from bt_synth.engine.runtime import Runtime
from bt_synth.engine.script_nodes import BUILDERS as SCRIPT_BUILDERS
from bt_synth.engine.status import EngineError
from bt_synth.nodes import NodeCatalogue
from bt_synth.plan import PlanScope, TreePlan, build_plan
from bt_synth.tree import BehaviorTree, Node

_BUILDERS = {**CONTROL_BUILDERS, **DECORATOR_BUILDERS}
_FOLD_THRESHOLD = 65536  # pending log entries before folding into the cumulative counts


@dataclass(frozen=True)
class CompiledTree:
    """A checked tree plan, the engine's node table for it, and the leaves it will run with."""

    tree: BehaviorTree
    plan: TreePlan = field(repr=False)
    nodes: tuple[CompiledNode, ...]
    leaves: LeafRegistry = field(repr=False)

    @property
    def scopes(self) -> tuple[PlanScope, ...]:
        return self.plan.scopes

    @property
    def size(self) -> int:
        return len(self.nodes)

    def node_by_uid(self, uid: int) -> CompiledNode:
        return self.nodes[uid - 1]

    def instantiate(self, n_agents: int, *, count_ticks: bool = False,
                    port_values: dict | None = None) -> TreeInstance:
        """A `TreeInstance` for `n_agents`; `count_ticks` keeps running tick totals.

        `port_values` ({node index: {port: (n_agents,) array}}) gives literal
        leaf ports a value per agent instead of the tree's own literal (see
        `TreeInstance`).
        """
        return TreeInstance(self, n_agents=n_agents, count_ticks=count_ticks, port_values=port_values)


def compile_tree(tree: BehaviorTree | Node, *, catalogue: NodeCatalogue, leaves: LeafRegistry) -> CompiledTree:
    """Plan `tree` against `catalogue` (every structural check) and bind it to `leaves`."""
    plan = build_plan(tree, catalogue)
    return CompiledTree(tree=plan.tree, plan=plan, nodes=compile_nodes(plan, leaves), leaves=leaves)


class TreeInstance:
    """State, blackboard and leaves of one compiled tree for `n_agents` agents."""

    def __init__(self, compiled: CompiledTree, *, n_agents: int, count_ticks: bool = False,
                 port_values: dict | None = None):
        self.compiled = compiled
        self.n_agents = n_agents
        self.count_ticks = count_ticks
        nodes = compiled.nodes
        self.runtime = rt = Runtime(len(nodes), n_agents)
        self.sets = rt.sets
        rt.can_skip = [node.can_skip for node in nodes]
        self.scopes: list[BlackboardScope] = []
        for spec in compiled.scopes:
            parent = None if spec.parent is None else self.scopes[spec.parent]
            self.scopes.append(BlackboardScope(spec.name, n_agents, parent=parent,
                                               remap=dict(spec.remap),
                                               literals=dict(spec.literals),
                                               autoremap=spec.autoremap))
        self.blackboard = self.scopes[0]
        self.leaves: dict[int, object] = {}
        self._memory = rt.memory
        # Children have larger pre-order indices than their parent: build bottom-up.
        for node in reversed(nodes):
            if node.kind == "leaf":
                scope = self.scopes[node.scope]
                leaf = compiled.leaves.create(LeafSetup(node=node, n_agents=n_agents,
                                                        blackboard=scope))
                self.leaves[node.index] = leaf
                ports = make_ports(node, scope, (port_values or {}).get(node.index), n_agents)
                tick, halt = build_leaf(node, rt, leaf, ports)
            elif node.kind in SCRIPT_BUILDERS:
                tick, halt = SCRIPT_BUILDERS[node.kind](node, rt, self.scopes[node.scope])
            else:
                tick, halt = _BUILDERS[node.kind](node, rt)
            if node.conditions:
                tick, halt = wrap_conditions(node, rt, self.scopes[node.scope], tick, halt)
            rt.tick_fns[node.index] = tick
            rt.halt_fns[node.index] = halt
        self._root_tick = rt.tick_fns[0]
        self.tick_index = 0
        # One context object, updated at the start of every tick.
        self._ctx = TickContext(time=0.0, observations=None, blackboard=self.blackboard,
                                n_agents=n_agents, tick_index=0)
        rt.ctx = self._ctx
        self._pending_logs: list[list[tuple[int, int, int, int]]] = []
        self._pending_entries = 0
        self._counts = np.zeros((len(nodes), n_agents), dtype=np.int64)

    # -- ticking ---------------------------------------------------------------------------

    def _agents(self, agents) -> int:
        if agents is None:
            return self.sets.all
        mask = np.asarray(agents, dtype=bool)
        if mask.shape != (self.n_agents,):
            raise EngineError(f"agents mask must have shape ({self.n_agents},), got {mask.shape}")
        ticked = self.sets.from_bool(mask)
        self.sets.pin(ticked)       # the agents ticked are ticked again (a rollout's group, a role)
        return ticked

    def _start(self, time: float, observations) -> None:
        ctx = self._ctx
        ctx.time = float(time)
        ctx.observations = observations
        ctx.tick_index = self.tick_index

    def tick_exactly_once(self, *, time: float, observations=None, agents=None) -> TickResult:
        """Tick the root once for `agents` (bool (N,), all if None) at clock `time` (s)."""
        ticked = self._agents(agents)
        self._start(time, observations)
        rt = self.runtime
        succeeded, failed, running = self._root_tick(ticked) if ticked else (0, 0, 0)
        done = succeeded | failed
        if done:
            rt.reset_status(0, done)
        return self._finish(time, ticked, succeeded, failed, running)

    def tick_once(self, *, time: float, observations=None, agents=None,
                  wake_up_limit: int = 1000) -> TickResult:
        """Like `tick_exactly_once`, then re-tick at once where a wake-up signal is pending."""
        ticked = self._agents(agents)
        self._start(time, observations)
        rt = self.runtime
        succeeded, failed, running = self._root_tick(ticked) if ticked else (0, 0, 0)
        again = running & rt.wake
        reticks = 0
        while again:
            reticks += 1
            if reticks > wake_up_limit:
                raise EngineError(f"tick_once: the root was ticked again {wake_up_limit} times "
                                  f"for {self.sets.describe(again)} without settling")
            rt.wake &= ~again
            s, f, r = self._root_tick(again)
            keep = ~again
            succeeded = (succeeded & keep) | s
            failed = (failed & keep) | f
            running = (running & keep) | r
            again = r & rt.wake
        done = succeeded | failed
        if done:
            rt.reset_status(0, done)
        return self._finish(time, ticked, succeeded, failed, running)

    def _finish(self, time, ticked, succeeded, failed, running) -> TickResult:
        rt = self.runtime
        log = rt.take_log()
        if self.count_ticks:
            self._pending_logs.append(log)
            self._pending_entries += len(log)
            if self._pending_entries > _FOLD_THRESHOLD:
                self._fold_counts()
        result = TickResult(sets=self.sets, n_nodes=rt.n_nodes, tick_index=self.tick_index,
                            time=float(time), ticked=ticked, succeeded=succeeded, failed=failed,
                            running=running,
                            status_sets=(rt.running[:], rt.success[:], rt.failure[:]), log=log)
        self.tick_index += 1
        return result

    # -- halting -------------------------------------------------------------------------

    def halt(self, agents=None) -> None:
        """BT.CPP's `haltTree` for `agents`: halt what runs, reset every node to IDLE.

        Memory is reset the way each node's own halt does it (so, as in
        BT.CPP, a SequenceWithMemory keeps its child index).
        """
        targets = self._agents(agents)
        if not targets:
            return
        rt = self.runtime
        rt.halt_child(0, targets)
        for node in self.compiled.nodes:
            if node.kind != "leaf":
                rt.halt_fns[node.index](targets)
            rt.reset_status(node.index, targets)

    # -- inspection ----------------------------------------------------------------------

    def status(self) -> np.ndarray:
        """(n_nodes, N) uint8: every node's current status."""
        rt = self.runtime
        return status_matrix(self.sets, rt.running, rt.success, rt.failure)

    def child_indices(self) -> np.ndarray:
        """(n_nodes, N) int: the child a Sequence/Fallback/SequenceWithMemory resumes at; -1 else."""
        out = np.full((self.runtime.n_nodes, self.n_agents), -1, dtype=np.int64)
        for index, memory in self._memory.items():
            at = memory()
            if isinstance(at, list):
                for k, members in enumerate(at):
                    out[index, self.sets.to_bool(members)] = k
        return out

    def node_tick_counts(self) -> np.ndarray:
        """(n_nodes, N) int64: node ticks per node and agent since the instance was made."""
        if not self.count_ticks:
            raise EngineError("this instance keeps no running tick counts; make it with "
                              "instantiate(n_agents, count_ticks=True), or add up "
                              "TickResult.node_ticks")
        self._fold_counts()
        return self._counts.copy()

    def _fold_counts(self) -> None:
        entries = [entry for log in self._pending_logs for entry in log]
        self._pending_logs.clear()
        self._pending_entries = 0
        if not entries:
            return
        ticked = self.sets.matrix([entry[1] for entry in entries])
        np.add.at(self._counts, np.array([entry[0] for entry in entries]), ticked)

    @property
    def nodes(self):
        return self.compiled.nodes
