"""One sample of each discrete-time law, worked by hand from the equations.

Sources: Jiang, Lin & Song (2019) Eq. (20) (u = u0 + u1, u0 = K e), Eq. (21) with
docs/paper-notes.md#item-5 (s = G [e - e(0) - int_0^t (A + BK) e dt]), Eq. (23) with
Remark 2 (second-order law, s' by backward difference), the boundary-layer law of
Sec. 4.1.5, the dynamic extension of Sec. 2.1 (T_m'' the fourth transition input) and
the inverse map docs/paper-notes.md#item-4 ([M_phi; M_theta; T_m''] = -m N^-1 R^T u_P).
The discrete-time forms are the ones workbench/design/ism.py and workbench/design/controller.py
document (forward Euler for the ISM integral sigma; w = int u1s by forward Euler with the
current sample included; T_m by its second-order Taylor step). Each expected value is
numpy arithmetic written from those equations with small explicit numbers; each is
compared with one evaluation of the CasADi Function.

Tolerances: the hand arithmetic and the Function evaluate the same few products in
possibly another order, so they agree to ~1e-15 relative; we use rtol 1e-12 (atol 1e-12
for quantities that are 0 by construction). The wrong discretisations these must catch
change the results at 1e-4 relative or more.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from workbench.design import load_design
from workbench.design import ErrorSystem
from workbench.design.ism import BoundaryLayerLaw, IsmLaw, SecondOrderLaw

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs" / "jiang2019"
RTOL = 1e-12
TS = 0.01  # a coarse sample time for the unit cases, so every Ts term is visible

# Two double integrators (n = 4, m = 2), ordered [e1 (2); e2 (2)] as in Eq. (29).
A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=float)
B = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], dtype=float)
C = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)
K = np.array([[-4.0, 0.5, -3.0, 0.2], [0.3, -9.0, -0.1, -5.0]])  # explicit nominal gain
G = np.array([[0.3, -0.2, 1.0, 0.5], [0.1, 0.4, -0.3, 1.2]])  # explicit manifold, GB invertible
GB = G @ B  # [[1.0, 0.5], [-0.3, 1.2]]
ACL = A + B @ K


def _system() -> ErrorSystem:
    return ErrorSystem("unit", A, B, np.eye(4), C, ("a1", "b1", "a2", "b2"), tuple(f"d{i}" for i in range(4)))


def law_function(law: IsmLaw) -> ca.Function:
    """The law's expressions (ism.py) as one Function (state, e, first) -> (nu, state+, s)."""
    state = ca.SX.sym("state", len(law.state_names))
    e = ca.SX.sym("e", 4)
    first = ca.SX.sym("first")
    nu, nxt, s = law.expressions(state, e, first, TS)
    return ca.Function("law", [state, e, first], [nu, nxt, s])


def evaluate(fn, state, e, first):
    return [np.asarray(v, dtype=float).ravel() for v in fn(state, e, first)]


# ----------------------------------------------------------------------------- boundary layer
@pytest.mark.parametrize("where", ["outside", "inside"])
def test_boundary_layer_law_one_step(where):
    """Sec. 4.1.5: u1 = -rho (GB)^T s / ||(GB)^T s|| if ||(GB)^T s|| >= eps, else
    -rho (GB)^T s / eps; nu = K e + u1 (Eq. 20); s = G e - sigma (Eq. 21);
    sigma+ = sigma + Ts G (A + BK) e (forward Euler, ism.py)."""
    rho, eps = 50.0, 0.02
    fn = law_function(IsmLaw(_system(), K, G, BoundaryLayerLaw(rho=rho, epsilon=eps)))
    e = np.array([0.4, -0.7, 1.1, 0.25])
    s_wanted = np.array([0.3, -0.2]) if where == "outside" else np.array([0.004, -0.006])
    sigma = G @ e - s_wanted
    nu, nxt, s = evaluate(fn, sigma, e, 0.0)

    s_hand = G @ e - sigma
    q = GB.T @ s_hand
    norm_q = np.sqrt(q @ q)
    assert (norm_q >= eps) == (where == "outside")  # the case tests the branch it names
    u1 = -rho * q / (norm_q if norm_q >= eps else eps)
    np.testing.assert_allclose(s, s_hand, rtol=RTOL)
    np.testing.assert_allclose(nu, K @ e + u1, rtol=RTOL)
    np.testing.assert_allclose(nxt, sigma + TS * (G @ ACL @ e), rtol=RTOL)
    # the sliding term opposes s: d/dt (1/2 |s|^2) = s^T GB u1 = -rho |q|^2 / (.) < 0
    assert s_hand @ (GB @ u1) < 0


