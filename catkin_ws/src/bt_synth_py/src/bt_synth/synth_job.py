"""One synthesis asked for from outside (the ROS action server), checked, run and reported.

The rospy `bt_synthesizer` node is a thin shell over this module: it copies
an action goal into a `SynthRequest`, calls `prepare` and `SynthJob.run`,
and copies `Progress` and `JobResult` back into action feedback and result.
Everything here is ROS-free and tested in-process.

Design choices:

- A bad request fails before any search, with one line that starts with
  the field at fault (`budget: must be at least 1, got 0`,
  `scenario: no scenario named 'x' (shipped: ...)`, `library: lib.yaml:4:
  ...`): `RequestError.field` is that field, `str(error)` the line. The
  node aborts the goal with it and stays up.
- Empty / zero goal fields mean the scenario's value (library, runs, team,
  role: the whole team; algorithm: mcts-qpso), as the action file says.
  The team must be the scenario mission's team: the fitness scores that
  team, the others run the mission's opponent trees.
- The search itself is `bt_synth.search.synth.synth_scenario`, the same
  call the CLI makes, so a goal and `bt-synth synth` with the same
  arguments write the same tree. Its files go to a directory of their own
  under the node's output directory, named after the scenario, the team
  and the seed (`coop_search_red_seed3/`: tree.xml, report.json,
  convergence.png), written atomically by synth.
- Cancelling: `run(should_stop=...)` asks `should_stop()` after every
  charged evaluation and, when it says yes, interrupts the search the way
  Ctrl-C does in the CLI; synth then writes the best tree so far, which
  comes back with `preempted` set. At least one tree has been evaluated by
  then, so a cancelled job always has a tree.
- Roles: for a scenario with roles, an empty `role` designs every role (one
  tree per role, `bt_synth.search.roles`), a named one that role only,
  the other roles fixed to the trees given to `run` (what their vehicles
  run now) or their hand-designed trees. The result then carries every
  designed role's tree with its vehicles (`JobResult.roles`); `xml` is the
  first designed role's tree and `report_path` the roles' summary
  (`roles.json`, beside one directory per role).
- Start: `start` is "manual" (the scenario's hand-designed tree), a tree
  file, or empty (the search begins from nothing, as the paper's does);
  the start tree is evaluated first and is the search's first incumbent,
  as with `bt-synth synth --start`. It is read when the request is
  checked, so a bad file fails the goal before any search. A scenario
  with roles starts every role from its own hand-designed tree, so a
  start there is refused.
- Progress: after every charged evaluation the evaluations made, the best
  f and its income, and an ETA from the mean rate so far (wall seconds per
  evaluation times the evaluations left).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from bt_synth.errors import InputError
from bt_synth.search import ALGORITHMS, RecordPoint

DEFAULT_ALGORITHM = "mcts-qpso"


class RequestError(Exception):
    """A request field that cannot be served: `field` and a one-line reason."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


@dataclass(frozen=True)
class SynthRequest:
    """The goal of a synthesis (the fields of `bt_synth_py/Synthesize.action`)."""

    scenario: str
    library: str = ""
    algorithm: str = ""
    budget: int = 0
    seed: int = 0
    runs: int = 0
    team: str = ""
    role: str = ""
    start: str = ""           # manual, a tree file, or empty: from nothing


@dataclass(frozen=True)
class Progress:
    """What the search has done so far (action feedback)."""

    evaluations: int
    best_f: float
    best_income: float        # NaN when the scenario has no normalised income
    eta: float                # s of wall time left at the mean rate so far


@dataclass(frozen=True)
class JobResult:
    """What a finished (or cancelled) job produced (action result)."""

    xml: str
    tree_path: str
    report_path: str
    f: float
    income: float             # NaN when there is none
    safe: bool
    evaluations: int
    stop: str                 # budget | target | converged | interrupted
    seconds: float
    vehicles: tuple[str, ...]  # who runs the tree: the team's (or the role's) vehicles
    preempted: bool
    roles: tuple = ()          # ((role, xml, vehicles), ...) of the roles designed; () without roles


