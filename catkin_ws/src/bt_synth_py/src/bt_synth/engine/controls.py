"""Control nodes: Sequence, SequenceWithMemory, ReactiveSequence, Fallback,
ReactiveFallback, Parallel, ParallelAll, IfThenElse, WhileDoElse and
Switch2..Switch6, with BehaviorTree.CPP v4 (4.8) semantics.

A child may return SKIPPED (see `status.py`); a tick function then leaves
that agent out of all three result sets. Controls follow BT.CPP: a
sequence or fallback moves past a skipped child and returns SKIPPED only
if every child skipped (keeping the RUNNING status it set when ticked);
a Parallel counts skipped children towards success when success_count is
negative. Trees without any node that can skip (`CompiledNode.can_skip`)
run exactly the code paths they ran before.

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

from bt_synth.engine.blackboard import BlackboardScope
from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.masks import AgentSets, CountBuckets
from bt_synth.engine.runtime import NodeFns, Runtime
from bt_synth.engine.script import EMPTY, FLT_EPSILON, entry_value, from_chars_double, to_string
from bt_synth.engine.status import EngineError
from bt_synth.literals import LiteralError, from_chars_long


def build_sequence(node: CompiledNode, rt: Runtime) -> NodeFns:
    """Sequence: tick children in order; resume at a RUNNING child.

    - A child RUNNING: return RUNNING; the next tick resumes at that child.
    - A child FAILURE: reset (halt) all children, return FAILURE; restart at 0.
    - All children SUCCESS: reset all children, return SUCCESS.
    - Halted: halt the running child, reset all children, restart at 0.

        <Sequence> <IsTargetKnown/> <Pursue/> </Sequence>
    """
    return _build_resuming(node, rt, sequence=True)


def build_fallback(node: CompiledNode, rt: Runtime) -> NodeFns:
    """Fallback: tick children in order until one succeeds; resume at a RUNNING child.

    - A child RUNNING: return RUNNING; the next tick resumes at that child.
    - A child SUCCESS: reset all children, return SUCCESS; restart at 0.
    - All children FAILURE: reset all children, return FAILURE.
    - Halted: halt the running child, reset all children, restart at 0.

        <Fallback> <IsSafe/> <Evade/> </Fallback>
    """
    return _build_resuming(node, rt, sequence=False)


def _build_resuming(node: CompiledNode, rt: Runtime, *, sequence: bool) -> NodeFns:
    index = node.index
    children = node.children
    n = len(children)
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children = rt.finish, rt.reset_children
    # at[k]: agents whose next tick of this node starts at child k.
    at = [0] * n
    at[0] = rt.sets.all
    skips = any(rt.can_skip[c] for c in children)
    skipped_counts = CountBuckets()   # BT.CPP's skipped_count_
    idle = rt.idle

    def tick(agents: int) -> tuple[int, int, int]:
        carry = 0          # agents moving on to child k in this tick
        running = 0
        stopped = 0        # FAILURE for a sequence, SUCCESS for a fallback
        if skips:
            fresh = idle(index, agents)
            if fresh:
                skipped_counts.reset(fresh)
        for k in range(n):
            ticked = (agents & at[k]) | carry
            if not ticked:
                continue
            succeeded, failed, child_running = child_ticks[k](ticked)
            if sequence:
                carry, stop = succeeded, failed
            else:
                carry, stop = failed, succeeded
            if skips:
                skipped = ticked & ~(succeeded | failed | child_running)
                if skipped:
                    skipped_counts.increment(skipped)
                    carry |= skipped
            at[k] = (at[k] & ~ticked) | child_running
            running |= child_running
            stopped |= stop
        # Agents that completed (either way) reset every child and restart at 0.
        # Agents are independent, so one reset at the end serves them all.
        done = stopped | carry
        if done:
            reset_children(children, done)
            at[0] |= done
        if skips and carry:
            # Every child skipped: SKIPPED, and the status stays RUNNING.
            all_skipped = carry & skipped_counts.exactly(n)
            skipped_counts.reset(carry)
            if all_skipped:
                carry &= ~all_skipped
                if sequence:
                    finish(index, agents, carry, stopped, running | all_skipped)
                    return carry, stopped, running
                finish(index, agents, stopped, carry, running | all_skipped)
                return stopped, carry, running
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
        skipped_counts.reset(agents)
        reset_children(children, agents)

    rt.memory[index] = lambda: at
    return tick, halt


def build_sequence_with_memory(node: CompiledNode, rt: Runtime) -> NodeFns:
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
    skips = any(rt.can_skip[c] for c in children)
    skipped_counts = CountBuckets()   # BT.CPP's skipped_count_

    def tick(agents: int) -> tuple[int, int, int]:
        carry = 0
        running = 0
        failed_at = [0] * n
        paused_at = [0] * n   # agents to resume at child k on the next tick
        skipped = 0
        if skips:
            fresh_node = idle(index, agents)
            if fresh_node:
                skipped_counts.reset(fresh_node)
        for k in range(n):
            ticked = (agents & at[k]) | carry
            if not ticked:
                continue
            fresh = idle(children[k], ticked) if k < last else 0
            succeeded, failed, child_running = child_ticks[k](ticked)
            if skips:
                skipped = ticked & ~(succeeded | failed | child_running)
                if skipped:
                    skipped_counts.increment(skipped)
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
            carry = succeeded | skipped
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
            if skips:
                all_skipped = carry & skipped_counts.exactly(n)
                skipped_counts.reset(carry)
                if all_skipped:
                    carry &= ~all_skipped
                    finish(index, agents, carry, failures, running | all_skipped)
                    return carry, failures, running
        finish(index, agents, carry, failures, running)
        return carry, failures, running

    def halt(agents: int) -> None:
        reset_children(children, agents)

    rt.memory[index] = lambda: at
    return tick, halt


def build_reactive_sequence(node: CompiledNode, rt: Runtime) -> NodeFns:
    """ReactiveSequence: tick every child from the first, every tick.

    - A child RUNNING: halt every other child (earlier ones that succeeded
      this tick are reset to IDLE), return RUNNING.
    - A child FAILURE: reset all children, return FAILURE.
    - All children SUCCESS: reset all children, return SUCCESS.
    - Halted: halt the running child, reset all children.

        <ReactiveSequence> <BatteryOk/> <Patrol/> </ReactiveSequence>
    """
    return _build_reactive(node, rt, sequence=True)


def build_reactive_fallback(node: CompiledNode, rt: Runtime) -> NodeFns:
    """ReactiveFallback: tick every child from the first, every tick, until one succeeds.

    - A child RUNNING: halt every other child, return RUNNING.
    - A child SUCCESS: reset all children, return SUCCESS.
    - All children FAILURE: reset all children, return FAILURE.
    - Halted: halt the running child, reset all children.

        <ReactiveFallback> <IsClear/> <Evade/> </ReactiveFallback>
    """
    return _build_reactive(node, rt, sequence=False)


def _build_reactive(node: CompiledNode, rt: Runtime, *, sequence: bool) -> NodeFns:
    index = node.index
    children = node.children
    n = len(children)
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children, halt_child = rt.finish, rt.reset_children, rt.halt_child
    skips = any(rt.can_skip[c] for c in children)

    def tick(agents: int) -> tuple[int, int, int]:
        pending = agents
        running = 0
        stopped = 0
        running_at = None
        unskipped = 0     # agents for which some child did not skip
        for k in range(n):
            ticked = pending
            succeeded, failed, child_running = child_ticks[k](ticked)
            if child_running:
                running |= child_running
                if running_at is None:
                    running_at = [0] * n
                running_at[k] = child_running
            if sequence:
                pending, stop = succeeded, failed
            else:
                pending, stop = failed, succeeded
            if skips:
                completed = succeeded | failed | child_running
                unskipped |= completed
                skipped = ticked & ~completed
                if skipped:
                    halt_child(children[k], skipped)
                    pending |= skipped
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
        if skips and pending & ~unskipped:
            all_skipped = pending & ~unskipped
            pending &= unskipped
            if sequence:
                finish(index, agents, pending, stopped, running | all_skipped)
                return pending, stopped, running
            finish(index, agents, stopped, pending, running | all_skipped)
            return stopped, pending, running
        if sequence:
            finish(index, agents, pending, stopped, running)
            return pending, stopped, running
        finish(index, agents, stopped, pending, running)
        return stopped, pending, running

    def halt(agents: int) -> None:
        reset_children(children, agents)

    return tick, halt


def build_parallel(node: CompiledNode, rt: Runtime) -> NodeFns:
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

    skips = any(rt.can_skip[c] for c in children)
    count_skips = skips and node.params["success_count"] < 0

    def tick(agents: int) -> tuple[int, int, int]:
        active = agents
        won = 0
        lost = 0
        skipped_counts = CountBuckets() if skips else None
        if count_skips:
            # success_count < 0: skipped children count towards success (this tick only).
            success_or_skip = CountBuckets()
            success_or_skip.buckets = dict(successes.buckets)
        for k in range(n):
            ticked = active & ~completed[k]
            if ticked:
                succeeded, failed, child_running = child_ticks[k](ticked)
                done = succeeded | failed
                if done:
                    completed[k] |= done
                    successes.increment(succeeded)
                    failures.increment(failed)
                if skips:
                    skipped = ticked & ~(done | child_running)
                    if skipped:
                        assert skipped_counts is not None   # made whenever skips
                        skipped_counts.increment(skipped)
                    if count_skips:
                        success_or_skip.increment(succeeded | skipped)
            now_won = active & successes.at_least(need_success)
            if count_skips:
                now_won |= active & success_or_skip.at_least(need_success)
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
        if skips and active:
            assert skipped_counts is not None
            all_skipped = active & skipped_counts.exactly(n)
            if all_skipped:
                finish(index, agents, won, lost, active)
                return won, lost, active & ~all_skipped
        finish(index, agents, won, lost, active)
        return won, lost, active

    def halt(agents: int) -> None:
        clear(agents)
        reset_children(children, agents)

    return tick, halt


def build_if_then_else(node: CompiledNode, rt: Runtime) -> NodeFns:
    """IfThenElse: the first child chooses; the second (SUCCESS) or third (FAILURE) runs.

    - The condition RUNNING: return RUNNING (ticked again next tick).
    - The condition SUCCESS: tick the second child; FAILURE: the third, or,
      with two children, return FAILURE (the condition keeps its status).
    - The chosen branch is ticked on the following ticks, without the
      condition, until it completes; then every child is reset.
    - Halted: the choice is forgotten. A SKIPPED condition is an error, as
      in BT.CPP.

        <IfThenElse> <IsTargetKnown/> <Pursue/> <Search/> </IfThenElse>
    """
    index = node.index
    children = node.children
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children = rt.finish, rt.reset_children
    has_else = len(children) == 3
    branch = [0, 0, 0]   # agents committed to child 1 / child 2 (index 0 unused)

    def tick(agents: int) -> tuple[int, int, int]:
        deciding = agents & ~(branch[1] | branch[2])
        succeeded = failed = running = 0
        if deciding:
            s, f, r = child_ticks[0](deciding)
            skipped = deciding & ~(s | f | r)
            if skipped:
                raise EngineError(f"{node.label}: its condition returned SKIPPED for "
                                  f"{rt.sets.describe(skipped)} (BT.CPP throws here)")
            running |= r
            branch[1] |= s
            if has_else:
                branch[2] |= f
            else:
                failed |= f
        for k in (1, 2):
            ticked = agents & branch[k]
            if ticked:
                s, f, r = child_ticks[k](ticked)
                running |= r
                done = ticked & ~r
                succeeded |= s
                failed |= f
                if done:
                    reset_children(children, done)
                    branch[k] &= ~done
        finish(index, agents, succeeded, failed, agents & ~(succeeded | failed))
        return succeeded, failed, running

    def halt(agents: int) -> None:
        branch[1] &= ~agents
        branch[2] &= ~agents
        reset_children(children, agents)

    return tick, halt


def build_while_do_else(node: CompiledNode, rt: Runtime) -> NodeFns:
    """WhileDoElse: the first child is ticked every tick and chooses the branch.

    - The condition RUNNING: return RUNNING.
    - SUCCESS: halt the third child, tick the second; FAILURE: halt the
      second, tick the third (with two children: return FAILURE).
    - The branch RUNNING: return RUNNING; otherwise reset every child and
      return the branch's status. A SKIPPED condition is an error, as in BT.CPP.

        <WhileDoElse> <IsBatteryOk/> <Survey/> <ReturnHome/> </WhileDoElse>
    """
    index = node.index
    children = node.children
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children, halt_child = rt.finish, rt.reset_children, rt.halt_child
    has_else = len(children) == 3

    def tick(agents: int) -> tuple[int, int, int]:
        s, f, r = child_ticks[0](agents)
        skipped = agents & ~(s | f | r)
        if skipped:
            raise EngineError(f"{node.label}: its condition returned SKIPPED for "
                              f"{rt.sets.describe(skipped)} (BT.CPP throws here)")
        succeeded = failed = 0
        running = r
        branches: tuple[tuple[int, int], ...] = ((1, s),)
        if has_else:
            if s:
                halt_child(children[2], s)
            if f:
                halt_child(children[1], f)
            branches = ((1, s), (2, f))
        else:
            failed = f
        for k, ticked in branches:
            if ticked:
                bs, bf, br = child_ticks[k](ticked)
                succeeded |= bs
                failed |= bf
                running |= br
        done = agents & ~running
        if done:
            reset_children(children, done)
        finish(index, agents, succeeded, failed, agents & ~(succeeded | failed))
        return succeeded, failed, running

    def halt(agents: int) -> None:
        reset_children(children, agents)

    return tick, halt


def build_switch(node: CompiledNode, rt: Runtime, scope: BlackboardScope) -> NodeFns:
    """SwitchN: tick the child of the first case equal to `variable`, else the last child.

    `variable` and `case_i` are literals or `{key}`s, read per agent at every
    tick. Equal means, as in BT.CPP: the same text, or both read as the same
    integer (std::from_chars), or both as numbers within float epsilon. A
    missing `variable` key selects the default child. A child that was
    running and is no longer selected is halted.

        <Switch2 variable="{mode}" case_1="survey" case_2="return">
          <Survey/> <ReturnHome/> <Hold/>
        </Switch2>
    """
    index = node.index
    children = node.children
    n_cases = len(children) - 1
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    reset_children, halt_child = rt.reset_children, rt.halt_child
    params = node.params
    sources = [params["variable"]] + [params[f"case_{i}"] for i in range(1, n_cases + 1)]
    running_at = [0] * len(children)

    def tick(agents: int) -> tuple[int, int, int]:
        texts = [switch_texts(source, scope, agents, rt.sets) for source in sources]
        chosen = [0] * len(children)
        for agent in rt.sets.indices(agents):
            agent = int(agent)
            match = n_cases
            variable = texts[0].get(agent)
            if variable is not None:
                for k in range(n_cases):
                    case = texts[k + 1].get(agent)
                    if case is not None and strings_match(variable, case):
                        match = k
                        break
            chosen[match] |= 1 << agent
        succeeded = failed = running = 0
        for k, ticked in enumerate(chosen):
            was = running_at[k] & agents & ~ticked
            if was:
                halt_child(children[k], was)
                running_at[k] &= ~was
        for k, ticked in enumerate(chosen):
            if not ticked:
                continue
            s, f, r = child_ticks[k](ticked)
            skipped = ticked & ~(s | f | r)
            running_at[k] = (running_at[k] & ~ticked) | r
            done = s | f
            if done:
                reset_children(children, done)
            succeeded |= s
            failed |= f
            running |= r
            if skipped:
                running_at[k] &= ~skipped
        # BT.CPP's Switch never sets its own status before returning: a SKIPPED
        # child leaves it as it was.
        stored = succeeded | failed | running
        keep = ~stored
        rt.running[index] = (rt.running[index] & keep) | running
        rt.success[index] = (rt.success[index] & keep) | succeeded
        rt.failure[index] = (rt.failure[index] & keep) | failed
        rt.log.append((index, agents, succeeded, failed))
        return succeeded, failed, running

    def halt(agents: int) -> None:
        for k in range(len(children)):
            running_at[k] &= ~agents
        reset_children(children, agents)

    return tick, halt


def switch_texts(source: tuple[str, str], scope: BlackboardScope, agents: int,
                 sets: AgentSets) -> dict[int, str]:
    """Per agent, the text of a Switch port (absent where its key has no value)."""
    kind, value = source
    indices = [int(a) for a in sets.indices(agents)]
    if kind == "text":
        return {agent: value for agent in indices}
    entry = scope.find(value)
    out: dict[int, str] = {}
    if entry is None:
        return out
    for agent in indices:
        item = entry_value(entry, agent)
        if item is not EMPTY:
            out[agent] = to_string(item)
    return out


def strings_match(left: str, right: str) -> bool:
    """BT.CPP's Switch comparison: same text, same integer, or numbers within float epsilon."""
    if left == right:
        return True
    lint, rint = _from_chars_int(left), _from_chars_int(right)
    if lint is not None and rint is not None and lint == rint:
        return True
    lreal, rreal = from_chars_double(left), from_chars_double(right)
    return lreal is not None and rreal is not None and abs(lreal - rreal) <= FLT_EPSILON


