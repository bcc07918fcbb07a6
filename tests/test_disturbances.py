"""Tests of workbench.disturbances: Eq. (37) and the wind of Sec. 4.

Sources: Jiang, Lin & Song (2019), Sec. 4: Eq. (37), the matrices Delta and B_wind printed
after it, and the Gauss-Markov wind (tau_c = 3.2 s, rho = 1/2, sigma_q = 20 ft/s, d_c =
[5, 5]); docs/paper-notes.md#item-6 ("0165" is 0.165), #open-disturbance-frames and
#open-wind (Delta_F = R F_Delta / m, Delta_M = J^-1 M_Delta; the discretisation of q is a
setting, exact continuous white noise by default; a constant-wind setting).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.simulation.disturbances import B_WIND_UNIT, FEET, PAPER_DELTA, random_delta
from workbench.simulation import LumpedDisturbance, WindModel
from tests.conftest import ROOT
from workbench.model import load_airframe
from workbench.errors import ConfigError

# --------------------------------------------------------------------------- matrices


def test_paper_delta_as_printed():
    """The 6x9 Delta printed after Eq. (37), with "0165" read as 0.165 (docs/paper-notes.md#item-6)."""
    assert PAPER_DELTA.shape == (6, 9)
    assert PAPER_DELTA[2, 1] == 0.165
    assert PAPER_DELTA[0, 0] == -0.239 and PAPER_DELTA[5, 8] == 0.343
    assert PAPER_DELTA[4, 1] == -0.465 and PAPER_DELTA[3, 5] == -0.368
    # "All elements of Delta are pseudorandom values within the open interval (-0.5, 0.5)"
    assert np.all(np.abs(PAPER_DELTA) < 0.5)
    assert not PAPER_DELTA.flags.writeable


def test_b_wind_as_printed():
    """B_wind = m x [...] after Eq. (37); "-0. 151" is -0.151."""
    assert B_WIND_UNIT.shape == (6, 2)
    np.testing.assert_array_equal(
        B_WIND_UNIT,
        [[-0.0505, 0], [0, -0.151], [0, 0], [-0.144, 0.143], [-0.0561, -0.0585], [0, 0.0301]],
    )


def test_random_delta():
    d = random_delta(np.random.default_rng(3))
    assert d.shape == (6, 9)
    assert np.all(d > -0.5) and np.all(d < 0.5)
    np.testing.assert_array_equal(random_delta(7), random_delta(7))
    assert not np.array_equal(random_delta(7), random_delta(8))


# --------------------------------------------------------------------------- Eq. (37)


def rotation_numpy(phi: float, theta: float, psi: float) -> np.ndarray:
    """R(Theta) of Eq. (6) as Rz(psi) Ry(theta) Rx(phi) (body to earth), independently."""
    cx, sx = math.cos(phi), math.sin(phi)
    cy, sy = math.cos(theta), math.sin(theta)
    cz, sz = math.cos(psi), math.sin(psi)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def eq37_numpy(delta, b_wind, mass, J, x, d_wind):
    """Eq. (37) in the body frame, then Delta_F = R F / m, Delta_M = J^-1 M (Eqs. 10-11)."""
    V, Theta, omega = x[3:6], x[6:9], x[9:12]
    FM = delta @ np.concatenate([V, Theta, omega]) + b_wind @ d_wind
    R = rotation_numpy(*Theta)
    return R @ FM[:3] / mass, np.linalg.solve(J, FM[3:])


@pytest.mark.parametrize("nx", [12, 14])
@pytest.mark.parametrize("which", ["paper", "random"])
def test_eq37_function_against_numpy(any_airframe, nx, which):
    """Both airframes (tests/data/coupled.yaml has J_xz != 0), both state lengths."""
    af = any_airframe
    rng = np.random.default_rng(37)
    dist = (LumpedDisturbance.paper(af) if which == "paper"
            else LumpedDisturbance.random(af, rng))
    np.testing.assert_array_equal(dist.b_wind, af.mass * B_WIND_UNIT)
    f = dist.function(nx)
    assert f is dist.function(nx)
    assert f.name() == "lumped_disturbance"
    assert f.name_in() == ["x", "d_wind"] and f.name_out() == ["Delta_F", "Delta_M"]
    J = af.inertia_matrix
    for _ in range(10):
        x = np.concatenate([
            rng.uniform(-10, 10, 3), rng.uniform(-5, 5, 3), rng.uniform(-1.2, 1.2, 2),
            rng.uniform(-np.pi, np.pi, 1), rng.uniform(-2, 2, 3), rng.uniform(-0.2, 0.2, 2),
        ])[:nx]
        dw = rng.uniform(-10, 10, 2)
        dF, dM = f(x, dw)
        eF, eM = eq37_numpy(dist.delta, dist.b_wind, af.mass, J, x, dw)
        np.testing.assert_allclose(np.asarray(dF).ravel(), eF, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.asarray(dM).ravel(), eM, rtol=1e-12, atol=1e-12)
        gF, gM = dist.evaluate(x, dw)
        np.testing.assert_allclose(gF, eF, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(gM, eM, rtol=1e-12, atol=1e-12)


def test_coupled_inertia_is_really_coupled(coupled_airframe):
    """With J_xz != 0, a pure roll moment gives a yaw acceleration (J^-1 is not diagonal)."""
    assert coupled_airframe.inertia.Jxz != 0
    delta = np.zeros((6, 9))
    b = np.zeros((6, 2))
    b[3, 0] = 1.0  # M_Delta = [d_wind_x, 0, 0]
    dist = LumpedDisturbance(delta, b, coupled_airframe)
    _, dM = dist.evaluate(np.zeros(14), [1.0, 0.0])
    assert dM[2] != 0.0
    np.testing.assert_allclose(dM, np.linalg.inv(coupled_airframe.inertia_matrix)[:, 0])


def test_no_disturbance_and_validation(jiang_airframe):
    none = LumpedDisturbance.none(jiang_airframe)
    dF, dM = none.evaluate(np.ones(14), [5.0, 5.0])
    assert np.all(dF == 0.0) and np.all(dM == 0.0)
    with pytest.raises(ConfigError):
        LumpedDisturbance(np.zeros((6, 8)), np.zeros((6, 2)), jiang_airframe)
    with pytest.raises(ConfigError):
        LumpedDisturbance(np.zeros((6, 9)), np.full((6, 2), np.nan), jiang_airframe)
    with pytest.raises(ConfigError):
        LumpedDisturbance(np.zeros((6, 9)), np.zeros((6, 2)), "jiang2019")
    with pytest.raises(ConfigError):
        none.function(11)


# --------------------------------------------------------------------------- wind


def test_wind_defaults_are_the_papers():
    w = WindModel()
    assert w.mean == (5.0, 5.0) and w.tau_c == 3.2 and w.rho == 0.5
    assert w.sigma == pytest.approx(20 * FEET) and w.sigma == pytest.approx(6.096)
    assert w.discretisation == "exact"
    assert w.stationary_variance() == pytest.approx(0.25 * 6.096**2 * 3.2 / 2)


@pytest.mark.parametrize("disc", ["exact", "euler"])
def test_wind_seed_reproducibility(disc):
    w = WindModel(discretisation=disc)
    a = w.samples(5000, 0.01, seed=11)
    b = w.samples(5000, 0.01, seed=11)
    c = w.samples(5000, 0.01, seed=12)
    assert a.shape == (5000, 2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(a[0], [5.0, 5.0])  # d_r[0] = 0
    # a shorter run is a prefix of a longer one
    np.testing.assert_array_equal(w.samples(100, 0.01, seed=11), a[:100])


def lag1(x: np.ndarray) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-1], x[1:]) / np.dot(x, x))


