"""Decision problems with known optima: random decision lists the search must rediscover.

The scenario fitness has no known optimum, so it cannot tell whether a
search found the best tree or only a good one. A decision problem can: a
hidden decision list maps every truth assignment of C conditions to the one
right action, and a tree is scored by ticking it (the project's BT engine)
once on every one of the 2^C assignments.

The instance (`generate(seed, conditions, actions)`, or a spec string
`decision:SEED` / `decision:SEED:CxA`, default 3 x 5):

- conditions `c0 .. c{C-1}` (C in 3..6) and actions `a0 .. a{A-1}`
  (A in 4..12), names shuffled so that no index means anything;
- R = min(A - 2, C + 1) rules, each a conjunction of 1 to min(3, C - 1)
  literals (a condition or its negation) with its own action; a rule is
  kept only if it decides at least one assignment no earlier rule decides,
  and the rules leave at least one assignment to the default;
- one default action, right wherever no rule holds;
- the A - R - 1 remaining actions are distractors: never right.

Scoring (`evaluate`): the batch of 2^C agents is ticked once; condition
`c_i` succeeds for the agents whose assignment has it true; every action
returns RUNNING and the first action ticked for an agent is its answer
(a tree that reaches no action for an assignment answers nothing).

    f = (assignments answered with the right action) / 2^C

so the optimum is f = 1.0, reached by the hidden decision list itself
(`optimal_tree()`, the yardstick playing the manual tree's role) and by any
tree equivalent to it. Every tree is safe (the problem has no hazards),
`reward` is f and `income` is f / optimum f = f. The components report the
accuracy, the mean condition checks per assignment and the named nodes the
tick reached (`Evaluation.reached`), so a search can tell a subtree that
was judged from one that never ran, and `Evaluation.cases` is 1 or 0 per
assignment (answered right or not), so a search can tell two trees of the
same f that are right on different assignments apart; `Evaluation.
case_reached` says on which assignments each named node was ticked.

The library (`.library`, a normal `Library` made by parsing generated
YAML, so it passes the same validation as a file would). Pre-grouping as
in the paper: a group is an action with the conditions relevant to it.

- one group per rule action: the action, the conditions of its rule and,
  with probability 1/2, one condition that is not in the rule (an
  expert's over-cautious pick);
- one group for the default action, with no conditions (a default
  branch: "otherwise do this");
- every distractor joins a random group, so each group may offer a wrong
  action beside the right one and grouping is a hint, not the answer;
- one subtask per group, subtasks and groups in random order (file order
  is not the decision order); actions within a group shuffled too.

The same seed and size always give the same instance, library and scores.
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from bt_synth.engine import RUNNING, LeafRegistry, Ports, TickContext, compile_tree
from bt_synth.errors import InputError
from bt_synth.library import Library, parse_library
from bt_synth.search.budget import Evaluation
from bt_synth.tree import BehaviorTree, Node

PREFIX = "decision"
DEFAULT_SIZE = (3, 5)
CONDITION_RANGE = (3, 6)
ACTION_RANGE = (4, 12)
SPEC_PATTERN = re.compile(r"^decision:(\d+)(?::(\d+)x(\d+))?$")
SEQUENCE_ID = "ReactiveSequence"
FALLBACK_ID = "ReactiveFallback"


@dataclass(frozen=True)
class Rule:
    """One rule of the decision list: when every literal holds, `action` is right."""

    literals: tuple[tuple[int, bool], ...]      # (condition index, negated)
    action: int

    def holds(self, truth: np.ndarray) -> np.ndarray:
        """bool (N,): the assignments (rows of `truth`) on which every literal holds."""
        out = np.ones(truth.shape[0], dtype=bool)
        for index, negated in self.literals:
            out &= ~truth[:, index] if negated else truth[:, index]
        return out


class _Answers:
    """The observations of one scoring tick: truth table and the first action per agent."""

    __slots__ = ("truth", "chosen")

    def __init__(self, truth: np.ndarray):
        self.truth = truth
        self.chosen = np.full(truth.shape[0], -1, dtype=np.int64)


def _answers(ctx: TickContext) -> _Answers:
    answers = ctx.observations
    assert isinstance(answers, _Answers), "decision leaves are ticked only by DecisionProblem.evaluate"
    return answers


class DecisionProblem:
    """A random decision list, its library, its scorer and its optimal tree (module docstring)."""

    def __init__(self, name: str, seed: int, n_conditions: int, n_actions: int, rules: tuple[Rule, ...],
                 default: int, distractors: tuple[int, ...], library_yaml: str, subtask_of: dict[int, str]):
        self.name = name
        self.seed = seed
        self.n_conditions = n_conditions
        self.n_actions = n_actions
        self.rules = rules
        self.default = default
        self.distractors = distractors
        self.library_yaml = library_yaml
        self.library: Library = parse_library(library_yaml, path=f"<{name}>")
        self.subtask_of = dict(subtask_of)              # rule/default action index -> its subtask id
        n = 2 ** n_conditions
        self.truth = ((np.arange(n)[:, None] >> np.arange(n_conditions)[None, :]) & 1).astype(bool)
        answer = np.full(n, -1, dtype=np.int64)
        for rule in rules:
            answer[(answer < 0) & rule.holds(self.truth)] = rule.action
        answer[answer < 0] = default
        self.answer = answer
        self.optimum_f = 1.0
        self._leaves = self._registry()
        self.calls = 0

    # -- names ------------------------------------------------------------------------

    @staticmethod
    def condition_id(index: int) -> str:
        return f"c{index}"

    @staticmethod
    def action_id(index: int) -> str:
        return f"a{index}"

    # -- scoring ------------------------------------------------------------------------

    def _registry(self) -> LeafRegistry:
        registry = LeafRegistry()
        for i in range(self.n_conditions):
            def test(agents: np.ndarray, ctx: TickContext, ports: Ports, i: int = i) -> np.ndarray:
                return _answers(ctx).truth[:, i]
            registry.register(self.condition_id(i), tick=test)
        for j in range(self.n_actions):
            def act(agents: np.ndarray, ctx: TickContext, ports: Ports, j: int = j) -> int:
                chosen = _answers(ctx).chosen
                chosen[np.asarray(agents, dtype=bool) & (chosen < 0)] = j
                return RUNNING
            registry.register(self.action_id(j), tick=act)
        return registry

    def evaluate(self, tree: BehaviorTree) -> Evaluation:
        """Tick `tree` once on every assignment; f = fraction answered right (module docstring)."""
        self.calls += 1
        compiled = compile_tree(tree, catalogue=self.library.catalogue, leaves=self._leaves)
        instance = compiled.instantiate(n_agents=self.truth.shape[0])
        answers = _Answers(self.truth)
        result = instance.tick_once(time=0.0, observations=answers)
        right = answers.chosen == self.answer
        f = float(right.mean())
        per_case = result.node_ticks
        ticks = per_case.sum(axis=1)
        reached = frozenset(node.name for node, count in zip(compiled.nodes, ticks) if count > 0 and node.name)
        case_reached: dict[str, frozenset[int]] = {}
        for node, row in zip(compiled.nodes, per_case):
            if node.name and node.name in reached:
                case_reached[node.name] = case_reached.get(node.name, frozenset()) | \
                    frozenset(int(k) for k in np.flatnonzero(row))
        checks = sum(int(count) for node, count in zip(compiled.nodes, ticks) if node.category == "condition")
        components = {"accuracy": f, "answered": int((answers.chosen >= 0).sum()), "assignments": int(right.size),
                      "condition_checks_per_assignment": checks / right.size}
        return Evaluation(f=f, reward=f, safe=True, income=f / self.optimum_f, components=components,
                          reached=reached, cases=tuple(float(r) for r in right), case_reached=case_reached)

    def evaluate_many(self, trees: Iterable[BehaviorTree]) -> list[Evaluation]:
        return [self.evaluate(tree) for tree in trees]

    # -- the yardstick ---------------------------------------------------------------------

    def optimal_tree(self) -> BehaviorTree:
        """The hidden decision list as a tree of the search's own grammar and scaffold."""
        items = []
        for rule in self.rules:
            children = []
            for index, negated in rule.literals:
                leaf = Node.make(self.condition_id(index))
                children.append(Node.make("Inverter", leaf) if negated else leaf)
            children.append(Node.make(self.action_id(rule.action)))
            items.append(Node.make(SEQUENCE_ID, *children, name=self.subtask_of[rule.action]))
        items.append(Node.make(self.action_id(self.default), name=self.subtask_of[self.default]))
        return BehaviorTree.single(Node.make(FALLBACK_ID, *items, name="Mission"), "MainTree")

    def describe(self) -> str:
        """The decision list in words, e.g. `if c1 and not c0: a3; ...; otherwise a0`."""
        parts = []
        for rule in self.rules:
            cond = " and ".join(("not " if neg else "") + self.condition_id(i) for i, neg in rule.literals)
            parts.append(f"if {cond}: {self.action_id(rule.action)}")
        parts.append(f"otherwise {self.action_id(self.default)}")
        distract = ", ".join(self.action_id(d) for d in self.distractors)
        return "; ".join(parts) + (f" (distractors {distract})" if distract else "")


