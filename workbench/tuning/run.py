"""``workbench tune``: certified sliding-law gains that minimise tracking error in a study.

:func:`tune_design` runs the whole job: build the problem (:func:`build_problem`), measure the
disturbance-rate bound when asked, search the gains with CMA-ES
(:func:`workbench.tuning.optimizer.tune`, resumable from ``OUT/state``), evaluate each batch in
parallel (local processes or a Dask cluster), then take the best feasible candidate, write it
as a design file with the original's structure (:mod:`workbench.tuning.output`), and run the
whole of ``verify`` on it in the study's scenario. A candidate whose design does not pass
``verify`` is never written as the result: the next best feasible one is tried.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..config import read_yaml_file
from ..errors import ConfigError
from ..campaign.pool import worker_pool
from ..campaign.sampling import draw_sample
from ..design import load_design
from ..simulation import ClosedLoop
from ..study import load_study
from ..verification import verify
from .admissible import disturbance_rate, gain_layout
from .nominal import NominalProblem, nominal_layout
from .optimizer import Evaluation, Parameter, SearchSpace, dask_map, local_map, tqdm_progress, tune
from .output import write_outputs
from .problem import REFERENCE_RATE, ScenarioCase, TuningProblem, Weights

__all__ = ["TuningSettings", "TuningOutcome", "build_problem", "evaluate_gains", "tune_design"]


@dataclass(frozen=True)
class TuningSettings:
    """Everything that defines a tuning run (its fingerprint is part of the resume check).

    Attributes
    ----------
    design, study : str
        The design and study files (absolute paths).
    n_samples : int
        Monte Carlo draws of the study's perturbations averaged with the nominal scenario.
    seed : int
        Seeds the optimiser and the draws (sample ids 0..n_samples-1 of the campaign seed).
    budget : int
        Evaluations of the objective (candidates).
    disturbance_rate_bound : "design", "measured" or float
        C_d of Theorem 1: the design's, the one the study produces (measured with the
        design's own gains, max over the runs), or a number.
    margin : float
        Theorem 1 must hold with this margin (alpha - beta^2/2 - ||G B_d|| C_d > margin).
    weights : Weights
    popsize : int or None
        CMA-ES population (default: CMA's, 4 + 3 ln n).
    lower_factor, upper_factor : float
        The search box of each gain: [value / lower_factor, value * upper_factor] of the
        design's value, searched in log scale.
    nominal : bool
        Also search the nominal design's knobs (poles or LQR weights,
        :mod:`workbench.tuning.nominal`): every candidate builds its design, runs the whole of
        verify on it before simulating, and runs in the one compiled loop of the design's
        structure with its law matrices as runtime numbers.
    """

    design: str
    study: str
    n_samples: int = 0
    seed: int = 0
    budget: int = 200
    disturbance_rate_bound: Any = "design"
    margin: float = 0.05
    weights: Weights = field(default_factory=Weights)
    popsize: int | None = None
    lower_factor: float = 100.0
    upper_factor: float = 100.0
    nominal: bool = False

    def fingerprint(self) -> dict:
        d = dataclasses.asdict(self)
        d["weights"] = dataclasses.asdict(self.weights)
        return d


# ----------------------------------------------------------------------------- the problem
def build_problem(settings: TuningSettings, *, cache_dir=None) -> TuningProblem | NominalProblem:
    """The :class:`TuningProblem` of ``settings`` (loads the files, builds the loop); with
    ``settings.nominal`` the :class:`~workbench.tuning.nominal.NominalProblem` around it.

    Raises
    ------
    ConfigError
        The design has no tunable gain, or Monte Carlo draws are asked of a study without a
        ``montecarlo`` section.
    """
    study = load_study(settings.study)
    design = load_design(settings.design, airframe=study.airframe)
    layout = gain_layout(design)
    if not layout:
        raise ConfigError("the design has no tunable sliding-law gain (alpha, beta, rho, epsilon): "
                          "expected an ISM design", file=str(settings.design))
    names = tuple(s.name for s in layout)
    spec = read_yaml_file(settings.design, "design") if settings.nominal else None
    knobs = nominal_layout(spec, source=str(settings.design)) if settings.nominal else ()  # hinf: refused here
    initial = np.array([s.value for s in layout], dtype=float)
    cases = [ScenarioCase("nominal", study.scenario, None, None)]
    if settings.n_samples:
        if "montecarlo" not in study.spec.model_fields_set:  # the spec fills in a default section
            raise ConfigError("--samples needs the study's montecarlo section (the perturbations to draw)",
                              file=str(settings.study))
        for sid in range(int(settings.n_samples)):
            s = draw_sample(study, settings.seed, sid)
            sc = dataclasses.replace(study.scenario, seed=s.wind_seed)
            if s.sensors is not None:
                sc = dataclasses.replace(sc, sensors=s.sensors)
            cases.append(ScenarioCase(f"sample {sid}", sc, s.plant(), sid))
    # the plant's numbers are an input only when draws perturb the airframe (the parametric
    # rollout is about 15 % slower than the one with the airframe's numbers baked in)
    base = ClosedLoop.for_scenario(design, study.scenario, parametric=bool(settings.n_samples), tunable=True)
    rate = np.asarray(base.actuators.rate_limits, dtype=float)  # inf where a command has none
    rates = np.where(np.isfinite(rate) & (rate > 0), rate, REFERENCE_RATE)
    cd = settings.disturbance_rate_bound
    if isinstance(cd, str) and cd == "design":
        cd = None
    elif isinstance(cd, tuple):  # a measured C_d per channel, as tune_design hands it to the workers
        cd = dict(cd)
    problem = TuningProblem(design=design, study=study, names=names, initial=initial, cases=tuple(cases),
                            loops={"base": base}, disturbance_rate_bound=cd, margin=float(settings.margin),
                            weights=settings.weights, rate_limits=rates,
                            cache_dir=None if cache_dir is None else str(cache_dir))
    if not settings.nominal:
        return problem
    return NominalProblem(base=problem, spec=spec, knobs=knobs, source=str(settings.design))


_PROBLEMS: dict = {}


def _problem(settings: TuningSettings, cache_dir) -> TuningProblem:
    key = (settings, None if cache_dir is None else str(cache_dir))
    if key not in _PROBLEMS:
        _PROBLEMS.clear()  # one problem per worker process at a time
        _PROBLEMS[key] = build_problem(settings, cache_dir=cache_dir)
    return _PROBLEMS[key]


def evaluate_gains(args) -> dict:
    """Worker entry point: ``(settings, cache_dir, gains) -> evaluation dict`` (picklable)."""
    settings, cache_dir, gains = args
    return _problem(settings, cache_dir).evaluate(gains)  # no timing in it: the record is deterministic


# ----------------------------------------------------------------------------- outcome
@dataclass
class TuningOutcome:
    """What :func:`tune_design` produced."""

    settings: TuningSettings
    names: tuple[str, ...]
    initial: np.ndarray
    initial_evaluation: dict
    best: np.ndarray | None
    best_evaluation: dict | None
    result: Any
    disturbance_rate: Any
    disturbance_rate_bound: Any
    verification: Any = None
    files: dict = field(default_factory=dict)
    rejected: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.best is not None and self.verification is not None and self.verification.passed


def _measure_cd(problem: TuningProblem, quantile: float = 0.99):
    """C_d that the study produces with the design's own gains (max over the runs)."""
    results = [problem.simulate(problem.initial, case)[0] for case in problem.cases]
    return disturbance_rate(problem.design, results, quantile=quantile)


