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
import unittest

import rosgraph
import rospy
import rostest
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage

from auv_bt_exec.msg import BTStatus
from auv_bt_exec.topic_record import TopicRecord, wait_until
from auv_dynamics_cpp.msg import VehicleCommand

NS = "/trial"
RED = ["red_%d" % k for k in range(6)]


def yaw(q):
    return 2.0 * math.atan2(q.z, q.w)


def odom_pose(msg):
    p = msg.pose.pose.position
    return msg.header.stamp.to_nsec(), (p.x, p.y, yaw(msg.pose.pose.orientation))


def base_link_poses(msg):
    """(vehicle, stamp, pose) of every map -> <vehicle>/base_link transform of a tf message."""
    poses = []
    for tr in msg.transforms:
        if tr.header.frame_id == "map" and tr.child_frame_id.endswith("/base_link"):
            t = tr.transform.translation
            poses.append((tr.child_frame_id.split("/")[0], tr.header.stamp.to_nsec(),
                          (t.x, t.y, yaw(tr.transform.rotation))))
    return poses


class NamespaceCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("exec_namespace_check")
        cls.record = TopicRecord()
        for n in RED:
            cls.record.follow("%s/%s/odom" % (NS, n), Odometry, odom_pose)
            cls.record.follow("%s/%s/cmd" % (NS, n), VehicleCommand, lambda msg: None)
            # the lag of every BTStatus: its stamp - tick x the control period (1 s)
            cls.record.follow("%s/%s/bt/status" % (NS, n), BTStatus,
                              lambda msg: msg.header.stamp.to_sec() - msg.tick * 1.0)
        cls.record.follow(NS + "/tf", TFMessage, base_link_poses)

    def odom(self, name):
        """stamp -> (x, y, yaw) of `name`'s odometry."""
        return dict(self.record.values("%s/%s/odom" % (NS, name)))

    def tf(self, name):
        """stamp -> (x, y, yaw) of `name`'s base_link in /trial/tf."""
        return {stamp: pose for poses in self.record.values(NS + "/tf") for who, stamp, pose in poses if who == name}

    def moved(self, name):
        """Metres between the first odometry and the latest tf pose of `name`."""
        odom, tf = self.record.values("%s/%s/odom" % (NS, name)), self.tf(name)
        if not odom or not tf:
            return 0.0
        first, last = odom[0][1], tf[max(tf)]
        return math.hypot(last[0] - first[0], last[1] - first[1])

    def progress(self):
        return {n: (self.record.count("%s/%s/cmd" % (NS, n)), self.record.count("%s/%s/bt/status" % (NS, n)),
                    len(self.tf(n)), round(self.moved(n), 1)) for n in RED}

    def test_namespace_remap_and_tf(self):
        try:
            wait_until("the namespaced loop running",
                       lambda: all(cmds >= 5 and status >= 5 and tf >= 20 and moved > 5.0
                                   for cmds, status, tf, moved in self.progress().values()),
                       wall_seconds=40.0, poll=0.1)
        except AssertionError as late:
            raise AssertionError("%s; (commands, BTStatus, tf poses, metres moved) per vehicle: %s"
                                 % (late, self.progress())) from None
        topics = {name for name, _ in rosgraph.Master("/exec_namespace_check").getPublishedTopics("")}
        for wanted in ("/trial/fleet/state", "/trial/viz/fleet_markers", "/trial/red_0/odom", "/trial/tf",
                       "/trial/red_0/cmd", "/trial/red_0/bt/status", "/trial/red_0/bt/running_xml"):
            self.assertIn(wanted, topics)
        for unwanted in ("/red_0/odom", "/fleet/state", "/fleet/markers", "/trial/fleet/markers", "/red_0/cmd"):
            self.assertNotIn(unwanted, topics)
        lags = [lag for n in RED for lag in self.record.values("%s/%s/bt/status" % (NS, n))]
        self.assertTrue(0.0 <= min(lags) and max(lags) <= 1.5,
                        "tick k of the red tree comes %.2f..%.2f s after k control periods, not within one "
                        "period (sim time started before the executive?)" % (min(lags), max(lags)))
        odom = {n: self.odom(n) for n in RED}
        tf = {n: self.tf(n) for n in RED}
        for n in RED:
            common = sorted(set(odom[n]) & set(tf[n]))
            self.assertGreaterEqual(len(common), 5, "%s: tf and odometry share no stamps" % n)
            for stamp in common:
                for a, b in zip(odom[n][stamp], tf[n][stamp]):
                    self.assertAlmostEqual(a, b, places=6)


if __name__ == "__main__":
    rostest.rosrun("auv_bt_exec", "exec_namespace", NamespaceCheck)
