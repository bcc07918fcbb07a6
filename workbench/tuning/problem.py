"""The tuning problem of one design in one study: its gains, constraints and objective.

A candidate is a vector of the design's sliding-law gains (:func:`workbench.tuning.admissible.gain_layout`:
alpha and beta of the second-order law, Eq. (23); rho and epsilon of the boundary layer,
Sec. 4.1.5). It is judged in three steps, cheapest first, and stops at the first that fails:

1. **Analytic admissibility, no simulation** (:func:`~workbench.tuning.admissible.admissibility`):
   Theorem 1 with the disturbance-rate bound C_d and a margin, the discrete layer loop gain.
   A candidate that fails is rejected without being simulated.
2. **Simulation** of the study's nominal scenario and of ``n_samples`` Monte Carlo draws of its
   perturbations (:func:`workbench.campaign.sampling.draw_sample`: model uncertainty, wind
   seed, airframe factors, sensor draws), each in the one compiled closed loop that takes the
   gains and the plant's numbers as runtime inputs (``ClosedLoop(parametric=True,
   tunable=True)``): no candidate triggers a compilation. Every run must not diverge and must
   have ``actuation`` = ``ok`` (docs/actuation.md); otherwise the candidate is infeasible, with
   a violation graded by how far the run is from that (:func:`run_violation`), and a
   candidate stopped in step 1 ranks behind every simulated one (constraint ``stages not
   reached``): the search mends the gains' admissibility first, then the runs.
3. The **objective** (to minimise), the mean over the scenarios of

       J = e_P + w_psi e_psi + w_u sum_j rms_rate_j / R_j

   with e_P the windowed RMS position error (m; ``Metrics.rms_position_error_window``),
   e_psi the windowed RMS yaw error (rad) and the actuator-usage penalty: the windowed RMS
   command rate of each command j over its rate limit R_j (the airframe's servo rate limit,
   else :data:`REFERENCE_RATE`). Defaults ``w_psi`` = 1 m/rad, ``w_u`` = 1e-3 m
   (:class:`Weights`): the penalty breaks ties between equally accurate gains in favour of
   the calmer actuators and is small against centimetres of error.

With ``--nominal`` (:mod:`workbench.tuning.nominal`) a candidate also moves the nominal design
(poles, LQR weights): its :class:`TuningProblem` has that design and a ``gate``, the whole of
``verify`` on the candidate, run between steps 1 and 2 (stage ``verify``), and simulates in the
one loop of the design structure, whose ``gains`` also carry the law's matrices
(``Controller.with_runtime_matrices``; ``loop_gains``): no candidate compiles either.

The sampled-loop stability and margins of the realism issue (``verify``'s loop checks) do not
depend on the second-order law's gains: its sign-law states are removed from the
linearisation at hover (:meth:`workbench.simulation.linear.LoopLinearization.without`), so they
are checked once, on the tuned design, with the whole of ``verify`` before it is written.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..campaign.worker import loop_structure, with_sensors
from ..simulation import compute_metrics
from ..simulation.metrics import CHATTERING_HIGH_FREQUENCY, SATURATED_FRACTION
from .admissible import admissibility

__all__ = ["REFERENCE_RATE", "ScenarioCase", "TuningProblem", "Weights", "objective_terms"]

#: rad/s: the rate a command's RMS rate is measured against when it has no rate limit.
REFERENCE_RATE = 10.0


@dataclass(frozen=True)
class Weights:
    """Weights of the objective (module docstring)."""

    yaw: float = 1.0  # m per rad
    actuation: float = 1e-3  # m

    def __post_init__(self):
        for name in ("yaw", "actuation"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"tuning weight {name}: expected a finite number >= 0, found {v!r}")


@dataclass(frozen=True)
class ScenarioCase:
    """One scenario the objective averages over: the nominal one, or a Monte Carlo draw."""

    label: str
    scenario: Any
    plant: np.ndarray | None = None
    sample_id: int | None = None


def objective_terms(result, metrics, weights: Weights, rate_limits) -> dict[str, float]:
    """The terms of J for one run (module docstring): ``e_P``, ``e_psi``, ``usage``, ``J``."""
    t = np.asarray(result.t)
    n = result.valid_samples
    window = t[:n] >= metrics.window_start - 1e-12
    ey = np.asarray(result.yaw_error)[:n][window]
    e_psi = float(np.sqrt(np.mean(ey**2))) if ey.size else math.nan
    e_p = float(metrics.rms_position_error_window)
    rates = np.asarray(metrics.rms_rate, dtype=float)
    usage = float(np.sum(rates / rate_limits))
    return {"e_P": e_p, "e_psi": e_psi, "usage": usage,
            "J": e_p + weights.yaw * e_psi + weights.actuation * usage}


@dataclass
class TuningProblem:
    """What one evaluation needs: the design, its gain layout, the loops and the scenarios.

    Build it with :func:`workbench.tuning.run.build_problem`; it is built once per process
    (the compiled loop is loaded from the build cache) and evaluates any number of gains.
    """

    design: Any
    study: Any
    names: tuple[str, ...]
    initial: np.ndarray
    cases: tuple[ScenarioCase, ...]
    loops: dict
    disturbance_rate_bound: Any
    margin: float
    weights: Weights
    rate_limits: np.ndarray
    cache_dir: str | None = None
    #: ``--nominal`` (:mod:`workbench.tuning.nominal`): ``gate(gains) -> {constraint: violation}``, run
    #: after the analytic checks and before any simulation (the whole of verify on the candidate's
    #: design); a non-empty mapping makes the candidate infeasible at stage ``verify``.
    gate: Any = None
    #: ``--nominal``: ``loop_gains(gains) -> the loop's gains input`` (the sliding gains and the
    #: candidate design's law matrices, ``Controller.values_for``); None: ``gains`` itself.
    loop_gains: Any = None
    simulated: int = field(default=0, init=False)

    def admissibility(self, gains):
        return admissibility(self.design, np.asarray(gains, dtype=float),
                             disturbance_rate_bound=self.disturbance_rate_bound, margin=self.margin)

    def loop_for(self, case: ScenarioCase):
        base = self.loops["base"]
        sensors = case.scenario.sensors
        key = loop_structure(sensors)
        if key not in self.loops:
            fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(type(base)) if f.init}
            self.loops[key] = type(base)(**(fields | {"sensors": sensors}))
        return with_sensors(self.loops[key], sensors)

    def simulate(self, gains, case: ScenarioCase):
        """One run of ``case`` with ``gains``: ``(SimResult, Metrics)``."""
        loop = self.loop_for(case)
        self.simulated += 1
        gains = np.asarray(gains, dtype=float)
        if self.loop_gains is not None:
            gains = np.asarray(self.loop_gains(gains), dtype=float)
        res = loop.run(case.scenario, cache_dir=self.cache_dir, keep_controller_state=False,
                       design_name=self.design.name, plant=case.plant, gains=gains)
        return res, compute_metrics(res, window_start=self.study.window_start)

    def evaluate(self, gains, *, simulate_inadmissible: bool = False) -> dict[str, Any]:
        """Judge ``gains`` (module docstring): a plain dict (picklable, JSON-able).

        ``simulate_inadmissible`` runs the scenarios even when the analytic check fails
        (for the "before" column of the report: the paper's gains violate Theorem 1);
        the candidate stays infeasible.

        Keys: ``feasible``, ``objective`` (mean J, inf when infeasible), ``stage`` at which it
        was decided (``admissibility``, ``simulation``, ``done``), ``constraints`` (name ->
        violation, 0 when satisfied), ``terms`` (mean e_P, e_psi, usage) and ``runs``
        (per scenario: label, J, actuation, diverged). With a ``gate`` the stage ``verify``
        comes between ``admissibility`` and ``simulation``.
        """
        gains = np.asarray(gains, dtype=float)
        adm = self.admissibility(gains)
        constraints = {c.name: (0.0 if c.passed else float(_violation(c))) for c in adm.checks}
        if not adm.ok and not simulate_inadmissible:
            # ranked behind every simulated candidate (their run violations add up to at most
            # 2 per scenario, run_violation): the search first makes the gains admissible
            constraints["stages not reached"] = 2.0 * len(self.cases) + 1.0
            return {"feasible": False, "objective": math.inf, "stage": "admissibility", "constraints": constraints,
                    "violation": float(adm.worst_violation) + constraints["stages not reached"], "terms": {}, "runs": []}
        gated = {} if self.gate is None else dict(self.gate(gains))
        constraints.update(gated)
        if gated and not simulate_inadmissible:
            return {"feasible": False, "objective": math.inf, "stage": "verify", "constraints": constraints,
                    "violation": float(sum(gated.values())), "terms": {}, "runs": []}
        runs, terms = [], []
        violation = float(sum(gated.values()))
        for case in self.cases:
            res, m = self.simulate(gains, case)
            t = objective_terms(res, m, self.weights, self.rate_limits)
            ok_run = (not m.diverged) and m.actuation == "ok" and math.isfinite(t["J"])
            runs.append({"label": case.label, "J": t["J"], "e_P": t["e_P"], "actuation": m.actuation,
                         "diverged": bool(m.diverged), "detail": m.actuation_detail if m.actuation != "ok" else ""})
            terms.append(t)
            if m.diverged:
                v = run_violation(m, case.scenario.duration)
                constraints[f"{case.label}: diverged"] = v
                violation += v
            elif m.actuation != "ok":
                v = run_violation(m, case.scenario.duration)
                constraints[f"{case.label}: actuation {m.actuation}"] = v
                violation += v
            if not ok_run and not simulate_inadmissible:
                return {"feasible": False, "objective": math.inf, "stage": "simulation", "constraints": constraints,
                        "violation": violation, "terms": _mean_terms(terms), "runs": runs}
        mean = _mean_terms(terms)
        if not adm.ok or violation > 0:
            stage = "admissibility" if not adm.ok else ("verify" if gated else "simulation")
            return {"feasible": False, "objective": math.inf, "stage": stage,
                    "constraints": constraints, "violation": float(adm.worst_violation) + violation, "terms": mean,
                    "runs": runs}
        return {"feasible": True, "objective": mean["J"], "stage": "done", "constraints": constraints,
                "violation": 0.0, "terms": mean, "runs": runs}


def run_violation(metrics, duration: float) -> float:
    """How far a run is from the hard constraints of step 2, graded, so that the optimiser's
    ranking of infeasible candidates (``worst + 1 + violation``) leads it towards feasible
    ones instead of seeing a plateau:

    * diverged: ``1 + (1 - t_div / duration)``, in (1, 2]: worse than any run that flew the
      whole scenario, and the earlier the worse;
    * ``saturated``: the largest fraction of the window a command spends at an amplitude or
      a rate limit, less the verdict's threshold (``SATURATED_FRACTION``), in (0, 1);
    * ``chattering``: the largest share of a command's variance above its cut-off, less the
      threshold (``CHATTERING_HIGH_FREQUENCY``), in (0, 1);
    * 0 for a run that diverged not and whose actuation is ``ok``.

    Each is at least 1e-3 where the constraint fails (a failure is never free).
    """
    if metrics.diverged:
        t = metrics.divergence_time
        early = 1.0 if t is None or not math.isfinite(t) or duration <= 0 else min(1.0, max(0.0, 1.0 - t / duration))
        return 1.0 + max(early, 1e-3)
    if metrics.actuation == "saturated":
        limit = max(max(metrics.at_amplitude_limit), max(metrics.at_rate_limit))
        return float(min(1.0, max(1e-3, limit - SATURATED_FRACTION)))
    if metrics.actuation == "chattering":
        return float(min(1.0, max(1e-3, max(metrics.high_frequency_power) - CHATTERING_HIGH_FREQUENCY)))
    return 0.0


def _violation(check) -> float:
    v = getattr(check, "violation", None)
    if v is not None:
        return float(v)
    return 1.0


def _mean_terms(terms: list[dict]) -> dict[str, float]:
    if not terms:
        return {}
    return {k: float(np.mean([t[k] for t in terms])) for k in terms[0]}
