"""Scenarios that used to validate and then crash the simulator (SIGFPE: a period / dt overflowing
int to 0, then a modulo by 0; NaN states from a huge sigma) are refused by validation, with the
field and its line; so is a mission step the world cannot run at."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.scenario import load_scenario

SHIPPED = paths.SCENARIOS_DIR / "coop_search.yaml"


def variant(tmp_path, pattern: str, replacement: str):
    text = SHIPPED.read_text()
    changed, count = re.subn(pattern, replacement, text, count=1, flags=re.M)
    assert count == 1, pattern
    path = tmp_path / "variant.yaml"
    path.write_text(changed)
    line = changed[:re.search(re.escape(replacement.strip()), changed).start()].count("\n") + 1
    return path, line


@pytest.mark.parametrize("pattern, replacement, field", [
    (r"^  update_period: 0\.1$", "  update_period: 2147483648", "sensors.update_period: must be in (0, 3600]"),
    (r"^  update_period: 0\.2$", "  update_period: 1e308", "coverage.update_period: must be in (0, 3600]"),
    (r"^dt: 0\.02$", "dt: 1.0e-320", "dt: must be in [0.0001, 1]"),
    (r"^  yaw_sigma: 0\.05$", "  yaw_sigma: 1e308", "randomize.yaw_sigma: must be in [0, 6.28319]"),
    (r"^  physics_dt: 0\.05$", "  physics_dt: 0.025",
     "mission.physics_dt: the world cannot run at this step: control.heading_period: 0.04 s is not a whole "
     "multiple of the physics step dt = 0.025 s"),
    (r"^  physics_dt: 0\.05$", "  physics_dt: 0.00001",
     "mission.physics_dt: the world cannot run at this step: dt: the physics step must be in [0.0001, 1] s"),
])
def test_crashing_scenarios_are_refused_with_field_and_line(tmp_path, pattern, replacement, field):
    path, line = variant(tmp_path, pattern, replacement)
    with pytest.raises(InputError) as caught:
        load_scenario(path)
    assert str(caught.value).startswith(f"{path}:{line}: {field}"), str(caught.value)
    done = subprocess.run([sys.executable, "-m", "bt_synth.cli", "validate", str(path)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert f"{path}:{line}: {field}" in done.stderr


def test_max_depth_is_part_of_the_world():
    world = load_scenario(SHIPPED).world
    assert world.vehicle.max_depth == 100.0
