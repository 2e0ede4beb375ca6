"""One search run: settings, seeds, the budget, the incumbent design and the result.

Every algorithm runs inside a `SearchSession`, which owns what they must
share for a comparison to be fair and a run to be reproducible:

- the grammar (grouped, or the whole library for No-Group) and the root
  scaffold (`Assembler`), so all algorithms search the same trees;
- the `EvaluationBudget`, so they pay the same price per evaluation;
- the random streams: `stream(name)` derives an independent
  `numpy.random.Generator` from (seed, name), so MCTS, QPSO and GP draw from
  streams that do not shift when another component draws more or less;
- the incumbent: the best design evaluated so far, the context in which
  MCTS evaluates a subtree (its subtask's slot replaced, the rest kept).

`result(algorithm)` gathers the best tree (highest f, first found on
ties), its evaluation, the design it came from, the budget's counters and
the convergence record.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from bt_synth.library import Library
from bt_synth.search.assembly import FALLBACK, Assembler, Design, Slot
from bt_synth.search.budget import Evaluation, EvaluationBudget, RecordPoint, TreeEvaluator
from bt_synth.search.grammar import Grammar, GrammarConfig
from bt_synth.search.mcts import DEFAULT_EXPLORATION
from bt_synth.tree import BehaviorTree, Node


@dataclass(frozen=True)
class SearchSettings:
    """Tunable constants of the algorithms; the defaults are the documented ones.

    - `grammar`: subtree limits and node shape (`GrammarConfig`).
    - `top_k`: subtrees per subtask handed from MCTS to QPSO.
    - `exploration`: C of Eq. 1.
    - `mcts_per_round`: charged evaluations of an MCTS phase of MCTS-QPSO.
    - `particles`, `qpso_updates`: swarm size and position updates of a
      fusion phase (a phase costs at most particles x (1 + updates)).
    - `qpso_pool`: random subtrees per subtask QPSO-only fuses.
    - `idle_limit`: evaluations in a row answered from the cache after which
      a phase (or a whole baseline) counts as converged.
    - GP: population, tournament size, elites kept, crossover and mutation
      probabilities, size limits of a genome.
    """

    grammar: GrammarConfig = GrammarConfig()
    top_k: int = 3
    exploration: float = DEFAULT_EXPLORATION
    mcts_per_round: int = 48
    particles: int = 6
    qpso_updates: int = 3
    qpso_pool: int = 8
    idle_limit: int = 200
    gp_population: int = 16
    gp_tournament: int = 3
    gp_elite: int = 2
    gp_crossover: float = 0.5
    gp_mutation: float = 0.9
    gp_max_nodes: int = 40
    gp_max_depth: int = 6

    def __post_init__(self) -> None:
        for name in ("top_k", "mcts_per_round", "particles", "qpso_pool", "idle_limit", "gp_population",
                     "gp_tournament", "gp_max_nodes", "gp_max_depth"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1")
        if self.qpso_updates < 0 or self.gp_elite < 0 or self.gp_elite >= self.gp_population:
            raise ValueError("qpso_updates must be >= 0 and gp_elite within the population")


@dataclass
class SearchResult:
    """What a search run found and what it cost.

    `stop` says why the run ended: "budget" (every evaluation used),
    "target" (the best income reached `target_income`), "converged" (the
    algorithm stopped on its own before the budget) or "interrupted"
    (Ctrl-C or SIGTERM; the result is the best found so far).
    """

    algorithm: str
    seed: int
    tree: BehaviorTree
    evaluation: Evaluation
    design: Design | None
    evaluations: int
    budget: int
    cache_hits: int
    elapsed: float
    fitness_seconds: float
    record: list[RecordPoint]
    notes: list[str] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)
    stop: str = "budget"
    target_income: float | None = None

    @property
    def search_seconds(self) -> float:
        return self.elapsed - self.fitness_seconds

    def to_dict(self) -> dict:
        ev = self.evaluation
        return {
            "algorithm": self.algorithm,
            "seed": self.seed,
            "f": _json_number(ev.f),
            "reward": ev.reward,
            "safe": ev.safe,
            "income": _json_number(ev.income),
            "components": _json_number(dict(ev.components)),
            "evaluations": self.evaluations,
            "budget": self.budget,
            "cache_hits": self.cache_hits,
            "time_s": round(self.elapsed, 3),
            "fitness_time_s": round(self.fitness_seconds, 3),
            "search_time_s": round(self.search_seconds, 3),
            "stop": self.stop,
            "target_income": self.target_income,
            "stats": self.stats,
            "notes": list(self.notes),
            "convergence": [p.to_dict() for p in self.record],
        }


class SearchSession:
    """Shared state of one search run (see the module docstring)."""

    def __init__(self, library: Library, evaluator: TreeEvaluator, *, budget: int, seed: int,
                 settings: SearchSettings | None = None, grouped: bool = True,
                 on_record: Callable[[RecordPoint], None] | None = None, target_income: float | None = None):
        self.settings = settings or SearchSettings()
        self.library = library
        self.seed = int(seed)
        self.grammar = Grammar(library, config=replace(self.settings.grammar, grouped=grouped))
        self.assembler = Assembler(self.grammar)
        self.budget = EvaluationBudget(evaluator, budget, on_record=on_record, target_income=target_income)
        self.incumbent: Design | None = None
        self.incumbent_f = -math.inf
        self.stats: dict[str, Any] = {}

    def stream(self, name: str) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, zlib.crc32(name.encode("utf-8"))]))

    @property
    def context(self) -> Design:
        return self.incumbent if self.incumbent is not None else Design()

    def evaluate_design(self, design: Design) -> Evaluation:
        """Assemble, evaluate through the budget, and keep the design if it is the best so far."""
        evaluation = self.budget.evaluate(self.assembler.tree(design))
        if self.incumbent is None or evaluation.f > self.incumbent_f:
            self.incumbent, self.incumbent_f = design, evaluation.f
        return evaluation

    def evaluate_subtree(self, subtask: str, subtree: Node) -> Evaluation:
        """A subtree in context: the incumbent with `subtask`'s slot holding it.

        A subtask the incumbent does not have yet joins it first if its
        subtree is safe on its own (a reflex such as obstacle avoidance needs
        no guard, and pre-empting is what it is for), last otherwise.
        """
        context = self.context
        if context.slot(subtask) is None and context.slots and self.assembler.safe_alone(subtree):
            top = max(s.priority for s in context.slots)
            context = replace(context, slots=context.slots + (Slot(subtask, subtree, top + 1.0, FALLBACK),))
            return self.evaluate_design(context)
        return self.evaluate_design(context.with_subtree(subtask, subtree))

    def evaluate_items(self, items: list[Node]) -> Evaluation:
        return self.budget.evaluate(self.assembler.wrap(items))

    def result(self, algorithm: str, *, interrupted: bool = False) -> SearchResult:
        budget = self.budget
        if budget.best_tree is None:
            raise RuntimeError("the search evaluated no tree")
        design = None
        if self.incumbent is not None and self.assembler.tree(self.incumbent).canonical() == \
                budget.best_tree.canonical():
            design = self.incumbent
        return SearchResult(algorithm=algorithm, seed=self.seed, tree=budget.best_tree, evaluation=budget.best,
                            design=design, evaluations=budget.used, budget=budget.limit,
                            cache_hits=budget.cache_hits, elapsed=budget.elapsed,
                            fitness_seconds=budget.fitness_seconds, record=list(budget.record),
                            notes=list(self.grammar.notes), stats=dict(self.stats),
                            stop="interrupted" if interrupted else (budget.stop_reason or "converged"),
                            target_income=budget.target_income)


def _json_number(value: Any) -> Any:
    """JSON-safe numbers: infinities as "-inf" / "inf", NaN (not measured) as null; recursive."""
    if isinstance(value, dict):
        return {k: _json_number(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_number(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, float) and math.isinf(value):
        return "-inf" if value < 0 else "inf"
    return value
