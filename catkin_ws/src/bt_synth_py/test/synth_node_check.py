#!/usr/bin/env python3
"""rostest checker of the bt_synthesizer node (tests/rostest/synth_node.test).

fleet_sim runs coop_search at 5x real time; the red bt_executive starts without a tree (the team
holds) and the blue one runs its shipped tree; bt_synthesizer designs with tiny budgets and short
rollout horizons so that a goal takes seconds. Checked, in order:

- bad goals (unknown scenario, budget 0, a library or start tree file that does not exist, another team) are
  aborted with a one-line reason that starts with the field at fault, and the node stays up;
- a good goal (starting from the hand-designed tree, `start: manual`, so that its 8 evaluations
  cannot end on a tree that keeps the team still): feedback arrives, the result's XML is a valid
  tree of the library, report.json exists, the same XML is latched on /red_<k>/bt/xml for every
  red vehicle, the red executive runs it (its running_xml is that tree, BTStatus carries that
  tree's uids and it is ticked), the red vehicles, held until then, move, and red's coverage
  grows;
- a cancel in the middle of a large-budget search returns a valid best-so-far tree (PREEMPTED)
  and does not publish it.
"""
import math
import os
import time
import unittest
import xml.etree.ElementTree as ET

import actionlib
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from bt_synth_py.msg import SynthesizeAction, SynthesizeGoal
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from auv_bt_exec.msg import BTStatus
from auv_bt_exec.topic_record import TopicRecord, distance_moved, odom_xy, sim_now, wait_sim, wait_until
from auv_dynamics_cpp.msg import FleetState
from bt_synth.engine import compile_tree
from bt_synth.groot import check_tree, read_tree_text
from bt_synth.leaves import default_registry
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario, resolve_scenario

RED = ["red_%d" % k for k in range(6)]


def red_coverage(msg):
    return msg.coverage[list(msg.teams).index("red")] if "red" in msg.teams else None


class SynthNodeCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("synth_node_check")
        cls.library = load_library(load_scenario(resolve_scenario("coop_search")).mission.library)
        cls.record = TopicRecord()
        for n in RED:
            cls.record.follow("/%s/bt/status" % n, BTStatus)
            cls.record.follow("/%s/odom" % n, Odometry, odom_xy)
            cls.record.follow("/%s/bt/running_xml" % n, String, lambda msg: msg.data)
        cls.record.follow("/fleet/state", FleetState, red_coverage)
        cls.client = actionlib.SimpleActionClient("/bt_synthesizer/synthesize", SynthesizeAction)
        if not cls.client.wait_for_server(rospy.Duration(30.0)):
            raise AssertionError("no /bt_synthesizer/synthesize action server within 30 s")

    def goal(self, **fields):
        values = dict(scenario="coop_search", budget=8, runs=1, seed=2)
        values.update(fields)
        return SynthesizeGoal(**values)

    def run_goal(self, goal, wall_limit):
        feedback = []
        self.client.send_goal(goal, feedback_cb=feedback.append)
        self.assertTrue(self.client.wait_for_result(rospy.Duration(wall_limit)),
                        "no result within %.0f s wall" % wall_limit)
        return self.client.get_state(), self.client.get_goal_status_text(), self.client.get_result(), feedback

    def check_tree_text(self, text):
        tree = read_tree_text(text, self.library.catalogue, path="result.xml")
        check_tree(tree, self.library.catalogue)
        return tree

    def test_1_bad_goals_abort_naming_the_field(self):
        cases = [(dict(scenario="no_such_scenario"), "scenario: "), (dict(budget=0), "budget: "),
                 (dict(library="/nonexistent/library.yaml"), "library: "), (dict(team="blue"), "team: "),
                 (dict(algorithm="annealing"), "algorithm: "), (dict(start="/nonexistent/start.xml"), "start: ")]
        for fields, prefix in cases:
            state, text, _, feedback = self.run_goal(self.goal(**fields), 30.0)
            self.assertEqual(state, GoalStatus.ABORTED, "%s: state %d (%s)" % (fields, state, text))
            self.assertTrue(text.startswith(prefix), "%s: reason %r does not start with %r" % (fields, text, prefix))
            self.assertNotIn("\n", text)
            self.assertEqual(feedback, [])

    def test_2_goal_designs_publishes_and_the_team_runs_it(self):
        self.assertEqual(sum(self.record.count("/%s/bt/status" % n) for n in RED), 0,
                         "the red executive ran a tree before any was designed")
        wall0 = time.time()
        state, text, result, feedback = self.run_goal(self.goal(start="manual"), 60.0)
        took = time.time() - wall0
        self.assertEqual(state, GoalStatus.SUCCEEDED, text)
        self.assertTrue(feedback, "no feedback")
        self.assertEqual(feedback[-1].evaluations, 8)
        self.assertEqual([f.evaluations for f in feedback], sorted(f.evaluations for f in feedback))
        self.assertEqual(feedback[-1].eta, 0.0)
        self.assertTrue(math.isfinite(result.f) and result.safe, "f %s safe %s" % (result.f, result.safe))
        self.assertAlmostEqual(result.f, feedback[-1].best_f)
        tree = self.check_tree_text(result.xml)
        self.assertIn("bt-synth provenance", result.xml)
        self.assertTrue(os.path.isfile(result.report_path), result.report_path)
        size = compile_tree(tree, catalogue=self.library.catalogue, leaves=default_registry()).size

        # latched on every red vehicle's /<v>/bt/xml
        latched = {}
        for n in RED:
            latched[n] = rospy.wait_for_message("/%s/bt/xml" % n, String, timeout=10.0).data
            self.assertEqual(latched[n], result.xml, "%s/bt/xml is not the result's tree" % n)

        # the executive runs it: running_xml is the designed tree, BTStatus has its uids, ticked
        t_result = sim_now()
        wait_until("the red executive running the new tree",
                   lambda: all(self.record.latest("/%s/bt/running_xml" % n) is not None
                               and any(m.ticked for m in self.record.since("/%s/bt/status" % n, t_result))
                               for n in RED),
                   wall_seconds=max(1.0, wall0 + took + 30.0 - time.time()))
        wait_sim(20.0, wall_seconds=20.0 / 5.0 * 3 + 10)
        running = {n: self.record.latest("/%s/bt/running_xml" % n) for n in RED}
        status = {n: self.record.since("/%s/bt/status" % n, t_result) for n in RED}
        odom = {n: self.record.series("/%s/odom" % n) for n in RED}
        coverage = [(t, c) for t, c in self.record.series("/fleet/state") if c is not None]
        for n in RED:
            self.assertEqual(self.check_tree_text(running[n]).canonical(), tree.canonical())
            uids = sorted(int(e.get("_uid")) for e in ET.fromstring(running[n]).iter() if e.get("_uid"))
            self.assertEqual(uids, list(range(1, size + 1)))
            last = status[n][-1]
            self.assertEqual(last.tree_id, tree.main)
            self.assertEqual(list(last.uids), uids, "%s: BTStatus does not carry the new tree's uids" % n)
            self.assertGreaterEqual(sum(m.ticked for m in status[n]), 10)
            held = distance_moved([xy for t, xy in odom[n] if t_result - 10.0 < t <= t_result])
            moved = distance_moved([xy for t, xy in odom[n] if t > t_result])
            self.assertLess(held, 5.0, "%s moved %.1f m in the 10 s before it had a tree" % (n, held))
            self.assertGreater(moved, 10.0, "%s moved only %.1f m with the designed tree" % (n, moved))
        at_result = [c for t, c in coverage if t <= t_result]
        grown = coverage[-1][1] - (at_result[-1] if at_result else 0.0)
        self.assertGreater(grown, 0.005, "red coverage grew by only %.4f with the designed tree" % grown)

    def test_3_cancel_returns_the_best_tree_so_far(self):
        feedback = []
        goal = self.goal(budget=100000, seed=5)
        self.client.send_goal(goal, feedback_cb=feedback.append)
        wait_until("feedback of a large-budget goal", lambda: bool(feedback), wall_seconds=60.0)
        before = {n: rospy.wait_for_message("/%s/bt/xml" % n, String, timeout=10.0).data for n in RED}
        self.client.cancel_goal()
        self.assertTrue(self.client.wait_for_result(rospy.Duration(30.0)), "no result 30 s after the cancel")
        self.assertEqual(self.client.get_state(), GoalStatus.PREEMPTED, self.client.get_goal_status_text())
        result = self.client.get_result()
        self.check_tree_text(result.xml)
        self.assertIn("stop=interrupted", result.xml)
        self.assertLess(feedback[-1].evaluations, 100000)
        for n in RED:
            self.assertEqual(rospy.wait_for_message("/%s/bt/xml" % n, String, timeout=10.0).data, before[n],
                             "a cancelled search's tree was published to %s" % n)


if __name__ == "__main__":
    rostest.rosrun("bt_synth_py", "synth_node", SynthNodeCheck)
