"""Conditions and actions: how leaf implementations plug into the engine.

The engine knows nothing about AUVs. A mission model (or a test) registers,
per node ID, code that ticks *all the agents of a batch at once*:

    registry = LeafRegistry()

    def in_pursue_range(agents, ctx, ports):
        # agents: bool (N,) - the agents ticking this node now
        # ports["range"]: a float literal, or an (N,) array for "{key}"
        return ctx.observations.target_distance < ports["range"]   # bool (N,)

    registry.register("InPursueRange", tick=in_pursue_range)

A tick function returns the status of the ticked agents as one of:

- an `int` status code (SUCCESS, FAILURE or RUNNING) for all of them;
- a `bool` array of shape (N,): True is SUCCESS, False is FAILURE
  (the natural result of a vectorised condition); a plain `bool` likewise;
- an integer array of shape (N,) of status codes.

Only the entries of ticked agents are read. Returning IDLE (or anything
else) for a ticked agent is an `EngineError` naming the node and agents.

Stateful leaves (an action that remembers when it started, a scripted
test leaf) register a *factory* instead: `register_factory(id, factory)`
calls `factory(setup)` once per node of the tree when a `TreeInstance` is
made (like BT.CPP constructs one object per XML element), and the object
it returns provides

- `tick(agents, ctx, ports)`, or `on_start` and `on_running` with the same
  arguments (BT.CPP's StatefulActionNode: `on_start` gets the agents for
  which the node was IDLE, `on_running` those for which it was RUNNING;
  where it still shows SUCCESS or FAILURE, that status is returned without
  calling either);
- optionally `halt(agents, ctx, ports)`, called with the agents for which
  the node was RUNNING when a parent halted it.

`ports` is a `Ports` mapping: literals as parsed Python values, `{key}`
inputs as read-only (N,) arrays of the current blackboard values, and
`ports.write(name, values, agents=mask)` for output ports. `ctx` is the
`TickContext` of the tick: `time` (seconds, the clock Timeout uses too),
`observations` (whatever the caller passed to `tick`), `blackboard` (the
root scope), `n_agents` and `tick_index`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np

from bt_synth.engine.blackboard import BlackboardScope, Entry
from bt_synth.engine.compiler import CompiledNode
from bt_synth.engine.runtime import NodeFns, Runtime, TickContext
from bt_synth.engine.status import FAILURE, RUNNING, SUCCESS, EngineError, status_name
from bt_synth.nodes import PortSpec
from bt_synth.plan import PortBinding

LeafTick = Callable[[np.ndarray, "TickContext", "Ports"], object]


@dataclass(frozen=True)
class LeafSetup:
    """What a leaf factory gets for the node it makes an object for.

    `blackboard` is the scope the node's ports resolve in (the main tree's,
    or that of the SubTree instance the node sits in).
    """

    node: CompiledNode
    n_agents: int
    blackboard: BlackboardScope

    @property
    def ports(self) -> tuple[PortBinding, ...]:
        return self.node.ports


class TickingLeaf(Protocol):
    """A leaf object with a single tick."""

    def tick(self, agents: np.ndarray, ctx: TickContext, ports: Ports, /) -> object: ...


class SplitLeaf(Protocol):
    """A leaf object with BT.CPP's StatefulActionNode split."""

    def on_start(self, agents: np.ndarray, ctx: TickContext, ports: Ports, /) -> object: ...

    def on_running(self, agents: np.ndarray, ctx: TickContext, ports: Ports, /) -> object: ...


class _FunctionLeaf:
    """Adapter: tick/halt functions shared by every node of one ID."""

    __slots__ = ("tick", "halt")

    def __init__(self, tick: LeafTick, halt: LeafTick | None):
        self.tick = tick
        self.halt = halt


class LeafRegistry:
    """Node ID -> leaf implementation. One registry serves many compiled trees."""

    def __init__(self) -> None:
        self._factories: dict[str, Callable[[LeafSetup], object]] = {}

    def register(self, node_id: str, *, tick: LeafTick, halt: LeafTick | None = None) -> None:
        """Register stateless functions `tick(agents, ctx, ports)` (and `halt`) for `node_id`."""
        if not callable(tick) or (halt is not None and not callable(halt)):
            raise TypeError(f"leaf '{node_id}': tick and halt must be callables")
        leaf = _FunctionLeaf(tick, halt)
        self._add(node_id, lambda setup: leaf)

    def register_factory(self, node_id: str, factory: Callable[[LeafSetup], object]) -> None:
        """Register `factory(setup) -> leaf object`, called once per node of each instance."""
        if not callable(factory):
            raise TypeError(f"leaf '{node_id}': the factory must be callable")
        self._add(node_id, factory)

    def _add(self, node_id: str, factory) -> None:
        if node_id in self._factories:
            raise ValueError(f"leaf '{node_id}' is already registered")
        self._factories[node_id] = factory

    def __contains__(self, node_id: str) -> bool:
        return node_id in self._factories

    @property
    def ids(self) -> list[str]:
        return sorted(self._factories)

    def create(self, setup: LeafSetup) -> object:
        leaf = self._factories[setup.node.id](setup)
        has_tick = callable(getattr(leaf, "tick", None))
        has_split = callable(getattr(leaf, "on_start", None)) and \
            callable(getattr(leaf, "on_running", None))
        if not (has_tick or has_split):
            raise TypeError(f"leaf '{setup.node.id}': the factory returned {type(leaf).__name__}, "
                            "which has neither tick() nor on_start()/on_running()")
        return leaf


