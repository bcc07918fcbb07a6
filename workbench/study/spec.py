"""The study file's schema (pydantic): scenario, metrics, simulation, published values, campaign.

Simulation studies: a YAML file naming designs and one scenario, and running it.

A study file (``designs/jiang2019/study.yaml`` is the paper's, Sec. 4 of Jiang, Lin &
Song 2019) names

* ``airframe``: the airframe YAML (relative to the study file). It is used both to
  synthesise every design (it replaces the design files' own ``airframe``) and as the
  simulated plant;
* ``designs``: the list of design files (relative to the study file);
* ``scenario``: the reference (``figure_eight`` of Eq. 39 with optional ``smooth``,
  ``hover``, ``step``, or ``expressions`` {x, y, z, psi} in t), the ``disturbances``
  (``uncertainty``: ``paper`` (Delta of Eq. 37), ``random`` (seeded), ``none``), the
  ``wind`` (mean, tau_c, sigma, rho, discretisation, seed), ``flapping`` (Eq. 38),
  ``duration``, ``sample_time``, ``substeps`` and ``divergence_bound``; ``memory_limit``
  (GB a run may need per design, null for none) and ``allow_unflyable`` (run a reference
  whose acceleration fails :func:`workbench.simulation.reference_checks.check_flyable`);
  ``sensors`` (per measured group ``position``, ``velocity``, ``attitude``, ``body_rates``:
  ``sigma``, ``bias``, ``latency``, ``every``; and ``computation_delay``, ``seed``: the
  :class:`workbench.simulation.sensors.SensorModel`, ideal by default); ``excitation``
  (``file``: a CSV of ``t, col, lon, lat, ped``, relative to the study file, ``start``: s it
  is shifted by; added to the controller's command, docs/excitation.md);
* ``metrics``: ``window_start`` of the post-transient RMS;
* ``simulation``: ``backend`` (compiled | vm | python) and ``chunk``;
* ``published``: values to compare with, e.g. Table 2's RMS per design name.
"""

from __future__ import annotations

import math
import numbers
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field, StrictBool, StrictInt
from pydantic_core import PydanticCustomError

from ..config import Frozen, PositiveReal, Real, Seed, defaults, found
from ..simulation.disturbances import UNCERTAINTIES, WindModel
from ..simulation.references import figure_eight
from ..simulation.rollout import BACKENDS, DEFAULT_CHUNK
from ..simulation.reference_checks import TILT_LIMIT
from ..simulation.scenario import MAX_SUBSTEPS, Scenario
from ..simulation.sensors import MAX_EVERY, MAX_LATENCY, SensorChannel, SensorModel

#: The library's defaults, the one place the paper's numbers are written.
_FIGURE_EIGHT = defaults(figure_eight)
_WIND = defaults(WindModel)
_SCENARIO = defaults(Scenario)
_CHANNEL = defaults(SensorChannel)
_SENSORS = defaults(SensorModel)

__all__ = [
    "DisturbanceSpec",
    "ExcitationSpec",
    "ExpressionsSpec",
    "FigureEightSpec",
    "HoverSpec",
    "MetricsSpec",
    "MonteCarloSpec",
    "NonNegativeInt",
    "NonNegativeReal",
    "PerturbationSpec",
    "RealismSpec",
    "PositiveInt",
    "PublishedSpec",
    "ReferenceSpec",
    "ScenarioSpec",
    "SensorChannelSpec",
    "SensorsSpec",
    "SimulationSpec",
    "StepSpec",
    "StudySpec",
    "Vector3",
    "WindSpec",
]


NonNegativeInt = Annotated[StrictInt, Field(ge=0)]

PositiveInt = Annotated[StrictInt, Field(ge=1)]

NonNegativeReal = Annotated[Real, Field(ge=0.0)]

Vector3 = tuple[Real, Real, Real]


# ----------------------------------------------------------------------------- schema
class FigureEightSpec(Frozen):
    """Eq. (39): take-off, then the figure-8 from ``switch_time`` (literal switch)."""

    type: Literal["figure_eight"]
    switch_time: Real = _FIGURE_EIGHT["switch_time"]
    period: PositiveReal = _FIGURE_EIGHT["period"]
    x_amp: Real = _FIGURE_EIGHT["x_amp"]
    y_amp: Real = _FIGURE_EIGHT["y_amp"]
    climb: Real = _FIGURE_EIGHT["climb"]
    climb_rate: Real = _FIGURE_EIGHT["climb_rate"]
    smooth: PositiveReal | None = Field(
        default=None, description="blend time of a C^4 smoothed switch, s (null: the paper's jump)"
    )


