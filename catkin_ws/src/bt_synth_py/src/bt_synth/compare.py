"""`bt-synth compare`: a campaign of algorithms x seeds on one scenario or decision problem.

The paper's claim (Fig. 9-12) is comparative: MCTS-QPSO designs trees that
beat the hand-designed one with fewer fitness evaluations than the
baselines, and smaller trees with fewer condition checks. A campaign
measures it. Its pieces, in the order data flows:

- The target: a mission scenario (`--scenario`; the yardstick is its
  manual tree, income = f / f_manual on the search's runs) or a decision
  problem with a known optimum (`--problem decision:SEED[:CxA]`; the
  yardstick is its optimal tree, income = f / optimum).
- One task per (algorithm, seed), run on Dask distributed, seed by seed
  (every algorithm's first seed before any second seed, so a campaign
  stopped early has the same seeds for every algorithm): a
  `LocalCluster` of `jobs` single-threaded worker processes by default, or
  the workers of an existing scheduler (`scheduler` address); the same
  submit / as-completed path either way. A task builds its own objective
  from the campaign settings (small, picklable), runs `synthesize` with
  the search seed (the rollouts use the same seed, as `bt-synth synth`
  does), analyses the best tree statically (node counts and condition
  checks per action path as in Fig. 12, τ per action as in Eq. 12-13) and,
  for a scenario, re-scores it and the manual tree on `unseen_runs` runs of
  an unseen seed, so the final income is not the one the search fitted.
- `--start manual` (scenarios): every algorithm's search begins from
  the manual tree (`synthesize`, start trees), so the campaign measures
  how far each improves a known-good design; evaluations to a level of
  the manual tree are then 1 for every algorithm.
- Storage: each finished run is written to `DIR/runs/<algorithm>-<seed>.json`
  (the record, the analysis, the best tree's XML; the XML also beside it as
  `.xml`) atomically, the moment it arrives. A rerun of the campaign
  reuses every stored run whose settings match and runs only the missing
  ones; a stored run made with other settings (budget, runs, horizon,
  unseen runs, the scenario's or library's content, the search settings,
  the version, the code: a hash of the bt_synth sources and the compiled
  simulator) is refused with the field that differs, never silently
  mixed in. `DIR/campaign.json` holds the settings, checked first.
- Aggregation, once every requested run is stored: `results.csv` (one row
  per run), `results.md` (per algorithm: median and IQR of the final
  normalised income; evaluations to reach 0.95 and 1.0 of the yardstick,
  median over all runs with a run that never reached it counted as
  never, and how many reached it; wall time; the Fig. 12 counts; τ; the
  safety of every best tree in every unseen run) and `convergence.png`
  (`convergence_plot`: median and IQR band of best income against
  evaluations, one colour per algorithm).

Interrupting (Ctrl-C, SIGTERM) cancels the pending tasks and shuts the
cluster down; what was stored stays, and the same command resumes. The
same seeds give the same runs: every number except the wall times repeats.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, SupportsFloat

import numpy as np

from bt_synth.atomic import write_text_atomic
from bt_synth.errors import InputError
from bt_synth.search import ALGORITHMS, SearchSettings

if TYPE_CHECKING:                                  # imported where a campaign's target needs them
    from bt_synth.library import Library
    from bt_synth.search.decision import DecisionProblem
    from bt_synth.search.objective import ScenarioObjective
    from bt_synth.tree import BehaviorTree

FORMAT = 1
RUNS_DIR, CAMPAIGN_FILE = "runs", "campaign.json"
CSV_FILE, MD_FILE, PLOT_FILE = "results.csv", "results.md", "convergence.png"
TARGET_LEVELS = (0.95, 1.0)
DEFAULT_UNSEEN_SEED = 1000

CSV_COLUMNS = ("algorithm", "seed", "budget", "evaluations", "cache_hits", "stop", "f", "income", "safe",
               "final_income", "unseen_f", "unseen_manual_f", "unseen_unsafe_runs", "unseen_runs",
               "evals_to_0.95", "evals_to_1.0", "wall_s", "fitness_s", "nodes", "actions", "conditions",
               "controls", "depth", "checks_mean", "checks_max", "redundant_checks", "tau_mean_s", "tau_max_s",
               "T_r")


# --------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class CampaignSettings:
    """Everything a run's numbers depend on besides its algorithm and seed (the resume fingerprint)."""

    kind: str                          # "scenario" or "problem"
    target: str                        # scenario name or path; problem spec
    budget: int
    runs: int | None = None            # scenario: runs per evaluation (None: the scenario's mission.runs)
    horizon: float | None = None       # scenario: simulated seconds per run (None: its time budget)
    unseen_runs: int = 16
    unseen_seed: int = DEFAULT_UNSEEN_SEED
    content: str = ""                  # sha256 of the scenario and library files (scenarios)
    version: str = ""
    code: str = ""                     # sha256 of the bt_synth sources and the simulator module
    search_settings: str = ""          # the SearchSettings, as JSON
    start: str = ""                    # scenario: "manual" to start every search from the manual tree

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @property
    def yardstick(self) -> str:
        return "manual tree" if self.kind == "scenario" else "optimum"


