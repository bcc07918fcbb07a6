"""The realistic closed loop (servos, sensors, delays) checked in the loop, not model by model.

Every test drives :class:`workbench.simulation.ClosedLoop` (its ``analysis_step`` or its
``run``) and compares with an analytic response, an independent numpy implementation
(tests/reference/numpy_helicopter.py) or the sample-by-sample definition of
:mod:`workbench.simulation.sensors`. Each docstring states its source, and the bug planted in a
copy of the package to watch the test fail (what it gave).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.reference.numpy_helicopter import NumpyHelicopter, rk4
from workbench.design import load_design
from workbench.model import FeedbackLinearization, HeliModel, load_airframe
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.disturbances import WindModel
from workbench.simulation.metrics import compute_metrics
from workbench.simulation.references import hover, step
from workbench.simulation.rollout import reference_samples
from workbench.simulation.sensors import SensorChannel, SensorModel

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml"
PAPER = ROOT / "models" / "jiang2019.yaml"
SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
NO_WIND = WindModel(mean=(0.0, 0.0), sigma=0.0)
#: A reference that moves the helicopter, so that the measured signals are not constant.
MOVE = step(0.05, (0.0, 0.0, 0.0), (1.0, -1.0, -1.0))


@pytest.fixture(scope="module")
def paper_design():
    """PP + output ISM on Table 1 (no actuators: ideal servos, no limits)."""
    return load_design(DESIGN, airframe=load_airframe(PAPER))


@pytest.fixture(scope="module")
def servo_design():
    """PP + output ISM on the airframe with servos (models/jiang2019_servos.yaml)."""
    return load_design(DESIGN, airframe=load_airframe(SERVOS))


def _drive_servos(loop: ClosedLoop, applied: np.ndarray, n: int) -> np.ndarray:
    """The loop state after each of ``n`` samples of the expanded ``analysis_step`` with
    ``applied`` held, from the hover fixed point; (n + 1, n_total)."""
    f = loop.analysis_step.expand()
    x, c = loop.initial_state()
    refs = reference_samples(hover(), np.arange(n) * loop.sample_time)
    out = [x]
    for k in range(n):
        xn, c, _ = f(x, c, refs[k], np.zeros(loop.n_exo), applied)
        x, c = np.asarray(xn).ravel(), np.asarray(c).ravel()
        out.append(x)
    return np.array(out)


# ============================================================================ servos in the loop
def test_collective_servo_step_is_the_analytic_ramp_then_exponential(servo_design):
    """Source: analytic. The first-order servo dz/dt = clip((A - z)/tau, -R, R) from z = 0
    (hover trim) ramps at R until t1 = (A - R tau)/R, then z = A - R tau exp(-(t - t1)/tau).

    In the loop: the collective servo of models/jiang2019_servos.yaml (tau 30 ms, R 2.3 rad/s)
    inside ``analysis_step`` (expanded) with 10 RK4 substeps per 1 ms sample, the applied
    command a step of A = 0.2 rad on col, the others at trim. Measured: the ramp equals R t to
    1.4e-15; the largest error, 1.7e-8, is at the kink t1 (RK4 across the clip); 4.8e-7 with
    1 substep. Tolerance 5e-8.

    Planted (copy of the package): the rate limit ignored (``ServoChannel._clip`` returning
    the rate unclipped): ramp error 0.058 rad, fails.
    """
    sc = Scenario(duration=1.0, reference=hover(), wind=NO_WIND, uncertainty="none", flapping=False, substeps=10)
    loop = ClosedLoop.for_scenario(servo_design, sc)
    A, R, tau = 0.2, 2.3, 0.03
    ch = loop.actuators.channels[0]
    assert (ch.time_constant, ch.rate_limit) == (tau, R)
    X = _drive_servos(loop, np.array([A, 0.0, 0.0, 0.0]), 300)
    assert np.all(np.isfinite(X))
    z = X[:, loop.nx + loop.actuators.state_names.index("servo_col")]
    t = np.arange(z.size) * loop.sample_time
    t1 = (A - R * tau) / R
    analytic = np.where(t < t1, R * t, A - R * tau * np.exp(-(t - t1) / tau))
    err = np.abs(z - analytic)
    assert err[t < t1].max() < 1e-14
    assert err.max() < 5e-8, f"max error {err.max():.3g} at t = {t[err.argmax()]:.4f}"
    assert abs(z[-1] - A) < 1e-4  # settled: R tau exp(-(0.3 - t1)/tau) = 2e-5


def test_second_order_lon_servo_without_rate_limit_is_the_underdamped_step(servo_design, tmp_path):
    """Source: analytic. Without a rate limit the lon servo is d'' = wn^2 (A - d) - 2 zeta wn d',
    whose step from rest is A (1 - exp(-zeta wn t) (cos wd t + zeta / sqrt(1 - zeta^2) sin wd t)),
    wd = wn sqrt(1 - zeta^2).

    In the loop: a copy of models/jiang2019_servos.yaml without lon's rate_limit (wn 40,
    zeta 0.7), ``analysis_step`` with 10 substeps, applied lon step A = 0.2 rad (its asked
    rate wn/(2 zeta) A = 5.7 rad/s is above the removed 3 rad/s: the file's servo would not
    follow this curve; measured: the file's servo is 0.046 rad off). Measured max error
    2.9e-13 rad (position), 8.7e-12 rad/s (rate) over 200 ms; tolerances 1e-9, 1e-7.

    Planted (copy): ``2.0 * zeta * wn`` -> ``zeta * wn`` in ``ServoChannel.derivative``:
    error 0.033 rad, fails.
    """
    data = yaml.safe_load(SERVOS.read_text())
    del data["actuators"]["lon"]["rate_limit"]
    path = tmp_path / "no_lon_rate_limit.yaml"
    path.write_text(yaml.safe_dump(data))
    af = load_airframe(path)
    design = load_design(DESIGN, airframe=af)
    sc = Scenario(duration=1.0, reference=hover(), wind=NO_WIND, uncertainty="none", flapping=False, substeps=10)
    loop = ClosedLoop.for_scenario(design, sc)
    A, wn, zeta = 0.2, 40.0, 0.7
    assert loop.actuators.channels[1].rate_limit is None
    X = _drive_servos(loop, np.array([0.0, A, 0.0, 0.0]), 200)
    names = loop.actuators.state_names
    d = X[:, loop.nx + names.index("servo_lon")]
    r = X[:, loop.nx + names.index("servo_lon_rate")]
    t = np.arange(d.size) * loop.sample_time
    wd = wn * np.sqrt(1 - zeta**2)
    e = np.exp(-zeta * wn * t)
    analytic = A * (1 - e * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)))
    analytic_rate = A * wn / np.sqrt(1 - zeta**2) * e * np.sin(wd * t)
    assert np.abs(d - analytic).max() < 1e-9, np.abs(d - analytic).max()
    assert np.abs(r - analytic_rate).max() < 1e-7, np.abs(r - analytic_rate).max()
    # other channels stay at trim
    assert np.all(X[:, loop.nx + names.index("servo_col")] == 0.0)


# ============================================================================ sensors in the loop
def test_position_noise_in_the_loop_has_the_stated_sigma(paper_design):
    """Source: the issue's requirement (noise of the stated sigma on what the controller sees)
    and the sampling distribution of a normal standard deviation: with N samples the sample
    std has standard error sigma / sqrt(2 (N - 1)), the mean sigma / sqrt(N).

    Position sigma (0.02, 0.02, 0.05) m, the rest ideal, 20 s at 1 ms (N = 20000), in the loop
    with a moving reference and the paper's wind. measurement - x[:-1, :12] on x, y, z must have
    std within 4 standard errors (2.8 % of sigma) of sigma and mean within 4 standard errors of 0;
    the lag-1 correlation within 4 / sqrt(N) of 0 (white); the other entries are exact (== 0).
    Measured (seeds 11 / 5): std off by -1.27, 0.22, 0.07 standard errors, mean by -0.01, 2.17,
    -0.61, lag-1 correlation 0.66, 1.39, 0.04 times 1 / sqrt(N).

    Planted (copy): ``fresh = x + 1.05 * noise`` in ``realism.sense``: x std 8.7 standard
    errors off, fails.
    """
    sigma = (0.02, 0.02, 0.05)
    sens = SensorModel(position=SensorChannel(sigma=sigma), seed=11)
    sc = Scenario(duration=20.0, reference=MOVE, sensors=sens, seed=5)
    loop = ClosedLoop.for_scenario(paper_design, sc)
    r = loop.run(sc, backend="vm")
    assert not r.diverged
    N = r.u.shape[0]
    assert N >= 20000
    diff = r.measurement - r.x[:-1, :12]
    for i, s in enumerate(sigma):
        d = diff[:, i]
        se_std = s / np.sqrt(2 * (N - 1))
        z_std = (d.std(ddof=1) - s) / se_std
        z_mean = d.mean() / (s / np.sqrt(N))
        rho1 = np.corrcoef(d[1:], d[:-1])[0, 1]
        assert abs(z_std) < 4, f"entry {i}: std {d.std(ddof=1):.5g} vs {s}, {z_std:.2f} standard errors"
        assert abs(z_mean) < 4, f"entry {i}: mean {d.mean():.3g}, {z_mean:.2f} standard errors"
        assert abs(rho1) < 4 / np.sqrt(N), f"entry {i}: lag-1 correlation {rho1:.3g}"
    assert np.all(r.measurement[:, 3:] == r.x[:-1, 3:12])


@pytest.mark.parametrize("k", [1, 5])
def test_latency_hold_and_bias_are_exact_in_the_loop(paper_design, k):
    """Source: the definition of one sample (workbench/simulation/sensors.py docstring):
    seen_k[i] = reading_{k - latency}[i] (reading_j = reading_0 for j < 0), reading held between
    reads every ``every`` samples, reading = x + bias. No noise, so every identity is bit-exact.

    Position latency k (k = 1, 5), attitude read every 4 samples, velocity bias
    (0.1, -0.2, 0.3) m/s, body rates ideal; 0.5 s of a moving reference with the paper's wind.
    measurement[k:, P] == x[:N - k, P]; measurement[:k, P] == x[0, P]; the attitude is
    x[4 floor(j / 4)]; the velocity is x + bias as numpy adds it; the rates are x.

    Planted (copy, one at a time): latency 1 read as 0 (``reading[i] if lat[i] <= 1`` in
    ``realism.sense``): k = 1 fails on the position shift; the hold ignored (``reading =
    fresh``): the attitude check fails.
    """
    bias = (0.1, -0.2, 0.3)
    sens = SensorModel(position=SensorChannel(latency=k), attitude=SensorChannel(every=4),
                       velocity=SensorChannel(bias=bias))
    sc = Scenario(duration=0.5, reference=MOVE, sensors=sens, seed=5)
    loop = ClosedLoop.for_scenario(paper_design, sc)
    r = loop.run(sc, backend="vm")
    assert not r.diverged
    m, x = r.measurement, r.x[:-1, :12]
    N = m.shape[0]
    P, V, TH, OM = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
    assert np.ptp(x[:, P], axis=0).min() > 1e-3  # the position moves: the shift is visible
    assert np.array_equal(m[k:, P], x[: N - k, P])
    assert np.array_equal(m[:k, P], np.tile(x[0, P], (k, 1)))
    assert not np.array_equal(m[k:, P], x[k:, P])
    held = (np.arange(N) // 4) * 4
    assert np.array_equal(m[:, TH], x[held, TH])
    assert np.array_equal(m[:, V], x[:, V] + np.array(bias))
    assert np.array_equal(m[:, OM], x[:, OM])


# ============================================================================ computation delay
def _oracle_steps(loop: ClosedLoop, r, applied: np.ndarray, samples) -> float:
    """Largest relative error of x[k + 1] against the numpy plant (Eqs. 1-11, 37, 38) integrated
    by numpy RK4 from x[k] with ``applied[k]`` and the result's wind, over ``samples``."""
    heli = NumpyHelicopter.from_airframe(loop.airframe, flapping=loop.flapping)
    worst = 0.0
    for k in samples:
        xk = r.x[k, : loop.nx]
        f = lambda x, u=applied[k], w=r.wind[k]: heli.rhs_eq37(x, u, w)  # noqa: E731
        xn = rk4(f, xk, loop.plant_step, loop.substeps)
        worst = max(worst, float(np.max(np.abs(xn - r.x[k + 1, : loop.nx]) / (1.0 + np.abs(xn)))))
    return worst


def test_computation_delay_applies_the_command_of_the_sample_before(paper_design):
    """Source: independent numpy implementation (tests/reference/numpy_helicopter.py: plant of
    Eqs. 1-11 with Eq. 37 and flapping 38, integrated by its own RK4). With
    computation_delay = 1 the plant over sample k receives u[k - 1] (u[-1] = hover trim), so
    x[k + 1] = RK4(x[k], u[k - 1]); for the ideal loop (delay 0) x[k + 1] = RK4(x[k], u[k]).

    Ideal-actuator airframe (Table 1), paper Delta and wind, a moving reference; samples 0-20
    and 300-320. Measured: 1.3e-17 relative (delayed) and 4.0e-17 (ideal); tolerance 1e-12.
    The delayed run against its own commands u[k] (the wrong hypothesis) is off by 1.1e-3.

    Planted (copy): the delayed loop applying the fresh command (``command = u`` in
    ``ClosedLoop._build_step``): 1.1e-3 relative, fails.
    """
    trim = np.asarray(FeedbackLinearization(HeliModel(paper_design.airframe, flapping=True)).hover_trim().commands,
                      dtype=float)
    samples = [*range(0, 21), *range(300, 321)]
    sc = Scenario(duration=0.4, reference=MOVE, seed=3, sensors=SensorModel(computation_delay=1))
    loop = ClosedLoop.for_scenario(paper_design, sc)
    r = loop.run(sc, backend="vm")
    assert not r.diverged
    applied = np.vstack([trim, r.u[:-1]])
    assert _oracle_steps(loop, r, applied, samples) < 1e-12
    assert _oracle_steps(loop, r, r.u, samples[1:]) > 1e-9

    sc0 = Scenario(duration=0.4, reference=MOVE, seed=3)
    loop0 = ClosedLoop.for_scenario(paper_design, sc0)
    r0 = loop0.run(sc0, backend="vm")
    assert _oracle_steps(loop0, r0, r0.u, samples) < 1e-12
    # one sample later: the delayed run's first command is the trim, then it lags
    assert not np.array_equal(r.x[2], r0.x[2])


# ============================================================================ reproducibility
REALISTIC = dict(
    position=SensorChannel(sigma=0.02, latency=2, every=5),
    velocity=SensorChannel(sigma=0.05, bias=0.01),
    attitude=SensorChannel(sigma=0.002, latency=1),
    body_rates=SensorChannel(sigma=0.01),
    computation_delay=1,
)


def test_realistic_loop_is_reproducible_across_runs_and_backends(servo_design, tmp_path):
    """Source: the issue's requirement (same seeds, same result; bit-identical).

    Servo airframe, noise on every group, latency, hold, bias, computation delay, paper wind;
    1 s. Two compiled runs: bit-identical x, u, measurement and metrics
    (``compute_metrics``). Compiled vs the python loop over the same step Function:
    measured bit-identical (max |difference| 0.0), asserted so. Another sensors seed moves
    the measurement and the trajectory.

    Planted (copy): the noise drawn from an unseeded generator (``default_rng()`` in
    ``SensorModel.noise``): the two compiled runs' x differ, fails.
    """
    sc = Scenario(duration=1.0, seed=2, sensors=SensorModel(**REALISTIC, seed=3))
    loop = ClosedLoop.for_scenario(servo_design, sc)
    a = loop.run(sc, backend="compiled", cache_dir=tmp_path)
    b = loop.run(sc, backend="compiled", cache_dir=tmp_path)
    p = loop.run(sc, backend="python")
    assert not a.diverged
    for other in (b, p):
        for name in ("x", "u", "measurement", "controller_state"):
            assert np.array_equal(getattr(a, name), getattr(other, name)), name
    ma, mb = compute_metrics(a), compute_metrics(b)
    assert repr(ma) == repr(mb)
    assert ma == mb

    sc2 = Scenario(duration=1.0, seed=2, sensors=SensorModel(**REALISTIC, seed=4))
    c = ClosedLoop.for_scenario(servo_design, sc2).run(sc2, backend="python")
    assert not np.array_equal(a.measurement, c.measurement)
    assert not np.array_equal(a.x, c.x)
    assert compute_metrics(c) != ma


# ============================================================================ ideal loop unchanged
def test_ideal_loop_is_the_paper_loop(paper_design):
    """Source: the issue's requirement (the ideal loop unchanged) and the independent numpy
    plant: with SensorModel() and an airframe without actuators the step Function is the
    six-output one ``(x[14], ctrl_state, ref[18], wind[2]) -> (x_next, ctrl_state_next, u_c,
    aux, status, health)`` (no ``meas`` output, no servo or memory states), the result has no
    measurement, and x[k + 1] = RK4(x[k], u[k]) of the numpy plant to 1e-12 (measured 7.3e-17)
    over 1 s of the paper's scenario.

    Planted (copy): an ideal-sensor loop given the 26-entry exo input of the time (``n_exo`` without the
    ``is_ideal`` test): the loop no longer builds (RuntimeError in lumped_disturbance), fails.
    """
    sc = Scenario(duration=1.0, seed=7)
    loop = ClosedLoop.for_scenario(paper_design, sc)
    assert loop.ideal and loop.layout.n_total == loop.nx == 14
    f = loop.step
    assert f.n_in() == 4 and f.n_out() == 6
    assert [f.name_in(i) for i in range(4)] == ["x", "ctrl_state", "ref", "wind"]
    assert [f.name_out(i) for i in range(6)] == ["x_next", "ctrl_state_next", "u_c", "aux", "status", "health"]
    assert f.size1_in(0) == 14 and f.size1_in(3) == 2
    r = loop.run(sc, backend="vm")
    assert r.measurement is None and r.x.shape[1] == 14
    assert _oracle_steps(loop, r, r.u, range(0, 1000, 37)) < 1e-12
