"""The public helpers of workbench/model/helicopter.py that the model's equations do not call.

Source: Eq. (3) of the paper defines S(a) by S(a) b = a x b (the cross product); numpy's
``cross`` is the independent side. ``skew`` is public API (``workbench.model.helicopter.skew``)
but the CasADi model writes the cross products directly, so only this test checks it
(planted: a swapped sign in the second row, and a[0] for a[1]: both fail).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from workbench.model.helicopter import skew


def test_skew_is_the_cross_product_matrix_of_eq3():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        S = np.asarray(ca.DM(skew(ca.DM(a))))
        np.testing.assert_allclose(S @ b, np.cross(a, b), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(S, -S.T)
        np.testing.assert_array_equal(np.diag(S), 0.0)


def test_hover_state_defaults_to_heading_north():
    """HeliModel.hover_state(): hover at the origin, level, heading psi = 0 unless given
    (the default the linearization's hover trim and the closed loop's initial state use).
    (Planted: the default psi = 1.0, mutmut's survivor hover_state 1 -> fails.)"""
    from workbench import signals as sig
    from workbench.model import HeliModel, load_airframe
    from tests.conftest import ROOT

    m = HeliModel(load_airframe(ROOT / "models" / "jiang2019.yaml"))
    x = m.hover_state()
    assert x[sig.PSI] == 0.0 and np.all(x[: sig.RIGID_STATE_SIZE] == 0.0)
    assert m.hover_state(0.7)[sig.PSI] == 0.7
