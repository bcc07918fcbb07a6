"""The plant, the lumped disturbance and one controller as one step Function.

The closed-loop step
--------------------
:attr:`ClosedLoop.step` is one CasADi Function over ``MX`` that calls the SX Functions of
the plant, the disturbance and the controller::

    step(x[n], ctrl_state[n_c], ref[18], wind[2])
        -> (x_next[n], ctrl_state_next[n_c], u_c[4], aux[n_aux], status, health)

With the airframe's actuator model (servo states in ``x``) and the scenario's sensor model
(``wind`` becomes ``exo`` = [wind, noise, read flags], a seventh output ``meas`` is what the
controller saw, and ``x`` carries the loop's memory): :mod:`workbench.simulation.realism`.
A loop built ``excited`` takes an excitation (4) after the wind in ``exo`` and adds it to
the controller's command before the delay, the quantiser and the servos (docs/excitation.md).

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
from ..design.controller import Controller
from ..errors import SimulationError
from ..model.actuators import ActuatorModel
from ..model.airframe import Airframe
from ..model.helicopter import PARAMETER_NAMES, HeliModel
from ..model.linearization import REF_SIZE, FeedbackLinearization
from .assembly import assemble_result, run_settings
from .build_cache import CompiledFunction
from .disturbances import N_DISTURBANCE_PARAMETERS, LumpedDisturbance, lumped_disturbance_parametric
from .health import HEALTH_CONTROLLER, HEALTH_OK, HEALTH_THRUST, state_check_function
from .plant_vector import N_PLANT_PARAMETERS, plant_parameters
from .realism import N_EXCITATION, N_MEAS, LoopLayout, initial_memory, inject, run_inputs, sense
from .result import SimResult
from .rollout import BACKENDS, DEFAULT_CHUNK, HEALTH_OUTPUT, _chunked, _python_loop, compile_rollout, held_inputs, rollout_function
from .scenario import Scenario
from .sensors import SensorModel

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
        (:func:`workbench.simulation.disturbances.disturbance_parameters`) and the servo numbers
        (:meth:`workbench.model.actuators.ActuatorModel.parameters`; the servos' structure is
        the loop's ``actuators``), so that one compiled loop serves every perturbed plant of a
        campaign. ``airframe`` and ``disturbance`` then
        only give the default value :attr:`plant_parameters`. The controller is unchanged:
        it is designed for its own airframe.
    tunable : bool
        Make the controller's law numbers (``controller.tunable_names``) an input ``gains`` of
        every step and rollout, after ``plant`` (``Controller.step_tunable``): one compiled
        loop serves every candidate. Default ``controller.tunable_values()``: the baked loop.
    excited : bool
        Take an excitation (4 entries of ``exo`` after the wind) and add it to the command
        (:attr:`Scenario.excitation`); False (default): the loop, its Functions and their
        code are those of a loop without one.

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
    actuators: ActuatorModel | None = None
    sensors: SensorModel = field(default_factory=SensorModel)
    tunable: bool = False
    excited: bool = False
    _built: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        if self.actuators is None:
            object.__setattr__(self, "actuators", self.airframe.actuator_model())
        if not isinstance(self.actuators, ActuatorModel):
            raise SimulationError(f"actuators: expected an ActuatorModel, found {type(self.actuators).__name__}")
        if not isinstance(self.sensors, SensorModel):
            raise SimulationError(f"sensors: expected a SensorModel, found {type(self.sensors).__name__}")

    @classmethod
    def for_scenario(cls, design, scenario: Scenario, *, airframe: Airframe | None = None,
                     parametric: bool = False, tunable: bool = False) -> ClosedLoop:
        """The closed loop of ``design`` (a Design or a Controller) in ``scenario``'s plant."""
        controller, af = _controller_and_airframe(design, airframe)
        scenario.resolve_sample_time(controller.sample_time)
        return cls(
            controller=controller, airframe=af, disturbance=scenario.lumped(af),
            flapping=scenario.flapping, substeps=scenario.substeps,
            divergence_bound=scenario.divergence_bound, parametric=parametric,
            sensors=scenario.sensors, tunable=tunable, excited=scenario.excitation is not None,
        )

    @cached_property
    def plant_parameters(self) -> np.ndarray:
        """The ``plant`` input of a parametric loop for its own airframe and disturbance."""
        return plant_parameters(self.airframe, self.disturbance, self.actuators)

    @property
    def _held(self) -> list[tuple[str, int]]:
        """The inputs held over a horizon, (name, size): ``plant`` (parametric), ``gains`` (tunable)."""
        held = [("plant", N_PLANT_PARAMETERS)] if self.parametric else []  # any controller-like object without gains
        return held + ([("gains", len(self.controller.tunable_names))] if self.tunable else [])

    @property
    def _tag(self) -> str:  # the Functions' name suffix
        return "_parametric" * self.parametric + "_tunable" * self.tunable + "_excited" * self.excited

    # ------------------------------------------------------------------ sizes
    @cached_property
    def plant(self) -> HeliModel:
        return HeliModel(self.airframe, flapping=self.flapping)

    @property
    def name(self) -> str:
        return self.controller.name

    @property
    def nx(self) -> int:
        """Plant states (Eqs. 1-11, 38); the loop state is :attr:`layout`'s ``n_total``."""
        return self.plant.nx

    @cached_property
    def layout(self) -> LoopLayout:
        """The loop state: plant, servo states, memory (:mod:`workbench.simulation.realism`)."""
        return LoopLayout.of(self.nx, self.actuators.n_state, self.sensors)

    @property
    def ideal(self) -> bool:
        """No servo, no quantisation and ideal sensors: the paper's loop."""
        return self.actuators.is_ideal and self.sensors.is_ideal

    @property
    def n_exo(self) -> int:
        """Entries of the per-sample input: the wind, the excitation if excited, noise and read flags with sensors."""
        return len(sig.WIND) + N_EXCITATION * self.excited + (0 if self.sensors.is_ideal else N_MEAS + self.layout.n_held)

    @property
    def sample_time(self) -> float:
        return float(self.controller.sample_time)

    @property
    def plant_step(self) -> float:
        """The RK4 step h = Ts / substeps, s."""
        return self.sample_time / self.substeps

    @cached_property
    def _trim(self):
        return FeedbackLinearization(self.plant).hover_trim()

    @cached_property
    def _initial(self) -> tuple[np.ndarray, np.ndarray]:
        trim = self._trim
        x0 = np.concatenate([np.asarray(trim.state, dtype=float), self.actuators.initial_state(trim.commands)])
        return x0, np.asarray(self.controller.initial_state(), dtype=float)

    def initial_state(self, noise0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(x0, ctrl_state0)``: hover trim at the origin (T_m = m g, T_m' = 0, flapping
        states at rest; docs/paper-notes.md#open-initial-state) with the servos at the trim
        commands, and the controller's initial state (copies). With a sensor model, ``x0``
        ends with the loop's memory before sample 0, whose readings carry ``noise0`` (the
        first row of bias plus noise of the ``exo`` input; default: the bias alone)."""
        x0, c0 = self._initial[0].copy(), self._initial[1].copy()
        if self.layout.n_memory:
            n0 = self.sensors.bias_vector() if noise0 is None else noise0
            x0 = np.concatenate([x0, initial_memory(self.sensors, self.layout, x0, n0, self._trim.commands)])
        return x0, c0

    def rotor_input(self, x: np.ndarray, command: np.ndarray) -> np.ndarray:
        """What reaches the rotor (4) at loop state ``x`` (physical part) when ``command`` is applied."""
        n = self.nx
        z = np.asarray(x[n : n + self.actuators.n_state], dtype=float)
        q = self.actuators.quantize(np.asarray(command, dtype=float))  # numbers in, a DM out
        return np.asarray(ca.evalf(self.actuators.output(z, q))).ravel()

    # ------------------------------------------------------------------ Functions
    @cached_property
    def state_check(self) -> ca.Function:
        """``state_check(x, ref) -> code``: health codes 1-3 of a plant state, or 0
        (:func:`workbench.simulation.health.state_check_function`)."""
        return state_check_function(self.nx, self.divergence_bound)

    @cached_property
    def step(self) -> ca.Function:
        """One controller sample of the closed loop, an MX Function calling SX Functions.

        ``(x, ctrl_state, ref, wind) -> (x_next, ctrl_state_next, u_c, aux, status,
        health)``. The controller acts on ``x[:12]`` (or, with sensors, on what it measures)
        and ``ref``; its command, quantised, and ``wind`` are held over ``substeps`` RK4 steps
        of the plant (Eqs. 1-11, 38) and its servos, with the lumped disturbance of Eq. (37)
        evaluated at every stage. When ``health != 0`` the states are frozen (module
        docstring). Then the held inputs ``plant`` (parametric) and ``gains`` (tunable).
        """
        return self._build_step(analysis=False)

    @cached_property
    def analysis_step(self) -> ca.Function:
        """The step broken at the plant input, for the linear analyses (:mod:`workbench.simulation.linear`).

        ``(x, ctrl_state, ref, exo, applied) -> (x_next, ctrl_state_next, command)``:
        ``applied`` (4) is what reaches the actuators this sample instead of the loop's
        own command; ``command`` is what the loop would apply (the controller's command, or
        with a computation delay the one of the sample before). No quantisation (its
        derivative is zero almost everywhere: the linear analyses see a quantiser as the
        identity, its describing function for small steps) and no health freeze. Held inputs
        as in :attr:`step` (a tunable loop's ``gains`` too: its linear analyses must pass them).
        """
        return self._build_step(analysis=True)

    def _build_step(self, analysis: bool) -> ca.Function:
        lay = self.layout
        nx, nc = self.nx, self.controller.n_state
        act, sens = self.actuators, self.sensors
        x = ca.MX.sym("x", lay.n_total)
        cs = ca.MX.sym("ctrl_state", nc)
        ref = ca.MX.sym("ref", REF_SIZE)
        nw, ne = len(sig.WIND), N_EXCITATION * self.excited
        exo = ca.MX.sym("wind" if sens.is_ideal and not ne else "exo", self.n_exo)
        wind = exo if sens.is_ideal and not ne else exo[0:nw]
        if sens.is_ideal:
            meas, memory_next = x[: sig.RIGID_STATE_SIZE], []
        else:
            noise = exo[nw + ne : nw + ne + N_MEAS]
            updates = exo[nw + ne + N_MEAS :]
            meas, memory_next = sense(sens, lay, x, noise, updates)
        gains = [ca.MX.sym("gains", n) for name, n in self._held if name == "gains"]
        u, cs_next, aux, status = (self.controller.step_tunable if gains else self.controller.step)(cs, meas, ref, *gains)
        if ne:  # the flight-test computer's sum: recorded as u_c, delayed, quantised, to the servos
            u = inject(u, exo[nw : nw + ne], act.lower, act.upper)
        command = u if not lay.n_delay else x[lay.delayed_command]
        if lay.n_delay:
            memory_next.append(u)
        if analysis:
            applied = ca.MX.sym("applied", len(sig.COMMAND))
            servo_in = applied
        else:
            servo_in = command if act.is_ideal else act.quantize(command)
        h = self.plant_step
        if self.parametric:
            plant = ca.MX.sym("plant", N_PLANT_PARAMETERS)
            n_p, n_q = len(PARAMETER_NAMES), len(PARAMETER_NAMES) + N_DISTURBANCE_PARAMETERS
            p, q, a = plant[0:n_p], plant[n_p:n_q], plant[n_q:]
            f_par = self.plant.dynamics_parametric
            lump_par = lumped_disturbance_parametric(nx)

            def plant_rhs(xx, rotor):
                dF, dM = lump_par(xx, wind, q, p)
                return f_par(xx, rotor, dF, dM, p)

            def thrust(v, col):
                return self.plant.thrust_parametric(v, col, p)

            def servo_rhs(z, v):  # the servo numbers are data too (ActuatorModel.parameters)
                return act.derivative_parametric(z, v, a)

            extra_in, extra_names = [plant], ["plant"]
        else:
            f = self.plant.dynamics
            lump = self.disturbance.function(nx)

            def plant_rhs(xx, rotor):
                dF, dM = lump(xx, wind)
                return f(xx, rotor, dF, dM)

            thrust = self.plant.thrust
            servo_rhs = act.derivative
            extra_in, extra_names = [], []
        extra_in, extra_names = extra_in + gains, extra_names + ["gains"] * len(gains)

        def rhs(xx):  # the paper's loop unchanged without servos
            if act.is_ideal:
                return plant_rhs(xx, servo_in)
            return ca.vertcat(plant_rhs(xx[:nx], act.output(xx[nx:], servo_in)), servo_rhs(xx[nx:], servo_in))

        rotor_now = servo_in if act.is_ideal else act.output(x[nx : lay.n_physical], servo_in)
        thrust_now = thrust(x[sig.V], rotor_now[sig.COL])

        xp = x if not lay.n_memory and act.is_ideal else x[: lay.n_physical]
        xn = xp
        for _ in range(self.substeps):
            k1 = rhs(xn)
            k2 = rhs(xn + (h / 2) * k1)
            k3 = rhs(xn + (h / 2) * k2)
            k4 = rhs(xn + h * k3)
            xn = xn + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        if lay.n_memory:
            xn = ca.vertcat(xn, *memory_next)
        if analysis:
            return ca.Function(
                f"{self.name}_loop_broken{self._tag}",
                [x, cs, ref, exo, applied, *extra_in], [xn, cs_next, command],
                ["x", "ctrl_state", "ref", exo.name(), "applied", *extra_names],
                ["x_next", "ctrl_state_next", "command"],
            )
        code = self.state_check(x if lay.n_total == nx else x[:nx], ref)
        code = ca.if_else(
            code != HEALTH_OK, code,
            ca.if_else(status != 0, HEALTH_CONTROLLER,
                       ca.if_else(thrust_now <= 0, HEALTH_THRUST, HEALTH_OK)),
        )
        alive = code == HEALTH_OK
        x_next = ca.if_else(alive, xn, x)
        cs_next = ca.if_else(alive, cs_next, cs)
        outs, out_names = [x_next, cs_next, u, aux, status, code], ["x_next", "ctrl_state_next", "u_c", "aux", "status", "health"]
        if not sens.is_ideal:
            outs.append(meas)
            out_names.append("meas")
        return ca.Function(
            f"{self.name}_closed_loop{self._tag}",
            [x, cs, ref, exo, *extra_in], outs,
            ["x", "ctrl_state", "ref", exo.name(), *extra_names], out_names,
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
        parametric loop takes a fifth input ``plant``, a tunable loop then ``gains`` (held).
        """
        n = check_int(n_steps, "n_steps", 1)
        key = ("rollout", n, bool(expand))
        if key not in self._built:
            self._built[key] = rollout_function(
                self.step_function(expand), n, f"{self.name}_rollout{n}{'' if expand else '_mx'}{self._tag}",
                "winds" if self.sensors.is_ideal else "exos", self._held)
        return self._built[key]

    def compiled(self, n_steps: int, *, expand: bool = True, cache_dir=None) -> CompiledFunction:
        """:meth:`rollout`'s signature as C, the step in a loop (:func:`~workbench.simulation.rollout.compile_rollout`)."""
        key = ("compiled", int(n_steps), bool(expand), None if cache_dir is None else str(cache_dir))
        if key not in self._built:
            n = check_int(n_steps, "n_steps", 1)
            self._built[key] = compile_rollout(self.step_function(expand), n, f"{self.name}_rollout{n}{'' if expand else '_mx'}{self._tag}",
                                               "winds" if self.sensors.is_ideal else "exos", self._held, cache_dir=cache_dir)
        return self._built[key]

    # ------------------------------------------------------------------ running
    def matches(self, scenario: Scenario) -> bool:
        """True when ``scenario``'s plant settings are the ones baked into this loop."""
        same = (
            scenario.flapping == self.flapping
            and scenario.substeps == self.substeps
            and scenario.divergence_bound == self.divergence_bound
            and scenario.sensors == self.sensors
            and (scenario.excitation is not None) == self.excited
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
        gains: np.ndarray | None = None,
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
        gains : array, optional
            Tunable loops only: one number per ``controller.tunable_names`` (default
            ``controller.tunable_values()``); the result's settings state them (``"gains"``).

        Returns
        -------
        SimResult
            Never raises for a diverging run (see *Divergence* in the module docstring).

        Raises
        ------
        SimulationError
            Bad settings (backend, horizon not a whole number of samples, sample time or
            plant settings not matching, plant or gains not taken or of the wrong length).
        CodegenError
            The compiled backend could not build.
        """
        if backend not in BACKENDS:
            raise SimulationError(f"backend: expected one of {', '.join(BACKENDS)}, found {backend!r}")
        t_prep = time.perf_counter()
        Ts, N, t, refs, winds, exo, x0, c0, extra = self._inputs(scenario, plant, gains)
        prepare = time.perf_counter() - t_prep
        t_build = time.perf_counter()
        info: dict[str, Any] = {}
        if backend == "python":
            fn = self.step_function(expand)
            build = time.perf_counter() - t_build
            t_run = time.perf_counter()
            raw = _python_loop(fn, x0, c0, refs[:N], exo, extra, stop_output=HEALTH_OUTPUT)
        else:
            M = N if chunk is None else check_int(chunk, "chunk", 1)
            if backend == "compiled":
                comp = self.compiled(M, expand=expand, cache_dir=cache_dir)
                fn = comp.function
                info = {"library": comp.library.name, "key": comp.key, "compiled_now": comp.compiled, "c_source_bytes": comp.source_size}
            else:
                fn = self.rollout(M, expand=expand)
            build = time.perf_counter() - t_build
            t_run = time.perf_counter()
            raw = _chunked(fn, M, x0, c0, refs[:N], exo, extra, stop_output=HEALTH_OUTPUT)
        run_time = time.perf_counter() - t_run
        settings = run_settings(self, scenario, Ts, N, backend, chunk, expand, info, None if plant is None else extra[0])
        if self.tunable:  # the numbers this run's controller flew
            settings["gains"] = dict(zip(self.controller.tunable_names, map(float, extra[-1])))
        timing = {"prepare": prepare, "build": build, "run": run_time}
        t_post = time.perf_counter()
        result = assemble_result(self, design_name or self.name, t, x0, c0, refs, winds, raw, settings, timing,
                                 keep_controller_state)
        timing["assemble"] = time.perf_counter() - t_post
        return result

    def _inputs(self, scenario: Scenario, plant, gains) -> tuple:
        """A run's checked inputs: ``Ts, N, t, refs, winds, exo, x0, c0, held``."""
        if (scenario.excitation is not None) != self.excited:
            raise SimulationError(f"the scenario has {'no' if self.excited else 'an'} excitation, this closed loop was "
                                  f"built {'with' if self.excited else 'without'} one; build a new ClosedLoop")
        if not self.matches(scenario):
            raise SimulationError("the scenario's plant settings (flapping, substeps, divergence bound, "
                                  "uncertainty, sensors) differ from this closed loop's; build a new ClosedLoop")
        Ts = scenario.resolve_sample_time(self.sample_time)
        N = scenario.n_steps(Ts)
        t = np.arange(N + 1) * Ts
        refs, winds, exo = run_inputs(scenario, t, Ts, self.sensors, self.layout, self.excited, self._built)
        a = len(sig.WIND) + N_EXCITATION * self.excited  # the first noise entry of exo
        x0, c0 = self.initial_state(None if self.sensors.is_ideal else exo[0, a : a + N_MEAS])
        return Ts, N, t, refs, winds, exo, x0, c0, held_inputs(self, plant, gains)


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
