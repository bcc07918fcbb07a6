"""Designs (Sec. 3 and 4.1): error systems, gains from the design files, manifolds, laws,
the controller Function and `workbench verify`. Each test names its source."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from tests.conftest import ROOT
from workbench.cli import main
from workbench.design.controller import STATUS_ATTITUDE, STATUS_OK, STATUS_THRUST
from workbench.design import load_design
from workbench.errors import ConfigError, DesignError, SynthesisError
from workbench.design.ism import theorem2_residual
from workbench.verification import verify

DESIGNS = ROOT / "designs" / "jiang2019"
PAPER_DESIGNS = ["pp", "pp_ism", "pp_output_ism", "hinf_ism", "first_order_output_ism", "bsdo"]


@pytest.fixture(scope="module")
def designs():
    return {p.stem: load_design(p) for p in sorted(DESIGNS.glob("*.yaml")) if not p.stem.startswith("study")}


def _write(tmp_path: Path, body: str, name: str = "d.yaml") -> Path:
    p = tmp_path / name
    airframe = (ROOT / "models" / "jiang2019.yaml").as_posix()
    p.write_text(body.replace("AIRFRAME", airframe))
    return p


BASE = """name: t
airframe: AIRFRAME
sample_time: 0.001
position:
{position}
yaw:
{yaw}
"""
PP_POS = "  nominal: {method: pole_placement, poles: [-1, -4, -15, -30]}"
PP_YAW = "  nominal: {method: pole_placement, poles: [-15, -30]}"


# ------------------------------------------------------------------------- error systems
def test_error_systems_match_eq29_eq30(designs):
    """Eqs. (29)-(30): A_Pe, B_Pe, B_Pd, C_Pe and A_psi, B_psi = B_psi_d, C_psi as printed."""
    es = designs["pp"].systems
    Z, I = np.zeros((3, 3)), np.eye(3)
    A = np.block([[Z, I, Z, Z], [Z, Z, I, Z], [Z, Z, Z, I], [Z, Z, Z, Z]])
    np.testing.assert_array_equal(es.position.A, A)
    np.testing.assert_array_equal(es.position.B, np.vstack([Z, Z, Z, I]))
    np.testing.assert_array_equal(es.position.Bd, np.block([[Z, Z], [I, Z], [Z, Z], [Z, I]]))
    np.testing.assert_array_equal(es.position.C, np.hstack([I, Z, Z, Z]))
    np.testing.assert_array_equal(es.yaw.A, [[0, 1], [0, 0]])
    np.testing.assert_array_equal(es.yaw.B, [[0], [1]])
    np.testing.assert_array_equal(es.yaw.Bd, [[0], [1]])
    # Remark 1: Delta_F unmatched, M_p and M_psi matched
    assert list(es.position.matched_columns) == [False] * 3 + [True] * 3
    assert es.position.ss.ninputs == 9 and es.position.ss.noutputs == 3


# ------------------------------------------------------------------------- gains
def test_pole_placement_design_reproduces_printed_gains(designs):
    """Sec. 4.1.1: K_Pe = -[1800 I, 2430 I, 679 I, 50 I], K_psi_e = -[450, 45]."""
    d = designs["pp"]
    K_P = -np.kron([1800, 2430, 679, 50], np.eye(3))
    # rtol 1e-12: measured |dK| 1.4e-12 on 1800 (position) and 2.3e-13 on 450 (yaw)
    np.testing.assert_allclose(d.position.K, K_P, rtol=1e-12, atol=0)
    np.testing.assert_allclose(d.yaw.K, [[-450, -45]], rtol=1e-12, atol=0)


def test_hinf_design_reproduces_printed_gain(designs):
    """Sec. 4.1.4 with docs/paper-notes.md#item-7 (applied negated): [865, 1576.4, 654.5, 50.1]
    to 0.1 % (half a unit of the last printed digit is at most 1e-3 relative, for 50.1;
    measured 2.6e-4), through the LMI of the design file (gamma = 91.124)."""
    d = designs["hinf_ism"]
    printed = np.array([865, 1576.4, 654.5, 50.1])
    K = d.position.K
    for axis in range(3):
        got = -K[axis, axis::3]
        np.testing.assert_allclose(got, printed, rtol=1e-3)
    assert d.position.gain.method == "hinf_lmi"
    assert d.position.gain.achieved_hinf_norm <= 91.124 * 1.01


def test_min_gamma_design_reaches_optimal_gamma(tmp_path):
    """docs/paper-notes.md#fact-hinf-gain: the optimal gamma of the Sec. 4.1.4 problem is about 85.6."""
    pos = "  nominal: {method: hinf, Q: [100, 100, 50, 30], R: 1, gamma: min}"
    d = load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW)))
    # "about 85.6": within the rounding of the printed digit (measured 85.598)
    assert d.position.gain.info["gamma_min"] == pytest.approx(85.6, abs=0.05)


