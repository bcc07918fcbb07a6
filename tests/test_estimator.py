"""The controller's state estimator (workbench/design/estimator.py, docs/estimator.md).

Sources, per test:

* the gains: the process noise against its closed form for the (p, v, d) and (Theta, omega)
  chains (the integrals of Phi(s) G G^T Phi(s)^T worked by hand), and the steady-state gain
  against a plain Riccati iteration of the Kalman filter's covariance (numpy, no scipy);
* the prediction and the schedule: a noise-free truth that follows the filter's own model
  (constant acceleration, Eq. 10 at a constant thrust) is reproduced to rounding at every
  sample, with fixes 50 samples late; a snapshot taken at another phase, or a fix applied at
  another one, leaves an error (planted in the tests, by a wrong schedule);
* the latency compensation: against an independent Kalman filter in numpy that applies each
  fix at the instant it was taken (no latency), on random fixes and a varying thrust: the
  delayed filter's estimate, once the fix is seen, is the undelayed one's (Larsen et al.
  1998), to rounding;
* the attitude filter's noise reduction: a Monte Carlo run of white AHRS and gyro noise on a
  still truth, bounded by the Riccati equation's steady-state sigma;
* the controller: the law runs on the estimate (wiring: the same law without estimator fed
  the estimate gives the same command), the design file's section and its errors, verify's
  checks, and the C code equal to the Function along a closed sequence of samples.
"""

from __future__ import annotations

import dataclasses
import casadi as ca
import numpy as np
import pytest

from tests.conftest import ROOT
from workbench.design import load_design
from workbench.design.estimator import NavigationFilter, _discrete_noise, translational_transition
from workbench.errors import ConfigError, DesignError
from workbench.model import load_airframe
from workbench.model.helicopter import HeliModel

AIRFRAME = ROOT / "models" / "jiang2019.yaml"
ESTIMATED = ROOT / "designs" / "jiang2019" / "estimated" / "lqr_output_ism.yaml"
TS = 0.001


def _filter(**kw) -> NavigationFilter:
    base = dict(sample_time=TS, gnss_every=100, gnss_latency=50, position_sigma=0.02, velocity_sigma=0.05,
                acceleration_noise=0.5, disturbance_drift=2.0, attitude_sigma=0.0087, rate_sigma=0.0055,
                angular_acceleration_noise=5.0, computation_delay=1)
    return NavigationFilter(**(base | kw))


@pytest.fixture(scope="module")
def model():
    return HeliModel(load_airframe(AIRFRAME), flapping=False)


def _function(est: NavigationFilter, model) -> ca.Function:
    """(state, meas, first, T_m, u) -> (estimate, state_next): the filter alone, one sample."""
    s, z = ca.SX.sym("s", est.n_state), ca.SX.sym("z", 12)
    first, T, u = ca.SX.sym("first"), ca.SX.sym("T"), ca.SX.sym("u", 4)
    xhat, parts = est.correct(s, z, first)
    return ca.Function("nav", [s, z, first, T, u], [xhat, est.predict(parts, model, T, u)])


