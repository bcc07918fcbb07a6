"""workbench/tuning/admissible.py: the tuner's hard constraints and the measured C_d.

Sources: Theorem 1 and Eq. (23) of Jiang, Lin & Song (2019) as the workbench computes them
(workbench/design/ism.py: SecondOrderLaw.reachability_margin, BoundaryLayerLaw.discrete_loop_gain;
docs/paper-notes.md#fact-theorem1-edge, #fact-boundary-layer-yaw); verify's checks
(workbench/verification/checks.py); Eq. (37) and the hover kinematics for the analytic
disturbance rate (module docstring of workbench/tuning/admissible.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from workbench.design import load_design
from workbench.errors import ConfigError
from workbench.simulation.disturbances import B_WIND_UNIT, LumpedDisturbance
from workbench.tuning.admissible import (
    RunSignals,
    admissibility,
    disturbance_rate,
    gain_layout,
    gain_values,
)
from workbench.verification import verify

DESIGNS = Path(__file__).resolve().parents[1] / "designs" / "jiang2019"


@pytest.fixture(scope="module")
def pp_output_ism():
    return load_design(DESIGNS / "pp_output_ism.yaml")


@pytest.fixture(scope="module")
def first_order():
    return load_design(DESIGNS / "first_order_output_ism.yaml")


# ----------------------------------------------------------------------------- layout
def test_layout_names_order_and_values_match_the_controller(pp_output_ism, first_order):
    """The layout is the runtime-gains controller's order (Controller.tunable_names): per law
    every alpha then every beta (Eq. 23), or rho then epsilon (Sec. 4.1.5); position first."""
    names = [s.name for s in gain_layout(pp_output_ism)]
    assert names == ["position.alpha[0]", "position.alpha[1]", "position.alpha[2]",
                     "position.beta[0]", "position.beta[1]", "position.beta[2]",
                     "yaw.alpha[0]", "yaw.beta[0]"]
    assert gain_values(pp_output_ism).tolist() == [2.0] * 8  # alpha = beta = 2 (Sec. 4.1.3)
    assert [s.name for s in gain_layout(first_order)] == ["position.rho", "position.epsilon", "yaw.rho", "yaw.epsilon"]
    assert gain_values(first_order).tolist() == [1e4, 1e-3, 1e4, 1e-3]
    for d in (pp_output_ism, first_order):
        ctrl = d.controller
        if hasattr(ctrl, "tunable_names"):  # the runtime-gains controller, when present
            assert tuple(s.law_name for s in gain_layout(d)) == tuple(ctrl.tunable_names)
            assert np.array_equal(gain_values(d), ctrl.tunable_values())


# ----------------------------------------------------------------------------- admissibility
def test_paper_gains_agree_with_verify_and_fail(pp_output_ism, first_order):
    """The designs' own gains: admissibility's values are verify's reachability /
    layer_loop_gain (to 1e-12), and alpha = beta = 2 fails Theorem 1 at C_d = 1
    (alpha - beta^2/2 = 0, so the margin is -||(G B_d)_i|| = -0.3772 for position)."""
    ver = verify(pp_output_ism)
    adm = admissibility(pp_output_ism, gain_values(pp_output_ism))
    for ch in ("position", "yaw"):
        assert abs(adm.check(f"{ch}.reachability").value - ver.check(ch, "reachability").value) <= 1e-12
    assert adm.check("position.reachability").value == pytest.approx(-0.37722263, abs=1e-8)
    assert adm.check("yaw.reachability").value == pytest.approx(-1 / 450, abs=1e-12)  # G B_d = G B = -1/450
    assert not adm.ok and not adm.check("position.reachability").passed
    assert adm.worst_violation == pytest.approx(0.37722263, abs=1e-8)
    ver = verify(first_order)
    adm = admissibility(first_order, gain_values(first_order))
    for ch in ("position", "yaw"):
        assert abs(adm.check(f"{ch}.layer_loop_gain").value - ver.check(ch, "layer_loop_gain").value) <= 1e-12
    assert adm.check("yaw.layer_loop_gain").value == pytest.approx(1e4)  # rho Ts / eps with G B = 1
    assert not adm.ok and adm.worst_violation == pytest.approx(1e4 - 2)


def test_alpha_4_beta_1_at_cd_1_passes_with_the_stated_numbers(pp_output_ism):
    """alpha = 4, beta = 1, C_d = 1: r = 4 - 0.37722 - 0.5 = 3.12278 (position),
    4 - 1/450 - 0.5 (yaw); a larger C_d given per channel moves only that channel."""
    g = [4, 4, 4, 1, 1, 1, 4, 1]
    adm = admissibility(pp_output_ism, g)
    assert adm.ok and adm.worst_violation == 0.0
    assert adm.check("position.reachability").value == pytest.approx(4 - 0.37722263 - 0.5, abs=1e-8)
    assert adm.check("yaw.reachability").value == pytest.approx(4 - 1 / 450 - 0.5, abs=1e-12)
    assert adm.margins["position.reachability[1]"] == pytest.approx(3.12277737, abs=1e-8)
    # C_d = 10 on position: 4 - 3.7722 - 0.5 < 0 fails; yaw keeps the design's C_d = 1
    adm = admissibility(pp_output_ism, g, disturbance_rate_bound={"position": 10.0})
    assert not adm.ok and adm.disturbance_rate_bound == {"position": 10.0, "yaw": 1.0}
    assert adm.check("position.reachability").value == pytest.approx(4 - 3.7722263 - 0.5, abs=1e-7)
    assert adm.check("yaw.reachability").passed
    # by name, and a non-positive gain
    assert admissibility(pp_output_ism, {s.name: v for s, v in zip(gain_layout(pp_output_ism), g)}).ok
    bad = admissibility(pp_output_ism, [4, 4, 4, 1, 1, 1, 4, -1])
    assert not bad.check("yaw.beta[0].positive").passed and not bad.ok
    nan = admissibility(pp_output_ism, [4, 4, 4, 1, 1, 1, math.nan, 1])
    assert not nan.ok and nan.worst_violation == math.inf


def test_margin_is_strict_exactly_at_it_fails(pp_output_ism, first_order):
    """Margin semantics (module docstring): Theorem 1 needs r > margin, the layer g < 2 - margin;
    equality fails (with a positive violation), just inside passes. Numbers chosen exact in
    binary: C_d = 0, beta = 1 (beta^2/2 = 0.5), alpha = 0.75 gives r = 0.25; rho = 3, eps = 1,
    Ts = 0.5 and G B = 1 (yaw projection) gives g = 1.5."""
    at = [0.75, 0.75, 0.75, 1, 1, 1, 0.75, 1]
    adm = admissibility(pp_output_ism, at, disturbance_rate_bound=0.0, margin=0.25)
    assert adm.check("position.reachability").value == 0.25
    assert not adm.ok and adm.worst_violation > 0
    above = [0.75 + 1e-12] * 3 + [1, 1, 1] + [0.75 + 1e-12, 1]
    assert admissibility(pp_output_ism, above, disturbance_rate_bound=0.0, margin=0.25).ok
    layer = admissibility(first_order, [3, 1, 3, 1], margin=0.5, sample_time=0.5)
    assert layer.check("yaw.layer_loop_gain").value == 1.5 and layer.check("yaw.layer_loop_gain").requirement == "< 1.5"
    assert not layer.ok and layer.worst_violation > 0
    assert admissibility(first_order, [3 * (1 - 1e-12), 1, 3 * (1 - 1e-12), 1], margin=0.5, sample_time=0.5).ok
    # separate margins per kind
    assert admissibility(first_order, [3, 1, 3, 1], margin={"layer_loop_gain": 0.4}, sample_time=0.5).ok


def test_input_errors_are_config_errors_with_their_message(pp_output_ism):
    """A wrong-length or non-numeric gains vector, a negative margin: ConfigError naming the key."""
    with pytest.raises(ConfigError, match=r"^gains: expected 8 gains in gain_layout order "
                       r"\(position\.alpha\[0\], position\.alpha\[1\], position\.alpha\[2\], position\.beta\[0\], "
                       r"position\.beta\[1\], position\.beta\[2\], yaw\.alpha\[0\], yaw\.beta\[0\]\), found 7$"):
        admissibility(pp_output_ism, [4] * 7)
    with pytest.raises(ConfigError, match=r"^gains: expected 8 gains .* found an array of shape \(2, 4\)$"):
        admissibility(pp_output_ism, np.ones((2, 4)))
    with pytest.raises(ConfigError, match=r"^gains: expected 8 numbers in gain_layout order"):
        admissibility(pp_output_ism, ["a"] * 8)
    with pytest.raises(ConfigError, match=r"^gains: expected the gains .*missing \['yaw\.beta\[0\]'\], unknown none$"):
        admissibility(pp_output_ism, {s.name: 1.0 for s in gain_layout(pp_output_ism)[:-1]})
    with pytest.raises(ConfigError, match=r"^margin: reachability: expected a finite number >= 0, found -0\.1$"):
        admissibility(pp_output_ism, [4] * 8, margin=-0.1)


# ----------------------------------------------------------------------------- disturbance rate
def _hover_run(design, amplitude, omega, phase, t_end, h, label):
    """Hover (V = Theta = omega = 0, T_m = m g) with the wind w0 + a sin(omega t + phase):
    Delta x = 0, so d is the wind's alone (Eq. 37)."""
    af = design.airframe
    t = np.arange(int(round(t_end / h)) + 1) * h
    wind = np.array([5.0, 5.0]) + np.outer(np.sin(omega * t + phase), amplitude)
    x = np.zeros((t.size, 14))
    return RunSignals.from_arrays(t, x, wind, af.mass * af.gravity, 0.0, LumpedDisturbance.paper(af), label=label)


