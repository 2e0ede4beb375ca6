"""A seeded fuzz run of every input format (scripts/fuzz.py, inputs read in worker subprocesses):
each mutated tree, library and scenario is valid or rejected with an error naming its file; none
crashes the process (SIGFPE, SIGSEGV), hangs, raises a traceback or yields a non-finite world."""

from __future__ import annotations

import importlib.util
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

TOP = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("fuzz", TOP / "scripts" / "fuzz.py")
fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz)

SEED = 20261215
COUNTS = {"xml": 2000, "library": 2000, "scenario": 2000}


def test_inputs_are_reproducible_from_seed_format_and_number():
    assert fuzz.make_input("scenario", SEED, 17) == fuzz.make_input("scenario", SEED, 17)
    assert len({fuzz.make_input("xml", SEED, i) for i in range(50)}) > 45
    assert fuzz.make_input("xml", SEED, 3) != fuzz.make_input("xml", SEED + 1, 3)


def test_fuzzed_inputs_of_every_format_are_valid_or_rejected_with_their_file():
    with ThreadPoolExecutor(max_workers=len(COUNTS)) as pool:
        runs = {fmt: pool.submit(fuzz.run, fmt, seed=SEED, count=n, timeout=30.0) for fmt, n in COUNTS.items()}
        results = {fmt: future.result() for fmt, future in runs.items()}
    for fmt, (counts, findings) in results.items():
        assert not findings, f"{fmt}: " + "; ".join(f"#{f['index']} {f['outcome']}: {f['detail']}" for f in findings)
        assert counts["valid"] + counts["rejected"] == COUNTS[fmt]
        assert counts["valid"] >= 10 and counts["rejected"] >= COUNTS[fmt] // 2, (fmt, counts)


@pytest.mark.parametrize("kind, outcome", [("crash", "crash"), ("hang", "hang")])
def test_a_crashing_or_hanging_input_is_caught_and_the_run_goes_on(monkeypatch, tmp_path, kind, outcome):
    monkeypatch.setenv("AUVBT_FUZZ_SELFTEST", f"{kind}:5")
    counts, findings = fuzz.run("xml", seed=SEED, count=12, timeout=3.0, chunk=8, keep=tmp_path)
    assert [(f["index"], f["outcome"]) for f in findings] == [(5, outcome)]
    assert counts[outcome] == 1 and counts["valid"] + counts["rejected"] == 11
    assert (tmp_path / f"xml_{SEED}_5_{outcome}.xml").read_bytes() == fuzz.make_input("xml", SEED, 5)


def test_a_slow_input_is_not_charged_to_the_one_before_it(monkeypatch):
    monkeypatch.setenv("AUVBT_FUZZ_SELFTEST", "slow:6")
    counts, findings = fuzz.run("xml", seed=SEED, count=10, timeout=3.0, chunk=10)
    assert findings == [] and counts["valid"] + counts["rejected"] == 10
