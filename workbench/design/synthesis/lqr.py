"""Linear-quadratic regulator gains, by Riccati equation and by LMI.

The cost is ``J = int (x' Q x + u' R u + 2 x' N u) dt``; the optimal input is ``u = K x``
with ``K = -R^-1 (B' P + N')`` and ``P`` the stabilising solution of

``A' P + P A + Q - (P B + N) R^-1 (B' P + N') = 0``.

:func:`lqr_riccati` solves the Riccati equation (python-control / slycot);
:func:`lqr_lmi` solves the same problem as a semidefinite program, *independently*, so the
two can check each other. Both apply to the error systems (29)-(30) of Jiang, Lin & Song
(2019) as alternatives to the paper's pole placement (Remark 5: "the design of nominal
controller K x can be implemented based on many control theories").
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Any

import numpy as np
import scipy.linalg as sla

from ...errors import DesignError, SynthesisError
from .checks import (
    as_matrix,
    check_positive_definite,
    check_square,
    check_symmetric,
    closed_loop_eigenvalues,
    decoupled_blocks,
    max_eig_sym,
    solve_sdp,
    synthesis_failure,
    unstabilisable_modes,
)
from .result import GainResult
from .scaling import balancing, congruence

__all__ = ["lqr_riccati", "lqr_lmi", "lqr_lmi_matrix", "riccati_residual"]


def _validate(A, B, Q, R, N):
    A = check_square("A", A)
    n = A.shape[0]
    B = as_matrix("B", B, rows=n, rows_what=f"n = {n} rows like A")
    m = B.shape[1]
    Q = check_symmetric(
        "Q", as_matrix("Q", Q, rows=n, cols=n, rows_what=f"n = {n} rows like A",
                       cols_what=f"n = {n} columns like A")
    )
    R = check_positive_definite(
        "R", as_matrix("R", R, rows=m, cols=m, rows_what=f"m = {m} rows like the columns of B",
                       cols_what=f"m = {m} columns like B")
    )
    if N is None:
        N = np.zeros((n, m))
    N = as_matrix("N", N, rows=n, cols=m, rows_what=f"n = {n} rows like A",
                  cols_what=f"m = {m} columns like B")
    if n == 0 or m == 0:
        raise DesignError(f"LQR needs n >= 1 states and m >= 1 inputs, found n = {n}, m = {m}")
    # the cost must be bounded below: Q - N R^-1 N' >= 0 (a negative eigenvalue rewards a state)
    Qe = Q - N @ np.linalg.solve(R, N.T) if np.any(N) else Q
    ev = np.linalg.eigvalsh(0.5 * (Qe + Qe.T))
    if ev[0] < -10 * n * np.finfo(float).eps * max(float(np.max(np.abs(ev))), np.finfo(float).tiny):
        what = "Q - N R^-1 N'" if np.any(N) else "Q"
        raise DesignError(
            f"{what} must be positive semidefinite, found eigenvalue {ev[0]:.6g} "
            f"(eigenvalues {np.array2string(ev, precision=4, separator=', ')})"
        )
    return A, B, Q, R, N


def _require_stabilisable(method: str, A, B, solver: str | None) -> None:
    bad = unstabilisable_modes(A, B)
    if bad.size:
        raise synthesis_failure(
            method, "(A, B) stabilisable", f"uncontrollable eigenvalues {np.round(bad, 6).tolist()}",
            "the pair (A, B) is not stabilisable: no gain can move these modes; change the "
            "actuation (B) or the model", solver=solver, status="not_attempted",
        )


def lqr_lmi_matrix(A, B, Q, R, N, P) -> np.ndarray:
    """The LQR LMI block ``[[A'P + P A + Q, P B + N], [B'P + N', R]]`` (must be ``>= 0``)."""
    return np.block([[A.T @ P + P @ A + Q, P @ B + N], [B.T @ P + N.T, R]])


def riccati_residual(A, B, Q, R, N, P) -> float:
    """Relative residual of the LQR Riccati equation at ``P``.

    ``||A'P + PA + Q - (PB + N) R^-1 (B'P + N')||_F`` divided by the sum of the norms of
    its terms.
    """
    S = P @ B + N
    terms = [A.T @ P, P @ A, Q, S @ np.linalg.solve(R, S.T)]
    res = terms[0] + terms[1] + terms[2] - terms[3]
    scale = sum(float(np.linalg.norm(t)) for t in terms)
    return float(np.linalg.norm(res)) / max(scale, np.finfo(float).tiny)


def _stability(method, ev, solver, status):
    if ev.size and not np.max(ev.real) < 0:
        raise synthesis_failure(
            method, "A + B K Hurwitz", f"max Re(eig) = {np.max(ev.real):.6g}",
            "the gain does not stabilise the plant; check that (A, B) is stabilisable and "
            "(Q, A) has no unobservable modes on the imaginary axis",
            solver=solver, status=status,
        )


#: Largest accepted relative residual of the Riccati equation (see :func:`riccati_residual`).
RICCATI_RTOL = 1e-9


def lqr_riccati(A: Any, B: Any, Q: Any, R: Any, N: Any | None = None) -> GainResult:
    """LQR gain from the algebraic Riccati equation (python-control :func:`control.lqr`).

    python-control is asked for its scipy solver: with a cross term given (even zero),
    its slycot path returned, on the 12-state chain with Q = kron(diag(1e7, 1e7, 1e6,
    1e4), I3), a P with relative residual 4e-4 and a gain 0.1 % off; scipy's solver gives
    2e-14 there. The residual is checked after every solve (``RICCATI_RTOL``).

    Parameters
    ----------
    A, B : array_like
        Plant, e.g. the position error system (29) (12 states) or the yaw system (30).
    Q : array_like, shape (n, n)
        Symmetric state weight.
    R : array_like, shape (m, m)
        Symmetric positive-definite input weight.
    N : array_like, shape (n, m), optional
        Cross weight (default zero).

    Returns
    -------
    GainResult
        ``K = -K_lqr`` (``u = K x``), ``method="lqr_riccati"``; ``info["P"]`` is the
        stabilising Riccati solution, ``info["riccati_residual_rel"]`` its relative
        residual.

    Raises
    ------
    DesignError
        Wrong shapes, ``Q`` not symmetric, ``R`` not positive definite.
    SynthesisError
        ``(A, B)`` not stabilisable, the Riccati solver failed, or the closed loop is not
        Hurwitz.
    """
    import control as ct

    method, solver = "lqr_riccati", "control.lqr"
    t0 = time.perf_counter()
    A, B, Q, R, N = _validate(A, B, Q, R, N)
    _require_stabilisable(method, A, B, solver)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            Kl, P, _E = ct.lqr(A, B, Q, R, N, method="scipy")
    except Exception as exc:
        raise synthesis_failure(
            method, "Riccati solve", f"{type(exc).__name__}: {exc}",
            "no stabilising Riccati solution; check that (Q, A) has no unobservable modes "
            "on the imaginary axis", solver=solver, status="error",
        ) from exc
    K = -np.asarray(Kl, dtype=float)
    P = np.asarray(P, dtype=float)
    ev = closed_loop_eigenvalues(A, B, K)
    _stability(method, ev, solver, "ok")
    residual = riccati_residual(A, B, Q, R, N, P)
    note = None
    if not residual <= RICCATI_RTOL:
        # an ill-conditioned equation (a nearly uncontrollable mode, weights over many
        # decades): solve it in balanced coordinates and refine by Newton steps, keep the best
        P2, residual2 = _refined(A, B, Q, R, N, P)
        if residual2 < residual:
            note = (f"the Riccati solution had relative residual {residual:.3g}; refined "
                    f"(balanced coordinates, Newton steps) to {residual2:.3g}")
            P, residual = P2, residual2
            K = -np.linalg.solve(R, B.T @ P + N.T)
            ev = closed_loop_eigenvalues(A, B, K)
            _stability(method, ev, solver, "ok")
    if not residual <= RICCATI_RTOL:
        raise synthesis_failure(
            method, "Riccati residual", f"relative residual {residual:.3g} > {RICCATI_RTOL:g}, ||P|| = {np.linalg.norm(P, 2):.3g}",
            "the Riccati equation is too ill-conditioned to solve to the tolerance (the relative "
            f"residual is the relative error of the gain, measured); {_cause(A, B, Q, R)}",
            solver=solver, status="inaccurate",
        )
    return GainResult(
        K=K, method=method, closed_loop_eigenvalues=ev, solver=solver, solver_status="ok",
        info={"P": P, "riccati_residual_rel": residual, "time_s": time.perf_counter() - t0}, note=note,
    )


def _cause(A, B, Q, R) -> str:
    """What makes an LQR problem ill-conditioned, and what to change in the design file."""
    ev, V = np.linalg.eig(A.T)  # left eigenvectors: |w' B| small = nearly uncontrollable
    reach = np.linalg.norm(V.conj().T @ B, axis=1) / np.maximum(np.linalg.norm(V, axis=0), 1e-300)
    reach = reach / max(float(np.linalg.norm(B, 2)), 1e-300)
    i = int(np.argmin(reach))
    spread = [float(np.max(e) / max(np.min(e), 1e-300)) for e in (np.linalg.eigvalsh(R),)]
    qev = np.abs(np.linalg.eigvalsh(Q))
    qspread = float(np.max(qev) / max(np.min(qev[qev > 0]) if np.any(qev > 0) else 1.0, 1e-300))
    parts = []
    if reach[i] < 1e-3:
        parts.append(f"the mode at {complex(ev[i]):.4g} is nearly uncontrollable (|w' B| / ||B|| = "
                     f"{reach[i]:.2g} for its left eigenvector w): change the actuation or the model")
    if max(spread[0], qspread) > 1e8:
        parts.append(f"the weights span {np.log10(max(spread[0], qspread)):.0f} decades: bring Q and R "
                     "closer in the design file")
    return "; ".join(parts) or "rescale the weights Q, R in the design file"


def _refined(A, B, Q, R, N, P):
    """``P`` refined: the CARE in balanced coordinates, then up to two Newton-Kleinman steps
    (a Lyapunov solve each); the candidate with the smallest residual (given coordinates)."""
    best = (P, riccati_residual(A, B, Q, R, N, P))
    cands = []
    t = np.diag(balancing(A))
    try:
        Pb = sla.solve_continuous_are(A * (1.0 / t)[:, None] * t[None, :], B / t[:, None],
                                      Q * t[:, None] * t[None, :], R, s=N * t[:, None])
        cands.append(Pb / t[:, None] / t[None, :])
    except (np.linalg.LinAlgError, ValueError):
        pass
    for Pc in [P] + cands:
        for _ in range(3):
            Pc = 0.5 * (Pc + Pc.T)
            r = riccati_residual(A, B, Q, R, N, Pc)
            if r < best[1]:
                best = (Pc, r)
            K = np.linalg.solve(R, B.T @ Pc + N.T)
            Ak = A - B @ K
            if not np.max(np.linalg.eigvals(Ak).real) < 0:
                break
            Pc = sla.solve_continuous_lyapunov(Ak.T, -(Q + K.T @ R @ K - N @ K - K.T @ N.T))
    return best


def _solve_block(A, B, Q, R, N, solver, solver_options, scale):
    """One decoupled block: maximise trace(P) s.t. the LQR LMI, in scaled coordinates.

    Returns P in the block's original coordinates and the solve records.
    """
    import cvxpy as cp

    n, m = B.shape
    # homogeneity: (Q, R, N) -> (Q, R, N)/c gives P/c and the same K
    c = max(float(np.max(np.abs(Q))), float(np.max(np.abs(R))), float(np.max(np.abs(N))), 1e-300)
    Qc, Rc, Nc = Q / c, R / c, N / c
    T = np.eye(n)
    records = []
    P = None
    for _pass in range(2 if scale else 1):
        Ti = np.linalg.inv(T)
        As, Bs, Qs, Ns = Ti @ A @ T, Ti @ B, T.T @ Qc @ T, T.T @ Nc
        Ps = cp.Variable((n, n), symmetric=True)
        L = cp.bmat([[As.T @ Ps + Ps @ As + Qs, Ps @ Bs + Ns], [Bs.T @ Ps + Ns.T, Rc]])
        prob = cp.Problem(cp.Maximize(cp.trace(Ps)), [0.5 * (L + L.T) >> 0])
        rec = solve_sdp(prob, solver, solver_options, "lqr_lmi")
        rec["scaling"] = np.diag(T).copy()
        records.append(rec)
        if rec["status"] not in ("optimal", "optimal_inaccurate"):
            return None, records
        P = c * (Ti.T @ Ps.value @ Ti)
        P = 0.5 * (P + P.T)
        # x = T x~ with T = diag(1 / sqrt(P_ii)): the scaled P~ has unit diagonal
        d = np.diag(P)
        good = d > 1e-12 * max(float(np.max(np.abs(d))), 1e-300)
        t = np.ones(n)
        t[good] = 1.0 / np.sqrt(d[good] / c)
        T = np.diag(t)
    return P, records


def lqr_lmi(
    A: Any,
    B: Any,
    Q: Any,
    R: Any,
    N: Any | None = None,
    *,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
    decompose: bool = True,
    scale: bool = True,
    rtol: float = 1e-6,
) -> GainResult:
    """LQR gain from a semidefinite program (cvxpy), independent of any Riccati solver.

    Solves

    ``maximise trace(P)  s.t.  [[A'P + P A + Q, P B + N], [B'P + N', R]] >= 0``.

    By a Schur complement (``R > 0``) the constraint is the Riccati inequality
    ``A'P + PA + Q - (PB + N) R^-1 (B'P + N') >= 0``, whose feasible set has the stabilising
    Riccati solution as its largest element (Willems 1971), so the optimum is the LQR ``P``
    and ``K = -R^-1 (B' P + N')``.

    Conditioning (measured, see ``tests/test_synthesis.py``): the problem is split into
    decoupled blocks (``decompose``; Eq. (29) is three identical axes), each block is
    normalised by the largest weight and solved twice -- the second time in coordinates
    ``x = T x~``, ``T = diag(P_ii)^-1/2`` from the first pass, so the scaled ``P~`` has unit
    diagonal (``scale``). Clarabel runs with tolerances 1e-10.

    Parameters
    ----------
    A, B, Q, R, N
        As :func:`lqr_riccati`.
    solver : str
        cvxpy solver name (default ``"CLARABEL"``).
    solver_options : dict, optional
        Passed to the solver (override the default Clarabel tolerances).
    decompose, scale : bool
        See above; both on by default.
    rtol : float
        Tolerances of the a-posteriori checks: the recomputed LMI's most negative
        eigenvalue must be ``>= -rtol * ||LMI||`` and the Riccati residual ``<= rtol``
        (relative).

    Returns
    -------
    GainResult
        ``method="lqr_lmi"``; ``lmi_residual`` is the largest eigenvalue of ``-LMI(P)``
        (``<= 0`` up to round-off) and ``info`` holds ``"P"``, ``"p_min_eig"``,
        ``"riccati_residual_rel"``, ``"blocks"``, ``"passes"`` (status, iterations, time and
        scaling of every solve) and ``"time_s"``.

    Raises
    ------
    DesignError
        Wrong shapes, ``Q`` not symmetric, ``R`` not positive definite.
    SynthesisError
        ``(A, B)`` not stabilisable, solver status not optimal, or a failed check.
    """
    method = "lqr_lmi"
    t0 = time.perf_counter()
    A, B, Q, R, N = _validate(A, B, Q, R, N)
    _require_stabilisable(method, A, B, solver)
    args = (A, B, Q, R, N, solver, solver_options, decompose, scale, rtol)
    try:
        res = _lmi_attempt(*args, T=None)
    except SynthesisError as exc:
        if exc.status == "user_limit":
            raise  # the caller's own iteration limit: not a numerical failure to rescue
        first = exc
    else:
        res.info["time_s"] = time.perf_counter() - t0
        return res
    # the LMI failed in the given coordinates: balanced ones, then the Riccati solution's
    failures = [f"given coordinates: {first.check} ({first.status})"]
    try:
        ric = lqr_riccati(A, B, Q, R, N)
    except SynthesisError as exc:
        ric, ric_error = None, exc
    candidates = [("balanced", balancing(A))]
    if ric is not None:
        L = congruence(np.asarray(ric.info["P"]))
        if L is not None:
            candidates.append(("riccati", np.linalg.inv(L).T))  # T' P T = I
    for name, T in candidates:
        try:
            res = _lmi_attempt(*args, T=T)
        except SynthesisError as exc:
            failures.append(f"{name} coordinates: {exc.check} ({exc.status})")
            continue
        res.info.update(coordinates=name, time_s=time.perf_counter() - t0)
        return dataclasses.replace(res, note=f"the LMI failed in the given coordinates ({failures[0]}); "
                                   f"solved in {name} coordinates and checked in the given ones")
    if ric is None:
        raise synthesis_failure(
            method, first.check, first.value,
            "the LMI failed in every coordinates tried (" + "; ".join(failures) + ") and so did the "
            f"Riccati equation ({ric_error.check}): {ric_error.hint}", solver=solver, status=first.status,
        )
    info = dict(ric.info, lmi_failures=failures, time_s=time.perf_counter() - t0)
    return dataclasses.replace(
        ric, info=info, note="the LMI failed in every coordinates tried (" + "; ".join(failures)
        + "); the gain is the Riccati solution, its residual checked")


def _lmi_attempt(A, B, Q, R, N, solver, solver_options, decompose, scale, rtol, *, T):
    """One LMI solve in coordinates ``x = T x~`` (None: the given ones), checked in the given ones."""
    method = "lqr_lmi"
    A0, B0, Q0, N0 = A, B, Q, N
    if T is not None:
        Ti = np.linalg.inv(T)
        A, B, Q, N = Ti @ A @ T, Ti @ B, T.T @ Q @ T, T.T @ N
        decompose = decompose and np.count_nonzero(T - np.diag(np.diag(T))) == 0
    n, m = B.shape
    if decompose:
        blocks = decoupled_blocks(n, m, [("xx", A), ("xx", Q), ("xu", B), ("xu", N), ("uu", R)])
    else:
        blocks = [{"x": np.arange(n), "u": np.arange(m)}]
    P = np.zeros((n, n))
    passes = []
    status = "optimal"
    for blk in blocks:
        ix, iu = blk["x"], blk["u"]
        if iu.size == 0:
            # states no input reaches (stable, by the pre-check): K does not depend on
            # them; their P block is the Lyapunov solution A'P + PA + Q = 0
            Ab, Qb = A[np.ix_(ix, ix)], Q[np.ix_(ix, ix)]
            P[np.ix_(ix, ix)] = sla.solve_continuous_lyapunov(Ab.T, -Qb)
            continue
        Pb, recs = _solve_block(
            A[np.ix_(ix, ix)], B[np.ix_(ix, iu)], Q[np.ix_(ix, ix)], R[np.ix_(iu, iu)],
            N[np.ix_(ix, iu)], solver, solver_options, scale,
        )
        passes.extend({"states": ix.tolist(), **r} for r in recs)
        st = recs[-1]["status"]
        if Pb is None:
            hint = {
                "infeasible": "no P satisfies the Riccati inequality; check Q, R, N "
                "(Q - N R^-1 N' should be positive semidefinite)",
                "unbounded": "trace(P) is unbounded: (A, B) is not stabilisable or an "
                "unstable mode is not penalised",
            }.get(st.split("_")[0], "the solver did not converge: raise its iteration limit "
                  "(solver_options={'max_iter': ...}), or use solver: riccati in the design file")
            raise synthesis_failure(method, "solver status", st, hint, solver=solver, status=st)
        if st != "optimal":
            status = st
        P[np.ix_(ix, ix)] = Pb
    P = 0.5 * (P + P.T)
    if T is not None:  # back to the given coordinates: P = T^-T P~ T^-1
        A, B, Q, N = A0, B0, Q0, N0
        P = Ti.T @ P @ Ti
        P = 0.5 * (P + P.T)
    K = -np.linalg.solve(R, B.T @ P + N.T)

    # --- a-posteriori checks with the extracted numbers, original coordinates
    L = lqr_lmi_matrix(A, B, Q, R, N, P)
    lnorm = max(float(np.linalg.norm(L, 2)), np.finfo(float).tiny)
    residual = max_eig_sym(-L)
    if residual > rtol * lnorm:
        raise synthesis_failure(
            method, "LMI >= 0 (recomputed)", residual / lnorm,
            "the solver's P violates the LMI; use solver: riccati in the design file",
            solver=solver, status=status,
        )
    ric = riccati_residual(A, B, Q, R, N, P)
    if ric > rtol:
        raise synthesis_failure(
            method, "Riccati residual (optimality)", ric,
            "the LMI optimum is not the Riccati solution to the tolerance; use solver: riccati "
            "in the design file", solver=solver, status=status,
        )
    ev = closed_loop_eigenvalues(A, B, K)
    _stability(method, ev, solver, status)
    return GainResult(
        K=K, method=method, closed_loop_eigenvalues=ev, lmi_residual=residual,
        solver=solver, solver_status=status,
        info={
            "P": P,
            "p_min_eig": float(np.linalg.eigvalsh(P)[0]),
            "lmi_residual_rel": residual / lnorm,
            "lmi_tol_rel": rtol,
            "riccati_residual_rel": ric,
            "blocks": [b["x"].tolist() for b in blocks],
            "passes": passes,
            "coordinates": "given" if T is None else "scaled",
        },
    )
