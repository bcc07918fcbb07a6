"""The derived feedback linearization (Sec. 2.1, Eqs. 12-18 and 33-36).

Sources of truth, one per test: an independent sympy derivation written from the paper
(tests/reference/sympy_helicopter.py, with the corrections of docs/paper-notes.md#misprints); finite differences
along trajectories of the nonlinear model; analytic facts (relative degrees, det D).
Every check runs on the paper's airframe and on a second one with J_xz != 0 and a coupled
control matrix.
"""

from __future__ import annotations

from math import factorial

import casadi as ca
import numpy as np
import pytest

from tests.reference import sympy_helicopter as ref_sym
from workbench.model import FeedbackLinearization, reference_vector
from workbench.model import HeliModel
from workbench.model.helicopter import rotation_matrix


@pytest.fixture(scope="module")
def lin(any_airframe):
    return FeedbackLinearization(HeliModel(any_airframe, flapping=False))


def _random_point(lin, rng):
    xi = lin.random_extended_state(rng)
    v = rng.normal(size=4) * np.array([3.0, 3.0, 3.0, 50.0])
    return xi, v


def _sym_args(lin, xi, v, dM=(0.0, 0.0, 0.0)):
    af = lin.model.airframe
    phi, theta, psi = xi[6:9]
    p, q, r = xi[9:12]
    return (phi, theta, psi, p, q, r, xi[12], xi[13], af.mass, af.gravity, *v, *dM)


def test_relative_degrees(lin):
    """Sec. 2.1: position has relative degree 4 (with T_m'' as input), yaw 2."""
    assert lin.relative_degrees == (4, 4, 4, 2)


