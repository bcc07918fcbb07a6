"""LaTeX of the derived linearization (``workbench inspect --latex``)."""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from ..errors import ConfigError
from .airframe import Airframe
from .helicopter import HeliModel
from .linearization import FeedbackLinearization
from .symbolic import latex_of, to_sympy, trig_normal_form

__all__ = ["drift_expressions", "write_drift_latex"]


def drift_expressions(fl: FeedbackLinearization):
    """The derived f_Pe (3) and f_psi_e as sympy expressions in the paper's notation.

    The CasADi expressions are translated instruction by instruction (``to_sympy``) and
    brought to a normal form in ``S_a = sin a``, ``C_a = cos a``. Used by
    ``workbench inspect --latex``; compare with Eqs. (15) and (17) (docs/paper-notes.md#item-3: the
    paper's f_psi_e also contains the M_theta term that here belongs to u_psi).
    """
    xi_syms = sp.symbols(r"x y z u v w phi theta psi p q r T_m \dot{T}_m")
    ref_syms = [sp.Symbol(f"{a}_d{s}") for s in ("", "'", "''", "'''", "^{(4)}") for a in "xyz"]
    ref_syms += [sp.Symbol(r"\psi_d"), sp.Symbol(r"\dot{\psi}_d"), sp.Symbol(r"\ddot{\psi}_d")]
    f_P, f_psi = to_sympy(fl.drift, [xi_syms, ref_syms])
    angles = xi_syms[6:9]
    T_syms = xi_syms[12:14]
    f_P = sp.Matrix([sp.collect(sp.expand(trig_normal_form(e, angles)), T_syms) for e in f_P])
    f_psi = trig_normal_form(f_psi[0], angles)
    return f_P, f_psi


def write_drift_latex(airframe: Airframe, path: str | Path) -> Path:
    """Write f_Pe (Eq. 15) and f_psi_e (Eq. 17) as derived for ``airframe`` to ``path``.

    The file is a standalone LaTeX document (``amsmath``) with one equation per entry.
    """
    fl = FeedbackLinearization(HeliModel(airframe, flapping=False))
    f_P, f_psi = drift_expressions(fl)
    name = airframe.name.replace("_", r"\_")
    parts = [
        r"\documentclass{article}",
        r"\usepackage{amsmath}",
        r"\begin{document}",
        rf"\section*{{Derived drifts for airframe \texttt{{{name}}}}}",
        r"Derived by CasADi differentiation (Sec.~2.1 of Jiang, Lin \& Song 2019);"
        r" $S_a = \sin a$, $C_a = \cos a$. $f_{\psi e}$ is the pure drift: the paper's Eq.~(17)"
        r" adds the $M_\theta$ term $S_\phi M_\theta / C_\theta$ to it.",
    ]
    for axis, e in zip("xyz", f_P):
        parts += [r"\begin{multline*}", rf"f_{{Pe,{axis}}} = {latex_of(e)}", r"\end{multline*}"]
    parts += [r"\begin{equation*}", rf"f_{{\psi e}} = {latex_of(f_psi)}", r"\end{equation*}", r"\end{document}", ""]
    path = Path(path)
    try:
        path.write_text("\n".join(parts), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot write LaTeX: {exc.strerror}", file=str(path)) from exc
    return path
