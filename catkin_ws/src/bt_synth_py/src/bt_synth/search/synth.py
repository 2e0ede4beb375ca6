"""`bt-synth synth`: design a tree for a scenario and write it as Groot XML.

The command's work, ROS-free and testable in-process: load the scenario
(and its library, or the one given), make the scenario's fitness evaluator
(`runs` seeded runs, optionally a shorter simulated horizon for a quick
look), run one search algorithm with an evaluation budget, check the best
tree against the library's catalogue and write it atomically as
BehaviorTree.CPP v4 XML with its TreeNodesModel. The report says what the
tree scored (f and its components, safety, normalised income), what the
search cost (evaluations of the budget, cache hits, time in the fitness
and in the search) and how the best f grew.

Roles: for a mission with roles the command designs one tree per role
(`bt_synth.search.roles`: coordinate-wise, the budget split between the
roles) and writes one file per role: `-o out.xml` gives `out.<role>.xml`,
`--out DIR` gives `DIR/<role>/` (tree.xml, report.json, convergence.png);
`role` designs that role only, the others fixed to `role_trees` (or their
hand-designed trees). The report is then a `RolesReport`.

Seeds: `seed` drives the search; the rollouts use `rollout_seed` (the same
number unless given), so one seed fixes the whole run and the same command
writes the same file.

Start trees: `start` names trees the search begins from ("manual": the
scenario's hand-designed tree; or tree files), read back into designs of
the search space and evaluated first (`bt_synth.search.synthesize`), so
the search improves a known-good design; one the space cannot express is
skipped with a note. With no start the search begins from nothing, as the
paper's does.

For people: `on_record` feeds a progress bar; `target_income` ends the
search once the best tree reaches that normalised income; the tree file
carries a provenance comment (algorithm, seeds, budget, evaluations, f,
income, why it stopped, version; nothing time-dependent, so the bytes
repeat); `out_dir` receives `tree.xml`, `report.json` (settings, seeds,
package versions, fitness components, counters, wall time, the convergence
record) and `convergence.png`. A KeyboardInterrupt during the search
(Ctrl-C, or SIGTERM turned into one by the CLI) still writes all of that
for the best tree so far, with further interrupts held off while writing,
and comes out as `SynthInterrupted` carrying the report.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import platform
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bt_synth.atomic import write_text_atomic
from bt_synth.errors import InputError
from bt_synth.groot import check_tree, write_tree_file
from bt_synth.search import ALGORITHMS, RecordPoint, SearchInterrupted, SearchResult, SearchSettings, synthesize
from bt_synth.search.objective import ScenarioObjective
from bt_synth.search.roles import SUMMARY_FILE, RolesReport, StageInterrupted, design_roles, role_outputs

if TYPE_CHECKING:                                  # the rollout stack is imported when a search runs
    from bt_synth.fitness import FitnessEvaluator
    from bt_synth.library import Library
    from bt_synth.nodes import NodeCatalogue
    from bt_synth.scenario import Scenario
    from bt_synth.tree import BehaviorTree

TREE_FILE, REPORT_FILE, PLOT_FILE = "tree.xml", "report.json", "convergence.png"
VERSIONED_PACKAGES = ("bt_synth", "numpy", "PyYAML", "matplotlib", "tqdm")


class SynthInterrupted(Exception):
    """The search was interrupted; `report` describes the best tree so far, already written."""

    def __init__(self, report: SynthReport | RolesReport) -> None:
        super().__init__(f"interrupted after {report.result.evaluations} evaluations")
        self.report = report


@dataclass
class SynthReport:
    scenario: str
    library: str
    output: str
    runs: int
    horizon: float
    rollout_seed: int
    weights: tuple[float, float]
    manual_f: float
    income_note: str
    result: SearchResult
    settings: SearchSettings = field(default_factory=SearchSettings)
    out_dir: str | None = None
    role: str = ""                 # the role the tree is for ("": the whole team)
    start: tuple[str, ...] = ()    # the start trees named (--start), in order

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
               "scenario": self.scenario, "library": self.library, "output": self.output, "runs": self.runs,
               "horizon_s": self.horizon, "rollout_seed": self.rollout_seed,
               "weights": {"task": self.weights[0], "time": self.weights[1]},
               "manual_f": _number(self.manual_f)}
        if self.role:
            out["role"] = self.role
        if self.start:
            out["start"] = list(self.start)
        out.update(self.result.to_dict())
        out["nodes"] = self.result.tree.root.size()
        if self.income_note:
            out["notes"] = out["notes"] + [self.income_note]
        return out

    def full_dict(self) -> dict:
        """`to_dict` plus the search settings and package versions: what report.json holds."""
        out = {"command": "bt-synth synth", "versions": package_versions(),
               "search_settings": _json_ready(dataclasses.asdict(self.settings))}
        out.update(self.to_dict())
        return out

    def provenance(self) -> dict:
        """The fields of the tree file's provenance comment (nothing time-dependent)."""
        r = self.result
        role = {"role": self.role} if self.role else {}
        if self.start:
            role["start"] = ",".join(Path(name).name for name in self.start)
        return {**role, "algorithm": r.algorithm, "seed": r.seed, "rollout_seed": self.rollout_seed, "budget": r.budget,
                "evaluations": r.evaluations, "stop": r.stop, "scenario": self.scenario, "library": self.library,
                "runs": self.runs, "horizon_s": float(self.horizon), "f": float(r.evaluation.f),
                "income": "none" if r.evaluation.income is None else float(r.evaluation.income),
                "version": package_versions()["bt_synth"]}

    def format_text(self) -> str:
        r = self.result
        ev = r.evaluation
        c = ev.components
        w_task, w_time = self.weights
        root = r.tree.root
        role = f" role {self.role}" if self.role else ""
        lines = [f"{r.algorithm} on {self.scenario}{role} (library {self.library}), budget {r.budget}, seed {r.seed}; "
                 f"{self.runs} run{'' if self.runs == 1 else 's'} of {self.horizon:g} s per evaluation "
                 f"(rollout seed {self.rollout_seed})",
                 f"  best tree written to {self.output}: {root.size()} nodes, depth {root.depth()}"]
        if "M_r" in c:
            lines.append(f"  f = {w_task:g}*M_r + {w_time:g}*T_r + S_r = {_text(ev.f)}   "
                         f"(M_r {_text(c['M_r'])}, T_r {_text(c['T_r'])}, S_r {_text(c['S_r'])})")
        else:
            lines.append(f"  f = {_text(ev.f)}")
        if ev.safe:
            lines.append(f"  safe: statically safe, 0 of {self.runs} runs unsafe")
        elif c.get("statically_safe") is False:
            lines.append("  UNSAFE: unguarded " + ", ".join(c.get("unguarded", [])))
        else:
            lines.append(f"  UNSAFE: {c.get('unsafe_runs', '?')} of {self.runs} runs had a collision or "
                         "left the area (or came within the mission's safety margin)")
        if ev.income is not None:
            lines.append(f"  normalised income f / f_manual = {_text(ev.income)}   (manual tree f = "
                         f"{_text(self.manual_f)})")
        elif self.income_note:
            lines.append(f"  {self.income_note}")
        lines.append(f"  evaluations {r.evaluations} of {r.budget}, cache hits {r.cache_hits}; {_stop_text(r)}")
        lines.append(f"  time {r.elapsed:.2f} s (fitness {r.fitness_seconds:.2f} s, search {r.search_seconds:.2f} s)")
        if r.stats:
            lines.append("  " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in r.stats.items()))
        marks = _milestones(r)
        if marks:
            lines.append("  best f after " + ", ".join(f"{n} evaluations: {_text(f)}" for n, f in marks))
        for note in r.notes:
            lines.append(f"  note: {note}")
        if self.out_dir:
            lines.append(f"  report and convergence plot in {self.out_dir}/ ({REPORT_FILE}, {PLOT_FILE})")
        return "\n".join(lines)


