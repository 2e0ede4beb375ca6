"""What MCTS-QPSO adds on top of the paper for search quality: plateau moves, the local climb, validation."""

from __future__ import annotations

import math

import pytest

from bt_synth import paths
from bt_synth.convergence_plot import TITLE_WIDTH, counted
from bt_synth.groot import read_tree_file
from bt_synth.library import load_library
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.assembly import Design, Slot, shape
from bt_synth.search.budget import Evaluation
from bt_synth.search.decision import parse_problem
from bt_synth.search.grammar import Grammar
from bt_synth.search.local import neighbourhood, subtree_edits
from bt_synth.search.session import SearchSession
from bt_synth.search.synthetic import SyntheticObjective
from bt_synth.tree import BehaviorTree

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
MANUAL = read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)


def evaluations_to_optimum(result, optimum):
    return next((p.evaluations for p in result.record if p.best_f >= optimum - 1e-12), None)


def test_mcts_qpso_finds_the_optimum_of_random_three_by_five_instances_within_the_budget():
    found = {}
    for seed in (20, 21, 22):                      # instances the benchmark (seeds 0-9) does not use
        problem = parse_problem(f"decision:{seed}:3x5")
        result = synthesize(problem.library, problem, algorithm="mcts-qpso", budget=2000, seed=seed,
                            target_income=problem.optimum_f)
        found[seed] = evaluations_to_optimum(result, problem.optimum_f)
    assert all(n is not None for n in found.values()), found


def test_plateau_moves_take_an_equally_good_design_once_and_never_go_back():
    problem = parse_problem("decision:3")
    session = SearchSession(problem.library, problem, budget=50, seed=0)
    session.sideways = True
    items = problem.optimal_tree().root.children
    default, rules = items[-1], items[:-1]
    alone = Design(slots=(Slot(default.name, default, 10.0),))
    dead = [Design(slots=alone.slots + (Slot(rule.name, rule, float(-k)),)) for k, rule in enumerate(rules)]
    f = session.evaluate_design(alone).f
    assert session.incumbent is alone
    assert session.evaluate_design(dead[0]).f == f          # a rule after an action that always acts: dead
    assert session.incumbent is dead[0]
    session.evaluate_design(alone)                            # seen before: no move back
    assert session.incumbent is dead[0]
    session.evaluate_design(dead[1])
    assert session.incumbent is dead[1] and session.incumbent_f == f
    session.sideways = False
    session.evaluate_design(dead[2])
    assert session.incumbent is dead[1]


def test_without_plateau_moves_a_tie_never_replaces_the_incumbent():
    problem = parse_problem("decision:1")
    session = SearchSession(problem.library, problem, budget=200, seed=0)
    assert session.sideways is False                  # baselines keep the strict rule
    subtask = list(problem.library.subtasks)[0]
    rng = session.stream("t")
    designs = [Design(slots=(Slot(subtask, session.grammar.decode(session.grammar.random_subtree(subtask, rng)),
                                  1.0),)) for _ in range(30)]
    evaluations = session.evaluate_designs(designs)
    best = max(e.f for e in evaluations)
    assert session.incumbent is designs[[e.f for e in evaluations].index(best)]


def test_subtree_edits_stay_in_the_grammar_and_differ_from_the_subtree():
    problem = parse_problem("decision:4:5x10")
    grammar = Grammar(problem.library)
    tree = problem.optimal_tree()
    for item in tree.root.children:
        edits = subtree_edits(grammar, item.name, item)
        keys = [e.canonical() for e in edits]
        assert item.canonical() not in keys and len(set(keys)) == len(keys)
        for edit in edits:
            grammar.encode(item.name, edit)                      # raises if outside the grammar
        if item.children:                                         # a rule: dropping a condition is an edit
            assert any(max(len(e.children) - 1, 0) == len(item.children) - 2 for e in edits)


def test_the_neighbourhood_of_a_design_holds_its_reorders_and_its_subtree_edits():
    problem = parse_problem("decision:2")
    grammar = Grammar(problem.library)
    slots = tuple(Slot(item.name, item, float(-k)) for k, item in enumerate(problem.optimal_tree().root.children))
    design = Design(slots=slots)
    order_only = neighbourhood(design, grammar, edits=False)
    everything = neighbourhood(design, grammar)
    n = len(slots)
    assert len(order_only) == n * (n - 1) + n + (n - 1)
    assert len(everything) > len(order_only)


