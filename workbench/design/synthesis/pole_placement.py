"""Pole placement for the nominal gain, Sec. 4.1.1 of Jiang, Lin & Song (2019).

The paper places ``(-1, -4, -15, -30)`` on each axis of the position error system (29)
and ``(-15, -30)`` on the yaw error system (30), printing
``K_Pe = -[1800 I, 2430 I, 679 I, 50 I]`` and ``K_psi = -[450, 45]``: for the integrator
chain the gain entries are the coefficients of the desired characteristic polynomial,
``(s + 1)(s + 4)(s + 15)(s + 30) = s^4 + 50 s^3 + 679 s^2 + 2430 s + 1800`` and
``(s + 15)(s + 30) = s^2 + 45 s + 450``.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ...errors import DesignError
from .checks import as_matrix, check_square, closed_loop_eigenvalues, synthesis_failure
from .result import GainResult

__all__ = ["place_poles"]


def _pole_mismatch(achieved: np.ndarray, wanted: np.ndarray) -> float:
    """Largest distance between requested and achieved poles after optimal matching."""
    if wanted.size == 0:
        return 0.0
    cost = np.abs(achieved[:, None] - wanted[None, :])
    r, c = linear_sum_assignment(cost)
    return float(np.max(cost[r, c]))


def place_poles(A: Any, B: Any, poles: Any, *, rtol: float = 1e-6) -> GainResult:
    """State-feedback gain placing the eigenvalues of ``A + B K`` at ``poles``.

    Uses :func:`control.place` (scipy's Kautz-Nichols / Tits-Yang robust placement) and
    returns ``K = -place(A, B, poles)`` (the convention ``u = K x``). Single-input problems
    with a pole repeated more often than ``rank(B)`` (which ``place`` rejects) fall back to
    :func:`control.acker`.

    Parameters
    ----------
    A : array_like, shape (n, n)
        E.g. ``A_Pe`` of Eq. (29) (12 states, order ``e_P1, e_P2, e_P3, e_P4``) or
        ``A_psi_e = [[0, 1], [0, 0]]`` of Eq. (30).
    B : array_like, shape (n, m)
        E.g. ``B_Pe = [0; 0; 0; I3]`` or ``B_psi_e = [0, 1]'``.
    poles : array_like, shape (n,)
        Requested closed-loop eigenvalues; complex ones in conjugate pairs. Poles in the
        closed right half plane are placed as requested (the result records the
        eigenvalues and ``result.is_stable`` is False; a verifier elsewhere flags them).
    rtol : float
        The characteristic polynomial of ``A + B K`` must match the requested one, each
        coefficient to ``rtol`` relative to the same coefficient of ``prod(s + |p_j|)``
        (eigenvalues of a repeated pole are too sensitive to compare; their distance after
        optimal matching is reported in ``info["pole_error"]``).

    Returns
    -------
    GainResult
        ``method="pole_placement"``, ``solver="control.place"`` (or ``"control.acker"``);
        ``info`` holds ``"requested_poles"``, ``"pole_error"`` (the largest matched
        distance), ``"warnings"`` (e.g. scipy's "convergence was not reached" for repeated
        poles, which concerns the robustness optimisation, not the placement) and
        ``"time_s"``.

    Raises
    ------
    DesignError
        Wrong shapes, or poles not closed under conjugation.
    SynthesisError
        The placement failed (e.g. an uncontrollable pair) or missed the poles.

    Examples
    --------
    Sec. 4.1.1, yaw system (30):

    >>> r = place_poles([[0, 1], [0, 0]], [[0], [1]], [-15, -30])
    >>> r.K.round(9).tolist()
    [[-450.0, -45.0]]
    """
    import control as ct

    t0 = time.perf_counter()
    A = check_square("A", A)
    n = A.shape[0]
    B = as_matrix("B", B, rows=n, rows_what=f"n = {n} rows like A")
    p = np.atleast_1d(np.asarray(poles, dtype=complex)).ravel()
    if p.size != n:
        raise DesignError(f"poles must have n = {n} entries like A, found {p.size}")
    if not np.all(np.isfinite(p)):
        raise DesignError("poles must be finite")
    if _pole_mismatch(np.conj(p), p) > 1e-12 * max(1.0, float(np.max(np.abs(p)))):
        raise DesignError("complex poles must come in conjugate pairs")
    wanted = p.real.astype(float) if np.all(p.imag == 0) else p

    solver = "control.place"
    caught: list[str] = []
    try:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            try:
                Kp = np.asarray(ct.place(A, B, wanted), dtype=float)
            except ValueError as exc:
                # scipy's place rejects a pole repeated more often than rank(B)
                if B.shape[1] == 1 and "rank" in str(exc).lower():
                    solver = "control.acker"
                    Kp = np.asarray(ct.acker(A, B, wanted), dtype=float)
                else:
                    raise
            caught = [str(x.message) for x in w]
    except Exception as exc:  # place/acker failure: uncontrollable pair, bad poles ...
        rank = int(np.linalg.matrix_rank(B))
        vals, counts = np.unique(np.round(p, 12), return_counts=True)
        if np.any(counts > rank):
            pole = complex(vals[np.argmax(counts)])
            pole_txt = f"{pole.real:g}" if pole.imag == 0 else f"{pole:g}"
            raise synthesis_failure(
                "pole_placement", "pole multiplicity <= rank(B)",
                f"pole {pole_txt} requested {int(np.max(counts))} times, rank(B) = {rank}",
                "control.place (scipy) places a pole at most rank(B) times and control.acker "
                "takes one input only; request distinct poles, or per-axis poles (one chain's "
                "worth) for a chain system",
                solver=solver, status="error",
            ) from exc
        raise synthesis_failure(
            "pole_placement", "placement", f"{type(exc).__name__}: {exc}",
            "the pair (A, B) must be controllable for arbitrary placement; check B and "
            "the requested poles", solver=solver, status="error",
        ) from exc
    K = -np.atleast_2d(Kp)
    ev = closed_loop_eigenvalues(A, B, K)
    err = _pole_mismatch(ev, p)
    # The check is on the characteristic polynomial, not on the eigenvalues: a k-fold pole
    # is a k-th root of round-off (the eigenvalues of the exact gain for (-2) x 4 scatter by
    # ~4e-4), while the polynomial's coefficients are well defined. Coefficient i is compared
    # relative to coefficient i of prod(s + |p_j|), which bounds it.
    cerr = float(np.max(np.abs(np.poly(A + B @ K) - np.poly(p).real) / np.abs(np.poly(-np.abs(p)))))
    tol = rtol
    if not np.isfinite(cerr) or cerr > tol:
        raise synthesis_failure(
            "pole_placement", "characteristic polynomial of A + B K = requested", cerr,
            f"the coefficients of det(sI - A - B K) differ from those of the requested poles by "
            f"{cerr:.3g} (relative) > {tol:.3g}; the pair (A, B) is nearly uncontrollable or the "
            "placement ill-conditioned: request slower or distinct poles",
            solver=solver, status="inaccurate",
        )
    return GainResult(
        K=K,
        method="pole_placement",
        closed_loop_eigenvalues=ev,
        solver=solver,
        solver_status="ok",
        info={
            "requested_poles": p,
            "pole_error": err,
            "charpoly_error_rel": cerr,
            "warnings": caught,
            "time_s": time.perf_counter() - t0,
        },
    )
