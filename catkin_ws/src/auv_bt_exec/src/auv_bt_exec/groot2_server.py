"""Live monitoring of a running tree in Groot2: the protocol of BehaviorTree.CPP's `Groot2Publisher`.

Groot2 attaches to a BT.CPP executor through two ZeroMQ sockets: a REP
socket on port P, which answers its requests, and a PUB socket on P + 1
(BT.CPP publishes breakpoint notifications there). `Groot2Server` speaks
the same protocol for one vehicle's tree in our engine, so Groot2 (or any
client written for BT.CPP) monitors a vehicle of the executive as it would
a BT.CPP tree.

The wire format (BT.CPP's `groot2_protocol.h`, protocol 2). Every request
and reply is a multipart message:

- request part 0, 6 bytes: protocol (uint8, 2), request type (one ASCII
  byte), request id (uint32, little-endian); some requests carry a part 1;
- reply part 0, 22 bytes: the request's 6 bytes echoed (protocol set to
  2), then a 16-byte identifier of the tree instance (a random UUID, new
  whenever the vehicle's tree is replaced, so a viewer notices); part 1
  the payload;
- a request the server cannot answer gets the two parts `error`,
  `<reason>`, as BT.CPP sends them.

Requests served:

- `T` full tree: the XML with a `_uid` on every node and a `_fullpath` on
  each `<BehaviorTree>` and SubTree node, both from the tree plan
  (`auv_bt_exec.btlog`'s `tree_xml_with_uids`, the layout Groot2 reads from
  BT.CPP's `WriteTreeToXML`), with the `<TreeNodesModel>`;
- `S` status: 3 bytes per node, its uid (uint16 little-endian) and its
  status byte; nodes grouped by tree instance (the main tree first, then
  each SubTree body in the order the SubTree nodes appear), in uid order
  within one, as BT.CPP lays out its buffer. The status byte is BT.CPP's:
  IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3, SKIPPED 4, and a node reset to
  IDLE after having been X shows 10 + X (so a viewer still sees what a
  reactive tree's nodes returned in the last tick);
- `B` blackboard: part 1 names tree instances separated by `;` (the main
  tree by its ID, a SubTree instance by its `_fullpath`); the reply is
  the MessagePack encoding of `{name: {key: value}}` (nil for an empty
  blackboard), the keys each instance stores itself, values for this
  vehicle; names that are not instances are left out;
- `r` start / stop recording (part 1 `start` or `stop`; the reply to
  `start` is the wall-clock time in microseconds since the epoch) and `t`
  the transitions recorded since the last `t`, 9 bytes each (48-bit
  microseconds since the start, uid, status), at most the last 1000;
- the hook requests: `D` answers `[]`, `A` (remove all) and `X` (disable
  all) succeed with nothing to do; `I`, `R`, `U` (insert, remove, unlock a
  breakpoint) are refused: the executive ticks every vehicle of a team in
  one batch and does not stop one vehicle's tree at a node.

Where the statuses come from. `VehicleMonitor.record_tick` takes what
the engine reports per tick for one vehicle (what each ticked node
returned, every node's status after the tick) and replays it as BT.CPP's
status callbacks would have fired: a ticked node that returned something
new changes to it, then a node whose status after the tick differs
changes again (a reset to IDLE shows 10 + what it was). The server thread
only reads the monitor's buffers under its lock; the blackboard is copied
at every tick, so a request never reads the engine's arrays mid-tick.
"""

from __future__ import annotations

import logging
import struct
import threading
import time as wallclock
import uuid
from collections import deque

import msgpack
import numpy as np
import zmq

from auv_bt_exec.btlog import pack_transition, tree_xml_with_uids

PROTOCOL = 2
REQUEST_HEADER = struct.Struct("<BBI")     # protocol, type, request id
REPLY_HEADER_SIZE = REQUEST_HEADER.size + 16
FULLTREE, STATUS, BLACKBOARD = ord("T"), ord("S"), ord("B")
HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK = ord("I"), ord("R"), ord("U")
HOOKS_DUMP, REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS = ord("D"), ord("A"), ord("X")
TOGGLE_RECORDING, GET_TRANSITIONS = ord("r"), ord("t")
IDLE = 0
IDLE_FROM = 10                             # a node reset to IDLE after status X shows IDLE_FROM + X
MAX_RECORDED = 1000                        # transitions kept while recording (BT.CPP's limit)
POLL_MS = 100