class Validating:
    """A synthetic objective whose validation runs find the largest trees unsafe (luck on the search's runs)."""

    runs = 4

    def __init__(self):
        self.inner = SyntheticObjective.coop_search_like(LIBRARY, manual=MANUAL)
        self.validated: list[int] = []
        self.limit = None

    def evaluate(self, tree):
        return self.inner.evaluate(tree)

    def validation_cost(self, runs):
        return runs / self.runs

    def validate_many(self, trees, runs):
        self.validated.append(len(trees))
        sizes = [t.root.size() for t in trees]
        self.limit = sorted(sizes)[len(sizes) // 2]
        out = []
        for tree, size in zip(trees, sizes):
            e = self.inner.evaluate(tree)
            out.append(e if size <= self.limit else Evaluation(f=-math.inf, reward=0.0, safe=False))
        return out


def test_the_shortlist_is_validated_on_other_runs_charged_to_the_budget_and_an_unsafe_tree_is_not_chosen():
    objective = Validating()
    settings = SearchSettings(validation_runs=8, validation_top=4)
    result = synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=200, seed=3, settings=settings)
    info = result.stats["validation"]
    assert objective.validated == [4] and info["shortlist"] == 4
    assert info["charged"] == 8 and result.evaluations == 200 and result.budget == 200
    chosen = info["chosen"]
    assert info["validation_safe"][chosen] and result.tree.root.size() <= objective.limit
    assert result.evaluation.safe
    again = synthesize(LIBRARY, Validating(), algorithm="mcts-qpso", budget=200, seed=3, settings=settings)
    assert again.tree.canonical() == result.tree.canonical()


def test_a_shortlist_unsafe_on_every_validation_run_is_reported_not_hidden():
    class Hazard(Validating):
        def validate_many(self, trees, runs):
            self.validated.append(len(trees))
            return [Evaluation(f=-math.inf, reward=0.0, safe=False, components={"unsafe_runs": 3}) for _ in trees]

    result = synthesize(LIBRARY, Hazard(), algorithm="mcts-qpso", budget=200, seed=3,
                        settings=SearchSettings(validation_runs=8, validation_top=4))
    info = result.stats["validation"]
    assert info["chosen"] == 0 and info["validation_unsafe_runs"] == [3, 3, 3, 3]
    assert any("unsafe on the 8 validation runs" in note and "unsafe in 3" in note for note in result.notes)


def test_validation_incomes_missing_because_the_manual_tree_is_unsafe_there_are_explained():
    class ManualUnsafeThere(Validating):
        def validate_many(self, trees, runs):
            self.validated.append(len(trees))
            return [Evaluation(f=e.f, reward=e.reward, safe=e.safe, income=None) for e in
                    (self.inner.evaluate(t) for t in trees)]

        def validation_income_note(self, runs):
            return f"no normalised income on the {runs} validation runs: the manual tree has f = -inf there"

    result = synthesize(LIBRARY, ManualUnsafeThere(), algorithm="mcts-qpso", budget=200, seed=3,
                        settings=SearchSettings(validation_runs=8, validation_top=4))
    info = result.stats["validation"]
    assert info["validation_income"] == [None] * info["shortlist"]
    assert info["validation_income_note"].startswith("no normalised income on the 8 validation runs")
    plain = synthesize(LIBRARY, Validating(), algorithm="mcts-qpso", budget=200, seed=3,
                       settings=SearchSettings(validation_runs=8, validation_top=4))
    assert "validation_income_note" not in plain.stats["validation"]


