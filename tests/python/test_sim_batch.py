"""Checks of the pybind11 batch module `auv_world` (auv_dynamics_cpp), built
by catkin into catkin_ws/devel/lib/python3/dist-packages (source env.sh)."""
import math
import pathlib

import numpy as np
import pytest

import auv_world as aw

ROOT = pathlib.Path(__file__).resolve().parents[2]

SCENARIOS = ROOT / "catkin_ws" / "src" / "auv_dynamics_cpp" / "scenarios"
DEFAULT = str(SCENARIOS / "default.yaml")
SIX = str(SCENARIOS / "test_six.yaml")


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


CLOSE = """name: close
time_budget: 100
area: {x_min: -500, x_max: 500, y_min: -500, y_max: 500}
obstacles: [{x: 0, y: -100, radius: 20}]
sensors: {detection_prob_per_s: 1.0, classification_dwell: 2.0}
engagement: {hit_probability: 1.0, damage: 0.5, strike_range: 30, capacity: 2}
teams:
  red:
    vehicles:
      - {start: [0, 0, 0]}
      - {start: [40, 0, 0]}
  blue:
    vehicles:
      - {start: [0, 20, 0]}
"""


def test_every_shipped_scenario_loads():
    files = sorted(SCENARIOS.glob("*.yaml"))
    assert len(files) >= 2
    for f in files:
        d = aw.load_scenario(str(f))
        assert d.vehicles, f
        assert all(v.name == "%s_%d" % (v.team, v.index_in_team) for v in d.vehicles)
        assert [v.index for v in d.vehicles] == list(range(len(d.vehicles)))


def test_load_scenario_fills_defaults():
    d = aw.load_scenario(SIX)
    assert d.name == "test_six"
    assert d.teams == ["red", "blue"]
    assert [v.name for v in d.vehicles] == ["red_0", "red_1", "red_2", "blue_0", "blue_1", "blue_2"]
    gains = d.control.speed_gains
    assert (gains.kp, gains.ki, gains.kd) == (15.0, 1.5, 1.2)
    gains = d.control.heading_gains
    assert (gains.kp, gains.ki, gains.kd) == (20.0, 0.2, 0.8)
    assert d.sensors.sonar_range == 150.0
    assert d.vehicle.collision_radius == 1.0
    assert not hasattr(d, "mission")


def test_the_scenario_is_read_only():
    d = aw.load_scenario(SIX)
    with pytest.raises(AttributeError):
        d.time_budget = 1.0
    with pytest.raises(AttributeError):
        d.sensors.sonar_range = 1.0
    assert aw.Batch(SIX, seeds=[1]).scenario.name == "test_six"


def test_bad_scenario_raises_one_clear_error(tmp_path):
    path = write(tmp_path, CLOSE.replace("{start: [40, 0, 0]}", "{start: [40, 0]}"))
    with pytest.raises(aw.ScenarioError) as err:
        aw.Batch(path, seeds=[1])
    assert str(err.value) == path + ":11: teams.red.vehicles[1].start: expected 3 numbers [x, y, yaw]"
    assert (err.value.file, err.value.line, err.value.field, err.value.reason) == (
        path, 11, "teams.red.vehicles[1].start", "expected 3 numbers [x, y, yaw]")
    assert isinstance(err.value, ValueError)
    with pytest.raises(aw.ScenarioError, match="sensors.range: unknown field"):
        aw.load_scenario(write(tmp_path, CLOSE.replace("classification_dwell: 2.0", "range: 3"), "b.yaml"))


