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

Everything random draws from the `numpy.random.Generator` passed in, and
ties in Eq. 1 go to the first child in move order, so a seed fixes the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable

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
    parent: "SearchNode | None" = None
    children: dict = field(default_factory=dict)
    untried: list = field(default_factory=list)
    visits: int = 0
    total: float = 0.0
    best: float = 0.0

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

    def uct(self, parent_visits: int, exploration: float) -> float:
        """Eq. 1; an unvisited child is infinitely attractive."""
        if self.visits == 0:
            return math.inf
        return self.mean + exploration * math.sqrt(math.log(max(parent_visits, 1)) / self.visits)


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

    @property
    def mean(self) -> float:
        return self.total / self.visits if self.visits else 0.0

    def add(self, evaluation: Evaluation) -> None:
        self.visits += 1
        self.total += evaluation.reward
        self.best_reward = max(self.best_reward, evaluation.reward)
        self.best_f = max(self.best_f, evaluation.f)


SubtreeEvaluator = Callable[[str, Node], Evaluation]


class SubtreeSearch:
    """MCTS over the subtrees of every subtask of a grammar (see the module docstring)."""

    def __init__(self, grammar: Grammar, rng: np.random.Generator, *,
                 exploration: float = DEFAULT_EXPLORATION, subtasks: Iterable[str] | None = None):
        self.grammar = grammar
        self.rng = rng
        self.exploration = float(exploration)
        self.subtasks = tuple(subtasks) if subtasks is not None else grammar.subtasks
        self.root = SearchNode(key=None, state=None)
        self.root.untried = list(self.subtasks)
        self.candidates: dict[str, dict[str, Candidate]] = {s: {} for s in self.subtasks}
        self.iterations = 0

    # -- the four steps -------------------------------------------------------------

    def select(self) -> list[SearchNode]:
        """Steps 1-2: the path from the root to the node to simulate from."""
        node = self.root
        path = [node]
        while not node.untried and not node.complete:
            node = max(node.children.values(), key=lambda c: c.uct(node.visits, self.exploration))
            path.append(node)
        if node.untried:
            node = self._expand(node)
            path.append(node)
        return path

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

    def iterate(self, evaluate: SubtreeEvaluator) -> tuple[Candidate, Evaluation]:
        """One selection-expansion-simulation-backup; `evaluate` may raise BudgetExhausted.

        If it does, nothing is backed up: the statistics only ever hold
        evaluations that happened.
        """
        path = self.select()
        leaf = path[-1]
        final = self.grammar.random_completion(leaf.state, self.rng)
        subtree = self.grammar.decode(final)
        evaluation = evaluate(final.subtask, subtree)
        for node in path:
            node.add(evaluation.reward)
        candidate = self._candidate(final.subtask, subtree, final.moves)
        candidate.add(evaluation)
        self.iterations += 1
        return candidate, evaluation

    # -- results from outside ----------------------------------------------------------

    def back_up(self, subtask: str, subtree: Node, evaluation: Evaluation) -> None:
        """Credit a result obtained with `subtree` in `subtask`'s slot (e.g. a fused tree)."""
        candidate = self._find(subtask, subtree)
        if candidate is None:
            try:
                moves = self.grammar.encode(subtask, subtree)
            except ValueError:
                return                                       # not a subtree of this grammar
            candidate = self._candidate(subtask, subtree, moves)
        candidate.add(evaluation)
        self.root.add(evaluation.reward)
        node = self.root.children.get(subtask)
        for move in (None,) + candidate.moves:
            if node is None:
                break
            if move is not None:
                node = node.children.get(move)
                if node is None:
                    break
            node.add(evaluation.reward)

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
