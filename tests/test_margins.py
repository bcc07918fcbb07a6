"""Loop margins at the plant input of a sampled loop (workbench/verification/margins.py).

Oracles: python-control 0.10.2 (``disk_margins``, ``stability_margins``, ``feedback``) on
loops built independently (``control.c2d`` of the plant times the controller); closed forms
(the discrete integrator); the structured singular value of two complex scalars computed
here by D-scaling (exact for two blocks); and the exact sampled-data model of a delay at the
plant input (modified z-transform, built with ``scipy.linalg.expm``), whose spectral radius
must reach 1 at the delay margin.

Bugs planted in margins.py, each caught by these tests: L without its minus sign; the other
loops left open in a loop break; the simultaneous disk margin taken as a loop break's; no
phase crossover at the ends of the band; the lower gain margin as the min of the gains < 1;
the delay's phase distance with the wrong sign, the PM not wrapped, samples = tau * Ts; no
refinement of the disk minimum; the closed loop with I + D; the gain check on the ratio;
a parser that accepts 0; the disk's phase with lo + hi; a stability test at 1.5.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq, minimize_scalar

from workbench.errors import ConfigError
from workbench.verification.checks import Check
from workbench.verification.margins import (
    BrokenLoop, MarginThresholds, closed_loop_matrix, delay_margin, disk_equivalents, disk_margins,
    frequency_grid, loop_margins, loop_transfer, margin_checks, thresholds_from_mapping,
)

pytestmark = pytest.mark.filterwarnings("ignore")


# --------------------------------------------------------------------------- loops
def integral(A, B, h):
    """(e^{A h}, int_0^h e^{A s} ds B) from the exponential of the augmented matrix."""
    n, m = B.shape
    M = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * h)
    return M[:n, :n], M[:n, n:]


def sampled(Ap, Bp, Cp, Ts, K, names):
    """Plant (Ap, Bp, Cp) held by a ZOH, controller u = K(z) y with K = (Ak, Bk, Ck, Dk)."""
    Ak, Bk, Ck, Dk = (np.atleast_2d(np.asarray(M, float)) for M in K)
    Phi, Gam = integral(Ap, Bp, Ts)
    n, nc, m = Ap.shape[0], Ak.shape[0], Bp.shape[1]
    A = np.block([[Phi, np.zeros((n, nc))], [Bk @ Cp, Ak]])
    B = np.vstack([Gam, np.zeros((nc, m))])
    return BrokenLoop(A, B, np.hstack([Dk @ Cp, Ck]), np.zeros((m, m)), Ts, names)


def static(Kmat):
    Kmat = np.atleast_2d(Kmat)
    return np.zeros((0, 0)), np.zeros((0, Kmat.shape[1])), np.zeros((Kmat.shape[0], 0)), Kmat


def delayed_radius(Ap, Bp, Cp, Ts, K, tau):
    """Spectral radius of the loop with a delay tau = (d + f) Ts at the plant input, exact for
    the ZOH: x+ = Phi x + Gamma1 a_{k-d-1} + Gamma0 a_{k-d} (modified z-transform)."""
    Ak, Bk, Ck, Dk = (np.atleast_2d(np.asarray(M, float)) for M in K)
    d = int(math.floor(tau / Ts + 1e-12))
    f = tau / Ts - d
    Phi, _ = integral(Ap, Bp, Ts)
    E, G0 = integral(Ap, Bp, (1 - f) * Ts)
    Gamma0, Gamma1 = G0, E @ integral(Ap, Bp, f * Ts)[1]
    n, nc, m = Ap.shape[0], Ak.shape[0], Bp.shape[1]
    N = n + nc + m * (d + 1)  # state: x, controller, u_{k-1} ... u_{k-d-1}
    U = np.hstack([Dk @ Cp, Ck, np.zeros((m, m * (d + 1)))])  # u_k from the state

    def past(j):  # the row block giving a_{k-j} = u_{k-j}
        if j == 0:
            return U
        S = np.zeros((m, N))
        S[:, n + nc + m * (j - 1): n + nc + m * j] = np.eye(m)
        return S

    T = np.zeros((N, N))
    T[:n] = np.hstack([Phi, np.zeros((n, N - n))]) + Gamma0 @ past(d) + Gamma1 @ past(d + 1)
    T[n:n + nc] = np.hstack([Bk @ Cp, Ak, np.zeros((nc, m * (d + 1)))])
    T[n + nc:n + nc + m] = U
    for j in range(1, d + 1):
        T[n + nc + m * j:n + nc + m * (j + 1)] = past(j)
    return float(np.max(np.abs(np.linalg.eigvals(T))))


#: 1/(s(s+1)) in state space (position, velocity), measured position
P1 = (np.array([[0.0, 1.0], [0.0, -1.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))


def lead(Ts, k=2.0):
    """A discrete lead k (z - 0.8) / (z - 0.4), u = -lead * y: (Ak, Bk, Ck, Dk)."""
    return np.array([[0.4]]), np.array([[1.0]]), np.array([[0.4 * k]]), np.array([[-k]])  # -k - 0.4 k / (z - 0.4)


def two_axis(g=20.0):
    """Two coupled 1/(s(s+1)) axes under a state-feedback PD; Ts = 0.05 s, delay margin ~3 samples."""
    Ap = np.array([[0, 1, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1], [0, 0, 0, -1.0]])
    Bp = np.array([[0, 0], [1, 0.3], [0, 0], [-0.2, 1]])
    return Ap, Bp, np.eye(4), 0.05, static(-np.array([[g, 5, 0, 0], [0, 0, 0.8 * g, 4]]))


def satellite(Ts=0.01, a=10.0):
    """Doyle's spinning satellite, P = [[s - a^2, a (s + 1)], [-a (s + 1), s - a^2]] / (s^2 + a^2), K = I."""
    Ap, Bp, Cp = np.array([[0, a], [-a, 0.0]]), np.eye(2), np.array([[1, a], [-a, 1.0]])
    return Ap, Bp, Cp, Ts, static(-np.eye(2))


