"""The shipped reference tree (paper Fig. 8, right) against the default library.

It must parse and validate, load in real BehaviorTree.CPP v4, pick the
intended action in each situation, be statically safe, and reproduce the
structure of paper Eq. 12 on its pursue path:
τ_m = T1 + 2·T2 + T3 + 10·t_c + t2.
"""

from __future__ import annotations

import json

import behaviortreepy
import pytest

from bt_synth import cli, paths
from bt_synth.analysis import analyze, time_benefit
from bt_synth.groot import read_tree_file, write_tree
from bt_synth.library import load_library
from bt_synth.nodes import NodeCatalogue, NodeSpec
from bt_synth.tree import BehaviorTree, Node

EQ_12 = "T[JudgeTargetType] + 2*T[CapacityLeft] + T[InPursueRange] + 10*t_c + t[Pursue]"


@pytest.fixture(scope="module")
def library():
    return load_library(paths.DEFAULT_LIBRARY)


@pytest.fixture(scope="module")
def tree(library):
    return read_tree_file(paths.REFERENCE_TREE, library.catalogue)


@pytest.fixture(scope="module")
def result(tree, library):
    return analyze(tree, library, source=str(paths.REFERENCE_TREE))


def test_reference_tree_parses_against_the_library_and_its_model_matches_the_library(tree, library):
    assert tree.main == "MainTree"
    assert [tree_id for tree_id, _ in tree.trees] == ["MainTree", "ThreatEstimation", "PursueTarget",
                                                      "ManeuverEvasion", "TargetSearch"]
    # The file's own TreeNodesModel describes exactly the library's leaves.
    assert read_tree_file(paths.REFERENCE_TREE, None) == tree
    from bt_synth.groot import read_document_file
    model = read_document_file(paths.REFERENCE_TREE).catalogue_from_model()
    assert {s.id: s for s in model.custom} == {s.id: s for s in library.catalogue.custom}


def test_library_names_the_reference_tree(library):
    assert library.reference_trees["adversarial"] == paths.REFERENCE_TREE.resolve()


def test_pursue_path_reproduces_eq_12_from_discovering_the_target(result, library):
    pursue = result.action("Pursue")
    (start, limit), _ = pursue.tau_from
    assert start.subtree == "ThreatEstimation"
    assert limit.expression == EQ_12
    assert dict(limit.conditions) == {"JudgeTargetType": 1, "CapacityLeft": 2, "InPursueRange": 1}
    assert limit.control_ticks == 10
    T = library.time_of
    assert limit.value == pytest.approx(T("InPursueRange") + 2 * T("CapacityLeft") + T("JudgeTargetType")
                                        + 10 * library.t_c + T("Pursue"))


def test_pursue_tau_from_the_root_adds_the_guard_and_the_detection(result):
    assert result.action("Pursue").tau.expression == (
        "T[ObstacleAhead] + T[InSafeDomain] + T[EnergyLow] + T[TargetDetected] + T[JudgeTargetType]"
        " + 2*T[CapacityLeft] + T[InPursueRange] + 16*t_c + t[Pursue]")


def test_the_capacity_is_checked_twice_on_the_pursue_path(result):
    pursue = result.action("Pursue")
    ((check, count),) = pursue.redundant_checks
    assert (check.condition, count) == ("CapacityLeft", 2)
    assert len(pursue.condition_checks) == 8


def test_reference_tree_is_safe_with_reactive_guards(result):
    assert result.safe
    for report in result.actions:
        if report.needs_safety:
            assert report.guards and all(g.rechecked for g in report.guards), report.path_text
    (pursue_guard,) = result.action("Pursue").guards
    assert (pursue_guard.condition, pursue_guard.at) == ("InSafeDomain", "OperateInSafeDomain")
    returns = [a for a in result.actions if a.action == "ReturnHome"]
    assert [(g.condition, g.safe_when) for a in returns for g in a.guards] == [
        ("InSafeDomain", "success"), ("ObstacleAhead", "failure")]


def test_reference_tree_counts_and_time_benefit(result):
    data = result.to_dict()
    assert data["node_counts"]["total"] == 52
    assert data["node_counts"]["by_category"] == {"control": 19, "decorator": 4, "subtree": 5,
                                                  "condition": 13, "action": 11}
    assert 0 < time_benefit(result) < 1
    assert data["time_benefit"] == pytest.approx(time_benefit(result))


