"""The result object returned by every nominal-gain synthesis of :mod:`workbench.design.synthesis`.

Convention (the paper's, Sec. 4.1.1): the nominal input is ``u = K x`` and the closed loop
is ``A + B K``; for the error systems (29)-(30) of Jiang, Lin & Song (2019) the gains are
negative, e.g. ``K_Pe = -[1800 I, 2430 I, 679 I, 50 I]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["GainResult", "METHODS"]

#: The values :attr:`GainResult.method` can take.
METHODS = ("pole_placement", "lqr_riccati", "lqr_lmi", "hinf_lmi", "hinf_riccati")


def _readonly(a: Any, dtype: Any = float) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class GainResult:
    """A state-feedback gain together with the evidence that it is what it claims to be.

    Parameters
    ----------
    K : numpy.ndarray, shape (m, n)
        The gain, applied as ``u = K x`` (closed loop ``A + B K``).
    method : str
        One of :data:`METHODS`: ``"pole_placement"``, ``"lqr_riccati"``, ``"lqr_lmi"``,
        ``"hinf_lmi"``, ``"hinf_riccati"`` (the Riccati answer given when the LMI failed).
    closed_loop_eigenvalues : numpy.ndarray, shape (n,)
        Eigenvalues of ``A + B K``, recomputed from the returned ``K`` (complex dtype).
    gamma : float or None
        H-infinity only: the bound ``gamma`` of the bounded-real-lemma LMI that certifies
        the returned gain (for a minimum-gamma synthesis, the backed-off gamma at which the
        central gain was extracted; the LMI optimum is ``info["gamma_min"]``).
    achieved_hinf_norm : float or None
        H-infinity only: ``||(A + B K, Bw, Cz + Dz K, 0)||_inf`` computed independently of the
        LMI (slycot ``ab13dd`` through :func:`control.linfnorm`, or the Hamiltonian
        iteration of :func:`workbench.design.synthesis.checks.hinf_norm`).
    lmi_residual : float or None
        LMI methods only: the most positive eigenvalue of the LMI block that must be
        negative semidefinite, recomputed in the original coordinates from the *extracted*
        numbers (``X`` and ``Y = K X``, or ``P``). ``<= 0`` up to round-off; the relative
        value and the tolerance used are in ``info["lmi_residual_rel"]`` and
        ``info["lmi_tol_rel"]``; the minimum eigenvalue of ``X`` (or ``P``) is in
        ``info["x_min_eig"]`` (``info["p_min_eig"]``).
    solver : str or None
        The SDP solver (LMI methods) or the library routine used.
    solver_status : str or None
        The solver's status (cvxpy's status string for LMI methods).
    note : str or None
        Set when the answer did not come the usual way: an LMI solved only in rescaled
        coordinates, or the Riccati answer given because the LMI failed (the failed attempts
        are in ``info["lmi_failures"]``). None otherwise.
    info : dict
        Anything else worth reporting: the Lyapunov / LMI matrices (``"P"``, ``"X"``),
        iteration counts, wall times (``"time_s"``), the decoupled blocks solved, the
        state scaling used, warnings raised by the library, ...
    """

    K: np.ndarray
    method: str
    closed_loop_eigenvalues: np.ndarray
    gamma: float | None = None
    achieved_hinf_norm: float | None = None
    lmi_residual: float | None = None
    solver: str | None = None
    solver_status: str | None = None
    info: dict = field(default_factory=dict)
    note: str | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"GainResult.method must be one of {METHODS}, found {self.method!r}")
        K = np.array(self.K, dtype=float, copy=True)
        if K.ndim != 2:
            raise ValueError(f"GainResult.K must be a 2-D (m x n) array, found shape {K.shape}")
        K.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(
            self, "closed_loop_eigenvalues", _readonly(self.closed_loop_eigenvalues, complex)
        )
        for name in ("gamma", "achieved_hinf_norm", "lmi_residual"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, float(value))

    @property
    def spectral_abscissa(self) -> float:
        """Largest real part of the closed-loop eigenvalues (< 0 means Hurwitz)."""
        ev = self.closed_loop_eigenvalues
        return float(np.max(ev.real)) if ev.size else float("-inf")

    @property
    def is_stable(self) -> bool:
        """True if every closed-loop eigenvalue has a strictly negative real part."""
        return self.spectral_abscissa < 0.0

    def to_dict(self) -> dict:
        """A JSON-friendly summary (lists and floats; complex eigenvalues as ``[re, im]``).

        Matrices in :attr:`info` are converted to nested lists; other non-scalar entries are
        converted with ``repr``.
        """

        def conv(v: Any) -> Any:
            if isinstance(v, np.ndarray):
                if np.iscomplexobj(v):
                    return [[float(z.real), float(z.imag)] for z in v.ravel()]
                return v.tolist()
            if isinstance(v, (np.floating, np.integer)):
                return v.item()
            if isinstance(v, (list, tuple)):
                return [conv(x) for x in v]
            if isinstance(v, dict):
                return {str(k): conv(x) for k, x in v.items()}
            if v is None or isinstance(v, (bool, int, float, str)):
                return v
            return repr(v)

        return {
            "K": self.K.tolist(),
            "method": self.method,
            "closed_loop_eigenvalues": conv(self.closed_loop_eigenvalues),
            "gamma": self.gamma,
            "achieved_hinf_norm": self.achieved_hinf_norm,
            "lmi_residual": self.lmi_residual,
            "solver": self.solver,
            "solver_status": self.solver_status,
            "info": conv(self.info),
            "note": self.note,
        }
