"""Quantum-behaved particle swarm optimisation for subtree fusion (paper §4.4, Eq. 8-11).

Fusion is a search for the best full tree given a few good subtrees per
subtask. A particle's position is a real vector; `FusionSpace` says what
each coordinate means and turns a position into a `Design`:

- per subtask slot, three coordinates:
  - the candidate index, decoded by floor: x in [0, K + 1) picks candidate
    floor(x) of the slot's K candidates, and floor(x) = K leaves the
    subtask out (a mission may not need every subtask);
  - the priority key in [0, 1]: slots stand under the root in decreasing
    key order;
  - the fusion key in [0, 1]: below 0.5 the slot joins the slot before it
    by Sequence (Def. 1), otherwise by Fallback (Def. 2);
- the tunable port values of the leaves each slot may contain (ranges,
  speeds, tolerances) within their library bounds, per slot, and those of
  the guard condition.

If every slot is left out, the slot with the highest priority key keeps its
best candidate: a tree needs at least one subtree.

`QuantumSwarm` is the optimiser (maximising), with N_p particles:

    mbest   = (1/N_p) Σ pbest_i                                 (Eq. 8)
    P_i     = r·pbest_i + (1 - r)·gbest,  r ~ U[0, 1] per coordinate    (Eq. 9)
    X_i'    = P_i ± α·|mbest - X_i|·ln(1/u),  u ~ U(0, 1], ± with p = 1/2 (Eq. 10)

The contraction-expansion coefficient α falls linearly from 1.0 at the
first update to 0.5 at the last. A coordinate that leaves its bounds is
drawn again with a shrinking step (Eq. 11),
X_i' = P_i ± β_t·α·|mbest - X_i|·ln(1/u) with β_t = 2^-t for t = 1, 2, ...,
which converges on P_i (inside the bounds, being a mix of feasible points);
after `max_repairs` draws it is clipped. So every position evaluated lies
in the feasible space.

The swarm is synchronous: each generation's positions are all drawn from
the swarm as the previous generation left it (`propose`), then scored as
one batch (`run(many=...)`, one call to the evaluator for the whole
generation) or one by one, and recorded in particle order (`tell`). The
paper does not say which; the synchronous form lets a generation be
evaluated as one population and gives the same run either way. The
objective may raise (the evaluation budget running out); the swarm keeps
its state up to the last completed evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bt_synth.search.assembly import FALLBACK, GUARD_SCOPE, SEQUENCE, Design, Slot
from bt_synth.search.grammar import Grammar, TunablePort
from bt_synth.tree import Node

ALPHA_START = 1.0
ALPHA_END = 0.5
FUSION_SPLIT = 0.5


def alpha_schedule(update: int, updates: int, start: float = ALPHA_START, end: float = ALPHA_END) -> float:
    """α for the `update`-th position update (0-based) of `updates`: linear from start to end."""
    if updates <= 1:
        return start
    return start - (start - end) * min(update, updates - 1) / (updates - 1)


def return_to_bounds(proposal: np.ndarray, attractor: np.ndarray, spread: np.ndarray, signs: np.ndarray,
                     lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator, *,
                     max_repairs: int = 8) -> np.ndarray:
    """Eq. 11: redraw out-of-bounds coordinates with step β_t = 2^-t, then clip.

    `spread` is α·|mbest - X| per coordinate, `signs` the ± of Eq. 10.
    """
    x = np.array(proposal, dtype=float)
    bad = (x < lower) | (x > upper)
    t = 1
    while bad.any() and t <= max_repairs:
        u = 1.0 - rng.random(int(bad.sum()))
        x[bad] = attractor[bad] + signs[bad] * (0.5 ** t) * spread[bad] * np.log(1.0 / u)
        bad = (x < lower) | (x > upper)
        t += 1
    return np.clip(x, lower, upper)


class QuantumSwarm:
    """QPSO over a box (see the module docstring); maximises the objective."""

    def __init__(self, lower: ArrayLike, upper: ArrayLike, rng: np.random.Generator, *,
                 particles: int = 8, alpha_start: float = ALPHA_START, alpha_end: float = ALPHA_END,
                 max_repairs: int = 8) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        if self.lower.shape != self.upper.shape or (self.lower > self.upper).any():
            raise ValueError("bounds must have equal shapes with lower <= upper")
        if particles < 1:
            raise ValueError("a swarm needs at least one particle")
        self.rng = rng
        self.particles = int(particles)
        self.alpha_start = alpha_start
        self.alpha_end = alpha_end
        self.max_repairs = max_repairs
        self.positions: np.ndarray | None = None
        self.pbest: np.ndarray | None = None
        self.pbest_f: np.ndarray | None = None
        self.gbest: np.ndarray | None = None
        self.gbest_f = -math.inf
        self.evaluations = 0
        self.alphas: list[float] = []

    @property
    def dimension(self) -> int:
        return int(self.lower.size)

    def _tell(self, i: int, x: np.ndarray, f: float) -> None:
        positions, pbest, pbest_f = self.positions, self.pbest, self.pbest_f
        assert positions is not None and pbest is not None and pbest_f is not None, "start() comes first"
        positions[i] = x
        self.evaluations += 1
        if not self._has_best[i] or f > pbest_f[i]:
            pbest[i], pbest_f[i] = x, f
            self._has_best[i] = True
        if self.gbest is None or f > self.gbest_f:
            self.gbest, self.gbest_f = x.copy(), f

    def start(self, initial: Sequence[ArrayLike] = ()) -> np.ndarray:
        """The initial swarm: `initial` first (clipped to the bounds), the rest uniformly at random."""
        n, d = self.particles, self.dimension
        start = self.lower + self.rng.random((n, d)) * (self.upper - self.lower)
        for i, x in enumerate(list(initial)[:n]):
            start[i] = np.clip(np.asarray(x, dtype=float), self.lower, self.upper)
        self.positions = start.copy()
        self.pbest = np.full((n, d), np.nan)
        self.pbest_f = np.full(n, -math.inf)
        self._has_best = np.zeros(n, dtype=bool)
        return start

    def propose(self, update: int, updates: int) -> np.ndarray:
        """The next position of every particle (Eq. 8-11), from the swarm as the last generation left it."""
        n, d = self.particles, self.dimension
        alpha = alpha_schedule(update, updates, self.alpha_start, self.alpha_end)
        self.alphas.append(alpha)
        positions, pbest, gbest = self.positions, self.pbest, self.gbest
        assert positions is not None and pbest is not None and gbest is not None, \
            "a generation has been told before the swarm moves"
        mbest = pbest.mean(axis=0)                                                     # Eq. 8
        out = np.empty((n, d))
        for i in range(n):
            r = self.rng.random(d)
            attractor = r * pbest[i] + (1.0 - r) * gbest                                # Eq. 9
            u = 1.0 - self.rng.random(d)
            signs = np.where(self.rng.random(d) < 0.5, -1.0, 1.0)
            spread = alpha * np.abs(mbest - positions[i])
            proposal = attractor + signs * spread * np.log(1.0 / u)                     # Eq. 10
            out[i] = return_to_bounds(proposal, attractor, spread, signs, self.lower, self.upper,
                                      self.rng, max_repairs=self.max_repairs)          # Eq. 11
        return out

    def tell(self, positions: np.ndarray, values: Sequence[float | None]) -> bool:
        """Record one generation's values in particle order; False if one is missing (None: not evaluated)."""
        for i, (x, f) in enumerate(zip(positions, values)):
            if f is None:
                return False
            self._tell(i, np.asarray(x, dtype=float), float(f))
        return len(values) >= len(positions)

    def run(self, objective: Callable[[np.ndarray], float] | None, updates: int,
            initial: Sequence[ArrayLike] = (), *,
            many: Callable[[list[np.ndarray]], Sequence[float | None]] | None = None) -> tuple[np.ndarray, float]:
        """Evaluate the initial swarm, then `updates` generations of Eq. 8-11; return gbest and its value.

        `objective(x)` scores one position; or `many(positions)` scores a
        whole generation at once, None for a position it could not score
        (the run then ends with what it has). Both give the same run.
        """
        if objective is None and many is None:
            raise ValueError("run needs `objective` or `many`")
        positions = self.start(initial)
        for k in range(updates + 1):
            if k > 0:
                positions = self.propose(k - 1, updates)
            if many is not None:
                if not self.tell(positions, list(many(list(positions)))):
                    break
            else:
                assert objective is not None                  # checked above
                for i, x in enumerate(positions):
                    self._tell(i, x, float(objective(x)))
        if self.gbest is None:
            raise RuntimeError("no position of the swarm could be scored")
        return self.gbest.copy(), self.gbest_f


