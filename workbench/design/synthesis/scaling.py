"""State and weight scaling of the syntheses' LMIs (a change of coordinates, then back).

A change of state coordinates ``x = T x~`` leaves the LQR gain (``K~ = K T``) and the
minimum H-infinity gamma unchanged, but not the numerical conditioning of the LMIs: on a
stiff plant, or on a copy of a well-posed problem rescaled by a diagonal ``D``, the SDP
solver fails in the given coordinates and succeeds in balanced ones. Two scalings are
offered; the syntheses use them only when the unscaled LMI fails, so a problem that is
solved unscaled (the paper's chains of Eqs. (29)-(30)) gets bit-identical numbers:

- :func:`balancing` -- a diagonal similarity from :func:`scipy.linalg.matrix_balance`
  (LAPACK ``gebal``, powers of two, so exact in floating point);
- :func:`congruence` -- ``T`` from the Cholesky factor of a reference Gramian-like matrix
  (a Riccati solution), so that the LMI variable is near the identity.

Every answer found in scaled coordinates is mapped back and checked in the original ones
(recomputed LMI, ``X > 0``, Hurwitz, independent norm) by the callers.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["balancing", "congruence", "weight_scale"]


def balancing(A: np.ndarray) -> np.ndarray:
    """Diagonal ``T`` (as a matrix) with ``T^-1 A T`` balanced (row and column norms alike).

    The identity for the integrator chains of Eqs. (29)-(30) (already balanced).
    """
    _Ab, (s, _perm) = sla.matrix_balance(A, permute=False, separate=True)
    return np.diag(np.asarray(s, dtype=float))


def congruence(M: np.ndarray) -> np.ndarray | None:
    """``T`` with ``T^-1 M T^-T = I`` (``T`` = the Cholesky factor of the symmetric ``M > 0``),
    or None if ``M`` is not numerically positive definite."""
    try:
        return np.linalg.cholesky(0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        return None


def weight_scale(*mats: np.ndarray) -> float:
    """The largest absolute entry of ``mats`` (at least the smallest normal float): the factor
    the weights are divided by before an LMI (the gain is invariant, the cost scales)."""
    vals = [float(np.max(np.abs(M))) for M in mats if M.size]
    return max(vals + [np.finfo(float).tiny])
