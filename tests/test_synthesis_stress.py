"""Stress tests of workbench.design.synthesis: answer right or refuse with the cause.

A generated stress set (seeded): stiff plants (eigenvalues over 6 decades), ill-conditioned
weights (Q, R spanning 12 decades), nearly uncontrollable modes (|w' B| down to 1e-5),
n = 12 with m = 1, and state-rescaled copies (x~ = D x, D over 6 decades). References,
independent of the workbench's code paths:

- LQR: scipy.linalg.solve_continuous_are where it is accurate, and for the nearly
  uncontrollable cases a 40-digit stable invariant subspace of the Hamiltonian (mpmath).
- H-inf: gamma_opt is invariant under a change of state coordinates (a rescaled copy has the
  same minimum gamma), and the achieved norm is slycot's AB13DD (control.linfnorm). The
  paper's chain has gamma_opt = 85.5981080446 (40 digits: docs/paper-notes.md#fact-hinf-gain
  says "about 85.6"; the digits come from bisection on the 40-digit Hamiltonian, below).
- Pole placement: the characteristic polynomial (s + 2)^4 = s^4 + 8 s^3 + 24 s^2 + 32 s + 16.
"""

from __future__ import annotations

import control as ct
import mpmath as mp
import numpy as np
import pytest
import scipy.linalg as sla

from workbench.design.synthesis import (
    hinf_state_feedback,
    lqr_lmi,
    lqr_riccati,
    place_poles,
)
from workbench.design.synthesis.hinf_riccati import hinf_gamma_opt
from workbench.errors import DesignError, SynthesisError


def _rng(seed):
    return np.random.default_rng(seed)


def stiff(s):
    g = _rng(100 + s)
    n, m = 5, 1 + s % 2
    lam = -np.logspace(-3, 3, n) * g.choice([1, -1], n, p=[0.7, 0.3])
    V = np.eye(n) + 0.3 * g.standard_normal((n, n))
    A = V @ (np.diag(lam) + 0.5 * np.triu(g.standard_normal((n, n)), 1)) @ np.linalg.inv(V)
    return A, g.standard_normal((n, m)), np.eye(n), np.eye(m), g.standard_normal((n, 1))


def weights(s):
    g = _rng(200 + s)
    n, m = 4, 2
    A, B = g.standard_normal((n, n)), g.standard_normal((n, m))
    Q = np.diag(np.logspace(0, 12, n)) if s % 2 == 0 else np.eye(n)
    R = [np.eye(m), np.diag([1.0, 1e12]), np.diag([1e-6, 1e6]), 1e-9 * np.eye(m), np.diag([1e3, 1e-9]),
         1e9 * np.eye(m)][s]
    return A, B, Q, R, g.standard_normal((n, 1))


def near_uncontrollable(s):
    """Mode 0.5 (s < 3, unstable) or -0.5 reached through a B entry eps = 1e-3 ... 1e-5."""
    g = _rng(300 + s)
    eps = 10.0 ** (-3 - s % 3)
    V = np.eye(4) + 0.3 * g.standard_normal((4, 4))
    A = V @ np.diag([0.5 if s < 3 else -0.5, -1, -2, -3]) @ np.linalg.inv(V)
    return A, V @ np.array([[eps], [1.0], [1.0], [1.0]]), np.eye(4), np.eye(1), g.standard_normal((4, 1))


def n12_m1(s):
    g = _rng(400 + s)
    return (g.standard_normal((12, 12)) / np.sqrt(12), g.standard_normal((12, 1)), np.eye(12), np.eye(1),
            g.standard_normal((12, 2)))


def rescaled(case, seed):
    """x~ = D x with D over 6 decades: A~ = D A D^-1, B~ = D B, Q~ = D^-1 Q D^-1, Bw~ = D Bw."""
    A, B, Q, R, Bw = case
    d = np.logspace(-3, 3, A.shape[0])[_rng(seed).permutation(A.shape[0])]
    return np.diag(d) @ A @ np.diag(1 / d), d[:, None] * B, Q / d[:, None] / d[None, :], R, d[:, None] * Bw


CASES = {f"stiff{s}": stiff(s) for s in range(6)}
CASES.update({f"weights{s}": weights(s) for s in range(6)})
CASES.update({f"nearunc{s}": near_uncontrollable(s) for s in range(6)})
CASES.update({f"n12m1_{s}": n12_m1(s) for s in range(3)})
BASE = [f"stiff{s}" for s in range(6)] + ["nearunc0", "nearunc1", "nearunc3"]
CASES.update({f"{k}_resc": rescaled(CASES[k], i) for i, k in enumerate(BASE)})


