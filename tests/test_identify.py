"""`workbench identify`: the estimator recovers airframes, its intervals mean what they say, its warnings name the input.

Sources: noise-free data of an exact model have the truth as their optimum (the output-error
cost is zero there and positive elsewhere for identifiable parameters), so an estimator that
converges recovers it to the precision of the solver; for white Gaussian measurement noise
the Cramér-Rao bound is the asymptotic covariance of the maximum-likelihood (output-error)
estimate, so its 95 % intervals cover the truth in about 95 % of independent experiments and
the normalised errors z = (estimate - truth) / standard error are about standard normal
(E|z| = sqrt(2 / pi) = 0.798); Eq. (10) depends on the mass only through T_m / m, so the
motion carries no information on it; an input held at zero carries none on its column of B.
"""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import ConfigError
from workbench.identification.log import FlightLog
from workbench.identification.parameters import parameter_scales, resolve_free
from workbench.identification.run import IdentificationSettings, airframe_with, identify
from workbench.identification.simulate import simulated_log
from workbench.identification.validation import variance_accounted_for
from workbench.model.airframe import load_airframe
from workbench.model.helicopter import airframe_parameters

PAPER = "models/jiang2019.yaml"
COUPLED = "tests/data/coupled.yaml"
DT = 1e-3
#: Sensor noise of the tests, per output: 2 cm, 2 cm/s, 0.1 deg, 0.3 deg/s (a small helicopter's GNSS-INS).
SIGMA = np.array([0.02] * 3 + [0.02] * 3 + [0.002] * 3 + [0.005] * 3)


def doublets(duration: float, amplitude: float = 1.0, inputs=(0, 1, 2, 3)) -> tuple[np.ndarray, np.ndarray]:
    """3-2-1-1 doublets on each input in turn (widths 3T, 2T, T, T; T = 0.15 s collective,
    0.1 s cyclics and pedal), one second apart, repeated every 4 s."""
    n = int(round(duration / DT))
    t = np.arange(n) * DT
    u = np.zeros((n, 4))
    base = {0: (0.1, 0.15, 0.03), 1: (1.1, 0.1, 0.012), 2: (2.1, 0.1, 0.006), 3: (3.0, 0.1, 0.03)}
    for start in np.arange(0.0, duration, 4.0):
        for i in inputs:
            t0, T, a = base[i]
            t0 += start
            for width, sign in ((3, 1), (2, -1), (1, 1), (1, -1)):
                m = (t >= t0) & (t < t0 + width * T)
                u[m, i] += sign * a * amplitude
                t0 += width * T
    return t, u


def wrong_airframe(airframe, factor=1.2, seed=None):
    """``airframe`` with every default free parameter scaled by ``factor`` (or by 1 + 0.2 N(0,1))."""
    p = airframe_parameters(airframe)
    rng = None if seed is None else np.random.default_rng(seed)
    for f in resolve_free():
        p[f.index] *= factor if rng is None else 1.0 + 0.2 * rng.standard_normal()
    return airframe_with(airframe, p, suffix="")


def relative_errors(result, truth: np.ndarray) -> np.ndarray:
    """|estimate - truth| / |truth|, or / the parameter's scale where the truth is zero."""
    scale = parameter_scales(result.free, truth)
    true = np.array([truth[f.index] for f in result.free])
    ref = np.where(true != 0, np.abs(true), scale)
    return np.abs(result.estimate - true) / ref


@pytest.mark.parametrize("path", [PAPER, COUPLED])
def test_noise_free_logs_give_the_airframe_back(path):
    """Noise-free data, two airframes (the coupled one has J_xz != 0 and full A, B), the 24
    default parameters from a file 20 % off: every one recovered to 1e-6 relative."""
    af = load_airframe(path)
    t, u = doublets(4.0)
    log = simulated_log(af, t, u)
    res = identify([log], wrong_airframe(af), IdentificationSettings(validation=0.2, window=0.8))
    err = relative_errors(res, airframe_parameters(af))
    assert err.max() < 1e-6, dict(zip([f.key for f in res.free], err))
    # the predicted validation part is the measured one (no noise, exact model)
    assert res.validation.vaf.min() > 99.99
    assert res.airframe.name.endswith("_identified")


def test_equation_error_starts_near_the_truth():
    """Noise-free data: the equation-error estimates of the diagonal rotor terms, tau_f and
    Z_col are within 10 % (their bias is that of the Savitzky-Golay derivative alone;
    measured 5 % on the weak yaw damping A[2][2], under 2 % on the others)."""
    af = load_airframe(PAPER)
    t, u = doublets(4.0)
    res = identify([simulated_log(af, t, u)], wrong_airframe(af), IdentificationSettings(validation=0.0))
    truth = airframe_parameters(af)
    for i, f in enumerate(res.free):
        if f.name in ("A[0][0]", "A[1][1]", "A[2][2]", "B[0][2]", "B[1][1]", "B[2][3]", "tau_f", "Z_col"):
            assert res.equation_error[i] == pytest.approx(truth[f.index], rel=0.1), f.key
    assert res.validation is None


