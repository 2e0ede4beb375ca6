"""`bt-synth synth`: design a tree for a scenario and write it as Groot XML.

The command's work, ROS-free and testable in-process: load the scenario
(and its library, or the one given), make the scenario's fitness evaluator
(`runs` seeded runs, optionally a shorter simulated horizon for a quick
look), run one search algorithm with an evaluation budget, check the best
tree against the library's catalogue and write it atomically as
BehaviorTree.CPP v4 XML with its TreeNodesModel. The report says what the
tree scored (f and its components, safety, normalised income), what the
search cost (evaluations of the budget, cache hits, time in the fitness
and in the search) and how the best f grew.

Seeds: `seed` drives the search; the rollouts use `rollout_seed` (the same
number unless given), so one seed fixes the whole run and the same command
writes the same file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from bt_synth.errors import InputError
from bt_synth.groot import check_tree, write_tree_file
from bt_synth.search import ALGORITHMS, SearchResult, SearchSettings, synthesize
from bt_synth.search.objective import ScenarioObjective


@dataclass
class SynthReport:
    scenario: str
    library: str
    output: str
    runs: int
    horizon: float
    rollout_seed: int
    weights: tuple[float, float]
    manual_f: float
    income_note: str
    result: SearchResult

    def to_dict(self) -> dict:
        out = {"scenario": self.scenario, "library": self.library, "output": self.output, "runs": self.runs,
               "horizon_s": self.horizon, "rollout_seed": self.rollout_seed,
               "weights": {"task": self.weights[0], "time": self.weights[1]},
               "manual_f": _number(self.manual_f)}
        out.update(self.result.to_dict())
        out["nodes"] = self.result.tree.root.size()
        if self.income_note:
            out["notes"] = out["notes"] + [self.income_note]
        return out

    def format_text(self) -> str:
        r = self.result
        ev = r.evaluation
        c = ev.components
        w_task, w_time = self.weights
        root = r.tree.root
        lines = [f"{r.algorithm} on {self.scenario} (library {self.library}), budget {r.budget}, seed {r.seed}; "
                 f"{self.runs} run{'' if self.runs == 1 else 's'} of {self.horizon:g} s per evaluation "
                 f"(rollout seed {self.rollout_seed})",
                 f"  best tree written to {self.output}: {root.size()} nodes, depth {root.depth()}"]
        if "M_r" in c:
            lines.append(f"  f = {w_task:g}*M_r + {w_time:g}*T_r + S_r = {_text(ev.f)}   "
                         f"(M_r {_text(c['M_r'])}, T_r {_text(c['T_r'])}, S_r {_text(c['S_r'])})")
        else:
            lines.append(f"  f = {_text(ev.f)}")
        if ev.safe:
            lines.append(f"  safe: statically safe, 0 of {self.runs} runs unsafe")
        elif c.get("statically_safe") is False:
            lines.append("  UNSAFE: unguarded " + ", ".join(c.get("unguarded", [])))
        else:
            lines.append(f"  UNSAFE: {c.get('unsafe_runs', '?')} of {self.runs} runs had a collision or "
                         "left the area")
        if ev.income is not None:
            lines.append(f"  normalised income f / f_manual = {_text(ev.income)}   (manual tree f = "
                         f"{_text(self.manual_f)})")
        elif self.income_note:
            lines.append(f"  {self.income_note}")
        lines.append(f"  evaluations {r.evaluations} of {r.budget}, cache hits {r.cache_hits}")
        lines.append(f"  time {r.elapsed:.2f} s (fitness {r.fitness_seconds:.2f} s, search {r.search_seconds:.2f} s)")
        if r.stats:
            lines.append("  " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in r.stats.items()))
        marks = _milestones(r)
        if marks:
            lines.append("  best f after " + ", ".join(f"{n} evaluations: {_text(f)}" for n, f in marks))
        for note in r.notes:
            lines.append(f"  note: {note}")
        return "\n".join(lines)


def synth_scenario(scenario: str, *, output: Path | str, algorithm: str = "mcts-qpso", budget: int,
                   seed: int = 0, library: Path | str | None = None, runs: int | None = None,
                   horizon: float | None = None, rollout_seed: int | None = None,
                   settings: SearchSettings | None = None) -> SynthReport:
    """Run the search for a scenario and write the best tree (see the module docstring)."""
    from bt_synth.fitness import FitnessEvaluator
    from bt_synth.library import load_library
    from bt_synth.scenario import load_scenario, resolve_scenario

    if algorithm not in ALGORITHMS:
        raise InputError(f"unknown algorithm '{algorithm}'; choose one of {', '.join(ALGORITHMS)}")
    if budget < 1:
        raise InputError(f"the evaluation budget must be at least 1, got {budget}")
    if runs is not None and runs < 1:
        raise InputError(f"runs must be at least 1, got {runs}")
    if horizon is not None and not (math.isfinite(horizon) and horizon > 0):
        raise InputError(f"the horizon must be a positive number of seconds, got {horizon}")
    loaded = load_scenario(resolve_scenario(scenario))
    mission = loaded.require_mission()
    lib = load_library(Path(library)) if library is not None else load_library(mission.library)
    rollout_seed = seed if rollout_seed is None else rollout_seed
    evaluator = FitnessEvaluator(loaded, runs=runs, seed=rollout_seed, library=lib, time_budget=horizon)
    objective = ScenarioObjective(evaluator)
    result = synthesize(lib, objective, algorithm=algorithm, budget=budget, seed=seed, settings=settings)
    check_tree(result.tree, lib.catalogue)
    write_tree_file(Path(output), result.tree, lib.catalogue)
    return SynthReport(scenario=loaded.name, library=lib.name or str(lib.path), output=str(output),
                       runs=evaluator.runs, horizon=evaluator.time_budget, rollout_seed=rollout_seed,
                       weights=(mission.weights.task, mission.weights.time), manual_f=objective.manual.f,
                       income_note=objective.income_note, result=result)


def _milestones(result: SearchResult) -> list[tuple[int, float]]:
    """Best f at about every tenth of the evaluations made (and at the last)."""
    record = result.record
    if not record:
        return []
    step = max(1, len(record) // 10)
    picks = record[step - 1::step]
    if picks[-1] is not record[-1]:
        picks.append(record[-1])
    return [(p.evaluations, p.best_f) for p in picks]


def _text(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if math.isinf(value):
            return "-inf" if value < 0 else "inf"
        if math.isnan(value):
            return "n/a"
        return f"{value:.4f}"
    return str(value)


def _number(value: float):
    if isinstance(value, float) and (math.isinf(value) or math.isnan(value)):
        return None if math.isnan(value) else ("-inf" if value < 0 else "inf")
    return value