def make_settings(*, scenario: str | None = None, problem: str | None = None, budget: int,
                  runs: int | None = None, horizon: float | None = None, unseen_runs: int = 16,
                  unseen_seed: int = DEFAULT_UNSEEN_SEED, start: str = "") -> CampaignSettings:
    """Check the campaign's target and numbers; InputError with what is wrong."""
    from importlib import metadata

    if (scenario is None) == (problem is None):
        raise InputError("give exactly one of --scenario S and --problem decision:SEED", "bt-synth compare")
    if budget < 1:
        raise InputError(f"the evaluation budget must be at least 1, got {budget}", "bt-synth compare")
    if unseen_runs < 1:
        raise InputError(f"--unseen-runs must be at least 1, got {unseen_runs}", "bt-synth compare")
    search = json.dumps(dataclasses.asdict(SearchSettings()), sort_keys=True, default=str)
    version = metadata.version("bt_synth")
    code = code_fingerprint()
    if problem is not None:
        from bt_synth.search.decision import parse_problem

        if runs is not None or horizon is not None or start:
            raise InputError("--runs, --horizon and --start belong to scenarios; a decision problem has none",
                             "bt-synth compare")
        parse_problem(problem)                                   # refuses a bad spec now, not on a worker
        return CampaignSettings(kind="problem", target=problem, budget=budget, unseen_runs=unseen_runs,
                                unseen_seed=unseen_seed, version=version, code=code, search_settings=search)
    from bt_synth.scenario import load_scenario, resolve_scenario

    assert scenario is not None                              # exactly one of the two, checked above
    if start not in ("", "manual"):
        raise InputError(f"--start takes 'manual' (every search starts from the manual tree), got '{start}'",
                         "bt-synth compare")
    path = resolve_scenario(scenario)
    loaded = load_scenario(path)
    mission = loaded.require_mission()
    digest = hashlib.sha256()
    for file in (Path(path), Path(mission.library), Path(mission.manual_tree),
                 *sorted(Path(p) for p in mission.opponent_trees.values())):
        digest.update(Path(file).read_bytes())
    return CampaignSettings(kind="scenario", target=scenario, budget=budget, runs=runs, horizon=horizon,
                            unseen_runs=unseen_runs, unseen_seed=unseen_seed, content=digest.hexdigest(),
                            version=version, code=code, search_settings=search, start=start)


def code_fingerprint() -> str:
    """sha256 over the bt_synth sources and the compiled simulator: a run of other code is not reused."""
    from bt_synth.scenario import world_module

    package = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes() + b"\0")
    digest.update(Path(world_module().__file__).read_bytes())
    return digest.hexdigest()


def parse_algorithms(text: str) -> list[str]:
    """`all` or a comma-separated list of algorithm names, in the order given."""
    if text.strip() == "all":
        return list(ALGORITHMS)
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in ALGORITHMS]
    if unknown or not names:
        raise InputError(f"unknown algorithm{'s' if len(unknown) > 1 else ''} {', '.join(unknown) or '(none)'}; "
                         f"choose all or some of {', '.join(ALGORITHMS)}", "--algorithms")
    if len(set(names)) != len(names):
        raise InputError("an algorithm is named twice", "--algorithms")
    return names


# --------------------------------------------------------------------------- one run (on a worker)