def test_exact_wind_statistics():
    """Mean, variance and lag-1 autocorrelation of a long "exact" sequence.

    Tolerance: 5 standard errors of each estimator for an AR(1) with coefficient a
    (Gaussian; N samples, stationary variance s2):
      SE(mean)  = sqrt(s2 / N * (1 + a) / (1 - a)),
      SE(var)   = sqrt(2 s2^2 / N * (1 + a^2) / (1 - a^2)),
      SE(lag-1) = sqrt((1 - a^2) / N)      (Bartlett).
    With h = 0.1 s and N = 10^6 (31 250 correlation times) these are 0.03 m/s, 0.8 % and
    2.5e-4. The start d_r[0] = 0 biases the variance by about -s2 / ((1 - a^2) N) ~ 2e-5
    relative, negligible. The exact discretisation is exact at any h, so h = 0.1 tests the
    same statistics a 1 ms run has.
    """
    w = WindModel()
    h, n = 0.1, 1_000_000
    d = w.samples(n, h, seed=2019)
    s2 = w.rho**2 * w.sigma**2 * w.tau_c / 2  # stationary variance, documented
    assert w.stationary_variance() == pytest.approx(s2)
    a = math.exp(-h / w.tau_c)
    assert w.lag1_autocorrelation(h) == pytest.approx(a)
    se_mean = math.sqrt(s2 / n * (1 + a) / (1 - a))
    se_var = math.sqrt(2 * s2**2 / n * (1 + a**2) / (1 - a**2))
    se_r1 = math.sqrt((1 - a**2) / n)
    for k in range(2):
        col = d[:, k]
        assert abs(col.mean() - w.mean[k]) < 5 * se_mean
        assert abs(col.var() - s2) < 5 * se_var
        assert abs(lag1(col) - a) < 5 * se_r1
    # the two components are independent
    assert abs(np.corrcoef(d[:, 0], d[:, 1])[0, 1]) < 5 * math.sqrt((1 + a**2) / (1 - a**2) / n)