def test_shapes_and_metadata():
    b = aw.Batch(DEFAULT, seeds=[3, 4, 5])
    S, V = 3, 12
    assert (b.num_worlds, b.num_vehicles) == (S, V)
    assert b.seeds == [3, 4, 5]
    assert b.names[0] == "red_0" and b.names[6] == "blue_0"
    assert b.team_index.tolist() == [0] * 6 + [1] * 6
    assert b.L.shape == (V,)
    assert b.obstacles.shape == (S, 5, 3)
    assert b.dropped_events().tolist() == [0, 0, 0]
    assert b.periods == {"speed": 0.4, "heading": 0.04, "sensors": 0.1, "coverage": 0.2}
    st = b.states()
    for key in ["x", "y", "yaw", "u", "v", "r", "depth", "alive", "survival", "capacity", "energy"]:
        assert st[key].shape == (S, V), key
    assert st["alive"].dtype == bool and st["capacity"].dtype == np.int32
    c = b.contacts(max_contacts=4)
    assert c["range"].shape == (S, V, 4) and c["count"].shape == (S, V)
    grid = b.coverage()
    shape = b.coverage_shape
    assert grid.shape == (S, 2, shape["ny"], shape["nx"]) and grid.dtype == np.uint16
    assert b.comms().shape == (S, V, V)
    assert b.events().dtype == aw.EVENT_DTYPE


def test_commands_broadcast_and_nan_keeps():
    b = aw.Batch(DEFAULT, seeds=2)
    b.set_commands(1.0, 0.5, 2.0)
    st = b.states()
    assert np.all(st["speed_cmd"] == 1.0) and np.all(st["heading_cmd"] == 0.5) and np.all(st["depth_cmd"] == 2.0)
    per_vehicle = np.linspace(0.5, 1.6, 12)
    b.set_commands(per_vehicle)
    st = b.states()
    assert np.allclose(st["speed_cmd"], per_vehicle[None, :])
    assert np.all(st["heading_cmd"] == 0.5)  # heading omitted: kept
    full = np.full((2, 12), np.nan)
    full[1, 3] = 2.0
    b.set_commands(full, np.zeros((2, 12)))
    st = b.states()
    assert st["speed_cmd"][1, 3] == 2.0 and st["heading_cmd"][1, 3] == 0.0
    assert st["speed_cmd"][0, 3] == per_vehicle[3] and st["heading_cmd"][0, 3] == 0.5
    b.set_commands(9.0)
    assert np.all(b.states()["speed_cmd"] == 2.5)  # clamped to max_speed
    with pytest.raises(ValueError, match=r"shape \(V,\) or \(S, V\)"):
        b.set_commands(np.zeros(5))


def test_commands_are_followed_and_held_one_second():
    b = aw.Batch(SIX, seeds=1)
    for _ in range(30):  # 30 s, commands every 1 s
        b.set_commands(1.5, math.radians(60.0))
        b.step(50)
    st = b.states()
    assert np.all(np.abs(st["u"][0, 1:] - 1.5) < 0.05)
    assert np.all(np.abs(np.degrees(st["yaw"][0, 1:]) - 60.0) < 1.0)
    b.step(60)  # 1.2 s without a command: stale, stopping
    st = b.states()
    assert np.all(st["cmd_stale"]) and np.all(st["speed_cmd"] == 0.0)


def test_same_seed_bit_identical_different_seed_differs():
    def run(seeds, threads=1):
        b = aw.Batch(DEFAULT, seeds=seeds)
        for k in range(20):
            b.set_commands(1.0 + 0.05 * k, 0.2 * k)
            b.step(25, threads=threads)
        return b.states(), b.events(), b.coverage()

    a, ea, ca = run([7, 8])
    c, ec, cc = run([7, 8], threads=2)
    d, _, _ = run([9, 8])
    for key in a:
        assert np.array_equal(a[key], c[key]), key
    assert np.array_equal(ea, ec) and np.array_equal(ca, cc)
    assert not np.array_equal(a["x"][0], d["x"][0])
    assert np.array_equal(a["x"][1], d["x"][1])


