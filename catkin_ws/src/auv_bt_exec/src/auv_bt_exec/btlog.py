"""`.btlog` files: a run of one vehicle's tree, replayable in Groot2.

Users of BehaviorTree.CPP record runs with its `FileLogger2` and replay
them in Groot2; the executive writes the same file format for the trees
our Python engine runs, one file per vehicle:

- 18 bytes: the magic `BTCPP4-FileLogger2`, then 1 byte: the protocol
  version, 1;
- 4 bytes: N, the length of the tree XML (little-endian int32);
- N bytes: the tree XML, one `<BehaviorTree>` per tree instance, every
  node carrying its `name` (the ID when it has none) and `_uid`, each
  `<BehaviorTree>` and SubTree node its `_fullpath`, so that the viewer
  maps records to nodes, followed by the `<TreeNodesModel>` of the custom
  nodes;
- 8 bytes: the first timestamp, microseconds since the Unix epoch
  (little-endian int64);
- then one 9-byte record per status transition, little-endian: 6 bytes
  time in microseconds since the first timestamp, 2 bytes node uid, 1 byte
  the new status (BT.CPP codes: IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3,
  SKIPPED 4).

`tests/python/test_exec_btlog.py` checks this layout against a file that
BT.CPP's own FileLogger2 writes (through `behaviortreepy`).

Design choices:

- Time. The header holds the wall-clock time the log was opened (what a
  viewer shows as the date), the records the *sim* time elapsed since then,
  so a run recorded at 5x real time replays at its own pace.
- Transitions from tick results. The engine reports, per tick, the status
  each node returned when it was ticked and every node's status after the
  tick. A node ticked this tick is logged with the status it returned if
  that differs from what it showed before, then with its status after the
  tick if that differs again (a child reset to IDLE when its parent
  completed); a node not ticked is logged when its status changed (halted).
  Transitions of one tick share its timestamp and are written in uid order.
- Uids and paths are the tree plan's (`bt_synth.plan`: BT.CPP's numbering,
  depth-first pre-order with SubTree bodies right after their SubTree node,
  and BT.CPP's instance paths), the same rows the engine ticks.
"""

from __future__ import annotations

import struct
import time as wallclock
from pathlib import Path
from xml.etree import ElementTree as ET

import defusedxml.ElementTree as SafeET
import numpy as np

from bt_synth.groot import write_nodes_model
from bt_synth.plan import TreePlan

MAGIC = b"BTCPP4-FileLogger2"
PROTOCOL = 1
RECORD_SIZE = 9
_TIME_MASK = (1 << 48) - 1
_HEADER = len(MAGIC) + 1


def pack_transition(usec: int, uid: int, status: int) -> bytes:
    """One 9-byte record (see the module docstring)."""
    if not 0 <= uid <= 0xFFFF:
        raise ValueError(f"node uid {uid} does not fit in 16 bits")
    if not 0 <= status <= 0xFF:
        raise ValueError(f"status {status} does not fit in 8 bits")
    return (int(usec) & _TIME_MASK).to_bytes(6, "little") + struct.pack("<HB", int(uid), int(status))


def unpack_transition(record: bytes) -> tuple[int, int, int]:
    """(microseconds, uid, status) of one record."""
    uid, status = struct.unpack_from("<HB", record, 6)
    return int.from_bytes(record[:6], "little"), uid, status