class Ports(Mapping):
    """The ports of one leaf node, resolved against its blackboard scope."""

    __slots__ = ("_label", "_literals", "_inputs", "_outputs", "agents", "literal_key", "scalar_key")

    def __init__(self, label: str, literals: dict[str, object],
                 inputs: dict[str, tuple[Entry, PortSpec]], outputs: dict[str, Entry]):
        self._label = label
        self._literals = literals
        self._inputs = inputs
        self._outputs = outputs
        self.agents: np.ndarray | None = None  # set by the engine before each call
        # What the port values are, as a hashable key, when they are all literals (None when
        # some port reads the blackboard): two nodes with equal keys read equal values. A
        # per-agent array stands for itself (it lives, read-only, as long as its instance).
        self.literal_key = None if inputs else _literal_key(literals)
        # The same when no literal is a per-agent array: then the values mean the same for any
        # batch of agents, so an answer worked out for a larger batch holds for this one.
        self.scalar_key = (None if self.literal_key is None
                           or any(isinstance(value, np.ndarray) for value in literals.values())
                           else self.literal_key)

    def __getitem__(self, name: str):
        try:
            return self._literals[name]
        except KeyError:
            pass
        try:
            entry, spec = self._inputs[name]
        except KeyError:
            raise KeyError(f"{self._label} has no input port '{name}'") from None
        agents = self.agents
        if agents is None:
            raise EngineError(f"{self._label}: input port '{name}' read outside a tick")
        return entry.read(spec, agents, self._label)

    def __iter__(self) -> Iterator[str]:
        yield from self._literals
        yield from self._inputs

    def __len__(self) -> int:
        return len(self._literals) + len(self._inputs)

    def key_of(self, name: str) -> str | None:
        """The blackboard key behind port `name`, None for a literal."""
        if name in self._inputs:
            return self._inputs[name][0].key
        if name in self._outputs:
            return self._outputs[name].key
        return None

    def write(self, name: str, values, *, agents: np.ndarray) -> None:
        """Write an output port for `agents` (bool (N,)); `values` is a scalar or (N,) array."""
        try:
            entry = self._outputs[name]
        except KeyError:
            raise EngineError(f"{self._label} has no output port '{name}'") from None
        entry.write(values, np.asarray(agents, dtype=bool))


def _literal_key(literals: dict[str, object]):
    key = tuple((name, ("array", id(value)) if isinstance(value, np.ndarray) else (type(value).__name__, value))
                for name, value in sorted(literals.items()))
    try:
        hash(key)
    except TypeError:
        return None
    return key


def make_ports(node: CompiledNode, scope: BlackboardScope, per_agent: dict | None = None,
               n_agents: int | None = None) -> Ports:
    """The node's `Ports`; `per_agent` ({port: (n_agents,) array}) replaces literals by per-agent values."""
    literals: dict[str, object] = {}
    inputs: dict[str, tuple[Entry, PortSpec]] = {}
    outputs: dict[str, Entry] = {}
    per_agent = per_agent or {}
    unknown = set(per_agent) - {b.name for b in node.ports if b.key is None}
    if unknown:
        raise EngineError(f"{node.label}: per-agent values for ports that are not literals: "
                          + ", ".join(sorted(unknown)))
    for binding in node.ports:
        if binding.key is None:
            if binding.name in per_agent:
                values = np.asarray(per_agent[binding.name])
                if values.shape != (n_agents,):
                    raise EngineError(f"{node.label}: per-agent values of port '{binding.name}' have shape "
                                      f"{values.shape}, expected ({n_agents},)")
                values = values.view()
                values.flags.writeable = False
                literals[binding.name] = values
            else:
                literals[binding.name] = binding.value
            continue
        entry = scope.entry(binding.key)
        entry.declare(binding.spec.type)
        if binding.spec.direction in ("input", "inout"):
            inputs[binding.name] = (entry, binding.spec)
        if binding.spec.direction in ("output", "inout"):
            outputs[binding.name] = entry
    return Ports(node.label, literals, inputs, outputs)


