"""Translations between CasADi and sympy: CasADi SX Functions into sympy (for LaTeX and
cross-checks), and sympy expressions of the references into CasADi.

The translation walks the Function's instruction list (the same algorithm CasADi's code
generator emits), so the sympy expression is exactly the derived CasADi expression, not a
second derivation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import casadi as ca
import sympy as sp

from ..errors import ConfigError, ModelError

__all__ = ["to_sympy", "trig_normal_form", "latex_of", "sympy_to_casadi"]

_UNARY = {
    ca.OP_NEG: lambda a: -a,
    ca.OP_SIN: sp.sin,
    ca.OP_COS: sp.cos,
    ca.OP_TAN: sp.tan,
    ca.OP_ASIN: sp.asin,
    ca.OP_ACOS: sp.acos,
    ca.OP_ATAN: sp.atan,
    ca.OP_EXP: sp.exp,
    ca.OP_LOG: sp.log,
    ca.OP_SQRT: sp.sqrt,
    ca.OP_SQ: lambda a: a**2,
    ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_INV: lambda a: 1 / a,
    ca.OP_FABS: sp.Abs,
    ca.OP_SIGN: sp.sign,
    ca.OP_TANH: sp.tanh,
    ca.OP_SINH: sp.sinh,
    ca.OP_COSH: sp.cosh,
    ca.OP_ASSIGN: lambda a: a,
}
_BINARY = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b,
    ca.OP_POW: lambda a, b: a**b,
    ca.OP_CONSTPOW: lambda a, b: a**b,
    ca.OP_ATAN2: sp.atan2,
    ca.OP_HYPOT: lambda a, b: sp.sqrt(a**2 + b**2),
    ca.OP_FMIN: sp.Min,
    ca.OP_FMAX: sp.Max,
}


def _exact_number(value: float):
    """A float constant: an exact small-denominator rational where it is one, else Float."""
    frac = Fraction(value).limit_denominator(1000)
    if float(frac) == value:
        return sp.Rational(frac.numerator, frac.denominator)
    return sp.Float(value)


def _number(value: float):
    """A float constant as a small-denominator rational when it is one (to 1e-12 relative).

    Derived coefficients such as ``1/m`` or ``2/m`` come out of CasADi as rounded floats;
    a rational keeps the printed expressions exact and readable (``5/41`` for 1/8.2).
    Constants below 1e-12 in magnitude are rounding residue of exact cancellations and
    become 0.
    """
    value = float(value)
    if abs(value) < 1e-12:
        return sp.Integer(0)
    frac = Fraction(value).limit_denominator(100000)
    if abs(float(frac) - value) <= 1e-12 * abs(value):
        return sp.Rational(frac.numerator, frac.denominator)
    return sp.Float(value, 10)


def to_sympy(f: ca.Function, inputs: Sequence[Sequence[sp.Expr]]) -> list[sp.Matrix]:
    """Evaluate an SX ``casadi.Function`` on sympy symbols.

    Parameters
    ----------
    f : casadi.Function
        An SX Function (MX Functions are expanded first).
    inputs : sequence of sequences of sympy expressions
        One flat list per input, in CasADi's column-major non-zero order.

    Returns
    -------
    list of sympy.Matrix
        One dense matrix per output, shaped like the output.
    """
    if not f.is_a("SXFunction"):
        f = f.expand()
    if len(inputs) != f.n_in():
        raise ModelError(f"{f.name()} has {f.n_in()} inputs, {len(inputs)} given")
    work: dict[int, sp.Expr] = {}
    outs = [sp.zeros(f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
    out_sp = [f.sparsity_out(i) for i in range(f.n_out())]
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i = f.instruction_input(k)
        o = f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[o[0]] = inputs[i[0]][i[1]]
        elif op == ca.OP_OUTPUT:
            row, col = out_sp[o[0]].row()[o[1]], out_sp[o[0]].get_col()[o[1]]
            outs[o[0]][row, col] = work[i[0]]
        elif op == ca.OP_CONST:
            work[o[0]] = _exact_number(f.instruction_constant(k))
        elif op in _UNARY:
            work[o[0]] = _UNARY[op](work[i[0]])
        elif op in _BINARY:
            work[o[0]] = _BINARY[op](work[i[0]], work[i[1]])
        else:
            raise ModelError(f"{f.name()}: CasADi operation {op} has no sympy translation")
    return outs


def trig_normal_form(expr: sp.Expr, angles: Sequence[sp.Symbol]) -> sp.Expr:
    """A compact normal form of a rational function of sin/cos of ``angles``.

    ``sin`` and ``cos`` of each angle become symbols ``S_a``, ``C_a`` (the paper's notation),
    ``tan`` becomes ``S/C``, and the numerator is reduced modulo ``S_a^2 + C_a^2 = 1``
    (a Groebner basis reduction, fast and canonical, unlike ``trigsimp``).
    """
    expr = expr.xreplace({f: _number(f) for f in expr.atoms(sp.Float)})
    rep: dict = {}
    ideal = []
    order_s, order_c = [], []
    for a in angles:
        s_a, c_a = sp.symbols(f"S_{a.name} C_{a.name}")
        rep.update({sp.sin(a): s_a, sp.cos(a): c_a, sp.tan(a): s_a / c_a})
        ideal.append(s_a**2 + c_a**2 - 1)
        order_s.append(s_a)
        order_c.append(c_a)
    gens = order_s + order_c
    expr = sp.cancel(sp.together(expr.xreplace(rep)))
    for _ in range(2):
        num, den = sp.fraction(expr)
        rem = sp.reduced(sp.expand(num), ideal, *gens, order="lex")[1]
        expr = sp.cancel(rem / den)
    return expr


def latex_of(expr: sp.Expr) -> str:
    """LaTeX of an expression (numbers as printed by sympy)."""
    return sp.latex(expr)


# --------------------------------------------------------------------------- sympy -> CasADi

_SYMPY_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.tanh: ca.tanh,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
}


def _finite_constant(expr: sp.Expr) -> float:
    value = float(expr)
    if not math.isfinite(value):
        raise ConfigError(f"the reference contains the non-finite constant {expr}")
    return value


def sympy_to_casadi(expr: sp.Expr, t: ca.SX, symbol: sp.Symbol) -> ca.SX:
    """Translate a sympy expression in ``symbol`` into a CasADi ``SX`` expression in ``t``.

    Supported nodes: numbers, ``pi``, ``E``, the symbol, ``Add``, ``Mul``, ``Pow``, ``sin``,
    ``cos``, ``tan``, ``exp``, ``log``, ``tanh``, ``Abs``, ``sign``, ``Min``, ``Max``,
    ``Heaviside(a, H0)`` and ``Piecewise`` (both to ``casadi.if_else``), relations and
    ``And``/``Or``/``Not`` inside ``Piecewise`` conditions, and ``DiracDelta`` (to 0: the
    classical derivative of a jump; see the module docstring).

    Parameters
    ----------
    expr : sympy.Expr
        The expression, free in ``symbol`` only.
    t : casadi.SX
        The scalar CasADi symbol standing for ``symbol``.
    symbol : sympy.Symbol
        The sympy symbol ``t`` stands for (the references' time, :data:`workbench.simulation.expressions.T`).

    Returns
    -------
    casadi.SX

    Raises
    ------
    ConfigError
        For any other node (e.g. another symbol, an unevaluated ``Derivative``) or a
        non-finite constant.
    """
    memo: dict[sp.Basic, ca.SX] = {}

    def tr(e: sp.Basic) -> ca.SX:
        hit = memo.get(e)
        if hit is not None:
            return hit
        out = _translate(e)
        memo[e] = out
        return out

    def _translate(e: sp.Basic):
        if e == symbol:
            return t
        if isinstance(e, sp.Symbol):
            raise ConfigError(f"the reference depends on the symbol {e}; only {symbol} allowed")
        if isinstance(e, (sp.Number, sp.NumberSymbol)):
            return ca.SX(_finite_constant(e))
        if e is sp.true or e is sp.false:
            return ca.SX(1.0 if e is sp.true else 0.0)
        if isinstance(e, sp.Add):
            acc = tr(e.args[0])
            for a in e.args[1:]:
                acc = acc + tr(a)
            return acc
        if isinstance(e, sp.Mul):
            acc = tr(e.args[0])
            for a in e.args[1:]:
                acc = acc * tr(a)
            return acc
        if isinstance(e, sp.Pow):
            base, exponent = e.args
            if exponent == -1:
                return 1.0 / tr(base)
            if exponent == sp.Rational(1, 2):
                return ca.sqrt(tr(base))
            if exponent.is_Number:
                return tr(base) ** _finite_constant(exponent)
            return tr(base) ** tr(exponent)
        func = getattr(e, "func", None)
        if func in _SYMPY_UNARY:
            return _SYMPY_UNARY[func](tr(e.args[0]))
        if isinstance(e, (sp.Min, sp.Max)):
            op = ca.fmin if isinstance(e, sp.Min) else ca.fmax
            acc = tr(e.args[0])
            for a in e.args[1:]:
                acc = op(acc, tr(a))
            return acc
        if isinstance(e, sp.Heaviside):
            arg = tr(e.args[0])
            h0 = tr(e.args[1]) if len(e.args) > 1 else ca.SX(0.5)
            return ca.if_else(arg > 0, 1.0, ca.if_else(arg < 0, 0.0, h0))
        if isinstance(e, sp.DiracDelta):
            return ca.SX(0.0)
        if isinstance(e, sp.Piecewise):
            pieces = list(e.args)
            acc = ca.SX(math.nan)  # sympy: undefined where no condition holds
            for value, cond in reversed(pieces):
                if cond is sp.true:
                    acc = tr(value)
                else:
                    acc = ca.if_else(tr(cond), tr(value), acc)
            return acc
        if isinstance(e, sp.core.relational.Relational):
            a, b = tr(e.lhs), tr(e.rhs)
            ops = {
                sp.StrictLessThan: lambda: a < b,
                sp.LessThan: lambda: a <= b,
                sp.StrictGreaterThan: lambda: a > b,
                sp.GreaterThan: lambda: a >= b,
                sp.Equality: lambda: a == b,
                sp.Unequality: lambda: a != b,
            }
            if type(e) in ops:
                return ops[type(e)]()
        if isinstance(e, sp.And):
            return ca.logic_and(tr(e.args[0]), tr(sp.And(*e.args[1:]))) if len(e.args) > 1 \
                else tr(e.args[0])
        if isinstance(e, sp.Or):
            return ca.logic_or(tr(e.args[0]), tr(sp.Or(*e.args[1:]))) if len(e.args) > 1 \
                else tr(e.args[0])
        if isinstance(e, sp.Not):
            return ca.logic_not(tr(e.args[0]))
        raise ConfigError(
            f"cannot translate {type(e).__name__} ({e}) of a reference into CasADi; supported: "
            "numbers, t, +, *, **, sin, cos, tan, exp, log, sqrt, tanh, Abs, sign, Min, Max, "
            "Heaviside, Piecewise"
        )

    if not isinstance(expr, sp.Basic):
        raise ConfigError(f"expected a sympy expression, found {type(expr).__name__}")
    return tr(expr)
