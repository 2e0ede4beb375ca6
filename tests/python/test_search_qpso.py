"""QPSO (paper Eq. 8-11): the α schedule, Eq. 11 repair, bounds, and the fusion space's decoding."""

from __future__ import annotations

import numpy as np
import pytest

from bt_synth import paths
from bt_synth.library import load_library
from bt_synth.search.assembly import FALLBACK, GUARD_SCOPE, SEQUENCE, Assembler, Design, Slot
from bt_synth.search.grammar import Grammar
from bt_synth.search.qpso import FusionSpace, QuantumSwarm, alpha_schedule, return_to_bounds

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
GRAMMAR = Grammar(LIBRARY)


def candidates(count: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    out = {}
    for subtask in GRAMMAR.subtasks:
        seen = {}
        while len(seen) < count:
            node = GRAMMAR.decode(GRAMMAR.random_subtree(subtask, rng))
            seen.setdefault(node.canonical(), node)
        out[subtask] = list(seen.values())
    return out


# --------------------------------------------------------------------------- the swarm


def test_alpha_falls_linearly_from_one_at_the_first_update_to_one_half_at_the_last():
    values = [alpha_schedule(k, 5) for k in range(5)]
    assert values == pytest.approx([1.0, 0.875, 0.75, 0.625, 0.5])
    assert alpha_schedule(0, 1) == 1.0


def test_the_swarm_uses_the_schedule_once_per_update():
    swarm = QuantumSwarm([0.0], [1.0], np.random.default_rng(0), particles=3)
    swarm.run(lambda x: -float(x[0]), 4)
    assert swarm.alphas == pytest.approx([1.0, 5 / 6, 4 / 6, 0.5])
    assert swarm.evaluations == 3 * (1 + 4)


def test_eq11_repair_leaves_feasible_coordinates_alone_and_returns_the_others_inside_the_bounds():
    rng = np.random.default_rng(1)
    lower, upper = np.zeros(4), np.ones(4)
    proposal = np.array([0.3, 1.7, -2.0, 0.9])
    attractor = np.array([0.3, 0.8, 0.1, 0.9])
    spread = np.array([0.2, 2.0, 3.0, 0.1])
    signs = np.array([1.0, 1.0, -1.0, 1.0])
    x = return_to_bounds(proposal, attractor, spread, signs, lower, upper, rng)
    assert x[0] == 0.3 and x[3] == 0.9
    assert ((x >= lower) & (x <= upper)).all()
    assert x[1] >= attractor[1] and x[2] <= attractor[2]           # redrawn on the same side of P (the ±)


def test_eq11_repair_without_redraws_clips_to_the_bounds():
    x = return_to_bounds(np.array([1.5, -0.5]), np.array([0.5, 0.5]), np.ones(2), np.array([1.0, -1.0]),
                         np.zeros(2), np.ones(2), np.random.default_rng(0), max_repairs=0)
    assert list(x) == [1.0, 0.0]


def test_every_position_the_swarm_evaluates_lies_within_the_bounds():
    lower, upper = np.array([0.0, -5.0, 10.0]), np.array([1.0, 5.0, 10.5])
    seen = []
    swarm = QuantumSwarm(lower, upper, np.random.default_rng(2), particles=6)
    swarm.run(lambda x: seen.append(x.copy()) or -float(np.sum(x ** 2)), 20,
              initial=[np.array([9.0, 9.0, 9.0])])                  # an infeasible seed is clipped
    assert len(seen) == 6 * 21
    assert all(((x >= lower) & (x <= upper)).all() for x in seen)


def test_the_swarm_converges_on_the_maximum_of_a_smooth_function():
    target = np.array([0.2, -1.0, 3.0])
    swarm = QuantumSwarm(np.full(3, -5.0), np.full(3, 5.0), np.random.default_rng(3), particles=10)
    best, value = swarm.run(lambda x: -float(np.sum((x - target) ** 2)), 60)
    assert value > -1e-3 and np.allclose(best, target, atol=0.05)


def test_gbest_and_pbest_survive_an_objective_that_stops_the_run():
    calls = []

    def objective(x):
        if len(calls) == 7:
            raise RuntimeError("budget")
        calls.append(float(x[0]))
        return float(x[0])

    swarm = QuantumSwarm([0.0], [1.0], np.random.default_rng(4), particles=4)
    with pytest.raises(RuntimeError):
        swarm.run(objective, 10)
    assert swarm.evaluations == 7 and swarm.gbest_f == max(calls)


# --------------------------------------------------------------------------- the fusion space


def test_the_candidate_index_is_decoded_by_floor_and_its_last_interval_leaves_the_subtask_out():
    pool = candidates(3)
    space = FusionSpace(GRAMMAR, pool)
    ts = next(s for s in space.slots if s.subtask == "TS")
    assert (space.lower[ts.index], space.upper[ts.index]) == (0.0, 4.0)
    x = space.encode(Design(slots=tuple(Slot(s, pool[s][0], 1.0) for s in GRAMMAR.subtasks)))
    for value, expected in ((0.0, 0), (0.99, 0), (1.0, 1), (2.5, 2)):
        x[ts.index] = value
        assert space.decode(x).slot("TS").subtree == pool["TS"][expected]
    for value in (3.0, 3.7, 4.0):
        x[ts.index] = value
        assert space.decode(x).slot("TS") is None


def test_a_position_that_leaves_every_subtask_out_keeps_the_highest_priority_slot():
    pool = candidates(2)
    space = FusionSpace(GRAMMAR, pool)
    x = space.random_position(np.random.default_rng(0))
    for k, slot in enumerate(space.slots):
        x[slot.index] = space.upper[slot.index]
        x[slot.priority] = 0.1 * k
    design = space.decode(x)
    assert [s.subtask for s in design.slots] == [space.slots[-1].subtask]
    assert design.slots[0].subtree == pool[space.slots[-1].subtask][0]


def test_the_fusion_key_below_one_half_is_sequence_and_the_priority_key_orders_the_slots():
    pool = candidates(1)
    space = FusionSpace(GRAMMAR, pool, allow_omit=False)
    x = space.random_position(np.random.default_rng(5))
    keys = {"TS": (0.9, 0.7), "TE": (0.8, 0.2), "ME": (0.1, 0.9), "PT": (0.5, 0.49)}
    for slot in space.slots:
        x[slot.priority], x[slot.fusion] = keys[slot.subtask]
    design = space.decode(x)
    assert [s.subtask for s in design.ordered()] == ["TS", "TE", "PT", "ME"]
    assert {s.subtask: s.fusion for s in design.slots} == {"TS": FALLBACK, "TE": SEQUENCE, "ME": FALLBACK,
                                                           "PT": SEQUENCE}


def test_decoded_port_values_lie_within_their_bounds_and_exist_only_for_leaves_in_the_tree():
    space = FusionSpace(GRAMMAR, candidates(3, seed=1))
    rng = np.random.default_rng(6)
    for _ in range(100):
        design = space.decode(space.random_position(rng))
        for scope, leaf, port, text in design.ports:
            spec = LIBRARY.catalogue.get(leaf).port_spec(port)
            assert spec.minimum <= float(text) <= spec.maximum
            if scope != GUARD_SCOPE:
                assert leaf in {n.id for n in design.slot(scope).subtree.walk()}


def test_encoding_a_design_and_decoding_it_again_gives_the_same_tree():
    pool = candidates(3, seed=2)
    space = FusionSpace(GRAMMAR, pool)
    assembler = Assembler(GRAMMAR)
    rng = np.random.default_rng(7)
    for _ in range(50):
        design = space.decode(space.random_position(rng))
        again = space.decode(space.encode(design))
        assert assembler.tree(again) == assembler.tree(design)


def test_an_untuned_design_encodes_to_the_defaults_and_decodes_to_the_same_port_texts():
    pool = candidates(2, seed=3)
    space = FusionSpace(GRAMMAR, pool)
    assembler = Assembler(GRAMMAR)
    design = Design(slots=(Slot("TS", pool["TS"][1], 2.0), Slot("ME", pool["ME"][0], 1.0, SEQUENCE)))
    assert assembler.tree(space.decode(space.encode(design))) == assembler.tree(design)


def test_a_subtree_that_is_not_a_candidate_cannot_be_encoded():
    pool = candidates(2, seed=4)
    space = FusionSpace(GRAMMAR, {"TS": pool["TS"][:1]})
    with pytest.raises(ValueError, match="not one of its candidates"):
        space.encode(Design(slots=(Slot("TS", pool["TS"][1], 1.0),)))
    with pytest.raises(ValueError, match="no candidates"):
        space.encode(Design(slots=(Slot("ME", pool["ME"][0], 1.0),)))