class _Target:
    """The campaign's target as a task sees it: library, objective per seed, yardstick, re-scoring."""

    def __init__(self, settings: CampaignSettings):
        self.settings = settings
        if settings.kind == "problem":
            from bt_synth.search.decision import parse_problem

            self.problem = parse_problem(settings.target)
            self.library = self.problem.library
            self.name = self.problem.name
        else:
            from bt_synth.library import load_library
            from bt_synth.scenario import load_scenario, resolve_scenario

            self.scenario = load_scenario(resolve_scenario(settings.target))
            self.mission = self.scenario.require_mission()
            self.library = load_library(self.mission.library)
            self.name = self.scenario.name

    def objective(self, seed: int) -> DecisionProblem | ScenarioObjective:
        if self.settings.kind == "problem":
            return self.problem
        from bt_synth.fitness import FitnessEvaluator
        from bt_synth.search.objective import ScenarioObjective

        evaluator = FitnessEvaluator(self.scenario, runs=self.settings.runs, seed=seed, library=self.library,
                                     time_budget=self.settings.horizon)
        return ScenarioObjective(evaluator)

    def yardstick_tree(self) -> BehaviorTree:
        if self.settings.kind == "problem":
            return self.problem.optimal_tree()
        from bt_synth.groot import read_tree_file

        return read_tree_file(self.mission.manual_tree, self.library.catalogue)

    def rescore(self, tree: BehaviorTree) -> dict:
        """The tree and the manual tree on the unseen runs (simulated even if unsafe, to count its runs)."""
        from bt_synth.fitness import FitnessEvaluator

        evaluator = FitnessEvaluator(self.scenario, runs=self.settings.unseen_runs, seed=self.settings.unseen_seed,
                                     library=self.library, time_budget=self.settings.horizon, simulate_unsafe=True)
        fitness = evaluator.evaluate(tree)
        manual = evaluator.manual()
        income = fitness.f / manual.f if math.isfinite(manual.f) and manual.f > 0 else None
        return {"runs": evaluator.runs, "seed": evaluator.seed, "f": _json_number(fitness.f),
                "manual_f": _json_number(manual.f), "income": _json_number(income),
                "statically_safe": fitness.statically_safe, "unsafe_runs": int(fitness.unsafe_runs)
                if fitness.statically_safe else evaluator.runs, "simulated_unsafe_runs": int(fitness.unsafe_runs),
                "safe": bool(fitness.safe), "M_r": _json_number(fitness.M_r), "T_r": fitness.T_r}


def tree_figures(tree: BehaviorTree, library: Library) -> dict:
    """Fig. 12 counts and Eq. 12-13 τ of one tree, from the static analysis."""
    from bt_synth.analysis import analyze, time_benefit

    analysis = analyze(tree, library)
    categories = dict(analysis.counts_by_category)
    checks = [len(a.condition_checks) for a in analysis.actions]
    taus = [a.tau.value for a in analysis.actions if a.tau.bounded]
    unbounded = sum(1 for a in analysis.actions if not a.tau.bounded)
    return {
        "nodes": analysis.node_count, "depth": analysis.depth,
        "actions": categories.get("action", 0), "conditions": categories.get("condition", 0),
        "controls": categories.get("control", 0) + categories.get("decorator", 0) + categories.get("subtree", 0),
        "checks_per_action": checks,
        "checks_mean": float(np.mean(checks)) if checks else 0.0,
        "checks_max": max(checks) if checks else 0,
        "redundant_checks": sum(count - 1 for a in analysis.actions for _, count in a.redundant_checks),
        "tau_per_action": {a.label: (round(a.tau.value, 6) if a.tau.bounded else "unbounded")
                           for a in analysis.actions},
        "tau_mean_s": float(np.mean(taus)) if taus else None,
        "tau_max_s": (max(taus) if taus else None) if not unbounded else "unbounded",
        "T_r": float(time_benefit(analysis)), "safe": bool(analysis.safe),
    }


