"""The design-time checks of workbench.design.ism on small systems worked by hand.

Sources: Theorem 1 of Jiang, Lin & Song (2019) (reachability: alpha_i > ||(G B_d)_i|| C_d +
beta_i^2 / 2; docs/paper-notes.md#fact-theorem1-edge), Eq. (21) (G B must be invertible),
Eq. (27) (G = C (A + B K)^-1 needs A + B K invertible), Theorem 2 (steady output residual
C (A+BK)^-1 [-B (GB)^-1 G B_d + B_d]; docs/paper-notes.md#fact-theorem2-residual), and the
discrete loop gain of the boundary layer (Sec. 4.1.5; docs/paper-notes.md#fact-boundary-layer-yaw:
forward Euler of s' = -(rho/eps) GB (GB)^T s is stable iff rho Ts / eps lambda_max < 2).

The systems are chosen so every expected value is a closed form (square roots, a 2x2
eigenvalue); tolerances rel=1e-12 are a few ulps of those evaluations. The paper's own
numbers (C_d = 1, alpha = beta = 2) are exactly the values where a wrong formula
(C_d vs 1/C_d, beta^2/2 vs beta) gives the same result, so these cases use others.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.design.error_dynamics import ErrorSystem
from workbench.design.ism import (
    MAX_COND_GB,
    BoundaryLayerLaw,
    SecondOrderLaw,
    check_gb,
    output_manifold,
    theorem2_residual,
)
from workbench.errors import DesignError

# double integrator per axis, two axes: states [e1x, e1y, e2x, e2y]
A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=float)
B = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], dtype=float)
C = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], dtype=float)


def system(Bd=None) -> ErrorSystem:
    Bd = np.eye(4) if Bd is None else Bd
    return ErrorSystem("unit", A, B, Bd, C, ("a", "b", "c", "d"), tuple(f"d{i}" for i in range(Bd.shape[1])))


def test_reachability_margin_is_theorem1():
    """alpha_i - ||(G B_d)_i|| C_d - beta_i^2 / 2 with G B_d = G (B_d = I): row norms sqrt(5)
    and 5, C_d = 0.5, beta = (1, 3)."""
    G = np.array([[1.0, 2.0, 0.0, 0.0], [0.0, 0.0, 3.0, 4.0]])
    law = SecondOrderLaw(alpha=(10.0, 20.0), beta=(1.0, 3.0))
    m = law.reachability_margin(G, np.eye(4), 0.5)
    assert m.shape == (2,)
    assert m == pytest.approx([10.0 - math.sqrt(5.0) * 0.5 - 0.5, 20.0 - 5.0 * 0.5 - 4.5], rel=1e-12)
    # rows of G B_d, not columns: B_d mixing the states changes the norms
    Bd = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 2.0], [0.0, 0.0]])  # G Bd = [[1, 0], [0, 6]]
    m2 = law.reachability_margin(G, Bd, 2.0)
    assert m2 == pytest.approx([10.0 - 2.0 - 0.5, 20.0 - 12.0 - 4.5], rel=1e-12)


def test_paper_gains_are_on_the_edge():
    """alpha = beta = 2 (Sec. 4.1.2) with no disturbance (C_d = 0): margin exactly 0."""
    law = SecondOrderLaw(alpha=(2.0, 2.0), beta=(2.0, 2.0))
    assert np.array_equal(law.reachability_margin(B.T, np.eye(4), 0.0), [0.0, 0.0])


def test_discrete_loop_gain_is_rho_ts_over_eps_times_lambda_max():
    """GB = [[1, 2], [0, 1]]: GB GB^T = [[5, 2], [2, 1]], lambda_max = 3 + 2 sqrt(2)."""
    law = BoundaryLayerLaw(rho=50.0, epsilon=0.02)
    gain = law.discrete_loop_gain(np.array([[1.0, 2.0], [0.0, 1.0]]), 1e-3)
    assert gain == pytest.approx(50.0 * 1e-3 / 0.02 * (3.0 + 2.0 * math.sqrt(2.0)), rel=1e-12)
    # GB^T GB has the same eigenvalues, so use a non-square GB to tell GB GB^T apart
    gb = np.array([[1.0, 0.0, 2.0]])  # GB GB^T = [[5]] (GB^T GB is 3x3 with the same max)
    assert law.discrete_loop_gain(gb, 2e-3) == pytest.approx(50.0 * 2e-3 / 0.02 * 5.0, rel=1e-12)


def test_check_gb_returns_det_and_condition():
    """G = [[2, 0, 1, 1], [0, 0, 0, 3]]: G B = [[1, 1], [0, 3]], det 3, 2-norm condition
    number sigma_max / sigma_min of [[1, 1], [0, 3]]."""
    G = np.array([[2.0, 0.0, 1.0, 1.0], [0.0, 0.0, 0.0, 3.0]])
    det, cond = check_gb(G, system())
    # singular values of [[1, 1], [0, 3]]: sqrt of the eigenvalues of [[1, 1], [1, 10]]
    lam = np.array([(11 + math.sqrt(81 + 4)) / 2, (11 - math.sqrt(85)) / 2])
    assert det == pytest.approx(3.0, rel=1e-12)
    assert cond == pytest.approx(math.sqrt(lam[0] / lam[1]), rel=1e-12)


def test_check_gb_rejects_wrong_shape_and_singular_gb():
    """A 2x3 G is refused with its shape named; G B singular (rank 1) is refused, and so is
    a G B just past the condition limit, while one just below it is accepted."""
    with pytest.raises(DesignError, match=r"M of unit must be 2x4, found 2x3"):
        check_gb(np.ones((2, 3)), system(), label="M")
    # the message names the system and the matrix (default label G) with its entries
    with pytest.raises(DesignError, match=r"^unit: G B is singular .* for G = \[\[0\. +0\. +1\. +1\.\]"):
        check_gb(np.array([[0, 0, 1.0, 1.0], [0, 0, 2.0, 2.0]]), system())
    # G B = diag(1, 1/c): condition number c
    below, above = MAX_COND_GB / 2, MAX_COND_GB * 2
    _, cond = check_gb(np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0 / below]]), system())
    assert cond == pytest.approx(below, rel=1e-9)
    with pytest.raises(DesignError, match="G B is singular"):
        check_gb(np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0 / above]]), system())


def test_output_manifold_and_its_singular_case():
    """Eq. (27) on the double integrator with K = [-k1 I, -k2 I]: (A + B K)^-1 has the
    closed form [[-k2/k1 I, -1/k1 I], [I, 0]], so G = C (A+BK)^-1 = [-k2/k1 I, -1/k1 I].
    K with k1 = 0 makes A + B K singular: refused."""
    k1, k2 = 4.0, 3.0
    K = np.hstack([-k1 * np.eye(2), -k2 * np.eye(2)])
    G = output_manifold(system(), K)
    assert G == pytest.approx(np.hstack([-k2 / k1 * np.eye(2), -1.0 / k1 * np.eye(2)]), rel=1e-12, abs=1e-15)
    with pytest.raises(DesignError, match=r"^unit: A \+ B K is singular \(condition number .*\); the output "
                                          r"manifold G = C \(A \+ B K\)\^-1 of Eq\. \(27\) needs an invertible A \+ B K$"):
        output_manifold(system(), np.hstack([np.zeros((2, 2)), -k2 * np.eye(2)]))
    # nearly singular (condition ~1e16): refused as well
    with pytest.raises(DesignError, match="singular"):
        output_manifold(system(), np.hstack([-1e-16 * np.eye(2), -k2 * np.eye(2)]))


def test_theorem2_residual_norms():
    """G = B^T, B_d = I, K = [-k1 I, -k2 I]: -B (GB)^-1 G B_d + B_d = diag(1, 1, 0, 0), and
    C (A+BK)^-1 diag(1,1,0,0) = [-k2/k1 I, 0]: 2-norm k2/k1, Frobenius sqrt(2) k2/k1. The
    output manifold's residual is 0 (Theorem 2)."""
    k1, k2 = 4.0, 3.0
    K = np.hstack([-k1 * np.eye(2), -k2 * np.eye(2)])
    sys = system()
    assert theorem2_residual(sys, K, B.T) == pytest.approx(k2 / k1, rel=1e-12)
    assert theorem2_residual(sys, K, B.T, norm="fro") == pytest.approx(math.sqrt(2.0) * k2 / k1, rel=1e-12)
    assert theorem2_residual(sys, K, output_manifold(sys, K)) < 1e-15


def test_singular_gb_message_of_a_long_manifold_is_one_line_with_four_digits():
    """A 1 x 12 manifold (the size of a position-subsystem row) with G B = 0: the message
    prints G on one line (12 entries are wider than numpy's default 75 characters) with
    4 significant digits."""
    n = 12
    A12 = np.diag(np.ones(n - 1), 1)
    B12 = np.zeros((n, 1))
    B12[-1, 0] = 1.0
    sys = ErrorSystem("chain", A12, B12, np.eye(n), np.eye(1, n), tuple(f"x{i}" for i in range(n)),
                      tuple(f"d{i}" for i in range(n)))
    G = np.full((1, n), 0.123456789)
    G[0, -1] = 0.0  # G B = 0
    with pytest.raises(DesignError) as info:
        check_gb(G, sys)
    msg = str(info.value)
    assert "\n" not in msg
    assert "for G = [[0.1235 0.1235" in msg and "0.12345" not in msg
    assert msg.endswith("; the ISM of Eq. (21) needs an invertible G B")  # what the user must fix
