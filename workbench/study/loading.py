"""Loading a study: the file's checks across files (design sample times, paths), and the Study.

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
import os
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from ..config import read_yaml_file, validate
from ..design.spec import load_spec
from ..errors import ConfigError
from ..identification.excitation import InputSequence
from ..model.airframe import Airframe, load_airframe
from ..simulation import reference_checks as RC
from ..simulation import references as R
from ..simulation.disturbances import WindModel
from ..simulation.scenario import Scenario, same_sample_time, whole_samples
from ..simulation.sensors import GROUPS, SensorChannel, SensorModel
from .spec import FigureEightSpec, HoverSpec, StepSpec, StudySpec

__all__ = [
    "Study",
    "excitation_study",
    "load_study",
    "study_from_spec",
    "study_sample_time",
]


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
        """The metrics' window start; None lets :func:`workbench.simulation.metrics.compute_metrics` choose."""
        return self.spec.metrics.window_start


def _reference(spec, source: str):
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


def _sensors(spec, source: str) -> SensorModel:
    """``scenario.sensors`` (already checked by the schema) as the library's SensorModel."""
    try:
        channels = {g: SensorChannel(**getattr(spec, g).model_dump()) for g in GROUPS}
        return SensorModel(**channels, computation_delay=spec.computation_delay, seed=spec.seed)
    except ConfigError as exc:  # pragma: no cover - the schema has the library's bounds
        raise ConfigError(str(exc), file=source, key="scenario.sensors") from exc


def _excitation(spec, base: Path, source: str, duration: float) -> InputSequence | None:
    """``scenario.excitation``: its CSV read (relative to the study file) and shifted by
    ``start``; it must end by the end of the run."""
    if spec is None:
        return None
    try:
        seq = InputSequence.from_csv(base / spec.file).shifted(spec.start)
    except ConfigError as exc:
        raise ConfigError(f"excitation file {spec.file!r} cannot be used: {exc}", file=source,
                          key="scenario.excitation.file") from exc
    if seq.end > duration * (1 + 1e-12):
        raise ConfigError(f"expected the excitation to end by the end of the run ({duration:g} s), found it ending at "
                          f"{seq.end:g} s (start {spec.start:g} s); lengthen scenario.duration or start it earlier",
                          file=source, key="scenario.excitation.start")
    return seq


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
        not in the study (``published.rms_position_error.<name>``), an excitation CSV
        missing or invalid (``scenario.excitation.file``) or ending after the run
        (``scenario.excitation.start``).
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
        if sc.sample_time is not None and not same_sample_time(dspec.sample_time, sc.sample_time):
            raise ConfigError(
                f"design {dspec.name!r} ({rel}) has sample_time {dspec.sample_time:g} s but the scenario's "
                f"sample_time is {sc.sample_time:g} s; expected equal sample times (the design's "
                "discrete-time law is built for its Ts: change one of them, or remove scenario.sample_time "
                "to run each design at its own)", file=source, key=key,
            )
        paths.append(p)
        names.append(dspec.name)
        sample_times.append(dspec.sample_time)

    grids = sorted(set([sc.sample_time] if sc.sample_time is not None else sample_times))
    for Ts in grids:
        if whole_samples(sc.duration, Ts) is None:
            raise ConfigError(
                f"expected a whole number of sample times Ts = {Ts:g} s, found duration {sc.duration:g} s "
                f"({sc.duration / Ts:.6g} samples)", file=source, key="scenario.duration",
            )
    window = spec.metrics.window_start
    if window is not None and window >= sc.duration:
        raise ConfigError(f"expected a window start before the end of the run (duration {sc.duration:g} s), "
                          f"found {window:g} s", file=source, key="metrics.window_start")

    reference = _reference(sc.reference, source)
    w = sc.wind
    try:
        wind = WindModel(mean=w.mean, tau_c=w.tau_c, sigma=w.sigma, rho=w.rho, discretisation=w.discretisation)
        if w.discretisation == "euler":
            for Ts in set(sample_times):
                wind.stationary_variance(Ts)  # checks h < 2 tau_c
    except ConfigError as exc:
        raise ConfigError(str(exc), file=source, key="scenario.wind") from exc
    sensors = _sensors(sc.sensors, source)
    excitation = _excitation(sc.excitation, base, source, sc.duration)
    scenario = Scenario(
        reference=reference, duration=sc.duration, sample_time=sc.sample_time, substeps=sc.substeps,
        flapping=sc.flapping, uncertainty=sc.disturbances.uncertainty,
        uncertainty_seed=sc.disturbances.seed, wind=wind, seed=w.seed,
        divergence_bound=sc.divergence_bound, memory_limit=sc.memory_limit, sensors=sensors,
        excitation=excitation,
    )
    _check_run(scenario, grids, airframe, source, allow_unflyable=sc.allow_unflyable)
    _check_realism(spec.montecarlo.realism, airframe, sensors, source)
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


