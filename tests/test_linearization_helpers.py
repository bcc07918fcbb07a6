"""The helpers around the derived feedback linearization (workbench/model/linearization.py).

Source: their docstrings (the contracts the derivation and the finite-difference tests rely
on), checked with hand-made inputs. Written for the survivors of the mutation run of
docs/mutation.md (run F): each test names the mutants it is meant to kill; planted by hand
as well (ranges of the random state, the reference layout, the numeric-zero tolerance).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from workbench import signals as sig
from workbench.model import FeedbackLinearization, HeliModel, load_airframe
from workbench.model.linearization import _is_identically_zero, reference_vector
from tests.conftest import ROOT

AIRFRAME = ROOT / "models" / "jiang2019.yaml"


def _lin():
    return FeedbackLinearization(HeliModel(load_airframe(AIRFRAME), flapping=False))


def test_random_extended_state_covers_its_stated_box():
    """random_extended_state: P in [-10, 10] m, V in [-5, 5] m/s, |phi|, |theta| < 1.2 rad
    (Assumption 6), psi in [-pi, pi], omega in [-2, 2] rad/s, T_m in [0.5, 1.5] m g,
    T_m' in [-0.5, 0.5] m g; 14 entries, a function of the generator alone. 4000 draws
    reach within 1 % of every bound (a uniform's extreme of n draws is 1/n from it)."""
    lin = _lin()
    af = lin.model.airframe
    mg = af.mass * af.gravity
    X = np.array([lin.random_extended_state(np.random.default_rng(k)) for k in range(4000)])
    assert X.shape == (4000, 14)
    lo = np.array([-10] * 3 + [-5] * 3 + [-1.2] * 2 + [-np.pi] + [-2] * 3 + [0.5 * mg, -0.5 * mg])
    hi = np.array([10] * 3 + [5] * 3 + [1.2] * 2 + [np.pi] + [2] * 3 + [1.5 * mg, 0.5 * mg])
    assert np.all(X >= lo) and np.all(X <= hi)
    span = hi - lo
    np.testing.assert_array_less(X.min(0) - lo, 0.01 * span)
    np.testing.assert_array_less(hi - X.max(0), 0.01 * span)
    a = lin.random_extended_state(np.random.default_rng(7))
    np.testing.assert_array_equal(a, lin.random_extended_state(np.random.default_rng(7)))


def test_reference_vector_layout_and_type():
    """``[P_d, P_d', ..., P_d'''']`` row by row (5 x 3), then ``[psi, psi', psi'']``, as
    float64 even for integer input (workbench.signals.REFERENCE order)."""
    P = np.arange(15).reshape(5, 3).tolist()
    ref = reference_vector(P, [100, 101, 102])
    assert ref.dtype == np.float64 and ref.shape == (len(sig.REFERENCE),)
    np.testing.assert_array_equal(ref[:15], np.arange(15.0))
    np.testing.assert_array_equal(ref[sig.REF_YAW], [100.0, 101.0, 102.0])
    assert ref[sig.REFERENCE.index("ref_dx")] == 3.0  # P_d' x is the 4th entry
    np.testing.assert_array_equal(reference_vector(np.arange(15.0), np.zeros(3))[:15], np.arange(15.0))
    # any shape with the right number of entries: a column of yaw derivatives too
    np.testing.assert_array_equal(reference_vector(P, [[100], [101], [102]]), ref)


def test_extended_state_drops_flapping_and_appends_the_extension():
    """xi = [P, V, Theta, omega (12), T_m, T_m'] from a plant state with flapping (14)."""
    x = np.arange(14.0) + 1
    xi = FeedbackLinearization.extended_state(x, 50.0, -3.0)
    np.testing.assert_array_equal(xi, np.concatenate([np.arange(12.0) + 1, [50.0, -3.0]]))
    sx = ca.SX.sym("x", 14)
    f = ca.Function("xi", [sx], [FeedbackLinearization.extended_state(sx, 50.0, -3.0)])
    np.testing.assert_array_equal(np.asarray(f(x)).ravel(), xi)


def test_is_identically_zero_tolerance_and_every_sample():
    """Structural zeros are zero; numerically, every sample must be below 1e-12 in
    magnitude (``all``, not ``any``)."""
    x = ca.SX.sym("x", 2)
    samples = [np.array([0.0, 0.0]), np.array([1.0, 2.0])]
    assert _is_identically_zero(ca.SX.zeros(2, 1), x, samples)
    assert _is_identically_zero(0 * x[0], x, samples)
    assert _is_identically_zero(1e-13 * x[1], x, samples)
    assert not _is_identically_zero(1e-11 * x[1], x, samples)
    assert not _is_identically_zero(x[0], x, samples)  # zero at the first sample only
    assert not _is_identically_zero(ca.SX.ones(2, 1), x, samples)  # structurally one, not zero
    assert not _is_identically_zero(ca.vertcat(0 * x[0], x[1]), x, samples)


def test_hover_trim_default_heading_is_zero():
    """hover_trim() is hover at the origin heading north (psi = 0); a heading is passed on."""
    lin = _lin()
    assert lin.hover_trim().state[sig.PSI] == 0.0
    assert lin.hover_trim(0.5).state[sig.PSI] == 0.5
    assert lin.hover_trim().residual < 1e-9
