"""A whitelist parser for the expression strings of user-defined references.

A study file may describe a reference trajectory by expressions in the time ``t``, e.g.
``x: "20*(1 - cos(2*pi*t/23))"``. Such text comes from a file, so it is never handed to
``eval``, ``exec``, ``compile``, :func:`sympy.sympify` or :func:`sympy.parse_expr` (which
evaluate Python). Instead it is parsed by :func:`ast.parse` (``mode="eval"``, which only
*parses*) and the syntax tree is walked node by node; each allowed node is translated
directly into the corresponding sympy object. Any other node is refused with a
:class:`~workbench.errors.ConfigError` that names the file, the key, what was found and
what is allowed.

The grammar
-----------
* numbers: integer and decimal literals (``3``, ``0.25``, ``1e-3``); no complex, no
  booleans, no strings;
* the name ``t`` (time, s; a real sympy symbol, :data:`T`) and the constants ``pi`` and
  ``e``;
* unary ``+`` and ``-``; binary ``+``, ``-``, ``*``, ``/`` and ``**`` (``^`` is refused
  with a hint, because in Python it is XOR);
* calls, with positional arguments only, of the functions in :data:`FUNCTIONS`:
  ``sin cos tan exp log sqrt tanh abs`` (one argument), ``min max`` (two or more) and
  ``step`` (one argument).

``step(a)`` is the Heaviside step with ``step(0) = 0``: 1 for ``a > 0``, else 0, i.e.
``sympy.Heaviside(a, 0)``. It is the only way to write a switch, e.g. Eq. (39) of Jiang,
Lin & Song (2019) is ``step(t - 7)*20*(1 - cos(2*pi*(t - 7)/23))`` for ``x_d``. Its
derivative is the classical one (zero on both sides of the jump; the Dirac impulse at the
jump is dropped when translated to CasADi, see :mod:`workbench.simulation.references`).

Limits
------
* at most :data:`MAX_LENGTH` (1000) characters;
* at most :data:`MAX_DEPTH` (40) nested operations or calls;
* a power of two numbers is evaluated in double precision and must be a finite real
  number; every number in the result must be a finite real double (``1/0``, ``log(0)``,
  ``sqrt(-1)``, ``1e400`` are refused).

The limits bound the text, not the cost of differentiating it four times; a study file
is the user's own input and the result is checked, not sandboxed further.
"""

from __future__ import annotations

import ast
import math
import numbers
from collections.abc import Callable
from fractions import Fraction

import sympy as sp

from ..errors import ConfigError

__all__ = [
    "CONSTANTS",
    "FUNCTIONS",
    "MAX_DEPTH",
    "MAX_LENGTH",
    "T",
    "allowed_summary",
    "exact_number",
    "parse_expression",
]

#: The time symbol of every reference expression (real, so that ``abs`` and ``sqrt``
#: differentiate to real expressions).
T = sp.Symbol("t", real=True)

#: Longest accepted expression (characters).
MAX_LENGTH = 1000

#: Deepest accepted nesting of operations and calls.
MAX_DEPTH = 40


def exact_number(value: float) -> sp.Rational:
    """The double ``value`` as an exact sympy Rational (``0.3`` -> ``3/10``).

    A small-denominator fraction is used when it rounds back to the same double, else the
    exact binary value; either way ``float(exact_number(v)) == v``. Exact numbers keep
    sympy from folding ``2 pi (t - 7)/23`` into rounded decimal coefficients.
    """
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"not a finite number: {value!r}")
    if value.is_integer():
        return sp.Integer(int(value))
    frac = Fraction(value).limit_denominator(10**6)
    if float(frac) == value:
        return sp.Rational(frac.numerator, frac.denominator)
    exact = Fraction(value)
    return sp.Rational(exact.numerator, exact.denominator)


def _step(arg: sp.Expr) -> sp.Expr:
    """Heaviside step with value 0 at 0 (agrees with ``if_else(a > 0, 1, 0)``)."""
    return sp.Heaviside(arg, 0)


#: The whitelisted functions: name -> (sympy constructor, minimum, maximum arguments).
FUNCTIONS: dict[str, tuple[Callable[..., sp.Expr], int, int | None]] = {
    "sin": (sp.sin, 1, 1),
    "cos": (sp.cos, 1, 1),
    "tan": (sp.tan, 1, 1),
    "exp": (sp.exp, 1, 1),
    "log": (sp.log, 1, 1),
    "sqrt": (sp.sqrt, 1, 1),
    "tanh": (sp.tanh, 1, 1),
    "abs": (sp.Abs, 1, 1),
    "min": (sp.Min, 2, None),
    "max": (sp.Max, 2, None),
    "step": (_step, 1, 1),
}

#: The whitelisted names other than functions.
CONSTANTS: dict[str, sp.Expr] = {"t": T, "pi": sp.pi, "e": sp.E}