def synth_scenario(scenario: str, *, output: Path | str | None = None, out_dir: Path | str | None = None,
                   algorithm: str = "mcts-qpso", budget: int, seed: int = 0, library: Path | str | None = None,
                   runs: int | None = None, horizon: float | None = None, rollout_seed: int | None = None,
                   settings: SearchSettings | None = None, target_income: float | None = None,
                   on_record: Callable[[RecordPoint], None] | None = None, jobs: int | None = 1,
                   scheduler: str | None = None, role: str | None = None,
                   role_trees: dict[str, BehaviorTree] | None = None,
                   start: Sequence[str | Path] = ()) -> SynthReport | RolesReport:
    """Run the search for a scenario and write the best tree (see the module docstring).

    The tree goes to `output` and/or `out_dir`/tree.xml (at least one is
    needed); `out_dir` is made if its parent exists. `jobs` worker
    processes evaluate the search's batches (None: every core; 1: in this
    process), or the workers of the Dask `scheduler` at that address
    (`bt_synth.parallel`); the tree found is the same either way.
    """
    from bt_synth.library import load_library
    from bt_synth.parallel import EvaluatorSpec, make_evaluator
    from bt_synth.scenario import load_scenario, resolve_scenario

    if algorithm not in ALGORITHMS:
        raise InputError(f"unknown algorithm '{algorithm}'; choose one of {', '.join(ALGORITHMS)}")
    if budget < 1:
        raise InputError(f"the evaluation budget must be at least 1, got {budget}")
    if runs is not None and runs < 1:
        raise InputError(f"runs must be at least 1, got {runs}")
    if horizon is not None and not (math.isfinite(horizon) and horizon > 0):
        raise InputError(f"the horizon must be a positive number of seconds, got {horizon}")
    if target_income is not None and not math.isfinite(target_income):
        raise InputError(f"the target income must be a finite number, got {target_income}")
    if output is None and out_dir is None:
        raise InputError("say where to write the tree: an output file (-o) or an output directory (--out)")
    if jobs is not None and jobs < 1:
        raise InputError(f"jobs must be at least 1, got {jobs}")
    check_destinations(output, out_dir)
    scenario_path = resolve_scenario(scenario)
    loaded = load_scenario(scenario_path)
    mission = loaded.require_mission()
    library_path = Path(library) if library is not None else mission.library
    lib = load_library(library_path)
    rollout_seed = seed if rollout_seed is None else rollout_seed
    if role and not mission.roles:
        raise InputError(f"role '{role}': scenario '{loaded.name}' declares no roles")
    if start and mission.roles:
        raise InputError(f"--start: scenario '{loaded.name}' designs one tree per role, each starting from its "
                         "role's hand-designed tree (or the role trees given); a start tree applies to a team's tree")
    start_trees = read_start_trees(start, mission.manual_tree, lib)
    if mission.roles:
        if role and role not in mission.roles:
            raise InputError(f"role '{role}': not a role of scenario '{loaded.name}' "
                             f"(roles: {', '.join(mission.roles)})")
        return _synth_roles(loaded, lib, scenario_path, library_path, output=output, out_dir=out_dir,
                            algorithm=algorithm, budget=budget, seed=seed, runs=runs, horizon=horizon,
                            rollout_seed=rollout_seed, settings=settings, target_income=target_income,
                            on_record=on_record, jobs=jobs, scheduler=scheduler, role=role or None,
                            role_trees=role_trees or {})
    spec = EvaluatorSpec(scenario=str(scenario_path), library=str(library_path), runs=runs, seed=rollout_seed,
                         time_budget=horizon)
    evaluator = make_evaluator(spec, jobs=jobs, scheduler=scheduler)
    try:
        return _search_and_write(evaluator, lib, loaded, output=output, out_dir=out_dir, algorithm=algorithm,
                                 budget=budget, seed=seed, rollout_seed=rollout_seed, settings=settings,
                                 target_income=target_income, on_record=on_record, start=start_trees,
                                 start_names=tuple(str(x) for x in start))
    finally:
        close = getattr(evaluator, "close", None)
        if close is not None:
            close()


