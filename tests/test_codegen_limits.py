"""The C of a controller that limits its commands: amplitude and rate limits, anti-windup.

Source: the flight-realism issue ("the controller carries the limits, so the C code carries
them too") and docs/design.md#anti-windup. The design is the paper's PP + output ISM
(second-order law, Eq. 23) built on models/jiang2019_servos.yaml (amplitude limits and servo
rate limits). Checked independently of the Function where possible:

* the C commands respect the amplitude limits and move at most R Ts from the previous
  command (the state's ``u_prev``), the rule written in docs/design.md, on random inputs
  chosen so that the law's raw command is far outside both (planted: the rate clip removed
  from the controller -> the rate check fails);
* on a limited sample the ISM integrals (sigma, w) are held exactly, on an unlimited one
  they advance (planted: anti-windup disabled -> the held check fails);
* the C equals the CasADi Function (translation/wiring) on the same inputs, 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import ROOT
from workbench.codegen import build_c, generate_c, load_c
from workbench.design import load_design
from workbench.model import load_airframe

SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
DESIGN = ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml"


@pytest.fixture(scope="module")
def limited(tmp_path_factory):
    design = load_design(DESIGN, airframe=load_airframe(SERVOS))
    out = tmp_path_factory.mktemp("cg_limits")
    result = generate_c(design, out)
    build_c(out)
    return design, result, load_c(out)


def _inputs(rng, design, n):
    """Random controller states and measurements, with large tracking errors (the raw command
    then leaves the limits) and small ones (it stays inside)."""
    ctrl = design.controller
    af = design.airframe
    x0 = ctrl.initial_state()
    names = ctrl.state_names
    iu = [names.index(f"u_prev[{c}]") for c in ("col", "lon", "lat", "ped")]
    for k in range(n):
        big = k % 2 == 0
        x = x0.copy()
        x[0] = af.mass * af.gravity * rng.uniform(0.8, 1.2)
        x[1] = rng.normal() * (3.0 if big else 0.01)
        x[2] = 1.0
        x[iu] = rng.uniform(af.actuator_lower, af.actuator_upper)
        s = 1.0 if big else 1e-3
        meas = np.concatenate([rng.normal(size=3) * 3 * s, rng.normal(size=3) * s,
                               rng.uniform(-0.3, 0.3, 2) * s, rng.uniform(-0.5, 0.5, 1) * s, rng.normal(size=3) * s])
        ref = np.zeros(18)
        yield x, meas, ref


def test_manifest_states_the_limits(limited):
    design, result, _ = limited
    d = result.description
    rates = design.airframe.actuator_model().rate_limits
    assert d["rate_limits"] == [float(r) for r in rates]
    assert d["actuator_limits"]["lower"] == [float(v) for v in design.airframe.actuator_lower]
    assert d["anti_windup"] == "conditional integration"


def test_c_commands_respect_amplitude_and_rate_limits(limited):
    design, _, c = limited
    ctrl = design.controller
    af = design.airframe
    R = af.actuator_model().rate_limits
    Ts = ctrl.sample_time
    iu = [ctrl.state_names.index(f"u_prev[{n}]") for n in ("col", "lon", "lat", "ped")]
    rng = np.random.default_rng(5)
    n_rate_active = 0
    for x, m, r in _inputs(rng, design, 200):
        out = c.step(x, m, r)
        u = np.asarray(out.u_c)
        assert np.all(u >= af.actuator_lower - 1e-15) and np.all(u <= af.actuator_upper + 1e-15)
        step = np.abs(u - x[iu])
        assert np.all(step <= R * Ts * (1 + 1e-12) + 1e-15), (step, R * Ts)
        n_rate_active += int(np.any(np.isclose(step, R * Ts, rtol=1e-9)))
        np.testing.assert_array_equal(np.asarray(out.state_next)[iu], u)  # u_prev of the next sample
    assert n_rate_active >= 50  # the inputs really drive the commands into their rate limits


def test_c_holds_the_ism_integrals_while_limited_and_equals_the_function(limited):
    design, _, c = limited
    ctrl = design.controller
    f = ctrl.step
    names = ctrl.state_names
    pos = [i for i, n in enumerate(names) if n.startswith(("P_sigma[", "P_w["))]
    yaw = [i for i, n in enumerate(names) if n.startswith(("psi_sigma[", "psi_w["))]
    assert len(pos) == 6 and len(yaw) == 2
    rng = np.random.default_rng(8)
    held = advanced = 0
    iu = [names.index(f"u_prev[{n}]") for n in ("col", "lon", "lat", "ped")]
    af = design.airframe
    for k, (x, m, r) in enumerate(_inputs(rng, design, 200)):
        if k % 2:  # the previous command next to the raw one: neither limit is active
            raw = _raw_command(design, x, m, r)
            if np.all(raw > af.actuator_lower) and np.all(raw < af.actuator_upper):
                x[iu] = raw + 1e-5
        out = c.step(x, m, r)
        fu, fx, faux, fst = (np.asarray(v, dtype=float).ravel() for v in f(x, m, r))
        np.testing.assert_allclose(out.u_c, fu, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.state_next, fx, rtol=1e-12, atol=1e-12)
        raw = _raw_command(design, x, m, r)
        limited_P = np.any(np.abs(np.asarray(out.u_c)[:3] - raw[:3]) > 0)
        xn = np.asarray(out.state_next)
        if limited_P:
            np.testing.assert_array_equal(xn[pos], x[pos])
            held += 1
        else:
            assert np.any(xn[pos] != x[pos])
            advanced += 1
    assert held >= 50 and advanced >= 50


def _raw_command(design, x, m, r):
    """The law's command before any limit: the same law on the airframe without limits."""
    import dataclasses

    free = dataclasses.replace(design.controller, actuator_lower=None, actuator_upper=None, rate_limit=None)
    n = free.n_state
    return np.asarray(free.step(x[:n], m, r)[0]).ravel()