_BINARY = {
    ast.Add: ("+", lambda a, b: a + b),
    ast.Sub: ("-", lambda a, b: a - b),
    ast.Mult: ("*", lambda a, b: a * b),
    ast.Div: ("/", lambda a, b: a / b),
    ast.Pow: ("**", None),  # handled by _power
}
_UNARY = {ast.UAdd: lambda a: a, ast.USub: lambda a: -a}

_OPERATOR_SPELLING = {
    ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.BitXor: "^", ast.BitAnd: "&",
    ast.BitOr: "|", ast.LShift: "<<", ast.RShift: ">>", ast.Invert: "~", ast.Not: "not",
}


def allowed_summary() -> str:
    """One sentence listing what an expression may contain (used in error messages)."""
    funcs = ", ".join(FUNCTIONS)
    return (
        "allowed: numbers, the names t, pi, e, unary + -, binary + - * / **, "
        f"and calls (positional arguments only) of the functions {funcs}"
    )


def _describe(node: ast.AST, text: str) -> str:
    """A short human description of a refused syntax node, with its source text."""
    segment = ast.get_source_segment(text, node) or ""
    if len(segment) > 40:
        segment = segment[:37] + "..."
    kinds = {
        ast.Attribute: "attribute access",
        ast.Subscript: "subscript",
        ast.List: "list display",
        ast.Tuple: "tuple",
        ast.Set: "set display",
        ast.Dict: "dict display",
        ast.Lambda: "lambda",
        ast.ListComp: "list comprehension",
        ast.SetComp: "set comprehension",
        ast.DictComp: "dict comprehension",
        ast.GeneratorExp: "generator expression",
        ast.IfExp: "conditional expression",
        ast.Compare: "comparison",
        ast.BoolOp: "boolean operator",
        ast.NamedExpr: "assignment expression",
        ast.Starred: "starred argument",
        ast.JoinedStr: "f-string",
        ast.Await: "await",
        ast.Yield: "yield",
        ast.YieldFrom: "yield",
    }
    kind = kinds.get(type(node), type(node).__name__)
    if isinstance(node, ast.Attribute):
        kind = f"attribute access '.{node.attr}'"
    return f"{kind} {segment!r}" if segment else kind


class _Parser:
    """Walks one ``ast.Expression`` and builds the sympy expression bottom-up."""

    def __init__(self, text: str, source: str, key: str):
        self.text = text
        self.source = source
        self.key = key

    def fail(self, what: str, node: ast.AST | None = None) -> ConfigError:
        where = ""
        if node is not None and getattr(node, "col_offset", None) is not None:
            where = f" (column {node.col_offset + 1})"
        return ConfigError(
            f"invalid expression {self._quoted()}: {what}{where}; {allowed_summary()}",
            file=self.source,
            key=self.key,
        )

    def _quoted(self) -> str:
        text = self.text if len(self.text) <= 80 else self.text[:77] + "..."
        return repr(text)

    # ------------------------------------------------------------------ walk
    def build(self, node: ast.AST, depth: int) -> sp.Expr:
        if depth > MAX_DEPTH:
            raise self.fail(f"nesting deeper than {MAX_DEPTH} levels is not allowed", node)

        if isinstance(node, ast.Constant):
            return self._number(node)

        if isinstance(node, ast.Name):
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            if node.id in FUNCTIONS:
                raise self.fail(f"function '{node.id}' must be called, e.g. {node.id}(t)", node)
            raise self.fail(
                f"name {node.id!r} is not allowed (allowed names: t, pi, e)", node
            )

        if isinstance(node, ast.UnaryOp):
            op = _UNARY.get(type(node.op))
            if op is None:
                spelling = _OPERATOR_SPELLING.get(type(node.op), type(node.op).__name__)
                raise self.fail(f"unary operator {spelling!r} is not allowed", node)
            return op(self.build(node.operand, depth + 1))

        if isinstance(node, ast.BinOp):
            entry = _BINARY.get(type(node.op))
            if entry is None:
                spelling = _OPERATOR_SPELLING.get(type(node.op), type(node.op).__name__)
                hint = " (use ** for powers)" if isinstance(node.op, ast.BitXor) else ""
                raise self.fail(f"operator {spelling!r} is not allowed{hint}", node)
            left = self.build(node.left, depth + 1)
            right = self.build(node.right, depth + 1)
            if isinstance(node.op, ast.Pow):
                return self._power(left, right, node)
            return entry[1](left, right)

        if isinstance(node, ast.Call):
            return self._call(node, depth)

        raise self.fail(f"{_describe(node, self.text)} is not allowed", node)

    def _number(self, node: ast.Constant) -> sp.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            if isinstance(value, str):
                found = f"string {value!r}"
            elif isinstance(value, bool):
                found = f"boolean {value!r}"
            else:
                found = f"{type(value).__name__} constant {value!r}"
            raise self.fail(f"{found} is not allowed", node)
        try:
            as_float = float(value)
        except OverflowError:
            raise self.fail("number too large for a double", node) from None
        if not math.isfinite(as_float):
            raise self.fail(f"number {value!r} is not finite", node)
        if isinstance(value, int):
            return sp.Integer(value)
        return exact_number(as_float)

    def _power(self, base: sp.Expr, exponent: sp.Expr, node: ast.AST) -> sp.Expr:
        # sympy evaluates a power of two exact numbers exactly (9**9**9 would not finish):
        # evaluate number ** number in double precision instead.
        if base.is_number and exponent.is_number:
            try:
                value = float(base) ** float(exponent)
            except (OverflowError, ZeroDivisionError, TypeError, ValueError) as exc:
                raise self.fail(f"the power {base} ** {exponent} is not a finite number "
                                f"({type(exc).__name__})", node) from None
            if isinstance(value, complex) or not math.isfinite(value):
                raise self.fail(f"the power {base} ** {exponent} is not a finite real number",
                                node)
            return exact_number(value)
        return base**exponent

    def _call(self, node: ast.Call, depth: int) -> sp.Expr:
        func = node.func
        if not isinstance(func, ast.Name):
            raise self.fail(f"call of {_describe(func, self.text)} is not allowed", node)
        name = func.id
        if name not in FUNCTIONS:
            raise self.fail(
                f"name {name!r} is not allowed: {name!r} is not a whitelisted function", node
            )
        if node.keywords:
            raise self.fail(f"keyword arguments in the call of {name!r} are not allowed", node)
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                raise self.fail(f"starred arguments in the call of {name!r} are not allowed",
                                arg)
        constructor, lo, hi = FUNCTIONS[name]
        n = len(node.args)
        if n < lo or (hi is not None and n > hi):
            expected = f"{lo}" if lo == hi else f"at least {lo}"
            raise self.fail(f"{name}() takes {expected} argument(s), found {n}", node)
        args = [self.build(a, depth + 1) for a in node.args]
        return constructor(*args)