def test_lqr_design_is_riccati_solution(designs):
    """LQR: the design's K satisfies the Riccati equation A'P + PA - PBR^-1B'P + Q = 0."""
    d = designs["lqr_output_ism"]
    assert d.position.gain.method == "lqr_riccati"
    P = np.asarray(d.position.gain.info["P"])
    sys = d.position.system
    Q = np.kron(np.diag([1e7, 1e7, 1e6, 1e4]), np.eye(3))
    res = sys.A.T @ P + P @ sys.A - P @ sys.B @ sys.B.T @ P + Q
    assert np.max(np.abs(res)) < 1e-6 * np.max(np.abs(Q))
    np.testing.assert_allclose(d.position.K, -sys.B.T @ P, rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------------------- manifolds
def test_theorem2_residual_values(designs):
    """docs/paper-notes.md#fact-theorem2-residual: ~1e-16 for G = C(A+BK)^-1 (Eq. 27); ~0.65 for G = B^T with PP. The
    analytic value for B^T: per axis the steady e_P1 under unit Delta_F is 679/1800 (from
    e' = (A+BK)e + B_d d), so the Frobenius norm over three axes is sqrt(3) * 679/1800."""
    out = designs["pp_output_ism"]
    proj = designs["pp_ism"]
    assert theorem2_residual(out.systems.position, out.position.K, out.position.G) < 1e-14
    r = theorem2_residual(proj.systems.position, proj.position.K, proj.position.G)
    assert r == pytest.approx(679 / 1800, rel=1e-9)  # induced 2-norm
    checks = {(c.channel, c.name): c for c in verify(proj).checks}
    assert checks[("position", "output_residual")].value == pytest.approx(np.sqrt(3) * 679 / 1800, rel=1e-9)
    assert checks[("position", "output_residual")].value == pytest.approx(0.65, abs=0.01)


def test_output_manifold_is_eq27(designs):
    """Eq. (27): G = C (A + B K)^-1; for the PP chain G B = -1/1800 I (the DC gain)."""
    d = designs["pp_output_ism"]
    sys = d.position.system
    np.testing.assert_allclose(d.position.G @ (sys.A + sys.B @ d.position.K), sys.C, atol=1e-12)
    np.testing.assert_allclose(d.position.G @ sys.B, -np.eye(3) / 1800, rtol=1e-9, atol=1e-15)


def test_singular_gb_raises_design_error(tmp_path):
    """Eq. (21) needs G B invertible: an explicit G with G B = 0 is a DesignError naming G
    and its condition number."""
    G = [[1] + [0] * 11, [0, 1] + [0] * 10, [0, 0, 1] + [0] * 9]  # acts on e_P1: G B = 0
    pos = PP_POS + "\n  ism: {manifold: {matrix: " + json.dumps(G) + "}, law: {type: second_order, alpha: 2, beta: 2}}"
    with pytest.raises(DesignError, match=r"G B is singular \(condition number"):
        load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW)))


