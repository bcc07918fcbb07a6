"""The error of a single-precision controller against the double one, measured twice.

A flight computer with a single-precision FPU only (Cortex-M4F) runs the generated C in
``float`` (``workbench codegen --precision single``). Its commands differ from those of the
double controller the workbench designed, verified and simulated. The difference is measured,
not estimated, in the study the design was judged in:

* **replay** (open loop, over :data:`REALISATIONS` wind realisations): the inputs the
  controller saw in a host run of the study
  (:func:`workbench.codegen.vectors.record_vectors`), fed to the compiled single library
  from its initial state; ``max |du|`` per command against the CasADi Function in double on
  the same inputs. This isolates the arithmetic: both see the same measurements.
* **input rounding alone**: the double Function replayed on the same inputs rounded to
  float (what the single library receives), ``max |du|`` against the double replay. When
  this is of the order of the replay's error, the error is the law's sensitivity to a
  float-sized change of its inputs (a sliding-mode law switches on the sign of its sliding
  variable), not rounding accumulated in the law's arithmetic or in its integral states,
  and carrying those in double would not remove it.
* **closed loop** (software in the loop): the simulator's loop run with the compiled single
  library as its controller (:class:`SilController`, one C call per sample), against the
  same loop with the CasADi Function; ``max |du|`` per command along the two runs, and the
  change of the windowed RMS position error (the study's tracking metric).

:class:`PrecisionReport` carries both, and the bound the generated README states: per
command, :data:`BOUND_FACTOR` times the larger of the two measured maxima, rounded up to two
significant digits (a stated bound, not the measurement itself: a test checks that it holds
on inputs it was not measured on).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from .. import signals as sig
from ..errors import CodegenError
from ..simulation import ClosedLoop, compute_metrics
from .binding import load_c
from .build import build_c
from .emit import generate_c
from .vectors import record_vectors, replay

__all__ = ["BOUND_FACTOR", "REALISATIONS", "PrecisionReport", "SilController", "measure_precision", "replay_c"]

#: The stated bound per command is this factor times the measured maximum (rounded up).
BOUND_FACTOR = 4.0
#: Wind realisations of the replay (the scenario's seed and the next ones): one run's maximum
#: is not a bound (measured: pp_ism's pedal error varies 6x between two seeds).
REALISATIONS = 3


def _round_up(v: float) -> float:
    """``v`` rounded up to two significant digits (0 stays 0)."""
    if not v > 0:
        return 0.0
    e = math.floor(math.log10(v)) - 1
    return math.ceil(v / 10.0**e) * 10.0**e


class SilController:
    """A compiled C controller shaped like a Controller for the simulator's ``ClosedLoop``.

    ``step`` is the library's :meth:`~workbench.codegen.binding.CompiledController.casadi_function`
    (a CasADi Callback: one ctypes call of ``<name>_step`` per sample), so the loop runs with
    the ``python`` backend and the MX step (``expand=False``). Keep the object alive while the
    loop is used.
    """

    def __init__(self, compiled, controller):
        self.name = controller.name
        self.n_state = controller.n_state
        self.sample_time = controller.sample_time
        self.state_names = controller.state_names
        self.aux_names = controller.aux_names
        self._compiled = compiled
        self.step = compiled.casadi_function()

    def initial_state(self):
        return self._compiled.initial_state()


def replay_c(compiled, meas: np.ndarray, ref: np.ndarray):
    """The compiled controller over recorded inputs, from its ``<name>_init`` state.

    Returns ``(u (N, 4), state (N + 1, n_state), status (N,))``, ``u`` NaN where the status
    is not 0 (the C then writes nothing and the state is held), as
    :func:`workbench.codegen.vectors.replay` does for the CasADi Function.
    """
    n = meas.shape[0]
    x = compiled.initial_state()
    U = np.full((n, len(sig.COMMAND.names)), np.nan)
    X = np.empty((n + 1, x.size))
    S = np.zeros(n, dtype=int)
    X[0] = x
    for k in range(n):
        r = compiled.step(x, meas[k], ref[k])
        S[k] = r.status
        if r.status == 0:
            U[k] = r.u_c
            x = r.state_next
        X[k + 1] = x
    return U, X, S


@dataclass(frozen=True)
class PrecisionReport:
    """Single against double, measured on one design in one scenario (module docstring).

    Attributes
    ----------
    design : str
    scenario : str
        What the measurement ran (stated in the README).
    n_samples : int
    replay_max_du : ndarray (4,)
        Max |u_single - u_double| per command on the replayed inputs, rad, over the wind
        realisations ``replay_seeds``.
    replay_status_mismatches : int
        Samples where the two status codes differ on the replay.
    input_rounding_max_du : ndarray (4,) or None
        Max |du| of the double Function on the inputs rounded to float (module docstring).
    closed_loop_max_du : ndarray (4,) or None
        The same along the software-in-the-loop run (None when not run).
    rms_double, rms_single : float or None
        Windowed RMS position error of the loop with the double Function and with the
        single library, m.
    diverged_double, diverged_single : bool
    bound : ndarray (4,)
        The stated bound per command (:data:`BOUND_FACTOR`, rounded up).
    """

    design: str
    scenario: str
    n_samples: int
    replay_max_du: np.ndarray
    replay_status_mismatches: int
    input_rounding_max_du: np.ndarray | None = None
    closed_loop_max_du: np.ndarray | None = None
    rms_double: float | None = None
    rms_single: float | None = None
    diverged_double: bool = False
    diverged_single: bool = False
    bound: np.ndarray = field(default=None)
    replay_seeds: tuple[int, ...] = ()

    @property
    def delta_rms(self) -> float | None:
        """``rms_single - rms_double`` (m), None without the closed loop."""
        if self.rms_double is None or self.rms_single is None:
            return None
        return self.rms_single - self.rms_double

    def to_dict(self) -> dict:
        names = list(sig.COMMAND.names)

        def per(v):
            return None if v is None else {n: float(x) for n, x in zip(names, v, strict=True)}

        return {
            "design": self.design, "scenario": self.scenario, "n_samples": self.n_samples,
            "replay_max_du": per(self.replay_max_du), "replay_status_mismatches": self.replay_status_mismatches,
            "input_rounding_max_du": per(self.input_rounding_max_du),
            "closed_loop_max_du": per(self.closed_loop_max_du),
            "rms_double": self.rms_double, "rms_single": self.rms_single, "delta_rms": self.delta_rms,
            "diverged_double": self.diverged_double, "diverged_single": self.diverged_single,
            "bound": per(self.bound), "bound_factor": BOUND_FACTOR, "replay_seeds": list(self.replay_seeds),
        }

    def to_text(self) -> str:
        names = sig.COMMAND.names
        seeds = f", wind seeds {', '.join(map(str, self.replay_seeds))}" if self.replay_seeds else ""
        lines = [f"single vs double precision: {self.design}, {self.scenario}, {self.n_samples} samples{seeds}"]
        lines.append("  replay max |du| (rad): " + ", ".join(f"{n} {v:.3g}" for n, v in zip(names, self.replay_max_du)))
        if self.input_rounding_max_du is not None:
            lines.append("  double law on float-rounded inputs, max |du| (rad): "
                         + ", ".join(f"{n} {v:.3g}" for n, v in zip(names, self.input_rounding_max_du)))
        if self.closed_loop_max_du is not None:
            lines.append("  closed-loop max |du| (rad): "
                         + ", ".join(f"{n} {v:.3g}" for n, v in zip(names, self.closed_loop_max_du)))
            lines.append(f"  RMS position error: double {self.rms_double:.6g} m, single {self.rms_single:.6g} m "
                         f"(change {self.delta_rms:+.3g} m)")
        lines.append("  stated bound (rad): " + ", ".join(f"{n} {v:.2g}" for n, v in zip(names, self.bound)))
        return "\n".join(lines)


def _max_du(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    both = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if not both.any():
        return np.zeros(a.shape[1])
    return np.max(np.abs(a[both] - b[both]), axis=0)


def measure_precision(
    design,
    scenario,
    *,
    single_library=None,
    closed_loop: bool = True,
    window_start: float | None = None,
    n_samples: int | None = None,
    cache_dir: str | PathLike[str] | None = None,
    label: str = "",
    realisations: int = REALISATIONS,
) -> PrecisionReport:
    """Measure the single-precision C controller of ``design`` against its double Function.

    Parameters
    ----------
    design : Design
    scenario : Scenario
        The study's scenario (sensors included).
    single_library : CompiledController, optional
        The loaded single library (:func:`~workbench.codegen.load_c`); default: generated
        and built in a temporary directory.
    closed_loop : bool
        Also run the software-in-the-loop comparison (30 s of the paper scenario: about
        10 s per design on this machine's cores).
    window_start : float, optional
        Window of the RMS metric (the study's).
    n_samples : int, optional
        Shorten the replay (the closed loop always runs the whole scenario).
    cache_dir : path, optional
        Build cache of the host runs.
    label : str
        The scenario as stated in the report.
    realisations : int
        Wind realisations of the replay: the scenario's seed and the next ones (seed + 1,
        ...). The closed loop and the input-rounding replay run the scenario's own seed.

    Raises
    ------
    CodegenError
        The library is not single precision, or cannot be built.
    """
    tmp = None
    if single_library is None:
        tmp = tempfile.TemporaryDirectory(prefix="workbench_single_")
        generate_c(design, Path(tmp.name) / design.name, precision="single")
        single_library = load_c(build_c(Path(tmp.name) / design.name))
    try:
        if single_library.description.get("precision") != "single":
            raise CodegenError(f"expected a single-precision library, got {single_library.description.get('precision')!r}")
        vec = record_vectors(design, scenario, n_samples=n_samples, cache_dir=cache_dir)
        u_c, _, s_c = replay_c(single_library, vec.meas, vec.ref)
        replay_du = _max_du(u_c, vec.u)
        mismatches = int(np.sum(s_c != vec.status))
        seeds = [int(scenario.seed)]
        for k in range(1, int(realisations)):  # further wind realisations: the bound is not one run's
            other = dataclasses.replace(scenario, seed=int(scenario.seed) + k)
            v = record_vectors(design, other, n_samples=n_samples, cache_dir=cache_dir)
            u_k, _, s_k = replay_c(single_library, v.meas, v.ref)
            replay_du = np.maximum(replay_du, _max_du(u_k, v.u))
            mismatches += int(np.sum(s_k != v.status))
            seeds.append(int(other.seed))
        ctrl = design.controller
        u_r, _, _ = replay(ctrl.step, ctrl.initial_state(), vec.meas.astype(np.float32).astype(float),
                           vec.ref.astype(np.float32).astype(float))
        rounding_du = _max_du(u_r, vec.u)
        cl_du = rms_d = rms_s = None
        div_d = div_s = False
        if closed_loop:
            ref_loop = ClosedLoop.for_scenario(design, scenario)
            sil = SilController(single_library, design.controller)
            sil_loop = ClosedLoop(
                controller=sil, airframe=ref_loop.airframe, disturbance=ref_loop.disturbance,
                flapping=ref_loop.flapping, substeps=ref_loop.substeps, divergence_bound=ref_loop.divergence_bound,
                actuators=ref_loop.actuators, sensors=ref_loop.sensors, excited=ref_loop.excited,
            )
            sim = ref_loop.run(scenario, cache_dir=cache_dir, design_name=design.name)
            sil_res = sil_loop.run(scenario, backend="python", expand=False, design_name=design.name)
            m = min(sim.n_steps, sil_res.n_steps)
            cl_du = _max_du(sil_res.u[:m], sim.u[:m])
            div_d, div_s = bool(sim.diverged), bool(sil_res.diverged)
            rms_d = float(compute_metrics(sim, window_start=window_start).rms_position_error)
            rms_s = float(compute_metrics(sil_res, window_start=window_start).rms_position_error)
        worst = replay_du if cl_du is None else np.maximum(replay_du, cl_du)
        bound = np.array([_round_up(BOUND_FACTOR * float(v)) for v in worst])
        return PrecisionReport(
            design=design.name, scenario=label or "the study's scenario", n_samples=vec.n_samples, replay_seeds=tuple(seeds),
            replay_max_du=replay_du, replay_status_mismatches=mismatches, input_rounding_max_du=rounding_du,
            closed_loop_max_du=cl_du,
            rms_double=rms_d, rms_single=rms_s, diverged_double=div_d, diverged_single=div_s, bound=bound,
        )
    finally:
        if tmp is not None:
            tmp.cleanup()
