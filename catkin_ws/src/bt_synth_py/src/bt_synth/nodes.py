"""Node types and their ports: the one source for validation and TreeNodesModel.

Every node type the project knows is described by a `NodeSpec`: its ID, its
category (control, decorator, condition, action, subtree), how many children
it takes and its ports (`PortSpec`: name, type, default, description,
bounds). The XML reader validates against these specs, the XML writer
exports the custom ones as `<TreeNodesModel>`, the engine reads default port
values from them and search reads the bounds of tunable ports. Nothing else
declares ports.

The built-in specs follow BehaviorTree.CPP v4 (names, port names, defaults);
`V3_ALIASES` maps the BT.CPP v3 / Groot 1 spellings onto them. Custom
conditions and actions come from a mission library (`library.py`) and are
added to a `NodeCatalogue` next to the built-ins.

Port values in a tree are strings: a literal (`"30"`) or a blackboard
reference (`"{target_range}"`). `PortSpec.parse` turns a literal into its
typed value and raises `PortValueError` with a readable reason.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field

from bt_synth import literals

CONTROL = "control"
DECORATOR = "decorator"
CONDITION = "condition"
ACTION = "action"
SUBTREE = "subtree"
CATEGORIES = (CONTROL, DECORATOR, CONDITION, ACTION, SUBTREE)

# Families of controls: the rule by which the children's outcomes make the
# control's. Code that reasons about trees (analysis, objectives) asks a
# spec for its family instead of keeping its own lists of IDs.
SEQUENCE = "sequence"   # children in order; the first FAILURE fails it, all SUCCESS succeed
FALLBACK = "fallback"   # children in order; the first SUCCESS succeeds it, all FAILURE fail
PARALLEL = "parallel"   # all children ticked; success/failure by counting
FAMILIES = (SEQUENCE, FALLBACK, PARALLEL)

PORT_TYPES = ("int", "unsigned", "double", "bool", "string")
_BLACKBOARD_REF = re.compile(r"^\{([A-Za-z_@][A-Za-z0-9_.\-]*)\}$")


# BT.CPP v4's pre/post-condition attributes (scripts), in the order BT.CPP evaluates them.
PRE_CONDITIONS = ("_failureIf", "_successIf", "_skipIf", "_while")
POST_CONDITIONS = ("_onHalted", "_onFailure", "_onSuccess", "_post")
CONDITION_ATTRIBUTES = PRE_CONDITIONS + POST_CONDITIONS


class PortValueError(ValueError):
    """A port value that does not parse as the declared type or is out of bounds."""


def blackboard_key(value: str) -> str | None:
    """The key of a `{key}` reference, or None for a literal."""
    m = _BLACKBOARD_REF.match(value.strip())
    return m.group(1) if m else None


@dataclass(frozen=True)
class PortSpec:
    """One port of a node type.

    - `type`: one of int, unsigned, double, bool, string.
    - `default`: the XML text used when the port is absent; None means the
      port is required.
    - `minimum` / `maximum`: inclusive bounds for numeric ports; search
      tunes a port only if both are given and `tunable` is true.
    - `direction`: input, output or inout (BT.CPP's PortDirection).
    - `choices`: for string ports, the accepted literal values (empty: any).
    """

    name: str
    type: str = "string"
    default: str | None = None
    description: str = ""
    direction: str = "input"
    minimum: float | None = None
    maximum: float | None = None
    tunable: bool = False
    choices: tuple[str, ...] = ()

    @property
    def required(self) -> bool:
        return self.default is None

    def parse(self, text: str) -> object:
        """Parse a literal value (not a `{key}` reference) as BT.CPP's convertFromString does.

        `literals.py` says what BT.CPP accepts; a string is taken verbatim.
        """
        if self.type == "string":
            if self.choices and text not in self.choices:
                raise PortValueError(f"port '{self.name}' expects one of {', '.join(self.choices)}, got '{text}'")
            return text
        value: int | float
        try:
            if self.type == "bool":
                return literals.parse_bool(text)
            if self.type in ("int", "unsigned"):
                value = literals.parse_int(text, self.type)
            elif self.type == "double":
                value = literals.parse_double(text)
            else:
                raise PortValueError(f"port '{self.name}' has unknown type '{self.type}'")
        except literals.LiteralError as exc:
            kind = {"bool": "a bool", "double": "a number", "int": "an integer",
                    "unsigned": "an unsigned integer"}[self.type]
            raise PortValueError(f"port '{self.name}' expects {kind}, got '{text}': {exc}") from None
        if self.minimum is not None and value < self.minimum:
            raise PortValueError(f"port '{self.name}' = {text} is below its minimum {self.minimum:g}")
        if self.maximum is not None and value > self.maximum:
            raise PortValueError(f"port '{self.name}' = {text} is above its maximum {self.maximum:g}")
        return value

    def check(self, text: str) -> None:
        """Raise PortValueError unless `text` is a valid literal or a `{key}` reference."""
        key = blackboard_key(text)
        if key is None:
            self.parse(text)
        elif self.type != "string" and text != text.strip():
            # BT.CPP's loader takes only an exact `{key}` as a reference on a typed port and
            # tries to convert anything else, which fails.
            raise PortValueError(f"port '{self.name}' = '{text}': BT.CPP refuses blanks around "
                                 f"a {{key}} reference on a {self.type} port")


@dataclass(frozen=True)
class NodeSpec:
    """A node type: ID, category, child count bounds and ports.

    `max_children` None means unbounded. Leaves (conditions, actions) take
    no children; decorators exactly one. For custom leaves, `time` is the
    judgment time T_i (conditions) or execution time t_i (actions) in
    seconds, and `needs_safety` marks actions that must be guarded by a
    safety condition (paper Def. 4). An action's `code` (>= 1, unique in
    its library) is what it writes into `Observation.action_code` when it
    runs, and `reacts` marks the actions that answer a classified enemy
    (the rollout's response time ends at the first of them).

    `family` is a control's rule for combining its children's outcomes
    (`SEQUENCE`, `FALLBACK`, `PARALLEL`; empty for other categories), and
    `reactive` marks the controls that tick their earlier children again on
    every tick, so a condition among them is re-judged while a later child
    runs.
    """

    id: str
    category: str
    family: str = ""
    reactive: bool = False
    ports: tuple[PortSpec, ...] = ()
    min_children: int = 0
    max_children: int | None = 0
    description: str = ""
    builtin: bool = False
    time: float = 0.0
    needs_safety: bool = False
    code: int = 0
    reacts: bool = False
    line: int | None = field(default=None, compare=False)

    def port_spec(self, name: str) -> PortSpec | None:
        for p in self.ports:
            if p.name == name:
                return p
        return None

    @property
    def port_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.ports)

    def resolved_ports(self, given: dict[str, str]) -> dict[str, str]:
        """Port texts with defaults filled in (raises KeyError on a missing required port)."""
        out = {}
        for p in self.ports:
            if p.name in given:
                out[p.name] = given[p.name]
            elif p.default is not None:
                out[p.name] = p.default
            else:
                raise KeyError(p.name)
        return out


def _control(id: str, family: str, description: str, *ports: PortSpec,
             reactive: bool = False) -> NodeSpec:
    return NodeSpec(id=id, category=CONTROL, family=family, reactive=reactive, ports=tuple(ports),
                    min_children=1, max_children=None, description=description, builtin=True)


def _decorator(id: str, description: str, *ports: PortSpec) -> NodeSpec:
    return NodeSpec(id=id, category=DECORATOR, ports=tuple(ports), min_children=1,
                    max_children=1, description=description, builtin=True)


def _switch(cases: int) -> NodeSpec:
    return NodeSpec(
        id=f"Switch{cases}", category=CONTROL, min_children=cases + 1, max_children=cases + 1,
        builtin=True,
        description=f"Ticks the child of the first case_i equal to `variable` (as strings, as "
                    f"integers or as numbers), else the last child; {cases} cases.",
        ports=(PortSpec("variable", "string", None, "the value to match, usually {key}"),
               *(PortSpec(f"case_{i}", "string", None, f"value of case {i}")
                 for i in range(1, cases + 1))))


BUILTIN_NODES: dict[str, NodeSpec] = {spec.id: spec for spec in (
    _control("Sequence", SEQUENCE,
             "Ticks children in order; resumes at a RUNNING child; fails on the first FAILURE."),
    _control("SequenceWithMemory", SEQUENCE,
             "Like Sequence, but a child that succeeded is not ticked again until the whole sequence "
             "succeeds or fails (or is halted)."),
    _control("ReactiveSequence", SEQUENCE,
             "Ticks every child from the first on every tick; a child that fails halts the running one.",
             reactive=True),
    _control("Fallback", FALLBACK, "Ticks children in order until one succeeds; resumes at a RUNNING child."),
    _control("ReactiveFallback", FALLBACK,
             "Ticks every child from the first on every tick; a child that succeeds halts the running one.",
             reactive=True),
    _control("Parallel", PARALLEL, "Ticks all children; succeeds or fails when enough children have.",
             PortSpec("success_count", "int", "-1",
                      "children that must succeed; negative counts from the number of children (-1: all)"),
             PortSpec("failure_count", "int", "1",
                      "children that must fail; negative counts from the number of children (-1: all)")),
    _decorator("Inverter", "SUCCESS becomes FAILURE and vice versa; RUNNING passes through."),
    _decorator("ForceSuccess", "Returns SUCCESS whenever the child has finished."),
    _decorator("ForceFailure", "Returns FAILURE whenever the child has finished."),
    _decorator("Repeat", "Ticks the child again after each SUCCESS, up to num_cycles times; FAILURE stops it.",
               PortSpec("num_cycles", "int", None, "repetitions; -1 repeats forever")),
    _decorator("RetryUntilSuccessful", "Ticks the child again after each FAILURE, up to num_attempts times.",
               PortSpec("num_attempts", "int", None, "attempts; -1 retries forever")),
    _decorator("Timeout", "Halts the child and fails if it is still RUNNING after msec milliseconds.",
               PortSpec("msec", "unsigned", None, "time limit in milliseconds")),
    _decorator("KeepRunningUntilFailure", "Returns RUNNING while the child succeeds; FAILURE when it fails."),
    # BT.CPP v4's other controls combine their children by rules of their own: no family.
    NodeSpec(id="IfThenElse", category=CONTROL, min_children=2, max_children=3, builtin=True,
             description="Ticks the first child; on SUCCESS the second, otherwise the third (FAILURE "
                         "without one). The branch is kept until it completes."),
    NodeSpec(id="WhileDoElse", category=CONTROL, min_children=2, max_children=3, builtin=True,
             description="Ticks the first child on every tick; on SUCCESS the second, otherwise the "
                         "third (FAILURE without one), halting the other branch."),
    *(_switch(cases) for cases in range(2, 7)),
    _control("ParallelAll", "", "Ticks every child until all have completed; FAILURE if at least "
                            "max_failures of them failed, else SUCCESS.",
             PortSpec("max_failures", "int", "1",
                      "failures that make it fail; negative counts from the number of children")),
    _decorator("RunOnce", "Ticks the child until it completes once; afterwards SKIPPED, or the "
                          "same status again if then_skip is false.",
               PortSpec("then_skip", "bool", "true",
                        "after the first run: SKIPPED if true, the first run's status if false")),
    _decorator("Delay", "Waits delay_msec milliseconds (on the tick clock), RUNNING, then ticks the child.",
               PortSpec("delay_msec", "unsigned", None, "delay in milliseconds")),
    _decorator("Precondition", "Ticks the child only if the script `if` is true; otherwise returns `else`.",
               PortSpec("if", "string", None, "script; the child runs while it is true at the start"),
               PortSpec("else", "string", "FAILURE", "status when the script is false",
                        choices=("SUCCESS", "FAILURE", "SKIPPED", "RUNNING"))),
    NodeSpec(id="AlwaysSuccess", category=ACTION, builtin=True, description="Returns SUCCESS."),
    NodeSpec(id="AlwaysFailure", category=ACTION, builtin=True, description="Returns FAILURE."),
    NodeSpec(id="Script", category=ACTION, builtin=True,
             description="Runs a script on the blackboard; always SUCCESS.",
             ports=(PortSpec("code", "string", None, "statements of the scripting language"),)),
    NodeSpec(id="ScriptCondition", category=CONDITION, builtin=True,
             description="SUCCESS if the script's value is true, FAILURE if it is false.",
             ports=(PortSpec("code", "string", None, "an expression that is true or false"),)),
    NodeSpec(id="SubTree", category=SUBTREE, min_children=0, max_children=0, builtin=True,
             description="Ticks another BehaviorTree of the document with its own, remapped blackboard.",
             ports=(PortSpec("_autoremap", "bool", "false",
                             "remap every port of the subtree to the key of the same name"),)),
)}

# BehaviorTree.CPP v3 / Groot 1 spellings of the built-ins, and v3 port names.
V3_ALIASES: dict[str, str] = {
    "SequenceStar": "SequenceWithMemory",
    "RetryUntilSuccesful": "RetryUntilSuccessful",
    "SubTreePlus": "SubTree",
}
V3_PORT_ALIASES: dict[str, dict[str, str]] = {
    "Parallel": {"success_threshold": "success_count", "failure_threshold": "failure_count"},
}
# The v3 writer uses these spellings.
# (BT.CPP v3 and Groot 1 register the retry decorator as "RetryUntilSuccesful", sic.)
V3_NAMES: dict[str, str] = {"SequenceWithMemory": "SequenceStar",
                            "RetryUntilSuccessful": "RetryUntilSuccesful"}
V3_PORT_NAMES: dict[str, dict[str, str]] = {
    "Parallel": {"success_count": "success_threshold", "failure_count": "failure_threshold"},
}


class UnknownNodeError(KeyError):
    pass


class NodeCatalogue:
    """The node types one tree may use: the built-ins plus a library's leaves."""

    def __init__(self, custom: Iterable[NodeSpec] = ()):
        self._specs: dict[str, NodeSpec] = dict(BUILTIN_NODES)
        for spec in custom:
            self.add(spec)

    def add(self, spec: NodeSpec) -> None:
        if spec.id in self._specs:
            raise ValueError(f"node ID '{spec.id}' is already defined")
        if spec.category not in CATEGORIES:
            raise ValueError(f"node '{spec.id}' has unknown category '{spec.category}'")
        if spec.family and (spec.category != CONTROL or spec.family not in FAMILIES):
            raise ValueError(f"node '{spec.id}' ({spec.category}) cannot have family '{spec.family}'")
        self._specs[spec.id] = spec

    def __contains__(self, node_id: str) -> bool:
        return node_id in self._specs or node_id in V3_ALIASES

    def get(self, node_id: str) -> NodeSpec:
        node_id = V3_ALIASES.get(node_id, node_id)
        try:
            return self._specs[node_id]
        except KeyError:
            raise UnknownNodeError(node_id) from None

    @property
    def custom(self) -> list[NodeSpec]:
        return [s for s in self._specs.values() if not s.builtin]

    @property
    def ids(self) -> list[str]:
        return list(self._specs)

    def conditions(self) -> list[NodeSpec]:
        return [s for s in self._specs.values() if s.category == CONDITION]

    def actions(self) -> list[NodeSpec]:
        return [s for s in self._specs.values() if s.category == ACTION]
