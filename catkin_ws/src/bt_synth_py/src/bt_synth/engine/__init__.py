"""The batched behavior-tree engine: BehaviorTree.CPP v4 semantics for N agents at once.

One module per concept:

- `status`: BT.CPP status codes and `EngineError`;
- `masks`: agent sets as Python ints, conversions to numpy at the leaf boundary;
- `compiler`: the engine's node table for a `bt_synth.plan.TreePlan` (the
  checked expansion of a tree in BT.CPP uid order);
- `runtime`: per-node status sets and BT.CPP's halt/reset rules;
- `controls`, `decorators`, `script_nodes`: the built-in node types
  (BT.CPP v4's whole set, Script and Precondition included);
- `script`: BT.CPP's scripting language (parser and per-agent evaluator);
- `conditions`: the pre/post-condition attributes (`_skipIf`, `_onSuccess`, ...);
- `leaves`: `LeafRegistry`, the leaf interface, `Ports`, `TickContext`;
- `blackboard`: per-agent blackboards with SubTree scoping and remapping;
- `instance`: `compile_tree(tree, catalogue=..., leaves=...)` -> `CompiledTree`,
  and `TreeInstance`, the compiled tree running for a batch;
- `results`: `TickResult`, what a tick reports.

Typical use:

    leaves = LeafRegistry()
    leaves.register("InRange", tick=lambda agents, ctx, ports: ctx.observations < ports["range"])
    compiled = compile_tree(tree, catalogue=catalogue, leaves=leaves)
    fleet = compiled.instantiate(n_agents=64)
    result = fleet.tick_once(time=0.0, observations=ranges)
    result.root_status        # (64,) uint8, BT.CPP codes
"""

from bt_synth.engine.blackboard import BlackboardScope, Entry
from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.instance import CompiledTree, TreeInstance, compile_tree
from bt_synth.engine.leaves import LeafRegistry, LeafSetup, Ports, TickContext
from bt_synth.engine.results import TickResult
from bt_synth.engine.status import FAILURE, IDLE, RUNNING, SKIPPED, STATUS_NAMES, SUCCESS, EngineError, status_name
from bt_synth.plan import PortBinding

__all__ = [
    "IDLE", "RUNNING", "SUCCESS", "FAILURE", "SKIPPED", "STATUS_NAMES", "status_name",
    "EngineError", "compile_tree", "CompiledTree", "CompiledNode", "PortBinding", "TreeInstance",
    "TickResult", "LeafRegistry", "LeafSetup", "Ports", "TickContext", "BlackboardScope", "Entry",
]
