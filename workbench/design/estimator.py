"""The state estimator of a controller: a multi-rate navigation filter inside its Function.

The paper's controller reads the rigid-body state exactly (Assumption 2). A flight computer
reads an AHRS and a gyro at the loop rate, with noise, and a GNSS receiver a few times a
second, late. :class:`NavigationFilter` turns those readings into the state the control law
uses, one sample at a time, as CasADi expressions: :class:`~workbench.design.controller.Controller`
puts them in its one step Function, so the simulator, the verifier (its Jacobians, hence the
loop's stability and margins) and the C code all run the filter with the law.

Two constant-gain Kalman filters, one per group of sensors, each axis alike:

* **Translation** (per axis ``i``): ``x = (p_i, v_i, d_i)`` with ``p' = v``,
  ``v' = a_i(Theta, T_m) + d_i`` and ``d' = w_d``: ``a`` is the model's Eq. (10)
  (``HeliModel.translational_thrust`` with Delta_F = 0) at the estimated attitude and the
  controller's own thrust T_m (its dynamic extension, Sec. 2.1), ``d`` an acceleration that
  the model misses (wind, thrust error) modelled as a random walk, and white acceleration
  noise ``w_a`` on ``v'``. The receiver reads (p, v) every ``every`` samples and the
  controller sees the fix ``latency`` samples later.
* **Attitude** (per axis ``i``): ``x = (Theta_i, omega_i)`` with ``Theta' = E(Theta) omega``
  (Eq. 7) and ``omega' = `` Eq. (11) at the applied command (Delta_M = 0) plus white
  angular-acceleration noise; both read at every sample.

One sample ``k`` (the state holds the prediction ``x_k^-`` made at ``k - 1``; ``c_k = k mod
every`` is the receiver's phase)::

    snapshot_k = x_k^-  if c_k == 0,  else snapshot_{k-1}      (the prediction at the fix's time)
    x_k^+ = x_k^- + Phi(latency Ts) K (z_k - H snapshot_k)   if c_k == latency   (translation)
    x_k^+ = x_k^- + K_att (z_k - x_k^-)                                          (attitude)
                     (the heading's innovation wrapped to (-pi, pi]: psi is read modulo 2 pi)
    the law runs on x_k^+;   x_{k+1}^- = the model's prediction from x_k^+

The latency is compensated exactly (Larsen et al. 1998, "Incorporation of time delayed
measurements in a discrete-time Kalman filter"): the innovation is formed against the
prediction of the instant the fix was taken, and the correction is carried to now by the
translational model's transition ``Phi(latency Ts)``. In that model the correction does not
depend on the acceleration input, so carrying it is exact. The gains are the steady-state
Kalman gains of the model sampled at the fix period (translation) and at Ts (attitude), from
the discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``), with the
process noise integrated exactly (Van Loan 1978). On the first sample (the controller's
``started`` flag 0) the filter starts from the reading itself, with ``d = 0``, at phase 0.

What the filter does not do: it does not estimate sensor biases (an AHRS bias reaches the
law as it is) and it does not see the flapping or the servos (the law's model does not
either). Its schedule is the receiver's: a study whose GNSS reads on another schedule
(``scenario.sensors``) is refused by ``verify`` (``estimator.schedule``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from scipy.linalg import expm, solve_discrete_are

from ..errors import DesignError
from ..signals import OMEGA, P, THETA, V

__all__ = ["NavigationFilter", "translational_transition"]

AXES = "xyz"


def translational_transition(t: float) -> np.ndarray:
    """``Phi(t) = expm(A t)`` of one translational axis, x = (p, v, d): p' = v, v' = d."""
    return np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])


def _discrete_noise(A: np.ndarray, Gq: np.ndarray, t: float) -> np.ndarray:
    """Q = int_0^t expm(A s) Gq expm(A s)^T ds (Van Loan 1978), Gq = G diag(q) G^T."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -A, Gq, A.T
    E = expm(M * t)
    F = E[n:, n:].T
    Q = F @ E[:n, n:]
    return 0.5 * (Q + Q.T)