def _from_chars_int(text: str) -> int | None:
    """std::from_chars into a C++ int: the leading integer, None if none or out of range."""
    try:
        value, _ = from_chars_long(text)
    except LiteralError:
        return None
    return value if -(1 << 31) <= value < (1 << 31) else None


def build_parallel_all(node: CompiledNode, rt: Runtime) -> NodeFns:
    """ParallelAll: tick every child until each has completed once; then decide.

    Port `max_failures` (default 1; negative n means children + 1 + n).
    A completed child is not ticked again. When every child has completed
    (or was skipped this tick), running children are halted, every child is
    reset, and the result is FAILURE if at least max_failures children
    failed, else SUCCESS. SKIPPED if every child was skipped.

        <ParallelAll max_failures="1"> <Track/> <Report/> </ParallelAll>
    """
    index = node.index
    children = node.children
    n = len(children)
    child_ticks = tuple(rt.tick_fns[c] for c in children)
    finish, reset_children = rt.finish, rt.reset_children
    threshold = node.params["max_failures_required"]
    completed = [0] * n
    failures = CountBuckets()

    def tick(agents: int) -> tuple[int, int, int]:
        skips = CountBuckets()
        for k in range(n):
            ticked = agents & ~completed[k]
            if not ticked:
                continue
            s, f, r = child_ticks[k](ticked)
            completed[k] |= s | f
            failures.increment(f)
            skips.increment(ticked & ~(s | f | r))
        skipped_all = agents & skips.exactly(n) if n else 0
        done_count = CountBuckets()
        for k in range(n):
            done_count.increment(completed[k] & agents)
        done = 0
        for count, members in list(skips.buckets.items()):
            done |= members & done_count.at_least(n - count)
        done |= agents & done_count.at_least(n)
        done &= ~skipped_all
        succeeded = failed = 0
        if done:
            reset_children(children, done)
            failed = done & failures.at_least(threshold) if threshold > 0 else done
            succeeded = done & ~failed
            for k in range(n):
                completed[k] &= ~done
            failures.reset(done)
        running = agents & ~(done | skipped_all)
        finish(index, agents, succeeded, failed, running | skipped_all)
        return succeeded, failed, running

    def halt(agents: int) -> None:
        for k in range(n):
            completed[k] &= ~agents
        failures.reset(agents)
        reset_children(children, agents)

    return tick, halt


BUILDERS = {
    "Sequence": build_sequence,
    "SequenceWithMemory": build_sequence_with_memory,
    "ReactiveSequence": build_reactive_sequence,
    "Fallback": build_fallback,
    "ReactiveFallback": build_reactive_fallback,
    "Parallel": build_parallel,
    "ParallelAll": build_parallel_all,
    "IfThenElse": build_if_then_else,
    "WhileDoElse": build_while_do_else,
}
