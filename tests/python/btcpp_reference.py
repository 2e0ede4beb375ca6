"""Run trees in the real BehaviorTree.CPP v4 (through `behaviortreepy`) and in the engine.

The differential tests compare the two on port-free trees whose leaves
follow scripts: leaf k returns `scripts[k][i % len(scripts[k])]` the i-th
time it is ticked. Conditions are BT.CPP simple conditions (SUCCESS or
FAILURE), actions are BT.CPP stateful actions (SUCCESS, FAILURE or
RUNNING, with a halt callback), so halts are observable on both sides.

Each leaf and each node is identified by its pre-order index: the BT.CPP
XML names every node `n<index>`, and the engine uses the same index as its
row. From BT.CPP the harness records, per tick:

- the status the root returned;
- per leaf: how many times it was ticked, how many times it was halted,
  and the status it returned last (IDLE if not ticked);
- every node's status after the tick, rebuilt from the transitions that
  BT.CPP's `StdCoutLogger` prints (it reports every status change,
  including resets to IDLE).

`random_tree` draws reproducible trees over all the engine's port-free
node types (Timeout aside, which needs a clock); with `v4=True` also over
the rest of BT.CPP v4's set: IfThenElse, WhileDoElse, Switch2..Switch6,
ParallelAll, RunOnce, Precondition, Script and ScriptCondition, whose
scripts read and write the blackboard variables `a`, `b` (ints) and `m`
(a string), and with the pre/post-condition attributes (`_skipIf`,
`_while`, `_onSuccess`, ...) on any node. The variables' values after
every tick are part of the trace.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import numpy as np

from bt_synth.engine import FAILURE, IDLE, RUNNING, SUCCESS, CompiledTree, LeafRegistry, compile_tree
from bt_synth.nodes import ACTION, CONDITION, POST_CONDITIONS, PRE_CONDITIONS, NodeCatalogue, NodeSpec
from bt_synth.tree import BehaviorTree, Node

SCRIPTED_CONDITION = "ScriptedCondition"
SCRIPTED_ACTION = "ScriptedAction"
CONTROLS = ("Sequence", "SequenceWithMemory", "ReactiveSequence", "Fallback", "ReactiveFallback",
            "Parallel")
DECORATORS = ("Inverter", "ForceSuccess", "ForceFailure", "Repeat", "RetryUntilSuccessful",
              "KeepRunningUntilFailure")
V4_CONTROLS = ("IfThenElse", "WhileDoElse", "Switch2", "Switch3", "ParallelAll", "IfThenElse",
               "WhileDoElse", "Switch2", "Switch3", "ParallelAll", "Switch4", "Switch5", "Switch6")
V4_DECORATORS = ("RunOnce", "Precondition")
VARIABLES = ("a", "b", "m")
INITIAL_SCRIPT = "a := 0; b := 1; m := 'survey'"
SCRIPTS = ("a := a + 1", "a := a - 1", "b := a * 2", "a := (a > 2) ? 0 : a + 1",
           "b := b + a; a := 0", "m := (m == 'survey') ? 'return' : 'survey'", "m := 'hold'",
           "a += 2", "b -= 1", "a := b & 3", "m := m .. ''", "b := -b")
CONDITIONS = ("a > 1", "a == 0", "b >= a", "m == 'survey'", "a != b && b < 3", "!(a & 1)",
              "m != 'return' || a < 2", "(a + b) / 2 > 1", "1 < a < 4", "b")
ATTRIBUTES = PRE_CONDITIONS + POST_CONDITIONS
SWITCHES = ((("{m}",), ("survey", "return", "hold")), (("{a}",), ("0", "1.0", "2", "-1")))


def scripted_catalogue() -> NodeCatalogue:
    return NodeCatalogue([
        NodeSpec(id=SCRIPTED_CONDITION, category=CONDITION, description="follows a script"),
        NodeSpec(id=SCRIPTED_ACTION, category=ACTION, description="follows a script"),
    ])


# -- random trees ------------------------------------------------------------------------

def random_tree(rng: np.random.Generator, *, max_depth: int = 4, max_children: int = 4,
                subtree_probability: float = 0.08, v4: bool = False) -> BehaviorTree:
    """A random port-free tree; every SubTree node refers to a tree of its own."""
    subtrees: list[tuple[str, Node]] = []

    def leaf() -> Node:
        if v4 and rng.random() < 0.3:
            if rng.random() < 0.2:
                return Node.make(("AlwaysSuccess", "AlwaysFailure")[rng.integers(2)])
            if rng.random() < 0.5:
                return Node.make("Script", ports={"code": SCRIPTS[rng.integers(len(SCRIPTS))]})
            return Node.make("ScriptCondition",
                             ports={"code": CONDITIONS[rng.integers(len(CONDITIONS))]})
        return Node.make(SCRIPTED_ACTION if rng.random() < 0.6 else SCRIPTED_CONDITION)

    def v4_node(depth: int) -> Node:
        roll = rng.random()
        if roll < 0.5:
            kind = V4_CONTROLS[rng.integers(len(V4_CONTROLS))]
            if kind in ("IfThenElse", "WhileDoElse"):
                count = int(rng.integers(2, 4))
                return Node.make(kind, *[grow(depth + 1) for _ in range(count)])
            if kind.startswith("Switch"):
                cases = int(kind[-1])
                (variable,), values = SWITCHES[rng.integers(len(SWITCHES))]
                ports = {"variable": variable}
                for i in range(cases):
                    ports[f"case_{i + 1}"] = values[rng.integers(len(values))]
                return Node.make(kind, *[grow(depth + 1) for _ in range(cases + 1)], ports=ports)
            count = int(rng.integers(1, max_children + 1))
            return Node.make(kind, *[grow(depth + 1) for _ in range(count)],
                             ports={"max_failures": int(rng.integers(-count - 1, count + 1))})
        kind = V4_DECORATORS[rng.integers(len(V4_DECORATORS))]
        if kind == "RunOnce":
            ports = {"then_skip": bool(rng.random() < 0.5)}
        else:
            ports = {"if": CONDITIONS[rng.integers(len(CONDITIONS))],
                     "else": ("SUCCESS", "FAILURE", "SKIPPED", "RUNNING")[rng.integers(4)]}
        return Node.make(kind, grow(depth + 1), ports=ports)

    def grow(depth: int) -> Node:
        node = grow_plain(depth)
        if v4 and rng.random() < 0.2:
            ports = dict(node.ports)
            for _ in range(int(rng.integers(1, 3))):
                name = ATTRIBUTES[rng.integers(len(ATTRIBUTES))]
                pool = CONDITIONS if name in PRE_CONDITIONS else SCRIPTS
                ports[name] = pool[rng.integers(len(pool))]
            node = Node(id=node.id, name=node.name, ports=tuple(sorted(ports.items())),
                        children=node.children, subtree=node.subtree)
        return node

    def grow_plain(depth: int) -> Node:
        if depth >= max_depth or (depth > 0 and rng.random() < 0.3):
            return leaf()
        if v4 and rng.random() < 0.35:
            return v4_node(depth)
        roll = rng.random()
        if depth > 0 and roll < subtree_probability:
            tree_id = f"Sub{len(subtrees)}"
            subtrees.append((tree_id, None))  # reserve the ID before growing the body
            slot = len(subtrees) - 1
            body = grow(depth + 1)
            subtrees[slot] = (tree_id, body)
            # v4 scripts use the main tree's variables: the subtree shares them.
            return Node.make("SubTree", subtree=tree_id,
                             ports={"_autoremap": "true"} if v4 else None)
        if roll < 0.65:
            kind = CONTROLS[rng.integers(len(CONTROLS))]
            count = int(rng.integers(1, max_children + 1))
            children = [grow(depth + 1) for _ in range(count)]
            ports = {}
            if kind == "Parallel":
                ports = {"success_count": _threshold(rng, count),
                         "failure_count": _threshold(rng, count)}
            return Node.make(kind, *children, ports=ports)
        kind = DECORATORS[rng.integers(len(DECORATORS))]
        ports = {}
        if kind == "Repeat":
            ports = {"num_cycles": int(rng.choice([-1, 0, 1, 2, 3]))}
        elif kind == "RetryUntilSuccessful":
            ports = {"num_attempts": int(rng.choice([-1, 0, 1, 2, 3]))}
        return Node.make(kind, grow(depth + 1), ports=ports)

    root = grow(0)
    if v4:
        # The variables are made once, by the tree itself (BT.CPP types the entries
        # the tree's ports declare, so they cannot be set from outside beforehand).
        init = Node.make("RunOnce", Node.make("Script", ports={"code": INITIAL_SCRIPT}))
        root = Node.make("Sequence", init, root)
    return BehaviorTree(main="MainTree", trees=(("MainTree", root),) + tuple(subtrees))


def _threshold(rng: np.random.Generator, count: int) -> int:
    """A Parallel count that BT.CPP accepts: 0..count, or -1..-(count+1)."""
    if rng.random() < 0.5:
        return int(rng.integers(0, count + 1))
    return -int(rng.integers(1, count + 2))


def random_scripts(rng: np.random.Generator, compiled: CompiledTree) -> dict[int, list[int]]:
    """A cyclic script per leaf (by pre-order index)."""
    scripts = {}
    for node in compiled.nodes:
        if node.kind != "leaf":
            continue
        length = int(rng.integers(1, 5))
        if node.id == SCRIPTED_CONDITION:
            scripts[node.index] = [int(x) for x in rng.choice([SUCCESS, FAILURE], size=length)]
        else:
            scripts[node.index] = [int(x) for x in rng.choice([SUCCESS, FAILURE, RUNNING],
                                                                size=length, p=[0.3, 0.25, 0.45])]
    return scripts


# -- engine side -------------------------------------------------------------------------

class ScriptedLeaf:
    """Engine leaf: per agent, the i-th tick returns script[i % len(script)]; counts halts."""

    def __init__(self, scripts_per_agent: list[list[int]]):
        n = len(scripts_per_agent)
        width = max(len(s) for s in scripts_per_agent)
        self.table = np.zeros((n, width), dtype=np.uint8)
        for agent, script in enumerate(scripts_per_agent):
            self.table[agent, :len(script)] = script
        self.lengths = np.array([len(s) for s in scripts_per_agent], dtype=np.int64)
        self.calls = np.zeros(n, dtype=np.int64)
        self.halts = np.zeros(n, dtype=np.int64)
        self.last = np.zeros(n, dtype=np.uint8)   # what the script gave at the last call
        self.rows = np.arange(n)

    def tick(self, agents, ctx, ports):
        out = self.table[self.rows, self.calls % self.lengths]
        self.calls[agents] += 1
        self.last[agents] = out[agents]
        return out

    def halt(self, agents, ctx, ports):
        self.halts[agents] += 1


class ScriptedStatefulLeaf(ScriptedLeaf):
    """The action variant: a BT.CPP stateful action (a completed one is not ticked again)."""

    def on_start(self, agents, ctx, ports):
        return self.tick(agents, ctx, ports)

    def on_running(self, agents, ctx, ports):
        return self.tick(agents, ctx, ports)


def scripted_registry(scripts_by_agent: list[dict[int, list[int]]]) -> tuple[LeafRegistry, dict]:
    """A registry whose leaves follow `scripts_by_agent[agent][leaf_index]`; also the leaf map."""
    made: dict[int, ScriptedLeaf] = {}

    def factory(setup):
        kind = ScriptedStatefulLeaf if setup.node.id == SCRIPTED_ACTION else ScriptedLeaf
        leaf = kind([scripts[setup.node.index] for scripts in scripts_by_agent])
        made[setup.node.index] = leaf
        return leaf

    registry = LeafRegistry()
    registry.register_factory(SCRIPTED_CONDITION, factory)
    registry.register_factory(SCRIPTED_ACTION, factory)
    return registry, made


@dataclass
class Trace:
    """Per tick: root status, every node's status after the tick, and per-leaf data."""

    root: list[int] = field(default_factory=list)
    status_after: list[list[int]] = field(default_factory=list)
    leaf_returned: list[dict[int, int]] = field(default_factory=list)
    leaf_ticks: list[dict[int, int]] = field(default_factory=list)
    leaf_halts: list[dict[int, int]] = field(default_factory=list)
    variables: list[dict[str, str]] = field(default_factory=list)
    error_at: int | None = None    # the tick that raised (BT.CPP threw / EngineError), if any