def test_the_scenario_objective_says_why_its_validation_runs_have_no_income():
    from bt_synth.search.objective import ScenarioObjective

    class Manual:
        def __init__(self, f, unsafe_runs):
            self.f, self.unsafe_runs = f, unsafe_runs

    class Evaluator:
        """Duck-typed `FitnessEvaluator`: its validation twin finds the manual tree unsafe in 2 runs."""

        runs, seed = 4, 0

        def __init__(self, manual):
            self._manual = manual

        def manual(self):
            return self._manual

        def with_runs(self, runs, seed):
            return Evaluator(Manual(-math.inf, 2))

        def evaluate_many(self, trees, yardstick=False):
            return []

    objective = ScenarioObjective(Evaluator(Manual(1.8, 0)))   # type: ignore[arg-type]
    assert objective.income_note == "" and objective.validation_income_note(16) == ""
    objective.validate_many([], 16)
    assert objective.validation_income_note(16) == (
        "no normalised income on the 16 validation runs: the manual tree has f = -inf there, unsafe in 2 of them")


def test_no_validation_without_an_evaluator_that_can_or_with_a_small_budget():
    objective = Validating()
    small = synthesize(LIBRARY, objective, algorithm="random", budget=20, seed=0)
    assert objective.validated == [] and "validation" not in small.stats and small.evaluations == 20
    problem = parse_problem("decision:0")
    plain = synthesize(problem.library, problem, algorithm="mcts-qpso", budget=100, seed=0)
    assert "validation" not in plain.stats and plain.evaluations == 100


@pytest.mark.parametrize("count, noun, text", [(1, "seed", "1 seed"), (10, "seed", "10 seeds"), (0, "run", "0 runs")])
def test_counts_in_plot_labels_agree_with_their_number(count, noun, text):
    assert counted(count, noun) == text


def test_a_long_title_is_wrapped_rather_than_cut(tmp_path):
    import numpy as np

    from bt_synth import convergence_plot

    seen = []
    real = convergence_plot.textwrap.fill

    def spy(text, width):
        out = real(text, width)
        seen.append(out)
        return out

    convergence_plot.textwrap.fill = spy
    try:
        convergence_plot.plot_convergence(tmp_path / "c.png", {"a": [np.linspace(0, 1, 50)]},
                                          title="scenario coop_search_random: best income on the search's own "
                                                "evaluations, 1 seed, budget 200, 4 runs per evaluation")
    finally:
        convergence_plot.textwrap.fill = real
    assert (tmp_path / "c.png").stat().st_size > 0
    assert len(seen) == 1 and "\n" in seen[0] and all(len(line) <= TITLE_WIDTH for line in seen[0].splitlines())


def test_a_declining_subtree_of_a_subtask_in_the_context_is_also_tried_in_front():
    problem = parse_problem("decision:6")
    items = problem.optimal_tree().root.children
    context = Design(slots=tuple(Slot(item.name, item, float(-k)) for k, item in enumerate(items)))
    session = SearchSession(problem.library, problem, budget=10, seed=0)
    rule, default = items[-2], items[-1]
    tried = session.placements(rule.name, rule, context)
    assert [d.ordered()[0].subtask for d in tried] == [items[0].name, rule.name]
    assert [s.subtask for s in tried[0].ordered()] == [item.name for item in items]
    assert len(session.placements(default.name, default, context)) == 1      # always acts: its slot only
    assert len(session.placements(items[0].name, items[0], context)) == 1    # already first
    off = SearchSession(problem.library, problem, budget=10, seed=0,
                        settings=SearchSettings(front_placements=False))
    assert len(off.placements(rule.name, rule, context)) == 1


def test_the_local_climb_repairs_a_design_one_condition_from_the_optimum_within_its_limit():
    from bt_synth.search.local import climb

    problem = parse_problem("decision:7:4x8")
    grammar = Grammar(problem.library)
    items = list(problem.optimal_tree().root.children)
    broken = next(edit for edit in subtree_edits(grammar, items[0].name, items[0])
                  if len(edit.children) == len(items[0].children))          # its action changed
    slots = [Slot(item.name, item, float(-k)) for k, item in enumerate(items)]
    slots[0] = Slot(items[0].name, broken, 0.0)
    session = SearchSession(problem.library, problem, budget=2000, seed=0)
    session.sideways = True
    start = session.evaluate_design(Design(slots=tuple(slots))).f
    assert start < 1.0
    charged = climb(session, session.stream("local"), chunk=16, sideways_steps=4, limit=400)
    assert session.incumbent_f == 1.0 and charged <= 400 + 15
    capped = SearchSession(problem.library, problem, budget=2000, seed=0)
    capped.evaluate_design(Design(slots=tuple(slots)))
    assert climb(capped, capped.stream("local"), chunk=16, sideways_steps=4, limit=5) <= 16


