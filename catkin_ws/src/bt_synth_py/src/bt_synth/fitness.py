"""The fitness of a tree in a scenario: f = M_r + T_r + S_r (paper Eq. 5-7).

One `FitnessEvaluator` per (scenario, runs, seed) turns a tree into
numbers with a stated meaning, and does it once per distinct tree:

- M_r, the task benefit, from a batched rollout of `runs` seeded runs of
  the scenario (`bt_synth.rollout`), the mean over runs of the scenario's
  metric (`mission.metric`):
    search       covered fraction of the area at the time budget minus
                 `overlap_penalty` times the fraction of the covered cells
                 swept more than once;
    adversarial  paper Eq. 2 at the end of the run, sum over the designed
                 team of L_i * v_i minus sum over the others of L_j * v_j
                 (v the survival probability, 0 once disabled), divided by
                 the designed team's total L, so 1 is "all of us intact,
                 all of them disabled";
    tracking     fraction of the control ticks in which some vehicle of the
                 team holds the target on sonar;
    hunting      0.5 + 0.5 * (1 - t/T) for an interception at time t of the
                 budget T (earlier is better, any interception beats none),
                 else 0.5 * (1 - closest approach / initial distance), at
                 least 0 (getting closer is worth something).
- T_r, the time benefit, from the static analysis of the tree
  (`analysis.time_benefit`: mean over actions of t_a / tau_a, in [0, 1]).
- S_r, the safety benefit: 1 if the tree is statically safe (every
  needs_safety action guarded, paper Def. 4) and no run had an unsafe event
  (a collision or leaving the area) of the designed team; -inf otherwise.
  With the mission's `safety_margin` (m, default 0) a run also counts as
  unsafe when a vehicle of the team came nearer than that to the area's
  edge or to an obstacle's edge (the rollout's `clearance`): a near miss.
  Why: hazards of a designed tree are rare events, and a search that sees
  4 runs per evaluation (plus 16 at validation) hands back trees whose
  hazard it never met. On coop_search a tree started from the manual tree
  (Search at 2.32 m/s, the security domain's edge margin tuned down to
  8.1 m) was safe on its 20 runs and left the area in 2 of 16 unseen runs
  (at 550 s, turning back from the south edge under ReturnHome), and came
  within 3 m of the edge in 3 more of 32; the hand-designed tree keeps at
  least 14 m from the edge and 20 m from obstacles in every one of 64 runs.
  Near misses are several times likelier than touches, so a margin makes
  the same runs show the hazard. The default keeps the paper's S_r.

f = w_task * M_r + w_time * T_r + S_r with the weights of the scenario's
mission section.

For ranking, -inf stays -inf. Inside MCTS statistics a reward must be a
bounded number (one -inf in a mean poisons a node for ever), so `reward`
maps f linearly onto [0, 1] between the smallest and the largest f a safe
tree can have in this scenario (from the metric's range, T_r in [0, 1],
S_r = 1), and an unsafe tree to 0. The normalised income of paper Fig. 9-11
is f / f_manual, the scenario's hand-designed tree being the yardstick.

Caching and counting. Results are cached by the tree's canonical text
(`BehaviorTree.canonical()`: node types, structure and every port value;
instance names do not count), so an identical tree is simulated once.
Every call of `evaluate` counts as an evaluation (`evaluations`), the ones
answered from the cache also as `cache_hits`; `rollouts` counts the trees
actually simulated. A statically unsafe tree has f = -inf whatever its
rollouts show, so by default it is not simulated (`simulate_unsafe=False`;
its M_r is then NaN); the CLI simulates it anyway to show what it does.

Batches. `evaluate_many(trees)` gives exactly `[evaluate(t) for t in
trees]` (the same results, the same counting, a tree repeated in the batch
being a cache hit), but the distinct uncached trees that need a rollout
are simulated together, up to `population` of them in one batch world of
`population` x `runs` worlds (`Rollout`, population): the world step, its
read-out, the other teams' trees and the tallies are then paid once per
tick for all of them, and trees that differ only in port values tick as
one tree. `evaluate` is a batch of one. Search hands its candidates over in
batches for that reason; `bt_synth.parallel` spreads batches over worker
processes.

Roles. For a mission with roles (`mission.roles`), `role=R` with
`role_trees` (a tree for every other role) makes the evaluator score trees
of role R jointly: each rollout runs the tree under test on R's vehicles
and the other roles' trees on theirs, in the same runs (`Rollout`, role),
and the components are the team's: M_r from the whole team's runs, T_r the
mean over the team's vehicles of their role's tree's T_r, statically safe
when every role's tree is (the unguarded actions are named
`role:action`). The cache holds for the evaluator's fixed `role_trees`;
another set of fixed trees is another evaluator. The yardstick `manual()`
is then every role on its own hand-designed tree (`mission.roles[r]
.manual_tree`), whatever `role_trees` holds. Without `role` the tree runs
for the whole team, as in a mission without roles, bit for bit.

Actions run. A simulated tree's `Fitness.actions_run` holds the ids of
the library actions a vehicle of the team ran in some tick of some run
(`RolloutResult.actions_run`); search uses it to find branches whose
action never ran (`bt_synth.search.local`, revivals). It changes no score.

Everything is seeded: the same scenario, runs and seed give the same
numbers bit for bit, whatever the batch a tree was evaluated in.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bt_synth.analysis import analyze, time_benefit
from bt_synth.engine import CompiledTree, compile_tree
from bt_synth.groot import read_tree_file
from bt_synth.leaves import default_registry
from bt_synth.library import Library, load_library
from bt_synth.rollout import Rollout, RolloutResult, RunMetrics, filled
from bt_synth.scenario import Scenario
from bt_synth.tree import BehaviorTree


@dataclass(frozen=True)
class Fitness:
    """The components of one evaluation; `f` is -inf for an unsafe tree."""

    M_r: float
    T_r: float
    S_r: float
    f: float
    statically_safe: bool
    unsafe_runs: int
    unguarded: tuple[str, ...]
    metrics: dict = field(default_factory=dict, compare=False)
    simulated: bool = True
    seconds: float = field(default=0.0, compare=False)
    actions_run: frozenset[str] | None = None     # ids of the actions the team ran in some run (None: not simulated)

    @property
    def safe(self) -> bool:
        return self.S_r > 0

    def to_dict(self) -> dict:
        return {"M_r": _json_number(self.M_r), "T_r": self.T_r, "S_r": _json_number(self.S_r),
                "f": _json_number(self.f), "safe": self.safe, "statically_safe": self.statically_safe,
                "unsafe_runs": self.unsafe_runs, "unguarded": list(self.unguarded),
                "simulated": self.simulated, "metrics": self.metrics}


def task_benefit(metric: str, metrics: RunMetrics, *, overlap_penalty: float = 0.0,
                 time_budget: float = 1.0) -> float:
    """M_r: the mean over runs of the scenario's metric (module docstring)."""
    if metric == "search":
        per_run = metrics.coverage - overlap_penalty * metrics.overlap
    elif metric == "adversarial":
        per_run = metrics.eq2
    elif metric == "tracking":
        per_run = metrics.target_held
    elif metric == "hunting":
        caught = np.isfinite(metrics.intercept_time)
        early = 0.5 + 0.5 * (1.0 - np.nan_to_num(metrics.intercept_time) / time_budget)
        initial = np.maximum(metrics.initial_distance, 1e-9)
        closer = 0.5 * np.clip(1.0 - metrics.closest_approach / initial, 0.0, 1.0)
        per_run = np.where(caught, early, closer)
    else:
        raise ValueError(f"unknown metric '{metric}'")
    return float(np.mean(per_run))


