"""Tests written for the mutation measurement of 2026-12-18, part 2 (docs/mutation.md):
``compute_metrics`` and ``actuation_indices`` (workbench/simulation/metrics.py) after ece29c1,
and the state estimator (workbench/design/estimator.py).

Sources, per test: numbers worked by hand from the definitions in the docstrings (RMS of
a rate, total variation per second, the ranges per second of the chattering rule), and for
the estimator the equations of its module docstring (docs/estimator.md) evaluated by hand
at small, chosen numbers.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
import yaml

from tests.conftest import ROOT
from workbench import signals as sig
from workbench.design.estimator import NavigationFilter
from workbench.errors import DesignError
from workbench.simulation.metrics import actuation_indices, compute_metrics


# ----------------------------------------------------------------------------- metrics
def _duck_result(**extra):
    """A run of 4 samples, 0.5 s apart, that is no SimResult: no ``settings``, no
    ``actuator_rate_limit`` and no ``actuator_bandwidth`` attribute (what
    ``high_frequency_cutoff`` already accepts)."""
    t = np.array([0.0, 0.5, 1.0, 1.5])
    x = np.zeros((4, len(sig.STATE)))
    x[:, sig.P] = [[3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    u = np.zeros((4, 4))
    u[:, 0] = [0.0, 1.0, 0.0, 1.0]
    base = dict(t=t, x=x, ref=np.zeros((4, len(sig.REFERENCE))), u=u, yaw_error=np.zeros(4), valid_samples=4,
                n_steps=4, actuator_lower=None, actuator_upper=None, design="duck", diverged=False,
                divergence_time=None, divergence_reason=None)
    return SimpleNamespace(**(base | extra))


def test_a_result_without_settings_or_rate_limit_takes_the_sample_time_from_its_times():
    """By hand: the commands' first column steps by 1 rad at each of the 3 steps of 0.5 s,
    so its RMS rate is sqrt(mean(1^2)) / 0.5 = 2 rad/s and its total variation 3 / (3 0.5)
    = 2 rad/s; the others are 0. The position error is (3, 4, 0) at the first sample only:
    RMS sqrt(25 / 4) = 2.5 m, max 5 m, final 0. No rate limit: never at it."""
    m = compute_metrics(_duck_result())
    assert m.rms_rate == pytest.approx((2.0, 0.0, 0.0, 0.0), rel=1e-15, abs=0)
    assert m.total_variation == pytest.approx((2.0, 0.0, 0.0, 0.0), rel=1e-15, abs=0)
    assert m.at_rate_limit == (0.0, 0.0, 0.0, 0.0)
    assert (m.rms_position_error, m.max_position_error, m.final_position_error) == (2.5, 5.0, 0.0)
    assert m.window_start == 0.0 and m.samples == 4 and m.duration == 1.5
    # a settings entry wins over the times (Ts = 0.25 s: the rates double)
    m = compute_metrics(_duck_result(settings={"sample_time": 0.25}))
    assert m.rms_rate[0] == pytest.approx(4.0, rel=1e-15) and m.total_variation[0] == pytest.approx(4.0, rel=1e-15)


@pytest.mark.parametrize("layout", [(4, 1), (1, 4)])
def test_amplitude_limits_in_another_layout_of_four_set_the_same_range(layout):
    """Every per-command input is taken as its 4 entries (``reshape(4)``, as ``rate_limit``
    and ``cutoff_hz``). By hand: commands alternating +-0.1 rad at Ts = 1 ms have a total
    variation of 0.2 / 0.001 = 200 rad/s, all of their variance at Nyquist (500 Hz, above
    the 10 Hz cut-off). With the limits -2 .. 2 rad (a range of 4 rad) that is 50 ranges per
    s, below the chattering threshold of 100: "ok"; with the default range of 1 rad it is
    200: "chattering". No sample is within 1e-12 of a limit."""
    K = 64
    u = np.tile(np.where(np.arange(K) % 2 == 0, 0.1, -0.1)[:, None], (1, 4))
    lo, hi = np.full(4, -2.0), np.full(4, 2.0)
    flat = actuation_indices(u, 0.001, lower=lo, upper=hi)
    other = actuation_indices(u, 0.001, lower=lo.reshape(layout), upper=hi.reshape(layout))
    for a in (flat, other):
        assert a["actuation"] == "ok", a["actuation_detail"]
        assert a["total_variation"] == pytest.approx((200.0,) * 4, rel=1e-12)
        assert a["high_frequency_power"] == pytest.approx((1.0,) * 4, rel=1e-12)
        assert a["at_amplitude_limit"] == (0.0,) * 4
    assert other == flat
    assert actuation_indices(u, 0.001)["actuation"] == "chattering"
    # only the lower bound as a column, or only the upper one
    for lo_, hi_ in ((lo.reshape(layout), hi), (lo, hi.reshape(layout))):
        assert actuation_indices(u, 0.001, lower=lo_, upper=hi_) == flat


# ----------------------------------------------------------------------------- estimator
BASE = dict(sample_time=0.01, gnss_every=4, gnss_latency=1, position_sigma=0.02, velocity_sigma=0.05,
            acceleration_noise=0.5, disturbance_drift=2.0, attitude_sigma=0.0087, rate_sigma=0.0055,
            angular_acceleration_noise=5.0, computation_delay=1)


def _nav(**kw) -> NavigationFilter:
    return NavigationFilter(**(BASE | kw))


#: A model with numbers that can be followed by hand: Eq. (10) a = (0, 0, -T) (no gravity,
#: unit mass, level), Eq. (11) alpha = (u_lon, u_lat, u_ped) and Eq. (7) E(Theta) = I (its
#: value at zero attitude).
STUB = SimpleNamespace(translational_thrust=lambda Theta, T, dF: ca.vertcat(0, 0, -T),
                       rotational=lambda omega, u, dM: u[1:4],
                       attitude_kinematics=lambda Theta, w: w)


def _one_sample(est, state, meas, thrust, command):
    s, z = ca.SX.sym("s", est.n_state), ca.SX.sym("z", 12)
    T, u = ca.SX.sym("T"), ca.SX.sym("u", 4)
    xhat, parts = est.correct(s, z, 0)
    f = ca.Function("nav", [s, z, T, u], [xhat, est.predict(parts, STUB, T, u)])
    return (np.asarray(v).ravel() for v in f(state, meas, thrust, command))


@pytest.mark.parametrize("delay", [1, 0])
def test_the_prediction_of_one_sample_by_hand(delay):
    """The module docstring's prediction at Ts = 0.01 s from x^+ (phase 2 of 4, latency 1:
    no fix applies; readings of Theta, omega equal to the prediction: no attitude
    correction), with STUB's equations:
    p' = p + Ts v + Ts^2/2 a, v' = v + Ts a, a = (0, 0, -T) + d, d' = d;
    Theta' = Theta + Ts (omega + Ts/2 alpha), omega' = omega + Ts alpha, alpha = Eq. (11) at
    the *applied* command (the previous one with a computation delay of 1, else this one);
    the snapshot kept, the phase 3, the previous command this one (delay 1 only).
    With p = (1, 2, 3), v = (0.5, -0.5, 1), d = (0.1, 0.2, 0.3), T = 2: a = (0.1, 0.2, -1.7),
    p' = (1.005005, 1.99501, 3.009915), v' = (0.501, -0.498, 0.983); with Theta = (0.01,
    0.02, 0.03), omega = (0.1, -0.2, 0.3), alpha = (1, 2, -3): Theta' = (0.01105, 0.0181,
    0.03285), omega' = (0.11, -0.18, 0.27)."""
    est = _nav(computation_delay=delay)
    assert est.n_state == 25 + 4 * delay
    applied, other = [0.5, 1.0, 2.0, -3.0], [9.0, 9.0, 9.0, 9.0]
    tr = [1.0, 2.0, 3.0, 0.5, -0.5, 1.0, 0.1, 0.2, 0.3]
    snap = list(np.arange(10.0, 19.0))
    att = [0.01, 0.02, 0.03, 0.1, -0.2, 0.3]
    state = tr + snap + att + [2.0] + (applied if delay else [])
    command = other if delay else applied
    meas = np.concatenate([[7.0] * 6, att])  # a position/velocity reading that must not be used at phase 2
    xhat, nxt = _one_sample(est, state, meas, 2.0, command)
    np.testing.assert_allclose(xhat, tr[:6] + att, rtol=0, atol=1e-15)
    expected = ([1.005005, 1.99501, 3.009915, 0.501, -0.498, 0.983, 0.1, 0.2, 0.3] + snap
                + [0.01105, 0.0181, 0.03285, 0.11, -0.18, 0.27] + [3.0] + (other if delay else []))
    assert nxt.shape == (est.n_state,)
    np.testing.assert_allclose(nxt, expected, rtol=0, atol=1e-12)


