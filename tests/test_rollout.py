"""The rollout backends on a toy step whose trajectory is known in closed form.

Source: an analytic case. The step ``x+ = x + ref[0] w[0] + p``, ``c+ = c + 1``,
``y = x[0] + c`` over N samples has ``x_N = x_0 + sum_k ref_k[0] w_k[0] + N p`` and
``c_k = c_0 + k``; every backend (`_python_loop`, `_chunked` over ``mapaccum(M)`` with
the horizon padded to whole chunks, and `_chunked` over the compiled C loop of
`rollout_source`) must give it, with and without the held input ``p`` (the
``plant`` of a parametric closed loop). Also: a rollout Function of the wrong signature is
refused by name, never evaluated into garbage.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from workbench.errors import SimulationError
from workbench.signals import REFERENCE, WIND
from workbench.simulation.build_cache import compile_source
from workbench.simulation.rollout import _chunked, _python_loop, rollout_source

N_REF, N_WIND = len(REFERENCE), len(WIND)


def _step(held: bool) -> ca.Function:
    x, c = ca.SX.sym("x", 2), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", N_REF), ca.SX.sym("wind", N_WIND)
    p = ca.SX.sym("p", 2)
    drive = ref[0] * w[0] + (p if held else 0)
    ins, names = [x, c, ref, w] + ([p] if held else []), ["x", "c", "ref", "wind"] + (["p"] if held else [])
    return ca.Function("toy", ins, [x + drive, c + 1, x[0] + c], names, ["x_next", "c_next", "y"])


def _rollout(step: ca.Function, M: int) -> ca.Function:
    """``M`` samples in one Function, as `_chunked` takes it: the first two inputs
    accumulated, ref and wind one column per sample, a held input given once."""
    acc = step.mapaccum("toy_acc", M, 2)
    ins = [ca.MX.sym(acc.name_in(i), acc.sparsity_in(i)) for i in range(4)]
    args = list(ins)
    if step.n_in() == 5:
        p = ca.MX.sym("p", step.nnz_in(4))
        ins.append(p)
        args.append(ca.repmat(p, 1, M))
    return ca.Function(f"toy_rollout{M}", ins, acc(*args))


def _compiled(step: ca.Function, M: int, tmp_path) -> ca.Function:
    """The compiled backend's rollout of ``step``: its C loop (`rollout_source`), built."""
    held = [("p", step.nnz_in(4))] if step.n_in() == 5 else []
    name = f"toy_c{M}_{len(held)}"
    return compile_source(name, rollout_source(step, M, name, "winds", held), cache_dir=tmp_path).function


def _expected(x0, c0, refs, winds, p):
    drive = refs[:, 0] * winds[:, 0]
    x = x0 + np.cumsum(drive)[:, None] + np.arange(1, len(drive) + 1)[:, None] * p
    c = c0 + np.arange(1, len(drive) + 1)
    return x, c


