"""Standard errors, confidence intervals, correlations and identifiability of an output-error estimate.

For output error with white Gaussian measurement noise of standard deviation sigma_j per
output (estimated from the residuals at the optimum), the Fisher information of the
parameters and the initial states of the logs is

    F = sum_k (dy_k / d(x0, theta))^T W (dy_k / d(x0, theta)),     W = diag(1 / sigma_j^2),

and its inverse bounds the covariance of any unbiased estimator (Cramér-Rao); the
maximum-likelihood estimate attains it asymptotically. The multiple-shooting fit already
holds, per interval, the Gauss-Newton block ``H_i`` with respect to its own node and theta,
and the sensitivity of the interval's end: chaining those (``d node_{i+1} = S_i d(node_i,
theta)``) gives ``F`` with respect to each log's initial state and theta exactly, with no
new integration. The initial states are nuisance parameters: the covariance of theta is the
inverse of their Schur complement.

A parameter is reported as **not determined** when its 95 % interval is wider than its own
magnitude (half-width > 50 % of |estimate|, or of its scale for an estimate near zero), or
when it is correlated with another free parameter beyond 0.95; a direction of the
information matrix with no information at all (a structurally unidentifiable parameter,
such as the mass, on which the motion does not depend) gives an infinite interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

from .estimator import ShootingFit
from .parameters import FreeParameter
from .shooting import NX, Intervals

__all__ = ["Uncertainty", "fisher_information", "parameter_uncertainty", "CORRELATION_LIMIT",
           "RELATIVE_WIDTH_LIMIT", "chained_sensitivities"]

#: |correlation| above which two parameters are reported as not separately determined.
CORRELATION_LIMIT = 0.95
#: 95 % half-width, relative to |estimate| (or its scale), above which a parameter is not determined.
RELATIVE_WIDTH_LIMIT = 0.5
#: Eigenvalues of the (scaled) information below this fraction of the largest carry no information.
NULL_FRACTION = 1e-12


@dataclass(frozen=True)
class Uncertainty:
    """Covariance of the free parameters and what it says about them.

    Attributes
    ----------
    covariance : ndarray (n, n)
        Of the physical parameters (units of :attr:`FreeParameter.unit` squared); ``inf`` on
        the diagonal of a parameter with a direction of no information.
    standard_error : ndarray (n,)
    lower, upper : ndarray (n,)
        The ``level`` confidence interval (normal approximation).
    correlation : ndarray (n, n)
    warnings : tuple of str
        One line per parameter that the data do not determine, naming the input that would.
    determined : ndarray of bool (n,)
        False for a parameter with a warning.
    level : float
    """

    covariance: np.ndarray
    standard_error: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    correlation: np.ndarray
    warnings: tuple[str, ...]
    determined: np.ndarray
    level: float = 0.95


def chained_sensitivities(fit: ShootingFit, iv: Intervals, n_theta: int):
    """Per interval i, ``T_i = d (node_i, xi) / d (x0 of its log, xi)`` (nz x nz)."""
    nz = NX + n_theta
    T = [None] * iv.n
    for i in range(iv.n):
        if i in iv.starts:
            T[i] = np.eye(nz)
        else:
            prev = T[i - 1]
            Ti = np.zeros((nz, nz))
            Ti[:NX] = fit.S_end[i - 1] @ prev
            Ti[NX:, NX:] = np.eye(n_theta)
            T[i] = Ti
    return T


def fisher_information(fit: ShootingFit, iv: Intervals, n_theta: int) -> tuple[np.ndarray, int]:
    """The information of ``(x0 of every log, xi)``, ``(14 L + n) x (14 L + n)``, and L."""
    L = len(iv.starts)
    T = chained_sensitivities(fit, iv, n_theta)
    F = np.zeros((NX * L + n_theta, NX * L + n_theta))
    for i in range(iv.n):
        Fi = T[i].T @ fit.H[i] @ T[i]
        ell = int(iv.log_of[i])
        xs = slice(NX * ell, NX * (ell + 1))
        ts = slice(NX * L, NX * L + n_theta)
        F[xs, xs] += Fi[:NX, :NX]
        F[xs, ts] += Fi[:NX, NX:]
        F[ts, xs] += Fi[NX:, :NX]
        F[ts, ts] += Fi[NX:, NX:]
    return F, L


def parameter_uncertainty(fit: ShootingFit, iv: Intervals, free: tuple[FreeParameter, ...], scale: np.ndarray,
                          *, level: float = 0.95) -> Uncertainty:
    """Covariance, intervals, correlations and warnings of the free parameters at ``fit``."""
    n = len(free)
    F, L = fisher_information(fit, iv, n)
    # Jacobi-scaled before the eigen-decomposition: the information of a long log's initial
    # position grows like t^4 while that of a rotor derivative does not, and unscaled the
    # spread of its eigenvalues would hide real information below the null threshold.
    d = np.sqrt(np.maximum(np.diag(F), 0.0))
    d = np.where(d > 0, d, 1.0)
    Fs = F / np.outer(d, d)
    w, V = np.linalg.eigh(0.5 * (Fs + Fs.T))
    null = w <= NULL_FRACTION * max(float(w.max()), 1e-300)
    inv_w = np.where(null, 0.0, 1.0 / np.where(null, 1.0, w))
    cov_all = ((V * inv_w) @ V.T) / np.outer(d, d)
    ts = slice(NX * L, NX * L + n)
    cov_xi = cov_all[ts, ts]
    zero_info = np.diag(F)[ts] <= 0
    undetermined = zero_info | (np.abs(V[ts][:, null]).max(axis=1) > 1e-3 if null.any() else zero_info)
    cov = cov_xi * np.outer(scale, scale)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    se[undetermined] = np.inf
    d = np.where(se > 0, se, 1.0)
    corr = cov / np.outer(d, d)
    corr[undetermined, :] = np.nan
    corr[:, undetermined] = np.nan
    np.fill_diagonal(corr, 1.0)
    z = float(norm.ppf(0.5 + level / 2))
    theta = fit.xi * scale
    lower, upper = theta - z * se, theta + z * se
    warnings, determined = [], np.ones(n, bool)
    for i, f in enumerate(free):
        reasons = []
        ref = abs(theta[i]) if abs(theta[i]) > 0.1 * scale[i] else scale[i]
        if undetermined[i]:
            reasons.append("the data hold no information on it")
        elif z * se[i] > RELATIVE_WIDTH_LIMIT * ref:
            reasons.append(f"its {100 * level:g} % interval is +-{z * se[i]:.3g} {f.unit}, "
                           f"{100 * z * se[i] / ref:.0f} % of {'its value' if ref != scale[i] else 'its scale'}")
        partners = [(free[j].key, corr[i, j]) for j in range(n)
                    if j != i and np.isfinite(corr[i, j]) and abs(corr[i, j]) > CORRELATION_LIMIT]
        if partners:
            reasons.append("correlated with " + ", ".join(f"{k} ({c:+.3f})" for k, c in partners))
        if reasons:
            determined[i] = False
            what = "not separately determined" if len(reasons) == 1 and partners else "not determined"
            tail = " (the logs fix mainly the combination)" if partners else ""
            warnings.append(f"{f.key} is {what} by these logs: {'; '.join(reasons)}{tail}. "
                            f"Excite it with {f.excited_by}.")
    return Uncertainty(covariance=cov, standard_error=se, lower=lower, upper=upper, correlation=corr,
                       warnings=tuple(warnings), determined=determined, level=level)
