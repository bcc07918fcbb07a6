"""The linear error systems (29)-(30), built from the derived linearization.

Position (29):  e_P'   = A_Pe e_P + B_Pe (f_Pe + u_P) + B_Pd d_P,    y = C_Pe e_P
Yaw (30):       e_psi' = A_psi e_psi + B_psi (f_psi_e + u_psi) + B_psi_d d_psi

Dimensions and structure come from the :class:`FeedbackLinearization`: each output of
relative degree r contributes an integrator chain of length r (Brunovsky form; the error
coordinates are the chain by construction, e_k' = e_{k+1}); the disturbance columns are
the blocks of error rows that the lumped disturbances reach (``disturbance_channels``),
which gives d_P = [Delta_F; M_p] (unmatched, matched) and d_psi = M_psi.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control
import numpy as np

from ..errors import ModelError
from ..model.linearization import FeedbackLinearization

__all__ = ["ErrorSystem", "ErrorSystems", "error_systems"]


@dataclass(frozen=True)
class ErrorSystem:
    """One error subsystem x' = A x + B u + B_d d, y = C x (Eqs. 29-30).

    Attributes
    ----------
    A, B, Bd, C : numpy.ndarray
    state_names, disturbance_names : tuple of str
    matched : tuple of bool
        For each disturbance column block, whether it acts in the range of B (Remark 1).
    """

    name: str
    A: np.ndarray
    B: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    state_names: tuple[str, ...]
    disturbance_names: tuple[str, ...]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def matched_columns(self) -> np.ndarray:
        """Boolean mask of the columns of B_d that lie in the range of B (Remark 3)."""
        P = self.B @ np.linalg.pinv(self.B)
        return np.array([np.allclose(P @ c, c) for c in self.Bd.T])

    @cached_property
    def ss(self) -> control.StateSpace:
        """python-control StateSpace with inputs [u; d] and outputs y = C x."""
        inputs = [f"u[{i}]" for i in range(self.m)] + list(self.disturbance_names)
        return control.ss(
            self.A, np.hstack([self.B, self.Bd]), self.C, 0,
            inputs=inputs, states=list(self.state_names),
            outputs=[f"y[{i}]" for i in range(self.C.shape[0])], name=self.name,
        )


@dataclass(frozen=True)
class ErrorSystems:
    position: ErrorSystem
    yaw: ErrorSystem


def _chain(n_outputs: int, degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Brunovsky chain for ``n_outputs`` outputs of equal relative degree, ordered by
    derivative then axis (e_1 of all axes, then e_2, ...), as in Eq. (29)."""
    I = np.eye(n_outputs)
    A = np.kron(np.eye(degree, k=1), I)
    B = np.kron(np.eye(degree)[:, [-1]], I)
    C = np.kron(np.eye(degree)[[0], :], I)
    return A, B, C


def _disturbance_blocks(E: np.ndarray, rows: range, block: int, tol: float = 1e-9) -> list[int]:
    """Indices (within ``rows``, in units of ``block``) of the row blocks that d reaches."""
    out = []
    for k in range(len(rows) // block):
        sl = [rows[k * block + j] for j in range(block)]
        if np.max(np.abs(E[sl])) > tol:
            out.append(k)
    return out


def error_systems(lin: FeedbackLinearization, *, samples: int = 4) -> ErrorSystems:
    """Build (29)-(30) from the derived linearization.

    Parameters
    ----------
    lin : FeedbackLinearization
    samples : int
        Random admissible states at which the disturbance channels are probed.
    """
    rd = lin.relative_degrees
    if len(set(rd[:3])) != 1:
        raise ModelError(f"position outputs have unequal relative degrees {rd[:3]}")
    rP, rpsi = rd[0], rd[3]
    nP = 3 * rP
    rng = np.random.default_rng(29)
    E = sum(np.abs(np.asarray(lin.disturbance_channels(lin.random_extended_state(rng)))) for _ in range(samples))

    A, B, C = _chain(3, rP)
    blocks = _disturbance_blocks(E, range(0, nP), 3)
    Bd = np.hstack([np.kron(np.eye(rP)[:, [k]], np.eye(3)) for k in blocks])
    names = {1: "Delta_F", rP - 1: "M_p"}
    dnames = tuple(f"{names.get(k, f'd_e{k + 1}')}[{a}]" for k in blocks for a in "xyz")
    position = ErrorSystem(
        "position_error", A, B, Bd, C,
        tuple(f"e_P{k + 1}{a}" for k in range(rP) for a in "xyz"), dnames,
    )

    Ay, By, Cy = _chain(1, rpsi)
    yblocks = _disturbance_blocks(E, range(nP, nP + rpsi), 1)
    Bdy = np.hstack([np.eye(rpsi)[:, [k]] for k in yblocks])
    yaw = ErrorSystem(
        "yaw_error", Ay, By, Bdy, Cy,
        tuple(f"e_psi{k + 1}" for k in range(rpsi)),
        tuple("M_psi" if k == rpsi - 1 else f"d_psi{k + 1}" for k in yblocks),
    )
    return ErrorSystems(position=position, yaw=yaw)
