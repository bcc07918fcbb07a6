"""``identify``: airframe parameters from flight logs, with confidence intervals and a validation.

The steps (docs/identification.md):

1. split every log into a fit part and a validation part (the last ``validation`` fraction);
2. equation-error least squares of the rotational and heave dynamics
   (:mod:`.equation_error`) from the initial airframe;
3. output-error fit by multiple shooting with IPOPT (:mod:`.estimator`), the outputs weighted
   by the inverse noise variance, re-estimated from the residuals until it settles
   (iteratively reweighted, as an output-error ML estimate with unknown noise levels);
4. Fisher information, intervals, correlations and warnings (:mod:`.uncertainty`);
5. prediction of the validation part (:mod:`.validation`);
6. an :class:`~workbench.model.airframe.Airframe` with the estimates, which the rest of the
   workbench loads like any other (:mod:`.output` writes it with its intervals).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from ..config import check_int, check_real
from ..errors import ConfigError, IdentificationError
from ..model.airframe import Airframe, airframe_from_dict
from ..model.helicopter import PARAMETER_NAMES, airframe_parameters
from .equation_error import equation_error
from .estimator import ShootingFit, fit_output_error
from .log import OUTPUT_NAMES, FlightLog
from .parameters import FreeParameter, parameter_scales, resolve_free
from .shooting import NX, OutputErrorModel, cut_intervals
from .uncertainty import Uncertainty, parameter_uncertainty
from .validation import DEFAULT_WINDOW, Validation, validate

__all__ = ["IdentificationSettings", "IdentificationResult", "identify", "airframe_with"]

_IDX = {n: i for i, n in enumerate(PARAMETER_NAMES)}
_MAX_PASSES = 4


@dataclass(frozen=True)
class IdentificationSettings:
    """How an identification runs.

    Parameters
    ----------
    free : sequence of str or None
        Key paths of the free parameters (:func:`.parameters.resolve_free`; default Z_w,
        Z_col, A, B, tau_f).
    validation : float
        Fraction of each log (its end) kept for validation, in [0, 0.9] (default 0.3; 0 skips it).
    interval : float
        Shooting interval, s (default 0.5).
    substeps : int
        RK4 steps per logged sample (default 1).
    window : float
        Validation prediction window, s.
    level : float
        Confidence level of the intervals (default 0.95).
    workers : int
        Threads over the shooting intervals.
    max_iter : int
        IPOPT iterations per pass.
    """

    free: tuple[str, ...] | None = None
    validation: float = 0.3
    interval: float = 0.5
    substeps: int = 1
    window: float = DEFAULT_WINDOW
    level: float = 0.95
    workers: int = 1
    max_iter: int = 100

    def __post_init__(self):
        for name, lo, hi in (("validation", 0.0, 0.9), ("interval", 1e-3, 60.0), ("window", 0.01, 3600.0),
                             ("level", 0.5, 0.999)):
            object.__setattr__(self, name, _within(getattr(self, name), name, lo, hi))
        object.__setattr__(self, "substeps", check_int(self.substeps, "substeps", 1, 100))
        object.__setattr__(self, "workers", check_int(self.workers, "workers", 1, 64))
        object.__setattr__(self, "max_iter", check_int(self.max_iter, "max_iter", 1, 10000))
        if self.free is not None:
            object.__setattr__(self, "free", tuple(self.free))


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """An identification: estimates, their uncertainty, the fit and its validation.

    Attributes
    ----------
    initial_airframe, airframe : Airframe
        The file it started from, and the same with the estimates.
    free : tuple of FreeParameter
    initial, equation_error, estimate : ndarray (n,)
        The free parameters in the initial file, after equation error, and estimated.
    uncertainty : Uncertainty
    sigma : ndarray (12,)
        Noise standard deviation per output, estimated from the fit's residuals.
    fit_logs, validation_logs : tuple of FlightLog
    validation : Validation or None
    passes : int
        Output-error fits (reweightings of the noise levels).
    iterations : int
        IPOPT iterations in all passes.
    cost : float
        Half the weighted sum of squared residuals at the optimum (with the final weights).
    timing : dict
        Seconds: ``equation_error``, ``build``, ``fit``, ``uncertainty``, ``validation``, ``total``.
    settings : IdentificationSettings
    """

    initial_airframe: Airframe
    airframe: Airframe
    free: tuple[FreeParameter, ...]
    initial: np.ndarray
    equation_error: np.ndarray
    estimate: np.ndarray
    uncertainty: Uncertainty
    sigma: np.ndarray
    fit_logs: tuple[FlightLog, ...]
    validation_logs: tuple[FlightLog, ...]
    validation: Validation | None
    passes: int
    iterations: int
    cost: float
    timing: dict = field(default_factory=dict)
    settings: IdentificationSettings = field(default_factory=IdentificationSettings)
    output_names: tuple[str, ...] = OUTPUT_NAMES

    @property
    def warnings(self) -> tuple[str, ...]:
        return self.uncertainty.warnings

    def rows(self) -> list[dict]:
        """One dict per free parameter: key, unit, initial, equation error, estimate, standard
        error, interval, determined."""
        u = self.uncertainty
        return [dict(key=f.key, unit=f.unit, initial=float(self.initial[i]), equation_error=float(self.equation_error[i]),
                     estimate=float(self.estimate[i]), standard_error=float(u.standard_error[i]),
                     lower=float(u.lower[i]), upper=float(u.upper[i]), determined=bool(u.determined[i]))
                for i, f in enumerate(self.free)]

    def __repr__(self) -> str:
        n_bad = int(np.count_nonzero(~self.uncertainty.determined))
        vaf = "" if self.validation is None else f", validation VAF min {self.validation.vaf.min():.1f} %"
        return (f"IdentificationResult({len(self.free)} parameters from {len(self.fit_logs)} log(s), "
                f"{n_bad} not determined{vaf})")


def _within(value, what: str, lo: float, hi: float) -> float:
    value = check_real(value, what)
    if not lo <= value <= hi:
        raise ConfigError(f"{what}: expected a number in [{lo:g}, {hi:g}], found {value!r}")
    return value


def airframe_with(airframe: Airframe, p: np.ndarray, *, suffix: str = "_identified") -> Airframe:
    """``airframe`` with the numbers of the parameter vector ``p`` (:data:`PARAMETER_NAMES`)."""
    data = airframe.to_dict()
    data["name"] = f"{airframe.name}{suffix}"
    data["mass"] = float(p[_IDX["mass"]])
    data["gravity"] = float(p[_IDX["gravity"]])
    data["inertia"] = {n: float(p[_IDX[n]]) for n in ("Jxx", "Jyy", "Jzz", "Jxz")}
    data["thrust"] = {"Z_w": float(p[_IDX["Z_w"]]), "Z_col": float(p[_IDX["Z_col"]])}
    data["rotor"] = {"omega_coefficient": [[float(p[_IDX[f"A[{i}][{j}]"]]) for j in range(3)] for i in range(3)],
                     "control_matrix": [[float(p[_IDX[f"B[{i}][{j}]"]]) for j in range(4)] for i in range(3)]}
    data.setdefault("flapping", {})
    data["flapping"] = {**dict(data["flapping"] or {}), "tau_f": float(p[_IDX["tau_f"]])}
    return airframe_from_dict(data, source=f"identified from {airframe.source or airframe.name}")


def _noise_guess(logs: Sequence[FlightLog]) -> np.ndarray:
    """A first sigma per output: the RMS of each output about its Savitzky-Golay smoothing
    (white noise passes through, smooth motion does not), floored."""
    res = []
    for lg in logs:
        window = min(31, lg.n_samples if lg.n_samples % 2 else lg.n_samples - 1)
        res.append(lg.y - savgol_filter(lg.y, window, 3, axis=0))
    return _floor(np.sqrt(np.mean(np.vstack(res) ** 2, axis=0)), logs)


#: Smallest noise level, relative to each output's standard deviation over the logs: the
#: weights of a noise-free (simulated) log stay finite and of one order across outputs.
SIGMA_FLOOR = 1e-4


def _floor(sigma: np.ndarray, logs: Sequence[FlightLog]) -> np.ndarray:
    """sigma, at least :data:`SIGMA_FLOOR` of each output's standard deviation (and 1e-12)."""
    spread = np.std(np.vstack([lg.y for lg in logs]), axis=0)
    return np.maximum(sigma, np.maximum(SIGMA_FLOOR * spread, 1e-12))