@pytest.mark.parametrize("disc", ["exact", "euler"])
def test_wind_samples_follow_the_documented_recursion(disc):
    """Sample by sample, against a plain Python loop written from the documented contract
    (WindModel docstrings; the paper's Sec. 4 wind, tau_c = 3.2 s, rho = 1/2, sigma_q = 20
    ft/s): z = default_rng(seed).standard_normal((n - 1, 2)), column 0 the x_b wind, column
    1 the y_b wind; d_r[0] = 0, d_r[k] = a d_r[k-1] + s z[k-1] with a = exp(-h/tau_c),
    s^2 = rho^2 sigma^2 tau_c / 2 (1 - a^2) ("exact"), or a = 1 - h/tau_c, s = h rho sigma
    ("euler"); d_wind = mean + d_r. The means differ per axis and the seeds' draws per
    column, so swapped components (x_b / y_b) fail. Tolerance 1e-12 m/s (room for
    lfilter's rounding): measured 0 (bit-identical)."""
    w = WindModel(mean=(1.5, -4.0), discretisation=disc)
    h, n, seed = 0.02, 400, 31
    tau, rho, sigma = 3.2, 0.5, 20 * 0.3048
    z = np.random.default_rng(seed).standard_normal((n - 1, 2))
    if disc == "exact":
        a = math.exp(-h / tau)
        s = math.sqrt(rho**2 * sigma**2 * tau / 2 * (1 - a * a))
    else:
        a, s = 1 - h / tau, h * rho * sigma
    want = np.zeros((n, 2))
    for k in range(1, n):
        for c in range(2):
            want[k, c] = a * want[k - 1, c] + s * z[k - 1, c]
    want += [1.5, -4.0]
    got = w.samples(n, h, seed)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.max(np.abs(got[:, 0] - got[:, 1] - 5.5)) > 0.1  # the two axes differ by more than the mean


