"""Drawing the samples of a campaign: Delta, the wind seed and the perturbed airframe.

Monte Carlo robustness campaigns over a study, on local cores or a Dask cluster.

A campaign runs every design of a study on the same ``N`` samples. Sample ``i`` of a
campaign with seed ``S`` is drawn from ``numpy.random.default_rng([S, i])`` (a
``SeedSequence`` keyed by the pair), so it does not depend on the order of execution, on
the number of workers or on the scheduler:

* Delta of Eq. (37), uniform on (-0.5, 0.5) as the paper describes (``montecarlo.
  uncertainty: random``; or the paper's matrix, or ``none``: Delta = 0; the wind always
  acts through B_wind, as in a study scenario);
* the seed of the sample's wind realisation (the study's wind model);
* the plant's airframe perturbations of ``montecarlo.perturbations`` (a factor uniform on
  (1 - f, 1 + f) per entry); B_wind scales with the perturbed mass.

Realism (``montecarlo.realism``, :func:`draw_realism`): the sensors and the servos of the
sample. These draws come from streams of their own, ``default_rng([S, i, REALISM_STREAM,
k])`` with one key ``k`` per drawn quantity (:data:`REALISM_KEYS`), so that

* every draw above is the one of a study without realism (the stream ``[S, i]`` is not
  touched; ``[S, i, REALISM_STREAM, k]`` is a longer key, and no sample id reaches
  :data:`REALISM_STREAM` >= 2**31, so no ``[S', i']`` has the same words);
* changing the range of one quantity changes that quantity's draws only.

Per measured group: ``sigma`` (a number f: the scenario's sigma times a factor uniform on
(1 - f, 1 + f) per axis; ``[lo, hi]``: uniform per axis), ``bias`` (uniform per axis),
``latency`` (a uniform integer, one per group); per sample a noise seed (``noise_seed:
per_sample``, the default). Per command the servo's time constant or natural frequency,
damping and rate limit (a factor uniform on (1 - f, 1 + f)). The sample's
:class:`~workbench.simulation.sensors.SensorModel` is the scenario's with the drawn values;
its servos are in its airframe (``actuators``), so :meth:`Sample.plant` carries them to a
parametric closed loop. What was drawn is recorded in :attr:`Sample.realism` (the
``realism`` column of ``samples.csv``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ..model.airframe import Airframe, airframe_from_dict
from ..simulation.closed_loop import plant_parameters
from ..simulation.disturbances import LumpedDisturbance, delta_matrix
from ..simulation.sensors import GROUPS, SENSOR_STREAM, SensorChannel, SensorModel
from ..study.loading import Study

__all__ = [
    "REALISM_KEYS",
    "REALISM_STREAM",
    "Sample",
    "draw_realism",
    "draw_sample",
    "sample_sensors",
]

#: The fixed word of the realism streams ``default_rng([S, i, REALISM_STREAM, k])``: >= 2**31,
#: < 2**32, not :data:`~workbench.simulation.sensors.SENSOR_STREAM`. 0xCEA11500: "(r)EAL(i)S(m)".
REALISM_STREAM = 0xCEA11500
assert REALISM_STREAM != SENSOR_STREAM

_SERVO_NUMBERS = ("time_constant", "natural_frequency", "damping", "rate_limit")
#: The key ``k`` of each drawn quantity's stream: the noise seed, per group sigma, bias,
#: latency, per command the servo numbers (time constant and natural frequency share one:
#: a servo has one of them).
REALISM_KEYS: dict[str, int] = {"noise_seed": 0}
for _g, _group in enumerate(GROUPS):
    for _j, _what in enumerate(("sigma", "bias", "latency")):
        REALISM_KEYS[f"sensors.{_group}.{_what}"] = 1 + 3 * _g + _j
for _c, _cmd in enumerate(("col", "lon", "lat", "ped")):
    for _what in _SERVO_NUMBERS:
        _j = {"time_constant": 0, "natural_frequency": 0, "damping": 1, "rate_limit": 2}[_what]
        REALISM_KEYS[f"actuators.{_cmd}.{_what}"] = 16 + 4 * _c + _j


def _stream(seed: int, sample_id: int, key: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(sample_id), REALISM_STREAM, REALISM_KEYS[key]])


# ============================================================================== samples
@dataclass(frozen=True)
class Sample:
    """One drawn sample: Delta, the wind seed, and the perturbed plant airframe."""

    id: int
    delta: np.ndarray
    wind_seed: int
    airframe: Airframe
    factors: dict
    #: The sample's sensors, None where the campaign draws none (the scenario's).
    sensors: SensorModel | None = None
    #: What the realism draws gave (JSON-able; empty without ``montecarlo.realism``).
    realism: dict = field(default_factory=dict)

    def plant(self) -> np.ndarray:
        """The ``plant`` input of a parametric closed loop for this sample (its servo
        numbers are those of its airframe's actuators)."""
        lump = LumpedDisturbance.with_delta(self.airframe, self.delta)
        return plant_parameters(self.airframe, lump)


def _factor(rng: np.random.Generator, f: float, shape=()) -> np.ndarray:
    return 1.0 + rng.uniform(-f, f, size=shape) if f > 0 else np.ones(shape)


def draw_sample(study: Study, seed: int, sample_id: int) -> Sample:
    """Sample ``sample_id`` of the campaign with ``seed`` (module docstring).

    Raises
    ------
    ConfigError
        The perturbed airframe is not valid (e.g. its cyclic/pedal block became singular).
    """
    spec = study.spec.montecarlo
    rng = np.random.default_rng([int(seed), int(sample_id)])
    delta = np.array(delta_matrix(spec.uncertainty, rng))
    wind_seed = int(rng.integers(0, 2**31 - 1))
    pert = spec.perturbations
    base = study.airframe.to_dict()
    f = {
        "mass": float(_factor(rng, pert.mass)),
        "inertia": _factor(rng, pert.inertia, (4,)),
        "Z_w": float(_factor(rng, pert.Z_w)),
        "Z_col": float(_factor(rng, pert.Z_col)),
        "omega_coefficient": _factor(rng, pert.omega_coefficient, (3, 3)),
        "control_matrix": _factor(rng, pert.control_matrix, (3, 4)),
        "tau_f": float(_factor(rng, pert.tau_f)),
    }
    d = json.loads(json.dumps(base))
    d["mass"] *= f["mass"]
    for k, key in enumerate(("Jxx", "Jyy", "Jzz", "Jxz")):
        d["inertia"][key] *= f["inertia"][k]
    d["thrust"]["Z_w"] *= f["Z_w"]
    d["thrust"]["Z_col"] *= f["Z_col"]
    d["rotor"]["omega_coefficient"] = (np.array(d["rotor"]["omega_coefficient"]) * f["omega_coefficient"]).tolist()
    d["rotor"]["control_matrix"] = (np.array(d["rotor"]["control_matrix"]) * f["control_matrix"]).tolist()
    d["flapping"]["tau_f"] *= f["tau_f"]
    sensors, realism = draw_realism(study, seed, sample_id)
    servos = realism.get("actuators", {})
    for cmd, drawn in servos.items():
        d["actuators"][cmd].update(drawn)
    af = airframe_from_dict(d, source=f"{study.source}: montecarlo sample {sample_id}")
    return Sample(id=int(sample_id), delta=delta, wind_seed=wind_seed, airframe=af, factors=f,
                  sensors=sensors, realism=realism)


def draw_realism(study: Study, seed: int, sample_id: int) -> tuple[SensorModel | None, dict]:
    """The sensors of sample ``sample_id`` and what was drawn (module docstring).

    Returns
    -------
    sensors : SensorModel or None
        The scenario's sensors with the drawn sigma, bias, latency and noise seed; None
        when ``montecarlo.realism.sensors`` is absent.
    realism : dict
        ``{"sensors": {group: {sigma: [3], bias: [3], latency: n}, "seed": s}, "actuators":
        {cmd: {number: value}}}``, only what was drawn (servo numbers: the perturbed values;
        no section where nothing was drawn).
    """
    spec = study.spec.montecarlo.realism
    if spec is None:
        return None, {}
    realism: dict = {}
    sensors = None
    if spec.sensors is not None:
        base = study.scenario.sensors
        channels, drawn = {}, {}
        for group in GROUPS:
            ch, r = getattr(base, group), getattr(spec.sensors, group)
            values = {}
            if r is not None:
                if r.sigma is not None:
                    rng = _stream(seed, sample_id, f"sensors.{group}.sigma")
                    if isinstance(r.sigma, tuple):
                        values["sigma"] = rng.uniform(r.sigma[0], r.sigma[1], size=3).tolist()
                    else:
                        values["sigma"] = (np.asarray(ch.sigma) * _factor(rng, r.sigma, (3,))).tolist()
                if r.bias is not None:
                    rng = _stream(seed, sample_id, f"sensors.{group}.bias")
                    lo, hi = np.array(r.bias).T
                    values["bias"] = rng.uniform(lo, hi).tolist()
                if r.latency is not None:
                    rng = _stream(seed, sample_id, f"sensors.{group}.latency")
                    values["latency"] = int(rng.integers(r.latency[0], r.latency[1], endpoint=True))
            channels[group] = SensorChannel(**(ch.settings() | values))
            if values:
                drawn[group] = values
        noise_seed = base.seed
        if spec.sensors.noise_seed == "per_sample":
            noise_seed = int(_stream(seed, sample_id, "noise_seed").integers(0, 2**63 - 1))
            drawn["seed"] = noise_seed
        sensors = SensorModel(**channels, computation_delay=base.computation_delay, seed=noise_seed)
        if drawn:
            realism["sensors"] = drawn
    if spec.actuators is not None:
        servos = {}
        for channel in study.airframe.actuator_model().channels:
            r = getattr(spec.actuators, channel.name)
            if r is None:
                continue
            values = {}
            for name in _SERVO_NUMBERS:
                f = getattr(r, name)
                if f > 0:  # the study refuses a half-width for a number the servo lacks
                    rng = _stream(seed, sample_id, f"actuators.{channel.name}.{name}")
                    values[name] = float(getattr(channel, name) * _factor(rng, f))
            if values:
                servos[channel.name] = values
        if servos:
            realism["actuators"] = servos
    return sensors, realism


def sample_sensors(study: Study, seed: int, sample_id: int) -> SensorModel | None:
    """The sensors sample ``sample_id`` flies (None: the scenario's), without the rest of its draws."""
    return draw_realism(study, seed, sample_id)[0]