def _residual_sigma(model: OutputErrorModel, nodes: np.ndarray, iv, p: np.ndarray, logs) -> np.ndarray:
    """RMS residual per output of the model ``p`` (each interval simulated from its node)."""
    sq, count = np.zeros(12), np.zeros(12)
    for i in range(iv.n):
        D = iv.data[:, i * iv.M : (i + 1) * iv.M]
        X = np.array(model.simulate_function(nodes[i], np.vstack([D[0:4], D[28:29]]), p))
        pred = np.hstack([nodes[i][:, None], X[:, :-1]])[:12]
        m = int(iv.count[i])
        r = D[4:16, :m] - pred[:, :m]
        sq += np.sum(r ** 2, axis=1)
        count += m
    return _floor(np.sqrt(sq / count), logs)


#: Parameters that are positive by their physics: a time constant, a mass, principal moments.
_POSITIVE = ("tau_f", "mass", "Jxx", "Jyy", "Jzz")


def _positive_lower(free: tuple[FreeParameter, ...], xi: np.ndarray) -> np.ndarray:
    """Lower bounds of the scaled parameters: 1e-3 of the start for a positive one (a step
    to a negative tau_f would make Eq. (38) blow up), none for the others."""
    return np.array([1e-3 * xi[j] if f.name in _POSITIVE and xi[j] > 0 else -np.inf for j, f in enumerate(free)])