def task_benefit_range(scenario: Scenario) -> tuple[float, float]:
    """The smallest and largest M_r the scenario's metric can give."""
    mission = scenario.require_mission()
    if mission.metric == "search":
        return -mission.overlap_penalty, 1.0
    if mission.metric == "adversarial":
        own = sum(v.L for v in scenario.vehicles if v.team == mission.team)
        others = sum(v.L for v in scenario.vehicles if v.team != mission.team)
        return -others / max(own, 1e-12), 1.0
    return 0.0, 1.0


class FitnessEvaluator:
    """f = M_r + T_r + S_r for trees in one scenario, with `runs` runs from `seed` (module docstring)."""

    def __init__(self, scenario: Scenario, *, runs: int | None = None, seed: int = 0,
                 library: Library | None = None, simulate_unsafe: bool = False,
                 control_period: float | None = None, physics_dt: float | None = None,
                 time_budget: float | None = None, population: int = 32, role: str | None = None,
                 role_trees: dict | None = None):
        mission = scenario.require_mission()
        self.scenario = scenario
        self.mission = mission
        self.runs = int(runs if runs is not None else mission.runs)
        if self.runs < 1:
            raise ValueError("runs must be at least 1")
        self.seed = int(seed)
        self.library = library if library is not None else load_library(mission.library)
        self.simulate_unsafe = simulate_unsafe
        if population < 1:
            raise ValueError("population must be at least 1")
        self.population = int(population)
        self.control_period = control_period
        self.physics_dt = physics_dt
        self.time_budget = float(time_budget or scenario.time_budget)
        self.registry = default_registry()
        catalogue = self.library.catalogue
        self._action_ids = {spec.code: spec.id for spec in catalogue.actions()}
        self.opponents = {team: compile_tree(read_tree_file(path, catalogue), catalogue=catalogue,
                                             leaves=self.registry)
                          for team, path in mission.opponent_trees.items()}
        self.role = role
        self.role_trees: dict[str, BehaviorTree] = dict(role_trees or {})
        self._fixed_analysis: dict = {}
        if role is not None:
            if role not in mission.roles:
                raise ValueError(f"role '{role}': not a role of scenario '{scenario.name}' "
                                 f"({', '.join(mission.roles) or 'it declares no roles'})")
            wanted = sorted(r for r in mission.roles if r != role)
            if sorted(self.role_trees) != wanted:
                raise ValueError(f"role_trees must give a tree for every role but '{role}' "
                                 f"({', '.join(wanted) or 'none'}), got {', '.join(sorted(self.role_trees)) or 'none'}")
            team_size = len(scenario.team_vehicles(mission.team))
            self._role_share = {r: len(mission.roles[r].vehicles) / team_size for r in mission.roles}
            self._fixed_analysis = {r: self._role_analysis(r, t) for r, t in self.role_trees.items()}
        elif self.role_trees:
            raise ValueError("role_trees needs the role the evaluated trees play (role=...)")
        self.evaluations = 0
        self.cache_hits = 0
        self.rollouts = 0
        self._cache: dict[str, Fitness] = {}
        self._manual: Fitness | None = None
        low, high = task_benefit_range(scenario)
        w = mission.weights
        self.f_range = (w.task * low + 1.0, w.task * high + w.time + 1.0)

    # -- evaluation ---------------------------------------------------------------------

    def evaluate(self, tree: BehaviorTree) -> Fitness:
        """The fitness of `tree` (cached by its canonical form; every call is counted)."""
        return self.evaluate_many([tree])[0]

    def evaluate_many(self, trees: Sequence[BehaviorTree], *, yardstick: bool = False) -> list[Fitness]:
        """The fitness of each tree, equal to `[self.evaluate(t) for t in trees]` bit for bit.

        Counting is the same as one `evaluate` per tree in order (a tree
        met earlier in the same batch is a cache hit); the distinct trees
        that need a rollout are simulated together, `population` at a time,
        in one batch world (`Rollout`, population). With `yardstick`, the
        hand-designed tree is worked out in the same batch when `manual()`
        does not know it yet (not counted, as if `manual()` had been called
        first), so the yardstick costs no round of its own.
        """
        results: list[Fitness | None] = [None] * len(trees)
        waiting: dict[str, list[int]] = {}
        first: dict[str, BehaviorTree] = {}
        manual_key = None
        if yardstick and self._manual is None and self.role is None:
            manual_tree = read_tree_file(self.mission.manual_tree, self.library.catalogue)
            manual_key = manual_tree.canonical()
            if manual_key in self._cache:
                self._manual = self._cache[manual_key]
                manual_key = None
            else:
                waiting[manual_key], first[manual_key] = [], manual_tree
        for i, tree in enumerate(trees):
            self.evaluations += 1
            key = tree.canonical()
            cached = self._cache.get(key)
            if cached is not None:
                self.cache_hits += 1
                results[i] = cached
            elif key in waiting:
                self.cache_hits += 1
                waiting[key].append(i)
            else:
                waiting[key], first[key] = [i], tree
        keys = list(waiting)
        fresh = self.compute([first[key] for key in keys])
        for key, fitness in zip(keys, fresh):
            self._cache[key] = fitness
            for i in waiting[key]:
                results[i] = fitness
        if manual_key is not None:
            self._manual = self._cache[manual_key]
        return filled(results, "fitness values")

    def compute(self, trees: list[BehaviorTree]) -> list[Fitness]:
        """The fitness of each tree, computed afresh: neither cached nor counted as an evaluation.

        What `evaluate_many` calls for the trees it has to work out (rollouts
        are counted); `bt_synth.parallel` runs it on worker processes.
        """
        return self._compute(trees, self.role_trees, self._fixed_analysis)

    def _role_analysis(self, role: str, tree: BehaviorTree) -> tuple[float, bool, tuple[str, ...]]:
        """(T_r, statically safe, unguarded labels prefixed `role:`) of one role's tree."""
        analysis = analyze(tree, self.library)
        return (float(time_benefit(analysis)), bool(analysis.safe),
                tuple(f"{role}:{a.label}" for a in analysis.unguarded))

    def _static(self, tree: BehaviorTree, fixed_analysis: dict) -> tuple[float, bool, tuple[str, ...]]:
        """(T_r, statically safe, unguarded action labels) of a tree, from the static analysis."""
        if self.role is None:
            analysis = analyze(tree, self.library)
            return (float(time_benefit(analysis)), bool(analysis.safe),
                    tuple(a.label for a in analysis.unguarded))
        roles = self.mission.roles
        parts = {self.role: self._role_analysis(self.role, tree), **fixed_analysis}
        return (float(sum(self._role_share[r] * parts[r][0] for r in roles)), all(parts[r][1] for r in roles),
                tuple(label for r in roles for label in parts[r][2]))

    def needs_rollout(self, tree: BehaviorTree) -> bool:
        """Whether computing the tree's fitness simulates it (not when statically unsafe, by default)."""
        return self.simulate_unsafe or self._static(tree, self._fixed_analysis)[1]

    def _compute(self, trees: list[BehaviorTree], role_trees: dict, fixed_analysis: dict) -> list[Fitness]:
        mission = self.mission
        out: list[Fitness | None] = [None] * len(trees)
        simulate: list[tuple[int, float, tuple[str, ...], bool, float]] = []
        for i, tree in enumerate(trees):
            start = time.perf_counter()
            T_r, static_safe, unguarded = self._static(tree, fixed_analysis)
            if not static_safe and not self.simulate_unsafe:
                out[i] = Fitness(M_r=math.nan, T_r=T_r, S_r=-math.inf, f=-math.inf, statically_safe=False,
                                 unsafe_runs=0, unguarded=unguarded, simulated=False,
                                 seconds=time.perf_counter() - start)
            else:
                simulate.append((i, T_r, unguarded, static_safe, time.perf_counter() - start))
        w = mission.weights
        for first in range(0, len(simulate), self.population):
            chunk = simulate[first:first + self.population]
            start = time.perf_counter()
            results = self._rollouts([trees[i] for i, *_ in chunk], role_trees)
            share = (time.perf_counter() - start) / len(chunk)
            self.rollouts += len(chunk)
            for (i, T_r, unguarded, static_safe, seconds), result in zip(chunk, results):
                metrics = result.metrics
                M_r = task_benefit(mission.metric, metrics, overlap_penalty=mission.overlap_penalty,
                                   time_budget=self.time_budget)
                unsafe_runs = int(metrics.unsafe_runs(mission.safety_margin).sum())
                S_r = 1.0 if static_safe and unsafe_runs == 0 else -math.inf
                f = w.task * M_r + w.time * T_r + S_r
                out[i] = Fitness(M_r=M_r, T_r=T_r, S_r=S_r, f=f, statically_safe=static_safe,
                                 unsafe_runs=unsafe_runs, unguarded=unguarded, metrics=metrics.summary(),
                                 simulated=True, seconds=seconds + share,
                                 actions_run=frozenset(self._action_ids[c] for c in result.actions_run))
        return filled(out, "fitness values")

    def with_runs(self, runs: int, seed: int) -> FitnessEvaluator:
        """An evaluator of the same scenario, library and settings on `runs` other runs from rollout `seed`.

        Its cache and counters are its own (the search's validation runs,
        `bt_synth.search.objective`); a `bt_synth.parallel.ParallelEvaluator`
        gives one that runs on the same workers.
        """
        return FitnessEvaluator(self.scenario, runs=runs, seed=seed, library=self.library,
                                simulate_unsafe=self.simulate_unsafe, control_period=self.control_period,
                                physics_dt=self.physics_dt, time_budget=self.time_budget, population=self.population,
                                role=self.role, role_trees=self.role_trees or None)

    def rollout(self, tree: BehaviorTree) -> RunMetrics:
        """Run the scenario with `tree` for the designed team (no caching, no counting)."""
        return self._rollouts([tree], self.role_trees)[0].metrics

    def _rollouts(self, trees: list[BehaviorTree], role_trees: dict | None = None) -> list[RolloutResult]:
        """The rollout of each tree, all simulated in one batch world (with the other roles' trees)."""
        catalogue = self.library.catalogue
        compiled: dict[str, CompiledTree | list[CompiledTree]] = dict(self.opponents)
        compiled[self.mission.team] = [compile_tree(t, catalogue=catalogue, leaves=self.registry) for t in trees]
        team_trees = {team: (c.tree if not isinstance(c, list) else [x.tree for x in c])
                      for team, c in compiled.items()}
        results = Rollout(self.scenario, team_trees, catalogue, runs=self.runs, seed=self.seed,
                          control_period=self.control_period, physics_dt=self.physics_dt,
                          time_budget=self.time_budget, registry=self.registry,
                          compiled=compiled, role=self.role,
                          role_trees=role_trees if self.role is not None else None).run_population()
        return results

    # -- yardstick and rewards ----------------------------------------------------------

    def manual(self) -> Fitness:
        """The fitness of the scenario's hand-designed tree (evaluated once, not counted)."""
        if self._manual is None and self.role is not None:
            catalogue = self.library.catalogue
            manual = {r: read_tree_file(role.manual_tree, catalogue) for r, role in self.mission.roles.items()}
            others = {r: t for r, t in manual.items() if r != self.role}
            self._manual = self._compute([manual[self.role]], others,
                                         {r: self._role_analysis(r, t) for r, t in others.items()})[0]
        if self._manual is None:
            tree = read_tree_file(self.mission.manual_tree, self.library.catalogue)
            key = tree.canonical()
            self._manual = self._cache.get(key) or self.compute([tree])[0]
            self._cache.setdefault(key, self._manual)
        return self._manual

    def normalised_income(self, fitness: Fitness | float) -> float:
        """f / f_manual (paper Fig. 9-11); -inf for an unsafe tree."""
        f = fitness.f if isinstance(fitness, Fitness) else float(fitness)
        manual = self.manual()
        if not math.isfinite(manual.f) or manual.f <= 0:
            raise ValueError(f"the manual tree of scenario '{self.scenario.name}' has f = {manual.f}; "
                             "normalised income needs a safe manual tree with f > 0")
        return f / manual.f

    def reward(self, fitness: Fitness | float) -> float:
        """f mapped linearly onto [0, 1] over the range of safe trees; unsafe (-inf) is 0."""
        f = fitness.f if isinstance(fitness, Fitness) else float(fitness)
        if not math.isfinite(f):
            return 0.0
        low, high = self.f_range
        return float(min(1.0, max(0.0, (f - low) / (high - low))))

    def stats(self) -> dict:
        return {"evaluations": self.evaluations, "cache_hits": self.cache_hits, "rollouts": self.rollouts,
                "cached_trees": len(self._cache)}