def _kalman_gain(F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The steady-state gain K = P H^T (H P H^T + R)^-1 and the a-priori covariance P."""
    P_prior = solve_discrete_are(F.T, H.T, Q, R)
    K = P_prior @ H.T @ np.linalg.inv(H @ P_prior @ H.T + R)
    return K, P_prior


@dataclass(frozen=True)
class NavigationFilter:
    """The multi-rate filter of a controller (module docstring).

    Parameters
    ----------
    sample_time : float
        The controller's Ts, s.
    gnss_every, gnss_latency : int
        The receiver's fix period and the age of a fix when the controller sees it, samples
        (``0 <= gnss_latency < gnss_every``).
    position_sigma, velocity_sigma : float
        The fix's noise per axis, m and m/s (> 0).
    acceleration_noise : float
        Density of the white acceleration noise w_a, m/s^2/sqrt(Hz) (> 0).
    disturbance_drift : float
        Density of the random walk of d, m/s^3/sqrt(Hz) (> 0).
    attitude_sigma, rate_sigma : float
        The AHRS's and the gyro's noise per axis at every sample, rad and rad/s (> 0).
    angular_acceleration_noise : float
        Density of the white angular-acceleration noise, rad/s^2/sqrt(Hz) (> 0).
    computation_delay : {0, 1}
        Samples between a command's computation and its application: the attitude
        prediction uses the command applied during the sample.
    """

    sample_time: float
    gnss_every: int
    gnss_latency: int
    position_sigma: float
    velocity_sigma: float
    acceleration_noise: float
    disturbance_drift: float
    attitude_sigma: float
    rate_sigma: float
    angular_acceleration_noise: float
    computation_delay: int = 1

    def __post_init__(self):
        if not (isinstance(self.gnss_every, (int, np.integer)) and self.gnss_every >= 1):
            raise DesignError(f"estimator.gnss.every: expected a whole number of samples >= 1, found {self.gnss_every!r}")
        if not (isinstance(self.gnss_latency, (int, np.integer)) and 0 <= self.gnss_latency < self.gnss_every):
            raise DesignError(f"estimator.gnss.latency: expected a whole number of samples from 0 to every - 1 = "
                              f"{self.gnss_every - 1} (one fix in flight at a time), found {self.gnss_latency!r}")
        if self.computation_delay not in (0, 1):
            raise DesignError(f"estimator.computation_delay: expected 0 or 1, found {self.computation_delay!r}")
        for name in ("sample_time", "position_sigma", "velocity_sigma", "acceleration_noise", "disturbance_drift",
                     "attitude_sigma", "rate_sigma", "angular_acceleration_noise"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise DesignError(f"estimator.{name}: expected a finite number > 0, found {v!r}")

    # ------------------------------------------------------------------ gains
    @cached_property
    def translational_gain(self) -> np.ndarray:
        """K (3 x 2) of one translational axis at the fix period ``every Ts``: (p, v, d) from (p, v)."""
        return self._translational[0]

    @cached_property
    def _translational(self):
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
        Gq = np.diag([0.0, self.acceleration_noise ** 2, self.disturbance_drift ** 2])
        t = self.gnss_every * self.sample_time
        F = translational_transition(t)
        H = np.eye(2, 3)
        R = np.diag([self.position_sigma ** 2, self.velocity_sigma ** 2])
        K, P_prior = _kalman_gain(F, H, _discrete_noise(A, Gq, t), R)
        return K, P_prior, F, H

    @cached_property
    def attitude_gain(self) -> np.ndarray:
        """K (2 x 2) of one attitude axis at Ts: (Theta_i, omega_i) from their readings."""
        return self._attitude[0]

    @cached_property
    def _attitude(self):
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        Gq = np.diag([0.0, self.angular_acceleration_noise ** 2])
        Ts = self.sample_time
        F = np.array([[1.0, Ts], [0.0, 1.0]])
        H = np.eye(2)
        R = np.diag([self.attitude_sigma ** 2, self.rate_sigma ** 2])
        K, P_prior = _kalman_gain(F, H, _discrete_noise(A, Gq, Ts), R)
        return K, P_prior, F, H

    def error_dynamics(self) -> dict[str, np.ndarray]:
        """The estimation error's transition per fix (translation, ``Phi(every Ts) (I - K H)``)
        and per sample (attitude, ``F (I - K H)``): stable (spectral radius < 1) when the
        filter converges."""
        out = {}
        for name, (K, _, F, H) in (("translation", self._translational), ("attitude", self._attitude)):
            out[name] = F @ (np.eye(F.shape[0]) - K @ H)
        return out

    def steady_state_sigma(self) -> dict[str, np.ndarray]:
        """The a-posteriori standard deviations the Riccati equation predicts: translation
        (p, v, d) just after a fix is applied, attitude (Theta_i, omega_i) at every sample."""
        out = {}
        for name, (K, P_prior, F, H) in (("translation", self._translational), ("attitude", self._attitude)):
            post = (np.eye(F.shape[0]) - K @ H) @ P_prior
            out[name] = np.sqrt(np.diag(post))
        return out

    # ------------------------------------------------------------------ layout
    @property
    def state_names(self) -> tuple[str, ...]:
        tr = [f"est_{q}{a}" for q in ("p", "v", "d") for a in AXES]
        snap = [f"est_snap_{q}{a}" for q in ("p", "v", "d") for a in AXES]
        att = [f"est_Theta{i}" for i in range(3)] + [f"est_omega{a}" for a in AXES]
        tail = [f"est_u_prev[{c}]" for c in ("col", "lon", "lat", "ped")] if self.computation_delay else []
        return tuple(tr + snap + att + ["est_phase"] + tail)

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    def phase_index(self) -> int:
        """The index of the receiver's phase ``c_k`` in :attr:`state_names`."""
        return self.state_names.index("est_phase")

    def initial_state(self, hover_commands: np.ndarray) -> np.ndarray:
        """Zeros (the first sample starts from the reading), the previous command the hover trim."""
        tail = np.asarray(hover_commands, dtype=float) if self.computation_delay else np.zeros(0)
        return np.concatenate([np.zeros(self.n_state - tail.size), tail])

    def settings(self) -> dict:
        """The filter's numbers and its gains, as plain data."""
        return {
            "gnss": {"every": int(self.gnss_every), "latency": int(self.gnss_latency),
                     "position_sigma": self.position_sigma, "velocity_sigma": self.velocity_sigma},
            "ahrs": {"attitude_sigma": self.attitude_sigma, "rate_sigma": self.rate_sigma},
            "acceleration_noise": self.acceleration_noise, "disturbance_drift": self.disturbance_drift,
            "angular_acceleration_noise": self.angular_acceleration_noise,
            "computation_delay": int(self.computation_delay),
            "translational_gain": self.translational_gain.tolist(), "attitude_gain": self.attitude_gain.tolist(),
        }

    # ------------------------------------------------------------------ expressions
    def correct(self, state, meas, first):
        """The estimate ``x_k^+`` the law runs on (12, as the measurement) and what the
        prediction needs: ``(estimate, parts)``; ``first`` is 1 on the controller's first sample."""
        tr, snap = state[0:9], state[9:18]
        att, phase = state[18:24], state[24]
        start_tr = ca.vertcat(meas[P], meas[V], ca.DM.zeros(3))
        prior = ca.if_else(first, start_tr, tr)
        c = ca.if_else(first, 0, phase)
        att_prior = ca.if_else(first, ca.vertcat(meas[THETA], meas[OMEGA]), att)
        snapshot = ca.if_else(c == 0, prior, snap)
        # translation: gain per axis, (p, v, d) from the innovation of (p, v); x = [p(3), v(3), d(3)]
        K = self.translational_gain
        carry = translational_transition(self.gnss_latency * self.sample_time)
        gain = ca.DM(np.kron(carry @ K, np.eye(3)))  # 9 x 6, acting on [dp(3), dv(3)]
        innovation = ca.vertcat(meas[P], meas[V]) - snapshot[0:6]
        posterior = prior + ca.if_else(c == self.gnss_latency, ca.mtimes(gain, innovation), ca.DM.zeros(9))
        Ka = ca.DM(np.kron(self.attitude_gain, np.eye(3)))  # 6 x 6 on [dTheta(3), domega(3)]
        att_innovation = ca.vertcat(meas[THETA], meas[OMEGA]) - att_prior
        # the heading's innovation wrapped to (-pi, pi], as the law's heading error
        # (linearization.py): an AHRS reports psi modulo 2 pi, and a reading that wraps from
        # +pi to -pi is a small step, not -2 pi
        dpsi = att_innovation[2]
        att_innovation = ca.vertcat(att_innovation[0:2], ca.atan2(ca.sin(dpsi), ca.cos(dpsi)), att_innovation[3:6])
        att_post = att_prior + ca.mtimes(Ka, att_innovation)
        estimate = ca.vertcat(posterior[0:6], att_post)
        parts = {"posterior": posterior, "snapshot": snapshot, "attitude": att_post, "phase": c,
                 "u_prev": state[25:29] if self.computation_delay else None}
        return estimate, parts

    def predict(self, parts, model, thrust, command):
        """The state after this sample: the prediction ``x_{k+1}^-`` from ``x_k^+`` (module
        docstring), with ``thrust`` the controller's T_m and ``command`` the command it computed."""
        Ts = self.sample_time
        post = parts["posterior"]
        p, v, d = post[0:3], post[3:6], post[6:9]
        Theta, omega = parts["attitude"][0:3], parts["attitude"][3:6]
        accel = model.translational_thrust(Theta, thrust, ca.DM.zeros(3)) + d
        tr_next = ca.vertcat(p + Ts * v + 0.5 * Ts ** 2 * accel, v + Ts * accel, d)
        applied = parts["u_prev"] if self.computation_delay else command
        alpha = model.rotational(omega, applied, ca.DM.zeros(3))
        att_next = ca.vertcat(Theta + Ts * model.attitude_kinematics(Theta, omega + 0.5 * Ts * alpha),
                              omega + Ts * alpha)
        c = parts["phase"]
        phase_next = ca.if_else(c + 1 >= self.gnss_every, 0, c + 1)
        tail = [command] if self.computation_delay else []
        return ca.vertcat(tr_next, parts["snapshot"], att_next, phase_next, *tail)
