"""`bt-synth validate`: valid files exit 0, every bad file prints one `file:line: message` and exits 1."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import bt_synth
from bt_synth import paths, validate
from bt_synth.cli import main
from bt_synth.errors import InputError
from bt_synth.validate import validate_path

DATA = Path(__file__).parent / "data" / "xml"
GOOD_TREES = sorted(p for p in DATA.glob("*.xml") if p.name.startswith(("engagement_", "written_")))
BAD_TREES = sorted(p for p in DATA.glob("*.xml") if p not in GOOD_TREES)
LOCATED = re.compile(r"^(?P<path>[^:]+):(?P<line>\d+): (?P<message>\S.*)$")
PACKAGE_SRC = Path(bt_synth.__file__).resolve().parents[1]


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    status = main(["validate", *args])
    out, err = capsys.readouterr()
    return status, out, err


def test_there_are_good_and_bad_tree_fixtures():
    assert len(GOOD_TREES) == 5 and len(BAD_TREES) >= 20


@pytest.mark.parametrize("path", GOOD_TREES, ids=[p.name for p in GOOD_TREES])
def test_valid_tree_is_reported_valid_with_exit_status_zero(capsys, path):
    status, out, err = run_cli(capsys, str(path))
    assert (status, out, err) == (0, f"{path}: valid tree\n", "")


@pytest.mark.parametrize("path", BAD_TREES, ids=[p.name for p in BAD_TREES])
def test_bad_tree_prints_one_located_line_and_exits_one(capsys, path):
    status, out, err = run_cli(capsys, str(path))
    assert status == 1 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    match = LOCATED.match(lines[0])
    assert match and match["path"] == str(path) and int(match["line"]) >= 1
    assert "Traceback" not in err


def test_several_paths_are_each_reported_and_any_failure_fails_the_run(capsys):
    good, bad = DATA / "engagement_v4.xml", DATA / "missing_required_port.xml"
    status, out, err = run_cli(capsys, str(good), str(bad), str(good))
    assert status == 1
    assert out == f"{good}: valid tree\n{good}: valid tree\n"
    assert err == f"{bad}:7: Pursue: missing required port 'speed'\n"


def cli_subprocess(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(PACKAGE_SRC),
                                                                    os.environ.get("PYTHONPATH")])))
    return subprocess.run([sys.executable, "-m", "bt_synth.cli", "validate", *args],
                          capture_output=True, text=True, env=env, timeout=60)


def test_command_line_process_exits_one_with_the_message_and_no_traceback():
    bad = DATA / "billion_laughs.xml"
    result = cli_subprocess(str(bad))
    assert result.returncode == 1
    assert result.stdout == ""
    assert result.stderr.startswith(f"{bad}:2: document type declarations")
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


def test_command_line_process_exits_zero_for_a_valid_tree():
    good = DATA / "engagement_groot1_v3.xml"
    result = cli_subprocess(str(good))
    assert (result.returncode, result.stdout, result.stderr) == (0, f"{good}: valid tree\n", "")


# --------------------------------------------------------------------------- catalogue choice


def test_tree_without_model_is_checked_against_the_default_library():
    assert validate_path(paths.REFERENCE_TREE, library_path=None) == "tree"


def test_tree_without_model_names_the_default_library_when_a_node_is_unknown(tmp_path):
    tree = tmp_path / "plan.xml"
    tree.write_text('<root BTCPP_format="4">\n<BehaviorTree ID="Plan">\n<Surface/>\n</BehaviorTree>\n</root>\n')
    with pytest.raises(InputError) as caught:
        validate_path(tree, library_path=None)
    assert caught.value.line == 3
    assert f"not in the default library {paths.DEFAULT_LIBRARY.name}" in caught.value.message


def test_given_library_is_used_instead_of_the_files_model(capsys):
    status, _, err = run_cli(capsys, "--library", str(paths.DEFAULT_LIBRARY), str(DATA / "engagement_v4.xml"))
    assert status == 1
    assert f"not in the library {paths.DEFAULT_LIBRARY}" in err and "declares it" in err


def test_reference_tree_is_valid_with_the_default_library_given(capsys):
    status, out, _ = run_cli(capsys, "--library", str(paths.DEFAULT_LIBRARY), str(paths.REFERENCE_TREE))
    assert (status, out) == (0, f"{paths.REFERENCE_TREE}: valid tree\n")


def test_missing_library_file_is_named(capsys, tmp_path):
    status, _, err = run_cli(capsys, "--library", str(tmp_path / "none.yaml"), str(DATA / "engagement_v4.xml"))
    assert status == 1 and err == f"{tmp_path / 'none.yaml'}: no such library file\n"


# --------------------------------------------------------------------------- YAML and other files


def test_shipped_default_library_is_a_valid_library(capsys):
    status, out, _ = run_cli(capsys, str(paths.DEFAULT_LIBRARY))
    assert (status, out) == (0, f"{paths.DEFAULT_LIBRARY}: valid library\n")


def test_malformed_yaml_is_reported_with_its_line(tmp_path):
    bad = tmp_path / "lib.yaml"
    bad.write_text("conditions:\n  - id: InRange\n    time: [1, 2\nactions: []\n")
    with pytest.raises(InputError) as caught:
        validate_path(bad, library_path=None)
    assert caught.value.path == str(bad) and caught.value.line == 4
    assert caught.value.message.startswith("malformed YAML")


def test_yaml_that_is_neither_library_nor_scenario_is_named(tmp_path):
    other = tmp_path / "notes.yaml"
    other.write_text("title: survey notes\nauthor: crew\n")
    with pytest.raises(InputError) as caught:
        validate_path(other, library_path=None)
    assert str(caught.value) == (f"{other}:1: neither a library (top-level conditions/actions) nor a scenario "
                                 "(top-level teams); top-level keys: author, title")


def test_yaml_with_both_library_and_scenario_keys_is_refused(tmp_path):
    both = tmp_path / "mixed.yml"
    both.write_text("actions: []\nteams: {}\n")
    with pytest.raises(InputError, match="both library keys"):
        validate_path(both, library_path=None)


def test_yaml_that_is_not_a_mapping_is_refused(tmp_path):
    listing = tmp_path / "list.yaml"
    listing.write_text("- a\n- b\n")
    with pytest.raises(InputError, match="expected a mapping at the top level"):
        validate_path(listing, library_path=None)


def test_scenario_needs_the_mission_model_module(tmp_path, monkeypatch):
    scenario = tmp_path / "duel.yaml"
    scenario.write_text("teams:\n  red: {count: 1}\n")
    monkeypatch.setattr(validate, "SCENARIO_MODULE", "bt_synth.no_mission_model")
    with pytest.raises(InputError) as caught:
        validate_path(scenario, library_path=None)
    assert caught.value.path == str(scenario)
    assert "no mission model (module bt_synth.no_mission_model)" in caught.value.message


def test_scenario_is_handed_to_the_mission_models_load_scenario(tmp_path, monkeypatch):
    model = tmp_path / "recording_mission_model.py"
    model.write_text("loaded = []\n\ndef load_scenario(path):\n    loaded.append(str(path))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(validate, "SCENARIO_MODULE", "recording_mission_model")
    scenario = tmp_path / "duel.yaml"
    scenario.write_text("teams:\n  red: {count: 1}\n")
    assert validate_path(scenario, library_path=None) == "scenario"
    import recording_mission_model
    assert recording_mission_model.loaded == [str(scenario)]


def test_unknown_suffix_missing_file_and_directory_are_refused(tmp_path):
    notes = tmp_path / "tree.txt"
    notes.write_text("<root/>")
    with pytest.raises(InputError, match="cannot tell what '.txt' files are"):
        validate_path(notes, library_path=None)
    with pytest.raises(InputError, match="no such file"):
        validate_path(tmp_path / "absent.xml", library_path=None)
    with pytest.raises(InputError, match="not a regular file"):
        validate_path(tmp_path, library_path=None)
