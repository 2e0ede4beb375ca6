#!/usr/bin/env python3
"""rostest checker for fleet_sim on test_six.yaml (tests/rostest/sim_fleet.test).

Commands five vehicles' speeds and headings through /<v>/cmd and checks that
the odometry follows (speed within 5 % after settling, heading within 3 deg),
that /clock advances at the requested real-time factor (within 20 %), that
red_0 driven into obstacles[0] produces a collision event, that a vehicle
whose commands stop is stopped after the 1 s hold limit, that the fleet
topics are published, and that ~reset restarts the scenario.
"""
import math
import threading
import time
import unittest

import rospy
import rostest
from nav_msgs.msg import OccupancyGrid, Odometry
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from auv_dynamics_cpp.msg import ContactArray, FleetState, VehicleCommand, VehicleStatus, WorldEvent
from auv_dynamics_cpp.srv import Reset

NAMES = ["red_0", "red_1", "red_2", "blue_0", "blue_1", "blue_2"]
# vehicle -> (speed m/s, heading rad) commanded throughout the tracking test.
TRACK = {
    "red_1": (1.2, math.radians(30.0)),
    "red_2": (2.0, math.radians(45.0)),
    "blue_0": (1.0, math.radians(150.0)),
    "blue_1": (1.8, math.radians(-150.0)),  # reached across +-180 deg
}


def yaw_of(odom):
    q = odom.pose.pose.orientation
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


class FleetSimCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("sim_fleet_check")
        cls.rtf = rospy.get_param("~real_time_factor", 5.0)
        cls.lock = threading.Lock()
        cls.odom = {}
        cls.history = {n: [] for n in NAMES}
        cls.events = []
        cls.last = {}
        cls.clock = []
        cls.commands = {"red_0": (1.5, 0.0), "blue_2": (1.5, -math.pi / 2)}
        cls.commands.update(TRACK)
        cls.pubs = {n: rospy.Publisher("/%s/cmd" % n, VehicleCommand, queue_size=10) for n in NAMES}
        for n in NAMES:
            rospy.Subscriber("/%s/odom" % n, Odometry, cls.on_odom, callback_args=n)
        rospy.Subscriber("/clock", Clock, cls.on_clock)
        rospy.Subscriber("/fleet/events", WorldEvent, cls.on_event)
        for topic, typ in [("/fleet/state", FleetState), ("/fleet/coverage", OccupancyGrid),
                           ("/fleet/markers", MarkerArray), ("/red_1/contacts", ContactArray),
                           ("/red_1/status", VehicleStatus)]:
            rospy.Subscriber(topic, typ, cls.on_any, callback_args=topic)
        deadline = time.time() + 20.0
        while time.time() < deadline and len(cls.odom) < len(NAMES):
            time.sleep(0.05)
        # Commands go out from a wall-clock thread every 20 ms: at 5x real
        # time the 1 s (sim) hold limit leaves only 200 ms of wall time.
        cls.sender = threading.Thread(target=cls.send_loop, daemon=True)
        cls.sender.start()

    @classmethod
    def on_odom(cls, msg, name):
        with cls.lock:
            cls.odom[name] = msg
            cls.history[name].append((msg.header.stamp.to_sec(), msg.twist.twist.linear.x, yaw_of(msg),
                                      msg.pose.pose.position.x, msg.pose.pose.position.y))

    @classmethod
    def on_clock(cls, msg):
        with cls.lock:
            cls.clock.append((time.time(), msg.clock.to_sec()))

    @classmethod
    def on_event(cls, msg):
        with cls.lock:
            cls.events.append(msg)

    @classmethod
    def on_any(cls, msg, topic):
        with cls.lock:
            cls.last[topic] = msg

    @classmethod
    def send_loop(cls):
        while not rospy.is_shutdown():
            cls.send_commands()
            time.sleep(0.02)

    @classmethod
    def send_commands(cls):
        with cls.lock:
            cmds = dict(cls.commands)
        for name, (speed, heading) in cmds.items():
            m = VehicleCommand()
            m.header.stamp = rospy.Time.now()
            m.speed = speed
            m.heading = heading
            m.depth = 0.0
            cls.pubs[name].publish(m)

    def sim_now(self):
        with self.lock:
            return self.clock[-1][1] if self.clock else 0.0

    def wait_sim(self, seconds, wall_limit=60.0):
        target = self.sim_now() + seconds
        deadline = time.time() + wall_limit
        while self.sim_now() < target:
            self.assertLess(time.time(), deadline, "sim time stopped advancing")
            time.sleep(0.02)

    def test_1_odometry_and_clock(self):
        self.assertEqual(sorted(self.odom), sorted(NAMES), "odometry missing for some vehicles")
        # /clock rate over 3 s of wall time.
        with self.lock:
            start = len(self.clock)
        time.sleep(3.0)
        with self.lock:
            (w0, s0), (w1, s1) = self.clock[start], self.clock[-1]
        factor = (s1 - s0) / (w1 - w0)
        rospy.loginfo("measured real-time factor %.2f (requested %.1f)", factor, self.rtf)
        self.assertGreater(factor, 0.8 * self.rtf)
        self.assertLess(factor, 1.2 * self.rtf)

    def test_2_tracking(self):
        # Settle (speed loop <= 25 s, heading loop <= 16 s), then check 10 s.
        self.wait_sim(30.0)
        t0 = self.sim_now()
        self.wait_sim(10.0)
        with self.lock:
            hist = {n: [h for h in self.history[n] if h[0] >= t0] for n in TRACK}
        for name, (speed, heading) in TRACK.items():
            self.assertGreater(len(hist[name]), 50, name)
            worst_u = max(abs(h[1] - speed) for h in hist[name])
            worst_h = max(abs(math.degrees(wrap(h[2] - heading))) for h in hist[name])
            rospy.loginfo("%s: worst speed error %.3f m/s, worst heading error %.2f deg", name, worst_u, worst_h)
            self.assertLessEqual(worst_u, 0.05 * speed, name)
            self.assertLessEqual(worst_h, 3.0, name)

    def test_3_collision_event(self):
        deadline = time.time() + 60.0
        while time.time() < deadline:
            with self.lock:
                hits = [e for e in self.events if e.type == WorldEvent.COLLISION and e.vehicle == "red_0"]
            if hits:
                break
            time.sleep(0.05)
        self.assertTrue(hits, "no collision event for red_0")
        self.assertEqual(hits[0].other, "obstacle_0")
        self.assertLess(abs(hits[0].x - 289.0), 1.0)
        self.assertLess(abs(hits[0].y - 200.0), 1.0)
        with self.lock:
            others = [e for e in self.events if e.type == WorldEvent.COLLISION and e.vehicle != "red_0"]
        self.assertEqual(others, [])

    def test_4_command_hold_limit(self):
        with self.lock:
            moving = self.odom["blue_2"].twist.twist.linear.x
        self.assertGreater(moving, 1.0, "blue_2 never got going")
        with self.lock:
            del self.commands["blue_2"]
        self.wait_sim(20.0)
        with self.lock:
            stopped = self.odom["blue_2"].twist.twist.linear.x
        self.assertLess(stopped, 0.2, "blue_2 kept going after its commands stopped")

    def test_5_fleet_topics(self):
        deadline = time.time() + 10.0
        topics = ["/fleet/state", "/fleet/coverage", "/fleet/markers", "/red_1/contacts", "/red_1/status"]
        while time.time() < deadline and not all(t in self.last for t in topics):
            time.sleep(0.05)
        with self.lock:
            last = dict(self.last)
        for t in topics:
            self.assertIn(t, last)
        self.assertEqual(list(last["/fleet/state"].names), NAMES)
        self.assertEqual(list(last["/fleet/state"].teams), ["red", "blue"])
        self.assertGreater(last["/fleet/state"].coverage[0], 0.0)
        grid = last["/fleet/coverage"]
        self.assertEqual((grid.info.width, grid.info.height), (100, 100))
        self.assertGreater(sum(1 for c in grid.data if c > 0), 100)
        self.assertEqual(last["/red_1/status"].name, "red_1")
        self.assertTrue(last["/red_1/status"].alive)
        self.assertGreater(len(last["/fleet/markers"].markers), 6)

    def test_6_reset(self):
        before = self.sim_now()
        rospy.wait_for_service("/fleet_sim/reset", timeout=10.0)
        with self.lock:
            self.commands.clear()
            n = len(self.history["red_0"])
        res = rospy.ServiceProxy("/fleet_sim/reset", Reset)(seed=99)
        self.assertTrue(res.success)
        self.assertEqual(res.seed, 99)
        # red_0 was pinned against obstacles[0] (x = 289); after the reset it
        # is back at its start (270, 200). The clock keeps going forward.
        fresh, best = [], float("inf")
        deadline = time.time() + 10.0
        while time.time() < deadline and best > 1.0:
            with self.lock:
                fresh = self.history["red_0"][n:]
            if fresh:
                best = min(math.hypot(h[3] - 270.0, h[4] - 200.0) for h in fresh)
            time.sleep(0.02)
        self.assertTrue(fresh, "no odometry after reset")
        self.assertLess(best, 1.0)
        self.assertGreater(self.sim_now(), before)


if __name__ == "__main__":
    rostest.rosrun("auv_dynamics_cpp", "sim_fleet", FleetSimCheck)