def run_one(settings: CampaignSettings, algorithm: str, seed: int) -> dict:
    """One campaign run, as a Dask task: search, analysis, unseen re-scoring; a JSON-ready record."""
    from bt_synth.groot import write_tree
    from bt_synth.search import synthesize

    started = time.perf_counter()
    target = _Target(settings)
    start = [target.yardstick_tree()] if settings.start == "manual" else []
    result = synthesize(target.library, target.objective(seed), algorithm=algorithm, budget=settings.budget,
                        seed=seed, settings=SearchSettings(), start=start)
    search = result.to_dict()
    provenance = {"algorithm": algorithm, "seed": seed, "budget": settings.budget,
                  "evaluations": result.evaluations, "stop": result.stop, settings.kind: target.name,
                  "f": float(result.evaluation.f),
                  "income": "none" if result.evaluation.income is None else float(result.evaluation.income),
                  "version": settings.version}
    record = {
        "format": FORMAT, "settings": settings.to_dict(), "algorithm": algorithm, "seed": seed,
        "target": target.name, "search": search,
        "tree_xml": write_tree(result.tree, target.library.catalogue, provenance=provenance),
        "figures": tree_figures(result.tree, target.library),
    }
    if settings.kind == "scenario":
        record["unseen"] = target.rescore(result.tree)
    record["wall_s"] = round(time.perf_counter() - started, 3)
    return record


def yardstick_figures(settings: CampaignSettings) -> dict:
    """The yardstick tree's Fig. 12 counts and τ (for the reference rows of results.md)."""
    target = _Target(settings)
    return tree_figures(target.yardstick_tree(), target.library)


# --------------------------------------------------------------------------- storage


def run_name(algorithm: str, seed: int) -> str:
    return f"{algorithm}-{seed}"


class RunStore:
    """`DIR/runs/<algorithm>-<seed>.json` (+ .xml), each written atomically; settings checked on read."""

    def __init__(self, directory: Path, settings: CampaignSettings):
        self.directory = Path(directory)
        self.settings = settings
        self.runs = self.directory / RUNS_DIR

    def open(self) -> None:
        """Make the directories and check (or write) campaign.json: refuse a campaign of other settings."""
        if self.directory.exists() and not self.directory.is_dir():
            raise InputError("exists and is not a directory", str(self.directory))
        if not self.directory.parent.is_dir():
            raise InputError(f"cannot make the campaign directory: {self.directory.parent} does not exist",
                             str(self.directory))
        self.runs.mkdir(parents=True, exist_ok=True)
        path = self.directory / CAMPAIGN_FILE
        if path.exists():
            self._check(self._read(path).get("settings"), path)
        else:
            write_text_atomic(path, json.dumps({"format": FORMAT, "settings": self.settings.to_dict()},
                                               indent=2) + "\n")

    def path(self, algorithm: str, seed: int) -> Path:
        return self.runs / f"{run_name(algorithm, seed)}.json"

    def load(self, algorithm: str, seed: int) -> dict | None:
        """The stored run, None if there is none; InputError if it was made with other settings."""
        path = self.path(algorithm, seed)
        if not path.exists():
            return None
        record = self._read(path)
        self._check(record.get("settings"), path)
        if record.get("algorithm") != algorithm or record.get("seed") != seed:
            raise InputError(f"holds run {record.get('algorithm')}-{record.get('seed')}, not "
                             f"{run_name(algorithm, seed)}", str(path))
        return record

    def save(self, record: dict) -> None:
        name = run_name(record["algorithm"], record["seed"])
        write_text_atomic(self.runs / f"{name}.xml", record["tree_xml"])
        write_text_atomic(self.runs / f"{name}.json", json.dumps(record, indent=1) + "\n")

    def _check(self, stored: Any, path: Path) -> None:
        wanted = self.settings.to_dict()
        if not isinstance(stored, dict):
            raise InputError("has no campaign settings; not a run of bt-synth compare", str(path))
        for key, value in wanted.items():
            if stored.get(key) != value:
                shown = {"content": "the scenario/library/tree files' content", "search_settings":
                         "the search settings", "code": "the code (bt_synth sources or simulator)"}.get(key, key)
                raise InputError(f"was made with other settings ({shown}: {_short(stored.get(key))} there, "
                                 f"{_short(value)} now); refused rather than mixed in: use another --out, or "
                                 f"delete {self.directory} to start over", str(path))

    @staticmethod
    def _read(path: Path) -> dict:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise InputError(f"cannot read a stored run ({err}); delete it to redo that run", str(path)) from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InputError(f"is not a campaign file of format {FORMAT}; delete it to redo that run", str(path))
        return data


# --------------------------------------------------------------------------- the campaign


