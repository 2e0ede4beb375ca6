"""`bt-synth synth` on the real fitness: a valid v4 file, its report, seeds, and clear errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from bt_synth import paths
from bt_synth.analysis import analyze
from bt_synth.cli import main
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
QUICK = ["--scenario", "coop_search", "--runs", "1", "--horizon", "40", "--budget", "6"]


def synth(capsys, *args: str) -> tuple[int, str, str]:
    status = main(["synth", *args])
    out, err = capsys.readouterr()
    return status, out, err


def test_synth_writes_a_valid_safe_v4_tree_and_reports_its_fitness_and_cost(capsys, tmp_path):
    out_file = tmp_path / "designed.xml"
    status, out, err = synth(capsys, *QUICK, "--seed", "3", "-o", str(out_file))
    assert (status, err) == (0, "")
    text = out_file.read_text()
    declaration, provenance, root = text.splitlines()[:3]
    assert declaration == '<?xml version="1.0" encoding="UTF-8"?>' and root.startswith('<root BTCPP_format="4"')
    assert provenance.startswith("<!-- bt-synth provenance: algorithm=mcts-qpso seed=3 ")
    assert "<TreeNodesModel>" in text
    tree = read_tree_file(out_file, LIBRARY.catalogue)
    assert analyze(tree, LIBRARY).safe
    assert "mcts-qpso on coop_search (library auv_default), budget 6, seed 3; 1 run of 40 s" in out
    assert "f = 1*M_r + 0.1*T_r + S_r = " in out and "(M_r " in out
    assert "evaluations 6 of 6, cache hits " in out and "; budget spent" in out
    assert "normalised income f / f_manual = " in out
    assert "time " in out and "fitness " in out and "search " in out
    assert not list(tmp_path.glob(".designed.xml.*"))                # the atomic write left no temporary


def test_synth_json_gives_the_components_the_counters_and_the_convergence_record(capsys, tmp_path):
    out_file = tmp_path / "designed.xml"
    status, out, _ = synth(capsys, *QUICK, "--algorithm", "random", "--seed", "1", "-o", str(out_file), "--json")
    assert status == 0
    report = json.loads(out)
    assert report["algorithm"] == "random" and report["scenario"] == "coop_search"
    assert report["evaluations"] == 6 and report["budget"] == 6 and report["runs"] == 1
    assert report["horizon_s"] == 40.0 and report["rollout_seed"] == 1
    components = report["components"]
    assert report["f"] == pytest.approx(components["M_r"] + 0.1 * components["T_r"] + components["S_r"])
    assert report["income"] == pytest.approx(report["f"] / report["manual_f"])
    assert [p["evaluations"] for p in report["convergence"]] == list(range(1, 7))
    assert report["convergence"][-1]["best_f"] == report["f"]
    assert report["output"] == str(out_file) and report["nodes"] == read_tree_file(out_file).root.size()


def test_the_same_command_writes_the_same_file(capsys, tmp_path):
    texts = []
    for name in ("a.xml", "b.xml"):
        status, _, _ = synth(capsys, *QUICK, "--algorithm", "gp", "--seed", "4", "-o", str(tmp_path / name))
        assert status == 0
        texts.append((tmp_path / name).read_text())
    assert texts[0] == texts[1]


def test_an_unknown_scenario_is_one_clear_error_and_no_file_is_written(capsys, tmp_path):
    out_file = tmp_path / "designed.xml"
    status, out, err = synth(capsys, "--scenario", "nowhere", "--budget", "3", "-o", str(out_file))
    assert status == 1 and out == ""
    (line,) = err.strip().splitlines()
    assert line.startswith("nowhere: no scenario named 'nowhere' (shipped: ") and "coop_search" in line
    assert not out_file.exists()


def test_a_broken_library_is_reported_with_its_file_and_line(capsys, tmp_path):
    library = tmp_path / "broken.yaml"
    library.write_text("name: broken\nt_c: -1\n")
    status, _, err = synth(capsys, *QUICK, "--library", str(library), "-o", str(tmp_path / "x.xml"))
    assert status == 1 and "Traceback" not in err
    assert err.startswith(f"{library}:")


def test_bad_numbers_on_the_command_line_are_refused_by_the_parser(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["synth", "--scenario", "coop_search", "--budget", "0", "-o", str(tmp_path / "x.xml")])
    assert info.value.code == 2
    assert "expected a number >= 1, got 0" in capsys.readouterr().err


def test_synth_runs_as_a_command(tmp_path):
    out_file = tmp_path / "designed.xml"
    done = subprocess.run([sys.executable, "-m", "bt_synth.cli", "synth", *QUICK, "--budget", "3",
                           "--algorithm", "mcts", "-o", str(out_file), "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["evaluations"] == 3 and math.isfinite(report["f"])
    assert read_tree_file(out_file, LIBRARY.catalogue).main == "MainTree"
