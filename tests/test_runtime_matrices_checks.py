"""The runtime law matrices (``workbench tune --nominal``): which numbers, where, and the refusals.

Source: issue 13 ("workbench tune"), item 3, and the docstrings of ``IsmLaw.law_matrices``,
``IsmLaw.values_for``, ``NominalLaw.values_for``, ``ErrorLaw.values_for``,
``runtime_matrix`` and ``Controller.with_runtime_matrices`` / ``values_for``: one number per
nonzero of the design's matrix (row-major), the candidate's matrices at those entries, and a
DesignError naming the entry (or the structure) a candidate cannot be represented with.
tests/test_nominal_runtime.py checks the loops bit for bit on the paper's designs; these
tests check the pieces on small analytic cases and the messages in full.

Written for the mutation measurement of 2026-12-18 (docs/mutation.md): each test kills
mutants of those functions that survived the fast selection (named in the docstrings).
"""

from __future__ import annotations

import dataclasses
import re

import casadi as ca
import numpy as np
import pytest

from tests.conftest import ROOT
from workbench.design import load_design
from workbench.design.laws import ErrorLaw, NominalLaw
from workbench.errors import DesignError

DESIGNS = ROOT / "designs" / "jiang2019"


def _controller(name):
    return load_design(DESIGNS / f"{name}.yaml").controller


# ----------------------------------------------------------------------------- NominalLaw
def test_nominal_law_values_are_the_candidates_k_at_this_ks_nonzeros():
    """pp.yaml's position law u = K e (K 3x12, the nonzeros K[i, i + 3k] of Sec. 4.1.1's
    chain): with runtime matrices the values for a candidate are the candidate's K at those
    12 entries, row-major, as float64 even for an integer K (the gains of a compiled loop
    are doubles); without them nothing for its own K, and a refusal for another K (baked:
    test_numbers_baked_into_a_function_are_never_silently_replaced_by_its_own)."""
    law = _controller("pp").position_law
    runtime = dataclasses.replace(law, runtime_matrices=True)
    K = np.zeros((3, 12), dtype=int)
    for i in range(3):
        K[i, [i, i + 3, i + 6, i + 9]] = [-(10 * i + 1), -(10 * i + 2), -(10 * i + 3), -(10 * i + 4)]
    cand = dataclasses.replace(law, K=K)
    got = runtime.values_for(cand)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [-1, -2, -3, -4, -11, -12, -13, -14, -21, -22, -23, -24])
    assert law.values_for(law).shape == (0,)
    with pytest.raises(DesignError, match="baked"):
        law.values_for(cand)


def test_nominal_law_refuses_a_nonzero_at_a_structural_zero_by_its_first_entry():
    """A candidate K with nonzeros where this K is 0 (K[0,1] = 1e-3 and K[1,0] = 2e-3; K[0,0]
    is a runtime number): the DesignError names the first such entry in row-major order,
    K[0,1], with its value to 17 digits, and says why."""
    law = dataclasses.replace(_controller("pp").position_law, runtime_matrices=True)
    K = law.K.copy()
    K[0, 1], K[1, 0] = 1e-3, 2e-3
    msg = ("K[0,1] = 0.001 is nonzero where the compiled law has a structural zero (the design's K is 0 "
           "there): this candidate needs a loop of its own")
    with pytest.raises(DesignError, match=f"^{re.escape(msg)}$"):
        law.values_for(dataclasses.replace(law, K=K))


def test_nominal_law_refuses_another_kind_or_shape_of_law():
    """Another kind of law (pp_output_ism's IsmLaw) or a NominalLaw of another shape (K 3x9)
    is not of this structure, with or without runtime matrices; the message names the
    candidate's class and this K's shape (3x12: rows x columns)."""
    law = _controller("pp").position_law
    ism = _controller("pp_output_ism").position_law
    for this in (law, dataclasses.replace(law, runtime_matrices=True)):
        for other, kind in ((ism, "IsmLaw"), (dataclasses.replace(law, K=np.ones((3, 9))), "NominalLaw")):
            msg = f"the candidate's law ({kind}) is not of this structure (a nominal gain K 3x12)"
            with pytest.raises(DesignError, match=f"^{re.escape(msg)}$"):
                this.values_for(other)


# ----------------------------------------------------------------------------- ErrorLaw (the default)
@dataclasses.dataclass(frozen=True)
class _Gained(ErrorLaw):
    """A law with two runtime numbers that keeps ErrorLaw's ``values_for``; its own numbers
    are integers (as a hand-written law may give them)."""

    tunable_names: tuple[str, ...] = ("k1", "k2")
    numbers: tuple[int, ...] = (1, 2)

    def tunable_values(self):
        return list(self.numbers)


