"""The algorithms MCTS-QPSO is compared with, on the same evaluator and budget.

- **MCTS only** (`run_mcts`): the subtree search of `mcts.py` alone. Each
  simulated subtree is evaluated in the incumbent design (a subtask new to
  it joins as `SearchSession.evaluate_subtree` says: first if it is a
  reflex, else last), and the best evaluated design is the answer; no
  fusion, no reordering, no port tuning (library defaults).
- **QPSO only** (`run_qpso`): fusion without subtree search. Each
  subtask's candidates are `qpso_pool` random subtrees of the grammar
  (the paper: QPSO "relying solely on random search"); one swarm searches
  choice, order, fusion and ports, its α schedule spread over the whole
  budget, started again from its best if it converges early.
- **No-Group**: MCTS-QPSO with pre-grouping off (the grammar draws every
  branch from the whole library). It is `mcts_qpso.run` on a session made
  with `grouped=False`; nothing here.
- **Genetic programming** (`run_gp`), in the style of Iovino et al. 2021:
  a population of genomes, each the list of items under the root (any
  tree of Sequence / Fallback nodes over the library's conditions, their
  Inverters and actions, no pre-groups), put under the same scaffold as
  every other algorithm (`Assembler.wrap`). Tournament selection, subtree
  crossover (a random node of one parent swapped with a random node of
  the other), mutation by adding a random node, deleting a random node
  (controls left empty go too) or replacing a node (a leaf by another leaf
  of its category, with freshly drawn port values; a control by the other
  control), elitism. Offspring beyond `gp_max_nodes` / `gp_max_depth` are
  replaced by their first parent. Identical genomes are not paid twice
  (the budget's cache, as Iovino's hash table).
- **Random search** (`run_random`): independent random designs, each
  subtask's subtree drawn from the grammar, random order, fusion, omission
  and port values (a uniform point of a one-candidate fusion space).

Each baseline hands its evaluations over in batches (random designs
`batch` at a time, a GP generation, a QPSO generation, MCTS simulations
`batch` at a time), which the budget passes to a batching evaluator in one
call; a batch is drawn before any of its results are known, so the run is
the same whatever the evaluator does with it. Each baseline stops at the
budget or after `idle_limit` evaluations in a row that the cache answered
(it has stopped finding new trees). `random` runs on the grouped grammar,
`random-flat` on the flat one (every branch from the whole library).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from bt_synth.search.budget import BudgetExhausted
from bt_synth.search.grammar import Grammar, Leaf
from bt_synth.search.mcts import SubtreeSearch
from bt_synth.search.mcts_qpso import fusion_phase, mcts_phase, swarm_size
from bt_synth.search.qpso import FusionSpace
from bt_synth.search.session import SearchSession
from bt_synth.tree import Node


def run_mcts(session: SearchSession) -> None:
    search = SubtreeSearch(session.grammar, session.stream("mcts"), exploration=session.settings.exploration)
    try:
        mcts_phase(session, search, None)
    except BudgetExhausted:
        pass
    finally:
        session.stats.update(mcts_iterations=search.iterations, mcts_nodes=search.size)


def random_candidates(grammar: Grammar, rng: np.random.Generator, count: int) -> dict[str, list[Node]]:
    """Up to `count` distinct random subtrees per subtask."""
    out: dict[str, list[Node]] = {}
    for subtask in grammar.subtasks:
        seen: dict[str, Node] = {}
        for _ in range(20 * count):
            if len(seen) >= count:
                break
            node = grammar.decode(grammar.random_subtree(subtask, rng))
            seen.setdefault(node.canonical(), node)
        out[subtask] = list(seen.values())
    return out


def run_qpso(session: SearchSession) -> None:
    settings = session.settings
    candidates = random_candidates(session.grammar, session.stream("qpso-pool"), settings.qpso_pool)
    space = FusionSpace(session.grammar, candidates)
    rng = session.stream("qpso")
    swarms = 0
    try:
        while not session.budget.exhausted:
            swarms += 1
            particles = swarm_size(session, space)
            updates = max(0, math.ceil(session.budget.remaining / particles) - 1)
            if fusion_phase(session, None, space, rng, updates=updates, particles=particles) == 0:
                break
    except BudgetExhausted:
        pass
    finally:
        session.stats.update(swarms=swarms)


def run_random(session: SearchSession) -> None:
    rng = session.stream("random")
    grammar = session.grammar
    idle = 0
    samples = 0
    try:
        while idle < session.settings.idle_limit and not session.budget.exhausted:
            designs = []
            for _ in range(session.settings.batch):
                candidates = {s: [grammar.decode(grammar.random_subtree(s, rng))] for s in grammar.subtasks}
                space = FusionSpace(grammar, candidates)
                designs.append(space.decode(space.random_position(rng)))
            before = session.budget.used
            evaluations = session.evaluate_designs(designs)
            samples += sum(e is not None for e in evaluations)
            idle = idle + len(designs) if session.budget.used == before else 0
            if any(e is None for e in evaluations):
                break
    finally:
        session.stats.update(samples=samples)


# --------------------------------------------------------------------------- genetic programming

Path = tuple[int, ...]


class GeneticProgramming:
    """Iovino-style GP over genomes under the shared scaffold (see the module docstring)."""

    def __init__(self, session: SearchSession, rng: np.random.Generator):
        self.session = session
        self.settings = session.settings
        self.rng = rng
        config = replace(session.grammar.config, grouped=False)
        self.grammar = Grammar(session.library, config=config, subtasks=session.grammar.subtasks[:1])
        pool = self.grammar.pools(self.grammar.subtasks[0])[0]
        self.conditions: tuple[Leaf, ...] = pool.conditions
        self.actions: tuple[Leaf, ...] = pool.actions
        self.controls = (self.grammar.sequence_id, self.grammar.fallback_id)
        self.root_id = "ReactiveFallback"
        self.generations = 0

    # -- random material ------------------------------------------------------------

    def random_leaf(self, category: str, tune: bool | None = None) -> Node:
        rng = self.rng
        tune = bool(rng.random() < 0.5) if tune is None else tune
        if category == "action" or not self.conditions:
            leaf = self.actions[int(rng.integers(len(self.actions)))]
        else:
            leaf = self.conditions[int(rng.integers(len(self.conditions)))]
        values = None
        if tune:
            values = {p.port: p.text(p.minimum + rng.random() * (p.maximum - p.minimum))
                      for p in self.grammar.ports_of(leaf.id)}
        node = self.grammar.leaf_node(leaf, values)
        if category == "condition" and self.conditions and self.grammar.config.inverters and rng.random() < 0.5:
            return Node.make("Inverter", node)
        return node

    def random_unit(self) -> Node:
        """A node to insert: a leaf, or now and then a two-leaf branch."""
        if self.rng.random() < 0.3:
            return Node.make(self.grammar.sequence_id, self.random_leaf("condition"), self.random_leaf("action"))
        return self.random_leaf("action" if self.rng.random() < 0.5 else "condition")

    def random_genome(self) -> Node:
        subtask = self.grammar.subtasks[0]
        items = [self.grammar.decode(self.grammar.random_subtree(subtask, self.rng))
                 for _ in range(1 + int(self.rng.integers(3)))]
        return Node.make(self.root_id, *[_unnamed(i) for i in items])

    # -- positions ------------------------------------------------------------------

    @staticmethod
    def units(root: Node) -> list[Path]:
        """Paths of every node below the root; an Inverter and its condition are one unit."""
        out: list[Path] = []

        def visit(node: Node, path: Path) -> None:
            if path:
                out.append(path)
            if node.id == "Inverter":
                return
            for i, child in enumerate(node.children):
                visit(child, path + (i,))

        visit(root, ())
        return out

    def control_paths(self, root: Node) -> list[Path]:
        return [()] + [p for p in self.units(root) if _at(root, p).id in self.controls]

    # -- operators ------------------------------------------------------------------

    def mutate(self, genome: Node) -> Node:
        kind = int(self.rng.integers(3))
        if kind == 0:                                                    # add
            paths = self.control_paths(genome)
            path = paths[int(self.rng.integers(len(paths)))]
            parent = _at(genome, path)
            index = int(self.rng.integers(len(parent.children) + 1))
            children = list(parent.children)
            children.insert(index, self.random_unit())
            return _put(genome, path, parent.with_children(children))
        units = self.units(genome)
        if not units:
            return genome
        path = units[int(self.rng.integers(len(units)))]
        if kind == 1:                                                    # delete
            return _remove(genome, path) or genome
        node = _at(genome, path)                                         # replace
        if node.id in self.controls:
            other = self.controls[1 - self.controls.index(node.id)]
            return _put(genome, path, Node(id=other, name=node.name, ports=node.ports, children=node.children))
        category = "condition" if node.id == "Inverter" or \
            self.grammar.catalogue.get(node.id).category == "condition" else "action"
        return _put(genome, path, self.random_leaf(category))

    def crossover(self, first: Node, second: Node) -> Node:
        a_units, b_units = self.units(first), self.units(second)
        if not a_units or not b_units:
            return first
        a = a_units[int(self.rng.integers(len(a_units)))]
        b = b_units[int(self.rng.integers(len(b_units)))]
        return _put(first, a, _at(second, b))

    def valid(self, genome: Node) -> bool:
        return (bool(genome.children) and genome.size() <= self.settings.gp_max_nodes
                and genome.depth() <= self.settings.gp_max_depth)

    # -- the loop ---------------------------------------------------------------------

    def run(self) -> None:
        settings, session = self.settings, self.session
        budget = session.budget
        idle = 0

        def fitness(genomes: list[Node]) -> list[float]:
            """One generation as one batch; BudgetExhausted once the budget refused a genome."""
            nonlocal idle
            before = budget.used
            evaluations = session.evaluate_items_many([list(g.children) for g in genomes])
            idle = idle + len(genomes) if budget.used == before else 0
            scores = [e.f for e in evaluations if e is not None]
            if len(scores) < len(evaluations):
                raise BudgetExhausted(f"the budget of {budget.limit} evaluations is spent")
            return scores

        population = []
        for _ in range(settings.gp_population):
            genome = self.random_genome()
            population.append(genome if self.valid(genome) else Node.make(self.root_id, self.random_leaf("action")))
        scores = fitness(population)
        while idle < settings.idle_limit and not budget.exhausted:
            self.generations += 1
            ranked = sorted(range(len(population)), key=lambda i: (-scores[i], i))
            offspring = [population[i] for i in ranked[:settings.gp_elite]]
            while len(offspring) < settings.gp_population:
                parent = self._tournament(population, scores)
                child = parent
                if self.rng.random() < settings.gp_crossover:
                    child = self.crossover(child, self._tournament(population, scores))
                if self.rng.random() < settings.gp_mutation:
                    child = self.mutate(child)
                offspring.append(child if self.valid(child) else parent)
            population = offspring
            scores = fitness(population)

    def _tournament(self, population: list[Node], scores: list[float]) -> Node:
        size = min(self.settings.gp_tournament, len(population))
        picks = self.rng.choice(len(population), size=size, replace=False)
        best = min(picks, key=lambda i: (-scores[i], i))
        return population[int(best)]


def run_gp(session: SearchSession) -> None:
    gp = GeneticProgramming(session, session.stream("gp"))
    try:
        gp.run()
    except BudgetExhausted:
        pass
    finally:
        session.stats.update(gp_generations=gp.generations)


# --------------------------------------------------------------------------- tree surgery


def _at(root: Node, path: Path) -> Node:
    node = root
    for i in path:
        node = node.children[i]
    return node


def _put(root: Node, path: Path, new: Node) -> Node:
    if not path:
        return new
    children = list(root.children)
    children[path[0]] = _put(children[path[0]], path[1:], new)
    return root.with_children(children)


def _remove(root: Node, path: Path) -> Node | None:
    """`root` without the node at `path`; controls left without children are removed too."""
    if not path:
        return None
    children = list(root.children)
    if len(path) == 1:
        del children[path[0]]
    else:
        inner = _remove(children[path[0]], path[1:])
        if inner is None:
            del children[path[0]]
        else:
            children[path[0]] = inner
    if not children:
        return None
    return root.with_children(children)


def _unnamed(node: Node) -> Node:
    return Node(id=node.id, ports=node.ports, children=node.children, subtree=node.subtree)
