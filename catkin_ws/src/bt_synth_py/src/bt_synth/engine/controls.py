"""Control nodes: Sequence, SequenceWithMemory, ReactiveSequence, Fallback,
ReactiveFallback and Parallel, with BehaviorTree.CPP v4 (4.8) semantics.

Each builder returns the `(tick, halt)` closures of one node (see
`runtime.py`). They work on agent sets, so a control costs a handful of
integer operations per child whatever the batch size; per-node memory is a
set of agents per child index ("which agents resume at child k"), which is
BT.CPP's `current_child_idx_` for the whole batch.

Where BT.CPP's code and its documentation disagree, the code wins, because
trees designed here must behave the same in BT.CPP; the tests name each of
these cases:

- `SequenceWithMemory` keeps its index after a FAILURE *and* after a halt,
  so a halted sequence resumes at the child that was running; after a
  FAILURE the children before the failed one keep showing SUCCESS.
- In a factory-built BT.CPP tree every node can wake the tree up, so a
  `SequenceWithMemory` whose child succeeds in the same tick it was started
  returns RUNNING (and emits a wake-up) instead of ticking the next child;
  `tick_once` ticks again at once, `tick_exactly_once` does not.
  `Sequence` and `Fallback` do not do this (only their Async variants do).
- `ReactiveSequence` / `ReactiveFallback` allow more than one asynchronous
  child (BT.CPP only throws if asked to): a RUNNING child halts all the
  others, including earlier children that succeeded this tick, which are
  reset to IDLE.
- `Parallel` compares its failure count with `failure_count` using `==`:
  with `failure_count="0"` it fails right after a RUNNING first child but
  not after a first child that failed.
"""

from __future__ import annotations

from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.masks import CountBuckets
from bt_synth.engine.runtime import Runtime


def build_sequence(node: CompiledNode, rt: Runtime):
    """Sequence: tick children in order; resume at a RUNNING child.

    - A child RUNNING: return RUNNING; the next tick resumes at that child.
    - A child FAILURE: reset (halt) all children, return FAILURE; restart at 0.
    - All children SUCCESS: reset all children, return SUCCESS.
    - Halted: halt the running child, reset all children, restart at 0.

        <Sequence> <IsTargetKnown/> <Pursue/> </Sequence>
    """
    return _build_resuming(node, rt, sequence=True)


def build_fallback(node: CompiledNode, rt: Runtime):
    """Fallback: tick children in order until one succeeds; resume at a RUNNING child.

    - A child RUNNING: return RUNNING; the next tick resumes at that child.
    - A child SUCCESS: reset all children, return SUCCESS; restart at 0.
    - All children FAILURE: reset all children, return FAILURE.
    - Halted: halt the running child, reset all children, restart at 0.

        <Fallback> <IsSafe/> <Evade/> </Fallback>
    """
    return _build_resuming(node, rt, sequence=False)


def _build_resuming(node: CompiledNode, rt: Runtime, *, sequence: bool):
    index = node.index
    children = node.children
    n = len(children)
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children = rt.finish, rt.reset_children
    # at[k]: agents whose next tick of this node starts at child k.
    at = [0] * n
    at[0] = rt.sets.all

    def tick(agents: int):
        carry = 0          # agents moving on to child k in this tick
        running = 0
        stopped = 0        # FAILURE for a sequence, SUCCESS for a fallback
        for k in range(n):
            ticked = (agents & at[k]) | carry
            if not ticked:
                continue
            succeeded, failed, child_running = child_ticks[k](ticked)
            if sequence:
                carry, stop = succeeded, failed
            else:
                carry, stop = failed, succeeded
            at[k] = (at[k] & ~ticked) | child_running
            running |= child_running
            stopped |= stop
        # Agents that completed (either way) reset every child and restart at 0.
        # Agents are independent, so one reset at the end serves them all.
        done = stopped | carry
        if done:
            reset_children(children, done)
            at[0] |= done
        if sequence:
            finish(index, agents, carry, stopped, running)
            return carry, stopped, running
        finish(index, agents, stopped, carry, running)
        return stopped, carry, running

    def halt(agents: int) -> None:
        keep = ~agents
        for k in range(1, n):
            at[k] &= keep
        at[0] |= agents
        reset_children(children, agents)

    tick.memory = lambda: at
    return tick, halt


