"""The built-in leaves Script, ScriptCondition, AlwaysSuccess and AlwaysFailure, and the
Precondition decorator (BehaviorTree.CPP 4.8): the nodes that run scripts, and the two
constant leaves BT.CPP registers next to them.

Their scripts were parsed when the tree was compiled (`script.py`); here
they run per agent on the blackboard scope the node sits in. Scripts are
for hand-written trees, not for the search's hot path, so they are
evaluated agent by agent; a node that nobody's script touches costs nothing.

- `Script`: runs `code`, returns SUCCESS.
- `ScriptCondition`: SUCCESS if `code`'s value is true, FAILURE if false
  (a string value is an error, as in BT.CPP).
- `Precondition`: while its child is not running, evaluates `if`; true:
  ticks the child (and keeps ticking it, without evaluating `if` again,
  until it completes); false: returns `else` without ticking the child.
  BT.CPP keeps the "child running" flag when the node is halted, and so
  does the engine: after a halt the child is ticked again without `if`.
"""

from __future__ import annotations

from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.controls import build_switch
from bt_synth.engine.runtime import Runtime
from bt_synth.engine.script import EngineError, Evaluator, ScriptRuntimeError, as_bool
from bt_synth.engine.status import FAILURE, RUNNING, SUCCESS

EVALUATOR = Evaluator()


def script_truth(script, scope, agent: int, label: str) -> bool:
    """The script's value for `agent` as BT.CPP's `cast<bool>()` reads it."""
    value = script.run(EVALUATOR, scope, agent, label)
    try:
        return as_bool(value)
    except ScriptRuntimeError as exc:
        raise EngineError(f"{label}: the script [{script.source}] for agent {agent} gives no "
                          f"bool: {exc}") from None


def build_script(node: CompiledNode, rt: Runtime, scope):
    """Script: run `code` for every ticked agent; SUCCESS.

        <Script code="visits += 1; mode := 'survey'"/>
    """
    index, script, label, indices = node.index, node.params["code"], node.label, rt.sets.indices
    finish = rt.finish

    def tick(agents: int):
        for agent in indices(agents):
            script.run(EVALUATOR, scope, int(agent), label)
        finish(index, agents, agents, 0, 0)
        return agents, 0, 0

    return tick, _no_halt


def build_script_condition(node: CompiledNode, rt: Runtime, scope):
    """ScriptCondition: SUCCESS where `code` is true, FAILURE where it is false.

        <ScriptCondition code="battery > 0.2 && mode == 'survey'"/>
    """
    index, script, label, indices = node.index, node.params["code"], node.label, rt.sets.indices
    finish = rt.finish

    def tick(agents: int):
        succeeded = 0
        for agent in indices(agents):
            agent = int(agent)
            if script_truth(script, scope, agent, label):
                succeeded |= 1 << agent
        failed = agents & ~succeeded
        finish(index, agents, succeeded, failed, 0)
        return succeeded, failed, 0

    return tick, _no_halt


def build_precondition(node: CompiledNode, rt: Runtime, scope):
    """Precondition: tick the child only where `if` is true; elsewhere return `else`.

        <Precondition if="depth < 50" else="FAILURE"> <Dive/> </Precondition>
    """
    index, script, label, indices = node.index, node.params["if"], node.label, rt.sets.indices
    otherwise = node.params["else"]
    (child,) = node.children
    child_tick = rt.tick_fns[child]
    reset_status, halt_child = rt.reset_status, rt.halt_child
    running_sets, success_sets, failure_sets = rt.running, rt.success, rt.failure
    child_running = [0]   # BT.CPP's _children_running, per agent

    def tick(agents: int):
        go = agents & child_running[0]
        for agent in indices(agents & ~go):
            agent = int(agent)
            if script_truth(script, scope, agent, label):
                go |= 1 << agent
        child_running[0] |= go
        refused = agents & ~go
        succeeded = failed = running = 0
        if go:
            succeeded, failed, running = child_tick(go)
            done = succeeded | failed  # a SKIPPED child keeps the flag, as in BT.CPP
            if done:
                reset_status(child, done)
                child_running[0] &= ~done
        if refused:
            if otherwise == SUCCESS:
                succeeded |= refused
            elif otherwise == FAILURE:
                failed |= refused
            elif otherwise == RUNNING:
                running |= refused
        # SKIPPED (from the child or from `else`) leaves this node's status as it was.
        stored = succeeded | failed | running
        keep = ~stored
        running_sets[index] = (running_sets[index] & keep) | running
        success_sets[index] = (success_sets[index] & keep) | succeeded
        failure_sets[index] = (failure_sets[index] & keep) | failed
        rt.log.append((index, agents, succeeded, failed))
        return succeeded, failed, running

    def halt(agents: int) -> None:
        halt_child(child, agents)

    return tick, halt


def build_constant(node: CompiledNode, rt: Runtime, scope):
    """AlwaysSuccess / AlwaysFailure: the same status for every ticked agent."""
    index, finish = node.index, rt.finish
    success = node.kind == "AlwaysSuccess"

    def tick(agents: int):
        if success:
            finish(index, agents, agents, 0, 0)
            return agents, 0, 0
        finish(index, agents, 0, agents, 0)
        return 0, agents, 0

    return tick, _no_halt


def _no_halt(agents: int) -> None:
    return None


BUILDERS = {
    **{f"Switch{cases}": build_switch for cases in range(2, 7)},
    "Script": build_script,
    "ScriptCondition": build_script_condition,
    "Precondition": build_precondition,
    "AlwaysSuccess": build_constant,
    "AlwaysFailure": build_constant,
}