@dataclass
class CampaignReport:
    directory: Path
    settings: CampaignSettings
    algorithms: list[str]
    seeds: list[int]
    reused: int
    ran: int
    failed: list[tuple[str, str]]
    records: list[dict]
    wall_s: float

    @property
    def complete(self) -> bool:
        return not self.failed and len(self.records) == len(self.algorithms) * len(self.seeds)


class CampaignInterrupted(Exception):
    def __init__(self, stored: int, total: int, directory: Path):
        super().__init__(f"interrupted: {stored} of {total} runs are stored in {directory / RUNS_DIR}; "
                         "run the same command again to resume")


@contextlib.contextmanager
def dask_client(*, jobs: int | None, scheduler: str | None) -> Iterator[Any]:
    """A Dask client: on an existing scheduler, or on a LocalCluster of `jobs` single-threaded processes."""
    from distributed import Client

    from bt_synth.parallel import close_quietly, start_local_cluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="15s")
        except (OSError, TimeoutError, ValueError) as err:
            raise InputError(f"cannot reach the Dask scheduler: {err}", scheduler) from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = start_local_cluster(jobs or os.cpu_count() or 1)
    try:
        client = Client(cluster)
    except BaseException:
        cluster.close()
        raise
    try:
        yield client
    finally:
        close_quietly(client, cluster)


def run_campaign(settings: CampaignSettings, *, algorithms: Sequence[str], seeds: Sequence[int], out: Path,
                 jobs: int | None = None, scheduler: str | None = None,
                 progress: Callable[[int, int], Any] | None = None) -> CampaignReport:
    """Run (or resume) the campaign, store every run, write the results; see the module docstring.

    `progress(total, done)` makes a progress object with `finished(name)` and `close()`.
    """
    started = time.perf_counter()
    out = Path(out)
    if settings.kind == "scenario" and settings.unseen_seed in seeds:
        raise InputError(f"seed {settings.unseen_seed} is the unseen runs' seed; its runs would not be unseen",
                         "--seeds")
    store = RunStore(out, settings)
    store.open()
    wanted = [(a, s) for a in algorithms for s in seeds]
    records: dict[tuple[str, int], dict] = {}
    for algorithm, seed in wanted:
        stored = store.load(algorithm, seed)
        if stored is not None:
            records[(algorithm, seed)] = stored
    reused = len(records)
    missing = [key for key in wanted if key not in records]
    failed: list[tuple[str, str]] = []
    bar = progress(len(wanted), reused) if progress is not None else None
    try:
        if missing:
            from distributed import as_completed

            with dask_client(jobs=jobs, scheduler=scheduler) as client:
                # seed by seed (every algorithm's seed 0 first), so a campaign stopped early is balanced
                order = sorted(missing, key=lambda key: (seeds.index(key[1]), algorithms.index(key[0])))
                futures = {client.submit(run_one, settings, a, s, pure=False, retries=0, priority=-k,
                                         key=f"compare-{run_name(a, s)}-{os.getpid()}-{time.time_ns()}"): (a, s)
                           for k, (a, s) in enumerate(order)}
                try:
                    for future in as_completed(futures):
                        key = futures[future]
                        if future.status == "error":
                            failed.append((run_name(*key), _one_line(future.exception())))
                        else:
                            record = future.result()
                            store.save(record)
                            records[key] = record
                        if bar is not None:
                            bar.finished(run_name(*key))
                except KeyboardInterrupt:
                    client.cancel(list(futures))
                    raise CampaignInterrupted(len(records), len(wanted), out) from None
    finally:
        if bar is not None:
            bar.close()
    ordered = [records[key] for key in wanted if key in records]
    report = CampaignReport(directory=out, settings=settings, algorithms=list(algorithms), seeds=list(seeds),
                            reused=reused, ran=len(missing) - len(failed), failed=failed, records=ordered,
                            wall_s=time.perf_counter() - started)
    write_results(report)
    return report


# --------------------------------------------------------------------------- results


def evaluations_to(record: Iterable[dict], level: float) -> int | None:
    """The first evaluation after which the best income is at least `level` (None: never)."""
    for point in record:
        income = point.get("best_income")
        if isinstance(income, (int, float)) and math.isfinite(income) and income >= level - 1e-12:
            return int(point["evaluations"])
    return None


