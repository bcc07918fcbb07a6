"""The sensors and the timing of a simulated controller: noise, bias, latency, hold, delay.

The controller of a design measures the rigid-body state (``workbench.signals.MEASUREMENT``,
Assumption 2 of the paper: P, V, Theta, omega). The paper's study measures it exactly; a
:class:`SensorModel` states how far a simulated scenario departs from that, per measured
group (:data:`GROUPS`: position in m, velocity in m/s, attitude in rad, body rates in
rad/s), and by how many samples the command is late. :class:`SensorModel` ``()`` is ideal.

One controller sample ``k`` (``k = 0 .. N - 1``, time ``k Ts``), as the closed loop implements
it, entry by entry ``i`` of the measurement (12 entries)::

    reading_k[i]  = x_k[i] + bias[i] + noise_k[i]     if updates_k[i] == 1
                  = reading_{k-1}[i]                  otherwise (zero-order hold)
    seen_k[i]     = reading_{k - latency[i]}[i]       (reading_j = reading_0 for j < 0)
    command_k     = the controller's step on seen_k (and the reference at k)
    applied_k     = command_{k - computation_delay}   (command_{-1} = the hover trim command)

``x_k[:12]`` is the plant's rigid-body state at sample ``k``, ``noise_k`` row ``k`` of
:meth:`SensorModel.noise` and ``updates_k`` row ``k`` of :meth:`SensorModel.updates`
(sample 0 is always a reading, so ``reading_0`` exists). The order within a sample is:
read (or hold), bias and noise, latency, control, then delay of the command.

Noise stream: :meth:`SensorModel.noise` draws from
``numpy.random.default_rng(numpy.random.SeedSequence([seed, SENSOR_STREAM]))``; the wind
(:meth:`workbench.simulation.disturbances.WindModel.samples`) draws from
``numpy.random.default_rng(seed)``, i.e. ``SeedSequence(seed)``. A ``SeedSequence`` is
keyed by the 32-bit words of its entropy: a seed below 2**63 is at most two words whose
second is below 2**31, while ``[seed, SENSOR_STREAM]`` ends with the word
:data:`SENSOR_STREAM` >= 2**31 (after one or two words of ``seed``). No valid wind seed and
no campaign draw ``default_rng([S, i])`` with a sample id ``i < SENSOR_STREAM`` has the
same key, so the sensor noise is a stream of its own, even for equal seeds.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..config import check_int, check_seed
from ..errors import ConfigError
from ..signals import MEASUREMENT, OMEGA, P, THETA, V

__all__ = [
    "GROUPS",
    "MAX_EVERY",
    "MAX_LATENCY",
    "SENSOR_STREAM",
    "SensorChannel",
    "SensorModel",
]

#: The measured groups, in the order of ``workbench.signals.MEASUREMENT``.
GROUPS = ("position", "velocity", "attitude", "body_rates")

#: The slice of the measurement each group is (:data:`GROUPS` order).
_SLICES = {"position": P, "velocity": V, "attitude": THETA, "body_rates": OMEGA}

#: The unit of each group, for messages and settings.
_UNITS = {g: MEASUREMENT.units[s.start] for g, s in _SLICES.items()}

#: Largest latency, controller samples (1 s at the paper's 1 ms).
MAX_LATENCY = 1000

#: Largest read period ``every``, controller samples (10 s at 1 ms).
MAX_EVERY = 10_000

#: The fixed spawn key of the sensor noise stream: ``SeedSequence([seed, SENSOR_STREAM])``.
#: It is >= 2**31 (see the module docstring for why that keeps it apart from the wind's
#: ``SeedSequence(seed)``) and < 2**32 (one 32-bit word). 0xF00D5E45: "SE(n)S(or)".
SENSOR_STREAM = 0xF00D5E45


def _triple(value: Any, what: str, *, nonnegative: bool) -> tuple[float, float, float]:
    """A number (the same for the 3 axes) or 3 finite numbers, as a tuple of 3 floats."""
    kind = "non-negative " if nonnegative else ""
    scalar = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if scalar:
        items = [value] * 3
    elif isinstance(value, (list, tuple, np.ndarray)) and len(value) == 3:
        items = list(value)
    else:
        raise ConfigError(f"{what}: expected a {kind}finite number or a list of 3, found "
                          f"{type(value).__name__} {value!r:.40}")
    out = []
    for i, v in enumerate(items):
        at = what if scalar else f"{what}[{i}]"
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
            raise ConfigError(f"{at}: expected a {kind}finite number, found {type(v).__name__} {v!r:.40}")
        f = float(v)
        if not math.isfinite(f) or (nonnegative and f < 0):
            raise ConfigError(f"{at}: expected a {kind}finite number, found {f!r}")
        out.append(f + 0.0)  # -0.0 -> 0.0: equal models state equal settings
    return tuple(out)


@dataclass(frozen=True)
class SensorChannel:
    """One measured group (3 axes): white noise, a constant bias, a latency, a read period.

    Parameters
    ----------
    sigma : float or 3 floats
        Standard deviation of the white noise per axis, in the group's unit (>= 0, finite);
        a number means the same for the 3 axes. Default 0 (no noise).
    bias : float or 3 floats
        Constant bias per axis, in the group's unit (finite). Default 0.
    latency : int
        Whole controller samples between the reading and the controller seeing it,
        0..:data:`MAX_LATENCY`. Default 0.
    every : int
        The group is read every ``every`` controller samples and held in between
        (zero-order hold), 1..:data:`MAX_EVERY`; 1 (default) reads every sample.
    """

    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    latency: int = 0
    every: int = 1

    def __post_init__(self):
        object.__setattr__(self, "sigma", _triple(self.sigma, "sigma", nonnegative=True))
        object.__setattr__(self, "bias", _triple(self.bias, "bias", nonnegative=False))
        object.__setattr__(self, "latency", check_int(self.latency, "latency", 0, MAX_LATENCY))
        object.__setattr__(self, "every", check_int(self.every, "every", 1, MAX_EVERY))

    @property
    def is_ideal(self) -> bool:
        """No noise, no bias, no latency, read every sample."""
        return (not any(self.sigma) and not any(self.bias) and self.latency == 0 and self.every == 1)

    def settings(self) -> dict:
        """The channel as plain data (lists, not tuples: JSON-able)."""
        return {"sigma": list(self.sigma), "bias": list(self.bias), "latency": self.latency, "every": self.every}

    @classmethod
    def from_mapping(cls, data: Any, *, where: str) -> SensorChannel:
        """A channel from ``{sigma, bias, latency, every}`` (each optional); errors name ``where.key``."""
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping with keys sigma, bias, latency, every, "
                              f"found {type(data).__name__} {data!r:.40}")
        names = [f.name for f in fields(cls)]
        for key in data:
            if key not in names:
                raise ConfigError(f"{where}.{key}: unknown key {key!r}; expected one of the allowed keys: "
                                  f"{', '.join(names)}")
        try:
            return cls(**data)
        except ConfigError as exc:
            raise ConfigError(f"{where}.{exc}") from None


@dataclass(frozen=True)
class SensorModel:
    """The sensors and timing of a simulated controller (module docstring: one sample).

    Parameters
    ----------
    position, velocity, attitude, body_rates : SensorChannel
        The measured groups of :data:`GROUPS` (m, m/s, rad, rad/s). Default ideal.
    computation_delay : {0, 1}
        The command computed at sample ``k`` is applied at ``k`` (0, default) or ``k + 1``
        (1; before sample 0 the hover trim command is applied).
    seed : int
        Seed of the noise, 0 <= seed < 2**63 (:data:`SENSOR_STREAM` keeps its stream apart
        from the wind's of the same seed).
    """

    position: SensorChannel = SensorChannel()
    velocity: SensorChannel = SensorChannel()
    attitude: SensorChannel = SensorChannel()
    body_rates: SensorChannel = SensorChannel()
    computation_delay: int = 0
    seed: int = 0

    def __post_init__(self):
        for group in GROUPS:
            channel = getattr(self, group)
            if not isinstance(channel, SensorChannel):
                raise ConfigError(f"{group}: expected a SensorChannel, found {type(channel).__name__}")
        object.__setattr__(self, "computation_delay", check_int(self.computation_delay, "computation_delay", 0, 1))
        object.__setattr__(self, "seed", check_seed(self.seed, "seed"))

    # ------------------------------------------------------------------ properties
    @property
    def channels(self) -> tuple[SensorChannel, ...]:
        """The four channels in :data:`GROUPS` order."""
        return tuple(getattr(self, g) for g in GROUPS)

    @property
    def is_ideal(self) -> bool:
        """No noise, no bias, no latency, every group read every sample, no computation delay."""
        return all(c.is_ideal for c in self.channels) and self.computation_delay == 0

    @property
    def max_latency(self) -> int:
        """The largest latency of the four groups, samples."""
        return max(c.latency for c in self.channels)

    # ------------------------------------------------------------------ per entry
    def _vector(self, attr: str, dtype) -> np.ndarray:
        out = np.zeros(len(MEASUREMENT), dtype=dtype)
        for group, channel in zip(GROUPS, self.channels):
            out[_SLICES[group]] = getattr(channel, attr)
        return out

    def sigma_vector(self) -> np.ndarray:
        """Noise standard deviation per measurement entry, shape (12,)."""
        return self._vector("sigma", float)

    def bias_vector(self) -> np.ndarray:
        """Bias per measurement entry, shape (12,)."""
        return self._vector("bias", float)

    def latency_vector(self) -> np.ndarray:
        """Latency per measurement entry, samples, shape (12,), int."""
        return self._vector("latency", np.int64)

    def every_vector(self) -> np.ndarray:
        """Read period per measurement entry, samples, shape (12,), int."""
        return self._vector("every", np.int64)

    # ------------------------------------------------------------------ samples
    def noise(self, n_steps: int) -> np.ndarray:
        """The noise ``noise_k`` of samples ``k = 0 .. n_steps - 1``, shape (n_steps, 12).

        Entry ``[k, i]`` is ``sigma_i z[k, i]`` with ``z`` one ``standard_normal((n_steps,
        12))`` block of ``default_rng(SeedSequence([seed, SENSOR_STREAM]))``: the draws are
        independent N(0, sigma_i^2), the first ``n`` rows do not depend on ``n_steps``, and
        an entry's draws do not depend on the other entries' sigmas. An entry of sigma 0 is
        exactly 0.0 (never -0.0). The noise is drawn for every sample; on a held sample the
        closed loop ignores it.
        """
        n = check_int(n_steps, "n_steps", 1)
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, SENSOR_STREAM]))
        z = rng.standard_normal((n, len(MEASUREMENT)))
        sigma = self.sigma_vector()
        return np.where(sigma > 0.0, z * sigma, 0.0)

    def updates(self, n_steps: int) -> np.ndarray:
        """1.0 where entry ``i`` is read at sample ``k`` (``k % every_i == 0``), else 0.0 (held);
        shape (n_steps, 12). Row 0 is all ones."""
        n = check_int(n_steps, "n_steps", 1)
        k = np.arange(n)[:, None]
        return (k % self.every_vector()[None, :] == 0).astype(float)

    # ------------------------------------------------------------------ data
    def settings(self) -> dict:
        """Every field as plain, JSON-able data (stated with every result), with the units
        and the noise stream."""
        out: dict[str, Any] = {g: c.settings() | {"unit": _UNITS[g]} for g, c in zip(GROUPS, self.channels)}
        out |= {
            "computation_delay": self.computation_delay,
            "seed": self.seed,
            "noise_stream": f"SeedSequence([seed, {SENSOR_STREAM:#x}])",
            "ideal": self.is_ideal,
        }
        return out

    @classmethod
    def from_mapping(cls, data: Any, *, where: str = "sensors") -> SensorModel:
        """A model from a mapping like the study file's ``scenario.sensors`` (every key optional).

        Raises
        ------
        ConfigError
            Naming ``where`` and the key, e.g. ``sensors.position.sigma[1]: ...``.
        """
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping, found {type(data).__name__} {data!r:.40}")
        names = [f.name for f in fields(cls)]
        for key in data:
            if key not in names:
                raise ConfigError(f"{where}.{key}: unknown key {key!r}; expected one of the allowed keys: "
                                  f"{', '.join(names)}")
        kwargs = {k: SensorChannel.from_mapping(v, where=f"{where}.{k}") if k in GROUPS else v
                  for k, v in data.items()}
        try:
            return cls(**kwargs)
        except ConfigError as exc:
            raise ConfigError(f"{where}.{exc}") from None