def test_reset_reproduces_and_changes_seed():
    b = aw.Batch(DEFAULT, seeds=[1, 2])
    x0 = b.states()["x"].copy()
    b.set_commands(2.0)
    b.step(200)
    b.reset()
    assert b.time == 0.0
    assert np.array_equal(b.states()["x"], x0)
    b.reset([5, 6])
    assert b.seeds == [5, 6]
    assert not np.array_equal(b.states()["x"], x0)
    with pytest.raises(ValueError):
        b.reset([1])


def test_contacts_classification_and_events(tmp_path):
    b = aw.Batch(write(tmp_path, CLOSE), seeds=[1, 2])
    b.step(5)  # first sonar update at 0.1 s
    c = b.contacts()
    assert c["count"].tolist() == [[3, 3, 3], [3, 3, 3]]
    assert np.all(c["kind"][:, :, :3] == int(aw.ContactKind.UNKNOWN))
    # red_0 sees blue_0 at 20 m, red_1 at 40 m, the obstacle's edge at 80 m.
    assert c["vehicle"][0, 0, :3].tolist() == [2, 1, -1]
    assert c["obstacle"][0, 0, 2] == 0
    assert np.allclose(c["range"][0, 0, :3], [20.0, 40.0, 80.0])
    assert math.isclose(c["bearing"][0, 0, 0], math.pi / 2)
    b.step(100)  # held 2.0 s
    c = b.contacts()
    assert c["kind"][0, 0, :3].tolist() == [int(aw.ContactKind.ENEMY), int(aw.ContactKind.FRIEND),
                                            int(aw.ContactKind.OBSTACLE)]
    ev = b.events()
    assert set(np.unique(ev["world"])) == {0, 1}
    det = ev[ev["type"] == int(aw.EventType.DETECTION)]
    cls = ev[ev["type"] == int(aw.EventType.CLASSIFICATION)]
    assert len(det) == 2 * 9 and len(cls) == 2 * 9
    assert np.allclose(cls["time"], 2.1)
    assert len(b.events()) == 0  # drained
    assert b.contacts(max_contacts=1)["count"].max() == 1


def test_strikes(tmp_path):
    b = aw.Batch(write(tmp_path, CLOSE), seeds=[1])
    targets = np.full((1, 3), -1)
    targets[0, 0] = 2  # red_0 strikes blue_0 at 20 m
    targets[0, 1] = 2  # red_1 is 44.7 m away: out of range
    res = b.strike(targets)
    assert res.tolist() == [[int(aw.StrikeResult.HIT), int(aw.StrikeResult.OUT_OF_RANGE), aw.STRIKE_NONE]]
    st = b.states()
    assert st["survival"][0, 2] == 0.5 and st["capacity"][0, 0] == 1
    ev = b.events()
    assert [int(aw.EventType.STRIKE), int(aw.EventType.HIT)] == ev["type"].tolist()
    b.step(100)  # reload (2 s)
    res = b.strike(targets)
    assert res[0, 0] == int(aw.StrikeResult.DESTROYED)
    assert not b.states()["alive"][0, 2]
    b.step(100)
    assert b.strike(targets)[0, 0] == int(aw.StrikeResult.INVALID_TARGET)  # already disabled
    with pytest.raises(ValueError):
        b.strike(np.zeros(3))


def test_coverage_fractions_match_grids():
    b = aw.Batch(DEFAULT, seeds=[1, 2])
    for _ in range(60):
        b.set_commands(2.0)
        b.step(50)
    cov, ovl = b.coverage_fractions()
    grid = b.coverage()
    assert cov.shape == (2, 2)
    assert np.allclose(cov, (grid > 0).mean(axis=(2, 3)))
    visited = (grid > 0).sum(axis=(2, 3))
    assert np.allclose(ovl, (grid > 1).sum(axis=(2, 3)) / np.maximum(visited, 1))
    # Six vehicles of a team, 60 s at 2 m/s, 100 m swath: about 6 * 120 m * 100 m.
    assert 0.8 * 72000 / 4e6 < cov[0, 0] < 1.2 * 72000 / 4e6


