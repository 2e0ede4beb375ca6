"""What one tick reports, computed only when asked for.

A tick of a large batch must not pay for arrays nobody reads, so a
`TickResult` keeps the raw material — the root's result sets, a snapshot
of every node's status sets and the log of node ticks — and builds numpy
arrays on first access:

- `root_status` (N,): what the root returned to the tree (IDLE for agents
  that were not ticked, SKIPPED where the whole tree was skipped). Like BT.CPP's `tickOnce()` return value.
- `status` (n_nodes, N): every node's status *after* the tick, what
  BT.CPP's `node->status()` (and Groot2) shows. Note that BT.CPP resets a
  node to IDLE when its parent completes, and the root when the tree
  completes, so a tree that just succeeded shows all IDLE here.
- `returned` (n_nodes, N): the status each node returned the last time it
  was ticked in this tick, IDLE if it was not ticked.
- `node_ticks` (n_nodes, N): how many times each node was ticked, per
  agent; `total_node_ticks` is the sum.

Rows are nodes in depth-first pre-order; row i is BT.CPP's uid i + 1.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from bt_synth.engine.masks import AgentSets
from bt_synth.engine.status import FAILURE, RUNNING, SKIPPED, SUCCESS


def status_matrix(sets: AgentSets, running: list[int], success: list[int],
                  failure: list[int]) -> np.ndarray:
    """(n_nodes, N) uint8 statuses from per-node status sets."""
    n = len(running)
    bits = sets.matrix(list(running) + list(success) + list(failure))
    out = bits[:n].astype(np.uint8) * RUNNING
    out[bits[n:2 * n]] = SUCCESS
    out[bits[2 * n:]] = FAILURE
    return out


class TickResult:
    """The outcome of one `tick_exactly_once` / `tick_once` call for the whole batch."""

    def __init__(self, *, sets: AgentSets, n_nodes: int, tick_index: int, time: float,
                 ticked: int, succeeded: int, failed: int, running: int,
                 status_sets: tuple[list[int], list[int], list[int]],
                 log: list[tuple[int, int, int, int]]):
        self._sets = sets
        self.n_nodes = n_nodes
        self.tick_index = tick_index
        self.time = time
        self.ticked_agents = ticked
        self.succeeded_agents = succeeded
        self.failed_agents = failed
        self.running_agents = running
        self._status_sets = status_sets
        self.log = log

    @cached_property
    def root_status(self) -> np.ndarray:
        sets = self._sets
        out = np.zeros(sets.n_agents, dtype=np.uint8)
        out[sets.to_bool(self.running_agents)] = RUNNING
        out[sets.to_bool(self.succeeded_agents)] = SUCCESS
        out[sets.to_bool(self.failed_agents)] = FAILURE
        skipped = self.ticked_agents & ~(self.running_agents | self.succeeded_agents
                                         | self.failed_agents)
        if skipped:
            out[sets.to_bool(skipped)] = SKIPPED
        return out

    @cached_property
    def status(self) -> np.ndarray:
        return status_matrix(self._sets, *self._status_sets)

    @cached_property
    def returned(self) -> np.ndarray:
        out = np.zeros((self.n_nodes, self._sets.n_agents), dtype=np.uint8)
        if not self.log:
            return out
        ticked, codes = self._log_codes()
        for row, (index, _, _, _) in enumerate(self.log):
            where = ticked[row]
            out[index, where] = codes[row, where]
        return out

    @cached_property
    def node_ticks(self) -> np.ndarray:
        out = np.zeros((self.n_nodes, self._sets.n_agents), dtype=np.int64)
        if self.log:
            ticked = self._sets.matrix([entry[1] for entry in self.log])
            np.add.at(out, np.array([entry[0] for entry in self.log]), ticked)
        return out

    @property
    def total_node_ticks(self) -> int:
        return sum(entry[1].bit_count() for entry in self.log)

    def _log_codes(self) -> tuple[np.ndarray, np.ndarray]:
        sets = self._sets
        n = len(self.log)
        bits = sets.matrix([e[1] for e in self.log] + [e[2] for e in self.log]
                           + [e[3] for e in self.log])
        ticked, succeeded, failed = bits[:n], bits[n:2 * n], bits[2 * n:]
        codes = np.where(succeeded, SUCCESS, np.where(failed, FAILURE, RUNNING)).astype(np.uint8)
        return ticked, codes
