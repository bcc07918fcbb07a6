"""The nonlinear helicopter model of Jiang, Lin & Song (2019), Sec. 2, as CasADi Functions.

The rigid body, Eqs. (1)-(11):

    P' = V                                                           (1)
    V' = g e3 + R(Theta) e3 (-g + Z_w w + Z_col delta_col) + Delta_F (10)
    Theta' = Phi(Theta) omega                                        (7)
    omega' = -J^-1 (omega x J omega) + A omega + B u + Delta_M       (11)

with R(Theta) of Eq. (6) (Z-Y-X Euler angles, body to earth), J of Eq. (5), and ``w`` the
third (down) component of the earth-frame velocity V (docs/paper-notes.md#open-thrust-w). The flapping / servo lag of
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

from .. import signals as sig
from .airframe import Airframe

__all__ = [
    "HeliModel",
    "STATE_NAMES",
    "COMMAND_NAMES",
    "rotation_matrix",
    "euler_rate_matrix",
    "skew",
    "PARAMETER_NAMES",
    "airframe_parameters",
    "unpack_parameters",
]

#: Plant state and command names (:mod:`workbench.signals`).
STATE_NAMES: tuple[str, ...] = sig.STATE.names
COMMAND_NAMES: tuple[str, ...] = sig.COMMAND.names


#: Order of the airframe parameters in :attr:`HeliModel.dynamics_parametric`.
PARAMETER_NAMES: tuple[str, ...] = (
    ("mass", "gravity", "Jxx", "Jyy", "Jzz", "Jxz", "Z_w", "Z_col")
    + tuple(f"A[{i}][{j}]" for i in range(3) for j in range(3))
    + tuple(f"B[{i}][{j}]" for i in range(3) for j in range(4))
    + ("tau_f",)
)


def airframe_parameters(airframe: Airframe) -> np.ndarray:
    """The numbers of an airframe in the order of :data:`PARAMETER_NAMES`."""
    i = airframe.inertia
    return np.concatenate(
        [
            [airframe.mass, airframe.gravity, i.Jxx, i.Jyy, i.Jzz, i.Jxz, airframe.thrust.Z_w, airframe.thrust.Z_col],
            airframe.omega_coefficient.ravel(),
            airframe.control_matrix.ravel(),
            [airframe.flapping.tau_f],
        ]
    )


def unpack_parameters(p) -> dict:
    """Named pieces of a parameter vector (CasADi or numpy): mass, gravity, J, Z_w, Z_col, A, B, tau_f."""
    J = ca.vertcat(
        ca.horzcat(p[2], 0, -p[5]),
        ca.horzcat(0, p[3], 0),
        ca.horzcat(-p[5], 0, p[4]),
    )
    A = ca.reshape(p[8:17], 3, 3).T
    B = ca.reshape(p[17:29], 4, 3).T
    return dict(mass=p[0], gravity=p[1], J=J, Z_w=p[6], Z_col=p[7], A=A, B=B, tau_f=p[29])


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


def _thrust(V, col, prm):
    """T_m = m (g - Z_w w - Z_col delta_col), w the third component of V (docs/paper-notes.md#open-thrust-w)."""
    return prm["mass"] * (prm["gravity"] - prm["Z_w"] * V[2] - prm["Z_col"] * col)


def _translational_thrust(Theta, T, dF, prm):
    """Eq. (10) written with the thrust (Sec. 2.1): V' = g e3 - R(Theta) e3 T_m / m + Delta_F."""
    e3 = ca.DM([0, 0, 1])
    return prm["gravity"] * e3 - rotation_matrix(Theta) @ e3 * (T / prm["mass"]) + dF


def _translational(V, Theta, col, dF, prm):
    """Eq. (10): V' = g e3 + R(Theta) e3 (-g + Z_w w + Z_col col) + Delta_F."""
    return _translational_thrust(Theta, _thrust(V, col, prm), dF, prm)


def _rotational(omega, u, dM, prm, Jinv):
    """Eq. (11): omega' = -J^-1 (omega x J omega) + A omega + B u + Delta_M."""
    J = prm["J"]
    return -Jinv @ ca.cross(omega, J @ omega) + prm["A"] @ omega + prm["B"] @ u + dM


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
    def parameter_vector(self) -> np.ndarray:
        """The airframe's numbers in the order of :data:`PARAMETER_NAMES`."""
        return airframe_parameters(self.airframe)

    @cached_property
    def _prm(self) -> dict:
        """The airframe's numbers as CasADi constants, unpacked."""
        return unpack_parameters(ca.DM(self.parameter_vector))

    # ----------------------------------------------------------------- pieces
    @cached_property
    def thrust(self) -> ca.Function:
        """T_m = m (g - Z_w w - Z_col delta_col): main-rotor thrust (N), Sec. 2.1."""
        V = ca.SX.sym("V", 3)
        col = ca.SX.sym("col")
        return ca.Function("thrust", [V, col], [_thrust(V, col, self._prm)], ["V", "col"], ["T_m"])

    @cached_property
    def thrust_parametric(self) -> ca.Function:
        """:attr:`thrust` with the airframe's numbers as an input ``p`` (:data:`PARAMETER_NAMES`)."""
        V = ca.SX.sym("V", 3)
        col = ca.SX.sym("col")
        p = ca.SX.sym("p", len(PARAMETER_NAMES))
        return ca.Function("thrust_parametric", [V, col, p], [_thrust(V, col, unpack_parameters(p))],
                           ["V", "col", "p"], ["T_m"])

    @cached_property
    def translational(self) -> ca.Function:
        """V' of Eq. (10) in earth frame."""
        V, Theta, col, dF = ca.SX.sym("V", 3), ca.SX.sym("Theta", 3), ca.SX.sym("col"), ca.SX.sym("Delta_F", 3)
        return ca.Function(
            "translational", [V, Theta, col, dF], [_translational(V, Theta, col, dF, self._prm)],
            ["V", "Theta", "col", "Delta_F"], ["V_dot"],
        )

    @cached_property
    def translational_thrust(self) -> ca.Function:
        """V' of Eq. (10) as a function of the thrust T_m (the form used after Eq. 11)."""
        Theta, T, dF = ca.SX.sym("Theta", 3), ca.SX.sym("T_m"), ca.SX.sym("Delta_F", 3)
        return ca.Function(
            "translational_thrust", [Theta, T, dF], [_translational_thrust(Theta, T, dF, self._prm)],
            ["Theta", "T_m", "Delta_F"], ["V_dot"],
        )

    @cached_property
    def rotational(self) -> ca.Function:
        """omega' of Eq. (11) in body frame; ``u`` is the control acting on the rotor."""
        omega, u, dM = ca.SX.sym("omega", 3), ca.SX.sym("u", 4), ca.SX.sym("Delta_M", 3)
        return ca.Function(
            "rotational", [omega, u, dM], [_rotational(omega, u, dM, self._prm, self._Jinv)],
            ["omega", "u", "Delta_M"], ["omega_dot"],
        )

    @cached_property
    def _Jinv(self) -> ca.DM:
        return ca.DM(np.linalg.inv(self.airframe.inertia_matrix))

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
    def _rhs(self, x, uc, dF, dM, prm, Jinv):
        V, Theta, omega = x[sig.V], x[sig.THETA], x[sig.OMEGA]
        if self.flapping:
            flap = x[sig.FLAP]
            applied = ca.vertcat(uc[0], flap[0], flap[1], uc[3])
        else:
            applied = uc
        parts = [
            V,
            _translational(V, Theta, uc[0], dF, prm),
            euler_rate_matrix(Theta) @ omega,
            _rotational(omega, applied, dM, prm, Jinv),
        ]
        if self.flapping:
            tau = prm["tau_f"]
            p, q = omega[0], omega[1]
            parts.append(ca.vertcat((-tau * q - flap[0] + uc[1]) / tau, (-tau * p - flap[1] + uc[2]) / tau))
        return ca.vertcat(*parts)

    def _plant_symbols(self):
        return ca.SX.sym("x", self.nx), ca.SX.sym("u_c", 4), ca.SX.sym("Delta_F", 3), ca.SX.sym("Delta_M", 3)

    @cached_property
    def dynamics(self) -> ca.Function:
        """The plant x' = f(x, u_c, Delta_F, Delta_M), Eqs. (1), (7), (10), (11), (38)."""
        x, uc, dF, dM = self._plant_symbols()
        return ca.Function(
            "heli_dynamics", [x, uc, dF, dM], [self._rhs(x, uc, dF, dM, self._prm, self._Jinv)],
            ["x", "u_c", "Delta_F", "Delta_M"], ["x_dot"],
        )

    @cached_property
    def dynamics_parametric(self) -> ca.Function:
        """x' = f(x, u_c, Delta_F, Delta_M, p): :attr:`dynamics` with the airframe's numbers
        as an input ``p`` (:data:`PARAMETER_NAMES`), so that perturbed airframes (Monte Carlo
        campaigns) share one compiled plant; ``p = parameter_vector`` gives :attr:`dynamics`."""
        x, uc, dF, dM = self._plant_symbols()
        p = ca.SX.sym("p", len(PARAMETER_NAMES))
        prm = unpack_parameters(p)
        return ca.Function(
            "heli_dynamics_parametric", [x, uc, dF, dM, p], [self._rhs(x, uc, dF, dM, prm, ca.inv(prm["J"]))],
            ["x", "u_c", "Delta_F", "Delta_M", "p"], ["x_dot"],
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
        """Hover at the origin with heading ``psi``; flapping states zero (docs/paper-notes.md#open-initial-state)."""
        x = np.zeros(self.nx)
        x[sig.PSI] = psi
        return x