def pc_disk_margin(L, Ts, skew=0.0, n=4001):
    """python-control's disk margin on its own: a log grid, then a linear grid of 2001 points
    between the neighbours of the grid minimum (independent of the refinement in margins.py)."""
    w = np.logspace(-3, math.log10(math.pi / Ts), n)
    i = int(np.argmin(control.disk_margins(L, w, skew=skew, returnall=True)[0]))
    fine = np.linspace(w[max(i - 1, 0)], w[min(i + 1, n - 1)], 2001)
    return control.disk_margins(L, fine, skew=skew)


def reference_L(Ap, Bp, Cp, Ts, K):
    """L = -K(z) P(z) built by python-control from c2d (independent of BrokenLoop)."""
    P = control.c2d(control.ss(Ap, Bp, Cp, 0), Ts, method="zoh")
    Kss = control.ss(*K, Ts) if np.size(K[0]) else control.ss([], [], [], K[3], Ts)
    return -(Kss * P)


# --------------------------------------------------------------------------- transfer, closed loop
def test_loop_transfer_sign_and_closed_loop():
    """Source: the definition L = -(C (zI - A)^-1 B + D) and python-control's negative-feedback
    convention: the poles of feedback(L, I) are the eigenvalues of A + B (I - D)^-1 C."""
    A = np.array([[0.9, 0.1], [0.0, 0.7]])
    B, C, D = np.array([[1.0], [0.5]]), np.array([[-0.3, 0.2]]), np.array([[0.25]])
    loop = BrokenLoop(A, B, C, D, 0.1, ("col",))
    L = loop_transfer(loop)
    z = np.exp(0.7j)
    assert L.dt == 0.1
    assert L(z) == pytest.approx(-(C @ np.linalg.solve(z * np.eye(2) - A, B) + D)[0, 0], abs=1e-13)
    poles = np.sort_complex(control.feedback(L, 1).poles())
    assert np.allclose(poles, np.sort_complex(np.linalg.eigvals(closed_loop_matrix(loop))), atol=1e-10)
    g = frequency_grid(0.1)
    assert g[0] == pytest.approx(1e-3) and g[-1] == pytest.approx(math.pi / 0.1)


