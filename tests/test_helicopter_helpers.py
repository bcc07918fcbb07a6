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