@dataclasses.dataclass(frozen=True)
class _OtherGained(_Gained):
    """Another class with the same names: not the same structure."""


def test_error_law_values_are_the_candidates_own_numbers_as_doubles():
    """ErrorLaw.values_for: a candidate of the same class and names gives its own
    ``tunable_values`` (3, 4), as float64; the BSDO law (no runtime numbers) gives an empty
    vector for itself."""
    got = _Gained().values_for(_Gained(numbers=(3, 4)))
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [3.0, 4.0])
    bsdo = _controller("bsdo").position_law
    assert bsdo.values_for(bsdo).shape == (0,)


@pytest.mark.parametrize("this, other, msg", [
    (_Gained(), _OtherGained(),
     "the candidate's law (_OtherGained: k1, k2) is not of this structure (_Gained: k1, k2)"),
    (_Gained(), _Gained(tunable_names=("k1",)),
     "the candidate's law (_Gained: k1) is not of this structure (_Gained: k1, k2)"),
    (None, _Gained(),
     "the candidate's law (_Gained: k1, k2) is not of this structure (BacksteppingObserverLaw: no gains)"),
    (_Gained(), None,
     "the candidate's law (BacksteppingObserverLaw: no gains) is not of this structure (_Gained: k1, k2)"),
])
def test_error_law_refuses_another_class_or_other_names_naming_both(this, other, msg):
    """ErrorLaw.values_for refuses a candidate of another class (even with the same names) or
    with other names; the message names both classes and their numbers ("no gains" for the
    BSDO law, None here)."""
    bsdo = _controller("bsdo").position_law
    this, other = (bsdo if this is None else this), (bsdo if other is None else other)
    with pytest.raises(DesignError, match=f"^{re.escape(msg)}$"):
        this.values_for(other)


def test_runtime_matrices_leave_a_bsdo_controller_as_it_is():
    """Controller.with_runtime_matrices: a law without matrices (BSDO, bsdo.yaml) stays the
    very same object (no ``runtime_matrices`` field to set), and the controller's values for
    itself are empty, as its ``tunable_names``."""
    ctrl = _controller("bsdo")
    runtime = ctrl.with_runtime_matrices()
    assert runtime.position_law is ctrl.position_law and runtime.yaw_law is ctrl.yaw_law
    assert runtime.tunable_names == () and runtime.values_for(ctrl).shape == (0,)


# ----------------------------------------------------------------------------- IsmLaw
def _double_integrator_law(g1=2.0, g2=0.5, k1=-2.0, k2=-3.0, law=None, runtime=False, prefix=""):
    """An analytic ISM law on e'' = nu (A = [[0, 1], [0, 0]], B = [0, 1]^T): K = [k1, k2],
    G = [g1, g2], so A + B K = [[0, 1], [k1, k2]], G (A + B K) = [g2 k1, g1 + g2 k2],
    G B = g2, (G B)^-1 = 1 / g2."""
    from workbench.design.error_dynamics import ErrorSystem
    from workbench.design.ism import IsmLaw, SecondOrderLaw

    system = ErrorSystem("di", np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                         np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), ("e", "de"), ("d",))
    return IsmLaw(system, np.array([[k1, k2]]), np.array([[g1, g2]]),
                  SecondOrderLaw((1.5,), (0.25,)) if law is None else law, prefix=prefix, runtime_matrices=runtime)


def test_ism_law_matrices_of_a_double_integrator_by_hand():
    """IsmLaw.law_matrices on the analytic case: K, G, G (A + B K) = [g2 k1, g1 + g2 k2] and
    (G B)^-1 = 1 / g2 for the second-order law, (G B)^T = g2 for the boundary layer; and the
    runtime values for itself are alpha, beta, then those numbers at their nonzeros in the
    order K, G, G_Acl, GB_inv."""
    from workbench.design.ism import BoundaryLayerLaw

    law = _double_integrator_law(g1=2.0, g2=0.5, k1=-2.0, k2=-3.0)
    m = law.law_matrices()
    assert list(m) == ["K", "G", "G_Acl", "GB_inv"]
    np.testing.assert_array_equal(m["K"], [[-2.0, -3.0]])
    np.testing.assert_array_equal(m["G"], [[2.0, 0.5]])
    np.testing.assert_array_equal(m["G_Acl"], [[0.5 * -2.0, 2.0 + 0.5 * -3.0]])
    np.testing.assert_array_equal(m["GB_inv"], [[2.0]])
    bl = _double_integrator_law(g1=2.0, g2=0.5, law=BoundaryLayerLaw(3.0, 0.1)).law_matrices()
    assert list(bl) == ["K", "G", "G_Acl", "GB_T"]
    np.testing.assert_array_equal(bl["GB_T"], [[0.5]])
    runtime = _double_integrator_law(g1=2.0, g2=0.5, k1=-2.0, k2=-3.0, runtime=True)
    np.testing.assert_array_equal(runtime.tunable_values(), [1.5, 0.25, -2, -3, 2, 0.5, -1, 0.5, 2])