def quartiles(values: list[float]) -> tuple[float, float, float]:
    """25th percentile, median and 75th percentile; an unsafe run's -inf pulls a quartile to -inf, not NaN."""
    with np.errstate(invalid="ignore"):
        q = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    q = np.where(np.isnan(q), -np.inf, q)
    return float(q[0]), float(q[1]), float(q[2])


def final_income(record: dict) -> float | None:
    """Scenario: the best tree's income on the unseen runs; problem: its f / optimum."""
    if "unseen" in record:
        value = record["unseen"]["income"]
    else:
        value = record["search"]["income"]
    return value if isinstance(value, (int, float)) else (-math.inf if value == "-inf" else None)


def csv_row(record: dict) -> dict:
    search, figures, unseen = record["search"], record["figures"], record.get("unseen", {})
    curve = search["convergence"]
    row = {
        "algorithm": record["algorithm"], "seed": record["seed"], "budget": search["budget"],
        "evaluations": search["evaluations"], "cache_hits": search["cache_hits"], "stop": search["stop"],
        "f": search["f"], "income": search["income"], "safe": search["safe"], "final_income": final_income(record),
        "unseen_f": unseen.get("f"), "unseen_manual_f": unseen.get("manual_f"),
        "unseen_unsafe_runs": unseen.get("unsafe_runs"), "unseen_runs": unseen.get("runs"),
        "evals_to_0.95": evaluations_to(curve, 0.95), "evals_to_1.0": evaluations_to(curve, 1.0),
        "wall_s": record["wall_s"], "fitness_s": search["fitness_time_s"],
    }
    for key in ("nodes", "actions", "conditions", "controls", "depth", "checks_mean", "checks_max",
                "redundant_checks", "tau_mean_s", "tau_max_s", "T_r"):
        row[key] = figures[key]
    return row


def write_results(report: CampaignReport) -> None:
    from bt_synth.convergence_plot import counted, income_curve, plot_convergence

    out = report.directory
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for record in report.records:
        writer.writerow({k: _csv_value(v) for k, v in csv_row(record).items()})
    write_text_atomic(out / CSV_FILE, buffer.getvalue())
    write_text_atomic(out / MD_FILE, format_markdown(report))
    curves = {a: [income_curve(r["search"]["convergence"], report.settings.budget)
                  for r in report.records if r["algorithm"] == a] for a in report.algorithms}
    s = report.settings
    what = f"scenario {s.target}" if s.kind == "scenario" else f"decision problem {s.target}"
    runs_text = ((f", {counted(s.runs, 'run')} per evaluation" if s.runs else ", the mission's runs per evaluation")
                 if s.kind == "scenario" else "")
    plot_convergence(out / PLOT_FILE, curves, yardstick=s.yardstick,
                     title=f"{what}: best income on the search's own evaluations, "
                           f"{counted(len(report.seeds), 'seed')}, budget {s.budget}{runs_text}")