def _check_result(expr: sp.Expr, parser: _Parser) -> None:
    """Every atom is t, pi, e or a number, and every constant subexpression is a finite
    real double (``exp(1000)``, ``1/0``, ``log(0)``, ``sqrt(-1)`` are refused)."""
    for atom in expr.atoms():
        if atom == T or atom in (sp.pi, sp.E):
            continue
        if isinstance(atom, sp.Number) and atom.is_finite and atom.is_real:
            continue
        raise parser.fail(f"the expression evaluates to a non-finite or non-real value ({atom})")
    for node in sp.preorder_traversal(expr):
        if node.is_number:
            try:
                value = float(node)
            except (TypeError, ValueError, OverflowError):
                value = math.nan
            if not math.isfinite(value):
                raise parser.fail(
                    f"the constant {node} is not a finite real number in double precision"
                )


def parse_expression(
    text: str | float,
    *,
    source: str = "<expressions>",
    key: str = "expression",
) -> sp.Expr:
    """Parse one expression in ``t`` through the whitelist and return it as sympy.

    Parameters
    ----------
    text : str or real number
        The expression (see the module docstring for the grammar). A plain int or float
        (as YAML reads ``x: 0``) is accepted as a constant.
    source : str, optional
        File name used in error messages.
    key : str, optional
        Dotted key path used in error messages, e.g. ``scenario.reference.x``.

    Returns
    -------
    sympy.Expr
        An expression whose only free symbol is :data:`T` (or none).

    Raises
    ------
    ConfigError
        On a syntax error (with its column), a refused construct (naming it and listing
        what is allowed), an input over :data:`MAX_LENGTH` characters or nested deeper
        than :data:`MAX_DEPTH`, or a non-finite / non-real constant.
    """
    if isinstance(text, bool) or not isinstance(text, (str, numbers.Real)):
        raise ConfigError(
            f"expected an expression string in t (or a number), found "
            f"{type(text).__name__} {text!r:.60}",
            file=source,
            key=key,
        )
    if not isinstance(text, str):
        try:
            value = float(text)
        except OverflowError:
            value = math.inf
        if not math.isfinite(value):
            raise ConfigError(f"expected a finite number, found {value!r}", file=source, key=key)
        return sp.Integer(int(text)) if isinstance(text, numbers.Integral) else exact_number(value)

    if len(text) > MAX_LENGTH:
        raise ConfigError(
            f"expression too long: {len(text)} characters, at most {MAX_LENGTH} allowed",
            file=source,
            key=key,
        )
    if not text.strip():
        raise ConfigError("empty expression; expected an expression in t", file=source, key=key)
    # Leading blanks would be an "unexpected indent"; columns refer to the stripped text,
    # which is the text quoted in every message.
    text = text.strip()
    parser = _Parser(text, source, key)
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        column = f" at column {exc.offset}" if exc.offset else ""
        line = f" line {exc.lineno}," if exc.lineno and exc.lineno > 1 else ""
        raise ConfigError(
            f"syntax error in expression {parser._quoted()}:{line}{column}: {exc.msg}",
            file=source,
            key=key,
        ) from None
    except (ValueError, RecursionError, MemoryError) as exc:  # null bytes, parser limits
        raise ConfigError(
            f"cannot parse expression {parser._quoted()}: {exc}", file=source, key=key
        ) from None
    expr = parser.build(tree.body, 0)
    _check_result(expr, parser)
    return expr