# ------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "position, yaw, pattern",
    [
        ("  nominal: {method: magic, poles: [1]}", PP_YAW, r"position\.nominal.*expected tags: 'pole_placement', 'lqr', 'hinf', 'gain'"),
        (PP_POS + "\n  ism: {manifold: outptu, law: {type: second_order, alpha: 2, beta: 2}}", PP_YAW, r"position\.ism\.manifold: expected one of 'projection'"),
        (PP_POS + "\n  ism: {manifold: output, law: {type: smooth, rho: 1}}", PP_YAW, r"position\.ism\.law.*'second_order', 'boundary_layer'"),
        ("  nominal: {method: gain, K: [1, 2, 3]}", PP_YAW, r"position\.nominal\.K: expected 4 gains per axis or an 3x12 matrix, found shape \(3,\)"),
        ("  nominal: {method: pole_placement, poles: [-1, -2]}", PP_YAW, r"position\.nominal\.poles: expected 4 values"),
        ("  backstepping: {gains: [1, 4, 15, 30]}", PP_YAW, r"observer"),
        ("  nominal: {method: pole_placement, poles: [-1, -4, -15, -30]}\n  backstepping: {gains: [1, 2, 3, 4]}", PP_YAW, r"either backstepping or nominal"),
    ],
)
def test_bad_design_files(tmp_path, position, yaw, pattern):
    """Bad input gets a ConfigError naming the file, the key and the allowed values."""
    path = _write(tmp_path, BASE.format(position=position, yaw=yaw))
    with pytest.raises(ConfigError, match=pattern) as info:
        load_design(path)
    assert str(path) in str(info.value)


def test_infeasible_lmi_raises_synthesis_error(tmp_path):
    """gamma far below the optimum (~85.6): SynthesisError with the solver status and a hint."""
    pos = "  nominal: {method: hinf, Q: [100, 100, 50, 30], R: 1, gamma: 10}"
    with pytest.raises(SynthesisError, match=r"(?i)infeasible.*gamma|gamma.*infeasible"):
        load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW)))


def test_missing_airframe_names_key(tmp_path):
    p = tmp_path / "d.yaml"
    p.write_text(BASE.format(position=PP_POS, yaw=PP_YAW).replace("AIRFRAME", "nope.yaml"))
    with pytest.raises(ConfigError, match=r"d\.yaml: airframe: .*nope\.yaml"):
        load_design(p)


# ------------------------------------------------------------------------- verify
def test_verify_flags_paper_gains_on_edge_of_theorem1(designs):
    """docs/paper-notes.md#fact-theorem1-edge: alpha = beta = 2 sits exactly on the edge alpha - beta^2/2 = 0 of
    Theorem 1's condition, so no disturbance-rate bound is covered."""
    v = verify(designs["pp_output_ism"])
    reach = [c for c in v.checks if c.name == "reachability"]
    assert len(reach) == 2 and all(c.passed is False for c in reach)
    assert all("on the edge" in c.detail for c in reach)
    assert not v.passed


def test_verify_flags_boundary_layer_yaw_loop(designs, tmp_path):
    """docs/paper-notes.md#fact-boundary-layer-yaw / Sec. 4.1.5: rho Ts / eps = 1e4 >> 2 with G_psi = [0 1]: unstable in
    discrete time. With the output manifold for yaw, G B = -1/450 and the gain is
    1e4 / 450^2 = 0.049 (analytic), stable."""
    v = verify(designs["first_order_output_ism"])
    gain = {c.channel: c for c in v.checks if c.name == "layer_loop_gain"}
    assert gain["yaw"].value == pytest.approx(1e4) and gain["yaw"].passed is False
    assert gain["position"].passed is True
    yaw = PP_YAW + "\n  ism: {manifold: output, law: {type: boundary_layer, rho: 10000, epsilon: 0.001}}"
    d = load_design(_write(tmp_path, BASE.format(position=PP_POS, yaw=yaw)))
    g = [c for c in verify(d).checks if c.name == "layer_loop_gain"][0]
    assert g.value == pytest.approx(1e4 / 450**2, rel=1e-9) and g.passed


