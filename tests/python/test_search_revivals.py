"""Revivals: the local climb tries first to let a branch run whose action never ran (`local.revivals`)."""

from __future__ import annotations

from bt_synth import paths
from bt_synth.library import load_library
from bt_synth.nodes import ACTION, CONDITION, FALLBACK, SEQUENCE
from bt_synth.search import SearchSettings, synthesize
from bt_synth.search.assembly import Design, Slot
from bt_synth.search.budget import Evaluation
from bt_synth.search.decision import parse_problem
from bt_synth.search.grammar import ACTION_MOVE, CONDITION_MOVE, END, GROUP, STOP, Grammar, Move
from bt_synth.search.local import _revived_better, climb, revivals, revived_subtrees
from bt_synth.search.mcts import Candidate
from bt_synth.search.session import SearchSession

LIBRARY = load_library(paths.DEFAULT_LIBRARY)
TRUE = frozenset({"InSafeDomain"})          # the one condition that holds; every other one fails


class FirstActionObjective:
    """Ticks a tree once on a fixed world (only `TRUE` holds): the first action reached runs, and only it.

    f is 2 when that action is `Search`, else 1; `acted` names it, as the
    scenario fitness names the actions its rollouts ran.
    """

    def __init__(self, report: bool = True):
        self.report = report
        self.trees: list[str] = []                 # canonical text of every tree evaluated, in order

    def evaluate(self, tree) -> Evaluation:
        self.trees.append(tree.canonical())
        ran: list[str] = []
        self._tick(tree.root, ran)
        f = 2.0 if ran == ["Search"] else 1.0
        return Evaluation(f=f, reward=f / 2.0, safe=True, acted=frozenset(ran) if self.report else None)

    def _tick(self, node, ran: list[str]) -> str:
        if node.id == "Inverter":
            inner = self._tick(node.children[0], ran)
            return {"success": "failure", "failure": "success"}.get(inner, inner)
        spec = LIBRARY.catalogue.get(node.id)
        if spec.category == CONDITION:
            return "success" if node.id in TRUE else "failure"
        if spec.category == ACTION:
            ran.append(node.id)
            return "running"
        if spec.family in (SEQUENCE, FALLBACK):
            passes_on = "success" if spec.family == SEQUENCE else "failure"   # the status that ticks the next child
            for child in node.children:
                status = self._tick(child, ran)
                if status != passes_on:
                    return status
            return passes_on
        return self._tick(node.children[0], ran)


def _branch(grammar: Grammar, pool_id: str, action: str, conditions: tuple[tuple[str, bool], ...] = (),
            subtask: str = "TS") -> list[Move]:
    pools = grammar.pools(subtask)
    p = next(k for k, pool in enumerate(pools) if pool.id == pool_id)
    moves = [Move(GROUP, p), Move(ACTION_MOVE, next(k for k, a in enumerate(pools[p].actions) if a.id == action))]
    for condition, negated in conditions:
        moves.append(Move(CONDITION_MOVE, next(k for k, c in enumerate(pools[p].conditions) if c.id == condition),
                          negated))
    return moves + [Move(END)]


def _shadowed_search(grammar: Grammar):
    """TS: `Inverter(ObstacleAhead) -> Hold` (always acts here), then `Inverter(AreaCovered) -> Search`."""
    moves = _branch(grammar, "return_home", "Hold", (("ObstacleAhead", True),)) + \
        _branch(grammar, "search_area", "Search", (("AreaCovered", True),)) + [Move(STOP)]
    return grammar.decode(grammar.play("TS", moves))


def _actions(grammar: Grammar, subtree) -> list[str]:
    state = grammar.play("TS", grammar.encode("TS", subtree))
    return [grammar.pools("TS")[b.pool].actions[b.action].id for b in state.branches]


def test_a_shadowed_branch_is_moved_first_or_freed_of_the_branches_that_acted_before_it():
    grammar = Grammar(LIBRARY)
    subtree = _shadowed_search(grammar)
    revived = revived_subtrees(grammar, "TS", subtree, frozenset({"Hold"}))
    assert [_actions(grammar, t) for t in revived] == [["Search", "Hold"], ["Search"]]
    assert revived_subtrees(grammar, "TS", subtree, frozenset({"Hold", "Search"})) == []
    assert revived_subtrees(grammar, "TS", subtree, frozenset()) == []     # nothing ran before it: gated, not shadowed


