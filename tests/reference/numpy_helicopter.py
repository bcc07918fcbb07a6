"""An independent plain-numpy implementation of the helicopter of Sec. 2 (Eqs. 1-11, 38).

Written from the paper's equations (Jiang, Lin & Song 2019) and the corrections and
conventions of docs/paper-notes.md, by hand, in numpy. It shares no code with
``workbench``: the only things taken from the package are the interface (the state layout
of ``workbench.model.STATE_NAMES``, the parameter names of ``PARAMETER_NAMES``) and the
airframe's numbers. The tests (tests/test_oracles.py, tests/test_simulate.py) compare the
CasADi model with it.

Where the two could differ in form, this one follows the paper's *first* form:

* translation from Eq. (2) with the force of Eq. (8): ``V' = g e3 + R (F_b + F_Delta) / m``,
  ``F_b = m [0, 0, -g + Z_w w + Z_col delta_col]``, not the rewritten Eq. (10);
* rotation from Eq. (4) with the moment of Eq. (9): ``J omega' = -omega x J omega + M``,
  ``M = J (A omega + B u) + M_Delta``, solved for ``omega'`` by ``numpy.linalg.solve``, not
  the rewritten Eq. (11) with an explicit ``J^-1``;
* ``J`` assembled from its entries as Eq. (5) prints it (``-J_xz`` off the diagonal);
* ``w`` in the thrust map is the third (down) component of the earth-frame velocity V
  (docs/paper-notes.md, "Where the paper is silent");
* the disturbances enter as the physical body-frame force ``F_Delta`` (N) and moment
  ``M_Delta`` (N m) of Eqs. (8)-(9); ``lumped_accelerations`` turns them into
  ``Delta_F = R F_Delta / m`` and ``Delta_M = J^-1 M_Delta`` as defined after Eq. (11);
* flapping, Eq. (38): ``tau_f dbar_lon' = -tau_f q - dbar_lon + delta_lon`` and
  ``tau_f dbar_lat' = -tau_f p - dbar_lat + delta_lat``; the applied cyclics ``dbar``
  replace ``delta_lon, delta_lat`` in the rotor moment.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

E3 = np.array([0.0, 0.0, 1.0])

#: Delta of Eq. (37), transcribed from the paper (Sec. 4, printed after Eq. 37); the
#: entry printed "0165" is 0.165 (docs/paper-notes.md#item-6). Rows [F_Delta; M_Delta],
#: columns [V, Theta, omega].
DELTA_37 = np.array([
    [-0.239, 0.164, -0.055, 0.456, 0.013, -0.362, -0.096, 0.071, -0.185],
    [0.203, 0.351, 0.419, 0.351, -0.135, 0.342, 0.491, -0.359, -0.387],
    [0.035, 0.165, 0.232, 0.265, -0.384, 0.254, -0.044, 0.357, 0.031],
    [0.311, 0.045, 0.369, -0.250, -0.303, -0.368, -0.352, 0.012, -0.011],
    [-0.055, -0.465, 0.062, 0.290, 0.048, -0.451, 0.426, -0.454, 0.209],
    [0.267, -0.409, -0.088, -0.482, 0.057, 0.459, 0.138, -0.028, 0.343],
])

#: B_wind / m of Eq. (37), transcribed from the paper ("B_wind = m x [...]"; the entry
#: printed "-0. 151" is -0.151). Columns: wind along x_b, y_b.
B_WIND_37_PER_MASS = np.array([
    [-0.0505, 0.0],
    [0.0, -0.151],
    [0.0, 0.0],
    [-0.144, 0.143],
    [-0.0561, -0.0585],
    [0.0, 0.0301],
])


def rotation(Theta) -> np.ndarray:
    """R(Theta) of Eq. (6), body to earth."""
    phi, theta, psi = Theta
    Cf, Sf = np.cos(phi), np.sin(phi)
    Ct, St = np.cos(theta), np.sin(theta)
    Cp, Sp = np.cos(psi), np.sin(psi)
    return np.array([
        [Ct * Cp, Sf * St * Cp - Cf * Sp, Cf * St * Cp + Sf * Sp],
        [Ct * Sp, Sf * St * Sp + Cf * Cp, Cf * St * Sp - Sf * Cp],
        [-St, Sf * Ct, Cf * Ct],
    ])


def euler_rates(Theta) -> np.ndarray:
    """The matrix of Eq. (7): Theta' = Phi(Theta) omega."""
    phi, theta, _ = Theta
    Cf, Sf = np.cos(phi), np.sin(phi)
    Ct, St = np.cos(theta), np.sin(theta)
    return np.array([
        [1.0, Sf * St / Ct, Cf * St / Ct],
        [0.0, Cf, -Sf],
        [0.0, Sf / Ct, Cf / Ct],
    ])


