"""Mission libraries: the conditions, actions, groups and subtasks search may use.

A library is a YAML file written by the people who know the vehicle. It
declares every condition (with its judgment time T_i) and every action (with
its execution time t_i), their ports and the bounds search may tune them
within, which conditions establish the security domain, the pre-groups
g = [a_g, c_g] of paper Table 2 and the subtasks (TS, TE, ME, PT) those
groups belong to. The format is documented in `library/FORMAT.md`.

Design choices:

- The library is the one place a leaf's ports are declared. Loading it
  yields a `NodeCatalogue` (built-ins plus the library's leaves as
  `NodeSpec`s), and the XML reader, the XML writer, the engine and search
  all read ports from that catalogue.
- Validation is strict and located, through the project's one typed-mapping
  reader (`bt_synth.yaml_reader`): every problem (unknown key, wrong type,
  unknown or duplicate id, empty group, bad bounds, negative time, a default
  outside its bounds) is reported as `path:line: field.path: message`,
  e.g. `auv_default.yaml:31: actions.Pursue.ports.speed.min: expected a
  number, got a string`; a list entry with a valid id is named by it. All
  problems found in one pass are raised together as `InputErrors`; a single
  one as `InputError`. The fields and their defaults are declared once
  (`*_FIELDS` below, the same as FORMAT.md).
- Actions declare their vocabulary. Each action has a `code` (the small
  integer written into `Observation.action_code` when it runs, so rollouts
  and the executive know what every vehicle did) and says whether it
  `reacts` to a classified enemy (the rollout's response time runs from a
  classification to the first reacting action). Both live on the action's
  `NodeSpec`, so nothing else lists actions by name.
- Guards have a sense. A safety condition establishes the security domain
  either when it succeeds (`InSafeDomain`) or when it fails (`ObstacleAhead`
  failing means the way ahead is clear, used as `Inverter(ObstacleAhead)`).
  `Library.safety_conditions` maps each such condition to the status that
  makes it a guard ("success" or "failure"); the analysis reads it.
- Groups and subtasks are what pre-grouped search needs, and only that: a
  library for the flat algorithms (No-Group, GP, flat random search) may
  leave both out, and a group may have no conditions (a default branch,
  "otherwise do this").
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import yaml

from bt_synth.nodes import (
    ACTION,
    BUILTIN_NODES,
    CONDITION,
    PORT_TYPES,
    V3_ALIASES,
    NodeCatalogue,
    NodeSpec,
    PortSpec,
    PortValueError,
    blackboard_key,
)
from bt_synth.yaml_nodes import kind_of, line_of, mapping_value
from bt_synth.yaml_reader import REQUIRED, STR, Abort, Entries, YamlReader, did_you_mean, join, number_text, read_text

SUCCESS = "success"
FAILURE = "failure"
SAFE_WHEN = (SUCCESS, FAILURE)

LEAF_ID = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
PORT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
GROUP_ID = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*")
NAME_RULE = "letters, digits, '_'; starting with a letter"
GROUP_NAME_RULE = "letters, digits, '_', '-'; starting with a letter"
RESERVED_PORT_NAMES = frozenset({"name", "ID"})
PORT_DIRECTIONS = ("input", "output", "inout")
NUMERIC_TYPES = ("int", "unsigned", "double")
# Action codes are written into int16 arrays (`Observation.action_code`); 0 means no action.
MAX_ACTION_CODE = 32767

# The fields of each mapping of the format, with the defaults FORMAT.md states
# (REQUIRED: no default). A `None` default is derived from other fields.
TOP_FIELDS = {"t_c": REQUIRED, "conditions": REQUIRED, "actions": REQUIRED, "safety_conditions": REQUIRED,
              "groups": None, "subtasks": None, "name": "", "description": "", "reference_trees": None}
CONDITION_FIELDS = {"id": REQUIRED, "description": REQUIRED, "judgment_time": REQUIRED, "ports": None,
                    "safety": False}
ACTION_FIELDS = {"id": REQUIRED, "description": REQUIRED, "execution_time": REQUIRED,
                 "needs_safety": REQUIRED, "code": REQUIRED, "reacts": False, "ports": None}
PORT_FIELDS = {"type": REQUIRED, "description": REQUIRED, "default": None, "min": None, "max": None,
               "tunable": None, "choices": None, "direction": "input"}
GROUP_FIELDS = {"id": REQUIRED, "conditions": REQUIRED, "actions": REQUIRED, "description": ""}
SUBTASK_FIELDS = {"id": REQUIRED, "name": REQUIRED, "groups": REQUIRED, "description": ""}
SAFETY_FIELDS = {"id": REQUIRED, "safe_when": REQUIRED}


@dataclass(frozen=True)
class Group:
    """A pre-group g = [a_g, c_g]: actions and the conditions that may gate them (possibly none)."""

    id: str
    conditions: tuple[str, ...]
    actions: tuple[str, ...]
    description: str = ""
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Subtask:
    """A subtask of the mission (TS, TE, ME, PT, ...) and the groups its subtree draws from."""

    id: str
    name: str
    groups: tuple[str, ...]
    description: str = ""
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True, eq=False)
class Library:
    """A loaded, validated mission library.

    - `catalogue`: built-in node types plus the library's conditions and
      actions (`NodeSpec.time` is T_i or t_i in seconds).
    - `t_c`: the time one control-node tick costs, in seconds.
    - `groups`, `subtasks`: by id, in file order.
    - `safety_conditions`: condition id -> the status ("success" or
      "failure") with which it establishes the security domain.
    - `reference_trees`: purpose or scenario -> absolute path of a
      hand-designed tree shipped with the library.
    - `path`: the file it was read from.
    """

    catalogue: NodeCatalogue
    t_c: float
    groups: dict[str, Group]
    subtasks: dict[str, Subtask]
    safety_conditions: dict[str, str]
    reference_trees: dict[str, Path]
    path: Path | None = None
    name: str = ""
    description: str = ""

    @property
    def conditions(self) -> list[NodeSpec]:
        return [s for s in self.catalogue.custom if s.category == CONDITION]

    @property
    def actions(self) -> list[NodeSpec]:
        return [s for s in self.catalogue.custom if s.category == ACTION]

    def leaf(self, node_id: str) -> NodeSpec:
        """The spec of a library condition or action (KeyError if not one)."""
        if node_id in self.catalogue:
            spec = self.catalogue.get(node_id)
            if not spec.builtin:
                return spec
        raise KeyError(node_id)

    def time_of(self, node_id: str) -> float:
        """T_i of a condition or t_i of an action, in seconds."""
        return self.leaf(node_id).time

    def guards_when(self, condition_id: str, status: str) -> bool:
        """True if `condition_id` returning `status` establishes the security domain."""
        return self.safety_conditions.get(condition_id) == status

    def subtask_groups(self, subtask_id: str) -> list[Group]:
        """The groups a subtask's subtree draws its branches from, in file order."""
        return [self.groups[g] for g in self.subtasks[subtask_id].groups]


