"""BehaviorTree.CPP 4.8's pre- and post-condition attributes, around any node's tick and halt.

Any node of a v4 tree may carry scripts as attributes; BT.CPP runs them in
`TreeNode::executeTick` and `haltNode`, and the engine wraps the node's
`(tick, halt)` closures the same way, only for nodes that have some:

- pre-conditions, in this order, where the node is IDLE when ticked:
  `_failureIf` true: FAILURE; `_successIf` true: SUCCESS; `_skipIf` true:
  SKIPPED; `_while` false: SKIPPED. The first that decides wins, and the
  node itself is not ticked. Where the node is RUNNING only `_while` is
  checked: false halts the node (running `_onHalted`) and returns SKIPPED.
  A node that shows SUCCESS or FAILURE when ticked checks none of them.
- post-conditions, after a tick (or a pre-condition) that gave SUCCESS or
  FAILURE: `_onSuccess` or `_onFailure`, then `_post`.
- `_onHalted` runs after the node's own halt.

SKIPPED leaves the node's status as it was, as BT.CPP's `executeTick`
does; a pre-condition's SUCCESS or FAILURE becomes the node's status.
"""

from __future__ import annotations

from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.runtime import Runtime
from bt_synth.engine.script_nodes import EVALUATOR, script_truth
from bt_synth.nodes import PRE_CONDITIONS


def wrap_conditions(node: CompiledNode, rt: Runtime, scope, tick, halt):
    """The node's `(tick, halt)` with its pre/post-condition scripts around them."""
    scripts = dict(node.conditions)
    if not scripts:
        return tick, halt
    index, label = node.index, node.label
    indices = rt.sets.indices
    running_sets = rt.running
    pre = [(name, scripts[name]) for name in PRE_CONDITIONS if name in scripts]
    while_script = scripts.get("_while")
    on_success, on_failure = scripts.get("_onSuccess"), scripts.get("_onFailure")
    always, on_halted = scripts.get("_post"), scripts.get("_onHalted")

    def run(script, agents: int) -> None:
        for agent in indices(agents):
            script.run(EVALUATOR, scope, int(agent), label)

    def decide(agents: int) -> tuple[int, int, int]:
        """(SUCCESS, FAILURE, SKIPPED) decided by pre-conditions for IDLE agents."""
        succeeded = failed = skipped = 0
        for agent in indices(agents):
            agent = int(agent)
            bit = 1 << agent
            for name, script in pre:
                truth = script_truth(script, scope, agent, label)
                if name == "_while":
                    if not truth:
                        skipped |= bit
                        break
                elif truth:
                    if name == "_failureIf":
                        failed |= bit
                    elif name == "_successIf":
                        succeeded |= bit
                    else:
                        skipped |= bit
                    break
        return succeeded, failed, skipped

    def wrapped_tick(agents: int):
        idle = rt.idle(index, agents)
        pre_s = pre_f = pre_skip = 0
        if idle:
            pre_s, pre_f, pre_skip = decide(idle)
        if while_script is not None:
            running = agents & running_sets[index]
            stop = 0
            for agent in indices(running):
                agent = int(agent)
                if not script_truth(while_script, scope, agent, label):
                    stop |= 1 << agent
            if stop:
                rt.halt_child(index, stop)    # haltNode: halt, _onHalted, status IDLE
                pre_skip |= stop
        decided = pre_s | pre_f
        rest = agents & ~(decided | pre_skip)
        succeeded = failed = running = 0
        if rest:
            succeeded, failed, running = tick(rest)
        if decided:
            rt.finish(index, decided, pre_s, pre_f, 0)
            succeeded |= pre_s
            failed |= pre_f
        if on_success is not None and succeeded:
            run(on_success, succeeded)
        if on_failure is not None and failed:
            run(on_failure, failed)
        if always is not None and (succeeded | failed):
            run(always, succeeded | failed)
        return succeeded, failed, running

    def wrapped_halt(agents: int) -> None:
        halt(agents)
        if on_halted is not None:
            run(on_halted, agents)

    return wrapped_tick, wrapped_halt
