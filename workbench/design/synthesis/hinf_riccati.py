"""H-infinity state feedback by the Riccati equation: the central gain at a fixed gamma and
the minimum achievable gamma, independent of any LMI (Sec. 4.1.4 of Jiang, Lin & Song 2019).

For ``x' = A x + B u + Bw w``, ``z = Cz x + Dz u`` (``R = Dz'Dz > 0``, ``S = Cz'Dz``) a gain
``u = K x`` with ``||T_zw||_inf < gamma`` exists iff the H-infinity Riccati equation

``A'P + PA + Cz'Cz + gamma^-2 P Bw Bw' P - (PB + S) R^-1 (B'P + S') = 0``

has a stabilising solution ``P >= 0`` (Doyle, Glover, Khargonekar & Francis 1989, the
full-information case); the central gain is ``K = -R^-1 (B'P + S')``. It is a CARE with the
indefinite input weight ``diag(R, -gamma^2 I)`` on ``[B, Bw]``, solved by
:func:`scipy.linalg.solve_continuous_are`. The minimum gamma (the infimum, not attained) is
found by bisection on that existence test (:func:`hinf_gamma_opt`); for the paper's chain it
is 85.5981080446 (40-digit reference in ``tests/test_synthesis_stress.py``).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla

from .checks import hinf_norm
from .scaling import balancing

#: Largest relative residual of the H-inf Riccati equation accepted as "a solution exists".
RESIDUAL_RTOL = 1e-8

__all__ = ["hinf_riccati_central", "hinf_gamma_opt", "hinf_central_riccati_residual"]


def hinf_central_riccati_residual(A, B, Bw, Cz, Dz, P, gamma) -> float:
    """Relative residual of the H-infinity Riccati equation at ``P`` (``P = gamma X^-1``).

    ``A'P + PA + Cz'Cz + gamma^-2 P Bw Bw' P - (PB + S) R^-1 (B'P + S')`` with
    ``R = Dz'Dz``, ``S = Cz'Dz``; Frobenius norm over the sum of the terms' norms.
    """
    R = Dz.T @ Dz
    S = Cz.T @ Dz
    G = P @ B + S
    terms = [A.T @ P, P @ A, Cz.T @ Cz, (P @ Bw) @ (Bw.T @ P) / gamma**2, G @ np.linalg.solve(R, G.T)]
    res = terms[0] + terms[1] + terms[2] + terms[3] - terms[4]
    scale = sum(float(np.linalg.norm(t)) for t in terms)
    return float(np.linalg.norm(res)) / max(scale, np.finfo(float).tiny)


def hinf_riccati_central(A, B, Bw, Cz, Dz, gamma: float):
    """Central gain at ``gamma`` from the H-infinity Riccati equation.

    Returns
    -------
    tuple (K, P) or None
        None if there is no stabilising ``P >= 0`` at this gamma (then no gain achieves
        ``||T_zw||_inf < gamma``), else the gain (``u = K x``) and ``P``.
    """
    n, m = B.shape
    nw = Bw.shape[1]
    # balanced coordinates x = T x~ (T diagonal, powers of two): gamma and K T are invariant,
    # the CARE's accuracy is not (a badly scaled copy passes the test below gamma_opt)
    T = balancing(A)
    t = np.diag(T)
    A, B, Bw, Cz = A * (1.0 / t)[:, None] * t[None, :], B / t[:, None], Bw / t[:, None], Cz * t[None, :]
    R = Dz.T @ Dz
    S = Cz.T @ Dz
    Baug = np.hstack([B, Bw])
    Raug = sla.block_diag(R, -(gamma**2) * np.eye(nw))
    Saug = np.hstack([S, np.zeros((n, nw))])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            P = sla.solve_continuous_are(A, Baug, Cz.T @ Cz, Raug, s=Saug)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(P)):
        return None
    P = 0.5 * (P + P.T)
    ev = np.linalg.eigvalsh(P)
    if ev[0] < -1e-9 * max(1.0, abs(float(ev[-1]))):
        return None
    if hinf_central_riccati_residual(A, B, Bw, Cz, Dz, P, gamma) > RESIDUAL_RTOL:
        return None
    K = -np.linalg.solve(R, B.T @ P + S.T)
    if not np.max(np.linalg.eigvals(A + B @ K).real) < 0:
        return None
    # back to the given coordinates: K = K~ T^-1, P = T^-T P~ T^-1
    return K / t[None, :], P / t[:, None] / t[None, :]


def hinf_gamma_opt(A, B, Bw, Cz, Dz, *, rtol: float = 1e-9) -> float:
    """Minimum achievable ``||T_zw||_inf`` over state feedbacks, by bisection on gamma.

    The upper end is the independent norm (:func:`~workbench.design.synthesis.checks.hinf_norm`)
    of the closed loop with the ``gamma = inf`` (LQR) gain; each step tests the existence of a
    stabilising ``P >= 0`` (:func:`hinf_riccati_central`). The result is an upper bound of the
    infimum within ``rtol`` (relative). ``inf`` if ``(A, B)`` is not stabilisable; ``nan`` if
    the Riccati test fails even at 2^20 times an achieved norm (too ill-conditioned to decide).
    """
    R = Dz.T @ Dz
    S = Cz.T @ Dz
    try:
        P0 = sla.solve_continuous_are(A, B, Cz.T @ Cz, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return float("inf")
    K0 = -np.linalg.solve(R, B.T @ P0 + S.T)
    nz, nw = Cz.shape[0], Bw.shape[1]
    hi = hinf_norm(A + B @ K0, Bw, Cz + Dz @ K0, np.zeros((nz, nw)))
    if not np.isfinite(hi):
        return float("inf")
    hi *= 1.0 + 1e-6
    for _ in range(20):
        if hinf_riccati_central(A, B, Bw, Cz, Dz, hi) is not None:
            break
        hi *= 2.0
    else:
        return float("nan")  # the Riccati test fails even far above an achieved norm
    lo = 0.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if hinf_riccati_central(A, B, Bw, Cz, Dz, mid) is None:
            lo = mid
        else:
            hi = mid
    return float(hi)