def test_the_initial_state_holds_the_hover_command_only_with_a_computation_delay():
    """initial_state's docstring: zeros, and the previous command the hover trim (the
    last 4 entries, ``est_u_prev[...]``) when there is a computation delay."""
    hover = [0.3, 0.01, -0.02, 0.1]
    est = _nav()
    x0 = est.initial_state(np.array(hover))
    assert est.state_names[-4:] == ("est_u_prev[col]", "est_u_prev[lon]", "est_u_prev[lat]", "est_u_prev[ped]")
    np.testing.assert_array_equal(x0, [0.0] * 25 + hover)
    x0 = _nav(computation_delay=0).initial_state(np.array(hover))
    np.testing.assert_array_equal(x0, np.zeros(25))
    assert x0.dtype == np.float64


def test_the_settings_are_the_design_file_section_and_the_gains():
    """``settings`` (the C code's description.json): the keys and numbers of the design
    file's ``estimator`` section as written in designs/jiang2019/estimated/lqr_output_ism.yaml,
    and the two gains as nested lists."""
    section = yaml.safe_load((ROOT / "designs" / "jiang2019" / "estimated" / "lqr_output_ism.yaml").read_text())["estimator"]
    g, a = section["gnss"], section["ahrs"]
    est = NavigationFilter(sample_time=0.001, gnss_every=g["every"], gnss_latency=g["latency"],
                           position_sigma=g["position_sigma"], velocity_sigma=g["velocity_sigma"],
                           acceleration_noise=section["acceleration_noise"],
                           disturbance_drift=section["disturbance_drift"], attitude_sigma=a["attitude_sigma"],
                           rate_sigma=a["rate_sigma"], angular_acceleration_noise=section["angular_acceleration_noise"],
                           computation_delay=section["computation_delay"])
    s = est.settings()
    gains = {"translational_gain": s.pop("translational_gain"), "attitude_gain": s.pop("attitude_gain")}
    assert s == section
    assert gains == {"translational_gain": est.translational_gain.tolist(), "attitude_gain": est.attitude_gain.tolist()}
    assert np.shape(gains["translational_gain"]) == (3, 2) and np.shape(gains["attitude_gain"]) == (2, 2)