# ----------------------------------------------------------------------------- ISM integral
def test_ism_integral_is_forward_euler_from_the_first_sample():
    """Eq. (21) (docs/paper-notes.md#item-5) sampled at t_k = k Ts, the integral by forward
    Euler (ism.py): s_k = G [e_k - e_0 - Ts sum_{j<k} (A + BK) e_j]. On the first sample the
    law sets sigma = G e_0 (s(0) = 0, whatever state it is given). Three samples."""
    fn = law_function(IsmLaw(_system(), K, G, BoundaryLayerLaw(rho=50.0, epsilon=0.02)))
    es = [np.array([0.4, -0.7, 1.1, 0.25]), np.array([0.5, -0.6, 0.9, 0.3]), np.array([0.55, -0.5, 0.7, 0.2])]
    state = np.array([7.0, -3.0])  # garbage: the first sample must ignore it
    for k, e in enumerate(es):
        _, state_next, s = evaluate(fn, state, e, 1.0 if k == 0 else 0.0)
        s_hand = G @ (e - es[0] - TS * sum((ACL @ es[j] for j in range(k)), np.zeros(4)))
        np.testing.assert_allclose(s, s_hand, rtol=RTOL, atol=1e-12, err_msg=f"sample {k}")
        sigma_hand = G @ (es[0] + TS * sum((ACL @ es[j] for j in range(k + 1)), np.zeros(4)))
        np.testing.assert_allclose(state_next, sigma_hand, rtol=RTOL, err_msg=f"sample {k}")
        state = state_next


# ----------------------------------------------------------------------------- second order
def test_second_order_law_one_step():
    """Eq. (23) with Remark 2 in discrete time (ism.py): s' = (s - s_prev) / Ts,
    u1s = -alpha sign(s' + beta |s|^1/2 sign s), w+ = w + Ts u1s, u1 = (GB)^-1 w+,
    nu = K e + u1, state+ = [sigma + Ts G (A+BK) e, w+, s].

    The numbers make the two sliding variables take opposite signs of the switching
    function, and in both the s' term outweighs the |s|^1/2 term (so a wrong s' gives the
    other sign)."""
    alpha, beta = np.array([2.0, 3.0]), np.array([2.0, 2.0])
    fn = law_function(IsmLaw(_system(), K, G, SecondOrderLaw(alpha=tuple(alpha), beta=tuple(beta))))
    e = np.array([0.4, -0.7, 1.1, 0.25])
    s_wanted = np.array([0.04, -0.09])
    sigma = G @ e - s_wanted
    w = np.array([0.12, -0.05])
    s_prev = np.array([0.05, -0.10])  # s' = [-1, +1]; beta |s|^1/2 sign s = [0.4, -0.6]
    nu, nxt, s = evaluate(fn, np.concatenate([sigma, w, s_prev]), e, 0.0)

    s_hand = G @ e - sigma
    s_dot = (s_hand - s_prev) / TS
    f = s_dot + beta * np.sqrt(np.abs(s_hand)) * np.sign(s_hand)
    np.testing.assert_array_equal(np.sign(f), [-1.0, 1.0])
    u1s = -alpha * np.sign(f)
    w_next = w + TS * u1s
    u1 = np.linalg.solve(GB, w_next)
    np.testing.assert_allclose(s, s_hand, rtol=RTOL)
    np.testing.assert_allclose(nu, K @ e + u1, rtol=RTOL)
    np.testing.assert_allclose(nxt, np.concatenate([sigma + TS * (G @ ACL @ e), w_next, s_hand]), rtol=RTOL)


def test_second_order_law_first_sample():
    """First sample (Eq. 21: s(0) = 0; ism.py: s' = 0 there): sign(0) = 0, so u1s = 0,
    w+ = w and nu = K e + (GB)^-1 w."""
    fn = law_function(IsmLaw(_system(), K, G, SecondOrderLaw(alpha=(2.0, 3.0), beta=(2.0, 2.0))))
    e = np.array([0.4, -0.7, 1.1, 0.25])
    w = np.array([0.12, -0.05])
    nu, nxt, s = evaluate(fn, np.concatenate([[5.0, 5.0], w, [1.0, 1.0]]), e, 1.0)
    np.testing.assert_allclose(s, 0.0, atol=1e-12)
    np.testing.assert_allclose(nu, K @ e + np.linalg.solve(GB, w), rtol=RTOL)
    np.testing.assert_allclose(nxt, np.concatenate([G @ e + TS * (G @ ACL @ e), w, [0.0, 0.0]]), rtol=RTOL, atol=1e-12)


# ----------------------------------------------------------------------------- real controller
@pytest.fixture(scope="module")
def first_order_design():
    return load_design(DESIGNS / "first_order_output_ism.yaml")


