"""Groot2 live monitoring: our server answers as BehaviorTree.CPP's Groot2Publisher does.

One ZeroMQ client (what Groot2 does on the wire) queries a real
`behaviortreepy.Groot2Publisher` and our `Groot2Server` on the same
scripted tree, ticked in step in BT.CPP and in the engine, and compares the
replies: headers, the tree XML's instances and uids, the status buffer
byte for byte after every tick, the blackboard dump's shape.
"""
import os
import socket
import struct

import defusedxml.ElementTree as SafeET
import msgpack
import pytest
import zmq

from auv_bt_exec.groot2_server import Groot2Server, VehicleMonitor
from bt_synth.engine import compile_tree
from bt_synth.groot import read_tree_text
from btcpp_reference import (
    SCRIPTED_ACTION,
    SCRIPTED_CONDITION,
    scripted_catalogue,
    scripted_registry,
)

RUNNING, SUCCESS, FAILURE = 1, 2, 3

# Leaves are named n<uid - 1>, so the BT.CPP callbacks find their script by name.
TREE = f"""<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <ReactiveSequence name="n0">
      <{SCRIPTED_CONDITION} name="n1"/>
      <SubTree ID="Leg" name="first"/>
      <Fallback name="n5">
        <{SCRIPTED_ACTION} name="n6"/>
        <SubTree ID="Leg"/>
      </Fallback>
    </ReactiveSequence>
  </BehaviorTree>
  <BehaviorTree ID="Leg">
    <Inverter name="leg_root"><{SCRIPTED_ACTION} name="leg_action"/></Inverter>
  </BehaviorTree>
</root>"""
# By uid - 1: scripts of the leaves (the two Leg bodies' actions are uids 5 and 10).
SCRIPTS = {1: [SUCCESS, SUCCESS, FAILURE, SUCCESS], 4: [RUNNING, SUCCESS, FAILURE],
           6: [FAILURE, RUNNING, SUCCESS, FAILURE], 9: [FAILURE, SUCCESS]}
N_TICKS = 8


class Client:
    """A REQ socket speaking the Groot2 protocol."""

    def __init__(self, context, port):
        self.socket = context.socket(zmq.REQ)
        self.socket.setsockopt(zmq.RCVTIMEO, 3000)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(f"tcp://127.0.0.1:{port}")
        self.next_id = 100

    def ask(self, kind, *body):
        self.next_id += 1
        self.socket.send_multipart([struct.pack("<BBI", 2, ord(kind), self.next_id), *body])
        return self.socket.recv_multipart()

    def raw(self, parts):
        self.socket.send_multipart(parts)
        return self.socket.recv_multipart()


def free_port_pair(context=None):
    """An even port P with P and P + 1 free on all interfaces (bound and released at once)."""
    for port in range(27700 + 2 * (os.getpid() % 200), 29700, 2):
        probes = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in range(2)]
        try:
            for offset, probe in enumerate(probes):
                probe.bind(("", port + offset))
            return port
        except OSError:
            continue
        finally:
            for probe in probes:
                probe.close()
    raise RuntimeError("no free port pair")


def btcpp_tree(bt):
    """The tree in BT.CPP, leaves following SCRIPTS; ticks by leaf name."""
    calls = {}

    def scripted(node):
        index = int(node.name()[1:]) if node.name().startswith("n") else node.uid() - 1
        k = calls.get(index, 0)
        calls[index] = k + 1
        script = SCRIPTS[index]
        return {SUCCESS: bt.NodeStatus.SUCCESS, FAILURE: bt.NodeStatus.FAILURE,
                RUNNING: bt.NodeStatus.RUNNING}[script[k % len(script)]]

    factory = bt.BehaviorTreeFactory()
    factory.register_simple_condition(SCRIPTED_CONDITION, scripted)
    factory.register_simple_stateful_action(SCRIPTED_ACTION, scripted, scripted, lambda node: None)
    return factory.create_tree_from_text(TREE)