log = logging.getLogger(__name__)


def _plain(value):
    """A blackboard value as a MessagePack-able Python value."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    return str(value)


class VehicleMonitor:
    """What Groot2 sees of one vehicle: the tree XML, BT.CPP's status buffer, the blackboards."""

    def __init__(self, *, catalogue, instance, agent: int):
        self.lock = threading.Lock()
        self.set_tree(catalogue=catalogue, instance=instance, agent=agent)

    def set_tree(self, *, catalogue, instance, agent: int) -> None:
        """Monitor the tree of `instance` (a new one after a replacement): all nodes IDLE, a new tree identifier."""
        plan = instance.compiled.plan
        xml = tree_xml_with_uids(plan, catalogue)
        # BT.CPP's status buffer: the nodes of each tree instance in uid order, the main tree first,
        # then the instances in the order their SubTree nodes were made (the plan's scope order).
        members: list[list[int]] = [[] for _ in plan.scopes]
        for row in plan.rows:
            members[row.scope].append(row.uid)
        order = [uid for uids in members for uid in uids]
        scope_of_group = [(scope.name, scope.index) for scope in plan.scopes]
        n = plan.size
        with self.lock:
            self.xml = xml
            self.tree_id = uuid.uuid4().bytes
            self.instance = instance
            self.agent = agent
            self.groups = scope_of_group
            self._order = np.array(order, dtype=np.int64)
            self._actual = np.zeros(n, dtype=np.uint8)      # BT.CPP's node status, by uid - 1
            self._shown = np.zeros(n, dtype=np.uint8)       # the status byte Groot2 reads, by uid - 1
            self._blackboards = self._copy_blackboards()
            self.recording = False
            self._record_start = 0.0
            self._transitions: deque = deque(maxlen=MAX_RECORDED)
            self.ticks = 0

    # -- updates from the executive ---------------------------------------------------------

    def record_tick(self, *, returned: np.ndarray, statuses: np.ndarray, ticked: np.ndarray,
                    vehicle_ticked: bool = True) -> None:
        """One tick of this vehicle: (n_nodes,) returned / status after / ticked, by uid - 1."""
        if not vehicle_ticked:
            return
        returned = np.asarray(returned, dtype=np.uint8)
        statuses = np.asarray(statuses, dtype=np.uint8)
        ticked = np.asarray(ticked, dtype=bool)
        blackboards = self._copy_blackboards()
        now = wallclock.time()
        with self.lock:
            actual, shown = self._actual, self._shown
            changes = []
            for row in np.flatnonzero((ticked & (returned != actual)) | (statuses != actual)).tolist():
                if ticked[row] and returned[row] != actual[row]:
                    actual[row] = shown[row] = returned[row]
                    changes.append((row + 1, int(returned[row])))
                if statuses[row] != actual[row]:
                    new = int(statuses[row])
                    shown[row] = IDLE_FROM + actual[row] if new == IDLE else new
                    actual[row] = new
                    changes.append((row + 1, new))
            if self.recording:
                usec = int((now - self._record_start) * 1e6)
                self._transitions.extend(pack_transition(usec, uid, s) for uid, s in changes)
            self._blackboards = blackboards
            self.ticks += 1

    def _copy_blackboards(self) -> dict:
        """{instance name: {key: value}} for this vehicle, the keys each scope stores itself."""
        scopes = self.instance.scopes
        out = {}
        for name, index in self.groups:
            scope = scopes[index]
            values = {}
            for key, entry in scope.entries():
                if entry.key != scope._label(key):
                    continue          # remapped to a parent's entry: that scope reports it
                if entry.literal is not None and entry.values is None:
                    values[key] = entry.literal
                elif entry.values is not None and entry.valid[self.agent]:
                    values[key] = _plain(entry.values[self.agent])
            out[name] = values or None
        return out

    # -- what the server reads -------------------------------------------------------------

    def status_buffer(self) -> bytes:
        with self.lock:
            shown = self._shown[self._order - 1]
            out = bytearray()
            for uid, s in zip(self._order.tolist(), shown.tolist()):
                out += struct.pack("<HB", uid, s)
            return bytes(out)

    def blackboard_dump(self, names: str) -> bytes:
        wanted = [n for n in names.split(";") if n]
        with self.lock:
            return msgpack.packb({n: self._blackboards[n] for n in wanted if n in self._blackboards})

    def toggle_recording(self, command: str) -> str | None:
        """`start` or `stop`; the reply payload of `start` (epoch microseconds), None after `stop`."""
        with self.lock:
            if command == "start":
                self._record_start = wallclock.time()
                self._transitions.clear()
                self.recording = True
                return str(int(self._record_start * 1e6))
            if command == "stop":
                self.recording = False
                return None
        raise ValueError(f"recording command must be 'start' or 'stop', not '{command}'")

    def take_transitions(self) -> bytes:
        with self.lock:
            out = b"".join(self._transitions)
            self._transitions.clear()
            return out


