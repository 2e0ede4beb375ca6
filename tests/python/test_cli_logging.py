"""bt-synth --version, and diagnostics through `logging` on stderr: -q keeps errors, -v adds detail."""

from __future__ import annotations

import pytest

from bt_synth import paths
from bt_synth.cli import main

Z_TREE = str(paths.TREES_DIR / "z_search.xml")


def test_version_prints_the_installed_package_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith("bt-synth ") and out.split()[1][0].isdigit()


def test_errors_reach_stderr_even_when_quiet_and_results_stay_on_stdout(tmp_path, capsys):
    missing = tmp_path / "nope.xml"
    assert main(["-q", "validate", Z_TREE, str(missing)]) == 1
    captured = capsys.readouterr()
    assert "z_search.xml: valid tree" in captured.out
    assert str(missing) in captured.err and "valid" not in captured.err


def test_verbose_adds_debugging_detail_with_the_logger_name(tmp_path, capsys):
    assert main(["-v", "validate", Z_TREE]) == 0
    err = capsys.readouterr().err
    assert "bt_synth: DEBUG: bt-synth" in err and "'command': 'validate'" in err
    assert main(["validate", Z_TREE]) == 0
    assert capsys.readouterr().err == ""


def test_quiet_and_verbose_together_are_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["-q", "-v", "validate", Z_TREE])
    assert stop.value.code == 2
