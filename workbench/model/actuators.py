"""The actuator model of an airframe: servo dynamics, rate limits, quantisation, amplitude limits.

Between the controller's command :math:`u_c = [\\delta_{col}, \\delta_{lon}, \\delta_{lat},
\\delta_{ped}]` and the rotor sits, per command, a servo. Its model here (the airframe's
optional ``actuators:`` section, docs/files.md#airframe-file) is, per channel:

* no dynamics (an *ideal* channel): the rotor gets the command;
* a first-order servo of time constant :math:`\\tau` whose rate is limited to :math:`R`,
  :math:`\\dot\\delta = \\mathrm{clip}((u - \\delta)/\\tau, -R, R)`;
* the rate-limited second-order servo of natural frequency :math:`\\omega_n` and damping
  :math:`\\zeta`, :math:`\\dot\\delta = r`, :math:`\\dot r = 2 \\zeta \\omega_n
  (\\mathrm{clip}(\\omega_n / (2 \\zeta) (u - \\delta), -R, R) - r)`; without a rate limit this
  is exactly :math:`\\ddot\\delta = \\omega_n^2 (u - \\delta) - 2 \\zeta \\omega_n \\dot\\delta`.
  The clipped term is the rate the servo asks for, and :math:`r` follows it with the time
  constant :math:`1 / (2 \\zeta \\omega_n)`, so :math:`|r| \\le R` holds for all time once it
  holds at the start (where :math:`r > R`, :math:`\\dot r < 0`);
* optionally a quantisation step :math:`q` of the command (a digital servo's resolution),
  :math:`q \\lfloor u / q + 1/2 \\rfloor` (round half up).

The amplitude limits are the airframe's ``actuator_limits`` (:attr:`ActuatorModel.lower`,
:attr:`ActuatorModel.upper`). The chain a simulator builds from these pieces is
``u_c -> clip(lower, upper) -> quantize -> derivative/output``: a first-order servo driven by a
bounded command stays inside the bounds; a second-order one may overshoot them by its step
overshoot.

Examples
--------
>>> import casadi as ca
>>> m = ActuatorModel((ServoChannel("col", time_constant=0.03, rate_limit=5.0),
...                    ServoChannel("lon"), ServoChannel("lat"), ServoChannel("ped")))
>>> m.n_state, m.state_names
(1, ('servo_col',))
>>> z, u = ca.SX.sym("z", 1), ca.SX.sym("u", 4)
>>> f = ca.Function("f", [z, u], [m.derivative(z, u)])
>>> float(f(0.0, [1.0, 0, 0, 0]))
5.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .. import signals as sig
from ..config import check_real
from ..errors import ConfigError

__all__ = ["ServoChannel", "ActuatorModel", "N_SERVO_PARAMETERS", "SERVO_PARAMETER_NAMES"]

#: The numbers of one channel in :meth:`ActuatorModel.parameters`: its bandwidth parameter
#: (``time_constant`` of a first-order servo, ``natural_frequency`` of a second-order one),
#: ``damping`` and ``rate_limit``; 0.0 where the channel has no such number (unused).
SERVO_PARAMETER_NAMES = ("bandwidth", "damping", "rate_limit")
#: Entries of :meth:`ActuatorModel.parameters`: 3 per command.
N_SERVO_PARAMETERS = 3 * 4

_Expr = Any  # a CasADi SX, MX or DM expression


def _column(value: Any, n: int, what: str) -> _Expr:
    """``value`` as an n x 1 CasADi expression (SX, MX and DM kept, anything else as DM)."""
    if not isinstance(value, (ca.SX, ca.MX, ca.DM)):
        value = ca.DM(np.asarray(value, dtype=float).reshape(-1, 1) if np.ndim(value) else value)
    if value.shape == (1, n):
        value = value.T
    if value.shape != (n, 1):
        raise ConfigError(f"{what}: expected a vector of {n} entries, found shape {value.shape}")
    return value


@dataclass(frozen=True)
class ServoChannel:
    """The actuator of one command: servo dynamics, rate limit, quantisation step.

    Parameters
    ----------
    name : str
        The command, one of ``col``, ``lon``, ``lat``, ``ped`` (:data:`workbench.signals.COMMAND`).
    rate_limit : float, optional
        Largest servo rate :math:`R` in rad/s; needs servo dynamics (it acts on their rate).
    time_constant : float, optional
        Time constant :math:`\\tau` in s of a first-order servo.
    natural_frequency : float, optional
        Natural frequency :math:`\\omega_n` in rad/s of a second-order servo (with ``damping``).
    damping : float, optional
        Damping ratio :math:`\\zeta` of the second-order servo; only with ``natural_frequency``.
    quantization : float, optional
        Quantisation step :math:`q` of the command in rad.

    Raises
    ------
    ConfigError
        Naming the argument: a number that is not finite and positive, an unknown command,
        both kinds of dynamics, ``damping`` without ``natural_frequency`` or the reverse,
        a ``rate_limit`` without dynamics.
    """

    name: str
    rate_limit: float | None = None
    time_constant: float | None = None
    natural_frequency: float | None = None
    damping: float | None = None
    quantization: float | None = None

    def __post_init__(self) -> None:
        if self.name not in sig.COMMAND.names:
            raise ConfigError(f"name: expected one of {', '.join(sig.COMMAND.names)}, found {self.name!r:.40}")
        for key in ("rate_limit", "time_constant", "natural_frequency", "damping", "quantization"):
            what = f"ServoChannel({self.name}).{key}"
            object.__setattr__(self, key, check_real(getattr(self, key), what, positive=True, allow_none=True))
        where = f"ServoChannel({self.name})"
        if self.time_constant is not None and self.natural_frequency is not None:
            raise ConfigError(f"{where}: expected time_constant (first order) or natural_frequency "
                              "(second order), not both")
        if (self.natural_frequency is None) != (self.damping is None):
            raise ConfigError(f"{where}.damping: expected damping together with natural_frequency "
                              f"(a second-order servo), found damping = {self.damping!r} and "
                              f"natural_frequency = {self.natural_frequency!r}")
        if self.rate_limit is not None and self.order == 0:
            raise ConfigError(f"{where}.rate_limit: a rate limit acts on the servo's rate state; give "
                              "time_constant or natural_frequency")

    @property
    def order(self) -> int:
        """Number of servo states: 0 (no dynamics), 1 (first order), 2 (second order)."""
        if self.time_constant is not None:
            return 1
        if self.natural_frequency is not None:
            return 2
        return 0

    @property
    def bandwidth(self) -> float | None:
        """Servo bandwidth in rad/s: ``1 / time_constant`` or ``natural_frequency``, or None."""
        if self.time_constant is not None:
            return 1.0 / self.time_constant
        return self.natural_frequency

    @property
    def is_ideal(self) -> bool:
        """No dynamics, no rate limit, no quantisation."""
        return self.order == 0 and self.rate_limit is None and self.quantization is None

    def _clip(self, rate: _Expr) -> _Expr:
        if self.rate_limit is None:
            return rate
        return ca.fmin(ca.fmax(rate, -self.rate_limit), self.rate_limit)

    def derivative(self, z: _Expr, u: _Expr) -> list[_Expr]:
        """The derivatives of this servo's states ``z`` (a list of ``order`` scalars) for the command ``u``."""
        if self.order == 1:
            return [self._clip((u - z[0]) / self.time_constant)]
        if self.order == 2:
            wn, zeta = self.natural_frequency, self.damping
            asked = self._clip(wn / (2.0 * zeta) * (u - z[0]))
            return [z[1], 2.0 * zeta * wn * (asked - z[1])]
        return []

    def parameters(self) -> list[float]:
        """``[bandwidth, damping, rate_limit]`` (:data:`SERVO_PARAMETER_NAMES`), 0.0 where absent."""
        bw = self.time_constant if self.order == 1 else self.natural_frequency
        return [float(v) if v is not None else 0.0 for v in (bw, self.damping, self.rate_limit)]

    def derivative_parametric(self, z: _Expr, u: _Expr, p: _Expr) -> list[_Expr]:
        """:meth:`derivative` with this channel's numbers taken from ``p`` (3 entries, the
        layout of :meth:`parameters`); the structure (order, whether a rate limit acts) is the
        channel's. The operations are those of :meth:`derivative` in the same order, so equal
        numbers give equal results."""
        def clip(rate):
            if self.rate_limit is None:
                return rate
            return ca.fmin(ca.fmax(rate, -p[2]), p[2])

        if self.order == 1:
            return [clip((u - z[0]) / p[0])]
        if self.order == 2:
            wn, zeta = p[0], p[1]
            asked = clip(wn / (2.0 * zeta) * (u - z[0]))
            return [z[1], 2.0 * zeta * wn * (asked - z[1])]
        return []