# --------------------------------------------------------------------------- disk margins
def test_disk_margin_siso_agrees_with_python_control_and_the_formula():
    """Source: python-control's disk_margins on L = -K P built from c2d, on its own grid, and
    the balanced (skew 0) disk margin alpha = 1 / max |S - 1/2| = 2 / max |(1 - L) / (1 + L)|;
    loop: 1/(s(s+1)) under a discrete lead at Ts = 0.1 s."""
    Ts = 0.1
    loop = sampled(*P1, Ts, lead(Ts), ("col",))
    Lref = reference_L(*P1, Ts, lead(Ts))
    alpha_pc = pc_disk_margin(Lref, Ts)[0]
    dense = np.linspace(1e-3, math.pi / Ts, 200001)
    Lw = Lref(np.exp(1j * dense * Ts))
    alpha_formula = 2 / np.max(np.abs((1 - Lw) / (1 + Lw)))
    dm = disk_margins(loop)
    assert dm.stable
    assert dm.loops[0].alpha == pytest.approx(alpha_pc, rel=1e-6)
    assert dm.loops[0].alpha == pytest.approx(alpha_formula, rel=1e-6)
    assert dm.simultaneous.alpha == pytest.approx(dm.loops[0].alpha, rel=1e-9)  # one input
    w = dm.loops[0].frequency
    assert 2 / abs((1 - Lref(np.exp(1j * w * Ts))) / (1 + Lref(np.exp(1j * w * Ts)))) == pytest.approx(dm.loops[0].alpha, rel=1e-9)


def test_disk_margin_minimum_is_refined_between_grid_points():
    """Source: python-control's disk margin (its own grid, refined) on the lead loop; from a
    grid of 5 points per decade margins.py must still find it (rel 1e-7) by refining the
    grid minimum between its neighbours."""
    Ts = 0.1
    coarse = frequency_grid(Ts, per_decade=5)
    d = disk_margins(sampled(*P1, Ts, lead(Ts), ("col",)), omega=coarse).loops[0]
    assert d.alpha == pytest.approx(pc_disk_margin(reference_L(*P1, Ts, lead(Ts)), Ts)[0], rel=1e-7)
    assert not np.any(np.isclose(coarse, d.frequency, rtol=1e-3))  # found off the grid


def test_disk_equivalents_closed_form_and_skew():
    """Source: Seiler, Packard & Gahinet's balanced disk (skew 0): gains in
    [(1 - a/2)/(1 + a/2), (1 + a/2)/(1 - a/2)] and phase 2 atan(a/2); alpha = 2/3 is the disk
    of +-6.02 dB and +-36.87 deg. For skew 1 the gain margin in dB and phase agree with
    python-control's DGM and DPM."""
    for a in (0.1, 0.5, 2 / 3, 1.2, 1.9):
        lo, hi, ph = disk_equivalents(a)
        assert lo == pytest.approx((1 - a / 2) / (1 + a / 2)) and hi == pytest.approx(1 / lo)
        assert ph == pytest.approx(math.degrees(2 * math.atan(a / 2)))
    lo, hi, ph = disk_equivalents(2 / 3)
    assert (lo, hi) == pytest.approx((0.5, 2.0)) and ph == pytest.approx(36.8699, abs=1e-4)
    Ts = 0.1
    loop = sampled(*P1, Ts, lead(Ts), ("col",))
    d = disk_margins(loop, skew=1.0).loops[0]
    alpha, dgm, dpm = pc_disk_margin(reference_L(*P1, Ts, lead(Ts)), Ts, skew=1.0)
    assert d.alpha == pytest.approx(alpha, rel=1e-5)
    assert min(-d.gain_lower_db, d.gain_upper_db) == pytest.approx(dgm, rel=1e-4)
    assert d.phase_deg == pytest.approx(dpm, rel=1e-4)


