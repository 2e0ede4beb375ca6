"""When an executive ticks, on a sim clock that may jump back or stop.

The executive ticks every control period of *sim* time (`/clock`), which a
simulator publishes. Two faults of the simulator show up only in that clock:

- a restarted simulator starts its clock at 0 again: sim time jumps
  backwards. rospy's own `Timer` dies on that
  (`ROSTimeMovedBackwardsException`) and the team is never ticked again;
- a dead simulator stops the clock: sim time freezes, so nothing measured
  in sim time (the stale-odometry stop among them) ever fires.

`TickClock` is the ROS-free schedule the node polls with (sim time, wall
time) pairs. It says when a tick is due (every `period` of sim time, the first one
period after the first clock, as rospy's Timer; a tick that overran skips
the ticks it missed instead of bursting), when the clock went backwards
(the node then forgets its readings and restarts the tree, so no timer,
odometry stamp or leaf memory of the old run leaks into the new one; the
schedule starts again one period after the new clock, by which time the new
simulator's odometry is in), and when the clock has not moved for
`stall_timeout` s of wall time (reported once, until it moves again).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ClockPoll:
    """What one poll found."""

    tick: bool = False          # a tick is due now
    jumped_back: float = 0.0    # s the clock went backwards (0: it did not)
    stalled: float = 0.0        # wall s without clock progress, reported once per stall (0: not now)
    resumed: bool = False       # the clock moves again after a reported stall
    skipped: int = 0            # ticks missed because the last one overran


class TickClock:
    """The tick schedule over a sim clock (see the module docstring)."""

    def __init__(self, period: float, *, stall_timeout: float = 5.0):
        if not period > 0:
            raise ValueError(f"the control period must be > 0, not {period}")
        if not stall_timeout > 0:
            raise ValueError(f"the clock stall timeout must be > 0, not {stall_timeout}")
        self.period = float(period)
        self.stall_timeout = float(stall_timeout)
        self.next_tick: float | None = None
        self.last_sim: float | None = None
        self.last_progress_wall: float | None = None
        self.stall_reported = False
        self.jumps = 0

    def poll(self, sim_now: float, wall_now: float) -> ClockPoll:
        if self.last_progress_wall is None:
            self.last_progress_wall = wall_now
        if sim_now <= 0.0:                 # no /clock received yet
            return self._stall_check(wall_now)
        jumped = 0.0
        resumed = False
        if self.last_sim is not None and sim_now < self.last_sim:
            jumped = self.last_sim - sim_now
            self.jumps += 1
            self.next_tick = None
        if self.last_sim is None or sim_now != self.last_sim:
            self.last_progress_wall = wall_now
            if self.stall_reported:
                self.stall_reported = False
                resumed = True
        self.last_sim = sim_now
        stall = self._stall_check(wall_now)
        skipped = 0
        tick = False
        if self.next_tick is None:
            self.next_tick = sim_now + self.period
        if sim_now >= self.next_tick:
            tick = True
            self.next_tick += self.period
            if self.next_tick <= sim_now:
                skipped = int((sim_now - self.next_tick) // self.period) + 1
                self.next_tick += skipped * self.period
        return ClockPoll(tick=tick, jumped_back=jumped, stalled=stall.stalled, resumed=resumed, skipped=skipped)

    def _stall_check(self, wall_now: float) -> ClockPoll:
        assert self.last_progress_wall is not None      # set by poll() before any check
        waited = wall_now - self.last_progress_wall
        if waited > self.stall_timeout and not self.stall_reported:
            self.stall_reported = True
            return ClockPoll(stalled=waited)
        return ClockPoll()