@dataclass(frozen=True)
class SlotCoordinates:
    subtask: str
    candidates: tuple[Node, ...]
    index: int                     # coordinate of the candidate index
    priority: int
    fusion: int
    ports: tuple[tuple[int, TunablePort], ...]


class FusionSpace:
    """The meaning of a particle's coordinates (see the module docstring)."""

    def __init__(self, grammar: Grammar, candidates: Mapping[str, Sequence[Node]], *,
                 allow_omit: bool = True, tune_ports: bool = True):
        self.grammar = grammar
        self.allow_omit = allow_omit
        lower: list[float] = []
        upper: list[float] = []

        def coordinate(lo: float, hi: float) -> int:
            lower.append(lo)
            upper.append(hi)
            return len(lower) - 1

        present = [s for s in grammar.subtasks if candidates.get(s)]
        if not present:
            raise ValueError("fusion needs at least one candidate subtree")
        structure = []
        for subtask in present:                          # first the structural keys of every slot...
            options = tuple(candidates[subtask])
            count = len(options) + (1 if allow_omit else 0)
            structure.append((subtask, options, coordinate(0.0, float(count)), coordinate(0.0, 1.0),
                              coordinate(0.0, 1.0)))
        slots = []
        for subtask, options, index, priority, fusion in structure:       # ...then the port values
            ports: tuple[tuple[int, TunablePort], ...] = ()
            if tune_ports:
                ports = tuple((coordinate(p.minimum, p.maximum), p) for p in grammar.tunable_ports(subtask))
            slots.append(SlotCoordinates(subtask, options, index, priority, fusion, ports))
        self.slots: tuple[SlotCoordinates, ...] = tuple(slots)
        self.guard_ports: tuple[tuple[int, TunablePort], ...] = ()
        if tune_ports:
            self.guard_ports = tuple((coordinate(p.minimum, p.maximum), p) for p in grammar.guard_ports())
        self.lower = np.array(lower)
        self.upper = np.array(upper)

    @property
    def dimension(self) -> int:
        return int(self.lower.size)

    def decode(self, x: ArrayLike) -> Design:
        x = np.asarray(x, dtype=float)
        chosen: list[tuple[SlotCoordinates, Node, float, str]] = []
        for slot in self.slots:
            count = len(slot.candidates) + (1 if self.allow_omit else 0)
            pick = min(int(math.floor(x[slot.index])), count - 1)
            if pick < len(slot.candidates):
                fusion = SEQUENCE if x[slot.fusion] < FUSION_SPLIT else FALLBACK
                chosen.append((slot, slot.candidates[pick], float(x[slot.priority]), fusion))
        if not chosen:                                   # every subtask left out: keep one
            slot = max(self.slots, key=lambda s: x[s.priority])
            fusion = SEQUENCE if x[slot.fusion] < FUSION_SPLIT else FALLBACK
            chosen.append((slot, slot.candidates[0], float(x[slot.priority]), fusion))
        ports = []
        for slot, subtree, _, _ in chosen:
            present = {n.id for n in subtree.walk()}
            for coord, port in slot.ports:
                if port.leaf in present:
                    ports.append((slot.subtask, port.leaf, port.port, port.text(x[coord])))
        for coord, port in self.guard_ports:
            ports.append((GUARD_SCOPE, port.leaf, port.port, port.text(x[coord])))
        return Design(slots=tuple(Slot(s.subtask, subtree, p, fusion) for s, subtree, p, fusion in chosen),
                      ports=tuple(ports))

    def encode(self, design: Design,
               fill: Callable[[str, TunablePort], str | None] | None = None) -> np.ndarray:
        """A position that decodes to `design` (ValueError if a subtree is not a candidate).

        A port coordinate the design sets no value for is the port's
        default, or `fill(scope, port)` when that gives a value (MCTS-QPSO
        passes `SearchSession.inherited_text`: a candidate subtree the
        incumbent does not hold starts from the incumbent's tuned values).
        """
        x = (self.lower + self.upper) / 2.0
        order = design.ordered()
        rank = {slot.subtask: k for k, slot in enumerate(order)}
        present = {slot.subtask for slot in design.slots}
        for name in present:
            if name not in {s.subtask for s in self.slots}:
                raise ValueError(f"subtask {name} has no candidates in this fusion space")
        for slot in self.slots:
            held = design.slot(slot.subtask)
            if held is None:
                if not self.allow_omit:
                    raise ValueError(f"subtask {slot.subtask} cannot be left out in this fusion space")
                x[slot.index] = len(slot.candidates) + 0.5
                x[slot.priority] = 0.0
                continue
            keys = [c.canonical() for c in slot.candidates]
            if held.subtree.canonical() not in keys:
                raise ValueError(f"the {slot.subtask} subtree is not one of its candidates")
            x[slot.index] = keys.index(held.subtree.canonical()) + 0.5
            x[slot.priority] = 1.0 - (rank[slot.subtask] + 0.5) / len(order)
            x[slot.fusion] = 0.25 if held.fusion == SEQUENCE else 0.75
            values = design.port_values(slot.subtask)
            for coord, port in slot.ports:
                text = values.get(port.leaf, {}).get(port.port)
                if text is None and fill is not None:
                    text = fill(slot.subtask, port)
                x[coord] = float(text) if text is not None else port.default
        guard = design.port_values(GUARD_SCOPE)
        for coord, port in self.guard_ports:
            text = guard.get(port.leaf, {}).get(port.port)
            x[coord] = float(text) if text is not None else port.default
        return np.clip(x, self.lower, self.upper)

    def random_position(self, rng: np.random.Generator) -> np.ndarray:
        return self.lower + rng.random(self.dimension) * (self.upper - self.lower)