def _split(logs: Sequence[FlightLog], fraction: float) -> tuple[list[FlightLog], list[FlightLog]]:
    fit, val = [], []
    for lg in logs:
        k = int(round((1.0 - fraction) * lg.n_samples))
        if fraction > 0 and lg.n_samples - k >= 10:
            fit.append(lg.segment(0, k))
            val.append(lg.segment(k - 1, lg.n_samples, suffix=" (validation)"))
        else:
            fit.append(lg)
    return fit, val


def identify(logs: Sequence[FlightLog], airframe: Airframe, settings: IdentificationSettings | None = None,
             *, progress=None) -> IdentificationResult:
    """Estimate the free parameters of ``airframe`` from ``logs`` (module docstring).

    Parameters
    ----------
    logs : sequence of FlightLog
        One or more logs (:func:`.readers.read_log`), each with its own initial state; all
        at the same sample time.
    airframe : Airframe
        The initial airframe: the starting values, and every number that is not free.
    settings : IdentificationSettings
    progress : callable, optional
        ``progress(stage: str)`` before each step.

    Raises
    ------
    ConfigError
        For no logs or logs at different sample times.
    IdentificationError
        When the fit fails (the optimiser's status in the message).
    """
    settings = IdentificationSettings() if settings is None else settings
    say = progress or (lambda stage: None)
    t_start = time.perf_counter()
    logs = list(logs)
    if not logs:
        raise ConfigError("no log given", key="LOG")
    dts = [lg.sample_time for lg in logs]
    if max(dts) - min(dts) > 1e-9 * max(dts):
        raise ConfigError(f"logs at different sample times ({min(dts):g} to {max(dts):g} s): resample them to one",
                          key="LOG")
    free = resolve_free(settings.free)
    fit_logs, val_logs = _split(logs, settings.validation)
    timing: dict[str, float] = {}

    say("equation error")
    t0 = time.perf_counter()
    p_init = airframe_parameters(airframe)
    ee = equation_error(fit_logs, p_init, free)
    timing["equation_error"] = time.perf_counter() - t0

    say("compile")
    t0 = time.perf_counter()
    M = max(2, int(round(settings.interval / dts[0])))
    model = OutputErrorModel(free, M, substeps=settings.substeps, workers=settings.workers)
    model.interval_function, model.cost_function, model.simulate_function  # noqa: B018 (build now, timed)
    timing["build"] = time.perf_counter() - t0

    say("output error")
    t0 = time.perf_counter()
    scale = parameter_scales(free, p_init)
    xi = np.array([ee.p[f.index] for f in free]) / scale
    sigma = _noise_guess(fit_logs)
    iv = cut_intervals(fit_logs, 1.0 / sigma ** 2, M)
    nodes = np.array([np.concatenate([fit_logs[iv.log_of[i]].y[iv.first[i]], ee.flapping[iv.log_of[i]][iv.first[i]]])
                      for i in range(iv.n)])
    iterations, passes = 0, 0
    while True:
        passes += 1
        fit = fit_output_error(model, iv, ee.p, scale, nodes, xi, max_iter=settings.max_iter,
                               lower=_positive_lower(free, xi))
        iterations += fit.iterations
        p_fit = ee.p.copy()
        for j, f in enumerate(free):
            p_fit[f.index] = scale[j] * fit.xi[j]
        new_sigma = _residual_sigma(model, fit.nodes, iv, p_fit, fit_logs)
        change = float(np.max(np.abs(np.log(new_sigma / sigma))))
        # residuals at the floor everywhere: a noise-free log, whose optimum does not depend
        # on the weights (a refit would only chase rounding errors)
        noise_free = bool(np.all(new_sigma <= _floor(np.zeros(12), fit_logs) * (1 + 1e-9)))
        sigma, nodes, xi = new_sigma, fit.nodes, fit.xi
        iv = cut_intervals(fit_logs, 1.0 / sigma ** 2, M)
        if change < np.log(1.1) or noise_free or passes >= _MAX_PASSES:
            break
    timing["fit"] = time.perf_counter() - t0

    say("uncertainty")
    t0 = time.perf_counter()
    # the information with the final noise levels, at the optimum (one pass over the data)
    final = _reevaluate(model, iv, ee.p, scale, fit)
    unc = parameter_uncertainty(final, iv, free, scale, level=settings.level)
    timing["uncertainty"] = time.perf_counter() - t0

    estimate = fit.xi * scale
    identified = airframe_with(airframe, p_fit)
    validation = None
    if val_logs:
        say("validation")
        t0 = time.perf_counter()
        validation = validate(val_logs, p_fit, sigma, window=settings.window, substeps=settings.substeps)
        timing["validation"] = time.perf_counter() - t0
    timing["total"] = time.perf_counter() - t_start
    if not np.all(np.isfinite(estimate)):
        raise IdentificationError("the fit returned non-finite parameters")
    return IdentificationResult(
        initial_airframe=airframe, airframe=identified, free=free,
        initial=np.array([p_init[f.index] for f in free]), equation_error=np.array([ee.p[f.index] for f in free]),
        estimate=estimate, uncertainty=unc, sigma=sigma, fit_logs=tuple(fit_logs), validation_logs=tuple(val_logs),
        validation=validation, passes=passes, iterations=iterations, cost=final.cost, timing=timing,
        settings=settings)


def _reevaluate(model: OutputErrorModel, iv, p_fixed, scale, fit: ShootingFit) -> ShootingFit:
    """``fit`` with its sensitivities, cost and Gauss-Newton blocks recomputed for the data
    (and weights) of ``iv``."""
    out = model.mapped("interval", iv.n)(fit.nodes.T, fit.xi, iv.data, p_fixed, scale)
    n, nz = iv.n, model.nz
    S = np.array(out[1]).reshape(NX, n, nz).transpose(1, 0, 2)
    H = np.array(out[4]).reshape(nz, n, nz).transpose(1, 0, 2)
    return ShootingFit(xi=fit.xi, nodes=fit.nodes, cost=float(np.array(out[2]).sum()), S_end=S, H=H,
                       iterations=fit.iterations, status=fit.status, max_defect=fit.max_defect, seconds=fit.seconds)