def test_revivals_try_a_shadowed_branch_in_place_then_before_each_slot_that_acted_then_revived_candidates():
    grammar = Grammar(LIBRARY)
    subtree = _shadowed_search(grammar)
    avoid = grammar.decode(grammar.play("ME", _branch(grammar, "evade_obstacle", "AvoidObstacle", subtask="ME")))
    design = Design(slots=(Slot("ME", avoid, 2.0), Slot("TS", subtree, 1.0)))
    acted = frozenset({"AvoidObstacle", "Hold"})
    found = revivals(design, grammar, acted)
    placed = [([s.subtask for s in d.ordered()], _actions(grammar, d.slot("TS").subtree)) for d in found]
    assert placed == [(["ME", "TS"], ["Search", "Hold"]), (["ME", "TS"], ["Search"]),
                      (["TS", "ME"], ["Search", "Hold"]), (["TS", "ME"], ["Search"]),
                      (["TS", "ME"], ["Hold", "Search"])]
    quiet = revivals(design, grammar, frozenset({"Hold"}))      # ME never acted: nothing to move TS before
    assert [[s.subtask for s in d.ordered()] for d in quiet] == [["ME", "TS"], ["ME", "TS"]]
    alone = Design(slots=(Slot("ME", avoid, 1.0),))
    joined = revivals(alone, grammar, frozenset({"AvoidObstacle"}), {"TS": [subtree]})
    assert [[s.subtask for s in d.ordered()] for d in joined] == [["TS", "ME"], ["ME", "TS"]]


def test_when_the_climb_ends_a_revival_lets_a_shadowed_search_run():
    grammar = Grammar(LIBRARY)
    design = Design(slots=(Slot("TS", _shadowed_search(grammar), 1.0),))
    session = SearchSession(LIBRARY, FirstActionObjective(), budget=200, seed=0)
    assert session.evaluate_design(design).acted == frozenset({"Hold"})
    charged = climb(session, session.stream("local"), chunk=4, sideways_steps=0, revive=True, limit=1)
    assert session.incumbent_f == 2.0 and charged <= 4 + 4      # one chunk of the scan, then the revivals


def test_revivals_come_after_the_climb_leave_it_as_it_was_and_make_no_plateau_move_onto_a_tie():
    grammar = Grammar(LIBRARY)
    moves = _branch(grammar, "return_home", "Hold", (("ObstacleAhead", True),)) + \
        _branch(grammar, "search_area", "Search", (("AreaCovered", False),)) + \
        _branch(grammar, "return_home", "ReturnHome", (("EnergyLow", True),)) + [Move(STOP)]
    design = Design(slots=(Slot("TS", grammar.decode(grammar.play("TS", moves)), 1.0),))  # Hold shadows both
    runs = []
    for revive in (True, False):
        objective = FirstActionObjective()
        session = SearchSession(LIBRARY, objective, budget=400, seed=0)
        session.sideways = True
        session.evaluate_design(design)
        charged = climb(session, session.stream("local"), chunk=8, sideways_steps=2, revive=revive, limit=64)
        runs.append((session, objective.trees, charged))
    (with_revivals, revived_trees, more), (without, plain_trees, plain) = runs
    assert revived_trees[:len(plain_trees)] == plain_trees and more > plain      # the same climb, then revivals
    assert with_revivals.incumbent_f >= without.incumbent_f  # and the revivals only ever add
    session = SearchSession(LIBRARY, FirstActionObjective(), budget=400, seed=0)
    session.sideways = True
    start = session.evaluate_design(design)
    lead = revivals(design, grammar, start.acted)
    assert lead and not _revived_better(session, lead, start.f, None)    # every revival ties (ReturnHome runs) ...
    assert session.incumbent == design and session.sideways               # ... and none became the incumbent


def test_without_a_report_of_the_actions_run_revivals_leave_the_climb_unchanged():
    grammar = Grammar(LIBRARY)
    design = Design(slots=(Slot("TS", _shadowed_search(grammar), 1.0),))
    records = []
    for revive in (True, False):
        session = SearchSession(LIBRARY, FirstActionObjective(report=False), budget=200, seed=0)
        session.evaluate_design(design)
        climb(session, session.stream("local"), chunk=4, sideways_steps=2, revive=revive, limit=40)
        records.append([p.f for p in session.budget.record])
    assert records[0] == records[1]


def test_a_candidate_remembers_every_action_its_evaluations_ran():
    candidate = Candidate("TS", _shadowed_search(Grammar(LIBRARY)), (), order=0)
    candidate.add(Evaluation(f=1.0, reward=0.5, safe=True))
    assert candidate.acted is None
    candidate.add(Evaluation(f=1.0, reward=0.5, safe=True, acted=frozenset({"Hold"})))
    candidate.add(Evaluation(f=2.0, reward=1.0, safe=True, acted=frozenset({"Search"})))
    assert candidate.acted == frozenset({"Hold", "Search"})


def test_revivals_leave_the_run_on_a_decision_problem_unchanged():
    problem = parse_problem("decision:5:4x8")              # its evaluator does not say which actions ran
    runs = [synthesize(problem.library, problem, algorithm="mcts-qpso", budget=300, seed=1,
                       settings=SearchSettings(local_revivals=on)) for on in (True, False)]
    assert runs[0].tree.canonical() == runs[1].tree.canonical()
    assert [p.f for p in runs[0].record] == [p.f for p in runs[1].record]