#: A small free set for the fast coverage test (the slow one frees all 24).
SMALL_FREE = ("thrust", "flapping.tau_f", "rotor.omega_coefficient[0][0]", "rotor.omega_coefficient[1][1]",
              "rotor.omega_coefficient[2][2]", "rotor.control_matrix[0][2]", "rotor.control_matrix[1][1]",
              "rotor.control_matrix[2][3]")


def _normalised_errors(free, duration, seeds, amplitude):
    af = load_airframe(PAPER)
    truth = airframe_parameters(af)
    t, u = doublets(duration, amplitude)
    z = []
    for seed in seeds:
        log = simulated_log(af, t, u, sigma=SIGMA, seed=seed)
        res = identify([log], wrong_airframe(af, seed=1000 + seed),
                       IdentificationSettings(free=free, validation=0.0))
        true = np.array([truth[f.index] for f in res.free])
        z.append((res.estimate - true) / res.uncertainty.standard_error)
    return np.array(z)


def _check_coverage(z):
    inside = np.abs(z) < 1.959964
    coverage = inside.mean()
    # 95 % expected; the bounds are the 0.1 % and 99.9 % points of a binomial of this size,
    # widened for the correlation of the parameters of one experiment
    n = z.size
    half = 3.3 * np.sqrt(0.95 * 0.05 / n) * 1.5
    assert 0.95 - half <= coverage <= min(1.0, 0.95 + half), coverage
    # intervals twice too wide would still cover; E|z| would then be 0.4, not 0.8
    assert 0.62 <= np.abs(z).mean() <= 1.0, np.abs(z).mean()


def test_intervals_cover_the_truth_at_their_level():
    """20 seeds of sensor noise, 8 parameters: the 95 % intervals cover the truth in 95 %
    of the cases (bounds in `_check_coverage`), and E|z| is that of a standard normal."""
    _check_coverage(_normalised_errors(SMALL_FREE, 4.0, range(20), amplitude=3.0))


@pytest.mark.slow
def test_intervals_cover_the_truth_for_the_default_parameters():
    """24 seeds, the 24 default parameters, 8 s logs: coverage about 95 % and E|z| about 0.8."""
    _check_coverage(_normalised_errors(None, 8.0, range(24), amplitude=3.0))


def test_mass_is_reported_not_identifiable():
    """Eq. (10) depends on m only through T_m / m = g - Z_w w - Z_col col: freeing the mass
    gives no information on it, an infinite interval and a warning that says why."""
    af = load_airframe(PAPER)
    t, u = doublets(3.0)
    res = identify([simulated_log(af, t, u, sigma=SIGMA, seed=3)], af,
                   IdentificationSettings(free=("mass", "thrust.Z_col", "thrust.Z_w"), validation=0.0))
    i = [f.key for f in res.free].index("mass")
    assert not np.isfinite(res.uncertainty.standard_error[i])
    assert not res.uncertainty.determined[i]
    (line,) = [w for w in res.warnings if w.startswith("mass ")]
    assert "no information" in line and "T_m / m" in line
    j = [f.key for f in res.free].index("thrust.Z_col")
    assert np.isfinite(res.uncertainty.standard_error[j]) and res.uncertainty.determined[j]


def test_an_input_never_moved_is_named_in_the_warnings():
    """The pedal held at zero: the pedal column of B (B[i][3]) is not determined, and the
    warning says to excite ped; the parameters of the moved inputs are determined."""
    af = load_airframe(PAPER)
    t, u = doublets(4.0, amplitude=3.0, inputs=(0, 1, 2))
    res = identify([simulated_log(af, t, u, sigma=SIGMA, seed=4)], af,
                   IdentificationSettings(free=("rotor.control_matrix",), validation=0.0))
    keys = [f.key for f in res.free]
    for i in range(3):
        k = keys.index(f"rotor.control_matrix[{i}][3]")
        assert not res.uncertainty.determined[k]
        (line,) = [w for w in res.warnings if w.startswith(f"rotor.control_matrix[{i}][3] ")]
        assert "Excite it with ped" in line
    for name in ("rotor.control_matrix[0][2]", "rotor.control_matrix[1][1]"):
        assert res.uncertainty.determined[keys.index(name)]


