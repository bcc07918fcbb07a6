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

    def values_for(self, other: ErrorLaw) -> np.ndarray:
        """The ``gains`` with which this law's Function computes ``other``'s law (another
        design of the same structure); by default ``other``'s own :meth:`tunable_values`
        (DesignError when its :attr:`tunable_names` are not this law's)."""
        if tuple(other.tunable_names) != tuple(self.tunable_names) or type(other) is not type(self):
            raise DesignError(f"the candidate's law ({type(other).__name__}: {', '.join(other.tunable_names) or 'no gains'}) "
                              f"is not of this structure ({type(self).__name__}: {', '.join(self.tunable_names) or 'no gains'})")
        return np.asarray(other.tunable_values(), dtype=float)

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
    """u0 = K e alone (Sec. 4.1.1 pole placement, or any nominal gain).

    ``runtime_matrices`` (default False): ``gains`` carries K, one number per nonzero of this
    design's K (``K[i,j]``, row-major), as :class:`workbench.design.ism.IsmLaw` does."""

    system: ErrorSystem
    K: np.ndarray
    state_names: tuple[str, ...] = ()
    n_sliding: int = 0
    runtime_matrices: bool = False

    @property
    def _pattern(self) -> tuple[tuple[int, int], ...]:
        return tuple((int(i), int(j)) for i, j in np.argwhere(np.asarray(self.K) != 0))

    @property
    def tunable_names(self) -> tuple[str, ...]:  # type: ignore[override]
        return tuple(f"K[{i},{j}]" for i, j in self._pattern) if self.runtime_matrices else ()

    def tunable_values(self) -> np.ndarray:
        return self.values_for(self)

    def values_for(self, other: ErrorLaw) -> np.ndarray:
        """``other``'s K at this law's nonzeros (with ``runtime_matrices``; else nothing).
        DesignError when ``other`` is not a NominalLaw of this shape, or its K has a nonzero
        where this K is 0 (a structural zero of the Function), or, without
        ``runtime_matrices``, its K is not this law's (baked into the Function)."""
        if not isinstance(other, NominalLaw) or np.shape(other.K) != np.shape(self.K):
            raise DesignError(f"the candidate's law ({type(other).__name__}) is not of this structure "
                              f"(a nominal gain K {np.shape(self.K)[0]}x{np.shape(self.K)[1]})")
        if not self.runtime_matrices:
            if not np.array_equal(np.asarray(other.K, dtype=float), np.asarray(self.K, dtype=float)):
                raise DesignError("the candidate's K is not this law's, whose K is baked into its Function: "
                                  "build the controller with_runtime_matrices() to run other gains")
            return np.zeros(0)
        K = np.asarray(other.K, dtype=float)
        outside = K.copy()
        for i, j in self._pattern:
            outside[i, j] = 0.0
        if np.any(outside != 0):
            i, j = (int(x) for x in np.argwhere(outside != 0)[0])
            raise DesignError(f"K[{i},{j}] = {K[i, j]:.17g} is nonzero where the compiled law has a structural "
                              "zero (the design's K is 0 there): this candidate needs a loop of its own")
        return np.array([K[i, j] for i, j in self._pattern], dtype=float)

    def expressions(self, state, e, first, Ts, gains=None):
        self._checked_gains(gains)  # no tunable numbers unless runtime_matrices: gains is None or empty
        if gains is None or not self.runtime_matrices:
            return ca.DM(self.K) @ e, state, ca.SX(0, 1)
        from .ism import runtime_matrix  # noqa: PLC0415 - ism imports this module

        K = runtime_matrix(np.shape(self.K), self._pattern, [gains[k] for k in range(len(self._pattern))])
        return K @ e, state, ca.SX(0, 1)