class HoverSpec(Frozen):
    """Hold a position (m, NED) and heading (rad)."""

    type: Literal["hover"]
    position: Vector3 = (0.0, 0.0, 0.0)
    psi: Real = 0.0


class StepSpec(Frozen):
    """A position step at ``at`` seconds."""

    type: Literal["step"]
    at: Real
    position_before: Vector3 = (0.0, 0.0, 0.0)
    position_after: Vector3
    psi: Real = 0.0


class ExpressionsSpec(Frozen):
    """x_d, y_d, z_d (m, NED) and psi_d (rad) as whitelisted expressions in t."""

    type: Literal["expressions"]
    x: str | Real
    y: str | Real
    z: str | Real
    psi: str | Real = "0"


def _axes(nonnegative: bool):
    """A validator: a number (the same for the 3 axes) or a list of 3 finite numbers -> 3 floats."""
    kind = "non-negative finite number" if nonnegative else "finite number"

    def number(v: Any) -> bool:
        return (isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))
                and (not nonnegative or float(v) >= 0))

    def check(value: Any) -> tuple[float, float, float]:
        items = [value] * 3 if isinstance(value, numbers.Real) and not isinstance(value, bool) else value
        if not isinstance(items, (list, tuple)) or len(items) != 3 or not all(number(v) for v in items):
            raise PydanticCustomError("not_axes", f"expected a {kind} or a list of 3, found {{found}}",
                                      {"found": found(value)})
        return tuple(float(v) + 0.0 for v in items)

    return BeforeValidator(check)


class SensorChannelSpec(Frozen):
    """One measured group of :class:`workbench.simulation.sensors.SensorChannel`."""

    sigma: Annotated[tuple[float, float, float], _axes(True)] = Field(
        default=_CHANNEL["sigma"], description="white-noise standard deviation per axis, the group's unit")
    bias: Annotated[tuple[float, float, float], _axes(False)] = Field(
        default=_CHANNEL["bias"], description="constant bias per axis, the group's unit")
    latency: Annotated[StrictInt, Field(ge=0, le=MAX_LATENCY)] = Field(
        default=_CHANNEL["latency"], description=f"samples between reading and use, 0..{MAX_LATENCY}")
    every: Annotated[StrictInt, Field(ge=1, le=MAX_EVERY)] = Field(
        default=_CHANNEL["every"], description=f"read every this many samples, held between, 1..{MAX_EVERY}")


class SensorsSpec(Frozen):
    """The sensors and timing of the controller (:class:`workbench.simulation.sensors.SensorModel`)."""

    position: SensorChannelSpec = Field(default_factory=SensorChannelSpec)
    velocity: SensorChannelSpec = Field(default_factory=SensorChannelSpec)
    attitude: SensorChannelSpec = Field(default_factory=SensorChannelSpec)
    body_rates: SensorChannelSpec = Field(default_factory=SensorChannelSpec)
    computation_delay: Annotated[StrictInt, Field(ge=0, le=1)] = Field(
        default=_SENSORS["computation_delay"], description="0: the command of sample k is applied at k; 1: at k + 1")
    seed: Seed = Field(default=_SENSORS["seed"], description="seed of the sensor noise, 0 <= seed < 2**63")


ReferenceSpec = Annotated[
    FigureEightSpec | HoverSpec | StepSpec | ExpressionsSpec, Field(discriminator="type")
]


class DisturbanceSpec(Frozen):
    """Delta of Eq. (37)."""

    uncertainty: Literal[UNCERTAINTIES] = _SCENARIO["uncertainty"]
    seed: Seed = Field(default=0, description="seed of the random Delta, 0 <= seed < 2**63")


class WindSpec(Frozen):
    """The wind of Sec. 4 (WindModel) and the seed of its samples."""

    mean: tuple[Real, Real] = _WIND["mean"]
    tau_c: PositiveReal = _WIND["tau_c"]
    sigma: NonNegativeReal = _WIND["sigma"]
    rho: NonNegativeReal = _WIND["rho"]
    discretisation: Literal[WindModel.DISCRETISATIONS] = _WIND["discretisation"]
    seed: Seed = Field(default=0, description="seed of the wind samples, 0 <= seed < 2**63")