def test_the_steady_state_sigmas_are_the_information_form_of_the_update():
    """The a-posteriori covariance of a Kalman update in information form:
    P+^-1 = P-^-1 + H^T R^-1 H (an identity of the update, not the code's (I - K H) P-),
    from the a-priori covariance the Riccati equation gives; the sigmas are its diagonal's
    roots. Also: a quantity read directly is known better after the update than from its
    reading alone (position and attitude below their sensor sigmas)."""
    est = _nav()
    sig_ = est.steady_state_sigma()
    for name, R in (("translation", np.diag([0.02**2, 0.05**2])), ("attitude", np.diag([0.0087**2, 0.0055**2]))):
        _, P_prior, _, H = {"translation": est._translational, "attitude": est._attitude}[name]
        post = np.linalg.inv(np.linalg.inv(P_prior) + H.T @ np.linalg.inv(R) @ H)
        np.testing.assert_allclose(sig_[name], np.sqrt(np.diag(post)), rtol=1e-9)
    assert sig_["translation"][0] < 0.02 and sig_["attitude"][0] < 0.0087


def test_the_receiver_schedule_is_checked_by_whole_messages():
    """__post_init__'s rules: every >= 1 whole samples, 0 <= latency <= every - 1, a
    computation delay of 0 or 1. A receiver read at every sample (every 1, latency 0) and no
    computation delay are valid."""
    assert _nav(gnss_every=1, gnss_latency=0, computation_delay=0).n_state == 25
    for every in (0, 2.5, -1):
        with pytest.raises(DesignError) as e:
            _nav(gnss_every=every, gnss_latency=0)
        assert str(e.value) == f"estimator.gnss.every: expected a whole number of samples >= 1, found {every!r}"
    with pytest.raises(DesignError) as e:
        _nav(gnss_every=100, gnss_latency=100)
    assert str(e.value) == ("estimator.gnss.latency: expected a whole number of samples from 0 to every - 1 = 99 "
                            "(one fix in flight at a time), found 100")