def test_variance_accounted_for_is_its_definition():
    """VAF = max(0, 1 - var(e) / var(y)) x 100, worked by hand."""
    y = np.array([[0.0, 1.0], [2.0, 1.0], [4.0, 1.0]])
    yhat = np.array([[0.0, 1.0], [2.0, 1.0], [3.0, 1.0]])
    # column 0: e = [0, 0, 1], var(e) = 2/9, var(y) = 8/3 -> 1 - 1/12; column 1 constant, exact
    assert variance_accounted_for(y, yhat) == pytest.approx([100 * (1 - 1 / 12), 100.0])
    assert variance_accounted_for(y, y[::-1] * 10)[0] == 0.0


def test_bad_settings_and_logs_are_one_line_errors():
    """A free key the model does not have, a fraction out of range, logs at two sample times."""
    with pytest.raises(ConfigError, match="--free: 'rotor.damping' is not an identifiable parameter"):
        resolve_free(["rotor.damping"])
    with pytest.raises(ConfigError, match=r"validation: expected a number in \[0, 0.9\]"):
        IdentificationSettings(validation=0.95)
    af = load_airframe(PAPER)
    t, u = doublets(2.5)
    a = simulated_log(af, t, u)
    b = FlightLog("b", t[::2] * 1.0, u[::2], a.y[::2])
    with pytest.raises(ConfigError, match="different sample times"):
        identify([a, b], af)


def test_several_logs_each_with_its_own_initial_state():
    """Two logs of the paper's airframe, one from hover and one from a different state
    (2 m/s north, 5 deg of roll, yawed): each gets its own free initial state, the
    parameters are shared, noise-free -> recovered to 1e-6; with the second log started at
    hover in the estimator's place it would not fit (its first node is not the hover)."""
    af = load_airframe(PAPER)
    t, u = doublets(4.0)
    x0 = np.zeros(14)
    x0[3], x0[6], x0[8] = 2.0, 0.087, 0.5
    logs = [simulated_log(af, t, u, name="a"), simulated_log(af, t, -u, x0=x0, name="b")]
    res = identify(logs, wrong_airframe(af), IdentificationSettings(validation=0.0))
    assert relative_errors(res, airframe_parameters(af)).max() < 1e-6
    assert [lg.source for lg in res.fit_logs] == ["a", "b"]


def test_identify_reads_a_px4_ulog(tmp_path):
    """A ULog written with the format's own messages (tests/ulog_files.py) from a noise-free
    flight: the topics at the log's 1 kHz, float32 fields, the default input scale; identify
    reads it through read_log and recovers the airframe to the precision float32 storage
    leaves (a float32 quaternion is good to 6e-8 rad, a rate to 1e-7 relative): the non-zero
    parameters to 1e-4 relative, the zero couplings to 5e-3 of their scale (5e-5 of their
    row's largest entry; measured 1.7e-3)."""
    from scipy.spatial.transform import Rotation

    from ulog_files import write_ulog
    from workbench.identification.readers import DEFAULT_ULOG_MAPPING, read_log

    af = load_airframe(PAPER)
    t, u = doublets(4.0)
    log = simulated_log(af, t, u)
    ts = np.round(t * 1e6).astype(np.uint64) + np.uint64(1_000_000)
    xyzw = Rotation.from_euler("ZYX", log.y[:, [8, 7, 6]]).as_quat()
    scale, offset = (np.asarray(DEFAULT_ULOG_MAPPING["inputs"][k]) for k in ("scale", "offset"))
    control = np.zeros((t.size, 8))
    control[:, :4] = (u - offset) / scale
    write_ulog(tmp_path / "flight.ulg", {
        "vehicle_local_position": {"timestamp": ts, "x": log.y[:, 0], "y": log.y[:, 1], "z": log.y[:, 2],
                                   "vx": log.y[:, 3], "vy": log.y[:, 4], "vz": log.y[:, 5]},
        "vehicle_attitude": {"timestamp": ts, "q[4]": xyzw[:, [3, 0, 1, 2]]},
        "vehicle_angular_velocity": {"timestamp": ts, "xyz[3]": log.y[:, 9:12]},
        "actuator_servos": {"timestamp": ts, "control[8]": control},
    })
    read = read_log(tmp_path / "flight.ulg")
    assert read.format == "ulog" and read.sample_time == pytest.approx(1e-3)
    res = identify([read], wrong_airframe(af), IdentificationSettings(validation=0.0))
    truth = airframe_parameters(af)
    err = relative_errors(res, truth)
    nonzero = np.array([truth[f.index] != 0 for f in res.free])
    assert err[nonzero].max() < 1e-4 and err.max() < 5e-3, dict(zip([f.key for f in res.free], err))