class ExcitationSpec(Frozen):
    """Identification inputs added to the controller's command (docs/excitation.md)."""

    file: str = Field(description="CSV of columns t, col, lon, lat, ped (s, rad about trim), relative to this file")
    start: NonNegativeReal = Field(default=0.0, description="s the sequence's times are shifted by")


class ScenarioSpec(Frozen):
    """The simulated scenario (see the module docstring)."""

    duration: PositiveReal = Field(default=_SCENARIO["duration"], description="final time, s")
    sample_time: PositiveReal | None = Field(
        default=None, description="controller sample time, s; must equal every design's"
    )
    substeps: Annotated[StrictInt, Field(ge=1, le=MAX_SUBSTEPS)] = Field(
        default=_SCENARIO["substeps"], description=f"RK4 steps per sample, 1..{MAX_SUBSTEPS} (unrolled in the step)")
    flapping: StrictBool = _SCENARIO["flapping"]
    divergence_bound: PositiveReal = _SCENARIO["divergence_bound"]
    memory_limit: PositiveReal | None = Field(
        default=_SCENARIO["memory_limit"],
        description="GB one design's run may need (samples x states x 8 bytes); null: no limit")
    allow_unflyable: StrictBool = Field(
        default=False, description=f"run a reference demanding a thrust below the controller's guard or a "
        f"tilt above {TILT_LIMIT:g} deg")
    reference: ReferenceSpec = Field(default_factory=lambda: FigureEightSpec(type="figure_eight"))
    disturbances: DisturbanceSpec = Field(default_factory=DisturbanceSpec)
    wind: WindSpec = Field(default_factory=WindSpec)
    sensors: SensorsSpec = Field(default_factory=SensorsSpec)
    excitation: ExcitationSpec | None = None


class MetricsSpec(Frozen):
    window_start: NonNegativeReal | None = Field(
        default=None, description="start of the post-transient window, s (default: 10 s, or 0 for runs of 10 s or less)"
    )


class SimulationSpec(Frozen):
    backend: Literal[BACKENDS] = BACKENDS[0]
    chunk: PositiveInt = DEFAULT_CHUNK


class PublishedSpec(Frozen):
    source: str = ""
    rms_position_error: dict[str, PositiveReal] = Field(default_factory=dict)


class PerturbationSpec(Frozen):
    """Relative half-widths of the airframe perturbations of a campaign.

    Each number f draws the parameter's factor uniformly on (1 - f, 1 + f), independently
    per sample and per entry (every entry of a matrix gets its own factor); 0 keeps it.
    """

    mass: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    inertia: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(default=0.0, description="Jxx, Jyy, Jzz, Jxz")
    Z_w: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    Z_col: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    omega_coefficient: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    control_matrix: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    tau_f: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))


def _pair(v: Any, *, nonnegative: bool) -> tuple[float, float] | None:
    """``[lo, hi]`` of finite numbers with lo <= hi (and lo >= 0 if asked), else None."""
    if not isinstance(v, (list, tuple)) or len(v) != 2 or not all(_is_number(x) for x in v):
        return None
    lo, hi = float(v[0]) + 0.0, float(v[1]) + 0.0
    if lo > hi or (nonnegative and lo < 0):
        return None
    return lo, hi


def _sigma_range(value: Any) -> float | tuple[float, float]:
    """A relative half-width f (0 <= f < 1) or an absolute range [lo, hi] (0 <= lo <= hi)."""
    if _is_number(value) and 0 <= float(value) < 1:
        return float(value) + 0.0
    pair = _pair(value, nonnegative=True)
    if pair is None:
        raise PydanticCustomError(
            "not_sigma_range", "expected a relative half-width 0 <= f < 1 or an absolute range [lo, hi] "
            "with 0 <= lo <= hi, found {found}", {"found": found(value)})
    return pair


def _bias_range(value: Any) -> tuple[tuple[float, float], ...]:
    """[lo, hi] (every axis) or 3 such ranges (per axis), lo <= hi -> 3 pairs."""
    pair = _pair(value, nonnegative=False)
    if pair is not None:
        return (pair,) * 3
    if isinstance(value, (list, tuple)) and len(value) == 3:
        pairs = [_pair(v, nonnegative=False) for v in value]
        if all(p is not None for p in pairs):
            return tuple(pairs)
    raise PydanticCustomError(
        "not_bias_range", "expected an absolute range [lo, hi] with lo <= hi (every axis) or a list of 3 "
        "such ranges (per axis), found {found}", {"found": found(value)})