def test_verify_unstable_poles_fail_with_eigenvalues(tmp_path):
    """A gain that is not stabilising fails `verify` and shows the eigenvalues."""
    yaw = "  nominal: {method: pole_placement, poles: [2, -30]}"
    v = verify(load_design(_write(tmp_path, BASE.format(position=PP_POS, yaw=yaw))))
    hur = [c for c in v.checks if c.channel == "yaw" and c.name == "hurwitz"][0]
    assert hur.passed is False and hur.value == pytest.approx(2.0) and "2" in hur.detail


def test_verify_pp_on_the_nominal_plant_passes_and_its_loop_matches_zoh(designs):
    """PP on the plant it was designed for (no model error Delta, no flapping): every check
    passes, and the loop that runs (simulated step, linearised) has spectral radius
    exp(-1 * 1e-3) of its slowest pole -1 (analytic, ZOH) to 1e-7 (measured 6.2e-8: the
    controller's second-order update of the dynamic extension against the ZOH model). On
    the paper's plant (Delta of Eq. 37, flapping of Eq. 38) the same gains leave the lateral
    loop with a 36 deg phase margin (< 45, MIL-F-9490D) and a 0.57 disk margin: verify fails."""
    from workbench.simulation import Scenario

    nominal = verify(designs["pp"], Scenario(duration=1e-3, uncertainty="none", flapping=False))
    assert nominal.passed
    loop = nominal.check("loop", "sampled_stability")
    assert loop.value == pytest.approx(np.exp(-1e-3), abs=1e-7)
    paper = verify(designs["pp"])
    assert {(c.name) for c in paper.failures()} == {"disk_margin[lat]", "disk_margin[all]", "phase_margin[lat]"}
    assert 30 < paper.check("loop", "phase_margin[lat]").value < 40


def test_verify_bsdo_closed_loop_poles(designs):
    """Sec. 4.1.6 gains: the chain law is nu = -30 e4 - 450 e3 - 1800 e2 - 1800 e1 (expanded
    backstepping), char. poly s^4 + 30 s^3 + 450 s^2 + 1800 s + 1800, plus observer poles -k_f."""
    d = designs["bsdo"]
    poly = np.roots([1, 30, 450, 1800, 1800])
    v = verify(d)
    hur = [c for c in v.checks if c.channel == "position" and c.name == "hurwitz"][0]
    assert hur.value == pytest.approx(max(np.max(poly.real), -2.0), rel=1e-6)
    # the law itself at Delta_hat = 0 (first sample)
    law = d.position.law
    c = ca.SX.sym("c", len(law.state_names))
    e = ca.SX.sym("e", 12)
    nu, _, _ = law.expressions(c, e, 1, d.sample_time)
    J = np.asarray(ca.Function("j", [e, c], [ca.jacobian(nu, e)])(np.zeros(12), np.zeros(len(law.state_names))))
    np.testing.assert_allclose(J, -np.kron([1800, 1800, 450, 30], np.eye(3)), atol=1e-12)