@dataclass
class SynthJob:
    """A checked request, ready to run (made by `prepare`)."""

    request: SynthRequest
    scenario_path: Path
    scenario_name: str
    library_path: Path | None
    algorithm: str
    team: str
    vehicles: tuple[str, ...]
    out_dir: Path
    horizon: float | None
    roles: dict[str, tuple[str, ...]] | None = None   # role -> vehicles of the roles to design; None: no roles
    start: str = ""                                    # the start tree (manual or a file); "": from nothing

    def run(self, *, on_progress: Callable[[Progress], None] | None = None,
            should_stop: Callable[[], bool] | None = None, current_xml: dict | None = None) -> JobResult:
        """Search, write the tree and report, and say what was found (see the module docstring).

        `current_xml` ({role: Groot XML}) holds the trees the roles' vehicles
        run now: a role not designed by this job keeps its tree from there
        (else its hand-designed tree).
        """
        from bt_synth.search.synth import SynthInterrupted, synth_scenario

        request = self.request
        started = time.monotonic()

        def on_record(point: RecordPoint) -> None:
            if on_progress is not None:
                on_progress(progress_of(point, request.budget))
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt          # synth's interrupt path: the best tree so far is written

        role_trees = self._fixed_role_trees(current_xml or {})
        preempted = False
        try:
            report = synth_scenario(str(self.scenario_path), out_dir=self.out_dir, algorithm=self.algorithm,
                                    budget=request.budget, seed=request.seed, library=self.library_path,
                                    runs=request.runs or None, horizon=self.horizon, on_record=on_record,
                                    role=request.role or None, role_trees=role_trees,
                                    start=(self.start,) if self.start else ())
        except SynthInterrupted as stop:
            report, preempted = stop.report, True
        if self.roles is not None:
            return self._roles_result(report, started, preempted)
        result = report.result
        ev = result.evaluation
        tree_path = Path(report.output)
        return JobResult(xml=tree_path.read_text(encoding="utf-8"), tree_path=str(tree_path),
                         report_path=str(self.out_dir / "report.json"), f=float(ev.f),
                         income=math.nan if ev.income is None else float(ev.income), safe=bool(ev.safe),
                         evaluations=result.evaluations, stop=result.stop,
                         seconds=time.monotonic() - started, vehicles=self.vehicles, preempted=preempted)


    def _fixed_role_trees(self, current_xml: dict) -> dict:
        """The trees of the roles this job does not design, read from `current_xml` (bad XML: InputError)."""
        if self.roles is None:
            return {}
        from bt_synth.groot import read_tree_text
        from bt_synth.library import load_library
        from bt_synth.scenario import load_scenario

        fixed = {r: xml for r, xml in current_xml.items() if r not in self.roles}
        if not fixed:
            return {}
        library = load_library(self.library_path or load_scenario(self.scenario_path).require_mission().library)
        return {r: read_tree_text(xml, library.catalogue) for r, xml in fixed.items()}

    def _roles_result(self, report, started: float, preempted: bool) -> JobResult:
        ev = report.result.evaluation
        assert self.roles is not None       # a roles report comes from a job with roles
        roles = tuple((role, Path(path).read_text(encoding="utf-8"), self.roles[role])
                      for role, path in report.outputs.items())
        return JobResult(xml=roles[0][1], tree_path=report.outputs[roles[0][0]],
                         report_path=str(self.out_dir / "roles.json"), f=float(ev.f),
                         income=math.nan if ev.income is None else float(ev.income), safe=bool(ev.safe),
                         evaluations=sum(stage.result.evaluations for stage in report.stages),
                         stop=report.result.stop, seconds=time.monotonic() - started,
                         vehicles=tuple(v for _, _, vehicles in roles for v in vehicles), preempted=preempted,
                         roles=roles)


def progress_of(point: RecordPoint, budget: int) -> Progress:
    """The feedback for a record point of a search with `budget` evaluations."""
    done = max(point.evaluations, 1)
    eta = point.elapsed / done * max(budget - point.evaluations, 0)
    income = math.nan if point.best_income is None else float(point.best_income)
    return Progress(evaluations=point.evaluations, best_f=float(point.best_f), best_income=income, eta=eta)