def _latency_range(value: Any) -> tuple[int, int]:
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
          and 0 <= value[0] <= value[1] <= MAX_LATENCY)
    if not ok:
        raise PydanticCustomError(
            "not_latency_range", f"expected an integer range [lo, hi] of samples with 0 <= lo <= hi <= {MAX_LATENCY}, "
            "found {found}", {"found": found(value)})
    return int(value[0]), int(value[1])


HalfWidth = Annotated[float, Field(ge=0.0, lt=1.0)]


class SensorRealismSpec(Frozen):
    """The draws of one measured group per campaign sample (each key optional: the scenario's value)."""

    sigma: Annotated[Any, BeforeValidator(_sigma_range)] = Field(
        default=None, description="a number f: the scenario's sigma times a factor uniform on (1 - f, 1 + f) per "
        "axis; [lo, hi]: sigma uniform on [lo, hi] per axis")
    bias: Annotated[Any, BeforeValidator(_bias_range)] = Field(
        default=None, description="[lo, hi] or 3 of them: the bias uniform on the range, per axis (replaces the scenario's)")
    latency: Annotated[Any, BeforeValidator(_latency_range)] = Field(
        default=None, description="[lo, hi]: the latency a uniform integer lo..hi samples (replaces the scenario's)")


class SensorsRealismSpec(Frozen):
    """Sensor draws of a campaign: per group of :data:`workbench.simulation.sensors.GROUPS`."""

    position: SensorRealismSpec | None = None
    velocity: SensorRealismSpec | None = None
    attitude: SensorRealismSpec | None = None
    body_rates: SensorRealismSpec | None = None
    noise_seed: Literal["per_sample", "study"] = Field(
        default="per_sample", description="per_sample: each sample's noise from its own drawn seed; study: the "
        "scenario's sensors.seed for every sample")


class ServoRealismSpec(Frozen):
    """Relative half-widths f of one command's servo numbers: factor uniform on (1 - f, 1 + f) per sample."""

    time_constant: HalfWidth = 0.0
    natural_frequency: HalfWidth = 0.0
    damping: HalfWidth = 0.0
    rate_limit: HalfWidth = 0.0


class ActuatorsRealismSpec(Frozen):
    """Servo draws of a campaign, per command (``col``, ``lon``, ``lat``, ``ped``)."""

    col: ServoRealismSpec | None = None
    lon: ServoRealismSpec | None = None
    lat: ServoRealismSpec | None = None
    ped: ServoRealismSpec | None = None


class RealismSpec(Frozen):
    """Sensor and servo perturbations of a campaign (docs/files.md#monte-carlo)."""

    sensors: SensorsRealismSpec | None = None
    actuators: ActuatorsRealismSpec | None = None


class MonteCarloSpec(Frozen):
    """A robustness campaign over the study (``workbench montecarlo``).

    Per sample: Delta of Eq. (37) (``uncertainty``: ``random`` draws it uniform on
    (-0.5, 0.5) as the paper describes), a wind realisation (its own seed), and the airframe
    perturbations of the plant; with ``realism``, the sensors (sigma, bias, latency, the
    noise seed) and the servos (time constant or natural frequency, damping, rate limit).
    The controllers stay as designed for the study's airframe.
    """

    uncertainty: Literal[UNCERTAINTIES] = "random"
    perturbations: PerturbationSpec = Field(default_factory=PerturbationSpec)
    realism: RealismSpec | None = None


class StudySpec(Frozen):
    """A study file."""

    name: str
    description: str | None = None
    airframe: str = Field(description="airframe YAML, relative to this file")
    designs: list[str] = Field(min_length=1, description="design YAML files, relative to this file")
    scenario: ScenarioSpec = Field(default_factory=ScenarioSpec)
    metrics: MetricsSpec = Field(default_factory=MetricsSpec)
    simulation: SimulationSpec = Field(default_factory=SimulationSpec)
    published: PublishedSpec | None = None
    montecarlo: MonteCarloSpec = Field(default_factory=MonteCarloSpec)