def _hover_map(design):
    """d = M d_wind at hover, by hand: Delta_F = B_wind[F] w / m (R = I); Delta_M = J^-1 B_wind[M] w;
    P''' = -(T/m) R (omega x e3) - R e3 T'/m, so M_p = d(P''')/d(omega) Delta_M = g (-Delta_M[q],
    Delta_M[p], 0) at T = m g; e_psi2 = psi' = r at hover, so M_psi = Delta_M[r]."""
    af = design.airframe
    J_inv_BM = np.linalg.inv(af.inertia_matrix) @ (af.mass * B_WIND_UNIT[3:6])
    S = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    return np.vstack([B_WIND_UNIT[0:3], af.gravity * S @ J_inv_BM]), J_inv_BM[2:3]


def test_disturbance_rate_of_a_sinusoidal_wind_matches_the_analytic_value(pp_output_ism):
    """d = M w(t), w = w0 + a sin(omega t + phase): max ||d'||_2 = omega ||M a||_2, where
    omega t + phase = pi. The forward difference at h gives omega ||M a|| sinc(omega h / 2)
    |cos| at the nearest midpoint: relative error <= (omega h)^2 / 6 (1.6e-6 here). Two runs
    pooled: the second (twice the amplitude) holds the maximum, at t* = (pi - phase) / omega."""
    d = pp_output_ism
    a, omega, phase, h = np.array([1.5, -2.0]), math.pi, 0.3, 1e-3
    runs = [_hover_run(d, a, omega, phase, 1.5, h, "a"), _hover_run(d, 2 * a, omega, phase, 1.5, h, "2a")]
    rate = disturbance_rate(d, runs)
    MP, Mpsi = _hover_map(d)
    tol = (omega * h) ** 2 / 6
    for ch, M in (("position", MP), ("yaw", Mpsi)):
        r = rate.channel(ch)
        exact = omega * np.linalg.norm(M @ (2 * a))
        assert exact * (1 - tol) <= r.max <= exact * (1 + 1e-12), (ch, r.max, exact)
        assert r.where[:2] == (1, "2a") and abs(r.where[2] - (math.pi - phase) / omega) <= h
        assert r.state_max == 0.0 and r.wind_max == pytest.approx(r.max, rel=1e-12)  # Delta x = 0 at hover
        comp = omega * np.abs(M @ (2 * a))  # each entry peaks at the same time
        np.testing.assert_allclose(r.component_max, comp, rtol=tol, atol=1e-9)
    assert rate.outside_rows < 1e-12 and rate.sample_time == pytest.approx(h)
    assert rate.position.component_names == ("Delta_F[x]", "Delta_F[y]", "Delta_F[z]", "M_p[x]", "M_p[y]", "M_p[z]")
    assert rate.bound_by_channel()["position"] == rate.position.max


