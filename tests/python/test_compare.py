"""`bt-synth compare`: campaigns on Dask that write their tables and plot, resume, repeat, and refuse mixing."""

from __future__ import annotations

import csv
import json
import os
import select
import signal
import subprocess
import sys
import time

import pytest
from foreground import start_in_foreground

from bt_synth.cli import main
from bt_synth.compare import CSV_COLUMNS, make_settings, run_campaign
from bt_synth.errors import InputError

PROBLEM = "decision:1"
ALGORITHMS = ["mcts-qpso", "random"]
TIMING_COLUMNS = {"wall_s", "fitness_s"}


def campaign(out, seeds, *, algorithms=ALGORITHMS, budget=40, jobs=2):
    settings = make_settings(problem=PROBLEM, budget=budget)
    return run_campaign(settings, algorithms=algorithms, seeds=seeds, out=out, jobs=jobs)


def rows(directory):
    with open(directory / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def untimed(table):
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in table]


@pytest.fixture(scope="module")
def resumed(tmp_path_factory):
    """A campaign run first on seed 0 only, then resumed on seeds 0 and 1; and the same campaign from scratch."""
    base = tmp_path_factory.mktemp("compare")
    first = campaign(base / "resumed", [0])
    stamps = {p.name: p.stat().st_mtime_ns for p in (base / "resumed" / "runs").iterdir()}
    second = campaign(base / "resumed", [0, 1])
    fresh = campaign(base / "fresh", [0, 1], jobs=1)
    return base, first, stamps, second, fresh