# ----------------------------------------------------------------------------- gains
def test_process_noise_is_the_closed_form_of_the_chains():
    """Q of (p, v, d) with white noise q_a on v' and q_d on d', and of (Theta, omega) with q
    on omega': the integrals worked by hand (e.g. int_0^T (s^2/2)^2 ds = T^5/20)."""
    T, qa, qd = 0.1, 0.5, 2.0
    A = np.array([[0.0, 1, 0], [0, 0, 1], [0, 0, 0]])
    Q = _discrete_noise(A, np.diag([0.0, qa**2, qd**2]), T)
    by_hand = qd**2 * np.array([[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]])
    by_hand += qa**2 * np.array([[T**3 / 3, T**2 / 2, 0], [T**2 / 2, T, 0], [0, 0, 0]])
    np.testing.assert_allclose(Q, by_hand, rtol=1e-10, atol=1e-18)
    np.testing.assert_array_equal(translational_transition(T), [[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])


def _riccati_iteration(F, H, Q, R, n=20000):
    P = np.eye(F.shape[0])
    for _ in range(n):
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        P = F @ (P - K @ H @ P) @ F.T + Q
    return P @ H.T @ np.linalg.inv(H @ P @ H.T + R)


def test_gains_are_the_steady_state_of_the_kalman_filter():
    est = _filter()
    T = 100 * TS
    A3 = np.array([[0.0, 1, 0], [0, 0, 1], [0, 0, 0]])
    Qt = _discrete_noise(A3, np.diag([0.0, 0.5**2, 2.0**2]), T)
    K = _riccati_iteration(translational_transition(T), np.eye(2, 3), Qt, np.diag([0.02**2, 0.05**2]))
    np.testing.assert_allclose(est.translational_gain, K, rtol=1e-8)
    Fa = np.array([[1.0, TS], [0, 1]])
    Qa = 5.0**2 * np.array([[TS**3 / 3, TS**2 / 2], [TS**2 / 2, TS]])
    Ka = _riccati_iteration(Fa, np.eye(2), Qa, np.diag([0.0087**2, 0.0055**2]), n=200000)
    np.testing.assert_allclose(est.attitude_gain, Ka, rtol=1e-6)
    for M in est.error_dynamics().values():
        assert np.max(np.abs(np.linalg.eigvals(M))) < 1


def test_bad_settings_are_refused_by_name():
    with pytest.raises(DesignError, match="gnss.latency"):
        _filter(gnss_latency=100)
    with pytest.raises(DesignError, match="position_sigma"):
        _filter(position_sigma=0.0)
    with pytest.raises(DesignError, match="computation_delay"):
        _filter(computation_delay=2)


# ----------------------------------------------------------------------------- schedule
def _readings(truth, every, latency):
    """What the controller sees at each sample: the fix of the last read instant
    ``every * j`` (a reading at samples k % every == 0), ``latency`` samples late
    (sensors.py's model: reading_j = reading_0 for j < 0)."""
    n = truth.shape[0]
    read = np.array([truth[(k // every) * every] for k in range(n)])
    return np.array([read[max(k - latency, 0)] for k in range(n)])


def _run(f, est, meas, thrust, u):
    s = est.initial_state(u)
    out = []
    for k in range(meas.shape[0]):
        xhat, s = f(s, meas[k], 1.0 if k == 0 else 0.0, thrust[k], u)
        out.append(np.asarray(xhat).ravel())
    return np.array(out)


def _hover_command(model):
    from workbench.model.linearization import FeedbackLinearization
    return FeedbackLinearization(model).hover_trim().commands


def test_a_truth_that_follows_the_model_is_reproduced_with_late_fixes(model):
    """Constant thrust T = m (g - a_z) at zero attitude and rates gives V' = (0, 0, a_z)
    (Eq. 10); the fixes of that trajectory, read every 100 samples and seen 50 later,
    leave the estimate on the truth at every sample, to rounding."""
    est = _filter()
    af = model.airframe
    u = _hover_command(model)
    assert np.allclose(np.asarray(model.rotational(np.zeros(3), u, np.zeros(3))).ravel(), 0, atol=1e-12)
    n, a_z = 400, 0.8
    t = np.arange(n) * TS
    p0, v0 = np.array([1.0, -2.0, 0.5]), np.array([0.3, -0.7, 0.2])
    P = p0 + np.outer(t, v0) + np.outer(0.5 * t**2, [0, 0, a_z])
    V = v0 + np.outer(t, [0, 0, a_z])
    truth = np.hstack([P, V, np.zeros((n, 6))])
    seen = truth.copy()
    seen[:, :6] = _readings(truth[:, :6], 100, 50)
    thrust = np.full(n, af.mass * (af.gravity - a_z))
    f = _function(est, model)
    xhat = _run(f, est, seen, thrust, u)
    np.testing.assert_allclose(xhat[:, :6], truth[:, :6], rtol=0, atol=1e-9)
    # the same fixes taken for fresh (an estimator told latency 0): the corrections are wrong
    fresh = _filter(gnss_latency=0)
    wrong = _run(_function(fresh, model), fresh, seen, thrust, u)
    assert np.max(np.abs(wrong[:, :3] - truth[:, :3])) > 1e-4


def test_latency_compensation_equals_a_filter_without_latency(model):
    """Random fixes and a varying thrust: at every sample from a fix's arrival on, the
    delayed filter's (p, v) are those of a plain Kalman filter (numpy) that applied the fix
    at the instant it was taken, with the same gain."""
    est = _filter(gnss_every=20, gnss_latency=7)
    af = model.airframe
    u = _hover_command(model)
    rng = np.random.default_rng(3)
    n = 200
    thrust = af.mass * af.gravity * (1 + 0.05 * rng.standard_normal(n))
    fixes = rng.normal(size=(n, 6))  # a fix's numbers: what matters is that both filters get the same
    fixes[0] = 0.0
    seen = np.zeros((n, 12))
    seen[:, :6] = _readings(fixes, 20, 7)
    xhat = _run(_function(est, model), est, seen, thrust, u)

    K, Phi = est.translational_gain, translational_transition(TS)
    ref = np.zeros((n, 6))
    x = np.zeros((3, 3))  # per axis (p, v, d); starts from the first reading (zeros)
    for k in range(n):
        if k % 20 == 0 and k > 0:
            for i in range(3):
                x[i] += K @ (fixes[k][[i, 3 + i]] - x[i][:2])
        ref[k] = np.concatenate([x[:, 0], x[:, 1]])
        a = np.array([0.0, 0.0, af.gravity - thrust[k] / af.mass])  # Eq. (10) at zero attitude
        for i in range(3):
            x[i] = Phi @ x[i] + np.array([TS**2 / 2, TS, 0.0]) * a[i]
    arrived = np.arange(n) % 20 >= 7  # the period's fix has been seen
    np.testing.assert_allclose(xhat[arrived, :6], ref[arrived], rtol=0, atol=1e-10)
    assert np.max(np.abs(xhat[~arrived, :6] - ref[~arrived])) > 0.1  # before it is seen, the two differ


def test_the_attitude_filter_reduces_the_noise_as_the_riccati_equation_says(model):
    """At hover with white AHRS and gyro noise (the realistic study's sigmas), the estimate's
    error is within the steady-state sigma of the Kalman filter (20 000 samples), far below
    the readings' own."""
    est = _filter()
    u = _hover_command(model)
    rng = np.random.default_rng(11)
    n = 20000
    seen = np.zeros((n, 12))
    seen[:, 6:9] = 0.0087 * rng.standard_normal((n, 3))
    seen[:, 9:12] = 0.0055 * rng.standard_normal((n, 3))
    af = model.airframe
    err = _run(_function(est, model), est, seen, np.full(n, af.mass * af.gravity), u)[:, 6:12]  # truth: 0
    rms = np.sqrt(np.mean(err[2000:] ** 2, axis=0))
    sigma = est.steady_state_sigma()["attitude"]
    # this truth has none of the process noise the filter allows for, so its error is at
    # most the Riccati sigma (the bound holds with 15 % of sampling spread), and it is the
    # attitude that the gyro smooths: 15 times below the AHRS's own noise
    assert np.all(rms[:3] <= 1.15 * sigma[0]) and np.all(rms[3:] <= 1.15 * sigma[1]), (rms, sigma)
    assert np.all(rms[:3] < 0.0087 / 15)


# ----------------------------------------------------------------------------- the controller
@pytest.fixture(scope="module")
def estimated():
    return load_design(ESTIMATED, airframe=load_airframe(ROOT / "models" / "jiang2019_servos.yaml"))


def test_the_law_runs_on_the_estimate(estimated):
    """Wiring: the controller with the estimator equals the same law without it, fed the
    estimate the filter gives (on a sample after the first, with a state whose estimate
    differs from the reading)."""
    ctrl = estimated.controller
    est = ctrl.estimator
    plain = dataclasses.replace(ctrl, estimator=None)
    rng = np.random.default_rng(2)
    x = ctrl.initial_state()
    x[2] = 1.0
    n_law = plain.n_state
    x[n_law:] = np.concatenate([rng.normal(size=24) * 0.05, [50.0], x[n_law + 25:]])  # phase 50: a fix applies
    meas = rng.normal(size=12) * 0.05
    ref = np.zeros(18)
    s, z, first = ca.SX.sym("s", est.n_state), ca.SX.sym("z", 12), ca.SX.sym("first")
    xhat = np.asarray(ca.Function("c", [s, z, first], [est.correct(s, z, first)[0]])(x[n_law:], meas, 0.0)).ravel()
    assert np.max(np.abs(xhat - meas)) > 1e-3
    # the command (often at its rate limit from the hover trim) and the aux outputs (the
    # errors, sliding variables and virtual inputs, before any limit)
    for i in (0, 2):
        out_est = np.asarray(ctrl.step(x, meas, ref)[i]).ravel()
        out_plain = np.asarray(plain.step(x[:n_law], xhat, ref)[i]).ravel()
        np.testing.assert_allclose(out_est, out_plain, rtol=1e-13, atol=1e-13)
    aux_raw = np.asarray(plain.step(x[:n_law], meas, ref)[2]).ravel()
    assert np.max(np.abs(out_est - aux_raw)) > 1e-6


def test_the_design_file_section_and_its_errors(tmp_path, estimated, capsys):
    est = estimated.estimator
    assert (est.gnss_every, est.gnss_latency, est.computation_delay) == (100, 50, 1)
    assert estimated.controller.state_names[-est.n_state:] == est.state_names
    text = ESTIMATED.read_text().replace("latency: 50", "latency: 100")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("../../../models", str(ROOT / "models")))
    with pytest.raises(ConfigError, match=r"estimator.*latency"):
        load_design(bad)
    from workbench.cli import main

    assert main(["verify", str(bad)]) != 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    assert str(bad) in err and "estimator.gnss.latency" in err and "100" in err, err


def test_verify_checks_the_schedule_against_the_sensors(estimated):
    from workbench.simulation.scenario import Scenario
    from workbench.simulation.sensors import SensorChannel, SensorModel
    from workbench.verification.checks import _estimator_checks

    gnss = SensorChannel(every=100, latency=50)
    good = Scenario(duration=TS, sensors=SensorModel(position=gnss, velocity=gnss, computation_delay=1))
    checks = {c.name: c for c in _estimator_checks(estimated, good)}
    assert checks["schedule"].passed and checks["translation_error_dynamics"].passed
    M = estimated.estimator.error_dynamics()["attitude"]
    assert checks["attitude_error_dynamics"].value == pytest.approx(max(abs(np.linalg.eigvals(M))), rel=1e-12)
    ideal = {c.name: c for c in _estimator_checks(estimated, None)}
    assert ideal["schedule"].passed is False and "every 1 latency 0" in ideal["schedule"].detail
    late = Scenario(duration=TS, sensors=SensorModel(position=gnss, velocity=SensorChannel(every=100, latency=40),
                                                     computation_delay=1))
    assert {c.name: c for c in _estimator_checks(estimated, late)}["schedule"].value == 1.0


def test_c_code_equals_the_function_along_a_run(tmp_path, estimated):
    """The generated C (through its harness) against the step Function over 300 closed
    samples (its own state fed back) with noisy readings and fixes every 100 samples: the
    estimator's schedule, snapshot and latency run in the C as in the Function, 1e-12."""
    from workbench.codegen import build_c, generate_c, load_c

    result = generate_c(estimated, tmp_path)
    build_c(tmp_path)
    c = load_c(tmp_path)
    assert result.description["estimator"]["gnss"] == {"every": 100, "latency": 50, "position_sigma": 0.02,
                                                       "velocity_sigma": 0.05}
    f = estimated.controller.step
    rng = np.random.default_rng(4)
    x_c = x_f = estimated.controller.initial_state()
    truth = np.zeros(12)
    fix = truth[:6].copy()
    for k in range(300):
        if k % 100 == 50:
            fix = truth[:6] + rng.normal(size=6) * 0.02
        meas = np.concatenate([fix, rng.normal(size=6) * 0.005])
        out = c.step(x_c, meas, np.zeros(18))
        fu, fx, _, _ = (np.asarray(v, dtype=float).ravel() for v in f(x_f, meas, np.zeros(18)))
        np.testing.assert_allclose(out.u_c, fu, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.state_next, fx, rtol=1e-12, atol=1e-12)
        x_c, x_f = np.asarray(out.state_next), fx
    assert x_f[estimated.controller.state_names.index("est_phase")] == 0.0  # 300 samples: phase back at 0


# ----------------------------------------------------------------------------- the realistic world
@pytest.mark.slow
def test_the_tuned_design_flies_the_realistic_world_with_its_estimator():
    """designs/jiang2019/tuned/realistic/lqr_output_ism (docs/tuning.md#results): in the
    realistic study (servos, IMU/AHRS noise, 10 Hz GNSS 50 ms late, one sample of delay) it
    survives with actuation ok and the windowed RMS that tune reported (0.170 m, 5 %); its
    estimate of the position is closer to the truth than the held GNSS reading is. The same
    numbers without the estimator, reading the raw sensors, do not fly: the estimator is what
    makes the difference (a divergence, or a saturated cyclic)."""
    from workbench.simulation.closed_loop import ClosedLoop
    from workbench.simulation.metrics import compute_metrics
    from workbench.study import load_study

    study = load_study(ROOT / "designs" / "jiang2019" / "study_realistic.yaml")
    design = load_design(ROOT / "designs" / "jiang2019" / "tuned" / "realistic" / "lqr_output_ism" /
                         "lqr_output_ism_tuned.yaml", airframe=study.airframe)
    sc = study.scenario
    result = ClosedLoop.for_scenario(design, sc).run(sc)
    m = compute_metrics(result, window_start=10.0)
    assert not result.diverged and m.actuation == "ok", (result.divergence_reason, m.actuation_detail)
    assert m.rms_position_error_window == pytest.approx(0.170, rel=0.05)
    names = result.controller_state_names
    i = names.index("ctrl_est_px") if "ctrl_est_px" in names else names.index("est_px")
    n = result.measurement.shape[0]
    # row k of the controller state enters sample k: its prediction x_k^- of the state at k
    est_err = result.controller_state[1:n, i:i + 3] - result.x[1:n, 0:3]
    raw_err = result.measurement[1:n, 0:3] - result.x[1:n, 0:3]
    assert np.sqrt(np.mean(est_err ** 2)) < 0.5 * np.sqrt(np.mean(raw_err ** 2))
    raw = ClosedLoop.for_scenario(dataclasses.replace(design.controller, estimator=None), sc,
                                  airframe=design.airframe).run(sc)
    m_raw = compute_metrics(raw, window_start=10.0)
    assert raw.diverged or m_raw.actuation != "ok"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["lqr_output_ism", "pp_output_ism", "hinf_output_ism"])
def test_the_tuned_realistic_designs_pass_verify_in_their_study(name, capsys):
    """Issue 13's tuned designs in the realistic world (designs/jiang2019/tuned/realistic/):
    each file reloads, carries the estimator, and `workbench verify --study
    study_realistic.yaml` passes it (exit 0): Theorem 1 with C_d = 1 and its margin, the
    estimator's error dynamics and schedule, and the periodic loop's monodromy matrix, its
    time-domain gain margins (x2 and x1/2 per input and all at once) and delay margin."""
    from workbench.cli import main

    path = ROOT / "designs" / "jiang2019" / "tuned" / "realistic" / name / f"{name}_tuned.yaml"
    if not path.exists():
        pytest.fail(f"{path} is missing: docs/tuning.md#results says it was tuned")
    assert load_design(path).estimator is not None
    study = ROOT / "designs" / "jiang2019" / "study_realistic.yaml"
    assert main(["verify", str(path), "--study", str(study)]) == 0, capsys.readouterr().out[-2000:]


def test_the_periodic_loop_is_judged_at_the_estimator_s_phase(estimated, monkeypatch):
    """verify's monodromy matrix (workbench/simulation/linear.py) multiplies one Jacobian per
    sample of the period, each at that sample's receiver phase: with fixes every 4 samples,
    2 late (sensors and estimator alike), the loop is stable. Taken all at the fixed point's
    own phase (1, after one sample: never the phase of a correction), the filter would never
    correct and the monodromy matrix would have the predictor's double integrators: a
    spectral radius of at least 1."""
    import workbench.simulation.linear as linear
    from workbench.simulation.closed_loop import ClosedLoop
    from workbench.simulation.scenario import Scenario
    from workbench.simulation.sensors import SensorChannel, SensorModel

    est = dataclasses.replace(estimated.estimator, gnss_every=4, gnss_latency=2)
    ctrl = dataclasses.replace(estimated.controller, estimator=est)
    gnss = SensorChannel(every=4, latency=2)
    sc = Scenario(duration=TS, sensors=SensorModel(position=gnss, velocity=gnss, computation_delay=1))
    loop = ClosedLoop.for_scenario(ctrl, sc, airframe=estimated.airframe)
    lin, _ = linear.linearize_loop(loop).without(ctrl.discontinuous_state_names)
    assert linear.read_period(loop) == 4
    rho = linear.periodic_spectral_radius(loop, lin)
    assert rho < 1 - 1e-9
    # the loop broken at the plant input at each phase, closed again in numpy: the same
    # monodromy (a consistency check of two Jacobian paths, not an independent oracle)
    phases = linear.phase_matrices(loop, lin)
    assert len(phases) == 4 and linear.perturbed_spectral_radius(phases) == pytest.approx(rho, rel=1e-9)
    monkeypatch.setattr(linear, "_at_phase", lambda loop, c, k: c)
    assert linear.periodic_spectral_radius(loop, lin) >= 1 - 1e-12


def test_the_perturbed_periodic_loop_against_hand_worked_cases():
    """`perturbed_spectral_radius` (the time-domain margins of a periodic loop, verify's
    ``periodic_gain_margin`` and ``periodic_delay_margin``) on scalar loops worked by hand:
    two phases z+ = a_k z + b_k g u, u = c z give rho = |(a_0 + g b_0 c)(a_1 + g b_1 c)|^(1/2);
    one phase with d samples of delay, z+ = a z + b g u_{k-d}, has the characteristic
    polynomial lambda^(d+1) - a lambda^d - b g c."""
    from workbench.simulation.linear import perturbed_spectral_radius

    one = np.ones((1, 1))
    phases = [(0.5 * one, 0.3 * one, one, 0 * one), (0.9 * one, -0.2 * one, one, 0 * one)]
    for g in (1.0, 2.0, 0.5, 4.0):
        expected = abs((0.5 + 0.3 * g) * (0.9 - 0.2 * g)) ** 0.5
        assert perturbed_spectral_radius(phases, [g]) == pytest.approx(expected, rel=1e-12)
    a, b, c = 0.95, -0.1, 1.0
    single = [(a * one, b * one, c * one, 0 * one)]
    for d in (0, 1, 2, 5):
        for g in (1.0, 3.0):
            poly = [1.0, -a - b * g * c] if d == 0 else np.concatenate([[1.0, -a], np.zeros(d - 1), [-b * g * c]])
            roots = np.roots(poly)
            assert perturbed_spectral_radius(single, [g], delay=d) == pytest.approx(max(abs(roots)), rel=1e-9)
    # a feedthrough D: a = g (c z + D a) -> a = g c z / (1 - g D)
    feed = [(a * one, b * one, c * one, 0.25 * one)]
    assert perturbed_spectral_radius(feed, [2.0]) == pytest.approx(abs(a + b * 2.0 * c / (1 - 2.0 * 0.25)), rel=1e-12)


@pytest.mark.slow
def test_campaign_lanes_fly_the_estimator_with_the_scalar_rollout_s_bits():
    """Campaigns fly runs in SIMD lanes (workbench/simulation/lanes.py), each lane bit for bit
    the scalar compiled rollout; the estimator's operations (the phase comparisons, the
    selects of a fix's correction) are among them: three wind seeds of the realistic world,
    3 s, the tuned H-infinity design with its estimator, equal to ClosedLoop.run."""
    from workbench.simulation.closed_loop import ClosedLoop
    from workbench.simulation.lanes import run_lanes
    from workbench.study import load_study

    study = load_study(ROOT / "designs" / "jiang2019" / "study_realistic.yaml")
    design = load_design(ROOT / "designs" / "jiang2019" / "tuned" / "realistic" / "hinf_output_ism" /
                         "hinf_output_ism_tuned.yaml", airframe=study.airframe)
    sc = dataclasses.replace(study.scenario, duration=3.0)
    loop = ClosedLoop.for_scenario(design, sc)
    runs = [dataclasses.replace(sc, seed=s) for s in range(3)]
    for s, lane in zip(runs, run_lanes(loop, runs)):
        alone = loop.run(s)
        np.testing.assert_array_equal(lane.x, alone.x)
        np.testing.assert_array_equal(lane.controller_state, alone.controller_state)


def test_a_heading_read_modulo_two_pi_crosses_pi_without_a_swing(model):
    """An AHRS reports psi modulo 2 pi. A yaw at 1 rad/s through +pi: the reading jumps from
    +pi to -pi, and the estimate's heading (compared modulo 2 pi, as the law's heading error,
    Sec. 2.1 in model/linearization.py) stays within 1e-3 rad of the truth. Found by the
    mutation run V (docs/mutation.md): without the wrapped innovation the filter swung the
    long way round, 2.75 rad off 10 samples after the wrap."""
    est = _filter()
    u = _hover_command(model)
    af = model.airframe
    n = 200
    t = np.arange(n) * TS
    psi_true = np.pi - 0.05 + 1.0 * t  # crosses pi at t = 0.05 s
    seen = np.zeros((n, 12))
    seen[:, 8] = np.angle(np.exp(1j * psi_true))  # wrapped to (-pi, pi]
    seen[:, 11] = 1.0  # the yaw rate, constant
    xhat = _run(_function(est, model), est, seen, np.full(n, af.mass * af.gravity), u)
    err = np.angle(np.exp(1j * (xhat[:, 8] - psi_true)))
    assert np.any(np.diff(seen[:, 8]) < -6)  # the reading did wrap
    assert np.max(np.abs(err)) < 1e-3, np.max(np.abs(err))
