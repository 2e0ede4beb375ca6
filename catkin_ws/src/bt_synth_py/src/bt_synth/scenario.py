"""Scenario files on the Python side: the world from C++, the mission from here.

A scenario file (`catkin_ws/src/auv_dynamics_cpp/scenarios/*.yaml`, format in
that folder's FORMAT.md) describes one world: area, obstacles, sensors,
engagement, teams and vehicles, time budget, seeded randomisation. The ROS
node and the batch module read it with the C++ parser, and so does this
module: the world part is handed to `auv_world.load_scenario`, so there is
exactly one reader of world fields and Python can never accept a world the
simulator rejects (or the other way round). The parsed C++ `Scenario` is
bound into Python as it is (`Scenario.world`); no world field is copied or
retyped here.

The `mission:` section is Python-only (C++ checks only that it is a
mapping). It says how a run of the world is scored and who drives whom:

    mission:
      metric: search              # search | adversarial | tracking | hunting
      team: red                   # the team whose tree is designed and scored
      manual_tree: coop_search_manual.xml   # the yardstick (normalised income)
      opponent_trees: {blue: coop_search_blue.xml}   # every other team's tree
      control_period: 1.0         # s between two ticks of the trees
      physics_dt: 0.1             # s, rollout physics step, at most 0.5 (default: dt)
      runs: 16                    # rollouts per evaluation (default of the CLI)
      weights: {task: 1.0, time: 0.1}
      overlap_penalty: 0.5        # search: M_r = coverage - penalty * overlap
      target: blue_0              # tracking, hunting: the vehicle to hold / catch
      intercept_range: 30.0       # hunting: distance that counts as an interception
      safety_margin: 5.0          # m: a run that brings a vehicle this near an obstacle or the
                                  # area's edge counts as unsafe (S_r); default 0: only a touch does
      confirmation_runs: 4        # more runs on which a search confirms a better tree before it
                                  # moves on (for runs that disagree); default 0: none
      roles:                      # optional: one tree per role of the designed team
        patrol: {vehicles: [red_0, red_1], manual_tree: hunting_patrol.xml}
        trap: {vehicles: [red_2], manual_tree: hunting_trap.xml}

Design choices:

- Strict and located. The mission is read with the project's typed-mapping
  reader (`bt_synth.yaml_reader`, shared with the library reader); an
  error names the file, the line and the field
  (`coop_search.yaml:52: mission.weights.time: must be >= 0 (got -0.1)`).
  The C++ parser locates its own errors the same way
  (`x.yaml:41: teams.red.vehicles[2].start: expected 3 numbers`). Nothing
  is defaulted silently: the optional keys and their defaults are the ones
  listed above (`MISSION_FIELDS`).
- Roles. `roles` splits the designed team into named roles, each with its
  vehicles and its hand-designed tree; synthesis then designs one tree per
  role, evaluated jointly (`bt_synth.fitness`, `bt_synth.search.roles`).
  Every vehicle of the team must be in exactly one role (there is no
  implicit "the rest" role: a vehicle left out is an error, so a file says
  what every vehicle runs). Without `roles` the whole team runs one tree.
- A scenario without `mission:` is a world only (the simulator's test
  worlds): it loads, validates, and has `mission = None`; evaluating a
  tree on it is refused with a clear message.
- Tree files named without a directory are looked up in the bt_synth_py
  `trees/` folder (where the shipped trees live); a path with a directory
  is relative to the scenario file. They are read against the mission's
  library when the scenario is loaded, so a broken tree fails validation.
- `resolve_scenario("coop_search")` finds a shipped scenario by name, so
  the CLI accepts names as well as paths.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import yaml

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.yaml_nodes import kind_of, mapping_value
from bt_synth.yaml_reader import REQUIRED, Abort, YamlReader, join, read_text

METRICS = ("search", "adversarial", "tracking", "hunting")

DEFAULT_CONTROL_PERIOD = 1.0
DEFAULT_RUNS = 16
# The fields of `mission:` with the defaults the format documents (REQUIRED: no
# default; None: derived — opponent_trees from the teams, physics_dt from the
# world's dt, library the default library, roles none).
MISSION_FIELDS = {"metric": REQUIRED, "team": REQUIRED, "manual_tree": REQUIRED, "weights": REQUIRED,
                  "opponent_trees": None, "control_period": DEFAULT_CONTROL_PERIOD, "physics_dt": None,
                  "runs": DEFAULT_RUNS, "overlap_penalty": 0.0, "target": "", "intercept_range": 0.0,
                  "safety_margin": 0.0, "confirmation_runs": 0, "library": None, "roles": None}
WEIGHT_FIELDS = {"task": REQUIRED, "time": REQUIRED}
ROLE_FIELDS = {"vehicles": REQUIRED, "manual_tree": REQUIRED}
ROLE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
METRIC_KEYS = {
    "search": {"required": ("overlap_penalty",), "forbidden": ("target", "intercept_range")},
    "adversarial": {"required": (), "forbidden": ("target", "intercept_range", "overlap_penalty")},
    "tracking": {"required": ("target",), "forbidden": ("intercept_range", "overlap_penalty")},
    "hunting": {"required": ("target", "intercept_range"), "forbidden": ("overlap_penalty",)},
}
MAX_PHYSICS_DT = 0.5      # s: at 1 s the world's states go non-finite under extreme commands (fuzz finding)


@dataclass(frozen=True)
class Weights:
    """f = task * M_r + time * T_r + S_r (S_r is 1 or -inf and takes no weight)."""

    task: float
    time: float


@dataclass(frozen=True)
class Role:
    """A role of the designed team: its vehicles (by name, in team order) and its hand-designed tree."""

    name: str
    vehicles: tuple[str, ...]
    manual_tree: Path


@dataclass(frozen=True)
class Mission:
    """How runs of the world are driven and scored (the `mission:` section)."""

    metric: str
    team: str
    manual_tree: Path
    opponent_trees: dict[str, Path]
    control_period: float
    physics_dt: float
    runs: int
    weights: Weights
    library: Path
    overlap_penalty: float = 0.0
    target: str = ""
    intercept_range: float = 0.0
    roles: dict[str, Role] = field(default_factory=dict)
    safety_margin: float = 0.0
    confirmation_runs: int = 0


@dataclass(frozen=True, eq=False)
class Scenario:
    """A loaded scenario: the C++ world (`world`) plus the mission.

    `world` is the C++ parser's result, an `auv_world.Scenario` with every
    world field (defaults filled in) as read-only attributes: `name`,
    `seed`, `time_budget`, `dt`, `area` (with `width`, `height`), `teams`,
    `vehicles` (`VehicleSpec`: `index`, `name`, `team`, `index_in_team`,
    `start`, `role`, `L`, `max_speed`, `capacity`, `survival`, ...),
    `obstacles` (nominal `x`, `y`, `radius`, before per-run jitter),
    `sensors`, `engagement`, `coverage`, `control`, `vehicle`, `randomize`.
    They are reached through this object too (`scenario.vehicles`), and
    nothing on the Python side copies them; batch worlds are made from
    `path`.
    """

    path: Path
    world: Any = field(repr=False)
    mission: Mission | None = None

    def __getattr__(self, name: str) -> Any:
        # Only called for names that are not fields: the world's fields.
        if name.startswith("__") or name == "world":
            raise AttributeError(name)
        return getattr(self.world, name)

    def team_vehicles(self, team: str) -> tuple[Any, ...]:
        return tuple(v for v in self.vehicles if v.team == team)

    def vehicle(self, name: str) -> Any:
        """The `VehicleSpec` of vehicle `name` (the world's `vehicle` parameters: `world.vehicle`)."""
        for v in self.vehicles:
            if v.name == name:
                return v
        raise KeyError(name)

    def require_mission(self) -> Mission:
        """The mission, or an InputError saying this file is a world only."""
        if self.mission is None:
            raise InputError("this scenario has no mission: section, so trees cannot be evaluated on it "
                             "(it describes a world only)", str(self.path))
        return self.mission


def resolve_scenario(name_or_path: str | Path) -> Path:
    """A file as given if it exists, else a shipped scenario of that name.

    A bare name (no "/", no YAML extension) that is also a directory here,
    such as a campaign's output folder named after its scenario, still means
    the shipped scenario; a directory given as a path is refused as such.
    """
    candidate = Path(name_or_path)
    if candidate.is_file():
        return candidate
    text = str(name_or_path)
    if "/" not in text and not text.endswith((".yaml", ".yml")):
        shipped = paths.SCENARIOS_DIR / f"{text}.yaml"
        if shipped.exists():
            return shipped
        names = sorted(p.stem for p in paths.SCENARIOS_DIR.glob("*.yaml"))
        raise InputError(f"no scenario named '{text}' (shipped: {', '.join(names) or 'none'})", text)
    if candidate.is_dir():
        raise InputError("is a directory, not a scenario file", text)
    raise InputError("no such scenario file", text)


def load_scenario(path: Path | str) -> Scenario:
    """Read and validate a scenario file; raise InputError naming file, line and field."""
    path = Path(path)
    reader = YamlReader(str(path))
    try:
        root = reader.compose(read_text(path, "scenario"), "scenario")
        if not isinstance(root, yaml.MappingNode):
            reader.fail(root, "", f"expected a mapping at the top level, got {kind_of(root)}")
    except Abort:
        reader.finish()
    world = _parse_world(path)
    mission_node = mapping_value(root, "mission")
    mission = None
    if mission_node is not None:
        mission = _MissionReader(path, world).read(mission_node)
    return Scenario(path=path, world=world, mission=mission)


# --------------------------------------------------------------------------- world part


def world_module():
    """The C++ batch module (`auv_world`), or an InputError if it is not built.

    catkin builds it into the workspace's devel space; `source env.sh` puts
    that on the path, and if it is not, the devel space of this checkout is
    tried, so `bt-synth` works from the venv alone.
    """
    try:
        import auv_world  # noqa: PLC0415  (built by catkin into devel/lib/python3/dist-packages)
    except ImportError:
        devel = paths.WORKSPACE_SRC.parent / "devel" / "lib" / "python3" / "dist-packages"
        if devel.is_dir() and str(devel) not in sys.path:
            sys.path.append(str(devel))
        try:
            import auv_world  # noqa: PLC0415
        except ImportError as err:
            raise InputError("the C++ world module 'auv_world' is not importable (" + str(err) + "); build "
                             "the workspace with `make setup` and `source env.sh`") from None
    return auv_world


def _parse_world(path: Path) -> Any:
    module = world_module()
    try:
        return module.load_scenario(str(path))
    except module.ScenarioError as err:
        raise world_error(err) from None


def world_error(err: Any) -> InputError:
    """The C++ reader's ScenarioError as an InputError (it is located by the C++ reader itself)."""
    message = f"{err.field}: {err.reason}" if err.field else err.reason
    return InputError(message, err.file, err.line)


class _MissionReader:
    """Reads and checks the `mission:` section against the world already parsed.

    A mission's fields depend on each other (the metric decides which are
    required, the team which trees are needed), so the first problem that
    makes a value unusable ends the reading; the problems found until then
    (unknown fields are reported and skipped) are raised together.
    """

    def __init__(self, path: Path, world: Any):
        self.path = path
        self.world = world
        self.reader = YamlReader(str(path))

    def fail(self, at: yaml.Node, field_name: str, message: str) -> NoReturn:
        self.reader.fail(at, join("mission", field_name), message)

    def read(self, node: yaml.Node) -> Mission:
        mission = self.reader.soft(lambda: self._read(node), None)
        self.reader.finish()
        assert mission is not None
        return mission

    def _read(self, node: yaml.Node) -> Mission:
        reader = self.reader
        entries = reader.mapping(node, "mission", MISSION_FIELDS)
        metric = entries.choice("metric", METRICS)
        rules = METRIC_KEYS[metric]
        for key in rules["required"]:
            if key not in entries:
                self.fail(node, key, f"required for metric '{metric}'")
        for key in rules["forbidden"]:
            if key in entries:
                self.fail(entries.value(key), key, f"has no meaning for metric '{metric}'")

        teams = self.world.teams
        team = entries.string("team")
        if team not in teams:
            self.fail(entries.value("team"), "team",
                      f"'{team}' is not a team of this scenario (teams: {', '.join(teams)})")
        manual_tree = self._tree_path(entries.value("manual_tree"), "manual_tree")

        opponents: dict[str, Path] = {}
        others = [t for t in teams if t != team]
        if "opponent_trees" in entries:
            tree_node = entries.value("opponent_trees")
            if not isinstance(tree_node, yaml.MappingNode):
                self.fail(tree_node, "opponent_trees",
                          f"expected a mapping of team to tree file, got {kind_of(tree_node)}")
            for key_node, value_node in tree_node.value:
                other = str(key_node.value)
                if other not in others:
                    self.fail(key_node, f"opponent_trees.{other}", "not another team of this scenario "
                              f"(other teams: {', '.join(others) or 'none'})")
                opponents[other] = self._tree_path(value_node, f"opponent_trees.{other}")
        missing = [t for t in others if t not in opponents]
        if missing:
            self.fail(entries.at("opponent_trees"), "opponent_trees",
                      "every other team needs a tree; missing: " + ", ".join(missing))

        control_period = entries.number("control_period", above=0.0)
        physics_dt = self.world.dt
        if "physics_dt" in entries:
            physics_dt = entries.number("physics_dt", above=0.0)
            if physics_dt > MAX_PHYSICS_DT:
                self.fail(entries.value("physics_dt"), "physics_dt",
                          f"must be <= {MAX_PHYSICS_DT:g} s (the vehicle model's RK4 step "
                          "diverges at 1 s under extreme commands)")
            self._check_world_step(physics_dt, entries.value("physics_dt"))
        steps = control_period / physics_dt
        if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
            self.fail(entries.at("control_period"), "control_period",
                      f"{control_period:g} s is not a whole multiple of the rollout physics "
                      f"step {physics_dt:g} s")
        if control_period > self.world.time_budget:
            self.fail(entries.at("control_period"), "control_period", "is longer than the time budget")

        runs = entries.integer("runs", minimum=1)
        w = entries.mapping("weights", WEIGHT_FIELDS)
        weights = Weights(task=w.number("task", minimum=0.0), time=w.number("time", minimum=0.0))
        if weights.task == 0.0:
            self.fail(w.value("task"), "weights.task",
                      "must be > 0 (the task benefit is what the mission is about)")

        library = paths.DEFAULT_LIBRARY
        if "library" in entries:
            library = self._file_path(entries.value("library"), "library", paths.LIBRARY_DIR)

        overlap_penalty = entries.number("overlap_penalty", minimum=0.0)
        target = entries.string("target")
        if target:
            names = {v.name: v for v in self.world.vehicles}
            if target not in names:
                self.fail(entries.value("target"), "target", f"'{target}' is not a vehicle of this scenario")
            if names[target].team == team:
                self.fail(entries.value("target"), "target", f"'{target}' belongs to the designed team '{team}'")
        intercept_range = entries.number("intercept_range", above=0.0)
        safety_margin = entries.number("safety_margin", minimum=0.0)
        confirmation_runs = entries.integer("confirmation_runs", minimum=0)
        roles = self._roles(entries.value("roles"), team) if "roles" in entries else {}
        self._check_trees(library, [manual_tree, *opponents.values(), *(r.manual_tree for r in roles.values())])
        return Mission(metric=metric, team=team, manual_tree=manual_tree, opponent_trees=opponents,
                       control_period=control_period, physics_dt=physics_dt, runs=runs, weights=weights,
                       library=library, overlap_penalty=overlap_penalty, target=target,
                       intercept_range=intercept_range, roles=roles, safety_margin=safety_margin,
                       confirmation_runs=confirmation_runs)

    def _roles(self, node: yaml.Node, team: str) -> dict[str, Role]:
        """`roles`: name -> {vehicles, manual_tree}; every vehicle of the team in exactly one role."""
        if not isinstance(node, yaml.MappingNode) or not node.value:
            self.fail(node, "roles", "expected a non-empty mapping of role name to {vehicles, manual_tree}, "
                      f"got {kind_of(node)}")
        members = [v.name for v in self.world.vehicles if v.team == team]
        owner: dict[str, str] = {}
        roles: dict[str, Role] = {}
        for key_node, value_node in node.value:
            name = str(key_node.value)
            if not ROLE_NAME.fullmatch(name):
                self.fail(key_node, f"roles.{name}", "a role name is a letter or _ then letters, digits or _")
            if name in roles:
                self.fail(key_node, f"roles.{name}", "appears twice")
            entries = self.reader.mapping(value_node, f"mission.roles.{name}", ROLE_FIELDS)
            listed = entries.sequence("vehicles", non_empty=True)
            names = []
            for item in listed:
                vehicle = self.reader.string(item, f"mission.roles.{name}.vehicles")
                if vehicle not in members:
                    self.fail(item, f"roles.{name}.vehicles", f"'{vehicle}' is not a vehicle of the designed team "
                              f"'{team}' ({', '.join(members)})")
                if vehicle in owner:
                    self.fail(item, f"roles.{name}.vehicles", f"'{vehicle}' is already in role '{owner[vehicle]}' "
                              "(a vehicle has one role)")
                owner[vehicle] = name
                names.append(vehicle)
            tree = self._tree_path(entries.value("manual_tree"), f"roles.{name}.manual_tree")
            roles[name] = Role(name=name, vehicles=tuple(v for v in members if v in names), manual_tree=tree)
        missing = [v for v in members if v not in owner]
        if missing:
            self.fail(node, "roles", "every vehicle of the designed team needs a role; without one: "
                      + ", ".join(missing))
        return roles

    def _check_world_step(self, physics_dt: float, node: yaml.Node) -> None:
        """The C++ world must accept the rollout step (its range, the periods as whole steps): one
        world is built at that step, so a file that validates can be evaluated."""
        try:
            world_module().Batch(str(self.path), 1, dt=physics_dt)
        except world_module().ScenarioError as err:
            self.fail(node, "physics_dt", f"the world cannot run at this step: {world_error(err).message}")

    @staticmethod
    def _check_trees(library_path: Path, trees: list[Path]) -> None:
        """The trees the mission names must be valid against its library (errors name the tree file)."""
        from bt_synth.groot import read_tree_file
        from bt_synth.library import load_library

        catalogue = load_library(library_path).catalogue
        for path in trees:
            read_tree_file(path, catalogue)

    def _file_path(self, node: yaml.Node, name: str, shipped_dir: Path) -> Path:
        text = self.reader.string(node, join("mission", name))
        candidate = Path(text)
        if candidate.is_absolute():
            resolved = candidate
        elif len(candidate.parts) == 1:
            resolved = shipped_dir / candidate
        else:
            resolved = (self.path.parent / candidate).resolve()
        if not resolved.is_file():
            self.fail(node, name, f"no such file: {resolved}")
        return resolved

    def _tree_path(self, node: yaml.Node, name: str) -> Path:
        path = self._file_path(node, name, paths.TREES_DIR)
        if path.suffix.lower() != ".xml":
            self.fail(node, name, "a tree file must be .xml")
        return path
