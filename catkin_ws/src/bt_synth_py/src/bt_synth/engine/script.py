"""BehaviorTree.CPP 4.8's scripting language: a small parser and an evaluator, no `eval`.

Scripts appear in `Script`, `ScriptCondition` and `Precondition` nodes and in
the pre/post-condition attributes (`_skipIf`, `_onSuccess`, ...). They are
parsed once, when the tree is compiled (a syntax error is an `InputError`
with the node's line), into a tuple of expression trees, and evaluated per
agent against that agent's blackboard.

The grammar is BT.CPP's documented one, with its precedence (lowest first):

    statements   expr (';' expr)*            no trailing ';'
    assignment   name (':=' | '=' | '+=' | '-=' | '*=' | '/=') ternary
    ternary      logical '?' expr ':' logical
    logical      comparison (('&&' | '||') comparison)*   left to right, one level
    comparison   operand (('==' | '!=' | '<' | '>' | '<=' | '>=') operand)*   chained
    operand      one of three groups, which cannot be mixed without parentheses:
                 math  (+ - over * / over prefix -), strings ('..' of atoms),
                 bits  (| ^ over & over prefix ~ !)
    atom         '(' expr ')' | true | false | name | 'string' | "string"
                 | real (1.5, 2e3) | integer (42, 0x2A)

Values follow BT.CPP's `Any`: an integer literal is an int64, a real literal
and the result of every arithmetic, comparison or logical operator is a
double (`1 + 1` is 2.0, `1 == 1` is 1.0), `true`/`false` are the int64s
1/0, strings are strings. Enum names (from the `enums` table) read as
doubles. A bool blackboard entry reads as the int64 0/1, as in BT.CPP.

Assignment follows BT.CPP's rules: `:=` creates a missing key, `=` only
assigns to an existing one; the first value given to a key fixes its type;
a double is stored into an int64 entry only if it is a whole number; a
string into a number entry is converted (the entry's port type, or as a
double). Every rule BT.CPP enforces with an exception is an `EngineError`
here, naming the script.

One difference: where BT.CPP would change an untyped number entry to a
double (a string assigned to an int64 entry), the engine refuses, because it
keeps one type per key for the whole batch.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from bt_synth.engine.status import EngineError
from bt_synth.literals import LiteralError, from_chars_long
from bt_synth.nodes import PortSpec, PortValueError

FLT_EPSILON = float(np.finfo(np.float32).eps)
_INT64_MIN, _INT64_MAX = -(1 << 63), (1 << 63) - 1


class ScriptSyntaxError(ValueError):
    """The script does not parse; the message names the position."""


# --------------------------------------------------------------------------- lexer

_TOKEN = re.compile(r"""
    (?P<ws>[ \t\r\n]+|\\\n)
  | (?P<real>[0-9]+(?:\.[0-9]+(?:[eE][+-]?[0-9]+)?|[eE][+-]?[0-9]+))
  | (?P<hex>0[xX][0-9a-fA-F]+)
  | (?P<int>[0-9]+)
  | (?P<str>'[\x00-\x26\x28-\x7f]*'|"[\x00-\x21\x23-\x7f]*")
  | (?P<name>[A-Za-z_@][A-Za-z0-9_]*)
  | (?P<op>:=|\+=|-=|\*=|/=|==|!=|<=|>=|&&|\|\||\.\.|[-+*/<>=!~&|^?:();])