def skew(a) -> np.ndarray:
    """S(a) of Eq. (3): S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class NumpyHelicopter:
    """The plant of Sec. 2 for one set of numbers (see the module docstring)."""

    mass: float
    gravity: float
    Jxx: float
    Jyy: float
    Jzz: float
    Jxz: float
    Z_w: float
    Z_col: float
    A: np.ndarray
    B: np.ndarray
    tau_f: float
    flapping: bool = True
    J: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "A", np.array(self.A, dtype=float).reshape(3, 3))
        object.__setattr__(self, "B", np.array(self.B, dtype=float).reshape(3, 4))
        # Eq. (5)
        J = np.array([
            [self.Jxx, 0.0, -self.Jxz],
            [0.0, self.Jyy, 0.0],
            [-self.Jxz, 0.0, self.Jzz],
        ])
        object.__setattr__(self, "J", J)

    @classmethod
    def from_airframe(cls, af, flapping: bool = True) -> NumpyHelicopter:
        """The numbers of a workbench Airframe (read field by field, nothing else used)."""
        i = af.inertia
        return cls(
            mass=af.mass, gravity=af.gravity, Jxx=i.Jxx, Jyy=i.Jyy, Jzz=i.Jzz, Jxz=i.Jxz,
            Z_w=af.thrust.Z_w, Z_col=af.thrust.Z_col,
            A=np.array(af.rotor.omega_coefficient, dtype=float),
            B=np.array(af.rotor.control_matrix, dtype=float),
            tau_f=af.flapping.tau_f, flapping=flapping,
        )

    @property
    def nx(self) -> int:
        return 14 if self.flapping else 12

    def parameters(self, names) -> np.ndarray:
        """The numbers in the order of the given names ("mass", "Jxz", "A[i][j]", "B[i][j]",
        ...: the interface ``workbench.model.PARAMETER_NAMES``), looked up by name."""
        table = dict(mass=self.mass, gravity=self.gravity, Jxx=self.Jxx, Jyy=self.Jyy,
                     Jzz=self.Jzz, Jxz=self.Jxz, Z_w=self.Z_w, Z_col=self.Z_col, tau_f=self.tau_f)
        for i in range(3):
            for j in range(3):
                table[f"A[{i}][{j}]"] = self.A[i, j]
            for j in range(4):
                table[f"B[{i}][{j}]"] = self.B[i, j]
        return np.array([table[n] for n in names], dtype=float)

    # ------------------------------------------------------------------ pieces
    def thrust(self, V, col) -> float:
        """T_m = m (g - Z_w w - Z_col delta_col) (Sec. 2.1), w = V[2] (earth frame)."""
        return self.mass * (self.gravity - self.Z_w * V[2] - self.Z_col * col)

    def body_force(self, V, col) -> np.ndarray:
        """F_b of Eq. (8): m [0, 0, -g + Z_w w + Z_col delta_col] (body frame, N)."""
        return self.mass * np.array([0.0, 0.0, -self.gravity + self.Z_w * V[2] + self.Z_col * col])

    def rotor_moment(self, omega, u) -> np.ndarray:
        """M_b of Eq. (9): J (A omega + B u) (body frame, N m)."""
        return self.J @ (self.A @ omega + self.B @ u)

    def lumped_accelerations(self, Theta, F_delta, M_delta):
        """Delta_F = R F_Delta / m (earth) and Delta_M = J^-1 M_Delta (body), after Eq. (11)."""
        return rotation(Theta) @ F_delta / self.mass, np.linalg.solve(self.J, M_delta)

    def eq37_forces(self, x, d_wind, delta=DELTA_37, b_wind_per_mass=B_WIND_37_PER_MASS):
        """[F_Delta; M_Delta] = Delta [V; Theta; omega] + m B_wind_unit d_wind, Eq. (37)."""
        FM = np.asarray(delta) @ np.asarray(x[3:12]) + self.mass * np.asarray(b_wind_per_mass) @ np.asarray(d_wind)
        return FM[0:3], FM[3:6]

    # ------------------------------------------------------------------ the plant
    def rhs(self, x, u_c, F_delta=(0.0, 0.0, 0.0), M_delta=(0.0, 0.0, 0.0)) -> np.ndarray:
        """x' for the state [P, V, Theta, omega, (dbar_lon, dbar_lat)] and commands
        [col, lon, lat, ped], with body-frame disturbance force F_Delta (N) and moment
        M_Delta (N m) of Eqs. (8)-(9)."""
        x = np.asarray(x, dtype=float)
        u_c = np.asarray(u_c, dtype=float)
        V, Theta, omega = x[3:6], x[6:9], x[9:12]
        R = rotation(Theta)
        if self.flapping:
            dbar = x[12:14]
            u = np.array([u_c[0], dbar[0], dbar[1], u_c[3]])
        else:
            u = u_c
        F = self.body_force(V, u_c[0]) + np.asarray(F_delta, dtype=float)  # Eq. (8)
        V_dot = self.gravity * E3 + R @ F / self.mass  # Eq. (2)
        Theta_dot = euler_rates(Theta) @ omega  # Eq. (7)
        M = self.rotor_moment(omega, u) + np.asarray(M_delta, dtype=float)  # Eq. (9)
        omega_dot = np.linalg.solve(self.J, -np.cross(omega, self.J @ omega) + M)  # Eq. (4)
        out = [V, V_dot, Theta_dot, omega_dot]
        if self.flapping:
            p, q = omega[0], omega[1]
            tau = self.tau_f
            out.append(np.array([
                (-tau * q - dbar[0] + u_c[1]) / tau,  # Eq. (38), longitudinal
                (-tau * p - dbar[1] + u_c[2]) / tau,  # Eq. (38), lateral
            ]))
        return np.concatenate(out)

    def rhs_eq37(self, x, u_c, d_wind, delta=DELTA_37) -> np.ndarray:
        """x' with the lumped disturbance of Eq. (37) at this state and wind."""
        F, M = self.eq37_forces(x, d_wind, delta)
        return self.rhs(x, u_c, F, M)


def rk4(f, x, h: float, n: int = 1) -> np.ndarray:
    """``n`` classical Runge-Kutta steps of size ``h`` of x' = f(x)."""
    x = np.asarray(x, dtype=float)
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