def _mu_two_blocks(M):
    """mu of M for two complex scalar blocks: min over d of sigma_max(diag(d, 1) M diag(1/d, 1))."""
    f = lambda t: np.linalg.svd(np.diag([math.exp(t), 1]) @ M @ np.diag([math.exp(-t), 1]), compute_uv=False)[0]
    return minimize_scalar(f, bounds=(-12, 12), method="bounded", options={"xatol": 1e-12}).fun


def test_satellite_loop_at_a_time_is_huge_simultaneous_is_tiny():
    """Source: Doyle's spinning satellite (a = 10, K = I), the textbook case where each loop
    alone has large margins (1/s in continuous time) but simultaneous variations of both
    inputs break it; sampled at Ts = 0.01 s. Oracles: python-control's disk_margins on its
    own grid, the per-break loop from control.feedback, and mu of S - I/2 by D-scaling at the
    reported frequency (exact for two blocks)."""
    plant = satellite()
    loop = sampled(*plant, ("lon", "lat"))
    dm, lm = disk_margins(loop), loop_margins(loop)
    for d, b in zip(dm.loops, lm):
        assert d.alpha > 1.7 and b.gain_margin_db > 40 and b.phase_margin_deg > 80
    assert dm.simultaneous.alpha < 0.11
    Lref = reference_L(*plant)
    assert dm.simultaneous.alpha == pytest.approx(pc_disk_margin(Lref, 0.01)[0], rel=1e-6)
    w = dm.simultaneous.frequency
    Lw = Lref(np.exp(1j * w * 0.01))
    S = np.linalg.inv(np.eye(2) + Lw)
    assert 1 / _mu_two_blocks(S - np.eye(2) / 2) == pytest.approx(dm.simultaneous.alpha, rel=1e-6)
    # the loop of input 0 with input 1 closed, as python-control closes it
    F = control.feedback(Lref, control.ss([], [], [], np.diag([0.0, 1.0]), 0.01))
    z = np.exp(1j * np.array([0.3, 1.0, 20.0]) * 0.01)
    from workbench.verification.margins import _broken_at  # noqa: PLC0415 (the helper under test)
    assert np.allclose(_broken_at(loop, [0])(z), F(z)[0, 0], atol=1e-12)


# --------------------------------------------------------------------------- classical margins
@pytest.mark.parametrize("kTs", [0.5, 1.0, 1.5])
def test_discrete_integrator_margins_in_closed_form(kTs):
    """Source: L(z) = k Ts / (z - 1) (plant x+ = x + Ts a, controller u = -k x), derived here:
    the closed-loop pole is 1 - k Ts, so GM = 2 / (k Ts) at the Nyquist frequency (L(-1) =
    -k Ts / 2); |e^{j th} - 1| = 2 sin(th / 2) gives the crossover th_c = 2 asin(k Ts / 2) and
    arg L = -pi/2 - th_c/2, so PM = pi/2 - asin(k Ts / 2) and the delay margin is PM / th_c
    samples (exactly 1 sample for k Ts = 1: z^-1 / (z - 1) closes on z^2 - z + 1, |z| = 1).
    python-control 0.10.2's stability_margins misses the phase crossover at z = -1 (it returns
    no gain margin here); margins.py adds the ends of the band itself."""
    Ts = 0.01
    loop = BrokenLoop(np.eye(1), np.array([[Ts]]), np.array([[-kTs / Ts]]), np.zeros((1, 1)), Ts, ("col",))
    b = loop_margins(loop)[0]
    th = 2 * math.asin(kTs / 2)
    pm = math.pi / 2 - math.asin(kTs / 2)
    assert b.gain_upper == pytest.approx(2 / kTs, rel=1e-9) and b.gain_lower == 0.0
    assert b.gain_margin_db == pytest.approx(20 * math.log10(2 / kTs), rel=1e-9)
    assert b.phase_crossover == pytest.approx(math.pi / Ts)
    assert b.phase_margin_deg == pytest.approx(math.degrees(pm), rel=1e-7)
    assert b.crossover == pytest.approx(th / Ts, rel=1e-7)
    assert b.delay_margin_samples == pytest.approx(pm / th, rel=1e-7)
    dl = delay_margin(loop)
    assert dl.samples == pytest.approx(pm / th, rel=1e-9) and dl.frequency == pytest.approx(th / Ts, rel=1e-9)
    gm, pm_pc, _, _, wgc, _ = control.stability_margins(loop_transfer(loop), returnall=True)
    assert b.phase_margin_deg == pytest.approx(float(np.atleast_1d(pm_pc)[0]), rel=1e-9)


