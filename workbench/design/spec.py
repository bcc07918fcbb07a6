"""The design file's schema (pydantic).

A design file (``designs/**.yaml``) names an airframe, a sample time, and for each error
subsystem (position, Eq. 29; yaw, Eq. 30) either

* a ``nominal`` gain synthesis (``pole_placement``, ``lqr``, ``hinf`` or an explicit
  ``gain``) with an optional ``ism`` (manifold ``projection`` | ``output`` | a matrix, and a
  sliding law ``second_order`` (Eq. 23) or ``boundary_layer`` (Sec. 4.1.5)), or
* ``backstepping`` gains, with the disturbance ``observer`` of Sec. 4.1.6 (BSDO).

An optional ``estimator`` section puts a state estimator between the sensors and the law
(:class:`EstimatorSpec`, docs/estimator.md). An optional ``verification`` section overrides the margin thresholds of ``verify``
(:class:`VerificationSpec`; the defaults live in
``workbench.verification.margins.MarginThresholds``).

Per-axis numbers (poles, weights, gains of length r, the chain length) are applied to
every axis of the chain (the position system is three identical axes, Eq. 29).
"""

from __future__ import annotations

from os import PathLike
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BeforeValidator, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ..config import Frozen, PositiveReal, Real, c_identifier_problem, found, read_yaml_file, validate

__all__ = [
    "BacksteppingSpec",
    "AhrsSpec",
    "BoundaryLayerSpec",
    "ChannelSpec",
    "DesignSpec",
    "EstimatorSpec",
    "GnssSpec",
    "GainSpec",
    "HinfSpec",
    "IsmSpec",
    "LqrSpec",
    "MANIFOLDS",
    "MatrixManifold",
    "NOMINAL_METHODS",
    "NominalSpec",
    "ObserverSpec",
    "PolePlacementSpec",
    "SLIDING_LAWS",
    "SecondOrderSpec",
    "SlidingLawSpec",
    "Vector",
    "VerificationSpec",
    "load_spec",
]


NOMINAL_METHODS = ("pole_placement", "lqr", "hinf", "gain")

MANIFOLDS = ("projection", "output", "matrix")

SLIDING_LAWS = ("second_order", "boundary_layer")

Vector = list[Real]


# ----------------------------------------------------------------------------- schema
class PolePlacementSpec(Frozen):
    """Pole placement (Sec. 4.1.1): closed-loop poles per axis (length r) or all n."""

    method: Literal["pole_placement"]
    poles: Vector = Field(description="desired closed-loop poles, 1/s")


class LqrSpec(Frozen):
    """LQR: min int e' Q e + u' R u; Q diagonal per chain level (length r) or n x n."""

    method: Literal["lqr"]
    Q: Vector | list[Vector] = Field(description="state weight: r diagonal entries per axis, or n x n")
    R: Real | list[Vector] = Field(default=1.0, description="input weight: scalar or m x m")
    solver: Literal["riccati", "lmi"] = "riccati"


class HinfSpec(Frozen):
    """H-infinity state feedback by LMI (Sec. 4.1.4; docs/paper-notes.md#fact-hinf-gain): z = [Q e; sqrt(R) u]."""

    method: Literal["hinf"]
    Q: Vector = Field(description="output weight on e, r diagonal entries per axis (state weight Q^2)")
    R: PositiveReal = Field(default=1.0, description="input weight (z contains sqrt(R) u)")
    gamma: PositiveReal | Literal["min"] = Field(description="fixed gamma, or 'min' for minimum gamma")
    disturbance: Literal["unmatched", "all"] = Field(
        default="unmatched", description="which columns of B_d the disturbance w enters"
    )


class GainSpec(Frozen):
    """An explicit gain u = K e: one row of r entries per axis, or the full m x n matrix."""

    method: Literal["gain"]
    K: Vector | list[Vector]


NominalSpec = Annotated[PolePlacementSpec | LqrSpec | HinfSpec | GainSpec, Field(discriminator="method")]


class SecondOrderSpec(Frozen):
    """Eq. (23): alpha, beta > 0 (one value, or one per sliding variable)."""

    type: Literal["second_order"]
    alpha: PositiveReal | list[PositiveReal]
    beta: PositiveReal | list[PositiveReal]


class BoundaryLayerSpec(Frozen):
    """Sec. 4.1.5: rho > 0, epsilon > 0."""

    type: Literal["boundary_layer"]
    rho: PositiveReal
    epsilon: PositiveReal


SlidingLawSpec = Annotated[SecondOrderSpec | BoundaryLayerSpec, Field(discriminator="type")]


class MatrixManifold(Frozen):
    matrix: list[Vector] = Field(description="explicit G, m x n")


def _manifold(value: Any) -> Any:
    if value in ("projection", "output") or (isinstance(value, dict) and set(value) == {"matrix"}):
        return value
    raise PydanticCustomError(
        "not_manifold",
        "expected one of 'projection' (G = B^T), 'output' (G = C (A+BK)^-1, Eq. 27) or "
        "a mapping with key matrix, found {found}",
        {"found": found(value)},
    )


class IsmSpec(Frozen):
    """Integral sliding mode on top of the nominal gain (Eqs. 20-23, 27)."""

    manifold: Annotated[Literal["projection", "output"] | MatrixManifold, BeforeValidator(_manifold)] = Field(
        description="projection (G = B^T), output (G = C (A+BK)^-1, Eq. 27), or {matrix: G}"
    )
    law: SlidingLawSpec
    disturbance_rate_bound: Real = Field(
        default=0.0, ge=0.0, description="C_d of Assumption 3 (bound on ||d'||) for Theorem 1"
    )


