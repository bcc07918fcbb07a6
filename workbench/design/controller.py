"""The controller object: one discrete-time CasADi Function per design.

    step(state, meas, ref) -> (u_c, state_next, aux, status)

* ``state``: the controller's own states: the dynamic extension ``T_m``, ``T_m'``
  (Sec. 2.1, T_m'' is the law's fourth transition input), a ``started`` flag (0 before
  the first sample), then the position and yaw laws' states (ISM integrals, integrated
  sliding input, previous s, or the BSDO observer states).
* ``meas``: the measured plant state [P, V, Theta, omega] (12; flapping states are not
  measured, Assumption 2 is full state feedback of the rigid body).
* ``ref``: the reference vector (18) of :mod:`workbench.model.linearization`.
* ``u_c``: [col, lon, lat, ped], clipped to the airframe's actuator limits if it has any;
  then the dynamic extension continues from the thrust of the clipped collective (the
  sliding-mode integrators are not protected against wind-up: see the issue notes).
* ``aux``: e_P (12), e_psi (2), s_P, s_psi (the sliding variables, if any), u_P (3), u_psi.
* ``status``: 0 when the law is defined; 1 when T_m <= T_MIN_FRACTION m g (the decoupling
  map, Eq. 33, divides by T_m); 2 when |cos phi| or |cos theta| < COS_MIN (Eqs. 7, 34).

The simulator and the C generator use this one Function; the verifier checks the laws it
is built from (:mod:`workbench.verification`). The law is time invariant: time enters only through
``ref``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from ..model.linearization import REF_SIZE, FeedbackLinearization
from ..signals import COL, MEASUREMENT, PHI, THETA_ANGLE, V, aux_names, controller_state_names
from .laws import ErrorLaw

__all__ = ["Controller", "minimum_thrust", "T_MIN_FRACTION", "COS_MIN", "STATUS_OK", "STATUS_THRUST", "STATUS_ATTITUDE"]

T_MIN_FRACTION = 0.05
COS_MIN = 1e-3
STATUS_OK, STATUS_THRUST, STATUS_ATTITUDE = 0, 1, 2
#: Length of the measurement (:data:`workbench.signals.MEASUREMENT`).
N_MEAS = len(MEASUREMENT)


def minimum_thrust(airframe) -> float:
    """The controller's guard: below ``T_MIN_FRACTION m g`` of T_m the law is undefined
    (the decoupling map, Eq. 33, divides by T_m), status 1. The one owner of the threshold."""
    return T_MIN_FRACTION * airframe.mass * airframe.gravity


@dataclass(frozen=True)
class Controller:
    """A design turned into its discrete-time control law (see module docstring)."""

    name: str
    linearization: FeedbackLinearization
    position_law: ErrorLaw
    yaw_law: ErrorLaw
    sample_time: float
    actuator_lower: np.ndarray | None = field(default=None, compare=False)
    actuator_upper: np.ndarray | None = field(default=None, compare=False)

    # ------------------------------------------------------------------ layout
    @property
    def state_names(self) -> tuple[str, ...]:
        return controller_state_names(self.position_law.state_names, self.yaw_law.state_names)

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    def aux_names(self) -> tuple[str, ...]:
        return aux_names(self.position_law.n_sliding, self.yaw_law.n_sliding)

    def initial_state(self) -> np.ndarray:
        """Hover: T_m = m g, T_m' = 0, not started, law states zero (docs/paper-notes.md#open-initial-state)."""
        af = self.linearization.model.airframe
        return np.concatenate(
            [[af.mass * af.gravity, 0.0, 0.0], self.position_law.initial_state(), self.yaw_law.initial_state()]
        )

    # ------------------------------------------------------------------ the Function
    @cached_property
    def step(self) -> ca.Function:
        """The control law, one sample: (state, meas, ref) -> (u_c, state_next, aux, status)."""
        lin = self.linearization
        af = lin.model.airframe
        Ts = self.sample_time
        state = ca.SX.sym("state", self.n_state)
        meas = ca.SX.sym("meas", N_MEAS)
        ref = ca.SX.sym("ref", REF_SIZE)
        T, Td, started = state[0], state[1], state[2]
        first = 1 - started
        nP = len(self.position_law.state_names)
        sP, sY = state[3 : 3 + nP], state[3 + nP :]

        xi = ca.vertcat(meas, T, Td)
        e_P, e_psi = lin.error_coordinates(xi, ref)
        f_P, f_psi = lin.drift(xi, ref)
        nu_P, sP_next, s_P = self.position_law.expressions(sP, e_P, first, Ts)
        nu_psi, sY_next, s_psi = self.yaw_law.expressions(sY, e_psi, first, Ts)
        u_P = -f_P + nu_P
        u_psi = -f_psi + nu_psi
        v = lin.transition_inputs(xi, u_P, u_psi)
        u_c = lin.commands_from_transition(meas, T, v)
        Tdd = v[3]
        T_now = T
        if self.actuator_lower is not None:
            u_c = ca.fmin(ca.fmax(u_c, ca.DM(self.actuator_lower)), ca.DM(self.actuator_upper))
            # the extension integrates the thrust the clipped collective really makes
            T_now = lin.model.thrust(meas[V], u_c[COL])
        state_next = ca.vertcat(T_now + Ts * Td + 0.5 * Ts**2 * Tdd, Td + Ts * Tdd, 1, sP_next, sY_next)
        aux = ca.vertcat(e_P, e_psi, s_P, s_psi, u_P, u_psi)
        t_min = minimum_thrust(af)
        cos_ok = ca.logic_and(ca.fabs(ca.cos(meas[PHI])) > COS_MIN, ca.fabs(ca.cos(meas[THETA_ANGLE])) > COS_MIN)
        status = ca.if_else(T <= t_min, STATUS_THRUST, ca.if_else(cos_ok, STATUS_OK, STATUS_ATTITUDE))
        return ca.Function(
            f"{self.name}_step",
            [state, meas, ref],
            [u_c, state_next, aux, status],
            ["state", "meas", "ref"],
            ["u_c", "state_next", "aux", "status"],
            {"cse": True},
        )