def tree_xml_with_uids(plan: TreePlan, catalogue) -> str:
    """The plan as v4 XML: a `<BehaviorTree>` per tree instance, `_uid` and `_fullpath` from the plan."""
    root = ET.Element("root", {"BTCPP_format": "4", "main_tree_to_execute": plan.tree.main})
    elements: dict[int, ET.Element] = {}
    bodies = [ET.SubElement(root, "BehaviorTree", {"ID": scope.tree_id, "_fullpath": scope.path})
              for scope in plan.scopes]
    for row in plan.rows:
        attrs = {"ID": row.subtree} if row.subtree else {}
        attrs["name"] = row.instance_name
        attrs.update(row.node.ports)
        attrs["_uid"] = str(row.uid)
        if row.subtree:
            attrs["_fullpath"] = row.fullpath
        if row.parent is None:
            parent = bodies[0]
        else:
            opens = plan.rows[row.parent].body_scope     # a SubTree's body root starts its instance
            parent = bodies[opens] if opens is not None else elements[row.parent]
        elements[row.index] = ET.SubElement(parent, row.id, attrs)
    model = SafeET.fromstring(write_nodes_model(catalogue).encode("utf-8")).find("TreeNodesModel")
    if model is not None:
        root.append(model)
    ET.indent(root, space="    ")
    return ET.tostring(root, encoding="unicode")


class BtLogWriter:
    """Writes one vehicle's `.btlog` (see the module docstring); `close()` or use as a context manager."""

    def __init__(self, path: str | Path, *, plan: TreePlan, catalogue, sim_time: float,
                 wall_time: float | None = None):
        self.path = Path(path)
        if self.path.suffix != ".btlog":
            raise ValueError(f"{self.path}: a Groot2 log file must end in .btlog")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        xml = tree_xml_with_uids(plan, catalogue).encode("utf-8")
        self._file = open(self.path, "wb")
        self._file.write(MAGIC + bytes([PROTOCOL]))
        self._file.write(struct.pack("<i", len(xml)))
        self._file.write(xml)
        start = wallclock.time() if wall_time is None else wall_time
        self._file.write(struct.pack("<q", int(round(start * 1e6))))
        self.start_sim_time = float(sim_time)
        self.previous: np.ndarray = np.zeros(plan.size, dtype=np.uint8)
        self.records = 0

    def log_tick(self, *, sim_time: float, statuses: np.ndarray, returned: np.ndarray,
                 ticked: np.ndarray) -> int:
        """Append the transitions of one tick for one vehicle; returns how many were written.

        `statuses`: (n_nodes,) after the tick; `returned`: (n_nodes,) what each
        node returned when ticked (ignored where `ticked` is False).
        """
        usec = max(0, int(round((float(sim_time) - self.start_sim_time) * 1e6)))
        out = bytearray()
        prev = self.previous
        for row in range(len(statuses)):
            uid = row + 1
            shown = int(prev[row])
            if ticked[row] and int(returned[row]) != shown:
                out += pack_transition(usec, uid, int(returned[row]))
                shown = int(returned[row])
            if int(statuses[row]) != shown:
                out += pack_transition(usec, uid, int(statuses[row]))
        self.previous = np.array(statuses, dtype=np.uint8)
        self._file.write(out)
        n = len(out) // RECORD_SIZE
        self.records += n
        return n

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_btlog(path: str | Path) -> tuple[str, int, list[tuple[int, int, int]]]:
    """(tree XML, first timestamp in microseconds, [(microseconds, uid, status), ...]) of a `.btlog`."""
    data = Path(path).read_bytes()
    if not data.startswith(MAGIC):
        raise ValueError(f"{path}: not a .btlog file (it does not start with {MAGIC.decode()})")
    if len(data) < _HEADER + 12:
        raise ValueError(f"{path}: not a .btlog file (too short: {len(data)} bytes)")
    if data[len(MAGIC)] != PROTOCOL:
        raise ValueError(f"{path}: .btlog protocol {data[len(MAGIC)]} is not the supported {PROTOCOL}")
    (n,) = struct.unpack_from("<i", data, _HEADER)
    start = _HEADER + 4
    if n < 0 or start + n + 8 > len(data) or (len(data) - start - n - 8) % RECORD_SIZE:
        raise ValueError(f"{path}: not a .btlog file (XML length {n}, file size {len(data)})")
    xml = data[start:start + n].decode("utf-8")
    (first,) = struct.unpack_from("<q", data, start + n)
    body = data[start + n + 8:]
    records = [unpack_transition(body[k:k + RECORD_SIZE]) for k in range(0, len(body), RECORD_SIZE)]
    return xml, first, records