def test_cli_verify_exit_codes(capsys, tmp_path):
    """`workbench verify`: 0 when all pass, 1 when any fails, 2 on bad input; --json. PP
    fails on the paper's plant (lateral phase margin 36 deg < 45); with the design file's
    `verification:` thresholds relaxed to 30 deg and a 0.5 disk margin it passes."""
    assert main(["verify", str(DESIGNS / "pp.yaml")]) == 1
    relaxed = tmp_path / "pp_relaxed.yaml"
    relaxed.write_text(_relaxed_pp())
    assert main(["verify", str(relaxed)]) == 0
    capsys.readouterr()
    assert main(["verify", str(relaxed), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] is True and {c["name"] for c in data["checks"]} >= {"hurwitz", "sampled_stability"}
    bad = _write(tmp_path, BASE.format(position="  nominal: {method: magic}", yaw=PP_YAW))
    assert main(["verify", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def _relaxed_pp() -> str:
    """designs/jiang2019/pp.yaml with its airframe path made absolute and relaxed margins."""
    import yaml

    spec = yaml.safe_load((DESIGNS / "pp.yaml").read_text())
    spec["airframe"] = str((DESIGNS / spec["airframe"]).resolve())
    spec["verification"] = {"phase_margin_deg": 30.0, "disk_margin_loop": 0.5, "disk_margin_all": 0.5}
    return yaml.safe_dump(spec)


# ------------------------------------------------------------------------- the controller
def _linear_rollout(design, dist, n_steps=20000):
    """The position law of the design (the object the controller Function is built from),
    sampled at Ts with ZOH on the linear error system (29) under constant disturbance."""
    ch = design.position
    sys, Ts, law = ch.system, design.sample_time, ch.law
    nc = len(law.state_names)
    c, e, first = ca.SX.sym("c", nc), ca.SX.sym("e", sys.n), ca.SX.sym("first")
    nu, c_next, _ = law.expressions(c, e, first, Ts)
    F = ca.Function("law", [c, e, first], [nu, c_next])
    Bfull = np.hstack([sys.B, sys.Bd])
    n, k = sys.n, Bfull.shape[1]
    M = expm(np.block([[sys.A, Bfull], [np.zeros((k, n + k))]]) * Ts)
    Phi, Gam, Gd = M[:n, :n], M[:n, n : n + sys.m], M[:n, n + sys.m :]
    x, cs = np.zeros(n), law.initial_state()
    for i in range(n_steps):
        nu_k, cs = F(cs, x, 1.0 if i == 0 else 0.0)
        x = Phi @ x + Gam @ np.asarray(nu_k).ravel() + Gd @ dist
        cs = np.asarray(cs).ravel()
    return sys.C @ x


def test_constant_disturbance_output_vs_projection(designs):
    """Theorem 2 on the linear error system (29): with constant d = [Delta_F; M_p] the output
    manifold drives y to zero; G = B^T leaves the offset (679/1800) Delta_F (analytic)."""
    dist = np.array([0.5, -0.3, 0.2, 1.0, -2.0, 0.5])
    y_out = _linear_rollout(designs["pp_output_ism"], dist)
    y_proj = _linear_rollout(designs["pp_ism"], dist)
    assert np.max(np.abs(y_out)) < 1e-8  # measured 6.4e-10
    np.testing.assert_allclose(y_proj, 679 / 1800 * dist[:3], rtol=1e-7)  # measured 2.9e-9


@pytest.mark.parametrize("name", PAPER_DESIGNS)
def test_controller_holds_hover_trim(designs, name):
    """At hover on the reference the law commands the hover trim (zero for Table 1) and
    keeps T_m = m g; status 0."""
    d = designs[name]
    ctrl = d.controller
    u, x_next, aux, status = ctrl.step(ctrl.initial_state(), np.zeros(12), np.zeros(18))
    np.testing.assert_allclose(np.asarray(u).ravel(), 0, atol=1e-12)
    assert float(x_next[0]) == pytest.approx(d.airframe.mass * d.airframe.gravity)
    assert int(status) == STATUS_OK
    assert ctrl.step.name_in() == ["state", "meas", "ref"]
    assert ctrl.step.name_out() == ["u_c", "state_next", "aux", "status"]
    assert ctrl.step.size1_out(2) == len(ctrl.aux_names)


def test_controller_guard_status(designs):
    """The step reports where the law divides: T_m near 0 (Eq. 33), pitch at 90 deg (Eq. 7)."""
    ctrl = designs["pp_output_ism"].controller
    s = ctrl.initial_state()
    s[0] = 0.0
    assert int(ctrl.step(s, np.zeros(12), np.zeros(18))[3]) == STATUS_THRUST
    meas = np.zeros(12)
    meas[7] = np.pi / 2
    assert int(ctrl.step(ctrl.initial_state(), meas, np.zeros(18))[3]) == STATUS_ATTITUDE


def test_controller_for_second_airframe(coupled_airframe):
    """A second airframe (J_xz != 0, coupled B): the same design file rebuilds; at hover the
    commands reproduce the trim of the inverse map and the plant is at rest."""
    from workbench.model import FeedbackLinearization
    from workbench.model import HeliModel

    d = load_design(DESIGNS / "pp_output_ism.yaml", airframe=coupled_airframe)
    u = np.asarray(d.controller.step(d.controller.initial_state(), np.zeros(12), np.zeros(18))[0]).ravel()
    trim = FeedbackLinearization(HeliModel(coupled_airframe, flapping=False)).hover_trim()
    np.testing.assert_allclose(u, trim.commands, atol=1e-12)
    xdot = np.asarray(HeliModel(coupled_airframe, flapping=False).dynamics(np.zeros(12), u, np.zeros(3), np.zeros(3))).ravel()
    assert np.max(np.abs(xdot)) < 1e-12


def test_cli_codegen(tmp_path, capsys):
    """`workbench codegen DESIGN -o DIR` writes the C library's files; bad input exits 2."""
    out = tmp_path / "c"
    assert main(["codegen", str(DESIGNS / "pp.yaml"), "-o", str(out)]) == 0
    assert (out / "pp.h").exists() and (out / "pp_law.c").exists() and (out / "Makefile").exists()
    assert main(["codegen", str(tmp_path / "nope.yaml"), "-o", str(out)]) == 2
    assert "nope.yaml" in capsys.readouterr().err


def test_sliding_gain_count_is_checked(tmp_path):
    """alpha/beta: one value or one per sliding variable (3 for position)."""
    pos = PP_POS + "\n  ism: {manifold: output, law: {type: second_order, alpha: [2, 2], beta: 2}}"
    with pytest.raises(ConfigError, match=r"position\.ism\.law\.alpha: expected one value or 3 values"):
        load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW)))
    pos = PP_POS + "\n  ism: {manifold: output, law: {type: second_order, alpha: [3, 4, 5], beta: 2}}"
    d = load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW), "e.yaml"))
    assert d.position.sliding_law.alpha == (3.0, 4.0, 5.0) and d.position.sliding_law.beta == (2.0, 2.0, 2.0)