def test_margins_against_stability_margins_and_the_closed_loop_edge():
    """Source: python-control's stability_margins on L built from c2d (1/(s(s+1)) under a lead,
    Ts = 0.1 s; and the conditionally stable K (s+1)^2 / s^3, K = 2, Ts = 0.02 s, whose
    gain can neither rise nor fall much), and the closed loop itself: scaled by the upper or
    lower gain margin, a -> g u, its spectral radius is 1."""
    Ts = 0.1
    loop = sampled(*P1, Ts, lead(Ts), ("col",))
    gm, pm, _, wpc, wgc, _ = control.stability_margins(reference_L(*P1, Ts, lead(Ts)))
    b = loop_margins(loop)[0]
    assert b.gain_upper == pytest.approx(gm, rel=1e-6) and b.phase_crossover == pytest.approx(wpc, rel=1e-6)
    assert b.phase_margin_deg == pytest.approx(pm, rel=1e-6) and b.crossover == pytest.approx(wgc, rel=1e-6)
    # conditionally stable: (s + 1)^2 / s^3 in controllable form, u = -2 y
    Ap = np.array([[0, 1, 0], [0, 0, 1], [0, 0, 0.0]])
    Bp, Cp = np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 2.0, 1.0]])
    Ts = 0.02
    loop = sampled(Ap, Bp, Cp, Ts, static([[-2.0]]), ("col",))
    b = loop_margins(loop)[0]
    gms = np.atleast_1d(control.stability_margins(reference_L(Ap, Bp, Cp, Ts, static([[-2.0]])), returnall=True)[0])
    assert 0 < b.gain_lower < 1 < b.gain_upper
    # python-control's value is off by 1.3e-7 relative here (its closed loop at that gain
    # has spectral radius 1 - 5e-10); ours, refined on the frequency response, puts it at
    # 1 to 1e-12 (checked just below)
    assert b.gain_lower == pytest.approx(max(g for g in gms if g < 1), rel=1e-6)
    assert b.gain_margin_db == pytest.approx(min(-b.gain_lower_db, b.gain_upper_db))
    for g in (b.gain_lower, b.gain_upper):
        rho = np.max(np.abs(np.linalg.eigvals(loop.A + g * loop.B @ loop.C)))
        assert rho == pytest.approx(1.0, abs=1e-12)


# --------------------------------------------------------------------------- delay margin
def test_delay_margin_whole_samples_is_exact():
    """Source: z^-d is exactly a delay of d samples. The two-axis loop's gain is tuned
    (brentq) so that its delay margin is exactly 2 samples; the exact model with two samples
    of delay on both inputs then has spectral radius 1 (within 1e-9), with one sample < 1."""
    Ap, Bp, Cp, Ts, _ = two_axis()
    radius = lambda g, tau: delayed_radius(Ap, Bp, Cp, Ts, two_axis(g)[4], tau)
    samples = lambda g: delay_margin(sampled(*two_axis(g), ("lon", "lat"))).samples
    g = brentq(lambda g: samples(g) - 2.0, 20.0, 40.0, xtol=1e-13)
    assert samples(g) == pytest.approx(2.0, abs=1e-9)
    assert radius(g, 2 * Ts) == pytest.approx(1.0, abs=1e-9)
    assert radius(g, Ts) < 0.99