def care_mp(A, B, Q, R, dps=40):
    """Stabilising CARE solution from the stable invariant subspace of the Hamiltonian, in
    `dps`-digit arithmetic (mpmath): the reference where float64 CARE loses digits."""
    mp.mp.dps = dps
    n = A.shape[0]
    Am, Bm, Qm = (mp.matrix(x.tolist()) for x in (A, B, Q))
    G = Bm * mp.inverse(mp.matrix(R.tolist())) * Bm.T  # in 40 digits: the equation is ill-conditioned
    H = mp.matrix(2 * n, 2 * n)
    for i in range(n):
        for j in range(n):
            H[i, j], H[i, n + j], H[n + i, j], H[n + i, n + j] = Am[i, j], -G[i, j], -Qm[i, j], -Am[j, i]
    E, V = mp.eig(H)
    idx = [k for k in range(2 * n) if mp.re(E[k]) < 0]
    U1 = mp.matrix([[V[i, k] for k in idx] for i in range(n)])
    U2 = mp.matrix([[V[n + i, k] for k in idx] for i in range(n)])
    P = U2 * mp.inverse(U1)
    return np.array([[float(mp.re(P[i, j])) for j in range(n)] for i in range(n)])


def lqr_reference(name):
    """40 digits for the 4-state cases (weights, nearly uncontrollable: scipy's CARE is off by
    up to 3e-5 there, measured); scipy's CARE for the rest (residual <= 2e-11, measured)."""
    A, B, Q, R, _ = CASES[name]
    P = care_mp(A, B, Q, R) if A.shape[0] == 4 else sla.solve_continuous_are(A, B, Q, R)
    return -np.linalg.solve(R, B.T @ P)


def rel(K, Kref):
    return float(np.max(np.abs(K - Kref)) / np.max(np.abs(Kref)))


def lqr_tol(name, synth):
    """Relative gain error allowed (measured maxima in brackets). The nearly uncontrollable
    cases are ill-conditioned: a residual of 2e-11 still leaves a gain error of 1.7e-6
    (nearunc2, eps = 1e-5) for any float64 method; the rest is accurate to ~1e-8."""
    if synth is lqr_lmi:
        return 1e-5  # [2.3e-6, n12m1_1]
    return 1e-5 if name.startswith("nearunc") else 1e-8  # [1.7e-6; 4e-9]


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("synth", [lqr_riccati, lqr_lmi], ids=["riccati", "lmi"])
def test_lqr_stress_answers_like_the_reference(name, synth):
    """Every stress case is answered, to a stated tolerance of the reference gain (scipy's
    CARE, or the 40-digit Hamiltonian for the nearly uncontrollable ones); a rescued answer
    carries a note saying how it was obtained."""
    A, B, Q, R, _ = CASES[name]
    res = synth(A, B, Q, R)
    assert rel(res.K, lqr_reference(name)) <= lqr_tol(name, synth)
    assert res.is_stable
    if res.method != synth.__name__:
        assert res.note and "LMI failed" in res.note


def test_lqr_riccati_refuses_hopeless_case_naming_the_cause():
    """nearunc2 (eps = 1e-5) rescaled by D over 6 decades: the residual cannot reach 1e-9;
    the refusal says the relative residual and names the nearly uncontrollable mode."""
    A, B, Q, R, _ = rescaled(CASES["nearunc2"], 8)
    with pytest.raises(SynthesisError, match=r"Riccati residual.*nearly uncontrollable") as exc:
        lqr_riccati(A, B, Q, R)
    assert "design file" in exc.value.hint or "actuation" in exc.value.hint


def test_lqr_riccati_refines_near_uncontrollable_case():
    """nearunc2 (eps = 1e-5): scipy's CARE alone misses the 40-digit reference gain (measured
    3e-5 on one machine, 5e-6 on another: LAPACK's round-off on this case depends on the CPU)
    with a relative residual far above RICCATI_RTOL, which was refused before. Refined, the
    residual is below 1e-9, the gain within 1e-5 of the reference (measured 1.7e-6) and at
    least 2x better than the unrefined one, and the result says so."""
    from workbench.design.synthesis.lqr import RICCATI_RTOL, riccati_residual

    A, B, Q, R, _ = CASES["nearunc2"]
    P = sla.solve_continuous_are(A, B, Q, R)
    Kref = lqr_reference("nearunc2")
    unrefined = rel(-np.linalg.solve(R, B.T @ P), Kref)
    assert riccati_residual(A, B, Q, R, np.zeros(B.shape), P) > 100 * RICCATI_RTOL  # the case needs the refinement
    res = lqr_riccati(A, B, Q, R)
    assert rel(res.K, Kref) <= min(1e-5, unrefined / 2)
    assert res.note and "refined" in res.note and res.info["riccati_residual_rel"] <= 1e-9


