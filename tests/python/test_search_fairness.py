"""The comparison's two searches on the random-start scenario: the lawnmower takes one strip per vehicle
by the best assignment from the actual starts; a lost vehicle's share is taken up by PartitionSearch."""

from __future__ import annotations

import itertools

import numpy as np

from bt_synth import paths
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.rollout import Rollout, load_team_trees
from bt_synth.scenario import load_scenario

SCENARIO = paths.SCENARIOS_DIR / "coop_search_random.yaml"


def rollout(tree_file, *, runs, horizon, loss=None, on_tick=None):
    sc = load_scenario(SCENARIO)
    lib = load_library(paths.DEFAULT_LIBRARY)
    tree = read_tree_file(paths.TREES_DIR / tree_file, lib.catalogue)
    return Rollout(sc, load_team_trees(sc, tree, lib.catalogue), lib.catalogue, runs=runs, seed=3,
                   time_budget=horizon, loss=loss, on_tick=on_tick).run()


def test_z_strips_are_the_assignment_with_the_shortest_longest_transit():
    seen = {}

    def on_tick(k, now, snap, groups):
        if k == 0:
            obs = next(g for g in groups if g.name == "red").observation
            seen.update(x=obs.x.copy(), y=obs.y.copy(), gx=obs.goal_x.copy(), gy=obs.goal_y.copy(),
                        code=obs.action_code.copy())

    rollout("z_search.xml", runs=3, horizon=2.0, on_tick=on_tick)
    x, y, gx, code = (seen[k].reshape(3, 6) for k in ("x", "y", "gx", "code"))
    checked = 0
    for s in range(3):
        if (code[s] != load_library(paths.DEFAULT_LIBRARY).catalogue.get("ZSearch").code).any():
            continue                                   # a vehicle began with an avoidance: goal not its strip's
        checked += 1
        strips = (gx[s] // 200.0).astype(int)
        assert sorted(strips.tolist()) == list(range(6)), "two vehicles on one strip"
        corners = [(200.0 * k + dx, cy) for k in range(6) for dx in (50.0, 150.0) for cy in (25.0, 575.0)]
        to_strip = np.array([[min(np.hypot(x[s, v] - cx, y[s, v] - cy) for cx, cy in corners[4 * k:4 * k + 4])
                              for k in range(6)] for v in range(6)])
        best = min(max(to_strip[v, p[v]] for v in range(6)) for p in itertools.permutations(range(6)))
        assert max(to_strip[v, strips[v]] for v in range(6)) <= best + 1e-6
    assert checked >= 2


def test_partition_search_covers_a_lost_vehicles_share():
    """Vehicle 1 lost at a third of the horizon: the five others take up its share, so the team still
    covers at least 90 % of what all six cover (a pattern that left the share would keep ~85 %)."""
    full = rollout("coop_search_random_manual.xml", runs=1, horizon=1000.0)
    lost = rollout("coop_search_random_manual.xml", runs=1, horizon=1000.0, loss=(333.0, 1))
    assert lost.metrics.disabled[0] == full.metrics.disabled[0] + 1
    assert lost.metrics.coverage[0] >= 0.9 * full.metrics.coverage[0]