class Groot2Server:
    """REP socket on `port`, PUB on `port + 1`, answering for one `VehicleMonitor` in a thread."""

    def __init__(self, monitor: VehicleMonitor, port: int, *, host: str = "*", context=None):
        if not 0 < port < 65535:
            raise ValueError(f"Groot2 port must be in 1..65534 (it uses port + 1 too), not {port}")
        self.monitor = monitor
        self.port = port
        self._own_context = context is None
        self.context = context or zmq.Context()
        self.server = self.context.socket(zmq.REP)
        self.publisher = self.context.socket(zmq.PUB)
        for sock in (self.server, self.publisher):
            sock.setsockopt(zmq.LINGER, 0)
            sock.setsockopt(zmq.SNDTIMEO, 1000)
        try:
            self.server.bind(f"tcp://{host}:{port}")
            self.publisher.bind(f"tcp://{host}:{port + 1}")
        except zmq.ZMQError as err:
            self._close_sockets()
            raise OSError(f"Groot2 server cannot bind ports {port} and {port + 1}: {err}") from err
        self.requests = 0
        self._running = True
        self._thread = threading.Thread(target=self._loop, name=f"groot2-{port}", daemon=True)
        self._thread.start()

    def reply(self, parts: list[bytes]) -> list[bytes]:
        """The reply to one request (see the module docstring); never raises."""
        if not parts or len(parts[0]) != REQUEST_HEADER.size:
            return [b"error", b"wrong request header"]
        _, kind, request_id = REQUEST_HEADER.unpack(parts[0])
        monitor = self.monitor
        header = REQUEST_HEADER.pack(PROTOCOL, kind, request_id) + monitor.tree_id
        needs_body = (BLACKBOARD, TOGGLE_RECORDING, HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK)
        if kind in needs_body and len(parts) != 2:
            return [b"error", b"must be 2 parts message"]
        try:
            if kind == FULLTREE:
                return [header, monitor.xml.encode("utf-8")]
            if kind == STATUS:
                return [header, monitor.status_buffer()]
            if kind == BLACKBOARD:
                return [header, monitor.blackboard_dump(parts[1].decode("utf-8", "replace"))]
            if kind == TOGGLE_RECORDING:
                answer = monitor.toggle_recording(parts[1].decode("utf-8", "replace"))
                return [header] + ([answer.encode()] if answer is not None else [])
            if kind == GET_TRANSITIONS:
                return [header, monitor.take_transitions()]
            if kind == HOOKS_DUMP:
                return [header, b"[]"]
            if kind in (REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS):
                return [header]
            if kind in (HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK):
                return [b"error", b"breakpoints are not supported: the executive ticks the team as one batch"]
        except (ValueError, KeyError) as err:
            return [b"error", str(err).encode()]
        return [b"error", b"Request not recognized"]

    def _loop(self) -> None:
        poller = zmq.Poller()
        poller.register(self.server, zmq.POLLIN)
        while self._running:
            try:
                if not poller.poll(POLL_MS):
                    continue
                parts = self.server.recv_multipart()
                self.requests += 1
                self.server.send_multipart(self.reply(parts))
            except zmq.ZMQError as err:
                if not self._running or err.errno == zmq.ETERM:
                    break
                log.warning("groot2 server on port %d: %s", self.port, err)

    def _close_sockets(self) -> None:
        self.server.close(0)
        self.publisher.close(0)
        if self._own_context:
            self.context.term()

    def close(self) -> None:
        if not self._running:
            return
        self._running = False
        self._thread.join(timeout=2.0)
        self._close_sockets()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
