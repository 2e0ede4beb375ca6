"""Monte Carlo tree search over subtask subtrees (paper §4.3, Alg. 4, Eq. 1).

The search tree has one root whose children are the mission's subtasks
(TS, TE, ME, PT in the default library); below a subtask, each edge is one
move of the subtree grammar (`grammar.py`: choose a group, its action, its
conditions). So selection first picks the subtask with the best upper
confidence bound, as the paper selects "one of the four subtrees based on
the current optimal return" (Fig. 5), then descends into that subtask's
decisions. One iteration is the four steps of Alg. 4:

1. Selection: from the root, while the node has no untried move and is not
   a complete subtree, go to the child maximising Eq. 1,
   UCT = V̄_i + C·sqrt(ln N / n_i), V̄_i the child's mean reward, n_i its
   visits, N the parent's visits.
2. Expansion: add one untried move (chosen at random) as a new child.
3. Simulation: finish the child's partial subtree with random legal moves
   and evaluate it. A subtree is not a tree the fitness can run alone, so
   the caller evaluates it in context: embedded in the current best full
   design, in its subtask's slot (`evaluate(subtask, subtree)`).
4. Backup: every node on the path gets one more visit, the reward added to
   its sum (for the mean of Eq. 1) and its best reward updated.

Rewards are the evaluator's [0, 1] normalisation (unsafe -> 0), so an
unsafe tree lowers a mean without poisoning it; the raw f (with -inf) is
kept per candidate for ranking. `back_up(subtask, subtree, evaluation)`
lets MCTS-QPSO credit a fused tree's result to the subtrees it was built
from: along the moves that build the subtree, as far as the search tree
reaches. The output is the top-K complete subtrees of each subtask
(`top(subtask, k)`), ranked by best f, then mean reward, then age.

Three changes on top of Alg. 4, for evaluations that are deterministic
and rewards that sit close together (MCTS-QPSO's docstring lists why):

- `ask(count)` / `tell(simulation, evaluation)` split an iteration so that
  a batch of simulations can be evaluated at once; an asked path counts
  as visited (pending) until it is told, so a batch spreads out.
- A complete subtree simulated once is exhausted and never selected
  again; a node whose moves are all tried and whose children are all
  exhausted is exhausted too. `select` returns None when everything is.
- Eq. 1 uses the mean rescaled to the range of rewards seen in the
  subtask (all subtasks at the root); optionally blended with the best
  reward (`best_weight`). An evaluation that says the subtree did not run
  (`Evaluation.ran`) backs up a neutral visit.

At the root, `balanced` (MCTS-QPSO's default, `balanced_subtasks`)
selects the least visited open subtask instead of the best by Eq. 1: the
rewards of a subtask's simulations are mostly what the context already
scores, so a subtask whose first sampled subtrees hurt is the one whose
right subtree is still missing, and Eq. 1 starves it (in one 5x10 run two
subtasks got 5 simulations each of 381, another 125, and the rules
missing from the final tree were those two subtasks'); below the root
Eq. 1 chooses as before. An experiment, off because it did not pay on the
decision benchmark (docs/SEARCH.md has the figures): `even_ends` makes
random completions end a branch or a subtree with odds 1/2 where they may
(`Grammar.random_completion`), so they are not nearly always as long as
allowed.

Everything random draws from the `numpy.random.Generator` passed in, and
ties in Eq. 1 go to the first child in move order, so a seed fixes the run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from bt_synth.search.budget import Evaluation
from bt_synth.search.grammar import BuildState, Grammar, Move
from bt_synth.tree import Node

DEFAULT_EXPLORATION = 0.7           # ~ 1/sqrt(2), Kocsis & Szepesvari's constant for rewards in [0, 1]


@dataclass(eq=False)
class SearchNode:
    """A node of the search tree: a subtask (below the root) or a partial subtree."""

    key: object                              # subtask id under the root, else the Move taken
    state: BuildState | None                 # None for the root
    parent: SearchNode | None = None
    children: dict = field(default_factory=dict)
    untried: list = field(default_factory=list)
    visits: int = 0
    total: float = 0.0
    best: float = -math.inf
    pending: int = 0                         # simulations asked for and not yet told
    exhausted: bool = False                  # every subtree below has been simulated

    @property
    def mean(self) -> float:
        return self.total / self.visits if self.visits else 0.0

    @property
    def complete(self) -> bool:
        return self.state is not None and self.state.done

    def add(self, reward: float) -> None:
        self.visits += 1
        self.total += reward
        self.best = max(self.best, reward)

    def add_neutral(self, fallback: float) -> None:
        """A visit that neither credits nor blames: the mean stays (`fallback` if there is none)."""
        value = self.mean if self.visits else fallback
        self.visits += 1
        self.total += value

    def uct(self, parent_visits: int, exploration: float, low: float = 0.0, high: float = 1.0,
            best_weight: float = 0.0) -> float:
        """Eq. 1 on the value rescaled from [low, high] to [0, 1]; an unvisited child is infinitely attractive.

        The value is the mean reward, or with `best_weight` w the blend
        (1 - w)·mean + w·best. Pending simulations count as visits (a batch
        spreads over the tree).
        """
        visits = self.visits + self.pending
        if visits == 0:
            return math.inf
        if self.visits:
            value = self.mean if best_weight == 0.0 else (1.0 - best_weight) * self.mean + best_weight * self.best
        else:
            value = 0.5 * (low + high)
        scaled = (value - low) / (high - low) if high > low else 0.5
        return scaled + exploration * math.sqrt(math.log(max(parent_visits, 1)) / visits)


@dataclass(eq=False)
class Candidate:
    """A complete subtree of one subtask and what its evaluations said."""

    subtask: str
    subtree: Node
    moves: tuple[Move, ...]
    order: int
    visits: int = 0
    total: float = 0.0
    best_reward: float = 0.0
    best_f: float = -math.inf
    acted: frozenset[str] | None = None      # actions some evaluation of it ran (None: not reported)

    @property
    def mean(self) -> float:
        return self.total / self.visits if self.visits else 0.0

    def add(self, evaluation: Evaluation) -> None:
        self.visits += 1
        self.total += evaluation.reward
        self.best_reward = max(self.best_reward, evaluation.reward)
        self.best_f = max(self.best_f, evaluation.f)
        if evaluation.acted is not None:
            self.acted = evaluation.acted if self.acted is None else self.acted | evaluation.acted


@dataclass(eq=False)
class Simulation:
    """One asked-for simulation: the selected path and the completed subtree to evaluate."""

    path: list[SearchNode]
    subtask: str
    subtree: Node
    moves: tuple[Move, ...]
    baseline: float = 0.0                    # subtracted from the reward before it is backed up


SubtreeEvaluator = Callable[[str, Node], Evaluation]


class SubtreeSearch:
    """MCTS over the subtrees of every subtask of a grammar (see the module docstring)."""

    def __init__(self, grammar: Grammar, rng: np.random.Generator, *,
                 exploration: float = DEFAULT_EXPLORATION, subtasks: Iterable[str] | None = None,
                 best_weight: float = 0.0, balanced: bool = False, even_ends: bool = False):
        self.grammar = grammar
        self.even_ends = bool(even_ends)
        self.balanced = bool(balanced)
        self.rng = rng
        self.exploration = float(exploration)
        self.best_weight = float(best_weight)
        self.subtasks = tuple(subtasks) if subtasks is not None else grammar.subtasks
        self.root = SearchNode(key=None, state=None)
        self.root.untried = list(self.subtasks)
        self.candidates: dict[str, dict[str, Candidate]] = {s: {} for s in self.subtasks}
        self.iterations = 0
        self.unreached = 0
        self._range: dict[object, list[float]] = {}        # subtask (None: all) -> [lowest, highest] reward

    # -- the four steps -------------------------------------------------------------

    def select(self) -> list[SearchNode] | None:
        """Steps 1-2: the path from the root to the node to simulate from; None once all is exhausted.

        Evaluations are deterministic, so a complete subtree that has been
        simulated once has nothing more to tell: it is marked exhausted,
        and so is every node whose moves are all tried and whose children
        are all exhausted. Selection passes exhausted children by.
        """
        while not self.root.exhausted:
            node = self.root
            path = [node]
            while not node.untried and not node.complete:
                open_children = [c for c in node.children.values() if not c.exhausted]
                if not open_children:
                    break
                if node is self.root and self.balanced:
                    node = min(open_children, key=lambda c: c.visits + c.pending)
                else:
                    low, high = self._range.get(None if node is self.root else path[1].key, (0.0, 1.0))
                    parent_visits = node.visits + node.pending
                    node = max(open_children,
                               key=lambda c: c.uct(parent_visits, self.exploration, low, high, self.best_weight))
                path.append(node)
            if node.untried:
                path.append(self._expand(node))
                return path
            if node.complete and not node.exhausted:
                return path
            self._exhaust(node)                              # nothing open below: try again from the root
        return None

    def _exhaust(self, node: SearchNode | None) -> None:
        while node is not None and not node.untried and \
                (node.complete or all(c.exhausted for c in node.children.values())):
            node.exhausted = True
            node = node.parent

    def _expand(self, node: SearchNode) -> SearchNode:
        key = node.untried.pop(int(self.rng.integers(len(node.untried))))
        if node.state is None:                               # the root: a subtask
            state = self.grammar.initial_state(key)
        else:
            state = self.grammar.apply(node.state, key)
        child = SearchNode(key=key, state=state, parent=node)
        child.untried = list(self.grammar.moves(state))
        node.children[key] = child
        return child

    def ask(self, count: int = 1, baseline: float = 0.0) -> list[Simulation]:
        """Steps 1-3 for `count` simulations, each path marked pending so the next one looks elsewhere.

        `baseline` (the context's own reward) is subtracted from each
        simulation's reward when it is told: what is backed up is what the
        subtree adds to the context it was tried in.
        """
        out = []
        for _ in range(count):
            path = self.select()
            if path is None:
                break                                        # the whole tree has been simulated
            start = path[-1].state
            assert start is not None, "select() never ends a path at the root"
            final = self.grammar.random_completion(start, self.rng, even_ends=self.even_ends)
            for node in path:
                node.pending += 1
            if path[-1].complete:
                self._exhaust(path[-1])
            out.append(Simulation(path, final.subtask, self.grammar.decode(final), final.moves, baseline))
        return out

    def tell(self, simulation: Simulation, evaluation: Evaluation | None) -> Candidate | None:
        """Step 4 for one asked simulation.

        `evaluation` None, or one that says the subtree's slot was never
        ticked (`Evaluation.ran`), backs up a neutral visit: the path is
        counted as tried but its means do not move, so an unreached
        subtree earns neither credit nor blame.
        """
        self._release(simulation)
        subtask = simulation.subtask
        if evaluation is None or not evaluation.ran(subtask):
            self.unreached += 1
            fallback = self.root.mean
            for node in simulation.path:
                node.add_neutral(fallback)
                fallback = node.mean
            self.iterations += 1
            return None
        reward = evaluation.reward - simulation.baseline
        self._note(subtask, reward)
        for node in simulation.path:
            node.add(reward)
        candidate = self._candidate(subtask, simulation.subtree, simulation.moves)
        candidate.add(evaluation)
        self.iterations += 1
        return candidate

    def cancel(self, simulation: Simulation) -> None:
        """Forget an asked simulation that was never evaluated (the budget ran out)."""
        self._release(simulation)

    def iterate(self, evaluate: SubtreeEvaluator) -> tuple[Candidate | None, Evaluation] | None:
        """One selection-expansion-simulation-backup; `evaluate` may raise BudgetExhausted.

        If it does, nothing is backed up: the statistics only ever hold
        evaluations that happened. None when the whole tree is exhausted.
        """
        simulations = self.ask(1)
        if not simulations:
            return None
        (simulation,) = simulations
        try:
            evaluation = evaluate(simulation.subtask, simulation.subtree)
        except BaseException:
            self.cancel(simulation)
            raise
        return self.tell(simulation, evaluation), evaluation

    def _release(self, simulation: Simulation) -> None:
        for node in simulation.path:
            node.pending -= 1

    def _note(self, subtask: str, reward: float) -> None:
        for key in (None, subtask):
            span = self._range.setdefault(key, [reward, reward])
            span[0], span[1] = min(span[0], reward), max(span[1], reward)

    # -- results from outside ----------------------------------------------------------

    def back_up(self, subtask: str, subtree: Node, evaluation: Evaluation, baseline: float = 0.0) -> None:
        """Credit a result obtained with `subtree` in `subtask`'s slot (e.g. a fused tree).

        Nothing is credited if the evaluation says the slot never ran.
        """
        if not evaluation.ran(subtask):
            return
        candidate = self._find(subtask, subtree)
        if candidate is None:
            try:
                moves = self.grammar.encode(subtask, subtree)
            except ValueError:
                return                                       # not a subtree of this grammar
            candidate = self._candidate(subtask, subtree, moves)
        candidate.add(evaluation)
        reward = evaluation.reward - baseline
        self._note(subtask, reward)
        self.root.add(reward)
        node = self.root.children.get(subtask)
        for move in (None,) + candidate.moves:
            if node is None:
                break
            if move is not None:
                node = node.children.get(move)
                if node is None:
                    break
            node.add(reward)

    # -- output ---------------------------------------------------------------------

    def top(self, subtask: str, k: int) -> list[Candidate]:
        """The k best complete subtrees of `subtask` (best f, then mean reward, then first found)."""
        ranked = sorted(self.candidates[subtask].values(), key=lambda c: (-c.best_f, -c.mean, c.order))
        return ranked[:k]

    def _find(self, subtask: str, subtree: Node) -> Candidate | None:
        return self.candidates.get(subtask, {}).get(subtree.canonical())

    def _candidate(self, subtask: str, subtree: Node, moves: tuple[Move, ...]) -> Candidate:
        table = self.candidates[subtask]
        key = subtree.canonical()
        if key not in table:
            table[key] = Candidate(subtask, subtree, tuple(moves), order=sum(len(t) for t in
                                                                              self.candidates.values()))
        return table[key]

    @property
    def size(self) -> int:
        """Number of nodes in the search tree."""
        count, stack = 0, [self.root]
        while stack:
            node = stack.pop()
            count += 1
            stack.extend(node.children.values())
        return count