""", re.VERBOSE)


@dataclass(frozen=True)
class _Token:
    kind: str
    text: str
    pos: int


def _tokens(source: str) -> list[_Token]:
    out = []
    pos = 0
    while pos < len(source):
        match = _TOKEN.match(source, pos)
        if match is None:
            raise ScriptSyntaxError(f"unexpected character {source[pos]!r} at column {pos + 1}")
        kind = match.lastgroup
        assert kind is not None   # every alternative of _TOKEN is a named group
        text = match.group(0)
        end = match.end()
        if kind in ("real", "hex", "int"):
            # BT.CPP: a number followed by '.', a letter or '_' is an invalid suffix.
            if end < len(source) and (source[end] == "." or source[end].isalpha() or source[end] == "_"):
                raise ScriptSyntaxError(f"invalid suffix on the number '{text}' at column {pos + 1}")
        if kind != "ws":
            out.append(_Token(kind, text, pos))
        pos = end
    out.append(_Token("end", "", len(source)))
    return out


# --------------------------------------------------------------------------- syntax tree

@dataclass(frozen=True)
class Literal:
    value: object


@dataclass(frozen=True)
class Name:
    name: str


@dataclass(frozen=True)
class Unary:
    op: str
    operand: object


@dataclass(frozen=True)
class Binary:
    op: str
    left: object
    right: object


@dataclass(frozen=True)
class Compare:
    ops: tuple[str, ...]
    operands: tuple[object, ...]


@dataclass(frozen=True)
class Ternary:
    condition: object
    then: object
    otherwise: object


@dataclass(frozen=True)
class Assign:
    op: str
    name: str
    value: object


_ASSIGN = (":=", "=", "+=", "-=", "*=", "/=")
_COMPARE = ("==", "!=", "<", ">", "<=", ">=")
_MATH = ("+", "-", "*", "/")
_BITS = ("&", "|", "^")


class _Parser:
    def __init__(self, source: str):
        self.source = source
        self.tokens = _tokens(source)
        self.i = 0

    def peek(self) -> _Token:
        return self.tokens[self.i]

    def take(self) -> _Token:
        token = self.tokens[self.i]
        self.i += 1
        return token

    def at(self, *ops: str) -> bool:
        token = self.peek()
        return token.kind == "op" and token.text in ops

    def fail(self, message: str, token: _Token | None = None):
        token = token or self.peek()
        where = "at the end" if token.kind == "end" else f"at column {token.pos + 1}"
        raise ScriptSyntaxError(f"{message} {where}")

    def statements(self) -> tuple:
        if self.peek().kind == "end":
            return ()
        out = [self.expression()]
        while self.at(";"):
            self.take()
            if self.peek().kind == "end":
                self.fail("unexpected trailing ';'")
            out.append(self.expression())
        if self.peek().kind != "end":
            self.fail("expected ';' or the end of the script")
        return tuple(out)

    def expression(self):
        left = self.ternary()
        if self.at(*_ASSIGN):
            op = self.take().text
            if not isinstance(left, Name):
                self.fail("the left side of an assignment must be a blackboard key")
            right = self.ternary()
            if self.at(*_ASSIGN):
                self.fail("assignments cannot be chained")
            return Assign(op, left.name, right)
        return left

    def ternary(self):
        condition = self.logical()
        if self.at("?"):
            self.take()
            then = self.expression()
            if not self.at(":"):
                self.fail("expected ':'")
            self.take()
            otherwise = self.logical()
            if self.at("?"):
                self.fail("a conditional inside a conditional needs parentheses")
            return Ternary(condition, then, otherwise)
        return condition

    def logical(self):
        left = self.comparison()
        while self.at("&&", "||"):
            op = self.take().text
            left = Binary(op, left, self.comparison())
        return left

    def comparison(self):
        operands = [self.operand()]
        ops = []
        while self.at(*_COMPARE):
            ops.append(self.take().text)
            operands.append(self.operand())
        if not ops:
            return operands[0]
        return Compare(tuple(ops), tuple(operands))

    # The three operand groups: math (with '..' on top) or bits.
    def operand(self):
        if self.at("~", "!"):
            return self.bits(None)
        if self.at("-"):
            first = self.prefixed_math()
            if self.at(".."):
                self.fail("operator cannot be mixed with previous operators (use parentheses)")
            return self.math_rest(first)
        first = self.atom()
        if self.at(*_BITS):
            return self.bits(first)
        return self.math_rest(first)

    def prefixed_math(self):
        if self.at("-"):
            self.take()
            return Unary("-", self.atom())
        return self.atom()

    def math_rest(self, first):
        if self.at(".."):
            left = first
            while self.at(".."):
                self.take()
                if self.at("-"):
                    self.fail("operator cannot be mixed with previous operators (use parentheses)")
                left = Binary("..", left, self.atom())
        else:
            left = self.sum_rest(self.product_rest(first))
        if self.at(*_BITS) or self.at("~", "..", *_MATH):
            self.fail("operator cannot be mixed with previous operators (use parentheses)")
        return left

    def product_rest(self, left):
        while self.at("*", "/"):
            op = self.take().text
            left = Binary(op, left, self.prefixed_math())
        return left

    def sum_rest(self, left):
        while self.at("+", "-"):
            op = self.take().text
            left = Binary(op, left, self.product_rest(self.prefixed_math()))
        return left

    def bit_prefixed(self):
        if self.at("~", "!"):
            op = self.take().text
            return Unary(op, self.atom())
        return self.atom()

    def bits(self, first):
        left = first if first is not None else self.bit_prefixed()
        while self.at("&"):
            self.take()
            left = Binary("&", left, self.bit_prefixed())
        while self.at("|", "^"):
            op = self.take().text
            right = self.bit_prefixed()
            while self.at("&"):
                self.take()
                right = Binary("&", right, self.bit_prefixed())
            left = Binary(op, left, right)
        if self.at(*_MATH) or self.at(".."):
            self.fail("operator cannot be mixed with previous operators (use parentheses)")
        return left

    def atom(self):
        token = self.take()
        if token.kind == "op" and token.text == "(":
            inner = self.expression()
            if not self.at(")"):
                self.fail("expected ')'")
            self.take()
            return inner
        if token.kind == "name":
            if token.text == "true":
                return Literal(1)
            if token.text == "false":
                return Literal(0)
            return Name(token.text)
        if token.kind == "str":
            return Literal(token.text[1:-1])
        if token.kind == "real":
            return Literal(float(token.text))
        if token.kind == "hex":
            value = int(token.text, 16)
            if value > _INT64_MAX:
                self.fail("integer out of range", token)
            return Literal(value)
        if token.kind == "int":
            value = int(token.text)
            if value > _INT64_MAX:
                self.fail("integer out of range", token)
            return Literal(value)
        self.fail("expected an operand", token)


def parse_script(source: str) -> tuple:
    """The statements of `source` (ScriptSyntaxError if it does not parse)."""
    return _Parser(source).statements()


# --------------------------------------------------------------------------- evaluation

EMPTY = None  # an entry that exists but holds no value yet


def _is_number(value) -> bool:
    return type(value) in (int, float)


def to_string(value) -> str:
    if type(value) is str:
        return value
    if type(value) is int:
        return str(value)
    return f"{value:f}"


def from_chars_double(text: str) -> float | None:
    match = re.match(r"-?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf(?:inity)?|nan)",
                     text, re.IGNORECASE)
    return float(match.group(0)) if match else None


class ScriptRuntimeError(Exception):
    pass


def _as_double(value) -> float:
    if type(value) is str:
        number = from_chars_double(value)
        if number is None:
            raise ScriptRuntimeError("Any failed string to number conversion")
        return number
    return float(value)


def _as_int64(value) -> int:
    if type(value) is int:
        return value
    if type(value) is float:
        if not math.isfinite(value) or value != math.floor(value) or not \
                _INT64_MIN <= value <= _INT64_MAX:
            raise ScriptRuntimeError("Floating point truncated")
        return int(value)
    try:
        number, _ = from_chars_long(value)
    except LiteralError:
        raise ScriptRuntimeError("Any failed string to number conversion") from None
    return number


def as_bool(value) -> bool:
    """`Any::cast<bool>()` as BT.CPP checks it: an integer must be 0 or 1, a double must not be
    negative (its truth is then != 0); strings are refused."""
    if type(value) in (int, float):
        if value < 0:
            raise ScriptRuntimeError("Value is negative and can't be converted to unsigned")
        if type(value) is int and value > 1:
            raise ScriptRuntimeError("Value outside the max numerical limit.")
        return bool(value)
    if value is EMPTY:
        raise ScriptRuntimeError("Any::cast failed because it is empty")
    raise ScriptRuntimeError("[Any::convert]: no known safe conversion between [std::string] "
                             "and [bool]")


def _string_to_double(value: str, enums: dict) -> float:
    if value == "true":
        return 1.0
    if value == "false":
        return 0.0
    if value in enums:
        return float(enums[value])
    return _as_double(value)


def _same(left, right) -> bool:
    if type(left) is float:
        return abs(left - right) <= FLT_EPSILON
    return left == right


def _compare(op: str, left, right) -> bool:
    if op == "==":
        return _same(left, right)
    if op == "!=":
        return not _same(left, right)
    if op == "<":
        return left < right
    if op == ">":
        return left > right
    if op == "<=":
        return left <= right
    return left >= right


class AgentVariables:
    """One agent's view of a blackboard scope, as BT.CPP scripts see it."""

    __slots__ = ("scope", "agent")

    def __init__(self, scope, agent: int):
        self.scope = scope
        self.agent = agent

    def read(self, name: str):
        entry = self.scope.find(name)
        if entry is None:
            raise ScriptRuntimeError(f"Variable not found: {name}")
        return entry_value(entry, self.agent)


