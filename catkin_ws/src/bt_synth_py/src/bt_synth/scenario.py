"""Scenario files on the Python side: the world from C++, the mission from here.

A scenario file (`catkin_ws/src/auv_dynamics_cpp/scenarios/*.yaml`, format in
that folder's FORMAT.md) describes one world: area, obstacles, sensors,
engagement, teams and vehicles, time budget, seeded randomisation. The ROS
node and the batch module read it with the C++ parser, and so does this
module: the world part is handed to `auv_world.load_scenario`, so there is
exactly one reader of world fields and Python can never accept a world the
simulator rejects (or the other way round). The world fields this side needs
(area, vehicles, ranges, time budget) are copied from the parsed C++ object.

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
      roles:                      # optional: one tree per role of the designed team
        patrol: {vehicles: [red_0, red_1], manual_tree: hunting_patrol.xml}
        trap: {vehicles: [red_2], manual_tree: hunting_trap.xml}

Design choices:

- Strict and located. The file is composed with PyYAML so every mission
  value keeps its line; an error names the file, the line and the field
  (`coop_search.yaml:52: mission.weights.time: must be >= 0`). Errors the
  C++ parser reports by field path (`teams.red.vehicles[2].start`) are
  given the line of that field too. Nothing is defaulted silently: the
  optional keys and their defaults are the ones listed above.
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

import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from bt_synth import paths
from bt_synth.errors import InputError
from bt_synth.yaml_nodes import compose_limited, kind_of as _kind, mapping_value as _mapping_get

METRICS = ("search", "adversarial", "tracking", "hunting")

MISSION_REQUIRED = ("metric", "team", "manual_tree", "weights")
MISSION_OPTIONAL = ("opponent_trees", "control_period", "physics_dt", "runs", "overlap_penalty",
                    "target", "intercept_range", "library", "roles")
ROLE_KEYS = ("vehicles", "manual_tree")
METRIC_KEYS = {
    "search": {"required": ("overlap_penalty",), "forbidden": ("target", "intercept_range")},
    "adversarial": {"required": (), "forbidden": ("target", "intercept_range", "overlap_penalty")},
    "tracking": {"required": ("target",), "forbidden": ("intercept_range", "overlap_penalty")},
    "hunting": {"required": ("target", "intercept_range"), "forbidden": ("overlap_penalty",)},
}
WEIGHT_KEYS = ("task", "time")
DEFAULT_CONTROL_PERIOD = 1.0
MAX_PHYSICS_DT = 0.5      # s: at 1 s the world's states go non-finite under extreme commands (fuzz finding)
DEFAULT_RUNS = 16

_FIELD_PATH = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+|\[\d+\])*$")
_FIELD_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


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


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of the scenario, as the C++ parser read it."""

    index: int
    name: str
    team: str
    index_in_team: int
    start: tuple[float, float, float]
    role: str
    L: float
    max_speed: float
    capacity: int
    survival: float


@dataclass(frozen=True)
class Area:
    x_min: float
    x_max: float
    y_min: float
    y_max: float

    @property
    def width(self) -> float:
        return self.x_max - self.x_min

    @property
    def height(self) -> float:
        return self.y_max - self.y_min


@dataclass(frozen=True, eq=False)
class Scenario:
    """A loaded scenario: the C++ world (`world`) plus the Python-side facts.

    `world` is the C++ parser's result (`auv_world.load_scenario`, a dict
    with every world field, defaults filled in); batch worlds are created
    from `path`. The other fields are plain copies for the mission model.
    `obstacles` are the nominal (x, y, radius) before per-run jitter.
    """

    path: Path
    name: str
    description: str
    seed: int
    time_budget: float
    dt: float
    area: Area
    teams: tuple[str, ...]
    vehicles: tuple[Vehicle, ...]
    obstacles: tuple[tuple[float, float, float], ...]
    sonar_range: float
    swath_half_width: float
    comms_range: float
    strike_range: float
    cell_size: float
    mission: Mission | None
    world: Any = field(repr=False)

    def team_vehicles(self, team: str) -> tuple[Vehicle, ...]:
        return tuple(v for v in self.vehicles if v.team == team)

    def vehicle(self, name: str) -> Vehicle:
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
    """A path as given if it exists, else a shipped scenario of that name."""
    candidate = Path(name_or_path)
    if candidate.exists():
        return candidate
    text = str(name_or_path)
    if "/" not in text and not text.endswith((".yaml", ".yml")):
        shipped = paths.SCENARIOS_DIR / f"{text}.yaml"
        if shipped.exists():
            return shipped
        names = sorted(p.stem for p in paths.SCENARIOS_DIR.glob("*.yaml"))
        raise InputError(f"no scenario named '{text}' (shipped: {', '.join(names) or 'none'})", text)
    raise InputError("no such scenario file", text)


