"""`.btlog` files (BT.CPP FileLogger2 format) written by the executive."""
import struct
import time

import defusedxml.ElementTree as SafeET
import numpy as np
import pytest

from auv_bt_exec.btlog import (
    BtLogWriter,
    pack_transition,
    read_btlog,
    tree_xml_with_uids,
    unpack_transition,
)
from bt_synth import paths
from bt_synth.groot import read_tree_text
from bt_synth.library import load_library
from bt_synth.plan import build_plan

TREE = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence name="top">
      <SubTree ID="Leg"/>
      <Hold/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Leg">
    <Fallback><Inverter><Hold/></Inverter><Hold/></Fallback>
  </BehaviorTree>
</root>"""


@pytest.fixture(scope="module")
def catalogue():
    return load_library(paths.DEFAULT_LIBRARY).catalogue


def test_transition_record_is_48_bit_time_16_bit_uid_8_bit_status_little_endian():
    record = pack_transition(123456, 7, 2)
    assert len(record) == 9
    assert record == (123456).to_bytes(6, "little") + struct.pack("<HB", 7, 2)
    assert unpack_transition(record) == (123456, 7, 2)
    with pytest.raises(ValueError):
        pack_transition(0, 70000, 1)


def test_header_xml_numbers_nodes_depth_first_with_subtree_bodies_after_their_subtree_node(catalogue):
    tree = read_tree_text(TREE, catalogue)
    root = SafeET.fromstring(tree_xml_with_uids(build_plan(tree, catalogue), catalogue))
    trees = root.findall("BehaviorTree")
    assert [t.get("ID") for t in trees] == ["Main", "Leg"]
    main = [(e.tag, e.get("_uid")) for e in trees[0].iter() if e.tag != "BehaviorTree"]
    assert main == [("Sequence", "1"), ("SubTree", "2"), ("Hold", "7")]
    assert trees[1].get("_fullpath") == "Leg::2" == trees[0].find(".//SubTree").get("_fullpath")
    leg = [(e.tag, e.get("_uid")) for e in trees[1].iter() if e.tag != "BehaviorTree"]
    assert leg == [("Fallback", "3"), ("Inverter", "4"), ("Hold", "5"), ("Hold", "6")]
    assert root.find("TreeNodesModel") is not None


def test_writer_logs_returned_status_then_reset_to_idle_and_reads_back(tmp_path, catalogue):
    tree = read_tree_text(TREE, catalogue)
    path = tmp_path / "red_0.btlog"
    plan = build_plan(tree, catalogue)
    with BtLogWriter(path, plan=plan, catalogue=catalogue, sim_time=10.0, wall_time=1000.0) as log:
        # Tick 1: root RUNNING; node 7 returned RUNNING.
        running = np.array([1, 0, 0, 0, 0, 0, 1], dtype=np.uint8)
        assert log.log_tick(sim_time=11.0, statuses=running, returned=running, ticked=running > 0) == 2
        # Tick 2: the same statuses: nothing to write.
        assert log.log_tick(sim_time=12.0, statuses=running, returned=running, ticked=running > 0) == 0
        # Tick 3: node 7 returned SUCCESS, the root completed: everything shows IDLE.
        idle = np.zeros(7, dtype=np.uint8)
        returned = np.array([2, 0, 0, 0, 0, 0, 2], dtype=np.uint8)
        assert log.log_tick(sim_time=12.5, statuses=idle, returned=returned, ticked=returned > 0) == 4
    xml, first, records = read_btlog(path)
    assert first == 1000 * 1_000_000
    assert "_uid" in xml
    assert records == [(1_000_000, 1, 1), (1_000_000, 7, 1),
                       (2_500_000, 1, 2), (2_500_000, 1, 0), (2_500_000, 7, 2), (2_500_000, 7, 0)]


def test_log_file_must_end_in_btlog_and_truncated_files_are_refused(tmp_path, catalogue):
    tree = read_tree_text(TREE, catalogue)
    with pytest.raises(ValueError, match="btlog"):
        BtLogWriter(tmp_path / "x.log", plan=build_plan(tree, catalogue), catalogue=catalogue, sim_time=0.0)
    bad = tmp_path / "bad.btlog"
    bad.write_bytes(b"BTCPP4-FileLogger2\x01" + struct.pack("<i", 500) + b"<root/>" + bytes(16))
    with pytest.raises(ValueError, match="not a .btlog"):
        read_btlog(bad)
    bad.write_bytes(struct.pack("<i", 7) + b"<root/>" + bytes(8))       # no magic: an older layout
    with pytest.raises(ValueError, match="BTCPP4-FileLogger2"):
        read_btlog(bad)


SMALL = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence name="top"><Hold/><Inverter><Hold/></Inverter></Sequence>
  </BehaviorTree>
</root>"""


