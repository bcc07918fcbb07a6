"""ClosedLoop's construction, its arguments and its step Function, checked from outside.

Sources: the docstrings of :class:`workbench.simulation.ClosedLoop` (its parameters, the
defaults of ``for_scenario``, ``initial_state``, the step's inputs and outputs and the health
codes of :data:`workbench.simulation.health.HEALTH_CODES`), the argument-checking rule of
docs/architecture.md (one error naming the argument), and independent computations stated
per test. These tests were written for the survivors of the mutation run of 2026-12-17,
fourth session (docs/mutation.md); each was seen to fail with its mutant planted.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import workbench as wb
from tests.conftest import ROOT
from workbench.errors import ConfigError, SimulationError
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.sensors import SensorChannel, SensorModel

PP = ROOT / "designs" / "jiang2019" / "pp.yaml"
SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
SHORT = Scenario(duration=0.01)


@pytest.fixture(scope="module")
def pp():
    return wb.load_design(PP)


def test_closed_loop_names_a_bad_actuator_or_sensor_model(pp):
    """ClosedLoop takes an ActuatorModel (default: the airframe's) and a SensorModel; anything
    else is one SimulationError naming the argument and what it found."""
    lump = SHORT.lumped(pp.airframe)
    loop = ClosedLoop(pp.controller, pp.airframe, lump)
    assert loop.actuators == pp.airframe.actuator_model()
    with pytest.raises(SimulationError, match=r"^actuators: expected an ActuatorModel, found str$"):
        ClosedLoop(pp.controller, pp.airframe, lump, actuators="servos")
    with pytest.raises(SimulationError, match=r"^sensors: expected a SensorModel, found dict$"):
        ClosedLoop(pp.controller, pp.airframe, lump, sensors={})


def test_for_scenario_builds_the_plain_loop_of_a_design_or_a_controller(pp):
    """ClosedLoop.for_scenario: by default neither parametric nor tunable (its signature), the
    scenario's plant settings copied, the design's airframe unless one is given; a bare
    Controller flies its linearisation's airframe; anything else, and a scenario fixing
    another sample time, is one SimulationError."""
    sc = dataclasses.replace(SHORT, flapping=False, substeps=2, divergence_bound=50.0,
                             sensors=SensorModel(position=SensorChannel(latency=1)))
    loop = ClosedLoop.for_scenario(pp, sc)
    assert (loop.parametric, loop.tunable, loop.excited) == (False, False, False)
    assert loop.controller is pp.controller and loop.airframe is pp.airframe
    assert (loop.flapping, loop.substeps, loop.divergence_bound, loop.sensors) == (False, 2, 50.0, sc.sensors)
    assert loop.matches(sc)
    assert loop.step.name() == f"{pp.controller.name}_closed_loop"
    other = wb.load_airframe(SERVOS)
    assert ClosedLoop.for_scenario(pp, SHORT, airframe=other).airframe is other
    bare = ClosedLoop.for_scenario(pp.controller, SHORT)
    assert bare.controller is pp.controller and bare.airframe is pp.controller.linearization.model.airframe
    assert ClosedLoop.for_scenario(pp.controller, SHORT, airframe=other).airframe is other
    with pytest.raises(SimulationError, match=r"^expected a Design or a Controller, found str$"):
        ClosedLoop.for_scenario("pp", SHORT)
    with pytest.raises(SimulationError, match=r"^the scenario's sample time 0\.002 s differs from the design's"):
        ClosedLoop.for_scenario(pp, dataclasses.replace(SHORT, sample_time=0.002))


def test_step_takes_wind_alone_or_exo(pp):
    """The step's per-sample input is ``wind`` for the paper's loop and ``exo`` once it carries
    more than the wind (the module docstring: "``wind`` becomes ``exo`` = [wind, noise, read
    flags]" with a sensor model; the excitation after the wind in an excited loop), in the
    step, the linear analyses' step and the rollout, so callers can pass it by keyword; and
    ``step_function`` is the SX-expanded step by default (its docstring)."""
    plain = ClosedLoop.for_scenario(pp, SHORT)
    sensed = ClosedLoop.for_scenario(pp, dataclasses.replace(SHORT, sensors=SensorModel(position=SensorChannel(latency=1))))
    excited = ClosedLoop(pp.controller, pp.airframe, SHORT.lumped(pp.airframe), excited=True)
    assert plain.step.name_in() == ["x", "ctrl_state", "ref", "wind"]
    assert plain.analysis_step.name_in() == ["x", "ctrl_state", "ref", "wind", "applied"]
    assert plain.step.name_out() == ["x_next", "ctrl_state_next", "u_c", "aux", "status", "health"]
    assert plain.analysis_step.name_out() == ["x_next", "ctrl_state_next", "command"]
    for loop in (sensed, excited):
        assert loop.n_exo > 2
        assert loop.step.name_in() == ["x", "ctrl_state", "ref", "exo"]
        assert loop.analysis_step.name_in() == ["x", "ctrl_state", "ref", "exo", "applied"]
    assert sensed.step.name_out()[-1] == "meas" and sensed.analysis_step.name_out() == plain.analysis_step.name_out()
    assert sensed.rollout(2).name_in()[3] == "exos" and plain.rollout(2).name_in()[3] == "winds"
    assert plain.rollout(2).name_in() == ["x0", "ctrl_state0", "refs", "winds"]
    assert sensed.rollout(2, expand=False).name_in() == ["x0", "ctrl_state0", "refs", "exos"]
    name = pp.controller.name
    assert (plain.rollout(2).name(), plain.rollout(2, expand=False).name()) == (f"{name}_rollout2", f"{name}_rollout2_mx")
    # step_function(expand=True): the SX-expanded step by default, the MX step otherwise
    assert plain.step_function() is plain.step_expanded and plain.step_function(True) is plain.step_expanded
    assert plain.step_function(False) is plain.step
    x, c = sensed.initial_state()
    by_name = sensed.step(x=x, ctrl_state=c, ref=np.zeros(18), exo=np.zeros(sensed.n_exo))
    assert np.array_equal(np.asarray(by_name["x_next"]), np.asarray(sensed.step(x, c, np.zeros(18), np.zeros(sensed.n_exo))[0]))


def test_thrust_check_reads_the_collective_that_reaches_the_rotor():
    """Health code 5 of the step (workbench/simulation/health.py: the plant's thrust
    ``T_m = m (g - Z_w w - Z_col delta_col) <= 0``) with servos: the thrust of what reaches
    the rotor, the collective servo's position in the loop state (ClosedLoop.rotor_input, "the
    divergence reason's thrust"), not the controller's command. T_m exactly 0 is refused, a
    small positive T_m (0.5 N) is flown; a refused sample freezes the states (x_next = x,
    ctrl_state_next = ctrl_state: the health module's docstring). The collectives are found
    from the model's own thrust Function (linear in delta_col at V = 0)."""
    from workbench.simulation.health import HEALTH_OK, HEALTH_THRUST

    af = wb.load_airframe(SERVOS)
    loop = ClosedLoop.for_scenario(wb.load_design(PP, airframe=af), SHORT)
    x, c = loop.initial_state()
    i = (loop.plant.state_names + loop.actuators.state_names).index("servo_col")
    thrust = lambda col: float(loop.plant.thrust(np.zeros(3), col))  # noqa: E731
    t0, t1 = thrust(0.0), thrust(1.0)
    col_half = (0.5 - t0) / (t1 - t0)
    col_zero = -t0 / (t1 - t0)
    for _ in range(8):  # the float nearest to the root may round to a tiny +-T_m: step to an exact 0
        if thrust(col_zero) == 0.0:
            break
        col_zero = np.nextafter(col_zero, -np.inf if thrust(col_zero) > 0 else np.inf)
    assert thrust(col_zero) == 0.0 and 0.4 < thrust(col_half) < 0.6

    def health(col):
        xx = x.copy()
        xx[i] = col
        out = loop.step(xx, c, np.zeros(18), np.zeros(2))
        return int(out[5]), np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel(), xx

    assert health(x[i])[0] == HEALTH_OK and health(col_half)[0] == HEALTH_OK
    assert health(col_zero)[0] == HEALTH_THRUST
    code, x_next, c_next, xx = health(-0.1)  # within the servo's range (-0.15, 0.3)
    assert code == HEALTH_THRUST and np.array_equal(x_next, xx) and np.array_equal(c_next, c)


@pytest.mark.parametrize("excited", [False, True], ids=["plain", "excited"])
def test_step_reads_noise_and_read_flags_after_the_excitation(pp, excited):
    """The exo input of a loop with sensors is [wind (2), excitation (4, excited loops only),
    bias plus noise (12), read flags of the held entries] (realism.exogenous_samples), and the
    step's ``meas`` output is the sensors module's sample definition: ``reading_k[i] = x_k[i]
    + noise_k[i]`` where the flag is 1, the held reading otherwise (position read every
    second sample here; no latency, so ``seen = reading``). Computed here entry by entry."""
    sensors = SensorModel(position=SensorChannel(every=2))
    loop = ClosedLoop(pp.controller, pp.airframe, SHORT.lumped(pp.airframe), sensors=sensors, excited=excited)
    lay = loop.layout
    assert lay.held == (0, 1, 2) and loop.n_exo == 2 + 4 * excited + 12 + 3
    x, c = loop.initial_state()
    rng = np.random.default_rng(8)
    x[:12] += 0.1 * rng.normal(size=12)
    x[lay.held_slice] = [0.7, -0.8, 0.9]  # the readings held from the last read
    noise = 0.01 * rng.normal(size=12)
    for flags in ([1.0, 1.0, 1.0], [0.0, 1.0, 0.0]):
        exo = np.concatenate([[0.5, -0.5], [0.01, 0.02, -0.02, 0.03] if excited else [], noise, flags])
        meas = np.asarray(loop.step(x, c, np.zeros(18), exo)[6]).ravel()
        want = x[:12] + noise
        for j, i in enumerate(lay.held):
            if not flags[j]:
                want[i] = x[lay.held_slice][j]
        np.testing.assert_allclose(meas, want, rtol=0, atol=1e-15)


def test_parametric_step_at_its_own_numbers_is_the_plain_step():
    """ClosedLoop's docstring: ``parametric`` makes the plant's numbers an input ``plant`` of
    the step (airframe, Delta and B_wind, servo numbers), and the airframe and disturbance
    then only give its default value :attr:`plant_parameters`. So at ``plant_parameters`` the
    parametric step and its linear-analysis step give the plain loop's numbers (the same
    expressions with the numbers as inputs instead of constants: equal to rounding), here
    with servos and the paper's Delta; another plant vector (mass +10 %) gives other numbers."""
    af = wb.load_airframe(SERVOS)
    d = wb.load_design(PP, airframe=af)
    plain = ClosedLoop.for_scenario(d, SHORT)
    par = ClosedLoop.for_scenario(d, SHORT, parametric=True)
    assert par.step.name_in() == ["x", "ctrl_state", "ref", "wind", "plant"]
    assert par.analysis_step.name_in() == ["x", "ctrl_state", "ref", "wind", "applied", "plant"]
    x, c = plain.initial_state()
    rng = np.random.default_rng(21)
    x = x + 1e-2 * rng.normal(size=x.size)
    args = [x, c, 1e-2 * rng.normal(size=18), rng.normal(size=2)]
    applied = plain._trim.commands + 1e-2 * rng.normal(size=4)
    pv = par.plant_parameters
    for want, got in zip(plain.step(*args), par.step(*args, pv)):
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-12, atol=1e-12)
    for want, got in zip(plain.analysis_step(*args, applied), par.analysis_step(*args, applied, pv)):
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-12, atol=1e-12)
    heavier = pv.copy()
    heavier[list(wb.model.helicopter.PARAMETER_NAMES).index("mass")] *= 1.1
    assert not np.allclose(np.asarray(par.step(*args, heavier)[0]), np.asarray(plain.step(*args)[0]), rtol=1e-9, atol=0)


