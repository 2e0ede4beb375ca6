"""f = M_r + T_r + S_r: the task metrics, safety, the cache and its counters, the yardstick, the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.fitness import FitnessEvaluator, task_benefit, task_benefit_range
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.rollout import RunMetrics
from bt_synth.scenario import load_scenario

SCENARIOS = ("coop_search", "adversarial", "tracking", "hunting")


def metrics(**fields) -> RunMetrics:
    names = RunMetrics.__dataclass_fields__
    runs = len(next(iter(fields.values())))
    return RunMetrics(**{name: np.asarray(fields.get(name, np.zeros(runs)), dtype=float) for name in names})


def body_tree(evaluator, body: str):
    return read_tree_text(f'<root BTCPP_format="4"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>',
                          evaluator.library.catalogue)


@pytest.fixture(scope="module")
def scenarios():
    return {name: load_scenario(paths.SCENARIOS_DIR / f"{name}.yaml") for name in SCENARIOS}


# --------------------------------------------------------------------------- M_r


def test_search_benefit_is_coverage_minus_the_overlap_penalty():
    m = metrics(coverage=[0.8, 0.6], overlap=[0.1, 0.3])
    assert task_benefit("search", m, overlap_penalty=0.5) == pytest.approx(((0.8 - 0.05) + (0.6 - 0.15)) / 2)


def test_adversarial_benefit_is_the_mean_eq2_value_and_tracking_the_time_held():
    assert task_benefit("adversarial", metrics(eq2=[0.5, -0.25])) == pytest.approx(0.125)
    assert task_benefit("tracking", metrics(target_held=[1.0, 0.5])) == pytest.approx(0.75)


def test_hunting_rewards_an_early_interception_and_closing_in_without_one():
    m = metrics(intercept_time=[100.0, np.nan, np.nan], closest_approach=[10.0, 50.0, 400.0],
                initial_distance=[300.0, 200.0, 300.0])
    expected = [0.5 + 0.5 * (1 - 100 / 400), 0.5 * (1 - 50 / 200), 0.0]
    assert task_benefit("hunting", m, time_budget=400.0) == pytest.approx(np.mean(expected))


def test_adversarial_range_follows_the_cooperation_values(scenarios):
    assert task_benefit_range(scenarios["adversarial"]) == (-1.0, 1.0)     # four L = 1 each side
    assert task_benefit_range(scenarios["coop_search"]) == (-0.5, 1.0)


# --------------------------------------------------------------------------- the evaluator


def test_the_manual_tree_is_safe_and_beats_an_empty_ish_tree_on_every_scenario(scenarios):
    for name, scenario in scenarios.items():
        evaluator = FitnessEvaluator(scenario, runs=3, seed=0)
        manual = evaluator.manual()
        hold = evaluator.evaluate(body_tree(evaluator, "<Hold/>"))
        assert manual.safe, (name, manual)
        assert hold.safe, (name, hold)
        assert manual.M_r > hold.M_r, (name, manual.M_r, hold.M_r)
        assert manual.f > hold.f, name
        assert evaluator.normalised_income(manual) == pytest.approx(1.0)
        assert 0.0 < evaluator.reward(hold) < evaluator.reward(manual) <= 1.0


def test_a_statically_unsafe_tree_is_minus_infinity_without_a_rollout(scenarios):
    evaluator = FitnessEvaluator(scenarios["coop_search"], runs=2, seed=0)
    unguarded = evaluator.evaluate(body_tree(evaluator, '<GoTo x="600.0" y="300.0"/>'))
    assert unguarded.f == -math.inf and unguarded.S_r == -math.inf
    assert not unguarded.statically_safe and not unguarded.simulated and math.isnan(unguarded.M_r)
    assert unguarded.unguarded and "GoTo" in unguarded.unguarded[0]
    assert evaluator.reward(unguarded) == 0.0
    assert evaluator.rollouts == 0 and evaluator.evaluations == 1
    simulating = FitnessEvaluator(scenarios["coop_search"], runs=2, seed=0, simulate_unsafe=True, time_budget=60.0)
    shown = simulating.evaluate(body_tree(simulating, '<GoTo x="600.0" y="300.0"/>'))
    assert shown.simulated and math.isfinite(shown.M_r) and shown.f == -math.inf


def test_identical_trees_are_simulated_once_and_every_evaluation_is_counted(scenarios):
    evaluator = FitnessEvaluator(scenarios["tracking"], runs=2, seed=0, time_budget=60.0)
    body = ('<ReactiveSequence><InSafeDomain boundary_margin="20.0" clearance="15.0"/>'
            '<Search speed="{}" separation="100.0" lookahead="150.0"/></ReactiveSequence>')
    first = evaluator.evaluate(body_tree(evaluator, body.format("2.0")))
    again = evaluator.evaluate(body_tree(evaluator, body.format("2.0").replace("<ReactiveSequence>",
                                                                               '<ReactiveSequence name="x">')))
    other = evaluator.evaluate(body_tree(evaluator, body.format("1.5")))   # a port value differs
    assert again is first
    assert other is not first
    assert evaluator.stats() == {"evaluations": 3, "cache_hits": 1, "rollouts": 2, "cached_trees": 2}


def test_the_same_seed_gives_the_same_fitness_bit_for_bit(scenarios):
    scenario = scenarios["hunting"]
    tree = read_tree_file(scenario.mission.manual_tree, FitnessEvaluator(scenario, runs=1).library.catalogue)
    a = FitnessEvaluator(scenario, runs=2, seed=7, time_budget=120.0).evaluate(tree)
    b = FitnessEvaluator(scenario, runs=2, seed=7, time_budget=120.0).evaluate(tree)
    assert (a.M_r, a.T_r, a.S_r, a.f) == (b.M_r, b.T_r, b.S_r, b.f)
    assert a.metrics == b.metrics


def test_reward_maps_the_safe_range_onto_zero_to_one(scenarios):
    evaluator = FitnessEvaluator(scenarios["coop_search"], runs=1)
    low, high = evaluator.f_range
    assert (low, high) == pytest.approx((-0.5 + 1.0, 1.0 + 0.1 + 1.0))
    assert evaluator.reward(low) == 0.0 and evaluator.reward(high) == 1.0
    assert evaluator.reward((low + high) / 2) == pytest.approx(0.5)
    assert evaluator.reward(-math.inf) == 0.0


def test_the_fitness_names_the_actions_the_team_ran_and_not_the_ones_it_never_reached(scenarios):
    evaluator = FitnessEvaluator(scenarios["coop_search"], runs=1, seed=0, time_budget=60.0)
    search = "<ReactiveSequence><InSafeDomain/><Search/></ReactiveSequence>"
    shadowed = body_tree(evaluator, "<ReactiveFallback><ReactiveSequence><InSafeDomain/><Hold/></ReactiveSequence>"
                                    f"{search}</ReactiveFallback>")
    searching = body_tree(evaluator, "<ReactiveFallback><ReactiveSequence><ObstacleAhead/><Hold/>"
                                     f"</ReactiveSequence>{search}</ReactiveFallback>")
    held, searched = evaluator.evaluate_many([shadowed, searching])
    assert held.actions_run == frozenset({"Hold"})            # Search stands behind a branch that always acts
    assert "Search" in searched.actions_run
    assert searched.actions_run <= {"Hold", "Search"}
    unsafe = body_tree(evaluator, "<Search/>")                 # statically unsafe: not simulated
    assert evaluator.evaluate(unsafe).actions_run is None


# --------------------------------------------------------------------------- CLI


def test_cli_evaluate_prints_the_components_as_json():
    done = subprocess.run([sys.executable, "-m", "bt_synth.cli", "evaluate", str(paths.TREES_DIR / "z_search.xml"),
                           "--scenario", "tracking", "--runs", "2", "--seed", "1", "--json"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["scenario"] == "tracking" and report["runs"] == 2 and report["seed"] == 1
    assert set(report) >= {"M_r", "T_r", "S_r", "f", "normalised_income", "reward", "manual", "metrics"}
    assert report["f"] == pytest.approx(report["M_r"] + 0.1 * report["T_r"] + report["S_r"])
    assert report["normalised_income"] == pytest.approx(report["f"] / report["manual"]["f"])


def test_cli_evaluate_names_an_unknown_scenario_without_a_traceback():
    done = subprocess.run([sys.executable, "-m", "bt_synth.cli", "evaluate", str(paths.TREES_DIR / "z_search.xml"),
                           "--scenario", "nowhere"], capture_output=True, text=True)
    assert done.returncode == 1
    assert "no scenario named 'nowhere'" in done.stderr and "Traceback" not in done.stderr


def test_cli_evaluate_with_an_unsafe_manual_tree_reports_no_income_without_a_traceback(tmp_path):
    unsafe = tmp_path / "unguarded_goto.xml"
    unsafe.write_text('<root BTCPP_format="4"><BehaviorTree ID="MainTree"><GoTo x="600.0" y="300.0"/>'
                      '</BehaviorTree></root>')
    text = (paths.SCENARIOS_DIR / "tracking.yaml").read_text()
    assert "manual_tree: tracking_manual.xml" in text
    scenario = tmp_path / "tracking_unsafe_manual.yaml"
    scenario.write_text(text.replace("manual_tree: tracking_manual.xml", f"manual_tree: {unsafe}"))
    done = subprocess.run([sys.executable, "-m", "bt_synth.cli", "evaluate", str(paths.TREES_DIR / "z_search.xml"),
                           "--scenario", str(scenario), "--runs", "1", "--seed", "1"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert "no normalised income: the manual tree has f = -inf" in done.stdout
    as_json = subprocess.run([sys.executable, "-m", "bt_synth.cli", "evaluate", str(paths.TREES_DIR / "z_search.xml"),
                              "--scenario", str(scenario), "--runs", "1", "--seed", "1", "--json"],
                             capture_output=True, text=True)
    assert as_json.returncode == 0, as_json.stderr
    assert json.loads(as_json.stdout)["normalised_income"] is None


# --------------------------------------------------------------------------- safety margin


def test_a_near_miss_counts_as_unsafe_only_with_a_safety_margin():
    m = metrics(clearance=[12.0, 3.0, 40.0], collisions=[0.0, 0.0, 1.0], out_of_bounds=[0.0, 0.0, 0.0])
    assert m.unsafe_runs().tolist() == [False, False, True]               # the paper's S_r: touches only
    assert m.unsafe_runs(5.0).tolist() == [False, True, True]             # 3 m from an edge: a near miss


def test_the_rollout_clearance_is_the_nearest_approach_of_a_live_vehicle_to_an_edge_or_an_obstacle(scenarios):
    from bt_synth.rollout import Rollout, load_team_trees

    scenario = scenarios["coop_search"]
    evaluator = FitnessEvaluator(scenario, runs=2, seed=3, time_budget=30.0)
    tree = read_tree_file(scenario.mission.manual_tree, evaluator.library.catalogue)
    seen = []
    rollout = Rollout(scenario, load_team_trees(scenario, tree, evaluator.library.catalogue),
                      evaluator.library.catalogue, runs=2, seed=3, time_budget=30.0, record=True,
                      on_tick=lambda k, now, snap, teams: seen.append((snap.x.copy(), snap.y.copy())))
    result = rollout.run()
    own = [v.index for v in scenario.team_vehicles("red")]
    x = np.array([p[0] for p in seen])[:, :, own]
    y = np.array([p[1] for p in seen])[:, :, own]
    a = scenario.area
    edge = np.minimum(np.minimum(x - a.x_min, a.x_max - x), np.minimum(y - a.y_min, a.y_max - y)).min(axis=(0, 2))
    o = np.asarray(result.batch.obstacles)
    gap = (np.hypot(x[..., None] - o[None, :, None, :, 0], y[..., None] - o[None, :, None, :, 1])
           - o[None, :, None, :, 2]).min(axis=(0, 2, 3))
    assert result.metrics.clearance == pytest.approx(np.minimum(edge, gap))
    assert (result.metrics.clearance > 0).all()


def test_a_mission_safety_margin_makes_the_fitness_count_near_misses(scenarios, tmp_path):
    source = (paths.SCENARIOS_DIR / "coop_search.yaml").read_text()
    assert "safety_margin: 5.0" in source
    wide = tmp_path / "wide_margin.yaml"
    wide.write_text(source.replace("safety_margin: 5.0", "safety_margin: 500.0")
                    .replace("manual_tree: coop_search_manual.xml",
                             f"manual_tree: {paths.TREES_DIR / 'coop_search_manual.xml'}")
                    .replace("opponent_trees: {blue: moored_threat.xml}",
                             f"opponent_trees: {{blue: {paths.TREES_DIR / 'moored_threat.xml'}}}"))
    loaded = load_scenario(wide)
    assert loaded.mission.safety_margin == 500.0
    fitness = FitnessEvaluator(loaded, runs=1, seed=0, time_budget=20.0).manual()
    assert fitness.unsafe_runs == 1 and fitness.f == -math.inf          # every vehicle is nearer than 500 m to an edge
    plain = FitnessEvaluator(scenarios["coop_search"], runs=1, seed=0, time_budget=20.0).manual()
    assert plain.safe