def test_ism_law_refuses_another_structure_naming_its_own():
    """IsmLaw.values_for: another sliding law (pp_output_ism's second-order law against
    first_order_output_ism's boundary layer) or another K size with the same G is not of
    this structure; the message names the law's prefix (or "ISM " without one), its sliding
    law and G's rows x columns (3x12)."""
    law = _controller("pp_output_ism").position_law
    other = _controller("first_order_output_ism").position_law
    tail = "law: the candidate's law is not of this structure (SecondOrderLaw, G 3x12)"
    for this in (law, dataclasses.replace(law, runtime_matrices=True)):
        with pytest.raises(DesignError, match=f"^{re.escape('P_' + tail)}$"):
            this.values_for(other)
        with pytest.raises(DesignError, match=f"^{re.escape('P_' + tail)}$"):
            this.values_for(dataclasses.replace(law, K=law.K[:, :9]))
        with pytest.raises(DesignError, match=f"^{re.escape('ISM ' + tail)}$"):
            dataclasses.replace(this, prefix="").values_for(other)


def test_ism_law_refuses_a_nonzero_at_a_structural_zero_by_its_first_entry():
    """With runtime matrices, a candidate whose K has nonzeros at two of this K's zeros
    (K[0,1] = 1e-3, K[1,0] = 2e-3) is refused by the first in row-major order, the whole
    message stating the entry, its value to 17 digits and why."""
    law = dataclasses.replace(_controller("pp_output_ism").position_law, runtime_matrices=True)
    K = law.K.copy()
    K[0, 1], K[1, 0] = 1e-3, 2e-3
    msg = ("P_K[0,1] = 0.001 is nonzero where the compiled law has a structural zero (the design's K[0,1] is 0): "
           "this candidate is not of the loop's structure and needs a loop of its own")
    with pytest.raises(DesignError, match=f"^{re.escape(msg)}$"):
        law.values_for(dataclasses.replace(law, K=K))


def test_nominal_law_expressions_take_k_from_the_gains_at_its_nonzeros():
    """NominalLaw.expressions (u = K e, Sec. 4.1.1) with runtime matrices: given ``gains`` the
    law is K(gains) e, K(gains) holding gains[k] at the k-th nonzero of the design's K
    (numpy's K e of a candidate K, given its ``values_for``); without gains it is the
    design's K e, with or without runtime matrices; the state passes through and the
    sliding vector is empty (0 x 1). A gains vector of the wrong length is refused by name."""
    law = _controller("pp").position_law
    runtime = dataclasses.replace(law, runtime_matrices=True)
    e, g, x = ca.SX.sym("e", 12), ca.SX.sym("g", 12), ca.SX.sym("x", 2)
    rng = np.random.default_rng(3)
    cand_K = np.where(law.K != 0, rng.uniform(-5, 5, law.K.shape), 0.0)
    e_num = rng.normal(size=12)
    nu, x_next, s = runtime.expressions(x, e, 0, 0.001, g)
    assert s.shape == (0, 1) and ca.is_equal(x_next, x)
    f = ca.Function("f", [e, g], [nu])
    got = np.asarray(f(e_num, runtime.values_for(dataclasses.replace(law, K=cand_K)))).ravel()
    np.testing.assert_allclose(got, cand_K @ e_num, rtol=1e-14, atol=1e-14)
    for this in (law, runtime):
        nu0, x0, s0 = this.expressions(x, e, 0, 0.001)
        assert s0.shape == (0, 1) and ca.is_equal(x0, x)
        np.testing.assert_allclose(np.asarray(ca.Function("f0", [e], [nu0])(e_num)).ravel(), law.K @ e_num,
                                   rtol=1e-14, atol=1e-14)
    with pytest.raises(DesignError, match=r"^gains: expected 12 entries \(K\[0,0\], K\[0,3\], .*found 13$"):
        runtime.expressions(x, e, 0, 0.001, ca.SX.sym("g13", 13))
    with pytest.raises(DesignError, match=r"^gains: expected 0 entries \(none\), found 12$"):
        law.expressions(x, e, 0, 0.001, g)


