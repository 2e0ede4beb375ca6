"""`bt-synth synth` for people: progress, Ctrl-C / SIGTERM, --target-income, --out DIR, provenance."""

from __future__ import annotations

import json
import os
import re
import select
import signal
import subprocess
import sys
import time
from importlib import metadata

import pytest
from foreground import start_in_foreground

from bt_synth import paths
from bt_synth.cli import main
from bt_synth.groot import read_provenance, read_tree_file
from bt_synth.library import load_library

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
QUICK = ["--scenario", "coop_search", "--runs", "1", "--horizon", "40"]


def synth(capsys, *args: str) -> tuple[int, str, str]:
    status = main(["synth", *args])
    out, err = capsys.readouterr()
    return status, out, err


def wait_for_progress(process: subprocess.Popen, pattern: str, timeout: float = 240.0) -> str:
    """Read stderr (tqdm writes carriage returns, not lines) until `pattern` shows up. The bound is generous:
    a process whose compiled-kernel cache is stale compiles them before its first evaluation, which takes
    over a minute on a loaded 2-core machine."""
    seen = b""
    deadline = time.monotonic() + timeout
    fd = process.stderr.fileno()
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if ready:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            seen += chunk
            if re.search(pattern, seen.decode("utf-8", "replace")):
                return seen.decode("utf-8", "replace")
    raise AssertionError(f"no progress matching {pattern!r} within {timeout} s: {seen[-400:]!r}")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_synth_writes_its_best_tree_so_far_and_exits_130_without_a_traceback(tmp_path, sig):
    out_dir = tmp_path / "run"
    process = start_in_foreground([sys.executable, "-m", "bt_synth.cli", "synth", *QUICK, "--algorithm", "random",
                                   "--budget", "100000", "--seed", "1", "--out", str(out_dir), "--progress"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        wait_for_progress(process, r"best income [0-9.]+\): [1-9][0-9]*/100000 evaluations")
        process.send_signal(sig)
        out, err = process.communicate(timeout=240)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    err = err.decode()
    assert process.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "interrupted after" in err and str(out_dir / "tree.xml") in err
    tree = read_tree_file(out_dir / "tree.xml", LIBRARY.catalogue)
    provenance = read_provenance((out_dir / "tree.xml").read_text())
    assert provenance["stop"] == "interrupted" and 1 <= int(provenance["evaluations"]) < 100000
    report = json.loads((out_dir / "report.json").read_text())
    assert report["stop"] == "interrupted" and report["evaluations"] == int(provenance["evaluations"])
    assert report["nodes"] == tree.root.size()
    assert (out_dir / "convergence.png").read_bytes().startswith(b"\x89PNG")
    assert "INTERRUPTED: the best tree so far" in out.decode()
    assert sorted(p.name for p in out_dir.iterdir()) == ["convergence.png", "report.json", "tree.xml"]


def test_the_target_income_stops_the_search_early_and_says_so(capsys, tmp_path):
    status, out, err = synth(capsys, *QUICK, "--budget", "200", "--seed", "1", "--target-income", "0.9",
                             "-o", str(tmp_path / "t.xml"), "--json")
    assert (status, err) == (0, "")
    report = json.loads(out)
    assert report["stop"] == "target" and report["target_income"] == 0.9
    assert report["income"] >= 0.9 and report["evaluations"] < 200
    incomes = [p["best_income"] for p in report["convergence"]]
    assert incomes[-1] >= 0.9 and all(i < 0.9 for i in incomes[:-1])
    assert read_provenance((tmp_path / "t.xml").read_text())["stop"] == "target"


def test_out_dir_holds_the_tree_a_full_report_and_the_convergence_plot(capsys, tmp_path):
    out_dir = tmp_path / "designed"
    status, out, err = synth(capsys, *QUICK, "--budget", "8", "--seed", "2", "--out", str(out_dir))
    assert (status, err) == (0, "")
    assert f"best tree written to {out_dir / 'tree.xml'}" in out
    report = json.loads((out_dir / "report.json").read_text())
    assert report["versions"]["bt_synth"] and report["versions"]["numpy"] and report["versions"]["python"]
    assert report["search_settings"]["mcts_per_round"] >= 1 and report["search_settings"]["grammar"]
    assert (report["seed"], report["rollout_seed"], report["budget"], report["evaluations"]) == (2, 2, 8, 8)
    assert set(report["components"]) >= {"M_r", "T_r", "S_r"} and report["time_s"] > 0
    assert [p["evaluations"] for p in report["convergence"]] == list(range(1, 9))
    assert (out_dir / "convergence.png").read_bytes().startswith(b"\x89PNG")
    read_tree_file(out_dir / "tree.xml", LIBRARY.catalogue)


def test_the_provenance_comment_names_the_run_and_the_same_seed_gives_the_same_bytes(capsys, tmp_path):
    files = [tmp_path / "a.xml", tmp_path / "b.xml"]
    reports = []
    for target in files:
        status, out, _ = synth(capsys, *QUICK, "--budget", "6", "--seed", "4", "-o", str(target), "--json")
        assert status == 0
        reports.append(json.loads(out))
    assert files[0].read_bytes() == files[1].read_bytes()
    fields = read_provenance(files[0].read_text())
    assert fields == {"algorithm": "mcts-qpso", "seed": "4", "rollout_seed": "4", "budget": "6",
                      "evaluations": "6", "stop": "budget", "scenario": "coop_search", "library": "auv_default",
                      "runs": "1", "horizon_s": "40.0", "f": repr(reports[0]["f"]),
                      "income": repr(reports[0]["income"]), "version": metadata.version("bt_synth")}


@pytest.mark.parametrize("args, message", [
    (["--budget", "3"], "say where to write the tree: -o OUT.xml and/or --out DIR"),
    (["--budget", "3", "--out", "{file}"], "exists and is not a directory"),
    (["--budget", "3", "--out", "{missing}/deeper"], "cannot make the output directory"),
    (["--budget", "3", "-o", "{dir}"], "is a directory"),
], ids=["no destination", "out is a file", "out parent missing", "output is a directory"])
def test_bad_destinations_are_one_clear_line_before_any_search(capsys, tmp_path, args, message):
    (tmp_path / "file").write_text("x")
    args = [a.format(file=tmp_path / "file", missing=tmp_path / "missing", dir=tmp_path) for a in args]
    status, out, err = synth(capsys, *QUICK, *args)
    assert status == 1 and out == ""
    (line,) = err.strip().splitlines()
    assert message in line


def test_a_target_that_is_not_a_number_is_refused_by_the_parser(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["synth", *QUICK, "--budget", "3", "--target-income", "nan", "-o", str(tmp_path / "x.xml")])
    assert info.value.code == 2 and "expected a finite number, got nan" in capsys.readouterr().err


def test_synth_from_the_manual_tree_evaluates_it_first_and_says_so_in_the_file(capsys, tmp_path):
    out = tmp_path / "run"
    status, text, _ = synth(capsys, *QUICK, "--budget", "4", "--seed", "0", "--jobs", "1", "--no-progress",
                            "--start", "manual", "--out", str(out))
    assert status == 0
    report = json.loads((out / "report.json").read_text())
    assert report["start"] == ["manual"]
    first = report["convergence"][0]
    # the manual tree is the first design (its branches under one more fallback level: T_r a hair lower)
    assert first["f"] == pytest.approx(report["manual_f"], rel=1e-3)
    assert report["f"] >= first["f"]
    provenance = read_provenance((out / "tree.xml").read_text())
    assert provenance["start"] == "manual"


def test_a_start_tree_that_is_not_a_file_is_one_clear_line(capsys, tmp_path):
    status, text, err = synth(capsys, *QUICK, "--budget", "4", "--start", str(tmp_path / "none.xml"),
                              "-o", str(tmp_path / "t.xml"))
    assert status == 1 and text == ""
    (line,) = err.strip().splitlines()
    assert "none.xml" in line and "a start tree is 'manual' or a tree file" in line
