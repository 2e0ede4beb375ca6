"""Task reconstruction: when the team loses vehicles, re-plan its tree for the mission that is left.

The paper designs a tree for a mission, and a new one when the mission
changes. Here a change is a vehicle of the designed team disabled or lost
(no status for a while); the bt_synthesizer node watches the fleet topics
with a `MissionWatch` and, on a change, runs `reconstruct`. ROS-free.

Design choices:

- The mission that is left is a scenario of its own (`derived_scenario`):
  the original file with the lost vehicles taken out of the team, every
  survivor starting where it is now (pose and speed from its odometry),
  and the time that is left as the time budget (at least `min_horizon`).
  The simulator's C++ parser names vehicles by their place in the team,
  so a survivor may carry another name in the derived file (red_3 becomes
  red_2 when red_2 is lost); the tree is the team's, the same for every
  vehicle, so nothing depends on the names, and `renamed` records them.
  Tree, library and other-team files are written with absolute paths, so
  the derived file works from any directory. What the scenario format
  cannot say is not carried over: the area already covered, contacts
  already classified.
- Re-planning is a small-budget redesign on the derived mission
  (`synth_scenario`, the CLI's search), compared with the running tree on
  the same rollouts (same runs, seed and horizon): the redesign replaces
  the running tree only if its f is higher, so a re-plan never makes the
  team worse on the mission that is left. The search starts from scratch:
  MCTS-QPSO has no entry point for an initial design, so the running
  tree's part is to be the bar the redesign must clear.
- Roles (`mission.roles`) are not carried over: the derived mission has
  one tree for all survivors (their names change with the renaming, and a
  role may be left empty), so a re-plan of a team with roles designs one
  team tree; re-allocating roles among the survivors is not done.
- Every reconstruction gets a directory (derived scenario.yaml, tree.xml,
  report.json, convergence.png, reconstruction.json); everything is
  written atomically and seeded, so the same loss at the same poses gives
  the same tree.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import yaml

from bt_synth.atomic import write_text_atomic
from bt_synth.errors import InputError

DEFAULT_LOST_TIMEOUT = 5.0      # s of sim time without a status message after which a vehicle counts as lost
DEFAULT_MIN_HORIZON = 30.0      # s: the shortest mission a re-plan designs for


@dataclass(frozen=True)
class Pose:
    """Where a vehicle is now: ENU metres, yaw in radians, surge speed in m/s."""

    x: float
    y: float
    yaw: float
    speed: float


class MissionWatch:
    """Which vehicles of a team are still in the mission, from status messages and events.

    `status(name, alive, now)` and `disabled(name)` feed it; `changes(now)`
    returns the vehicles lost since the last call (disabled, or silent for
    more than `lost_timeout` s after having been heard), each reported once.
    """

    def __init__(self, vehicles, *, lost_timeout: float = DEFAULT_LOST_TIMEOUT):
        if not (math.isfinite(lost_timeout) and lost_timeout > 0):
            raise ValueError(f"lost_timeout must be a positive number of seconds, got {lost_timeout}")
        self.vehicles = tuple(vehicles)
        self.lost_timeout = float(lost_timeout)
        self.heard: dict[str, float] = {}
        self.lost: dict[str, str] = {}          # name -> why (disabled | silent)
        self._reported: set[str] = set()

    def status(self, name: str, alive: bool, now: float) -> None:
        if name not in self.vehicles or name in self.lost:
            return
        self.heard[name] = float(now)
        if not alive:
            self.lost[name] = "disabled"

    def disabled(self, name: str) -> None:
        if name in self.vehicles and name not in self.lost:
            self.lost[name] = "disabled"

    def changes(self, now: float) -> dict[str, str]:
        for name, last in self.heard.items():
            if name not in self.lost and now - last > self.lost_timeout:
                self.lost[name] = "silent"
        new = {n: why for n, why in self.lost.items() if n not in self._reported}
        self._reported.update(new)
        return new

    @property
    def survivors(self) -> tuple[str, ...]:
        return tuple(n for n in self.vehicles if n not in self.lost)


@dataclass(frozen=True)
class Reconstruction:
    """What a re-plan decided (also written as reconstruction.json)."""

    lost: tuple[str, ...]
    survivors: tuple[str, ...]
    renamed: dict                 # survivor name -> its name in the derived scenario
    elapsed: float                # s of mission time when the change was seen
    horizon: float                # s the re-plan designed for
    scenario_path: str            # the derived scenario
    running_f: float              # f of the running tree on the mission that is left (NaN: none given)
    redesign_f: float
    chosen: str                   # "redesign" | "running"
    xml: str                      # the tree the survivors are to run
    tree_path: str
    report_path: str
    evaluations: int
    seconds: float

    def to_dict(self) -> dict:
        out = asdict(self)
        out.pop("xml")
        for key in ("running_f", "redesign_f"):
            value = out[key]
            out[key] = None if math.isnan(value) else ("-inf" if value == -math.inf else value)
        return out


def derived_scenario(scenario, team: str, survivors: dict, *, elapsed: float,
                     min_horizon: float = DEFAULT_MIN_HORIZON) -> tuple[str, dict, float]:
    """The YAML text of the mission that is left, the survivors' new names and its time budget.

    `survivors` maps each surviving vehicle of `team` to its `Pose`, in any
    order; they keep their order in the team.
    """
    mission = scenario.require_mission()
    if team != mission.team:
        raise InputError(f"the scenario designs team '{mission.team}', not '{team}'", str(scenario.path))
    try:
        data = yaml.safe_load(Path(scenario.path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise InputError(f"cannot re-read the scenario: {err}", str(scenario.path)) from None
    members = [v.name for v in scenario.team_vehicles(team)]
    unknown = sorted(set(survivors) - set(members))
    if unknown:
        raise InputError(f"not vehicles of team {team}: {', '.join(unknown)}", str(scenario.path))
    if not survivors:
        raise InputError(f"no vehicle of team {team} is left", str(scenario.path))
    entries = data["teams"][team]["vehicles"]
    kept: list[dict] = []
    renamed: dict[str, str] = {}
    for name, entry in zip(members, entries):
        pose = survivors.get(name)
        if pose is None:
            continue
        entry = dict(entry)
        entry["start"] = [float(pose.x), float(pose.y), float(pose.yaw)]
        entry["speed"] = float(min(max(pose.speed, 0.0), scenario.vehicle(name).max_speed))
        renamed[name] = f"{team}_{len(kept)}"
        kept.append(entry)
    data["teams"][team]["vehicles"] = kept
    horizon = max(float(scenario.time_budget) - float(elapsed), float(min_horizon))
    data["time_budget"] = horizon
    data["name"] = f"{scenario.name}_reconstructed"
    data["description"] = (f"{scenario.name} after the loss of {', '.join(n for n in members if n not in survivors)} "
                           f"at {elapsed:.1f} s: the survivors from where they were")
    m = data["mission"]
    m["manual_tree"] = str(mission.manual_tree)
    m["library"] = str(mission.library)
    if mission.opponent_trees:
        m["opponent_trees"] = {t: str(p) for t, p in mission.opponent_trees.items()}
    m.pop("roles", None)          # one tree for the survivors (module docstring)
    return yaml.safe_dump(data, sort_keys=False), renamed, horizon


def reconstruct(scenario, team: str, survivors: dict, *, lost, elapsed: float, out_dir: Path | str,
                running_tree=None, budget: int, runs: int, seed: int = 0, horizon: float | None = None,
                algorithm: str = "mcts-qpso", min_horizon: float = DEFAULT_MIN_HORIZON) -> Reconstruction:
    """Re-plan the team's tree for the mission that is left (see the module docstring).

    `horizon`, if given, caps the simulated time of each rollout (a quick
    re-plan); the derived mission's own time budget is the time left.
    """
    import time

    from bt_synth.fitness import FitnessEvaluator
    from bt_synth.groot import write_tree
    from bt_synth.library import load_library
    from bt_synth.scenario import load_scenario
    from bt_synth.search.synth import synth_scenario

    started = time.monotonic()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    text, renamed, left = derived_scenario(scenario, team, survivors, elapsed=elapsed, min_horizon=min_horizon)
    path = out_dir / "scenario.yaml"
    write_text_atomic(path, text)
    derived = load_scenario(path)
    rollout_horizon = left if horizon is None else min(left, float(horizon))
    report = synth_scenario(str(path), out_dir=out_dir, algorithm=algorithm, budget=budget, seed=seed, runs=runs,
                            horizon=rollout_horizon)
    redesign_f = float(report.result.evaluation.f)
    running_f = math.nan
    chosen = "redesign"
    tree_path = Path(report.output)
    xml = tree_path.read_text(encoding="utf-8")
    if running_tree is not None:
        library = load_library(derived.require_mission().library)
        evaluator = FitnessEvaluator(derived, runs=runs, seed=seed, library=library, time_budget=rollout_horizon)
        running_f = float(evaluator.evaluate(running_tree).f)
        if not redesign_f > running_f:
            chosen = "running"
            xml = write_tree(running_tree, library.catalogue)
            tree_path = out_dir / "running_tree.xml"
            write_text_atomic(tree_path, xml)
    result = Reconstruction(lost=tuple(lost), survivors=tuple(survivors), renamed=renamed, elapsed=float(elapsed),
                            horizon=rollout_horizon, scenario_path=str(path), running_f=running_f,
                            redesign_f=redesign_f, chosen=chosen, xml=xml, tree_path=str(tree_path),
                            report_path=str(out_dir / "report.json"), evaluations=report.result.evaluations,
                            seconds=time.monotonic() - started)
    write_text_atomic(out_dir / "reconstruction.json", json.dumps(result.to_dict(), indent=2) + "\n")
    return result
