"""Decorators: Inverter, ForceSuccess, ForceFailure, Repeat, RetryUntilSuccessful,
Timeout, KeepRunningUntilFailure, RunOnce, Delay, and SubTree, with BehaviorTree.CPP
v4 semantics. A SKIPPED child makes every one of them return SKIPPED, except
KeepRunningUntilFailure, which returns RUNNING.

Every decorator resets its child to IDLE as soon as the child completes
(BT.CPP's `DecoratorNode::executeTick` does so for all of them), and a
halted decorator halts its child if it is RUNNING.

Two behaviours of BT.CPP 4.8 that its documentation does not spell out are
followed, and tested:

- `Repeat` and `RetryUntilSuccessful` loop inside one tick only while the
  child keeps completing after having been RUNNING; a child that completes
  in the very tick it was started makes the decorator return RUNNING and
  emit a wake-up instead (`tick_once` ticks again at once,
  `tick_exactly_once` returns RUNNING).
- `Timeout` with `msec="0"` never times out (BT.CPP starts no timer).

`Timeout` and `Delay` are clock-driven: the engine has no timer thread, so the deadline
(start of the first tick + msec) is checked at each tick against the time
passed to `tick`. At the first tick at or after the deadline the RUNNING
child is halted and Timeout returns FAILURE without ticking it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.masks import CountBuckets
from bt_synth.engine.runtime import NodeFns, Runtime


def build_inverter(node: CompiledNode, rt: Runtime) -> NodeFns:
    """Inverter: SUCCESS becomes FAILURE and FAILURE becomes SUCCESS; RUNNING passes.

        <Inverter> <IsObstacleAhead/> </Inverter>
    """
    return _build_mapping(node, rt, lambda s, f, r: (f, s, r))


def build_force_success(node: CompiledNode, rt: Runtime) -> NodeFns:
    """ForceSuccess: SUCCESS whenever the child completed; RUNNING passes.

        <ForceSuccess> <SendReport/> </ForceSuccess>
    """
    return _build_mapping(node, rt, lambda s, f, r: (s | f, 0, r))


def build_force_failure(node: CompiledNode, rt: Runtime) -> NodeFns:
    """ForceFailure: FAILURE whenever the child completed; RUNNING passes.

        <ForceFailure> <LogContact/> </ForceFailure>
    """
    return _build_mapping(node, rt, lambda s, f, r: (0, s | f, r))


def build_keep_running_until_failure(node: CompiledNode, rt: Runtime) -> NodeFns:
    """KeepRunningUntilFailure: RUNNING while the child succeeds or runs; FAILURE when it fails.

        <KeepRunningUntilFailure> <HoldStation/> </KeepRunningUntilFailure>
    """
    return _build_mapping(node, rt, lambda s, f, r: (0, f, s | r))


def build_subtree(node: CompiledNode, rt: Runtime) -> NodeFns:
    """SubTree: ticks the referenced tree, with its own blackboard scope; status passes through.

    Ports are remappings: `goal="{target}"` makes the subtree's `goal` the
    parent's `target`, `goal="5"` gives the subtree a literal, and
    `_autoremap="true"` maps every other (non-`_`) key to the parent's.

        <SubTree ID="Evade" range="{obstacle_range}" _autoremap="false"/>
    """
    return _build_mapping(node, rt, lambda s, f, r: (s, f, r))


def _build_mapping(node: CompiledNode, rt: Runtime,
                   mapping: Callable[[int, int, int], tuple[int, int, int]]) -> NodeFns:
    index = node.index
    (child,) = node.children
    child_tick = rt.tick_fns[child]
    finish, reset_status, halt_child = rt.finish, rt.reset_status, rt.halt_child
    skips = child_can_skip(node, rt)
    # A SKIPPED child: the decorator returns SKIPPED and keeps the RUNNING status it
    # set before ticking; KeepRunningUntilFailure returns that RUNNING status.
    skip_runs = node.kind == "KeepRunningUntilFailure"

    def tick(agents: int) -> tuple[int, int, int]:
        succeeded, failed, running = child_tick(agents)
        done = succeeded | failed
        skipped = agents & ~(done | running) if skips else 0
        if done:
            reset_status(child, done)
        succeeded, failed, running = mapping(succeeded, failed, running)
        if skipped:
            if skip_runs:
                running |= skipped
            else:
                finish(index, agents, succeeded, failed, running | skipped)
                return succeeded, failed, running
        finish(index, agents, succeeded, failed, running)
        return succeeded, failed, running

    def halt(agents: int) -> None:
        halt_child(child, agents)

    return tick, halt


def build_repeat(node: CompiledNode, rt: Runtime) -> NodeFns:
    """Repeat: tick the child again after each SUCCESS, `num_cycles` times in all.

    - Child FAILURE: return FAILURE, the cycle count restarts.
    - Child SUCCESS: count a cycle; after `num_cycles` return SUCCESS. Before
      that, tick the child again in the same tick if it had been RUNNING;
      if it completed in the tick it was started, return RUNNING (wake-up).
    - Child RUNNING: return RUNNING.
    - `num_cycles="-1"` repeats forever; `"0"` returns SUCCESS without ticking.
    - Halted: the count restarts and the child is halted.

        <Repeat num_cycles="3"> <DropBeacon/> </Repeat>
    """
    return _build_loop(node, rt, limit=node.params["num_cycles"], until_success=False)


def build_retry(node: CompiledNode, rt: Runtime) -> NodeFns:
    """RetryUntilSuccessful: tick the child again after each FAILURE, `num_attempts` in all.

    - Child SUCCESS: return SUCCESS, the attempt count restarts.
    - Child FAILURE: count an attempt; after `num_attempts` return FAILURE.
      Before that, retry in the same tick if the child had been RUNNING;
      if it failed in the tick it was started, return RUNNING (wake-up).
    - Child RUNNING: return RUNNING.
    - `num_attempts="-1"` retries forever; `"0"` returns FAILURE without ticking.
    - Halted: the count restarts and the child is halted.

        <RetryUntilSuccessful num_attempts="3"> <AcquireFix/> </RetryUntilSuccessful>
    """
    return _build_loop(node, rt, limit=node.params["num_attempts"], until_success=True)


def _build_loop(node: CompiledNode, rt: Runtime, *, limit: int, until_success: bool) -> NodeFns:
    index = node.index
    (child,) = node.children
    child_tick = rt.tick_fns[child]
    finish, reset_status, halt_child, idle = rt.finish, rt.reset_status, rt.halt_child, rt.idle
    counts = CountBuckets()
    forever = limit == -1
    skips = child_can_skip(node, rt)

    def tick(agents: int) -> tuple[int, int, int]:
        if not forever and limit <= 0:
            # BT.CPP's loop condition is false from the start: no child tick.
            if until_success:
                finish(index, agents, 0, agents, 0)
                return 0, agents, 0
            finish(index, agents, agents, 0, 0)
            return agents, 0, 0
        looping = agents
        running = 0
        ended = 0      # the status that ends the loop: SUCCESS for Retry, FAILURE for Repeat
        exhausted = 0  # the other one, once the limit is reached
        skipped_all = 0
        while looping:
            fresh = idle(child, looping)
            succeeded, failed, child_running = child_tick(looping)
            running |= child_running
            if skips:
                skipped = looping & ~(succeeded | failed | child_running)
                if skipped:
                    halt_child(child, skipped)
                    skipped_all |= skipped
            if until_success:
                stop, again = succeeded, failed
            else:
                stop, again = failed, succeeded
            if stop:
                counts.reset(stop)
                reset_status(child, stop)
                ended |= stop
            if not again:
                break
            reset_status(child, again)
            if forever:
                more = again
            else:
                counts.increment(again)
                reached = again & counts.at_least(limit)
                if reached:
                    counts.reset(reached)
                    exhausted |= reached
                more = again & ~reached
            paused = more & fresh
            if paused:
                rt.wake |= paused
                running |= paused
            looping = more & ~fresh
        if until_success:
            finish(index, agents, ended, exhausted, running | skipped_all)
            return ended, exhausted, running
        finish(index, agents, exhausted, ended, running | skipped_all)
        return exhausted, ended, running

    def halt(agents: int) -> None:
        counts.reset(agents)
        halt_child(child, agents)

    rt.memory[index] = lambda: counts
    return tick, halt


def _timed_child(child: int, rt: Runtime, started: list[int]) -> NodeFns:
    """The child of a decorator with a per-agent timer (Timeout, Delay): `started[0]` holds the armed agents.

    The tick function ticks the child on the agents given (none: all zero)
    and disarms the timer of every agent whose child completed, resetting
    the child's status there; the halt function disarms and halts.
    """
    child_tick, reset_status, halt_child = rt.tick_fns[child], rt.reset_status, rt.halt_child

    def tick_child(agents: int) -> tuple[int, int, int]:
        if not agents:
            return 0, 0, 0
        succeeded, failed, running = child_tick(agents)
        done = succeeded | failed
        if done:
            started[0] &= ~done
            reset_status(child, done)
        return succeeded, failed, running

    def halt(agents: int) -> None:
        started[0] &= ~agents
        halt_child(child, agents)

    return tick_child, halt


def build_timeout(node: CompiledNode, rt: Runtime) -> NodeFns:
    """Timeout: FAILURE if the child is still RUNNING `msec` milliseconds after the first tick.

    - First tick (for an agent): the deadline is set to now + msec.
    - A tick at or after the deadline: the child is halted and Timeout
      returns FAILURE without ticking it.
    - Otherwise the child is ticked and its status returned; when it
      completes, the deadline is dropped.
    - `msec="0"` never times out. Halted: the deadline is dropped.

        <Timeout msec="30000"> <TransitToWaypoint/> </Timeout>
    """
    index = node.index
    (child,) = node.children
    finish, halt_child = rt.finish, rt.halt_child
    sets = rt.sets
    limit = node.params["msec"] / 1000.0
    timed = node.params["msec"] > 0
    started = [0]
    start_time = np.zeros(sets.n_agents, dtype=np.float64)
    tick_child, halt = _timed_child(child, rt, started)

    def tick(agents: int) -> tuple[int, int, int]:
        now = rt.ctx.time
        expired = 0
        if timed:
            waiting = agents & started[0]
            if waiting:
                late = sets.from_bool(now - start_time >= limit)
                expired = waiting & late
            new = agents & ~started[0]
            if new:
                start_time[sets.to_bool(new)] = now
        started[0] |= agents
        if expired:
            halt_child(child, expired)
            started[0] &= ~expired
        succeeded, failed, running = tick_child(agents & ~expired)
        failed |= expired
        finish(index, agents, succeeded, failed, agents & ~(succeeded | failed))
        return succeeded, failed, running

    return tick, halt


def build_run_once(node: CompiledNode, rt: Runtime) -> NodeFns:
    """RunOnce: tick the child until it completes once; afterwards never again.

    - Until the child completes: its status is returned.
    - Afterwards: SKIPPED (`then_skip="true"`, the default) or the status the
      child completed with (`then_skip="false"`). A halt does not rearm it.

        <RunOnce> <Calibrate/> </RunOnce>
    """
    index = node.index
    (child,) = node.children
    child_tick = rt.tick_fns[child]
    finish, reset_status, halt_child = rt.finish, rt.reset_status, rt.halt_child
    then_skip = node.params["then_skip"]
    once_success = [0]
    once_failure = [0]

    def tick(agents: int) -> tuple[int, int, int]:
        done_before = agents & (once_success[0] | once_failure[0])
        fresh = agents & ~done_before
        succeeded = failed = running = 0
        if fresh:
            succeeded, failed, running = child_tick(fresh)
            done = succeeded | failed
            if done:
                once_success[0] |= succeeded
                once_failure[0] |= failed
                reset_status(child, done)
            finish(index, fresh, succeeded, failed, fresh & ~done)
        if done_before and not then_skip:
            again_s = done_before & once_success[0]
            again_f = done_before & once_failure[0]
            rt.finish(index, done_before, again_s, again_f, 0)
            succeeded |= again_s
            failed |= again_f
        return succeeded, failed, running

    def halt(agents: int) -> None:
        halt_child(child, agents)

    return tick, halt


def build_delay(node: CompiledNode, rt: Runtime) -> NodeFns:
    """Delay: RUNNING for `delay_msec` milliseconds of the tick clock, then tick the child.

    - First tick: the delay starts (now + delay_msec); RUNNING, the child is
      not ticked, even with delay_msec="0" (BT.CPP's timer fires later, on
      its own thread).
    - A tick at or after the end of the delay ticks the child and returns its
      status; when the child completes, the next tick starts a new delay.
    - Halted: the delay is dropped and the child halted.

        <Delay delay_msec="2000"> <Surface/> </Delay>
    """
    index = node.index
    (child,) = node.children
    finish = rt.finish
    sets = rt.sets
    length = node.params["delay_msec"] / 1000.0
    started = [0]
    start_time = np.zeros(sets.n_agents, dtype=np.float64)
    tick_child, halt = _timed_child(child, rt, started)

    def tick(agents: int) -> tuple[int, int, int]:
        now = rt.ctx.time
        new = agents & ~started[0]
        if new:
            start_time[sets.to_bool(new)] = now
            started[0] |= new
        waiting = agents & ~new
        ready = waiting & sets.from_bool(now - start_time >= length) if waiting else 0
        succeeded, failed, running = tick_child(ready)
        running |= agents & ~ready
        finish(index, agents, succeeded, failed, agents & ~(succeeded | failed))
        return succeeded, failed, running

    return tick, halt


def child_can_skip(node: CompiledNode, rt: Runtime) -> bool:
    """Whether the node's child can return SKIPPED (CompiledNode.can_skip, kept by the runtime)."""
    return any(rt.can_skip[c] for c in node.children)


BUILDERS = {
    "Inverter": build_inverter,
    "ForceSuccess": build_force_success,
    "ForceFailure": build_force_failure,
    "KeepRunningUntilFailure": build_keep_running_until_failure,
    "Repeat": build_repeat,
    "RetryUntilSuccessful": build_retry,
    "Timeout": build_timeout,
    "SubTree": build_subtree,
    "RunOnce": build_run_once,
    "Delay": build_delay,
}
