"""Static analysis of a behavior tree: time limit τ per action, safety, counts.

`analyze(tree, library)` answers, for every action occurrence of a tree, the
questions of paper Def. 3 (timeliness), Def. 4 (security) and Fig. 12
(condition checks), from the tree's structure and the library's times alone:
no ticking, no rollout. It is what `bt-synth analyze` prints and what the
fitness takes T_r and the static part of S_r from.

The time limit τ (paper Def. 3, Eq. 6, 12, 13)
-----------------------------------------------
τ of an action is the worst-case time from the tick entering the root until
the action has executed:

    τ = Σ T_i (conditions judged on the way) + Σ t_j (actions that must
        finish on the way) + n·t_c + t_a

- The way to an action is fixed by its control path. At every control node
  on the path, the children before the one on the path are ticked first and
  must return what lets the tick move on: SUCCESS under a Sequence,
  SequenceWithMemory or ReactiveSequence; FAILURE under a Fallback or
  ReactiveFallback; anything under a Parallel (each earlier child charged
  with its costlier outcome). Decorators on the path just pass the tick.
- Each earlier sibling is charged the worst case (largest time) over the
  ways it can return the required status in one tick, computed bottom-up:
  a Sequence fails at its first failing child, a Fallback succeeds at its
  first succeeding child, an Inverter swaps the statuses, ForceSuccess /
  ForceFailure take either outcome of the child, Repeat and
  RetryUntilSuccessful charge their cycles (an unbounded count has no bounded
  worst case), a Timeout may fail by expiring after `msec`.
- Branches are skipped by their conditions. When a subtree on the way must
  fail (or succeed), the worst case is taken over the ways it can do so
  without an action returning FAILURE: a branch whose conditions hold
  commits the tick to its action, and falling through after an action
  failed is recovery, not decision. Only when no such way exists (a bare
  action, a subtree that can only fail through an action) is an action
  failure counted, with its full execution time; the report says so.
- n counts control-node ticks: every non-leaf node the tick passes through
  on the way costs one t_c, the root and the nodes on the path as well as
  those inside skipped siblings. Controls, decorators and SubTree nodes
  alike (a SubTree is a node BT.CPP ticks); the action itself is a leaf.

τ is given as a symbolic expression in T[...], t[...] and t_c, e.g.
`T[JudgeTargetType] + 2*T[CapacityLeft] + T[InPursueRange] + 10*t_c +
t[Pursue]`, and as a number. Besides τ from the root, each action gets τ
measured from every SubTree node on its path ("from discovering the target
to executing the action" is the paper's Eq. 12: the reference tree's
ThreatEstimation subtree).

Security (paper Def. 4)
-----------------------
An action that `needs_safety` must be guarded: on every way the tick can
reach it, a safety condition of the library has been judged in that tick
and returned the status that establishes the security domain
(`Library.safety_conditions`: `InSafeDomain` when it succeeds,
`ObstacleAhead` when it fails). The facts that hold on reaching an action
are collected from the earlier siblings on its path: what must be true for
a Sequence-like sibling to have succeeded or a Fallback-like sibling to have
failed, over all its ways (an Inverter flips the status a condition must
have had; a subtree that may succeed either way proves only what both ways
prove). So `Sequence(InSafeDomain, Pursue)`,
`Sequence(Inverter(ObstacleAhead), Pursue)` and
`Fallback(ObstacleAhead, Pursue)` guard Pursue; `Sequence(ObstacleAhead,
Pursue)` and `Parallel(InSafeDomain, Pursue)` do not. A guard is
`rechecked` when the node it sits under is reactive (ReactiveSequence /
ReactiveFallback), i.e. it is judged again on every tick while the action
runs; under a plain Sequence it is judged only when the action starts. The
verdict (`safe`) requires every needs_safety action to be guarded and names
those that are not.

Condition checks (paper Fig. 12)
--------------------------------
The conditions judged on the worst-case way from the root to an action are
its condition checks; a condition judged more than once on that way with
the same ports (after defaults and SubTree remapping) is a redundant check.
Node counts are taken over the expanded tree (every SubTree body counted
once per use), by type and by category.

Time benefit T_r
----------------
`time_benefit(analysis)` = the mean over the tree's action occurrences of
t_a / τ_a (τ from the root; an action with no bounded τ counts 0; a tree
without actions scores 0). It lies in [0, 1]: 1 when every action is
reached with no decision time at all, lower the more judging and ticking
precedes the actions. Being a ratio of times it needs no scale of its own,
and a redundant check or an extra control level always lowers it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from bt_synth.errors import InputError
from bt_synth.library import FAILURE, SUCCESS, Library
from bt_synth.nodes import (
    ACTION,
    CONDITION,
    CONDITION_ATTRIBUTES,
    CONTROL,
    DECORATOR,
    FALLBACK,
    PARALLEL,
    SEQUENCE,
    SUBTREE,
    NodeSpec,
    PortValueError,
)
from bt_synth.plan import PlanRow, TreePlan, build_plan
from bt_synth.tree import BehaviorTree, Node, port_text

# The decorators whose outcome rules `_compute_ways` and `_compute_facts` implement.
ANALYSED_DECORATORS = frozenset({"Inverter", "ForceSuccess", "ForceFailure", "Repeat", "RetryUntilSuccessful",
                                 "Timeout", "KeepRunningUntilFailure"})

_FLIP = {SUCCESS: FAILURE, FAILURE: SUCCESS}


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class ConditionCheck:
    """One condition judgment on the way to an action."""

    condition: str
    ports: tuple[tuple[str, str], ...]
    status: str
    line: int | None = None

    @property
    def label(self) -> str:
        if not self.ports:
            return self.condition
        return self.condition + "(" + ", ".join(f"{k}={v}" for k, v in self.ports) + ")"

    def to_dict(self) -> dict:
        return {"condition": self.condition, "ports": dict(self.ports), "status": self.status,
                "line": self.line}


@dataclass(frozen=True)
class TimeLimit:
    """τ as terms and as a number (seconds); `bounded` False means no finite worst case."""

    action: str
    bounded: bool
    action_time: float = 0.0
    conditions: tuple[tuple[str, int], ...] = ()
    actions: tuple[tuple[str, int], ...] = ()
    control_ticks: int = 0
    waits: float = 0.0
    value: float = float("inf")
    assumes_action_failure: bool = False
    checks: tuple[ConditionCheck, ...] = ()

    @property
    def expression(self) -> str:
        if not self.bounded:
            return "unbounded"
        terms = [_times("T", cid, n) for cid, n in self.conditions]
        final_count = 1
        for aid, n in self.actions:
            if aid == self.action:
                final_count += n
            else:
                terms.append(_times("t", aid, n))
        if self.waits:
            terms.append(f"{self.waits:g}")
        if self.control_ticks:
            terms.append("t_c" if self.control_ticks == 1 else f"{self.control_ticks}*t_c")
        terms.append(_times("t", self.action, final_count))
        return " + ".join(terms)

    def to_dict(self) -> dict:
        return {
            "expression": self.expression,
            "value": _round(self.value) if self.bounded else None,
            "bounded": self.bounded,
            "terms": {"conditions": dict(self.conditions), "actions": dict(self.actions),
                      "control_ticks": self.control_ticks, "waits": _round(self.waits),
                      "action": self.action},
            "assumes_action_failure": self.assumes_action_failure,
        }


@dataclass(frozen=True)
class Guard:
    """A safety condition established on the way to an action."""

    condition: str
    safe_when: str
    at: str
    line: int | None
    rechecked: bool

    def to_dict(self) -> dict:
        return {"condition": self.condition, "safe_when": self.safe_when, "at": self.at,
                "line": self.line, "rechecked": self.rechecked}


@dataclass(frozen=True)
class PathStep:
    id: str
    name: str
    line: int | None
    subtree: str = ""

    @property
    def label(self) -> str:
        return _label(self.id, self.name, self.subtree)

    def to_dict(self) -> dict:
        out = {"id": self.id, "name": self.name, "line": self.line}
        if self.subtree:
            out["subtree"] = self.subtree
        return out


@dataclass(frozen=True)
class ActionReport:
    """Everything the analysis says about one action occurrence."""

    action: str
    name: str
    line: int | None
    needs_safety: bool
    path: tuple[PathStep, ...]
    tau: TimeLimit
    tau_from: tuple[tuple[PathStep, TimeLimit], ...]
    guards: tuple[Guard, ...]

    @property
    def label(self) -> str:
        return _label(self.action, self.name, "")

    @property
    def path_text(self) -> str:
        return " > ".join(step.label for step in self.path)

    @property
    def guarded(self) -> bool:
        return bool(self.guards)

    @property
    def unguarded(self) -> bool:
        return self.needs_safety and not self.guards

    @property
    def condition_checks(self) -> tuple[ConditionCheck, ...]:
        return self.tau.checks

    @property
    def redundant_checks(self) -> list[tuple[ConditionCheck, int]]:
        """Conditions judged more than once with the same ports: (first check, count)."""
        counts: Counter = Counter((c.condition, c.ports) for c in self.tau.checks)
        seen: set = set()
        out = []
        for check in self.tau.checks:
            key = (check.condition, check.ports)
            if counts[key] > 1 and key not in seen:
                seen.add(key)
                out.append((check, counts[key]))
        return out

    def to_dict(self) -> dict:
        return {
            "action": self.action,
            "name": self.name,
            "line": self.line,
            "needs_safety": self.needs_safety,
            "path": [step.to_dict() for step in self.path],
            "path_text": self.path_text,
            "tau": self.tau.to_dict(),
            "tau_from": [dict(step.to_dict(), label=step.label, tau=limit.to_dict())
                         for step, limit in self.tau_from],
            "guarded": self.guarded,
            "guards": [g.to_dict() for g in self.guards],
            "condition_checks": [c.to_dict() for c in self.condition_checks],
            "check_count": len(self.condition_checks),
            "redundant_checks": [dict(check.to_dict(), count=count)
                                 for check, count in self.redundant_checks],
        }


@dataclass(frozen=True)
class TreeAnalysis:
    """The analysis of one tree against one library."""

    tree: str
    library: str
    t_c: float
    actions: tuple[ActionReport, ...]
    counts_by_type: tuple[tuple[str, int], ...]
    counts_by_category: tuple[tuple[str, int], ...]
    depth: int
    times: tuple[tuple[str, str, float], ...] = field(default=())

    @property
    def node_count(self) -> int:
        return sum(n for _, n in self.counts_by_type)

    @property
    def unguarded(self) -> list[ActionReport]:
        return [a for a in self.actions if a.unguarded]

    @property
    def safe(self) -> bool:
        return not self.unguarded

    def action(self, action_id: str, name: str | None = None) -> ActionReport:
        """The first occurrence of an action (optionally with a given instance name)."""
        for report in self.actions:
            if report.action == action_id and (name is None or report.name == name):
                return report
        raise KeyError(action_id if name is None else f"{action_id} '{name}'")

    def to_dict(self) -> dict:
        return {
            "tree": self.tree,
            "library": self.library,
            "t_c": self.t_c,
            "times": {"T": {i: t for kind, i, t in self.times if kind == CONDITION},
                      "t": {i: t for kind, i, t in self.times if kind == ACTION}},
            "node_counts": {"total": self.node_count, "depth": self.depth,
                            "by_category": dict(self.counts_by_category),
                            "by_type": dict(self.counts_by_type)},
            "safety": {"safe": self.safe,
                       "unguarded": [{"action": a.action, "name": a.name, "line": a.line,
                                      "path_text": a.path_text} for a in self.unguarded]},
            "time_benefit": _round(time_benefit(self)),
            "actions": [a.to_dict() for a in self.actions],
        }

    def format_text(self) -> str:
        lines = [f"Tree {self.tree}   library {self.library}   t_c = {self.t_c:g} s"]
        cats = ", ".join(f"{cat} {n}" for cat, n in self.counts_by_category)
        lines.append(f"Nodes: {self.node_count} ({cats}), depth {self.depth}")
        lines.append("  by type: " + ", ".join(f"{t} {n}" for t, n in self.counts_by_type))
        if self.safe:
            lines.append("Safety (Def. 4): SAFE, every action that needs safety is guarded")
        else:
            lines.append("Safety (Def. 4): UNSAFE, unguarded: " + ", ".join(
                f"{a.label} (line {a.line})" if a.line else a.label for a in self.unguarded))
        lines.append(f"Time benefit T_r = mean t_a/tau_a = {time_benefit(self):.4f}")
        lines.append("")
        header = f"{'#':>3}  {'action':<28} {'line':>5} {'tau [s]':>9} {'checks':>6}  safety"
        lines.append(header)
        lines.append("-" * len(header))
        for k, a in enumerate(self.actions, 1):
            value = f"{a.tau.value:.3f}" if a.tau.bounded else "unbounded"
            if not a.needs_safety:
                verdict = "needs no guard"
            elif a.guards:
                verdict = "guarded"
            else:
                verdict = "UNGUARDED"
            line = str(a.line) if a.line is not None else "-"
            lines.append(f"{k:>3}  {a.label:<28} {line:>5} {value:>9} {len(a.condition_checks):>6}  {verdict}")
        for k, a in enumerate(self.actions, 1):
            lines.append("")
            lines.append(f"{k}. {a.label}" + (f"  (line {a.line})" if a.line else ""))
            lines.append(f"   path: {a.path_text}")
            lines.append(f"   tau = {a.tau.expression}" + (f" = {a.tau.value:.3f} s" if a.tau.bounded else ""))
            if a.tau.assumes_action_failure:
                lines.append("         (the worst case lets an earlier action fail: no branch on the way "
                             "is skipped by conditions alone)")
            for step, limit in a.tau_from:
                tail = f" = {limit.value:.3f} s" if limit.bounded else ""
                lines.append(f"   tau from {step.label}: {limit.expression}{tail}")
            if a.condition_checks:
                lines.append("   checks: " + ", ".join(
                    c.label + ("" if c.status == SUCCESS else " (fails)") for c in a.condition_checks))
            for check, count in a.redundant_checks:
                lines.append(f"   redundant: {check.label} judged {count} times")
            for g in a.guards:
                how = "re-judged every tick" if g.rechecked else "judged when the action starts"
                sense = "succeeds" if g.safe_when == SUCCESS else "fails"
                lines.append(f"   guard: {g.condition} {sense}, under {g.at}, {how}")
            if a.unguarded:
                lines.append("   UNGUARDED: no safety condition is established on the way to this action")
        return "\n".join(lines)


def time_benefit(analysis: TreeAnalysis) -> float:
    """T_r = mean over action occurrences of t_a / τ_a, in [0, 1] (see module doc)."""
    if not analysis.actions:
        return 0.0
    total = 0.0
    for report in analysis.actions:
        limit = report.tau
        if not limit.bounded:
            continue
        total += limit.action_time / limit.value if limit.value > 0 else 1.0
    return total / len(analysis.actions)


# --------------------------------------------------------------------------- analysis


def analyze(tree: BehaviorTree, library: Library, *, source: str | None = None) -> TreeAnalysis:
    """Analyse `tree` against `library`; `source` names the tree file in errors."""
    return _Analyzer(tree, library, source).run()


@dataclass(frozen=True)
class _Way:
    """One way through a subtree: what it costs and which conditions it judges."""

    value: float = 0.0
    checks: tuple[ConditionCheck, ...] = ()
    actions: tuple[str, ...] = ()
    ticks: int = 0
    waits: float = 0.0
    action_failure: bool = False

    def __add__(self, other: _Way) -> _Way:
        return _Way(self.value + other.value, self.checks + other.checks, self.actions + other.actions,
                    self.ticks + other.ticks, self.waits + other.waits,
                    self.action_failure or other.action_failure)


def _worst(*ways: _Way | None) -> _Way | None:
    best = None
    for way in ways:
        if way is not None and (best is None or way.value > best.value + 1e-12):
            best = way
    return best


def _pair(ways: Iterable[_Way | None]) -> tuple[_Way | None, _Way | None]:
    """The (clean, any) pair from the two ways `ways` yields."""
    clean, anyway = ways
    return clean, anyway


def _chain(*ways: _Way | None) -> _Way | None:
    total = _Way()
    for way in ways:
        if way is None:
            return None
        total = total + way
    return total


@dataclass
class _Site:
    """One node occurrence of the expanded tree."""

    index: int
    node: Node
    spec: NodeSpec
    row: PlanRow
    parent: _Site | None
    children: list[_Site] = field(default_factory=list)
    ports: tuple[tuple[str, str], ...] = ()

    @property
    def step(self) -> PathStep:
        return PathStep(id=self.spec.id, name=self.node.name, line=self.node.line,
                        subtree=self.node.subtree)


class _Analyzer:
    def __init__(self, tree: BehaviorTree, library: Library, source: str | None):
        self.tree = tree
        self.library = library
        self.source = source
        self.t_c = library.t_c
        self.plan: TreePlan = build_plan(tree, library.catalogue, path=source,
                                         origin=f"not a built-in and not in library '{library.name}'")
        self.sites: list[_Site] = []
        self._ways: dict[tuple[int, str], tuple[_Way | None, _Way | None]] = {}
        self._facts: dict[tuple[int, str], frozenset | None] = {}

    def error(self, message: str, node: Node) -> InputError:
        return InputError(message, self.source, node.line)

    # -- the plan's rows as sites ---------------------------------------------

    def run(self) -> TreeAnalysis:
        for row in self.plan.rows:
            parent = None if row.parent is None else self.sites[row.parent]
            site = _Site(index=row.index, node=row.node, spec=row.spec, row=row, parent=parent)
            self.sites.append(site)
            if parent is not None:
                parent.children.append(site)
            scripted = [key for key, _ in row.node.ports if key in CONDITION_ATTRIBUTES]
            if scripted:
                raise self.error(f"the analysis does not know the semantics of the scripted "
                                 f"pre/post-condition {scripted[0]} on '{row.node.id}'", row.node)
            if row.category in (CONDITION, ACTION) and row.spec.builtin:
                raise self.error(f"the analysis does not know the semantics of '{row.node.id}'", row.node)
            if row.category in (CONDITION, ACTION):
                site.ports = self._leaf_ports(row)
            elif row.category != SUBTREE and row.spec.family not in (SEQUENCE, FALLBACK, PARALLEL) \
                    and row.id not in ANALYSED_DECORATORS:
                raise self.error(f"the analysis does not know the semantics of '{row.node.id}'", row.node)
        reports = []
        for site in self.sites:
            if site.spec.category == ACTION:
                reports.append(self._report(site))
        by_type = Counter(s.spec.id for s in self.sites)
        by_category = Counter(s.spec.category for s in self.sites)
        used = {(s.spec.category, s.node.id): s.spec.time for s in self.sites
                if s.spec.category in (CONDITION, ACTION)}
        return TreeAnalysis(
            tree=self.tree.main,
            library=self.library.name or (str(self.library.path) if self.library.path else ""),
            t_c=self.t_c,
            actions=tuple(reports),
            counts_by_type=tuple(sorted(by_type.items(), key=lambda kv: (-kv[1], kv[0]))),
            counts_by_category=tuple((c, by_category[c]) for c in (CONTROL, DECORATOR, SUBTREE,
                                                                    CONDITION, ACTION) if by_category[c]),
            depth=self.plan.depth(),
            times=tuple(sorted((cat, nid, t) for (cat, nid), t in used.items())),
        )

    def _resolve(self, row: PlanRow, key: str) -> tuple[str, bool]:
        """The outermost name of a blackboard key of `row`: (text, is_literal)."""
        text, literal, scope = self.plan.resolve(row.scope, key)
        if literal:
            return text, True
        at = self.plan.scopes[scope]
        return "{" + text + "}" + (f"@{at.path}" if at.parent is not None else ""), False

    def _leaf_ports(self, row: PlanRow) -> tuple[tuple[str, str], ...]:
        out = []
        for binding in row.ports:
            if binding.key is not None:
                text, is_literal = self._resolve(row, binding.key)
                if not is_literal:
                    out.append((binding.name, text))
                    continue
                try:
                    value = binding.spec.parse(text)
                except PortValueError as err:
                    raise self.error(f"'{row.node.id}': {err}", row.node) from None
            else:
                value = binding.value
            out.append((binding.name, port_text(value)))
        return tuple(sorted(out))

    # -- worst-case ways -----------------------------------------------------

    def _count(self, site: _Site, port: str) -> int | None:
        """A literal count port (Repeat num_cycles, Retry num_attempts); None if from the blackboard."""
        binding = site.row.port(port)
        if binding.key is None:
            return int(binding.value)
        text, literal = self._resolve(site.row, binding.key)
        if not literal:
            return None
        try:
            return int(binding.spec.parse(text))  # type: ignore[call-overload]   # an int port parses to int
        except PortValueError as err:
            raise self.error(f"'{site.node.id}': {err}", site.node) from None

    def ways(self, site: _Site, outcome: str) -> tuple[_Way | None, _Way | None]:
        """(worst way without an action failure, worst way of any kind) to return `outcome`."""
        key = (site.index, outcome)
        if key not in self._ways:
            self._ways[key] = self._compute_ways(site, outcome)
        return self._ways[key]

    def preferred(self, site: _Site, outcome: str) -> _Way | None:
        clean, anyway = self.ways(site, outcome)
        return clean if clean is not None else anyway

    def _either(self, site: _Site) -> tuple[_Way | None, _Way | None]:
        s_clean, s_any = self.ways(site, SUCCESS)
        f_clean, f_any = self.ways(site, FAILURE)
        return _worst(s_clean, f_clean), _worst(s_any, f_any)

    def _compute_ways(self, site: _Site, outcome: str) -> tuple[_Way | None, _Way | None]:
        spec, node = site.spec, site.node
        kind = spec.id                          # v3 spellings resolve to the v4 spec
        if spec.category == CONDITION:
            check = ConditionCheck(node.id, site.ports, outcome, node.line)
            way = _Way(value=spec.time, checks=(check,))
            return way, way
        if spec.category == ACTION:
            way = _Way(value=spec.time, actions=(node.id,), action_failure=(outcome == FAILURE))
            return (way if outcome == SUCCESS else None), way
        tick = _Way(value=self.t_c, ticks=1)
        kids = site.children
        if spec.category == SUBTREE:
            return _pair(_chain(tick, w) for w in self.ways(kids[0], outcome))
        if spec.family in (SEQUENCE, FALLBACK):
            through = SUCCESS if spec.family == SEQUENCE else FAILURE
            result = []
            for pick in (0, 1):
                if outcome == through:
                    result.append(_chain(tick, *(self.ways(c, through)[pick] for c in kids)))
                else:
                    best = None
                    for i, child in enumerate(kids):
                        best = _worst(best, _chain(tick, *(self.ways(c, through)[pick] for c in kids[:i]),
                                                   self.ways(child, outcome)[pick]))
                    result.append(best)
            return _pair(result)
        if spec.family == PARALLEL:
            return _pair(_chain(tick, *(self._either(c)[pick] for c in kids)) for pick in (0, 1))
        child = kids[0]
        if kind == "Inverter":
            return _pair(_chain(tick, w) for w in self.ways(child, _FLIP[outcome]))
        if kind in ("ForceSuccess", "ForceFailure"):
            forced = SUCCESS if kind == "ForceSuccess" else FAILURE
            if outcome != forced:
                return None, None
            return _pair(_chain(tick, w) for w in self._either(child))
        if kind == "KeepRunningUntilFailure":
            if outcome == SUCCESS:
                return None, None
            return _pair(_chain(tick, w) for w in self.ways(child, FAILURE))
        if kind == "Timeout":
            clean, anyway = (_chain(tick, w) for w in self.ways(child, outcome))
            if outcome == FAILURE:
                msec = self._count(site, "msec")
                if msec is not None:
                    expiry = _Way(value=self.t_c + msec / 1000.0, ticks=1, waits=msec / 1000.0,
                                  action_failure=True)
                    anyway = _worst(anyway, expiry)
            return clean, anyway
        if kind in ("Repeat", "RetryUntilSuccessful"):
            port = "num_cycles" if kind == "Repeat" else "num_attempts"
            count = self._count(site, port)
            if count is None:
                count = 1                       # a count from the blackboard: charged once
            # Repeat loops on SUCCESS, Retry on FAILURE; the other status ends it at once.
            loop = SUCCESS if kind == "Repeat" else FAILURE
            result = []
            for pick in (0, 1):
                looped = self.ways(child, loop)[pick]
                ended = self.ways(child, _FLIP[loop])[pick]
                if count < 0:                   # forever: only the ending status is bounded...
                    result.append(None)         # ...after an unbounded number of cycles
                elif count == 0:
                    result.append(tick if outcome == loop else None)
                elif outcome == loop:
                    result.append(_chain(tick, *([looped] * count)))
                else:
                    best = None
                    for done in range(count):
                        best = _worst(best, _chain(tick, *([looped] * done), ended))
                    result.append(best)
            return _pair(result)
        raise self.error(f"the analysis does not know the semantics of '{node.id}'", node)

    # -- facts for guards ----------------------------------------------------

    def facts(self, site: _Site, outcome: str) -> frozenset | None:
        """(condition, status) pairs that hold whenever `site` returns `outcome`; None if it cannot."""
        key = (site.index, outcome)
        if key not in self._facts:
            self._facts[key] = self._compute_facts(site, outcome)
        return self._facts[key]

    def _compute_facts(self, site: _Site, outcome: str) -> frozenset | None:
        spec, node = site.spec, site.node
        kind = spec.id                          # v3 spellings resolve to the v4 spec
        if spec.category == CONDITION:
            return frozenset({(node.id, outcome)})
        if spec.category == ACTION:
            return frozenset()
        kids = site.children
        if spec.category == SUBTREE:
            return self.facts(kids[0], outcome)
        if spec.family in (SEQUENCE, FALLBACK):
            through = SUCCESS if spec.family == SEQUENCE else FAILURE
            if outcome == through:
                total: frozenset = frozenset()
                for child in kids:
                    f = self.facts(child, through)
                    if f is None:
                        return None
                    total |= f
                return total
            options = []
            before: frozenset | None = frozenset()
            for child in kids:
                if before is None:
                    break
                f = self.facts(child, outcome)
                if f is not None:
                    options.append(before | f)
                passed = self.facts(child, through)
                before = None if passed is None else before | passed
            return _intersection(options)
        if spec.family == PARALLEL:
            return frozenset()
        child = kids[0]
        if kind == "Inverter":
            return self.facts(child, _FLIP[outcome])
        if kind in ("ForceSuccess", "ForceFailure"):
            forced = SUCCESS if kind == "ForceSuccess" else FAILURE
            if outcome != forced:
                return None
            return _intersection([f for f in (self.facts(child, SUCCESS), self.facts(child, FAILURE))
                                  if f is not None])
        if kind == "KeepRunningUntilFailure":
            return None if outcome == SUCCESS else self.facts(child, FAILURE)
        if kind == "Timeout":
            return self.facts(child, SUCCESS) if outcome == SUCCESS else frozenset()
        if kind in ("Repeat", "RetryUntilSuccessful"):
            port = "num_cycles" if kind == "Repeat" else "num_attempts"
            count = self._count(site, port)
            loop = SUCCESS if kind == "Repeat" else FAILURE
            if count == 0:
                return frozenset() if outcome == loop else None
            if count is not None and count < 0 and outcome == loop:
                return None
            return self.facts(child, outcome)
        raise self.error(f"the analysis does not know the semantics of '{node.id}'", node)

    # -- per action ----------------------------------------------------------

    def _report(self, action: _Site) -> ActionReport:
        chain: list[_Site] = []
        site: _Site | None = action
        while site is not None:
            chain.append(site)
            site = site.parent
        chain.reverse()                         # root ... action

        starts = [0] + [i for i, s in enumerate(chain[:-1]) if s.spec.category == SUBTREE]
        limits = [self._limit(chain[i:]) for i in starts]

        guards: list[Guard] = []
        seen: set = set()
        for parent, child in zip(chain[:-1], chain[1:]):
            if parent.spec.family == SEQUENCE:
                required = SUCCESS
            elif parent.spec.family == FALLBACK:
                required = FAILURE
            else:
                continue
            for sibling in parent.children[:parent.children.index(child)]:
                for cond_id, status in sorted(self.facts(sibling, required) or ()):
                    if self.library.guards_when(cond_id, status) and (cond_id, parent.index) not in seen:
                        seen.add((cond_id, parent.index))
                        guards.append(Guard(condition=cond_id, safe_when=status,
                                            at=parent.step.label, line=parent.node.line,
                                            rechecked=parent.spec.reactive))
        return ActionReport(
            action=action.node.id, name=action.node.name, line=action.node.line,
            needs_safety=action.spec.needs_safety,
            path=tuple(s.step for s in chain),
            tau=limits[0],
            tau_from=tuple((chain[i].step, limit) for i, limit in zip(starts[1:], limits[1:])),
            guards=tuple(guards))

    def _limit(self, chain: list[_Site]) -> TimeLimit:
        action = chain[-1]
        total: _Way | None = _Way()
        for parent, child in zip(chain[:-1], chain[1:]):
            total = _chain(total, _Way(value=self.t_c, ticks=1))
            earlier = parent.children[:parent.children.index(child)]
            if parent.spec.family == SEQUENCE:
                total = _chain(total, *(self.preferred(s, SUCCESS) for s in earlier))
            elif parent.spec.family == FALLBACK:
                total = _chain(total, *(self.preferred(s, FAILURE) for s in earlier))
            elif parent.spec.family == PARALLEL:
                total = _chain(total, *(_pick(self._either(s)) for s in earlier))
            if total is None:
                break
        if total is None:
            return TimeLimit(action=action.node.id, bounded=False, action_time=action.spec.time)
        final = _Way(value=action.spec.time)
        total = total + final
        return TimeLimit(
            action=action.node.id, bounded=True, action_time=action.spec.time,
            conditions=tuple(_ordered_counts(c.condition for c in total.checks)),
            actions=tuple(_ordered_counts(total.actions)),
            control_ticks=total.ticks, waits=total.waits, value=total.value,
            assumes_action_failure=total.action_failure, checks=total.checks)


def _pick(pair: tuple[_Way | None, _Way | None]) -> _Way | None:
    return pair[0] if pair[0] is not None else pair[1]


def _intersection(sets: list[frozenset]) -> frozenset | None:
    if not sets:
        return None
    out = sets[0]
    for s in sets[1:]:
        out &= s
    return out


def _ordered_counts(items: Iterable[str]) -> list[tuple[str, int]]:
    counts: dict[str, int] = {}
    for item in items:
        counts[item] = counts.get(item, 0) + 1
    return list(counts.items())


def _times(kind: str, node_id: str, n: int) -> str:
    term = f"{kind}[{node_id}]"
    return term if n == 1 else f"{n}*{term}"


def _label(node_id: str, name: str, subtree: str) -> str:
    if node_id == "SubTree":
        return f"SubTree {subtree}" + (f" '{name}'" if name and name != subtree else "")
    return name if name else node_id


def _round(value: float) -> float:
    return round(value, 9)
