"""Conditional integration of the ISM integrals while a command is limited (docs/design.md#anti-windup).

A climb the collective cannot follow: PP + output ISM (designs/jiang2019/pp_output_ism.yaml)
on a copy of Table 1 whose collective is limited to [-0.15, 0.01] rad (climb rate at the limit
0.76 w + 131.4 x 0.01 = 0, about 1.7 m/s), a 10 m climb step at t = 1 s, no wind, no model
error, no flapping. The collective sits at its limit from t = 1.014 s to 7.93 s with the
scheme (to 15.3 s without). With the output manifold G = C (A + BK)^-1 the integral
sigma_P = sum Ts G (A + BK) e = sum Ts C e integrates the position error, so without the scheme
it winds up by about 10 m x Ts per sample.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from workbench.design import load_design
from workbench.model import load_airframe
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.disturbances import WindModel
from workbench.simulation.references import hover, step
from workbench.simulation.rollout import reference_samples

ROOT = Path(__file__).resolve().parents[1]
COL_MAX = 0.01
CLIMB = step(1.0, (0.0, 0.0, 0.0), (0.0, 0.0, -10.0))


@pytest.fixture(scope="module")
def tight(tmp_path_factory):
    """(airframe, design): Table 1 with a tight collective limit, and PP + output ISM on it."""
    text = (ROOT / "models" / "jiang2019.yaml").read_text().replace("name: jiang2019\n", "name: jiang2019_tight\n")
    text += (f"\nactuator_limits:\n  col: [-0.15, {COL_MAX}]\n  lon: [-0.30, 0.30]\n"
             "  lat: [-0.30, 0.30]\n  ped: [-0.50, 0.50]\n")
    path = tmp_path_factory.mktemp("tight") / "tight.yaml"
    path.write_text(text)
    af = load_airframe(path)
    return af, load_design(ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml", airframe=af)


@pytest.fixture(scope="module")
def runs(tight):
    """The climb with the scheme (the controller as built) and without it."""
    af, design = tight
    sc = Scenario(duration=20.0, reference=CLIMB, wind=WindModel(mean=(0.0, 0.0), sigma=0.0),
                  uncertainty="none", flapping=False)
    out = {}
    for aw in (True, False):
        c = design.controller if aw else dataclasses.replace(design.controller, anti_windup=False)
        assert c.anti_windup is aw and c.limited
        loop = ClosedLoop(controller=c, airframe=af, disturbance=sc.lumped(af), flapping=False)
        out[aw] = loop.run(sc, backend="vm")
        assert not out[aw].diverged
    return out


def _sigma(r, i=2):
    return r.controller_state[:, r.controller_state_names.index(f"P_sigma[{i}]")]


def _closed_loop_rows(controller):
    law = controller.position_law
    return np.asarray(law.G) @ (law.system.A + law.system.B @ law.K)


def test_without_the_scheme_sigma_winds_up_and_with_it_stays_bounded(runs, tight):
    """Source: the issue's requirement (the integral bounded under a sustained limit) and the
    law's definition sigma_{k+1} = sigma_k + Ts G (A+BK) e_k (workbench/design/ism.py).

    Without the scheme: every increment of sigma is Ts G (A+BK) e_k (rtol 1e-9 of the
    increment), |sigma_z| grows roughly linearly while saturated: 1.0 at t = 1.1 s, 26.4 at
    4 s (factor > 10 asserted), 58 at most. With it: sigma is exactly constant on every
    saturated sample (0.14, the integral of the 14 samples before the limit is reached),
    and |sigma| <= 1.43 over the whole run (asserted < 2).

    Planted (copy of the package): ``if self.anti_windup:`` -> ``if False:`` in
    workbench/design/controller.py (the scheme never applied): fails (sigma not held).
    """
    _, design = tight
    aw, no = runs[True], runs[False]
    Ts = design.controller.sample_time
    k = lambda t: int(round(t / Ts))  # noqa: E731
    # without: linear wind-up while saturated
    s = _sigma(no)
    assert np.all(no.u[k(1.1) : k(4.0), 0] == COL_MAX)
    assert abs(s[k(4.0)]) > 10 * abs(s[k(1.1)]) > 5.0
    assert np.abs(s).max() > 40
    GA = _closed_loop_rows(design.controller)
    E = no.aux[:, :12]
    inc = np.diff(no.controller_state[:, [no.controller_state_names.index(f"P_sigma[{i}]") for i in range(3)]], axis=0)
    expect = Ts * E @ GA.T
    assert np.allclose(inc[1:], expect[1:], rtol=1e-9, atol=1e-13)
    # with: held exactly on saturated samples, bounded over the run
    sa = _sigma(aw)
    sat = np.flatnonzero(aw.u[:, 0] == COL_MAX)
    assert sat.size > 5000  # about 6.9 s at the limit
    assert np.all(sa[sat + 1] == sa[sat])
    assert np.all(np.abs(aw.controller_state[:, [aw.controller_state_names.index(f"P_sigma[{i}]") for i in range(3)]]) < 2.0)


def test_after_the_limit_the_scheme_recovers_with_less_overshoot(runs):
    """Source: measured (the claim of docs/design.md#anti-windup checked, not assumed).

    Overshoot of the 10 m climb (z below -10 m): 0.77 m with the scheme, 13.4 m without
    (the wound-up integral drives the collective to its limit again long after the target);
    the scheme's run is within 1 cm of the target from t = 15 s, the other is not.

    Planted (copy): as the first test (scheme never applied): overshoot 13.4 m, fails.
    """
    aw, no = runs[True], runs[False]
    over_aw = -10.0 - aw.x[:, 2].min()
    over_no = -10.0 - no.x[:, 2].min()
    assert over_aw < 1.0
    assert over_no > 10.0 * over_aw
    late = aw.t >= 15.0
    assert np.abs(aw.x[late, 2] + 10.0).max() < 0.01
    assert np.abs(no.x[late, 2] + 10.0).max() > 1.0


def test_one_step_holds_sigma_when_limited_and_integrates_when_not(tight):
    """Source: docs/design.md#anti-windup, one sample of the controller's step Function:
    sigma_next == sigma (and w_next == w) exactly when a command of the position law is
    limited; sigma_next == sigma + Ts G (A+BK) e (numpy, rtol 1e-12) when none is.

    At the origin with started = 1 and sigma, w non-zero: with T_m = 1.5 m g (the collective of
    that thrust is 0.037 rad) and ref hover at z = -10 m the collective is limited (u_col = 0.01
    exactly); with T_m = m g and ref at z = -1 mm nothing is (|u| inside the limits).
    The same saturating step without the scheme integrates (sigma changes).

    Planted (copy): the ``sP_next = ca.if_else(hold_P, ...)`` line of controller.py removed
    (position law never held): the limited step's sigma moves, fails.
    """
    _, design = tight
    c = design.controller
    names = c.state_names
    state = np.array(c.initial_state(), dtype=float)
    state[names.index("started")] = 1.0
    iS = [names.index(f"P_sigma[{i}]") for i in range(3)]
    iW = [names.index(f"P_w[{i}]") for i in range(3)]
    state[iS] = [0.3, -0.2, 0.1]
    state[iW] = [1e-3, -2e-3, 3e-3]
    meas = np.zeros(12)
    GA = _closed_loop_rows(c)
    Ts = c.sample_time

    climbing = state.copy()  # T_m = 1.5 m g: the collective that makes it is 0.037 rad > 0.01
    af = c.linearization.model.airframe
    climbing[names.index("T_m")] = 1.5 * af.mass * af.gravity

    def one(controller, z):
        ref = reference_samples(hover((0.0, 0.0, z)), np.array([0.0]))[0]
        st = climbing if z < -1.0 else state
        u, sn, aux, status = controller.step(st, meas, ref)
        return np.asarray(u).ravel(), np.asarray(sn).ravel(), np.asarray(aux).ravel(), int(status)

    u, sn, aux, status = one(c, -10.0)
    assert status == 0 and u[0] == COL_MAX
    assert np.array_equal(sn[iS], state[iS]) and np.array_equal(sn[iW], state[iW])

    u, sn, aux, status = one(c, -1e-3)
    lo, hi = c.actuator_lower, c.actuator_upper
    assert status == 0 and np.all((u > lo) & (u < hi))
    expect = state[iS] + Ts * GA @ aux[:12]
    assert np.allclose(sn[iS], expect, rtol=1e-12, atol=1e-15)
    assert not np.array_equal(sn[iS], state[iS])

    u, sn, aux, _ = one(dataclasses.replace(c, anti_windup=False), -10.0)
    assert u[0] == COL_MAX
    assert np.allclose(sn[iS], state[iS] + Ts * GA @ aux[:12], rtol=1e-12, atol=1e-15)
    assert not np.array_equal(sn[iS], state[iS])


@pytest.mark.parametrize("stem", ["pp_output_ism", "first_order_output_ism"])
def test_held_state_of_the_ism_law_by_hand(stem):
    """IsmLaw.held_state (docs/design.md#anti-windup), worked by hand at a random state: sigma
    and w keep their values and s_prev takes this sample's s = G e - sigma (second-order law,
    Eq. 23); the boundary-layer law holds sigma alone; on the first sample sigma starts at G e.
    (Planted: s_prev = G e + sigma, mutmut's survivor held_state 20 -> fails.)"""
    import casadi as ca

    law = load_design(ROOT / "designs" / "jiang2019" / f"{stem}.yaml").position.law
    m, n = law.n_sliding, law.system.n
    rng = np.random.default_rng(4)
    state = rng.normal(size=len(law.state_names))
    e = rng.normal(size=n)
    G = np.asarray(law.G)
    for first in (0.0, 1.0):
        got = np.asarray(ca.evalf(law.held_state(ca.DM(state), ca.DM(e), first, 1e-3))).ravel()
        sigma = G @ e if first else state[:m]
        want = [sigma] + ([state[m : 2 * m], G @ e - sigma] if len(law.state_names) == 3 * m else [])
        np.testing.assert_allclose(got, np.concatenate(want), rtol=1e-14, atol=1e-14)
