"""Roles: one tree per role of the designed team, evaluated jointly in the same rollouts.

`mission.roles` splits the team (hunting_roles: patrol red_0, red_1; trap
red_2). A rollout with `role=R` ticks the trees under test on R's vehicles
and the other roles' trees on theirs; fitness is the team's. These tests
pin that the split is exact (every role on one tree is the team tree, bit
for bit), that a role's tree drives only its vehicles, that population
batches stay bit-identical in role mode, and that the file is validated
with lines.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.fitness import FitnessEvaluator
from bt_synth.groot import read_tree_file, read_tree_text
from bt_synth.library import load_library
from bt_synth.rollout import Rollout, load_team_trees
from bt_synth.scenario import load_scenario

CATALOGUE = load_library(paths.DEFAULT_LIBRARY).catalogue
ROLES = paths.SCENARIOS_DIR / "hunting_roles.yaml"
HORIZON = 40.0


def tree(body: str):
    return read_tree_text(f'<root BTCPP_format="4"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>',
                          CATALOGUE)


def test_the_shipped_roles_scenario_declares_patrol_and_trap_with_their_trees():
    mission = load_scenario(ROLES).require_mission()
    assert {r: role.vehicles for r, role in mission.roles.items()} == {"patrol": ("red_0", "red_1"),
                                                                       "trap": ("red_2",)}
    assert mission.roles["trap"].manual_tree.name == "hunting_trap.xml"
    assert load_scenario(paths.SCENARIOS_DIR / "hunting.yaml").require_mission().roles == {}


def test_every_role_on_the_same_tree_scores_what_the_team_tree_scores_bit_for_bit():
    scenario = load_scenario(ROLES)
    manual = read_tree_file(scenario.require_mission().manual_tree, CATALOGUE)
    team = FitnessEvaluator(scenario, runs=2, seed=3, time_budget=HORIZON).evaluate(manual)
    joint = FitnessEvaluator(scenario, runs=2, seed=3, time_budget=HORIZON, role="trap",
                             role_trees={"patrol": manual}).evaluate(manual)
    assert (joint.M_r, joint.T_r, joint.f, joint.metrics) == (team.M_r, team.T_r, team.f, team.metrics)


def test_a_roles_tree_drives_only_that_roles_vehicles():
    scenario = load_scenario(ROLES)
    mission = scenario.require_mission()
    patrol = read_tree_file(mission.roles["patrol"].manual_tree, CATALOGUE)
    hold = tree("<Hold/>")
    trees = load_team_trees(scenario, hold, CATALOGUE)
    seen = []
    Rollout(scenario, trees, CATALOGUE, runs=1, seed=0, time_budget=HORIZON, role="trap",
            role_trees={"patrol": patrol}, on_tick=lambda k, now, snap, groups: seen.append(
                (snap.x.copy(), snap.y.copy()))).run()
    (x0, y0), (x1, y1) = seen[-11], seen[-1]       # the last 10 s (the start's coasting is over)
    moved = np.hypot(x1 - x0, y1 - y0)[0]
    names = [v.name for v in scenario.vehicles]
    assert moved[names.index("red_2")] < 0.5            # the trap holds
    assert min(moved[names.index("red_0")], moved[names.index("red_1")]) > 10.0   # the patrol searches


def test_role_batches_equal_one_by_one_and_the_yardstick_is_every_roles_manual_tree():
    scenario = load_scenario(ROLES)
    mission = scenario.require_mission()
    patrol = read_tree_file(mission.roles["patrol"].manual_tree, CATALOGUE)
    trap = read_tree_file(mission.roles["trap"].manual_tree, CATALOGUE)
    candidates = [trap, tree("<Hold/>"), patrol, tree('<GoTo x="400.0" y="400.0"/>'), trap]

    def evaluator():
        return FitnessEvaluator(scenario, runs=2, seed=1, time_budget=HORIZON, role="trap",
                                role_trees={"patrol": patrol})
    alone, together = evaluator(), evaluator()
    expected = [alone.evaluate(t) for t in candidates]
    got = together.evaluate_many(candidates)
    assert [(f.f, f.M_r, f.T_r, f.metrics) for f in got] == [(f.f, f.M_r, f.T_r, f.metrics) for f in expected]
    assert together.stats() == alone.stats()
    assert not got[3].statically_safe and got[3].unguarded == ("trap:GoTo",)
    manual = together.manual()
    assert (manual.f, manual.metrics) == (got[0].f, got[0].metrics)
    other = FitnessEvaluator(scenario, runs=2, seed=1, time_budget=HORIZON, role="patrol",
                             role_trees={"trap": tree("<Hold/>")})
    assert other.manual().f == manual.f


def test_a_role_evaluator_needs_a_tree_for_every_other_role():
    scenario = load_scenario(ROLES)
    with pytest.raises(ValueError, match="every role but 'trap'"):
        FitnessEvaluator(scenario, runs=1, role="trap")
    with pytest.raises(ValueError, match="not a role"):
        FitnessEvaluator(scenario, runs=1, role="guard", role_trees={"patrol": tree("<Hold/>")})


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = ROLES.read_text()
    assert old in text, old
    text = text.replace(old, new)
    for name in ("hunting_manual.xml", "evader.xml", "hunting_patrol.xml", "hunting_trap.xml"):
        text = text.replace(f" {name}", f" {paths.TREES_DIR / name}")
    target = tmp_path / "roles.yaml"
    target.write_text(text)
    return target


@pytest.mark.parametrize("old,new,message", [
    ("trap: {vehicles: [red_2]", "trap: {vehicles: [red_2, red_1]", "'red_1' is already in role 'patrol'"),
    ("trap: {vehicles: [red_2]", "trap: {vehicles: [blue_0]", "'blue_0' is not a vehicle of the designed team"),
    ("    trap: {vehicles: [red_2], manual_tree: hunting_trap.xml}\n", "",
     "every vehicle of the designed team needs a role; without one: red_2"),
    ("trap: {vehicles: [red_2], manual_tree: hunting_trap.xml}", "trap: {vehicles: [red_2]}",
     "mission.roles.trap.manual_tree: missing"),
])
def test_bad_roles_are_refused_with_file_line_and_field(tmp_path, old, new, message):
    path = _variant(tmp_path, old, new)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    text = str(err.value)
    assert message in text and "roles.yaml:" in text


SYNTH = ["synth", "--scenario", "hunting_roles", "--runs", "1", "--horizon", "20", "--budget", "5",
         "--algorithm", "random", "--seed", "2"]


def test_synth_on_a_scenario_with_roles_writes_one_tree_per_role_and_says_which(capsys, tmp_path):
    from bt_synth.cli import main

    status = main([*SYNTH, "-o", str(tmp_path / "out.xml"), "--out", str(tmp_path / "dir"), "--json"])
    out, err = capsys.readouterr()
    assert (status, err) == (0, "")
    report = json.loads(out)
    assert report["roles"] == {"patrol": {"vehicles": ["red_0", "red_1"], "tree": str(tmp_path / "out.patrol.xml")},
                               "trap": {"vehicles": ["red_2"], "tree": str(tmp_path / "out.trap.xml")}}
    assert [(s["role"], s["budget"], s["evaluations"]) for s in report["stages"]] == [("patrol", 3, 3),
                                                                                      ("trap", 2, 2)]
    for role in ("patrol", "trap"):
        text = (tmp_path / f"out.{role}.xml").read_text()
        assert f"provenance: role={role} " in text and text == (tmp_path / "dir" / role / "tree.xml").read_text()
        read_tree_file(tmp_path / f"out.{role}.xml", CATALOGUE)
    assert json.loads((tmp_path / "dir" / "roles.json").read_text()) == report
    # the last stage's f is the final pair of trees' f, jointly evaluated
    patrol = read_tree_file(tmp_path / "out.patrol.xml", CATALOGUE)
    trap = read_tree_file(tmp_path / "out.trap.xml", CATALOGUE)
    joint = FitnessEvaluator(load_scenario(ROLES), runs=1, seed=2, time_budget=20.0, role="trap",
                             role_trees={"patrol": patrol}).evaluate(trap)
    assert report["f"] == pytest.approx(joint.f)


def test_synth_of_one_role_keeps_the_others_and_an_unknown_role_is_refused(tmp_path):
    from bt_synth.search.synth import synth_scenario

    hold = tree("<Hold/>")
    report = synth_scenario("hunting_roles", output=tmp_path / "t.xml", algorithm="random", budget=2, seed=0,
                            runs=1, horizon=30.0, role="trap", role_trees={"patrol": hold})
    assert list(report.outputs) == ["trap"] and not (tmp_path / "t.patrol.xml").exists()
    assert report.stages[0].result.evaluations == 2
    with pytest.raises(InputError, match="not a role of scenario 'hunting_roles'"):
        synth_scenario("hunting_roles", output=tmp_path / "t.xml", budget=2, role="guard")
    with pytest.raises(InputError, match="declares no roles"):
        synth_scenario("hunting", output=tmp_path / "t.xml", budget=2, role="trap")
    with pytest.raises(InputError, match="cannot be split between 2 roles"):
        synth_scenario("hunting_roles", output=tmp_path / "t.xml", budget=1, runs=1, horizon=30.0)


def test_an_interrupt_in_a_later_role_keeps_the_earlier_roles_and_the_best_tree_so_far(tmp_path):
    from bt_synth.search.synth import SynthInterrupted, synth_scenario

    seen = []

    def interrupt_in_the_trap_stage(point):
        seen.append(point.evaluations)
        if point.evaluations == 4:          # patrol has its 2, trap its 2: the last charge
            raise KeyboardInterrupt

    with pytest.raises(SynthInterrupted) as stop:
        synth_scenario("hunting_roles", output=tmp_path / "t.xml", out_dir=tmp_path / "dir", algorithm="random",
                       budget=4, seed=0, runs=1, horizon=20.0, on_record=interrupt_in_the_trap_stage)
    report = stop.value.report
    assert seen == [1, 2, 3, 4]
    assert [(s.role, s.result.evaluations, s.result.stop) for s in report.stages] == [
        ("patrol", 2, "budget"), ("trap", 2, "interrupted")]
    assert set(report.outputs) == {"patrol", "trap"}
    assert "stop=interrupted" in (tmp_path / "t.trap.xml").read_text()
    assert json.loads((tmp_path / "dir" / "roles.json").read_text())["stages"][1]["role"] == "trap"


def test_a_goal_on_a_scenario_with_roles_gives_each_roles_tree_with_its_vehicles(tmp_path):
    from bt_synth.synth_job import RequestError, SynthRequest, prepare

    def request(**fields):
        return SynthRequest(**{"scenario": "hunting_roles", "algorithm": "random", "budget": 2, "seed": 1,
                               "runs": 1, **fields})
    with pytest.raises(RequestError, match="^role: no role 'guard' in scenario hunting_roles"):
        prepare(request(role="guard"), output_dir=tmp_path)
    with pytest.raises(RequestError, match="^budget: 1 evaluations cannot be split between the 2 roles"):
        prepare(request(budget=1), output_dir=tmp_path)
    hold = ('<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Hold/>'
            '</BehaviorTree></root>')
    job = prepare(request(role="trap"), output_dir=tmp_path, horizon=20.0)
    assert job.vehicles == ("red_2",) and job.out_dir.name == "hunting_roles_red_trap_seed1"
    result = job.run(current_xml={"patrol": hold})
    assert [(role, vehicles) for role, _, vehicles in result.roles] == [("trap", ("red_2",))]
    assert result.xml == result.roles[0][1] and "role=trap" in result.xml
    summary = json.loads(Path(result.report_path).read_text())
    assert list(summary["roles"]) == ["trap"] and summary["f"] == pytest.approx(result.f)
    whole = prepare(request(budget=2), output_dir=tmp_path, horizon=20.0).run()
    assert [(role, vehicles) for role, _, vehicles in whole.roles] == [("patrol", ("red_0", "red_1")),
                                                                       ("trap", ("red_2",))]
    assert whole.vehicles == ("red_0", "red_1", "red_2") and whole.evaluations == 2


def test_the_mission_left_after_a_loss_drops_the_roles_and_loads(tmp_path):
    from bt_synth.reconstruction import Pose, derived_scenario

    scenario = load_scenario(ROLES)
    survivors = {"red_0": Pose(100.0, 100.0, 0.5, 1.0), "red_2": Pose(400.0, 600.0, -1.0, 1.0)}
    text, renamed, _ = derived_scenario(scenario, "red", survivors, elapsed=50.0)
    assert renamed == {"red_0": "red_0", "red_2": "red_1"}
    path = tmp_path / "left.yaml"
    path.write_text(text)
    assert load_scenario(path).require_mission().roles == {}