@pytest.mark.parametrize("held", [False, True])
@pytest.mark.parametrize(("N", "M"), [(10, 4), (12, 4), (7, 7), (3, 5)])
def test_every_backend_gives_the_closed_form(held, N, M, tmp_path):
    rng = np.random.default_rng(N * 10 + M)
    refs, winds = rng.normal(size=(N, N_REF)), rng.normal(size=(N, N_WIND))
    x0, c0, p = np.array([0.5, -1.0]), np.array([2.0]), np.array([0.25, -0.75])
    extra = [p] if held else []
    x_want, c_want = _expected(x0, c0, refs, winds, p if held else 0.0)
    step = _step(held)
    for X, C, Y in (_python_loop(step, x0, c0, refs, winds, extra),
                    _chunked(_rollout(step, M), M, x0, c0, refs, winds, extra),
                    _chunked(_compiled(step, M, tmp_path), M, x0, c0, refs, winds, extra)):
        np.testing.assert_allclose(X, x_want, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(C[:, 0], c_want, rtol=0, atol=1e-13)
        y_want = np.concatenate([[x0[0]], x_want[:-1, 0]]) + np.concatenate([c0, c_want[:-1]])
        np.testing.assert_allclose(Y[:, 0], y_want, rtol=1e-13, atol=1e-13)


def test_the_c_loop_runs_without_the_outputs_it_is_not_asked_for(tmp_path):
    """Source: the closed form above. Called with only ``y`` requested (CasADi passes a null
    pointer for an output not asked for), the C loop carries the state through its work
    vector: ``y`` is the same as with every output requested; its signature is the
    ``mapaccum`` rollout's."""
    N = M = 9
    rng = np.random.default_rng(3)
    refs, winds = rng.normal(size=(N, N_REF)), rng.normal(size=(N, N_WIND))
    x0, c0 = np.array([0.5, -1.0]), np.array([2.0])
    step = _step(False)
    fn, ref_fn = _compiled(step, M, tmp_path), _rollout(step, M)
    assert [fn.sparsity_in(i) == ref_fn.sparsity_in(i) for i in range(4)] == [True] * 4
    assert [fn.size_out(i) for i in range(3)] == [ref_fn.size_out(i) for i in range(3)]
    assert fn.name_in() == ["x0", "ctrl_state0", "refs", "winds"] and fn.name_out() == ["X", "CTRL", "U"]
    full = _chunked(fn, M, x0, c0, refs, winds)
    ins = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(4)]
    only_y_fn = ca.Function("only_y", ins, [fn(*ins)[2]])  # CasADi's VM then passes null for X and CTRL
    only_y = only_y_fn(x0, c0, refs.T, winds.T)
    np.testing.assert_array_equal(np.asarray(only_y).ravel(), full[2][:, 0])
    x_want, c_want = _expected(x0, c0, refs, winds, 0.0)
    np.testing.assert_allclose(full[0], x_want, rtol=1e-13, atol=1e-13)


def test_the_c_loop_refuses_a_step_that_does_not_carry_its_state():
    x, c = ca.SX.sym("x", 2), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", N_REF), ca.SX.sym("wind", N_WIND)
    bad = ca.Function("bad", [x, c, ref, w], [x[0], c + 1])
    with pytest.raises(SimulationError, match="first two outputs"):
        rollout_source(bad, 4, "bad")
    with pytest.raises(SimulationError, match="4 and the 1 held"):
        rollout_source(_step(False), 4, "bad", held=[("p", 2)])


@pytest.mark.parametrize("what", ["inputs", "input size", "chunk"])
def test_a_rollout_function_of_the_wrong_signature_is_refused(what):
    N, M = 8, 4
    refs, winds = np.zeros((N, N_REF)), np.zeros((N, N_WIND))
    x0, c0 = np.zeros(2), np.zeros(1)
    if what == "inputs":  # a held input the caller does not give
        fn, extra = _rollout(_step(True), M), []
    elif what == "input size":  # a state of another size
        fn, extra, x0 = _rollout(_step(False), M), [], np.zeros(3)
    else:  # a rollout of another chunk length than the caller's M
        fn, extra = _rollout(_step(False), M + 1), []
    with pytest.raises(SimulationError, match="^the rollout Function does not have the expected signature$"):
        _chunked(fn, M, x0, c0, refs, winds, extra)


