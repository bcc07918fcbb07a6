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


def _times(k, a):
    """``k * a`` for a symbolic scalar ``k``, rounded as the baked law's ``c * a`` (constant
    ``c``) is: CasADi folds ``c * (c2 * b)`` with constants into ``(c c2) * b``, so when
    ``a`` is such a product this returns ``(k c2) * b`` (the same numbers as the folded
    constant), else ``k * a``. Keeps the tunable law bit for bit the baked one at the
    design's numbers (a one-ulp difference grows without bound in a chaotic loop)."""
    if a.is_op(ca.OP_MUL):
        for i in (0, 1):
            if a.dep(i).is_constant():
                return (k * a.dep(i)) * a.dep(1 - i)
    return k * a


@dataclass(frozen=True)
class IsmLaw(ErrorLaw):
    """Eqs. (20)-(23) in discrete time at sample time Ts.

    State: ``sigma`` (the integral part of Eq. 21, so that s = G e - sigma), and for the
    second-order law ``w`` (the integral of u1s) and ``s_prev`` (for s' by backward
    difference, Remark 2). On the first sample (``first`` = 1) sigma is set to G e, so
    s(0) = 0 as Eq. (21) requires, and s' = 0.
    """

    system: ErrorSystem
    K: np.ndarray
    G: np.ndarray
    law: SlidingLaw
    prefix: str = ""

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

    @property
    def tunable_names(self) -> tuple[str, ...]:  # type: ignore[override]
        """The sliding law's numbers: ``alpha[i]`` of every sliding variable, then ``beta[i]``
        (second-order law), or ``rho``, ``epsilon`` (boundary layer); prefixed."""
        if isinstance(self.law, SecondOrderLaw):
            m = self.n_sliding
            return tuple(f"{self.prefix}{g}[{i}]" for g in ("alpha", "beta") for i in range(m))
        return (f"{self.prefix}rho", f"{self.prefix}epsilon")

    def tunable_values(self) -> np.ndarray:
        if isinstance(self.law, SecondOrderLaw):
            m = self.n_sliding
            return np.concatenate([np.broadcast_to(np.asarray(self.law.alpha, dtype=float), (m,)),
                                   np.broadcast_to(np.asarray(self.law.beta, dtype=float), (m,))])
        return np.array([self.law.rho, self.law.epsilon], dtype=float)

    def expressions(self, state, e, first, Ts, gains=None):
        """Eqs. (20)-(23) of one sample; ``gains`` (:attr:`tunable_names`) replaces the
        sliding law's numbers when given (ErrorLaw.expressions)."""
        gains = self._checked_gains(gains)
        m = self.n_sliding
        sys = self.system
        G = ca.DM(self.G)
        GB = self.G @ sys.B
        Acl = ca.DM(sys.A + sys.B @ self.K)
        sigma = ca.if_else(first, G @ e, state[0:m])
        s = G @ e - sigma
        u0 = ca.DM(self.K) @ e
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
            u1 = ca.DM(np.linalg.inv(GB)) @ w_next
            extra = [w_next, s]
        else:
            q = ca.DM(GB.T) @ s
            # max(||q||, eps) written so that its derivative is finite at q = 0 (the
            # linearised loop, simulation/linear.py; norm_2's is not), same values
            if gains is None:
                eps = self.law.epsilon
                num = -self.law.rho * q
            else:
                eps = gains[1]
                num = ca.vertcat(*(_times(-gains[0], q[i]) for i in range(q.numel())))
            u1 = num / ca.fmax(ca.sqrt(ca.fmax(ca.sumsqr(q), eps**2)), eps)
            extra = []
        # forward Euler on purpose: in steady state it forces G (A + BK) e = 0, i.e. C e = 0
        # with G of Eq. (27) (Theorem 2). The ZOH-exact integral G (Phi + Gamma K - I) e
        # keeps s exactly constant without disturbance but moves the steady output off zero
        # (measured: 4e-3 m under the test's constant disturbance).
        sigma_next = sigma + Ts * (G @ Acl @ e)
        return u0 + u1, ca.vertcat(sigma_next, *extra), s

    def held_state(self, state, e, first, Ts, gains=None):
        """Conditional integration (docs/design.md#anti-windup): sigma and, for the
        second-order law, w keep their values (sigma after its first-sample start G e);
        s_prev still takes this sample's s, so s' stays the backward difference of s.
        The held state does not depend on the gains (``gains`` is only checked)."""
        self._checked_gains(gains)
        m = self.n_sliding
        G = ca.DM(self.G)
        sigma = ca.if_else(first, G @ e, state[0:m])
        if isinstance(self.law, SecondOrderLaw):
            return ca.vertcat(sigma, state[m : 2 * m], G @ e - sigma)
        return sigma