def build_sequence_with_memory(node: CompiledNode, rt: Runtime):
    """SequenceWithMemory: a Sequence that never re-ticks a child that already succeeded.

    - A child RUNNING: return RUNNING; resume at that child.
    - A child FAILURE: halt that child and the ones after it, return FAILURE;
      the index is kept, so the next tick starts again at the failed child
      (the children before it keep their SUCCESS status).
    - A child SUCCESS in the tick it was started, with children left:
      return RUNNING and emit a wake-up; the next tick goes on with the next child.
    - All children SUCCESS: reset all children, return SUCCESS; restart at 0.
    - Halted: halt the running child and reset all children, but keep the index.

        <SequenceWithMemory> <GoTo/> <Survey/> <Surface/> </SequenceWithMemory>
    """
    index = node.index
    children = node.children
    n = len(children)
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children, halt_child, idle = rt.finish, rt.reset_children, rt.halt_child, rt.idle
    at = [0] * n
    at[0] = rt.sets.all
    last = n - 1

    def tick(agents: int):
        carry = 0
        running = 0
        failed_at = [0] * n
        paused_at = [0] * n   # agents to resume at child k on the next tick
        for k in range(n):
            ticked = (agents & at[k]) | carry
            if not ticked:
                continue
            fresh = idle(children[k], ticked) if k < last else 0
            succeeded, failed, child_running = child_ticks[k](ticked)
            # Running and failing agents stay at k (BT.CPP keeps the index on failure).
            at[k] = (at[k] & ~ticked) | child_running | failed
            running |= child_running
            failed_at[k] = failed
            paused = succeeded & fresh
            if paused:
                rt.wake |= paused
                running |= paused
                paused_at[k + 1] = paused
                succeeded ^= paused
            carry = succeeded
        failures = 0
        for k in range(n):
            # A failure at child k halts children k, k+1, ... for those agents.
            failures |= failed_at[k]
            if failures:
                halt_child(children[k], failures)
            if paused_at[k]:
                at[k] |= paused_at[k]
        if carry:
            reset_children(children, carry)
            at[0] |= carry
        finish(index, agents, carry, failures, running)
        return carry, failures, running

    def halt(agents: int) -> None:
        reset_children(children, agents)

    tick.memory = lambda: at
    return tick, halt


def build_reactive_sequence(node: CompiledNode, rt: Runtime):
    """ReactiveSequence: tick every child from the first, every tick.

    - A child RUNNING: halt every other child (earlier ones that succeeded
      this tick are reset to IDLE), return RUNNING.
    - A child FAILURE: reset all children, return FAILURE.
    - All children SUCCESS: reset all children, return SUCCESS.
    - Halted: halt the running child, reset all children.

        <ReactiveSequence> <BatteryOk/> <Patrol/> </ReactiveSequence>
    """
    return _build_reactive(node, rt, sequence=True)


def build_reactive_fallback(node: CompiledNode, rt: Runtime):
    """ReactiveFallback: tick every child from the first, every tick, until one succeeds.

    - A child RUNNING: halt every other child, return RUNNING.
    - A child SUCCESS: reset all children, return SUCCESS.
    - All children FAILURE: reset all children, return FAILURE.
    - Halted: halt the running child, reset all children.

        <ReactiveFallback> <IsClear/> <Evade/> </ReactiveFallback>
    """
    return _build_reactive(node, rt, sequence=False)