def test_disturbance_rate_quantile_over_one_period(pp_output_ism):
    """One whole period (omega = pi, 2 s): ||d'|| = omega ||M a|| |cos theta| with theta uniform,
    so its median is omega ||M a|| cos(pi/4); the sampled median within 3e-3 (the grid's
    omega h = pi/1000 times |d|cos|/d theta| <= 1, interpolated)."""
    d = pp_output_ism
    a, omega = np.array([1.0, 1.0]), math.pi
    rate = disturbance_rate(d, _hover_run(d, a, omega, 0.3, 2.0, 1e-3, "period"), quantile=0.5)
    MP, _ = _hover_map(d)
    assert rate.position.quantile == pytest.approx(omega * np.linalg.norm(MP @ a) * math.sqrt(0.5), rel=3e-3)
    assert rate.position.n_samples == 2000


def test_disturbance_rate_of_a_simulated_run_rebuilds_its_inputs(pp_output_ism):
    """A SimResult (0.3 s of the study, vm backend: no compilation): Delta rebuilt from the
    settings (uncertainty: paper) gives what the explicit LumpedDisturbance gives; without
    the controller state T_m is the commanded collective's thrust, the same to rounding."""
    import dataclasses

    from workbench.simulation import ClosedLoop
    from workbench.study import load_study

    st = load_study(DESIGNS / "study.yaml")
    sc = dataclasses.replace(st.scenario, duration=0.3)
    loop = ClosedLoop.for_scenario(pp_output_ism, sc)
    with_state = loop.run(sc, backend="vm", chunk=100)
    without = loop.run(sc, backend="vm", chunk=100, keep_controller_state=False)
    a = disturbance_rate(pp_output_ism, with_state)
    b = disturbance_rate(pp_output_ism, without)
    c = disturbance_rate(pp_output_ism, with_state, disturbance=LumpedDisturbance.paper(pp_output_ism.airframe))
    assert a.thrust_sources == ("controller state",) and b.thrust_sources == ("commanded collective",)
    assert a.position.n_samples == 299 and a.position.max > 0
    for ch in ("position", "yaw"):
        assert a.channel(ch).max == c.channel(ch).max
        assert b.channel(ch).max == pytest.approx(a.channel(ch).max, rel=1e-12)
        # d = state part + wind part exactly, so the norms obey the triangle inequality
        assert a.channel(ch).max <= a.channel(ch).state_max + a.channel(ch).wind_max + 1e-9
    assert a.outside_rows < 1e-9