@pytest.mark.parametrize("case", ["siso", "mimo"])
def test_delay_margin_puts_the_sampled_data_loop_on_the_edge(case):
    """Source: the exact ZOH model of a delay tau = (d + f) Ts at the plant input (modified
    z-transform): with tau = the delay margin the loop's spectral radius is 1 within 2e-4 (a
    fraction of a sample differs from exp(-j w tau) only through the plant's aliases, small
    for these low-pass plants: 2.4e-6 and 6.4e-5 measured), with tau / 2 it is < 0.99. SISO:
    1/(s(s+1)) under a lead k = 10,
    Ts = 0.1 s; MIMO: the two-axis loop (both inputs delayed), Ts = 0.05 s."""
    if case == "siso":
        Ap, Bp, Cp = P1
        Ts, K, names = 0.1, lead(0.1, 10.0), ("col",)
    else:
        Ap, Bp, Cp, Ts, K = two_axis()
        names = ("lon", "lat")
    dl = delay_margin(sampled(Ap, Bp, Cp, Ts, K, names))
    assert 1.5 < dl.samples < 6 and dl.samples % 1 > 0.05  # a few samples, with a fraction
    assert delayed_radius(Ap, Bp, Cp, Ts, K, dl.seconds) == pytest.approx(1.0, abs=2e-4)
    assert delayed_radius(Ap, Bp, Cp, Ts, K, dl.seconds / 2) < 0.99
    if case == "mimo":  # all inputs delayed at once is worse than any one loop break's margin
        assert dl.seconds < min(b.delay_margin for b in loop_margins(sampled(Ap, Bp, Cp, Ts, K, names)))


# --------------------------------------------------------------------------- thresholds, checks
def _integrator(kTs, Ts=0.01):
    return BrokenLoop(np.eye(1), np.array([[Ts]]), np.array([[-kTs / Ts]]), np.zeros((1, 1)), Ts, ("ped",))


def test_checks_fail_a_3_db_gain_margin_and_pass_a_comfortable_loop():
    """Source: the MIL-F-9490D practice (6 dB, 45 deg) and the integrator's closed form: k Ts
    = 2 / 10^(3/20) gives GM = 3 dB (fails), k Ts = 0.5 gives 12 dB, 75.5 deg, disk margin
    1.2 and 2.6 samples of delay margin (every check passes). Every entry makes a Check."""
    bad = {(c["channel"], c["name"]): c for c in margin_checks(_integrator(2 / 10 ** (3 / 20)), MarginThresholds())}
    assert bad["ped", "gain_margin"]["value"] == pytest.approx(3.0, rel=1e-9)
    assert bad["ped", "gain_margin"]["passed"] is False
    good = margin_checks(_integrator(0.5))
    assert {(c["channel"], c["name"]) for c in good} == {("ped", "disk_margin"), ("all", "disk_margin"), ("ped", "gain_margin"),
                                                         ("ped", "phase_margin"), ("all", "delay_margin")}
    assert all(c["passed"] for c in good), [c for c in good if not c["passed"]]
    for c in good:
        Check(**c)
    byname = {c["name"]: c for c in good}
    assert byname["delay_margin"]["value"] == pytest.approx(0.01 * 1.31812 / 0.50536, rel=1e-4)
    assert "samples" in byname["delay_margin"]["detail"]
    strict = margin_checks(_integrator(0.5), MarginThresholds(delay_margin_samples=3.0, phase_margin_deg=80.0))
    assert {c["name"] for c in strict if not c["passed"]} == {"delay_margin", "phase_margin"}


