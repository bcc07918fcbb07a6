"""Tests of workbench.synthesis (nominal gains of Jiang, Lin & Song 2019).

Sources cited per test: the paper's Eqs. (29)-(30) and Secs. 4.1.1 / 4.1.4;
docs/paper-notes.md (facts: #fact-pp-gains, #fact-hinf-gain; misprint 7:
docs/paper-notes.md#item-7; cited below by anchor), analytic results (stated in each test), and slycot as an
independent implementation.

Convention: u = K x, closed loop A + B K.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.errors import DesignError, SynthesisError
from workbench.design.synthesis import (
    GainResult,
    hinf_norm,
    hinf_norm_hamiltonian,
    hinf_state_feedback,
    lqr_lmi,
    lqr_riccati,
    place_poles,
)

# --------------------------------------------------------------------------- plants

I3 = np.eye(3)
# one axis of Eq. (29): the 4-state integrator chain e1' = e2, e2' = e3, e3' = e4, e4' = u
A4 = np.diag(np.ones(3), 1)
B4 = np.array([[0.0], [0.0], [0.0], [1.0]])
BW4 = np.array([[0.0], [1.0], [0.0], [0.0]])  # unmatched disturbance enters e_P2 (Eq. 29, B_Pd)
QW4 = np.diag([100.0, 100.0, 50.0, 30.0])  # Sec. 4.1.4 cost matrix, per axis
CZ4 = np.vstack([QW4, np.zeros((1, 4))])  # z = [Q e; u]  (docs/paper-notes.md#fact-hinf-gain: Q as an output weight)
DZ4 = np.array([[0.0], [0.0], [0.0], [0.0], [1.0]])

# Eq. (29), state order e_P1(3), e_P2(3), e_P3(3), e_P4(3)
A12 = np.kron(A4, I3)
B12 = np.kron(B4, I3)  # B_Pe = [0; 0; 0; I3]
BW12 = np.kron(BW4, I3)  # [0; I3; 0; 0]
CZ12 = np.kron(CZ4, I3)  # [kron(diag(100,100,50,30), I3); 0]
DZ12 = np.kron(DZ4, I3)  # [0; I3]

# Eq. (30): yaw error system
A_PSI = np.array([[0.0, 1.0], [0.0, 0.0]])
B_PSI = np.array([[0.0], [1.0]])

K_PP_AXIS = -np.array([1800.0, 2430.0, 679.0, 50.0])  # Sec. 4.1.1
K_HINF_PRINTED = -np.array([865.0, 1576.4, 654.5, 50.1])  # Sec. 4.1.4 with misprint 7's sign

GAMMA_FIT = 91.124  # measured: best reproduces the printed gain (docs/paper-notes.md#fact-hinf-gain: "gamma ~= 91.1")
GAMMA_OPT = 85.598  # measured: infimum of achievable gamma (docs/paper-notes.md#fact-hinf-gain: "about 85.6")


def axis_gain(K12: np.ndarray) -> np.ndarray:
    """The per-axis gain [k1, k2, k3, k4] of a 3 x 12 gain, after checking K = kron(k, I3)."""
    k = K12[0, [0, 3, 6, 9]]
    np.testing.assert_allclose(K12, np.kron(k[None, :], I3), rtol=0, atol=1e-9 * np.max(np.abs(k)))
    return k


def central_riccati_gain(A, B, Bw, Cz, gamma):
    """Reference central H-inf state feedback (Dz = [0; I], Dz'Cz = 0), independent of the LMI.

    Stabilising solution of A'P + PA + P(gamma^-2 Bw Bw' - B B')P + Cz'Cz = 0, written as a
    CARE with indefinite input weight diag(I, -gamma^2 I) (Doyle-Glover-Khargonekar-Francis
    1989, full-information case); K = -B'P.
    """
    Baug = np.hstack([B, Bw])
    Raug = sla.block_diag(np.eye(B.shape[1]), -(gamma**2) * np.eye(Bw.shape[1]))
    P = sla.solve_continuous_are(A, Baug, Cz.T @ Cz, Raug)
    return -B.T @ P, P


# --------------------------------------------------------------------------- pole placement


def test_pole_placement_reproduces_paper_position_gain_eq29():
    """Sec. 4.1.1: poles (-1, -4, -15, -30) per axis on the 12-state system (29) give
    K_Pe = -[1800 I, 2430 I, 679 I, 50 I] (docs/paper-notes.md#fact-pp-gains).

    Analytic: (s+1)(s+4)(s+15)(s+30) = s^4 + 50 s^3 + 679 s^2 + 2430 s + 1800, and for the
    integrator chain the gain entries are these coefficients, negated.
    """
    np.testing.assert_allclose(np.poly([-1, -4, -15, -30]), [1, 50, 679, 2430, 1800], rtol=1e-14)
    r = place_poles(A12, B12, np.repeat([-1.0, -4.0, -15.0, -30.0], 3))
    assert isinstance(r, GainResult) and r.method == "pole_placement"
    K_paper = np.kron(K_PP_AXIS[None, :], I3)
    # measured: |dK| 5.5e-12 (of 1800), eigenvalues 5.3e-14
    np.testing.assert_allclose(r.K, K_paper, rtol=0, atol=1e-11 * np.max(np.abs(K_paper)))
    np.testing.assert_allclose(np.sort(r.closed_loop_eigenvalues.real), np.repeat([-30, -15, -4, -1.0], 3), atol=1e-11)
    assert r.is_stable and r.info["pole_error"] < 1e-8


def test_pole_placement_reproduces_paper_yaw_gain_eq30():
    """Sec. 4.1.1: poles (-15, -30) on the yaw system (30) give K_psi = -[450, 45].
    Analytic: (s+15)(s+30) = s^2 + 45 s + 450."""
    r = place_poles(A_PSI, B_PSI, [-15.0, -30.0])
    np.testing.assert_allclose(r.K, [[-450.0, -45.0]], rtol=1e-12)  # measured 2.3e-13 on 450
    np.testing.assert_allclose(r.closed_loop_eigenvalues, [-30.0, -15.0], atol=1e-9)


def test_pole_placement_right_half_plane_is_recorded_not_raised():
    """Task spec: RHP poles are placed; the result records them (a verifier flags them).
    Analytic: s^2 - s - 2 = (s - 2)(s + 1) -> K = -[-2, -1] for the double integrator."""
    r = place_poles(A_PSI, B_PSI, [2.0, -1.0])
    np.testing.assert_allclose(r.K, [[2.0, 1.0]], atol=1e-9)
    assert not r.is_stable and r.spectral_abscissa == pytest.approx(2.0)


def test_pole_placement_uncontrollable_raises_synthesis_error():
    """Analytic: B = e1 on the double integrator leaves mode e2 uncontrollable (PBH)."""
    with pytest.raises(SynthesisError, match="placement"):
        place_poles(A_PSI, [[1.0], [0.0]], [-1.0, -2.0])


# --------------------------------------------------------------------------- LQR


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    a=st.floats(-5, 5),
    b=st.floats(0.2, 5).flatmap(lambda v: st.sampled_from([v, -v])),
    q=st.floats(0.1, 100),
    r=st.floats(0.1, 10),
)
def test_lqr_scalar_analytic(a, b, q, r):
    """Analytic scalar LQR: x' = a x + b u, J = int q x^2 + r u^2: 2 a p - b^2 p^2 / r + q = 0,
    stabilising root p = r (a + sqrt(a^2 + b^2 q / r)) / b^2, K = -b p / r."""
    p = r * (a + np.sqrt(a * a + b * b * q / r)) / (b * b)
    K = -b * p / r
    for fn in (lqr_riccati, lqr_lmi):
        res = fn([[a]], [[b]], [[q]], [[r]])
        assert res.K[0, 0] == pytest.approx(K, rel=1e-6), fn.__name__
        assert res.info["P"][0, 0] == pytest.approx(p, rel=1e-6)
        assert res.closed_loop_eigenvalues[0].real < 0


def test_lqr_lmi_equals_riccati_on_chain_and_eq29():
    """Task spec: LQR by LMI equals LQR by Riccati to 1e-6 relative. Plants: one axis of
    Eq. (29) with Q = diag(100,100,50,30)^2, R = 1, and the 12-state Eq. (29) with a
    non-identical per-axis weight and R = diag(1, 2, 3) (still block diagonal)."""
    cases = [
        (A4, B4, QW4 @ QW4, np.eye(1)),
        (A12, B12, np.diag(np.arange(1.0, 13.0) ** 2), np.diag([1.0, 2.0, 3.0])),
    ]
    for A, B, Q, R in cases:
        ric = lqr_riccati(A, B, Q, R)
        lmi = lqr_lmi(A, B, Q, R)
        scale = np.max(np.abs(ric.K))
        np.testing.assert_allclose(lmi.K, ric.K, rtol=0, atol=1e-6 * scale)
        np.testing.assert_allclose(lmi.info["P"], ric.info["P"], rtol=0, atol=1e-6 * np.max(np.abs(ric.info["P"])))
        assert lmi.lmi_residual <= 1e-6 * np.linalg.norm(lmi.info["P"], 2)
        # Clarabel's own verdict on these well-posed problems is "optimal" or, on some CPUs,
        # "optimal_inaccurate"; the answer is trusted on the independent checks above (the
        # Riccati gain to 1e-6, the LMI residual) and the closed-loop eigenvalues
        assert lmi.is_stable and lmi.solver == "CLARABEL" and lmi.solver_status in ("optimal", "optimal_inaccurate")
    # the 12-state problem was split into the three axes
    assert lmi.info["blocks"] == [[0, 3, 6, 9], [1, 4, 7, 10], [2, 5, 8, 11]]


def test_lqr_lmi_coupled_with_cross_term_equals_riccati():
    """Task spec (LMI = Riccati to 1e-6) on a coupled plant with a cross weight N, where no
    block decomposition applies; python-control's lqr (slycot SB02MD) is the reference."""
    rng = np.random.default_rng(7)
    n, m = 5, 2
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    M = rng.normal(size=(n + m, n + m))
    W = M @ M.T + 0.5 * np.eye(n + m)  # [[Q, N], [N', R]] > 0
    Q, N, R = W[:n, :n], W[:n, n:], W[n:, n:]
    ric = lqr_riccati(A, B, Q, R, N)
    lmi = lqr_lmi(A, B, Q, R, N)
    np.testing.assert_allclose(lmi.K, ric.K, rtol=0, atol=1e-6 * np.max(np.abs(ric.K)))
    assert len(lmi.info["blocks"]) == 1


# --------------------------------------------------------------------------- H-inf


def test_hinf_lmi_reproduces_printed_gain_sec414():
    """Sec. 4.1.4 + docs/paper-notes.md#fact-hinf-gain and #item-7: the central H-inf state feedback of the
    12-state Eq. (29) with Bw = [0; I3; 0; 0], z = [Q e; u], Q = kron(diag(100,100,50,30), I3),
    R = 1, at gamma ~= 91.1 reproduces K = -[865, 1576.4, 654.5, 50.1] per axis (the
    paper prints positive entries; those are unstable).

    Measured: gamma = 91.124 gives a worst entry error of 0.026 %; gamma = 91.1 exactly gives
    0.42 %. The required 0.5 % holds at 91.124; NOTES' "about 0.1 %" is asserted too."""
    r = hinf_state_feedback(A12, B12, BW12, CZ12, DZ12, gamma=GAMMA_FIT)
    k = axis_gain(r.K)
    rel = np.abs(k / K_HINF_PRINTED - 1)
    assert np.all(rel < 5e-3), rel
    assert np.all(rel < 1e-3), rel
    # the printed cross-axis entries (~1e-7 .. 4e-6) are solver noise: ours are zero
    assert np.max(np.abs(r.K - np.kron(k[None, :], I3))) < 1e-9
    # certificate and independent checks
    assert r.gamma == GAMMA_FIT and r.achieved_hinf_norm <= GAMMA_FIT
    assert r.info["lmi_residual_rel"] <= 1e-6
    assert r.info["x_min_eig"] > 0 and r.is_stable
    # misprint 7: the printed (positive) entries destabilise the chain
    assert np.max(np.linalg.eigvals(A4 + B4 @ (-K_HINF_PRINTED)[None, :]).real) > 0
    # gamma = 91.1 itself is within the required 0.5 %
    r911 = hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=91.1)
    assert np.all(np.abs(r911.K[0] / K_HINF_PRINTED - 1) < 5e-3)


@pytest.mark.parametrize("gamma", [85.7, 88.0, GAMMA_FIT, 100.0, 300.0])
def test_hinf_lmi_fixed_gamma_is_central_riccati_gain(gamma):
    """The maximal-trace(X) LMI solution is the central H-inf controller: compare with the
    stabilising solution of A'P + PA + P(gamma^-2 Bw Bw' - B B')P + Cz'Cz = 0, K = -B'P
    (scipy CARE with indefinite weight, see central_riccati_gain), for one axis of Eq. (29)."""
    K_ref, P_ref = central_riccati_gain(A4, B4, BW4, CZ4, gamma)
    r = hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=gamma)
    np.testing.assert_allclose(r.K, K_ref, rtol=1e-5)
    np.testing.assert_allclose(r.info["P"], P_ref, rtol=1e-4, atol=1e-6 * np.max(np.abs(P_ref)))
    assert r.info["central_riccati_residual_rel"] < 1e-8
    # independent bound check (slycot ab13dd): the central controller achieves < gamma
    assert r.achieved_hinf_norm < gamma


