"""The starting point of an identification: equation-error least squares of the rotational and heave dynamics.

With the full rigid-body state measured, Eqs. (10), (11) and (38) are linear in the
parameters that an identification frees by default, once the derivatives of the measured
velocity and rates are known (here from a Savitzky-Golay filter) and the flapping states are
reconstructed:

* Eq. (38), for a time constant tau_f, is a first-order filter of the logged cyclics,
  ``tau_f dbar' = -tau_f q - dbar + delta``, integrated exactly over each sample (ZOH);
* Eq. (11) row i, ``omega_i' + [J^-1 (omega x J omega)]_i = A[i] . omega + B[i] . [col, dbar_lon,
  dbar_lat, ped]``, is an ordinary least-squares problem in the free entries of A[i] and
  B[i] (the fixed ones move to the left-hand side);
* tau_f, when free, minimises the rotational residual (a bounded scalar search);
* Eq. (10), ``V' - g e3 + R(Theta) e3 g = R(Theta) e3 (Z_w w + Z_col col)``, is a least-squares
  problem in Z_w and Z_col.

The result is biased by the noise on the regressors and by the derivative filter (that is
why the output-error fit follows), but it starts the fit inside its region of quadratic
convergence from an airframe file that may be far off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import lfilter, savgol_filter

from ..model.helicopter import PARAMETER_NAMES
from .log import FlightLog
from .parameters import FreeParameter

__all__ = ["EquationErrorFit", "equation_error", "flapping_states"]

_IDX = {n: i for i, n in enumerate(PARAMETER_NAMES)}


@dataclass(frozen=True)
class EquationErrorFit:
    """The equation-error estimate: the full parameter vector and, per log, the reconstructed
    flapping states (N, 2) that start the shooting nodes."""

    p: np.ndarray
    flapping: tuple[np.ndarray, ...]
    rotational_rms: float
    translational_rms: float


def flapping_states(log: FlightLog, tau: float) -> np.ndarray:
    """``[dbar_lon, dbar_lat]`` of Eq. (38) driven by the logged cyclics and rates, from the
    steady state of the first sample, integrated exactly with the inputs held."""
    a = float(np.exp(-log.sample_time / tau))  # a log is uniformly sampled
    drive = np.column_stack([log.u[:, 1] - tau * log.y[:, 10], log.u[:, 2] - tau * log.y[:, 9]])
    # b[k+1] = a b[k] + (1 - a) drive[k], b[0] = drive[0]
    out, _ = lfilter([0.0, 1.0 - a], [1.0, -a], drive, axis=0, zi=drive[0][None, :])
    return out


def _derivative(log: FlightLog, cols: slice) -> np.ndarray:
    window = min(31, log.n_samples - (1 - log.n_samples % 2))
    window = window if window % 2 else window - 1
    return savgol_filter(log.y[:, cols], window, 3, deriv=1, delta=log.sample_time, axis=0)


def _inertia(p: np.ndarray) -> np.ndarray:
    Jxx, Jyy, Jzz, Jxz = (p[_IDX[n]] for n in ("Jxx", "Jyy", "Jzz", "Jxz"))
    return np.array([[Jxx, 0, -Jxz], [0, Jyy, 0], [-Jxz, 0, Jzz]])


def _rotational(logs, p, free_names, tau, omega_dot):
    """Least squares of the free A, B entries for a given tau; returns (p, rms residual)."""
    J = _inertia(p)
    Jinv = np.linalg.inv(J)
    p = p.copy()
    rows_res = []
    om = np.vstack([lg.y[:, 9:12] for lg in logs])
    applied = np.vstack([np.column_stack([lg.u[:, 0], flapping_states(lg, tau), lg.u[:, 3]]) for lg in logs])
    gyro = np.cross(om, om @ J.T) @ Jinv.T
    lhs_all = omega_dot + gyro
    regress = np.hstack([om, applied])  # columns A[i][0..2], B[i][0..3]
    for i in range(3):
        names = [f"A[{i}][{j}]" for j in range(3)] + [f"B[{i}][{j}]" for j in range(4)]
        coef = np.array([p[_IDX[n]] for n in names])
        is_free = np.array([n in free_names for n in names])
        lhs = lhs_all[:, i] - regress[:, ~is_free] @ coef[~is_free]
        if is_free.any():
            sol = _ridge(regress[:, is_free], lhs, coef[is_free])
            for n, v in zip(np.array(names)[is_free], sol):
                p[_IDX[n]] = v
            lhs = lhs - regress[:, is_free] @ sol
        rows_res.append(lhs)
    return p, float(np.sqrt(np.mean(np.square(rows_res))))


def _ridge(X: np.ndarray, y: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """Least squares of ``X b = y`` with a tiny pull towards ``prior`` (1e-9 of each
    regressor's energy): a parameter whose regressor never moved (an input held at zero)
    keeps its initial value instead of the minimum-norm zero."""
    G = X.T @ X
    lam = 1e-9 * np.maximum(np.diag(G), 1e-300) + 1e-300
    lam = np.where(np.diag(G) > 1e-12 * max(float(np.max(np.diag(G))), 1e-300), lam, 1.0)
    return np.linalg.solve(G + np.diag(lam), X.T @ y + lam * prior)


def _rotation_e3(theta: np.ndarray) -> np.ndarray:
    """Third column of R(Theta), Eq. (6)."""
    phi, th, psi = theta[:, 0], theta[:, 1], theta[:, 2]
    return np.column_stack([np.cos(phi) * np.sin(th) * np.cos(psi) + np.sin(phi) * np.sin(psi),
                            np.cos(phi) * np.sin(th) * np.sin(psi) - np.sin(phi) * np.cos(psi),
                            np.cos(phi) * np.cos(th)])


def equation_error(logs: list[FlightLog], p0: np.ndarray, free: tuple[FreeParameter, ...]) -> EquationErrorFit:
    """Equation-error estimates of the free Z_w, Z_col, A, B and tau_f (module docstring);
    every other entry of ``p0`` (mass, inertia, gravity) is kept."""
    names = {f.name for f in free}
    p = np.array(p0, dtype=float)
    omega_dot = np.vstack([_derivative(lg, slice(9, 12)) for lg in logs])
    if "tau_f" in names:
        tau0 = p[_IDX["tau_f"]]
        res = minimize_scalar(lambda lt: _rotational(logs, p, names, float(np.exp(lt)), omega_dot)[1],
                              bounds=(np.log(tau0 / 5), np.log(tau0 * 5)), method="bounded",
                              options={"xatol": 1e-4})
        p[_IDX["tau_f"]] = float(np.exp(res.x))
    p, rot_rms = _rotational(logs, p, names, p[_IDX["tau_f"]], omega_dot)
    # Eq. (10): V' - g e3 + R e3 g = R e3 (Z_w w + Z_col col)
    g = p[_IDX["gravity"]]
    vdot = np.vstack([_derivative(lg, slice(3, 6)) for lg in logs])
    e3r = np.vstack([_rotation_e3(lg.y[:, 6:9]) for lg in logs])
    w = np.concatenate([lg.y[:, 5] for lg in logs])
    col = np.concatenate([lg.u[:, 0] for lg in logs])
    lhs = (vdot - np.array([0, 0, g]) + e3r * g).ravel()
    regress = {"Z_w": (e3r * w[:, None]).ravel(), "Z_col": (e3r * col[:, None]).ravel()}
    fixed = [n for n in regress if n not in names]
    for n in fixed:
        lhs = lhs - regress[n] * p[_IDX[n]]
    free_t = [n for n in regress if n in names]
    if free_t:
        sol = _ridge(np.column_stack([regress[n] for n in free_t]), lhs, np.array([p[_IDX[n]] for n in free_t]))
        for n, v in zip(free_t, sol):
            p[_IDX[n]] = v
        lhs = lhs - np.column_stack([regress[n] for n in free_t]) @ sol
    flap = tuple(flapping_states(lg, p[_IDX["tau_f"]]) for lg in logs)
    return EquationErrorFit(p=p, flapping=flap, rotational_rms=rot_rms,
                            translational_rms=float(np.sqrt(np.mean(lhs ** 2))))
