"""The leaves of the default AUV library: one implementation, every consumer.

The conditions and actions declared in `library/auv_default.yaml` are
implemented here once and used by the batched rollouts of the fitness and
by the rospy executive alike (docs/ARCHITECTURE.md: no second copy "for speed" or
"for tests"). Every leaf is vectorised: it reads an `Observation`
(`bt_synth.observation`, per-agent arrays) and answers for all agents of
the batch in a few numpy operations; there is no per-vehicle Python loop.

- `conditions`: the conditions, stateless functions observation -> bool;
- `actions`: the motion, engagement and safety-restoring actions;
- `search`: the cooperative searches (greedy lanes `Search`, shares of a
  partition `PartitionSearch`) and the lawnmower ("Z") search;
- `registry`: `default_registry()` binds every library node ID to its
  implementation through the engine's `LeafRegistry`.

After each tick, `finish_commands(observation)` must run before the
set-points are sent: the vehicles' own collision avoidance and bounded
turns apply to whatever the tree commanded.
"""

from bt_synth.leaves.actions import finish_commands
from bt_synth.leaves.registry import default_registry, missing_leaves

__all__ = ["default_registry", "finish_commands", "missing_leaves"]
