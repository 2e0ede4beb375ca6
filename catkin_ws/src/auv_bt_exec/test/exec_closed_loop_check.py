#!/usr/bin/env python3
"""rostest checker for the closed loop (tests/rostest/exec_closed_loop.test).

fleet_sim runs coop_search.yaml at 5x real time; one bt_executive per team
ticks the shipped trees (red: coop_search_manual.xml, blue:
moored_threat.xml). The red executive reads red_0's odometry through this
checker (remapped to /exec_relay/red_0/odom), so the checker can cut it off.
Checked, within a bounded wall time:

- BTStatus flows for every vehicle, its uids are 1..n depth-first and every
  status is a BT.CPP code; the red root is RUNNING (the search runs);
- through the whole run (every message, up to the end of the test), every
  ticked vehicle's root shows what its tree returned, never IDLE (SUCCESS
  for the blue moored threat, whose tree completes every tick, so that
  BT.CPP's statuses after the tick are all IDLE); the ticks are
  consecutive, none missing; a vehicle is not ticked before its first
  odometry, for red_0 during the cut, and else seldom (odometry delayed past
  the timeout on a loaded host);
- commands arrive on every red vehicle's /<v>/cmd;
- the red team's coverage (/fleet/state) grows under the search tree and
  the red vehicles move away from their starts;
- stale odometry: with red_0's odometry cut for 3 s of sim time, the
  executive commands red_0 zero speed within 0.5 s + one control period
  (+ margin), keeps it at zero while the cut lasts, and commands it a
  non-zero speed again once odometry returns; during the cut its BTStatus
  says it was not ticked.

Observation (a second test): every red vehicle's /<v>/bt/running_xml (latched)
numbers the nodes its BTStatus refers to, and a Groot2 client (ZeroMQ, the
protocol of BT.CPP's Groot2Publisher) on red_1's port (~groot_port + 2) gets
that same XML and a status buffer whose root shows the search RUNNING.
"""
import struct
import threading
import time
import unittest
import xml.etree.ElementTree as ET

import rospy
import rostest
import zmq
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from auv_bt_exec.msg import BTStatus
from auv_bt_exec.topic_record import TopicRecord, distance_moved, odom_xy, sim_now, wait_sim, wait_until
from auv_dynamics_cpp.msg import FleetState, VehicleCommand

RED = ["red_0", "red_1", "red_2", "red_3", "red_4", "red_5"]
BLUE = ["blue_0", "blue_1"]
RELAYED = "red_0"


def red_coverage(msg):
    return msg.coverage[list(msg.teams).index("red")] if "red" in msg.teams else None


class ClosedLoopCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("exec_closed_loop_check")
        cls.rtf = float(rospy.get_param("~real_time_factor", 5.0))
        cls.period = float(rospy.get_param("~control_period", 1.0))
        cls.groot_port = int(rospy.get_param("~groot_port"))
        cls.record = TopicRecord()
        for n in RED + BLUE:
            cls.record.follow("/%s/bt/status" % n, BTStatus)
        for n in RED:
            cls.record.follow("/%s/cmd" % n, VehicleCommand, lambda msg: (msg.speed, msg.heading))
            cls.record.follow("/%s/odom" % n, Odometry, odom_xy)
            cls.record.follow("/%s/bt/running_xml" % n, String, lambda msg: msg.data)
        cls.record.follow("/fleet/state", FleetState, red_coverage)
        # red_0's executive reads its odometry from /exec_relay/red_0/odom: this check relays it, and cuts it.
        cls.relay_on = threading.Event()
        cls.relay_on.set()
        cls.relay_pub = rospy.Publisher("/exec_relay/%s/odom" % RELAYED, Odometry, queue_size=10)
        rospy.Subscriber("/%s/odom" % RELAYED, Odometry, cls.relay)

    @classmethod
    def relay(cls, msg):
        if cls.relay_on.is_set():
            cls.relay_pub.publish(msg)

    def status(self, name):
        return self.record.series("/%s/bt/status" % name)

    def cmds(self, name):
        """(sim time, speed, heading) of every command to `name`."""
        return [(t, speed, heading) for t, (speed, heading) in self.record.series("/%s/cmd" % name)]

    def wait_sim(self, seconds, wall_limit):
        wait_sim(seconds, wall_seconds=wall_limit)

    def test_closed_loop(self):
        wall0 = time.time()
        wait_until("BTStatus from every vehicle", lambda: all(self.status(n) for n in RED + BLUE), wall_seconds=30.0)
        self.wait_sim(25.0, 25.0 / self.rtf * 3 + 10)
        status = {n: self.status(n) for n in RED + BLUE}
        cmds = {n: self.cmds(n) for n in RED}
        coverage = [(t, c) for t, c in self.record.series("/fleet/state") if c is not None]
        moved = {n: distance_moved(self.record.values("/%s/odom" % n)) for n in RED}
        for n in RED + BLUE:
            msgs = [m for _, m in status[n]]
            self.assertGreaterEqual(len(msgs), 10, "%s: only %d BTStatus messages" % (n, len(msgs)))
            last = msgs[-1]
            self.assertEqual(last.vehicle, n)
            self.assertEqual(list(last.uids), list(range(1, len(last.uids) + 1)))
            self.assertEqual(len(bytearray(last.statuses)), len(last.uids))
            self.assertTrue(all(s <= BTStatus.SKIPPED for s in bytearray(last.statuses)))
            ticks = [m.tick for m in msgs]
            self.assertEqual(ticks, sorted(ticks))
        for n in RED:
            self.assertEqual(status[n][-1][1].tree_id, "MainTree")
            self.assertEqual(bytearray(status[n][-1][1].statuses)[0], BTStatus.RUNNING,
                             "%s: the search tree's root is not RUNNING" % n)
            self.assertGreaterEqual(len(cmds[n]), 10, "%s: only %d commands" % (n, len(cmds[n])))
            self.assertGreater(max(s for _, s, _ in cmds[n]), 0.5, "%s was never commanded to move" % n)
            self.assertGreater(moved[n], 10.0, "%s moved only %.1f m" % (n, moved[n]))
        self.assertGreater(len(coverage), 5)
        self.assertGreater(coverage[-1][1], coverage[0][1] + 0.01,
                           "red coverage did not grow: %.4f -> %.4f" % (coverage[0][1], coverage[-1][1]))

        # Stale odometry: cut red_0's relayed odometry for 3 s of sim time.
        self.relay_on.clear()
        cut = sim_now()
        self.wait_sim(3.0, 3.0 / self.rtf * 3 + 5)
        during = [(t, s) for t, s, _ in self.cmds(RELAYED) if t > cut]
        self.relay_on.set()
        restored = sim_now()
        deadline = cut + 0.5 + self.period + 0.3
        late = [(t, s) for t, s in during if t > deadline]
        self.assertTrue(late, "no command to %s during the odometry cut" % RELAYED)
        self.assertTrue(all(s == 0.0 for _, s in late),
                        "%s commanded %s after its odometry stopped" % (RELAYED, late))
        zero_at = min(t for t, s in during if s == 0.0)
        self.assertLessEqual(zero_at - cut, 0.5 + self.period + 0.3)
        self.wait_sim(3.0, 3.0 / self.rtf * 3 + 5)
        after = [s for t, s, _ in self.cmds(RELAYED) if t > restored]
        self.assertTrue(any(s > 0.5 for s in after),
                        "%s not commanded to move again after its odometry returned: %s" % (RELAYED, after))
        self.check_every_root_status(cut, restored)
        self.assertLess(time.time() - wall0, 60.0)

    def check_every_root_status(self, cut, restored):
        expected = {n: (BTStatus.RUNNING, BTStatus.SUCCESS, BTStatus.FAILURE) for n in RED}
        expected.update({n: (BTStatus.SUCCESS,) for n in BLUE})
        status = {n: self.status(n) for n in RED + BLUE}
        for n in RED + BLUE:
            msgs = [m for _, m in status[n]]
            self.assertGreaterEqual(len(msgs), 25, "%s: only %d BTStatus messages" % (n, len(msgs)))
            ticks = [m.tick for m in msgs]
            self.assertEqual(ticks, list(range(ticks[0], ticks[0] + len(ticks))), "%s: ticks missing" % n)
            for m in msgs:
                root = bytearray(m.statuses)[0]
                if m.ticked:
                    self.assertIn(root, expected[n], "%s tick %d: root shows %d, not one of %s (statuses %s)"
                                  % (n, m.tick, root, expected[n], list(bytearray(m.statuses))))
            first = next((k for k, (_, m) in enumerate(status[n]) if m.ticked), None)
            self.assertIsNotNone(first, "%s was never ticked" % n)
            frozen = [t for t, m in status[n][first:] if not m.ticked]
            if n == RELAYED:
                inside = [t for t in frozen if cut < t <= restored + self.period + 0.3]
                self.assertTrue(inside, "%s: no BTStatus says its tree was frozen during the cut" % n)
                frozen = [t for t in frozen if t not in inside]
            # A loaded host can delay odometry past the 0.5 s timeout now and then; the
            # fallback then freezes a vehicle's tree for a tick, which is the designed behaviour.
            self.assertLessEqual(len(frozen), max(2, len(msgs) // 10),
                                 "%s was not ticked at %s (outside any odometry cut)" % (n, frozen))


    def test_groot2_monitor_and_running_xml(self):
        wait_until("running_xml and BTStatus of every red vehicle",
                   lambda: all(self.record.latest("/%s/bt/running_xml" % n) and self.status(n) for n in RED),
                   wall_seconds=30.0)
        xmls = {n: self.record.latest("/%s/bt/running_xml" % n) for n in RED}
        last = {n: self.status(n)[-1][1] for n in RED}
        for n in RED:
            uids = sorted(int(e.get("_uid")) for e in ET.fromstring(xmls[n]).iter() if e.get("_uid"))
            self.assertEqual(uids, list(last[n].uids), "%s: running_xml does not number BTStatus's nodes" % n)
        context = zmq.Context()
        try:
            client = context.socket(zmq.REQ)
            client.setsockopt(zmq.RCVTIMEO, 5000)
            client.setsockopt(zmq.LINGER, 0)
            client.connect("tcp://127.0.0.1:%d" % (self.groot_port + 2))      # red_1

            def ask(kind, request_id):
                client.send_multipart([struct.pack("<BBI", 2, ord(kind), request_id)])
                reply = client.recv_multipart()
                self.assertEqual(reply[0][:6], struct.pack("<BBI", 2, ord(kind), request_id))
                return reply[1]

            self.assertEqual(ask("T", 1).decode(), xmls["red_1"])
            n_nodes = len(last["red_1"].uids)
            roots = []
            for k in range(10):
                buffer = ask("S", 2 + k)
                self.assertEqual(len(buffer), 3 * n_nodes)
                by_uid = {struct.unpack_from("<H", buffer, 3 * i)[0]: buffer[3 * i + 2] for i in range(n_nodes)}
                self.assertEqual(sorted(by_uid), list(range(1, n_nodes + 1)))
                roots.append(by_uid[1])
                time.sleep(0.1)
            self.assertIn(BTStatus.RUNNING, roots, "Groot2 status of red_1's root: %s" % roots)
        finally:
            context.destroy(0)


if __name__ == "__main__":
    rostest.rosrun("auv_bt_exec", "exec_closed_loop", ClosedLoopCheck)