def test_lqr_q_not_psd_is_refused_naming_the_eigenvalue():
    """Q = [[1, 2], [2, 1]] has eigenvalues -1 and 3: the cost is unbounded below."""
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    for synth in (lqr_riccati, lqr_lmi):
        with pytest.raises(DesignError, match=r"Q must be positive semidefinite, found eigenvalue -1\b"):
            synth(A, B, [[1.0, 2.0], [2.0, 1.0]], np.eye(1))


def _hinf_plant(name):
    A, B, Q, R, Bw = CASES[name]
    n, m = B.shape
    Cz = np.vstack([np.diag(np.sqrt(np.diag(Q))), np.zeros((m, n))])
    return A, B, Bw, Cz, np.vstack([np.zeros((n, m)), np.eye(m)])


HINF_SLOW = ["stiff1", "stiff2_resc", "weights2", "nearunc0_resc", "n12m1_0", "nearunc3"]


def _linfnorm(A, B, Bw, Cz, Dz, K):
    return ct.linfnorm(ct.ss(A + B @ K, Bw, Cz + Dz @ K, 0))[0]


@pytest.mark.slow
@pytest.mark.parametrize("name", HINF_SLOW)
def test_hinf_stress_min_gamma_is_the_optimum_and_checked(name):
    """Minimum-gamma synthesis on each case: the gain's norm by slycot (AB13DD) is within
    1 % of gamma_min, gamma_min within 1 % of the Riccati bisection (norm_rtol), and a
    rescaled copy has the same gamma_opt (invariance under x~ = D x) to 1e-4 (measured:
    9e-7 stiff0, 8e-6 nearunc0)."""
    plant = _hinf_plant(name)
    res = hinf_state_feedback(*plant)
    g = res.info["gamma_min"]
    assert abs(_linfnorm(*plant, res.K) - g) <= 0.01 * g
    assert abs(g - res.info["gamma_opt_riccati"]) <= 0.01 * g
    if name.endswith("_resc"):
        g0 = hinf_gamma_opt(*_hinf_plant(name[: -len("_resc")]))
        assert res.info["gamma_opt_riccati"] == pytest.approx(g0, rel=1e-4)


@pytest.mark.parametrize("name", ["stiff0_resc", "weights4"])
def test_hinf_rescued_cases(name):
    """stiff0_resc: a stiff plant rescaled; the LMI fails in the given coordinates, the
    answer has a note and the same gamma_opt as the unscaled plant (to 1e-5, measured 9e-7).
    weights4: the LMI's own minimum (1416.6, measured) is 11 % above the true 1270.006 (the
    Riccati gain at 1280 has slycot norm 1279.96): the LMI answer is rejected, not returned."""
    plant = _hinf_plant(name)
    res = hinf_state_feedback(*plant)
    assert res.note is not None
    g = res.info["gamma_min"]
    assert abs(_linfnorm(*plant, res.K) - g) <= 0.01 * g
    if name == "weights4":
        assert g == pytest.approx(1270.006, rel=1e-3)
    else:
        assert res.info["gamma_opt_riccati"] == pytest.approx(hinf_gamma_opt(*_hinf_plant("stiff0")), rel=1e-5)


def test_hinf_near_uncontrollable_unstable_refused_or_right():
    """nearunc1 (unstable mode 0.5 reached through 1e-4): either an answer whose slycot norm
    is within 1 % of its gamma, or a refusal that says what failed."""
    plant = _hinf_plant("nearunc1")
    try:
        res = hinf_state_feedback(*plant)
    except SynthesisError as exc:
        assert exc.check and exc.hint and "design file" in exc.hint
    else:
        assert abs(_linfnorm(*plant, res.K) - res.gamma) <= 0.01 * res.gamma