def _build_reactive(node: CompiledNode, rt: Runtime, *, sequence: bool):
    index = node.index
    children = node.children
    n = len(children)
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children, halt_child = rt.finish, rt.reset_children, rt.halt_child

    def tick(agents: int):
        pending = agents
        running = 0
        stopped = 0
        running_at = None
        for k in range(n):
            succeeded, failed, child_running = child_ticks[k](pending)
            if child_running:
                running |= child_running
                if running_at is None:
                    running_at = [0] * n
                running_at[k] = child_running
            if sequence:
                pending, stop = succeeded, failed
            else:
                pending, stop = failed, succeeded
            stopped |= stop
            if not pending:
                break
        # Completed agents reset every child; an agent RUNNING at child k halts
        # every other child. Agents are independent: one pass serves them all.
        done = stopped | pending
        if running_at is None:
            if done:
                reset_children(children, done)
        else:
            for k in range(n):
                targets = done | (running & ~running_at[k])
                if targets:
                    halt_child(children[k], targets)
        if sequence:
            finish(index, agents, pending, stopped, running)
            return pending, stopped, running
        finish(index, agents, stopped, pending, running)
        return stopped, pending, running

    def halt(agents: int) -> None:
        reset_children(children, agents)

    return tick, halt


def build_parallel(node: CompiledNode, rt: Runtime):
    """Parallel: tick every child that has not completed yet; count successes and failures.

    Ports `success_count` (default -1) and `failure_count` (default 1);
    a negative count n means `children + 1 + n` (-1: all children).

    - Children are ticked in order; one that completed (SUCCESS or FAILURE)
      is not ticked again until the Parallel completes or is halted, and
      keeps its status.
    - After each child: SUCCESS once `success_count` children succeeded;
      FAILURE once exactly `failure_count` failed or success became impossible;
      either way the remaining children are not ticked, all children are
      reset (running ones halted) and the counts cleared.
    - Otherwise RUNNING.

        <Parallel success_count="1" failure_count="1"> <Track/> <Listen/> </Parallel>
    """
    index = node.index
    children = node.children
    n = len(children)
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children = rt.finish, rt.reset_children
    need_success = node.params["success_count_required"]
    # FAILURE when fewer than need_success children are left that could still
    # succeed, or when the failure count *equals* failure_count (BT.CPP compares
    # with ==, so failure_count="0" fails a Parallel whose first child is RUNNING
    # but not one whose first child failed).
    hopeless = n - need_success + 1
    failure_target = node.params["failure_count_required"]
    completed = [0] * n           # BT.CPP's completed_list_, per child
    successes = CountBuckets()
    failures = CountBuckets()

    def clear(agents: int) -> None:
        keep = ~agents
        for k in range(n):
            completed[k] &= keep
        successes.reset(agents)
        failures.reset(agents)

    def tick(agents: int):
        active = agents
        won = 0
        lost = 0
        for k in range(n):
            ticked = active & ~completed[k]
            if ticked:
                succeeded, failed, _ = child_ticks[k](ticked)
                done = succeeded | failed
                if done:
                    completed[k] |= done
                    successes.increment(succeeded)
                    failures.increment(failed)
            now_won = active & successes.at_least(need_success)
            if now_won:
                won |= now_won
                active ^= now_won
            now_lost = active & (failures.at_least(hopeless) | failures.exactly(failure_target))
            if now_lost:
                lost |= now_lost
                active ^= now_lost
            if not active:
                break
        done = won | lost
        if done:
            clear(done)
            reset_children(children, done)
        finish(index, agents, won, lost, active)
        return won, lost, active

    def halt(agents: int) -> None:
        clear(agents)
        reset_children(children, agents)

    return tick, halt


BUILDERS = {
    "Sequence": build_sequence,
    "SequenceWithMemory": build_sequence_with_memory,
    "ReactiveSequence": build_reactive_sequence,
    "Fallback": build_fallback,
    "ReactiveFallback": build_reactive_fallback,
    "Parallel": build_parallel,
}