def load_scenario(path: Path | str) -> Scenario:
    """Read and validate a scenario file; raise InputError naming file, line and field."""
    path = Path(path)
    name = str(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read scenario: {err.strerror or err}", name) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError("the scenario is not UTF-8 text", name, raw[:err.start].count(b"\n") + 1) from None
    root = _compose(text, name)
    world = _parse_world(path, root)
    facts = _world_facts(world)
    mission_node = _mapping_get(root, "mission")
    mission = None
    if mission_node is not None:
        mission = _MissionReader(path, facts).read(mission_node)
    return Scenario(path=path, mission=mission, world=world, **facts)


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


def _parse_world(path: Path, root: yaml.Node) -> Any:
    module = world_module()
    try:
        return module.load_scenario(str(path))
    except (ValueError, RuntimeError) as err:
        raise _located_world_error(str(err), path, root) from None


def _located_world_error(message: str, path: Path, root: yaml.Node) -> InputError:
    """Turn `file: field.path: message` from C++ into `file:line: field.path: message`."""
    prefix = f"{path}: "
    body = message[len(prefix):] if message.startswith(prefix) else message
    field_path, _, rest = body.partition(": ")
    line = None
    if rest and _FIELD_PATH.match(field_path):
        node = _node_at(root, field_path)
        if node is not None:
            line = node.start_mark.line + 1
    return InputError(body, str(path), line)


def _node_at(root: yaml.Node, field_path: str) -> yaml.Node | None:
    """The YAML node a C++ field path (`teams.red.vehicles[2].start`) names, or None.

    When the last part is missing from the file (a missing required field),
    the deepest node that exists is returned, so the error points at the
    mapping that lacks it.
    """
    node = root
    for key, index in _FIELD_PART.findall(field_path):
        if key:
            child = _mapping_get(node, key) if isinstance(node, yaml.MappingNode) else None
        else:
            items = node.value if isinstance(node, yaml.SequenceNode) else []
            child = items[int(index)] if int(index) < len(items) else None
        if child is None:
            return node
        node = child
    return node


def _world_facts(world: dict) -> dict[str, Any]:
    """The fields the mission model needs, copied from the C++ parser's dict."""
    a = world["area"]
    area = Area(float(a["x_min"]), float(a["x_max"]), float(a["y_min"]), float(a["y_max"]))
    vehicles = tuple(
        Vehicle(index=i, name=str(v["name"]), team=str(v["team"]), index_in_team=int(v["index_in_team"]),
                start=tuple(float(c) for c in v["start"]), role=str(v["role"]), L=float(v["L"]),
                max_speed=float(v["max_speed"]), capacity=int(v["capacity"]), survival=float(v["survival"]))
        for i, v in enumerate(world["vehicles"]))
    return dict(
        name=str(world["name"]), description=str(world["description"]), seed=int(world["seed"]),
        time_budget=float(world["time_budget"]), dt=float(world["dt"]), area=area,
        teams=tuple(str(t) for t in world["teams"]), vehicles=vehicles,
        obstacles=tuple((float(o["x"]), float(o["y"]), float(o["radius"])) for o in world["obstacles"]),
        sonar_range=float(world["sensors"]["sonar_range"]),
        swath_half_width=float(world["sensors"]["swath_half_width"]),
        comms_range=float(world["sensors"]["comms_range"]),
        strike_range=float(world["engagement"]["strike_range"]),
        cell_size=float(world["coverage"]["cell_size"]),
    )


# --------------------------------------------------------------------------- YAML helpers


def _compose(text: str, name: str) -> yaml.Node:
    try:
        root = compose_limited(text, name)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        raise InputError(f"YAML syntax error: {err.problem or err.context or 'malformed YAML'}", name,
                         mark.line + 1 if mark else None) from None
    except yaml.YAMLError as err:
        raise InputError(f"YAML error: {err}", name) from None
    if root is None:
        raise InputError("the scenario is empty", name, 1)
    if not isinstance(root, yaml.MappingNode):
        raise InputError("a scenario must be a mapping at the top level", name, root.start_mark.line + 1)
    return root


class _MissionReader:
    """Reads and checks the `mission:` section against the world already parsed."""

    def __init__(self, path: Path, facts: dict[str, Any]):
        self.path = path
        self.facts = facts

    def fail(self, field_name: str, message: str, node: yaml.Node) -> None:
        raise InputError(f"mission.{field_name}: {message}", str(self.path), node.start_mark.line + 1)

    def read(self, node: yaml.Node) -> Mission:
        if not isinstance(node, yaml.MappingNode):
            raise InputError(f"mission: expected a mapping, got {_kind(node)}", str(self.path),
                             node.start_mark.line + 1)
        entries = self._entries(node, "", MISSION_REQUIRED, MISSION_OPTIONAL)
        metric = self._choice(entries["metric"], "metric", METRICS)
        rules = METRIC_KEYS[metric]
        for key in rules["required"]:
            if key not in entries:
                self.fail(key, f"required for metric '{metric}'", node)
        for key in rules["forbidden"]:
            if key in entries:
                self.fail(key, f"has no meaning for metric '{metric}'", entries[key])

        teams = self.facts["teams"]
        team = self._string(entries["team"], "team")
        if team not in teams:
            self.fail("team", f"'{team}' is not a team of this scenario (teams: {', '.join(teams)})",
                      entries["team"])
        manual_tree = self._tree_path(entries["manual_tree"], "manual_tree")

        opponents: dict[str, Path] = {}
        others = [t for t in teams if t != team]
        if "opponent_trees" in entries:
            tree_node = entries["opponent_trees"]
            if not isinstance(tree_node, yaml.MappingNode):
                self.fail("opponent_trees", f"expected a mapping of team to tree file, got {_kind(tree_node)}",
                          tree_node)
            for key_node, value_node in tree_node.value:
                other = str(key_node.value)
                if other not in others:
                    self.fail(f"opponent_trees.{other}", f"not another team of this scenario "
                              f"(other teams: {', '.join(others) or 'none'})", key_node)
                opponents[other] = self._tree_path(value_node, f"opponent_trees.{other}")
        missing = [t for t in others if t not in opponents]
        if missing:
            where = entries.get("opponent_trees", node)
            self.fail("opponent_trees", "every other team needs a tree; missing: " + ", ".join(missing), where)

        control_period = DEFAULT_CONTROL_PERIOD
        if "control_period" in entries:
            control_period = self._number(entries["control_period"], "control_period", positive=True)
        world_dt = self.facts["dt"]
        physics_dt = world_dt
        if "physics_dt" in entries:
            physics_dt = self._number(entries["physics_dt"], "physics_dt", positive=True)
            if physics_dt > MAX_PHYSICS_DT:
                self.fail("physics_dt", f"must be <= {MAX_PHYSICS_DT:g} s (the vehicle model's RK4 step "
                          "diverges at 1 s under extreme commands)", entries["physics_dt"])
            self._check_world_step(physics_dt, entries["physics_dt"])
        steps = control_period / physics_dt
        if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
            self.fail("control_period", f"{control_period:g} s is not a whole multiple of the rollout physics "
                      f"step {physics_dt:g} s", entries.get("control_period", node))
        if control_period > self.facts["time_budget"]:
            self.fail("control_period", "is longer than the time budget", entries.get("control_period", node))

        runs = DEFAULT_RUNS
        if "runs" in entries:
            runs = self._integer(entries["runs"], "runs", minimum=1)

        weights_node = entries["weights"]
        w = self._entries(weights_node, "weights.", WEIGHT_KEYS, ())
        weights = Weights(task=self._number(w["task"], "weights.task", non_negative=True),
                          time=self._number(w["time"], "weights.time", non_negative=True))
        if weights.task == 0.0:
            self.fail("weights.task", "must be > 0 (the task benefit is what the mission is about)", w["task"])

        library = paths.DEFAULT_LIBRARY
        if "library" in entries:
            library = self._file_path(entries["library"], "library", paths.LIBRARY_DIR)

        overlap_penalty = 0.0
        if "overlap_penalty" in entries:
            overlap_penalty = self._number(entries["overlap_penalty"], "overlap_penalty", non_negative=True)
        target = ""
        if "target" in entries:
            target = self._string(entries["target"], "target")
            names = {v.name: v for v in self.facts["vehicles"]}
            if target not in names:
                self.fail("target", f"'{target}' is not a vehicle of this scenario", entries["target"])
            if names[target].team == team:
                self.fail("target", f"'{target}' belongs to the designed team '{team}'", entries["target"])
        intercept_range = 0.0
        if "intercept_range" in entries:
            intercept_range = self._number(entries["intercept_range"], "intercept_range", positive=True)
        roles = self._roles(entries["roles"], team) if "roles" in entries else {}
        self._check_trees(library, [manual_tree, *opponents.values(), *(r.manual_tree for r in roles.values())])
        return Mission(metric=metric, team=team, manual_tree=manual_tree, opponent_trees=opponents,
                       control_period=control_period, physics_dt=physics_dt, runs=runs, weights=weights,
                       library=library, overlap_penalty=overlap_penalty, target=target,
                       intercept_range=intercept_range, roles=roles)

    def _roles(self, node: yaml.Node, team: str) -> dict[str, Role]:
        """`roles`: name -> {vehicles, manual_tree}; every vehicle of the team in exactly one role."""
        if not isinstance(node, yaml.MappingNode) or not node.value:
            self.fail("roles", f"expected a non-empty mapping of role name to {{vehicles, manual_tree}}, "
                      f"got {_kind(node)}", node)
        members = [v.name for v in self.facts["vehicles"] if v.team == team]
        owner: dict[str, str] = {}
        roles: dict[str, Role] = {}
        for key_node, value_node in node.value:
            name = str(key_node.value)
            if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
                self.fail(f"roles.{name}", "a role name is a letter or _ then letters, digits or _", key_node)
            if name in roles:
                self.fail(f"roles.{name}", "appears twice", key_node)
            entries = self._entries(value_node, f"roles.{name}.", ROLE_KEYS, ())
            listed = entries["vehicles"]
            if not isinstance(listed, yaml.SequenceNode) or not listed.value:
                self.fail(f"roles.{name}.vehicles", f"expected a non-empty list of vehicle names, got {_kind(listed)}",
                          listed)
            names = []
            for item in listed.value:
                vehicle = self._string(item, f"roles.{name}.vehicles")
                if vehicle not in members:
                    self.fail(f"roles.{name}.vehicles", f"'{vehicle}' is not a vehicle of the designed team "
                              f"'{team}' ({', '.join(members)})", item)
                if vehicle in owner:
                    self.fail(f"roles.{name}.vehicles", f"'{vehicle}' is already in role '{owner[vehicle]}' "
                              "(a vehicle has one role)", item)
                owner[vehicle] = name
                names.append(vehicle)
            tree = self._tree_path(entries["manual_tree"], f"roles.{name}.manual_tree")
            roles[name] = Role(name=name, vehicles=tuple(v for v in members if v in names), manual_tree=tree)
        missing = [v for v in members if v not in owner]
        if missing:
            self.fail("roles", "every vehicle of the designed team needs a role; without one: "
                      + ", ".join(missing), node)
        return roles

    def _check_world_step(self, physics_dt: float, node: yaml.Node) -> None:
        """The C++ world must accept the rollout step (its range, the periods as whole steps): one
        world is built at that step, so a file that validates can be evaluated."""
        try:
            world_module().Batch(str(self.path), 1, dt=physics_dt)
        except (ValueError, RuntimeError) as err:
            text = str(err)
            prefix = f"{self.path}: "
            self.fail("physics_dt", f"the world cannot run at this step: "
                      f"{text[len(prefix):] if text.startswith(prefix) else text}", node)

    @staticmethod
    def _check_trees(library_path: Path, trees: list[Path]) -> None:
        """The trees the mission names must be valid against its library (errors name the tree file)."""
        from bt_synth.groot import read_tree_file
        from bt_synth.library import load_library

        catalogue = load_library(library_path).catalogue
        for path in trees:
            read_tree_file(path, catalogue)

    # -- typed access ----------------------------------------------------------

    def _entries(self, node: yaml.Node, prefix: str, required: tuple[str, ...],
                 optional: tuple[str, ...]) -> dict[str, yaml.Node]:
        if not isinstance(node, yaml.MappingNode):
            self.fail(prefix.rstrip(".") or "", f"expected a mapping, got {_kind(node)}", node)
        out: dict[str, yaml.Node] = {}
        allowed = required + optional
        for key_node, value_node in node.value:
            key = str(key_node.value)
            if key in out:
                self.fail(prefix + key, "appears twice", key_node)
            if key not in allowed:
                self.fail(prefix + key, "unknown field (allowed here: " + ", ".join(allowed) + ")", key_node)
            out[key] = value_node
        for key in required:
            if key not in out:
                self.fail(prefix + key, "missing required field", node)
        return out

    def _string(self, node: yaml.Node, name: str) -> str:
        if not (isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:str") or not node.value:
            self.fail(name, f"expected a non-empty string, got {_kind(node)}", node)
        return str(node.value)

    def _choice(self, node: yaml.Node, name: str, choices: tuple[str, ...]) -> str:
        value = self._string(node, name)
        if value not in choices:
            self.fail(name, f"'{value}' is not one of {', '.join(choices)}", node)
        return value

    def _number(self, node: yaml.Node, name: str, positive: bool = False, non_negative: bool = False) -> float:
        if not (isinstance(node, yaml.ScalarNode)
                and node.tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")):
            self.fail(name, f"expected a number, got {_kind(node)}", node)
        value = float(yaml.safe_load(node.value))
        if not math.isfinite(value):
            self.fail(name, "expected a finite number", node)
        if positive and not value > 0.0:
            self.fail(name, f"must be > 0 (got {node.value})", node)
        if non_negative and value < 0.0:
            self.fail(name, f"must be >= 0 (got {node.value})", node)
        return value

    def _integer(self, node: yaml.Node, name: str, minimum: int) -> int:
        if not (isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:int"):
            self.fail(name, f"expected an integer, got {_kind(node)}", node)
        value = int(yaml.safe_load(node.value))
        if value < minimum:
            self.fail(name, f"must be >= {minimum} (got {value})", node)
        return value

    def _file_path(self, node: yaml.Node, name: str, shipped_dir: Path) -> Path:
        text = self._string(node, name)
        candidate = Path(text)
        if candidate.is_absolute():
            resolved = candidate
        elif len(candidate.parts) == 1:
            resolved = shipped_dir / candidate
        else:
            resolved = (self.path.parent / candidate).resolve()
        if not resolved.is_file():
            self.fail(name, f"no such file: {resolved}", node)
        return resolved

    def _tree_path(self, node: yaml.Node, name: str) -> Path:
        path = self._file_path(node, name, paths.TREES_DIR)
        if path.suffix.lower() != ".xml":
            self.fail(name, "a tree file must be .xml", node)
        return path