@pytest.mark.parametrize("name", ["pp", "pp_output_ism", "bsdo"])
def test_controller_is_the_composition_at_random_states(name, any_airframe):
    """Away from hover, on both airframes: the step's commands are the inverse map
    (Eqs. 33-36) of u = -f + nu, with nu the design's law on the error coordinates."""
    d = load_design(DESIGNS / f"{name}.yaml", airframe=any_airframe)
    ctrl, lin = d.controller, d.linearization
    rng = np.random.default_rng(12)
    c_P = ca.SX.sym("c", len(d.position.law.state_names))
    c_Y = ca.SX.sym("c", len(d.yaw.law.state_names))
    eP, eY = ca.SX.sym("e", 12), ca.SX.sym("e", 2)
    nuP = ca.Function("nuP", [c_P, eP], [d.position.law.expressions(c_P, eP, 1, d.sample_time)[0]])
    nuY = ca.Function("nuY", [c_Y, eY], [d.yaw.law.expressions(c_Y, eY, 1, d.sample_time)[0]])
    for _ in range(5):
        xi = lin.random_extended_state(rng)
        ref = rng.normal(size=18)
        state = ctrl.initial_state()
        state[0:2] = xi[12:14]
        u, _, _, status = ctrl.step(state, xi[:12], ref)
        e_P, e_psi = (np.asarray(a).ravel() for a in lin.error_coordinates(xi, ref))
        f_P, f_psi = (np.asarray(a).ravel() for a in lin.drift(xi, ref))
        uP = -f_P + np.asarray(nuP(np.zeros(c_P.numel()), e_P)).ravel()
        upsi = -f_psi + np.asarray(nuY(np.zeros(c_Y.numel()), e_psi)).ravel()
        expected = np.asarray(lin.commands(xi[:12], xi[12], xi[13], uP, upsi)).ravel()
        if any_airframe.actuator_lower is not None:
            expected = np.clip(expected, any_airframe.actuator_lower, any_airframe.actuator_upper)
        np.testing.assert_allclose(np.asarray(u).ravel(), expected, rtol=1e-9, atol=1e-12)