def test_hinf_min_gamma_reaches_optimum():
    """docs/paper-notes.md#fact-hinf-gain: the optimal gamma is about 85.6. Reference: bisection on the
    existence of a stabilising PSD central Riccati solution (independent of the LMI).
    Task spec: LMI optimum within 1 % of it; achieved norm (independent) within 1 % of the
    LMI gamma."""

    def admissible(g):
        try:
            K, P = central_riccati_gain(A4, B4, BW4, CZ4, g)
        except (np.linalg.LinAlgError, ValueError):
            return False
        return np.linalg.eigvalsh(P)[0] > 0 and np.max(np.linalg.eigvals(A4 + B4 @ K).real) < 0

    lo, hi = 50.0, 100.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if admissible(mid) else (mid, hi)
    assert hi == pytest.approx(GAMMA_OPT, abs=1e-3)

    r = hinf_state_feedback(A4, B4, BW4, CZ4, DZ4)
    assert r.info["gamma_min"] == pytest.approx(hi, rel=1e-4)
    assert r.info["gamma_min"] == pytest.approx(85.6, abs=0.05)  # "about 85.6", printed digit
    assert r.gamma == pytest.approx(r.info["backoff"] * r.info["gamma_min"])
    assert r.achieved_hinf_norm == pytest.approx(r.info["gamma_min"], rel=1e-2)
    assert r.achieved_hinf_norm == pytest.approx(r.gamma, rel=1e-2)
    # minimising gamma drives the gain towards infinity (docs/paper-notes.md#fact-hinf-gain): far above the printed one
    assert np.all(np.abs(r.K[0]) > np.abs(K_HINF_PRINTED))