def run_engine(tree: BehaviorTree, scripts_by_agent: list[dict[int, list[int]]], n_ticks: int,
               *, once: bool | list[bool] = False, times: list[float] | None = None,
               variables: tuple[str, ...] = ()) -> list[Trace]:
    """Tick `tree` for len(scripts_by_agent) agents in one batch; one Trace per agent.

    Tick k happens at clock `times[k]` (default: k seconds) and uses `tick_once` if
    `once` (or `once[k]`) is true, `tick_exactly_once` otherwise."""
    registry, leaves = scripted_registry(scripts_by_agent)
    compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
    n_agents = len(scripts_by_agent)
    instance = compiled.instantiate(n_agents)
    traces = [Trace() for _ in range(n_agents)]
    leaf_ids = sorted(leaves)
    for k in range(n_ticks):
        halts_before = {i: leaves[i].halts.copy() for i in leaf_ids}
        calls_before = {i: leaves[i].calls.copy() for i in leaf_ids}
        now = float(k) if times is None else float(times[k])
        if _mode(once, k):
            result = instance.tick_once(time=now)
        else:
            result = instance.tick_exactly_once(time=now)
        root, status = result.root_status, result.status
        # Leaf calls, as the BT.CPP side counts them (a completed stateful action that
        # is ticked again returns its status without calling its script).
        ticks = {i: leaves[i].calls - calls_before[i] for i in leaf_ids}
        for agent, trace in enumerate(traces):
            trace.root.append(int(root[agent]))
            trace.status_after.append([int(x) for x in status[:, agent]])
            trace.leaf_returned.append({i: int(leaves[i].last[agent]) if ticks[i][agent] else IDLE
                                        for i in leaf_ids})
            trace.leaf_ticks.append({i: int(ticks[i][agent]) for i in leaf_ids})
            trace.leaf_halts.append({i: int(leaves[i].halts[agent] - halts_before[i][agent])
                                     for i in leaf_ids})
            if variables:
                trace.variables.append({key: _engine_text(instance.blackboard, key, agent)
                                        for key in variables})
    return traces


