"""Shared helpers of the gain syntheses: input validation, a-posteriori verification, the
independent H-infinity norm, and the structural/numerical conditioning used by the LMIs.

Nothing a solver reports is trusted: after every LMI solve the syntheses recompute the LMI
from the extracted numbers (:func:`max_eig_sym`), check ``X > 0``, the closed-loop
eigenvalues (:func:`closed_loop_eigenvalues`) and, for H-infinity, the closed-loop norm with
:func:`hinf_norm`, which never looks at the LMI. A failing check raises
:class:`~workbench.errors.SynthesisError` built by :func:`synthesis_failure`, which names the
solver, its status, the failing check, the number that failed, and a hint.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg as sla

from ...errors import DesignError, SynthesisError

__all__ = [
    "as_matrix",
    "check_symmetric",
    "check_positive_definite",
    "closed_loop_eigenvalues",
    "max_eig_sym",
    "uncontrollable_modes",
    "unstabilisable_modes",
    "decoupled_blocks",
    "hinf_norm",
    "hinf_norm_hamiltonian",
    "synthesis_failure",
    "solve_sdp",
    "CLARABEL_TIGHT",
]

#: Clarabel settings used by default for every LMI here (Clarabel's defaults are 1e-8).
#: Measured on the paper's 4-state chain at gamma = 91.124: the central H-inf gain matches
#: the Riccati one to 6.4e-6 (defaults) vs 2.9e-7 (these), at the same cost (12 vs 13
#: interior-point iterations, ~10 ms).
CLARABEL_TIGHT: dict[str, float] = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}


# --------------------------------------------------------------------------- validation


def as_matrix(
    name: str,
    value: Any,
    *,
    rows: int | None = None,
    cols: int | None = None,
    rows_what: str = "",
    cols_what: str = "",
) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, or raise :class:`DesignError`.

    Parameters
    ----------
    name : str
        The argument's name, used in the message.
    value : array_like
        Must be 2-D; a 0-d scalar is accepted only when a (1, 1) matrix is expected.
    rows, cols : int, optional
        Expected numbers of rows and columns.
    rows_what, cols_what : str
        What the expected size refers to, e.g. ``"n = 12 rows like A"``; a default is
        built from ``rows``/``cols``.

    Raises
    ------
    DesignError
        Wrong dimensionality, wrong shape (the message states expected vs found) or
        non-finite entries.
    """
    arr = np.asarray(value)
    if arr.ndim == 0 and rows == 1 and cols == 1:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2:
        expect = f"{rows if rows is not None else '?'} x {cols if cols is not None else '?'}"
        raise DesignError(f"{name} must be a 2-D array ({expect}), found shape {arr.shape}")
    if np.iscomplexobj(arr):
        if np.any(np.imag(arr) != 0):
            raise DesignError(f"{name} must be real, found complex entries")
        arr = arr.real
    try:
        arr = arr.astype(float)
    except (TypeError, ValueError) as exc:
        raise DesignError(f"{name} must be numeric: {exc}") from exc
    if rows is not None and arr.shape[0] != rows:
        what = rows_what or f"{rows} rows"
        raise DesignError(f"{name} must have {what}, found {arr.shape[0]}")
    if cols is not None and arr.shape[1] != cols:
        what = cols_what or f"{cols} columns"
        raise DesignError(f"{name} must have {what}, found {arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        raise DesignError(f"{name} has non-finite entries (nan or inf)")
    return arr


def check_square(name: str, value: Any) -> np.ndarray:
    """``value`` as a square 2-D float array (``n x n``), else :class:`DesignError`."""
    arr = as_matrix(name, value)
    if arr.shape[0] != arr.shape[1]:
        raise DesignError(
            f"{name} must be square (n x n), found {arr.shape[0]} x {arr.shape[1]}"
        )
    return arr


def check_symmetric(name: str, M: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Return the symmetric part of ``M``; raise :class:`DesignError` if ``M`` is not
    symmetric to ``rtol`` (relative to its largest entry)."""
    asym = float(np.max(np.abs(M - M.T))) if M.size else 0.0
    scale = max(float(np.max(np.abs(M))) if M.size else 0.0, np.finfo(float).tiny)
    if asym > rtol * scale:
        raise DesignError(f"{name} must be symmetric, found max |{name} - {name}'| = {asym:.3g}")
    return 0.5 * (M + M.T)


def check_positive_definite(name: str, M: np.ndarray) -> np.ndarray:
    """Symmetric ``M`` that is positive definite, else :class:`DesignError`."""
    M = check_symmetric(name, M)
    ev = np.linalg.eigvalsh(M) if M.size else np.zeros(0)
    # eigvalsh is accurate to ~ n eps ||M||: a smaller eigenvalue is indistinguishable from 0
    if ev.size and ev[0] <= 10 * M.shape[0] * np.finfo(float).eps * max(float(np.max(np.abs(ev))), np.finfo(float).tiny):
        raise DesignError(
            f"{name} must be positive definite, found minimum eigenvalue {ev[0]:.3g}"
        )
    return M


# --------------------------------------------------------------------------- verification


def closed_loop_eigenvalues(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``A + B K`` (the convention ``u = K x``), sorted by real part."""
    ev = np.linalg.eigvals(A + B @ K) if A.size else np.zeros(0, complex)
    return ev[np.lexsort((ev.imag, ev.real))]


def max_eig_sym(M: np.ndarray) -> float:
    """Largest eigenvalue of the symmetric part of ``M`` (``-inf`` for an empty matrix)."""
    if M.size == 0:
        return float("-inf")
    return float(np.linalg.eigvalsh(0.5 * (M + M.T))[-1])


def uncontrollable_modes(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Eigenvalues of the uncontrollable part of ``(A, B)``.

    Uses the orthogonal controllability staircase of slycot ``AB01ND`` (numerically sound
    for repeated eigenvalues such as the integrator chains of Eq. (29)); falls back to an
    orthonormal Krylov basis if slycot is unavailable.
    """
    n, m = B.shape
    if n == 0:
        return np.zeros(0, complex)
    if m == 0 or not np.any(B):
        return np.linalg.eigvals(A)
    try:
        from slycot import ab01nd

        Ac, _Bc, ncont, *_ = ab01nd(n, m, A.copy(), B.copy(), jobz="N")
        ncont = int(ncont)
        if ncont == n:
            return np.zeros(0, complex)
        return np.linalg.eigvals(Ac[ncont:, ncont:])
    except ImportError:  # pragma: no cover - slycot is a dependency
        # Orthonormal basis of the controllable subspace, grown one block at a time.
        tol = 1e-10 * max(1.0, np.linalg.norm(A, 2), np.linalg.norm(B, 2))
        basis = np.zeros((n, 0))
        block = B
        for _ in range(n):
            block = block - basis @ (basis.T @ block)
            U, s, _ = np.linalg.svd(block, full_matrices=False)
            new = U[:, s > tol]
            if new.shape[1] == 0:
                break
            basis = np.hstack([basis, new])
            block = A @ new
        if basis.shape[1] == n:
            return np.zeros(0, complex)
        comp = sla.null_space(basis.T)
        return np.linalg.eigvals(comp.T @ A @ comp)


def unstabilisable_modes(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Uncontrollable eigenvalues of ``(A, B)`` with real part ``>= -tol * max(1, |lambda|)``.

    An empty result means the pair is stabilisable.
    """
    ev = uncontrollable_modes(A, B)
    return ev[ev.real >= -tol * np.maximum(1.0, np.abs(ev))]


def decoupled_blocks(
    n: int, m: int, couplings: Sequence[tuple[str, np.ndarray]], extra: Sequence[tuple[str, int]] = ()
) -> list[dict[str, np.ndarray]]:
    """Split a problem into decoupled subproblems (connected components of its sparsity).

    Nodes are the states (``"x"``, n of them), the inputs (``"u"``, m) and any extra index
    sets (``extra``, e.g. ``("w", nw)``, ``("z", nz)``). Each coupling ``(kind, M)`` links
    the nonzero pattern of ``M``; ``kind`` is a two-letter code ``rows+cols``: ``"xx"``
    (A, Q), ``"xu"`` (B, N), ``"uu"`` (R), ``"xw"`` (Bw), ``"zx"`` (Cz), ``"zu"`` (Dz).

    Returns
    -------
    list of dict
        One dict per component with at least one state, mapping each node kind to the
        sorted indices it holds. The position system (29) gives three components (one per
        axis) because ``A``, ``B``, ``Bw``, ``Q`` are Kronecker products with ``I3``.
    """
    sizes = {"x": n, "u": m}
    sizes.update(dict(extra))
    offset: dict[str, int] = {}
    total = 0
    for kind, size in sizes.items():
        offset[kind] = total
        total += size
    parent = list(range(total))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for kind, M in couplings:
        rk, ck = kind[0], kind[1]
        for i, j in zip(*np.nonzero(M)):
            a, b = find(offset[rk] + int(i)), find(offset[ck] + int(j))
            if a != b:
                parent[a] = b
    groups: dict[int, dict[str, list[int]]] = {}
    for kind, size in sizes.items():
        for i in range(size):
            g = groups.setdefault(find(offset[kind] + i), {k: [] for k in sizes})
            g[kind].append(i)
    blocks = [
        {k: np.array(v, dtype=int) for k, v in g.items()} for g in groups.values() if g["x"]
    ]
    blocks.sort(key=lambda b: int(b["x"][0]))
    return blocks


# --------------------------------------------------------------------------- H-inf norm


def _sigma_max(A, B, C, D, w: float) -> float:
    n = A.shape[0]
    G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
    return float(np.linalg.norm(G, 2))


def hinf_norm_hamiltonian(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, *, rtol: float = 1e-10,
    max_iter: int = 200,
) -> float:
    """H-infinity norm of a *stable* system by the Hamiltonian level-set iteration.

    Boyd & Balakrishnan (1990) / Bruinsma & Steinbuch (1990): for ``gamma > sigma_max(D)``,
    ``gamma`` exceeds the norm iff the Hamiltonian

    ``H = [[A + B S^-1 D' C, B S^-1 B'], [-C' (I + D S^-1 D') C, -(A + B S^-1 D' C)']]``,
    ``S = gamma^2 I - D' D``,

    has no eigenvalue on the imaginary axis. Each step tests ``gamma = (1 + 2 rtol) lb``;
    the imaginary eigenvalues ``j w_i`` bound the frequency intervals where
    ``sigma_max > gamma``, and the new lower bound is the largest ``sigma_max`` at their
    midpoints (a bisection of each interval, quadratically convergent). The returned value
    is always an evaluated ``sigma_max(G(j w))``, i.e. a lower bound within ``2 rtol``.

    The caller must ensure ``A`` is Hurwitz (see :func:`hinf_norm`).
    """
    n = A.shape[0]
    p, m = D.shape
    if n == 0:
        return float(np.linalg.norm(D, 2)) if D.size else 0.0
    eigA = np.linalg.eigvals(A)
    cands = [0.0] + [abs(float(z.imag)) for z in eigA] + [abs(complex(z)) for z in eigA]
    lb = max([float(np.linalg.norm(D, 2)) if D.size else 0.0] + [_sigma_max(A, B, C, D, w) for w in cands])
    if lb == 0.0:
        return 0.0
    for _ in range(max_iter):
        g = (1.0 + 2.0 * rtol) * lb
        S = g * g * np.eye(m) - D.T @ D
        Si = np.linalg.inv(S)
        Ah = A + B @ Si @ D.T @ C
        H = np.block([
            [Ah, B @ Si @ B.T],
            [-C.T @ (np.eye(p) + D @ Si @ D.T) @ C, -Ah.T],
        ])
        ev = np.linalg.eigvals(H)
        scale = max(1.0, float(np.linalg.norm(H, 1)))
        on_axis = ev[np.abs(ev.real) <= 1e-8 * scale]
        w = np.sort(np.unique(np.round(np.abs(on_axis.imag), 12)))
        if w.size == 0:
            return lb
        # the level set {w: sigma_max(w) >= g} is a union of intervals with endpoints in w
        pts = np.concatenate([[0.0], w]) if w.size % 2 else w
        mids = 0.5 * (pts[:-1] + pts[1:])
        new = max(_sigma_max(A, B, C, D, float(x)) for x in mids) if mids.size else lb
        if new <= lb * (1.0 + rtol):
            return lb
        lb = new
    return lb  # pragma: no cover


def hinf_norm(
    A: Any, B: Any, C: Any, D: Any | None = None, *, method: str = "auto", tol: float = 1e-10
) -> float:
    """H-infinity norm of the continuous-time system ``(A, B, C, D)``.

    Independent of any LMI: the syntheses use it to check the closed loop
    ``(A + B K, Bw, Cz + Dz K, 0)`` of Sec. 4.1.4.

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices; ``D`` defaults to zeros.
    method : {"auto", "slycot", "hamiltonian"}
        ``"slycot"``: :func:`control.linfnorm` (slycot ``AB13DD``); ``"hamiltonian"``:
        :func:`hinf_norm_hamiltonian`; ``"auto"``: slycot, falling back to the Hamiltonian
        iteration if slycot is missing or fails.
    tol : float
        Relative tolerance.

    Returns
    -------
    float
        The norm; ``inf`` if ``A`` has an eigenvalue with real part ``>= 0`` (the H-inf norm
        of an unstable system is infinite).
    """
    A = check_square("A", A)
    n = A.shape[0]
    B = as_matrix("B", B, rows=n, rows_what=f"n = {n} rows like A")
    C = as_matrix("C", C, cols=n, cols_what=f"n = {n} columns like A")
    if D is None:
        D = np.zeros((C.shape[0], B.shape[1]))
    D = as_matrix(
        "D", D, rows=C.shape[0], cols=B.shape[1],
        rows_what=f"p = {C.shape[0]} rows like C", cols_what=f"m = {B.shape[1]} columns like B",
    )
    if method not in ("auto", "slycot", "hamiltonian"):
        raise DesignError(f"method must be 'auto', 'slycot' or 'hamiltonian', found {method!r}")
    if n and np.max(np.linalg.eigvals(A).real) >= 0.0:
        return float("inf")
    if n == 0 or B.shape[1] == 0 or C.shape[0] == 0:
        return float(np.linalg.norm(D, 2)) if D.size else 0.0
    if method in ("auto", "slycot"):
        try:
            import control as ct

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gpeak, _fpeak = ct.linfnorm(ct.ss(A, B, C, D), tol=tol)
            return float(gpeak)
        except Exception:
            if method == "slycot":
                raise
    return hinf_norm_hamiltonian(A, B, C, D, rtol=tol)


# --------------------------------------------------------------------------- failures


def synthesis_failure(
    method: str,
    check: str,
    value: Any,
    hint: str,
    *,
    solver: str | None = None,
    status: str | None = None,
) -> SynthesisError:
    """Build (not raise) a :class:`SynthesisError` naming everything a user needs.

    The message reads ``"<method>: check '<check>' failed (<value>) [solver <solver>,
    status <status>]. Hint: <hint>"``; the parts are also attached as attributes
    ``method``, ``check``, ``value``, ``solver``, ``status``, ``hint``.
    """
    where = ""
    if solver is not None or status is not None:
        where = f" [solver {solver}, status {status}]"
    vtxt = f"{value:.6g}" if isinstance(value, (float, np.floating)) else str(value)
    return SynthesisError(f"{method}: check '{check}' failed ({vtxt}){where}. Hint: {hint}", method=method,
                          check=check, value=value, solver=solver, status=status, hint=hint)


# --------------------------------------------------------------------------- SDP solve


def solve_sdp(
    problem: Any, solver: str, solver_options: dict | None, method: str, *, hint: str | None = None
) -> dict:
    """Solve a cvxpy problem, returning ``{"status", "time_s", "iterations", "value"}``.

    Clarabel gets :data:`CLARABEL_TIGHT` unless ``solver_options`` overrides it. A solver
    exception becomes :class:`SynthesisError` (with ``hint`` if given); the status is
    returned, not judged (the callers judge the status and then verify the numbers anyway).
    Warnings cvxpy emits (e.g. "Solution may be inaccurate") are recorded, not printed.
    """
    import cvxpy as cp

    opts: dict = {}
    if solver.upper() == "CLARABEL":
        opts.update(CLARABEL_TIGHT)
    if solver_options:
        opts.update(solver_options)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            problem.solve(solver=solver, **opts)
    except cp.error.SolverError as exc:
        raise synthesis_failure(
            method, "solver run", str(exc),
            hint or "the SDP solver failed; rescale the weights Q, R in the design file",
            solver=solver, status="solver_error",
        ) from exc
    elapsed = time.perf_counter() - t0
    stats = problem.solver_stats
    return {
        "status": str(problem.status),
        "time_s": elapsed,
        "iterations": getattr(stats, "num_iters", None),
        "value": problem.value,
        "warnings": [str(w.message) for w in caught],
    }