def test_error_coordinates_match_sympy(lin):
    """e_P3 (docs/paper-notes.md#item-1: with e3), e_P4 (before Eq. 15), e_psi2 (Eq. 16)."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        xi, v = _random_point(lin, rng)
        e_P, e_psi = (np.asarray(a).ravel() for a in lin.error_coordinates(xi, np.zeros(18)))
        args = _sym_args(lin, xi, v)
        np.testing.assert_allclose(e_P[0:3], xi[0:3], rtol=1e-12)
        np.testing.assert_allclose(e_P[3:6], xi[3:6], rtol=1e-12)
        np.testing.assert_allclose(e_P[6:9], np.ravel(ref_sym.numeric("e_P3")(*args)), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(e_P[9:12], np.ravel(ref_sym.numeric("e_P4")(*args)), rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(e_psi[1], ref_sym.numeric("e_psi2")(*args), rtol=1e-10, atol=1e-12)


def test_drift_and_decoupling_match_sympy(lin):
    """f_Pe and u_P of Eq. (15), and the paper's split of Eq. (17) (docs/paper-notes.md#item-3)."""
    rng = np.random.default_rng(2)
    for _ in range(5):
        xi, v = _random_point(lin, rng)
        ref = np.zeros(18)
        ref[12:15] = rng.normal(size=3)  # P_d''''
        ref[17] = rng.normal()  # psi_d''
        f_P, f_psi = (np.asarray(a).ravel() for a in lin.drift(xi, ref))
        D = np.asarray(lin.decoupling(xi))
        args = _sym_args(lin, xi, v)
        f_P_ref = np.ravel(ref_sym.numeric("f_Pe")(*args)) - ref[12:15]
        np.testing.assert_allclose(f_P, f_P_ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f_P, np.ravel(ref_sym.numeric("f_Pe_printed")(*args)) - ref[12:15], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(D[0:3] @ v, np.ravel(ref_sym.numeric("u_P_printed")(*args)), rtol=1e-9, atol=1e-9)
        # Eq. (17) corrected: the paper's f_psi_e holds the M_theta term, u_psi = C_phi/C_theta M_psi
        phi, theta = xi[6], xi[7]
        assert D[3, 2] == pytest.approx(np.cos(phi) / np.cos(theta), rel=1e-12)
        f_psi_paper = f_psi[0] + D[3, 0] * v[0] + D[3, 1] * v[1] + D[3, 3] * v[3]
        assert f_psi_paper == pytest.approx(ref_sym.numeric("f_psi_paper")(*args) - ref[17], rel=1e-9, abs=1e-9)
        assert D[3, 2] * v[2] == pytest.approx(ref_sym.numeric("u_psi_paper")(*args), rel=1e-9, abs=1e-12)


def test_disturbance_channels_match_eq18(lin):
    """Eq. (18): Delta_F enters e_P2 only (unmatched); M_p enters e_P4 with a zero third
    body entry (docs/paper-notes.md#item-2); M_psi enters e_psi2."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        xi, _ = _random_point(lin, rng)
        E = np.asarray(lin.disturbance_channels(xi))
        dM = rng.normal(size=3)
        args = _sym_args(lin, xi, np.zeros(4), dM)
        np.testing.assert_allclose(E[3:6, 0:3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(np.delete(E, [3, 4, 5], axis=0)[:, 0:3], 0, atol=1e-10)
        np.testing.assert_allclose(E[9:12, 3:6] @ dM, np.ravel(ref_sym.numeric("M_p")(*args)), rtol=1e-9, atol=1e-9)
        D = np.asarray(lin.decoupling(xi))
        np.testing.assert_allclose(E[9:12, 3:6], D[0:3, 0:3], atol=1e-9)  # M_p: same channel as u_P's M
        np.testing.assert_allclose(E[13, 3:6], D[3, 0:3], atol=1e-12)  # M_psi
        np.testing.assert_allclose(E[[0, 1, 2, 6, 7, 8, 12], :], 0, atol=1e-10)


def test_matched_force_disturbance_third_entry_is_zero(lin):
    """docs/paper-notes.md#item-2: in body axes M_p = -(1/m) [T dM2, -T dM1, 0] (not T_m'')."""
    rng = np.random.default_rng(4)
    t = ca.SX.sym("t", 3)
    R_f = ca.Function("R", [t], [rotation_matrix(t)])
    for _ in range(5):
        xi, _ = _random_point(lin, rng)
        E = np.asarray(lin.disturbance_channels(xi))
        R = np.asarray(R_f(xi[6:9]))
        body = R.T @ E[9:12, 3:6]  # body-frame matrix multiplying Delta_M
        T, m = xi[12], lin.model.airframe.mass
        np.testing.assert_allclose(body, [[0, -T / m, 0], [T / m, 0, 0], [0, 0, 0]], atol=1e-9)


def test_decoupling_determinant_analytic(lin):
    """Analytic: det D = (T_m^2 / m^3) C_phi / C_theta (block structure of Eqs. 15, 17);
    the inverse map is singular exactly at T_m = 0 or |phi| = pi/2."""
    rng = np.random.default_rng(5)
    m = lin.model.airframe.mass
    for _ in range(5):
        xi, _ = _random_point(lin, rng)
        D = np.asarray(lin.decoupling(xi))
        expected = (xi[12] ** 2 / m**3) * np.cos(xi[6]) / np.cos(xi[7])
        assert np.linalg.det(D) == pytest.approx(expected, rel=1e-9)
    xi[12] = 0.0
    assert abs(np.linalg.det(np.asarray(lin.decoupling(xi)))) < 1e-14


def _closed_loop_rhs(lin):
    """z = [x (12), T_m, T_m'] with commands from the inverse map for fixed (u_P, u_psi)."""
    m = lin.model
    z = ca.SX.sym("z", 14)
    uP = ca.SX.sym("uP", 3)
    upsi = ca.SX.sym("upsi")
    x, T, Td = z[0:12], z[12], z[13]
    xi = ca.vertcat(x, T, Td)
    v = lin.transition_inputs(xi, uP, upsi)
    uc = lin.commands_from_transition(x, T, v)
    xdot = m.dynamics(x, uc, ca.DM.zeros(3), ca.DM.zeros(3))
    return ca.Function("cl", [z, uP, upsi], [ca.vertcat(xdot, Td, v[3])])


def _polynomial_reference(rng):
    """P_d(t), psi_d(t) polynomials with exact derivatives (degree 4 and 2)."""
    cP = rng.normal(size=(5, 3))  # P_d^(k)(0)
    cpsi = rng.normal(size=3)

    def ref(t):
        P = np.zeros((5, 3))
        for k in range(5):
            for j in range(k, 5):
                P[k] += cP[j] * t ** (j - k) / factorial(j - k)
        psi = np.array([cpsi[0] + cpsi[1] * t + cpsi[2] * t**2 / 2, cpsi[1] + cpsi[2] * t, cpsi[2]])
        return reference_vector(P, psi)

    return ref


def _rk4_flow(rhs, z0, args, t_end, n):
    z = np.array(z0, dtype=float)
    h = t_end / n
    for _ in range(n):
        k1 = np.asarray(rhs(z, *args)).ravel()
        k2 = np.asarray(rhs(z + h / 2 * k1, *args)).ravel()
        k3 = np.asarray(rhs(z + h / 2 * k2, *args)).ravel()
        k4 = np.asarray(rhs(z + h * k3, *args)).ravel()
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


def test_finite_differences_along_model_trajectories(lin):
    """Round trip through the nonlinear model (Eqs. 1-11): commands computed by the inverse
    map (Eqs. 33-36) from requested (u_P, u_psi) make d/dt e_P4 = f_Pe + u_P and
    d/dt e_psi2 = f_psi_e + u_psi (Eq. 18, zero disturbance), and d/dt e_Pk = e_P(k+1);
    fourth-order central differences, relative error < 1e-6."""
    rng = np.random.default_rng(6)
    rhs = _closed_loop_rhs(lin)
    h = 1e-3
    for _ in range(4):
        xi = lin.random_extended_state(rng)
        uP = rng.normal(size=3) * 5
        upsi = rng.normal() * 2
        ref = _polynomial_reference(rng)

        def e_at(t):
            z = _rk4_flow(rhs, xi, (uP, upsi), t, 8) if t != 0 else xi
            e_P, e_psi = lin.error_coordinates(z, ref(t))
            return np.concatenate([np.asarray(e_P).ravel(), np.asarray(e_psi).ravel()])

        e = {k: e_at(k * h) for k in (-2, -1, 0, 1, 2)}
        de = (-e[2] + 8 * e[1] - 8 * e[-1] + e[-2]) / (12 * h)
        f_P, f_psi = (np.asarray(a).ravel() for a in lin.drift(xi, ref(0.0)))
        predicted = np.concatenate([e[0][3:12], f_P + uP, [e[0][13]], f_psi + upsi])
        measured = np.concatenate([de[0:12], de[12:14]])
        for name, sl in (("e_P1..3", slice(0, 9)), ("e_P4", slice(9, 12)), ("e_psi1", slice(12, 13)), ("e_psi2", slice(13, 14))):
            err = np.linalg.norm(measured[sl] - predicted[sl]) / max(np.linalg.norm(predicted[sl]), 1e-3)
            assert err < 1e-6, f"{name}: relative error {err:.2e}"


def test_inverse_map_round_trip(lin):
    """Eqs. (33)-(36) invert Eq. (11) and the thrust map: the commands reproduce the
    requested transition inputs v and thrust, for any airframe (no diagonal-J assumption)."""
    rng = np.random.default_rng(7)
    m = lin.model
    for _ in range(5):
        xi = lin.random_extended_state(rng)
        uP, upsi = rng.normal(size=3), rng.normal()
        v = np.asarray(lin.transition_inputs(xi, uP, upsi)).ravel()
        D = np.asarray(lin.decoupling(xi))
        np.testing.assert_allclose(D @ v, np.r_[uP, upsi], rtol=1e-10, atol=1e-10)
        x = xi[:12]
        uc = np.asarray(lin.commands(x, xi[12], xi[13], uP, upsi)).ravel()
        wdot = np.asarray(m.rotational(x[9:12], uc, np.zeros(3))).ravel()
        np.testing.assert_allclose(wdot, v[0:3], rtol=1e-9, atol=1e-9)
        assert float(m.thrust(x[3:6], uc[0])) == pytest.approx(xi[12], rel=1e-12)


def test_hover_trim(lin):
    """Hover: T_m = m g, the plant is at rest (residual ~ 0); for Table 1 all commands are 0."""
    trim = lin.hover_trim()
    af = lin.model.airframe
    assert trim.thrust == pytest.approx(af.mass * af.gravity)
    assert trim.residual < 1e-12


def test_paper_hover_commands_are_zero(jiang_airframe):
    """Table 1: with w = 0, T_m = m g needs delta_col = 0 and no cyclic/pedal (B has no
    constant term); with flapping the applied cyclics rest at the commands (Eq. 38)."""
    trim = FeedbackLinearization(HeliModel(jiang_airframe, flapping=True)).hover_trim()
    np.testing.assert_allclose(trim.commands, 0, atol=1e-15)
    assert trim.residual < 1e-12


@pytest.mark.slow
def test_printed_forms_hold_symbolically():
    """The sympy reference itself: Eq. (15)'s f_Pe, u_P and the expression before it for
    e_P4, and the corrected Eq. (17) (docs/paper-notes.md#item-3), are identities (symbolic simplification)."""
    import sympy as sp

    d = ref_sym.derivation()
    assert sp.simplify(d["f_Pe"] - d["f_Pe_printed"]) == sp.zeros(3, 1)
    assert sp.simplify(d["u_P_total"] - d["u_P_printed"]) == sp.zeros(3, 1)
    assert sp.simplify(d["e_P4"] - d["e_P4_printed"]) == sp.zeros(3, 1)
    assert sp.simplify(d["e_psi2_dot"] - d["f_psi_paper"] - d["u_psi_paper"]) == 0


def test_parametric_plant_equals_plant(any_airframe):
    """The parametric plant (airframe numbers as an input, for campaigns) is the plant."""
    for flapping in (True, False):
        m = HeliModel(any_airframe, flapping=flapping)
        rng = np.random.default_rng(8)
        for _ in range(5):
            x, u = rng.normal(size=m.nx), rng.normal(size=4)
            dF, dM = rng.normal(size=3), rng.normal(size=3)
            a = np.asarray(m.dynamics(x, u, dF, dM)).ravel()
            b = np.asarray(m.dynamics_parametric(x, u, dF, dM, m.parameter_vector)).ravel()
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
