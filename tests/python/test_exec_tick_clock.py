"""The executive's fault handling without ROS: the tick schedule over a sim clock that jumps back
(a restarted simulator) or stops (a dead one), and the reset that follows a jump."""

import numpy as np
import pytest

from auv_bt_exec.executive import TeamExecutive
from auv_bt_exec.snapshot_from_topics import FleetView, OdomReading
from auv_bt_exec.tick_clock import TickClock
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario, resolve_scenario


def drive(clock, samples):
    """Poll with (sim, wall) pairs; the sim times at which a tick was due."""
    return [sim for sim, wall in samples if clock.poll(sim, wall).tick]


def test_ticks_every_period_of_sim_time_from_one_period_after_the_first_clock():
    clock = TickClock(1.0)
    samples = [(0.0, 0.0)] + [(0.1 * k, 0.02 * k) for k in range(1, 40)]
    assert drive(clock, samples) == pytest.approx([1.1, 2.1, 3.1])


def test_no_tick_before_the_clock_starts():
    clock = TickClock(1.0)
    assert drive(clock, [(0.0, w) for w in (0.0, 1.0, 2.0)]) == []


def test_an_overrun_skips_the_missed_ticks_instead_of_bursting():
    clock = TickClock(1.0)
    assert not clock.poll(0.25, 0.0).tick   # first clock: the first tick is due at 1.25
    assert clock.poll(1.25, 0.0).tick
    late = clock.poll(4.5, 0.1)             # the tick due at 2.25 comes at 4.5: 3.25 and 4.25 are skipped
    assert late.tick and late.skipped == 2
    assert not clock.poll(5.0, 0.2).tick
    assert clock.poll(5.25, 0.3).tick


def test_a_clock_jumping_back_is_reported_once_and_restarts_the_schedule():
    clock = TickClock(1.0)
    drive(clock, [(100.0 + 0.1 * k, 0.01 * k) for k in range(30)])
    jump = clock.poll(0.05, 1.0)
    assert jump.jumped_back == pytest.approx(102.85) and not jump.tick   # the new run's first tick: a period on
    polls = [clock.poll(0.05 + 0.1 * k, 1.0 + 0.01 * k) for k in range(1, 25)]
    assert not any(p.jumped_back for p in polls)
    assert [round(0.05 + 0.1 * (k + 1), 2) for k, p in enumerate(polls) if p.tick] == [1.05, 2.05]
    assert clock.jumps == 1


def test_a_stalled_clock_is_reported_once_after_the_wall_timeout_and_its_recovery_too():
    clock = TickClock(1.0, stall_timeout=5.0)
    clock.poll(10.0, 0.0)
    quiet = [clock.poll(10.0, w) for w in (1.0, 4.9, 5.1, 6.0, 30.0)]
    assert [p.stalled > 0 for p in quiet] == [False, False, True, False, False]
    back = clock.poll(10.2, 31.0)
    assert back.resumed and not back.stalled
    assert not clock.poll(10.4, 31.1).resumed
    never_started = TickClock(1.0, stall_timeout=2.0)
    assert [never_started.poll(0.0, w).stalled > 0 for w in (0.0, 1.0, 2.5, 3.0)] == [False, False, True, False]


def test_bad_schedules_are_refused():
    with pytest.raises(ValueError):
        TickClock(0.0)
    with pytest.raises(ValueError):
        TickClock(1.0, stall_timeout=0.0)


@pytest.fixture(scope="module")
def coop():
    scenario = load_scenario(resolve_scenario("coop_search"))
    return scenario, load_library(scenario.mission.library)


def test_after_a_restart_nothing_of_the_old_run_is_kept(coop):
    scenario, library = coop
    view = FleetView(scenario, "red", odom_timeout=0.5)
    tree = read_tree_file(scenario.mission.manual_tree, library.catalogue)
    ex = TeamExecutive(scenario=scenario, catalogue=library.catalogue, team="red", tree=tree, view=view)
    for t in (300.0, 301.0, 302.0):
        for name in view.names:
            view.update_odom(name, t, OdomReading(x=500.0, y=500.0, yaw=0.3, speed=1.0, depth=2.0))
        ex.tick(t)
    assert not view.stale(302.0).any() and np.isfinite(ex.last_heading).all()
    view.forget()
    ex.restart()
    # The new simulator's clock is at 0.4 s: the old stamps (302 s) must not count as fresh.
    assert view.stale(0.4).all() and not view.heard.any()
    assert np.array_equal(view.x, [v.start[0] for v in scenario.vehicles])
    assert np.isnan(ex.last_heading).all() and (ex.instance.status() == 0).all()
    first = ex.tick(0.4)
    assert not first.ticked.any() and all(c is not None and c.speed == 0.0 for c in first.commands)
    for name in view.names:
        view.update_odom(name, 0.9, OdomReading(x=100.0, y=100.0, yaw=0.0, speed=0.0, depth=0.0))
    assert ex.tick(1.4).ticked.all()        # the next tick after the first odometry drives every vehicle
    assert ex.tick_count == 5               # tick numbers go on across the restart
