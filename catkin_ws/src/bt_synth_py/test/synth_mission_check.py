#!/usr/bin/env python3
"""rostest checker of `mission.launch synth:=true` (tests/rostest/synth_mission.test).

The launch file's own wiring: the red executive starts without a tree, so the red team holds
(no BTStatus, no command); bt_synthesizer designs at start (~auto) and latches the tree on every
red vehicle's /<v>/bt/xml; the red executive then runs exactly that tree (running_xml), ticks it
and the red vehicles move; the blue executive runs its shipped tree throughout.
"""
import math
import threading
import time
import unittest

import rospy
import rostest
from auv_dynamics_cpp.msg import VehicleCommand
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from auv_bt_exec.msg import BTStatus
from bt_synth.groot import read_tree_text
from bt_synth.library import load_library
from bt_synth import paths

RED = ["red_%d" % k for k in range(6)]


class SynthMissionCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("synth_mission_check")
        cls.lock = threading.Lock()
        cls.catalogue = load_library(paths.DEFAULT_LIBRARY).catalogue
        cls.events = []             # (sim time, kind, vehicle)
        cls.odom = {n: [] for n in RED}
        cls.designed = {}
        cls.running = {}
        for n in RED:
            rospy.Subscriber("/%s/bt/status" % n, BTStatus, cls.on_status, callback_args=n)
            rospy.Subscriber("/%s/cmd" % n, VehicleCommand, cls.on_cmd, callback_args=n)
            rospy.Subscriber("/%s/odom" % n, Odometry, cls.on_odom, callback_args=n)
            rospy.Subscriber("/%s/bt/xml" % n, String, cls.on_designed, callback_args=n)
            rospy.Subscriber("/%s/bt/running_xml" % n, String, cls.on_running, callback_args=n)
        cls.blue = []
        rospy.Subscriber("/blue_0/bt/status", BTStatus, lambda m: cls.blue.append(m))

    @classmethod
    def on_status(cls, msg, name):
        with cls.lock:
            cls.events.append((rospy.Time.now().to_sec(), "status" if msg.ticked else "frozen", name))

    @classmethod
    def on_cmd(cls, msg, name):
        with cls.lock:
            cls.events.append((rospy.Time.now().to_sec(), "cmd", name))

    @classmethod
    def on_odom(cls, msg, name):
        p = msg.pose.pose.position
        with cls.lock:
            cls.odom[name].append((rospy.Time.now().to_sec(), p.x, p.y))

    @classmethod
    def on_designed(cls, msg, name):
        with cls.lock:
            cls.designed.setdefault(name, (rospy.Time.now().to_sec(), msg.data))

    @classmethod
    def on_running(cls, msg, name):
        with cls.lock:
            cls.running[name] = msg.data

    def test_the_team_holds_then_runs_its_designed_tree(self):
        wall0 = time.time()
        while True:
            with self.lock:
                got = len(self.designed) == len(RED)
            if got:
                break
            self.assertLess(time.time() - wall0, 60.0, "no designed tree on /red_<k>/bt/xml within 60 s wall")
            time.sleep(0.05)
        with self.lock:
            designed = dict(self.designed)
        first = min(t for t, _ in designed.values())
        xml = designed["red_0"][1]
        self.assertTrue(all(x == xml for _, x in designed.values()), "the red vehicles got different trees")
        tree = read_tree_text(xml, self.catalogue, path="red_0/bt/xml")
        start = rospy.Time.now().to_sec()
        while rospy.Time.now().to_sec() - start < 15.0:
            self.assertLess(time.time() - wall0, 90.0, "sim time stalled")
            time.sleep(0.05)
        with self.lock:
            events = list(self.events)
            running = dict(self.running)
            odom = {n: list(v) for n, v in self.odom.items()}
            blue = list(self.blue)
        # a BTStatus or command sent before the tree was published could only come from another tree
        early = [e for e in events if e[0] < first - 1.0]
        self.assertEqual(early, [], "the red team was driven before its tree arrived")
        for n in RED:
            self.assertEqual(read_tree_text(running[n], self.catalogue).canonical(), tree.canonical())
            ticked = [e for e in events if e[2] == n and e[1] == "status"]
            self.assertGreaterEqual(len(ticked), 8, "%s ticked %d times with the designed tree" % (n, len(ticked)))
            after = [(x, y) for t, x, y in odom[n] if t >= first]
            moved = math.hypot(after[-1][0] - after[0][0], after[-1][1] - after[0][1])
            self.assertGreater(moved, 10.0, "%s moved only %.1f m with the designed tree" % (n, moved))
        self.assertGreater(len(blue), 10, "the blue executive did not run")


if __name__ == "__main__":
    rostest.rosrun("bt_synth_py", "synth_mission", SynthMissionCheck)