def _synth_roles(loaded: Scenario, lib: Library, scenario_path: Path, library_path: Path | str, *,
                 output: Path | str | None, out_dir: Path | str | None, algorithm: str, budget: int, seed: int,
                 runs: int | None, horizon: float | None, rollout_seed: int, settings: SearchSettings | None,
                 target_income: float | None, on_record: Callable[[RecordPoint], None] | None,
                 jobs: int | None, scheduler: str | None, role: str | None,
                 role_trees: dict[str, BehaviorTree]) -> RolesReport:
    """One tree per role (`bt_synth.search.roles`), each stage searched and written like a team's tree."""
    from bt_synth.groot import read_tree_file, write_tree
    from bt_synth.parallel import EvaluatorSpec, make_evaluator

    mission = loaded.require_mission()
    unknown = sorted(set(role_trees) - set(mission.roles))
    if unknown:
        raise InputError(f"role_trees: not roles of scenario '{loaded.name}': {', '.join(unknown)}")
    start = {r: role_trees.get(r) or read_tree_file(mission.roles[r].manual_tree, lib.catalogue)
             for r in mission.roles}
    if out_dir is not None:
        Path(out_dir).mkdir(exist_ok=True)

    def run_stage(this_role: str, others: dict[str, BehaviorTree], share: int,
                  stage_record: Callable[[RecordPoint], None]) -> SynthReport:
        spec = EvaluatorSpec(scenario=str(scenario_path), library=str(library_path), runs=runs, seed=rollout_seed,
                             time_budget=horizon, role=this_role,
                             role_trees=tuple((r, write_tree(t, lib.catalogue)) for r, t in others.items()))
        evaluator = make_evaluator(spec, jobs=jobs, scheduler=scheduler)
        stage_output, stage_dir = role_outputs(this_role, output, out_dir)
        try:
            return _search_and_write(evaluator, lib, loaded, output=stage_output, out_dir=stage_dir,
                                     algorithm=algorithm, budget=share, seed=seed, rollout_seed=rollout_seed,
                                     settings=settings, target_income=target_income, on_record=stage_record,
                                     role=this_role)
        except SynthInterrupted as stop:
            raise StageInterrupted(stop.report) from None
        finally:
            close = getattr(evaluator, "close", None)
            if close is not None:
                close()

    def summary(report: SynthReport | RolesReport) -> None:
        if out_dir is not None:
            write_text_atomic(Path(out_dir) / SUMMARY_FILE, json.dumps(report.to_dict(), indent=2) + "\n")

    try:
        report = design_roles(loaded, lib, design=[role] if role else list(mission.roles), start_trees=start,
                              budget=budget, run_stage=run_stage, on_record=on_record)
    except StageInterrupted as stop:
        so_far = stop.report
        assert isinstance(so_far, RolesReport)         # design_roles hands back the design so far
        with _interrupts_held():
            summary(so_far)
        raise SynthInterrupted(so_far) from None
    summary(report)
    return report