def _engine_text(blackboard, key: str, agent: int) -> str:
    from bt_synth.engine.script import EMPTY, entry_value, to_string
    entry = blackboard.find(key)
    value = EMPTY if entry is None else entry_value(entry, agent)
    return "<none>" if value is EMPTY else to_string(value)


def _btcpp_text(blackboard, key: str) -> str:
    if key not in blackboard.get_keys():
        return "<none>"
    try:
        return blackboard.get_string(key)
    except RuntimeError:
        return "<none>"


def _port_text(node, port: str) -> str:
    """The XML text of a built-in port from its compiled value."""
    from bt_synth.engine.script import Script
    from bt_synth.engine.status import STATUS_NAMES
    value = node.params[port]
    if isinstance(value, Script):
        return value.source
    if isinstance(value, tuple):
        kind, text = value
        return "{" + text + "}" if kind == "key" else text
    if isinstance(value, bool):
        return "true" if value else "false"
    if node.id == "Precondition" and port == "else":
        return STATUS_NAMES[value]
    return str(value)


# -- BehaviorTree.CPP side -----------------------------------------------------------------

def btcpp_xml(compiled: CompiledTree) -> str:
    """BT.CPP v4 XML of a compiled port-free tree; node i is named `n<i>`."""
    nodes = compiled.nodes
    bodies: list[tuple[str, int]] = [(compiled.tree.main, 0)]

    def element(index: int, indent: str) -> str:
        node = nodes[index]
        attrs = [f'name="n{index}"']
        attrs += [f"{name}={quoteattr(script.source)}" for name, script in node.conditions]
        if node.kind == "SubTree":
            attrs.insert(0, f"ID={quoteattr(node.subtree)}")
            if compiled.scopes[nodes[node.children[0]].scope].autoremap:
                attrs.append('_autoremap="true"')
            bodies.append((node.subtree, node.children[0]))
            return f"{indent}<SubTree {' '.join(attrs)}/>\n"
        for port in node.spec.ports:
            attrs.append(f"{port.name}={quoteattr(_port_text(node, port.name))}")
        tag = node.id
        if not node.children:
            return f"{indent}<{tag} {' '.join(attrs)}/>\n"
        inner = "".join(element(c, indent + "  ") for c in node.children)
        return f"{indent}<{tag} {' '.join(attrs)}>\n{inner}{indent}</{tag}>\n"

    parts = []
    done = 0
    while done < len(bodies):
        tree_id, root = bodies[done]
        done += 1
        parts.append(f"  <BehaviorTree ID={quoteattr(tree_id)}>\n{element(root, '    ')}"
                     f"  </BehaviorTree>\n")
    return (f'<root BTCPP_format="4" main_tree_to_execute={quoteattr(compiled.tree.main)}>\n'
            + "".join(parts) + "</root>\n")


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_TRANSITION = re.compile(r"^\[[0-9.]+\]: (n\d+)\s+([A-Z]+) -> ([A-Z]+)\s*$")
_MARK = "@@tick-done@@"
_CODES = {"IDLE": IDLE, "RUNNING": RUNNING, "SUCCESS": SUCCESS, "FAILURE": FAILURE, "SKIPPED": 4}