def entry_value(entry, agent: int):
    """The value of `entry` for `agent` as a script value (EMPTY if it holds none)."""
    if entry.values is None:
        return entry.literal if entry.literal is not None else EMPTY
    if not entry.valid[agent]:
        return EMPTY
    raw = entry.values[agent]
    kind = entry.values.dtype.kind
    if kind in "biu":
        return int(raw)
    if kind == "f":
        return float(raw)
    return str(raw)


def _store(entry, agent: int, value, n_agents: int) -> None:
    mask = np.zeros(n_agents, dtype=bool)
    mask[agent] = True
    if entry.values is None and entry.literal is None:
        dtype = {int: np.int64, float: np.float64, str: object}[type(value)]
        entry.values = np.zeros(n_agents, dtype=dtype)
        if dtype is object:
            entry.values[:] = ""
    elif entry.values is None:
        entry.write(np.full(n_agents, entry.literal, dtype=object))  # the literal is a string
    kind = entry.values.dtype.kind
    if kind == "b":
        value = bool(value)
    entry.values[agent] = value
    if not entry.all_valid:
        entry.valid[agent] = True
        entry.all_valid = bool(entry.valid.all())


class Evaluator:
    """Evaluates parsed statements for one agent at a time."""

    def __init__(self, enums: dict[str, int] | None = None):
        self.enums = dict(enums or {})

    def run(self, statements: tuple, scope, agent: int):
        """Evaluate every statement for `agent`; the value of the last one (EMPTY if none)."""
        env = AgentVariables(scope, agent)
        result = EMPTY
        for statement in statements:
            result = self.value(statement, env)
        return result

    def value(self, node, env: AgentVariables):
        kind = type(node)
        if kind is Literal:
            return node.value
        if kind is Name:
            if node.name in self.enums:
                return float(self.enums[node.name])
            return env.read(node.name)
        if kind is Binary:
            return self.binary(node, env)
        if kind is Compare:
            return self.comparison(node, env)
        if kind is Unary:
            return self.unary(node, env)
        if kind is Ternary:
            condition = self.value(node.condition, env)
            if condition is EMPTY:
                raise ScriptRuntimeError("Any::cast failed because it is empty")
            chosen = node.then if _as_double(condition) != 0.0 else node.otherwise
            return self.value(chosen, env)
        return self.assign(node, env)

    def unary(self, node: Unary, env):
        value = self.value(node.operand, env)
        if _is_number(value):
            number = float(value)
            if node.op == "-":
                return -number
            if node.op == "~":
                if number > float(_INT64_MAX) or number < float(_INT64_MIN):
                    raise ScriptRuntimeError("Number out of range for bitwise operation")
                return float(~int(number))
            return float(not number)
        if type(value) is str:
            raise ScriptRuntimeError("Invalid operator for std::string")
        raise ScriptRuntimeError("ExprUnaryArithmetic: undefined")

    def binary(self, node: Binary, env):
        left = self.value(node.left, env)
        right = self.value(node.right, env)
        op = node.op
        if left is EMPTY:
            raise ScriptRuntimeError(f"The left operand of the operator [{op}] is not initialized")
        if right is EMPTY:
            raise ScriptRuntimeError(f"The right operand of the operator [{op}] is not initialized")
        if _is_number(left) and _is_number(right):
            lv, rv = float(left), float(right)
            if op == "+":
                return lv + rv
            if op == "-":
                return lv - rv
            if op == "*":
                return lv * rv
            if op == "/":
                if rv == 0.0:
                    return math.copysign(math.inf, lv) * math.copysign(1.0, rv) if lv else math.nan
                return lv / rv
            if op in _BITS:
                try:
                    li, ri = _as_int64(left), _as_int64(right)
                except ScriptRuntimeError:
                    raise ScriptRuntimeError("Binary operators are not allowed if one of the "
                                             "operands is not an integer") from None
                return float(li & ri if op == "&" else li | ri if op == "|" else li ^ ri)
            if op in ("&&", "||"):
                try:
                    lb, rb = as_bool(left), as_bool(right)
                except ScriptRuntimeError:
                    raise ScriptRuntimeError("Logic operators are not allowed if one of the "
                                             "operands is not castable to bool") from None
                return float(lb or rb) if op == "||" else float(lb and rb)
            raise ScriptRuntimeError("Operation not permitted")
        if type(left) is str and type(right) is str and op == "+":
            return left + right
        if op == ".." and (type(left) is str or type(right) is str):
            return to_string(left) + to_string(right)
        raise ScriptRuntimeError("Operation not permitted")

    def comparison(self, node: Compare, env):
        left = self.value(node.operands[0], env)
        lv: float | bytes   # two strings compare as bytes, like BT.CPP's std::string
        rv: float | bytes
        for i, op in enumerate(node.ops):
            right = self.value(node.operands[i + 1], env)
            if left is EMPTY:
                raise ScriptRuntimeError(f"The left operand of the operator [{op}] is not initialized")
            if right is EMPTY:
                raise ScriptRuntimeError(f"The right operand of the operator [{op}] is not initialized")
            if _is_number(left) and _is_number(right):
                lv, rv = float(left), float(right)
            elif type(left) is str and type(right) is str:
                lv, rv = left.encode(), right.encode()
            elif type(left) is str:
                lv, rv = _string_to_double(left, self.enums), float(right)
            else:
                lv, rv = float(left), _string_to_double(right, self.enums)
            if not _compare(op, lv, rv):
                return 0.0
            left = right
        return 1.0

    def assign(self, node: Assign, env: AgentVariables):
        scope, agent = env.scope, env.agent
        entry = scope.find(node.name)
        if entry is None:
            if node.op != ":=":
                raise ScriptRuntimeError(f"The blackboard entry [{node.name}] doesn't exist, yet. "
                                         "If you want to create a new one, use the operator [:=] "
                                         "instead of [=]")
            entry = scope.entry(node.name)
        value = self.value(node.value, env)
        if value is EMPTY:
            raise ScriptRuntimeError(f"The right operand of the operator [{node.op}] is not "
                                     "initialized")
        current = entry_value(entry, agent)
        n_agents = scope.n_agents
        if node.op in (":=", "="):
            new = self._converted(entry, current, value, node.name)
        else:
            if current is EMPTY:
                raise ScriptRuntimeError(f"The left operand of the operator [{node.op}] is not "
                                         "initialized")
            if _is_number(value):
                if not _is_number(current):
                    raise ScriptRuntimeError("This Assignment operator can't be used with a "
                                             "non-numeric type")
                lv, rv = float(current), float(value)
                op = node.op
                result = lv + rv if op == "+=" else lv - rv if op == "-=" else lv * rv \
                    if op == "*=" else (lv / rv if rv != 0.0 else
                                        (math.copysign(math.inf, lv) * math.copysign(1.0, rv)
                                         if lv else math.nan))
                new = self._copy_into(current, result, node.name)
            elif node.op == "+=":
                new = self._copy_into(current, to_string(current) + value, node.name)
            else:
                raise ScriptRuntimeError("Operator not supported for strings")
        _store(entry, agent, new, n_agents)
        return entry_value(entry, agent)

    def _converted(self, entry, current, value, key: str):
        if entry.values is None and entry.literal is None:
            return value                          # the first value fixes the type
        if type(value) is str and type(current) is not str and entry.values is not None \
                and entry.values.dtype.kind != "O":
            declared = getattr(entry, "declared", None)
            if declared is not None:
                try:
                    return PortSpec(key, declared).parse(value)
                except PortValueError as exc:
                    raise ScriptRuntimeError(str(exc)) from None
            number = _string_to_double(value, self.enums)
            if entry.values.dtype.kind == "f":
                return number
            raise ScriptRuntimeError(f"entry [{key}] holds integers; BT.CPP would turn it into a "
                                     "double here, the engine keeps one type per key")
        return self._copy_into(current, value, key)

    @staticmethod
    def _copy_into(current, value, key: str):
        if current is EMPTY:
            return value
        if type(current) is type(value) or (type(current) is str and type(value) is str):
            return value
        if _is_number(current) and _is_number(value):
            if type(current) is int:
                try:
                    return _as_int64(value)
                except ScriptRuntimeError:
                    raise ScriptRuntimeError(f"Error assigning a value to entry [{key}]: the "
                                             f"double {value!r} can't be converted to an "
                                             "integer") from None
            return float(value)
        raise ScriptRuntimeError(f"Error assigning a value to entry [{key}]: a "
                                 f"{'string' if type(value) is str else 'number'} can't be "
                                 f"stored into a {'string' if type(current) is str else 'number'} "
                                 "entry")


@dataclass(frozen=True)
class Script:
    """A parsed script with its source, ready to run per agent."""

    source: str
    statements: tuple

    def run(self, evaluator: Evaluator, scope, agent: int, where: str):
        try:
            return evaluator.run(self.statements, scope, agent)
        except ScriptRuntimeError as exc:
            raise EngineError(f"{where}: error in script [{self.source}] for agent {agent}: "
                              f"{exc}") from None


def compile_script(source: str) -> Script:
    return Script(source=source, statements=parse_script(source))