def _check_run(scenario: Scenario, grids, airframe: Airframe, source: str, *, allow_unflyable: bool) -> None:
    """Before anything runs: the memory each design's run needs, then the reference on every
    sample grid (finite, bounded, :func:`~workbench.simulation.reference_checks.check_samples`) and
    what it demands of the rotor (:func:`~workbench.simulation.reference_checks.check_flyable`)."""
    for Ts in grids:
        problem = scenario.memory_problem(Ts)
        if problem is not None:
            raise ConfigError(problem.replace("(memory_limit,", "(scenario.memory_limit,"),
                              file=source, key="scenario.duration")
    for Ts in grids:
        t = np.arange(scenario.n_steps(Ts) + 1) * Ts
        try:
            refs = RC.check_samples(scenario.reference, t)
            if not allow_unflyable:
                RC.check_flyable(scenario.reference, t, airframe, refs=refs)
        except ConfigError as exc:
            hint = "" if allow_unflyable or "cannot be flown" not in str(exc) else (
                "; smooth or slow the reference, or set scenario.allow_unflyable: true to run it anyway")
            raise ConfigError(f"{exc}{hint}", file=source, key="scenario.reference") from exc


def _check_realism(realism, airframe: Airframe, sensors: SensorModel, source: str) -> None:
    """``montecarlo.realism`` against the study's airframe and sensors: a relative sigma
    needs a non-zero scenario sigma, a servo number a servo that has it."""
    if realism is None:
        return
    key = "montecarlo.realism"
    if realism.sensors is not None:
        for group in GROUPS:
            r = getattr(realism.sensors, group)
            if r is not None and isinstance(r.sigma, float) and r.sigma > 0 and not any(getattr(sensors, group).sigma):
                raise ConfigError(
                    f"a relative half-width {r.sigma:g} of the scenario's sigma, which is 0 for {group}; expected an "
                    "absolute range [lo, hi] (or a non-zero scenario.sensors sigma)",
                    file=source, key=f"{key}.sensors.{group}.sigma")
    if realism.actuators is not None:
        model = airframe.actuator_model()
        for channel in model.channels:
            r = getattr(realism.actuators, channel.name)
            if r is None:
                continue
            for name in ("time_constant", "natural_frequency", "damping", "rate_limit"):
                if getattr(r, name) > 0 and getattr(channel, name) is None:
                    kind = {0: "has no dynamics", 1: "is first order (time_constant)",
                            2: "is second order (natural_frequency, damping)"}[channel.order]
                    what = "" if name != "rate_limit" or not channel.order else " and no rate_limit"
                    raise ConfigError(
                        f"the airframe's {channel.name} servo {kind}{what}; expected a half-width only for a number "
                        f"its servo has (airframe actuators.{channel.name})",
                        file=source, key=f"{key}.actuators.{channel.name}.{name}")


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


# ----------------------------------------------------------------------------- excitation
def study_sample_time(path: str | PathLike[str]) -> float:
    """The study's ``scenario.sample_time``, else its designs' shortest (read without synthesis)."""
    spec = validate(StudySpec, read_yaml_file(path, "study"), str(path))
    return spec.scenario.sample_time or min(load_spec(Path(path).parent / d).sample_time for d in spec.designs)


def excitation_study(path: str | PathLike[str], out: str | PathLike[str], csv: str | PathLike[str], start: float,
                     *, csv_name: str = "excitation.csv") -> tuple[dict, Path]:
    """A copy of the study ``path`` that flies the excitation CSV ``csv`` at hover (docs/excitation.md#cli).

    The copy, to be written as ``out/<stem>_excite.yaml``: the hover reference at the origin,
    zero wind, no model error (``disturbances.uncertainty: none``: the airframe is the whole
    truth, so what an identification of its log finds can be compared with the file),
    ``scenario.excitation`` = ``{file: csv_name, start: start}``, a duration that
    covers the sequence (whole seconds, at least the study's), the airframe and design paths
    relative to ``out``, no ``published`` values (they are not this run's). It is loaded
    (:func:`study_from_spec`, with ``csv`` in place of ``out/csv_name``; ``out`` must exist) before
    it is returned.

    Returns
    -------
    (dict, Path)
        The copy as plain data, and the path it is meant for.

    Raises
    ------
    ConfigError
        The study, or its copy, does not load (the copy's errors name that path).
    """
    path, out = Path(path), Path(out)
    data = read_yaml_file(path, "study")
    spec = validate(StudySpec, data, str(path))
    target = out / f"{path.stem}_excite.yaml"

    def rel(p):
        return os.path.relpath(os.path.abspath(path.parent / p), os.path.abspath(out))

    end = InputSequence.from_csv(csv).shifted(start).end
    copy = {k: v for k, v in data.items() if k != "published"} | {
        "name": f"{spec.name}_excite", "airframe": rel(spec.airframe), "designs": [rel(d) for d in spec.designs],
        "description": f"{spec.name} at hover in zero wind with no model error, flying the identification "
                       f"inputs of {csv_name}"}
    sc = dict(data.get("scenario") or {}) | {"reference": {"type": "hover", "position": [0.0, 0.0, 0.0], "psi": 0.0},
                                            "duration": float(max(spec.scenario.duration, math.ceil(end)))}
    sc["wind"] = dict(sc.get("wind") or {}) | {"mean": [0.0, 0.0], "sigma": 0.0}
    sc["disturbances"] = dict(sc.get("disturbances") or {}) | {"uncertainty": "none"}
    copy["scenario"] = sc | {"excitation": {"file": os.path.abspath(csv), "start": float(start)}}
    study_from_spec(validate(StudySpec, copy, str(target)), base=out, source=str(target))
    copy["scenario"] = sc | {"excitation": {"file": csv_name, "start": float(start)}}
    return copy, target