def test_a_campaign_writes_one_csv_row_per_run_the_markdown_tables_and_the_plot(resumed):
    base, _, _, second, _ = resumed
    out = base / "resumed"
    table = rows(out)
    assert tuple(table[0].keys()) == CSV_COLUMNS
    assert [(r["algorithm"], r["seed"]) for r in table] == [(a, s) for a in ALGORITHMS for s in ("0", "1")]
    for row in table:
        assert int(row["evaluations"]) <= 40 and 0.0 <= float(row["final_income"]) <= 1.0
        assert int(row["nodes"]) >= 1 and float(row["checks_mean"]) >= 0 and row["unseen_f"] == ""
    text = (out / "results.md").read_text()
    for heading in ("## Final normalised income (f / optimum)", "## Evaluations to reach 0.95 and 1.0 of the optimum",
                    "## Cost", "## Tree size and condition checks per action path (paper Fig. 12)",
                    "## Time limit τ per action (paper Eq. 12-13) and T_r", "## Safety of the best trees"):
        assert heading in text
    assert "| *optimum* | " in text and "| mcts-qpso | 2 | " in text
    png = (out / "convergence.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert second.complete and not second.failed
    for a in ALGORITHMS:
        for s in (0, 1):
            record = json.loads((out / "runs" / f"{a}-{s}.json").read_text())
            assert record["tree_xml"] == (out / "runs" / f"{a}-{s}.xml").read_text()
            assert "<!-- bt-synth provenance: algorithm=" in record["tree_xml"]


def test_a_resumed_campaign_reuses_finished_runs_and_gives_the_same_results_as_one_from_scratch(resumed):
    base, first, stamps, second, fresh = resumed
    assert (first.reused, first.ran) == (0, 2) and (second.reused, second.ran) == (2, 2)
    after = {p.name: p.stat().st_mtime_ns for p in (base / "resumed" / "runs").iterdir()}
    assert all(after[name] == stamp for name, stamp in stamps.items())          # not rewritten
    assert untimed(rows(base / "resumed")) == untimed(rows(base / "fresh"))     # same seeds, same numbers


def test_the_same_seed_gives_the_same_run_records_and_trees(resumed):
    base = resumed[0]
    for a in ALGORITHMS:
        one = json.loads((base / "resumed" / "runs" / f"{a}-1.json").read_text())
        two = json.loads((base / "fresh" / "runs" / f"{a}-1.json").read_text())
        assert one["tree_xml"] == two["tree_xml"] and one["figures"] == two["figures"]
        trace = [(p["evaluations"], p["best_f"], p["f"]) for p in one["search"]["convergence"]]
        assert trace == [(p["evaluations"], p["best_f"], p["f"]) for p in two["search"]["convergence"]]


def test_a_campaign_whose_runs_are_all_stored_starts_no_cluster(resumed, monkeypatch):
    base = resumed[0]
    import bt_synth.compare as compare

    def no_cluster(**_):
        raise AssertionError("a cluster was started although every run is stored")

    monkeypatch.setattr(compare, "dask_client", no_cluster)
    report = campaign(base / "resumed", [1])
    assert (report.reused, report.ran) == (2, 0) and report.complete


def test_runs_made_with_other_settings_are_refused_naming_the_file_and_the_field(resumed):
    base = resumed[0]
    with pytest.raises(InputError, match=r"budget: 40 there, 50 now.*refused rather than mixed in"):
        campaign(base / "resumed", [0], budget=50)
    out = base / "tampered"
    (out / "runs").mkdir(parents=True)
    settings = make_settings(problem=PROBLEM, budget=40)
    stored = json.loads((base / "resumed" / "runs" / "random-0.json").read_text())
    stored["settings"]["version"] = "0.0.1"
    (out / "runs" / "random-0.json").write_text(json.dumps(stored))
    with pytest.raises(InputError) as info:
        run_campaign(settings, algorithms=["random"], seeds=[0], out=out, jobs=1)
    assert str(info.value).startswith(str(out / "runs" / "random-0.json") + ": was made with other settings "
                                      "(version: 0.0.1 there")
    (out / "runs" / "random-0.json").write_text("{ truncated")
    with pytest.raises(InputError, match="cannot read a stored run"):
        run_campaign(settings, algorithms=["random"], seeds=[0], out=out, jobs=1)


@pytest.mark.parametrize("args, message", [
    (["--problem", "decision:x"], "unknown problem 'decision:x'"),
    (["--problem", PROBLEM, "--algorithms", "mcts,nope"], "--algorithms: unknown algorithm nope"),
    (["--problem", PROBLEM, "--runs", "4"], "--runs, --horizon and --start belong to scenarios"),
    (["--problem", PROBLEM, "--start", "manual"], "--runs, --horizon and --start belong to scenarios"),
    (["--scenario", "nowhere"], "no scenario named 'nowhere'"),
], ids=["bad problem", "bad algorithm", "runs on a problem", "start on a problem", "bad scenario"])
def test_bad_campaign_input_is_one_clear_line(capsys, tmp_path, args, message):
    status = main(["compare", *args, "--budget", "5", "--out", str(tmp_path / "c")])
    out, err = capsys.readouterr()
    assert status == 1 and out == ""
    (line,) = err.strip().splitlines()
    assert message in line
    assert not (tmp_path / "c").exists()


def test_a_scenario_campaign_rescores_each_best_tree_on_unseen_runs_against_the_manual_tree(tmp_path):
    settings = make_settings(scenario="coop_search", budget=3, runs=1, horizon=40.0, unseen_runs=2)
    report = run_campaign(settings, algorithms=["random"], seeds=[0], out=tmp_path / "s", jobs=1)
    (row,) = rows(tmp_path / "s")
    assert row["unseen_runs"] == "2" and row["unseen_unsafe_runs"] == "0"
    assert float(row["final_income"]) == pytest.approx(float(row["unseen_f"]) / float(row["unseen_manual_f"]))
    text = (tmp_path / "s" / "results.md").read_text()
    assert "final income on 2 unseen runs (seed 1000) against the manual tree" in text
    assert "| *manual tree* | " in text and "Every best tree safe in every unseen run: yes." in text
    assert report.records[0]["unseen"]["seed"] == 1000
    with pytest.raises(InputError, match="seed 1000 is the unseen runs' seed"):
        run_campaign(settings, algorithms=["random"], seeds=[1000], out=tmp_path / "s", jobs=1)


def test_ctrl_c_on_a_campaign_exits_130_keeps_its_finished_runs_and_resumes(tmp_path):
    """Ctrl-C as a terminal sends it: to the whole process group, the Dask workers included."""
    out = tmp_path / "c"
    args = ["compare", "--problem", PROBLEM, "--algorithms", "random", "--seeds", "3", "--budget", "800",
            "--out", str(out), "--jobs", "1"]
    process = start_in_foreground([sys.executable, "-m", "bt_synth.cli", *args, "--progress"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    seen = b""
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and b"1/3 runs" not in seen:
            ready, _, _ = select.select([process.stderr], [], [], 0.5)
            if ready:
                chunk = os.read(process.stderr.fileno(), 65536)
                if not chunk:
                    break
                seen += chunk
        assert b"1/3 runs" in seen, seen[-1000:]
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    err = (seen + err).decode()
    assert process.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "Error" not in err and "run the same command again to resume" in err
    stored = sorted(p.name for p in (out / "runs").glob("*.json"))
    assert "random-0.json" in stored and len(stored) < 3
    assert not list((out / "runs").glob(".*.tmp"))                 # no half-written run
    settings = make_settings(problem=PROBLEM, budget=800)
    report = run_campaign(settings, algorithms=["random"], seeds=[0], out=out, jobs=1)
    assert (report.reused, report.ran) == (1, 0)


def test_a_campaign_runs_the_same_way_on_an_existing_scheduler(resumed, tmp_path):
    from distributed import LocalCluster

    base = resumed[0]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        settings = make_settings(problem=PROBLEM, budget=40)
        report = run_campaign(settings, algorithms=["random"], seeds=[1], out=tmp_path / "remote",
                              scheduler=cluster.scheduler_address)
        assert cluster.scheduler_address                              # the cluster outlives the campaign's client
    assert report.ran == 1
    (row,) = untimed(rows(tmp_path / "remote"))
    assert row == next(r for r in untimed(rows(base / "fresh")) if (r["algorithm"], r["seed"]) == ("random", "1"))


def test_the_markdown_compares_mcts_qpso_with_the_best_baseline(resumed):
    text = (resumed[0] / "resumed" / "results.md").read_text()
    assert "## mcts-qpso against the best baseline" in text
    assert "| 0.95 x optimum | " in text and "| 1 x optimum | " in text


def test_runs_are_made_seed_by_seed_so_a_campaign_stopped_early_is_balanced(resumed):
    base = resumed[0]
    stored = sorted((base / "fresh" / "runs").glob("*.json"), key=lambda p: p.stat().st_mtime_ns)  # one worker
    assert [p.stem for p in stored] == ["mcts-qpso-0", "random-0", "mcts-qpso-1", "random-1"]


def test_quartiles_of_runs_with_an_unsafe_one_are_minus_infinity_below_without_a_warning():
    import warnings

    from bt_synth.compare import quartiles

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert quartiles([float("-inf"), 0.8, 0.9]) == (float("-inf"), 0.8, pytest.approx(0.85))
        assert quartiles([float("-inf"), float("-inf"), 0.9])[:2] == (float("-inf"), float("-inf"))
        assert quartiles([0.5, 1.0]) == pytest.approx((0.625, 0.75, 0.875))