def test_servos_receive_the_quantised_command():
    """With servos (models/jiang2019_servos.yaml: 12-bit steps q per channel) the step feeds the
    servos ``q floor(u / q + 1/2)`` of its command u (ActuatorModel.quantize's formula, computed
    here in numpy), and the linear-analysis step is the same loop broken at that point: so the
    step's x_next equals the analysis step's with that quantised command applied, and differs
    from it with the unquantised command applied."""
    af = wb.load_airframe(SERVOS)
    loop = ClosedLoop.for_scenario(wb.load_design(PP, airframe=af), SHORT)
    q = np.array([c.quantization for c in loop.actuators.channels])
    assert np.all(q > 0)
    x, c = loop.initial_state()
    rng = np.random.default_rng(3)
    x[:12] += 1e-2 * rng.normal(size=12)
    args = [x, c, 1e-2 * rng.normal(size=18), np.array([1.0, -2.0])]
    out = loop.step(*args)
    assert int(out[5]) == 0
    u = np.asarray(out[2]).ravel()
    uq = q * np.floor(u / q + 0.5)
    assert np.all(np.abs(uq - u) > 1e-9)  # off the grid: quantising changes every channel
    broken = np.asarray(loop.analysis_step(*args, uq)[0]).ravel()
    np.testing.assert_allclose(np.asarray(out[0]).ravel(), broken, rtol=1e-13, atol=1e-15)
    assert not np.allclose(np.asarray(loop.analysis_step(*args, u)[0]).ravel(), broken, rtol=0, atol=1e-12)


