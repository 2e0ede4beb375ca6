"""The typed-mapping reader every YAML format of the project is read with.

Libraries (`library.py`) and the `mission:` section of scenarios
(`scenario.py`) are read through one `YamlReader`, so that a field is
declared once (its name, whether it is required, its default) and every
problem is worded one way:

    coop_search.yaml:52: mission.weights.time: must be >= 0 (got -1)
    auv_default.yaml:31: actions.Chase.ports.speed.min: expected a number, got a string

that is `file:line: field.path: message`. The C++ scenario reader words its
errors the same way, so a scenario's world and mission read alike.

Design choices:

- The reader works on `yaml.compose` nodes (via `compose_limited`), not on
  loaded Python values: a composed node keeps its source mark, so every
  value, key and missing key can be blamed on a line.
- Field paths join mapping keys with `.` and list positions as `[i]`, as
  the C++ reader does (`teams.red.vehicles[2].start`); readers may name a
  list entry by its id instead (`conditions.Near`) when it has one.
- A mapping is read against a field table, `{name: default}`, where
  `REQUIRED` marks a required field. A key not in the table is refused
  (with a spelling hint), a required key that is missing is refused at the
  mapping's line, a key written twice is refused. The defaults in the table
  are the ones the format documents; nothing else is defaulted.
- Errors are collected. `fail` records a problem and abandons the value
  being read (`Abort`); `soft` runs one step and carries on with a
  fallback, so one pass reports every independent problem. `finish`
  raises them: one as `InputError`, several as `InputErrors`.
- Scalars are typed by their YAML tag: `"1.0"` (quoted) is a string, not a
  number; `1` is an integer and a number, `1.5` only a number; booleans are
  YAML 1.1's (`true`, `false`, `yes`, `no`, ...).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import yaml

from bt_synth.errors import InputError, InputErrors
from bt_synth.yaml_nodes import compose_limited, kind_of, line_of

T = TypeVar("T")

STR = "tag:yaml.org,2002:str"
INT = "tag:yaml.org,2002:int"
FLOAT = "tag:yaml.org,2002:float"
BOOL = "tag:yaml.org,2002:bool"


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""The default of a field that has none: the field must be written."""


class Abort(Exception):
    """The value being read is unusable; its problem is already recorded."""


