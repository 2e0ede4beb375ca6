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

Confirmation (an improvement on top of the paper's method, for objectives
whose runs disagree). Defect seen: on the adversarial scenario, 4 runs
per evaluation rank trees largely by chance, and the incumbent moves to
every design that is better on them: the climb walks from one lucky tree
to the next (own-run income 1.02-1.15 against 0.76-0.96 on unseen runs in
6 of 10 campaign seeds), and the validated shortlist at the end holds the
luckiest tunings of one design. With `confirmation_runs` C (the
scenario's `mission.confirmation_runs`, or the setting) and an evaluator
that can confirm (`confirm_many`), a design better than the incumbent on
the search's R runs is a challenger: after each batch the best challenger
of the batch is scored on C confirmation runs (charged C / R
evaluations, rounded up, like validation) and becomes the incumbent only
if its runs-weighted mean f over the R + C runs (-inf if it was unsafe in
any) beats the incumbent's. So the incumbent's f (`incumbent_f`) is
that pooled f, the bar a later challenger must clear on the search's
runs alone to be confirmed at all; the shortlist the final validation
re-scores holds confirmed trees only, ranked by their pooled f. Without
confirmation runs (every shipped scenario but adversarial, decision
problems, the synthetic objective) nothing changes.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, cast

import numpy as np

from bt_synth.library import Library
from bt_synth.search import profiles
from bt_synth.search.assembly import FALLBACK, Assembler, Design, shape
from bt_synth.search.budget import BudgetExhausted, Evaluation, EvaluationBudget, RecordPoint, TreeEvaluator
from bt_synth.search.grammar import Grammar, GrammarConfig, TunablePort
from bt_synth.search.mcts import DEFAULT_EXPLORATION
from bt_synth.search.profiles import CaseProfiles
from bt_synth.tree import BehaviorTree, Node

INHERIT_PORTS = ("off", "id", "quantity")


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
    - `batch`: MCTS simulations (and random designs) handed over at once.
    - `idle_limit`: evaluations in a row answered from the cache after which
      a phase (or a whole baseline) counts as converged.
    - `restart_after`: MCTS-QPSO rounds without a better incumbent after
      which MCTS starts a fresh search tree (and, with `fresh_restarts`, a
      fresh context); `stale_rounds`: rounds in a row that charge nothing
      after which the run stops before its budget.
    - `advantage`: back up reward minus the context's reward (off by
      default: it did not pay on decision problems); `best_weight`: blend of
      best and mean reward in Eq. 1 (0: the mean); `balanced_subtasks`:
      MCTS selection at the root takes the least visited subtask instead of
      Eq. 1 (on: Eq. 1 starved the subtasks whose right subtree was still
      missing); `even_ends`: MCTS random completions end a branch or a
      subtree with odds 1/2 where they may (`Grammar.random_completion`;
      off: it did not pay on the decision benchmark, docs/SEARCH.md).
    - `earlier_placements`: the extra placement of `front_placements` is
      at a random rank before the slot instead of first (off, as above).
    - `front_placements`: a subtree of a subtask the context has is also
      tried in front of every slot when it declines and is safe alone
      (`placements`); `predicted_placements`: with an objective that
      reports per-case scores and reach, also at the rank its evaluation
      in front predicts to be best (`predicted_rank`).
    - `local_search`: the local climb after each fusion phase (`local.py`),
      `local_chunk` neighbours evaluated at a time, at most
      `local_per_round` evaluations per round; `sideways`: plateau
      moves (an equally good design never an incumbent before becomes the
      incumbent), at most `sideways_steps` in a row in one climb;
      `local_ports`: the climb also steps every tunable port of the
      incumbent (`local.port_steps`; a design without tunable ports, such
      as a decision problem's, is unaffected); `local_revivals`: designs
      that let a shadowed branch run (`local.revivals`) are tried after
      the climb, when the objective says which actions ran (the scenario
      fitness does, decision problems do not).
    - `archive_climb`: evaluations per MCTS-QPSO round of a second local
      climb, started from a design of the case archive chosen by lexicase
      selection (`SearchSession.lexicase`); 0: none (the archive holds
      nothing for objectives without per-case scores, such as the
      scenario fitness, so it costs them nothing). `archive_size`: most
      designs the archive keeps (`SearchSession.archive`).
    - `rule_sweep`: evaluations per MCTS-QPSO round of the rule phase
      (`mcts_qpso.rule_phase`: placements predicted by case profiles of
      subtrees, `profiles.py`, and the profiling of one-branch subtrees);
      0: none. Objectives without per-case reach (the scenario fitness)
      learn no profiles and the phase charges nothing.
    - `inherit_ports`: where a subtree new to the context is evaluated in
      it (MCTS simulations, the climb's neighbours and revivals, the
      fusion's incumbent particle), a tunable port of its leaves that the
      design leaves at the library default takes a value the incumbent
      tuned (`SearchSession.inherited`): "id" from a leaf of the same id,
      "quantity" also from a port of another leaf that declares the same
      quantity (name, type, bounds and description), "off" never.
    - `validation_runs`, `validation_top`: with an evaluator that can
      validate (`ScenarioObjective`), the `validation_top` best safe trees
      are re-scored on `validation_runs` other runs at the end, charged to
      the budget (`SearchSession.validate`); 0 runs: no validation.
      `distinct_behaviour`: the shortlist holds the best tree of each
      behaviour (what the tree did on the search's runs, `leader_key`)
      instead of the best of each shape (structure without port values).
    - `confirmation_runs`: with an evaluator that can confirm
      (`ScenarioObjective.confirm_many`), a design better than the
      incumbent on the search's runs is scored on this many more runs and
      becomes the incumbent only if it is better on all of them together
      (`SearchSession`, confirmation); None: the evaluator's own number
      (the scenario's `mission.confirmation_runs`), 0: no confirmation.
    - GP: population, tournament size, elites kept, crossover and mutation
      probabilities, size limits of a genome.
    """

    grammar: GrammarConfig = GrammarConfig()
    top_k: int = 3
    exploration: float = DEFAULT_EXPLORATION
    mcts_per_round: int = 48
    batch: int = 8
    particles: int = 8
    qpso_updates: int = 4
    qpso_pool: int = 16
    idle_limit: int = 200
    restart_after: int = 4
    stale_rounds: int = 3
    advantage: bool = False
    best_weight: float = 0.0
    balanced_subtasks: bool = True
    even_ends: bool = False
    earlier_placements: bool = False
    front_placements: bool = True
    predicted_placements: bool = True
    local_search: bool = True
    local_chunk: int = 16
    local_per_round: int = 64
    local_edits: bool = True
    local_ports: bool = True
    local_revivals: bool = True
    inherit_ports: str = "quantity"
    sideways: bool = True
    sideways_steps: int = 4
    fresh_restarts: bool = True
    archive_climb: int = 64
    archive_size: int = 32
    rule_sweep: int = 256
    validation_runs: int = 16
    validation_top: int = 4
    distinct_behaviour: bool = True
    confirmation_runs: int | None = None
    gp_population: int = 16
    gp_tournament: int = 3
    gp_elite: int = 2
    gp_crossover: float = 0.5
    gp_mutation: float = 0.9
    gp_max_nodes: int = 40
    gp_max_depth: int = 6

    def __post_init__(self) -> None:
        for name in ("top_k", "mcts_per_round", "batch", "particles", "qpso_pool", "idle_limit",
                     "restart_after", "stale_rounds", "local_chunk", "local_per_round", "archive_size", "gp_population",
                     "gp_tournament", "gp_max_nodes", "gp_max_depth"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1")
        if self.validation_runs < 0 or self.validation_top < 0:
            raise ValueError("validation_runs and validation_top must not be negative")
        if self.archive_climb < 0 or self.rule_sweep < 0:
            raise ValueError("archive_climb and rule_sweep must not be negative")
        if self.inherit_ports not in INHERIT_PORTS:
            raise ValueError(f"inherit_ports must be one of {', '.join(INHERIT_PORTS)}, not {self.inherit_ports!r}")
        if self.confirmation_runs is not None and self.confirmation_runs < 0:
            raise ValueError("confirmation_runs must not be negative")
        if self.qpso_updates < 0 or self.sideways_steps < 0 or self.gp_elite < 0 or \
                self.gp_elite >= self.gp_population:
            raise ValueError("qpso_updates and sideways_steps must be >= 0 and gp_elite within the population")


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


class RunsEvaluator(TreeEvaluator, Protocol):
    """An evaluator scoring trees on seeded runs, which can say what scoring a tree on other runs costs."""

    @property
    def runs(self) -> int: ...

    def validation_cost(self, runs: int) -> float: ...


class ValidatingEvaluator(RunsEvaluator, Protocol):
    """An evaluator that can also score trees on separate validation runs (`ScenarioObjective`)."""

    def validate_many(self, trees: Sequence[BehaviorTree], runs: int) -> Sequence[Any]: ...


class ConfirmingEvaluator(RunsEvaluator, Protocol):
    """An evaluator that can also score trees on separate confirmation runs (`ScenarioObjective`)."""

    def confirm_many(self, trees: Sequence[BehaviorTree], runs: int) -> Sequence[Any]: ...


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
        self._validation = self._validation_plan(evaluator, budget)
        self._confirmation = self._confirmation_plan(evaluator)
        reserve = self._validation[1] if self._validation else 0
        self.budget = EvaluationBudget(evaluator, budget - reserve, on_record=on_record, target_income=target_income,
                                       leaders=self.settings.validation_top if self._validation else 0,
                                       leader_key=self.leader_key, lead_on_charge=self._confirmation is None)
        self._challenger: tuple[Design, Evaluation] | None = None
        self._confirmed: dict[str, tuple[BehaviorTree, Evaluation]] = {}  # canonical -> tree, pooled f
        self._evaluator = evaluator
        self._designs: dict[str, Design] = {}
        self.chosen: tuple[BehaviorTree, Evaluation] | None = None
        self.warnings: list[str] = []
        self._stop: str | None = None
        self.incumbent: Design | None = None
        self.incumbent_f = -math.inf
        self.incumbent_reward = 0.0
        self.incumbent_evaluation: Evaluation | None = None
        self.best_design: Design | None = None
        self.best_f = -math.inf
        self.sideways = False                      # plateau moves: set by the algorithms that use them
        self._visited: set[str] = set()
        self._placement_rng = self.stream("placements")
        self.archiving = False                     # keep the case archive: set by the algorithms that use it
        self.archive: list[tuple[np.ndarray, Design, Evaluation]] = []
        self._offered: set[int] = set()            # ids of the (cached, so kept alive) evaluations offered to it
        self._archive_rng = self.stream("archive")
        self.profiles: CaseProfiles | None = None  # case profiles of subtrees: set by the algorithms that use them
        self.stats: dict[str, Any] = {}
        # `inherited`: the tuned values and held leaves of the last context asked about (a Design is immutable)
        self._inheritance: tuple[Design, list[tuple[str, TunablePort, float]], set[tuple[str, str]]] | None = None

    def leader_key(self, tree: BehaviorTree, evaluation: Evaluation) -> str:
        """What makes two trees the same entry of the validation shortlist (`EvaluationBudget.leaders`).

        With `distinct_behaviour` and an evaluation that reports what the
        tree did (the scenario objective's M_r and run metrics), trees that
        did the same on every run are one entry, whatever their shape, and
        different tunings of one shape are different entries; otherwise
        (or without those components, as from the synthetic objective,
        which scores structure) the tree's shape without port values.
        Defect seen: keyed by shape, the shortlist of coop_search runs held
        four trees whose pooled f on 20 runs lay within 1e-3 of each other
        (a dead branch more or less: the same behaviour), so validation had
        nothing to choose between, while the tunings the last climb steps
        chose for their luck on the search's runs were never re-scored.
        """
        signature = behaviour(evaluation) if self.settings.distinct_behaviour else None
        return signature if signature is not None else shape(tree.root)

    def stream(self, name: str) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, zlib.crc32(name.encode("utf-8"))]))

    @property
    def context(self) -> Design:
        return self.incumbent if self.incumbent is not None else Design()

    def evaluate_design(self, design: Design) -> Evaluation:
        """Assemble, evaluate through the budget, and keep the design if it is the best so far."""
        tree = self.assembler.tree(design)
        evaluation = self.budget.evaluate(tree)
        self._keep(design, evaluation, tree)
        self._settle()
        return evaluation

    def evaluate_designs(self, designs: list[Design]) -> list[Evaluation | None]:
        """`evaluate_design` for each design in order, as one batch; None beyond the budget."""
        trees = [self.assembler.tree(d) for d in designs]
        evaluations = self.budget.evaluate_many(trees)
        for design, evaluation, tree in zip(designs, evaluations, trees):
            if evaluation is not None:
                self._keep(design, evaluation, tree)
        self._settle()
        return evaluations

    def _keep(self, design: Design, evaluation: Evaluation, tree: BehaviorTree) -> None:
        """Make `design` the incumbent (and the best) if it is better; with `sideways`, also if as good and new;
        and let the case archive and the case profiles learn from it.

        Plateau moves (`sideways`, MCTS-QPSO's): a design with the
        incumbent's f, safe, and never an incumbent before becomes the
        incumbent, so that the next phase searches from there; the
        canonical trees of past incumbents are remembered, so a plateau is
        walked, not circled. A tie that did exactly what the incumbent did
        (`_twin`: the same behaviour on every run, as the scenario objective
        reports it) is no plateau move. The best design (the result) only
        ever moves to a strictly better f. `tree` is the design assembled, as
        it was evaluated.
        """
        key = None
        if self._validation and math.isfinite(evaluation.f):
            key = tree.canonical()
            self._designs.setdefault(key, design)
        better = self.incumbent is None or evaluation.f > self.incumbent_f
        if not better and self.sideways and evaluation.f == self.incumbent_f and math.isfinite(evaluation.f):
            key = key or tree.canonical()
            better = key not in self._visited and not self._twin(evaluation)
        if better and self._confirmation is not None and math.isfinite(evaluation.f):
            if self._challenger is None or evaluation.f > self._challenger[1].f:
                self._challenger = (design, evaluation)         # confirmed after the batch (`_settle`)
        elif better:
            self.adopt(design, evaluation)
            if self.sideways:
                self._visited.add(key or tree.canonical())
        if self.best_design is None or evaluation.f > self.best_f:
            self.best_design, self.best_f = design, evaluation.f
        if self.archiving and evaluation.cases is not None and evaluation.safe and math.isfinite(evaluation.f):
            self._archive(design, evaluation)
        if self.profiles is not None:
            self.profiles.learn(design, evaluation)

    def _twin(self, evaluation: Evaluation) -> bool:
        """Whether `evaluation` says its tree did exactly what the incumbent did on every run (`behaviour`).

        Such a tie is no plateau move. Defect seen: on coop_search about a
        fifth of the local climb's evaluations (145 of some 700 on the dev
        seeds 20-29) scored exactly what an earlier design had, nearly all
        of them a port step of a leaf that mattered on none of the runs
        (a condition's margin no vehicle came near, an action that never
        ran); each such tie was a "new" design, so the incumbent walked
        onto it, spent a plateau step, and the next scan started from a
        twin whose neighbours are twins of neighbours already scanned. The
        plateau walk is for designs that do something different yet score
        the same (a decision list's rule made more specific). Objectives
        that report no behaviour (decision problems, the synthetic one)
        have no twins: their ties are plateau moves as before.
        """
        held = self.incumbent_evaluation
        if held is None:
            return False
        signature = behaviour(evaluation)
        return signature is not None and signature == behaviour(held)

    def _confirmation_plan(self, evaluator: TreeEvaluator) -> tuple[int, int] | None:
        """(confirmation runs, evaluations charged per confirmed tree) when this run confirms, else None."""
        runs = self.settings.confirmation_runs
        if runs is None:
            runs = int(getattr(evaluator, "confirmation_runs", 0) or 0)
        if runs < 1 or not callable(getattr(evaluator, "confirm_many", None)):
            return None
        return runs, math.ceil(cast(ConfirmingEvaluator, evaluator).validation_cost(runs) - 1e-9)

    def _settle(self) -> None:
        """Confirm the batch's best challenger and make it the incumbent if it holds (module docstring)."""
        if self._challenger is None:
            return
        design, evaluation = self._challenger
        self._challenger = None
        pooled = self.confirmed(design, evaluation)
        if pooled is not None and (self.incumbent is None or pooled.f > self.incumbent_f):
            self.adopt(design, pooled)
            self.stats["confirmation"]["adopted"] += 1
            if self.sideways:
                self._visited.add(self.assembler.tree(design).canonical())

    def confirmed(self, design: Design, evaluation: Evaluation) -> Evaluation | None:
        """`design`'s evaluation pooled over the search's and the confirmation runs (charged once per tree).

        f is the runs-weighted mean of its f on both sets of runs, -inf if it
        was unsafe in either; reward and income are pooled likewise; the
        components are the search runs' (what the shortlist keys on).
        None when the budget cannot pay for the confirmation.
        """
        assert self._confirmation is not None
        tree = self.assembler.tree(design)
        key = tree.canonical()
        known = self._confirmed.get(key)
        if known is not None:
            return known[1]
        runs, cost = self._confirmation
        budget = self.budget
        if budget.remaining < cost:
            return None
        evaluator = cast(ConfirmingEvaluator, self._evaluator)
        start = budget.clock()
        (check,) = [Evaluation.of(e) for e in evaluator.confirm_many([tree], runs)]
        budget.charge(cost, budget.clock() - start)
        own = evaluator.runs
        info = self.stats.setdefault("confirmation", {"runs": runs, "confirmed": 0, "charged": 0, "adopted": 0})
        info["confirmed"] += 1
        info["charged"] += cost
        pooled = pool(evaluation, own, check, runs)
        self._confirmed[key] = (tree, pooled)
        budget.lead(tree, pooled)
        return pooled

    def adopt(self, design: Design | None, evaluation: Evaluation | None) -> None:
        """Make `design` (evaluated as `evaluation`) the incumbent; None, None: no incumbent."""
        if design is None or evaluation is None:
            self.incumbent, self.incumbent_f, self.incumbent_reward = None, -math.inf, 0.0
            self.incumbent_evaluation = None
        else:
            self.incumbent, self.incumbent_f = design, evaluation.f
            self.incumbent_reward, self.incumbent_evaluation = evaluation.reward, evaluation

    def _archive(self, design: Design, evaluation: Evaluation) -> None:
        """Keep `design` in the case archive unless a design there is at least as good on every case.

        The archive holds designs whose case vectors (`Evaluation.cases`)
        no other kept design dominates: a design that fixes some cases and
        breaks others scores like the incumbent in total, but it is the one
        that holds a partial answer. Designs it dominates leave; beyond
        `archive_size` the lowest f leaves (the latest of equals).
        """
        if id(evaluation) in self._offered:
            return                                 # a cache hit: this evaluation was offered before
        self._offered.add(id(evaluation))
        cases = np.asarray(evaluation.cases, dtype=float)
        for kept, _, _ in self.archive:
            if kept.shape == cases.shape and bool((kept >= cases).all()):
                return
        self.archive = [m for m in self.archive if not (m[0].shape == cases.shape and bool((cases >= m[0]).all()))]
        self.archive.append((cases, design, evaluation))
        if len(self.archive) > self.settings.archive_size:
            worst = min(range(len(self.archive)), key=lambda k: (self.archive[k][2].f, -k))
            del self.archive[worst]

    def lexicase(self, exclude: tuple[float, ...] | None = None) -> tuple[Design, Evaluation] | None:
        """A design of the archive by lexicase selection (None if there is none other than `exclude`'s cases).

        The cases are taken in a random order (the session's "archive"
        stream); each keeps only the designs best on it, until one is
        left (ties at the end: a random one). So a design that is the
        only one right on some case is chosen whenever that case comes
        early, however low its total.
        """
        skip = None if exclude is None else np.asarray(exclude, dtype=float)
        pool = [m for m in self.archive if skip is None or not np.array_equal(m[0], skip)]
        if not pool:
            return None
        for case in self._archive_rng.permutation(len(pool[0][0])):
            top = max(float(m[0][case]) for m in pool)
            pool = [m for m in pool if float(m[0][case]) == top]
            if len(pool) == 1:
                break
        _, design, evaluation = pool[int(self._archive_rng.integers(len(pool)))]
        return design, evaluation

    def restart(self) -> None:
        """Start the context afresh (a restart of the search); the best design so far is kept."""
        self.adopt(None, None)

    def placements(self, subtask: str, subtree: Node, context: Design | None = None) -> list[Design]:
        """Where a subtree is tried in context: the incumbent (or `context`) with `subtask`'s slot holding it.

        A subtask the context already has keeps its slot's place, and with
        `front_placements` a subtree that declines and is safe alone is also
        tried in front of every slot (a rule that must pre-empt rules that
        now stand before its slot: judged only in its slot, its value would
        depend on a reorder that has not happened yet); with
        `earlier_placements` (an experiment, off) at a rank drawn at random
        before its slot instead of first. A new one
        is tried in two places: first, if its subtree declines (every
        branch is gated by a condition, so it passes the tick on when its
        conditions fail) and is safe on its own (a reflex such as obstacle
        avoidance needs no guard, and pre-empting is what it is for), and
        just before the first slot that always acts (or last) — the place
        of a rule that must yield to the others without being shadowed.
        Every placement is an item of its own (`placed`): a first slot whose
        stored fusion is `sequence` is not fused to a subtree placed before it.
        """
        context = self.context if context is None else context
        if not context.slots:
            return [context.with_subtree(subtask, subtree)]
        if context.slot(subtask) is not None:
            out = [context.with_subtree(subtask, subtree)]
            if self.settings.front_placements and context.ordered()[0].subtask != subtask and \
                    self.assembler.safe_alone(subtree) and declines(subtree, self.grammar):
                if self.settings.earlier_placements:
                    own = next(k for k, s in enumerate(context.ordered()) if s.subtask == subtask)
                    rank = int(self._placement_rng.integers(own))
                    out.append(self.placed(context, subtask, subtree, rank))
                else:
                    out.append(self.moved_first(context, subtask, subtree))
            return out
        out = []
        if self.assembler.safe_alone(subtree) and declines(subtree, self.grammar):
            out.append(self.moved_first(context, subtask, subtree))
        order = context.ordered()
        rank = next((k for k, slot in enumerate(order) if not declines(slot.subtree, self.grammar)), len(order))
        late = self.placed(context, subtask, subtree, rank)
        if not out or rank > 0:
            out.append(late)
        return out

    @staticmethod
    def placed(context: Design, subtask: str, subtree: Node, rank: int) -> Design:
        """`context` with `subtask`'s slot holding `subtree` at `rank` of the order, as an item of its own
        (`profiles.placed`: a slot it displaces from the front keeps standing alone)."""
        return profiles.placed(context, subtask, subtree, rank)

    @classmethod
    def moved_first(cls, context: Design, subtask: str, subtree: Node) -> Design:
        """`context` with `subtask`'s slot holding `subtree` and standing first (by Fallback)."""
        return cls.placed(context, subtask, subtree, 0)

    def inherited(self, design: Design, context: Design | None = None) -> Design:
        """`design` with the incumbent's tuned port values carried to its leaves that have none (`inherit_ports`).

        Defect seen (coop_search, budget 200): a subtree that MCTS, the
        fusion or the climb brings into the context has its leaves at the
        library defaults, while the incumbent's leaves carry the values the
        climb tuned; a new structure holding a search action at its default
        speed is judged against a tuned one and loses, or wins and hands
        back an untuned search. So a tunable port of a leaf of `design` that
        the incumbent's slot of the same subtask does not hold (a leaf new
        there: the incumbent's own leaves keep what they have, tuned or
        not) and without a value for its slot's scope takes one of the incumbent's
        tuned values, tried in this order: the same leaf id and port in
        another slot (priority order); with "quantity" then a port of
        another leaf that declares the same quantity, the same slot first. A port declares the same quantity when
        name, type, bounds and description are all equal: the search
        actions' `speed` ("search speed, m/s", 0.5-2.5) is one quantity,
        while `GoTo`'s transit speed or `Pursue`'s pursuit speed share the
        name and bounds but not the meaning, and a port name alone (a
        `radius`, a `period`) says nothing about units. Only values the
        incumbent's tree holds count (a leaf of a slot it has, not a value
        left in `Design.ports` by a leaf since replaced), and only tuned
        ones: a value equal to its own leaf's default carries nothing (a
        fusion writes every port out, the defaults too, and a default of
        one action is not a tuning of another: `PartitionSearch` defaults
        to 2.0 m/s, `ZSearch` to 1.5). A value the design already sets is
        kept, so port steps and the swarm's coordinates are unchanged; a
        design without tunable ports (decision problems) is returned as
        it is. The design returned is what is evaluated and kept.
        `context` stands for the incumbent where a batch was made from an
        earlier one.
        """
        sources, held = self._inheritance_of(context)
        if not sources:
            return design
        have = {p[:3] for p in design.ports}
        added: list[tuple[str, str, str, str]] = []
        for slot in design.ordered():
            for leaf in dict.fromkeys(n.id for n in slot.subtree.walk() if not n.children):
                for port in self.grammar.ports_of(leaf):
                    if (slot.subtask, leaf, port.port) in have or (slot.subtask, leaf) in held:
                        continue
                    text = self._inherited_text(slot.subtask, port, sources)
                    if text is not None:
                        added.append((slot.subtask, leaf, port.port, text))
        return replace(design, ports=design.ports + tuple(added)) if added else design

    def inherited_text(self, scope: str, port: TunablePort, context: Design | None = None) -> str | None:
        """The value `inherited` gives `port` of a leaf in `scope` that has none (None: the default stays)."""
        sources, held = self._inheritance_of(context)
        if not sources or (scope, port.leaf) in held:
            return None
        return self._inherited_text(scope, port, sources)

    def _inheritance_of(self, context: Design | None
                        ) -> tuple[list[tuple[str, TunablePort, float]], set[tuple[str, str]]]:
        """The incumbent's (or `context`'s) tuned values, as (scope, port, value) in slot priority order, and
        the (subtask, leaf id) of every leaf its slots hold; worked out once per context, since a batch asks
        for every design in it and the fusion for every port coordinate."""
        incumbent = self.incumbent if context is None else context
        if self.settings.inherit_ports == "off" or incumbent is None or not incumbent.ports:
            return [], set()
        if self._inheritance is not None and self._inheritance[0] is incumbent:
            return self._inheritance[1], self._inheritance[2]
        sources: list[tuple[str, TunablePort, float]] = []
        held: set[tuple[str, str]] = set()
        for slot in incumbent.ordered():
            values = incumbent.port_values(slot.subtask)
            for leaf in dict.fromkeys(n.id for n in slot.subtree.walk() if not n.children):
                held.add((slot.subtask, leaf))
                for port in self.grammar.ports_of(leaf):
                    text = values.get(leaf, {}).get(port.port)
                    if text is not None and port.text(float(text)) != port.text(port.default):
                        sources.append((slot.subtask, port, float(text)))
        self._inheritance = (incumbent, sources, held)
        return sources, held

    def _inherited_text(self, scope: str, port: TunablePort,
                        sources: list[tuple[str, TunablePort, float]]) -> str | None:
        same_id = [(s, v) for s, p, v in sources if p.leaf == port.leaf and p.port == port.port]
        ranked = [v for s, v in same_id if s == scope] + [v for s, v in same_id if s != scope]
        if not ranked and self.settings.inherit_ports == "quantity":
            quantity = self._quantity(port)
            alike = [(s, v) for s, p, v in sources if p.leaf != port.leaf and self._quantity(p) == quantity]
            ranked = [v for s, v in alike if s == scope] + [v for s, v in alike if s != scope]
        return port.text(ranked[0]) if ranked else None

    def _quantity(self, port: TunablePort) -> tuple[str, str, float, float, str]:
        """What a port measures, as the library declares it (module docstring of `inherited`)."""
        spec = next(p for p in self.grammar.spec(port.leaf).ports if p.name == port.port)
        return (port.port, port.type, port.minimum, port.maximum, spec.description)

    def evaluate_subtree(self, subtask: str, subtree: Node) -> Evaluation:
        """`evaluate_subtrees` for one subtree (may raise BudgetExhausted)."""
        (evaluation,) = self.evaluate_subtrees([(subtask, subtree)])
        if evaluation is None:
            raise BudgetExhausted(f"the budget of {self.budget.limit} evaluations is spent")
        return evaluation

    def evaluate_subtrees(self, items: list[tuple[str, Node]]) -> list[Evaluation | None]:
        """Subtrees in the incumbent's context, as one batch (`placements`); None beyond the budget.

        Each subtree's answer is the best of its placements whose
        evaluation ticked its slot. A subtree whose slot no placement ticked
        (shadowed by an earlier slot that always answers, as the evaluator's
        `reached` says) is evaluated once more with its slot moved first,
        so that what is backed up for it is about it. With
        `predicted_placements` and an objective that reports per-case
        scores and reach, a subtree tried in front is also tried at the
        rank `predicted_rank` reads off that evaluation, when that rank
        promises more than the placements tried. Every evaluation is
        charged.
        """
        context, context_evaluation = self.context, self.incumbent_evaluation
        tried = [self.placements(s, t, context) for s, t in items]
        flat = self.evaluate_designs([self.inherited(d, context) for designs in tried for d in designs])
        grouped: list[list[Evaluation | None]] = []
        at = 0
        for designs in tried:
            grouped.append(list(flat[at:at + len(designs)]))
            at += len(designs)
        if self.settings.predicted_placements and context_evaluation is not None and \
                context_evaluation.case_reached is not None:
            extra: list[tuple[int, Design]] = []
            for k, ((subtask, subtree), designs, results) in enumerate(zip(items, tried, grouped)):
                front = self.moved_first(context, subtask, subtree)
                in_front = results[designs.index(front)] if front in designs else None
                if in_front is None:
                    continue
                rank = self.predicted_rank(context, context_evaluation, subtask, in_front,
                                           [e for e in results if e is not None])
                if rank is not None:
                    extra.append((k, self.placed(context, subtask, subtree, rank)))
            if extra:
                placed = self.evaluate_designs([self.inherited(d, context) for _, d in extra])
                for (k, _), evaluation in zip(extra, placed):
                    grouped[k].append(evaluation)
        answers: list[Evaluation | None] = []
        retry = []
        for k, ((subtask, _), results) in enumerate(zip(items, grouped)):
            ran = [e for e in results if e is not None and e.ran(subtask)]
            if ran:
                answers.append(max(ran, key=lambda e: e.f))
            elif any(e is None for e in results):
                answers.append(None)
            else:
                answers.append(results[0])
                if context.slots:
                    retry.append(k)
        if retry:
            moved = self.evaluate_designs([self.inherited(self.moved_first(context, *items[k]), context)
                                             for k in retry])
            for k, evaluation in zip(retry, moved):
                if evaluation is not None:
                    answers[k] = evaluation
        return answers

    def predicted_rank(self, context: Design, context_evaluation: Evaluation, subtask: str,
                       front: Evaluation, tried: list[Evaluation]) -> int | None:
        """The rank, other than first and its own, where a subtree should stand, read off one evaluation.

        `front` is the evaluation of `context` with `subtask`'s slot holding
        the subtree and standing first. With per-case scores and per-case
        reach (`Evaluation.cases`, `Evaluation.case_reached`) the subtree
        standing at rank k (before its own slot, at the start of an item)
        changes only the cases that reach rank k in the context, and on
        those it answers as it does in front: the cases reaching rank k are
        those on which the slot standing there was ticked. So the case
        vector of every such placement is predicted without evaluating it:
        `front`'s cases where rank k is reached, the context's elsewhere.
        Returns the rank whose predicted case total is highest if it beats
        every placement tried (`tried`), else None (also when the
        evaluations do not report cases and reach). The prediction only
        chooses where to look: the placement is evaluated like any other.
        """
        mine, theirs = front.cases, context_evaluation.cases
        reach = context_evaluation.case_reached
        if mine is None or theirs is None or reach is None or len(mine) != len(theirs):
            return None
        order = context.ordered()
        own = next((k for k, slot in enumerate(order) if slot.subtask == subtask), len(order))
        floor = max((sum(e.cases) for e in tried if e.cases is not None), default=-math.inf)
        best: tuple[float, int] | None = None
        for rank in range(1, own):
            if order[rank].fusion != FALLBACK:
                continue                                    # inside a Sequence item: not a place of its own
            reached = reach.get(order[rank].subtask)
            if not reached:
                continue                                    # nothing gets there: the context's cases
            total = sum(m if c in reached else t for c, (m, t) in enumerate(zip(mine, theirs)))
            if total > floor + 1e-12 and (best is None or total > best[0]):
                best = (total, rank)
        return None if best is None else best[1]

    def evaluate_items(self, items: list[Node]) -> Evaluation:
        return self.budget.evaluate(self.assembler.wrap(items))

    def evaluate_items_many(self, batch: list[list[Node]]) -> list[Evaluation | None]:
        """`evaluate_items` for each list of root items, as one batch; None beyond the budget."""
        return self.budget.evaluate_many([self.assembler.wrap(items) for items in batch])

    # -- the final choice ------------------------------------------------------------------

    def _validation_plan(self, evaluator: TreeEvaluator, budget: int) -> tuple[int, int] | None:
        """(validation runs, evaluations reserved) when this run validates its shortlist, else None.

        Only an evaluator with `validate_many` and `validation_cost` can
        (the scenario objective); the reserve is the cost of validating
        `validation_top` trees, and a budget under four times the reserve
        does not validate (it would leave the search too little).
        """
        runs, top = self.settings.validation_runs, self.settings.validation_top
        if runs < 1 or top < 2 or not callable(getattr(evaluator, "validate_many", None)):
            return None
        reserve = math.ceil(top * cast(ValidatingEvaluator, evaluator).validation_cost(runs) - 1e-9)
        if budget < 4 * reserve:
            return None
        return runs, reserve

    def validate(self) -> None:
        """Re-score the shortlist on the validation runs and choose the tree to hand back.

        The shortlist is the budget's `leaders` (the best safe tree of each
        of the best few behaviours, or shapes, the search met: `leader_key`;
        best first). Each is scored on the validation runs in one batch,
        charged to the budget at the objective's `validation_cost` per
        tree. The choice is the tree with the best pooled f, the
        runs-weighted mean of its f on the search's runs and on the
        validation runs, -inf if it was unsafe in any of them (ties: the
        better on the search's runs). Nothing happens without a validation
        plan or with fewer than two safe trees to choose from. With
        confirmation the shortlist holds confirmed trees, whose f on the
        search's side is their f on the R + C runs; without a validation
        plan, or with one confirmed tree only, that best confirmed tree is
        handed back instead of the tree luckiest on the search's runs.
        """
        if self._validation is None:
            if self._confirmed:                 # no validation: the best confirmed tree, not the luckiest one
                best = max(self._confirmed.values(), key=lambda entry: entry[1].f)
                if math.isfinite(best[1].f):
                    self.chosen = self._as_charged(best)
            return
        runs, reserve = self._validation
        # a validation plan exists only for an evaluator with `validate_many` (`_validation_plan`)
        evaluator = cast(ValidatingEvaluator, self._evaluator)
        budget = self.budget
        self._stop = budget.stop_reason or "converged"
        budget.limit += reserve
        shortlist = list(budget.leaders)
        info: dict[str, Any] = {"runs": runs, "shortlist": len(shortlist), "charged": 0}
        self.stats["validation"] = info
        if len(shortlist) < 2:
            if shortlist and self._confirmation is not None:
                self.chosen = self._as_charged(shortlist[0])        # the one confirmed tree, not the luckiest
            return
        charged = math.ceil(len(shortlist) * evaluator.validation_cost(runs) - 1e-9)
        start = budget.clock()
        checks = [Evaluation.of(e) for e in evaluator.validate_many([t for t, _ in shortlist], runs)]
        budget.charge(charged, budget.clock() - start)

        def pooled(tree: BehaviorTree, search: Evaluation, check: Evaluation) -> float:
            own = evaluator.runs
            confirmed = self._confirmed.get(tree.canonical())
            if confirmed is not None and self._confirmation is not None:
                search, own = confirmed[1], own + self._confirmation[0]       # its f on R + C runs
            return pool(search, own, check, runs).f

        scores = [pooled(t, e, c) for (t, e), c in zip(shortlist, checks)]
        pick = max(range(len(scores)), key=lambda k: (scores[k], -k))
        self.chosen = self._as_charged(shortlist[pick])
        info.update(charged=charged, chosen=pick, pooled_f=[_json_number(v) for v in scores],
                    validation_f=[_json_number(c.f) for c in checks],
                    validation_safe=[bool(c.safe) for c in checks],
                    validation_income=[_json_number(c.income) for c in checks],
                    validation_unsafe_runs=[c.components.get("unsafe_runs") for c in checks])
        income_note = getattr(evaluator, "validation_income_note", None)
        if callable(income_note) and any(c.income is None for c in checks) and (note := income_note(runs)):
            info["validation_income_note"] = note
        if not math.isfinite(scores[pick]):
            unsafe = checks[pick].components.get("unsafe_runs")
            self.warnings.append(
                f"every tree of the validated shortlist ({len(shortlist)} trees) was unsafe on the "
                f"{runs} validation runs; the one handed back was unsafe in "
                f"{'some' if unsafe is None else unsafe} of them: more runs per evaluation or a larger "
                "budget may find a safe tree")

    def _as_charged(self, entry: tuple[BehaviorTree, Evaluation]) -> tuple[BehaviorTree, Evaluation]:
        """A shortlist entry with its evaluation on the search's runs (a confirmed tree's entry holds its pooled f)."""
        tree, evaluation = entry
        return tree, self.budget.known(tree) or evaluation

    def result(self, algorithm: str, *, interrupted: bool = False) -> SearchResult:
        budget = self.budget
        if budget.best_tree is None or budget.best is None:
            raise RuntimeError("the search evaluated no tree")
        tree, evaluation = self.chosen if self.chosen is not None else (budget.best_tree, budget.best)
        design = self._designs.get(tree.canonical())
        if design is None and self.best_design is not None and \
                self.assembler.tree(self.best_design).canonical() == tree.canonical():
            design = self.best_design
        stop = self._stop or budget.stop_reason or "converged"
        return SearchResult(algorithm=algorithm, seed=self.seed, tree=tree, evaluation=evaluation,
                            design=design, evaluations=budget.used, budget=budget.limit,
                            cache_hits=budget.cache_hits, elapsed=budget.elapsed,
                            fitness_seconds=budget.fitness_seconds, record=list(budget.record),
                            notes=list(self.grammar.notes) + self.warnings, stats=dict(self.stats),
                            stop="interrupted" if interrupted else stop,
                            target_income=budget.target_income)


def declines(subtree: Node, grammar: Grammar) -> bool:
    """Whether every branch of a grammar subtree starts with a condition (so it can fail and pass on)."""
    branches = subtree.children if subtree.id == grammar.fallback_id and subtree.children else (subtree,)
    for branch in branches:
        if not (branch.id == grammar.sequence_id and len(branch.children) > 1):
            return False
    return True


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


def pool(search: Evaluation, own: int, check: Evaluation, runs: int) -> Evaluation:
    """An evaluation on `own` runs and one on `runs` other runs as one: the runs-weighted mean of f, reward
    and income (None if either has none); unsafe (f -inf) if either was unsafe or not finite. The
    components are `search`'s (what the shortlist keys on)."""
    if not (search.safe and check.safe and math.isfinite(search.f) and math.isfinite(check.f)):
        return Evaluation(f=-math.inf, reward=0.0, safe=False, income=None, components=search.components)
    f = (own * search.f + runs * check.f) / (own + runs)
    reward = (own * search.reward + runs * check.reward) / (own + runs)
    income = None if search.income is None or check.income is None else \
        (own * search.income + runs * check.income) / (own + runs)
    return Evaluation(f=f, reward=reward, safe=True, income=income, components=search.components)


def behaviour(evaluation: Evaluation) -> str | None:
    """What the tree did on the runs, as a string (None when the objective does not say).

    The scenario objective reports M_r and the run metrics (coverage,
    detections, collisions, ...): two trees with the same signature did
    the same on every run of the evaluation, whatever their shapes and
    port values.
    """
    components = evaluation.components
    if "M_r" not in components or "metrics" not in components:
        return None
    metrics = components["metrics"] or {}
    parts = [_signature(components["M_r"])]
    parts += [f"{k}={_signature(metrics[k])}" for k in sorted(metrics)]
    return "behaviour:" + " ".join(parts)


def _signature(value: Any) -> str:
    """A number as a behaviour signature: 12 significant digits (summation order may differ beyond)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{float(value):.12g}"
    return repr(value)