# --------------------------------------------------------------------------- specs and generation


def parse_problem(spec: str) -> DecisionProblem:
    """`decision:SEED` (3 conditions x 5 actions) or `decision:SEED:CxA`; InputError naming the spec."""
    text = str(spec).strip()
    match = SPEC_PATTERN.match(text)
    if match is None:
        raise InputError(f"unknown problem '{spec}': expected decision:SEED or decision:SEED:CxA "
                         f"(e.g. decision:4:5x10; C conditions {CONDITION_RANGE[0]}-{CONDITION_RANGE[1]}, "
                         f"A actions {ACTION_RANGE[0]}-{ACTION_RANGE[1]})")
    seed = int(match.group(1))
    conditions, actions = DEFAULT_SIZE
    if match.group(2) is not None:
        conditions, actions = int(match.group(2)), int(match.group(3))
    if not CONDITION_RANGE[0] <= conditions <= CONDITION_RANGE[1]:
        raise InputError(f"problem '{spec}': {conditions} conditions; a decision problem has "
                         f"{CONDITION_RANGE[0]} to {CONDITION_RANGE[1]}")
    if not ACTION_RANGE[0] <= actions <= ACTION_RANGE[1]:
        raise InputError(f"problem '{spec}': {actions} actions; a decision problem has "
                         f"{ACTION_RANGE[0]} to {ACTION_RANGE[1]}")
    return generate(seed, conditions, actions, name=text)