@dataclass
class EvaluationReport:
    """What `bt-synth evaluate` prints: a tree's fitness beside the manual tree's."""

    tree: str
    scenario: str
    metric: str
    runs: int
    seed: int
    weights: tuple[float, float]
    fitness: Fitness
    manual: Fitness
    normalised_income: float | None
    reward: float
    seconds: float
    safety_margin: float = 0.0

    def to_dict(self) -> dict:
        return {"tree": self.tree, "scenario": self.scenario, "metric": self.metric, "runs": self.runs,
                "seed": self.seed, "weights": {"task": self.weights[0], "time": self.weights[1]},
                **self.fitness.to_dict(),
                "normalised_income": _json_number(self.normalised_income), "reward": self.reward,
                "manual": {"f": _json_number(self.manual.f), "M_r": _json_number(self.manual.M_r),
                           "T_r": self.manual.T_r, "S_r": _json_number(self.manual.S_r)},
                "seconds": round(self.seconds, 3)}

    def format_text(self) -> str:
        fit = self.fitness
        w_task, w_time = self.weights
        if fit.safe:
            safety = f"1       statically safe, 0 of {self.runs} runs unsafe"
        elif not fit.statically_safe:
            safety = "-inf    statically UNSAFE, unguarded: " + ", ".join(fit.unguarded)
        else:
            near = f" or came within the {self.safety_margin:g} m safety margin" if self.safety_margin > 0 else ""
            safety = f"-inf    {fit.unsafe_runs} of {self.runs} runs had a collision or left the area{near}"
        lines = [
            f"Tree {self.tree}   scenario {self.scenario} ({self.metric})   runs {self.runs}, seed {self.seed}",
            f"  M_r (task)    {fit.M_r:.4f}    {_metric_note(self.metric, fit.metrics)}",
            f"  T_r (time)    {fit.T_r:.4f}    mean t_a / tau_a over the actions",
            f"  S_r (safety)  {safety}",
            f"  f = {w_task:g}*M_r + {w_time:g}*T_r + S_r = {fit.f:.4f}",
            (f"  normalised income f / f_manual = {self.normalised_income:.4f}   (manual tree: f = {self.manual.f:.4f})"
             if self.normalised_income is not None else
             f"  no normalised income: the manual tree has f = {self.manual.f:.4f} (income needs a safe manual tree "
             "with f > 0)"),
            f"  reward for search statistics (0..1) = {self.reward:.4f}",
        ]
        if fit.metrics:
            lines.append("  per-run means: " + ", ".join(
                f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                for k, v in fit.metrics.items() if v is not None))
        lines.append(f"  evaluated in {self.seconds:.2f} s")
        return "\n".join(lines)


