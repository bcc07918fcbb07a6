"""`verify` judges the loop that runs (workbench/verification/checks.py, channel ``loop``).

Sources: the task "verify judges the loop that runs" (sampled_stability from
workbench.simulation.linear.linearize_loop, the margins of workbench.verification.margins at
the plant input, thresholds from MarginThresholds < design file ``verification:`` <
argument, strict JSON); the oracle of the Jacobian is a central finite difference of the
simulated step itself (``loop.step_function(True)``), independent of CasADi's AD.

Bugs planted once each, watched to fail, then restored (checks.py):
* pass criterion ``rho <= 1 + 1e-12`` instead of ``rho < 1 - UNIT_CIRCLE_TOL`` ->
  test_pp_at_40ms_... fails (rho = 1 + 9e-16 passes);
* to_json with ``allow_nan=True`` and no null -> the strict-JSON test fails (Infinity);
* ``_thresholds`` ignoring ``design.margin_thresholds`` -> the overrides test fails.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

import workbench as wb
from workbench.cli import main
from workbench.errors import ConfigError
from workbench.simulation.closed_loop import ClosedLoop
from workbench.simulation.linear import hover_fixed_point, linearize_loop
from workbench.simulation.references import hover
from workbench.simulation.scenario import Scenario
from workbench.simulation.sensors import SensorChannel, SensorModel
from workbench.verification.margins import MarginThresholds

ROOT = Path(__file__).resolve().parents[1]
PP = ROOT / "designs" / "jiang2019" / "pp.yaml"
AIRFRAMES = [ROOT / "models" / "jiang2019.yaml", ROOT / "tests" / "data" / "coupled.yaml"]

#: Central differences with h = 1e-6 (1 + |z_i|): truncation O(h^2) and rounding
#: eps |f| / h ~ 2e-16 * 50 / 1e-6 = 1e-8 per entry; measured max |J_ad - J_fd| 1.1e-8 over
#: entries up to 1.2e3 and |rho_ad - rho_fd| <= 3.5e-12 (both airframes, Ts 1-40 ms).
ENTRY_TOL, RHO_TOL, EIG_TOL = 1e-7, 1e-10, 1e-6


def finite_difference_jacobian(loop: ClosedLoop) -> np.ndarray:
    """d(x_next, c_next)/d(x, c) of the simulated step at hover, by central differences."""
    x, c = hover_fixed_point(loop)
    ref = np.asarray(hover((0.0, 0.0, 0.0), 0.0).function()(0.0)).ravel()
    exo = np.zeros(loop.n_exo)
    f = loop.step_function(True)
    z, nx = np.concatenate([x, c]), x.size
    cols = []
    for k in range(z.size):
        h = 1e-6 * (1.0 + abs(z[k]))
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        op, om = f(zp[:nx], zp[nx:], ref, exo), f(zm[:nx], zm[nx:], ref, exo)
        cols.append(np.concatenate([np.asarray(op[0] - om[0]).ravel(), np.asarray(op[1] - om[1]).ravel()]) / (2 * h))
    return np.column_stack(cols)


def _rho(J):
    return float(np.max(np.abs(np.linalg.eigvals(J))))


def _pp_loop(airframe_path, Ts):
    af = wb.load_airframe(airframe_path)
    d = wb.load_design(PP, airframe=af)
    c = dataclasses.replace(d.controller, sample_time=Ts)
    return ClosedLoop(controller=c, airframe=af, disturbance=Scenario().lumped(af))


def _design_copy(tmp_path, extra="", sample_time=None, src=PP):
    text = src.read_text().replace("../../models/", str(ROOT / "models") + "/")
    if sample_time is not None:
        text = "\n".join(f"sample_time: {sample_time}" if ln.startswith("sample_time:") else ln for ln in text.splitlines())
    p = tmp_path / src.name
    p.write_text(text + "\n" + extra)
    return p


@pytest.fixture(scope="module")
def pp_verification():
    return wb.verify(wb.load_design(PP))


# ------------------------------------------------------------------------- the Jacobian
@pytest.mark.parametrize("airframe", AIRFRAMES, ids=[p.stem for p in AIRFRAMES])
@pytest.mark.parametrize("Ts", [0.001, 0.005, 0.02, 0.04])
def test_sampled_stability_is_the_finite_difference_radius(airframe, Ts):
    """PP (a smooth law) on two airframes: the AD Jacobian verify uses equals the finite
    difference of the simulated step, entries and spectral radius (tolerances above). ISM
    designs are not compared this way: their sign law is discontinuous at s = 0, where hover
    sits, so a finite difference measures the jump (measured ~3e4 at 1 ms), not a derivative."""
    loop = _pp_loop(airframe, Ts)
    lin = linearize_loop(loop)
    Jfd = finite_difference_jacobian(loop)
    np.testing.assert_allclose(lin.jacobian, Jfd, rtol=0, atol=ENTRY_TOL * max(1.0, np.max(np.abs(Jfd))) / 100)
    assert abs(lin.spectral_radius - _rho(Jfd)) < RHO_TOL
    # the eigenvalues as sets (sorted moduli): the three identical position axes give repeated
    # eigenvalues, which move by ~sqrt(|dJ|); measured at most 4.2e-7 here (tolerance 1e-6)
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(lin.jacobian))),
                               np.sort(np.abs(np.linalg.eigvals(Jfd))), rtol=0, atol=EIG_TOL)


def test_verify_reports_the_finite_difference_radius(pp_verification):
    """verify's value is the spectral radius of the simulated step at the design's Ts (1 ms)."""
    c = pp_verification.check("loop", "sampled_stability")
    assert abs(c.value - _rho(finite_difference_jacobian(_pp_loop(AIRFRAMES[0], 0.001)))) < RHO_TOL
    assert c.passed and c.threshold == "< 1" and "dominant state y" in c.detail
    assert "ideal actuators" in c.detail and "ideal sensors" in c.detail and "0.001 s" in c.detail


def test_pp_at_40ms_has_eigenvalue_minus_one_on_the_thrust_rate_and_fails(tmp_path):
    """Known fact: PP at Ts = 40 ms has an eigenvalue of modulus 1 (it is -1, to 1e-15) with
    eigenvector the controller's T_m_dot.

    Why: the dynamic extension integrates T_next = T_now + Ts Td + Ts^2/2 Tdd,
    Td_next = Td + Ts Tdd, with Tdd = v[3] from the position law. The plant never sees Td
    within the sample (the collective is set by T_m); Td enters only through the law's jerk
    error e_z4 = -Td/m, and the z-axis gain on it makes dTdd/dTd = k4 = -(1 + 4 + 15 + 30)
    = -50 1/s (the sum of the PP poles). So the Td column of J has just two entries:
    dTd_next/dTd = 1 + Ts k4 (forward Euler of Td' = k4 Td) and dT_next/dTd = Ts (1 + Ts k4 / 2).
    At Ts = 2 / 50 = 40 ms the first is -1 and the second 0: e_Td is an eigenvector with
    eigenvalue -1, the forward-Euler stability limit. The old per-channel ZOH model integrated
    the chain exactly (its jerk came from the continuous chain, not from the controller's own
    Td) and saw no such limit."""
    loop = _pp_loop(AIRFRAMES[0], 0.04)
    lin = linearize_loop(loop)
    w, v = np.linalg.eig(lin.jacobian)
    k = int(np.argmax(np.abs(w)))
    assert abs(w[k] + 1.0) < 1e-14 and lin.dominant_state() == "T_m_dot"
    i = lin.state_names.index("T_m_dot")
    col = lin.jacobian[:, i].copy()
    assert col[i] == pytest.approx(-1.0, abs=1e-14)
    col[i] = 0.0
    assert np.max(np.abs(col)) < 1e-12
    ver = wb.verify(wb.load_design(_design_copy(tmp_path, sample_time=0.04)))
    c = ver.check("loop", "sampled_stability")
    assert c.passed is False and c.value >= 1 - 1e-12 and "T_m_dot" in c.detail
    assert ver.check("loop", "margins").passed is None  # not computed for a loop that is not stable
    # the old model: ZOH of the position chain with the law's gain, at 40 ms
    d = wb.load_design(PP)
    sys, K = d.position.system, d.position.K
    n, m = sys.n, sys.m
    M = expm(np.block([[sys.A, sys.B], [np.zeros((m, n + m))]]) * 0.04)
    old = _rho(M[:n, :n] + M[:n, n:] @ K)
    assert old == pytest.approx(0.98216, abs=1e-5) and old < 1  # the old check passed this loop


def test_with_sensors_and_servos_the_jacobian_is_still_the_finite_difference():
    """Sensors with a latency of 3 samples and a computation delay of 1, on the servo
    airframe models/jiang2019_servos.yaml. Quantisation is switched off (its derivative is
    zero almost everywhere and a finite difference of it is a jump; the linearisation treats
    it as the identity)."""
    af = wb.load_airframe(ROOT / "models" / "jiang2019_servos.yaml")
    d = wb.load_design(PP, airframe=af)
    act = af.actuator_model()
    act = dataclasses.replace(act, channels=tuple(dataclasses.replace(c, quantization=None) for c in act.channels))
    lag = SensorChannel(latency=3)
    sens = SensorModel(position=lag, velocity=lag, attitude=lag, body_rates=lag, computation_delay=1)
    loop = ClosedLoop(controller=d.controller, airframe=af, disturbance=Scenario().lumped(af), actuators=act, sensors=sens)
    lin = linearize_loop(loop)
    Jfd = finite_difference_jacobian(loop)
    np.testing.assert_allclose(lin.jacobian, Jfd, rtol=0, atol=ENTRY_TOL * max(1.0, np.max(np.abs(Jfd))) / 100)
    assert abs(lin.spectral_radius - _rho(Jfd)) < RHO_TOL


# ------------------------------------------------------------------------- thresholds
def test_verification_section_reaches_the_checks(tmp_path):
    """The design file's verification: overrides reach the margin checks; the argument wins."""
    from workbench.design.spec import VerificationSpec

    assert set(VerificationSpec.model_fields) == {f.name for f in dataclasses.fields(MarginThresholds)}
    p = _design_copy(tmp_path, "verification: {phase_margin_deg: 30, delay_margin_samples: 3}\n")
    d = wb.load_design(p)
    assert d.margin_thresholds == {"delay_margin_samples": 3.0, "phase_margin_deg": 30.0}
    v = wb.verify(d)
    assert v.check("loop", "phase_margin[ped]").threshold == ">= 30 deg"
    assert v.check("loop", "phase_margin[ped]").passed  # 40.2 deg
    assert v.check("loop", "delay_margin[all]").threshold.startswith(">= 3 samples")
    assert v.check("loop", "gain_margin[col]").threshold == ">= 6 dB"  # default kept
    v2 = wb.verify(d, thresholds={"phase_margin_deg": 50})
    assert v2.check("loop", "phase_margin[ped]").threshold == ">= 50 deg"
    assert v2.check("loop", "delay_margin[all]").threshold.startswith(">= 3 samples")


@pytest.mark.parametrize("section, key", [("{phase_margin: 30}", "verification.phase_margin"),
                                          ("{disk_margin_all: 2.5}", "verification.disk_margin_all"),
                                          ("{gain_margin_db: -1}", "verification.gain_margin_db"),
                                          ("{gain_margin_db: null}", "verification.gain_margin_db")])
def test_bad_verification_key_is_a_config_error(tmp_path, capsys, section, key):
    p = _design_copy(tmp_path, f"verification: {section}\n")
    with pytest.raises(ConfigError) as exc:
        wb.load_design(p)
    assert str(p) in str(exc.value) and key in str(exc.value)
    assert main(["verify", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and key in err and "Traceback" not in err


# ------------------------------------------------------------------------- JSON
def test_verify_json_is_strict_and_carries_values_and_thresholds(pp_verification):
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    data = json.loads(pp_verification.to_json(), parse_constant=refuse)
    loop = {c["name"]: c for c in data["checks"] if c["channel"] == "loop"}
    assert {"sampled_stability", "disk_margin[all]", "gain_margin[ped]", "phase_margin[ped]", "delay_margin[all]"} <= set(loop)
    for c in loop.values():
        assert c["threshold"] and (c["value"] is None or np.isfinite(c["value"]))
    # the lateral break of PP on the paper plant: 35.9 deg at 3.86 rad/s (the pedal's 40 deg
    # at 550 rad/s of python-control's polynomial margins was wrong: tests/test_margins.py)
    assert loop["phase_margin[lat]"]["value"] == pytest.approx(35.88, abs=0.01)
    # an infinite value (no crossover) is null, and the detail says so
    from workbench.verification.checks import Check, Verification

    inf = Verification("x", 1e-3, (Check("loop", "phase_margin[col]", float("inf"), ">= 45 deg", True, "value inf; no crossover"),))
    one = json.loads(inf.to_json(), parse_constant=refuse)["checks"][0]
    assert one["value"] is None and "value inf" in one["detail"]
