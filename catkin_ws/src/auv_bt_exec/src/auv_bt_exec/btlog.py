"""`.btlog` files: a run of one vehicle's tree, replayable in Groot2.

Users of BehaviorTree.CPP record runs with its `FileLogger2` and replay
them in Groot2; the executive writes the same file format for the trees
our Python engine runs, one file per vehicle:

- 4 bytes: N, the length of the tree XML (little-endian int32);
- N bytes: the tree XML, every node carrying its `_uid` (and SubTree
  instances their `_fullpath`), so that the viewer maps records to nodes,
  followed by the `<TreeNodesModel>` of the custom nodes;
- 8 bytes: the first timestamp, microseconds since the Unix epoch
  (little-endian int64);
- then one 8-byte little-endian record per status transition, bit fields
  from the least significant bit: 45 bits time in microseconds since the
  first timestamp, 16 bits node uid, 3 bits the new status (BT.CPP codes:
  IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3, SKIPPED 4).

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
- Uids are the engine's (depth-first pre-order, SubTree bodies right after
  their SubTree node), which is the order BT.CPP assigns them.
"""

from __future__ import annotations

import struct
import time as wallclock
from pathlib import Path
from xml.etree import ElementTree as ET

import defusedxml.ElementTree as SafeET
import numpy as np

from bt_synth.groot import write_nodes_model
from bt_synth.tree import BehaviorTree, Node

_TIME_BITS = 45
_UID_BITS = 16
_TIME_MASK = (1 << _TIME_BITS) - 1
_UID_MASK = (1 << _UID_BITS) - 1


def pack_transition(usec: int, uid: int, status: int) -> bytes:
    """One 8-byte record (see the module docstring)."""
    if not 0 <= uid <= _UID_MASK:
        raise ValueError(f"node uid {uid} does not fit in 16 bits")
    if not 0 <= status <= 7:
        raise ValueError(f"status {status} does not fit in 3 bits")
    word = (int(usec) & _TIME_MASK) | (int(uid) << _TIME_BITS) | (int(status) << (_TIME_BITS + _UID_BITS))
    return struct.pack("<Q", word)


def unpack_transition(record: bytes) -> tuple[int, int, int]:
    """(microseconds, uid, status) of one record."""
    (word,) = struct.unpack("<Q", record)
    return word & _TIME_MASK, (word >> _TIME_BITS) & _UID_MASK, (word >> (_TIME_BITS + _UID_BITS)) & 7


def tree_xml_with_uids(tree: BehaviorTree, catalogue) -> str:
    """The tree as v4 XML with `_uid` on every node, each SubTree instance written out once per use."""
    root = ET.Element("root", {"BTCPP_format": "4", "main_tree_to_execute": tree.main})
    trees = tree.tree_map
    counter = [0]
    pending: list[tuple[str, str, Node]] = [(tree.main, "", trees[tree.main])]

    def emit(node: Node, parent: ET.Element, prefix: str) -> None:
        counter[0] += 1
        uid = counter[0]
        attrs = {}
        if node.id == "SubTree":
            attrs["ID"] = node.subtree
        if node.name:
            attrs["name"] = node.name
        for key, value in node.ports:
            attrs[key] = value
        attrs["_uid"] = str(uid)
        tag = node.id
        if node.id == "SubTree":
            fullpath = f"{prefix}{node.subtree}::{uid}"
            attrs["_fullpath"] = fullpath
            element = ET.SubElement(parent, tag, attrs)
            body = ET.SubElement(root, "BehaviorTree", {"ID": node.subtree, "_fullpath": fullpath})
            emit(trees[node.subtree], body, fullpath + "/")
            return
        attrs["_fullpath"] = prefix + (node.name or node.id)
        element = ET.SubElement(parent, tag, attrs)
        for child in node.children:
            emit(child, element, prefix)

    main_id, _, main_root = pending[0]
    main = ET.Element("BehaviorTree", {"ID": main_id, "_fullpath": ""})
    root.insert(0, main)
    emit(main_root, main, "")
    model = SafeET.fromstring(write_nodes_model(catalogue).encode("utf-8")).find("TreeNodesModel")
    if model is not None:
        root.append(model)
    ET.indent(root, space="    ")
    return ET.tostring(root, encoding="unicode")


class BtLogWriter:
    """Writes one vehicle's `.btlog` (see the module docstring); `close()` or use as a context manager."""

    def __init__(self, path: str | Path, *, tree: BehaviorTree, catalogue, n_nodes: int, sim_time: float,
                 wall_time: float | None = None):
        self.path = Path(path)
        if self.path.suffix != ".btlog":
            raise ValueError(f"{self.path}: a Groot2 log file must end in .btlog")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        xml = tree_xml_with_uids(tree, catalogue).encode("utf-8")
        self._file = open(self.path, "wb")
        self._file.write(struct.pack("<i", len(xml)))
        self._file.write(xml)
        start = wallclock.time() if wall_time is None else wall_time
        self._file.write(struct.pack("<q", int(round(start * 1e6))))
        self.start_sim_time = float(sim_time)
        self.previous = np.zeros(n_nodes, dtype=np.uint8)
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
        n = len(out) // 8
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
    if len(data) < 12:
        raise ValueError(f"{path}: too short for a .btlog file")
    (n,) = struct.unpack_from("<i", data, 0)
    if n < 0 or 4 + n + 8 > len(data) or (len(data) - 12 - n) % 8:
        raise ValueError(f"{path}: not a .btlog file (XML length {n}, file size {len(data)})")
    xml = data[4:4 + n].decode("utf-8")
    (first,) = struct.unpack_from("<q", data, 4 + n)
    body = data[12 + n:]
    records = [unpack_transition(body[k:k + 8]) for k in range(0, len(body), 8)]
    return xml, first, records
