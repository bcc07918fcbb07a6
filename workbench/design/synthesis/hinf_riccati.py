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

import time
import warnings

import numpy as np
import scipy.linalg as sla

from .checks import closed_loop_eigenvalues, hinf_norm, synthesis_failure
from .result import GainResult
from .scaling import balancing

__all__ = [
    "hinf_riccati_central", "hinf_gamma_opt", "hinf_central_riccati_residual", "check_gamma_min",
    "riccati_fallback",
]

_METHOD = "hinf_lmi"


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


def hinf_riccati_central(A, B, Bw, Cz, Dz, gamma: float, *, certify: bool = True):
    """Central gain at ``gamma`` from the H-infinity Riccati equation.

    Returns
    -------
    tuple (K, P) or None
        None if there is no stabilising ``P >= 0`` at this gamma (then no gain achieves
        ``||T_zw||_inf < gamma``) or the central gain's independent norm is not below gamma;
        else the gain (``u = K x``) and ``P``.
    """
    n = B.shape[0]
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
    K = -np.linalg.solve(R, B.T @ P + S.T)
    if not np.max(np.linalg.eigvals(A + B @ K).real) < 0:
        return None
    # the certificate (``certify``): the gain's independent norm (slycot) is below gamma
    # (1e-6 slack for round-off). Near the optimum the CARE is nearly singular; a badly scaled
    # copy of a problem passed the other tests at 2/3 of gamma_opt
    if certify and not hinf_norm(A + B @ K, Bw, Cz + Dz @ K, np.zeros((Cz.shape[0], nw))) <= (1 + 1e-6) * gamma:
        return None
    # back to the given coordinates: K = K~ T^-1, P = T^-T P~ T^-1
    return K / t[None, :], P / t[:, None] / t[None, :]


def hinf_gamma_opt(A, B, Bw, Cz, Dz, *, rtol: float = 1e-9) -> float:
    """Minimum achievable ``||T_zw||_inf`` over state feedbacks, by bisection on gamma.

    The upper end is the independent norm (:func:`~workbench.design.synthesis.checks.hinf_norm`)
    of the closed loop with the ``gamma = inf`` (LQR) gain; each step tests the existence of a
    stabilising ``P >= 0`` (:func:`hinf_riccati_central`), first without the norm
    certificate; if the central gain at the result does not achieve it, the bisection is
    redone above it with the certificate at every step. The result is an upper bound of the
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
    g = _bisect(A, B, Bw, Cz, Dz, 0.0, hi, rtol, certify=False)  # cheap: CARE, P >= 0, Hurwitz
    if hinf_riccati_central(A, B, Bw, Cz, Dz, g) is not None:
        return g
    return _bisect(A, B, Bw, Cz, Dz, g, hi, rtol, certify=True)  # each step checked by the norm


def _bisect(A, B, Bw, Cz, Dz, lo, hi, rtol, *, certify):
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if hinf_riccati_central(A, B, Bw, Cz, Dz, mid, certify=certify) is None:
            lo = mid
        else:
            hi = mid
    return float(hi)


def check_gamma_min(res, gamma_opt, norm_rtol, solver):
    """The LMI's minimum gamma must agree with the Riccati bisection's (``norm_rtol``)."""
    res.info["gamma_opt_riccati"] = gamma_opt
    gmin = res.info["gamma_min"]
    if not abs(gmin - gamma_opt) <= norm_rtol * gamma_opt:
        raise synthesis_failure(
            _METHOD, "LMI gamma_min = Riccati minimum gamma", gmin,
            f"the LMI's minimum {gmin:.6g} is not the minimum achievable gamma {gamma_opt:.6g}",
            solver=solver, status=res.solver_status,
        )


def riccati_fallback(A, B, Bw, Cz, Dz, gamma, gamma_opt, backoff, norm_rtol, failures, first, t0):
    """The central gain from the H-inf Riccati equation when every LMI attempt failed,
    checked by the independent norm; else a refusal naming every failed attempt."""
    nz, nw = Cz.shape[0], Bw.shape[1]
    g = gamma if gamma is not None else backoff * gamma_opt
    sol = hinf_riccati_central(A, B, Bw, Cz, Dz, g) if np.isfinite(g) else None
    achieved = float("inf")
    if sol is not None:
        K, P = sol
        achieved = hinf_norm(A + B @ K, Bw, Cz + Dz @ K, np.zeros((nz, nw)))
        ok = achieved <= (1.0 + norm_rtol) * g if gamma is not None else abs(achieved - gamma_opt) <= norm_rtol * gamma_opt
        if ok:
            note = ("the LMI failed in every coordinates tried (" + "; ".join(failures) + "); the gain is "
                    "the central Riccati solution at gamma, its norm checked independently")
            info = {"P": P, "central_riccati_residual_rel": hinf_central_riccati_residual(A, B, Bw, Cz, Dz, P, g),
                    "lmi_failures": failures, "gamma_opt_riccati": gamma_opt, "time_s": time.perf_counter() - t0}
            if gamma is None:
                info.update(gamma_min=gamma_opt, backoff=backoff)
            return GainResult(K=K, method="hinf_riccati", closed_loop_eigenvalues=closed_loop_eigenvalues(A, B, K),
                              gamma=g, achieved_hinf_norm=achieved, solver="scipy.linalg.solve_continuous_are",
                              solver_status="ok", info=info, note=note)
    raise synthesis_failure(
        _METHOD, first.check, first.value,
        "the LMI failed in every coordinates tried (" + "; ".join(failures) + ") and the Riccati "
        f"central gain at gamma = {g:.6g} does not reach it (achieved {achieved:.6g}); the problem is "
        "ill-conditioned: reduce the spread of the weights Q, R in the design file, or raise gamma",
        solver=first.solver, status=first.status,
    )
