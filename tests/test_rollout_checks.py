"""rollout.py's reference samples and held inputs: the contracts of their docstrings.

Source: ``reference_samples`` maps ``reference.function()`` (a scalar t to ref, REF_SIZE
entries) over the sample times; a Function of another signature is refused by a
SimulationError; ``memo`` keeps the mapped Function for the next call with the same
reference and length (and rebuilds it for another Function under that key).
``held_inputs`` gives ``plant`` of a parametric loop (default its ``plant_parameters``)
then ``gains`` of a tunable loop (default the controller's ``tunable_values()``), flat
float vectors, and refuses one the loop does not take or of the wrong length by name. The
expected values here are computed independently (numpy: ref(t) of an affine reference).

Written for the mutation measurement of 2026-12-18 (docs/mutation.md): each test kills
mutants that survived the fast selection.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from workbench.errors import SimulationError
from workbench.model.linearization import REF_SIZE
from workbench.simulation.plant_vector import N_PLANT_PARAMETERS
from workbench.simulation.rollout import held_inputs, reference_samples, rollout_function

#: ref(t) = A t + b, entry by entry (an affine reference, its samples computed by numpy).
A_REF = np.arange(1.0, REF_SIZE + 1.0)
B_REF = -0.5 * np.arange(REF_SIZE)


def _affine(a=A_REF, b=B_REF, name="ref"):
    t = ca.SX.sym("t")
    return ca.Function(name, [t], [ca.DM(a) * t + ca.DM(b)])


def _reference(f):
    return SimpleNamespace(function=lambda: f)


def _two_inputs():
    t, u = ca.SX.sym("t"), ca.SX.sym("u")
    return ca.Function("two_in", [t, u], [ca.DM(A_REF) * t + u])


# ----------------------------------------------------------------------------- reference_samples
def test_reference_samples_are_ref_of_each_time_for_any_layout_of_the_times():
    """(len(t), REF_SIZE): row k is ref(t_k) = A t_k + b, for float times, integer times (a
    list), a column of times, and no times at all."""
    ref = _reference(_affine())
    t = np.array([0.0, 0.25, 1.5, 3.0])
    want = t[:, None] * A_REF + B_REF
    np.testing.assert_allclose(reference_samples(ref, t), want, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(reference_samples(ref, t.reshape(-1, 1)), want, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(reference_samples(ref, [0, 1, 2]), np.arange(3.0)[:, None] * A_REF + B_REF,
                               rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(reference_samples(ref, [2]), 2.0 * A_REF[None, :] + B_REF, rtol=1e-15)
    assert reference_samples(ref, np.zeros(0)).shape == (0, REF_SIZE)


@pytest.mark.parametrize("f", [
    _affine(a=A_REF[:-1], b=B_REF[:-1]),                                                # 17 outputs
    _two_inputs(),                                                                       # two inputs
    ca.Function("vec_t", [ca.SX.sym("t", 2)], [ca.DM.ones(REF_SIZE)]),                  # t of two entries
], ids=["17 outputs", "two scalar inputs", "t of size 2"])
def test_reference_samples_refuse_a_function_of_another_signature(f):
    """A reference Function must map one scalar t to REF_SIZE numbers: another output size,
    a second input (even a scalar), or a t of two entries is refused, naming the Function."""
    msg = f"reference.function() must map a scalar t to ref ({REF_SIZE}), found {f}"
    with pytest.raises(SimulationError, match=f"^{re.escape(msg)}$"):
        reference_samples(_reference(f), np.array([0.0, 1.0]))


def test_reference_samples_keep_the_mapped_function_in_the_memo_and_use_it():
    """The memo holds, under ``("reference_map", id(f), len(t))``, the Function and its map;
    a second call with the same memo uses that map (here replaced by the map of another
    reference of the same signature, whose numbers then come out), and an entry made for
    another Function under the key is rebuilt (the true numbers again)."""
    f = _affine()
    ref = _reference(f)
    t = np.array([0.0, 1.0, 2.0])
    memo: dict = {}
    first = reference_samples(ref, t, memo=memo)
    key = ("reference_map", id(f), 3)
    assert list(memo) == [key] and memo[key][0] is f and memo[key][1].n_in() == 1
    assert memo[key][1].size1_out(0) == REF_SIZE and memo[key][1].size2_out(0) == 3
    other = _affine(a=2 * A_REF, b=np.zeros(REF_SIZE), name="other")
    memo[key] = (f, other.map(3))
    np.testing.assert_allclose(reference_samples(ref, t, memo=memo), t[:, None] * 2 * A_REF, rtol=1e-15)
    memo[key] = (other, other.map(3))
    np.testing.assert_allclose(reference_samples(ref, t, memo=memo), first, rtol=0, atol=0)
    assert memo[key][0] is f


# ----------------------------------------------------------------------------- held_inputs
def _loop(parametric=False, tunable=False, names=("a", "b")):
    controller = SimpleNamespace(tunable_names=tuple(names), tunable_values=lambda: np.arange(len(names)) + 0.5)
    return SimpleNamespace(parametric=parametric, tunable=tunable, controller=controller,
                           plant_parameters=np.linspace(0.0, 1.0, N_PLANT_PARAMETERS))


def test_held_inputs_are_plant_then_gains_as_flat_doubles():
    """A parametric tunable loop holds [plant, gains]: by default its plant_parameters and the
    controller's tunable_values; given ones (integers, a column) as flat float64 vectors; a
    plain loop holds nothing."""
    loop = _loop(parametric=True, tunable=True)
    plant, gains = held_inputs(loop)
    assert plant is loop.plant_parameters
    np.testing.assert_array_equal(gains, [0.5, 1.5])
    given = np.arange(N_PLANT_PARAMETERS).reshape(-1, 1)
    plant, gains = held_inputs(loop, plant=given, gains=[[3], [4]])
    assert plant.shape == (N_PLANT_PARAMETERS,) and plant.dtype == np.float64 and gains.dtype == np.float64
    np.testing.assert_array_equal(plant, np.arange(N_PLANT_PARAMETERS))
    np.testing.assert_array_equal(gains, [3.0, 4.0])
    assert gains.shape == (2,)
    assert held_inputs(_loop()) == []
    assert len(held_inputs(_loop(parametric=True))) == 1
    only_gains = held_inputs(_loop(tunable=True), gains=np.array([1, 2]))
    assert len(only_gains) == 1 and only_gains[0].dtype == np.float64


def test_held_inputs_refuse_what_the_loop_does_not_take_or_a_wrong_length_by_name():
    cases = [
        (_loop(parametric=True), dict(plant=np.zeros(3)), f"plant: expected {N_PLANT_PARAMETERS} numbers, found 3"),
        (_loop(), dict(plant=np.zeros(N_PLANT_PARAMETERS)),
         "plant: only a parametric ClosedLoop takes plant parameters"),
        (_loop(tunable=True), dict(gains=np.zeros(3)), "gains: expected 2 numbers (a, b), found 3"),
        (_loop(tunable=True, names=()), dict(gains=np.zeros(1)), "gains: expected 0 numbers (none), found 1"),
        (_loop(), dict(gains=np.zeros(2)), "gains: only a tunable ClosedLoop takes gains; build it with tunable=True"),
    ]
    for loop, kwargs, msg in cases:
        with pytest.raises(SimulationError, match=f"^{re.escape(msg)}$"):
            held_inputs(loop, **kwargs)


# ----------------------------------------------------------------------------- rollout_function
def _toy_step():
    """x+ = x + ref[0] w[0] + p, c+ = c + 1, y = x[0] + c (tests/test_rollout.py's toy step)."""
    from workbench.signals import REFERENCE, WIND

    x, c = ca.SX.sym("x", 2), ca.SX.sym("c")
    ref, w, p = ca.SX.sym("ref", len(REFERENCE)), ca.SX.sym("wind", len(WIND)), ca.SX.sym("p", 2)
    return ca.Function("toy", [x, c, ref, w, p], [x + ref[0] * w[0] + p, c + 1, x[0] + c],
                       ["x", "c", "ref", "wind", "p"], ["x_next", "c_next", "y"])


def test_rollout_function_names_its_inputs_and_holds_the_held_input():
    """``rollout_function(step, n, name)``: inputs x0, ctrl_state0, refs and (by default) winds,
    then each held input by its name; outputs named X, CTRL, U for a step of three outputs;
    over n = 3 samples x_n = x_0 + sum_k ref_k[0] w_k[0] + n p (the closed form), the held p
    given once."""
    step = _toy_step()
    f = rollout_function(step, 3, "toy_rollout", held=[("p", 2)])
    assert [f.name_in(i) for i in range(f.n_in())] == ["x0", "ctrl_state0", "refs", "winds", "p"]
    assert [f.name_out(i) for i in range(f.n_out())] == ["X", "CTRL", "U"]
    assert rollout_function(step, 3, "r", "exos", [("p", 2)]).name_in(3) == "exos"
    rng = np.random.default_rng(7)
    refs, winds = rng.normal(size=(step.size1_in(2), 3)), rng.normal(size=(step.size1_in(3), 3))
    x0, p = np.array([0.5, -1.0]), np.array([0.25, -0.75])
    X, C, Y = (np.asarray(v) for v in f(x0, 2.0, refs, winds, p))
    drive = np.cumsum(refs[0] * winds[0])
    np.testing.assert_allclose(X, x0[:, None] + drive[None, :] + np.arange(1, 4)[None, :] * p[:, None], rtol=1e-14)
    np.testing.assert_array_equal(C.ravel(), [3.0, 4.0, 5.0])
    np.testing.assert_allclose(Y.ravel(), [x0[0] + 2.0, X[0, 0] + 3.0, X[0, 1] + 4.0], rtol=1e-14)
