"""bt_synth.synth_job: what the synthesis node does with a goal, without ROS."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from bt_synth.groot import read_provenance, read_tree_text
from bt_synth.library import load_library
from bt_synth.paths import DEFAULT_LIBRARY
from bt_synth.search import RecordPoint
from bt_synth.search.synth import synth_scenario
from bt_synth.synth_job import RequestError, SynthRequest, prepare, progress_of

QUICK = dict(scenario="coop_search", budget=3, runs=1, seed=2)


@pytest.mark.parametrize("fields, field", [
    (dict(scenario=""), "scenario"),
    (dict(scenario="no_such_scenario"), "scenario"),
    (dict(budget=0), "budget"),
    (dict(runs=-1), "runs"),
    (dict(seed=-3), "seed"),
    (dict(algorithm="annealing"), "algorithm"),
    (dict(library="/nonexistent/lib.yaml"), "library"),
    (dict(team="blue"), "team"),
    (dict(team="green"), "team"),
    (dict(role="trap"), "role"),
    (dict(start="/nonexistent/start.xml"), "start"),
    (dict(scenario="hunting_roles", start="manual"), "start"),
])
def test_a_bad_request_names_its_field_in_one_line(tmp_path, fields, field):
    with pytest.raises(RequestError) as caught:
        prepare(SynthRequest(**{**QUICK, **fields}), output_dir=tmp_path)
    assert caught.value.field == field
    assert str(caught.value).startswith(field + ": ")
    assert "\n" not in str(caught.value)


def test_a_bad_library_file_is_reported_with_its_location(tmp_path):
    bad = tmp_path / "lib.yaml"
    bad.write_text("conditions: [\n")
    with pytest.raises(RequestError) as caught:
        prepare(SynthRequest(**QUICK, library=str(bad)), output_dir=tmp_path)
    assert caught.value.field == "library" and str(bad) in str(caught.value)


def test_empty_fields_mean_the_scenarios_values(tmp_path):
    job = prepare(SynthRequest(**QUICK), output_dir=tmp_path)
    assert job.team == "red" and job.algorithm == "mcts-qpso" and job.library_path is None
    assert job.vehicles == tuple(f"red_{k}" for k in range(6))
    assert job.out_dir == tmp_path / "coop_search_red_seed2"


def test_a_job_writes_the_same_tree_as_the_cli_call_and_reports_progress(tmp_path):
    job = prepare(SynthRequest(**QUICK), output_dir=tmp_path, horizon=20.0)
    seen = []
    result = job.run(on_progress=seen.append)
    assert [p.evaluations for p in seen] == [1, 2, 3]
    assert seen[-1].eta == 0.0 and all(p.eta >= 0.0 for p in seen)
    assert result.f == seen[-1].best_f and not result.preempted and result.stop == "budget"
    assert Path(result.report_path).is_file() and Path(result.tree_path).read_text() == result.xml
    read_tree_text(result.xml, load_library(DEFAULT_LIBRARY).catalogue)
    cli = synth_scenario("coop_search", output=tmp_path / "cli.xml", budget=3, runs=1, seed=2, horizon=20.0)
    assert (tmp_path / "cli.xml").read_text() == result.xml
    assert math.isclose(cli.result.evaluation.f, result.f)


def test_should_stop_interrupts_with_the_best_tree_so_far(tmp_path):
    job = prepare(SynthRequest(**{**QUICK, "budget": 1000}), output_dir=tmp_path, horizon=20.0)
    calls = []
    result = job.run(should_stop=lambda: calls.append(1) or len(calls) >= 2)
    assert result.preempted and result.stop == "interrupted" and result.evaluations == 2
    assert read_provenance(result.xml)["stop"] == "interrupted"


def test_a_manual_start_is_evaluated_first_and_gives_the_cli_calls_tree(tmp_path):
    job = prepare(SynthRequest(**QUICK, start="manual"), output_dir=tmp_path, horizon=20.0)
    assert job.start == "manual"
    seen = []
    result = job.run(on_progress=seen.append)
    manual = synth_scenario("coop_search", output=tmp_path / "manual.xml", budget=1, runs=1, seed=2, horizon=20.0,
                            start=["manual"])
    assert math.isclose(seen[0].best_f, manual.result.evaluation.f)       # the first evaluation is the start tree
    assert result.f >= manual.result.evaluation.f
    cli = synth_scenario("coop_search", output=tmp_path / "cli.xml", budget=3, runs=1, seed=2, horizon=20.0,
                         start=["manual"])
    assert (tmp_path / "cli.xml").read_text() == result.xml and math.isclose(cli.result.evaluation.f, result.f)


def test_progress_eta_is_the_mean_rate_times_the_evaluations_left():
    p = progress_of(RecordPoint(evaluations=4, best_f=1.2, best_income=None, f=1.0, elapsed=2.0), budget=10)
    assert p.eta == pytest.approx(3.0) and math.isnan(p.best_income) and p.best_f == 1.2
