"""Seeded random initial context (randomize.uniform_start_team / uniform_obstacles) and a vehicle lost
mid-run (Batch.lose): the paper's randomly generated cooperative-search setting."""

from __future__ import annotations

import re

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.scenario import load_scenario, world_module

RANDOM = paths.SCENARIOS_DIR / "coop_search_random.yaml"


def batch(seeds, path=RANDOM):
    return world_module().Batch(str(path), list(seeds))


def test_uniform_starts_spread_over_the_inset_area_with_any_heading_and_threats_stay_moored():
    b = batch(range(40))
    st = b.states()
    red, blue = slice(0, 6), slice(6, 8)
    x, y, yaw = st["x"][:, red], st["y"][:, red], st["yaw"][:, red]
    assert x.min() >= 30.0 and x.max() <= 1170.0 and y.min() >= 30.0 and y.max() <= 570.0
    # Spread over the whole box, not around the listed starts: every quarter of it is used.
    for qx in (x < 600.0, x >= 600.0):
        for qy in (y < 300.0, y >= 300.0):
            assert (qx & qy).sum() > 20
    assert np.histogram(yaw, bins=4, range=(-np.pi, np.pi))[0].min() > 30
    assert np.allclose(st["x"][:, blue], [400.0, 1000.0]) and np.allclose(st["y"][:, blue], [330.0, 300.0])


def test_uniform_obstacles_lie_inside_the_area_clear_of_every_start():
    b = batch(range(30))
    st = b.states()
    obs = np.asarray(b.obstacles)                                   # (S, O, 3)
    ox, oy, r = obs[..., 0], obs[..., 1], obs[..., 2]
    assert (ox - r >= 0).all() and (ox + r <= 1200).all() and (oy - r >= 0).all() and (oy + r <= 600).all()
    assert np.ptp(ox, axis=0).min() > 300.0, "obstacles do not move between seeds"
    d = np.hypot(st["x"][:, :, None] - ox[:, None, :], st["y"][:, :, None] - oy[:, None, :])
    assert (d > r[:, None, :]).all()


def test_same_seed_same_world_different_seed_different_world():
    a, b, c = batch([5]), batch([5]), batch([6])
    assert np.array_equal(a.states()["x"], b.states()["x"]) and np.array_equal(a.obstacles, b.obstacles)
    assert not np.array_equal(a.states()["x"], c.states()["x"])


def test_the_other_scenarios_keep_their_worlds():
    """The new fields draw nothing when absent: coop_search's starts are its jittered listed ones."""
    st = batch([1, 2], paths.SCENARIOS_DIR / "coop_search.yaml").states()
    assert np.abs(st["y"][:, :6] - 30.0).max() < 40.0


def variant(tmp_path, pattern, replacement):
    text, n = re.subn(pattern, replacement, RANDOM.read_text(), count=1, flags=re.M)
    assert n == 1
    path = tmp_path / "variant.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("pattern, replacement, message", [
    (r"^  uniform_start_team: red$", "  uniform_start_team: green",
     "randomize.uniform_start_team: no team 'green' in teams"),
    (r"^  uniform_start_margin: 30\.0$", "  uniform_start_margin: 300.0",
     "randomize.uniform_start_margin: leaves no room"),
    (r"^  uniform_obstacles: true$", "  uniform_obstacles: true\n  obstacle_sigma: 5.0",
     "randomize.uniform_obstacles: excludes obstacle_sigma > 0"),
    (r"^  uniform_obstacles: true$", "  uniform_obstacles: maybe",
     "randomize.uniform_obstacles: expected true or false"),
])
def test_bad_randomisation_fields_are_refused_naming_the_field(tmp_path, pattern, replacement, message):
    path = variant(tmp_path, pattern, replacement)
    with pytest.raises(InputError) as caught:
        load_scenario(path)
    assert message in str(caught.value)


def test_a_lost_vehicle_is_disabled_stops_and_is_reported_once():
    b = batch([1, 2])
    b.set_commands(np.full((2, 8), 2.0))
    b.step(20)
    which = np.zeros((2, 8), dtype=bool)
    which[1, 3] = True
    assert b.lose(which).tolist() == which.tolist()
    assert not b.lose(which).any(), "a vehicle already lost is not lost again"
    b.step(20)
    st = b.states()
    assert not st["alive"][1, 3] and st["alive"].sum() == 15 and st["u"][1, 3] == 0.0
    ev = b.events()
    lost = ev[(ev["world"] == 1) & (ev["vehicle"] == 3) & (ev["type"] == 6)]
    assert len(lost) == 1 and lost["other_vehicle"][0] == -1
    with pytest.raises(ValueError):
        b.lose(np.zeros((2, 7), dtype=bool))