class BtcppRunner:
    """One BT.CPP factory with the two scripted leaf types, reused for many trees."""

    def __init__(self):
        import behaviortreepy as bt

        self.bt = bt
        self._codes = {SUCCESS: bt.NodeStatus.SUCCESS, FAILURE: bt.NodeStatus.FAILURE,
                       RUNNING: bt.NodeStatus.RUNNING}
        self._run: dict | None = None
        factory = bt.BehaviorTreeFactory()

        def scripted(node):
            run = self._run
            index = int(node.name()[1:])
            if node.uid() != index + 1:
                run["uid_mismatch"].append((index, node.uid()))
            count = run["calls"][index]
            run["calls"][index] = count + 1
            script = run["scripts"][index]
            code = script[count % len(script)]
            run["ticks"][index] += 1
            run["returned"][index] = code
            return self._codes[code]

        def halted(node):
            self._run["halts"][int(node.name()[1:])] += 1

        factory.register_simple_condition(SCRIPTED_CONDITION, scripted)
        factory.register_simple_stateful_action(SCRIPTED_ACTION, scripted, scripted, halted)
        self.factory = factory

    def run(self, compiled: CompiledTree, scripts: dict[int, list[int]], n_ticks: int,
            *, once: bool | list[bool] = False, variables: tuple[str, ...] = ()) -> Trace:
        """Tick the tree in BT.CPP; statuses after each tick come from the StdCoutLogger."""
        leaf_ids = sorted(scripts)
        n_nodes = compiled.size
        self._run = {"scripts": scripts, "calls": {i: 0 for i in leaf_ids},
                     "ticks": {}, "returned": {}, "halts": {}, "uid_mismatch": []}
        trace = Trace()
        xml = btcpp_xml(compiled)
        ticked = 0
        with _CapturedStdout() as captured:
            tree = self.factory.create_tree_from_text(xml)
            blackboard = tree.root_blackboard()
            logger = self.bt.StdCoutLogger(tree)
            for k in range(n_ticks):
                self._run["ticks"] = {i: 0 for i in leaf_ids}
                self._run["returned"] = {i: IDLE for i in leaf_ids}
                self._run["halts"] = {i: 0 for i in leaf_ids}
                try:
                    status = tree.tick_once() if _mode(once, k) else tree.tick_exactly_once()
                except RuntimeError:
                    trace.error_at = k
                    break
                logger.flush()
                captured.mark()
                ticked += 1
                trace.root.append(int(status.value))
                trace.leaf_ticks.append(dict(self._run["ticks"]))
                trace.leaf_returned.append(dict(self._run["returned"]))
                trace.leaf_halts.append(dict(self._run["halts"]))
                if variables:
                    trace.variables.append({key: _btcpp_text(blackboard, key) for key in variables})
            logger.flush()
            # Destroying the tree halts it; keep those halts out of the trace.
            del logger
            del tree
        if self._run["uid_mismatch"]:
            raise AssertionError(f"BT.CPP uids differ from pre-order: {self._run['uid_mismatch']}")
        trace.status_after = _statuses_from_log(captured.text, n_nodes, ticked)
        return trace