def test_hinf_12_state_decomposed_equals_full_lmi():
    """Sec. 4.1.4 uses the full 12-state Eq. (29); the problem is three decoupled axes, so
    solving per axis (decompose=True, default) and the full 12-state LMI must agree, and
    both must equal the per-axis gain."""
    full = hinf_state_feedback(A12, B12, BW12, CZ12, DZ12, gamma=GAMMA_FIT, decompose=False)
    dec = hinf_state_feedback(A12, B12, BW12, CZ12, DZ12, gamma=GAMMA_FIT)
    ax = hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=GAMMA_FIT)
    assert len(full.info["blocks"]) == 1 and len(dec.info["blocks"]) == 3
    np.testing.assert_allclose(full.K, dec.K, rtol=0, atol=1e-5 * np.max(np.abs(dec.K)))
    np.testing.assert_allclose(axis_gain(dec.K), ax.K[0], rtol=1e-9)
    assert full.achieved_hinf_norm == pytest.approx(ax.achieved_hinf_norm, rel=1e-6)


def test_hinf_infeasible_gamma_raises_with_status():
    """Task spec: gamma far below the optimum (10 << 85.6) is infeasible -> SynthesisError
    naming the solver status and a hint."""
    with pytest.raises(SynthesisError, match="infeasible") as exc:
        hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=10.0)
    assert exc.value.status == "infeasible" and exc.value.solver == "CLARABEL"
    assert "increase gamma" in str(exc.value)