def load_library(path: Path | str) -> Library:
    """Read and validate a library file; raise InputError / InputErrors on any problem."""
    path = Path(path)
    return parse_library(read_text(path, "library"), path=path)


def parse_library(text: str, *, path: Path | str | None = None) -> Library:
    """Validate library YAML text; `path` names it in errors and anchors reference_trees."""
    return _LibraryReader(text, Path(path) if path is not None else None).read()


# --------------------------------------------------------------------------- reading


class _LibraryReader(YamlReader):
    """One pass over the composed YAML, collecting every problem it finds."""

    def __init__(self, text: str, path: Path | None):
        super().__init__(str(path) if path is not None else "<library>")
        self.text = text
        self.path = path
        # Every id read, valid entry or not: later references to an entry that
        # was already reported as broken are not reported again.
        self.declared: dict[str, tuple[str, int]] = {}
        self.declared_groups: dict[str, int] = {}
        self.codes: dict[int, tuple[str, int]] = {}

    def read(self) -> Library:
        library = self.soft(self._read_root, None)
        self.finish()
        assert library is not None
        return library

    def _read_root(self) -> Library:
        root = self.compose(self.text, "library")
        top = self.mapping(root, "", TOP_FIELDS, what="a mapping at the top level")
        name = self.soft(lambda: top.string("name"), "")
        description = self.soft(lambda: top.string("description"), "")
        t_c = self.soft(lambda: top.number("t_c", above=0.0), 0.0)

        leaves: dict[str, NodeSpec] = {}
        safety_flags: dict[str, tuple[str, int]] = {}
        for key, category in (("conditions", CONDITION), ("actions", ACTION)):
            no_items: list[yaml.Node] = []
            items = self.soft(partial(top.sequence, key, non_empty=True), no_items)
            for index, item in enumerate(items):
                spec = self.soft(partial(self._leaf, item, key, index, category, safety_flags), None)
                if spec is not None:
                    leaves[spec.id] = spec

        no_safety: dict[str, str] = {}
        safety = self.soft(lambda: self._safety(top.value("safety_conditions"), leaves, safety_flags), no_safety)
        groups: dict[str, Group] = {}
        subtasks: dict[str, Subtask] = {}
        if "groups" in top:
            groups = self.soft(lambda: self._groups(top.value("groups"), leaves), {})
        if "subtasks" in top:
            subtasks = self.soft(lambda: self._subtasks(top.value("subtasks"), groups), {})
        elif "groups" in top:
            self.error(top.key("groups"), "groups", "declared but no subtasks use them: add 'subtasks'")
        if "subtasks" in top and "groups" not in top:
            self.error(top.key("subtasks"), "subtasks", "subtasks need groups: add 'groups'")
        references: dict[str, Path] = {}
        if "reference_trees" in top:
            references = self.soft(lambda: self._references(top.value("reference_trees")), {})
        if self.errors:
            raise Abort()
        return Library(catalogue=NodeCatalogue(leaves.values()), t_c=t_c, groups=groups,
                       subtasks=subtasks, safety_conditions=safety, reference_trees=references,
                       path=self.path, name=name, description=description)

    # -- leaves --------------------------------------------------------------

    def _leaf(self, node: yaml.Node, key: str, index: int, category: str,
              safety_flags: dict[str, tuple[str, int]]) -> NodeSpec:
        # The id first, so that the other messages can name the entry and a
        # broken entry still counts as declared.
        id_node = mapping_value(node, "id")
        leaf_id = None
        if id_node is not None:
            leaf_id = self.soft(lambda: self.name(id_node, join(join(key, index), "id"), LEAF_ID,
                                                  NAME_RULE), None)
        where = join(key, leaf_id) if leaf_id else join(key, index)
        if leaf_id is not None:
            if leaf_id in BUILTIN_NODES or leaf_id in V3_ALIASES or leaf_id in (
                    "Action", "Condition", "Control", "Decorator"):
                self.fail(id_node, join(where, "id"),
                          f"'{leaf_id}' is a built-in node type of BehaviorTree.CPP")
            if leaf_id in self.declared:
                first_category, first_line = self.declared[leaf_id]
                self.fail(id_node, join(where, "id"), f"duplicate id '{leaf_id}' (first defined as a "
                          f"{first_category} at line {first_line})")
            self.declared[leaf_id] = (category, line_of(id_node))
        entries = self.mapping(node, where, CONDITION_FIELDS if category == CONDITION else ACTION_FIELDS)
        if leaf_id is None:
            raise Abort()
        time_key = "judgment_time" if category == CONDITION else "execution_time"
        description = self.soft(lambda: entries.string("description"), None)
        time = self.soft(lambda: entries.number(time_key, minimum=0.0), None)
        needs_safety: bool | None = False
        code: int | None = 0
        reacts: bool | None = False
        if category == ACTION:
            needs_safety = self.soft(lambda: entries.boolean("needs_safety"), None)
            code = self.soft(lambda: self._code(entries, leaf_id), None)
            reacts = self.soft(lambda: entries.boolean("reacts"), None)
        elif self.soft(lambda: entries.boolean("safety"), False):
            safety_flags[leaf_id] = (SUCCESS, line_of(entries.value("safety")))
        ports: tuple[PortSpec, ...] | None = ()
        if "ports" in entries:
            ports = self.soft(lambda: self._ports(entries.value("ports"), join(where, "ports")), None)
        if description is None or time is None or needs_safety is None or code is None or reacts is None \
                or ports is None:
            raise Abort()
        return NodeSpec(id=leaf_id, category=category, ports=ports, min_children=0, max_children=0,
                        description=description, builtin=False, time=time,
                        needs_safety=bool(needs_safety), code=code, reacts=bool(reacts), line=line_of(node))

    def _code(self, entries: Entries, action_id: str) -> int:
        code = entries.integer("code", minimum=1, maximum=MAX_ACTION_CODE)
        if code in self.codes:
            other, line = self.codes[code]
            self.fail(entries.value("code"), entries.field("code"),
                      f"{code} is already the code of '{other}' (line {line})")
        self.codes[code] = (action_id, line_of(entries.value("code")))
        return code

    def _ports(self, node: yaml.Node, where: str) -> tuple[PortSpec, ...]:
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, where, f"expected a mapping of port name to port, got {kind_of(node)}")
        ports: list[PortSpec] = []
        seen: dict[str, int] = {}
        ok = True
        for key_node, value_node in node.value:
            try:
                name = self.name(key_node, where, PORT_NAME, NAME_RULE)
                path = join(where, name)
                if name in RESERVED_PORT_NAMES:
                    self.fail(key_node, path, f"'{name}' is reserved by BehaviorTree.CPP and cannot be a port")
                if name in seen:
                    self.fail(key_node, path, f"duplicate port (first at line {seen[name]})")
                seen[name] = line_of(key_node)
                ports.append(self._port(name, value_node, path))
            except Abort:
                ok = False
        if not ok:
            raise Abort()
        return tuple(ports)

    def _port(self, name: str, node: yaml.Node, where: str) -> PortSpec:
        entries = self.mapping(node, where, PORT_FIELDS)
        port_type = entries.choice("type", PORT_TYPES)
        description = entries.string("description")
        direction = entries.choice("direction", PORT_DIRECTIONS)

        bounds: dict[str, float] = {}
        for bound in ("min", "max"):
            if bound not in entries:
                continue
            bound_node = entries.value(bound)
            if port_type not in NUMERIC_TYPES:
                self.fail(bound_node, entries.field(bound),
                          f"only allowed on numeric ports, not on {port_type}")
            if port_type == "double":
                value = entries.number(bound)
            else:
                value = float(entries.integer(bound, minimum=0 if port_type == "unsigned" else None))
            bounds[bound] = value
        if "min" in bounds and "max" in bounds and bounds["min"] > bounds["max"]:
            self.fail(entries.value("max"), entries.field("max"),
                      f"{entries.value('max').value} is less than min {entries.value('min').value}")

        choices: tuple[str, ...] = ()
        if "choices" in entries:
            if port_type != "string":
                self.fail(entries.value("choices"), entries.field("choices"), "only allowed on string ports")
            items = entries.sequence("choices", non_empty=True)
            values = [self.string(item, join(entries.field("choices"), i)) for i, item in enumerate(items)]
            duplicates = sorted({v for v in values if values.count(v) > 1})
            if duplicates:
                self.fail(entries.value("choices"), entries.field("choices"),
                          f"'{duplicates[0]}' is listed twice")
            choices = tuple(values)

        tunable = "min" in bounds and "max" in bounds and direction == "input"
        if "tunable" in entries:
            tunable = entries.boolean("tunable")
            if tunable and not ("min" in bounds and "max" in bounds):
                self.fail(entries.value("tunable"), entries.field("tunable"),
                          "a tunable port needs both min and max")
            if tunable and direction != "input":
                self.fail(entries.value("tunable"), entries.field("tunable"), "only input ports can be tunable")

        spec = PortSpec(name=name, type=port_type, default=None, description=description,
                        direction=direction, minimum=bounds.get("min"), maximum=bounds.get("max"),
                        tunable=tunable, choices=choices)
        if "default" in entries:
            default_node = entries.value("default")
            path = entries.field("default")
            text = self._default_text(default_node, port_type, path)
            if blackboard_key(text) is None:
                self._check_default(spec, text, default_node, path)
            if direction != "input" and blackboard_key(text) is None:
                self.fail(default_node, path, f"the default of an {direction} port must be a blackboard "
                          f"key such as '{{{name}}}'")
            spec = replace(spec, default=text)
        return spec

    def _check_default(self, spec: PortSpec, text: str, node: yaml.Node, path: str) -> None:
        if spec.choices and text not in spec.choices:
            self.fail(node, path, f"'{text}' is not one of the choices {', '.join(spec.choices)}")
        try:
            value = replace(spec, minimum=None, maximum=None, choices=()).parse(text)
        except PortValueError as err:
            self.fail(node, path, str(err))
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            low, high = spec.minimum, spec.maximum
            if low is not None and high is not None and not low <= value <= high:
                self.fail(node, path, f"{node.value} is outside the port's bounds "
                          f"[{number_text(low)}, {number_text(high)}]")
            if low is not None and value < low:
                self.fail(node, path, f"{node.value} is outside the port's bounds >= {number_text(low)}")
            if high is not None and value > high:
                self.fail(node, path, f"{node.value} is outside the port's bounds <= {number_text(high)}")

    def _default_text(self, node: yaml.Node, port_type: str, path: str) -> str:
        """The XML text of a default value, checked against the YAML type written."""
        if not isinstance(node, yaml.ScalarNode):
            self.fail(node, path, f"expected a single value, got {kind_of(node)}")
        if node.tag == STR and blackboard_key(node.value) is not None:
            return node.value
        if port_type == "double":
            return repr(self.number(node, path))
        if port_type in ("int", "unsigned"):
            return str(self.integer(node, path))
        if port_type == "bool":
            return "true" if self.boolean(node, path) else "false"
        if node.tag != STR:
            self.fail(node, path, f"the default of a string port must be a string (quote it), "
                      f"got {kind_of(node)}")
        return node.value

    # -- safety, groups, subtasks, reference trees ---------------------------

    def _safety(self, node: yaml.Node, leaves: dict[str, NodeSpec],
                flags: dict[str, tuple[str, int]]) -> dict[str, str]:
        safety: dict[str, str] = {}
        listed_at: dict[str, int] = {}
        for index, item in enumerate(self.sequence(node, "safety_conditions")):
            path = join("safety_conditions", index)
            try:
                if isinstance(item, yaml.MappingNode):
                    entries = self.mapping(item, path, SAFETY_FIELDS)
                    id_node = entries.value("id")
                    cond_id = entries.string("id")
                    safe_when = entries.choice("safe_when", SAFE_WHEN)
                else:
                    id_node = item
                    cond_id = self.string(item, path)
                    safe_when = SUCCESS
                self._require_leaf(cond_id, CONDITION, leaves, id_node, path)
                if cond_id in listed_at:
                    self.fail(id_node, path, f"'{cond_id}' is listed twice (first at line {listed_at[cond_id]})")
                if cond_id in flags and flags[cond_id][0] != safe_when:
                    self.fail(id_node, path, f"'{cond_id}' is listed with safe_when {safe_when} but marked "
                              f"'safety: true' (safe when it succeeds) at line {flags[cond_id][1]}")
                listed_at[cond_id] = line_of(id_node)
                safety[cond_id] = safe_when
            except Abort:
                continue
        for cond_id, (safe_when, _) in flags.items():
            safety.setdefault(cond_id, safe_when)
        return safety

    def _require_leaf(self, leaf_id: str, category: str, leaves: dict[str, NodeSpec],
                      node: yaml.Node, path: str) -> None:
        if leaf_id not in self.declared:
            candidates = [i for i, (c, _) in self.declared.items() if c == category]
            self.fail(node, path, f"unknown {category} '{leaf_id}'{did_you_mean(leaf_id, candidates)}")
        declared_category = self.declared[leaf_id][0]
        if declared_category != category:
            article = "an" if declared_category == ACTION else "a"
            other = "an" if category == ACTION else "a"
            self.fail(node, path, f"'{leaf_id}' is {article} {declared_category}, not {other} {category}")
        if leaf_id not in leaves:
            raise Abort()                       # its own entry is broken and already reported

    def _declare_entry(self, item: yaml.Node, key: str, index: int, kind: str,
                       declared: dict[str, int]) -> tuple[str | None, str]:
        """Peek at a group/subtask entry's id, refuse a duplicate, record its line.

        Returns the id (None if absent or bad) and the entry's field path.
        """
        id_node = mapping_value(item, "id")
        entry_id = None
        if id_node is not None:
            entry_id = self.soft(lambda: self.name(id_node, join(join(key, index), "id"), GROUP_ID,
                                                   GROUP_NAME_RULE), None)
        if entry_id is None:
            return None, join(key, index)
        if entry_id in declared:
            self.fail(id_node, join(join(key, entry_id), "id"),
                      f"duplicate {kind} id (first at line {declared[entry_id]})")
        declared[entry_id] = line_of(id_node)
        return entry_id, join(key, entry_id)

    def _groups(self, node: yaml.Node, leaves: dict[str, NodeSpec]) -> dict[str, Group]:
        groups: dict[str, Group] = {}
        for index, item in enumerate(self.sequence(node, "groups", non_empty=True)):
            try:
                group_id, where = self._declare_entry(item, "groups", index, "group", self.declared_groups)
                entries = self.mapping(item, where, GROUP_FIELDS)
                if group_id is None:
                    continue
                description = entries.string("description")
                members: dict[str, tuple[str, ...]] = {}
                ok = True
                for key, category in (("conditions", CONDITION), ("actions", ACTION)):
                    try:
                        members[key] = self._members(entries, key, category, leaves,
                                                     allow_empty=category == CONDITION)
                    except Abort:
                        ok = False
                if not ok:
                    continue
                groups[group_id] = Group(id=group_id, conditions=members["conditions"],
                                         actions=members["actions"], description=description,
                                         line=line_of(item))
            except Abort:
                continue
        return groups

    def _members(self, entries: Entries, key: str, category: str, leaves: dict[str, NodeSpec], *,
                 allow_empty: bool = False) -> tuple[str, ...]:
        items = entries.sequence(key)
        if not items and not allow_empty:
            self.fail(entries.value(key), entries.field(key),
                      f"must not be empty: a group needs at least one {category}")
        ids: list[str] = []
        ok = True
        for index, item in enumerate(items):
            path = join(entries.field(key), index)
            try:
                leaf_id = self.string(item, path)
                self._require_leaf(leaf_id, category, leaves, item, path)
                if leaf_id in ids:
                    self.fail(item, path, f"'{leaf_id}' is listed twice")
                ids.append(leaf_id)
            except Abort:
                ok = False
        if not ok:
            raise Abort()
        return tuple(ids)

    def _subtasks(self, node: yaml.Node, groups: dict[str, Group]) -> dict[str, Subtask]:
        subtasks: dict[str, Subtask] = {}
        declared: dict[str, int] = {}
        for index, item in enumerate(self.sequence(node, "subtasks", non_empty=True)):
            try:
                subtask_id, where = self._declare_entry(item, "subtasks", index, "subtask", declared)
                entries = self.mapping(item, where, SUBTASK_FIELDS)
                if subtask_id is None:
                    continue
                name = entries.string("name")
                description = entries.string("description")
                ids: list[str] = []
                ok = True
                for position, group_node in enumerate(entries.sequence("groups", non_empty=True)):
                    path = join(entries.field("groups"), position)
                    try:
                        group_id = self.string(group_node, path)
                        if group_id not in self.declared_groups:
                            self.fail(group_node, path, f"unknown group '{group_id}'"
                                      f"{did_you_mean(group_id, self.declared_groups)}")
                        if group_id not in groups:
                            raise Abort()       # its own entry is broken and already reported
                        if group_id in ids:
                            self.fail(group_node, path, f"group '{group_id}' is listed twice")
                        ids.append(group_id)
                    except Abort:
                        ok = False
                if not ok:
                    continue
                subtasks[subtask_id] = Subtask(id=subtask_id, name=name, groups=tuple(ids),
                                               description=description, line=line_of(item))
            except Abort:
                continue
        return subtasks

    def _references(self, node: yaml.Node) -> dict[str, Path]:
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, "reference_trees", f"expected a mapping of purpose to XML path, got {kind_of(node)}")
        base = self.path.parent if self.path is not None else Path.cwd()
        references: dict[str, Path] = {}
        for key_node, value_node in node.value:
            try:
                purpose = self.name(key_node, "reference_trees", GROUP_ID, GROUP_NAME_RULE)
                path = join("reference_trees", purpose)
                if purpose in references:
                    self.fail(key_node, path, "appears twice")
                relative = self.string(value_node, path)
                target = (base / relative).resolve()
                if not target.is_file():
                    self.fail(value_node, path, f"no file {relative} (looked for {target})")
                if target.suffix.lower() != ".xml":
                    self.fail(value_node, path, f"{relative} is not an .xml tree")
                references[purpose] = target
            except Abort:
                continue
        return references