def test_heading_modulo_two_pi_gives_the_same_command(designs):
    """e_psi1 is wrapped: psi and psi + 2 pi (as a flight computer may report it) command alike."""
    ctrl = designs["pp"].controller
    meas = np.zeros(12)
    meas[8] = -0.01
    a = np.asarray(ctrl.step(ctrl.initial_state(), meas, np.zeros(18))[0]).ravel()
    meas[8] += 2 * np.pi
    b = np.asarray(ctrl.step(ctrl.initial_state(), meas, np.zeros(18))[0]).ravel()
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12)
    assert abs(a[3]) < 0.1


def test_bsdo_observers_reject_constant_disturbance(designs):
    """Sec. 4.1.6: with its observers running, BSDO removes a constant d = [Delta_F; M_p]
    from the output of the linear error system (29)."""
    dist = np.array([0.5, -0.3, 0.2, 1.0, -2.0, 0.5])
    assert np.max(np.abs(_linear_rollout(designs["bsdo"], dist))) < 1e-8


def test_per_axis_poles_may_repeat(tmp_path):
    """Poles per axis are placed on one chain and repeated: a double pole within an axis
    (which would be 6 poles for rank B = 3 on the 12-state system) is fine."""
    pos = "  nominal: {method: pole_placement, poles: [-2, -2, -15, -30]}"
    d = load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW)))
    ev = np.sort(np.linalg.eigvals(d.systems.position.A + d.systems.position.B @ d.position.K).real)
    # a double eigenvalue may move by ~sqrt(eps) = 1.5e-8 relative; measured 1.7e-15
    np.testing.assert_allclose(ev, np.repeat([-30, -15, -2, -2], 3), rtol=1e-7)


def test_ragged_matrix_and_design_errors_name_file_and_key(tmp_path):
    pos = "  nominal: {method: gain, K: [[1, 2], [3]]}"
    with pytest.raises(ConfigError, match=r"position\.nominal\.K: expected a matrix with rows of equal length"):
        load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW)))
    pos = "  nominal: {method: hinf, Q: [100, 100, 50, 30], R: 1, gamma: 10}"
    with pytest.raises(SynthesisError) as info:
        load_design(_write(tmp_path, BASE.format(position=pos, yaw=PP_YAW), "h.yaml"))
    assert "h.yaml: position" in str(info.value) and info.value.status is not None


def test_verify_hinf_checks(designs):
    """The nominal H-inf norm is recomputed from K (90.8 <= gamma); the sliding loop of
    the output manifold has a larger w -> z norm (reported), the projection's is the same."""
    out = {c.name: c for c in verify(designs["hinf_output_ism"]).checks if c.channel == "position"}
    proj = {c.name: c for c in verify(designs["hinf_ism"]).checks if c.channel == "position"}
    assert out["hinf_gamma"].passed and out["hinf_gamma"].value == pytest.approx(90.83, rel=1e-3)
    assert proj["hinf_sliding"].value == pytest.approx(proj["hinf_gamma"].value, rel=1e-6)
    assert out["hinf_sliding"].passed is None and out["hinf_sliding"].value > 5 * out["hinf_gamma"].value