def test_run_states_its_time_grid_settings_and_timing(pp):
    """ClosedLoop.run's documented result (SimResult's docstring): N = duration / Ts samples
    on the grid t_k = k Ts (N + 1 times), the controller's state kept and the design named by
    the controller by default, the settings of this run (backend, expand = True by default),
    and its timing in seconds: ``prepare``, ``build``, ``run``, ``assemble``, each
    non-negative and within the wall time of the call; ``chunk`` is ignored by the python
    backend, and for the others an integer >= 1 or None (the whole horizon in one call),
    all giving the python backend's numbers."""
    import time

    sc = Scenario(duration=0.02)
    loop = ClosedLoop.for_scenario(pp, sc)
    Ts = loop.sample_time
    N = round(0.02 / Ts)
    t0 = time.perf_counter()
    r = loop.run(sc, backend="python")
    wall = time.perf_counter() - t0
    np.testing.assert_array_equal(r.t, np.arange(N + 1) * Ts)
    assert r.x.shape == (N + 1, loop.nx) and r.u.shape == (N, 4)
    assert r.controller_state is not None and r.controller_state.shape == (N + 1, pp.controller.n_state)
    assert r.design == pp.controller.name and loop.run(sc, backend="python", design_name="mine").design == "mine"
    assert (r.settings["backend"], r.settings["expand"], r.settings["n_steps"]) == ("python", True, N)
    assert set(r.timing) == {"prepare", "build", "run", "assemble"}
    assert all(0.0 <= v <= wall for v in r.timing.values()), r.timing
    # "chunk ... Ignored by "python"" (run's docstring): even a chunk no rollout takes
    np.testing.assert_array_equal(loop.run(sc, backend="python", chunk=0).x, r.x)
    with pytest.raises(ConfigError, match=r"^chunk: expected an integer >= 1, found 0$"):
        loop.run(sc, backend="vm", chunk=0)
    for chunk in (None, 1):  # the whole horizon in one mapaccum(N), or one sample per call
        np.testing.assert_allclose(loop.run(sc, backend="vm", chunk=chunk).x, r.x, rtol=1e-12, atol=1e-12)
    t0 = time.perf_counter()
    v = loop.run(sc, backend="vm", chunk=5)
    wall = time.perf_counter() - t0
    assert (v.settings["backend"], v.settings["chunk"]) == ("vm", 5)
    assert set(v.timing) == set(r.timing) and all(0.0 <= s <= wall for s in v.timing.values()), v.timing