def generate(seed: int, conditions: int, actions: int, *, name: str | None = None) -> DecisionProblem:
    """The instance of `seed` and size (see the module docstring); same arguments, same instance."""
    name = name or f"{PREFIX}:{seed}:{conditions}x{actions}"
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), conditions, actions,
                                                        zlib.crc32(PREFIX.encode())]))
    n = 2 ** conditions
    truth = ((np.arange(n)[:, None] >> np.arange(conditions)[None, :]) & 1).astype(bool)
    n_rules = min(actions - 2, conditions + 1)
    longest = min(3, conditions - 1)
    for _ in range(1000):
        drawn = _draw_rules(rng, truth, n_rules, longest)
        if drawn is not None:
            break
    else:                                   # not reached for the sizes allowed; a guard, not a default
        raise RuntimeError(f"could not draw a decision list for {name}")
    order = rng.permutation(actions)        # action indices in the roles below
    rule_actions = [int(a) for a in order[:n_rules]]
    default = int(order[n_rules])
    distractors = tuple(sorted(int(a) for a in order[n_rules + 1:]))
    rules = tuple(Rule(literals, action) for literals, action in zip(drawn, rule_actions))

    # groups: one per rule action, one for the default; distractors join random groups
    groups: list[tuple[list[int], list[int]]] = []        # (conditions, actions)
    for rule in rules:
        relevant = [i for i, _ in rule.literals]
        others = [i for i in range(conditions) if i not in relevant]
        if others and rng.random() < 0.5:
            relevant.append(int(others[int(rng.integers(len(others)))]))
        groups.append((sorted(relevant), [rule.action]))
    groups.append(([], [default]))
    for d in distractors:
        groups[int(rng.integers(len(groups)))][1].append(d)
    for _, acts in groups:
        rng.shuffle(acts)
    file_order = [int(k) for k in rng.permutation(len(groups))]
    subtask_of: dict[int, str] = {}
    for position, k in enumerate(file_order):
        for a in groups[k][1]:
            if a not in distractors:
                subtask_of[a] = f"S{position}"
    text = _library_yaml(name, conditions, actions, [groups[k] for k in file_order])
    return DecisionProblem(name, int(seed), conditions, actions, rules, default, distractors, text, subtask_of)


def _draw_rules(rng: np.random.Generator, truth: np.ndarray, count: int,
                longest: int) -> list[tuple[tuple[int, bool], ...]] | None:
    """`count` rules, each deciding an assignment no earlier rule decides, leaving one to the default."""
    conditions = truth.shape[1]
    decided = np.zeros(truth.shape[0], dtype=bool)
    rules: list[tuple[tuple[int, bool], ...]] = []
    for _ in range(count):
        for _attempt in range(200):
            length = int(rng.integers(1, longest + 1))
            picked = sorted(int(i) for i in rng.choice(conditions, size=length, replace=False))
            literals = tuple((i, bool(rng.random() < 0.5)) for i in picked)
            holds = Rule(literals, -1).holds(truth)
            if (holds & ~decided).any() and not (decided | holds).all():
                rules.append(literals)
                decided |= holds
                break
        else:
            return None
    return rules


def _library_yaml(name: str, conditions: int, actions: int, groups: list[tuple[list[int], list[int]]]) -> str:
    lines = [f"# Generated library of the decision problem {name}.",
             f"name: \"{name}\"",
             "description: conditions, actions and pre-groups of a random decision list",
             "t_c: 0.005",
             "conditions:"]
    for i in range(conditions):
        lines += [f"  - id: {DecisionProblem.condition_id(i)}",
                  f"    description: condition {i} of the assignment",
                  "    judgment_time: 0.1"]
    lines.append("actions:")
    for j in range(actions):
        lines += [f"  - id: {DecisionProblem.action_id(j)}",
                  f"    description: answer {j}",
                  "    execution_time: 1.0",
                  "    needs_safety: false",
                  f"    code: {j + 1}"]
    lines += ["safety_conditions: []", "groups:"]
    for k, (conds, acts) in enumerate(groups):
        cond_list = ", ".join(DecisionProblem.condition_id(i) for i in conds)
        act_list = ", ".join(DecisionProblem.action_id(a) for a in acts)
        lines += [f"  - id: G{k}", f"    conditions: [{cond_list}]", f"    actions: [{act_list}]"]
    lines.append("subtasks:")
    for k in range(len(groups)):
        lines += [f"  - id: S{k}", f"    name: subtask {k}", f"    groups: [G{k}]"]
    return "\n".join(lines) + "\n"


__all__ = ["DecisionProblem", "Rule", "generate", "parse_problem"]
