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
- Validation is strict and located. The file is composed with PyYAML's
  safe composer, so every value keeps the line it came from, and every
  problem (unknown key, wrong type, unknown or duplicate id, empty group,
  bad bounds, negative time, a default outside its bounds) is reported as
  `path:line: message`. All problems found in one pass are raised together
  as `InputErrors`; a single one as `InputError`. Nothing is defaulted
  silently: the few optional keys have defaults stated in FORMAT.md.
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

import difflib
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from bt_synth.errors import InputError, InputErrors
from bt_synth.yaml_nodes import compose_limited, kind_of as _kind, line_of as _line, mapping_value as _mapping_value
from bt_synth.nodes import (ACTION, BUILTIN_NODES, CONDITION, PORT_TYPES, V3_ALIASES,
                            NodeCatalogue, NodeSpec, PortSpec, PortValueError, blackboard_key)

SUCCESS = "success"
FAILURE = "failure"
SAFE_WHEN = (SUCCESS, FAILURE)

LEAF_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
PORT_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
GROUP_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")
RESERVED_PORT_NAMES = frozenset({"name", "ID"})
PORT_DIRECTIONS = ("input", "output", "inout")
NUMERIC_TYPES = ("int", "unsigned", "double")

TOP_KEYS_REQUIRED = ("t_c", "conditions", "actions", "safety_conditions")
TOP_KEYS_OPTIONAL = ("groups", "subtasks", "name", "description", "reference_trees")
CONDITION_KEYS_REQUIRED = ("id", "description", "judgment_time")
CONDITION_KEYS_OPTIONAL = ("ports", "safety")
ACTION_KEYS_REQUIRED = ("id", "description", "execution_time", "needs_safety")
ACTION_KEYS_OPTIONAL = ("ports",)
PORT_KEYS_REQUIRED = ("type", "description")
PORT_KEYS_OPTIONAL = ("default", "min", "max", "tunable", "choices", "direction")
GROUP_KEYS_REQUIRED = ("id", "conditions", "actions")
GROUP_KEYS_OPTIONAL = ("description",)
SUBTASK_KEYS_REQUIRED = ("id", "name", "groups")
SUBTASK_KEYS_OPTIONAL = ("description",)
SAFETY_KEYS_REQUIRED = ("id", "safe_when")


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
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read library: {err.strerror or err}", str(path)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[:err.start].count(b"\n") + 1
        raise InputError("library is not UTF-8 text", str(path), line) from None
    return parse_library(text, path=path)


def parse_library(text: str, *, path: Path | str | None = None) -> Library:
    """Validate library YAML text; `path` names it in errors and anchors reference_trees."""
    return _LibraryReader(text, Path(path) if path is not None else None).read()


# --------------------------------------------------------------------------- reading


class _Abort(Exception):
    """A problem that makes the rest of an entry meaningless (already recorded)."""