def test_compiled_checks_its_horizon_before_building(pp):
    """ClosedLoop.compiled, like rollout, takes n_steps >= 1: 0 is one ConfigError naming it
    (the argument-checking rule of docs/architecture.md), raised before any C is built."""
    loop = ClosedLoop.for_scenario(pp, SHORT)
    with pytest.raises(ConfigError, match=r"^n_steps: expected an integer >= 1, found 0$"):
        loop.compiled(0)


def test_compiled_run_states_the_library_it_flew(pp):
    """ClosedLoop.run with the compiled backend states its build (``settings["build"]``: the
    library's file name, its key, whether it was compiled by this run, the C size): that of
    ClosedLoop.compiled for the run's chunk and ``expand`` (here the MX rollout, expand=False),
    and its numbers are the python backend's (the same step Function)."""
    sc = Scenario(duration=0.01)
    loop = ClosedLoop.for_scenario(pp, sc)
    r = loop.run(sc, chunk=5, expand=False)
    comp = loop.compiled(5, expand=False)
    b = r.settings["build"]
    assert set(b) == {"library", "key", "compiled_now", "c_source_bytes"}
    assert (b["library"], b["key"], b["c_source_bytes"]) == (comp.library.name, comp.key, comp.source_size)
    assert isinstance(b["compiled_now"], bool) and "_mx" in b["library"]
    assert (r.settings["expand"], r.settings["chunk"]) == (False, 5)
    np.testing.assert_allclose(r.x, loop.run(sc, backend="python", expand=False).x, rtol=1e-12, atol=1e-12)
    # the library is rollout's signature as C (ClosedLoop.compiled's docstring): its name and inputs
    for expand in (False, True):
        fn, vm = loop.compiled(5, expand=expand).function, loop.rollout(5, expand=expand)
        assert (fn.name(), fn.name_in()) == (vm.name(), vm.name_in())
    assert loop.compiled(5).function.name() == f"{pp.controller.name}_rollout5"
    sensed = ClosedLoop.for_scenario(pp, dataclasses.replace(sc, sensors=SensorModel(position=SensorChannel(latency=1))))
    assert sensed.compiled(1).function.name_in() == sensed.rollout(1).name_in() == ["x0", "ctrl_state0", "refs", "exos"]


