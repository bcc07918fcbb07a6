"""Translate CasADi SX Functions into sympy expressions (for LaTeX and cross-checks).

The translation walks the Function's instruction list (the same algorithm CasADi's code
generator emits), so the sympy expression is exactly the derived CasADi expression, not a
second derivation.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import casadi as ca
import sympy as sp

from ..errors import ModelError

__all__ = ["to_sympy", "trig_normal_form", "latex_of"]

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
