#!/usr/bin/env python3
"""rostest checker for namespacing, remaps and tf (tests/rostest/exec_namespace.test).

fleet_sim and the red bt_executive run inside the namespace `trial`; fleet_sim's
fleet/markers is remapped to viz/fleet_markers. Checked, within a bounded wall time:

- the fleet's topics exist under /trial (odometry, fleet state, the remapped markers) and not
  at the root (no /red_0/odom, no /fleet/state, no /fleet/markers);
- the executive found them: it publishes /trial/red_<k>/cmd and /trial/red_<k>/bt/status,
  and the vehicles it commands move (more than 5 m each);
- /trial/tf carries map -> red_<k>/base_link for every vehicle, at the pose the odometry reports
  at the same stamp;
- fleet_sim held sim time until the executive was up (~wait_for_teams): tick k of the red tree
  comes at most one control period (+ 0.5 s) after sim time k periods (the first tick about
  1 s in, not seconds late as when sim time runs while the executive starts).
"""
import math
import threading
import time
import unittest

import rospy
import rostest
import rosgraph
from auv_dynamics_cpp.msg import VehicleCommand
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage

from auv_bt_exec.msg import BTStatus

NS = "/trial"
RED = ["red_%d" % k for k in range(6)]


class NamespaceCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("exec_namespace_check")
        cls.lock = threading.Lock()
        cls.odom = {n: {} for n in RED}        # stamp -> (x, y, yaw)
        cls.tf = {n: {} for n in RED}
        cls.first = {}
        cls.cmds = {n: 0 for n in RED}
        cls.status = {n: 0 for n in RED}
        cls.tick_lag = []                      # stamp - tick * period of every BTStatus
        for n in RED:
            rospy.Subscriber("%s/%s/odom" % (NS, n), Odometry, cls.on_odom, callback_args=n)
            rospy.Subscriber("%s/%s/cmd" % (NS, n), VehicleCommand, cls.on_cmd, callback_args=n)
            rospy.Subscriber("%s/%s/bt/status" % (NS, n), BTStatus, cls.on_status, callback_args=n)
        rospy.Subscriber(NS + "/tf", TFMessage, cls.on_tf)

    @staticmethod
    def yaw(q):
        return 2.0 * math.atan2(q.z, q.w)

    @classmethod
    def on_odom(cls, msg, name):
        p = msg.pose.pose.position
        with cls.lock:
            cls.odom[name][msg.header.stamp.to_nsec()] = (p.x, p.y, cls.yaw(msg.pose.pose.orientation))
            cls.first.setdefault(name, (p.x, p.y))

    @classmethod
    def on_tf(cls, msg):
        with cls.lock:
            for tr in msg.transforms:
                name = tr.child_frame_id.split("/")[0]
                if tr.header.frame_id == "map" and tr.child_frame_id.endswith("/base_link") and name in cls.tf:
                    t = tr.transform.translation
                    cls.tf[name][tr.header.stamp.to_nsec()] = (t.x, t.y, cls.yaw(tr.transform.rotation))

    @classmethod
    def on_cmd(cls, msg, name):
        with cls.lock:
            cls.cmds[name] += 1

    @classmethod
    def on_status(cls, msg, name):
        with cls.lock:
            cls.status[name] += 1
            cls.tick_lag.append(msg.header.stamp.to_sec() - msg.tick * 1.0)

    @classmethod
    def moved(cls, name):
        """Metres between the first odometry and the latest tf pose of `name` (call with the lock held)."""
        if name not in cls.first or not cls.tf[name]:
            return 0.0
        last = cls.tf[name][max(cls.tf[name])]
        return math.hypot(last[0] - cls.first[name][0], last[1] - cls.first[name][1])

    def test_namespace_remap_and_tf(self):
        wall0 = time.time()
        while True:
            with self.lock:
                ready = all(self.cmds[n] >= 5 and self.status[n] >= 5 and len(self.tf[n]) >= 20
                            and self.moved(n) > 5.0 for n in RED)
            if ready:
                break
            self.assertLess(time.time() - wall0, 40.0, "the namespaced loop did not run: cmds %s, BTStatus %s, "
                            "tf %s, moved %s" % (self.cmds, self.status, {n: len(v) for n, v in self.tf.items()},
                                                 {n: round(self.moved(n), 1) for n in RED}))
            time.sleep(0.1)
        topics = {name for name, _ in rosgraph.Master("/exec_namespace_check").getPublishedTopics("")}
        for wanted in ("/trial/fleet/state", "/trial/viz/fleet_markers", "/trial/red_0/odom", "/trial/tf",
                       "/trial/red_0/cmd", "/trial/red_0/bt/status", "/trial/red_0/bt/running_xml"):
            self.assertIn(wanted, topics)
        for unwanted in ("/red_0/odom", "/fleet/state", "/fleet/markers", "/trial/fleet/markers", "/red_0/cmd"):
            self.assertNotIn(unwanted, topics)
        with self.lock:
            lags = list(self.tick_lag)
        self.assertTrue(0.0 <= min(lags) and max(lags) <= 1.5,
                        "tick k of the red tree comes %.2f..%.2f s after k control periods, not within one "
                        "period (sim time started before the executive?)" % (min(lags), max(lags)))
        with self.lock:
            odom = {n: dict(v) for n, v in self.odom.items()}
            tf = {n: dict(v) for n, v in self.tf.items()}
        for n in RED:
            common = sorted(set(odom[n]) & set(tf[n]))
            self.assertGreaterEqual(len(common), 5, "%s: tf and odometry share no stamps" % n)
            for stamp in common:
                for a, b in zip(odom[n][stamp], tf[n][stamp]):
                    self.assertAlmostEqual(a, b, places=6)


if __name__ == "__main__":
    rostest.rosrun("auv_bt_exec", "exec_namespace", NamespaceCheck)
