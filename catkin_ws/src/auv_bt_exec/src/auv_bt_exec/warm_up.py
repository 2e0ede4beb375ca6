"""A tree's first ticks, taken before the mission starts.

The first tick of a tree in a fresh process pays for work that no later
tick pays again: the compiled kernels its leaves call (numba, loaded from
the on-disk cache or compiled when the cache is stale: PartitionSearch's
route planner, `bt_synth.coverage_allocation`, compiles at any team size)
and the lazy imports behind them. Measured on coop_search_random's
hand-designed tree: 0.5 s for that first tick with a warm disk cache,
about 5 s with a stale one, against well under a millisecond for the
ticks after it. In the closed loop that first tick falls inside sim time:
at 10x real time 0.35 s of wall time are 3.5 s of sim time, and the
ticks due meanwhile are skipped while the vehicles drift without a
command.

`warm_up` takes those first ticks on a scratch copy: its own `FleetView`
with every vehicle of the scenario heard, alive, at its start pose, its
own `TeamExecutive` of the tree (so the running tree's statuses, leaf
memory and tick count are untouched) and no strike service (a Strike leaf
is answered STRIKE_UNAVAILABLE: nothing reaches the simulator). The
kernels it loads stay loaded for the process, so the real first tick
costs what every tick costs. It warms what the start state reaches: a
branch gated by a condition false at the start (a contact, a low battery)
loads its kernels when it first runs.

The rospy node warms a tree from `~tree` before it advertises its command
topics, so fleet_sim, which holds sim time until every awaited vehicle
has a commander (`~wait_for_teams`), starts the clock only once the tree
is ready; a tree that arrives on `/<v>/bt/xml` is warmed before it is
installed, while the running tree keeps ticking.
"""

from __future__ import annotations

import time

from auv_bt_exec.executive import TeamExecutive
from auv_bt_exec.snapshot_from_topics import FleetView, OdomReading, StatusReading
from bt_synth.tree import BehaviorTree


def warm_up(*, scenario, catalogue, team: str, tree: BehaviorTree, period: float, ticks: int = 2,
            registry=None) -> float:
    """Tick `tree` `ticks` times (every `period` s from 0) for `team` on a scratch view of the scenario's
    start; returns the wall seconds it took. Raises InputError as `TeamExecutive` does for a tree that
    does not fit the catalogue or the leaves."""
    started = time.perf_counter()
    view = FleetView(scenario, team)
    executive = TeamExecutive(scenario=scenario, catalogue=catalogue, team=team, tree=tree, view=view,
                              registry=registry)
    for k in range(ticks):
        now = k * period
        for vehicle in scenario.vehicles:
            x, y, yaw = vehicle.start[0], vehicle.start[1], vehicle.start[2]
            view.update_odom(vehicle.name, now, OdomReading(x=x, y=y, yaw=yaw, speed=0.0, depth=0.0))
            view.update_status(vehicle.name, StatusReading(alive=True, survival=vehicle.survival,
                                                           capacity=vehicle.capacity, energy=1.0))
        executive.tick(now)
    return time.perf_counter() - started
