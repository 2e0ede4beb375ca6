#!/usr/bin/env python3
"""rostest checker for strikes through ROS (tests/rostest/exec_strike.test).

World (exec_strike_world.yaml): red_0 at (100, 200), blue_0 20 m east of it,
blue_1 300 m east; strike range 30 m, every strike fired hits and halves
the target's survival. No executive drives red_0; the blue executive runs
moored_threat.xml. Checked, in this order:

- /fleet/strike red_0 -> blue_1 (300 m): OUT_OF_RANGE, the world's code;
  blue_1's survival in /blue_1/status stays 1;
- /fleet/strike red_0 -> blue_0 (20 m): HIT, and /blue_0/status shows
  survival 0.5 within 1 s of sim time; a STRIKE and a HIT event follow;
- a request naming no vehicle of the scenario: INVALID_TARGET;
- the blue executive's Strike leaf goes through the same service: once
  blue_0 has classified red_0 (5 s dwell) it strikes, and red_0's survival
  falls to 0.5 (0.25 after its second strike) with a STRIKE event whose
  shooter is blue_0.
"""
import unittest

import rospy
import rostest

from auv_bt_exec.topic_record import TopicRecord, wait_until
from auv_dynamics_cpp.msg import VehicleStatus, WorldEvent
from auv_dynamics_cpp.srv import Strike, StrikeResponse

NAMES = ["red_0", "blue_0", "blue_1"]


class StrikeCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("exec_strike_check")
        cls.rtf = float(rospy.get_param("~real_time_factor", 5.0))
        cls.record = TopicRecord()
        for n in NAMES:
            cls.record.follow("/%s/status" % n, VehicleStatus, lambda msg: msg.survival_probability)
        cls.record.follow("/fleet/events", WorldEvent, lambda msg: (msg.type, msg.vehicle, msg.other, msg.value))

    def survival(self, name):
        return self.record.latest("/%s/status" % name)

    def events(self):
        return self.record.values("/fleet/events")

    def wait_for(self, what, predicate, sim_seconds):
        """Wait until `predicate()` holds, failing after `sim_seconds` of sim time (bounded in wall time)."""
        wait_until(what, predicate, sim_seconds=sim_seconds, wall_seconds=sim_seconds / self.rtf * 3 + 10, poll=0.02)

    def test_strikes(self):
        rospy.wait_for_service("/fleet/strike", timeout=30.0)
        strike = rospy.ServiceProxy("/fleet/strike", Strike)
        self.wait_for("status of every vehicle", lambda: all(self.survival(n) is not None for n in NAMES), 5.0)

        far = strike(shooter="red_0", target="blue_1").result
        self.assertEqual(far, StrikeResponse.OUT_OF_RANGE)
        self.assertEqual(far, -4)

        near = strike(shooter="red_0", target="blue_0").result
        self.assertEqual(near, StrikeResponse.HIT)
        self.wait_for("blue_0's survival halved", lambda: abs(self.survival("blue_0") - 0.5) < 1e-9, 1.0)
        self.wait_for("STRIKE and HIT events of red_0 on blue_0",
                      lambda: (WorldEvent.STRIKE, "red_0", "blue_0", 1.0) in self.events()
                      and any(e[:3] == (WorldEvent.HIT, "blue_0", "red_0") for e in self.events()), 1.0)
        self.assertEqual(self.survival("blue_1"), 1.0)

        self.assertEqual(strike(shooter="red_0", target="green_7").result, StrikeResponse.INVALID_TARGET)
        self.assertEqual(strike(shooter="nobody", target="blue_0").result, StrikeResponse.INVALID_TARGET)

        # The blue executive's moored threat strikes red_0 once it has classified it.
        self.wait_for("red_0 struck by blue_0's tree", lambda: self.survival("red_0") < 1.0, 20.0)
        self.assertIn(round(self.survival("red_0"), 9), (0.5, 0.25))    # one or both of its two strikes
        events = self.events()
        by_blue = [e for e in events if e[0] == WorldEvent.STRIKE and e[1] == "blue_0"]
        self.assertTrue(by_blue, "no STRIKE event from blue_0: %s" % events)
        self.assertEqual(by_blue[0][2], "red_0")
        self.assertEqual(self.survival("blue_1"), 1.0)


if __name__ == "__main__":
    rostest.rosrun("auv_bt_exec", "exec_strike", StrikeCheck)
