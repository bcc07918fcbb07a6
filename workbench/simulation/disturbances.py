"""Lumped disturbances and wind of the simulation study, Jiang, Lin & Song (2019), Sec. 4.

Eq. (37) models the lumped force and moment disturbances of Eqs. (10)-(11), in the body
frame, as a constant "model uncertainty" matrix acting on the state plus the wind::

    [F_Delta; M_Delta] = Delta @ [V; Theta; omega] + B_wind @ d_wind          (37)

with ``Delta`` (6x9, :data:`PAPER_DELTA`) and ``B_wind = m * B_WIND_UNIT`` (6x2). The model
of :mod:`workbench.model` takes the disturbances as accelerations, as Eqs. (10)-(11) define
them (docs/paper-notes.md#open-disturbance-frames)::

    Delta_F = R(Theta) F_Delta / m      (earth frame, m/s^2)
    Delta_M = J^-1 M_Delta              (body frame, rad/s^2)

The wind ``d_wind = d_c + d_r`` acts along the body axes [x_b, y_b]: a constant part
``d_c = [5, 5]`` m/s and two independent first-order Gauss-Markov processes::

    d_r' = -d_r / tau_c + rho q,    tau_c = 3.2 s, rho = 1/2, sigma_q = 20 ft/s = 6.096 m/s

How ``q`` is discretised is not given in the paper; :class:`WindModel` makes it a setting.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np

from .. import signals as sig
from ..config import check_matrix, check_real, check_seed
from ..errors import ConfigError
from ..model.airframe import Airframe
from ..model.helicopter import PARAMETER_NAMES, rotation_matrix, unpack_parameters

__all__ = [
    "B_WIND_UNIT",
    "FEET",
    "PAPER_DELTA",
    "LumpedDisturbance",
    "N_DISTURBANCE_PARAMETERS",
    "WindModel",
    "disturbance_parameters",
    "lumped_disturbance_parametric",
    "UNCERTAINTIES",
    "delta_matrix",
    "paper_b_wind",
    "random_delta",
]

#: One foot in metres (sigma_q = 20 ft/s = 6.096 m/s).
FEET = 0.3048


def _readonly(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


#: Delta of Eq. (37), Jiang, Lin & Song (2019), Sec. 4 (printed after Eq. (37)); 6x9,
#: rows [F_Delta (3); M_Delta (3)], columns [V (3), Theta (3), omega (3)]. The entry
#: printed "0165" (row 3, column 2) is 0.165 (docs/paper-notes.md#item-6).
PAPER_DELTA = _readonly([
    [-0.239, 0.164, -0.055, 0.456, 0.013, -0.362, -0.096, 0.071, -0.185],
    [0.203, 0.351, 0.419, 0.351, -0.135, 0.342, 0.491, -0.359, -0.387],
    [0.035, 0.165, 0.232, 0.265, -0.384, 0.254, -0.044, 0.357, 0.031],
    [0.311, 0.045, 0.369, -0.250, -0.303, -0.368, -0.352, 0.012, -0.011],
    [-0.055, -0.465, 0.062, 0.290, 0.048, -0.451, 0.426, -0.454, 0.209],
    [0.267, -0.409, -0.088, -0.482, 0.057, 0.459, 0.138, -0.028, 0.343],
])

#: B_wind / m of Eq. (37), Jiang, Lin & Song (2019), Sec. 4 (printed "B_wind = m x [...]");
#: 6x2, columns [wind along x_b, wind along y_b]. The entry printed "-0. 151" is -0.151.
B_WIND_UNIT = _readonly([
    [-0.0505, 0.0],
    [0.0, -0.151],
    [0.0, 0.0],
    [-0.144, 0.143],
    [-0.0561, -0.0585],
    [0.0, 0.0301],
])


#: The kinds of Delta of Eq. (37): the printed matrix, a random one, or none (Delta = 0).
UNCERTAINTIES = ("paper", "random", "none")


def delta_matrix(uncertainty: str, rng: np.random.Generator | int = 0) -> np.ndarray:
    """Delta of Eq. (37) for one of :data:`UNCERTAINTIES` (``rng`` seeds the random one).

    The one meaning of the keyword, for study scenarios and campaigns alike: it names the
    model error only; the wind acts through :func:`paper_b_wind` in every case.
    """
    if uncertainty == "paper":
        return PAPER_DELTA
    if uncertainty == "none":
        return np.zeros((6, 9))
    if uncertainty == "random":
        return random_delta(rng)
    raise ConfigError(f"uncertainty: expected one of {', '.join(UNCERTAINTIES)}, found {uncertainty!r:.40}")


def paper_b_wind(airframe: Airframe) -> np.ndarray:
    """``B_wind`` of Eq. (37) for an airframe: ``m * B_WIND_UNIT`` (6x2; N s/m, N s)."""
    return airframe.mass * B_WIND_UNIT


def random_delta(rng: np.random.Generator | int) -> np.ndarray:
    """A random Delta (6x9), entries uniform on the open interval (-0.5, 0.5), Sec. 4.

    Parameters
    ----------
    rng : numpy.random.Generator or int
        A generator, or a seed for ``numpy.random.default_rng``.

    Returns
    -------
    numpy.ndarray
        Shape (6, 9). ``Generator.uniform`` draws from [-0.5, 0.5); the (probability
        ~1e-16 per entry) value -0.5 is redrawn so the interval is open as in the paper.
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(check_seed(rng, "seed"))
    d = rng.uniform(-0.5, 0.5, (6, 9))
    while np.any(d == -0.5):  # pragma: no cover - practically never
        mask = d == -0.5
        d[mask] = rng.uniform(-0.5, 0.5, int(mask.sum()))
    return d