@pytest.mark.parametrize("s_psi", [4e-4, -0.01], ids=["inside", "outside"])
def test_yaw_channel_boundary_layer_one_step(first_order_design, s_psi):
    """The real yaw channel of the Sec. 4.1.5 design, one call of Controller.step.

    Level attitude, p = 0, psi_d'' = 0: e_psi1 = psi - psi_d, e_psi2 = r - psi_d' (Eq. 16)
    and f_psi_e = phi' q - psi_d'' = p q = 0 (Eq. 17, docs/paper-notes.md#item-3), so
    u_psi = nu_psi = K_psi e + u1 with K_psi = -[450, 45] (Sec. 4.1.1), G_psi = [0 1]
    (Sec. 4.1.2, B_psi_e^T), GB = 1, rho = 1e4, eps = 1e-3 (Sec. 4.1.5)."""
    d = first_order_design
    c = d.controller
    Kpsi = np.array([-450.0, -45.0])
    np.testing.assert_allclose(np.ravel(d.yaw.K), Kpsi, rtol=1e-12)
    np.testing.assert_array_equal(np.ravel(d.yaw.G), [0.0, 1.0])
    rho, eps, Ts = 1e4, 1e-3, 1e-3
    af = d.airframe
    meas = np.zeros(12)
    meas[8], meas[10], meas[11] = 0.3, 0.1, 0.2  # psi, q, r
    ref = np.zeros(18)
    ref[15], ref[16] = 0.1, 0.05  # psi_d, psi_d'
    e = np.array([0.3 - 0.1, 0.2 - 0.05])
    sigma = e[1] - s_psi
    state = np.concatenate([[af.mass * af.gravity, 0.0, 1.0], np.zeros(3), [sigma]])
    u_c, state_next, aux, status = (np.asarray(v, dtype=float).ravel() for v in c.step(state, meas, ref))
    assert int(status[0]) == 0
    names = c.aux_names
    np.testing.assert_allclose(aux[[names.index("e_psi1"), names.index("e_psi2")]], e, rtol=RTOL)
    s = e[1] - sigma
    u1 = -rho * s / max(abs(s), eps)
    np.testing.assert_allclose(aux[names.index("s_psi[0]")], s, rtol=1e-9)  # s = 0.15 - sigma: cancellation
    np.testing.assert_allclose(aux[names.index("u_psi")], Kpsi @ e + u1, rtol=1e-9)
    Acl = np.array([[0.0, 1.0], [-450.0, -45.0]])
    np.testing.assert_allclose(state_next[-1], sigma + Ts * (np.array([0.0, 1.0]) @ Acl @ e), rtol=RTOL)


@pytest.mark.parametrize(
    "design, airframe, thrust_factor",
    [("pp", "jiang", 0.93), ("pp_output_ism", "jiang", 0.93), ("pp", "coupled", 0.93), ("pp", "coupled", 6.0)],
)
def test_dynamic_extension_one_step(request, design, airframe, thrust_factor):
    """The dynamic extension on T_m (Sec. 2.1; controllers.py): with T_m'' the fourth
    transition input, T_m+ = T_m + Ts T_m' + Ts^2/2 T_m'' and T_m'+ = T_m' + Ts T_m''.
    T_m'' is computed by hand from the controller's own u_P (aux) by the inverse map of
    docs/paper-notes.md#item-4: the third row of -m N^-1 R^T u_P is -m (R^T u_P)_3.

    A tilted, moving, off-reference state (so T_m'' is large: the Ts^2/2 term is ~1e-3 N
    against T_m ~ 80 N, far above the tolerance). On the coupled airframe (actuator
    limits) with T_m = 6 m g the collective is clipped at its upper limit, and the
    extension continues from the thrust of the clipped collective, m (g - Z_w w - Z_col col)
    (controllers.py)."""
    af = request.getfixturevalue(f"{airframe}_airframe")
    d = load_design(DESIGNS / f"{design}.yaml", airframe=af)
    c = d.controller
    Ts = c.sample_time
    meas = np.array([0.6, -0.4, -1.5, 0.8, -0.3, 0.5, 0.12, -0.08, 0.3, 0.2, -0.1, 0.05])
    ref = np.zeros(18)
    T, Td = thrust_factor * af.mass * af.gravity, 4.0
    state = np.concatenate([[T, Td, 1.0], np.zeros(c.n_state - 3)])
    u_c, state_next, aux, status = (np.asarray(v, dtype=float).ravel() for v in c.step(state, meas, ref))
    assert int(status[0]) == 0
    names = c.aux_names
    u_P = aux[names.index("u_P[x]"): names.index("u_P[z]") + 1]
    phi, theta, psi = meas[6:9]
    Cf, Sf, Ct, St, Cp, Sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    R = np.array([  # Eq. (6)
        [Ct * Cp, Sf * St * Cp - Cf * Sp, Cf * St * Cp + Sf * Sp],
        [Ct * Sp, Sf * St * Sp + Cf * Cp, Cf * St * Sp - Sf * Cp],
        [-St, Sf * Ct, Cf * Ct],
    ])
    Tdd = -af.mass * (R.T @ u_P)[2]
    T_now = T
    if thrust_factor > 1:
        col = u_c[0]
        assert col == af.actuator_upper[0]  # clipped: the case tests the branch it names
        T_now = af.mass * (af.gravity - af.thrust.Z_w * meas[5] - af.thrust.Z_col * col)
    elif af.actuator_limits is not None:
        assert af.actuator_lower[0] < u_c[0] < af.actuator_upper[0]
    assert abs(0.5 * Ts**2 * Tdd) > 1e6 * RTOL * T  # the Ts^2/2 term is visible
    np.testing.assert_allclose(state_next[0], T_now + Ts * Td + 0.5 * Ts**2 * Tdd, rtol=RTOL)
    np.testing.assert_allclose(state_next[1], Td + Ts * Tdd, rtol=RTOL)
    assert state_next[2] == 1.0