def status_pairs(buffer):
    return [struct.unpack_from("<HB", buffer, 3 * i) for i in range(len(buffer) // 3)]


@pytest.fixture()
def both():
    import behaviortreepy as bt
    if not getattr(bt, "GROOT2_AVAILABLE", False):
        pytest.skip("behaviortreepy built without Groot2")
    context = zmq.Context()
    theirs_tree = btcpp_tree(bt)
    their_port = free_port_pair(context)
    publisher = bt.Groot2Publisher(theirs_tree, their_port)

    tree = read_tree_text(TREE, scripted_catalogue())
    registry, _ = scripted_registry([SCRIPTS])
    compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
    instance = compiled.instantiate(1)
    instance.blackboard.set("goal_x", 12.5)
    instance.blackboard.set("lane", 3)
    monitor = VehicleMonitor(catalogue=scripted_catalogue(), instance=instance, agent=0)
    our_port = free_port_pair(context)
    server = Groot2Server(monitor, our_port, host="127.0.0.1")
    yield {"bt": bt, "their_tree": theirs_tree, "their": Client(context, their_port),
           "ours": Client(context, our_port), "instance": instance, "monitor": monitor, "server": server,
           "publisher": publisher}
    server.close()
    del publisher
    context.destroy(0)


def test_reply_headers_echo_the_request_and_carry_a_16_byte_tree_id(both):
    for client in (both["their"], both["ours"]):
        for kind in "TS":
            header = client.ask(kind)[0]
            assert len(header) == 22
            assert header[:6] == struct.pack("<BBI", 2, ord(kind), client.next_id)
        assert client.ask("T")[0][6:] == client.ask("S")[0][6:]       # one tree id per tree
    # Errors have BT.CPP's two-part shape.
    for client in (both["their"], both["ours"]):
        assert client.raw([b"xx"]) == [b"error", b"wrong request header"]
        assert client.ask("B")[0] == b"error"
        assert client.ask("Q") == [b"error", b"Request not recognized"]


def test_full_tree_xml_has_the_same_instances_uids_and_names(both):
    def shape(xml):
        root = SafeET.fromstring(xml)
        out = []
        for body in root.findall("BehaviorTree"):
            nodes = [(e.tag, e.get("_uid"), e.get("_fullpath") if e.tag == "SubTree" else e.get("name"))
                     for e in body.iter() if e is not body]
            out.append((body.get("ID"), body.get("_fullpath"), nodes))
        assert root.find("TreeNodesModel") is not None
        return out

    theirs = both["their"].ask("T")[1]
    ours = both["ours"].ask("T")[1]
    assert shape(ours) == shape(theirs)
    assert [scope.name for scope in both["instance"].compiled.plan.scopes] == ["Main", "first", "Leg::8"]


def test_status_buffer_follows_the_ticks_byte_for_byte(both):
    their, ours, instance, monitor = both["their"], both["ours"], both["instance"], both["monitor"]
    assert ours.ask("S")[1] == their.ask("S")[1]                     # all IDLE, the same layout
    seen = set()
    for k in range(N_TICKS):
        both["their_tree"].tick_exactly_once()
        result = instance.tick_exactly_once(time=float(k))
        monitor.record_tick(returned=result.returned[:, 0], statuses=instance.status()[:, 0],
                            ticked=result.node_ticks[:, 0] > 0)
        their_status, our_status = their.ask("S")[1], ours.ask("S")[1]
        assert status_pairs(our_status) == status_pairs(their_status), f"tick {k}"
        seen.update(s for _, s in status_pairs(our_status))
    # The ticks exercised running nodes, completed ones and resets shown as IDLE_FROM_x.
    assert {RUNNING, 12, 13} <= seen
    assert monitor.ticks == N_TICKS


def test_blackboard_dump_is_msgpack_of_the_requested_instances(both):
    bb = both["their_tree"].root_blackboard()
    bb.set_double("goal_x", 12.5)
    bb.set_int("lane", 3)
    instance, monitor = both["instance"], both["monitor"]
    result = instance.tick_exactly_once(time=0.0)
    monitor.record_tick(returned=result.returned[:, 0], statuses=instance.status()[:, 0],
                        ticked=result.node_ticks[:, 0] > 0)
    request = b"Main;first;not_an_instance"
    theirs = msgpack.unpackb(both["their"].ask("B", request)[1])
    ours = msgpack.unpackb(both["ours"].ask("B", request)[1])
    assert set(ours) == set(theirs) == {"Main", "first"}
    assert ours["Main"] == theirs["Main"] == {"goal_x": 12.5, "lane": 3}
    assert ours["first"] is None and theirs["first"] is None        # nothing stored in the instance


def test_recording_returns_the_transitions_since_start_as_9_byte_records(both):
    ours, instance, monitor = both["ours"], both["instance"], both["monitor"]
    started = ours.ask("r", b"start")
    assert started[1].isdigit()
    result = instance.tick_exactly_once(time=0.0)
    monitor.record_tick(returned=result.returned[:, 0], statuses=instance.status()[:, 0],
                        ticked=result.node_ticks[:, 0] > 0)
    records = ours.ask("t")[1]
    assert records and len(records) % 9 == 0
    uids = {struct.unpack_from("<H", records, k + 6)[0] for k in range(0, len(records), 9)}
    assert 1 in uids                                                   # the root changed
    assert ours.ask("t")[1] == b""                                     # taken
    assert ours.ask("r", b"stop")[0][:6] == struct.pack("<BBI", 2, ord("r"), ours.next_id)
    assert ours.ask("D")[1] == b"[]"
    assert ours.ask("I", b'{"uid": 1}')[0] == b"error"


def test_a_replaced_tree_gets_a_new_tree_id_and_starts_idle(both):
    ours, instance, monitor = both["ours"], both["instance"], both["monitor"]
    result = instance.tick_exactly_once(time=0.0)
    monitor.record_tick(returned=result.returned[:, 0], statuses=instance.status()[:, 0],
                        ticked=result.node_ticks[:, 0] > 0)
    before = ours.ask("S")
    assert any(s for _, s in status_pairs(before[1]))
    monitor.set_tree(catalogue=scripted_catalogue(), instance=instance, agent=0)
    after = ours.ask("S")
    assert after[0][6:] != before[0][6:]
    assert all(s == 0 for _, s in status_pairs(after[1]))


def test_a_taken_port_is_a_clear_error():
    context = zmq.Context()
    try:
        port = free_port_pair(context)
        blocker = context.socket(zmq.REP)
        blocker.bind(f"tcp://127.0.0.1:{port}")
        tree = read_tree_text(TREE, scripted_catalogue())
        registry, _ = scripted_registry([SCRIPTS])
        instance = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry).instantiate(1)
        monitor = VehicleMonitor(catalogue=scripted_catalogue(), instance=instance, agent=0)
        with pytest.raises(OSError, match=f"{port}"):
            Groot2Server(monitor, port, host="127.0.0.1", context=context)
        blocker.close(0)
    finally:
        context.destroy(0)