@dataclass(frozen=True)
class ActuatorModel:
    """The four actuators of :math:`u_c`, in the order of :data:`workbench.signals.COMMAND`.

    Parameters
    ----------
    channels : tuple of ServoChannel
        Four channels named ``col``, ``lon``, ``lat``, ``ped``, in that order.
    lower, upper : numpy.ndarray, optional
        Amplitude limits in rad, (4,) (the airframe's ``actuator_limits``), both or neither;
        stored as read-only float64 copies.

    Notes
    -----
    The servo state ``z`` stacks the channels' states in command order: per channel with
    dynamics its position (``servo_<cmd>``, rad) and, for a second-order servo, its rate
    (``servo_<cmd>_rate``, rad/s) right after it.
    """

    channels: tuple[ServoChannel, ...]
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None

    def __post_init__(self) -> None:
        channels = tuple(self.channels)
        names = tuple(getattr(c, "name", None) for c in channels)
        if not all(isinstance(c, ServoChannel) for c in channels) or names != sig.COMMAND.names:
            raise ConfigError(f"channels: expected four ServoChannel named {', '.join(sig.COMMAND.names)} "
                              f"in that order, found {names!r:.80}")
        object.__setattr__(self, "channels", channels)
        if (self.lower is None) != (self.upper is None):
            raise ConfigError("lower, upper: expected both amplitude limits or neither")
        if self.lower is not None:
            bounds = []
            for key in ("lower", "upper"):
                arr = np.array(getattr(self, key), dtype=float)
                if arr.shape != (4,) or not np.all(np.isfinite(arr)):
                    raise ConfigError(f"{key}: expected 4 finite numbers in rad, found {arr!r:.80}")
                arr.setflags(write=False)
                bounds.append(arr)
                object.__setattr__(self, key, arr)
            if not np.all(bounds[0] < bounds[1]):
                raise ConfigError(f"lower, upper: expected lower < upper, found {bounds[0]} and {bounds[1]}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ActuatorModel):
            return NotImplemented
        same = lambda a, b: (a is None and b is None) or (  # noqa: E731
            a is not None and b is not None and np.array_equal(a, b))
        return self.channels == other.channels and same(self.lower, other.lower) and same(self.upper, other.upper)

    def __hash__(self) -> int:
        key = lambda a: None if a is None else tuple(a.tolist())  # noqa: E731
        return hash((self.channels, key(self.lower), key(self.upper)))

    @classmethod
    def ideal(cls) -> ActuatorModel:
        """Four ideal channels and no amplitude limits: the rotor gets the command."""
        return cls(tuple(ServoChannel(name) for name in sig.COMMAND.names))

    # -- sizes and names --------------------------------------------------------------

    @property
    def is_ideal(self) -> bool:
        """No servo dynamics, rate limit or quantisation on any channel (amplitude limits allowed)."""
        return all(c.is_ideal for c in self.channels)

    @property
    def n_state(self) -> int:
        """Number of servo states, the sum of the channels' orders."""
        return sum(c.order for c in self.channels)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the servo states, in command order (see the class notes)."""
        out: list[str] = []
        for c in self.channels:
            out += [f"servo_{c.name}", f"servo_{c.name}_rate"][: c.order]
        return tuple(out)

    @property
    def state_units(self) -> tuple[str, ...]:
        """Units of the servo states: ``rad`` for a position, ``rad/s`` for a rate."""
        return tuple("rad/s" if n.endswith("_rate") else "rad" for n in self.state_names)

    @property
    def rate_limits(self) -> np.ndarray:
        """Rate limits in rad/s, (4,) float64, ``inf`` where a channel has none."""
        return np.array([math.inf if c.rate_limit is None else c.rate_limit for c in self.channels])

    @property
    def bandwidths(self) -> np.ndarray:
        """Servo bandwidths in rad/s, (4,) float64, ``nan`` where a channel has no dynamics."""
        return np.array([math.nan if c.bandwidth is None else c.bandwidth for c in self.channels])

    def settings(self) -> dict:
        """The model as JSON-able numbers (for a result's settings): per command the servo's
        given parameters, and the amplitude limits."""
        out: dict = {c.name: {k: getattr(c, k) for k in ("time_constant", "natural_frequency", "damping",
                                                        "rate_limit", "quantization") if getattr(c, k) is not None}
                     for c in self.channels}
        if self.lower is not None:
            out["limits"] = {c.name: [float(lo), float(hi)] for c, lo, hi in zip(self.channels, self.lower, self.upper)}
        return out

    # -- the servo numbers as data (parametric closed loops) ---------------------------

    #: Entries of :meth:`parameters` (3 per command, :data:`SERVO_PARAMETER_NAMES`).
    N_PARAMETERS = N_SERVO_PARAMETERS

    def parameters(self) -> np.ndarray:
        """The servo numbers as a vector, (:attr:`N_PARAMETERS`,) float64: per command in
        :data:`workbench.signals.COMMAND` order ``[bandwidth, damping, rate_limit]``, where
        ``bandwidth`` is the time constant (s) of a first-order servo or the natural
        frequency (rad/s) of a second-order one; 0.0 where the channel has no such number.
        The input of :meth:`derivative_parametric` (the tail of a parametric closed loop's
        ``plant`` input)."""
        return np.array([v for c in self.channels for v in c.parameters()], dtype=float)

    def parameter_names(self) -> tuple[str, ...]:
        """Names of the entries of :meth:`parameters`, e.g. ``col.bandwidth``."""
        return tuple(f"{c.name}.{k}" for c in self.channels for k in SERVO_PARAMETER_NAMES)

    def with_parameters(self, params: Any) -> ActuatorModel:
        """This model with the servo numbers of ``params`` (the layout of :meth:`parameters`);
        structure, quantisation and amplitude limits kept. Entries a channel does not use
        are ignored.

        Raises
        ------
        ConfigError
            Not :attr:`N_PARAMETERS` numbers, or a used number that is not finite and positive.
        """
        p = np.asarray(params, dtype=float).ravel()
        if p.shape != (self.N_PARAMETERS,):
            raise ConfigError(f"params: expected {self.N_PARAMETERS} numbers, found shape {p.shape}")
        out = []
        for k, c in enumerate(self.channels):
            bw, zeta, rate = (float(v) for v in p[3 * k : 3 * k + 3])
            out.append(ServoChannel(
                c.name, rate_limit=None if c.rate_limit is None else rate,
                time_constant=bw if c.order == 1 else None, natural_frequency=bw if c.order == 2 else None,
                damping=zeta if c.order == 2 else None, quantization=c.quantization))
        return ActuatorModel(tuple(out), lower=self.lower, upper=self.upper)

    def derivative_parametric(self, z: _Expr, u: _Expr, params: _Expr) -> _Expr:
        """:meth:`derivative` with the servo numbers an input ``params`` (:attr:`N_PARAMETERS`
        entries, the layout of :meth:`parameters`), as the airframe's numbers are to
        :meth:`workbench.model.helicopter.HeliModel.dynamics_parametric`: one expression
        serves every perturbed servo of the same structure. With ``params =``
        :meth:`parameters` it gives the numbers of :meth:`derivative`."""
        z = _column(z, self.n_state, "z")
        u = _column(u, 4, "u")
        params = _column(params, self.N_PARAMETERS, "params")
        out: list[_Expr] = []
        i = 0
        for k, c in enumerate(self.channels):
            out += c.derivative_parametric([z[i + j] for j in range(c.order)], u[k], params[3 * k : 3 * k + 3])
            i += c.order
        return ca.vertcat(*out) if out else ca.DM.zeros(0, 1)

    # -- the model as CasADi expressions ----------------------------------------------

    def quantize(self, u: _Expr) -> _Expr:
        """The quantised command, 4 x 1: ``q floor(u / q + 1/2)`` where a channel has a step ``q``.

        Parameters
        ----------
        u : casadi.SX, casadi.MX or array_like
            The command, 4 entries in rad.

        Returns
        -------
        casadi.SX, casadi.MX or casadi.DM
            Of the type of ``u`` (DM for numbers); ``u`` itself on the channels without a step.
        """
        u = _column(u, 4, "u")
        out = []
        for k, c in enumerate(self.channels):
            q = c.quantization
            out.append(u[k] if q is None else q * ca.floor(u[k] / q + 0.5))
        return ca.vertcat(*out)

    def derivative(self, z: _Expr, u: _Expr) -> _Expr:
        """dz/dt of the servo states ``z`` for the command ``u`` held, n_state x 1.

        Parameters
        ----------
        z : casadi.SX, casadi.MX or array_like
            The servo states (:attr:`state_names`), :attr:`n_state` entries.
        u : casadi.SX, casadi.MX or array_like
            The command the servos receive (after limits and quantisation), 4 entries in rad.

        Returns
        -------
        casadi expression
            First order ``clip((u - d) / tau, -R, R)``; second order ``[r, 2 zeta wn
            (clip(wn / (2 zeta) (u - d), -R, R) - r)]`` (module docstring). Empty (0 x 1)
            for an ideal model.
        """
        z = _column(z, self.n_state, "z")
        u = _column(u, 4, "u")
        out: list[_Expr] = []
        i = 0
        for k, c in enumerate(self.channels):
            out += c.derivative([z[i + j] for j in range(c.order)], u[k])
            i += c.order
        return ca.vertcat(*out) if out else ca.DM.zeros(0, 1)

    def output(self, z: _Expr, u: _Expr) -> _Expr:
        """What reaches the rotor, 4 x 1: the servo position where a channel has dynamics, else ``u``."""
        z = _column(z, self.n_state, "z")
        u = _column(u, 4, "u")
        out = []
        i = 0
        for k, c in enumerate(self.channels):
            out.append(z[i] if c.order else u[k])
            i += c.order
        return ca.vertcat(*out)

    def initial_state(self, u_trim: Any) -> np.ndarray:
        """The servo states at rest at the command ``u_trim`` (4, rad): positions ``u_trim``, rates 0.

        Returns
        -------
        numpy.ndarray
            (:attr:`n_state`,) float64.
        """
        u = np.asarray(u_trim, dtype=float).ravel()
        if u.shape != (4,) or not np.all(np.isfinite(u)):
            raise ConfigError(f"u_trim: expected 4 finite numbers in rad, found {u!r:.80}")
        out: list[float] = []
        for k, c in enumerate(self.channels):
            out += [float(u[k]), 0.0][: c.order]
        return np.array(out, dtype=float)