def test_exact_wind_variance_at_the_campaign_step():
    """At Ts = 1 ms (the paper's step) the exact discretisation keeps the continuous
    process's variance: stationary rho^2 sigma^2 tau_c / 2 = 0.25 x 6.096^2 x 3.2 / 2 =
    14.86 (m/s)^2 (the paper's Sec. 4 numbers), and started at d_r = 0 the variance at t
    is s2 (1 - exp(-2 t / tau_c)). 2000 independent runs of 0.32 s (0.1 tau_c): 4000
    Gaussian values of known mean 0 and variance 2.694, within 5 standard errors (s2_t
    sqrt(2/4000): 5 SE = 11 %); a wrong noise variance (1 - a instead of 1 - a^2: a half)
    or forward-Euler noise (variance ~ h: 0.003) fails. Measured: 2.59 (-3.8 %)."""
    w = WindModel()
    s2 = 0.25 * 6.096**2 * 3.2 / 2
    assert s2 == pytest.approx(14.8645, abs=1e-4)
    end = np.array([w.samples(321, 0.001, seed)[-1] for seed in range(2000)]) - 5.0
    var = float(np.mean(end**2))  # mean known (0)
    want = s2 * (1 - math.exp(-2 * 0.32 / 3.2))
    assert abs(var - want) < 5 * want * math.sqrt(2 / end.size)


def test_exact_wind_autocorrelation_at_small_step():
    """At h = 0.01 s (200k steps) the lag-1 autocorrelation is exp(-h / tau_c) = 0.99688."""
    w = WindModel()
    h, n = 0.01, 200_000
    d = w.samples(n, h, seed=5)
    a = math.exp(-h / w.tau_c)
    se_r1 = math.sqrt((1 - a**2) / n)
    for k in range(2):
        assert abs(lag1(d[:, k]) - a) < 5 * se_r1 + 1e-4  # + O(1/N_eff) small-sample bias


def test_euler_wind_statistics():
    """"euler": q_k ~ N(0, sigma^2) held over a step, forward Euler (documented).

    Stationary variance h rho^2 sigma^2 tau_c / (2 - h / tau_c), lag-1 correlation
    1 - h / tau_c; same 5-standard-error tolerances as for "exact".
    """
    w = WindModel(discretisation="euler")
    h, n = 0.1, 1_000_000
    d = w.samples(n, h, seed=7)
    s2 = h * w.rho**2 * w.sigma**2 * w.tau_c / (2 - h / w.tau_c)
    assert w.stationary_variance(h) == pytest.approx(s2)
    a = 1 - h / w.tau_c
    se_var = math.sqrt(2 * s2**2 / n * (1 + a**2) / (1 - a**2))
    se_mean = math.sqrt(s2 / n * (1 + a) / (1 - a))
    for k in range(2):
        assert abs(d[:, k].mean() - 5.0) < 5 * se_mean
        assert abs(d[:, k].var() - s2) < 5 * se_var
        assert abs(lag1(d[:, k]) - a) < 5 * math.sqrt((1 - a**2) / n)
    # it is a much weaker gust than "exact" at a small step (variance ~ h)
    assert w.stationary_variance(0.001) < 0.002 * WindModel().stationary_variance()


