"""The CasADi plant (workbench.model, workbench.disturbances) against an independent oracle.

Source of every expected number: tests/reference/numpy_helicopter.py, a plain-numpy
implementation written from the paper's Eqs. (1)-(9) (the first form: Eq. (2) with the force
of Eq. (8), Eq. (4) with the moment of Eq. (9)), the flapping Eq. (38), the lumped
disturbance Eq. (37) and the definitions Delta_F = R F_Delta / m, Delta_M = J^-1 M_Delta
after Eq. (11) (docs/paper-notes.md, "Where the paper is silent"). It shares no code with
the package. Both airframes (Table 1, and tests/data/coupled.yaml with J_xz != 0 and
coupled A and B), with and without flapping, with and without disturbances, at random
states and commands drawn by a seeded numpy generator.

Tolerance: the two implementations evaluate the same sums in another order (and the oracle
solves with J where the model multiplies by a precomputed J^-1), so they agree to a few
units in the last place of the largest term. We require
``||f_casadi - f_oracle||_inf <= 1e-12 * max(1, ||f_oracle||_inf)`` (measured: 4e-16
to 1.2e-15 relative); the sign errors this must catch are 0.18 to 0.48 relative here.
The last tests plant those errors in a monkeypatched model and check the same comparison
fails.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import workbench.model.helicopter as wm
from workbench.simulation import LumpedDisturbance
from workbench.simulation.disturbances import disturbance_parameters, lumped_disturbance_parametric
from workbench.model.helicopter import PARAMETER_NAMES, STATE_NAMES, airframe_parameters
from workbench.model import HeliModel

from tests.reference.numpy_helicopter import B_WIND_37_PER_MASS, DELTA_37, NumpyHelicopter, euler_rates, rotation, skew

RTOL = 1e-12
N_CASES = 200


# ----------------------------------------------------------------------------- helpers
def _airframe(request, name):
    return request.getfixturevalue(f"{name}_airframe")


def random_cases(seed: int, nx: int, n: int = N_CASES, disturbed: bool = True):
    """States [P, V, Theta, omega, dbar] (STATE_NAMES layout), commands [col, lon, lat,
    ped], body-frame disturbance force F (N) and moment M (N m), drawn far from trim so
    every term of the model is active: |phi|, |theta| < 1.2 rad, speeds of metres per
    second, rates of rad/s, commands of 0.1 rad."""
    rng = np.random.default_rng(seed)
    X = np.empty((n, nx))
    X[:, 0:3] = rng.uniform(-20, 20, (n, 3))
    X[:, 3:6] = rng.uniform(-6, 6, (n, 3))
    X[:, 6:8] = rng.uniform(-1.2, 1.2, (n, 2))
    X[:, 8] = rng.uniform(-np.pi, np.pi, n)
    X[:, 9:12] = rng.uniform(-3, 3, (n, 3))
    if nx == 14:
        X[:, 12:14] = rng.uniform(-0.2, 0.2, (n, 2))
    U = rng.uniform(-0.15, 0.15, (n, 4))
    F = rng.uniform(-20, 20, (n, 3)) if disturbed else np.zeros((n, 3))
    M = rng.uniform(-2, 2, (n, 3)) if disturbed else np.zeros((n, 3))
    return X, U, F, M


def casadi_rhs(fn: ca.Function, X, U, DF, DM, *extra):
    """Evaluate a plant Function over many cases at once (``map``); rows are cases."""
    n = X.shape[0]
    args = [X.T, U.T, DF.T, DM.T] + [np.tile(np.reshape(e, (-1, 1)), (1, n)) for e in extra]
    return np.asarray(fn.map(n)(*args)).T


def oracle_rhs(oracle: NumpyHelicopter, X, U, F, M):
    return np.array([oracle.rhs(x, u, f, m) for x, u, f, m in zip(X, U, F, M)])


def accelerations(oracle: NumpyHelicopter, X, F, M):
    """Delta_F = R F / m, Delta_M = J^-1 M (after Eq. 11), per case, from the oracle."""
    pairs = [oracle.lumped_accelerations(x[6:9], f, m) for x, f, m in zip(X, F, M)]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def worst_relative(a, b) -> float:
    """max over cases of ||a - b||_inf / max(1, ||b||_inf)."""
    err = np.max(np.abs(a - b), axis=1)
    scale = np.maximum(1.0, np.max(np.abs(b), axis=1))
    return float(np.max(err / scale))


def model_mismatch(model: HeliModel, oracle: NumpyHelicopter, seed: int = 0, disturbed: bool = True) -> float:
    """The oracle comparison of HeliModel.dynamics used by every test below."""
    X, U, F, M = random_cases(seed, model.nx, disturbed=disturbed)
    DF, DM = accelerations(oracle, X, F, M)
    return worst_relative(casadi_rhs(model.dynamics, X, U, DF, DM), oracle_rhs(oracle, X, U, F, M))


# ----------------------------------------------------------------------------- the oracle itself
def test_state_layout_is_the_documented_interface():
    """The oracle reads x as STATE_NAMES documents it (P, V, Theta, omega, dbar)."""
    assert STATE_NAMES == ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r",
                           "dbar_lon", "dbar_lat")


def test_oracle_kinematics_satisfy_eq3():
    """Eqs. (6)-(7) of the oracle against Eq. (3), R' = R S(omega), by central differences.

    Theta(t) moves along Theta' = Phi(Theta) omega; (R(Theta + h Theta') - R(Theta - h
    Theta')) / 2h equals R S(omega) to O(h^2) (h = 1e-5: truncation ~1e-10, round-off ~1e-11);
    tolerance 1e-8. A sign error in any entry of R or Phi gives O(1).
    """
    rng = np.random.default_rng(3)
    h = 1e-5
    for _ in range(50):
        Theta = np.array([*rng.uniform(-1.2, 1.2, 2), rng.uniform(-np.pi, np.pi)])
        omega = rng.uniform(-2, 2, 3)
        Td = euler_rates(Theta) @ omega
        dR = (rotation(Theta + h * Td) - rotation(Theta - h * Td)) / (2 * h)
        np.testing.assert_allclose(dR, rotation(Theta) @ skew(omega), rtol=0, atol=1e-8)


def test_oracle_hover_is_an_equilibrium(any_airframe):
    """Analytic case: at rest, level, zero commands, T_m = m g and every derivative is 0."""
    o = NumpyHelicopter.from_airframe(any_airframe)
    assert o.thrust(np.zeros(3), 0.0) == pytest.approx(any_airframe.mass * any_airframe.gravity, rel=1e-15)
    np.testing.assert_array_equal(o.rhs(np.zeros(14), np.zeros(4)), np.zeros(14))


# ----------------------------------------------------------------------------- model vs oracle
@pytest.mark.parametrize("disturbed", [False, True], ids=["undisturbed", "disturbed"])
@pytest.mark.parametrize("flapping", [True, False], ids=["flapping", "rigid"])
@pytest.mark.parametrize("name", ["jiang", "coupled"])
def test_dynamics_matches_oracle(request, name, flapping, disturbed):
    """HeliModel.dynamics equals the numpy oracle at 200 random states (module docstring
    for the tolerance; measured worst relative difference 4e-16 .. 1.2e-15)."""
    af = _airframe(request, name)
    err = model_mismatch(HeliModel(af, flapping=flapping), NumpyHelicopter.from_airframe(af, flapping),
                         seed=4 * (name == "coupled") + 2 * flapping + disturbed, disturbed=disturbed)
    assert err <= RTOL, err


@pytest.mark.parametrize("name", ["jiang", "coupled"])
def test_parameter_vector_follows_its_names(request, name):
    """airframe_parameters puts each number where PARAMETER_NAMES says (oracle looks them
    up by name from the airframe's fields: exact)."""
    af = _airframe(request, name)
    np.testing.assert_array_equal(airframe_parameters(af), NumpyHelicopter.from_airframe(af).parameters(PARAMETER_NAMES))


@pytest.mark.parametrize("flapping", [True, False], ids=["flapping", "rigid"])
@pytest.mark.parametrize("name", ["jiang", "coupled"])
def test_dynamics_parametric_matches_oracle_on_perturbed_plants(request, name, flapping):
    """dynamics_parametric with perturbed numbers p (every number scaled by a factor in
    [0.7, 1.3], J_xz included) equals the oracle built from the same perturbed numbers,
    which the non-parametric dynamics cannot show (it has the nominal numbers baked in)."""
    af = _airframe(request, name)
    base = NumpyHelicopter.from_airframe(af, flapping)
    model = HeliModel(af, flapping=flapping)
    rng = np.random.default_rng(11 + flapping)
    for k in range(5):
        s = lambda shape=(): rng.uniform(0.7, 1.3, shape)
        o = NumpyHelicopter(
            mass=base.mass * s(), gravity=base.gravity * s(), Jxx=base.Jxx * s(), Jyy=base.Jyy * s(),
            Jzz=base.Jzz * s(), Jxz=(base.Jxz if base.Jxz else 0.02) * s(), Z_w=base.Z_w * s(),
            Z_col=base.Z_col * s(), A=base.A * s((3, 3)) + (k > 0) * rng.uniform(-2, 2, (3, 3)),
            B=base.B * s((3, 4)) + (k > 0) * rng.uniform(-5, 5, (3, 4)), tau_f=base.tau_f * s(),
            flapping=flapping,
        )
        assert np.all(np.linalg.eigvalsh(o.J) > 0)
        X, U, F, M = random_cases(100 + k, model.nx, n=60)
        DF, DM = accelerations(o, X, F, M)
        got = casadi_rhs(model.dynamics_parametric, X, U, DF, DM, o.parameters(PARAMETER_NAMES))
        err = worst_relative(got, oracle_rhs(o, X, U, F, M))
        assert err <= RTOL, (k, err)


@pytest.mark.parametrize("name", ["jiang", "coupled"])
def test_thrust_function_matches_oracle(request, name):
    """HeliModel.thrust equals m (g - Z_w w - Z_col delta_col), w = V[2] (earth frame)."""
    af = _airframe(request, name)
    o = NumpyHelicopter.from_airframe(af)
    rng = np.random.default_rng(5)
    V = rng.uniform(-6, 6, (100, 3))
    col = rng.uniform(-0.2, 0.2, 100)
    got = np.asarray(HeliModel(af).thrust.map(100)(V.T, col[None, :])).ravel()
    want = np.array([o.thrust(v, c) for v, c in zip(V, col)])
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=0)


@pytest.mark.parametrize("name", ["jiang", "coupled"])
def test_lumped_disturbance_matches_eq37(request, name):
    """LumpedDisturbance.paper (and its parametric form) equal Eq. (37) as transcribed in
    the oracle, turned into accelerations R F / m, J^-1 M (after Eq. 11)."""
    af = _airframe(request, name)
    o = NumpyHelicopter.from_airframe(af)
    X, _, _, _ = random_cases(9, 14, n=50)
    W = np.random.default_rng(4).uniform(-8, 8, (50, 2))
    fn = LumpedDisturbance.paper(af).function(14)
    par = lumped_disturbance_parametric(14)
    q = disturbance_parameters(DELTA_37, af.mass * B_WIND_37_PER_MASS)
    p = o.parameters(PARAMETER_NAMES)
    for x, w in zip(X, W):
        F, M = o.eq37_forces(x, w)
        dF, dM = o.lumped_accelerations(x[6:9], F, M)
        want = np.concatenate([dF, dM])
        scale = max(1.0, np.max(np.abs(want)))
        for got in (fn(x, w), par(x, w, q, p)):
            got = np.concatenate([np.asarray(g).ravel() for g in got])
            assert np.max(np.abs(got - want)) <= RTOL * scale


# ----------------------------------------------------------------------------- planted bugs
def _rotational_gyro_sign_flipped(omega, u, dM, prm, Jinv):
    """Eq. (11) with the gyroscopic term's sign wrong (the planted bug)."""
    J = prm["J"]
    return +Jinv @ ca.cross(omega, J @ omega) + prm["A"] @ omega + prm["B"] @ u + dM


def _thrust_z_w_sign_flipped(V, col, prm):
    """T_m = m (g + Z_w w - Z_col delta_col): Z_w with the wrong sign (the planted bug)."""
    return prm["mass"] * (prm["gravity"] + prm["Z_w"] * V[2] - prm["Z_col"] * col)


def _flapping_rates_swapped(self, x, uc, dF, dM, prm, Jinv):
    """Eq. (38) with p and q swapped between the two flapping equations (the planted bug)."""
    out = _ORIGINAL_RHS(self, x, uc, dF, dM, prm, Jinv)
    if not self.flapping:
        return out
    p, q = x[9], x[10]
    return ca.vertcat(out[0:12], out[12] + q - p, out[13] + p - q)


_ORIGINAL_RHS = HeliModel._rhs


@pytest.mark.parametrize("name", ["jiang", "coupled"])
@pytest.mark.parametrize(
    "target, bug",
    [("_rotational", _rotational_gyro_sign_flipped), ("_thrust", _thrust_z_w_sign_flipped)],
    ids=["gyroscopic_sign", "Z_w_sign"],
)
def test_oracle_detects_planted_sign_errors(request, monkeypatch, name, target, bug):
    """The comparison above has teeth: with the gyroscopic sign of Eq. (11) or the sign of
    Z_w in the thrust map flipped (monkeypatched into workbench.model), the same
    comparison fails by orders of magnitude (measured: 0.19 .. 0.28 relative for the
    gyroscopic sign, 0.43 .. 0.48 for Z_w, against the 1e-12 tolerance)."""
    af = _airframe(request, name)
    oracle = NumpyHelicopter.from_airframe(af, flapping=True)
    assert model_mismatch(HeliModel(af, flapping=True), oracle) <= RTOL  # intact model passes
    monkeypatch.setattr(wm, target, bug)
    err = model_mismatch(HeliModel(af, flapping=True), oracle)
    assert err > 1e6 * RTOL, err
    if target == "_thrust":
        V = np.array([0.0, 0.0, 2.0])
        assert abs(float(HeliModel(af).thrust(V, 0.0)) - oracle.thrust(V, 0.0)) > 1.0


def test_oracle_detects_planted_flapping_and_inertia_errors(coupled_airframe, monkeypatch):
    """Two more planted errors caught by the same comparison: p and q swapped in Eq. (38);
    and J_xz entering J with the wrong sign in the parametric model (unpack_parameters),
    which only an airframe with J_xz != 0 (the coupled one) can reveal."""
    af = coupled_airframe
    oracle = NumpyHelicopter.from_airframe(af, flapping=True)
    with monkeypatch.context() as mp:
        mp.setattr(HeliModel, "_rhs", _flapping_rates_swapped)
        assert model_mismatch(HeliModel(af, flapping=True), oracle) > 1e6 * RTOL

    original = wm.unpack_parameters

    def jxz_sign_flipped(p):
        out = original(p)
        J = out["J"]
        out["J"] = ca.vertcat(ca.horzcat(J[0, 0], 0, -J[0, 2]), ca.horzcat(0, J[1, 1], 0),
                              ca.horzcat(-J[2, 0], 0, J[2, 2]))
        return out

    X, U, F, M = random_cases(21, 14, n=60)
    DF, DM = accelerations(oracle, X, F, M)
    want = oracle_rhs(oracle, X, U, F, M)
    p = oracle.parameters(PARAMETER_NAMES)
    assert worst_relative(casadi_rhs(HeliModel(af).dynamics_parametric, X, U, DF, DM, p), want) <= RTOL
    monkeypatch.setattr(wm, "unpack_parameters", jxz_sign_flipped)
    err = worst_relative(casadi_rhs(HeliModel(af).dynamics_parametric, X, U, DF, DM, p), want)
    assert err > 1e6 * RTOL, err
