"""The nonlinear helicopter model of Jiang, Lin & Song (2019), Sec. 2, as CasADi Functions.

The rigid body, Eqs. (1)-(11):

    P' = V                                                           (1)
    V' = g e3 + R(Theta) e3 (-g + Z_w w + Z_col delta_col) + Delta_F (10)
    Theta' = Phi(Theta) omega                                        (7)
    omega' = -J^-1 (omega x J omega) + A omega + B u + Delta_M       (11)

with R(Theta) of Eq. (6) (Z-Y-X Euler angles, body to earth), J of Eq. (5), and ``w`` the
third (down) component of the earth-frame velocity V (NOTES.md). The flapping / servo lag of
Eq. (38) adds the applied cyclics as states:

    tau_f dbar_lon' = -tau_f q - dbar_lon + delta_lon
    tau_f dbar_lat' = -tau_f p - dbar_lat + delta_lat                (38)

The plant state is ``x = [P(3), V(3), Theta(3), omega(3), dbar_lon, dbar_lat]`` (14 states)
with flapping, or the first 12 without. Commands are ``u_c = [col, lon, lat, ped]``; the
lumped disturbances are ``Delta_F`` (m/s^2, earth frame) and ``Delta_M`` (rad/s^2, body).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from .airframe import Airframe

__all__ = [
    "HeliModel",
    "STATE_NAMES",
    "COMMAND_NAMES",
    "rotation_matrix",
    "euler_rate_matrix",
    "skew",
]

STATE_NAMES: tuple[str, ...] = (
    "x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r",
    "dbar_lon", "dbar_lat",
)
COMMAND_NAMES: tuple[str, ...] = ("col", "lon", "lat", "ped")

# index slices into the plant state
P_SLICE = slice(0, 3)
V_SLICE = slice(3, 6)
THETA_SLICE = slice(6, 9)
OMEGA_SLICE = slice(9, 12)
FLAP_SLICE = slice(12, 14)


def skew(a):
    """S(a) of Eq. (3): the matrix with S(a) b = a x b."""
    return ca.vertcat(
        ca.horzcat(0, -a[2], a[1]),
        ca.horzcat(a[2], 0, -a[0]),
        ca.horzcat(-a[1], a[0], 0),
    )


def rotation_matrix(Theta):
    """R(Theta) of Eq. (6): body to earth, Z-Y-X Euler angles [phi, theta, psi]."""
    phi, theta, psi = Theta[0], Theta[1], Theta[2]
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        ca.horzcat(ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        ca.horzcat(-st, sf * ct, cf * ct),
    )


def euler_rate_matrix(Theta):
    """Phi(Theta) of Eq. (7): Theta' = Phi(Theta) omega (singular at |theta| = pi/2)."""
    phi, theta = Theta[0], Theta[1]
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, tt = ca.cos(theta), ca.tan(theta)
    return ca.vertcat(
        ca.horzcat(1, sf * tt, cf * tt),
        ca.horzcat(0, cf, -sf),
        ca.horzcat(0, sf / ct, cf / ct),
    )


