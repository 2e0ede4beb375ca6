#!/usr/bin/env python3
"""rostest checker (tests/rostest/sim_bad_scenario.test): fleet_sim given a
bad scenario exits non-zero with one message naming the file, the line and the field,
and without a crash dump."""
import os
import subprocess
import tempfile
import unittest

import rostest

BAD = """name: bad
time_budget: 60
area: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}
teams:
  red:
    vehicles:
      - {start: [10, 10, 0]}
      - {start: [20, 20]}
"""


def run_sim(path):
    cmd = ["rosrun", "auv_dynamics_cpp", "fleet_sim", "__name:=bad_sim_%d" % os.getpid(), "_scenario:=" + path]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=30, text=True)
    return p.returncode, p.stdout


class BadScenarioCheck(unittest.TestCase):
    def check_failure(self, code, out, expected):
        self.assertNotEqual(code, 0, out)
        self.assertIn(expected, out)
        lines = [line for line in out.splitlines() if "fleet_sim:" in line]
        self.assertEqual(len(lines), 1, out)
        for crash in ("terminate called", "Aborted", "core dumped", "Segmentation", "Traceback"):
            self.assertNotIn(crash, out)

    def test_bad_field(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "bad.yaml")
            with open(path, "w") as f:
                f.write(BAD)
            code, out = run_sim(path)
        self.check_failure(code, out, path + ":8: teams.red.vehicles[1].start: expected 3 numbers [x, y, yaw]")

    def test_missing_file(self):
        code, out = run_sim("/nonexistent/world.yaml")
        self.check_failure(code, out, "/nonexistent/world.yaml: cannot open the file")


if __name__ == "__main__":
    rostest.rosrun("auv_dynamics_cpp", "sim_bad_scenario", BadScenarioCheck)
