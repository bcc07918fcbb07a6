"""The closed-form statistics of WindModel (workbench.simulation.disturbances), per
discretisation.

Source: Sec. 4 of Jiang, Lin & Song (2019) (d_r' = -d_r / tau_c + rho q, tau_c = 3.2 s,
rho = 1/2, sigma_q = 20 ft/s; docs/paper-notes.md#model, "Wind") and the three
discretisations the WindModel docstring defines (the paper is silent on them): "exact"
(AR(1) with a = exp(-h/tau_c), stationary variance rho^2 sigma^2 tau_c / 2), "euler"
(a = 1 - h/tau_c, stationary variance h rho^2 sigma^2 tau_c / (2 - h/tau_c), from
Var = a^2 Var + (h rho sigma)^2), "constant" (d_r = 0: variance 0, correlation 1). The
expected values are those formulas evaluated here with non-default tau_c, rho and sigma
(so that a swapped parameter shows); rel=1e-12 is a few ulps of them.
"""

from __future__ import annotations

import math

import numpy as np

import pytest

from workbench.errors import ConfigError
from workbench.simulation.disturbances import WindModel

TAU, RHO, SIGMA = 2.5, 0.7, 3.0


def model(disc):
    return WindModel(mean=(1.0, -2.0), tau_c=TAU, sigma=SIGMA, rho=RHO, discretisation=disc)


@pytest.mark.parametrize("h", [1e-3, 0.1, 4.0])
def test_lag1_autocorrelation_per_discretisation(h):
    assert model("exact").lag1_autocorrelation(h) == pytest.approx(math.exp(-h / TAU), rel=1e-12)
    assert model("euler").lag1_autocorrelation(h) == pytest.approx(1.0 - h / TAU, rel=1e-12)
    assert model("constant").lag1_autocorrelation(h) == 1.0


@pytest.mark.parametrize("h", [1e-3, 0.1, 4.0])
def test_stationary_variance_per_discretisation(h):
    exact = RHO**2 * SIGMA**2 * TAU / 2.0
    assert model("exact").stationary_variance() == pytest.approx(exact, rel=1e-12)
    assert model("exact").stationary_variance(h) == pytest.approx(exact, rel=1e-12)  # h-free
    # Euler: Var = a^2 Var + (h rho sigma)^2 with a = 1 - h / tau_c
    a = 1.0 - h / TAU
    assert model("euler").stationary_variance(h) == pytest.approx((h * RHO * SIGMA) ** 2 / (1.0 - a * a),
                                                                  rel=1e-12)
    assert model("constant").stationary_variance() == 0.0


def test_euler_variance_needs_a_step():
    from workbench.errors import ConfigError

    with pytest.raises(ConfigError, match="wind step h"):
        model("euler").stationary_variance()


@pytest.mark.parametrize("kwargs, message", [
    ({"mean": "ab"}, r"^wind\.mean: expected 2 numbers"),
    ({"mean": (1.0, float("nan"))}, r"^wind\.mean: expected 2 finite numbers"),
    ({"tau_c": "slow"}, r"^wind\.tau_c: expected a real number"),
    ({"tau_c": 0.0}, r"^wind\.tau_c: expected a positive correlation time"),
    ({"sigma": "gusty"}, r"^wind\.sigma: expected a real number"),
    ({"sigma": -1.0}, r"^wind\.sigma: expected a non-negative standard deviation"),
    ({"rho": "x"}, r"^wind\.rho: expected a real number"),
    ({"discretisation": "bad"}, r"^wind\.discretisation: expected one of exact, euler, constant, found 'bad'$"),
])
def test_wind_model_names_the_bad_key(kwargs, message):
    """Each bad wind setting is one ConfigError naming its study key (docs/files.md: scenario.wind.*)."""
    with pytest.raises(ConfigError, match=message):
        WindModel(**kwargs)


def test_wind_model_normalises_what_it_is_given():
    """A list mean is stored as a tuple of floats (the model is a hashable value: equal
    settings, equal models); a correlation time below 1 s is a valid one (Sec. 4 uses 3.2 s,
    a gust model of a smaller scale has less)."""
    w = WindModel(mean=[1, 2], tau_c=0.5)
    assert w.mean == (1.0, 2.0) and isinstance(w.mean, tuple)
    assert w == WindModel(mean=(1.0, 2.0), tau_c=0.5) and hash(w) == hash(WindModel(mean=(1.0, 2.0), tau_c=0.5))
    assert w.tau_c == 0.5
    # integers are stored as the floats they were checked as; rho = 0 (no gust input) is valid
    v = WindModel(tau_c=3, sigma=2, rho=0)
    assert [type(v.tau_c), type(v.sigma), type(v.rho)] == [float, float, float]
    assert (v.tau_c, v.sigma, v.rho) == (3.0, 2.0, 0.0)


def test_wind_samples_do_not_depend_on_their_number():
    """The samples' docstring: the first n samples of a run do not depend on n_steps (one
    standard_normal block, d_r[0] = 0), for n = 1, 2 and 3 against 50, in both random
    discretisations; a single sample is the mean."""
    for disc in ("exact", "euler"):
        w = WindModel(discretisation=disc)
        long = w.samples(50, 0.01, seed=4)
        for n in (1, 2, 3):
            np.testing.assert_array_equal(w.samples(n, 0.01, seed=4), long[:n])
        assert np.array_equal(long[0], np.array(w.mean)) and not np.array_equal(long[1], np.array(w.mean))


def test_wind_step_is_checked():
    """h must be a positive real (named "wind step h"), and for the euler discretisation
    below 2 tau_c, where its pole 1 - h / tau_c reaches -1 (h = 2 tau_c itself is refused)."""
    with pytest.raises(ConfigError, match=r"^wind step h: expected a real number"):
        WindModel().samples(3, "fast", seed=0)
    with pytest.raises(ConfigError, match=r"^wind step h: the euler discretisation needs h < 2 tau_c = 1 s, found 1\.0$"):
        WindModel(discretisation="euler", tau_c=0.5).samples(3, 1.0, seed=0)
    assert WindModel(discretisation="euler", tau_c=0.5).samples(3, 0.999, seed=0).shape == (3, 2)


def test_wind_settings_state_every_number_and_rebuild_the_model():
    """The settings every result states (Sec. 4's defaults by name and value), and
    WindModel(**settings) is the same model (a study re-run from a result's settings)."""
    w = WindModel()
    assert w.settings() == {"mean": [5.0, 5.0], "tau_c": 3.2, "sigma": 6.096, "rho": 0.5, "discretisation": "exact"}
    other = WindModel(mean=(1.0, -2.0), tau_c=1.5, sigma=0.3, rho=0.25, discretisation="euler")
    assert WindModel(**other.settings()) == other