def tune_design(
    settings: TuningSettings,
    out_dir: str | PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    cache_dir=None,
) -> TuningOutcome:
    """Tune ``settings.design`` in ``settings.study``; write the tuned design and the report.

    Parameters
    ----------
    settings : TuningSettings
    out_dir : path
        Receives ``<design>_tuned.yaml``, ``tune_report.html``, ``tune.json`` and ``state/``
        (the optimiser's, for ``resume``).
    workers : int, optional
        Local worker processes (default: the cores, at most the population).
    scheduler : str, optional
        A Dask scheduler address; its workers must see the design and study files at the
        same paths.
    resume : bool
        Continue the run in ``out_dir/state``.
    progress : bool
        A progress bar with the best value so far.
    """
    t_start = time.perf_counter()
    out = Path(out_dir)
    problem = _problem(settings, cache_dir)  # bad input (say --nominal on hinf) raises before anything is written
    out.mkdir(parents=True, exist_ok=True)
    measured = None
    cd_used = problem.disturbance_rate_bound
    if isinstance(settings.disturbance_rate_bound, str) and settings.disturbance_rate_bound == "measured":
        measured = _measure_cd(problem)
        cd_used = measured.bound_by_channel() if hasattr(measured, "bound_by_channel") else measured.bound
        problem.disturbance_rate_bound = cd_used
        settings = dataclasses.replace(settings, disturbance_rate_bound=_json_cd(cd_used))
        _PROBLEMS.clear()
        _PROBLEMS[(settings, None if cache_dir is None else str(cache_dir))] = problem
    gains = getattr(problem, "base", problem)  # the sliding gains (with --nominal, the knobs follow)
    params = [Parameter(n, v / settings.lower_factor, v * settings.upper_factor, v, log=True)
              for n, v in zip(gains.names, gains.initial, strict=True)]
    params += [Parameter(k.name, k.lower, k.upper, k.value, log=k.log) for k in getattr(problem, "knobs", ())]
    space = SearchSpace(params)
    initial_eval = _jsonable(problem.evaluate(problem.initial, simulate_inadmissible=True))
    n_workers = max(1, int(workers or os.cpu_count() or 1))
    pools = contextlib.ExitStack()
    pool = None
    if not scheduler and n_workers > 1:  # one pool for the whole run: each worker builds its problem once
        pool = pools.enter_context(worker_pool(n_workers))

    def batch(cands: list) -> list:
        items = [(settings, cache_dir, np.asarray(c.values, dtype=float)) for c in cands]
        if scheduler:
            outs = dask_map(evaluate_gains, items, scheduler)
        elif pool is not None:
            outs = local_map(evaluate_gains, items, executor=pool)
        else:
            outs = [evaluate_gains(it) for it in items]
        return [Evaluation(candidate=c, objective=float(o["objective"]), feasible=bool(o["feasible"]),
                           constraints=o["constraints"], info=_jsonable(o)) for c, o in zip(cands, outs, strict=True)]

    bar = tqdm_progress(settings.budget, f"tune {problem.design.name}") if progress else None
    try:
        result = tune(space, batch, seed=settings.seed, budget=settings.budget, popsize=settings.popsize,
                      state_dir=out / "state", resume=resume, progress=bar)
    finally:
        pools.close()
        if bar is not None and hasattr(bar, "close"):
            bar.close()
    ranked = sorted((e for e in result.evaluations if e.feasible and math.isfinite(e.objective)),
                    key=lambda e: e.objective)
    best = best_eval = verification = None
    rejected = []
    for ev in ranked[:10]:  # the best feasible candidate that the whole of verify passes
        values = np.asarray(ev.candidate.values, dtype=float)
        files = write_outputs(problem, settings, values, ev, out, draft=True, cd_used=cd_used, measured=measured)
        tuned = load_design(files["design"], airframe=problem.study.airframe)
        ver = verify(tuned, problem.study.scenario)
        if ver.passed:
            best, best_eval, verification = values, ev, ver
            break
        rejected.append({"values": values.tolist(), "objective": ev.objective,
                         "failed": [c.name for c in ver.checks if c.passed is False]})
    outcome = TuningOutcome(settings=settings, names=problem.names, initial=problem.initial,
                            initial_evaluation=initial_eval, best=best,
                            best_evaluation=None if best_eval is None else best_eval.info, result=result,
                            disturbance_rate=measured, disturbance_rate_bound=cd_used, verification=verification,
                            rejected=rejected)
    outcome.seconds = time.perf_counter() - t_start
    outcome.files = write_outputs(problem, settings, best, best_eval, out, outcome=outcome, cd_used=cd_used,
                                  measured=measured)
    return outcome


def _json_cd(cd):
    if isinstance(cd, dict):
        return tuple(sorted((k, float(v)) for k, v in cd.items()))
    return float(cd)


def _jsonable(o: dict) -> dict:
    def conv(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        return v

    return conv(o)