def _search_and_write(evaluator: FitnessEvaluator, lib: Library, loaded: Scenario, *, output: Path | str | None,
                      out_dir: Path | str | None, algorithm: str, budget: int, seed: int, rollout_seed: int,
                      settings: SearchSettings | None, target_income: float | None,
                      on_record: Callable[[RecordPoint], None] | None, role: str = "",
                      start: Sequence[BehaviorTree] = (), start_names: tuple[str, ...] = ()) -> SynthReport:
    mission = loaded.require_mission()
    objective = ScenarioObjective(evaluator)
    if target_income is not None and objective.income_note:
        raise InputError(f"--target-income needs a normalised income, and there is none here: {objective.income_note}")
    settings = settings or SearchSettings()
    if out_dir is not None:
        Path(out_dir).mkdir(exist_ok=True)
    interrupted = False
    try:
        result = synthesize(lib, objective, algorithm=algorithm, budget=budget, seed=seed, settings=settings,
                            on_record=on_record, target_income=target_income, start=start)
    except SearchInterrupted as stop:
        result, interrupted = stop.result, True
    if output is not None:
        tree_file = Path(output)
    else:
        assert out_dir is not None, "synth_scenario needs an output file or directory"
        tree_file = Path(out_dir) / TREE_FILE
    report = SynthReport(scenario=loaded.name, library=lib.name or str(lib.path), output=str(tree_file),
                         runs=evaluator.runs, horizon=evaluator.time_budget, rollout_seed=rollout_seed,
                         weights=(mission.weights.task, mission.weights.time), manual_f=objective.manual.f,
                         income_note=objective.income_note, result=result, settings=settings,
                         out_dir=None if out_dir is None else str(out_dir), role=role, start=start_names)
    with _interrupts_held() if interrupted else contextlib.nullcontext():
        write_outputs(report, lib.catalogue, output=output, out_dir=out_dir)
    if interrupted:
        raise SynthInterrupted(report)
    return report


