"""Batched rollouts on the C++ batch world: reproducible, faithful to the world, honest about safety.

Small runs and short time budgets keep these fast; the full-size figures
come from scripts/bench_fitness.py and `bt-synth evaluate`.
"""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.groot import read_tree_text
from bt_synth.library import load_library
from bt_synth.rollout import Rollout, load_team_trees, replay, world_seeds
from bt_synth.scenario import load_scenario

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
CATALOGUE = LIBRARY.catalogue

COLLISION_COURSE = """\
name: collision_course
time_budget: 120.0
area: {x_min: 0.0, x_max: 1000.0, y_min: 0.0, y_max: 600.0}
obstacles:
  - {x: 400.0, y: 300.0, radius: 30.0}
teams:
  red:
    vehicles:
      - {start: [150.0, 300.0, 0.0], speed: 1.5}
      - {start: [150.0, 100.0, 0.0], speed: 1.5}
mission:
  metric: search
  team: red
  manual_tree: z_search.xml
  physics_dt: 0.05
  weights: {task: 1.0, time: 0.1}
  overlap_penalty: 0.5
"""


def tree(xml_body: str):
    return read_tree_text(f'<root BTCPP_format="4"><BehaviorTree ID="MainTree">{xml_body}</BehaviorTree></root>',
                          CATALOGUE)


def rollout(scenario, body_or_tree, *, runs=2, seed=0, **options):
    t = tree(body_or_tree) if isinstance(body_or_tree, str) else body_or_tree
    return Rollout(scenario, load_team_trees(scenario, t, CATALOGUE), CATALOGUE, runs=runs, seed=seed,
                   **options).run()


@pytest.fixture(scope="module")
def coop():
    return load_scenario(paths.SCENARIOS_DIR / "coop_search.yaml")


