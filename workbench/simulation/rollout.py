"""Rolling a closed-loop step Function out over a horizon: the backends.

Rollout
-------
``step.mapaccum(M)`` (the first two inputs are the accumulators) evaluates ``M`` samples;
the horizon of ``N`` samples is covered by ``ceil(N/M)`` calls of that one Function
(:data:`DEFAULT_CHUNK` = 1000 samples per call, the last call padded and cut). Why not
``mapaccum(N)`` over the whole horizon: in CasADi 3.8 ``mapaccum`` builds a tower of nested
unrolled loops of at most ``base = 10`` iterations, so its generated C grows with
``log10 N`` (measured for PP + output ISM: 90 kB at N = 1000, 107 kB at N = 30000; a
single step is 55 kB) and embeds a zero array of N columns. With a fixed chunk the generated C does not depend on N at all (same bytes,
same cache key for every duration). ``chunk=None`` gives the whole-horizon
``mapaccum(N)`` anyway.

Backends (:data:`BACKENDS`):

* ``"compiled"`` (default): the chunk Function generated to C, compiled by
  ``gcc -O2 -shared -fPIC`` and loaded by :func:`casadi.external`, cached by the SHA-256
  of the C source (:mod:`workbench.simulation.build_cache`); called through
  :meth:`casadi.Function.buffer` on NumPy arrays (the inputs are padded to whole
  chunks once; outputs are written in place);
* ``"vm"``: the same chunk Function evaluated by CasADi's virtual machine;
* ``"python"``: a plain Python loop calling the (same) step Function once per sample.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import SimulationError
from ..model.linearization import REF_SIZE
from .plant_vector import N_PLANT_PARAMETERS

__all__ = [
    "BACKENDS",
    "DEFAULT_CHUNK",
    "reference_samples",
]


BACKENDS = ("compiled", "vm", "python")

#: Samples per call of the rolled-out Function (1 s at Ts = 1 ms).
DEFAULT_CHUNK = 1000


def reference_samples(reference, t: np.ndarray, *, memo: dict | None = None) -> np.ndarray:
    """``ref(t_k)`` (len(t), 18): the reference Function mapped over the sample times.

    ``reference.function().map(len(t))`` evaluated through its buffer (no conversions), so
    the 30 001 samples of the paper's run cost milliseconds. ``memo`` (a dict) keeps the
    mapped Function for the next call with the same reference and length.
    """
    t = np.ascontiguousarray(t, dtype=float).reshape(-1)
    f = reference.function()
    if f.n_in() != 1 or f.nnz_in(0) != 1 or f.nnz_out(0) != REF_SIZE:
        raise SimulationError(f"reference.function() must map a scalar t to ref ({REF_SIZE}), found {f}")
    out = np.zeros((t.size, REF_SIZE))
    if t.size:
        key = ("reference_map", id(f), t.size)
        hit = memo.get(key) if memo is not None else None
        if hit is None or hit[0] is not f:
            hit = (f, f.map(t.size))
            if memo is not None:
                memo[key] = hit
        buf, f_eval = hit[1].buffer()
        buf.set_arg(0, memoryview(t))
        buf.set_res(0, memoryview(out))
        f_eval()
    return out


def rollout_function(step: ca.Function, n: int, name: str, per_sample: str = "winds",
                     held: list[tuple[str, int]] = ()) -> ca.Function:
    """``step.mapaccum(n)`` as :func:`_chunked` takes it: ``(x0, ctrl_state0, refs,
    <per_sample>, *held)``, the first two accumulated, ``refs`` and ``per_sample`` one
    column per sample, each ``held`` input (name, size: ``plant``, ``gains``) one value
    for the whole horizon."""
    acc = step.mapaccum(f"{step.name()}_acc", n, 2)
    ins = [ca.MX.sym(acc.name_in(i), acc.sparsity_in(i)) for i in range(4)]
    names = ["x0", "ctrl_state0", "refs", per_sample]
    args = list(ins)
    for h, size in held:
        ins.append(ca.MX.sym(h, size))
        names.append(h)
        args.append(ca.repmat(ins[-1], 1, n))
    return ca.Function(name, ins, acc(*args), names, ["X", "CTRL", "U", "AUX", "STATUS", "HEALTH", "MEAS"][: step.n_out()])


def held_inputs(loop, plant=None, gains=None) -> list[np.ndarray]:
    """The inputs a run of ``loop`` holds over its horizon, checked: ``plant`` of a
    parametric loop (default its ``plant_parameters``), then ``gains`` of a tunable loop
    (default ``controller.tunable_values()``). SimulationError for one the loop does not
    take or of the wrong length."""
    extra = []
    if loop.parametric:
        pv = loop.plant_parameters if plant is None else np.ascontiguousarray(plant, dtype=float).reshape(-1)
        if pv.size != N_PLANT_PARAMETERS:
            raise SimulationError(f"plant: expected {N_PLANT_PARAMETERS} numbers, found {pv.size}")
        extra.append(pv)
    elif plant is not None:
        raise SimulationError("plant: only a parametric ClosedLoop takes plant parameters")
    if loop.tunable:
        names = loop.controller.tunable_names
        gv = loop.controller.tunable_values() if gains is None else np.ascontiguousarray(gains, dtype=float).reshape(-1)
        if gv.size != len(names):
            raise SimulationError(f"gains: expected {len(names)} numbers ({', '.join(names) or 'none'}), found {gv.size}")
        extra.append(gv)
    elif gains is not None:
        raise SimulationError("gains: only a tunable ClosedLoop takes gains; build it with tunable=True")
    return extra


def _python_loop(fn: ca.Function, x0, c0, refs, winds, extra=()):
    """The reference loop: one call of the step Function per sample."""
    N = refs.shape[0]
    outs = [np.empty((N, fn.size1_out(i))) for i in range(fn.n_out())]
    x, c = x0, c0
    for k in range(N):
        res = fn(x, c, refs[k], winds[k], *extra)
        for i, r in enumerate(res):
            outs[i][k] = np.asarray(r).ravel()
        x, c = outs[0][k], outs[1][k]
    return outs


def _chunked(fn: ca.Function, M: int, x0, c0, refs, winds, extra=()):
    """Evaluate a rollout Function of ``M`` samples over the horizon, through its buffer.

    ``extra`` are inputs held over the horizon (:func:`held_inputs`: ``plant``, ``gains``);
    ``winds`` is the per-sample input (the wind, or the ``exo`` of a loop with sensors).

    The inputs and outputs of ``fn`` are dense column-major (rows x M) matrices, i.e. the
    C-contiguous (M x rows) NumPy arrays used here: the results are written in place, the
    reference and wind are padded to a whole number of chunks (one copy).
    """
    N = refs.shape[0]
    n_chunks = -(-N // M)
    L = n_chunks * M
    R = np.empty((L, REF_SIZE))
    R[:N] = refs
    R[N:] = refs[-1]
    W = np.empty((L, winds.shape[1]))
    W[:N] = winds
    W[N:] = winds[-1]
    sizes = [fn.size1_out(i) for i in range(fn.n_out())]
    extra = [np.ascontiguousarray(e, dtype=float) for e in extra]
    expected_in = [x0.size, c0.size, REF_SIZE * M, W.shape[1] * M] + [e.size for e in extra]
    if fn.n_in() != len(expected_in) or [fn.nnz_in(i) for i in range(fn.n_in())] != expected_in or [fn.size2_out(i) for i in range(fn.n_out())] != [M] * len(sizes):
        raise SimulationError("the rollout Function does not have the expected signature")
    n_in = len(expected_in)
    outs = [np.zeros((L, s)) for s in sizes]
    buf, f_eval = fn.buffer()
    xk = np.array(x0, dtype=float)
    ck = np.array(c0, dtype=float)
    for j in range(n_chunks):
        sl = slice(j * M, (j + 1) * M)
        views = [xk, ck, R[sl], W[sl], *extra] + [o[sl] for o in outs]
        for i in range(n_in):
            buf.set_arg(i, memoryview(views[i]))
        for i in range(len(outs)):
            buf.set_res(i, memoryview(views[n_in + i]))
        f_eval()
        if buf.ret() != 0:
            raise SimulationError(f"the rollout Function returned error code {buf.ret()}")
        xk = outs[0][(j + 1) * M - 1].copy()
        ck = outs[1][(j + 1) * M - 1].copy()
        del views
    return [o[:N] for o in outs]
