#!/usr/bin/env python3
"""rostest checker of task reconstruction (tests/rostest/synth_reconstruct.test).

fleet_sim runs a three-vehicle search world (synth_reconstruct_world.yaml) at 5x real time, the red
executive runs the Z search, and bt_synthesizer watches the red team (~reconstruct) with a tiny
re-plan budget. Mid-mission the checker disables red_0 through /fleet/strike (blue_0 lies moored
next to it; every strike destroys). Checked:

- the synthesizer sees the loss and publishes its reconstruction (~reconstruction JSON) within
  RECONSTRUCTION_WALL_LIMIT s of wall time: red_0 lost, red_1 and red_2 the survivors;
- the tree it chose is latched on /red_1/bt/xml and /red_2/bt/xml (not on red_0's), and the
  executive runs it (running_xml): a redesign that beat the running tree on the mission that is
  left is swapped in, otherwise the running tree stays;
- red_1 and red_2 keep moving throughout, from the strike until 10 s of sim time after the new
  tree: every command they get while ticked has a positive speed (zero only while the stale-odometry
  rule holds a vehicle), and their odometry speed never drops below 0.3 m/s.
"""
import json
import time
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from auv_bt_exec.msg import BTStatus
from auv_bt_exec.topic_record import TopicRecord, sim_now, wait_sim, wait_until
from auv_dynamics_cpp.msg import VehicleCommand, VehicleStatus
from auv_dynamics_cpp.srv import Strike
from bt_synth import paths
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.library import load_library

RED = ["red_0", "red_1", "red_2"]
SURVIVORS = ["red_1", "red_2"]
RECONSTRUCTION_WALL_LIMIT = 60.0     # s of wall time from the strike to the re-planned tree


def stamped(value):
    """Keep a message's header stamp with `value(msg)`: commands and BTStatus are matched by stamp."""
    return lambda msg: (msg.header.stamp.to_sec(), value(msg))


class ReconstructCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("synth_reconstruct_check")
        cls.catalogue = load_library(paths.DEFAULT_LIBRARY).catalogue
        cls.record = TopicRecord()
        for n in RED:
            cls.record.follow("/%s/cmd" % n, VehicleCommand, stamped(lambda msg: msg.speed))
            cls.record.follow("/%s/odom" % n, Odometry, lambda msg: msg.twist.twist.linear.x)
            cls.record.follow("/%s/bt/status" % n, BTStatus, stamped(lambda msg: msg.ticked))
            cls.record.follow("/%s/status" % n, VehicleStatus, lambda msg: msg.alive)
            cls.record.follow("/%s/bt/running_xml" % n, String, lambda msg: msg.data)
        cls.record.follow("/bt_synthesizer/reconstruction", String, lambda msg: (time.time(), json.loads(msg.data)))

    def test_a_disabled_vehicle_triggers_a_replan_and_the_survivors_keep_moving(self):
        record = self.record
        wait_until("the red team starting",
                   lambda: all(record.count("/%s/bt/status" % n) and record.latest("/%s/bt/running_xml" % n)
                               and (record.latest("/%s/odom" % n) or 0.0) > 1.0 for n in RED),
                   wall_seconds=40.0)
        z_search = read_tree_file(paths.TREES_DIR / "z_search.xml", self.catalogue)
        for n in RED:
            self.assertEqual(read_tree_text(record.latest("/%s/bt/running_xml" % n), self.catalogue).canonical(),
                             z_search.canonical())
        self.assertEqual(record.series("/bt_synthesizer/reconstruction"), [], "a reconstruction before any loss")
        rospy.wait_for_service("/fleet/strike", timeout=10.0)
        strike_wall, strike_sim = time.time(), sim_now()
        result = rospy.ServiceProxy("/fleet/strike", Strike)(shooter="blue_0", target="red_0").result
        self.assertEqual(result, 2, "the strike on red_0 did not destroy it (code %d)" % result)

        wait_until("a reconstruction after the strike", lambda: record.count("/bt_synthesizer/reconstruction") > 0,
                   wall_seconds=RECONSTRUCTION_WALL_LIMIT)
        recon_sim, (recon_wall, report) = record.series("/bt_synthesizer/reconstruction")[0]
        rospy.loginfo("reconstruction %.1f s wall (%.1f s sim) after the strike: %s", recon_wall - strike_wall,
                      recon_sim - strike_sim, report)
        self.assertEqual(report["lost"], ["red_0"])
        self.assertEqual(report["survivors"], SURVIVORS)
        self.assertEqual(report["renamed"], {"red_1": "red_0", "red_2": "red_1"})
        self.assertIn(report["chosen"], ("redesign", "running"))
        with open(report["tree_path"]) as f:
            chosen = read_tree_text(f.read(), self.catalogue)
        for n in SURVIVORS:
            latched = rospy.wait_for_message("/%s/bt/xml" % n, String, timeout=10.0).data
            self.assertEqual(read_tree_text(latched, self.catalogue).canonical(), chosen.canonical())
        if report["chosen"] == "redesign":
            self.assertGreater(report["redesign_f"], report["running_f"] if report["running_f"] is not None
                               else float("-inf"))
            self.assertNotEqual(chosen.canonical(), z_search.canonical())
        wait_until("the executive running the chosen tree",
                   lambda: all(read_tree_text(record.latest("/%s/bt/running_xml" % n), self.catalogue).canonical()
                               == chosen.canonical() for n in SURVIVORS),
                   wall_seconds=max(1.0, recon_wall + 10.0 - time.time()))
        wait_sim(10.0, wall_seconds=10.0 / 5.0 * 3 + 10)
        end_sim = sim_now()
        cmds = {n: [(t, s) for t, s in record.values("/%s/cmd" % n) if strike_sim <= t <= end_sim] for n in SURVIVORS}
        speed = {n: [s for t, s in record.series("/%s/odom" % n) if strike_sim <= t <= end_sim] for n in SURVIVORS}
        ticked = {n: {round(t, 3): ticked for t, ticked in record.values("/%s/bt/status" % n)} for n in SURVIVORS}
        self.assertFalse(record.latest("/red_0/status", True), "red_0 still reports alive")
        for n in SURVIVORS:
            self.assertTrue(record.latest("/%s/status" % n), "%s is not alive" % n)
            self.assertGreaterEqual(len(cmds[n]), 5, "%s: only %d commands after the strike" % (n, len(cmds[n])))
            stopped = [(t, s) for t, s in cmds[n] if s <= 0.0 and ticked[n].get(round(t, 3), True)]
            self.assertEqual(stopped, [], "%s was commanded to stop while ticked: %s" % (n, stopped))
            self.assertGreater(min(speed[n]), 0.3, "%s slowed to %.2f m/s" % (n, min(speed[n])))


if __name__ == "__main__":
    rostest.rosrun("bt_synth_py", "synth_reconstruct", ReconstructCheck)