@dataclass(frozen=True)
class HeliModel:
    """The helicopter of Sec. 2 for one airframe, as CasADi Functions built once.

    Parameters
    ----------
    airframe : Airframe
        Validated airframe parameters (Table 1 for the paper's helicopter).
    flapping : bool
        Include the flapping / servo lag of Eq. (38) (two more states). Without it the
        commanded cyclics act on Eq. (11) directly.

    Notes
    -----
    Every Function here is built over ``SX`` symbols and has named inputs and outputs, so
    it can be differentiated, composed into controllers, and code-generated.
    """

    airframe: Airframe
    flapping: bool = True

    # ----------------------------------------------------------------- dimensions
    @property
    def nx(self) -> int:
        """Number of plant states (14 with flapping, 12 without)."""
        return 14 if self.flapping else 12

    @property
    def state_names(self) -> tuple[str, ...]:
        return STATE_NAMES[: self.nx]

    # ----------------------------------------------------------------- parameters
    @cached_property
    def _J(self) -> np.ndarray:
        return self.airframe.inertia_matrix

    @cached_property
    def _Jinv(self) -> np.ndarray:
        return np.linalg.inv(self.airframe.inertia_matrix)

    # ----------------------------------------------------------------- pieces
    @cached_property
    def thrust(self) -> ca.Function:
        """T_m = m (g - Z_w w - Z_col delta_col): main-rotor thrust (N), Sec. 2.1."""
        V = ca.SX.sym("V", 3)
        col = ca.SX.sym("col")
        af = self.airframe
        T = af.mass * (af.gravity - af.thrust.Z_w * V[2] - af.thrust.Z_col * col)
        return ca.Function("thrust", [V, col], [T], ["V", "col"], ["T_m"])

    @cached_property
    def translational(self) -> ca.Function:
        """V' of Eq. (10) in earth frame."""
        V = ca.SX.sym("V", 3)
        Theta = ca.SX.sym("Theta", 3)
        col = ca.SX.sym("col")
        dF = ca.SX.sym("Delta_F", 3)
        af = self.airframe
        e3 = ca.DM([0, 0, 1])
        body_specific_force = -self.thrust(V, col) / af.mass
        Vdot = af.gravity * e3 + rotation_matrix(Theta) @ e3 * body_specific_force + dF
        return ca.Function(
            "translational", [V, Theta, col, dF], [Vdot],
            ["V", "Theta", "col", "Delta_F"], ["V_dot"],
        )

    @cached_property
    def rotational(self) -> ca.Function:
        """omega' of Eq. (11) in body frame; ``u`` is the control acting on the rotor."""
        omega = ca.SX.sym("omega", 3)
        u = ca.SX.sym("u", 4)
        dM = ca.SX.sym("Delta_M", 3)
        J = ca.DM(self._J)
        Jinv = ca.DM(self._Jinv)
        A = ca.DM(self.airframe.omega_coefficient)
        B = ca.DM(self.airframe.control_matrix)
        omega_dot = -Jinv @ ca.cross(omega, J @ omega) + A @ omega + B @ u + dM
        return ca.Function(
            "rotational", [omega, u, dM], [omega_dot],
            ["omega", "u", "Delta_M"], ["omega_dot"],
        )

    @cached_property
    def attitude_kinematics(self) -> ca.Function:
        """Theta' = Phi(Theta) omega, Eq. (7)."""
        Theta = ca.SX.sym("Theta", 3)
        omega = ca.SX.sym("omega", 3)
        return ca.Function(
            "attitude_kinematics", [Theta, omega], [euler_rate_matrix(Theta) @ omega],
            ["Theta", "omega"], ["Theta_dot"],
        )

    # ----------------------------------------------------------------- plant
    @cached_property
    def dynamics(self) -> ca.Function:
        """The plant x' = f(x, u_c, Delta_F, Delta_M), Eqs. (1), (7), (10), (11), (38)."""
        x = ca.SX.sym("x", self.nx)
        uc = ca.SX.sym("u_c", 4)
        dF = ca.SX.sym("Delta_F", 3)
        dM = ca.SX.sym("Delta_M", 3)
        V, Theta, omega = x[V_SLICE], x[THETA_SLICE], x[OMEGA_SLICE]
        if self.flapping:
            flap = x[FLAP_SLICE]
            applied = ca.vertcat(uc[0], flap[0], flap[1], uc[3])
        else:
            applied = uc
        parts = [
            V,
            self.translational(V, Theta, uc[0], dF),
            self.attitude_kinematics(Theta, omega),
            self.rotational(omega, applied, dM),
        ]
        if self.flapping:
            tau = self.airframe.flapping.tau_f
            p, q = omega[0], omega[1]
            parts.append(
                ca.vertcat(
                    (-tau * q - flap[0] + uc[1]) / tau,
                    (-tau * p - flap[1] + uc[2]) / tau,
                )
            )
        return ca.Function(
            "heli_dynamics", [x, uc, dF, dM], [ca.vertcat(*parts)],
            ["x", "u_c", "Delta_F", "Delta_M"], ["x_dot"],
        )

    @cached_property
    def dynamics_jacobians(self) -> ca.Function:
        """(A, B) = (df/dx, df/du_c) of :attr:`dynamics` at zero disturbance."""
        x = ca.SX.sym("x", self.nx)
        uc = ca.SX.sym("u_c", 4)
        f = self.dynamics(x, uc, ca.DM.zeros(3), ca.DM.zeros(3))
        return ca.Function(
            "heli_jacobians", [x, uc], [ca.jacobian(f, x), ca.jacobian(f, uc)],
            ["x", "u_c"], ["A", "B"],
        )

    def hover_state(self, psi: float = 0.0) -> np.ndarray:
        """Hover at the origin with heading ``psi``; flapping states zero (NOTES.md)."""
        x = np.zeros(self.nx)
        x[8] = psi
        return x