def test_an_unstable_loop_fails_every_check():
    """Source: the integrator's closed-loop pole 1 - k Ts is just outside the unit circle
    (-1.02) for k Ts = 2.02; every margin is 0 and every check fails."""
    assert disk_margins(_integrator(2.02)).stable is False
    assert delay_margin(_integrator(2.02)).seconds == 0.0
    checks = margin_checks(_integrator(2.02))
    assert checks and not any(c["passed"] for c in checks)
    assert all("unstable" in c["detail"] for c in checks)


def test_threshold_overrides_and_their_errors():
    """Source: the override rules: known keys only, finite reals > 0, disk alpha < 2; the
    error names the place and the key."""
    t = thresholds_from_mapping({"gain_margin_db": 4.5, "delay_margin_samples": 1}, "design.yaml: margins")
    assert t == MarginThresholds(gain_margin_db=4.5, delay_margin_samples=1.0)
    assert thresholds_from_mapping({}, "x") == MarginThresholds()
    assert MarginThresholds().disk_margin_all == pytest.approx(2 / 3)
    for bad, key in [({"gain_margin": 6}, "gain_margin"), ({"phase_margin_deg": 0}, "phase_margin_deg"),
                     ({"gain_margin_db": -1.0}, "gain_margin_db"), ({"gain_margin_db": float("nan")}, "gain_margin_db"),
                     ({"delay_margin_samples": True}, "delay_margin_samples"), ({"phase_margin_deg": "45"}, "phase_margin_deg"),
                     ({"disk_margin_all": 2.0}, "disk_margin_all")]:
        with pytest.raises(ConfigError) as e:
            thresholds_from_mapping(bad, "design.yaml: margins")
        assert e.value.key == key and str(e.value).startswith(f"design.yaml: margins: {key}: ")
    with pytest.raises(ConfigError):
        thresholds_from_mapping([("gain_margin_db", 6)], "x")


def test_pedal_break_of_the_paper_pp_loop_against_a_direct_frequency_response():
    """Source: the SISO loop of one break written out here with numpy (the other three
    loops closed in state space, L = -C_i (zI - A - B_o C_o)^-1 B_i on z = e^{jwTs}): PP's
    pedal break on the paper loop crosses |L| = 1 near 45 rad/s with about 76 deg of phase
    margin, and a common delay of 29 samples destabilises it. (python-control 0.10.2's
    polynomial-based stability_margins reported a crossover at 550 rad/s, where |L| = 0.08,
    and 40 deg: a 30-state loop is beyond its polynomial roots. Planted: that old
    implementation back -> fails.)"""
    import workbench as wb
    from tests.conftest import ROOT
    from workbench.simulation import ClosedLoop, Scenario
    from workbench.simulation.linear import linearize_loop

    d = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml")
    lin = linearize_loop(ClosedLoop(controller=d.controller, airframe=d.airframe, disturbance=Scenario().lumped(d.airframe)))
    loop = BrokenLoop(lin.A, lin.B, lin.C, lin.D, d.sample_time)
    ped = loop_margins(loop)[3]
    A, B, C = lin.A, lin.B, lin.C
    Acl = A + B[:, :3] @ C[:3]

    def L(w):
        z = np.exp(1j * w * d.sample_time)
        return -(C[3] @ np.linalg.solve(z * np.eye(A.shape[0]) - Acl, B[:, 3]))

    assert abs(abs(L(ped.crossover)) - 1.0) < 1e-9
    assert ped.phase_margin_deg == pytest.approx(180.0 + np.degrees(np.angle(L(ped.crossover))), abs=1e-6)
    w = np.logspace(-3, np.log10(np.pi / d.sample_time), 4000)
    mag = np.array([abs(L(x)) for x in w])
    assert np.sum(np.diff(np.sign(mag - 1.0)) != 0) == 1  # one gain crossover
    assert 40 < ped.crossover < 50 and 70 < ped.phase_margin_deg < 80