def test_times_folds_a_runtime_number_as_the_baked_law_folds_its_constant():
    """``_times(k, a, numbers)`` rounds as the baked law's ``c * a`` does: when ``a`` is a
    product with a symbol of ``numbers`` (a runtime matrix entry, a constant of the baked
    law) on either side, ``(k g) s``; otherwise ``k a``, also when ``a`` is a product of two
    other symbols or of an expression of numbers. Checked on values where the two orders
    round differently (k = 0.1, s = 0.3, s2 = 0.7, g = (0.1, 0.1), found by search), against
    Python's float arithmetic in the stated order, bit for bit."""
    from workbench.design.ism import _times

    k, s, s2, g = ca.SX.sym("k"), ca.SX.sym("s"), ca.SX.sym("s2"), ca.SX.sym("g", 2)
    K, S, S2, G0, G1 = 0.1, 0.3, 0.7, 0.1, 0.1
    cases = [
        (g[0] * s, (K * G0) * S),
        (s * g[0], (K * G0) * S),
        (s * s2, K * (S * S2)),
        ((g[0] + g[1]) * s, K * ((G0 + G1) * S)),
    ]
    assert (K * G0) * S != K * (S * G0) and K * (S * S2) != (K * S) * S2
    assert K * ((G0 + G1) * S) != (K * (G0 + G1)) * S
    for a, want in cases:
        f = ca.Function("f", [k, s, s2, g], [_times(k, a, g)])
        assert float(f(K, S, S2, [G0, G1])) == want, a
    # without numbers a product of symbols is k a (a constant factor still folds)
    f = ca.Function("f", [k, s, g], [_times(k, s * g[0]), _times(k, 3.0 * s)])
    assert [float(v) for v in f(K, S, [G0, G1])] == [K * (S * G0), (K * 3.0) * S]


def test_held_state_takes_g_from_the_gains_with_runtime_matrices():
    """IsmLaw.held_state (docs/design.md#anti-windup) with runtime matrices and the gains of a
    candidate with another G (here [1, 3] for the structure's [2, 0.5]): sigma starts at the
    candidate's G e on the first sample, and s_prev is the candidate's G e - sigma later
    (numpy by hand); w is held. A gains vector of the wrong length is refused by name."""
    law = _double_integrator_law(g1=2.0, g2=0.5, runtime=True)
    cand = _double_integrator_law(g1=1.0, g2=3.0)
    gains = ca.DM(law.values_for(cand))
    state, e = np.array([0.25, -0.5, 7.0]), np.array([0.3, -0.2])
    Gc = np.array([1.0, 3.0])
    first = np.asarray(ca.evalf(law.held_state(ca.DM(state), ca.DM(e), 1, 1e-3, gains))).ravel()
    np.testing.assert_allclose(first, [Gc @ e, -0.5, 0.0], rtol=1e-15, atol=1e-15)
    later = np.asarray(ca.evalf(law.held_state(ca.DM(state), ca.DM(e), 0, 1e-3, gains))).ravel()
    np.testing.assert_allclose(later, [0.25, -0.5, Gc @ e - 0.25], rtol=1e-15, atol=1e-15)
    with pytest.raises(DesignError, match=r"^gains: expected 9 entries \(alpha\[0\], beta\[0\], K\[0,0\], .*found 3$"):
        law.held_state(ca.DM(state), ca.DM(e), 0, 1e-3, ca.DM.zeros(3))