def prepare(request: SynthRequest, *, output_dir: Path | str, horizon: float | None = None) -> SynthJob:
    """Check every field of `request` and say where its files go; RequestError names the first bad field."""
    from bt_synth.library import load_library
    from bt_synth.scenario import load_scenario, resolve_scenario

    if not request.scenario.strip():
        raise RequestError("scenario", "empty: give a shipped scenario name or a scenario file")
    algorithm = request.algorithm or DEFAULT_ALGORITHM
    if algorithm not in ALGORITHMS:
        raise RequestError("algorithm", f"unknown algorithm '{algorithm}'; choose one of {', '.join(ALGORITHMS)}")
    if request.budget < 1:
        raise RequestError("budget", f"must be at least 1 evaluation, got {request.budget}")
    if request.seed < 0:
        raise RequestError("seed", f"must be >= 0, got {request.seed}")
    if request.runs < 0:
        raise RequestError("runs", f"must be at least 1 (0: the scenario's), got {request.runs}")
    if horizon is not None and not (math.isfinite(horizon) and horizon > 0):
        raise RequestError("horizon", f"must be a positive number of seconds, got {horizon}")
    try:
        scenario = load_scenario(resolve_scenario(request.scenario))
        mission = scenario.require_mission()
    except InputError as err:
        raise RequestError("scenario", _one_line(err)) from None
    library_path = None
    if request.library:
        library_path = Path(request.library)
        try:
            load_library(library_path)
        except InputError as err:
            raise RequestError("library", _one_line(err)) from None
    team = request.team or mission.team
    if team != mission.team:
        raise RequestError("team", f"scenario {scenario.name} designs team '{mission.team}' (its mission.team); "
                                   f"'{team}' runs the mission's opponent tree" if team in scenario.teams else
                           f"no team '{team}' in scenario {scenario.name} (teams: {', '.join(scenario.teams)})")
    if request.role and not mission.roles:
        raise RequestError("role", f"scenario {scenario.name} declares no roles; leave role empty for the "
                                   "whole team")
    if request.role and request.role not in mission.roles:
        raise RequestError("role", f"no role '{request.role}' in scenario {scenario.name} "
                                   f"(roles: {', '.join(mission.roles)}; empty: every role)")
    roles = None
    if mission.roles:
        roles = {r: mission.roles[r].vehicles for r in ([request.role] if request.role else mission.roles)}
        if request.budget < len(roles):
            raise RequestError("budget", f"{request.budget} evaluations cannot be split between the "
                                         f"{len(roles)} roles {', '.join(roles)}: give at least {len(roles)}")
    start = request.start.strip()
    if start and roles is not None:
        raise RequestError("start", f"scenario {scenario.name} designs one tree per role, each from its role's "
                                    "hand-designed tree; leave start empty")
    if start:
        from bt_synth.search.synth import read_start_trees
        try:
            read_start_trees([start], mission.manual_tree,
                             load_library(library_path if library_path is not None else mission.library))
        except InputError as err:
            raise RequestError("start", _one_line(err)) from None
    vehicles = (tuple(v for vs in roles.values() for v in vs) if roles is not None
                else tuple(v.name for v in scenario.team_vehicles(team)))
    role_word = f"_{_file_word(request.role)}" if request.role else ""
    out_dir = Path(output_dir) / f"{_file_word(scenario.name)}_{team}{role_word}_seed{request.seed}"
    if not Path(output_dir).is_dir():
        raise RequestError("output_dir", f"{output_dir} is not a directory")
    return SynthJob(request=request, scenario_path=Path(scenario.path), scenario_name=scenario.name,
                    library_path=library_path, algorithm=algorithm, team=team, vehicles=vehicles,
                    out_dir=out_dir, horizon=horizon, roles=roles, start=start)


def _one_line(err: Exception) -> str:
    return " ".join(str(err).split())


def _file_word(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text) or "scenario"
