"""Closed-loop simulation of a design on the nonlinear helicopter, compiled for speed.

The loop of Sec. 4 of Jiang, Lin & Song (2019):

* **plant**: the rigid body of Eqs. (1)-(11) with the flapping / servo lag of Eq. (38)
  (:attr:`Scenario.flapping`, on by default) and the lumped disturbances of Eq. (37),
  ``[F_Delta; M_Delta] = Delta [V; Theta; omega] + B_wind d_wind``, turned into
  ``Delta_F = R F_Delta / m`` and ``Delta_M = J^-1 M_Delta`` (Eqs. 10-11) by
  :class:`~workbench.disturbances.LumpedDisturbance`. The disturbance depends on the state,
  so it is re-evaluated at every Runge-Kutta stage;
* **integration**: classical fixed-step RK4 with ``substeps`` steps of ``h = Ts/substeps``
  per controller sample (default ``substeps = 1``: RK4 at the controller's 1 ms);
* **controller**: :attr:`workbench.controllers.Controller.step`, called once per sample
  ``t_k = k Ts`` on the measured rigid-body state ``x_k[:12]`` and the reference
  ``ref(t_k)`` (Eq. 39 or another :mod:`workbench.references` trajectory), its command
  ``u_c`` held constant over ``[t_k, t_k+1)`` (zero-order hold);
* **wind**: one sample ``d_wind(t_k)`` of :class:`~workbench.disturbances.WindModel` per
  controller period, held over the period like ``u_c`` (the wind's correlation time,
  3.2 s, is 3200 periods);
* **Assumption 6** (|phi|, |theta| < pi/2) and the other validity conditions are
  monitored at every sample (see *Divergence*).

The closed-loop step
--------------------
:attr:`ClosedLoop.step` is one CasADi Function over ``MX`` that calls the SX Functions of
the plant, the disturbance and the controller::

    step(x[nx], ctrl_state[n_c], ref[18], wind[2])
        -> (x_next[nx], ctrl_state_next[n_c], u_c[4], aux[n_aux], status, health)

``status`` is the controller's (0 ok, 1 T_m too small, 2 attitude singular); ``health`` is
the simulator's verdict on sample k (:data:`HEALTH_CODES`). :attr:`ClosedLoop.step_expanded`
is the same Function expanded to SX (fewer operations; the default for rollouts).

Rollout
-------
``step.mapaccum(M)`` (the first two inputs are the accumulators) evaluates ``M`` samples;
the horizon of ``N`` samples is covered by ``ceil(N/M)`` calls of that one Function
(:data:`DEFAULT_CHUNK` = 1000 samples per call, the last call padded and cut). Why not
``mapaccum(N)`` over the whole horizon: in CasADi 3.8 ``mapaccum`` builds a tower of nested
unrolled loops of at most ``base = 10`` iterations, so its generated C grows with
``log10 N`` (measured for PP + output ISM: 90 kB at N = 1000, 107 kB at N = 30000; a
single step is 55 kB) and embeds a zero array of N columns. With a fixed chunk the generated C does not depend on N at all (same bytes,
same cache key for every duration). ``chunk=None`` gives the whole-horizon
``mapaccum(N)`` anyway.

Backends (:data:`BACKENDS`):

* ``"compiled"`` (default): the chunk Function generated to C, compiled by
  ``gcc -O2 -shared -fPIC`` and loaded by :func:`casadi.external`, cached by the SHA-256
  of the C source (:mod:`workbench.cache`); called through
  :meth:`casadi.Function.buffer` on NumPy arrays (the inputs are padded to whole
  chunks once; outputs are written in place);
* ``"vm"``: the same chunk Function evaluated by CasADi's virtual machine;
* ``"python"``: a plain Python loop calling the (same) step Function once per sample.

Divergence
----------
The run is *diverged* at the first sample ``t_k`` at which (checked in this order, the
``health`` code in brackets)

1. the plant state is not finite [1];
2. the position error ``||P_k - P_d(t_k)||`` exceeds :attr:`Scenario.divergence_bound`
   (default 100 m) [2];
3. the attitude leaves Assumption 6, ``max(|phi|, |theta|) >= pi/2`` [3];
4. the controller's status is not 0 (its T_m <= 5 % m g, or |cos phi| or |cos theta| <
   1e-3; :mod:`workbench.controllers`) [4];
5. the plant's thrust ``T_m = m (g - Z_w w - Z_col delta_col)`` at the command is <= 0 [5].

A compiled rollout cannot stop early, so the step Function *freezes* instead: when
``health != 0`` at sample k, ``x_next = x_k`` and ``ctrl_state_next = ctrl_state_k``
(``casadi.if_else``, which selects without multiplying, so a NaN in the discarded branch
does not leak). The frozen trajectory is harmless; :class:`SimResult` reports the first
unhealthy sample (or the final state, checked after the rollout), and sets everything
after it to NaN (``x[k+1:]``, ``controller_state[k+1:]``, ``u[k:]``, ``aux[k:]``;
``status[k+1:] = -1``). Nothing is raised: a diverged run is a result.
"""

from __future__ import annotations

import csv
import json
import math
import numbers
import time
from dataclasses import dataclass, field
from functools import cached_property
from os import PathLike
from typing import Any

import casadi as ca
import numpy as np

from .airframe import Airframe
from .cache import CompiledFunction, compile_function
from .controllers import (
    COS_MIN,
    STATUS_ATTITUDE,
    STATUS_THRUST,
    T_MIN_FRACTION,
    Controller,
)
from .disturbances import N_DISTURBANCE_PARAMETERS, LumpedDisturbance, WindModel, lumped_disturbance_parametric
from .errors import SimulationError
from .linearization import REF_SIZE, FeedbackLinearization
from .model import COMMAND_NAMES, PARAMETER_NAMES, HeliModel, airframe_parameters, unpack_parameters