def format_markdown(report: CampaignReport) -> str:
    s = report.settings
    by_algorithm = {a: [r for r in report.records if r["algorithm"] == a] for a in report.algorithms}
    scenario = s.kind == "scenario"
    yard = s.yardstick
    lines = [f"# Campaign: {'scenario' if scenario else 'decision problem'} `{s.target}`", ""]
    settings_text = [f"algorithms {', '.join(report.algorithms)}",
                     f"seeds {_seed_text(report.seeds)}", f"budget {s.budget} evaluations"]
    if scenario:
        settings_text += [f"{s.runs} runs per evaluation" if s.runs else "the scenario's mission.runs per evaluation",
                          f"horizon {s.horizon:g} s" if s.horizon else "the scenario's own horizon",
                          f"final income on {s.unseen_runs} unseen runs (seed {s.unseen_seed}) against the manual tree"]
        if s.start == "manual":
            settings_text.append("every search started from the manual tree (--start manual)")
    else:
        settings_text.append("income = f / optimum f (the optimal tree scores 1.0)")
    lines.append("Settings: " + "; ".join(settings_text) + f". bt_synth {s.version}.")
    lines.append(f"Runs: {len(report.records)} of {len(report.algorithms) * len(report.seeds)} stored "
                 f"({report.reused} reused from earlier sessions, {report.ran} run now).")
    if report.failed:
        lines.append("")
        lines.append("FAILED runs (rerun the same command to retry them):")
        lines += [f"- {name}: {why}" for name, why in report.failed]
    lines += ["", f"## Final normalised income ({'unseen runs, f / f_manual' if scenario else 'f / optimum'})", "",
              "| algorithm | runs | median | IQR (25th-75th) | min | max | runs >= 1.0 |",
              "|---|---|---|---|---|---|---|"]
    for a, records in by_algorithm.items():
        values = [v for v in (final_income(r) for r in records) if v is not None]
        if not values:
            lines.append(f"| {a} | {len(records)} | - | - | - | - | - |")
            continue
        q25, med, q75 = quartiles(values)
        lines.append(f"| {a} | {len(records)} | {_f(med)} | {_f(q25)}-{_f(q75)} | {_f(min(values))} | "
                     f"{_f(max(values))} | {sum(v >= 1.0 - 1e-12 for v in values)}/{len(values)} |")
    lines += ["", f"## Evaluations to reach 0.95 and 1.0 of the {yard} (search income)", "",
              "Median over all runs, a run that never reached the level counting as never (so the median is "
              "'never' when fewer than half reached it); in brackets the median of the runs that reached it.", "",
              "| algorithm | to 0.95: median | reached | to 1.0: median | reached |", "|---|---|---|---|---|"]
    for a, records in by_algorithm.items():
        cells = [a]
        for level in TARGET_LEVELS:
            hits = [evaluations_to(r["search"]["convergence"], level) for r in records]
            cells += [_median_to(hits), f"{sum(h is not None for h in hits)}/{len(hits)}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += _against_best_baseline(by_algorithm, yard)
    lines += ["", "## Cost", "", "| algorithm | evaluations (median) | stopped early | wall time per run, median [s] | "
              "fitness time, median [s] | wall time, all runs [s] |", "|---|---|---|---|---|---|"]
    for a, records in by_algorithm.items():
        if not records:
            continue
        early = sum(r["search"]["stop"] != "budget" for r in records)
        lines.append(f"| {a} | {_f(np.median([r['search']['evaluations'] for r in records]), 0)} | "
                     f"{early}/{len(records)} | {_f(np.median([r['wall_s'] for r in records]), 1)} | "
                     f"{_f(np.median([r['search']['fitness_time_s'] for r in records]), 1)} | "
                     f"{_f(sum(r['wall_s'] for r in records), 1)} |")
    yardstick = yardstick_figures(s)
    lines += ["", "## Tree size and condition checks per action path (paper Fig. 12)", "",
              "Medians over the best trees; condition checks are the conditions judged on the worst-case way from "
              "the root to an action; redundant ones are judged twice with the same ports.", "",
              "| algorithm | nodes | actions | conditions | controls | depth | checks per action (mean) | "
              "checks (max) | redundant checks |", "|---|---|---|---|---|---|---|---|---|"]
    rows = [(a, [r["figures"] for r in records]) for a, records in by_algorithm.items()]
    rows.append((f"*{yard}*", [yardstick]))
    for name, figures in rows:
        if not figures:
            continue
        cells = [name] + [_f(np.median([f[k] for f in figures]), 0 if k != "checks_mean" else 2)
                          for k in ("nodes", "actions", "conditions", "controls", "depth", "checks_mean",
                                    "checks_max", "redundant_checks")]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Time limit τ per action (paper Eq. 12-13) and T_r", "",
              "τ is the worst-case time from the tick entering the root until the action executes; medians over "
              "the best trees of each tree's mean and largest τ.", "",
              "| algorithm | τ mean [s] | τ max [s] | T_r |", "|---|---|---|---|"]
    for name, figures in rows:
        if not figures:
            continue
        lines.append(f"| {name} | {_median_number([f['tau_mean_s'] for f in figures])} | "
                     f"{_median_number([f['tau_max_s'] for f in figures])} | "
                     f"{_f(np.median([f['T_r'] for f in figures]), 4)} |")
    lines += ["", "## Safety of the best trees", ""]
    if scenario:
        lines += [f"Every best tree on each of the {s.unseen_runs} unseen runs (a collision or leaving the area is "
                  "unsafe; a statically unsafe tree counts every run as unsafe).", "",
                  "| algorithm | trees statically safe | unsafe unseen runs | trees safe in every unseen run |",
                  "|---|---|---|---|"]
        for a, records in by_algorithm.items():
            unseen = [r["unseen"] for r in records]
            runs_total = sum(u["runs"] for u in unseen)
            lines.append(f"| {a} | {sum(u['statically_safe'] for u in unseen)}/{len(unseen)} | "
                         f"{sum(u['unsafe_runs'] for u in unseen)}/{runs_total} | "
                         f"{sum(u['safe'] for u in unseen)}/{len(unseen)} |")
        all_safe = all(r["unseen"]["safe"] for r in report.records)
        lines += ["", f"Every best tree safe in every unseen run: {'yes' if all_safe else 'NO'}."]
    else:
        lines += ["A decision problem has no hazards; statically safe best trees per algorithm: " + ", ".join(
            f"{a} {sum(r['figures']['safe'] for r in records)}/{len(records)}" for a, records in by_algorithm.items())
            + "."]
    lines += ["", f"Files: {CSV_FILE} (one row per run), {PLOT_FILE} (median and IQR of best income against "
              f"evaluations), {RUNS_DIR}/<algorithm>-<seed>.json and .xml (each run's record and best tree).", ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------- helpers


def _against_best_baseline(by_algorithm: dict[str, list[dict]], yard: str, proposed: str = "mcts-qpso") -> list[str]:
    """MCTS-QPSO's median evaluations to each level against the best (lowest) baseline median."""
    baselines = [a for a in by_algorithm if a != proposed and by_algorithm[a]]
    if proposed not in by_algorithm or not by_algorithm[proposed] or not baselines:
        return []

    def median_to(records: list[dict], level: float) -> float:
        return float(np.median([math.inf if h is None else h for h in
                                (evaluations_to(r["search"]["convergence"], level) for r in records)]))

    lines = ["", f"## {proposed} against the best baseline", "",
             "| level | " + proposed + " median | best baseline (median) | evaluations saved |", "|---|---|---|---|"]
    for level in TARGET_LEVELS:
        ours = median_to(by_algorithm[proposed], level)
        best_name = min(baselines, key=lambda a: median_to(by_algorithm[a], level))
        best = median_to(by_algorithm[best_name], level)
        if math.isinf(ours) and math.isinf(best):
            saved = "neither reached it in half of the runs"
        elif math.isinf(ours):
            saved = f"{proposed} did not reach it in half of the runs"
        elif math.isinf(best):
            saved = "no baseline reached it in half of the runs"
        else:
            saved = f"{100.0 * (1.0 - ours / best):.0f} %"
        lines.append(f"| {level:g} x {yard} | {_f(ours, 0).replace('inf', 'never')} | {best_name} "
                     f"({_f(best, 0).replace('inf', 'never')}) | {saved} |")
    return lines


def _median_to(hits: list[int | None]) -> str:
    if not hits:
        return "-"
    median = float(np.median([math.inf if h is None else h for h in hits]))
    reached = [h for h in hits if h is not None]
    inner = f" ({_f(np.median(reached), 0)})" if reached else ""
    return ("never" if not math.isfinite(median) else _f(median, 0)) + inner


def _median_number(values: list) -> str:
    if any(v == "unbounded" for v in values):
        numbers = [math.inf if v == "unbounded" else v for v in values if v is not None]
        median = float(np.median(numbers)) if numbers else math.nan
        return "unbounded" if math.isinf(median) else _f(median, 3)
    numbers = [v for v in values if v is not None]
    return _f(np.median(numbers), 3) if numbers else "-"


def _f(value: SupportsFloat, digits: int = 3) -> str:
    value = float(value)
    if math.isinf(value):
        return "-inf" if value < 0 else "inf"
    if math.isnan(value):
        return "-"
    return f"{value:.{digits}f}"


def _seed_text(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))) and len(seeds) > 2:
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)


def _csv_value(value: object) -> object:
    if isinstance(value, float):
        if math.isinf(value):
            return "-inf" if value < 0 else "inf"
        return repr(round(value, 6))
    return "" if value is None else value


def _json_number(value: object) -> object:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, float) and math.isinf(value):
        return "-inf" if value < 0 else "inf"
    return value


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, str) else value
    return text if len(text) <= 40 else text[:16] + "..." + text[-8:]


def _one_line(error: BaseException | None) -> str:
    text = f"{type(error).__name__}: {error}" if error is not None else "unknown error"
    return " ".join(text.split())[:300]