def read_start_trees(start: Sequence[str | Path], manual: Path, lib: Library) -> list[BehaviorTree]:
    """The start trees: "manual" is the scenario's hand-designed tree, anything else a tree file."""
    from bt_synth.groot import read_tree_file

    trees = []
    for item in start:
        path = manual if str(item) == "manual" else Path(item)
        if not path.is_file():
            raise InputError("no such tree file (a start tree is 'manual' or a tree file)", str(item))
        trees.append(read_tree_file(path, lib.catalogue))
    return trees


def check_destinations(output: Path | str | None, out_dir: Path | str | None) -> None:
    """Refuse destinations that cannot be written before a search of many minutes, not after it."""
    if output is not None:
        target = Path(output)
        directory = target.parent if str(target.parent) else Path(".")
        if not directory.is_dir():
            raise InputError(f"output directory {directory} does not exist", str(output))
        if target.is_dir():
            raise InputError("is a directory; give a file name for the tree (or use --out DIR)", str(output))
    if out_dir is not None:
        target = Path(out_dir)
        if target.exists() and not target.is_dir():
            raise InputError("exists and is not a directory", str(out_dir))
        if not target.exists() and not (target.parent if str(target.parent) else Path(".")).is_dir():
            raise InputError(f"cannot make the output directory: {target.parent} does not exist", str(out_dir))


def write_outputs(report: SynthReport, catalogue: NodeCatalogue, *, output: Path | str | None,
                  out_dir: Path | str | None) -> None:
    """The tree (with provenance) to `output` and/or `out_dir`, plus report.json and convergence.png there."""
    from bt_synth.convergence_plot import income_curve, plot_convergence

    result = report.result
    check_tree(result.tree, catalogue)
    provenance = report.provenance()
    if output is not None:
        write_tree_file(Path(output), result.tree, catalogue, provenance=provenance)
    if out_dir is not None:
        directory = Path(out_dir)
        write_tree_file(directory / TREE_FILE, result.tree, catalogue, provenance=provenance)
        write_text_atomic(directory / REPORT_FILE, json.dumps(report.full_dict(), indent=2) + "\n")
        record = [p.to_dict() for p in result.record]
        title = (f"{result.algorithm} on {report.scenario}, seed {result.seed}: "
                 f"{result.evaluations} of {result.budget} evaluations ({result.stop})")
        plot_convergence(directory / PLOT_FILE, {result.algorithm: [income_curve(record, result.budget)]},
                         title=title)


def package_versions() -> dict[str, str]:
    """Python and the versions of the packages a result depends on (as installed)."""
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


@contextlib.contextmanager
def _interrupts_held() -> Iterator[None]:
    """Ignore SIGINT and SIGTERM while the best-so-far files are written (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _stop_text(result: SearchResult) -> str:
    if result.stop == "target":
        return f"stopped at the target income {result.target_income:g}"
    if result.stop == "interrupted":
        return "INTERRUPTED: the best tree so far"
    if result.stop == "converged":
        return "the search stopped on its own before the budget"
    return "budget spent"


def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_json_ready(v) for v in value]
    return _number(value) if isinstance(value, float) else value


def _milestones(result: SearchResult) -> list[tuple[int, float]]:
    """Best f at about every tenth of the evaluations made (and at the last)."""
    record = result.record
    if not record:
        return []
    step = max(1, len(record) // 10)
    picks = record[step - 1::step]
    if picks[-1] is not record[-1]:
        picks.append(record[-1])
    return [(p.evaluations, p.best_f) for p in picks]


def _text(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if math.isinf(value):
            return "-inf" if value < 0 else "inf"
        if math.isnan(value):
            return "n/a"
        return f"{value:.4f}"
    return str(value)


def _number(value: float) -> float | str | None:
    if isinstance(value, float) and (math.isinf(value) or math.isnan(value)):
        return None if math.isnan(value) else ("-inf" if value < 0 else "inf")
    return value
