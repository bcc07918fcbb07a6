"""Simulation studies: a YAML file naming designs and one scenario, and running it.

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
  ``duration``, ``sample_time``, ``substeps`` and ``divergence_bound``;
* ``metrics``: ``window_start`` of the post-transient RMS;
* ``simulation``: ``backend`` (compiled | vm | python) and ``chunk``;
* ``published``: values to compare with, e.g. Table 2's RMS per design name.

Sample time: ``scenario.sample_time`` is checked against every design's ``sample_time``
when the study is loaded; they must be equal (the design's discrete-time law is built for
its own Ts, and the scenario never resamples a design). Leave ``sample_time`` out (null)
to run every design at its own Ts. ``duration`` must be a whole number of sample times.

:func:`load_study` validates everything that can be checked without synthesis (every
failure is a :class:`~workbench.errors.ConfigError` naming the study file and the key);
:func:`run_study` builds, verifies and simulates each design and never stops at a failing
design: a design that does not build or a run that diverges is reported in its entry.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, StrictBool, StrictInt

from .airframe import Airframe, load_airframe
from .config import Frozen, PositiveReal, Real, read_yaml_file, validate
from .designs import Design, load_design, load_spec
from .disturbances import WindModel
from .errors import ConfigError, SimulationError
from .metrics import Metrics, compute_metrics
from .simulate import BACKENDS, DEFAULT_CHUNK, ClosedLoop, Scenario, SimResult, whole_samples
from .verify import Verification, verify

__all__ = [
    "Study",
    "StudyEntry",
    "StudyResult",
    "StudySpec",
    "load_study",
    "run_study",
    "study_from_spec",
]

NonNegativeInt = Annotated[StrictInt, Field(ge=0)]
PositiveInt = Annotated[StrictInt, Field(ge=1)]
NonNegativeReal = Annotated[Real, Field(ge=0.0)]
Vector3 = tuple[Real, Real, Real]


# ----------------------------------------------------------------------------- schema
class FigureEightSpec(Frozen):
    """Eq. (39): take-off, then the figure-8 from ``switch_time`` (literal switch)."""

    type: Literal["figure_eight"]
    switch_time: Real = 7.0
    period: PositiveReal = 23.0
    x_amp: Real = 20.0
    y_amp: Real = 10.0
    climb: Real = -7.0
    climb_rate: Real = 0.3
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


ReferenceSpec = Annotated[
    FigureEightSpec | HoverSpec | StepSpec | ExpressionsSpec, Field(discriminator="type")
]


class DisturbanceSpec(Frozen):
    """Delta of Eq. (37)."""

    uncertainty: Literal["paper", "random", "none"] = "paper"
    seed: NonNegativeInt = Field(default=0, description="seed of the random Delta")


class WindSpec(Frozen):
    """The wind of Sec. 4 (WindModel) and the seed of its samples."""

    mean: tuple[Real, Real] = (5.0, 5.0)
    tau_c: PositiveReal = 3.2
    sigma: NonNegativeReal = 6.096
    rho: NonNegativeReal = 0.5
    discretisation: Literal["exact", "euler", "constant"] = "exact"
    seed: NonNegativeInt = 0


class ScenarioSpec(Frozen):
    """The simulated scenario (see the module docstring)."""

    duration: PositiveReal = Field(default=30.0, description="final time, s")
    sample_time: PositiveReal | None = Field(
        default=None, description="controller sample time, s; must equal every design's"
    )
    substeps: PositiveInt = 1
    flapping: StrictBool = True
    divergence_bound: PositiveReal = 100.0
    reference: ReferenceSpec = Field(default_factory=lambda: FigureEightSpec(type="figure_eight"))
    disturbances: DisturbanceSpec = Field(default_factory=DisturbanceSpec)
    wind: WindSpec = Field(default_factory=WindSpec)


class MetricsSpec(Frozen):
    window_start: NonNegativeReal | None = Field(
        default=None, description="start of the post-transient window, s (default: 10 s, or 0 for runs of 10 s or less)"
    )


class SimulationSpec(Frozen):
    backend: Literal["compiled", "vm", "python"] = "compiled"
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


class MonteCarloSpec(Frozen):
    """A robustness campaign over the study (``workbench montecarlo``).

    Per sample: Delta of Eq. (37) (``uncertainty``: ``random`` draws it uniform on
    (-0.5, 0.5) as the paper describes), a wind realisation (its own seed), and the airframe
    perturbations of the plant. The controllers stay as designed for the study's airframe.
    """

    uncertainty: Literal["random", "paper", "none"] = "random"
    perturbations: PerturbationSpec = Field(default_factory=PerturbationSpec)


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


# ----------------------------------------------------------------------------- study
@dataclass(frozen=True, eq=False)
class Study:
    """A validated study, ready to run.

    Attributes
    ----------
    spec : StudySpec
    source : str
        The study file (for messages).
    airframe : Airframe
    design_paths : tuple of Path
    design_names : tuple of str
        The ``name`` of each design file (read without synthesis).
    scenario : Scenario
    published : dict
        Design name -> published RMS position error (m).
    """

    spec: StudySpec
    source: str
    airframe: Airframe
    design_paths: tuple[Path, ...]
    design_names: tuple[str, ...]
    scenario: Scenario
    published: dict[str, float] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def window_start(self) -> float | None:
        """The metrics' window start; None lets :func:`workbench.metrics.compute_metrics` choose."""
        return self.spec.metrics.window_start


