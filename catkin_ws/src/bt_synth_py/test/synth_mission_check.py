#!/usr/bin/env python3
"""rostest checker of `mission.launch synth:=true` (tests/rostest/synth_mission.test).

The launch file's own wiring: the red executive starts without a tree, so the red team holds
(no BTStatus, no command); bt_synthesizer designs at start (~auto) and latches the tree on every
red vehicle's /<v>/bt/xml; the red executive then runs exactly that tree (running_xml), ticks it
and the red vehicles move; the blue executive runs its shipped tree throughout.
"""
import time
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from auv_bt_exec.msg import BTStatus
from auv_bt_exec.topic_record import TopicRecord, distance_moved, odom_xy, wait_sim, wait_until
from auv_dynamics_cpp.msg import VehicleCommand
from bt_synth import paths
from bt_synth.groot import read_tree_text
from bt_synth.library import load_library

RED = ["red_%d" % k for k in range(6)]


class SynthMissionCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("synth_mission_check")
        cls.catalogue = load_library(paths.DEFAULT_LIBRARY).catalogue
        cls.record = TopicRecord()
        for n in RED:
            cls.record.follow("/%s/bt/status" % n, BTStatus, lambda msg: msg.ticked)
            cls.record.follow("/%s/cmd" % n, VehicleCommand, lambda msg: msg.speed)
            cls.record.follow("/%s/odom" % n, Odometry, odom_xy)
            cls.record.follow("/%s/bt/xml" % n, String, lambda msg: msg.data)
            cls.record.follow("/%s/bt/running_xml" % n, String, lambda msg: msg.data)
        cls.record.follow("/blue_0/bt/status", BTStatus)

    def test_the_team_holds_then_runs_its_designed_tree(self):
        wall0 = time.time()
        wait_until("a designed tree on every /red_<k>/bt/xml",
                   lambda: all(self.record.count("/%s/bt/xml" % n) for n in RED), wall_seconds=60.0)
        designed = {n: self.record.series("/%s/bt/xml" % n)[0] for n in RED}      # (arrival, xml) of the first
        first = min(t for t, _ in designed.values())
        xml = designed["red_0"][1]
        self.assertTrue(all(x == xml for _, x in designed.values()), "the red vehicles got different trees")
        tree = read_tree_text(xml, self.catalogue, path="red_0/bt/xml")
        wait_sim(15.0, wall_seconds=max(1.0, wall0 + 90.0 - time.time()))
        # a BTStatus or command sent before the tree was published could only come from another tree
        early = [(t, topic) for n in RED for topic in ("/%s/bt/status" % n, "/%s/cmd" % n)
                 for t, _ in self.record.series(topic) if t < first - 1.0]
        self.assertEqual(early, [], "the red team was driven before its tree arrived")
        for n in RED:
            running = self.record.latest("/%s/bt/running_xml" % n)
            self.assertEqual(read_tree_text(running, self.catalogue).canonical(), tree.canonical())
            ticked = sum(self.record.values("/%s/bt/status" % n))
            self.assertGreaterEqual(ticked, 8, "%s ticked %d times with the designed tree" % (n, ticked))
            moved = distance_moved([xy for t, xy in self.record.series("/%s/odom" % n) if t >= first])
            self.assertGreater(moved, 10.0, "%s moved only %.1f m with the designed tree" % (n, moved))
        self.assertGreater(self.record.count("/blue_0/bt/status"), 10, "the blue executive did not run")


if __name__ == "__main__":
    rostest.rosrun("bt_synth_py", "synth_mission", SynthMissionCheck)