@pytest.fixture(scope="module")
def collision_course(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenario") / "collision_course.yaml"
    path.write_text(COLLISION_COURSE.replace("z_search.xml", str(paths.TREES_DIR / "z_search.xml")))
    return load_scenario(path)


GUARDED_GOTO = ('<ReactiveSequence><InSafeDomain boundary_margin="5.0" clearance="5.0"/>'
                '<GoTo x="800.0" y="300.0" speed="2.5"/></ReactiveSequence>')


def test_same_seed_gives_the_same_rollout_bit_for_bit_and_another_seed_other_worlds(coop):
    manual = coop.mission.manual_tree.read_text()
    t = read_tree_text(manual, CATALOGUE)
    a = rollout(coop, t, seed=5, time_budget=60.0)
    b = rollout(coop, t, seed=5, time_budget=60.0)
    c = rollout(coop, t, seed=6, time_budget=60.0)
    for name, values in a.metrics.__dict__.items():
        np.testing.assert_array_equal(values, getattr(b.metrics, name), err_msg=name)
    assert a.seeds == b.seeds != c.seeds
    assert world_seeds(5, coop.seed, 2) == a.seeds
    assert not np.array_equal(a.metrics.coverage, c.metrics.coverage)


def test_rollout_metrics_agree_with_the_world_replaying_the_same_commands_alone(collision_course):
    body = ('<ReactiveFallback><Sequence><ObstacleAhead range="50.0" half_angle="0.6"/>'
            '<AvoidObstacle speed="1.5" turn_angle="0.6" clearance="50.0"/></Sequence>'
            '<Search speed="2.0" separation="100.0" lookahead="150.0"/></ReactiveFallback>')
    result = rollout(collision_course, body, runs=2, seed=3, time_budget=80.0, record=True)
    alone = replay(collision_course, result.seeds, collision_course.mission.physics_dt, result.operations)
    cov, ovl = alone.coverage_fractions()
    np.testing.assert_array_equal(np.asarray(cov)[:, 0], result.metrics.coverage)
    np.testing.assert_array_equal(np.asarray(ovl)[:, 0], result.metrics.overlap)
    np.testing.assert_array_equal(np.asarray(alone.coverage()), np.asarray(result.batch.coverage()))
    events, replayed = result.batch.events(clear=False), alone.events(clear=False)
    assert len(events) > 0
    np.testing.assert_array_equal(events, replayed)
    mine, theirs = result.batch.states(), alone.states()
    for field in ("x", "y", "yaw", "collisions", "out_of_bounds"):
        np.testing.assert_array_equal(mine[field], theirs[field], err_msg=field)
    np.testing.assert_array_equal(mine["collisions"].sum(axis=1), result.metrics.collisions)


def test_a_statically_guarded_tree_that_drives_into_an_obstacle_is_caught_by_the_rollout(collision_course):
    metrics = rollout(collision_course, GUARDED_GOTO, runs=2).metrics
    assert (metrics.collisions >= 1).all()
    assert metrics.unsafe_runs().all()


def test_the_same_drive_with_obstacle_avoidance_is_safe(collision_course):
    body = ('<ReactiveFallback><Sequence><ObstacleAhead range="50.0" half_angle="0.6"/>'
            '<AvoidObstacle speed="1.5" turn_angle="0.6" clearance="50.0"/></Sequence>'
            + GUARDED_GOTO + '</ReactiveFallback>')
    metrics = rollout(collision_course, body, runs=2).metrics
    assert not metrics.unsafe_runs().any()


def test_z_search_covers_at_least_90_percent_given_enough_time(coop):
    z = read_tree_text((paths.TREES_DIR / "z_search.xml").read_text(), CATALOGUE)
    metrics = rollout(coop, z, runs=2, seed=1, time_budget=720.0).metrics
    assert (metrics.coverage >= 0.90).all(), metrics.coverage
    assert not metrics.unsafe_runs().any()


def test_a_vehicle_left_without_commands_is_stopped_by_the_worlds_hold_limit(collision_course):
    metrics = rollout(collision_course, "<Hold/>", runs=1, time_budget=30.0).metrics
    assert metrics.collisions.sum() == 0 and metrics.coverage[0] < 0.02


def test_the_worlds_contact_bit_sets_equal_the_sets_worked_out_from_the_contact_arrays(coop):
    from bt_synth.rollout import _Tally
    from bt_synth.scenario import world_module

    batch = world_module().Batch(str(coop.path), world_seeds(2, coop.seed, 3), dt=coop.mission.physics_dt)
    everyone = slice(0, batch.num_vehicles)
    tally = _Tally(coop, coop.mission, 3, everyone, load_library(coop.mission.library).catalogue)
    seen_any = False
    for _ in range(40):
        batch.step(20)
        snap = Rollout._snapshot(batch, 0.0, batch.states())
        assert snap.contact_sets is not None
        from_world = tally._contacts_seen(snap)
        snap.contact_sets = None
        from_arrays = tally._contacts_seen(snap)
        for world_set, array_set in zip(from_world, from_arrays):
            np.testing.assert_array_equal(world_set, array_set)
        seen_any |= bool(from_world[0].any())
    assert seen_any


# A designed tree's mix of leaves: a guarded PartitionSearch, AvoidObstacle behind ObstacleAhead, EvadeThreat.
DESIGNED_SEARCH = ('<ReactiveFallback>'
                   '<ReactiveSequence><InSafeDomain boundary_margin="14.3" clearance="24.4"/>'
                   '<PartitionSearch replan_period="52.6" speed="2.35" strip_bias="2.66"/></ReactiveSequence>'
                   '<Sequence><ObstacleAhead half_angle="0.849" range="48.3"/>'
                   '<AvoidObstacle clearance="49.9" speed="1.274" turn_angle="0.578"/></Sequence>'
                   '<EvadeThreat speed="2.5" clearance="80.0"/>'
                   '</ReactiveFallback>')


def test_a_rollouts_compiled_observations_give_the_metrics_of_the_array_formulations(coop, monkeypatch):
    """A rollout's observations run the compiled passes at any size (here 12 red and 4 blue agents, below
    COMPILED_FROM); with the array formulations instead every metric is the same, to the bit."""
    from bt_synth import rollout as rollout_module
    from bt_synth.observation import COMPILED_FROM, Observation

    flags = []

    def record(k, now, snap, teams):
        flags.extend(team.observation.compiled for team in teams)

    compiled = rollout(coop, DESIGNED_SEARCH, runs=2, seed=3, time_budget=240.0, on_tick=record)
    assert all(flags) and 2 * 6 < COMPILED_FROM
    flags.clear()
    monkeypatch.setattr(rollout_module, "Observation",
                        lambda layout, effectors, compiled: Observation(layout, effectors, compiled=False))
    arrays = rollout(coop, DESIGNED_SEARCH, runs=2, seed=3, time_budget=240.0, on_tick=record)
    assert flags and not any(flags)
    for name, value in vars(compiled.metrics).items():
        np.testing.assert_array_equal(value, getattr(arrays.metrics, name), err_msg=name)
    assert compiled.metrics.coverage.min() > 0.05
