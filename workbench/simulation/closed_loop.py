"""The plant, the lumped disturbance and one controller as one step Function.

The closed-loop step
--------------------
:attr:`ClosedLoop.step` is one CasADi Function over ``MX`` that calls the SX Functions of
the plant, the disturbance and the controller::

    step(x[nx], ctrl_state[n_c], ref[18], wind[2])
        -> (x_next[nx], ctrl_state_next[n_c], u_c[4], aux[n_aux], status, health)

``status`` is the controller's (0 ok, 1 T_m too small, 2 attitude singular); ``health`` is
the simulator's verdict on sample k (:data:`HEALTH_CODES`). :attr:`ClosedLoop.step_expanded`
is the same Function expanded to SX (fewer operations; the default for rollouts).

Divergence detection: :mod:`workbench.simulation.health`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property
from os import PathLike
from typing import Any

import casadi as ca
import numpy as np

from .. import signals as sig
from ..config import check_int
from ..design.controller import COS_MIN, STATUS_ATTITUDE, STATUS_THRUST, T_MIN_FRACTION, Controller
from ..errors import SimulationError
from ..model.airframe import Airframe
from ..model.helicopter import (
    PARAMETER_NAMES,
    HeliModel,
    airframe_parameters,
)
from ..model.linearization import REF_SIZE, FeedbackLinearization
from .build_cache import CompiledFunction, compile_function
from .disturbances import (
    N_DISTURBANCE_PARAMETERS,
    LumpedDisturbance,
    lumped_disturbance_parametric,
)
from .health import (
    HEALTH_ATTITUDE,
    HEALTH_CONTROLLER,
    HEALTH_NONFINITE,
    HEALTH_OK,
    HEALTH_POSITION,
    HEALTH_THRUST,
)
from .result import SimResult
from .rollout import BACKENDS, DEFAULT_CHUNK, _chunked, _python_loop, reference_samples
from .scenario import Scenario

__all__ = [
    "ClosedLoop",
    "N_PLANT_PARAMETERS",
    "plant_parameters",
]




# =============================================================================== closed loop
@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The plant, the lumped disturbance and one controller as one step Function.

    Parameters
    ----------
    controller : Controller
        The design's controller (:attr:`workbench.design.Design.controller`).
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
        parameters (:data:`workbench.model.helicopter.PARAMETER_NAMES`) followed by Delta and B_wind
        (:func:`workbench.simulation.disturbances.disturbance_parameters`), so that one compiled loop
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
        states at rest; docs/paper-notes.md#open-initial-state), and the controller's initial state (copies)."""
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
        far = ca.sumsqr(x[sig.P] - ref[sig.REF_P]) > self.divergence_bound**2
        tilted = ca.fmax(ca.fabs(x[sig.PHI]), ca.fabs(x[sig.THETA_ANGLE])) >= np.pi / 2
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
        wind = ca.MX.sym("wind", len(sig.WIND))
        u, cs_next, aux, status = self.controller.step(cs, x[: sig.RIGID_STATE_SIZE], ref)
        h = self.plant_step
        if self.parametric:
            plant = ca.MX.sym("plant", N_PLANT_PARAMETERS)
            p, q = plant[0 : len(PARAMETER_NAMES)], plant[len(PARAMETER_NAMES) :]
            f_par = self.plant.dynamics_parametric
            lump_par = lumped_disturbance_parametric(nx)

            def rhs(xx):
                dF, dM = lump_par(xx, wind, q, p)
                return f_par(xx, u, dF, dM, p)

            thrust_now = self.plant.thrust_parametric(x[sig.V], u[sig.COL], p)
            extra_in, extra_names = [plant], ["plant"]
        else:
            f = self.plant.dynamics
            lump = self.disturbance.function(nx)

            def rhs(xx):
                dF, dM = lump(xx, wind)
                return f(xx, u, dF, dM)

            thrust_now = self.plant.thrust(x[sig.V], u[sig.COL])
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
        n = check_int(n_steps, "n_steps", 1)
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
        """:meth:`rollout` compiled to a shared library (cached, :mod:`workbench.simulation.build_cache`)."""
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
            M = N if chunk is None else check_int(chunk, "chunk", 1)
            if backend == "compiled":
                comp = self.compiled(M, expand=expand, cache_dir=cache_dir)
                fn = comp.function
                info = {"library": comp.library.name, "key": comp.key, "compiled_now": comp.compiled,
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
            e = float(np.linalg.norm(x[k, sig.P] - refs[k, sig.REF_P]))
            return head + f"position error {e:.4g} m above the divergence bound {self.divergence_bound:g} m"
        if code == HEALTH_ATTITUDE:
            return head + (f"attitude left Assumption 6 (|phi|, |theta| < pi/2): phi = {x[k, sig.PHI]:.4g}, "
                           f"theta = {x[k, sig.THETA_ANGLE]:.4g} rad")
        if code == HEALTH_CONTROLLER:
            s = int(status[k])
            what = {
                STATUS_THRUST: f"the controller's T_m <= {T_MIN_FRACTION:g} m g (Eq. 33 divides by T_m)",
                STATUS_ATTITUDE: f"|cos phi| or |cos theta| < {COS_MIN:g} (Eqs. 7, 34 singular)",
            }.get(s, "unknown status")
            return head + f"controller status {s}: {what}"
        if code == HEALTH_THRUST:
            T = float(np.asarray(self.plant.thrust(x[k, sig.V], u[k, sig.COL])).item())
            return head + f"plant thrust T_m = {T:.4g} N <= 0 at the commanded collective"
        return head + f"health code {code}"  # pragma: no cover


#: Length of the ``plant`` input of a parametric :class:`ClosedLoop`.
N_PLANT_PARAMETERS = len(PARAMETER_NAMES) + N_DISTURBANCE_PARAMETERS


def plant_parameters(airframe: Airframe, disturbance: LumpedDisturbance) -> np.ndarray:
    """The ``plant`` input of a parametric :class:`ClosedLoop`: the airframe's numbers
    (:func:`workbench.model.helicopter.airframe_parameters`) then Delta and B_wind."""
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
