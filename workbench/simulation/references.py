"""Reference trajectories ``P_d(t)``, ``psi_d(t)`` and their derivatives, as CasADi Functions.

The controllers of Jiang, Lin & Song (2019) need the reference and its derivatives: the
error coordinates e_P1..e_P4 of Eqs. (12)-(15) use ``P_d`` to ``P_d'''`` and the drift
``f_Pe`` uses ``P_d''''``; the yaw errors of Eqs. (16)-(17) use ``psi_d`` to ``psi_d''``.
A reference is therefore one expression in ``t`` for each of ``x_d, y_d, z_d, psi_d``,
differentiated by sympy (four times for position, twice for yaw), translated into CasADi
``SX`` and packed as the reference vector of :mod:`workbench.model.linearization`::

    ref = [P_d, P_d', P_d'', P_d''', P_d'''' (3 each, 15), psi_d, psi_d', psi_d''] (18)

Every reference is a :class:`SymbolicReference` (immutable), satisfying the
:class:`Reference` protocol. Constructors:

* :func:`figure_eight`: Eq. (39), the take-off and the "8-shape" of Sec. 4.2, literally
  (default) or with a smoothed switch (``smooth=tau``);
* :func:`hover`, :func:`step`;
* :func:`from_expressions`: expression strings from a study file, parsed by the whitelist
  parser :mod:`workbench.simulation.expressions` (never ``eval``/``sympify``).

Derivatives of piecewise references are the *classical* derivatives, branch by branch:
the derivative of a jump is zero on both sides and the Dirac impulse at the jump is
dropped (sympy's ``DiracDelta`` translates to 0). A step reference therefore has zero
derivatives although its true derivative is infinite at the step, and the tracking error
``e_P1`` jumps there; the literal Eq. (39) has a velocity jump at ``t = 7 s``
(docs/paper-notes.md#fact-reference-jump: 10 * 4 pi / 23 ~ 5.46 m/s in y) that no derivative entry reports.

Before a run, :mod:`workbench.simulation.reference_checks` evaluates a reference on the
sample grid and refuses non-finite values and accelerations the airframe cannot fly.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np
import sympy as sp

from ..config import check_real
from ..errors import ConfigError
from ..model.symbolic import sympy_to_casadi
from ..signals import REFERENCE
from .expressions import T, exact_number, parse_expression

__all__ = [
    "POSITION_ORDER",
    "REF_SIZE",
    "MAX_DERIVATIVE_NODES",
    "YAW_ORDER",
    "Reference",
    "SymbolicReference",
    "figure_eight",
    "from_expressions",
    "hover",
    "smoothstep9",
    "step",
]

REF_SIZE = len(REFERENCE)
#: Highest position derivative in ``ref`` (P_d'''' enters f_Pe, Eq. (15)).
POSITION_ORDER = 4
#: Highest yaw derivative in ``ref`` (psi_d'' enters f_psi_e, Eq. (17)).
YAW_ORDER = 2


@runtime_checkable
class Reference(Protocol):
    """What a simulation or controller needs from a reference trajectory."""

    name: str

    def function(self) -> ca.Function:
        """CasADi Function ``reference``: input ``t`` (scalar), output ``ref`` (18)."""
        ...

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        """``ref`` at ``t``: shape (18,) for a scalar, (len(t), 18) for an array."""
        ...


# --------------------------------------------------------------------------- the reference


def _as_expr(value) -> sp.Expr:
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return sp.Integer(int(value))
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        try:
            return exact_number(float(value))
        except ValueError:
            raise ConfigError(f"a reference component must be finite, found {value!r}") from None
    raise ConfigError(f"a reference component must be a sympy expression or a number, "
                      f"found {type(value).__name__}")


@dataclass(frozen=True)
class SymbolicReference:
    """A reference trajectory given by sympy expressions in :data:`workbench.simulation.expressions.T`.

    Parameters
    ----------
    name : str
        Short identifier (stated in results).
    x, y, z : sympy.Expr
        Desired position ``P_d(t)`` in the earth frame (NED, m; ``z`` down).
    psi : sympy.Expr
        Desired yaw ``psi_d(t)`` (rad).
    description : str
        One line for reports.
    parameters : tuple of (str, object)
        The constructor's settings, for provenance.

    Notes
    -----
    Derivatives are computed by sympy (:attr:`derivatives`) and translated once into one
    CasADi ``SX`` Function (:meth:`function`); :meth:`evaluate` calls that Function, so
    numbers and generated code agree.
    """

    name: str
    x: sp.Expr
    y: sp.Expr
    z: sp.Expr
    psi: sp.Expr = 0
    description: str = ""
    parameters: tuple[tuple[str, object], ...] = field(default=())

    def __post_init__(self):
        for comp in ("x", "y", "z", "psi"):
            expr = _as_expr(getattr(self, comp))
            extra = expr.free_symbols - {T}
            if extra:
                raise ConfigError(
                    f"reference component {comp} depends on {sorted(map(str, extra))}; "
                    "only t is allowed"
                )
            object.__setattr__(self, comp, expr)

    # ------------------------------------------------------------------ symbolic
    @cached_property
    def derivatives(self) -> tuple[tuple[sp.Expr, ...], ...]:
        """``((P_d, ..., P_d''''), (psi_d, psi_d', psi_d''))`` as sympy: 5 triples, 1 triple.

        Returns a pair ``(position, yaw)``: ``position[k]`` is the 3-tuple of the k-th
        derivative of ``(x_d, y_d, z_d)``, ``yaw[k]`` the k-th derivative of ``psi_d``.
        """
        pos = [(self.x, self.y, self.z)]
        for order in range(1, POSITION_ORDER + 1):
            pos.append(tuple(_bounded(sp.diff(c, T), n, order) for n, c in zip("xyz", pos[-1])))
        yaw = [self.psi]
        for order in range(1, YAW_ORDER + 1):
            yaw.append(_bounded(sp.diff(yaw[-1], T), "psi", order))
        return tuple(pos), tuple(yaw)

    @cached_property
    def _function(self) -> ca.Function:
        t = ca.SX.sym("t")
        pos, yaw = self.derivatives
        entries = [sympy_to_casadi(_as_expr(c), t, T) for triple in pos for c in triple]
        entries += [sympy_to_casadi(_as_expr(c), t, T) for c in yaw]
        ref = ca.vertcat(*entries)
        return ca.Function("reference", [t], [ref], ["t"], ["ref"])

    def function(self) -> ca.Function:
        """The CasADi Function ``reference``: ``t`` (scalar, s) -> ``ref`` (18).

        ``ref = [P_d, P_d', P_d'', P_d''', P_d'''', psi_d, psi_d', psi_d'']`` as in
        :func:`workbench.model.linearization.reference_vector`. Built over ``SX`` once and cached.
        """
        return self._function

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        """Evaluate ``ref`` through :meth:`function`.

        Parameters
        ----------
        t : float or 1-D array
            Time(s), s.

        Returns
        -------
        numpy.ndarray
            Shape (18,) for a scalar ``t``, (len(t), 18) for a 1-D array (``Function.map``).
        """
        ts = np.asarray(t, dtype=float)
        f = self._function
        if ts.ndim == 0:
            return np.asarray(f(float(ts))).reshape(REF_SIZE)
        if ts.ndim != 1:
            raise ConfigError(f"evaluate expects a scalar or a 1-D array of times, found "
                              f"shape {ts.shape}")
        if ts.size == 0:
            return np.zeros((0, REF_SIZE))
        out = f.map(ts.size)(ts.reshape(1, -1))
        return np.asarray(out).T.reshape(ts.size, REF_SIZE)

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """Same as :meth:`evaluate`."""
        return self.evaluate(t)

    def summary(self) -> dict:
        """Name, description, settings and the four expressions (strings), for reports."""
        return dict(self._summary)

    @cached_property
    def _summary(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "parameters": dict(self.parameters),
            "x": str(self.x),
            "y": str(self.y),
            "z": str(self.z),
            "psi": str(self.psi),
        }


# --------------------------------------------------------------------------- constructors


def _vector3(value, what: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None or arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what}: expected 3 finite numbers, found {value!r:.60}")
    return tuple(float(v) for v in arr)


def smoothstep9(s: sp.Expr) -> sp.Expr:
    """The order-9 smoothstep sigma(s): 0 for s <= 0, 1 for s >= 1, C^4 everywhere.

    ``sigma(s) = s^5 (126 - 420 s + 540 s^2 - 315 s^3 + 70 s^4)`` on [0, 1]; its first four
    derivatives vanish at both ends, so a function blended in by ``sigma`` keeps its first
    four derivatives continuous (the fifth jumps).
    """
    # Horner form: sympy distributes a number over a sum, so this keeps the cancellation
    # in ``126 - 420 s + ...`` local when s = (t - t_s)/tau
    poly = s**5 * (126 + s * (-420 + s * (540 + s * (-315 + 70 * s))))
    return sp.Piecewise((0, s <= 0), (poly, s < 1), (1, True))


def figure_eight(
    switch_time: float = 7.0,
    period: float = 23.0,
    x_amp: float = 20.0,
    y_amp: float = 10.0,
    climb: float = -7.0,
    climb_rate: float = 0.3,
    smooth: float | None = None,
) -> SymbolicReference:
    """The reference of Eq. (39): take-off, then an "8-shape", ``psi_d = 0``.

    With ``t_s = switch_time``, ``T = period``::

        t <= t_s:  P_d = [0, 0, climb (1 - exp(-climb_rate t))]
        t >  t_s:  P_d = [x_amp (1 - cos(2 pi (t - t_s)/T)),
                          y_amp sin(4 pi (t - t_s)/T),
                          climb (1 - exp(-climb_rate t))]

    The defaults are the paper's (7 s, 23 s, 20 m, 10 m, -7 m, 0.3 1/s). The derivatives
    are piecewise (``if_else(t <= t_s, ...)``): the position is continuous at ``t_s`` but
    the velocity jumps by ``y_amp 4 pi / T`` (5.46 m/s, docs/paper-notes.md#fact-reference-jump) in y, and higher
    derivatives jump too (``x_amp (2 pi/T)^2`` in x'', ...).

    Parameters
    ----------
    switch_time, period, x_amp, y_amp, climb, climb_rate : float
        As above (s, s, m, m, m, 1/s); ``period > 0``.
    smooth : float or None
        ``None`` (default): the paper's literal switch. A blend time ``tau > 0`` (s): the
        horizontal figure-8 is multiplied by ``sigma((t - t_s)/tau)``, the order-9
        smoothstep of :func:`smoothstep9`, so P_d and its derivatives up to order 4 are
        continuous everywhere. It equals Eq. (39) for ``t <= t_s`` and ``t >= t_s + tau``
        and blends in between (a workbench option; the paper does not smooth).

    Returns
    -------
    SymbolicReference
    """
    ts = check_real(switch_time, "figure_eight.switch_time")
    T_ = check_real(period, "figure_eight.period", positive=True)
    ax = check_real(x_amp, "figure_eight.x_amp")
    ay = check_real(y_amp, "figure_eight.y_amp")
    cz = check_real(climb, "figure_eight.climb")
    rate = check_real(climb_rate, "figure_eight.climb_rate")
    tau = check_real(smooth, "figure_eight.smooth", positive=True, allow_none=True)

    t = T
    tsn, Tn = exact_number(ts), exact_number(T_)
    x8 = exact_number(ax) * (1 - sp.cos(2 * sp.pi * (t - tsn) / Tn))
    y8 = exact_number(ay) * sp.sin(4 * sp.pi * (t - tsn) / Tn)
    z = exact_number(cz) * (1 - sp.exp(-exact_number(rate) * t))
    if tau is None:
        x = sp.Piecewise((0, t <= tsn), (x8, True))
        y = sp.Piecewise((0, t <= tsn), (y8, True))
        desc = f"Eq. (39): take-off then figure-8, literal switch at t = {ts:g} s"
    else:
        sigma = smoothstep9((t - tsn) / exact_number(tau))
        x = sigma * x8
        y = sigma * y8
        desc = ("Eq. (39) with the figure-8 blended in by an order-9 smoothstep over "
                f"[{ts:g}, {ts + tau:g}] s (C^4)")
    params = (
        ("switch_time", ts), ("period", T_), ("x_amp", ax), ("y_amp", ay),
        ("climb", cz), ("climb_rate", rate), ("smooth", tau),
    )
    name = "figure_eight" if tau is None else "figure_eight_smooth"
    return SymbolicReference(name, x, y, z, sp.Integer(0), desc, params)


def hover(position: Sequence[float] = (0.0, 0.0, 0.0), psi: float = 0.0) -> SymbolicReference:
    """Hold ``position`` (m, NED) and heading ``psi`` (rad); every derivative is zero.

    Parameters
    ----------
    position : 3 floats
    psi : float

    Returns
    -------
    SymbolicReference
    """
    p = _vector3(position, "hover.position")
    yaw = check_real(psi, "hover.psi")
    return SymbolicReference(
        "hover", exact_number(p[0]), exact_number(p[1]), exact_number(p[2]), exact_number(yaw),
        f"hover at {p}, psi = {yaw:g} rad", (("position", p), ("psi", yaw)),
    )


def step(
    at: float,
    position_before: Sequence[float],
    position_after: Sequence[float],
    psi: float = 0.0,
) -> SymbolicReference:
    """A position step at ``t = at``: ``position_before`` for ``t < at``, after for ``t >= at``.

    All derivatives in ``ref`` are zero (classical derivatives of a piecewise constant).
    The true derivative of a step is infinite at ``at``, so the tracking error ``e_P1``
    jumps by the step size there and a controller sees it as an initial-condition error.

    Parameters
    ----------
    at : float
        Step time, s.
    position_before, position_after : 3 floats
        m, NED.
    psi : float
        Constant heading, rad.

    Returns
    -------
    SymbolicReference
    """
    t0 = check_real(at, "step.at")
    before = _vector3(position_before, "step.position_before")
    after = _vector3(position_after, "step.position_after")
    yaw = check_real(psi, "step.psi")
    comps = [
        sp.Piecewise((exact_number(b), T < exact_number(t0)), (exact_number(a), True))
        for b, a in zip(before, after)
    ]
    return SymbolicReference(
        "step", *comps, exact_number(yaw),
        f"step from {before} to {after} at t = {t0:g} s",
        (("at", t0), ("position_before", before), ("position_after", after), ("psi", yaw)),
    )


def from_expressions(
    x: str | float,
    y: str | float,
    z: str | float,
    psi: str | float = "0",
    *,
    source: str = "<expressions>",
    key: str = "reference",
    name: str = "expressions",
) -> SymbolicReference:
    """A reference from four expression strings in ``t`` (a study file's ``reference``).

    Each string goes through the whitelist parser
    :func:`workbench.simulation.expressions.parse_expression` (``ast`` walk, no ``eval``/``sympify``),
    then sympy differentiates it (4 times for position, twice for yaw).

    Parameters
    ----------
    x, y, z : str or float
        ``x_d(t)``, ``y_d(t)``, ``z_d(t)`` (m, NED), e.g. ``"3*sin(t)"``.
    psi : str or float, optional
        ``psi_d(t)`` (rad), default ``"0"``.
    source : str, optional
        File name for error messages.
    key : str, optional
        Key path of the reference in that file; errors name ``{key}.x`` etc.
    name : str, optional
        Name of the reference.

    Returns
    -------
    SymbolicReference

    Raises
    ------
    ConfigError
        If an expression is refused by the whitelist, has a syntax error, or cannot be
        translated to CasADi (the message names ``source`` and the key).
    """
    texts = {"x": x, "y": y, "z": z, "psi": psi}
    exprs = {c: parse_expression(v, source=source, key=f"{key}.{c}") for c, v in texts.items()}
    ref = SymbolicReference(
        name, exprs["x"], exprs["y"], exprs["z"], exprs["psi"],
        "user-defined expressions", tuple((c, str(v)) for c, v in texts.items()),
    )
    # translate now, so that a failure names the file and key instead of surfacing later
    try:
        pos, yaw = ref.derivatives
    except ConfigError as exc:
        raise exc.located(source, key) from None
    tsym = ca.SX.sym("t")
    comps = ("x", "y", "z")
    for order, triple in enumerate(pos):
        for c, e in zip(comps, triple):
            _checked_translation(e, tsym, source, f"{key}.{c}", order)
    for order, e in enumerate(yaw):
        _checked_translation(e, tsym, source, f"{key}.psi", order)
    return ref


#: Largest derivative expression, in sympy nodes, that a reference may have. The built-in
#: references stay below 1000 (the smoothed figure-8's fourth derivative has 740); a product
#: of 35 sines has about 9e4 nodes at order 2 and hung sympy at order 4 (differentiation
#: grows the expression by the product rule), so the bound refuses it after order 2.
MAX_DERIVATIVE_NODES = 20_000


def _bounded(expr: sp.Expr, component: str, order: int) -> sp.Expr:
    """``expr`` if it has at most :data:`MAX_DERIVATIVE_NODES` nodes, else a ConfigError
    (counted lazily: the walk stops at the bound)."""
    for n, _ in enumerate(sp.preorder_traversal(expr), 1):
        if n > MAX_DERIVATIVE_NODES:
            top = POSITION_ORDER if component != "psi" else YAW_ORDER
            raise ConfigError(
                f"the derivative of order {order} of {component} has more than {MAX_DERIVATIVE_NODES} "
                "operations (differentiation grows a long product or composition by the product and "
                f"chain rules); expected a reference whose derivatives up to order {top} stay small: "
                "simplify the expression"
            )
    return expr


def _checked_translation(expr, tsym, source, key, order) -> None:
    try:
        sympy_to_casadi(_as_expr(expr), tsym, T)
    except ConfigError as exc:
        what = "the expression" if order == 0 else f"its derivative of order {order}"
        raise ConfigError(f"{what} cannot be used: {exc}", file=source, key=key) from None
