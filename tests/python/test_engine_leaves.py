"""The leaf interface: registration, results, ports, halts and errors."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth.engine import FAILURE, IDLE, RUNNING, SUCCESS, EngineError, LeafRegistry, compile_tree
from bt_synth.nodes import NodeCatalogue, NodeSpec, PortSpec
from bt_synth.tree import Node

CATALOGUE = NodeCatalogue([
    NodeSpec(id="InRange", category="condition",
             ports=(PortSpec("range", "double", "30.0", "metres"),)),
    NodeSpec(id="Steer", category="action",
             ports=(PortSpec("heading", "double", None, "rad"),
                    PortSpec("laps", "int", "1"),
                    PortSpec("fast", "bool", "false"),
                    PortSpec("label", "string", "auv"))),
    NodeSpec(id="Measure", category="action",
             ports=(PortSpec("depth", "double", "{depth}", direction="output"),)),
    NodeSpec(id="Blank", category="action"),
])


def instance_of(tree: Node, registry: LeafRegistry, n_agents: int):
    return compile_tree(tree, catalogue=CATALOGUE, leaves=registry).instantiate(n_agents)


def test_condition_returning_a_bool_array_succeeds_where_true_and_fails_elsewhere():
    registry = LeafRegistry()
    registry.register("InRange", tick=lambda agents, ctx, ports: ctx.observations < ports["range"])
    fleet = instance_of(Node.make("InRange", ports={"range": "25"}), registry, 4)
    result = fleet.tick_exactly_once(time=0.0, observations=np.array([10.0, 30.0, 24.9, 25.0]))
    assert result.root_status.tolist() == [SUCCESS, FAILURE, SUCCESS, FAILURE]


def test_leaf_returning_a_status_code_applies_it_to_every_ticked_agent():
    registry = LeafRegistry()
    registry.register("Blank", tick=lambda agents, ctx, ports: RUNNING)
    fleet = instance_of(Node.make("Blank"), registry, 3)
    assert fleet.tick_exactly_once(time=0.0).root_status.tolist() == [RUNNING] * 3


def test_leaf_returning_a_plain_bool_means_success_or_failure_not_a_status_code():
    registry = LeafRegistry()
    registry.register("Blank", tick=lambda agents, ctx, ports: True)
    fleet = instance_of(Node.make("Blank"), registry, 2)
    assert fleet.tick_exactly_once(time=0.0).root_status.tolist() == [SUCCESS, SUCCESS]


def test_leaf_status_array_is_read_only_for_the_ticked_agents():
    registry = LeafRegistry()
    # Entries of agents that are not ticked may hold anything, IDLE included.
    registry.register("Blank", tick=lambda agents, ctx, ports: np.where(agents, SUCCESS, IDLE))
    fleet = instance_of(Node.make("Blank"), registry, 3)
    result = fleet.tick_exactly_once(time=0.0, agents=np.array([True, False, True]))
    assert result.root_status.tolist() == [SUCCESS, IDLE, SUCCESS]


def test_leaf_returning_idle_for_a_ticked_agent_is_an_error_naming_the_node_and_agent():
    registry = LeafRegistry()
    registry.register("Blank", tick=lambda agents, ctx, ports: np.array([SUCCESS, IDLE], np.uint8))
    fleet = instance_of(Node.make("Sequence", Node.make("Blank", name="probe", line=7)),
                        registry, 2)
    with pytest.raises(EngineError, match=r"Blank 'probe' \(uid 2, line 7\) returned IDLE "
                                          r"for agent 1"):
        fleet.tick_exactly_once(time=0.0)


def test_leaf_result_of_the_wrong_shape_or_type_is_an_error():
    for bad, message in ((np.zeros(5, np.uint8), "shape"), (np.zeros(2, float), "dtype"),
                         ("SUCCESS", "str"), (9, "returned 9")):
        registry = LeafRegistry()
        registry.register("Blank", tick=lambda agents, ctx, ports, bad=bad: bad)
        fleet = instance_of(Node.make("Blank"), registry, 2)
        with pytest.raises(EngineError, match=message):
            fleet.tick_exactly_once(time=0.0)


def test_leaf_receives_only_the_agents_being_ticked():
    seen = []
    registry = LeafRegistry()
    registry.register("InRange", tick=lambda agents, ctx, ports: ctx.observations)
    registry.register("Blank", tick=lambda agents, ctx, ports: (seen.append(agents.tolist()),
                                                                SUCCESS)[1])
    tree = Node.make("Sequence", Node.make("InRange"), Node.make("Blank"))
    fleet = instance_of(tree, registry, 3)
    fleet.tick_exactly_once(time=0.0, observations=np.array([True, False, True]))
    assert seen == [[True, False, True]]


class Transit:
    """A stateful action: remembers when each agent started, done after 2 s."""

    def __init__(self, setup):
        self.started = np.full(setup.n_agents, np.nan)
        self.events = []

    def on_start(self, agents, ctx, ports):
        self.events.append(("start", agents.tolist()))
        self.started[agents] = ctx.time
        return RUNNING

    def on_running(self, agents, ctx, ports):
        self.events.append(("running", agents.tolist()))
        return np.where(ctx.time - self.started >= 2.0, SUCCESS, RUNNING).astype(np.uint8)

    def halt(self, agents, ctx, ports):
        self.events.append(("halt", agents.tolist()))


def test_stateful_action_gets_on_start_for_idle_agents_and_on_running_for_running_ones():
    made = []
    registry = LeafRegistry()
    registry.register_factory("Blank", lambda setup: made.append(Transit(setup)) or made[-1])
    fleet = instance_of(Node.make("Blank"), registry, 2)
    first = np.array([True, False])
    fleet.tick_exactly_once(time=0.0, agents=first)
    fleet.tick_exactly_once(time=1.0)
    result = fleet.tick_exactly_once(time=2.0)
    # Within one tick the starting agents go first, then the running ones.
    assert made[0].events == [("start", [True, False]), ("start", [False, True]),
                              ("running", [True, False]), ("running", [True, True])]
    assert result.root_status.tolist() == [SUCCESS, RUNNING]


def test_halt_hook_receives_exactly_the_agents_that_were_running():
    made = []
    registry = LeafRegistry()
    registry.register("InRange", tick=lambda agents, ctx, ports: ctx.observations)
    registry.register_factory("Blank", lambda setup: made.append(Transit(setup)) or made[-1])
    tree = Node.make("ReactiveSequence", Node.make("InRange"), Node.make("Blank"))
    fleet = instance_of(tree, registry, 3)
    fleet.tick_exactly_once(time=0.0, observations=np.array([True, True, False]))
    fleet.tick_exactly_once(time=0.5, observations=np.array([False, True, True]))
    assert ("halt", [True, False, False]) in made[0].events
    assert sum(1 for e in made[0].events if e[0] == "halt") == 1


def test_factory_is_called_once_per_node_of_each_instance():
    setups = []
    registry = LeafRegistry()
    registry.register_factory("Blank", lambda setup: setups.append(setup) or Transit(setup))
    compiled = compile_tree(Node.make("Sequence", Node.make("Blank"), Node.make("Blank")),
                            catalogue=CATALOGUE, leaves=registry)
    compiled.instantiate(2)
    compiled.instantiate(5)
    assert [(s.node.uid, s.n_agents) for s in setups] == [(3, 2), (2, 2), (3, 5), (2, 5)]
    assert all(s.blackboard.name == "MainTree" for s in setups)


def test_literal_ports_are_parsed_to_their_declared_types_and_defaults_filled_in():
    seen = {}
    registry = LeafRegistry()
    registry.register("Steer", tick=lambda agents, ctx, ports: (seen.update(ports), SUCCESS)[1])
    fleet = instance_of(Node.make("Steer", ports={"heading": "1.5", "fast": "true"}), registry, 1)
    fleet.tick_exactly_once(time=0.0)
    assert seen == {"heading": 1.5, "laps": 1, "fast": True, "label": "auv"}
    assert type(seen["laps"]) is int and type(seen["heading"]) is float


def test_blackboard_port_reads_per_agent_values_as_a_read_only_array():
    seen = []
    registry = LeafRegistry()
    registry.register("InRange", tick=lambda agents, ctx, ports: (seen.append(ports["range"]),
                                                                  SUCCESS)[1])
    fleet = instance_of(Node.make("InRange", ports={"range": "{max_range}"}), registry, 3)
    fleet.blackboard.set("max_range", np.array([10, 20, 30]))
    fleet.tick_exactly_once(time=0.0)
    assert seen[0].dtype == np.float64 and seen[0].tolist() == [10.0, 20.0, 30.0]
    with pytest.raises(ValueError):
        seen[0][0] = 1.0


def test_output_port_writes_values_for_the_given_agents_only():
    def measure(agents, ctx, ports):
        ports.write("depth", ctx.observations, agents=agents)
        return SUCCESS

    registry = LeafRegistry()
    registry.register("Measure", tick=measure)
    fleet = instance_of(Node.make("Measure"), registry, 3)
    fleet.blackboard.set("depth", 0.0)
    fleet.tick_exactly_once(time=0.0, observations=np.array([5.0, 6.0, 7.0]),
                            agents=np.array([True, False, True]))
    assert fleet.blackboard.get("depth").tolist() == [5.0, 0.0, 7.0]


def test_reading_a_key_that_was_never_written_is_an_error_naming_key_and_agents():
    registry = LeafRegistry()
    registry.register("InRange", tick=lambda agents, ctx, ports: ports["range"] > 0)
    fleet = instance_of(Node.make("InRange", ports={"range": "{max_range}"}, line=4), registry, 3)
    fleet.blackboard.set("max_range", 50.0, agents=np.array([True, False, True]))
    with pytest.raises(EngineError, match=r"InRange \(uid 1, line 4\): blackboard key "
                                          r"'max_range' has no value yet for agent\(s\) 1"):
        fleet.tick_exactly_once(time=0.0)
    # Agents that have a value can be ticked.
    fleet.tick_exactly_once(time=0.0, agents=np.array([True, False, True]))


def test_context_carries_time_observations_and_tick_index():
    seen = []
    registry = LeafRegistry()
    registry.register("Blank", tick=lambda agents, ctx, ports: (
        seen.append((ctx.time, ctx.observations, ctx.tick_index, ctx.n_agents)), SUCCESS)[1])
    fleet = instance_of(Node.make("Blank"), registry, 2)
    fleet.tick_exactly_once(time=1.25, observations="obs-a")
    fleet.tick_once(time=1.5, observations="obs-b")
    assert seen == [(1.25, "obs-a", 0, 2), (1.5, "obs-b", 1, 2)]


def test_registry_refuses_a_second_implementation_for_the_same_id():
    registry = LeafRegistry()
    registry.register("Blank", tick=lambda agents, ctx, ports: SUCCESS)
    with pytest.raises(ValueError, match="already registered"):
        registry.register("Blank", tick=lambda agents, ctx, ports: FAILURE)


def test_factory_returning_an_object_without_tick_is_refused_when_instantiating():
    registry = LeafRegistry()
    registry.register_factory("Blank", lambda setup: object())
    compiled = compile_tree(Node.make("Blank"), catalogue=CATALOGUE, leaves=registry)
    with pytest.raises(TypeError, match="neither tick"):
        compiled.instantiate(1)
