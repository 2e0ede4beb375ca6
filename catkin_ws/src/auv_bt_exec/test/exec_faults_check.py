#!/usr/bin/env python3
"""rostest checker for the fault suite (tests/rostest/exec_faults.test).

The mission is the real launch/mission.launch with respawn_sim:=true
(coop_search at 5x, the red executive from the launch file); the blue
executive is run by this checker, so that it can kill it. One test, the
faults in turn, each followed by a check that the mission goes on:

1. hostile XML on /red_0/bt/xml (malformed, a DTD with entities, a 2 MB
   tree, a SubTree chain standing for 2^40 nodes, 300 levels of nesting,
   an unknown node): every one rejected with a message on /rosout, and the
   red tree keeps ticking at its period under the same tree id;
2. garbage commands on /red_1/cmd (NaN, infinities, 1e308, a 1e12 m
   depth): fleet_sim stays alive, every vehicle's state stays finite, and
   red_1 never goes deeper than the scenario's vehicle.max_depth;
3. fleet_sim killed (SIGKILL) mid-mission: roslaunch respawns it, its clock
   starts again at 0, both executives log the jump back once, the blue
   executive (with a 0.5 s ~clock_stall_timeout) reports the stalled clock,
   and commands flow again within 1 s of wall time of the new simulator's
   first odometry;
4. the blue executive killed (SIGKILL) and started again: blue commands
   resume.

A bag recorded across the simulator restart (rosbag record, the clock
jumping back in it) passes `rosbag check`.

The checker measures in wall time: its own rospy sim-time clock jumps back
with the simulator's.
"""
import math
import os
import signal
import subprocess
import tempfile
import threading
import time
import unittest
import xmlrpc.client

import rosgraph
import rospy
import rostest
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Log
from std_msgs.msg import String

from auv_bt_exec.msg import BTStatus
from auv_dynamics_cpp.msg import FleetState, VehicleCommand

MAX_DEPTH = 100.0   # coop_search's vehicle.max_depth (the default)


def node_pid(name):
    """The process id of a ROS node, from its own XML-RPC API."""
    master = rosgraph.Master("/exec_faults_check")
    api = master.lookupNode(name)
    code, _, pid = xmlrpc.client.ServerProxy(api).getPid("/exec_faults_check")
    assert code == 1, f"{name} did not answer getPid"
    return int(pid)


def hostile_trees():
    leaves = "<Hold/>" * 9
    big = "<Sequence>" + "".join(f"<Sequence>{leaves}</Sequence>" for _ in range(40000)) + "</Sequence>"
    chain = "".join(f'<BehaviorTree ID="T{i}"><Sequence><SubTree ID="T{i + 1}"/><SubTree ID="T{i + 1}"/>'
                    "</Sequence></BehaviorTree>" for i in range(40))
    return {
        "malformed": '<root BTCPP_format="4"><BehaviorTree ID="M"><Sequence>',
        "entities": '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>'
                    '<root BTCPP_format="4"><BehaviorTree ID="M"><Hold name="&b;"/></BehaviorTree></root>',
        "two_megabytes": f'<root BTCPP_format="4"><BehaviorTree ID="M">{big}</BehaviorTree></root>',
        "subtree_bomb": f'<root BTCPP_format="4" main_tree_to_execute="T0">{chain}'
                        '<BehaviorTree ID="T40"><Hold/></BehaviorTree></root>',
        "deep": '<root BTCPP_format="4"><BehaviorTree ID="M">' + "<Inverter>" * 300 + "<Hold/>"
                + "</Inverter>" * 300 + "</BehaviorTree></root>",
        "unknown_node": '<root BTCPP_format="4"><BehaviorTree ID="M"><LaunchMissiles/></BehaviorTree></root>',
    }


class FaultCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("exec_faults_check")
        cls.scenario = rospy.get_param("~scenario")
        cls.blue_tree = rospy.get_param("~blue_tree")
        cls.lock = threading.Lock()
        cls.cmds = {n: [] for n in ("red_0", "red_1", "blue_0")}      # wall times
        cls.red_status = []                                          # (wall, tick, tree_id)
        cls.odom = {"red_0": []}                                     # (wall, stamp)
        cls.states = []                                              # (wall, finite, red_1 depth proxy)
        cls.logs = []                                                # (node, level, text)
        cls.red1_depths = []
        for n in cls.cmds:
            rospy.Subscriber(f"/{n}/cmd", VehicleCommand, cls.on_cmd, callback_args=n, queue_size=50)
        rospy.Subscriber("/red_0/bt/status", BTStatus, cls.on_status, queue_size=50)
        rospy.Subscriber("/red_0/odom", Odometry, cls.on_odom, callback_args="red_0", queue_size=50)
        rospy.Subscriber("/red_1/odom", Odometry, cls.on_red1_odom, queue_size=50)
        rospy.Subscriber("/fleet/state", FleetState, cls.on_state, queue_size=10)
        rospy.Subscriber("/rosout", Log, cls.on_log, queue_size=200)
        cls.xml_pub = rospy.Publisher("/red_0/bt/xml", String, queue_size=10)
        cls.garbage_pub = rospy.Publisher("/red_1/cmd", VehicleCommand, queue_size=50)
        cls.blue = None

    @classmethod
    def tearDownClass(cls):
        cls.stop_blue()

    # -- recording ----------------------------------------------------------------------

    @classmethod
    def on_cmd(cls, msg, name):
        with cls.lock:
            cls.cmds[name].append(time.monotonic())

    @classmethod
    def on_status(cls, msg):
        with cls.lock:
            cls.red_status.append((time.monotonic(), msg.tick, msg.tree_id))

    @classmethod
    def on_odom(cls, msg, name):
        with cls.lock:
            cls.odom[name].append((time.monotonic(), msg.header.stamp.to_sec()))

    @classmethod
    def on_red1_odom(cls, msg):
        with cls.lock:
            cls.red1_depths.append(-msg.pose.pose.position.z)

    @classmethod
    def on_state(cls, msg):
        values = [v for p in msg.poses for v in (p.x, p.y, p.theta)] + list(msg.speeds)
        values += [v for s in msg.statuses for v in (s.survival_probability, s.energy)]
        with cls.lock:
            cls.states.append((time.monotonic(), all(math.isfinite(v) for v in values)))

    @classmethod
    def on_log(cls, msg):
        with cls.lock:
            cls.logs.append((msg.name, msg.level, msg.msg))

    # -- helpers ------------------------------------------------------------------------

    @classmethod
    def start_blue(cls):
        cls.blue = subprocess.Popen(
            ["rosrun", "auv_bt_exec", "bt_executive", "__name:=bt_executive_blue_fault",
             "_scenario:=" + cls.scenario, "_team:=blue", "_tree:=" + cls.blue_tree, "_control_period:=1.0",
             "_clock_stall_timeout:=0.5", "_groot_port:=0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

    @classmethod
    def stop_blue(cls, sig=signal.SIGINT):
        if cls.blue is not None and cls.blue.poll() is None:
            os.killpg(cls.blue.pid, sig)
            try:
                cls.blue.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(cls.blue.pid, signal.SIGKILL)
                cls.blue.wait()
        cls.blue = None

    def wait_for(self, what, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate():
                    return
            time.sleep(0.02)
        self.fail(f"timed out after {timeout:.0f} s wall waiting for {what}")

    def cmds_after(self, name, wall):
        return [t for t in self.cmds[name] if t > wall]

    def logs_of(self, node, text):
        return [m for n, _, m in self.logs if n.endswith(node) and text in m]

    # -- the suite ----------------------------------------------------------------------

    def test_the_mission_survives_faults(self):
        self.start_blue()
        start = time.monotonic()
        self.wait_for("red and blue commands", lambda: self.cmds["red_0"] and self.cmds["blue_0"], 45)
        self.wait_for("the red tree's status", lambda: len(self.red_status) >= 2, 10)
        with self.lock:
            tree_id = self.red_status[-1][2]
        self.check_hostile_xml(tree_id)
        self.check_garbage_commands()
        self.check_simulator_restart()
        self.check_executive_restart()
        rospy.loginfo("exec_faults_check: all faults survived in %.1f s wall", time.monotonic() - start)

    def check_hostile_xml(self, tree_id):
        trees = hostile_trees()
        self.wait_for("a subscriber on /red_0/bt/xml", lambda: self.xml_pub.get_num_connections() > 0, 10)
        sent = time.monotonic()
        for text in trees.values():
            self.xml_pub.publish(String(data=text))
            time.sleep(0.3)
        self.wait_for("a rejection per hostile tree",
                      lambda: len(self.logs_of("bt_executive_red", "tree rejected, keeping the running one"))
                      >= len(trees), 20)
        messages = "\n".join(self.logs_of("bt_executive_red", "tree rejected"))
        for needle in ("malformed XML", "document type declarations", "bytes of XML, more than the limit",
                       "nodes with its SubTrees expanded", "nested deeper than", "unknown node type"):
            self.assertIn(needle, messages)
        time.sleep(1.0)
        with self.lock:
            during = [(t, tick, tid) for t, tick, tid in self.red_status if t > sent]
        self.assertGreaterEqual(len(during), 4, "the red tree stopped ticking under hostile XML")
        self.assertEqual({tid for _, _, tid in during}, {tree_id})
        gaps = [b[0] - a[0] for a, b in zip(during, during[1:])]
        self.assertLess(max(gaps), 1.0, "a hostile tree blocked ticking (period 0.2 s wall)")

    def check_garbage_commands(self):
        inf, nan = float("inf"), float("nan")
        garbage = [(nan, nan, nan), (inf, -inf, inf), (-inf, inf, -inf), (1e308, 1e308, 1e308),
                   (-1e308, -1e308, -1e308), (2.0, 0.0, 1e12), (nan, 1.0, 1e12)]
        sent = time.monotonic()
        for k in range(60):
            speed, heading, depth = garbage[k % len(garbage)]
            cmd = VehicleCommand(speed=speed, heading=heading, depth=depth)
            cmd.header.stamp = rospy.Time.now()
            self.garbage_pub.publish(cmd)
            time.sleep(0.05)
        self.wait_for("fleet states after the garbage", lambda: any(t > sent + 3.0 for t, _ in self.states), 15)
        with self.lock:
            states = [ok for t, ok in self.states]
            depths = list(self.red1_depths)
        self.assertTrue(all(states), "a non-finite state appeared on /fleet/state")
        self.assertTrue(all(math.isfinite(d) and d <= MAX_DEPTH + 1e-6 for d in depths), max(depths))

    def check_simulator_restart(self):
        bag_dir = tempfile.TemporaryDirectory(prefix="exec_faults_bag_")
        bag = os.path.join(bag_dir.name, "restart.bag")
        recorder = subprocess.Popen(["rosbag", "record", "-O", bag, "/clock", "/fleet/state", "/red_0/odom",
                                     "/red_0/cmd", "/red_0/bt/status", "__name:=exec_faults_recorder"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        time.sleep(2.0)
        try:
            self.kill_and_check_restart()
        finally:
            os.killpg(recorder.pid, signal.SIGINT)
            recorder.wait(timeout=20)
        checked = subprocess.run(["rosbag", "check", bag], capture_output=True, text=True, timeout=60)
        self.assertEqual(checked.returncode, 0, checked.stdout + checked.stderr)
        self.assertIn("does not need any migrations", checked.stdout)
        bag_dir.cleanup()

    def kill_and_check_restart(self):
        pid = node_pid("/fleet_sim")
        with self.lock:
            last_stamp = self.odom["red_0"][-1][1]
        killed = time.monotonic()
        os.kill(pid, signal.SIGKILL)

        def new_odometry():
            return [(t, s) for t, s in self.odom["red_0"] if t > killed and s < last_stamp]

        self.wait_for("odometry from the respawned fleet_sim", lambda: new_odometry(), 40)
        with self.lock:
            first_new = new_odometry()[0][0]
        self.assertNotEqual(node_pid("/fleet_sim"), pid)
        for name in ("red_0", "blue_0"):
            self.wait_for(f"{name} commands after the restart", lambda name=name: self.cmds_after(name, first_new), 10)
            with self.lock:
                resumed = self.cmds_after(name, first_new)[0] - first_new
            self.assertLess(resumed, 1.0, f"{name}: commands resumed {resumed:.2f} s wall after the new "
                                          "simulator's first odometry")
        self.wait_for("the jump back in both executives' logs",
                      lambda: self.logs_of("bt_executive_red", "sim time jumped back")
                      and self.logs_of("bt_executive_blue_fault", "sim time jumped back"), 10)
        time.sleep(2.0)
        with self.lock:
            self.assertEqual(len(self.logs_of("bt_executive_red", "sim time jumped back")), 1)
            self.assertEqual(len(self.logs_of("bt_executive_blue_fault", "sim time jumped back")), 1)
            self.assertTrue(self.logs_of("bt_executive_blue_fault", "sim time has not moved"),
                            "the stalled clock was not reported")
            self.assertTrue(self.logs_of("bt_executive_blue_fault", "sim time moves again"))

    def check_executive_restart(self):
        self.stop_blue(signal.SIGKILL)
        killed = time.monotonic()
        time.sleep(1.0)
        self.start_blue()
        self.wait_for("blue commands from the restarted executive", lambda: self.cmds_after("blue_0", killed + 1.0),
                      40)


if __name__ == "__main__":
    rostest.rosrun("auv_bt_exec", "exec_faults", FaultCheck)
