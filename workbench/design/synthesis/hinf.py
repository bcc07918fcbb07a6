"""H-infinity state feedback by the bounded-real-lemma LMI, Sec. 4.1.4 of Jiang, Lin &
Song (2019).

Plant ``x' = A x + B u + Bw w``, performance output ``z = Cz x + Dz u``, gain ``u = K x``.
With ``X = P^-1 > 0`` and ``Y = K X`` the closed loop has ``||T_zw||_inf <= gamma`` if

``[[A X + X A' + B Y + Y' B',  Bw,        (Cz X + Dz Y)'],``
`` [Bw',                      -gamma I,   0             ],``
`` [Cz X + Dz Y,               0,         -gamma I      ]]  <=  0``        (BRL)

(linear in ``X, Y`` and ``gamma``), and ``K = Y X^-1``.

Choice of the gain at a fixed gamma (the feasible set is large, K is not unique): the
*central* controller. We maximise ``trace(X)``. Eliminating ``Y`` (Schur complement,
completing the square; ``Dz' Dz > 0``) turns (BRL) into the Riccati inequality, in
``Pr = gamma X^-1``,

``A' Pr + Pr A + Cz'Cz + gamma^-2 Pr Bw Bw' Pr - (Pr B + S) R^-1 (B' Pr + S') <= 0``,
``R = Dz'Dz``, ``S = Cz'Dz``,

whose set of positive-definite solutions has the stabilising solution of the H-infinity
Riccati equation as its *smallest* element (written in ``X`` the inequality is linear with
a positive-semidefinite quadratic term ``X Cz'Cz X``; by the order theory of Riccati
inequalities its largest ``X`` is the anti-stabilising solution of the X-equation, i.e.
``gamma P_stab^-1``). The largest ``X`` maximises every positive trace functional, so
``max trace(X)`` (in any coordinates ``x = T x~``) lands on it, and at that point ``Y`` is forced to
``Y = -R^-1 (gamma B' + S' X)``, i.e. ``K = Y X^-1 = -R^-1 (B' Pr + S')``: the central
gain. This is what the paper prints: for Eq. (29) with ``Bw = [0; I3; 0; 0]``,
``z = [Q e; u]``, ``Q = kron(diag(100, 100, 50, 30), I3)`` and ``gamma = 91.124`` it gives
``K = -[865.2, 1576.7, 654.7, 50.09]`` per axis (misprint 7, docs/paper-notes.md#item-7: the paper prints
the entries positive), within 0.03 % of the printed ``[865, 1576.4, 654.5, 50.1]``.

Minimum gamma (``gamma=None``): stage 1 minimises gamma subject to (BRL); stage 2 extracts
the central gain at ``backoff * gamma_min`` (the infimum is not attained: as gamma ->
gamma_min the gain grows without bound and ``X`` becomes singular, so the stage-1 ``K`` is
useless; for Eq. (29) ``gamma_min = 85.598``).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from ...errors import DesignError, SynthesisError
from .checks import (
    as_matrix,
    check_square,
    closed_loop_eigenvalues,
    decoupled_blocks,
    hinf_norm,
    max_eig_sym,
    solve_sdp,
    synthesis_failure,
    unstabilisable_modes,
)
from .hinf_riccati import (
    check_gamma_min,
    hinf_central_riccati_residual,
    hinf_gamma_opt,
    hinf_riccati_central,
    riccati_fallback,
)
from .result import GainResult
from .scaling import balancing, congruence, weight_scale

__all__ = ["hinf_state_feedback", "hinf_lmi_matrix", "hinf_central_riccati_residual", "hinf_norm"]

_METHOD = "hinf_lmi"


def hinf_lmi_matrix(A, B, Bw, Cz, Dz, X, Y, gamma) -> np.ndarray:
    """The bounded-real-lemma block (BRL) evaluated at numbers (must be ``<= 0``)."""
    nw, nz = Bw.shape[1], Cz.shape[0]
    M11 = A @ X + X @ A.T + B @ Y + Y.T @ B.T
    Nz = Cz @ X + Dz @ Y
    return np.block([
        [M11, Bw, Nz.T],
        [Bw.T, -gamma * np.eye(nw), np.zeros((nw, nz))],
        [Nz, np.zeros((nz, nw)), -gamma * np.eye(nz)],
    ])


def _validate(A, B, Bw, Cz, Dz):
    A = check_square("A", A)
    n = A.shape[0]
    like = f"n = {n} rows like A"
    B = as_matrix("B", B, rows=n, rows_what=like)
    Bw = as_matrix("Bw", Bw, rows=n, rows_what=like)
    Cz = as_matrix("Cz", Cz, cols=n, cols_what=f"n = {n} columns like A")
    m, nz = B.shape[1], Cz.shape[0]
    Dz = as_matrix("Dz", Dz, rows=nz, cols=m, rows_what=f"nz = {nz} rows like Cz",
                   cols_what=f"m = {m} columns like B")
    if n == 0 or m == 0:
        raise DesignError(f"H-inf synthesis needs n >= 1 states and m >= 1 inputs, found n = {n}, m = {m}")
    if Bw.shape[1] == 0 or not np.any(Bw):
        raise DesignError("Bw is zero: there is no disturbance to attenuate")
    sv = np.linalg.svd(Dz, compute_uv=False)
    if sv.size < m or sv[-1] <= 1e-12 * max(1.0, float(sv[0])):
        raise DesignError(
            f"Dz must have full column rank m = {m} (every input penalised in z, the regular "
            f"H-inf problem), found rank {int(np.sum(sv > 1e-12 * max(1.0, float(sv[0]) if sv.size else 1.0)))}"
        )
    return A, B, Bw, Cz, Dz


def _brl_expr(As, Bs, Bws, Czs, Dzs, X, Y, gamma):
    """cvxpy expression of (BRL); ``gamma`` is a float or a cvxpy variable."""
    import cvxpy as cp

    nw, nz = Bws.shape[1], Czs.shape[0]
    M11 = As @ X + X @ As.T + Bs @ Y + Y.T @ Bs.T
    Nz = Czs @ X + Dzs @ Y
    Iw, Iz = np.eye(nw), np.eye(nz)
    if nw == 0:  # a decoupled block no disturbance reaches
        L = cp.bmat([[M11, Nz.T], [Nz, -gamma * Iz]])
    else:
        L = cp.bmat([
            [M11, Bws, Nz.T],
            [Bws.T, -gamma * Iw, np.zeros((nw, nz))],
            [Nz, np.zeros((nz, nw)), -gamma * Iz],
        ])
    return 0.5 * (L + L.T)


def _status_failure(stage: str, status: str, solver: str, gamma: float | None):
    key = status.split("_")[0]
    if key == "infeasible":
        hint = (
            f"no gain achieves ||T_zw||_inf <= gamma = {gamma:.6g}: increase gamma (call with "
            "gamma=None for the minimum), or check that (A, B) is stabilisable"
            if gamma is not None
            else "the BRL LMI is infeasible for every gamma: check that (A, B) is stabilisable"
        )
    elif key == "unbounded":
        hint = (
            "trace(X) is unbounded: (Cz, A) has unobservable modes, so the central "
            "solution X = gamma P^-1 is unbounded; penalise every state in Cz"
        )
    else:
        hint = (
            "the solver did not converge: raise its iteration limit "
            "(solver_options={'max_iter': ...}), or increase gamma (gamma: min finds the minimum)"
        )
    return synthesis_failure(_METHOD, f"{stage}: solver status", status, hint, solver=solver, status=status)


def _min_gamma_block(A, B, Bw, Cz, Dz, solver, solver_options):
    import cvxpy as cp

    n, m = B.shape
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((m, n))
    g = cp.Variable()
    prob = cp.Problem(cp.Minimize(g), [_brl_expr(A, B, Bw, Cz, Dz, X, Y, g) << 0, X >> 0])
    rec = solve_sdp(prob, solver, solver_options, _METHOD)
    rec["stage"] = "min_gamma"
    if rec["status"] not in ("optimal", "optimal_inaccurate"):
        raise _status_failure("stage 1 (minimise gamma)", rec["status"], solver, None)
    return float(g.value), rec


def _central_block(A, B, Bw, Cz, Dz, gamma, solver, solver_options, scale):
    """max trace(X) s.t. (BRL) at fixed gamma, in coordinates x = T x~ (X~ = T^-1 X T^-T).

    Pass 1: T = I. Pass 2 (``scale``): T from pass 1's X -- its Cholesky factor
    (``scale=True``, "congruence": the second pass's optimum is X~ ~= I, so no direction of
    X is lost in the trace) or ``diag(X_ii)^1/2`` (``scale="diag"``). The Loewner-largest
    X is coordinate-free, so every pass targets the same central solution.
    """
    import cvxpy as cp

    n, m = B.shape
    T = np.eye(n)
    records = []
    Xo = Yo = None
    for _pass in range(2 if scale else 1):
        Ti = np.linalg.inv(T)
        As, Bs, Bws, Czs = Ti @ A @ T, Ti @ B, Ti @ Bw, Cz @ T
        X = cp.Variable((n, n), symmetric=True)
        Y = cp.Variable((m, n))
        prob = cp.Problem(
            cp.Maximize(cp.trace(X)), [_brl_expr(As, Bs, Bws, Czs, Dz, X, Y, gamma) << 0, X >> 0]
        )
        rec = solve_sdp(
            prob, solver, solver_options, _METHOD,
            hint=f"the solver failed at gamma = {gamma:.6g}; this happens at or just below the "
            "minimum gamma: increase gamma (gamma: min finds the minimum)",
        )
        rec["stage"] = "central"
        rec["scaling"] = np.diag(T).copy()
        records.append(rec)
        if rec["status"] not in ("optimal", "optimal_inaccurate"):
            raise _status_failure("central gain at fixed gamma", rec["status"], solver, gamma)
        # back to original coordinates: x = T x~, X = T X~ T', Y = Y~ T'
        Xo = T @ X.value @ T.T
        Xo = 0.5 * (Xo + Xo.T)
        Yo = Y.value @ T.T
        if scale == "diag":
            d = np.diag(Xo)
            if np.all(d > 0):
                T = np.diag(np.sqrt(d))  # next pass: X~ has unit diagonal
        else:
            try:
                T = np.linalg.cholesky(Xo)  # next pass: X~ = T^-1 X T^-T = I
            except np.linalg.LinAlgError:
                break
    return Xo, Yo, records


def hinf_state_feedback(
    A: Any,
    B: Any,
    Bw: Any,
    Cz: Any,
    Dz: Any,
    *,
    gamma: float | None = None,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
    backoff: float = 1.005,
    decompose: bool = True,
    scale: bool = True,
    rtol: float = 1e-6,
    norm_rtol: float = 0.01,
) -> GainResult:
    """H-infinity state-feedback gain through the bounded-real-lemma LMI (Sec. 4.1.4).

    Parameters
    ----------
    A, B : array_like, shapes (n, n), (n, m)
        Plant, e.g. the position error system (29): ``A_Pe`` (12 states, order
        ``e_P1, e_P2, e_P3, e_P4``), ``B_Pe = [0; 0; 0; I3]``.
    Bw : array_like, shape (n, nw)
        Disturbance input; for Sec. 4.1.4 the unmatched channel ``Bw = [0; I3; 0; 0]``.
    Cz, Dz : array_like, shapes (nz, n), (nz, m)
        Performance output ``z = Cz x + Dz u``; Sec. 4.1.4: ``Cz = [Q; 0]``,
        ``Dz = [0; I]`` with ``Q = kron(diag(100, 100, 50, 30), I3)`` used as an output
        weight. ``Dz`` must have full column rank (regular problem).
    gamma : float, optional
        Fixed bound: return the central gain certified by (BRL) at this gamma
        (feasibility; ``SynthesisError`` if infeasible). ``None``: minimise gamma, then
        extract the central gain at ``backoff * gamma_min``.
    solver : str
        cvxpy SDP solver (default ``"CLARABEL"``, run with tolerances 1e-10).
    solver_options : dict, optional
        Passed to the solver.
    backoff : float
        ``> 1``; only for ``gamma=None``.
    decompose : bool
        Solve decoupled blocks separately (Eq. (29) is three identical axes); the central
        solution of a block-diagonal problem is block diagonal, so this is exact, and it
        removes the ~1e-7 cross-axis solver noise the paper prints.
    scale : bool or "diag"
        Re-solve each block in coordinates where the first pass's ``X`` is the identity
        (``True``, default) or has unit diagonal (``"diag"``); ``False``: one pass.
        Measured on the paper's chain (central LMI gain vs the Riccati central gain, worst
        entry, gamma in 91.1 ... 1000): one pass 2e-7 ... 2e-5, "diag" 2e-9 ... 6e-5,
        congruence 2e-8 ... 8e-7, at ~10 ms per pass.
    rtol : float
        Recomputed (BRL) must have largest eigenvalue ``<= rtol * ||BRL||``.
    norm_rtol : float
        Independent closed-loop norm check: ``<= (1 + norm_rtol) gamma`` (fixed gamma) or
        within ``norm_rtol`` of ``gamma_min`` (minimum gamma).

    Returns
    -------
    GainResult
        ``method="hinf_lmi"``, ``gamma`` (the certified bound), ``achieved_hinf_norm``
        (``||(A + B K, Bw, Cz + Dz K, 0)||_inf`` by :func:`hinf_norm`), ``lmi_residual``.
        ``info``: ``"X"``, ``"Y"``, ``"P"`` (= ``gamma X^-1``, the Riccati-scaled Lyapunov
        matrix), ``"x_min_eig"``, ``"lmi_residual_rel"``, ``"central_riccati_residual_rel"``
        (how exactly the gain is the central one), ``"gamma_min"`` and ``"backoff"`` (minimum
        gamma), ``"blocks"``, ``"passes"`` (every solve: stage, status, iterations, time,
        scaling) and ``"time_s"``.

    Raises
    ------
    DesignError
        Wrong shapes, zero ``Bw``, ``Dz`` without full column rank, bad gamma/backoff.
    SynthesisError
        ``(A, B)`` not stabilisable, infeasible LMI (status and a hint), or a failed
        a-posteriori check (recomputed LMI, ``X > 0``, Hurwitz closed loop, achieved norm).
    """
    t0 = time.perf_counter()
    A, B, Bw, Cz, Dz = _validate(A, B, Bw, Cz, Dz)
    if gamma is not None:
        gamma = float(gamma)
        if not np.isfinite(gamma) or gamma <= 0:
            raise DesignError(f"gamma must be a positive finite number, found {gamma}")
    if scale not in (True, False, "diag"):
        raise DesignError(f"scale must be True, False or 'diag', found {scale!r}")
    if not (np.isfinite(backoff) and backoff > 1.0):
        raise DesignError(f"backoff must be > 1, found {backoff}")
    bad = unstabilisable_modes(A, B)
    if bad.size:
        raise synthesis_failure(
            _METHOD, "(A, B) stabilisable", f"uncontrollable eigenvalues {np.round(bad, 6).tolist()}",
            "the pair (A, B) is not stabilisable: no gain can move these modes",
            solver=solver, status="not_attempted",
        )
    args = (A, B, Bw, Cz, Dz, gamma, solver, solver_options, backoff, decompose, scale, rtol, norm_rtol)
    gamma_opt = None
    try:
        res = _lmi_attempt(*args, coordinates="given")
        if gamma is None:  # the LMI's minimum must be the Riccati one (an SDP may stop short)
            gamma_opt = hinf_gamma_opt(A, B, Bw, Cz, Dz)
            check_gamma_min(res, gamma_opt, norm_rtol, solver)
    except SynthesisError as exc:
        if exc.status == "user_limit" or exc.check.startswith("achieved"):
            # the caller's own iteration limit, or a solved LMI whose gain the independent
            # norm contradicts: reported, not replaced by another answer
            raise
        first = exc
    else:
        res.info["time_s"] = time.perf_counter() - t0
        return res

    # The LMI failed in the given coordinates. Is the problem feasible at all?
    if gamma_opt is None:
        gamma_opt = hinf_gamma_opt(A, B, Bw, Cz, Dz)
    if not np.isfinite(gamma_opt):
        raise synthesis_failure(
            _METHOD, first.check, first.value,
            f"{first.hint}; the Riccati equation cannot decide the minimum gamma either (the "
            "problem is too ill-conditioned): reduce the spread of the weights Q, R in the design file",
            solver=first.solver, status=first.status,
        )
    if gamma is not None and not gamma > gamma_opt:
        raise synthesis_failure(
            _METHOD, "gamma > minimum achievable gamma", gamma,
            f"infeasible: no gain achieves ||T_zw||_inf <= gamma = {gamma:.6g}: the minimum achievable "
            f"gamma is {gamma_opt:.9g} (Riccati bisection; the LMI solver reported {first.status}); "
            "increase gamma above it, or set gamma: min",
            # the verdict is the Riccati bound's, whatever the SDP solver's last status was
            # (Clarabel reports infeasible or solver_error here depending on the machine)
            solver=first.solver, status="infeasible",
        )
    failures = [f"given coordinates: {first.check} ({first.status})"]
    for coordinates in ("balanced", "riccati"):
        try:
            res = _lmi_attempt(*args, coordinates=coordinates, gamma_hint=backoff * gamma_opt)
            if gamma is None:
                check_gamma_min(res, gamma_opt, norm_rtol, solver)
        except SynthesisError as exc:
            failures.append(f"{coordinates} coordinates: {exc.check} ({exc.status})")
            continue
        note = (f"the LMI failed in the given coordinates ({failures[0]}); solved in "
                f"{coordinates} coordinates and checked in the given ones")
        res = dataclasses.replace(res, note=note)
        res.info.update(gamma_opt_riccati=gamma_opt, time_s=time.perf_counter() - t0)
        return res
    return riccati_fallback(A, B, Bw, Cz, Dz, gamma, gamma_opt, backoff, norm_rtol, failures, first, t0)


def _coordinates(kind, A, B, Bw, Cz, Dz, gamma):
    """``T`` (``x = T x~``) for one block: identity, balancing, or Riccati congruence."""
    n = A.shape[0]
    if kind == "given":
        return np.eye(n)
    if kind == "balanced":
        return balancing(A)
    sol = hinf_riccati_central(A, B, Bw, Cz, Dz, gamma)
    T = None if sol is None else congruence(gamma * np.linalg.inv(sol[1]))
    if T is None:
        raise synthesis_failure(_METHOD, "Riccati congruence", "no stabilising P > 0",
                                "no coordinates from the Riccati solution", status="not_attempted")
    return T


def _lmi_attempt(A, B, Bw, Cz, Dz, gamma, solver, solver_options, backoff, decompose, scale, rtol,
                 norm_rtol, *, coordinates, gamma_hint=None):
    """One LMI synthesis in the chosen coordinates, checked in the given ones."""
    n, m = B.shape
    nw, nz = Bw.shape[1], Cz.shape[0]
    if decompose:
        blocks = decoupled_blocks(
            n, m, [("xx", A), ("xu", B), ("xw", Bw), ("zx", Cz), ("zu", Dz)],
            extra=[("w", nw), ("z", nz)],
        )
    else:
        blocks = [{"x": np.arange(n), "u": np.arange(m), "w": np.arange(nw), "z": np.arange(nz)}]
    for blk in blocks:
        if blk["u"].size == 0 or blk["z"].size == 0:
            # only possible for states no input reaches; they are stable (pre-check), but
            # the central X of such a block is not defined by this LMI
            blocks = [{"x": np.arange(n), "u": np.arange(m), "w": np.arange(nw), "z": np.arange(nz)}]
            break

    def sub(blk):
        ix, iu, iw, iz = blk["x"], blk["u"], blk["w"], blk["z"]
        return (A[np.ix_(ix, ix)], B[np.ix_(ix, iu)], Bw[np.ix_(ix, iw)],
                Cz[np.ix_(iz, ix)], Dz[np.ix_(iz, iu)])

    def scaled(blk):
        """The block in its coordinates: (matrices, T, X factor, gamma factor)."""
        Ab, Bb, Bwb, Czb, Dzb = sub(blk)
        if coordinates == "given":
            return (Ab, Bb, Bwb, Czb, Dzb), None, 1.0, 1.0
        T = _coordinates(coordinates, Ab, Bb, Bwb, Czb, Dzb, gamma if gamma is not None else gamma_hint)
        Ti = np.linalg.inv(T)
        As, Bs, Bws, Czs = Ti @ Ab @ T, Ti @ Bb, Ti @ Bwb, Czb @ T
        # w~ = cw w, z~ = z / cz: T_z~w~ = T_zw / (cz cw), X = (cw / cz) T X~ T'
        cw, cz = weight_scale(Bws), weight_scale(Czs, Dzb)
        return (As, Bs, Bws / cw, Czs / cz, Dzb / cz), T, cw / cz, cz * cw

    passes: list[dict] = []
    gamma_min = None
    if gamma is None:
        gmins = []
        for blk in blocks:
            if blk["w"].size == 0:
                continue  # no disturbance reaches this block
            mats, _T, _fx, fg = scaled(blk)
            gb, rec = _min_gamma_block(*mats, solver, solver_options)
            gb *= fg
            passes.append({"states": blk["x"].tolist(), "coordinates": coordinates, **rec, "gamma_min": gb})
            gmins.append(gb)
        gamma_min = max(gmins)
        gamma_used = backoff * gamma_min
    else:
        gamma_used = gamma

    X = np.zeros((n, n))
    Y = np.zeros((m, n))
    status = "optimal"
    for blk in blocks:
        mats, T, fx, fg = scaled(blk)
        Xb, Yb, recs = _central_block(*mats, gamma_used / fg, solver, solver_options, scale)
        if T is not None:
            Xb, Yb = fx * (T @ Xb @ T.T), fx * (Yb @ T.T)
        passes.extend({"states": blk["x"].tolist(), "coordinates": coordinates, **r} for r in recs)
        if recs[-1]["status"] != "optimal":
            status = recs[-1]["status"]
        X[np.ix_(blk["x"], blk["x"])] = Xb
        Y[np.ix_(blk["u"], blk["x"])] = Yb
    X = 0.5 * (X + X.T)

    # --- a-posteriori checks, original coordinates, extracted numbers -----------------
    xev = np.linalg.eigvalsh(X)
    if not xev[0] > 1e-14 * max(abs(xev[-1]), np.finfo(float).tiny):
        raise synthesis_failure(
            _METHOD, "X > 0", float(xev[0]),
            "the LMI solution X is not positive definite; increase gamma (or backoff)",
            solver=solver, status=status,
        )
    K = np.linalg.solve(X.T, Y.T).T  # K = Y X^-1
    L = hinf_lmi_matrix(A, B, Bw, Cz, Dz, X, K @ X, gamma_used)
    lnorm = max(float(np.linalg.norm(L, 2)), np.finfo(float).tiny)
    residual = max_eig_sym(L)
    if residual > rtol * lnorm:
        raise synthesis_failure(
            _METHOD, "BRL LMI <= 0 (recomputed)", residual / lnorm,
            "the extracted (X, K) violate the LMI; increase gamma slightly or tighten the "
            "solver tolerances", solver=solver, status=status,
        )
    ev = closed_loop_eigenvalues(A, B, K)
    if not np.max(ev.real) < 0:
        raise synthesis_failure(
            _METHOD, "A + B K Hurwitz", f"max Re(eig) = {np.max(ev.real):.6g}",
            "the extracted gain does not stabilise the plant; check that (A, B) is "
            "stabilisable, increase gamma", solver=solver, status=status,
        )
    achieved = hinf_norm(A + B @ K, Bw, Cz + Dz @ K, np.zeros((nz, nw)))
    if gamma is not None:
        if not achieved <= (1.0 + norm_rtol) * gamma_used:
            raise synthesis_failure(
                _METHOD, "achieved ||T_zw||_inf <= gamma (independent)", achieved,
                f"the closed-loop norm exceeds gamma = {gamma_used:.6g}; the LMI solution is "
                "inaccurate: increase gamma or tighten solver tolerances",
                solver=solver, status=status,
            )
    else:
        if not abs(achieved - gamma_min) <= norm_rtol * gamma_min:
            raise synthesis_failure(
                _METHOD, "achieved norm within norm_rtol of gamma_min (independent)", achieved,
                f"the closed-loop norm differs from the LMI optimum {gamma_min:.6g} by more "
                f"than {norm_rtol:.0%}; decrease backoff or tighten solver tolerances",
                solver=solver, status=status,
            )
    P = gamma_used * np.linalg.inv(X)
    P = 0.5 * (P + P.T)
    info = {
        "X": X,
        "Y": K @ X,
        "P": P,
        "x_min_eig": float(xev[0]),
        "lmi_residual_rel": residual / lnorm,
        "lmi_tol_rel": rtol,
        "central_riccati_residual_rel": hinf_central_riccati_residual(A, B, Bw, Cz, Dz, P, gamma_used),
        "blocks": [b["x"].tolist() for b in blocks],
        "passes": passes,
        "coordinates": coordinates,
    }
    if gamma is None:
        info["gamma_min"] = gamma_min
        info["backoff"] = backoff
    return GainResult(
        K=K, method=_METHOD, closed_loop_eigenvalues=ev, gamma=gamma_used,
        achieved_hinf_norm=achieved, lmi_residual=residual, solver=solver,
        solver_status=status, info=info,
    )