@pytest.mark.parametrize("backend", ["vm", "compiled"])
def test_integer_states_and_held_inputs_are_taken_as_doubles(tmp_path, backend):
    """Source: the module docstring's closed form, with ``x0``, ``c0`` and the held ``p``
    given as integer arrays (a caller's ``np.array([1, 2])``): the rollout reads them as the
    doubles they stand for, not as the bytes of 64-bit integers (a survivor of the mutation
    run of 2026-12-18, fifth session: without the conversions, every number is garbage)."""
    N, M = 7, 3
    rng = np.random.default_rng(5)
    refs, winds = rng.normal(size=(N, N_REF)), rng.normal(size=(N, N_WIND))
    x0, c0, p = np.array([1, -2]), np.array([3]), np.array([2, 1])
    step = _step(True)
    fn = _rollout(step, M) if backend == "vm" else _compiled(step, M, tmp_path)
    X, C, _ = _chunked(fn, M, x0, c0, refs, winds, [p])
    x_want, c_want = _expected(x0.astype(float), c0.astype(float), refs, winds, p.astype(float))
    np.testing.assert_allclose(X, x_want, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(C[:, 0], c_want)


def test_reference_samples_memo_keeps_lengths_and_references_apart():
    """One memo serves many horizons and references (a campaign samples each once): every
    call equals the reference evaluated on its own (``SymbolicReference.evaluate``, a
    different path through sympy's lambdified expressions)."""
    from workbench.simulation.references import figure_eight, hover
    from workbench.simulation.rollout import reference_samples

    memo: dict = {}
    a, b = figure_eight(), hover(position=(1.0, -2.0, -3.0), psi=0.5)
    for ref, n in ((a, 5), (a, 7), (b, 7), (a, 5), (b, 3)):
        t = np.linspace(6.5, 8.0, n)
        np.testing.assert_allclose(reference_samples(ref, t, memo=memo), ref.evaluate(t), rtol=1e-12, atol=1e-12)


def test_a_reference_of_the_wrong_size_is_refused():
    from workbench.simulation.rollout import reference_samples

    class Short:
        name = "short"

        def function(self):
            t = ca.SX.sym("t")
            return ca.Function("reference", [t], [ca.vertcat(t, t)])

    with pytest.raises(SimulationError, match=r"must map a scalar t to ref \(18\)"):
        reference_samples(Short(), np.arange(3.0))


def test_the_rewritten_c_gives_the_bits_of_casadis_own_evaluation(tmp_path):
    """Source: CasADi's virtual machine (its own evaluation of ``fmax``, ``fmin`` and
    ``if_else``), an independent evaluation of the same Function. The C that
    `without_branches` rewrites (a bit-mask select for ``if_else(c, b, 0)``, ``fmax`` and
    ``fmin`` inline, CasADi's helpers ``static``) gives the same bits on every pair of
    special values: signed zeros (the VM keeps the first of a tie, where glibc's fmax and
    fmin give the second), infinities, NaN, subnormals."""
    import re

    from workbench.simulation.build_cache import generate_source
    from workbench.simulation.rollout import without_branches

    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("sel", [x, y], [ca.vertcat(ca.if_else(x, y, 0), ca.fmax(x, y), ca.fmin(x, y),
                                                ca.if_else(x < y, x * y, 0), ca.sign(x), ca.fabs(y), x**2)])
    src = without_branches(generate_source(f))
    assert "wb_if_else_zero(" in src and "return fmax(x, y);" not in src and "return fmin(x, y);" not in src
    helpers = re.findall(r"^(.*)casadi_(?:sign|fabs|sq|fmax|fmin)\(casadi_real x", src, re.MULTILINE)
    assert helpers and set(helpers) == {"static casadi_real "}, helpers  # inlined, not called through the PLT
    built = compile_source("sel", src, cache_dir=tmp_path).function
    special = [0.0, -0.0, 1.0, -1.0, 2.5, np.inf, -np.inf, np.nan, 1e-310, -1e-310]
    a = np.array([p for p in special for _ in special])
    b = np.array([q for _ in special for q in special])
    want = np.asarray(f.map(a.size)(a[None, :], b[None, :]))
    got = np.asarray(built.map(a.size)(a[None, :], b[None, :]))
    assert want.tobytes() == got.tobytes()


# ----------------------------------------------------------------------- mutation survivors
# Written for the survivors of the mutation run of 2026-12-17, fourth session (2)
# (docs/mutation.md); each was seen to fail with its mutant planted.

def _seven_outputs(held: int) -> ca.Function:
    """A toy step with every output a closed-loop step can have (X, CTRL, U, AUX, STATUS,
    HEALTH, MEAS) and ``held`` held inputs p1, p2 of 2: ``x+ = x + ref[0] w[0] + p1 + 3 p2``."""
    x, c = ca.SX.sym("x", 2), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", N_REF), ca.SX.sym("wind", N_WIND)
    ps = [ca.SX.sym(f"p{i + 1}", 2) for i in range(held)]
    drive = ref[0] * w[0] + sum((k * p for k, p in zip((1, 3), ps)), ca.SX.zeros(2))
    outs = [x + drive, c + 1, x[0] + c, 2 * x, c, -c, ca.vertcat(x, c)]
    return ca.Function("toy7", [x, c, ref, w, *ps], outs)


def test_the_c_loop_of_two_held_inputs_and_seven_outputs(tmp_path):
    """Source: the closed form of the module docstring, here ``x_N = x_0 + sum_k ref_k[0] w_k[0]
    + N (p1 + 3 p2)`` (two held inputs, as a tunable parametric loop's ``plant`` and ``gains``),
    and rollout_source's docstring: the outputs named as rollout_function's, the per-sample
    input ``winds`` by default, and the work it declares holds the step's work and two copies
    of each accumulator (where the outputs not asked for go)."""
    from workbench.simulation.rollout import compile_rollout, rollout_function

    N = 6
    rng = np.random.default_rng(2)
    refs, winds = rng.normal(size=(N, N_REF)), rng.normal(size=(N, N_WIND))
    x0, c0, p1, p2 = np.array([0.5, -1.0]), np.array([2.0]), np.array([0.25, -0.75]), np.array([1.5, 0.5])
    step = _seven_outputs(2)
    held = [("p1", 2), ("p2", 2)]
    fn = compile_rollout(step, N, "toy7_c", held=held, cache_dir=tmp_path).function
    assert fn.name_in() == ["x0", "ctrl_state0", "refs", "winds", "p1", "p2"]
    assert fn.name_out() == rollout_function(step, N, "toy7_vm", held=held).name_out() \
        == ["X", "CTRL", "U", "AUX", "STATUS", "HEALTH", "MEAS"]
    assert fn.sz_w() >= step.sz_w() + 2 * (2 + 1)
    X = _chunked(fn, N, x0, c0, refs, winds, [p1, p2])[0]
    x_want, _ = _expected(x0, c0, refs, winds, p1 + 3 * p2)
    np.testing.assert_allclose(X, x_want, rtol=1e-13, atol=1e-13)


def test_the_c_loop_of_an_mx_step_and_its_messages(tmp_path):
    """Source: CasADi's virtual machine (``mapaccum`` of the same MX step, an independent
    evaluation: the same bits), and rollout_source's messages (the sizes it found, the
    horizon it was given)."""
    x, c = ca.MX.sym("x", 2), ca.MX.sym("c")
    ref, w = ca.MX.sym("ref", N_REF), ca.MX.sym("wind", N_WIND)
    mx = ca.Function("toy_mx", [x, c, ref, w], [ca.sin(x) + ref[0] * w[0], c + 1, x[0] * c])
    N = 5
    rng = np.random.default_rng(4)
    refs, winds = rng.normal(size=(N, N_REF)), rng.normal(size=(N, N_WIND))
    x0, c0 = np.array([0.5, -1.0]), np.array([2.0])
    got = _chunked(_compiled(mx, N, tmp_path), N, x0, c0, refs, winds)
    want = _chunked(_rollout(mx, N), N, x0, c0, refs, winds)
    for g, v in zip(got, want):
        assert g.tobytes() == v.tobytes()
    assert '    case 3: return "winds";' in rollout_source(mx, 1, "dflt")  # the default per-sample input
    with pytest.raises(SimulationError, match=r"^a rollout needs at least one sample, found 0$"):
        rollout_source(mx, 0, "bad")
    bad = ca.Function("bad", [x, c, ref, w], [x[0], c + 1, c])
    with pytest.raises(SimulationError, match=r"^the step's first two outputs \(\[1, 1\]\) must be its first two "
                       r"inputs' \(\[2, 1\]\) next values$"):
        rollout_source(bad, 4, "bad")


# ----------------------------------------------------------------------- stop at divergence
def test_a_run_stops_after_the_chunk_of_its_first_nonzero_health(tmp_path):
    """Source: an analytic case, and the rule of workbench.simulation.health: a rollout
    stops after the chunk (the sample, for the python loop) where its health output is
    first nonzero. The toy step ``x+ = x + 1`` from ``x0 = 0`` with the health ``x >= 3``
    is unhealthy from sample 3 on (``x_3 = 3``): with chunks of 2 samples, chunks 0 and 1
    (samples 0-3) are evaluated, as given by the closed form ``x_{k+1} = k + 1``, and the
    rest of the horizon is not (left at 0); without ``stop_output`` all of it is."""
    x, c = ca.SX.sym("x"), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", N_REF), ca.SX.sym("wind", N_WIND)
    step = ca.Function("toyh", [x, c, ref, w], [x + 1, c, x, ca.vertcat(x, x), c, x >= 3])
    N, M = 10, 2
    refs, winds = np.zeros((N, N_REF)), np.zeros((N, N_WIND))
    x0, c0 = np.zeros(1), np.zeros(1)
    closed = np.arange(1.0, N + 1)
    for fn in (_rollout(step, M), _compiled(step, M, tmp_path)):
        full = _chunked(fn, M, x0, c0, refs, winds)
        np.testing.assert_array_equal(full[0][:, 0], closed)
        stopped = _chunked(fn, M, x0, c0, refs, winds, stop_output=5)
        np.testing.assert_array_equal(stopped[0][:4, 0], closed[:4])
        np.testing.assert_array_equal(stopped[0][4:, 0], 0.0)
        np.testing.assert_array_equal(stopped[5][:, 0], [0, 0, 0, 1] + [0] * 6)
    loop = _python_loop(step, x0, c0, refs, winds, stop_output=5)
    np.testing.assert_array_equal(loop[0][:, 0], np.r_[closed[:4], np.zeros(6)])
    np.testing.assert_array_equal(_python_loop(step, x0, c0, refs, winds)[0][:, 0], closed)


def test_a_step_that_fails_stops_the_rollout_with_its_error_code(tmp_path):
    """A step whose evaluation returns a nonzero code (a compiled C step can: CasADi's
    external API returns an int): the C loop of `rollout_source` returns that code at once,
    and `_chunked` raises SimulationError naming it, rather than reading the chunk's outputs
    as a result. The toy's step is made to fail from its sample counter c = 5 on (the second
    chunk of 4)."""
    step = _step(False)
    M = 4
    name = "toy_fails"
    src = rollout_source(step, M, name, "winds", [])
    call = f"flag = {name}_step(a, r, iw, w, 0);"
    assert src.count(call) == 1
    src = src.replace(call, call + " if (c[0] >= 5.0) flag = 3;")
    fn = compile_source(name, src, cache_dir=tmp_path).function
    x0, c0 = np.zeros(2), np.zeros(1)
    refs, winds = np.ones((12, len(REFERENCE))), np.ones((12, len(WIND)))
    with pytest.raises(SimulationError, match="returned error code 3"):
        _chunked(fn, M, x0, c0, refs, winds)
    X, C, _ = _chunked(fn, M, x0, c0, refs[:4], winds[:4])  # the first chunk alone: c = 1 .. 4
    np.testing.assert_array_equal(C.ravel(), [1, 2, 3, 4])