def _reference(spec, source: str):
    from . import references as R

    key = "scenario.reference"
    try:
        if isinstance(spec, FigureEightSpec):
            return R.figure_eight(
                switch_time=spec.switch_time, period=spec.period, x_amp=spec.x_amp, y_amp=spec.y_amp,
                climb=spec.climb, climb_rate=spec.climb_rate, smooth=spec.smooth,
            )
        if isinstance(spec, HoverSpec):
            return R.hover(position=spec.position, psi=spec.psi)
        if isinstance(spec, StepSpec):
            return R.step(spec.at, spec.position_before, spec.position_after, psi=spec.psi)
        return R.from_expressions(spec.x, spec.y, spec.z, spec.psi, source=source, key=key)
    except ConfigError as exc:
        if exc.file is not None:
            raise
        raise ConfigError(str(exc), file=source, key=key) from exc


def study_from_spec(spec: StudySpec, *, base: str | PathLike[str] = ".", source: str = "<study>") -> Study:
    """Check a validated :class:`StudySpec` against the files it names; build the Study.

    Parameters
    ----------
    spec : StudySpec
    base : path
        Directory the relative paths are resolved against (the study file's).
    source : str
        Name of the study file in messages.

    Raises
    ------
    ConfigError
        Airframe or design file missing or invalid (key ``airframe`` / ``designs[i]``),
        a design's sample time different from ``scenario.sample_time`` (``designs[i]``),
        ``duration`` not a whole number of sample times (``scenario.duration``), a
        reference refused (``scenario.reference...``, e.g. an expression outside the
        whitelist), bad wind settings (``scenario.wind``), a published value for a design
        not in the study (``published.rms_position_error.<name>``).
    """
    base = Path(base)
    try:
        airframe = load_airframe(base / spec.airframe)
    except ConfigError as exc:
        raise ConfigError(f"airframe {spec.airframe!r} could not be loaded: {exc}", file=source, key="airframe") from exc

    sc = spec.scenario
    paths, names, sample_times = [], [], []
    for i, rel in enumerate(spec.designs):
        key = f"designs[{i}]"
        p = base / rel
        if not p.is_file():
            raise ConfigError(f"design file {rel!r} not found (looked for {p}); expected an existing design YAML "
                              "file, relative to the study file", file=source, key=key)
        try:
            dspec = load_spec(p)
        except ConfigError as exc:
            raise ConfigError(f"design file {rel!r} is invalid: {exc}", file=source, key=key) from exc
        if dspec.name in names:
            raise ConfigError(f"design name {dspec.name!r} of {rel!r} is used twice in this study; "
                              "expected distinct design names", file=source, key=key)
        if sc.sample_time is not None and not math.isclose(dspec.sample_time, sc.sample_time, rel_tol=1e-12):
            raise ConfigError(
                f"design {dspec.name!r} ({rel}) has sample_time {dspec.sample_time:g} s but the scenario's "
                f"sample_time is {sc.sample_time:g} s; expected equal sample times (the design's "
                "discrete-time law is built for its Ts: change one of them, or remove scenario.sample_time "
                "to run each design at its own)", file=source, key=key,
            )
        paths.append(p)
        names.append(dspec.name)
        sample_times.append(dspec.sample_time)

    for Ts in sorted(set([sc.sample_time] if sc.sample_time is not None else sample_times)):
        if whole_samples(sc.duration, Ts) is None:
            raise ConfigError(
                f"expected a whole number of sample times Ts = {Ts:g} s, found duration {sc.duration:g} s "
                f"({sc.duration / Ts:.6g} samples)", file=source, key="scenario.duration",
            )

    reference = _reference(sc.reference, source)
    w = sc.wind
    try:
        wind = WindModel(mean=w.mean, tau_c=w.tau_c, sigma=w.sigma, rho=w.rho, discretisation=w.discretisation)
        if w.discretisation == "euler":
            for Ts in set(sample_times):
                wind.stationary_variance(Ts)  # checks h < 2 tau_c
    except ConfigError as exc:
        raise ConfigError(str(exc), file=source, key="scenario.wind") from exc
    scenario = Scenario(
        reference=reference, duration=sc.duration, sample_time=sc.sample_time, substeps=sc.substeps,
        flapping=sc.flapping, uncertainty=sc.disturbances.uncertainty,
        uncertainty_seed=sc.disturbances.seed, wind=wind, seed=w.seed,
        divergence_bound=sc.divergence_bound,
    )
    published: dict[str, float] = {}
    if spec.published is not None:
        for name, value in spec.published.rms_position_error.items():
            if name not in names:
                raise ConfigError(
                    f"expected the name of a design of this study ({', '.join(names)}), found {name!r}",
                    file=source, key=f"published.rms_position_error.{name}",
                )
            published[name] = float(value)
    return Study(spec=spec, source=source, airframe=airframe, design_paths=tuple(paths),
                 design_names=tuple(names), scenario=scenario, published=published)


