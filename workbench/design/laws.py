"""The interface of every discrete-time law in error coordinates, and the nominal law u = K e.

:class:`ErrorLaw` is what the controller (:mod:`workbench.design.controller`) composes with the
linearization: the nominal gain alone (:class:`NominalLaw`, Sec. 4.1.1), the integral sliding-mode
laws (:mod:`workbench.design.ism`) and the backstepping observer law (:mod:`workbench.design.bsdo`).
"""

from __future__ import annotations

from dataclasses import dataclass

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import DesignError

if TYPE_CHECKING:
    from .error_dynamics import ErrorSystem

__all__ = [
    "ErrorLaw",
    "NominalLaw",
]


# --------------------------------------------------------------------- error-space laws
class ErrorLaw:
    """A discrete-time law in error coordinates: (state, e, first) -> (nu, state+, s).

    ``nu`` is what the law adds to ``-f``: the subsystem's input is u = -f + nu, so on the
    linear error system (29)-(30) the closed loop is e' = A e + B nu + B_d d.
    """

    state_names: tuple[str, ...] = ()
    n_sliding: int = 0
    #: True when the law acts through a discontinuity at s = 0 (``sign``): its states then
    #: neither move nor act in a linearisation at hover (simulation/linear.py).
    discontinuous: bool = False
    #: The law's numbers that may be given at run time (the ``gains`` argument of
    #: :meth:`expressions`), in the order of that vector; none by default.
    tunable_names: tuple[str, ...] = ()

    def tunable_values(self) -> np.ndarray:
        """The law's own values of :attr:`tunable_names` (the design's numbers)."""
        return np.zeros(0)

    def _checked_gains(self, gains):
        """``gains`` unchanged, after checking its length against :attr:`tunable_names`."""
        if gains is not None:
            n = gains.numel() if hasattr(gains, "numel") else int(np.size(gains))
            if n != len(self.tunable_names):
                raise DesignError(f"gains: expected {len(self.tunable_names)} entries "
                                  f"({', '.join(self.tunable_names) or 'none'}), found {n}")
        return gains

    def expressions(self, state, e, first, Ts, gains=None):  # pragma: no cover - interface
        """``(nu, state_next, s)`` of one sample.

        ``gains`` is None (the law's own numbers, baked into the graph as constants) or a
        symbolic vector of :attr:`tunable_names` that replaces them (the same formulas, the
        numbers become inputs: ``Controller.step_tunable``).
        """
        raise NotImplementedError

    def held_state(self, state, e, first, Ts, gains=None):
        """The next state when the controller suspends integration (anti-windup).

        The controller stores it instead of ``expressions(...)[1]`` on a sample where a
        command this law drives is at its amplitude or rate limit (conditional
        integration, docs/design.md#anti-windup). A law without integrators (this default)
        returns its ordinary next state. ``gains`` as in :meth:`expressions`.
        """
        return self.expressions(state, e, first, Ts, gains)[1]

    def initial_state(self) -> np.ndarray:
        return np.zeros(len(self.state_names))


@dataclass(frozen=True)
class NominalLaw(ErrorLaw):
    """u0 = K e alone (Sec. 4.1.1 pole placement, or any nominal gain)."""

    system: ErrorSystem
    K: np.ndarray
    state_names: tuple[str, ...] = ()
    n_sliding: int = 0

    def expressions(self, state, e, first, Ts, gains=None):
        self._checked_gains(gains)  # no tunable numbers: gains is None or empty
        return ca.DM(self.K) @ e, state, ca.SX(0, 1)