class _LibraryReader:
    """One pass over the composed YAML, collecting every problem it finds."""

    def __init__(self, text: str, path: Path | None):
        self.text = text
        self.path = path
        self.where = str(path) if path is not None else "<library>"
        self.errors: list[InputError] = []
        self._constructor = yaml.constructor.SafeConstructor()
        # Every id read, valid entry or not: later references to an entry that
        # was already reported as broken are not reported again.
        self.declared: dict[str, tuple[str, int]] = {}
        self.declared_groups: dict[str, int] = {}

    # -- error helpers -------------------------------------------------------

    def error(self, message: str, node: yaml.Node | int | None) -> None:
        line = node if isinstance(node, int) or node is None else _line(node)
        self.errors.append(InputError(message, self.where, line))

    def fail(self, message: str, node: yaml.Node | int | None) -> None:
        self.error(message, node)
        raise _Abort()

    # -- typed access --------------------------------------------------------

    def mapping(self, node: yaml.Node, what: str, required: tuple[str, ...],
                optional: tuple[str, ...]) -> dict[str, tuple[yaml.Node, yaml.Node]]:
        """Keys of a mapping -> (key node, value node); unknown/missing/duplicate keys are errors."""
        if not isinstance(node, yaml.MappingNode):
            self.fail(f"{what} must be a mapping, got {_kind(node)}", node)
        out: dict[str, tuple[yaml.Node, yaml.Node]] = {}
        allowed = required + optional
        hinted: set[str] = set()
        for key_node, value_node in node.value:
            if not (isinstance(key_node, yaml.ScalarNode) and key_node.tag == "tag:yaml.org,2002:str"):
                self.error(f"{what}: keys must be names, got {_kind(key_node)}", key_node)
                continue
            key = key_node.value
            if key in out:
                self.error(f"{what}: duplicate key '{key}' (first at line {_line(out[key][0])})", key_node)
                continue
            if key not in allowed:
                hint = _did_you_mean(key, allowed)
                hinted.update(difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6))
                self.error(f"{what}: unknown key '{key}'{hint}; expected "
                           f"{', '.join(allowed)}", key_node)
                continue
            out[key] = (key_node, value_node)
        missing = [k for k in required if k not in out]
        if missing and set(missing) <= hinted:
            raise _Abort()                      # the misspelt key was named already
        if missing:
            self.fail(f"{what}: missing required key{'s' if len(missing) > 1 else ''} "
                      f"{', '.join(repr(k) for k in missing)}", node)
        return out

    def scalar(self, node: yaml.Node) -> Any:
        return self._constructor.construct_object(node)

    def string(self, node: yaml.Node, what: str, *, allow_empty: bool = False) -> str:
        if not (isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:str"):
            self.fail(f"{what} must be a string, got {_kind(node)}", node)
        value = str(node.value)
        if not allow_empty and not value.strip():
            self.fail(f"{what} must not be empty", node)
        return value

    def number(self, node: yaml.Node, what: str) -> float:
        if not (isinstance(node, yaml.ScalarNode)
                and node.tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")):
            self.fail(f"{what} must be a number, got {_kind(node)}", node)
        value = float(self.scalar(node))
        if not math.isfinite(value):
            self.fail(f"{what} must be a finite number, got {node.value}", node)
        return value

    def boolean(self, node: yaml.Node, what: str) -> bool:
        if not (isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:bool"):
            self.fail(f"{what} must be true or false, got {_kind(node)}", node)
        return bool(self.scalar(node))

    def sequence(self, node: yaml.Node, what: str) -> list[yaml.Node]:
        if not isinstance(node, yaml.SequenceNode):
            self.fail(f"{what} must be a list, got {_kind(node)}", node)
        return list(node.value)

    def identifier(self, node: yaml.Node, what: str, pattern: re.Pattern) -> str:
        value = self.string(node, what)
        if not pattern.match(value):
            self.fail(f"{what} '{value}' is not a valid name (letters, digits, '_'; "
                      f"starting with a letter)", node)
        return value

    # -- the file ------------------------------------------------------------

    def read(self) -> Library:
        try:
            root = self._compose()
            library = self._read_root(root)
        except _Abort:
            library = None
        if self.errors:
            if len(self.errors) == 1:
                raise self.errors[0]
            raise InputErrors(self.errors)
        assert library is not None
        return library

    def _compose(self) -> yaml.Node:
        try:
            root = compose_limited(self.text, self.where)
        except InputError as err:
            self.fail(err.message, err.line)
        except yaml.MarkedYAMLError as err:
            mark = err.problem_mark or err.context_mark
            problem = err.problem or err.context or "malformed YAML"
            if err.problem and err.context and err.context.startswith("expected"):
                problem = f"{err.context}, {err.problem}"
            self.fail(f"YAML syntax error: {problem}", mark.line + 1 if mark else None)
        except yaml.YAMLError as err:
            self.fail(f"YAML error: {err}", None)
        if root is None:
            self.fail("library is empty", 1)
        return root

    def _read_root(self, root: yaml.Node) -> Library:
        top = self.mapping(root, "library", TOP_KEYS_REQUIRED, TOP_KEYS_OPTIONAL)
        name = description = ""
        if "name" in top:
            name = self._soft(lambda: self.string(top["name"][1], "name"), "")
        if "description" in top:
            description = self._soft(lambda: self.string(top["description"][1], "description"), "")
        t_c = self._soft(lambda: self._t_c(top["t_c"][1]), 0.0)

        leaves: dict[str, NodeSpec] = {}
        safety_flags: dict[str, tuple[str, int]] = {}
        for key, category in (("conditions", CONDITION), ("actions", ACTION)):
            items = self._soft(lambda: self.sequence(top[key][1], key), None)
            if items == []:
                self.error(f"{key}: the library declares no {key}", top[key][1])
            for item in items or []:
                spec = self._soft(lambda: self._leaf(item, category, safety_flags), None)
                if spec is not None:
                    leaves[spec.id] = spec

        safety = self._soft(lambda: self._safety(top["safety_conditions"][1], leaves, safety_flags), {})
        groups: dict[str, Group] = {}
        subtasks: dict[str, Subtask] = {}
        if "groups" in top:
            groups = self._soft(lambda: self._groups(top["groups"][1], leaves), {})
        if "subtasks" in top:
            subtasks = self._soft(lambda: self._subtasks(top["subtasks"][1], groups), {})
        elif "groups" in top:
            self.error("groups are declared but no subtasks use them: add 'subtasks'", top["groups"][0])
        if "subtasks" in top and "groups" not in top:
            self.error("subtasks need groups: add 'groups'", top["subtasks"][0])
        references: dict[str, Path] = {}
        if "reference_trees" in top:
            references = self._soft(lambda: self._references(top["reference_trees"][1]), {})
        if self.errors:
            raise _Abort()
        return Library(catalogue=NodeCatalogue(leaves.values()), t_c=t_c, groups=groups,
                       subtasks=subtasks, safety_conditions=safety, reference_trees=references,
                       path=self.path, name=name, description=description)

    def _soft(self, fn, fallback):
        """Run one validation step; on a recorded problem carry on with `fallback`."""
        try:
            return fn()
        except _Abort:
            return fallback

    def _t_c(self, node: yaml.Node) -> float:
        value = self.number(node, "t_c")
        if value <= 0:
            self.fail(f"t_c must be a positive time in seconds, got {node.value}", node)
        return value

    # -- leaves --------------------------------------------------------------

    def _leaf(self, node: yaml.Node, category: str,
              safety_flags: dict[str, tuple[str, int]]) -> NodeSpec:
        # The id first, so that the other messages can name the entry and a
        # broken entry still counts as declared.
        id_node = _mapping_value(node, "id")
        leaf_id = None
        if id_node is not None:
            leaf_id = self._soft(lambda: self.identifier(id_node, f"{category} id", LEAF_ID), None)
        what = f"{category} '{leaf_id}'" if leaf_id else category
        if leaf_id is not None:
            if leaf_id in BUILTIN_NODES or leaf_id in V3_ALIASES or leaf_id in (
                    "Action", "Condition", "Control", "Decorator"):
                self.fail(f"{what}: '{leaf_id}' is a built-in node type of BehaviorTree.CPP", id_node)
            if leaf_id in self.declared:
                first_category, first_line = self.declared[leaf_id]
                self.fail(f"duplicate id '{leaf_id}' (first defined as a {first_category} at line "
                          f"{first_line})", id_node)
            self.declared[leaf_id] = (category, _line(id_node))
        if category == CONDITION:
            keys = self.mapping(node, what, CONDITION_KEYS_REQUIRED, CONDITION_KEYS_OPTIONAL)
            time_key = "judgment_time"
        else:
            keys = self.mapping(node, what, ACTION_KEYS_REQUIRED, ACTION_KEYS_OPTIONAL)
            time_key = "execution_time"
        if leaf_id is None:
            raise _Abort()
        ok = True
        description = self._soft(lambda: self.string(keys["description"][1], f"{what}: description"), None)
        time_node = keys[time_key][1]
        time = self._soft(lambda: self.number(time_node, f"{what}: {time_key}"), None)
        if time is not None and time < 0:
            self.error(f"{what}: {time_key} must not be negative, got {time_node.value}", time_node)
            time = None
        needs_safety = False
        if category == ACTION:
            needs_safety = self._soft(
                lambda: self.boolean(keys["needs_safety"][1], f"{what}: needs_safety"), None)
        elif "safety" in keys:
            flag = self._soft(lambda: self.boolean(keys["safety"][1], f"{what}: safety"), None)
            if flag:
                safety_flags[leaf_id] = (SUCCESS, _line(keys["safety"][1]))
        ports: tuple[PortSpec, ...] = ()
        if "ports" in keys:
            ports = self._soft(lambda: self._ports(keys["ports"][1], what), None)
        if description is None or time is None or needs_safety is None or ports is None:
            ok = False
        if not ok:
            raise _Abort()
        return NodeSpec(id=leaf_id, category=category, ports=ports, min_children=0, max_children=0,
                        description=description, builtin=False, time=time,
                        needs_safety=bool(needs_safety), line=_line(node))

    def _ports(self, node: yaml.Node, owner: str) -> tuple[PortSpec, ...]:
        if not isinstance(node, yaml.MappingNode):
            self.fail(f"{owner}: ports must be a mapping of port name to port, got {_kind(node)}", node)
        ports: list[PortSpec] = []
        seen: dict[str, int] = {}
        ok = True
        for key_node, value_node in node.value:
            try:
                name = self.identifier(key_node, f"{owner}: port name", PORT_NAME)
                if name in RESERVED_PORT_NAMES:
                    self.fail(f"{owner}: '{name}' is reserved by BehaviorTree.CPP and cannot be a port",
                              key_node)
                if name in seen:
                    self.fail(f"{owner}: duplicate port '{name}' (first at line {seen[name]})", key_node)
                seen[name] = _line(key_node)
                ports.append(self._port(name, value_node, f"{owner}, port '{name}'"))
            except _Abort:
                ok = False
        if not ok:
            raise _Abort()
        return tuple(ports)

    def _port(self, name: str, node: yaml.Node, what: str) -> PortSpec:
        keys = self.mapping(node, what, PORT_KEYS_REQUIRED, PORT_KEYS_OPTIONAL)
        type_node = keys["type"][1]
        port_type = self.string(type_node, f"{what}: type")
        if port_type not in PORT_TYPES:
            self.fail(f"{what}: unknown type '{port_type}'{_did_you_mean(port_type, PORT_TYPES)}; "
                      f"expected {', '.join(PORT_TYPES)}", type_node)
        description = self.string(keys["description"][1], f"{what}: description")
        direction = "input"
        if "direction" in keys:
            direction = self.string(keys["direction"][1], f"{what}: direction")
            if direction not in PORT_DIRECTIONS:
                self.fail(f"{what}: direction must be one of {', '.join(PORT_DIRECTIONS)}, "
                          f"got '{direction}'", keys["direction"][1])

        bounds: dict[str, float] = {}
        for bound in ("min", "max"):
            if bound not in keys:
                continue
            bound_node = keys[bound][1]
            if port_type not in NUMERIC_TYPES:
                self.fail(f"{what}: '{bound}' is only allowed on numeric ports, not on {port_type}",
                          bound_node)
            value = self.number(bound_node, f"{what}: {bound}")
            if port_type in ("int", "unsigned") and not float(value).is_integer():
                self.fail(f"{what}: {bound} of an {port_type} port must be a whole number, "
                          f"got {bound_node.value}", bound_node)
            if port_type == "unsigned" and value < 0:
                self.fail(f"{what}: {bound} of an unsigned port must not be negative", bound_node)
            bounds[bound] = value
        if "min" in bounds and "max" in bounds and bounds["min"] > bounds["max"]:
            self.fail(f"{what}: min {keys['min'][1].value} is greater than max {keys['max'][1].value}",
                      keys["max"][1])

        choices: tuple[str, ...] = ()
        if "choices" in keys:
            choices_node = keys["choices"][1]
            if port_type != "string":
                self.fail(f"{what}: 'choices' is only allowed on string ports", choices_node)
            items = self.sequence(choices_node, f"{what}: choices")
            if not items:
                self.fail(f"{what}: choices must not be empty", choices_node)
            values = [self.string(item, f"{what}: choice") for item in items]
            duplicates = sorted({v for v in values if values.count(v) > 1})
            if duplicates:
                self.fail(f"{what}: duplicate choice '{duplicates[0]}'", choices_node)
            choices = tuple(values)

        tunable = "min" in bounds and "max" in bounds and direction == "input"
        if "tunable" in keys:
            tunable_node = keys["tunable"][1]
            tunable = self.boolean(tunable_node, f"{what}: tunable")
            if tunable and not ("min" in bounds and "max" in bounds):
                self.fail(f"{what}: a tunable port needs both min and max", tunable_node)
            if tunable and direction != "input":
                self.fail(f"{what}: only input ports can be tunable", tunable_node)

        spec = PortSpec(name=name, type=port_type, default=None, description=description,
                        direction=direction, minimum=bounds.get("min"), maximum=bounds.get("max"),
                        tunable=tunable, choices=choices)
        if "default" in keys:
            default_node = keys["default"][1]
            text = self._default_text(default_node, port_type, what)
            if blackboard_key(text) is None:
                self._check_default(spec, text, default_node, what)
            if direction != "input" and blackboard_key(text) is None:
                self.fail(f"{what}: the default of an {direction} port must be a blackboard "
                          f"key such as '{{{name}}}'", default_node)
            spec = PortSpec(name=name, type=port_type, default=text, description=description,
                            direction=direction, minimum=spec.minimum, maximum=spec.maximum,
                            tunable=tunable, choices=choices)
        return spec

    def _check_default(self, spec: PortSpec, text: str, node: yaml.Node, what: str) -> None:
        if spec.choices and text not in spec.choices:
            self.fail(f"{what}: default '{text}' is not one of the choices "
                      f"{', '.join(spec.choices)}", node)
        try:
            value = replace(spec, minimum=None, maximum=None, choices=()).parse(text)
        except PortValueError as err:
            self.fail(f"{what}: bad default: {err}", node)
            return
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            low, high = spec.minimum, spec.maximum
            if (low is not None and value < low) or (high is not None and value > high):
                span = f"[{_num(low)}, {_num(high)}]" if low is not None and high is not None else (
                    f"at least {_num(low)}" if low is not None else f"at most {_num(high)}")
                self.fail(f"{what}: default {node.value} is outside its bounds {span}", node)

    def _default_text(self, node: yaml.Node, port_type: str, what: str) -> str:
        """The XML text of a default value, checked against the YAML type written."""
        if not isinstance(node, yaml.ScalarNode):
            self.fail(f"{what}: default must be a single value, got {_kind(node)}", node)
        tag = node.tag
        if tag == "tag:yaml.org,2002:str" and blackboard_key(node.value) is not None:
            return node.value
        if port_type == "double":
            if tag not in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float"):
                self.fail(f"{what}: default must be a number, got {_kind(node)}", node)
            value = float(self.scalar(node))
            if not math.isfinite(value):
                self.fail(f"{what}: default must be a finite number, got {node.value}", node)
            return repr(value)
        if port_type in ("int", "unsigned"):
            if tag != "tag:yaml.org,2002:int":
                self.fail(f"{what}: default must be a whole number, got {_kind(node)}", node)
            return str(int(self.scalar(node)))
        if port_type == "bool":
            if tag != "tag:yaml.org,2002:bool":
                self.fail(f"{what}: default must be true or false, got {_kind(node)}", node)
            return "true" if self.scalar(node) else "false"
        if tag != "tag:yaml.org,2002:str":
            self.fail(f"{what}: default of a string port must be a string (quote it), "
                      f"got {_kind(node)}", node)
        return node.value

    # -- safety, groups, subtasks, reference trees ---------------------------

    def _safety(self, node: yaml.Node, leaves: dict[str, NodeSpec],
                flags: dict[str, tuple[str, int]]) -> dict[str, str]:
        safety: dict[str, str] = {}
        listed_at: dict[str, int] = {}
        for item in self.sequence(node, "safety_conditions"):
            try:
                if isinstance(item, yaml.MappingNode):
                    keys = self.mapping(item, "safety condition", SAFETY_KEYS_REQUIRED, ())
                    id_node = keys["id"][1]
                    cond_id = self.string(id_node, "safety condition id")
                    when_node = keys["safe_when"][1]
                    safe_when = self.string(when_node, f"safety condition '{cond_id}': safe_when")
                    if safe_when not in SAFE_WHEN:
                        self.fail(f"safety condition '{cond_id}': safe_when must be 'success' or "
                                  f"'failure', got '{safe_when}'", when_node)
                else:
                    id_node = item
                    cond_id = self.string(item, "safety condition")
                    safe_when = SUCCESS
                self._require_leaf(cond_id, CONDITION, leaves, id_node, "safety_conditions")
                if cond_id in listed_at:
                    self.fail(f"safety_conditions: '{cond_id}' is listed twice "
                              f"(first at line {listed_at[cond_id]})", id_node)
                if cond_id in flags and flags[cond_id][0] != safe_when:
                    self.fail(f"safety_conditions: '{cond_id}' is listed with safe_when {safe_when} "
                              f"but marked 'safety: true' (safe when it succeeds) at line "
                              f"{flags[cond_id][1]}", id_node)
                listed_at[cond_id] = _line(id_node)
                safety[cond_id] = safe_when
            except _Abort:
                continue
        for cond_id, (safe_when, _) in flags.items():
            safety.setdefault(cond_id, safe_when)
        return safety

    def _require_leaf(self, leaf_id: str, category: str, leaves: dict[str, NodeSpec],
                      node: yaml.Node, where: str) -> None:
        if leaf_id not in self.declared:
            candidates = [i for i, (c, _) in self.declared.items() if c == category]
            self.fail(f"{where}: unknown {category} '{leaf_id}'{_did_you_mean(leaf_id, candidates)}",
                      node)
        declared_category = self.declared[leaf_id][0]
        if declared_category != category:
            self.fail(f"{where}: '{leaf_id}' is an {declared_category}, not a {category}"
                      if declared_category == ACTION else
                      f"{where}: '{leaf_id}' is a {declared_category}, not an {category}", node)
        if leaf_id not in leaves:
            raise _Abort()                      # its own entry is broken and already reported

    def _peek_id(self, node: yaml.Node, what: str) -> str | None:
        """The id of a list entry before the entry is checked (None if absent or bad)."""
        id_node = _mapping_value(node, "id")
        if id_node is None:
            return None
        return self._soft(lambda: self.identifier(id_node, what, GROUP_ID), None)

    def _declare_entry(self, item: yaml.Node, kind: str, declared: dict[str, int]) -> tuple[str | None, str]:
        """Peek at a group/subtask entry's id, refuse a duplicate, record its line.

        Returns the id (None if absent or bad) and how messages name the entry.
        """
        entry_id = self._peek_id(item, f"{kind} id")
        if entry_id is not None:
            id_node = _mapping_value(item, "id")
            if entry_id in declared:
                self.fail(f"duplicate {kind} id '{entry_id}' (first at line {declared[entry_id]})", id_node)
            declared[entry_id] = _line(id_node)
        return entry_id, (f"{kind} '{entry_id}'" if entry_id else kind)

    def _groups(self, node: yaml.Node, leaves: dict[str, NodeSpec]) -> dict[str, Group]:
        groups: dict[str, Group] = {}
        items = self.sequence(node, "groups")
        if not items:
            self.fail("groups: the library declares no groups", node)
        for item in items:
            try:
                group_id, what = self._declare_entry(item, "group", self.declared_groups)
                keys = self.mapping(item, what, GROUP_KEYS_REQUIRED, GROUP_KEYS_OPTIONAL)
                if group_id is None:
                    continue
                description = ""
                if "description" in keys:
                    description = self.string(keys["description"][1], f"{what}: description")
                members: dict[str, tuple[str, ...]] = {}
                ok = True
                for key, category in (("conditions", CONDITION), ("actions", ACTION)):
                    try:
                        members[key] = self._members(keys[key][1], category, leaves, what, key,
                                                     allow_empty=category == CONDITION)
                    except _Abort:
                        ok = False
                if not ok:
                    continue
                groups[group_id] = Group(id=group_id, conditions=members["conditions"],
                                         actions=members["actions"], description=description,
                                         line=_line(item))
            except _Abort:
                continue
        return groups

    def _members(self, node: yaml.Node, category: str, leaves: dict[str, NodeSpec],
                 what: str, key: str, *, allow_empty: bool = False) -> tuple[str, ...]:
        items = self.sequence(node, f"{what}: {key}")
        if not items and not allow_empty:
            self.fail(f"{what} is empty: it needs at least one {category}", node)
        ids: list[str] = []
        ok = True
        for item in items:
            try:
                leaf_id = self.string(item, f"{what}: {category}")
                self._require_leaf(leaf_id, category, leaves, item, what)
                if leaf_id in ids:
                    self.fail(f"{what}: '{leaf_id}' is listed twice", item)
                ids.append(leaf_id)
            except _Abort:
                ok = False
        if not ok:
            raise _Abort()
        return tuple(ids)

    def _subtasks(self, node: yaml.Node, groups: dict[str, Group]) -> dict[str, Subtask]:
        subtasks: dict[str, Subtask] = {}
        declared: dict[str, int] = {}
        items = self.sequence(node, "subtasks")
        if not items:
            self.fail("subtasks: the library declares no subtasks", node)
        for item in items:
            try:
                subtask_id, what = self._declare_entry(item, "subtask", declared)
                keys = self.mapping(item, what, SUBTASK_KEYS_REQUIRED, SUBTASK_KEYS_OPTIONAL)
                if subtask_id is None:
                    continue
                name = self.string(keys["name"][1], f"{what}: name")
                description = ""
                if "description" in keys:
                    description = self.string(keys["description"][1], f"{what}: description")
                group_nodes = self.sequence(keys["groups"][1], f"{what}: groups")
                if not group_nodes:
                    self.fail(f"{what} has no groups", keys["groups"][1])
                ids: list[str] = []
                ok = True
                for group_node in group_nodes:
                    try:
                        group_id = self.string(group_node, f"{what}: group")
                        if group_id not in self.declared_groups:
                            self.fail(f"{what}: unknown group '{group_id}'"
                                      f"{_did_you_mean(group_id, list(self.declared_groups))}",
                                      group_node)
                        if group_id not in groups:
                            raise _Abort()      # its own entry is broken and already reported
                        if group_id in ids:
                            self.fail(f"{what}: group '{group_id}' is listed twice", group_node)
                        ids.append(group_id)
                    except _Abort:
                        ok = False
                if not ok:
                    continue
                subtasks[subtask_id] = Subtask(id=subtask_id, name=name, groups=tuple(ids),
                                               description=description, line=_line(item))
            except _Abort:
                continue
        return subtasks

    def _references(self, node: yaml.Node) -> dict[str, Path]:
        if not isinstance(node, yaml.MappingNode):
            self.fail(f"reference_trees must be a mapping of purpose to XML path, got {_kind(node)}",
                      node)
        base = self.path.parent if self.path is not None else Path.cwd()
        references: dict[str, Path] = {}
        for key_node, value_node in node.value:
            try:
                purpose = self.identifier(key_node, "reference_trees: purpose", GROUP_ID)
                if purpose in references:
                    self.fail(f"reference_trees: duplicate purpose '{purpose}'", key_node)
                relative = self.string(value_node, f"reference_trees: '{purpose}'")
                target = (base / relative).resolve()
                if not target.is_file():
                    self.fail(f"reference_trees: '{purpose}': no file {relative} "
                              f"(looked for {target})", value_node)
                if target.suffix.lower() != ".xml":
                    self.fail(f"reference_trees: '{purpose}': {relative} is not an .xml tree",
                              value_node)
                references[purpose] = target
            except _Abort:
                continue
        return references


def _num(value: float | None) -> str:
    return f"{value:g}"


def _did_you_mean(word: str, candidates) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""