class BacksteppingSpec(Frozen):
    """Backstepping gains k_1..k_r (Sec. 4.1.6)."""

    gains: list[PositiveReal]


class ChannelSpec(Frozen):
    """One error subsystem: a nominal gain (optionally with ISM), or backstepping."""

    nominal: NominalSpec | None = None
    ism: IsmSpec | None = None
    backstepping: BacksteppingSpec | None = None

    @model_validator(mode="after")
    def _one_kind(self):
        if self.backstepping is not None and (self.nominal is not None or self.ism is not None):
            raise ValueError("expected either backstepping or nominal (with optional ism), found both")
        if self.backstepping is None and self.nominal is None:
            raise ValueError("expected a 'nominal' gain or 'backstepping', found neither")
        return self


class ObserverSpec(Frozen):
    """Disturbance observers of BSDO: Delta_hat = k_f / (s + k_f) (...) (Sec. 4.1.6)."""

    k_f: PositiveReal


def _disk_alpha(value: float) -> float:
    if not value < 2.0:
        raise PydanticCustomError("not_disk_margin", "expected a disk margin alpha < 2 (no balanced disk is that "
                                  "large), found {found}", {"found": repr(value)})
    return value


DiskAlpha = Annotated[PositiveReal, AfterValidator(_disk_alpha)]


class VerificationSpec(Frozen):
    """Margin thresholds of ``verify`` at the plant input. A key left out keeps the default of
    ``workbench.verification.margins.MarginThresholds`` (6 dB, 45 deg, disk 2/3, 2 samples);
    null is not a value. The keys are those of ``MarginThresholds`` (a test checks it)."""

    gain_margin_db: PositiveReal = Field(default=None, description="gain margin per loop break, dB")
    phase_margin_deg: PositiveReal = Field(default=None, description="phase margin per loop break, deg")
    disk_margin_loop: DiskAlpha = Field(default=None, description="disk margin alpha per loop break (< 2)")
    disk_margin_all: DiskAlpha = Field(default=None, description="simultaneous disk margin alpha (< 2)")
    delay_margin_samples: PositiveReal = Field(default=None, description="delay margin common to all inputs, samples")

    def overrides(self) -> dict[str, float]:
        """The keys the file sets, with their values."""
        return {k: float(getattr(self, k)) for k in sorted(self.model_fields_set)}


class GnssSpec(Frozen):
    """The GNSS receiver as the estimator knows it: its schedule and its noise."""

    every: int = Field(ge=1, description="samples between fixes (100 at 1 kHz = 10 Hz)")
    latency: int = Field(ge=0, description="age of a fix when the controller sees it, samples (< every)")
    position_sigma: PositiveReal = Field(description="position noise per axis, m")
    velocity_sigma: PositiveReal = Field(description="velocity noise per axis, m/s")

    @field_validator("latency")
    @classmethod
    def _one_fix_in_flight(cls, v: int, info) -> int:
        every = info.data.get("every")
        if every is not None and not v < every:
            raise PydanticCustomError("latency_not_below_every", "expected fewer samples than every = {every} (one "
                                      "fix in flight at a time)", {"every": every})
        return v


class AhrsSpec(Frozen):
    """The attitude and gyro readings (every sample) as the estimator knows them."""

    attitude_sigma: PositiveReal = Field(description="attitude noise per axis, rad")
    rate_sigma: PositiveReal = Field(description="body-rate noise per axis, rad/s")


class EstimatorSpec(Frozen):
    """The controller's state estimator (``workbench.design.estimator.NavigationFilter``):
    the sensors it fuses and the process noise of its two Kalman filters."""

    gnss: GnssSpec
    ahrs: AhrsSpec
    acceleration_noise: PositiveReal = Field(description="white acceleration noise density, m/s^2/sqrt(Hz)")
    disturbance_drift: PositiveReal = Field(description="random-walk density of the unmodelled acceleration, m/s^3/sqrt(Hz)")
    angular_acceleration_noise: PositiveReal = Field(description="white angular-acceleration noise density, rad/s^2/sqrt(Hz)")
    computation_delay: Literal[0, 1] = Field(default=1, description="samples between computing and applying a command")


class DesignSpec(Frozen):
    """A controller design file."""

    name: str = Field(description="identifier [A-Za-z_][A-Za-z0-9_]* (used as C prefix)")
    description: str | None = None
    airframe: str = Field(description="airframe YAML, relative to this file")
    sample_time: PositiveReal = Field(description="controller sample time Ts, s")
    position: ChannelSpec
    yaw: ChannelSpec
    observer: ObserverSpec | None = None
    estimator: EstimatorSpec | None = None
    verification: VerificationSpec | None = None

    @field_validator("name")
    @classmethod
    def _identifier(cls, v: str) -> str:
        if c_identifier_problem(v) is not None:  # the C prefix rule of the code generator
            raise ValueError(f"expected a C identifier [A-Za-z][A-Za-z0-9_]* that is not a keyword (the design's "
                             f"name prefixes its C symbols), found {v!r}")
        return v

    @model_validator(mode="after")
    def _observer_when_backstepping(self):
        uses = self.position.backstepping is not None or self.yaw.backstepping is not None
        if uses and self.observer is None:
            raise ValueError("backstepping needs an 'observer' section with k_f (Sec. 4.1.6)")
        return self


def load_spec(path: str | PathLike[str]) -> DesignSpec:
    """Read and validate a design file (no synthesis)."""
    return validate(DesignSpec, read_yaml_file(path, "design"), str(path))