def _search_speed(tree) -> float:
    """The speed of the tree's `Search` (0 without one)."""
    node = next((n for n in tree.root.walk() if n.id == "Search"), None)
    return 0.0 if node is None else float(dict(node.ports)["speed"])


def test_port_steps_move_each_tunable_port_of_the_design_within_its_bounds_and_nothing_else():
    from bt_synth.search.local import port_steps

    grammar = Grammar(LIBRARY)
    search = grammar.decode(grammar.play("TS", [m for m in _search_moves(grammar)]))
    design = Design(slots=(Slot("TS", search, 1.0),), ports=(("TS", "Search", "speed", "2.5"),))
    steps = port_steps(design, grammar)
    moved = {(scope, leaf, port, step > 0) for _, (scope, leaf, port, step) in steps}
    assert ("TS", "Search", "speed", True) not in moved                   # at its upper bound
    assert ("TS", "Search", "speed", False) in moved
    held = {n.id for n in search.walk()}
    assert {leaf for _, leaf, _, _ in moved} <= held | {leaf.id for leaf, _ in grammar.guard}
    assert all(d.slots == design.slots for d, _ in steps)                 # the structure is kept
    for d, (scope, leaf, port, _) in steps:
        spec = next(p for p in grammar.ports_of(leaf) if p.port == port)
        value = float(d.port_values(scope)[leaf][port])
        assert spec.minimum <= value <= spec.maximum


def _search_moves(grammar):
    """Moves of a TS subtree holding one branch: `Search` alone."""
    from bt_synth.search.grammar import ACTION_MOVE, END, GROUP, Move

    pools = grammar.pools("TS")
    pool = next(k for k, p in enumerate(pools) if any(a.id == "Search" for a in p.actions))
    action = next(k for k, a in enumerate(pools[pool].actions) if a.id == "Search")
    return [Move(GROUP, pool), Move(ACTION_MOVE, action), Move(END)]


def test_the_local_climb_tunes_a_port_to_its_best_value_trying_the_step_that_paid_first():
    from bt_synth.search.local import climb, neighbourhood

    class SpeedObjective:                    # f peaks at a search speed of 2.5 m/s, the port's upper bound
        def evaluate(self, tree):
            return Evaluation(f=-abs(_search_speed(tree) - 2.5), reward=0.5, safe=True)

    grammar = Grammar(LIBRARY)
    search = grammar.decode(grammar.play("TS", _search_moves(grammar)))
    design = Design(slots=(Slot("TS", search, 1.0),), ports=(("TS", "Search", "speed", "0.5"),))
    session = SearchSession(LIBRARY, SpeedObjective(), budget=400, seed=0)
    session.evaluate_design(design)
    scan = len(neighbourhood(design, grammar, ports=True))
    charged = climb(session, session.stream("local"), chunk=4, sideways_steps=0, ports=True, limit=300)
    assert session.incumbent_f == 0.0
    print(scan, charged)
    assert charged <= scan + 12 * 4         # one scan, then each further step in the first chunk of its scan
    off = SearchSession(LIBRARY, SpeedObjective(), budget=400, seed=0)
    off.evaluate_design(design)
    climb(off, off.stream("local"), chunk=4, sideways_steps=0, ports=False, limit=300)
    assert off.incumbent_f == -2.0                                      # without port steps the speed stays


def test_port_steps_leave_the_run_on_a_decision_problem_unchanged():
    problem = parse_problem("decision:5:4x8")              # a library without tunable ports
    runs = [synthesize(problem.library, problem, algorithm="mcts-qpso", budget=300, seed=1,
                       settings=SearchSettings(local_ports=on)) for on in (True, False)]
    assert runs[0].tree.canonical() == runs[1].tree.canonical()
    assert [p.f for p in runs[0].record] == [p.f for p in runs[1].record]


