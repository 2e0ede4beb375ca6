"""A rollout-free objective with a known optimum, for testing and timing the search.

The real fitness (f = M_r + T_r + S_r over batched rollouts) costs tens of
milliseconds or more per tree and its optimum is unknown. To check that
search finds what it should, and to time the search's own overhead, this
objective scores a tree from its structure alone, in the same form and
ranges as the real one:

- M_r: for each target branch (an action with the conditions that should
  gate it), the best match among the tree's branches with that action:
  half the weight for the action, the other half in proportion to the
  target conditions present right before it in its sequence, less 0.1 per
  condition there that is not a target; plus 0.2 for every consecutive pair
  of targets whose actions stand in the target order (depth first); plus,
  per port target, up to its weight for a value close to the target
  (1 - |v - v*| / range); less `bloat_penalty` per action occurrence that no
  target asks for.
- T_r: the analysis' time benefit (mean t_a / τ_a), times `time_weight`.
- S_r: 1 if the static analysis finds every needs_safety action guarded
  and every `reflex` action stands, depth first, before the first
  needs_safety action (standing in for the rollouts' collision check);
  -inf otherwise.

`reward` maps f to [0, 1] by the largest attainable f (unsafe -> 0), and
`income` is f / f_manual when a manual tree is given, as for the scenario fitness.
`coop_search_like(library)` is the instance the tests and the benchmark
use with the default library.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from bt_synth.analysis import analyze, time_benefit
from bt_synth.library import Library
from bt_synth.nodes import ACTION, CONDITION, SEQUENCE
from bt_synth.plan import PlanRow, build_plan
from bt_synth.search.budget import Evaluation
from bt_synth.tree import BehaviorTree


@dataclass(frozen=True)
class TargetBranch:
    action: str
    conditions: tuple[tuple[str, bool], ...]          # (condition id, under an Inverter)
    weight: float = 1.0


@dataclass(frozen=True)
class PortTarget:
    leaf: str
    port: str
    value: float
    weight: float = 0.25


class SyntheticObjective:
    """Scores trees by structure (see the module docstring); an evaluator for `EvaluationBudget`."""

    def __init__(self, library: Library, *, targets: Iterable[TargetBranch],
                 port_targets: Iterable[PortTarget] = (), reflexes: Iterable[str] = (),
                 bloat_penalty: float = 0.05, time_weight: float = 0.1, manual: BehaviorTree | None = None):
        self.library = library
        self.targets = tuple(targets)
        self.port_targets = tuple(port_targets)
        self.reflexes = tuple(reflexes)
        self.bloat_penalty = bloat_penalty
        self.time_weight = time_weight
        self.calls = 0
        self.best_possible = (sum(t.weight for t in self.targets) + 0.2 * max(len(self.targets) - 1, 0)
                              + sum(p.weight for p in self.port_targets) + time_weight + 1.0)
        self.manual_f = None
        if manual is not None:
            self.manual_f = self._score(manual)[0]

    @staticmethod
    def coop_search_like(library: Library, manual: BehaviorTree | None = None) -> SyntheticObjective:
        return SyntheticObjective(
            library,
            targets=(TargetBranch("AvoidObstacle", (("ObstacleAhead", False),)),
                     TargetBranch("EvadeThreat", (("ThreatInRange", False),)),
                     TargetBranch("Search", (("AreaCovered", True),)),
                     TargetBranch("ReturnHome", (("EnergyLow", False),), weight=0.5)),
            port_targets=(PortTarget("Search", "speed", 2.0), PortTarget("ObstacleAhead", "range", 50.0)),
            reflexes=("AvoidObstacle",),
            manual=manual)

    def evaluate(self, tree: BehaviorTree) -> Evaluation:
        self.calls += 1
        f, components = self._score(tree)
        safe = math.isfinite(f)
        reward = min(max(f / self.best_possible, 0.0), 1.0) if safe else 0.0
        income = None
        if self.manual_f is not None and self.manual_f > 0 and safe:
            income = f / self.manual_f
        elif self.manual_f is not None and not safe:
            income = -math.inf
        return Evaluation(f=f, reward=reward, safe=safe, income=income, components=components)

    def _score(self, tree: BehaviorTree) -> tuple[float, dict]:
        catalogue = self.library.catalogue
        rows = build_plan(tree, catalogue).rows
        order: list[tuple[str, frozenset]] = []           # (action, gating conditions) depth first

        def condition(row: PlanRow) -> tuple[str, bool] | None:
            if row.id == "Inverter":
                inner = condition(rows[row.children[0]])
                return None if inner is None else (inner[0], not inner[1])
            return (row.id, False) if row.category == CONDITION else None

        def visit(row: PlanRow) -> None:
            if row.spec.family == SEQUENCE:
                gates: list[tuple[str, bool]] = []
                for child in (rows[k] for k in row.children):
                    gate = condition(child)
                    if gate is not None:
                        gates.append(gate)
                    elif child.category == ACTION:
                        order.append((child.id, frozenset(gates)))
                    else:
                        visit(child)
                return
            if row.category == ACTION:
                order.append((row.id, frozenset()))
                return
            for k in row.children:
                visit(rows[k])

        visit(rows[0])
        task = 0.0
        first_index: list[int | None] = []
        for target in self.targets:
            best = 0.0
            first = None
            wanted = set(target.conditions)
            for k, (action, gates) in enumerate(order):
                if action != target.action:
                    continue
                first = k if first is None else first
                share = len(wanted & gates) / len(wanted) if wanted else 1.0
                extra = len(gates - wanted)
                best = max(best, target.weight * (0.5 + 0.5 * share) - 0.1 * extra)
            task += best
            first_index.append(first)
        for a, b in zip(first_index, first_index[1:]):
            if a is not None and b is not None and a < b:
                task += 0.2
        ports = 0.0
        for port_target in self.port_targets:
            spec = catalogue.get(port_target.leaf).port_spec(port_target.port)
            if spec is None or spec.minimum is None or spec.maximum is None:
                raise ValueError(f"port target {port_target.leaf}.{port_target.port}: "
                                 "the library has no such port with a minimum and a maximum")
            span = spec.maximum - spec.minimum
            values = [float(row.port(port_target.port).value) for row in rows
                      if row.id == port_target.leaf and not row.port(port_target.port).is_reference]
            if values:
                ports += port_target.weight * max(1.0 - abs(v - port_target.value) / span for v in values)
        wanted_actions = {t.action for t in self.targets}
        bloat = self.bloat_penalty * sum(1 for action, _ in order if action not in wanted_actions)
        analysis = analyze(tree, self.library)
        t_r = self.time_weight * time_benefit(analysis)
        safe = analysis.safe
        needs = [k for k, (action, _) in enumerate(order) if catalogue.get(action).needs_safety]
        for reflex in self.reflexes:
            positions = [k for k, (action, _) in enumerate(order) if action == reflex]
            if not positions or (needs and positions[0] > needs[0]):
                safe = False
        m_r = task + ports - bloat
        s_r = 1.0 if safe else -math.inf
        return m_r + t_r + s_r, {"M_r": m_r, "T_r": t_r, "S_r": s_r}