def _lumped(x, dw, delta, b_wind, mass, Jinv):
    """Eq. (37) and the definitions after Eq. (11): (Delta_F, Delta_M) at state x, wind dw."""
    V, Theta, omega = x[sig.V], x[sig.THETA], x[sig.OMEGA]
    FM = delta @ ca.vertcat(V, Theta, omega) + b_wind @ dw
    return rotation_matrix(Theta) @ FM[0:3] / mass, Jinv @ FM[3:6]


#: Length of the disturbance parameters of :func:`lumped_disturbance_parametric`:
#: Delta (6x9) and B_wind (6x2), both column-major.
N_DISTURBANCE_PARAMETERS = 54 + 12


def lumped_disturbance_parametric(nx: int = 14) -> ca.Function:
    """Eq. (37) with Delta, B_wind and the airframe numbers as inputs (for campaigns).

    ``(x, d_wind, q, p) -> (Delta_F, Delta_M)`` where ``q = [vec(Delta); vec(B_wind)]``
    (column-major, :data:`N_DISTURBANCE_PARAMETERS` entries) and ``p`` the airframe
    parameters of :data:`workbench.model.helicopter.PARAMETER_NAMES`. Equals
    :meth:`LumpedDisturbance.function` at the same numbers.
    """
    x = ca.SX.sym("x", nx)
    dw = ca.SX.sym("d_wind", 2)
    q = ca.SX.sym("q", N_DISTURBANCE_PARAMETERS)
    p = ca.SX.sym("p", len(PARAMETER_NAMES))
    prm = unpack_parameters(p)
    dF, dM = _lumped(x, dw, ca.reshape(q[0:54], 6, 9), ca.reshape(q[54:66], 6, 2), prm["mass"], ca.inv(prm["J"]))
    return ca.Function(
        "lumped_disturbance_parametric", [x, dw, q, p], [dF, dM],
        ["x", "d_wind", "q", "p"], ["Delta_F", "Delta_M"],
    )


def disturbance_parameters(delta, b_wind) -> np.ndarray:
    """``q = [vec(Delta); vec(B_wind)]`` (column-major) for :func:`lumped_disturbance_parametric`."""
    return np.concatenate([np.asarray(delta, float).ravel(order="F"), np.asarray(b_wind, float).ravel(order="F")])