def _mode(once: bool | list[bool], k: int) -> bool:
    return bool(once[k]) if isinstance(once, (list, tuple)) else bool(once)


def _statuses_from_log(text: str, n_nodes: int, n_ticks: int) -> list[list[int]]:
    current = [IDLE] * n_nodes
    out = []
    for raw in text.splitlines():
        line = _ANSI.sub("", raw)
        if line.startswith(_MARK):
            out.append(list(current))
            continue
        match = _TRANSITION.match(line)
        if match:
            current[int(match.group(1)[1:])] = _CODES[match.group(3)]
    if len(out) != n_ticks:
        raise AssertionError(f"expected {n_ticks} tick markers in the BT.CPP log, got {len(out)}")
    return out


class _CapturedStdout:
    """Redirect file descriptor 1 (where BT.CPP's std::cout goes) into a temporary file."""

    def __enter__(self):
        import sys
        sys.stdout.flush()
        self._file = tempfile.TemporaryFile(mode="w+b")
        self._saved = os.dup(1)
        os.dup2(self._file.fileno(), 1)
        self.text = ""
        return self

    def mark(self) -> None:
        os.write(1, (_MARK + "\n").encode())

    def __exit__(self, *exc):
        os.dup2(self._saved, 1)
        os.close(self._saved)
        self._file.seek(0)
        self.text = self._file.read().decode(errors="replace")
        self._file.close()
        return False