def test_our_file_has_the_layout_of_behaviortree_cpp_file_logger2(tmp_path, catalogue):
    import behaviortreepy as bt
    factory = bt.BehaviorTreeFactory()
    factory.register_simple_action("Hold", lambda node: bt.NodeStatus.SUCCESS)   # Hold always succeeds

    def log_one_tick(theirs):
        tree = factory.create_tree_from_text(SMALL)
        logger = bt.FileLogger(tree, str(theirs))
        assert tree.tick_once() == bt.NodeStatus.FAILURE
        # FileLogger2 writes from a thread: flush, then wait until its twelve records are in the file.
        header = 19 + 4 + struct.unpack_from("<i", theirs.read_bytes(), 19)[0] + 8
        deadline = time.monotonic() + 5.0
        while theirs.stat().st_size < header + 12 * 9 and time.monotonic() < deadline:
            logger.flush()
            time.sleep(0.02)
        del logger
        return (theirs.stat().st_size - header) % 9 == 0

    # About one file in seven, BT.CPP's logger thread leaves 8 stray bytes after the records (seen with
    # behaviortreepy 0.1.4 when flush races its writer); such a file is not the layout under test, so it
    # is made again (at most five times).
    for attempt in range(5):
        theirs = tmp_path / f"bt_cpp_{attempt}.btlog"
        if log_one_tick(theirs):
            break
    # BT.CPP: Sequence RUNNING, Hold RUNNING then SUCCESS, Inverter RUNNING, its child RUNNING,
    # SUCCESS then IDLE, Inverter FAILURE, the Sequence resets its children and fails, then the
    # tree resets it.
    their_xml, their_first, their_records = read_btlog(theirs)
    assert [(uid, status) for _, uid, status in their_records] == [
        (1, 1), (2, 1), (2, 2), (3, 1), (4, 1), (4, 2), (4, 0), (3, 3), (2, 0), (3, 0), (1, 3), (1, 0)]

    ours = tmp_path / "ours.btlog"
    with BtLogWriter(ours, plan=build_plan(read_tree_text(SMALL, catalogue), catalogue), catalogue=catalogue,
                     sim_time=0.0) as log:
        returned = np.array([3, 2, 3, 2], dtype=np.uint8)
        log.log_tick(sim_time=0.001, statuses=np.zeros(4, dtype=np.uint8), returned=returned,
                     ticked=np.ones(4, dtype=bool))
    our_xml, our_first, our_records = read_btlog(ours)
    assert ours.read_bytes()[:19] == theirs.read_bytes()[:19] == b"BTCPP4-FileLogger2\x01"
    assert abs(our_first - their_first) < 600 * 1_000_000         # both: wall clock, microseconds

    def nodes(xml):
        root = SafeET.fromstring(xml)
        main = root.find("BehaviorTree")
        return main.get("ID"), main.get("_fullpath"), [
            (e.tag, e.get("name"), e.get("_uid")) for e in main.iter() if e.tag != "BehaviorTree"]

    assert nodes(our_xml) == nodes(their_xml) == ("Main", "", [
        ("Sequence", "top", "1"), ("Hold", "Hold", "2"), ("Inverter", "Inverter", "3"), ("Hold", "Hold", "4")])
    # The same transitions per node (the order within a tick and the RUNNING steps of a tick that
    # completes at once aside): each node's last status is IDLE, after what it returned.
    for records in (our_records, their_records):
        last = {}
        for _, uid, status in records:
            last.setdefault(uid, []).append(status)
        assert {uid: s[-2:] for uid, s in last.items()} == {1: [3, 0], 2: [2, 0], 3: [3, 0], 4: [2, 0]}
    assert {usec for usec, _, _ in our_records} == {1000}