def join(path: str, key: str | int) -> str:
    """`path.key`, or `path[i]` for a list position."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def number_text(value: float) -> str:
    """A bound as messages print it (`10`, `0.5`, `1e+06`)."""
    return f"{value:g}"


class YamlReader:
    """Reads composed YAML of one file, collecting `file:line: field.path: message` problems."""

    def __init__(self, where: str):
        self.where = where
        self.errors: list[InputError] = []
        self._constructor = yaml.constructor.SafeConstructor()

    # -- problems --------------------------------------------------------------

    def error(self, at: yaml.Node | int | None, path: str, message: str) -> None:
        """Record a problem with the field at `path` (a node or a line locates it)."""
        line = at if isinstance(at, int) or at is None else line_of(at)
        self.errors.append(InputError(f"{path}: {message}" if path else message, self.where, line))

    def fail(self, at: yaml.Node | int | None, path: str, message: str) -> NoReturn:
        """Record a problem and abandon the value being read."""
        self.error(at, path, message)
        raise Abort()

    def soft(self, step: Callable[[], T], fallback: T) -> T:
        """Run one reading step; if it fails (problem recorded), carry on with `fallback`."""
        try:
            return step()
        except Abort:
            return fallback

    def finish(self) -> None:
        """Raise the problems found: one as InputError, several as InputErrors."""
        if len(self.errors) == 1:
            raise self.errors[0]
        if self.errors:
            raise InputErrors(self.errors)

    # -- the document ----------------------------------------------------------

    def compose(self, text: str, what: str) -> yaml.Node:
        """The document's root node; syntax errors, limits and an empty file are problems."""
        try:
            root = compose_limited(text, self.where)
        except InputError as err:
            self.fail(err.line, "", err.message)
        except yaml.MarkedYAMLError as err:
            mark = err.problem_mark or err.context_mark
            problem = err.problem or err.context or "malformed YAML"
            if err.problem and err.context and err.context.startswith("expected"):
                problem = f"{err.context}, {err.problem}"
            self.fail(mark.line + 1 if mark else None, "", f"YAML syntax error: {problem}")
        except yaml.YAMLError as err:
            self.fail(None, "", f"YAML error: {err}")
        if root is None:
            self.fail(1, "", f"the {what} is empty")
        return root

    # -- typed values ----------------------------------------------------------

    def mapping(self, node: yaml.Node, path: str, fields: Mapping[str, Any], *,
                what: str = "") -> Entries:
        """The entries of a mapping read against `fields` ({name: default or REQUIRED}).

        Unknown keys, keys written twice and non-name keys are problems of
        their own (the other entries are still read); a missing required
        key abandons the mapping. `what` names the mapping in the type
        error when `path` is empty (the document's root).
        """
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, path, f"expected {what or 'a mapping'}, got {kind_of(node)}")
        found: dict[str, tuple[yaml.Node, yaml.Node]] = {}
        hinted: set[str] = set()
        for key_node, value_node in node.value:
            if not (isinstance(key_node, yaml.ScalarNode) and key_node.tag == STR):
                self.error(key_node, path, f"keys must be names, got {kind_of(key_node)}")
                continue
            key = key_node.value
            if key in found:
                self.error(key_node, join(path, key),
                           f"appears twice (first at line {line_of(found[key][0])})")
                continue
            if key not in fields:
                hinted.update(difflib.get_close_matches(key, list(fields), n=1, cutoff=0.6))
                self.error(key_node, join(path, key), f"unknown field{did_you_mean(key, fields)}; "
                           f"allowed here: {', '.join(fields)}")
                continue
            found[key] = (key_node, value_node)
        missing = [k for k, default in fields.items() if default is REQUIRED and k not in found]
        for key in missing:
            if key not in hinted:           # a misspelt key was named already
                self.error(node, join(path, key), "missing required field")
        if missing:
            raise Abort()
        return Entries(self, node, path, fields, found)

    def sequence(self, node: yaml.Node, path: str, *, non_empty: bool = False) -> list[yaml.Node]:
        if not isinstance(node, yaml.SequenceNode):
            self.fail(node, path, f"expected a list, got {kind_of(node)}")
        if non_empty and not node.value:
            self.fail(node, path, "must not be empty")
        return list(node.value)

    def string(self, node: yaml.Node, path: str, *, empty: bool = False) -> str:
        """A string scalar (quoted or plain); blank only if `empty`."""
        if not (isinstance(node, yaml.ScalarNode) and node.tag == STR):
            self.fail(node, path, f"expected a string, got {kind_of(node)}")
        if not empty and not node.value.strip():
            self.fail(node, path, "must not be empty")
        return str(node.value)

    def name(self, node: yaml.Node, path: str, pattern: re.Pattern[str], rule: str) -> str:
        """A string matching `pattern`; `rule` says in words what a valid name is."""
        value = self.string(node, path)
        if not pattern.fullmatch(value):
            self.fail(node, path, f"'{value}' is not a valid name ({rule})")
        return value

    def choice(self, node: yaml.Node, path: str, choices: Iterable[str]) -> str:
        """A string that is one of `choices` (an enum field)."""
        options = tuple(choices)
        value = self.string(node, path)
        if value not in options:
            self.fail(node, path, f"'{value}' is not one of {', '.join(options)}"
                      f"{did_you_mean(value, options)}")
        return value

    def boolean(self, node: yaml.Node, path: str) -> bool:
        if not (isinstance(node, yaml.ScalarNode) and node.tag == BOOL):
            self.fail(node, path, f"expected true or false, got {kind_of(node)}")
        return bool(self._constructor.construct_object(node))

    def number(self, node: yaml.Node, path: str, *, minimum: float | None = None,
               maximum: float | None = None, above: float | None = None) -> float:
        """A finite number; `minimum`/`maximum` inclusive bounds, `above` an exclusive lower bound."""
        if not (isinstance(node, yaml.ScalarNode) and node.tag in (INT, FLOAT)):
            self.fail(node, path, f"expected a number, got {kind_of(node)}")
        value = float(self._constructor.construct_object(node))
        if not math.isfinite(value):
            self.fail(node, path, f"expected a finite number, got {node.value}")
        self._check_range(node, path, value, minimum, maximum, above)
        return value

    def integer(self, node: yaml.Node, path: str, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        """A whole number written as one (`3`, not `3.0`), within inclusive bounds."""
        if not (isinstance(node, yaml.ScalarNode) and node.tag == INT):
            self.fail(node, path, f"expected an integer, got {kind_of(node)}")
        value = int(self._constructor.construct_object(node))
        self._check_range(node, path, value, minimum, maximum, None)
        return value

    def _check_range(self, node: yaml.Node, path: str, value: float, minimum: float | None,
                     maximum: float | None, above: float | None) -> None:
        got = f"(got {node.value})"
        if above is not None and not value > above:
            self.fail(node, path, f"must be > {number_text(above)} {got}")
        if minimum is not None and maximum is not None and not minimum <= value <= maximum:
            self.fail(node, path, f"must be in [{number_text(minimum)}, {number_text(maximum)}] {got}")
        if minimum is not None and value < minimum:
            self.fail(node, path, f"must be >= {number_text(minimum)} {got}")
        if maximum is not None and value > maximum:
            self.fail(node, path, f"must be <= {number_text(maximum)} {got}")


class Entries:
    """The entries of one mapping, read through typed accessors that apply the field defaults.

    `entries.number("runs", minimum=1)` reads the field if it is written
    and returns its declared default if it is not.
    """

    def __init__(self, reader: YamlReader, node: yaml.MappingNode, path: str,
                 fields: Mapping[str, Any], found: dict[str, tuple[yaml.Node, yaml.Node]]):
        self.reader = reader
        self.node = node
        self.path = path
        self.fields = fields
        self.found = found

    def __contains__(self, key: str) -> bool:
        return key in self.found

    def value(self, key: str) -> yaml.Node:
        """The value node of a written field (KeyError if absent)."""
        return self.found[key][1]

    def key(self, key: str) -> yaml.Node:
        """The key node of a written field (KeyError if absent)."""
        return self.found[key][0]

    def at(self, key: str) -> yaml.Node:
        """Where to blame `key`: its value if written, else the mapping."""
        return self.found[key][1] if key in self.found else self.node

    def field(self, key: str) -> str:
        """The field path of `key` in this mapping."""
        return join(self.path, key)

    def default(self, key: str) -> Any:
        default = self.fields[key]
        assert default is not REQUIRED, key
        return default

    def _read(self, key: str, read: Callable[..., T], **kwargs: Any) -> T:
        if key not in self.found:
            return self.default(key)
        return read(self.found[key][1], join(self.path, key), **kwargs)

    def string(self, key: str, **kwargs: Any) -> str:
        return self._read(key, self.reader.string, **kwargs)

    def name(self, key: str, pattern: re.Pattern[str], rule: str) -> str:
        return self._read(key, self.reader.name, pattern=pattern, rule=rule)

    def choice(self, key: str, choices: Iterable[str]) -> str:
        return self._read(key, self.reader.choice, choices=choices)

    def boolean(self, key: str) -> bool:
        return self._read(key, self.reader.boolean)

    def number(self, key: str, **kwargs: Any) -> float:
        return self._read(key, self.reader.number, **kwargs)

    def integer(self, key: str, **kwargs: Any) -> int:
        return self._read(key, self.reader.integer, **kwargs)

    def sequence(self, key: str, **kwargs: Any) -> list[yaml.Node]:
        return self._read(key, self.reader.sequence, **kwargs)

    def mapping(self, key: str, fields: Mapping[str, Any]) -> Entries:
        return self.reader.mapping(self.found[key][1], join(self.path, key), fields)


def read_text(path: Path, what: str) -> str:
    """The UTF-8 text of a user file; an unreadable or undecodable file is an InputError."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read the {what}: {err.strerror or err}", str(path)) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"the {what} is not UTF-8 text", str(path), raw[:err.start].count(b"\n") + 1) from None
