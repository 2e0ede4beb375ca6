#!/usr/bin/env python3
"""Seeded fuzzing of the project's three input formats: trees (Groot XML), libraries and scenarios.

Each input is a shipped or test file (the corpus) with one to three
seeded mutations: numbers replaced by extremes (0, -1, 1e308, 1e-320,
2147483648, .nan, .inf, ...), lines deleted, duplicated, swapped or
repeated, identifiers exchanged, hostile snippets inserted (DTDs and
entities, deep nesting, YAML anchors and aliases and tags), truncation,
stray bytes. Input `i` of format `f` with seed `s` depends on (s, f, i)
only, so any finding can be regenerated from its number.

Every input is read the way the project reads it: a tree against the
default library (and its own TreeNodesModel) and compiled as the executive
compiles it; a library by `load_library`; a scenario by `load_scenario`,
and when it validates, one world of it is built and stepped with garbage
commands, its state checked finite. Outcomes:

- `valid`, `rejected` (an InputError naming the file): what should happen;
- `unlocated` (an InputError that does not name the file), `error` (any
  other exception: a traceback a user would see), `crash` (the process died
  by a signal, e.g. SIGFPE or SIGSEGV), `hang` (no answer within the
  timeout of CPU time, or within `STARVED_FACTOR` timeouts of wall time, so
  a slow valid input on a loaded machine is not a hang), `nonfinite` (a validated world produced NaN or inf): findings.

Inputs run in worker subprocesses, many per process; a crash or hang is
charged to the input after the last one answered, the worker is replaced
and the run goes on. Findings are written to --keep as files named after
their format and number.

    scripts/fuzz.py --count 34000 --parallel --nice 10   # per format, seed 1: the long run
    scripts/fuzz.py --formats scenario --count 1000 --seed 7 --keep /tmp/findings

Prints progress every --progress inputs, the counts per format and outcome,
and exits 1 when there was any finding. Ctrl-C stops it and prints the
counts so far.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import select
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

TOP = Path(__file__).resolve().parents[1]
SRC = TOP / "catkin_ws" / "src"
FORMATS = ("xml", "library", "scenario")
SUFFIX = {"xml": ".xml", "library": ".yaml", "scenario": ".yaml"}
GOOD = ("valid", "rejected")
FINDINGS = ("unlocated", "error", "crash", "hang", "nonfinite")
STARVED_FACTOR = 4.0   # wall time, in timeouts, a worker short of CPU gets before it counts as hung

EXTREMES = ["0", "-0", "-1", "1", "2", "0.5", "1e308", "-1e308", "1e-320", "-1e-320", "1.0e-320", "1e999",
            "2147483647", "2147483648", "-2147483649", "4294967297", "9223372036854775807",
            "9223372036854775808", "99999999999999999999", "1e7", "1e6", "1e-9", "3600", "3600.0001", ".nan",
            ".inf", "-.inf", "nan", "inf", "NaN", "0x7fffffff", "1_000", "+1", "1e+300", "0.0001", "65535",
            "65536", "1024", "1025", "16", "17", "4096", "4097", "1e15", "12000", "6.3"]
XML_SNIPPETS = ["<Sequence>", "</Sequence>", "<Fallback>", "<Inverter>", "<Hold/>", "<SubTree ID=\"MainTree\"/>",
                "<!DOCTYPE r [<!ENTITY a \"aa\">]>", "&a;", "&amp;", "&#0;", "&#x110000;", "<![CDATA[x]]>",
                "<?pi x?>", "<!-- c -->", "\"", "'", "<", ">", "&", "=", "\u00e9", "\u202e", "{", "}", "{x}",
                " _skipIf=\"true\"", " ID=\"\"", " name=\"n\"", " BTCPP_format=\"3\"", " BTCPP_format=\"5\"",
                "<include path=\"x.xml\"/>", "<TreeNodesModel/>", "<BehaviorTree ID=\"X\"><Hold/></BehaviorTree>",
                "\x00", "\t", "\r\n"]
YAML_SNIPPETS = ["[", "]", "{", "}", ": ", "- ", "&a ", "*a", "!!python/object/apply:os.system ['true']",
                 "!!binary aGk=", "!!set {a}", "!!float", "!!str ", "? ", "%YAML 1.1\n", "---\n", "...\n", "'",
                 "\"", "\t", "#", "|", ">", "~", "null", "true", "<<: *a", "\u00e9", "\x00", "\ufeff", "\\x",
                 "\r", "@", "`"]


# --------------------------------------------------------------------------- inputs


_CORPUS: dict[str, list[str]] = {}
SHIPPED_WEIGHT = 4   # shipped files (valid) are picked this much more often than the tests' (mostly invalid) ones


def corpus(fmt: str) -> list[str]:
    """The files mutations start from, shipped ones repeated (sorted: the same seed gives the same inputs)."""
    if fmt not in _CORPUS:
        if fmt == "xml":
            shipped = sorted((SRC / "bt_synth_py" / "trees").glob("*.xml"))
            tests = sorted((TOP / "tests/python/data/xml").glob("*.xml"))
        elif fmt == "library":
            shipped = sorted((SRC / "bt_synth_py" / "library").glob("*.yaml"))
            tests = sorted((TOP / "tests/python/data/library").glob("*.yaml"))
        else:
            shipped = sorted((SRC / "auv_dynamics_cpp" / "scenarios").glob("*.yaml"))
            tests = [SRC / "auv_bt_exec" / "test" / "exec_strike_world.yaml"]
        _CORPUS[fmt] = [p.read_text(encoding="utf-8") for p in shipped * SHIPPED_WEIGHT + tests]
    return _CORPUS[fmt]


_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])")
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _mutate_once(text: str, fmt: str, rng: random.Random) -> str:
    lines = text.split("\n")
    kind = rng.choices(["number", "delete", "duplicate", "swap", "repeat", "snippet", "nest", "word", "truncate",
                        "char", "indent"],
                       weights=[6 if fmt == "scenario" else 3, 2, 2, 1, 1, 3, 1, 2, 1, 1, 1 if fmt != "xml" else 0])[0]
    if kind == "number":
        found = list(_NUMBER.finditer(text))
        if found:
            m = rng.choice(found)
            value = rng.choice(EXTREMES) if rng.random() < 0.8 else repr(rng.uniform(-1e4, 1e4))
            return text[:m.start()] + value + text[m.end():]
        kind = "snippet"
    if kind == "delete" and len(lines) > 1:
        del lines[rng.randrange(len(lines))]
        return "\n".join(lines)
    if kind == "duplicate":
        k = rng.randrange(len(lines))
        lines.insert(k, lines[k])
        return "\n".join(lines)
    if kind == "swap" and len(lines) > 1:
        a, b = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[a], lines[b] = lines[b], lines[a]
        return "\n".join(lines)
    if kind == "repeat":
        a = rng.randrange(len(lines))
        b = min(len(lines), a + rng.randint(1, 8))
        return "\n".join(lines[:b] + lines[a:b] * rng.choice([2, 10, 100, 2000]) + lines[b:])
    if kind == "nest":
        depth = rng.choice([10, 60, 64, 65, 127, 129, 500, 5000])
        pos = rng.randrange(len(text) + 1)
        if fmt == "xml":
            tag = rng.choice(["Inverter", "Sequence", "x"])
            closing = f"</{tag}>" * depth if rng.random() < 0.7 else ""
            return text[:pos] + f"<{tag}>" * depth + "<Hold/>" + closing + text[pos:]
        opener, closer = rng.choice([("[", "]"), ("{a: ", "}")])
        closing = closer * depth if rng.random() < 0.7 else ""
        return text[:pos] + opener * depth + "1" + closing + text[pos:]
    if kind == "word":
        words = _WORD.findall(text)
        if words:
            old, new = rng.choice(words), rng.choice(words)
            spots = [m.start() for m in re.finditer(re.escape(old), text)]
            at = rng.choice(spots)
            return text[:at] + new + text[at + len(old):]
    if kind == "truncate":
        return text[:rng.randrange(len(text) + 1)]
    if kind == "char":
        pos = rng.randrange(len(text) + 1)
        code = rng.choice([rng.randrange(32, 127), rng.randrange(0, 32), rng.randrange(128, 0xD7FF)])
        return text[:pos] + chr(code) \
            + text[pos + 1:]
    if kind == "indent" and lines:
        k = rng.randrange(len(lines))
        lines[k] = rng.choice(["", " ", "  ", "    ", "\t"]) + lines[k].lstrip(" ") if rng.random() < 0.5 \
            else " " * rng.randint(1, 6) + lines[k]
        return "\n".join(lines)
    snippets = XML_SNIPPETS if fmt == "xml" else YAML_SNIPPETS
    pos = rng.randrange(len(text) + 1)
    return text[:pos] + rng.choice(snippets) + text[pos:]


def make_input(fmt: str, seed: int, index: int) -> bytes:
    """Input `index` of format `fmt` for `seed` (deterministic)."""
    rng = random.Random(f"{seed}/{fmt}/{index}")
    text = rng.choice(corpus(fmt))
    for _ in range(rng.choice([1, 1, 1, 2, 2, 3])):
        text = _mutate_once(text, fmt, rng)
    data = text.encode("utf-8")
    if rng.random() < 0.03 and data:
        pos = rng.randrange(len(data))
        data = data[:pos] + bytes([rng.randrange(256)]) + data[pos + 1:]
    return data


# --------------------------------------------------------------------------- checks (in the worker)


class _Checker:
    """Reads one input file as the project does; returns (outcome, detail)."""

    def __init__(self):
        for extra in (SRC / "bt_synth_py" / "src", SRC / "auv_bt_exec" / "src"):
            if str(extra) not in sys.path:
                sys.path.append(str(extra))
        import numpy as np

        from bt_synth import paths
        from bt_synth.engine import compile_tree
        from bt_synth.errors import InputError
        from bt_synth.groot_read import read_document_file
        from bt_synth.leaves.registry import default_registry
        from bt_synth.library import load_library
        from bt_synth.scenario import load_scenario, world_module

        self.np = np
        self.InputError = InputError
        self.read_document_file = read_document_file
        self.load_library = load_library
        self.load_scenario = load_scenario
        self.world = world_module()
        self.compile_tree = compile_tree
        self.registry = default_registry()
        self.catalogue = load_library(paths.DEFAULT_LIBRARY).catalogue

    def check(self, fmt: str, path: Path) -> tuple[str, str]:
        try:
            getattr(self, f"_check_{fmt}")(path)
        except self.InputError as err:
            if err.path != str(path):
                return "unlocated", str(err)[:300]
            return "rejected", ""
        except _NonFinite as err:
            return "nonfinite", str(err)
        except Exception as err:  # noqa: BLE001 (every other exception is a finding)
            return "error", f"{type(err).__name__}: {str(err)[:300]}"
        return "valid", ""

    def _check_xml(self, path: Path) -> None:
        document = self.read_document_file(path)
        catalogues = [self.catalogue] + ([None] if document.has_model else [])
        for catalogue in catalogues:
            tree = document.tree(catalogue)
            self.compile_tree(tree, catalogue=catalogue or document.catalogue_from_model(), leaves=self.registry)

    def _check_library(self, path: Path) -> None:
        self.load_library(path)

    def _check_scenario(self, path: Path) -> None:
        scenario = self.load_scenario(path)
        dt = scenario.mission.physics_dt if scenario.mission is not None else None
        batch = self.world.Batch(str(path), 1, dt=dt)
        np = self.np
        V = batch.num_vehicles
        garbage = np.array([np.nan, np.inf, -np.inf, 1e308, -1e308, 1e12, 0.0, 3.0])
        for step in range(5):
            pick = (np.arange(V) + step) % len(garbage)
            batch.set_commands(garbage[pick].reshape(1, V), garbage[(pick + 1) % len(garbage)].reshape(1, V),
                               garbage[(pick + 2) % len(garbage)].reshape(1, V))
            batch.step(10)
        for name, values in batch.states().items():
            values = np.asarray(values)
            if values.dtype.kind == "f" and not np.isfinite(values).all():
                raise _NonFinite(f"state '{name}' is not finite after 50 steps")


class _NonFinite(Exception):
    pass


def worker(fmt: str, seed: int, start: int, stop: int, directory: str) -> None:
    checker = _Checker()
    path = Path(directory) / f"input{SUFFIX[fmt]}"
    # The harness's own test: AUVBT_FUZZ_SELFTEST="crash:N", "hang:N" or "slow:N" makes input N die by
    # SIGFPE, stall, or take 2 s.
    selftest, _, at = os.environ.get("AUVBT_FUZZ_SELFTEST", "").partition(":")
    for index in range(start, stop):
        if selftest and index == int(at):
            if selftest == "crash":
                os.kill(os.getpid(), signal.SIGFPE)
            time.sleep(2.0 if selftest == "slow" else 3600)
        path.write_bytes(make_input(fmt, seed, index))
        outcome, detail = checker.check(fmt, path)
        print(json.dumps([index, outcome, detail]), flush=True)


# --------------------------------------------------------------------------- the run (parent)


def run(fmt: str, *, seed: int, count: int, start: int = 0, timeout: float = 20.0, chunk: int = 500,
        keep: Path | None = None, progress: int = 0, nice: int = 0) -> tuple[Counter, list[dict]]:
    """Fuzz `count` inputs of one format; returns the outcome counts and the findings."""
    counts: Counter = Counter()
    findings: list[dict] = []
    index, stop = start, start + count
    began = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"fuzz_{fmt}_") as directory:
        while index < stop:
            end = min(stop, index + chunk)
            cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", fmt, str(seed), str(index), str(end),
                   directory]
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                    preexec_fn=(lambda: os.nice(nice)) if nice else None)
            answers = _Lines(proc.stdout.fileno())
            last_answer = time.monotonic()
            cpu_mark = 0.0                          # the worker's CPU seconds at its last answer
            first = True
            try:
                while index < end:
                    limit = timeout + 30.0 if first else timeout     # the first answer includes the imports
                    line = answers.next(limit - (time.monotonic() - last_answer))
                    # Starved, not hung: on a loaded machine a slow input may use far less CPU than
                    # the wall time gone by; wait on while it has had less than `limit` s of CPU,
                    # up to STARVED_FACTOR x the limit of wall time (a worker blocked without
                    # using CPU is still a hang then).
                    while (line is None and _cpu_seconds(proc.pid) - cpu_mark < limit
                           and time.monotonic() - last_answer < STARVED_FACTOR * limit):
                        line = answers.next(1.0)
                    if line is None:
                        proc.kill()
                        proc.wait()
                        findings.append(_finding(fmt, seed, index, "hang", f"no answer in {timeout:g} s", keep))
                        counts["hang"] += 1
                        index += 1
                        break
                    if line == b"":
                        code = proc.wait()
                        outcome = "crash" if code != 0 else "error"
                        detail = (f"killed by signal {-code}" if code < 0 else f"worker exited with {code}")
                        findings.append(_finding(fmt, seed, index, outcome, detail, keep))
                        counts[outcome] += 1
                        index += 1
                        break
                    first = False
                    last_answer = time.monotonic()
                    cpu_mark = _cpu_seconds(proc.pid)
                    answered, outcome, detail = json.loads(line)
                    assert answered == index, (answered, index)
                    counts[outcome] += 1
                    if outcome in FINDINGS:
                        findings.append(_finding(fmt, seed, index, outcome, detail, keep))
                    index += 1
                    if progress and index % progress == 0:
                        rate = (index - start) / max(time.monotonic() - began, 1e-9)
                        print(f"fuzz {fmt}: {index - start}/{count} inputs, {rate:.0f}/s, "
                              f"{sum(counts[f] for f in FINDINGS)} findings", file=sys.stderr, flush=True)
            finally:
                if proc.poll() is None:
                    proc.kill()
                proc.wait()
                proc.stdout.close()
    return counts, findings


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a live process (Linux /proc); 0 if it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _Lines:
    """Lines from a pipe with a timeout, read unbuffered: a buffered reader would hold answers the
    worker already sent while select() waits for more, and charge a slow input's wait to the one
    before it."""

    def __init__(self, fd: int):
        self.fd = fd
        self.buffer = b""
        self.closed = False

    def next(self, wait: float) -> bytes | None:
        """The next line; b"" when the worker closed the pipe; None when `wait` s passed first."""
        deadline = time.monotonic() + max(wait, 0.0)
        while b"\n" not in self.buffer:
            if self.closed:
                return b""
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.fd], [], [], left)[0]:
                return None
            data = os.read(self.fd, 65536)
            if not data:
                self.closed = True
                if not self.buffer:
                    return b""
                self.buffer += b"\n"
            self.buffer += data
        line, _, self.buffer = self.buffer.partition(b"\n")
        return line + b"\n"


def _finding(fmt: str, seed: int, index: int, outcome: str, detail: str, keep: Path | None) -> dict:
    found = {"format": fmt, "seed": seed, "index": index, "outcome": outcome, "detail": detail}
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
        (keep / f"{fmt}_{seed}_{index}_{outcome}{SUFFIX[fmt]}").write_bytes(make_input(fmt, seed, index))
    return found


def _write_report(path: Path | None, report: dict) -> None:
    """The counts and findings so far, written atomically (after each format)."""
    if path is not None:
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(report, indent=2))
        tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--worker":
        fmt, seed, start, stop, directory = argv[1:6]
        worker(fmt, int(seed), int(start), int(stop), directory)
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--formats", default=",".join(FORMATS), help="comma-separated: xml, library, scenario")
    parser.add_argument("--count", type=int, default=1000, help="inputs per format (default 1000)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--start", type=int, default=0, help="first input number (default 0)")
    parser.add_argument("--timeout", type=float, default=20.0, help="s an input may take (default 20)")
    parser.add_argument("--keep", type=Path, default=None, help="directory for the inputs that are findings")
    parser.add_argument("--progress", type=int, default=5000, help="print progress every N inputs (0: never)")
    parser.add_argument("--nice", type=int, default=0, help="niceness of the workers")
    parser.add_argument("--json", type=Path, default=None, help="write the counts and findings here")
    parser.add_argument("--parallel", action="store_true", help="fuzz the formats at the same time")
    args = parser.parse_args(argv)
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or args.count < 1:
        parser.error(f"unknown formats {unknown}" if unknown else "--count must be >= 1")
    report: dict = {"seed": args.seed, "start": args.start, "count": args.count, "formats": {}, "findings": []}
    began = time.monotonic()

    def one(fmt: str) -> None:
        t0 = time.monotonic()
        counts, findings = run(fmt, seed=args.seed, count=args.count, start=args.start, timeout=args.timeout,
                               keep=args.keep, progress=args.progress, nice=args.nice)
        report["formats"][fmt] = dict(counts) | {"seconds": round(time.monotonic() - t0, 1)}
        report["findings"] += findings
        print(f"{fmt}: " + ", ".join(f"{k} {counts[k]}" for k in (*GOOD, *FINDINGS)) +
              f" ({time.monotonic() - t0:.0f} s)", flush=True)
        _write_report(args.json, report)

    try:
        if args.parallel:
            with ThreadPoolExecutor(max_workers=len(formats)) as pool:
                for future in [pool.submit(one, fmt) for fmt in formats]:
                    future.result()
        else:
            for fmt in formats:
                one(fmt)
    except KeyboardInterrupt:
        print("fuzz: interrupted; counts of the finished formats above", file=sys.stderr)
        return 130
    total = sum(sum(v for k, v in c.items() if k != "seconds") for c in report["formats"].values())
    print(f"fuzz: {total} inputs in {time.monotonic() - began:.0f} s, {len(report['findings'])} findings")
    for f in report["findings"][:50]:
        print(f"  {f['format']} #{f['index']} (seed {f['seed']}): {f['outcome']}: {f['detail']}")
    return 1 if report["findings"] else 0


if __name__ == "__main__":
    sys.exit(main())
