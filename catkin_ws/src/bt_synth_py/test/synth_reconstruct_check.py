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
import threading
import time
import unittest

import rospy
import rostest
from auv_dynamics_cpp.msg import VehicleCommand, VehicleStatus
from auv_dynamics_cpp.srv import Strike
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from auv_bt_exec.msg import BTStatus
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.library import load_library
from bt_synth import paths

RED = ["red_0", "red_1", "red_2"]
SURVIVORS = ["red_1", "red_2"]
RECONSTRUCTION_WALL_LIMIT = 60.0     # s of wall time from the strike to the re-planned tree


class ReconstructCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("synth_reconstruct_check")
        cls.lock = threading.Lock()
        cls.catalogue = load_library(paths.DEFAULT_LIBRARY).catalogue
        cls.cmds = {n: [] for n in RED}
        cls.speed = {n: [] for n in RED}
        cls.ticked = {n: {} for n in RED}
        cls.alive = {}
        cls.running_xml = {}
        cls.reconstruction = []
        for n in RED:
            rospy.Subscriber("/%s/cmd" % n, VehicleCommand, cls.on_cmd, callback_args=n)
            rospy.Subscriber("/%s/odom" % n, Odometry, cls.on_odom, callback_args=n)
            rospy.Subscriber("/%s/bt/status" % n, BTStatus, cls.on_status, callback_args=n)
            rospy.Subscriber("/%s/status" % n, VehicleStatus, cls.on_vehicle, callback_args=n)
            rospy.Subscriber("/%s/bt/running_xml" % n, String, cls.on_running_xml, callback_args=n)
        rospy.Subscriber("/bt_synthesizer/reconstruction", String, cls.on_reconstruction)

    @classmethod
    def on_cmd(cls, msg, name):
        with cls.lock:
            cls.cmds[name].append((msg.header.stamp.to_sec(), msg.speed))

    @classmethod
    def on_odom(cls, msg, name):
        with cls.lock:
            cls.speed[name].append((rospy.Time.now().to_sec(), msg.twist.twist.linear.x))

    @classmethod
    def on_status(cls, msg, name):
        with cls.lock:
            cls.ticked[name][round(msg.header.stamp.to_sec(), 3)] = msg.ticked

    @classmethod
    def on_vehicle(cls, msg, name):
        with cls.lock:
            cls.alive[name] = msg.alive

    @classmethod
    def on_running_xml(cls, msg, name):
        with cls.lock:
            cls.running_xml[name] = msg.data

    @classmethod
    def on_reconstruction(cls, msg):
        with cls.lock:
            cls.reconstruction.append((time.time(), rospy.Time.now().to_sec(), json.loads(msg.data)))

    def wait_sim(self, seconds, wall_limit):
        start_wall, start = time.time(), rospy.Time.now().to_sec()
        while rospy.Time.now().to_sec() - start < seconds:
            self.assertLess(time.time() - start_wall, wall_limit, "sim time stalled")
            time.sleep(0.05)

    def test_a_disabled_vehicle_triggers_a_replan_and_the_survivors_keep_moving(self):
        wall0 = time.time()
        while True:
            with self.lock:
                ready = all(self.ticked[n] for n in RED) and all(n in self.running_xml for n in RED)
                moving = all(self.speed[n] and self.speed[n][-1][1] > 1.0 for n in RED)
            if ready and moving:
                break
            self.assertLess(time.time() - wall0, 40.0, "the red team did not start")
            time.sleep(0.05)
        z_search = read_tree_file(paths.TREES_DIR / "z_search.xml", self.catalogue)
        with self.lock:
            for n in RED:
                self.assertEqual(read_tree_text(self.running_xml[n], self.catalogue).canonical(),
                                 z_search.canonical())
            self.assertEqual(self.reconstruction, [], "a reconstruction before any loss")
        rospy.wait_for_service("/fleet/strike", timeout=10.0)
        strike_wall, strike_sim = time.time(), rospy.Time.now().to_sec()
        result = rospy.ServiceProxy("/fleet/strike", Strike)(shooter="blue_0", target="red_0").result
        self.assertEqual(result, 2, "the strike on red_0 did not destroy it (code %d)" % result)

        while True:
            with self.lock:
                done = list(self.reconstruction)
            if done:
                break
            self.assertLess(time.time() - strike_wall, RECONSTRUCTION_WALL_LIMIT,
                            "no reconstruction within %.0f s wall of the strike" % RECONSTRUCTION_WALL_LIMIT)
            time.sleep(0.05)
        recon_wall, recon_sim, report = done[0]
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
        while True:
            with self.lock:
                running = {n: self.running_xml[n] for n in SURVIVORS}
            if all(read_tree_text(x, self.catalogue).canonical() == chosen.canonical() for x in running.values()):
                break
            self.assertLess(time.time() - recon_wall, 10.0, "the executive does not run the chosen tree")
            time.sleep(0.05)
        self.wait_sim(10.0, 10.0 / 5.0 * 3 + 10)
        end_sim = rospy.Time.now().to_sec()
        with self.lock:
            cmds = {n: [(t, s) for t, s in self.cmds[n] if strike_sim <= t <= end_sim] for n in SURVIVORS}
            speed = {n: [s for t, s in self.speed[n] if strike_sim <= t <= end_sim] for n in SURVIVORS}
            ticked = {n: dict(self.ticked[n]) for n in SURVIVORS}
            alive = dict(self.alive)
        self.assertFalse(alive.get("red_0", True), "red_0 still reports alive")
        for n in SURVIVORS:
            self.assertTrue(alive.get(n), "%s is not alive" % n)
            self.assertGreaterEqual(len(cmds[n]), 5, "%s: only %d commands after the strike" % (n, len(cmds[n])))
            stopped = [(t, s) for t, s in cmds[n] if s <= 0.0 and ticked[n].get(round(t, 3), True)]
            self.assertEqual(stopped, [], "%s was commanded to stop while ticked: %s" % (n, stopped))
            self.assertGreater(min(speed[n]), 0.3, "%s slowed to %.2f m/s" % (n, min(speed[n])))


if __name__ == "__main__":
    rostest.rosrun("bt_synth_py", "synth_reconstruct", ReconstructCheck)