def build_leaf(node: CompiledNode, rt: Runtime, leaf: object, ports: Ports) -> NodeFns:
    """The tick/halt closures of one leaf node around its implementation object."""
    index = node.index
    sets = rt.sets
    to_bool = sets.to_bool
    bool_cache = sets.bool_cache
    running_sets, success_sets, failure_sets = rt.running, rt.success, rt.failure
    log_append = rt.log.append
    label = node.label
    split = callable(getattr(leaf, "on_start", None)) and callable(getattr(leaf, "on_running", None))
    leaf_halt = getattr(leaf, "halt", None)
    shape = (sets.n_agents,)
    single = sets.n_agents == 1

    def results(value, agents: int) -> tuple[int, int, int]:   # value: what the leaf returned
        # Fast paths first: a status code, then a bool array (a condition's result).
        kind = type(value)
        if kind is int:
            if value == SUCCESS:
                return agents, 0, 0
            if value == FAILURE:
                return 0, agents, 0
            if value == RUNNING:
                return 0, 0, agents
        elif kind is np.ndarray and value.shape == shape:
            char = value.dtype.char
            if char == "?":
                if single:
                    return (agents, 0, 0) if value[0] else (0, agents, 0)
                succeeded = sets.from_bool(value) & agents
                return succeeded, agents & ~succeeded, 0
            if char == "B" or char == "b":
                s, f, r = sets.split_statuses(value)
                s &= agents
                f &= agents
                r &= agents
                if (s | f | r) == agents:
                    return s, f, r
        return _result_sets(value, agents, sets, label)

    def store(agents: int, succeeded: int, failed: int, running: int) -> None:
        keep = ~agents
        running_sets[index] = (running_sets[index] & keep) | running
        success_sets[index] = (success_sets[index] & keep) | succeeded
        failure_sets[index] = (failure_sets[index] & keep) | failed
        log_append((index, agents, succeeded, failed))

    if split:
        split_leaf = cast(SplitLeaf, leaf)   # `split` checked that it has both
        on_start, on_running = split_leaf.on_start, split_leaf.on_running

        def tick(agents: int) -> tuple[int, int, int]:
            ctx = rt.ctx
            was_running = agents & running_sets[index]
            # BT.CPP's StatefulActionNode ticked while it shows SUCCESS or FAILURE (a
            # condition that IfThenElse ticks again, say) returns that status unticked.
            kept_success = agents & success_sets[index]
            kept_failure = agents & failure_sets[index]
            starting = agents & ~(was_running | kept_success | kept_failure)
            succeeded, failed, running = kept_success, kept_failure, 0
            if starting:
                mask = to_bool(starting)
                ports.agents = mask
                succeeded, failed, running = results(on_start(mask, ctx, ports), starting)
            if was_running:
                mask = to_bool(was_running)
                ports.agents = mask
                s, f, r = results(on_running(mask, ctx, ports), was_running)
                succeeded |= s
                failed |= f
                running |= r
            store(agents, succeeded, failed, running)
            return succeeded, failed, running
    else:
        leaf_tick = cast(TickingLeaf, leaf).tick   # LeafRegistry.create checked it has one

        def tick(agents: int) -> tuple[int, int, int]:
            mask = bool_cache.get(agents)
            if mask is None:
                mask = to_bool(agents)
            ports.agents = mask
            succeeded, failed, running = results(leaf_tick(mask, rt.ctx, ports), agents)
            keep = ~agents
            running_sets[index] = (running_sets[index] & keep) | running
            success_sets[index] = (success_sets[index] & keep) | succeeded
            failure_sets[index] = (failure_sets[index] & keep) | failed
            log_append((index, agents, succeeded, failed))
            return succeeded, failed, running

    if leaf_halt is not None:
        def halt(agents: int) -> None:
            mask = to_bool(agents)
            ports.agents = mask
            leaf_halt(mask, rt.ctx, ports)
    else:
        def halt(agents: int) -> None:
            return None

    return tick, halt


def _result_sets(value, agents: int, sets, label: str) -> tuple[int, int, int]:
    """(SUCCESS, FAILURE, RUNNING) sets of a leaf's result, restricted to `agents`."""
    if isinstance(value, (bool, np.bool_)):
        return (agents, 0, 0) if value else (0, agents, 0)
    if isinstance(value, (int, np.integer)):
        code = int(value)
        if code == SUCCESS:
            return agents, 0, 0
        if code == FAILURE:
            return 0, agents, 0
        if code == RUNNING:
            return 0, 0, agents
        raise EngineError(f"{label} returned {status_name(code)}; a leaf must return SUCCESS, "
                          f"FAILURE or RUNNING")
    if isinstance(value, np.ndarray):
        if value.shape != (sets.n_agents,):
            raise EngineError(f"{label} returned an array of shape {value.shape}; expected "
                              f"({sets.n_agents},)")
        if value.dtype == np.bool_:
            succeeded = sets.from_bool(value) & agents
            return succeeded, agents & ~succeeded, 0
        if value.dtype.kind in "iu":
            s, f, r = sets.split_statuses(value)
            s &= agents
            f &= agents
            r &= agents
            bad = agents & ~(s | f | r)
            if bad:
                first = int(sets.indices(bad)[0])
                raise EngineError(f"{label} returned {status_name(value[first])} for "
                                  f"{sets.describe(bad)}; a leaf must return SUCCESS, FAILURE "
                                  f"or RUNNING")
            return s, f, r
        raise EngineError(f"{label} returned an array of dtype {value.dtype}; expected bool "
                          f"or integer status codes")
    raise EngineError(f"{label} returned {type(value).__name__}; expected a status code, "
                      f"a bool array or a status array")