def evaluate_file(tree_path: Path, scenario: str, *, runs: int | None = None, seed: int = 0) -> EvaluationReport:
    """Read a tree and a scenario (name or path) and evaluate the tree, simulating it even if unsafe."""
    from bt_synth.scenario import load_scenario, resolve_scenario

    start = time.perf_counter()
    loaded = load_scenario(resolve_scenario(scenario))
    evaluator = FitnessEvaluator(loaded, runs=runs, seed=seed, simulate_unsafe=True)
    tree = read_tree_file(tree_path, evaluator.library.catalogue)
    fitness = evaluator.evaluate(tree)
    manual = evaluator.manual()
    income = evaluator.normalised_income(fitness) if math.isfinite(manual.f) and manual.f > 0 else None
    return EvaluationReport(tree=str(tree_path), scenario=loaded.name, metric=evaluator.mission.metric,
                            runs=evaluator.runs, seed=evaluator.seed,
                            weights=(evaluator.mission.weights.task, evaluator.mission.weights.time),
                            fitness=fitness, manual=manual, normalised_income=income,
                            reward=evaluator.reward(fitness), seconds=time.perf_counter() - start,
                            safety_margin=evaluator.mission.safety_margin)


def _metric_note(metric: str, metrics: dict) -> str:
    if not metrics:
        return "not simulated"
    if metric == "search":
        return f"coverage {metrics['coverage']:.3f}, overlap {metrics['overlap']:.3f}"
    if metric == "adversarial":
        return (f"Eq. 2 value {metrics['eq2']:.3f}; enemies disabled {metrics['enemies_disabled']:.2f}, "
                f"own disabled {metrics['disabled']:.2f}")
    if metric == "tracking":
        return f"target held on sonar {metrics['target_held']:.3f} of the time"
    caught = metrics.get("intercept_time")
    when = f"mean interception at {caught:.0f} s" if caught is not None else "no interception"
    return f"{when}; closest approach {metrics['closest_approach']:.1f} m"


def _json_number(value: float | None) -> float | str | None:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, float) and math.isinf(value):
        return "-inf" if value < 0 else "inf"
    return value