def load_study(path: str | PathLike[str]) -> Study:
    """Read, validate and check a study file (no synthesis, no simulation).

    Parameters
    ----------
    path : path
        The study YAML.

    Returns
    -------
    Study

    Raises
    ------
    ConfigError
        Naming the file and the key (see :func:`study_from_spec`); schema errors such as a
        negative ``scenario.duration`` or an unknown key come from the schema.
    """
    source = str(path)
    spec = validate(StudySpec, read_yaml_file(path, "study"), source)
    return study_from_spec(spec, base=Path(path).parent, source=source)


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class StudyEntry:
    """One design of a study: what was built, checked and simulated, or why not.

    Attributes
    ----------
    index : int
    name : str
    path : Path
    design : Design or None
        None when the design failed to build.
    verification : Verification or None
    result : SimResult or None
        None when the design or its simulator failed to build.
    metrics : Metrics or None
    published_rms : float or None
        The published RMS (Table 2) for this design, if the study gives one.
    error : str or None
        Why the entry has no result (the exception type and message).
    error_stage : {"design", "simulate", None}
    notes : tuple of str
        Non-fatal problems (e.g. the verifier raised).
    timing : dict
        Seconds per stage.
    """

    index: int
    name: str
    path: Path
    design: Design | None = None
    verification: Verification | None = None
    result: SimResult | None = None
    metrics: Metrics | None = None
    published_rms: float | None = None
    error: str | None = None
    error_stage: str | None = None
    notes: tuple[str, ...] = ()
    timing: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """A result exists (it may still have diverged)."""
        return self.result is not None

    @property
    def diverged(self) -> bool:
        return self.result is not None and self.result.diverged

    def row(self) -> dict:
        """One row of the comparison table (plain data)."""
        m = self.metrics
        return {
            "design": self.name,
            "published_rms": self.published_rms,
            "rms": None if m is None else m.rms_position_error,
            "rms_window": None if m is None else m.rms_position_error_window,
            "max_error": None if m is None else m.max_position_error,
            "verified": None if self.verification is None else self.verification.passed,
            "diverged": None if self.result is None else self.result.diverged,
            "divergence_time": None if self.result is None else self.result.divergence_time,
            "divergence_reason": None if self.result is None else self.result.divergence_reason,
            "error": self.error,
        }