def test_constant_wind_is_exactly_the_mean():
    w = WindModel.constant((5.0, 5.0))
    a = w.samples(1000, 0.001, seed=1)
    np.testing.assert_array_equal(a, np.tile([5.0, 5.0], (1000, 1)))
    np.testing.assert_array_equal(a, w.samples(1000, 0.001, seed=2))
    assert w.stationary_variance() == 0.0
    np.testing.assert_array_equal(WindModel(mean=(1, -2)).samples(1, 0.1, 0), [[1.0, -2.0]])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"tau_c": 0.0}, "tau_c"),
        ({"tau_c": -3.2}, "tau_c"),
        ({"tau_c": float("nan")}, "tau_c"),
        ({"sigma": -1.0}, "sigma"),
        ({"rho": -0.5}, "rho"),
        ({"rho": "0.5"}, "rho"),
        ({"mean": (5.0, 5.0, 5.0)}, "mean"),
        ({"mean": (5.0, float("inf"))}, "mean"),
        ({"discretisation": "dryden"}, "discretisation"),
    ],
)
def test_wind_bad_settings(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        WindModel(**kwargs)


@pytest.mark.parametrize(
    "args, match",
    [
        ((0, 0.01, 1), "n_steps"),
        ((1.5, 0.01, 1), "n_steps"),
        ((True, 0.01, 1), "n_steps"),
        ((10, 0.0, 1), "h"),
        ((10, -0.01, 1), "h"),
        ((10, float("nan"), 1), "h"),
        ((10, 0.01, -1), "seed"),
        ((10, 0.01, 1.5), "seed"),
        ((10, 0.01, None), "seed"),
    ],
)
def test_wind_bad_sample_arguments(args, match):
    with pytest.raises(ConfigError, match=match):
        WindModel().samples(*args)
    with pytest.raises(ConfigError, match=match):
        WindModel.constant().samples(*args)


def test_euler_needs_small_step():
    with pytest.raises(ConfigError, match="2 tau_c"):
        WindModel(discretisation="euler").samples(10, 6.5, seed=0)


def test_parametric_lumped_disturbance_equals_fixed():
    """The campaign form of Eq. (37) (Delta, B_wind, airframe numbers as inputs) equals the
    independent numpy Eq. (37) (:func:`eq37_numpy`) and the fixed one, on both airframes.
    (Parametric vs fixed alone would be wiring only: both call the same ``_lumped``.)
    Tolerance rtol 1e-12: measured up to 1.2e-14 relative."""
    from workbench.simulation.disturbances import lumped_disturbance_parametric
    from workbench.model.helicopter import airframe_parameters

    rng = np.random.default_rng(3)
    for path in (ROOT / "models" / "jiang2019.yaml", ROOT / "tests" / "data" / "coupled.yaml"):
        af = load_airframe(path)
        lump = LumpedDisturbance.random(af, rng)
        f = lumped_disturbance_parametric(14)
        for _ in range(3):
            x, w = rng.normal(size=14), rng.normal(size=2)
            a = lump.evaluate(x, w)
            b = [np.asarray(v).ravel() for v in f(x, w, lump.parameters, airframe_parameters(af))]
            e = eq37_numpy(lump.delta, af.mass * B_WIND_UNIT, af.mass, af.inertia_matrix, x, w)
            np.testing.assert_allclose(b[0], e[0], rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(b[1], e[1], rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(b[0], a[0], rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(b[1], a[1], rtol=1e-12, atol=1e-14)


def test_random_delta_names_a_bad_seed():
    """A seed that is not an integer in [0, 2**63) is one ConfigError naming the seed
    (the argument-checking rule of docs/architecture.md), not a numpy error."""
    for bad in (-1, 2.5, "7"):
        with pytest.raises(ConfigError, match=r"^seed: expected an integer"):
            random_delta(bad)


def test_random_delta_redraws_the_closed_end_of_its_interval():
    """Sec. 4 draws Delta's entries from the open interval (-0.5, 0.5); Generator.uniform
    draws from [-0.5, 0.5), so an exact -0.5 (probability ~1e-16) is drawn again. A generator
    that returns -0.5 twice, in known places, shows the redraw: those entries, and only those,
    take the next draws, in order, and nothing stays at -0.5."""

    class Scripted(np.random.Generator):
        def __init__(self):
            super().__init__(np.random.PCG64(0))
            self.calls = []

        def uniform(self, low=0.0, high=1.0, size=None):
            self.calls.append((low, high, size))
            if len(self.calls) == 1:
                first = np.full((6, 9), 0.25)
                first[1, 2] = first[4, 7] = -0.5
                return first
            return np.array([0.1, -0.2])[: int(np.prod(size))]

    g = Scripted()
    d = random_delta(g)
    assert not np.any(d == -0.5)
    assert g.calls == [(-0.5, 0.5, (6, 9)), (-0.5, 0.5, 2)]
    expected = np.full((6, 9), 0.25)
    expected[1, 2], expected[4, 7] = 0.1, -0.2  # row-major order of the boolean mask
    np.testing.assert_array_equal(d, expected)


def test_delta_matrix_per_uncertainty_keyword():
    """delta_matrix's docstring and signature: "paper" is the printed Delta of Eq. (37) (the
    read-only PAPER_DELTA itself), "none" a 6x9 zero matrix, "random" random_delta(rng) with
    rng = 0 by default; any other keyword is one ConfigError listing the three
    (UNCERTAINTIES) and quoting what it found. (Mutation survivors of the fourth session.)"""
    from workbench.simulation.disturbances import delta_matrix

    assert delta_matrix("paper") is PAPER_DELTA
    zero = delta_matrix("none")
    assert zero.shape == (6, 9) and not zero.any()
    np.testing.assert_array_equal(delta_matrix("random"), random_delta(0))
    np.testing.assert_array_equal(delta_matrix("random", 5), random_delta(5))
    with pytest.raises(ConfigError, match=r"^uncertainty: expected one of paper, random, none, found 'Paper'$"):
        delta_matrix("Paper")


def test_lumped_disturbance_stores_checked_matrices_and_names_a_bad_argument(jiang_airframe):
    """LumpedDisturbance keeps read-only float copies of Delta and B_wind (config.check_matrix:
    a nested list of integers is stored as the 6x9 float array, and changing the caller's
    array afterwards changes nothing), and each bad argument is one ConfigError naming it
    (delta, b_wind, airframe; the argument-checking rule of docs/architecture.md)."""
    delta = np.zeros((6, 9), dtype=int)
    delta[0, 0] = 1
    b = [[0, 0]] * 5 + [[2, 3]]
    d = LumpedDisturbance(delta, b, jiang_airframe)
    delta[0, 0] = 7
    for stored, shape in ((d.delta, (6, 9)), (d.b_wind, (6, 2))):
        assert isinstance(stored, np.ndarray) and stored.dtype == float and stored.shape == shape
        assert not stored.flags.writeable
    assert d.delta[0, 0] == 1.0 and d.b_wind[5].tolist() == [2.0, 3.0]
    with pytest.raises(ConfigError, match=r"^delta: expected shape \(6, 9\), found \(6, 8\)$"):
        LumpedDisturbance(np.zeros((6, 8)), np.zeros((6, 2)), jiang_airframe)
    with pytest.raises(ConfigError, match=r"^b_wind: every entry must be finite$"):
        LumpedDisturbance(np.zeros((6, 9)), np.full((6, 2), np.nan), jiang_airframe)
    with pytest.raises(ConfigError, match=r"^airframe: expected an Airframe, found str$"):
        LumpedDisturbance(np.zeros((6, 9)), np.zeros((6, 2)), "jiang2019")


def test_lumped_disturbance_function_takes_an_integer_state_length(jiang_airframe):
    """LumpedDisturbance.function's nx is an integer >= 12 (its docstring): a float 14.0, a
    bool and 11 are each one ConfigError naming nx, with the whole message; a numpy integer
    is an integer (the same cached Function as 14)."""
    lump = LumpedDisturbance.paper(jiang_airframe)
    for bad in (14.0, True, 11):
        with pytest.raises(ConfigError, match=rf"^nx: expected an integer >= 12 \(12 or 14 plant states\), "
                                              rf"found {bad!r}$"):
            lump.function(bad)
    assert lump.function(np.int64(14)) is lump.function(14)