def test_the_validation_shortlist_holds_one_tree_per_behaviour_not_one_per_shape():
    session = SearchSession(LIBRARY, Validating(), budget=200, seed=0)
    one, other = MANUAL, read_tree_file(paths.TREES_DIR / "coop_search_manual.xml", LIBRARY.catalogue)
    did = {"M_r": 0.7, "metrics": {"coverage": 0.8, "clearance": 12.0}}
    # two shapes that did the same on every run are one entry; one shape tuned two ways is two
    assert session.leader_key(one, Evaluation(1.7, 0.5, True, components=did)) == \
        session.leader_key(BehaviorTree.single(one.root.children[0]), Evaluation(1.6, 0.5, True, components=did))
    faster = {"M_r": 0.7, "metrics": {"coverage": 0.81, "clearance": 12.0}}
    assert session.leader_key(one, Evaluation(1.7, 0.5, True, components=did)) != \
        session.leader_key(other, Evaluation(1.7, 0.5, True, components=faster))
    # without the components that say what a tree did, or with the setting off: by shape
    assert session.leader_key(one, Evaluation(1.7, 0.5, True)) == shape(one.root)
    by_shape = SearchSession(LIBRARY, Validating(), budget=200, seed=0,
                             settings=SearchSettings(distinct_behaviour=False))
    assert by_shape.leader_key(one, Evaluation(1.7, 0.5, True, components=did)) == shape(one.root)


def test_behaviour_keyed_shortlist_leaves_a_run_without_run_metrics_unchanged():
    # the synthetic objective reports no run metrics, so the shortlist is keyed by shape either way
    runs = [synthesize(LIBRARY, Validating(), algorithm="mcts-qpso", budget=200, seed=5,
                       settings=SearchSettings(validation_runs=8, distinct_behaviour=flag)) for flag in (True, False)]
    assert runs[0].tree.canonical() == runs[1].tree.canonical()
    assert [(p.evaluations, p.best_f, p.f) for p in runs[0].record] == \
        [(p.evaluations, p.best_f, p.f) for p in runs[1].record]
    assert runs[0].stats["validation"] == runs[1].stats["validation"]


def test_the_validated_trees_each_did_something_different_on_the_search_runs():
    class Behaving(Validating):
        """Trees whose f rounds to the same tenth "did the same" (M_r reports only that tenth)."""

        def evaluate(self, tree):
            e = self.inner.evaluate(tree)
            return Evaluation(e.f, e.reward, e.safe, e.income, components={"M_r": round(e.f, 1), "metrics": {}})

    objective = Behaving()
    seen = []
    objective.validate_many = lambda trees, runs: seen.extend(trees) or [objective.inner.evaluate(t) for t in trees]
    synthesize(LIBRARY, objective, algorithm="mcts-qpso", budget=200, seed=3,
               settings=SearchSettings(validation_runs=8, validation_top=4))
    tenths = [objective.evaluate(t).components["M_r"] for t in seen]
    assert len(tenths) == 4 and len(set(tenths)) == 4


class TiedBehaviours:
    """Every tree ties (f 0.5); what it did is what a decision problem's tick answered right on each case."""

    def __init__(self, problem):
        self.problem = problem

    def evaluate(self, tree):
        cases = self.problem.evaluate(tree).cases
        return Evaluation(f=0.5, reward=0.5, safe=True, components={"M_r": 0.5, "metrics": {"right": cases}})


def test_a_tie_that_did_what_the_incumbent_did_is_no_plateau_move_and_a_tie_that_did_otherwise_is():
    problem = parse_problem("decision:3")
    session = SearchSession(problem.library, TiedBehaviours(problem), budget=50, seed=0)
    session.sideways = True
    items = problem.optimal_tree().root.children
    default, rules = items[-1], items[:-1]
    alone = Design(slots=(Slot(default.name, default, 10.0),))
    dead = Design(slots=alone.slots + (Slot(rules[0].name, rules[0], -1.0),))   # after an action that always acts
    ruled = Design(slots=(Slot(rules[0].name, rules[0], 20.0),) + alone.slots)
    session.evaluate_design(alone)
    assert session.incumbent is alone
    session.evaluate_design(dead)                     # the same answers on every case: the incumbent's twin
    assert session.incumbent is alone
    session.evaluate_design(ruled)                    # a tie that answers otherwise: a plateau move
    assert session.incumbent is ruled