# --------------------------------------------------------------------------- real BehaviorTree.CPP


def _port_free(tree: BehaviorTree) -> BehaviorTree:
    """The same structure with the custom leaves' ports dropped (BT.CPP's simple nodes declare none)."""
    builtin_ports = {"Timeout", "Repeat", "RetryUntilSuccessful", "Parallel", "SubTree"}

    def strip(node: Node) -> Node:
        ports = node.port_map if node.id in builtin_ports else {}
        return Node.make(node.id, *(strip(c) for c in node.children), name=node.name,
                         subtree=node.subtree, ports=ports)
    return BehaviorTree(main=tree.main, trees=tuple((tid, strip(root)) for tid, root in tree.trees))


SITUATIONS = {
    "obstacle ahead": ({"ObstacleAhead"}, "AvoidObstacle"),
    "low energy": ({"InSafeDomain", "EnergyLow"}, "ReturnHome"),
    "armed, enemy in pursue range": ({"InSafeDomain", "TargetDetected", "JudgeTargetType", "CapacityLeft",
                                      "InPursueRange"}, "Pursue"),
    "enemy, no capacity": ({"InSafeDomain", "TargetDetected", "JudgeTargetType", "IsEnemy"}, "EvadeThreat"),
    "obstacle contact": ({"InSafeDomain", "TargetDetected", "IsObstacle"}, "EvadeThreat"),
    "nothing detected": ({"InSafeDomain"}, "Search"),
    "outside the domain": (set(), "ReturnHome"),
}


@pytest.mark.parametrize("situation", list(SITUATIONS))
def test_reference_tree_in_behaviortree_cpp_picks_the_intended_action(tree, library, situation):
    true_conditions, expected = SITUATIONS[situation]
    ticked: list[str] = []
    factory = behaviortreepy.BehaviorTreeFactory()
    for spec in library.conditions:
        status = (behaviortreepy.NodeStatus.SUCCESS if spec.id in true_conditions
                  else behaviortreepy.NodeStatus.FAILURE)
        factory.register_simple_condition(spec.id, lambda *_, s=status: s)
    for spec in library.actions:
        factory.register_simple_action(
            spec.id, lambda *_, i=spec.id: (ticked.append(i), behaviortreepy.NodeStatus.SUCCESS)[1])
    port_free = NodeCatalogue([NodeSpec(id=s.id, category=s.category) for s in library.catalogue.custom])
    factory.register_behavior_tree_from_text(write_tree(_port_free(tree), port_free))
    bt = factory.create_tree("MainTree")
    assert bt.tick_once() == behaviortreepy.NodeStatus.SUCCESS
    assert ticked[0] == expected


# --------------------------------------------------------------------------- bt-synth analyze


def test_cli_analyze_prints_the_table_and_eq_12(capsys):
    assert cli.main(["analyze", str(paths.REFERENCE_TREE), "--library", str(paths.DEFAULT_LIBRARY)]) == 0
    out = capsys.readouterr().out
    assert "Safety (Def. 4): SAFE" in out
    assert f"tau from SubTree ThreatEstimation: {EQ_12} = 16.750 s" in out
    assert "redundant: CapacityLeft(min_strikes=1) judged 2 times" in out


def test_cli_analyze_json(capsys):
    assert cli.main(["analyze", str(paths.REFERENCE_TREE), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    pursue = next(a for a in data["actions"] if a["action"] == "Pursue")
    assert pursue["tau_from"][0]["tau"]["expression"] == EQ_12
    assert pursue["guarded"] and data["safety"]["safe"]


def test_cli_analyze_reports_a_bad_library_with_file_and_line(capsys, tmp_path):
    bad = paths.DEFAULT_LIBRARY.read_text().replace("judgment_time: 0.4", "judgment_time: -0.4")
    lib = tmp_path / "lib.yaml"
    lib.write_text(bad.replace("../trees/reference_fig8.xml", str(paths.REFERENCE_TREE)))
    assert cli.main(["analyze", str(paths.REFERENCE_TREE), "--library", str(lib)]) == 1
    captured = capsys.readouterr()
    assert captured.err.strip() == f"{lib}:28: conditions.TargetDetected.judgment_time: must be >= 0 (got -0.4)"
    assert "Traceback" not in captured.err