def test_hinf_just_below_optimum_raises():
    """Just below the optimum (85.0 < 85.598) the LMI is infeasible; whatever the solver
    reports (failure, infeasible, inaccurate), a SynthesisError must come out."""
    with pytest.raises(SynthesisError, match="gamma"):
        hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=85.0)


def test_unconverged_solver_raises_with_status():
    """Task spec: a solver that stops early (iteration limit) -> SynthesisError with the
    solver name and its status, for both LMI syntheses."""
    for call in (
        lambda: hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=100.0, solver_options={"max_iter": 3}),
        lambda: lqr_lmi(A4, B4, QW4 @ QW4, np.eye(1), solver_options={"max_iter": 3}),
    ):
        with pytest.raises(SynthesisError, match="user_limit") as exc:
            call()
        assert exc.value.solver == "CLARABEL" and "max_iter" in exc.value.hint


def test_independent_norm_check_is_enforced(monkeypatch):
    """Task spec ("never trust the solver's optimal"): if the independent closed-loop norm
    exceeded gamma, the synthesis must raise naming the check and the number, even though
    the solver reported optimal. The norm routine is replaced by one returning 2 gamma."""
    import workbench.design.synthesis.hinf as hinf_mod

    monkeypatch.setattr(hinf_mod, "hinf_norm", lambda *a, **k: 200.0)
    with pytest.raises(SynthesisError, match=r"achieved \|\|T_zw\|\|_inf <= gamma.*200") as exc:
        hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=100.0)
    assert exc.value.status == "optimal" and exc.value.value == 200.0