def test_coverage_view_is_the_batch_s_own_counts_read_only_and_live():
    b = aw.Batch(DEFAULT, seeds=[1, 2, 3])
    b.set_commands(2.0)
    b.step(200)
    view = b.coverage_view()
    assert view.dtype == np.uint16 and view.shape == b.coverage().shape
    assert np.array_equal(view, b.coverage())
    assert not view.flags.writeable
    with pytest.raises(ValueError):
        view[0, 0, 0, 0] = 7
    before = view.copy()
    b.step(200)
    assert np.array_equal(view, b.coverage())          # no copy: the view follows the worlds
    assert not np.array_equal(view, before)
    del b
    assert view.sum() > 0                              # the view keeps the batch alive


def test_trimmed_contacts_are_the_full_arrays_cut_to_the_slots_filled(tmp_path):
    b = aw.Batch(write(tmp_path, CLOSE), seeds=[1, 2])
    trimmed = b.contacts(trim=True)
    assert trimmed["kind"].shape == (2, 3, 1)          # nothing held yet: one slot
    b.step(105)
    full, trimmed = b.contacts(), b.contacts(trim=True)
    K = max(int(full["count"].max()), 1)
    assert K == 3 and trimmed["range"].shape == (2, 3, K)
    for name, values in full.items():
        expect = values[:, :, :K] if values.ndim == 3 else values
        assert np.array_equal(trimmed[name], expect), name
    assert b.contacts(max_contacts=2, trim=True)["kind"].shape == (2, 3, 2)


def test_commands_from_arrays_in_place_or_expanded_agree():
    a, b = aw.Batch(DEFAULT, seeds=[1, 2]), aw.Batch(DEFAULT, seeds=[1, 2])
    rng = np.random.default_rng(3)
    speed = rng.uniform(0.5, 2.0, (2, 12))
    heading = rng.uniform(-3.0, 3.0, (2, 12))
    heading[1, 4] = np.nan
    a.set_commands(speed, heading, np.full((2, 12), np.nan))          # float64 (S, V): read where it is
    b.set_commands(speed.tolist(), np.asfortranarray(heading), None)  # a list, a Fortran-order array, None
    a.step(100)
    b.step(100)
    for name in ("x", "y", "speed_cmd", "heading_cmd", "depth_cmd"):
        assert np.array_equal(a.states()[name], b.states()[name]), name


def test_comms_matrix():
    b = aw.Batch(SIX, seeds=1)
    m = b.comms()[0]
    st = b.states()
    d = np.hypot(st["x"][0][:, None] - st["x"][0][None, :], st["y"][0][:, None] - st["y"][0][None, :])
    assert np.array_equal(m, d <= 500.0)
    assert np.array_equal(m, m.T)


def test_dt_override_and_physics_only():
    b = aw.Batch(DEFAULT, seeds=1, dt=0.04, sensors=False, coverage=False)
    assert b.dt == 0.04
    assert b.periods["heading"] == 0.04 and b.periods["speed"] == 0.4
    b.set_commands(1.5)
    b.step(250)
    assert b.time == pytest.approx(10.0)
    assert b.contacts()["total"].sum() == 0
    assert b.coverage().sum() == 0
    with pytest.raises(aw.ScenarioError, match="control.speed_period: 0.4 s is not a whole multiple"):
        aw.Batch(DEFAULT, seeds=1, dt=0.03)
    with pytest.raises(aw.ScenarioError, match="sensors.update_period"):
        aw.Batch(DEFAULT, seeds=1, dt=0.04)  # sensors on: 0.1 s is not a multiple of 0.04 s
    b = aw.Batch(DEFAULT, seeds=1, dt=0.05)
    assert b.periods == {"speed": 0.4, "heading": 0.05, "sensors": 0.1, "coverage": 0.2}