__all__ = [
    "BACKENDS",
    "DEFAULT_CHUNK",
    "HEALTH_ATTITUDE",
    "HEALTH_CODES",
    "HEALTH_CONTROLLER",
    "HEALTH_NONFINITE",
    "HEALTH_OK",
    "HEALTH_POSITION",
    "HEALTH_THRUST",
    "REF_NAMES",
    "UNCERTAINTIES",
    "ClosedLoop",
    "Scenario",
    "SimResult",
    "reference_samples",
    "simulate",
]

BACKENDS = ("compiled", "vm", "python")
#: Samples per call of the rolled-out Function (1 s at Ts = 1 ms).
DEFAULT_CHUNK = 1000
UNCERTAINTIES = ("paper", "random", "none")

HEALTH_OK = 0
HEALTH_NONFINITE = 1
HEALTH_POSITION = 2
HEALTH_ATTITUDE = 3
HEALTH_CONTROLLER = 4
HEALTH_THRUST = 5
HEALTH_CODES = {
    HEALTH_OK: "ok",
    HEALTH_NONFINITE: "non-finite plant state",
    HEALTH_POSITION: "position error above the divergence bound",
    HEALTH_ATTITUDE: "attitude left Assumption 6 (|phi|, |theta| < pi/2)",
    HEALTH_CONTROLLER: "controller status != 0",
    HEALTH_THRUST: "plant thrust T_m <= 0",
}

#: Column names of the reference vector ``ref`` (18), :mod:`workbench.linearization`.
REF_NAMES: tuple[str, ...] = tuple(
    [f"ref_{'d' * k if k < 3 else f'd{k}'}{a}" for k in range(5) for a in "xyz"]
    + ["ref_psi", "ref_dpsi", "ref_ddpsi"]
)