def test_not_stabilisable_raises():
    """Analytic (PBH): x1' = x1 (unstable) with no input, x2' = u. No gain stabilises it:
    every synthesis must raise SynthesisError."""
    A = np.array([[1.0, 0.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    Q, R = np.eye(2), np.eye(1)
    for call in (
        lambda: lqr_riccati(A, B, Q, R),
        lambda: lqr_lmi(A, B, Q, R),
        lambda: hinf_state_feedback(A, B, np.eye(2), np.vstack([np.eye(2), np.zeros((1, 2))]),
                                    np.array([[0.0], [0.0], [1.0]]), gamma=10.0),
    ):
        with pytest.raises(SynthesisError, match="not stabilisable"):
            call()


def test_wrong_shapes_raise_design_error():
    """Task spec: wrong shapes -> DesignError stating expected vs found."""
    with pytest.raises(DesignError, match="B must have n = 12 rows like A, found 4"):
        place_poles(A12, B4, np.arange(1.0, 13.0))
    with pytest.raises(DesignError, match="poles must have n = 4 entries"):
        place_poles(A4, B4, [-1.0, -2.0])
    with pytest.raises(DesignError, match="A must be square"):
        lqr_riccati(np.zeros((4, 3)), B4, np.eye(4), np.eye(1))
    with pytest.raises(DesignError, match="Q must have n = 4 rows"):
        lqr_lmi(A4, B4, np.eye(3), np.eye(1))
    with pytest.raises(DesignError, match="R must be positive definite"):
        lqr_riccati(A4, B4, np.eye(4), np.zeros((1, 1)))
    with pytest.raises(DesignError, match="Bw must have n = 12 rows like A, found 4"):
        hinf_state_feedback(A12, B12, BW4, CZ12, DZ12, gamma=100.0)
    with pytest.raises(DesignError, match="Dz must have nz = 15 rows like Cz, found 5"):
        hinf_state_feedback(A12, B12, BW12, CZ12, DZ4, gamma=100.0)
    with pytest.raises(DesignError, match="Dz must have full column rank"):
        hinf_state_feedback(A4, B4, BW4, CZ4, np.zeros((5, 1)), gamma=100.0)
    with pytest.raises(DesignError, match="2-D"):
        place_poles(A_PSI, [0.0, 1.0], [-1.0, -2.0])


# --------------------------------------------------------------------------- H-inf norm


@pytest.mark.parametrize("method", ["auto", "slycot", "hamiltonian"])
def test_hinf_norm_analytic(method):
    """Analytic: ||1/(s + a)||_inf = 1/a (peak at w = 0); for w0^2/(s^2 + 2 z w0 s + w0^2)
    with z < 1/sqrt(2) the peak is 1/(2 z sqrt(1 - z^2)); an unstable system has infinite
    H-inf norm."""
    for a in (0.1, 1.0, 30.0):
        assert hinf_norm([[-a]], [[1.0]], [[1.0]], [[0.0]], method=method) == pytest.approx(1 / a, rel=1e-8)
    for z in (0.3, 0.05, 1e-3):
        w0 = 10.0
        A = np.array([[0.0, 1.0], [-w0**2, -2 * z * w0]])
        B = np.array([[0.0], [w0**2]])
        C = np.array([[1.0, 0.0]])
        expect = 1 / (2 * z * np.sqrt(1 - z * z))
        assert hinf_norm(A, B, C, method=method) == pytest.approx(expect, rel=1e-8)
    assert hinf_norm([[1.0]], [[1.0]], [[1.0]], [[0.0]], method=method) == float("inf")


def test_hinf_norm_hamiltonian_matches_slycot():
    """The Hamiltonian iteration written here against slycot AB13DD (via control.linfnorm)
    on 30 seeded random stable systems, with and without feedthrough."""
    rng = np.random.default_rng(2019)
    for _ in range(30):
        n, m, p = rng.integers(1, 8), rng.integers(1, 4), rng.integers(1, 4)
        A = rng.normal(size=(n, n))
        A -= (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.01, 2.0)) * np.eye(n)
        B, C = rng.normal(size=(n, m)), rng.normal(size=(p, n))
        D = rng.normal(size=(p, m)) * rng.integers(0, 2)
        ref = hinf_norm(A, B, C, D, method="slycot")
        assert hinf_norm_hamiltonian(A, B, C, D) == pytest.approx(ref, rel=1e-8)


def test_hinf_norm_of_paper_closed_loop_matches_slycot():
    """Sec. 4.1.4 closed loop (A + B K, Bw, Cz + Dz K) at the printed gain: the Hamiltonian
    iteration and slycot agree; the printed gain achieves a norm below gamma = 91.124."""
    K = K_HINF_PRINTED[None, :]
    args = (A4 + B4 @ K, BW4, CZ4 + DZ4 @ K, np.zeros((5, 1)))
    a = hinf_norm(*args, method="slycot")
    b = hinf_norm(*args, method="hamiltonian")
    assert a == pytest.approx(b, rel=1e-8)
    assert a < GAMMA_FIT


# --------------------------------------------------------------------------- result object


def test_gain_result_is_immutable_and_serialisable():
    """Task spec: GainResult is a frozen dataclass; to_dict is JSON-friendly."""
    r = hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=100.0)
    with pytest.raises(Exception):
        r.gamma = 1.0  # frozen
    with pytest.raises(ValueError):
        r.K[0, 0] = 0.0  # read-only array
    d = json.loads(json.dumps(r.to_dict()))
    assert d["method"] == "hinf_lmi" and len(d["K"][0]) == 4
    assert {"X", "P", "passes", "time_s"} <= set(d["info"])


def test_hinf_axis_without_disturbance_gets_lqr_gain():
    """Analytic: with Bw = 0 the H-inf Riccati equation loses its gamma term and becomes the
    LQR equation with Q = Cz'Cz, R = Dz'Dz, so the central gain is the LQR gain for any gamma.
    Plant: two axes of Eq. (29), disturbance (Bw = e_P2) on the first only."""
    I2 = np.eye(2)
    A8, B8 = np.kron(A4, I2), np.kron(B4, I2)
    Bw8 = np.kron(BW4, np.array([[1.0], [0.0]]))
    Cz8, Dz8 = np.kron(CZ4, I2), np.kron(DZ4, I2)
    r = hinf_state_feedback(A8, B8, Bw8, Cz8, Dz8, gamma=GAMMA_FIT)
    assert len(r.info["blocks"]) == 2
    ax = hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=GAMMA_FIT)
    lq = lqr_riccati(A4, B4, QW4 @ QW4, np.eye(1))
    np.testing.assert_allclose(r.K[0, 0::2], ax.K[0], rtol=1e-7)
    np.testing.assert_allclose(r.K[1, 1::2], lq.K[0], rtol=1e-6)
    assert np.all(r.K[0, 1::2] == 0) and np.all(r.K[1, 0::2] == 0)


def test_lqr_riccati_accurate_on_stiff_weights():
    """Regression: the 12-state chain with Q = kron(diag(1e7, 1e7, 1e6, 1e4), I3) (the
    lqr_output_ism design). Analytic per-axis check: for the chain 1/s^4 with diagonal Q
    and R = 1, k1 = sqrt(q1) = sqrt(1e7) (the constant term of the closed-loop polynomial
    is |det| of the Hamiltonian's stable factor: k1^2 = q1)."""
    A = np.kron(np.diag([1.0, 1, 1], 1), np.eye(3))
    B = np.kron(np.array([[0], [0], [0], [1.0]]), np.eye(3))
    Q = np.kron(np.diag([1e7, 1e7, 1e6, 1e4]), np.eye(3))
    res = lqr_riccati(A, B, Q, np.eye(3))
    assert res.info["riccati_residual_rel"] < 1e-12
    np.testing.assert_allclose(-res.K[0, 0], np.sqrt(1e7), rtol=1e-10)