# the paper's chain (Sec. 4.1.4, one axis of Eq. (29))
A4 = np.diag(np.ones(3), 1)
B4 = np.array([[0.0], [0.0], [0.0], [1.0]])
BW4 = np.array([[0.0], [1.0], [0.0], [0.0]])
CZ4 = np.vstack([np.diag([100.0, 100.0, 50.0, 30.0]), np.zeros((1, 4))])
DZ4 = np.array([[0.0], [0.0], [0.0], [0.0], [1.0]])
GAMMA_OPT_40 = 85.5981080446  # 40-digit Hamiltonian bisection (measured, 12 digits kept)


def test_gamma_opt_of_paper_chain_and_invariance():
    """Riccati bisection: 85.5981080446 to 1e-9 (measured 3e-10); the same for x~ = D x,
    D = diag(1e-3, 1e3, 1, 10)."""
    assert hinf_gamma_opt(A4, B4, BW4, CZ4, DZ4) == pytest.approx(GAMMA_OPT_40, rel=1e-9)
    d = np.array([1e-3, 1e3, 1.0, 10.0])
    g = hinf_gamma_opt(np.diag(d) @ A4 @ np.diag(1 / d), d[:, None] * B4, d[:, None] * BW4, CZ4 / d[None, :], DZ4)
    assert g == pytest.approx(GAMMA_OPT_40, rel=1e-9)


def test_gamma_below_optimum_states_the_minimum():
    """gamma = 10 and 85 (< 85.598): one message naming the minimum achievable gamma."""
    for gamma in (10.0, 85.0):
        with pytest.raises(SynthesisError, match=r"minimum achievable gamma is 85\.598108") as exc:
            hinf_state_feedback(A4, B4, BW4, CZ4, DZ4, gamma=gamma)
        assert "SCS" not in str(exc.value)


def test_repeated_pole_placement_checked_by_characteristic_polynomial():
    """(-2) x 4 on the 4-chain: K = -[16, 32, 24, 8] (coefficients of (s + 2)^4); the
    eigenvalues scatter by ~4e-4 (a 4-fold root of round-off) but the polynomial is exact."""
    res = place_poles(A4, B4, [-2.0] * 4)
    np.testing.assert_allclose(res.K, -np.array([[16.0, 32.0, 24.0, 8.0]]), rtol=1e-12)
    np.testing.assert_allclose(np.poly(A4 + B4 @ res.K), [1, 8, 24, 32, 16], rtol=1e-12)
    assert res.info["pole_error"] > 1e-6  # the old eigenvalue check would have refused


def test_pole_repeated_more_than_rank_b_says_so():
    """Two chains, one pole 8 times, rank(B) = 2: the message names the multiplicity, not
    controllability (the pair is controllable)."""
    with pytest.raises(SynthesisError, match=r"pole -2 requested 8 times, rank\(B\) = 2") as exc:
        place_poles(np.kron(A4, np.eye(2)), np.kron(B4, np.eye(2)), [-2.0] * 8)
    assert "controllab" not in str(exc.value)


def test_gamma_opt_invariant_on_badly_scaled_stiff_copy():
    """A stiff plant (eigenvalues 1e-3 ... 1e3 in modulus, two unstable) and its copy x~ = D x: the same
    gamma_opt (12.408, to 1e-5; measured 4e-15). Without both the balancing and the norm
    certificate of hinf_riccati_central, the CARE test accepted gamma = 8.37 on the copy
    (measured), far below the optimum."""
    g = _rng(100)
    n = 5
    lam = -np.logspace(-3, 3, n) * g.choice([1, -1], n, p=[0.7, 0.3])
    U = np.triu(g.standard_normal((n, n)), 1) * 0.5
    V = np.eye(n) + 0.3 * g.standard_normal((n, n))
    A = V @ (np.diag(lam) + U) @ np.linalg.inv(V)
    B, Bw = g.standard_normal((n, 1)), g.standard_normal((n, 1))
    Cz, Dz = np.vstack([np.eye(n), np.zeros((1, n))]), np.vstack([np.zeros((n, 1)), np.eye(1)])
    d = np.logspace(-3, 3, n)[_rng(0).permutation(n)]
    g0 = hinf_gamma_opt(A, B, Bw, Cz, Dz)
    g1 = hinf_gamma_opt(np.diag(d) @ A @ np.diag(1 / d), d[:, None] * B, d[:, None] * Bw, Cz / d[None, :], Dz)
    assert g0 == pytest.approx(12.408, rel=1e-4)
    assert g1 == pytest.approx(g0, rel=1e-5)
