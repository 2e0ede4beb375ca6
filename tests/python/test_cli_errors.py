"""Bad command-line input: one clear message, exit status 1 or 2, no traceback, nothing written."""

from __future__ import annotations

from bt_synth import paths
from bt_synth.cli import main

Z_TREE = str(paths.TREES_DIR / "z_search.xml")


def test_evaluate_refuses_zero_runs_as_a_usage_error(capsys):
    try:
        main(["evaluate", Z_TREE, "--scenario", "coop_search", "--runs", "0"])
    except SystemExit as stop:
        assert stop.code == 2
    err = capsys.readouterr().err
    assert "--runs: expected a number >= 1, got 0" in err
    assert "Traceback" not in err


def test_synth_refuses_a_missing_output_directory_before_searching(tmp_path, capsys):
    target = tmp_path / "missing" / "tree.xml"
    status = main(["synth", "--scenario", "coop_search", "--budget", "1", "--runs", "1",
                   "--horizon", "5", "-o", str(target)])
    err = capsys.readouterr().err
    assert status == 1
    assert f"output directory {target.parent} does not exist" in err
    assert not target.parent.exists()


def test_evaluate_names_a_missing_tree_file(tmp_path, capsys):
    missing = tmp_path / "nope.xml"
    status = main(["evaluate", str(missing), "--scenario", "coop_search", "--runs", "1"])
    assert status == 1
    assert str(missing) in capsys.readouterr().err