def _int(value, what: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise SimulationError(f"{what}: expected an integer >= {minimum}, found {value!r}")
    return int(value)


def _pos(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) \
            or not value > 0:
        raise SimulationError(f"{what}: expected a finite positive number, found {value!r}")
    return float(value)


# =============================================================================== scenario
def whole_samples(duration: float, sample_time: float) -> int | None:
    """``duration / sample_time`` when it is a whole number >= 1 (to 1e-9), else None."""
    n = round(duration / sample_time)
    if n < 1 or abs(n * sample_time - duration) > 1e-9 * max(1.0, duration):
        return None
    return int(n)


@dataclass(frozen=True)
class Scenario:
    """What is simulated: reference, disturbances, wind, horizon and plant settings.

    Parameters
    ----------
    reference : Reference
        A :mod:`workbench.references` trajectory (``.function()``: t -> ref (18)); default
        Eq. (39), :func:`~workbench.references.figure_eight`.
    duration : float
        Final time, s (default 30 s: take-off plus one 23 s figure-8; NOTES.md). Must be a
        whole number of sample times.
    sample_time : float or None
        Controller sample time Ts, s. ``None`` (default): the design's own. Otherwise it
        must equal the design's (the law's discrete-time gains are built for it): a
        mismatch is a :class:`~workbench.errors.SimulationError`, never a silent resample.
    substeps : int
        RK4 steps per controller sample (plant step ``h = Ts / substeps``), default 1.
    flapping : bool
        Include the flapping / servo lag of Eq. (38) in the plant (default True).
    uncertainty : {"paper", "random", "none"} or 6x9 array
        ``Delta`` of Eq. (37): the printed matrix, a random one (entries uniform on
        (-0.5, 0.5), seeded by ``uncertainty_seed``), zero, or an explicit matrix.
        ``B_wind`` is the paper's in every case except ``"none"`` (no lumped disturbance
        at all: Delta = 0 and B_wind = 0).
    uncertainty_seed : int
        Seed of the ``"random"`` Delta.
    wind : WindModel
        The wind of Sec. 4 (default: mean (5, 5) m/s, tau_c = 3.2 s, sigma = 20 ft/s,
        rho = 1/2, exact discretisation).
    seed : int
        Seed of the wind samples (stated in every result).
    divergence_bound : float
        Position error, m, above which the run is declared diverged (default 100 m).
    """

    reference: Any = None
    duration: float = 30.0
    sample_time: float | None = None
    substeps: int = 1
    flapping: bool = True
    uncertainty: Any = "paper"
    uncertainty_seed: int = 0
    wind: WindModel = field(default_factory=WindModel)
    seed: int = 0
    divergence_bound: float = 100.0

    def __post_init__(self):
        if self.reference is None:
            from .references import figure_eight

            object.__setattr__(self, "reference", figure_eight())
        if not callable(getattr(self.reference, "function", None)):
            raise SimulationError(
                f"reference: expected a workbench.references trajectory with .function(), "
                f"found {type(self.reference).__name__}"
            )
        object.__setattr__(self, "duration", _pos(self.duration, "duration"))
        if self.sample_time is not None:
            object.__setattr__(self, "sample_time", _pos(self.sample_time, "sample_time"))
        object.__setattr__(self, "substeps", _int(self.substeps, "substeps", 1))
        if not isinstance(self.flapping, bool):
            raise SimulationError(f"flapping: expected true or false, found {self.flapping!r}")
        unc = self.uncertainty
        if isinstance(unc, str):
            if unc not in UNCERTAINTIES:
                raise SimulationError(
                    f"uncertainty: expected one of {', '.join(UNCERTAINTIES)} or a 6x9 matrix, "
                    f"found {unc!r}"
                )
        else:
            arr = np.asarray(unc, dtype=float)
            if arr.shape != (6, 9) or not np.all(np.isfinite(arr)):
                raise SimulationError(f"uncertainty: expected a finite 6x9 matrix, found shape {arr.shape}")
            object.__setattr__(self, "uncertainty", tuple(tuple(float(v) for v in row) for row in arr))
        object.__setattr__(self, "uncertainty_seed", _int(self.uncertainty_seed, "uncertainty_seed", 0))
        if not isinstance(self.wind, WindModel):
            raise SimulationError(f"wind: expected a WindModel, found {type(self.wind).__name__}")
        object.__setattr__(self, "seed", _int(self.seed, "seed", 0))
        object.__setattr__(self, "divergence_bound", _pos(self.divergence_bound, "divergence_bound"))

    # ------------------------------------------------------------------ helpers
    def lumped(self, airframe: Airframe) -> LumpedDisturbance:
        """The lumped disturbance of Eq. (37) for ``airframe``."""
        unc = self.uncertainty
        if unc == "paper":
            return LumpedDisturbance.paper(airframe)
        if unc == "none":
            return LumpedDisturbance.none(airframe)
        if unc == "random":
            return LumpedDisturbance.random(airframe, self.uncertainty_seed)
        from .disturbances import B_WIND_UNIT

        return LumpedDisturbance(np.asarray(unc), airframe.mass * B_WIND_UNIT, airframe)

    def resolve_sample_time(self, design_sample_time: float) -> float:
        """The sample time to use with a design of sample time ``design_sample_time``.

        Raises
        ------
        SimulationError
            If this scenario fixes a different sample time.
        """
        Ts = float(design_sample_time)
        if self.sample_time is not None and not math.isclose(self.sample_time, Ts, rel_tol=1e-12):
            raise SimulationError(
                f"the scenario's sample time {self.sample_time:g} s differs from the design's "
                f"{Ts:g} s; the design's discrete-time law is built for its own Ts"
            )
        return Ts

    def n_steps(self, sample_time: float) -> int:
        """Number of controller samples ``N = duration / Ts`` (must be a whole number)."""
        n = whole_samples(self.duration, sample_time)
        if n is None:
            raise SimulationError(
                f"duration {self.duration:g} s is not a whole number of sample times "
                f"Ts = {sample_time:g} s"
            )
        return n

    def settings(self) -> dict:
        """The scenario as plain data (stated with every result)."""
        ref = self.reference
        ref_info = ref.summary() if callable(getattr(ref, "summary", None)) else {"name": getattr(ref, "name", "?")}
        unc = self.uncertainty if isinstance(self.uncertainty, str) else "matrix"
        out = {
            "duration": self.duration,
            "sample_time": self.sample_time,
            "substeps": self.substeps,
            "integrator": "rk4",
            "flapping": self.flapping,
            "uncertainty": unc,
            "uncertainty_seed": self.uncertainty_seed if unc == "random" else None,
            "wind": self.wind.settings() | {"held": "zero-order hold over each controller period"},
            "seed": self.seed,
            "divergence_bound": self.divergence_bound,
            "reference": ref_info,
            "initial_state": "hover trim at the origin (T_m = m g, T_m' = 0)",
        }
        if unc == "matrix":
            out["uncertainty_matrix"] = [list(r) for r in self.uncertainty]
        return out


# =============================================================================== result
@dataclass(frozen=True, eq=False)
class SimResult:
    """One closed-loop run, sampled at the controller's sample times.

    Attributes
    ----------
    design : str
        Design name.
    t : ndarray (N+1,)
        Sample times ``t_k = k Ts``.
    x : ndarray (N+1, nx)
        Plant state at the samples (:attr:`state_names`; 14 with flapping).
    u : ndarray (N, 4)
        Command ``u_c = [col, lon, lat, ped]`` held over ``[t_k, t_k+1)``.
    ref : ndarray (N+1, 18)
        Reference vector at the samples (:data:`REF_NAMES`).
    aux : ndarray (N, n_aux)
        The controller's ``aux`` output (:attr:`aux_names`: e_P, e_psi, s, u_P, u_psi).
    wind : ndarray (N, 2)
        ``d_wind`` held over each period, m/s (body x_b, y_b).
    status : ndarray (N,) int
        Controller status; ``-1`` after the divergence sample.
    health : ndarray (N,) int
        Simulator verdict per sample (:data:`HEALTH_CODES`), as computed in the step.
    diverged : bool
    divergence_time : float or None
        ``t_k`` of the first unhealthy sample.
    divergence_index : int or None
        Its index ``k`` (``x[k]`` is kept; ``x[k+1:]`` and ``u[k:]`` are NaN).
    divergence_reason : str or None
    settings : dict
        Scenario settings plus the resolved sample time, number of steps, plant step,
        backend.
    controller_state : ndarray (N+1, n_c) or None
        The controller's internal state at the samples (:attr:`controller_state_names`).
    actuator_lower, actuator_upper : ndarray (4,) or None
        The airframe's command limits, if it has any.
    timing : dict
        Seconds: ``prepare`` (reference and wind samples, initial state), ``build``
        (building / compiling / loading the Function; ~0 when already built), ``run`` (the
        rollout alone), ``assemble`` (divergence detection, packing this result).
    """

    design: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    ref: np.ndarray
    aux: np.ndarray
    aux_names: tuple[str, ...]
    wind: np.ndarray
    status: np.ndarray
    health: np.ndarray
    diverged: bool
    divergence_time: float | None
    divergence_index: int | None
    divergence_reason: str | None
    settings: dict
    state_names: tuple[str, ...]
    controller_state: np.ndarray | None = None
    controller_state_names: tuple[str, ...] = ()
    actuator_lower: np.ndarray | None = None
    actuator_upper: np.ndarray | None = None
    timing: dict = field(default_factory=dict)

    command_names = COMMAND_NAMES

    # ------------------------------------------------------------------ conveniences
    @property
    def n_steps(self) -> int:
        """Number of controller samples N."""
        return int(self.u.shape[0])

    @property
    def sample_time(self) -> float:
        return float(self.settings["sample_time"])

    @property
    def valid_samples(self) -> int:
        """Number of leading samples of ``x`` before the divergence (N+1 if none)."""
        return self.t.size if self.divergence_index is None else int(self.divergence_index)

    @property
    def position(self) -> np.ndarray:
        """P (N+1, 3), m, NED."""
        return self.x[:, 0:3]

    @property
    def velocity(self) -> np.ndarray:
        """V (N+1, 3), m/s, earth frame."""
        return self.x[:, 3:6]

    @property
    def attitude(self) -> np.ndarray:
        """Theta = [phi, theta, psi] (N+1, 3), rad."""
        return self.x[:, 6:9]

    @property
    def rates(self) -> np.ndarray:
        """omega = [p, q, r] (N+1, 3), rad/s."""
        return self.x[:, 9:12]

    @property
    def reference_position(self) -> np.ndarray:
        """P_d (N+1, 3)."""
        return self.ref[:, 0:3]

    @property
    def position_error(self) -> np.ndarray:
        """P - P_d (N+1, 3), m (e_P1 of Eq. 12)."""
        return self.x[:, 0:3] - self.ref[:, 0:3]

    @property
    def position_error_norm(self) -> np.ndarray:
        """||P - P_d|| (N+1,), m."""
        return np.linalg.norm(self.position_error, axis=1)

    @property
    def yaw_error(self) -> np.ndarray:
        """psi - psi_d wrapped to [-pi, pi) (N+1,), rad (e_psi1 of Eq. 16)."""
        e = self.x[:, 8] - self.ref[:, 15]
        return (e + np.pi) % (2.0 * np.pi) - np.pi

    # ------------------------------------------------------------------ export
    def _columns(self) -> tuple[list[str], np.ndarray]:
        n1 = self.t.size

        def pad(a):
            a = np.asarray(a, dtype=float)
            a = a.reshape(a.shape[0], -1)
            out = np.full((n1, a.shape[1]), np.nan)
            out[: a.shape[0]] = a
            return out

        names = ["t", *self.state_names, *REF_NAMES, *(f"u_{c}" for c in COMMAND_NAMES),
                 *self.aux_names, "wind_x", "wind_y", "status", "health"]
        blocks = [self.t.reshape(-1, 1), self.x, self.ref, pad(self.u), pad(self.aux), pad(self.wind),
                  pad(self.status), pad(self.health)]
        if self.controller_state is not None:
            names += [f"ctrl_{n}" for n in self.controller_state_names]
            blocks.append(self.controller_state)
        return names, np.hstack(blocks)

    def metadata(self) -> dict:
        """Design, divergence and settings, as plain data."""
        return {
            "design": self.design,
            "diverged": self.diverged,
            "divergence_time": self.divergence_time,
            "divergence_reason": self.divergence_reason,
            "settings": self.settings,
            "timing": self.timing,
        }

    def to_csv(self, path: str | PathLike[str], *, every: int = 1) -> None:
        """Write one row per sample time (N+1 rows), or every ``every``-th sample.

        The first line is ``# `` followed by :meth:`metadata` as JSON; the second is the
        header. Per-step columns (u, aux, wind, status, health) are empty (NaN) in the last
        row. Read back with e.g. ``pandas.read_csv(path, comment="#")``.
        """
        names, data = self._columns()
        data = data[:: _every(every)]
        with open(path, "w", newline="") as fh:
            fh.write("# " + json.dumps(self.metadata(), default=_json_default) + "\n")
            writer = csv.writer(fh)
            writer.writerow(names)
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")

    def to_mat(self, path: str | PathLike[str], *, every: int = 1) -> None:
        """Write a MATLAB ``.mat`` file (:func:`scipy.io.savemat`, compressed), with every
        ``every``-th sample (per-step arrays are taken at the same steps).

        Variables: ``t`` (column), ``x``, ``u``, ``ref``, ``aux``, ``wind``, ``status``,
        ``health``, ``controller_state`` (one row per sample), the name lists
        (``state_names``, ``ref_names``, ``command_names``, ``aux_names``,
        ``controller_state_names``, cell arrays), ``design``, ``diverged``,
        ``divergence_time`` (NaN if none), ``divergence_reason`` and ``settings`` (struct).
        """
        from scipy.io import savemat

        cell = lambda names: np.array(list(names), dtype=object)
        k = _every(every)
        data = {
            "design": self.design,
            "t": self.t[::k].reshape(-1, 1),
            "x": self.x[::k],
            "u": self.u[::k],
            "ref": self.ref[::k],
            "aux": self.aux[::k],
            "wind": self.wind[::k],
            "status": self.status[::k].astype(float).reshape(-1, 1),
            "health": self.health[::k].astype(float).reshape(-1, 1),
            "state_names": cell(self.state_names),
            "ref_names": cell(REF_NAMES),
            "command_names": cell(COMMAND_NAMES),
            "aux_names": cell(self.aux_names),
            "diverged": bool(self.diverged),
            "divergence_time": math.nan if self.divergence_time is None else self.divergence_time,
            "divergence_reason": self.divergence_reason or "",
            "settings": _matlab(self.settings),
        }
        if self.controller_state is not None:
            data["controller_state"] = self.controller_state[::k]
            data["controller_state_names"] = cell(self.controller_state_names)
        savemat(str(path), data, oned_as="column", do_compression=True)


def _every(every: int) -> int:
    if not isinstance(every, int) or every < 1:
        raise SimulationError(f"every must be a positive integer, found {every!r}")
    return every


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def _matlab(value):
    """Plain data -> something savemat accepts (None -> empty, nested dicts -> structs)."""
    if value is None:
        return np.zeros((0, 0))
    if isinstance(value, dict):
        return {str(k): _matlab(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
            return np.asarray(value, dtype=float)
        return np.array([_matlab(v) for v in value], dtype=object)
    return value


# =============================================================================== closed loop
@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The plant, the lumped disturbance and one controller as one step Function.

    Parameters
    ----------
    controller : Controller
        The design's controller (:attr:`workbench.designs.Design.controller`).
    airframe : Airframe
        The plant's airframe (usually the design's).
    disturbance : LumpedDisturbance
        Eq. (37) for that airframe.
    flapping : bool
        Plant with the flapping dynamics of Eq. (38).
    substeps : int
        RK4 steps per controller sample.
    divergence_bound : float
        Position-error bound, m (health code 2).
    parametric : bool
        Make the plant's numbers an input ``plant`` of the step and the rollout: the airframe
        parameters (:data:`workbench.model.PARAMETER_NAMES`) followed by Delta and B_wind
        (:func:`workbench.disturbances.disturbance_parameters`), so that one compiled loop
        serves every perturbed plant of a campaign. ``airframe`` and ``disturbance`` then
        only give the default value :attr:`plant_parameters`. The controller is unchanged:
        it is designed for its own airframe.

    Notes
    -----
    Build it once and :meth:`run` it for many wind seeds and references: the plant settings
    above are baked into the Function (and its compiled library), the reference and the wind
    are inputs.
    """

    controller: Controller
    airframe: Airframe
    disturbance: LumpedDisturbance
    flapping: bool = True
    substeps: int = 1
    divergence_bound: float = 100.0
    parametric: bool = False
    _built: dict = field(default_factory=dict, init=False, repr=False)

    @classmethod
    def for_scenario(cls, design, scenario: Scenario, *, airframe: Airframe | None = None,
                     parametric: bool = False) -> ClosedLoop:
        """The closed loop of ``design`` (a Design or a Controller) in ``scenario``'s plant."""
        controller, af = _controller_and_airframe(design, airframe)
        scenario.resolve_sample_time(controller.sample_time)
        return cls(
            controller=controller, airframe=af, disturbance=scenario.lumped(af),
            flapping=scenario.flapping, substeps=scenario.substeps,
            divergence_bound=scenario.divergence_bound, parametric=parametric,
        )

    @cached_property
    def plant_parameters(self) -> np.ndarray:
        """The ``plant`` input of a parametric loop for its own airframe and disturbance."""
        return plant_parameters(self.airframe, self.disturbance)

    # ------------------------------------------------------------------ sizes
    @cached_property
    def plant(self) -> HeliModel:
        return HeliModel(self.airframe, flapping=self.flapping)

    @property
    def name(self) -> str:
        return self.controller.name

    @property
    def nx(self) -> int:
        return self.plant.nx

    @property
    def sample_time(self) -> float:
        return float(self.controller.sample_time)

    @property
    def plant_step(self) -> float:
        """The RK4 step h = Ts / substeps, s."""
        return self.sample_time / self.substeps

    @cached_property
    def _initial(self) -> tuple[np.ndarray, np.ndarray]:
        x0 = np.asarray(FeedbackLinearization(self.plant).hover_trim().state, dtype=float)
        return x0, np.asarray(self.controller.initial_state(), dtype=float)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x0, ctrl_state0)``: hover trim at the origin (T_m = m g, T_m' = 0, flapping
        states at rest; NOTES.md), and the controller's initial state (copies)."""
        return self._initial[0].copy(), self._initial[1].copy()

    # ------------------------------------------------------------------ Functions
    @cached_property
    def state_check(self) -> ca.Function:
        """``state_check(x, ref) -> code``: health codes 1-3 of a plant state, or 0.

        Non-finite (``sum |x| < inf`` fails, true for NaN and inf), position error above
        the bound, or ``max(|phi|, |theta|) >= pi/2`` (Assumption 6).
        """
        x = ca.SX.sym("x", self.nx)
        ref = ca.SX.sym("ref", REF_SIZE)
        finite = ca.sum1(ca.fabs(x)) < ca.inf
        far = ca.sumsqr(x[0:3] - ref[0:3]) > self.divergence_bound**2
        tilted = ca.fmax(ca.fabs(x[6]), ca.fabs(x[7])) >= np.pi / 2
        code = ca.if_else(
            ca.logic_not(finite), HEALTH_NONFINITE,
            ca.if_else(far, HEALTH_POSITION, ca.if_else(tilted, HEALTH_ATTITUDE, HEALTH_OK)),
        )
        return ca.Function("state_check", [x, ref], [code], ["x", "ref"], ["code"])

    @cached_property
    def step(self) -> ca.Function:
        """One controller sample of the closed loop, an MX Function calling SX Functions.

        ``(x, ctrl_state, ref, wind) -> (x_next, ctrl_state_next, u_c, aux, status,
        health)``. The controller acts on ``x[:12]`` and ``ref``; ``u_c`` and ``wind`` are
        held over ``substeps`` RK4 steps of the plant (Eqs. 1-11, 38) with the lumped
        disturbance of Eq. (37) evaluated at every stage. When ``health != 0`` the states
        are frozen (module docstring).
        """
        nx, nc = self.nx, self.controller.n_state
        x = ca.MX.sym("x", nx)
        cs = ca.MX.sym("ctrl_state", nc)
        ref = ca.MX.sym("ref", REF_SIZE)
        wind = ca.MX.sym("wind", 2)
        u, cs_next, aux, status = self.controller.step(cs, x[0:12], ref)
        h = self.plant_step
        if self.parametric:
            plant = ca.MX.sym("plant", N_PLANT_PARAMETERS)
            p, q = plant[0 : len(PARAMETER_NAMES)], plant[len(PARAMETER_NAMES) :]
            f_par = self.plant.dynamics_parametric
            lump_par = lumped_disturbance_parametric(nx)

            def rhs(xx):
                dF, dM = lump_par(xx, wind, q, p)
                return f_par(xx, u, dF, dM, p)

            prm = unpack_parameters(p)
            thrust_now = prm["mass"] * (prm["gravity"] - prm["Z_w"] * x[5] - prm["Z_col"] * u[0])
            extra_in, extra_names = [plant], ["plant"]
        else:
            f = self.plant.dynamics
            lump = self.disturbance.function(nx)

            def rhs(xx):
                dF, dM = lump(xx, wind)
                return f(xx, u, dF, dM)

            thrust_now = self.plant.thrust(x[3:6], u[0])
            extra_in, extra_names = [], []

        xn = x
        for _ in range(self.substeps):
            k1 = rhs(xn)
            k2 = rhs(xn + (h / 2) * k1)
            k3 = rhs(xn + (h / 2) * k2)
            k4 = rhs(xn + h * k3)
            xn = xn + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        code = self.state_check(x, ref)
        code = ca.if_else(
            code != HEALTH_OK, code,
            ca.if_else(status != 0, HEALTH_CONTROLLER,
                       ca.if_else(thrust_now <= 0, HEALTH_THRUST, HEALTH_OK)),
        )
        alive = code == HEALTH_OK
        x_next = ca.if_else(alive, xn, x)
        cs_next = ca.if_else(alive, cs_next, cs)
        return ca.Function(
            f"{self.name}_closed_loop{'_parametric' if self.parametric else ''}",
            [x, cs, ref, wind, *extra_in],
            [x_next, cs_next, u, aux, status, code],
            ["x", "ctrl_state", "ref", "wind", *extra_names],
            ["x_next", "ctrl_state_next", "u_c", "aux", "status", "health"],
        )

    @cached_property
    def step_expanded(self) -> ca.Function:
        """:attr:`step` expanded into one SX Function (same numbers, fewer operations)."""
        return self.step.expand(f"{self.name}_closed_loop_sx", {"cse": True})

    def step_function(self, expand: bool = True) -> ca.Function:
        """:attr:`step_expanded` if ``expand`` else :attr:`step`."""
        return self.step_expanded if expand else self.step

    def rollout(self, n_steps: int, *, expand: bool = True) -> ca.Function:
        """``step.mapaccum(n_steps)``: ``n_steps`` samples in one Function.

        ``(x0, ctrl_state0, refs[18 x n], winds[2 x n]) -> (X[nx x n], C[n_c x n], U[4 x n],
        AUX[n_aux x n], STATUS[1 x n], HEALTH[1 x n])`` with ``X[:, k] = x_{k+1}``; a
        parametric loop takes a fifth input ``plant`` (held over the horizon).
        """
        n = _int(n_steps, "n_steps", 1)
        key = ("rollout", n, bool(expand))
        if key not in self._built:
            base = self.step_function(expand)
            acc = base.mapaccum(f"{base.name()}_acc", n, 2)
            ins = [ca.MX.sym(acc.name_in(i), acc.sparsity_in(i)) for i in range(4)]
            names = ["x0", "ctrl_state0", "refs", "winds"]
            args = list(ins)
            if self.parametric:
                plant = ca.MX.sym("plant", N_PLANT_PARAMETERS)
                ins.append(plant)
                names.append("plant")
                args.append(ca.repmat(plant, 1, n))
            self._built[key] = ca.Function(
                f"{self.name}_rollout{n}{'' if expand else '_mx'}{'_parametric' if self.parametric else ''}",
                ins, acc(*args), names, ["X", "CTRL", "U", "AUX", "STATUS", "HEALTH"],
            )
        return self._built[key]

    def compiled(self, n_steps: int, *, expand: bool = True, cache_dir=None) -> CompiledFunction:
        """:meth:`rollout` compiled to a shared library (cached, :mod:`workbench.cache`)."""
        key = ("compiled", int(n_steps), bool(expand), None if cache_dir is None else str(cache_dir))
        if key not in self._built:
            self._built[key] = compile_function(self.rollout(n_steps, expand=expand), cache_dir=cache_dir)
        return self._built[key]

    # ------------------------------------------------------------------ running
    def matches(self, scenario: Scenario) -> bool:
        """True when ``scenario``'s plant settings are the ones baked into this loop."""
        same = (
            scenario.flapping == self.flapping
            and scenario.substeps == self.substeps
            and scenario.divergence_bound == self.divergence_bound
        )
        if self.parametric:  # the disturbance is an input
            return same
        d = scenario.lumped(self.airframe)
        return same and np.array_equal(d.delta, self.disturbance.delta) and np.array_equal(d.b_wind, self.disturbance.b_wind)

    def run(
        self,
        scenario: Scenario,
        *,
        backend: str = "compiled",
        chunk: int | None = DEFAULT_CHUNK,
        expand: bool = True,
        cache_dir: str | PathLike[str] | None = None,
        keep_controller_state: bool = True,
        design_name: str | None = None,
        plant: np.ndarray | None = None,
    ) -> SimResult:
        """Simulate ``scenario`` and return the sampled result.

        Parameters
        ----------
        scenario : Scenario
            Must match this loop's plant settings (:meth:`matches`).
        backend : {"compiled", "vm", "python"}
            See the module docstring.
        chunk : int or None
            Samples per call of the rolled-out Function (``None``: the whole horizon in one
            ``mapaccum(N)``). Ignored by ``"python"``.
        expand : bool
            Roll out the SX-expanded step (default) or the MX step.
        cache_dir : path, optional
            Build cache for ``"compiled"`` (default ``$WORKBENCH_CACHE`` or
            ``./.workbench_cache``).
        keep_controller_state : bool
            Store the controller's state trajectory in the result.
        design_name : str, optional
            Name stated in the result (default: the controller's).
        plant : array, optional
            Parametric loops only: the plant's numbers (default :attr:`plant_parameters`;
            see :func:`plant_parameters`). The scenario's uncertainty is then ignored.

        Returns
        -------
        SimResult
            Never raises for a diverging run (see *Divergence* in the module docstring).

        Raises
        ------
        SimulationError
            Bad settings (backend, horizon not a whole number of samples, sample time or
            plant settings not matching).
        CodegenError
            The compiled backend could not build.
        """
        if backend not in BACKENDS:
            raise SimulationError(f"backend: expected one of {', '.join(BACKENDS)}, found {backend!r}")
        if not self.matches(scenario):
            raise SimulationError("the scenario's plant settings (flapping, substeps, divergence bound, "
                                  "uncertainty) differ from this closed loop's; build a new ClosedLoop")
        t_prep = time.perf_counter()
        Ts = scenario.resolve_sample_time(self.sample_time)
        N = scenario.n_steps(Ts)
        t = np.arange(N + 1) * Ts
        rkey = ("reference_samples", id(scenario.reference), N, Ts)
        hit = self._built.get(rkey)
        if hit is None or hit[0] is not scenario.reference:  # sample each reference once per horizon
            refs = reference_samples(scenario.reference, t, memo=self._built)
            refs.setflags(write=False)
            self._built[rkey] = hit = (scenario.reference, refs)  # keeps the reference alive: id is stable
        refs = hit[1]
        winds = np.ascontiguousarray(scenario.wind.samples(N, Ts, scenario.seed), dtype=float)
        x0, c0 = self.initial_state()
        extra = []
        if self.parametric:
            pv = self.plant_parameters if plant is None else np.ascontiguousarray(plant, dtype=float).reshape(-1)
            if pv.size != N_PLANT_PARAMETERS:
                raise SimulationError(f"plant: expected {N_PLANT_PARAMETERS} numbers, found {pv.size}")
            extra = [pv]
        elif plant is not None:
            raise SimulationError("plant: only a parametric ClosedLoop takes plant parameters")
        prepare = time.perf_counter() - t_prep
        t_build = time.perf_counter()
        info: dict[str, Any] = {}
        if backend == "python":
            fn = self.step_function(expand)
            build = time.perf_counter() - t_build
            t_run = time.perf_counter()
            raw = _python_loop(fn, x0, c0, refs[:N], winds, extra)
        else:
            M = N if chunk is None else _int(chunk, "chunk", 1)
            if backend == "compiled":
                comp = self.compiled(M, expand=expand, cache_dir=cache_dir)
                fn = comp.function
                info = {"library": str(comp.library), "key": comp.key, "compiled_now": comp.compiled,
                        "c_source_bytes": comp.source_size}
            else:
                fn = self.rollout(M, expand=expand)
            build = time.perf_counter() - t_build
            t_run = time.perf_counter()
            raw = _chunked(fn, M, x0, c0, refs[:N], winds, extra)
        run_time = time.perf_counter() - t_run
        settings = scenario.settings() | {
            "sample_time": Ts,
            "n_steps": N,
            "plant_step": self.plant_step,
            "backend": backend,
            "chunk": None if backend == "python" else (N if chunk is None else int(chunk)),
            "expand": bool(expand),
            "airframe": self.airframe.name,
            "casadi": ca.__version__,
        } | ({"build": info} if info else {})
        if self.parametric and plant is not None:  # the plant is not the scenario's nominal one
            n_p = len(PARAMETER_NAMES)
            settings |= {
                "airframe": f"{self.airframe.name}, perturbed (plant parameters given)",
                "uncertainty": "given with the plant parameters",
                "plant_parameters": dict(zip(PARAMETER_NAMES, map(float, extra[0][:n_p]))),
                "uncertainty_matrix": extra[0][n_p : n_p + 54].reshape(9, 6).T.tolist(),
            }
        timing = {"prepare": prepare, "build": build, "run": run_time}
        t_post = time.perf_counter()
        result = self._assemble(
            design_name or self.name, t, x0, c0, refs, winds, raw, settings, timing, keep_controller_state,
        )
        timing["assemble"] = time.perf_counter() - t_post
        return result

    # ------------------------------------------------------------------ post-processing
    def _assemble(self, name, t, x0, c0, refs, winds, raw, settings, timing, keep_cs) -> SimResult:
        X, C, U, AUX, STATUS, HEALTH = raw
        N = U.shape[0]
        x = np.vstack([x0[None, :], X])
        cs = np.vstack([c0[None, :], C])
        status = np.rint(STATUS.reshape(N)).astype(np.int64)
        health = np.rint(HEALTH.reshape(N)).astype(np.int64)
        aux = np.array(AUX, dtype=float)
        u = np.array(U, dtype=float)
        bad = np.flatnonzero(health != HEALTH_OK)
        k = None
        code = HEALTH_OK
        if bad.size:
            k = int(bad[0])
            code = int(health[k])
        else:
            final = int(np.asarray(self.state_check(x[N], refs[N])).item())
            if final != HEALTH_OK:
                k, code = N, final
        reason = None
        if k is not None:
            reason = self._reason(code, k, x, refs, u, status)
            x[k + 1:] = np.nan
            cs[k + 1:] = np.nan
            u[k:] = np.nan
            aux[k:] = np.nan
            status[k + 1:] = -1
        af = self.airframe
        return SimResult(
            design=name, t=t, x=x, u=u, ref=refs, aux=aux, aux_names=tuple(self.controller.aux_names),
            wind=np.array(winds), status=status, health=health,
            diverged=k is not None, divergence_time=None if k is None else float(t[k]),
            divergence_index=k, divergence_reason=reason, settings=settings,
            state_names=tuple(self.plant.state_names),
            controller_state=cs if keep_cs else None,
            controller_state_names=tuple(self.controller.state_names) if keep_cs else (),
            actuator_lower=af.actuator_lower, actuator_upper=af.actuator_upper, timing=timing,
        )

    def _reason(self, code, k, x, refs, u, status) -> str:
        tk = k * self.sample_time
        head = f"t = {tk:.6g} s: "
        if code == HEALTH_NONFINITE:
            bad = [self.plant.state_names[i] for i in np.flatnonzero(~np.isfinite(x[k]))]
            return head + f"non-finite plant state ({', '.join(bad)})"
        if code == HEALTH_POSITION:
            e = float(np.linalg.norm(x[k, 0:3] - refs[k, 0:3]))
            return head + f"position error {e:.4g} m above the divergence bound {self.divergence_bound:g} m"
        if code == HEALTH_ATTITUDE:
            return head + (f"attitude left Assumption 6 (|phi|, |theta| < pi/2): phi = {x[k, 6]:.4g}, "
                           f"theta = {x[k, 7]:.4g} rad")
        if code == HEALTH_CONTROLLER:
            s = int(status[k])
            what = {
                STATUS_THRUST: f"the controller's T_m <= {T_MIN_FRACTION:g} m g (Eq. 33 divides by T_m)",
                STATUS_ATTITUDE: f"|cos phi| or |cos theta| < {COS_MIN:g} (Eqs. 7, 34 singular)",
            }.get(s, "unknown status")
            return head + f"controller status {s}: {what}"
        if code == HEALTH_THRUST:
            T = float(np.asarray(self.plant.thrust(x[k, 3:6], u[k, 0])).item())
            return head + f"plant thrust T_m = {T:.4g} N <= 0 at the commanded collective"
        return head + f"health code {code}"  # pragma: no cover


#: Length of the ``plant`` input of a parametric :class:`ClosedLoop`.
N_PLANT_PARAMETERS = len(PARAMETER_NAMES) + N_DISTURBANCE_PARAMETERS


def plant_parameters(airframe: Airframe, disturbance: LumpedDisturbance) -> np.ndarray:
    """The ``plant`` input of a parametric :class:`ClosedLoop`: the airframe's numbers
    (:func:`workbench.model.airframe_parameters`) then Delta and B_wind."""
    return np.concatenate([airframe_parameters(airframe), disturbance.parameters])


def _controller_and_airframe(design, airframe):
    if isinstance(design, Controller):
        controller = design
        af = design.linearization.model.airframe
    elif isinstance(getattr(design, "controller", None), Controller):
        controller = design.controller
        af = design.airframe
    else:
        raise SimulationError(f"expected a Design or a Controller, found {type(design).__name__}")
    return controller, (airframe if airframe is not None else af)


def reference_samples(reference, t: np.ndarray, *, memo: dict | None = None) -> np.ndarray:
    """``ref(t_k)`` (len(t), 18): the reference Function mapped over the sample times.

    ``reference.function().map(len(t))`` evaluated through its buffer (no conversions), so
    the 30 001 samples of the paper's run cost milliseconds. ``memo`` (a dict) keeps the
    mapped Function for the next call with the same reference and length.
    """
    t = np.ascontiguousarray(t, dtype=float).reshape(-1)
    f = reference.function()
    if f.n_in() != 1 or f.nnz_in(0) != 1 or f.nnz_out(0) != REF_SIZE:
        raise SimulationError(f"reference.function() must map a scalar t to ref ({REF_SIZE}), found {f}")
    out = np.zeros((t.size, REF_SIZE))
    if t.size:
        key = ("reference_map", id(f), t.size)
        hit = memo.get(key) if memo is not None else None
        if hit is None or hit[0] is not f:
            hit = (f, f.map(t.size))
            if memo is not None:
                memo[key] = hit
        buf, f_eval = hit[1].buffer()
        buf.set_arg(0, memoryview(t))
        buf.set_res(0, memoryview(out))
        f_eval()
    return out


def _python_loop(fn: ca.Function, x0, c0, refs, winds, extra=()):
    """The reference loop: one call of the step Function per sample."""
    N = refs.shape[0]
    outs = [np.empty((N, fn.size1_out(i))) for i in range(fn.n_out())]
    x, c = x0, c0
    for k in range(N):
        res = fn(x, c, refs[k], winds[k], *extra)
        for i, r in enumerate(res):
            outs[i][k] = np.asarray(r).ravel()
        x, c = outs[0][k], outs[1][k]
    return outs


def _chunked(fn: ca.Function, M: int, x0, c0, refs, winds, extra=()):
    """Evaluate a rollout Function of ``M`` samples over the horizon, through its buffer.

    ``extra`` are inputs held over the horizon (the ``plant`` of a parametric loop).

    The inputs and outputs of ``fn`` are dense column-major (rows x M) matrices, i.e. the
    C-contiguous (M x rows) NumPy arrays used here: the results are written in place, the
    reference and wind are padded to a whole number of chunks (one copy).
    """
    N = refs.shape[0]
    n_chunks = -(-N // M)
    L = n_chunks * M
    R = np.empty((L, REF_SIZE))
    R[:N] = refs
    R[N:] = refs[-1]
    W = np.empty((L, 2))
    W[:N] = winds
    W[N:] = winds[-1]
    sizes = [fn.size1_out(i) for i in range(fn.n_out())]
    extra = [np.ascontiguousarray(e, dtype=float) for e in extra]
    expected_in = [x0.size, c0.size, REF_SIZE * M, 2 * M] + [e.size for e in extra]
    if fn.n_in() != len(expected_in) or [fn.nnz_in(i) for i in range(fn.n_in())] != expected_in or [fn.size2_out(i) for i in range(fn.n_out())] != [M] * len(sizes):
        raise SimulationError("the rollout Function does not have the expected signature")
    n_in = len(expected_in)
    outs = [np.zeros((L, s)) for s in sizes]
    buf, f_eval = fn.buffer()
    xk = np.array(x0, dtype=float)
    ck = np.array(c0, dtype=float)
    for j in range(n_chunks):
        sl = slice(j * M, (j + 1) * M)
        views = [xk, ck, R[sl], W[sl], *extra] + [o[sl] for o in outs]
        for i in range(n_in):
            buf.set_arg(i, memoryview(views[i]))
        for i in range(len(outs)):
            buf.set_res(i, memoryview(views[n_in + i]))
        f_eval()
        if buf.ret() != 0:
            raise SimulationError(f"the rollout Function returned error code {buf.ret()}")
        xk = outs[0][(j + 1) * M - 1].copy()
        ck = outs[1][(j + 1) * M - 1].copy()
        del views
    return [o[:N] for o in outs]


def simulate(
    design,
    scenario: Scenario | None = None,
    *,
    backend: str = "compiled",
    airframe: Airframe | None = None,
    closed_loop: ClosedLoop | None = None,
    **kwargs,
) -> SimResult:
    """Simulate a design closed-loop on the nonlinear helicopter.

    Parameters
    ----------
    design : Design or Controller
        What to simulate (:func:`workbench.designs.load_design`).
    scenario : Scenario, optional
        Default :class:`Scenario` (): Eq. (39), paper uncertainty (Eq. 37), exact wind with
        seed 0, flapping (Eq. 38), 30 s.
    backend : {"compiled", "vm", "python"}
    airframe : Airframe, optional
        Plant airframe (default: the design's).
    closed_loop : ClosedLoop, optional
        Reuse a built loop (must match the scenario's plant settings).
    **kwargs
        Passed to :meth:`ClosedLoop.run` (``chunk``, ``expand``, ``cache_dir``,
        ``keep_controller_state``).

    Returns
    -------
    SimResult
    """
    scenario = Scenario() if scenario is None else scenario
    loop = closed_loop if closed_loop is not None else ClosedLoop.for_scenario(design, scenario, airframe=airframe)
    name = getattr(design, "name", None)
    return loop.run(scenario, backend=backend, design_name=name, **kwargs)
