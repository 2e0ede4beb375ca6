"""Every YAML reader refuses over-deep, oversized and alias-bomb files with `file:line`, never
a RecursionError: libraries, scenarios (the Python and the C++ reader) and `bt-synth validate`'s
file sniffing."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.library import load_library
from bt_synth.scenario import load_scenario
from bt_synth.yaml_nodes import MAX_YAML_DEPTH, compose_limited

WORLD_HEAD = "name: t\ntime_budget: 60\narea: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}\n"


def alias_bomb(head: str) -> str:
    text = head + "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n"
    for i in range(1, 9):
        text += f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]\n"
    return text


@pytest.mark.parametrize("body, line, message", [
    ("teams: " + "[" * 500 + "\n", 4, "nesting deeper than 64 levels"),
    ("teams: " + "[" * 3000 + "]" * 3000 + "\n", 4, "nesting deeper than 64 levels"),
    ("teams:\n" + "".join("  " * i + f"k{i}:\n" for i in range(1, 80)), 68, "nesting deeper than 64 levels"),
])
def test_scenario_nesting_limit_names_the_line(tmp_path, body, line, message):
    path = tmp_path / "deep.yaml"
    path.write_text(WORLD_HEAD + body)
    with pytest.raises(InputError) as caught:
        load_scenario(path)
    assert str(caught.value) == f"{path}:{line}: {message}"


def test_library_nesting_limit_and_alias_bomb_name_the_line(tmp_path):
    deep = tmp_path / "deep.yaml"
    deep.write_text("name: x\nconditions: " + "[" * 500 + "\n")
    with pytest.raises(InputError) as caught:
        load_library(deep)
    assert str(caught.value) == f"{deep}:2: nesting deeper than 64 levels"
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(alias_bomb("conditions: []\n"))
    with pytest.raises(InputError) as caught:
        load_library(bomb)
    assert "more than 1,000,000 values once its aliases are expanded" in str(caught.value)
    assert str(caught.value).startswith(f"{bomb}:7:")  # a5 alone stands for 1.1 million


def test_nesting_at_the_limit_and_ordinary_aliases_are_accepted():
    at_limit = "[" * MAX_YAML_DEPTH + "]" * MAX_YAML_DEPTH
    assert compose_limited(at_limit) is not None
    with pytest.raises(InputError):
        compose_limited("[" + at_limit + "]")
    root = compose_limited("base: &b {kp: 1, ki: 2}\nspeed: *b\nheading: *b\n")
    assert [k.value for k, _ in root.value] == ["base", "speed", "heading"]


def test_oversized_yaml_is_refused_before_parsing(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("conditions: []\ndescription: '" + "x" * (17 * 2**20) + "'\n")
    with pytest.raises(InputError) as caught:
        load_library(big)
    assert "larger than 16 MiB" in str(caught.value)


def test_shipped_files_stay_within_the_limits():
    for path in [*paths.SCENARIOS_DIR.glob("*.yaml"), *paths.LIBRARY_DIR.glob("*.yaml")]:
        compose_limited(path.read_text(), str(path))


def test_validate_reports_deep_files_without_a_traceback(tmp_path):
    files = []
    for kind, head in (("scenario", WORLD_HEAD + "teams: "), ("library", "conditions: "), ("plain", "x: ")):
        path = tmp_path / f"{kind}.yaml"
        path.write_text(head + "[" * 500 + "\n")
        files.append(path)
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(alias_bomb("teams: {}\n"))
    files.append(bomb)
    for path in files:
        done = subprocess.run([sys.executable, "-m", "bt_synth.cli", "validate", str(path)],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 1, done
        assert "Traceback" not in done.stderr + done.stdout
        assert f"{path}:" in done.stderr + done.stdout
