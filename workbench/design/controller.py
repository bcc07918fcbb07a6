"""The controller object: one discrete-time CasADi Function per design.

    step(state, meas, ref) -> (u_c, state_next, aux, status)
    step_tunable(state, meas, ref, gains) -> (u_c, state_next, aux, status)

* ``state``: the controller's own states: the dynamic extension ``T_m``, ``T_m'``
  (Sec. 2.1, T_m'' is the law's fourth transition input), a ``started`` flag (0 before
  the first sample), then the position and yaw laws' states (ISM integrals, integrated
  sliding input, previous s, or the BSDO observer states).
* ``meas``: the measured plant state [P, V, Theta, omega] (12; flapping states are not
  measured, Assumption 2 is full state feedback of the rigid body). With an ``estimator``
  (:class:`~workbench.design.estimator.NavigationFilter`) the law runs on its estimate of
  that state instead, and the filter's states follow the law's in ``state``.
* ``ref``: the reference vector (18) of :mod:`workbench.model.linearization`.
* ``gains`` (``step_tunable`` only): the laws' numbers named by
  :attr:`Controller.tunable_names` (the sliding laws' alpha and beta, or rho and epsilon),
  inputs instead of constants, so that a new candidate needs no new Function; with
  :meth:`Controller.tunable_values` it is ``step``. :meth:`Controller.with_runtime_matrices`
  adds the laws' matrices (K, G, ...) to ``gains``, for candidates with other nominal designs.
* ``u_c``: [col, lon, lat, ped], clipped to the airframe's amplitude limits if it has any,
  then moved at most ``rate_limit Ts`` from the previous command if the actuators have rate
  limits (the previous command is then a controller state, ``u_prev[...]``, starting at the
  hover trim); the dynamic extension continues from the thrust of the limited collective.
* anti-windup (docs/design.md#anti-windup): on a sample where a command is at its amplitude
  or rate limit the integrators of the law that drives it are held (conditional
  integration: the position law's when col, lon or lat is limited, the yaw law's when ped
  is), :meth:`~workbench.design.laws.ErrorLaw.held_state`.
* ``aux``: e_P (12), e_psi (2), s_P, s_psi (the sliding variables, if any), u_P (3), u_psi.
* ``status``: 0 when the law is defined; 1 when T_m <= T_MIN_FRACTION m g (the decoupling
  map, Eq. 33, divides by T_m); 2 when |cos phi| or |cos theta| < COS_MIN (Eqs. 7, 34).

The simulator and the C generator use this one Function; the verifier checks the laws it
is built from (:mod:`workbench.verification`). The law is time invariant: time enters only through
``ref``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from ..errors import DesignError
from ..model.linearization import REF_SIZE, FeedbackLinearization
from ..signals import COMMAND, MEASUREMENT, PHI, THETA_ANGLE, V, aux_names, controller_state_names
from .estimator import NavigationFilter
from .laws import ErrorLaw

__all__ = ["Controller", "minimum_thrust", "T_MIN_FRACTION", "COS_MIN", "STATUS_OK", "STATUS_THRUST", "STATUS_ATTITUDE"]

T_MIN_FRACTION = 0.05
COL, LON, LAT, PED = (COMMAND.index(c) for c in ("col", "lon", "lat", "ped"))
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
    #: Rate limits of the four commands, rad/s (inf where none), or None.
    rate_limit: np.ndarray | None = field(default=None, compare=False)
    #: Conditional integration while a command is limited (module docstring).
    anti_windup: bool = True
    #: The state estimator between the sensors and the law (docs/estimator.md), or None:
    #: the law then runs on the measurement itself (Assumption 2).
    estimator: NavigationFilter | None = None

    def __post_init__(self):
        r = self.rate_limit
        if r is not None:
            r = np.asarray(r, dtype=float).reshape(-1)
            if r.size != len(COMMAND) or not np.all(r > 0):
                raise DesignError(f"rate_limit: expected {len(COMMAND)} numbers > 0 (inf for none), found {r.tolist()}")
            object.__setattr__(self, "rate_limit", None if np.all(np.isinf(r)) else r)
        if (self.actuator_lower is None) != (self.actuator_upper is None):
            raise DesignError("actuator_lower and actuator_upper: give both or neither")

    @property
    def limited(self) -> bool:
        """True when the controller limits its commands (amplitude or rate)."""
        return self.actuator_lower is not None or self.rate_limit is not None

    # ------------------------------------------------------------------ layout
    @property
    def state_names(self) -> tuple[str, ...]:
        names = controller_state_names(self.position_law.state_names, self.yaw_law.state_names)
        if self.rate_limit is not None:
            names += tuple(f"u_prev[{c}]" for c in COMMAND.names)
        if self.estimator is not None:
            names += self.estimator.state_names
        return names

    @property
    def discontinuous_state_names(self) -> tuple[str, ...]:
        """The states of the laws that act through a discontinuity (``ErrorLaw.discontinuous``)."""
        return tuple(n for law in (self.position_law, self.yaw_law) if law.discontinuous for n in law.state_names)

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    def aux_names(self) -> tuple[str, ...]:
        return aux_names(self.position_law.n_sliding, self.yaw_law.n_sliding)

    def initial_state(self) -> np.ndarray:
        """Hover: T_m = m g, T_m' = 0, not started, law states zero (docs/paper-notes.md#open-initial-state)."""
        af = self.linearization.model.airframe
        parts = [[af.mass * af.gravity, 0.0, 0.0], self.position_law.initial_state(), self.yaw_law.initial_state()]
        if self.rate_limit is not None:
            parts.append(self.linearization.hover_trim().commands)
        if self.estimator is not None:
            parts.append(self.estimator.initial_state(self.linearization.hover_trim().commands))
        return np.concatenate(parts)

    @property
    def tunable_names(self) -> tuple[str, ...]:
        """The ``gains`` input of :attr:`step_tunable`: the position law's
        ``tunable_names``, then the yaw law's (prefixed ``position.`` / ``yaw.`` when the two
        laws' own names collide; the designs' laws are prefixed ``P_`` / ``psi_``)."""
        p, y = tuple(self.position_law.tunable_names), tuple(self.yaw_law.tunable_names)
        if len(set(p + y)) < len(p) + len(y):
            p, y = tuple(f"position.{n}" for n in p), tuple(f"yaw.{n}" for n in y)
        return p + y

    def tunable_values(self) -> np.ndarray:
        """The design's numbers of :attr:`tunable_names`: with them :attr:`step_tunable`
        is :attr:`step`."""
        return np.concatenate([np.asarray(self.position_law.tunable_values(), dtype=float).reshape(-1),
                               np.asarray(self.yaw_law.tunable_values(), dtype=float).reshape(-1)])

    def with_runtime_matrices(self) -> Controller:
        """This controller with the laws' matrices in ``gains`` too (``runtime_matrices`` of
        :class:`~workbench.design.ism.IsmLaw` and :class:`~workbench.design.laws.NominalLaw`:
        K, G, G (A + B K), (G B)^-1 or (G B)^T, one number per nonzero of this design's
        matrix): its :attr:`step_tunable` then serves every nominal design of this structure
        (``workbench tune --nominal``), given :meth:`values_for` of that design's controller.
        :attr:`step` is unchanged; a law without matrices (BSDO) stays as it is."""
        def runtime(law):
            return dataclasses.replace(law, runtime_matrices=True) if hasattr(law, "runtime_matrices") else law
        return dataclasses.replace(self, position_law=runtime(self.position_law), yaw_law=runtime(self.yaw_law))

    def values_for(self, other: Controller) -> np.ndarray:
        """The ``gains`` of :attr:`step_tunable` with which it computes ``other``'s law (a
        controller of another design of this structure, say other poles): the laws'
        ``values_for``. DesignError when ``other`` cannot be represented (its laws are of
        another kind or size, or a matrix has a nonzero where this one's is a structural
        zero)."""
        return np.concatenate([np.asarray(self.position_law.values_for(other.position_law), dtype=float).reshape(-1),
                               np.asarray(self.yaw_law.values_for(other.yaw_law), dtype=float).reshape(-1)])

    # ------------------------------------------------------------------ the Function
    @cached_property
    def step(self) -> ca.Function:
        """The control law, one sample: (state, meas, ref) -> (u_c, state_next, aux, status)."""
        return self._step_function(tunable=False)

    @cached_property
    def step_tunable(self) -> ca.Function:
        """:attr:`step` with the laws' numbers as an input: (state, meas, ref, gains) ->
        (u_c, state_next, aux, status), ``gains`` of :attr:`tunable_names` (empty for laws
        without any). Built by the same code as :attr:`step`; with ``gains =
        tunable_values()`` it gives the same numbers, so one Function (and one compiled
        closed loop) serves every candidate of a design structure."""
        return self._step_function(tunable=True)

    def _step_function(self, tunable: bool) -> ca.Function:
        """:attr:`step` (``tunable`` False: the laws' numbers are constants of the graph) or
        :attr:`step_tunable` (they are the fourth input ``gains``)."""
        lin = self.linearization
        af = lin.model.airframe
        Ts = self.sample_time
        state = ca.SX.sym("state", self.n_state)
        meas = ca.SX.sym("meas", N_MEAS)
        ref = ca.SX.sym("ref", REF_SIZE)
        inputs, input_names = [state, meas, ref], ["state", "meas", "ref"]
        g_P = g_Y = None
        if tunable:
            gains = ca.SX.sym("gains", len(self.tunable_names))
            n_gP = len(self.position_law.tunable_names)
            g_P, g_Y = gains[0:n_gP], gains[n_gP:]
            inputs.append(gains)
            input_names.append("gains")
        T, Td, started = state[0], state[1], state[2]
        first = 1 - started
        nP = len(self.position_law.state_names)
        nY = len(self.yaw_law.state_names)
        sP, sY = state[3 : 3 + nP], state[3 + nP : 3 + nP + nY]
        est = self.estimator
        x_hat = meas  # the rigid-body state the law runs on: the measurement, or the estimator's
        if est is not None:
            x_hat, est_parts = est.correct(state[self.n_state - est.n_state :], meas, first)

        xi = ca.vertcat(x_hat, T, Td)
        e_P, e_psi = lin.error_coordinates(xi, ref)
        f_P, f_psi = lin.drift(xi, ref)
        nu_P, sP_next, s_P = self.position_law.expressions(sP, e_P, first, Ts, g_P)
        nu_psi, sY_next, s_psi = self.yaw_law.expressions(sY, e_psi, first, Ts, g_Y)
        u_P = -f_P + nu_P
        u_psi = -f_psi + nu_psi
        v = lin.transition_inputs(xi, u_P, u_psi)
        u_c = lin.commands_from_transition(x_hat, T, v)
        Tdd = v[3]
        T_now = T
        limited = ca.DM.zeros(len(COMMAND))
        tail = []
        if self.actuator_lower is not None:
            u_amp = ca.fmin(ca.fmax(u_c, ca.DM(self.actuator_lower)), ca.DM(self.actuator_upper))
            limited = limited + (u_amp != u_c)
            u_c = u_amp
        if self.rate_limit is not None:
            u_prev = state[3 + nP + nY : 3 + nP + nY + len(COMMAND)]
            step = ca.DM(self.rate_limit * Ts)
            u_rate = ca.fmin(ca.fmax(u_c, u_prev - step), u_prev + step)
            limited = limited + (u_rate != u_c)
            u_c = u_rate
            tail = [u_c]
        if self.limited:
            # the extension integrates the thrust the limited collective really makes
            T_now = lin.model.thrust(x_hat[V], u_c[COL])
            if self.anti_windup:
                hold_P = ca.fmax(ca.fmax(limited[COL], limited[LON]), limited[LAT]) > 0
                hold_Y = limited[PED] > 0
                sP_next = ca.if_else(hold_P, self.position_law.held_state(sP, e_P, first, Ts, g_P), sP_next)
                sY_next = ca.if_else(hold_Y, self.yaw_law.held_state(sY, e_psi, first, Ts, g_Y), sY_next)
        if est is not None:
            tail.append(est.predict(est_parts, lin.model, T_now, u_c))
        state_next = ca.vertcat(T_now + Ts * Td + 0.5 * Ts**2 * Tdd, Td + Ts * Tdd, 1, sP_next, sY_next, *tail)
        aux = ca.vertcat(e_P, e_psi, s_P, s_psi, u_P, u_psi)
        t_min = minimum_thrust(af)
        cos_ok = ca.logic_and(ca.fabs(ca.cos(x_hat[PHI])) > COS_MIN, ca.fabs(ca.cos(x_hat[THETA_ANGLE])) > COS_MIN)
        status = ca.if_else(T <= t_min, STATUS_THRUST, ca.if_else(cos_ok, STATUS_OK, STATUS_ATTITUDE))
        return ca.Function(
            f"{self.name}_step{'_tunable' if tunable else ''}",
            inputs,
            [u_c, state_next, aux, status],
            input_names,
            ["u_c", "state_next", "aux", "status"],
            {"cse": True},
        )