@pytest.mark.parametrize("eps", [0.25, 2.0])
def test_boundary_layer_law_inside_and_outside_the_layer_by_hand(eps):
    """Sec. 4.1.5 (BoundaryLayerLaw): u1 = -rho q / eps inside the layer (||q|| < eps) and
    -rho q / ||q|| outside, q = (G B)^T s, s = G e - sigma; nu = K e + u1 and sigma+ = sigma +
    Ts G (A + B K) e. On the double integrator (G = [2, 0.5], K = [-2, -3], rho = 3), baked,
    tunable and with runtime matrices, for a layer thinner and thicker than 1 (eps = 2: the
    layer's value is eps itself, not eps^(3/2))."""
    from workbench.design.ism import BoundaryLayerLaw

    Ts, e = 0.01, np.array([0.3, -0.2])
    for sigma in (0.5, 0.1, -10.0):
        s = 2.0 * e[0] + 0.5 * e[1] - sigma
        q = 0.5 * s
        u1 = -3.0 * q / (eps if abs(q) < eps else abs(q))
        nu = -2.0 * e[0] - 3.0 * e[1] + u1
        sigma_next = sigma + Ts * ((0.5 * -2.0) * e[0] + (2.0 + 0.5 * -3.0) * e[1])
        for runtime in (False, True):
            law = _double_integrator_law(law=BoundaryLayerLaw(3.0, eps), runtime=runtime)
            x, ee, g = ca.SX.sym("x", 1), ca.SX.sym("e", 2), ca.SX.sym("g", len(law.tunable_names))
            for tunable in (False, True):
                out = law.expressions(x, ee, 0, Ts, g if tunable else None)
                f = ca.Function("f", [x, ee, g], list(out))
                got_nu, got_state, got_s = (float(v) for v in f(sigma, e, law.tunable_values()))
                assert got_s == pytest.approx(s, rel=1e-14, abs=1e-15)
                assert got_nu == pytest.approx(nu, rel=1e-13, abs=1e-15), (sigma, runtime, tunable)
                assert got_state == pytest.approx(sigma_next, rel=1e-14)


@dataclasses.dataclass(frozen=True)
class _ColumnGained(_Gained):
    """A hand-written law whose own numbers come as a column (2 x 1)."""

    def tunable_values(self):
        return np.array(self.numbers, dtype=float).reshape(-1, 1)


def test_controller_values_are_one_flat_vector_of_both_laws():
    """Controller.values_for concatenates the position law's values, then the yaw law's, as
    one flat float64 vector even when a law gives its numbers as a column (as
    Controller.tunable_values does)."""
    ctrl = dataclasses.replace(_controller("bsdo"), position_law=_ColumnGained(), yaw_law=_ColumnGained(numbers=(5, 6)))
    other = dataclasses.replace(ctrl, position_law=_ColumnGained(numbers=(3, 4)))
    got = ctrl.values_for(other)
    assert got.dtype == np.float64 and got.shape == (4,)
    np.testing.assert_array_equal(got, [3.0, 4.0, 5.0, 6.0])
    np.testing.assert_array_equal(ctrl.tunable_values(), [1.0, 2.0, 5.0, 6.0])


def test_numbers_baked_into_a_function_are_never_silently_replaced_by_its_own():
    """A bug the mutation run found (2026-12-18): ``Controller.values_for`` promises a
    DesignError when the candidate cannot be represented, but a law whose numbers are baked
    into the Function (BSDO's gains and k_f; K and G of a nominal or ISM law without
    runtime matrices) returned the candidate's tunable numbers only, so that the loop flew
    its own baked numbers for the candidate. Source: that contract. The same numbers are
    represented; other baked numbers are refused, each by name; other sliding gains of an
    ISM law (its runtime numbers) still are represented."""
    bsdo = _controller("bsdo")
    assert bsdo.with_runtime_matrices().values_for(bsdo).shape == (0,)
    for change in ({"gains": (2.0, 8.0, 30.0, 60.0)}, {"k_f": 3.0}):
        other = dataclasses.replace(bsdo, position_law=dataclasses.replace(bsdo.position_law, **change))
        with pytest.raises(DesignError, match="backstepping gains .* baked into its Function"):
            bsdo.with_runtime_matrices().values_for(other)
    pp = _controller("pp")
    K = np.asarray(pp.position_law.K, dtype=float)
    other = dataclasses.replace(pp, position_law=dataclasses.replace(pp.position_law, K=1.5 * K))
    with pytest.raises(DesignError, match="candidate's K is not this law's"):
        pp.values_for(other)
    np.testing.assert_array_equal(pp.with_runtime_matrices().values_for(other)[:2], (1.5 * K)[np.nonzero(K)][:2])
    ism = _controller("pp_output_ism")
    law = ism.position_law
    moved = dataclasses.replace(ism, position_law=dataclasses.replace(law, K=1.5 * np.asarray(law.K)))
    with pytest.raises(DesignError, match="K or G is not this law's"):
        ism.values_for(moved)
    gentler = dataclasses.replace(law, law=dataclasses.replace(law.law, alpha=0.5, beta=0.25))
    got = ism.values_for(dataclasses.replace(ism, position_law=gentler))
    np.testing.assert_array_equal(got[:6], [0.5] * 3 + [0.25] * 3)