@dataclass(frozen=True, eq=False)
class StudyResult:
    """All entries of a run study, in the study's order."""

    study: Study
    entries: tuple[StudyEntry, ...]
    timing: dict = field(default_factory=dict)

    def __iter__(self) -> Iterator[StudyEntry]:
        return iter(self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def entry(self, name: str) -> StudyEntry:
        """The entry of design ``name`` (KeyError if absent)."""
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(name)

    def table(self) -> list[dict]:
        """The comparison table: one :meth:`StudyEntry.row` per design."""
        return [e.row() for e in self.entries]

    def to_text(self) -> str:
        """The comparison table as fixed-width text."""
        head = f"{'design':<24}{'Table 2':>9}{'RMS':>9}{'RMS win':>9}{'max':>9}  status"
        lines = [head]

        def f(v):
            return f"{v:9.3f}" if isinstance(v, float) and math.isfinite(v) else f"{'-':>9}"

        for e in self.entries:
            r = e.row()
            if e.error:
                status = f"FAILED ({e.error_stage}): {e.error.splitlines()[0][:80]}"
            elif r["diverged"]:
                status = f"diverged at {r['divergence_time']:.3f} s"
            else:
                status = "ok"
            lines.append(f"{e.name:<24}{f(r['published_rms'])}{f(r['rms'])}{f(r['rms_window'])}"
                         f"{f(r['max_error'])}  {status}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Study settings, the table, and per design its verification and metrics."""
        return {
            "study": self.study.name,
            "source": self.study.source,
            "scenario": self.study.scenario.settings(),
            "window_start": self.study.window_start,
            "table": self.table(),
            "designs": [
                {
                    "name": e.name,
                    "path": str(e.path),
                    "error": e.error,
                    "error_stage": e.error_stage,
                    "notes": list(e.notes),
                    "verification": None if e.verification is None else e.verification.to_dict(),
                    "metrics": None if e.metrics is None else e.metrics.to_dict(),
                    "timing": e.timing,
                }
                for e in self.entries
            ],
        }


Progress = Callable[[int, int, str, str], None]


def _describe(exc: BaseException) -> str:
    msg = str(exc).strip() or "(no message)"
    return f"{type(exc).__name__}: {msg}"


def run_study(
    study: Study,
    *,
    progress: Progress | None = None,
    backend: str | None = None,
    cache_dir: str | PathLike[str] | None = None,
    verify_designs: bool = True,
) -> StudyResult:
    """Build, verify and simulate every design of a study.

    Parameters
    ----------
    study : Study
        From :func:`load_study`.
    progress : callable, optional
        Called as ``progress(index, total, design_name, stage)`` with ``stage`` one of
        ``"design"``, ``"verify"``, ``"simulate"``, ``"done"``, ``"failed"``.
    backend : {"compiled", "vm", "python"}, optional
        Overrides the study's ``simulation.backend``.
    cache_dir : path, optional
        Build cache of the compiled backend.
    verify_designs : bool
        Run :func:`workbench.verify.verify` on each design (default True).

    Returns
    -------
    StudyResult
        One entry per design, in order. A design that fails to build, or whose simulator
        fails to build, has ``error`` set; a diverging run has a result with
        ``diverged = True``. Only ``KeyboardInterrupt``-like exceptions propagate.
    """
    backend = backend or study.spec.simulation.backend
    if backend not in BACKENDS:
        raise SimulationError(f"backend: expected one of {', '.join(BACKENDS)}, found {backend!r}")
    chunk = study.spec.simulation.chunk
    total = len(study.design_paths)
    entries = []
    t_all = time.perf_counter()

    def tell(i, name, stage):
        if progress is not None:
            progress(i, total, name, stage)

    for i, (path, name) in enumerate(zip(study.design_paths, study.design_names)):
        published = study.published.get(name)
        timing: dict[str, float] = {}
        notes: list[str] = []
        tell(i, name, "design")
        t0 = time.perf_counter()
        try:
            design = load_design(path, airframe=study.airframe)
        except Exception as exc:  # noqa: BLE001 - a failing design is reported, not fatal
            entries.append(StudyEntry(i, name, path, published_rms=published, error=_describe(exc),
                                      error_stage="design", timing={"design": time.perf_counter() - t0}))
            tell(i, name, "failed")
            continue
        timing["design"] = time.perf_counter() - t0
        verification = None
        if verify_designs:
            tell(i, name, "verify")
            t0 = time.perf_counter()
            try:
                verification = verify(design)
            except Exception as exc:  # noqa: BLE001
                notes.append(f"verify failed: {_describe(exc)}")
            timing["verify"] = time.perf_counter() - t0
        tell(i, name, "simulate")
        t0 = time.perf_counter()
        try:
            loop = ClosedLoop.for_scenario(design, study.scenario, airframe=study.airframe)
            result = loop.run(study.scenario, backend=backend, chunk=chunk, cache_dir=cache_dir,
                              design_name=design.name)
            metrics = compute_metrics(result, window_start=study.window_start)
        except Exception as exc:  # noqa: BLE001
            entries.append(StudyEntry(i, name, path, design=design, verification=verification,
                                      published_rms=published, error=_describe(exc), error_stage="simulate",
                                      notes=tuple(notes), timing=timing | {"simulate": time.perf_counter() - t0}))
            tell(i, name, "failed")
            continue
        timing["simulate"] = time.perf_counter() - t0
        entries.append(StudyEntry(i, name, path, design=design, verification=verification, result=result,
                                  metrics=metrics, published_rms=published, notes=tuple(notes), timing=timing))
        tell(i, name, "done")
    return StudyResult(study=study, entries=tuple(entries), timing={"total": time.perf_counter() - t_all})