@dataclass(frozen=True, eq=False)
class LumpedDisturbance:
    """The lumped disturbances of Eq. (37) for one airframe, as a CasADi Function.

    Parameters
    ----------
    delta : array (6, 9)
        Delta of Eq. (37) (rows [F; M], columns [V, Theta, omega]), body frame.
    b_wind : array (6, 2)
        B_wind of Eq. (37), *already multiplied by the mass* (N s/m and N s for forces and
        moments per m/s of wind).
    airframe : Airframe
        Supplies m and J for ``Delta_F = R F_Delta / m`` and ``Delta_M = J^-1 M_Delta``.
    """

    delta: np.ndarray
    b_wind: np.ndarray
    airframe: Airframe
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "delta", check_matrix(self.delta, (6, 9), "delta"))
        object.__setattr__(self, "b_wind", check_matrix(self.b_wind, (6, 2), "b_wind"))
        if not isinstance(self.airframe, Airframe):
            raise ConfigError(f"airframe: expected an Airframe, found "
                              f"{type(self.airframe).__name__}")

    @classmethod
    def with_delta(cls, airframe: Airframe, delta) -> LumpedDisturbance:
        """Eq. (37) with a given Delta and the paper's wind input ``B_wind`` (:func:`paper_b_wind`)."""
        return cls(delta, paper_b_wind(airframe), airframe)

    @classmethod
    def paper(cls, airframe: Airframe) -> LumpedDisturbance:
        """Eq. (37) as printed: ``PAPER_DELTA`` and the paper's ``B_wind``."""
        return cls.with_delta(airframe, PAPER_DELTA)

    @classmethod
    def none(cls, airframe: Airframe) -> LumpedDisturbance:
        """No lumped disturbance at all (Delta = 0 and B_wind = 0: the wind does not act).

        Not what ``uncertainty: none`` means (:func:`delta_matrix`): that keyword removes the
        model error only, and the wind still acts through the paper's ``B_wind``.
        """
        return cls(np.zeros((6, 9)), np.zeros((6, 2)), airframe)

    @classmethod
    def random(cls, airframe: Airframe, rng: np.random.Generator | int) -> LumpedDisturbance:
        """A random Delta (:func:`random_delta`) with the paper's ``B_wind``."""
        return cls.with_delta(airframe, random_delta(rng))

    def function(self, nx: int = 14) -> ca.Function:
        """CasADi Function ``lumped_disturbance``: (x, d_wind) -> (Delta_F, Delta_M).

        Parameters
        ----------
        nx : int, optional
            Length of the plant state ``x = [P, V, Theta, omega, (dbar_lon, dbar_lat)]``:
            14 with flapping (Eq. 38, default) or 12; any ``nx >= 12`` is accepted, only
            ``V, Theta, omega`` (entries 3..11) are used.

        Returns
        -------
        casadi.Function
            Inputs ``x`` (nx), ``d_wind`` (2, m/s, body x_b, y_b); outputs ``Delta_F`` (3,
            m/s^2, earth frame, ``R(Theta) F_Delta / m``) and ``Delta_M`` (3, rad/s^2, body
            frame, ``J^-1 M_Delta``), with ``[F_Delta; M_Delta]`` of Eq. (37). Built over
            SX once per ``nx`` and cached.
        """
        if isinstance(nx, bool) or not isinstance(nx, numbers.Integral) or nx < 12:
            raise ConfigError(f"nx: expected an integer >= 12 (12 or 14 plant states), "
                              f"found {nx!r}")
        nx = int(nx)
        if nx not in self._cache:
            x = ca.SX.sym("x", nx)
            dw = ca.SX.sym("d_wind", 2)
            Jinv = ca.DM(np.linalg.inv(self.airframe.inertia_matrix))
            dF, dM = _lumped(x, dw, ca.DM(self.delta), ca.DM(self.b_wind), self.airframe.mass, Jinv)
            self._cache[nx] = ca.Function(
                "lumped_disturbance", [x, dw], [dF, dM],
                ["x", "d_wind"], ["Delta_F", "Delta_M"],
            )
        return self._cache[nx]

    @property
    def parameters(self) -> np.ndarray:
        """``q`` of :func:`lumped_disturbance_parametric` for this Delta and B_wind."""
        return disturbance_parameters(self.delta, self.b_wind)

    def evaluate(self, x, d_wind) -> tuple[np.ndarray, np.ndarray]:
        """``(Delta_F, Delta_M)`` (3, 3) at one state ``x`` (12 or 14) and wind (2)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        dF, dM = self.function(x.size)(x, np.asarray(d_wind, dtype=float).reshape(2))
        return np.asarray(dF).reshape(3), np.asarray(dM).reshape(3)


@dataclass(frozen=True)
class WindModel:
    """The wind ``d_wind = mean + d_r`` of Sec. 4 (body axes x_b, y_b; m/s), sampled.

    ``d_r`` is two independent first-order Gauss-Markov processes (Sec. 4, after Eq. 37)::

        d_r' = -d_r / tau_c + rho q

    Parameters
    ----------
    mean : 2 floats
        The constant part ``d_c``, m/s; default ``(5, 5)`` (Sec. 4).
    tau_c : float
        Correlation time, s (> 0); default 3.2 s.
    sigma : float
        ``sigma_q``, m/s (>= 0); default 20 ft/s = 6.096 m/s.
    rho : float
        Weighting factor (>= 0); default 1/2.
    discretisation : {"exact", "euler", "constant"}
        How ``q`` is turned into samples at the step ``h`` (the paper is silent):

        * ``"exact"`` (default): ``q`` is continuous white noise of intensity ``sigma^2``
          (``E[q(t) q(s)] = sigma^2 delta(t - s)``) and the linear SDE is discretised
          exactly: ``d_r[k+1] = a d_r[k] + w_k``, ``a = exp(-h/tau_c)``, ``w_k`` i.i.d.
          normal with variance ``rho^2 sigma^2 tau_c / 2 (1 - a^2)``. The samples have the
          continuous process's statistics at any ``h``: stationary variance
          ``rho^2 sigma^2 tau_c / 2`` (14.86 (m/s)^2, std 3.85 m/s with the defaults) and
          lag-1 autocorrelation ``a``.
        * ``"euler"``: ``q`` is a *sampled* sequence, held constant over each step, with
          ``q_k`` i.i.d. normal of variance ``sigma^2`` (the literal reading of
          "sigma_q = 20 ft/s"), and forward Euler: ``d_r[k+1] = (1 - h/tau_c) d_r[k] +
          h rho q_k``. Its stationary variance is ``h rho^2 sigma^2 tau_c / (2 - h/tau_c)``,
          i.e. it *shrinks with h* (0.015 (m/s)^2 at h = 1 ms): a much weaker gust than
          "exact". Needs ``h < 2 tau_c`` (stability of the recursion).
        * ``"constant"``: ``d_r = 0``, so ``d_wind = mean`` exactly: a deterministic run.

    Notes
    -----
    :meth:`samples` starts the process at ``d_r[0] = 0`` (not in its stationary
    distribution), so the gust builds up over a few ``tau_c``.
    """

    mean: tuple[float, float] = (5.0, 5.0)
    tau_c: float = 3.2
    sigma: float = 20.0 * FEET
    rho: float = 0.5
    discretisation: str = "exact"

    DISCRETISATIONS: ClassVar[tuple[str, ...]] = ("exact", "euler", "constant")

    def __post_init__(self):
        try:
            mean = tuple(float(v) for v in self.mean)
        except (TypeError, ValueError):
            raise ConfigError(f"wind.mean: expected 2 numbers, found {self.mean!r:.60}") from None
        if len(mean) != 2 or not all(math.isfinite(v) for v in mean):
            raise ConfigError(f"wind.mean: expected 2 finite numbers, found {self.mean!r:.60}")
        object.__setattr__(self, "mean", mean)
        tau = check_real(self.tau_c, "wind.tau_c")
        if not tau > 0:
            raise ConfigError(f"wind.tau_c: expected a positive correlation time (s), "
                              f"found {tau!r}")
        sigma = check_real(self.sigma, "wind.sigma")
        if sigma < 0:
            raise ConfigError(f"wind.sigma: expected a non-negative standard deviation "
                              f"(m/s), found {sigma!r}")
        rho = check_real(self.rho, "wind.rho")
        if rho < 0:
            raise ConfigError(f"wind.rho: expected a non-negative weight, found {rho!r}")
        if self.discretisation not in self.DISCRETISATIONS:
            raise ConfigError(
                f"wind.discretisation: expected one of {', '.join(self.DISCRETISATIONS)}, "
                f"found {self.discretisation!r:.40}"
            )
        object.__setattr__(self, "tau_c", tau)
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "rho", rho)

    @classmethod
    def constant(cls, mean=(5.0, 5.0)) -> WindModel:
        """The deterministic wind ``d_wind = mean`` (``discretisation="constant"``)."""
        return cls(mean=mean, discretisation="constant")

    # ------------------------------------------------------------------ statistics
    def stationary_variance(self, h: float | None = None) -> float:
        """Stationary variance of each ``d_r`` component, (m/s)^2.

        ``rho^2 sigma^2 tau_c / 2`` for ``"exact"`` (the continuous process), ``h rho^2
        sigma^2 tau_c / (2 - h/tau_c)`` for ``"euler"`` (needs ``h``), 0 for ``"constant"``.
        """
        if self.discretisation == "constant":
            return 0.0
        if self.discretisation == "exact":
            return self.rho**2 * self.sigma**2 * self.tau_c / 2.0
        h = self._check_h(h)
        return h * self.rho**2 * self.sigma**2 * self.tau_c / (2.0 - h / self.tau_c)

    def lag1_autocorrelation(self, h: float) -> float:
        """Correlation of ``d_r[k]`` and ``d_r[k+1]``: ``exp(-h/tau_c)`` or ``1 - h/tau_c``."""
        h = self._check_h(h)
        if self.discretisation == "euler":
            return 1.0 - h / self.tau_c
        if self.discretisation == "constant":
            return 1.0
        return math.exp(-h / self.tau_c)

    def _check_h(self, h) -> float:
        h = check_real(h, "wind step h")
        if not h > 0:
            raise ConfigError(f"wind step h: expected a positive sample step (s), found {h!r}")
        if self.discretisation == "euler" and not h < 2.0 * self.tau_c:
            raise ConfigError(
                f"wind step h: the euler discretisation needs h < 2 tau_c = "
                f"{2 * self.tau_c:g} s, found {h!r}"
            )
        return h

    # ------------------------------------------------------------------ samples
    def samples(self, n_steps: int, h: float, seed: int) -> np.ndarray:
        """``d_wind`` at ``t_k = k h``, ``k = 0 .. n_steps - 1``, shape (n_steps, 2).

        Parameters
        ----------
        n_steps : int
            Number of samples (>= 1).
        h : float
            Sample step, s (> 0), e.g. the simulation step Ts = 1 ms.
        seed : int
            Non-negative seed of ``numpy.random.default_rng`` (PCG64). The same seed gives
            the same samples bit for bit; it is ignored (but validated) for
            ``"constant"``.

        Returns
        -------
        numpy.ndarray
            ``mean + d_r[k]`` with ``d_r[0] = 0``. The ``n_steps - 1`` normal draws are
            taken as one ``standard_normal((n_steps - 1, 2))`` block (column 0: x_b,
            column 1: y_b), so the first ``n`` samples do not depend on ``n_steps``.
        """
        if isinstance(n_steps, bool) or not isinstance(n_steps, numbers.Integral) \
                or n_steps < 1:
            raise ConfigError(f"wind n_steps: expected an integer >= 1, found {n_steps!r}")
        n = int(n_steps)
        h = self._check_h(h)
        seed = check_seed(seed, "seed")
        mean = np.asarray(self.mean)
        if self.discretisation == "constant" or n == 1:
            return np.tile(mean, (n, 1))
        rng = np.random.default_rng(seed)
        z = rng.standard_normal((n - 1, 2))
        if self.discretisation == "exact":
            a = math.exp(-h / self.tau_c)
            std = math.sqrt(self.rho**2 * self.sigma**2 * self.tau_c / 2.0 * (1.0 - a * a))
        else:  # euler
            a = 1.0 - h / self.tau_c
            std = h * self.rho * self.sigma
        dr = np.zeros((n, 2))
        # d_r[k] = a d_r[k-1] + w[k-1] for k >= 1, d_r[0] = 0
        # scipy.signal costs most of a second to import: only the wind's samples need it, so a
        # campaign worker or a notebook that never samples a wind does not pay for it
        from scipy.signal import lfilter

        dr[1:] = lfilter([1.0], [1.0, -a], std * z, axis=0)
        return mean + dr

    def settings(self) -> dict:
        """The wind settings as a plain dict (to state with every result)."""
        return {
            "mean": list(self.mean),
            "tau_c": self.tau_c,
            "sigma": self.sigma,
            "rho": self.rho,
            "discretisation": self.discretisation,
        }
