"""The mutable state one tree instance ticks on, and BT.CPP's reset/halt rules.

Per node the engine keeps three agent sets — RUNNING, SUCCESS, FAILURE;
an agent in none of them is IDLE — which is exactly the `status()` BT.CPP
exposes between ticks. Every node type is a pair of closures built once per
instance (`controls.py`, `decorators.py`, `leaves.py`):

- `tick(agents) -> (succeeded, failed, running)` ticks the node for a set
  of agents and returns the three disjoint result sets, whose union is
  `agents`. Like `TreeNode::executeTick`, it ends by storing the result as
  the node's status (`finish`).
- `halt(agents)` is called only for agents where the node is RUNNING, like
  `TreeNode::haltNode`: it resets the node's memory and halts its running
  children (a leaf calls its halt hook).

Two rules from BT.CPP's `ControlNode`/`DecoratorNode` are shared here:
`halt_child` (halt the child where it is RUNNING, then reset its status to
IDLE wherever asked) and `reset_children` (the same for every child). A
completed child is only reset, never halted; its own children are already
IDLE.

Every node tick is appended to `log` as `(index, ticked, succeeded,
failed)`; the tick's result turns that into per-agent tick counts and
"status returned this tick" arrays only when someone asks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bt_synth.engine.blackboard import BlackboardScope
from bt_synth.engine.masks import AgentSets
from bt_synth.engine.status import EngineError

TickFn = Callable[[int], tuple[int, int, int]]
HaltFn = Callable[[int], None]
NodeFns = tuple[TickFn, HaltFn]   # what every node builder returns


@dataclass
class TickContext:
    """What every leaf sees of the tick in progress."""

    time: float
    observations: Any   # whatever the caller of tick passed; each leaf library knows its type
    blackboard: BlackboardScope
    n_agents: int
    tick_index: int


def _unbuilt_tick(agents: int) -> tuple[int, int, int]:
    raise EngineError("a node was ticked before its tree instance built it")


def _unbuilt_halt(agents: int) -> None:
    raise EngineError("a node was halted before its tree instance built it")


class Runtime:
    """Status sets, the tick log and helpers shared by the node closures of one instance."""

    # The TickContext of the tick in progress; the instance sets it before the first tick.
    ctx: TickContext

    def __init__(self, n_nodes: int, n_agents: int):
        self.sets = AgentSets(n_agents)
        self.n_nodes = n_nodes
        self.running = [0] * n_nodes
        self.success = [0] * n_nodes
        self.failure = [0] * n_nodes
        self.log: list[tuple[int, int, int, int]] = []
        # can_skip[i]: node i can return SKIPPED (CompiledNode.can_skip); set by the instance.
        self.can_skip = [False] * n_nodes
        # The closures of every node, filled in bottom-up by the instance (a parent's builder
        # reads its children's, which are built first).
        self.tick_fns: list[TickFn] = [_unbuilt_tick] * n_nodes
        self.halt_fns: list[HaltFn] = [_unbuilt_halt] * n_nodes
        # memory[i]: what node i remembers per agent (TreeInstance.child_indices reads it).
        self.memory: dict[int, Callable[[], object]] = {}
        # Agents for which a node emitted BT.CPP's wake-up signal since the last tick_once.
        self.wake = 0
        self._make_helpers()

    def _make_helpers(self) -> None:
        running, success, failure = self.running, self.success, self.failure
        halt_fns = self.halt_fns
        log_append = self.log.append

        def finish(index: int, ticked: int, succeeded: int, failed: int, still_running: int) -> None:
            keep = ~ticked
            running[index] = (running[index] & keep) | still_running
            success[index] = (success[index] & keep) | succeeded
            failure[index] = (failure[index] & keep) | failed
            log_append((index, ticked, succeeded, failed))

        def reset_status(index: int, agents: int) -> None:
            keep = ~agents
            running[index] &= keep
            success[index] &= keep
            failure[index] &= keep

        def halt_child(index: int, agents: int) -> None:
            halted = running[index] & agents
            if halted:
                halt_fns[index](halted)
            keep = ~agents
            running[index] &= keep
            success[index] &= keep
            failure[index] &= keep

        def reset_children(children: tuple[int, ...], agents: int) -> None:
            keep = ~agents
            for index in children:
                halted = running[index] & agents
                if halted:
                    halt_fns[index](halted)
                running[index] &= keep
                success[index] &= keep
                failure[index] &= keep

        def idle(index: int, agents: int) -> int:
            """The agents of `agents` where the node is IDLE."""
            return agents & ~(running[index] | success[index] | failure[index])

        self.finish = finish
        self.reset_status = reset_status
        self.halt_child = halt_child
        self.reset_children = reset_children
        self.idle = idle

    def take_log(self) -> list[tuple[int, int, int, int]]:
        """The node ticks logged since the last call (the log is emptied)."""
        taken = self.log[:]
        self.log.clear()
        return taken