def test_run_refuses_an_excitation_the_loop_was_not_built_for(pp):
    """ClosedLoop.run: a scenario with an excitation on a loop built without one, and a
    scenario without one on an excited loop, are each one SimulationError saying which
    (docs/excitation.md: the excitation is baked into the loop's inputs; an excited loop is
    another Function)."""
    from workbench.identification.excitation import InputSequence

    excited_sc = dataclasses.replace(SHORT, excitation=InputSequence([0.0, 1.0], np.zeros((2, 4))))
    plain = ClosedLoop.for_scenario(pp, SHORT)
    excited = ClosedLoop.for_scenario(pp, excited_sc)
    assert excited.excited and not plain.excited
    with pytest.raises(SimulationError, match=r"^the scenario has an excitation, this closed loop was built "
                                              r"without one; build a new ClosedLoop$"):
        plain.run(excited_sc, backend="python")
    with pytest.raises(SimulationError, match=r"^the scenario has no excitation, this closed loop was built "
                                              r"with one; build a new ClosedLoop$"):
        excited.run(SHORT, backend="python")


def test_run_starts_the_sensor_memory_with_the_first_noisy_reading(pp):
    """The sensors module's sample definition: ``seen_k[i] = reading_{k - latency[i]}[i]`` with
    ``reading_j = reading_0`` for j < 0, and ``reading_0 = x_0 + bias + noise_0`` (row 0 of
    SensorModel.noise, drawn from the model's own seed). So with a position latency of 2
    samples the controller sees reading_0 at samples 0, 1 and 2: x_0 plus bias plus the
    first row of noise, computed here from SensorModel.noise (ClosedLoop.initial_state's
    ``noise0``)."""
    from workbench.simulation.disturbances import WindModel

    sensors = SensorModel(position=SensorChannel(sigma=0.05, bias=(0.1, 0.0, -0.1), latency=2), seed=9)
    sc = Scenario(duration=0.01, wind=WindModel(mean=(0.0, 0.0), sigma=0.0), sensors=sensors)
    loop = ClosedLoop.for_scenario(pp, sc)
    r = loop.run(sc, backend="python")
    N = r.u.shape[0]
    noise0 = sensors.noise(N)[0]
    assert np.all(noise0[:3] != 0.0) and np.all(sensors.noise(N)[1, :3] != noise0[:3])
    want = r.x[0, :3] + np.array([0.1, 0.0, -0.1]) + noise0[:3]
    for k in range(3):
        np.testing.assert_allclose(r.measurement[k, :3], want, rtol=0, atol=1e-15)


def test_compiled_library_of_a_parametric_loop_takes_the_plant(pp):
    """ClosedLoop.compiled's docstring (rollout's signature as C): a parametric loop's library
    takes the held ``plant`` input as its rollout does (mutation survivor of the fourth
    session (2): the held inputs not passed to compile_rollout)."""
    par = ClosedLoop.for_scenario(pp, SHORT, parametric=True)
    fn = par.compiled(1).function
    assert fn.name_in() == par.rollout(1).name_in() == ["x0", "ctrl_state0", "refs", "winds", "plant"]


def test_compiled_run_flies_the_expanded_step_bit_for_bit(pp):
    """Source: CasADi's virtual machine evaluating the same expanded step (``backend="vm"``),
    and rollout_source's docstring (the C loop gives ``rollout_function``'s numbers bit for
    bit): the default compiled run (``expand=True``) is the SX-expanded step's, not the MX
    step's, which rounds differently (mutation survivor of the fourth session (2))."""
    sc = Scenario(duration=0.1)
    loop = ClosedLoop.for_scenario(pp, sc)
    a, b = loop.run(sc), loop.run(sc, backend="vm")
    assert a.x.tobytes() == b.x.tobytes() and a.u.tobytes() == b.u.tobytes()
