"""Integral sliding-mode control: manifolds, sliding laws, and their discrete-time laws.

Sec. 3.1 of Jiang, Lin & Song (2019), for one error subsystem x' = A x + B u + B_d d:

* control u = u0 + u1 with u0 = K x (Eq. 20);
* ISM surface s = G [x - x(0) - int_0^t (A + B K) x dt] (Eq. 21, with docs/paper-notes.md#item-5);
* manifolds: ``projection`` G = B^T (classic ISM), ``output`` G = C (A + B K)^-1 (Eq. 27),
  or an explicit matrix;
* sliding laws: ``second_order`` (Eq. 23) u1 = (GB)^-1 int u1s, u1s = -alpha sign(s' +
  beta |s|^1/2 sign s), with s' by backward difference (Remark 2); ``boundary_layer``
  (Sec. 4.1.5) u1 = -rho (GB)^T s / max(||(GB)^T s||, epsilon).

The discrete-time laws here are CasADi expressions over SX: the controller (controllers.py)
composes them with the linearization into one Function.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..errors import DesignError
from .error_dynamics import ErrorSystem
from .laws import ErrorLaw

__all__ = [
    "BoundaryLayerLaw",
    "IsmLaw",
    "MAX_COND_GB",
    "SecondOrderLaw",
    "SlidingLaw",
    "check_gb",
    "output_manifold",
    "projection_manifold",
    "runtime_matrix",
    "theorem2_residual",
]


#: GB with a larger 2-norm condition number is treated as singular.
MAX_COND_GB = 1e10


def projection_manifold(sys: ErrorSystem) -> np.ndarray:
    """G = B^T: classic ISM by projection (Sec. 4.1.2)."""
    return sys.B.T.copy()


def output_manifold(sys: ErrorSystem, K: np.ndarray) -> np.ndarray:
    """G = C (A + B K)^-1, Eq. (27). Raises DesignError when A + B K is singular."""
    Acl = sys.A + sys.B @ K
    cond = np.linalg.cond(Acl)
    if not np.isfinite(cond) or cond > 1e14:
        raise DesignError(
            f"{sys.name}: A + B K is singular (condition number {cond:.3g}); "
            "the output manifold G = C (A + B K)^-1 of Eq. (27) needs an invertible A + B K"
        )
    return sys.C @ np.linalg.inv(Acl)


def check_gb(G: np.ndarray, sys: ErrorSystem, label: str = "G") -> tuple[float, float]:
    """det and 2-norm condition number of G B; DesignError when G B is singular (Eq. 21)."""
    G = np.asarray(G, dtype=float)
    if G.shape != (sys.m, sys.n):
        raise DesignError(f"{label} of {sys.name} must be {sys.m}x{sys.n}, found {G.shape[0]}x{G.shape[1]}")
    GB = G @ sys.B
    det = float(np.linalg.det(GB))
    cond = float(np.linalg.cond(GB))
    if not np.isfinite(cond) or cond > MAX_COND_GB:
        raise DesignError(
            f"{sys.name}: G B is singular (condition number {cond:.3g}, det {det:.3g}) for "
            f"{label} = {np.array2string(G, precision=4, max_line_width=200)}; the ISM of "
            "Eq. (21) needs an invertible G B"
        )
    return det, cond


def theorem2_residual(sys: ErrorSystem, K: np.ndarray, G: np.ndarray, norm: int | str = 2) -> float:
    """Steady output residual of Theorem 2: ||C (A+BK)^-1 [-B (GB)^-1 G B_d + B_d]||.

    ``norm`` is passed to :func:`numpy.linalg.norm`: 2 (default) is the worst-direction
    gain from a constant disturbance to the steady output; ``"fro"`` the Frobenius norm
    (the value docs/paper-notes.md#fact-theorem2-residual quotes, ~0.65 for G = B^T with the PP gain, sqrt(3) x 679/1800).
    Zero (to rounding) for the output manifold of Eq. (27).
    """
    Acl = sys.A + sys.B @ K
    GB = G @ sys.B
    M = -sys.B @ np.linalg.solve(GB, G @ sys.Bd) + sys.Bd
    return float(np.linalg.norm(sys.C @ np.linalg.solve(Acl, M), norm))


# --------------------------------------------------------------------- sliding laws
@dataclass(frozen=True)
class SecondOrderLaw:
    """Eq. (23): u1 = (GB)^-1 int u1s dt, u1s = -alpha sign(s' + beta |s|^1/2 sign(s)).

    ``alpha`` and ``beta`` hold one value per sliding variable (diagonal gains).
    """

    alpha: tuple[float, ...]
    beta: tuple[float, ...]
    kind: str = "second_order"

    def reachability_margin(self, G: np.ndarray, Bd: np.ndarray, Cd: float) -> np.ndarray:
        """Theorem 1: alpha_i - ||(G B_d)_i|| C_d - beta_i^2 / 2, per sliding variable."""
        GBd = G @ Bd
        rows = np.linalg.norm(GBd, axis=1)
        return np.asarray(self.alpha) - rows * Cd - np.asarray(self.beta) ** 2 / 2


@dataclass(frozen=True)
class BoundaryLayerLaw:
    """Sec. 4.1.5: u1 = -rho (GB)^T s / ||(GB)^T s|| outside, -rho (GB)^T s / eps inside."""

    rho: float
    epsilon: float
    kind: str = "boundary_layer"

    def discrete_loop_gain(self, GB: np.ndarray, Ts: float) -> float:
        """Inside the layer s' = -(rho/eps) GB (GB)^T s; its forward-Euler map at Ts is
        stable iff this gain, rho Ts / eps * lambda_max(GB GB^T), is below 2."""
        lam = float(np.max(np.linalg.eigvalsh(GB @ GB.T)))
        return self.rho * Ts / self.epsilon * lam


SlidingLaw = SecondOrderLaw | BoundaryLayerLaw


def _times(k, a, numbers=None):
    """``k * a`` for a symbolic scalar ``k``, rounded as the baked law's ``c * a`` (constant
    ``c``) is: CasADi folds ``c * (c2 * b)`` with constants into ``(c c2) * b``, so when
    ``a`` is such a product this returns ``(k c2) * b`` (the same numbers as the folded
    constant), else ``k * a``. Keeps the tunable law bit for bit the baked one at the
    design's numbers (a one-ulp difference grows without bound in a chaotic loop).
    ``numbers`` (a symbolic vector: the runtime matrices' entries) counts its symbols as
    such constants ``c2``: they are constants in the baked law."""
    if a.is_op(ca.OP_MUL):
        for i in (0, 1):
            d = a.dep(i)
            if d.is_constant() or (numbers is not None and numbers.numel() and d.is_symbolic()
                                   and ca.depends_on(d, numbers)):
                return (k * d) * a.dep(1 - i)
    return k * a


def runtime_matrix(shape, pattern, values):
    """An SX matrix of ``shape`` with a nonzero at each ``pattern`` entry (row-major order),
    holding ``values`` (symbols); structural zeros elsewhere, as the design's DM has."""
    rows, cols = shape
    M = ca.SX(rows, cols)
    for k, (i, j) in enumerate(pattern):
        M[i, j] = values[k]
    return M


#: The law matrices that ``IsmLaw(runtime_matrices=True)`` takes at run time, in this order:
#: the nominal gain K (Eq. 20), the manifold G (Eq. 21), G (A + B K) (the integral of Eq. 21)
#: and (G B)^-1 (the second-order law, Eq. 23) or (G B)^T (the boundary layer).
LAW_MATRICES = {"second_order": ("K", "G", "G_Acl", "GB_inv"), "boundary_layer": ("K", "G", "G_Acl", "GB_T")}


@dataclass(frozen=True)
class IsmLaw(ErrorLaw):
    """Eqs. (20)-(23) in discrete time at sample time Ts.

    State: ``sigma`` (the integral part of Eq. 21, so that s = G e - sigma), and for the
    second-order law ``w`` (the integral of u1s) and ``s_prev`` (for s' by backward
    difference, Remark 2). On the first sample (``first`` = 1) sigma is set to G e, so
    s(0) = 0 as Eq. (21) requires, and s' = 0.

    ``runtime_matrices`` (default False): the runtime ``gains`` also carry the law's matrices
    (:data:`LAW_MATRICES`, :meth:`law_matrices`), one number per nonzero of *this* design's
    matrix (:attr:`matrix_pattern`; names ``P_K[0,1]``, row-major), so that one Function serves
    every nominal design of this structure (``workbench tune --nominal``). Without ``gains``
    the law is the baked one either way.
    """

    system: ErrorSystem
    K: np.ndarray
    G: np.ndarray
    law: SlidingLaw
    prefix: str = ""
    runtime_matrices: bool = False

    @property
    def n_sliding(self) -> int:  # type: ignore[override]
        return self.G.shape[0]

    @property
    def discontinuous(self) -> bool:  # type: ignore[override]
        """The second-order law (Eq. 23) acts through sign(); the boundary layer is continuous."""
        return isinstance(self.law, SecondOrderLaw)

    @property
    def state_names(self) -> tuple[str, ...]:  # type: ignore[override]
        m = self.n_sliding
        names = [f"{self.prefix}sigma[{i}]" for i in range(m)]
        if isinstance(self.law, SecondOrderLaw):
            names += [f"{self.prefix}w[{i}]" for i in range(m)]
            names += [f"{self.prefix}s_prev[{i}]" for i in range(m)]
        return tuple(names)

    def law_matrices(self) -> dict[str, np.ndarray]:
        """The law's matrices (:data:`LAW_MATRICES`), the very numbers the baked graph holds:
        K, G, G (A + B K) as CasADi's product of DM(G) and DM(A + B K), (G B)^-1 by numpy (or
        (G B)^T)."""
        sys = self.system
        GB = self.G @ sys.B
        acl = ca.DM(sys.A + sys.B @ self.K)
        out = {"K": np.asarray(self.K, dtype=float), "G": np.asarray(self.G, dtype=float),
               "G_Acl": np.array(ca.DM(self.G) @ acl, dtype=float)}
        if isinstance(self.law, SecondOrderLaw):
            out["GB_inv"] = np.linalg.inv(GB)
        else:
            out["GB_T"] = np.array(GB.T, dtype=float)
        return out

    @cached_property
    def matrix_pattern(self) -> dict[str, tuple[tuple[int, int], ...]]:
        """Per law matrix, the entries (row-major) that are runtime numbers with
        ``runtime_matrices``: the nonzeros of this design's matrix (an entry that is exactly 0
        is a structural zero of the Function, as the baked graph skips it), except for
        G (A + B K), whose pattern is the product of the patterns of G and A + B K (every
        entry the product can make nonzero: the rounding of C (A + B K)^-1 (A + B K) leaves
        ulps at places that change with the poles or weights)."""
        mats = self.law_matrices()
        pattern = {k: v != 0 for k, v in mats.items()}
        acl = (self.system.A + self.system.B @ self.K) != 0
        pattern["G_Acl"] = ((pattern["G"].astype(int) @ acl.astype(int)) > 0) | pattern["G_Acl"]
        return {k: tuple((int(i), int(j)) for i, j in np.argwhere(v)) for k, v in pattern.items()}

    @property
    def _sliding_names(self) -> tuple[str, ...]:
        if isinstance(self.law, SecondOrderLaw):
            m = self.n_sliding
            return tuple(f"{self.prefix}{g}[{i}]" for g in ("alpha", "beta") for i in range(m))
        return (f"{self.prefix}rho", f"{self.prefix}epsilon")

    @property
    def tunable_names(self) -> tuple[str, ...]:  # type: ignore[override]
        """The sliding law's numbers: ``alpha[i]`` of every sliding variable, then ``beta[i]``
        (second-order law), or ``rho``, ``epsilon`` (boundary layer); prefixed. With
        ``runtime_matrices`` then the nonzeros of each law matrix (``P_K[0,1]``, ...)."""
        names = self._sliding_names
        if self.runtime_matrices:
            names += tuple(f"{self.prefix}{k}[{i},{j}]" for k, entries in self.matrix_pattern.items()
                           for i, j in entries)
        return names

    def _sliding_values(self) -> np.ndarray:
        if isinstance(self.law, SecondOrderLaw):
            m = self.n_sliding
            return np.concatenate([np.broadcast_to(np.asarray(self.law.alpha, dtype=float), (m,)),
                                   np.broadcast_to(np.asarray(self.law.beta, dtype=float), (m,))])
        return np.array([self.law.rho, self.law.epsilon], dtype=float)

    def tunable_values(self) -> np.ndarray:
        return self.values_for(self)

    def values_for(self, other: "IsmLaw") -> np.ndarray:
        """The ``gains`` with which this law's Function computes ``other``'s law (another
        design of the same structure: its sliding gains, and with ``runtime_matrices`` its
        matrices at this law's :attr:`matrix_pattern`).

        Raises
        ------
        DesignError
            ``other`` is not of this structure (another sliding law or size), or a matrix of
            ``other`` has a nonzero where this law has a structural zero (that candidate
            cannot be represented in this Function: it needs its own), or, without
            ``runtime_matrices``, ``other``'s K or G is not this law's (baked).
        """
        if (not isinstance(other, IsmLaw) or type(other.law) is not type(self.law)
                or other.G.shape != self.G.shape or other.K.shape != self.K.shape):
            raise DesignError(f"{self.prefix or 'ISM '}law: the candidate's law is not of this structure "
                              f"({type(self.law).__name__}, G {self.G.shape[0]}x{self.G.shape[1]})")
        values = [other._sliding_values()]
        if not self.runtime_matrices and not (np.array_equal(other.K, self.K) and np.array_equal(other.G, self.G)):
            raise DesignError(f"{self.prefix or 'ISM '}law: the candidate's K or G is not this law's, whose matrices are "
                              "baked into its Function: build the controller with_runtime_matrices() to run them")
        if self.runtime_matrices:
            theirs = other.law_matrices()
            for key, entries in self.matrix_pattern.items():
                v = theirs[key]
                outside = v.copy()
                for i, j in entries:
                    outside[i, j] = 0.0
                if np.any(outside != 0):
                    i, j = (int(x) for x in np.argwhere(outside != 0)[0])
                    raise DesignError(
                        f"{self.prefix}{key}[{i},{j}] = {v[i, j]:.17g} is nonzero where the compiled law has a "
                        f"structural zero (the design's {key}[{i},{j}] is 0): this candidate is not of the "
                        "loop's structure and needs a loop of its own")
                values.append(np.array([v[i, j] for i, j in entries], dtype=float))
        return np.concatenate(values)

    def _runtime(self, gains):
        """(sliding gains, law matrices) of ``gains``: matrices as DM constants (baked, or
        ``gains`` without ``runtime_matrices``) or as SX matrices of :attr:`matrix_pattern`."""
        n = len(self._sliding_names)
        if gains is None or not self.runtime_matrices:
            return (None if gains is None else gains[0:n]), {k: ca.DM(v) for k, v in self.law_matrices().items()}
        mats, at = {}, n
        for key, entries in self.matrix_pattern.items():
            shape = self.law_matrices()[key].shape
            mats[key] = runtime_matrix(shape, entries, [gains[at + k] for k in range(len(entries))])
            at += len(entries)
        return gains[0:n], mats

    def expressions(self, state, e, first, Ts, gains=None):
        """Eqs. (20)-(23) of one sample; ``gains`` (:attr:`tunable_names`) replaces the
        sliding law's numbers (and, with ``runtime_matrices``, its matrices) when given
        (ErrorLaw.expressions)."""
        gains = self._checked_gains(gains)
        gains, mat = self._runtime(gains)
        m = self.n_sliding
        G = mat["G"]
        sigma = ca.if_else(first, G @ e, state[0:m])
        s = G @ e - sigma
        u0 = mat["K"] @ e
        if isinstance(self.law, SecondOrderLaw):
            w, s_prev = state[m : 2 * m], state[2 * m : 3 * m]
            s_dot = ca.if_else(first, ca.DM.zeros(m), (s - s_prev) / Ts)
            if gains is None:
                alpha = ca.DM(self.law.alpha)
                beta = ca.DM(self.law.beta)
            else:
                alpha, beta = gains[0:m], gains[m : 2 * m]
            u1s = -alpha * ca.sign(s_dot + beta * ca.sqrt(ca.fabs(s)) * ca.sign(s))
            w_next = w + Ts * u1s
            u1 = mat["GB_inv"] @ w_next
            extra = [w_next, s]
        else:
            q = mat["GB_T"] @ s
            # max(||q||, eps) written so that its derivative is finite at q = 0 (the
            # linearised loop, simulation/linear.py; norm_2's is not), same values
            if gains is None:
                eps = self.law.epsilon
                num = -self.law.rho * q
            else:
                eps = gains[1]
                numbers = ca.vertcat(*ca.symvar(mat["GB_T"])) if self.runtime_matrices else None
                num = ca.vertcat(*(_times(-gains[0], q[i], numbers) for i in range(q.numel())))
            u1 = num / ca.fmax(ca.sqrt(ca.fmax(ca.sumsqr(q), eps**2)), eps)
            extra = []
        # forward Euler on purpose: in steady state it forces G (A + BK) e = 0, i.e. C e = 0
        # with G of Eq. (27) (Theorem 2). The ZOH-exact integral G (Phi + Gamma K - I) e
        # keeps s exactly constant without disturbance but moves the steady output off zero
        # (measured: 4e-3 m under the test's constant disturbance).
        sigma_next = sigma + Ts * (mat["G_Acl"] @ e)
        return u0 + u1, ca.vertcat(sigma_next, *extra), s

    def held_state(self, state, e, first, Ts, gains=None):
        """Conditional integration (docs/design.md#anti-windup): sigma and, for the
        second-order law, w keep their values (sigma after its first-sample start G e);
        s_prev still takes this sample's s, so s' stays the backward difference of s.
        The held state does not depend on the sliding gains (with ``runtime_matrices`` it
        takes G from ``gains``)."""
        gains = self._checked_gains(gains)
        G = self._runtime(gains)[1]["G"]
        m = self.n_sliding
        sigma = ca.if_else(first, G @ e, state[0:m])
        if isinstance(self.law, SecondOrderLaw):
            return ca.vertcat(sigma, state[m : 2 * m], G @ e - sigma)
        return sigma