# -- hand-written expected traces -----------------------------------------------------------

_LETTERS = {"-": IDLE, "R": RUNNING, "S": SUCCESS, "F": FAILURE}
_NAMES_OF = {IDLE: "-", RUNNING: "R", SUCCESS: "S", FAILURE: "F"}


def C(name: str) -> Node:
    """A scripted condition named `name` (for hand-written traces)."""
    return Node.make(SCRIPTED_CONDITION, name=name)


def A(name: str) -> Node:
    """A scripted action named `name` (for hand-written traces)."""
    return Node.make(SCRIPTED_ACTION, name=name)


@dataclass(frozen=True)
class Tick:
    """The expected outcome of one tick.

    - `root`: the status the root returned, as a letter (R, S, F).
    - `status`: every node's status after the tick, `name=letter` in
      pre-order, `-` for IDLE (e.g. `"seq=R c=- a=R"`).
    - `ticked`: leaves ticked in this tick, with repeats (`"a a b"`).
    - `halted`: leaves whose halt hook ran in this tick.
    """

    root: str
    status: str
    ticked: str = ""
    halted: str = ""


def check_trace(tree: Node | BehaviorTree, scripts: dict[str, list[str]], expected: list[Tick],
                *, btcpp: BtcppRunner | None = None, once: bool | list[bool] = False,
                times: list[float] | None = None) -> None:
    """Assert that the engine (one agent, and a batch of three) and, if given, BT.CPP follow
    `expected` tick by tick. Scripts are letters per leaf name, used cyclically; `times`
    are the engine's clock per tick (BT.CPP is only used for clock-free trees)."""
    if isinstance(tree, Node):
        tree = BehaviorTree.single(tree)
    registry, _ = scripted_registry([{}])
    compiled = compile_tree(tree, catalogue=scripted_catalogue(), leaves=registry)
    names = [node.name or node.id for node in compiled.nodes]
    if len(set(names)) != len(names):
        raise ValueError(f"hand-written traces need unique node names, got {names}")
    by_name = {name: i for i, name in enumerate(names)}
    leaf_names = [n.name for n in compiled.nodes if n.kind == "leaf"]
    missing = set(leaf_names) - set(scripts)
    if missing:
        raise ValueError(f"no script for leaves {sorted(missing)}")
    indexed = {by_name[name]: [_LETTERS[x] for x in letters] for name, letters in scripts.items()}
    n_ticks = len(expected)

    def render(trace: Trace) -> list[Tick]:
        out = []
        for k in range(n_ticks):
            status = " ".join(f"{names[i]}={_NAMES_OF[s]}" for i, s in
                              enumerate(trace.status_after[k]))
            ticked = " ".join(" ".join([names[i]] * c) for i, c in
                              sorted(trace.leaf_ticks[k].items()) if c)
            halted = " ".join(" ".join([names[i]] * c) for i, c in
                              sorted(trace.leaf_halts[k].items()) if c)
            out.append(Tick(root=_NAMES_OF[trace.root[k]], status=status, ticked=ticked,
                            halted=halted))
        return out

    def normalised(ticks: list[Tick]) -> list[Tick]:
        def sort_words(text: str) -> str:
            return " ".join(sorted(text.split(), key=lambda w: by_name[w]))
        return [Tick(root=t.root, status=" ".join(t.status.split()), ticked=sort_words(t.ticked),
                     halted=sort_words(t.halted)) for t in ticks]

    want = normalised(expected)
    single = render(run_engine(tree, [indexed], n_ticks, once=once, times=times)[0])
    _assert_ticks("engine", single, want)
    for agent_trace in run_engine(tree, [indexed] * 3, n_ticks, once=once, times=times):
        _assert_ticks("engine (batch of 3)", render(agent_trace), want)
    if btcpp is not None:
        _assert_ticks("BT.CPP", render(btcpp.run(compiled, indexed, n_ticks, once=once)), want)


def _assert_ticks(who: str, got: list[Tick], want: list[Tick]) -> None:
    for k, (g, w) in enumerate(zip(got, want)):
        if g != w:
            raise AssertionError(f"{who}, tick {k}:\n  got      {g}\n  expected {w}")
