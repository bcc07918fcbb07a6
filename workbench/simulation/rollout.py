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

* ``"compiled"`` (default): the chunk as C (:func:`rollout_source`): CasADi's code of the
  step Function, and a loop of ``M`` calls of it that reads sample ``k``'s state from where
  it wrote sample ``k - 1``'s output, with the signature of ``step.mapaccum(M)``. Compiled by
  ``gcc -O2 -shared -fPIC`` and loaded by :func:`casadi.external`, cached by the SHA-256
  of the C source (:mod:`workbench.simulation.build_cache`); called through
  :meth:`casadi.Function.buffer` on NumPy arrays (the inputs are padded to whole
  chunks once; outputs are written in place);
* ``"vm"``: ``step.mapaccum(M)`` (:func:`rollout_function`) evaluated by CasADi's virtual
  machine: the same numbers by another path (tests/test_rollout.py);
* ``"python"``: a plain Python loop calling the (same) step Function once per sample.
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np

from ..errors import SimulationError
from ..model.linearization import REF_SIZE
from .build_cache import CompiledFunction, compile_source
from .plant_vector import N_PLANT_PARAMETERS

__all__ = [
    "BACKENDS",
    "DEFAULT_CHUNK",
    "compile_rollout",
    "reference_samples",
    "rollout_source",
    "without_branches",
]


BACKENDS = ("compiled", "vm", "python")

#: The outputs of a rollout Function, both backends' (the closed-loop step's, one column per sample).
OUTPUT_NAMES = ("X", "CTRL", "U", "AUX", "STATUS", "HEALTH", "MEAS")

#: The index of the health code among them: a run stops where it is first nonzero.
HEALTH_OUTPUT = OUTPUT_NAMES.index("HEALTH")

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
    return ca.Function(name, ins, acc(*args), names, list(OUTPUT_NAMES[: step.n_out()]))


#: What :func:`without_branches` puts before CasADi's helpers: a select by bit mask.
_SELECT = """
#include <stdint.h>
#include <string.h>
/* workbench: (c ? b : 0) without a branch: the bits of b where c != 0 (NaN counts as true), else +0 */
static casadi_real wb_if_else_zero(casadi_real c, casadi_real b) {
  uint64_t m = -(uint64_t)(c != 0), u;
  memcpy(&u, &b, sizeof u);
  u &= m;
  memcpy(&b, &u, sizeof b);
  return b;
}
"""
#: CasADi's C99 fmax and fmin call the C library; these are the same comparisons inline, with
#: the semantics of CasADi's virtual machine: a NaN argument gives the other one, a tie the
#: first, +0 and -0 included (glibc's fmax and fmin give the second of a +0/-0 tie, measured:
#: the one case in which this rewrite changes a result; tests/test_rollout.py checks the
#: special values against the VM).
_MINMAX = (("  return fmax(x, y);", "  return x != x ? y : (y != y ? x : (x >= y ? x : y));"),
           ("  return fmin(x, y);", "  return x != x ? y : (y != y ? x : (x <= y ? x : y));"))
_IF_ELSE_ZERO = re.compile(r"\((a\d+)\?(a\d+):0\)")
#: CasADi's helper functions (``casadi_sq``, ``casadi_fabs``, ``casadi_sign``, ...) as it
#: defines them: not ``static``, so that in a shared library (``-fPIC``) gcc may not inline
#: them (another library could interpose them) and calls each one through the PLT.
_HELPER = re.compile(r"^(casadi_real|casadi_int|void|int) (casadi_\w+\()", re.MULTILINE)


def without_branches(src: str) -> str:
    """CasADi's C of an SX Function with the same numbers and fewer branches and calls.

    Three rewrites of the generated text, each giving the same bits as what it replaces:

    * ``(c?b:0)`` (CasADi's code of ``if_else(c, b, 0)``, ``OP_IF_ELSE_ZERO``) becomes a
      select by a bit mask. gcc compiles the ternary to a branch, and in a loop with
      rate limits, quantisation or sensor noise the condition changes from sample to
      sample: mispredicted branches. Measured on the realistic PP + output ISM loop
      (benchmarks/realism.py): about 7 % of its rollout.
    * the bodies of ``casadi_fmax`` / ``casadi_fmin``: a call of the C library's
      ``fmax`` / ``fmin`` becomes the same comparison inline, with the VM's semantics (the
      other argument for a NaN, the first for a tie: for a tie of +0 and -0 the C library
      gives the second, the one case where the rewrite changes a bit, now as the VM and
      the ``vm`` backend compute it).
    * CasADi's helpers (``casadi_sq``, ``casadi_fabs``, ``casadi_sign``, ...) become
      ``static``: gcc then inlines them, where in a shared library it calls each through
      the PLT (their names could be interposed). Measured on PP + output ISM's ideal
      rollout (``-fno-semantic-interposition``, which has the same effect): 7 % of its time.

    A text without these patterns is returned unchanged.
    """
    for a, b in _MINMAX:
        src = src.replace(a, b)
    src = _HELPER.sub(r"static \1 \2", src)
    if not _IF_ELSE_ZERO.search(src):
        return src
    head = "/* Symbol visibility in DLLs */"
    if head not in src:
        return src
    return _IF_ELSE_ZERO.sub(r"wb_if_else_zero(\1,\2)", src.replace(head, _SELECT + "\n" + head, 1))


def rollout_source(step: ca.Function, n: int, name: str, per_sample: str = "winds",
                   held: list[tuple[str, int]] = ()) -> str:
    """The C source of a rollout of ``n`` samples of ``step``: :func:`rollout_function`'s
    signature, without ``mapaccum``'s copies.

    CasADi generates ``step`` as ``<name>_step``. The exported ``<name>`` calls it ``n``
    times: sample ``k`` reads ``refs[:, k]`` and ``<per_sample>[:, k]`` in place, the held
    inputs as given, and the state and controller state that sample ``k - 1`` wrote into
    column ``k - 1`` of the outputs ``X`` and ``CTRL`` (``x0`` and ``ctrl_state0`` at
    ``k = 0``), and writes its outputs into column ``k`` of each output. ``mapaccum`` (CasADi
    3.8) instead copies both accumulators and every output through its work vector at
    each of its nested levels: measured on PP + output ISM, about a quarter of the time of
    the step itself. An output the caller does not ask for (a null pointer) is written to
    the work vector (the two accumulators, alternating) or not at all. Every input and
    output is dense (the step's outputs are densified). Same numbers as
    ``rollout_function(step, n, ...)`` bit for bit: the same generated step, in the same
    order (tests/test_rollout.py on toy steps; tests/test_closed_loop_checks.py on a 0.1 s PP run).
    """
    n = int(n)
    if n < 1:
        raise SimulationError(f"a rollout needs at least one sample, found {n}")
    if step.n_in() != 4 + len(held):
        raise SimulationError(f"the step takes {step.n_in()} inputs; a rollout needs 4 and the {len(held)} held")
    step_name = f"{name}_step"
    sym = step.sx_in() if step.is_a("SXFunction") else step.mx_in()
    step = ca.Function(step_name, sym, [ca.densify(o) for o in step.call(sym)], step.name_in(), step.name_out())
    ins = [step.numel_in(i) for i in range(step.n_in())]
    outs = [step.numel_out(i) for i in range(step.n_out())]
    if ins[:2] != outs[:2]:
        raise SimulationError(f"the step's first two outputs ({outs[:2]}) must be its first two inputs' ({ins[:2]}) next values")
    cg = ca.CodeGenerator(name, {"with_header": False})
    cg.add(step)
    body = without_branches(cg.dump())
    nx, nc = outs[0], outs[1]
    in_names = ["x0", "ctrl_state0", "refs", per_sample] + [h for h, _ in held]
    out_names = OUTPUT_NAMES[: step.n_out()]
    # dense sparsity patterns in CasADi's compact form {rows, columns, 1}
    sp_in = [(ins[0], 1), (ins[1], 1), (ins[2], n), (ins[3], n)] + [(s, 1) for s in ins[4:]]
    sp_out = [(s, n) for s in outs]
    sz_arg, sz_res = max(step.sz_arg(), len(ins)), max(step.sz_res(), len(outs))
    step_w = int(step.sz_w())
    lines = [body, f"/* {name}: {n} samples of {step_name}, one after the other (workbench.simulation.rollout) */"]
    for kind, pats in (("in", sp_in), ("out", sp_out)):
        for i, (r, c) in enumerate(pats):
            lines.append(f"static const casadi_int {name}_sp_{kind}{i}[3] = {{{r}, {c}, 1}};")
    a_held = "".join(f"    a[{4 + i}] = arg[{4 + i}];\n" for i in range(len(held)))
    r_rest = "".join(f"    r[{i}] = res[{i}] ? res[{i}] + k * {outs[i]} : 0;\n" for i in range(2, len(outs)))
    lines.append(f"""
CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real* a[{sz_arg}];
  casadi_real* r[{sz_res}];
  casadi_real* spare = w + {step_w};
  const casadi_real* x = arg[0];
  const casadi_real* c = arg[1];
  casadi_int k, i;
  int flag;
  for (i = 0; i < {sz_arg}; ++i) a[i] = 0;
  for (i = 0; i < {sz_res}; ++i) r[i] = 0;
  (void)mem;
  for (k = 0; k < {n}; ++k) {{
    a[0] = x;
    a[1] = c;
    a[2] = arg[2] ? arg[2] + k * {ins[2]} : 0;
    a[3] = arg[3] ? arg[3] + k * {ins[3]} : 0;
{a_held}    r[0] = res[0] ? res[0] + k * {nx} : spare + (k % 2) * {nx};
    r[1] = res[1] ? res[1] + k * {nc} : spare + 2 * {nx} + (k % 2) * {nc};
{r_rest}    flag = {step_name}(a, r, iw, w, 0);
    if (flag) return flag;
    x = r[0];
    c = r[1];
  }}
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}_checkout(void) {{ return 0; }}
CASADI_SYMBOL_EXPORT void {name}_release(int mem) {{ (void)mem; }}
CASADI_SYMBOL_EXPORT void {name}_incref(void) {{}}
CASADI_SYMBOL_EXPORT void {name}_decref(void) {{}}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_in(void) {{ return {len(ins)}; }}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_out(void) {{ return {len(outs)}; }}
CASADI_SYMBOL_EXPORT casadi_real {name}_default_in(casadi_int i) {{ (void)i; return 0; }}""")
    for kind, names in (("in", in_names), ("out", out_names)):
        cases = "".join(f'    case {i}: return "{nm}";\n' for i, nm in enumerate(names))
        lines.append(f"CASADI_SYMBOL_EXPORT const char* {name}_name_{kind}(casadi_int i) {{\n  switch (i) {{\n{cases}    default: return 0;\n  }}\n}}")
        cases = "".join(f"    case {i}: return {name}_sp_{kind}{i};\n" for i in range(len(names)))
        lines.append(f"CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_{kind}(casadi_int i) {{\n  switch (i) {{\n{cases}    default: return 0;\n  }}\n}}")
    sz_w = step_w + 2 * (nx + nc)
    lines.append(f"""CASADI_SYMBOL_EXPORT int {name}_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
  if (sz_arg) *sz_arg = {sz_arg};
  if (sz_res) *sz_res = {sz_res};
  if (sz_iw) *sz_iw = {int(step.sz_iw())};
  if (sz_w) *sz_w = {sz_w};
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}_work_bytes(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
  if (sz_arg) *sz_arg = {sz_arg}*sizeof(const casadi_real*);
  if (sz_res) *sz_res = {sz_res}*sizeof(casadi_real*);
  if (sz_iw) *sz_iw = {int(step.sz_iw())}*sizeof(casadi_int);
  if (sz_w) *sz_w = {sz_w}*sizeof(casadi_real);
  return 0;
}}
""")
    return "\n".join(lines)


def compile_rollout(step: ca.Function, n: int, name: str, per_sample: str = "winds",
                    held: list[tuple[str, int]] = (), *, cache_dir=None) -> CompiledFunction:
    """:func:`rollout_source` compiled to a shared library and loaded (cached by its source,
    :func:`workbench.simulation.build_cache.compile_source`)."""
    return compile_source(name, rollout_source(step, n, name, per_sample, held), cache_dir=cache_dir)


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


def _python_loop(fn: ca.Function, x0, c0, refs, winds, extra=(), stop_output: int | None = None):
    """The reference loop: one call of the step Function per sample.

    ``stop_output``: the index of an output (the closed loop's ``health``) whose nonzero
    value ends the run: the samples after the first such one are not evaluated and their
    outputs are left at 0 (a closed-loop step freezes its state from there on,
    :mod:`workbench.simulation.health`)."""
    N = refs.shape[0]
    outs = [np.zeros((N, fn.size1_out(i))) for i in range(fn.n_out())]
    x, c = x0, c0
    for k in range(N):
        res = fn(x, c, refs[k], winds[k], *extra)
        for i, r in enumerate(res):
            outs[i][k] = np.asarray(r).ravel()
        x, c = outs[0][k], outs[1][k]
        if stop_output is not None and outs[stop_output][k, 0] != 0:
            break
    return outs


def _chunked(fn: ca.Function, M: int, x0, c0, refs, winds, extra=(), stop_output: int | None = None):
    """Evaluate a rollout Function of ``M`` samples over the horizon, through its buffer.

    ``extra`` are inputs held over the horizon (:func:`held_inputs`: ``plant``, ``gains``);
    ``winds`` is the per-sample input (the wind, or the ``exo`` of a loop with sensors).
    ``stop_output``: as :func:`_python_loop`'s, checked after each chunk: the chunks after
    the one with the first nonzero value are not evaluated (their outputs stay 0).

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
        if stop_output is not None and np.any(outs[stop_output][sl] != 0):
            break
        xk = outs[0][(j + 1) * M - 1].copy()
        ck = outs[1][(j + 1) * M - 1].copy()
        del views
    return [o[:N] for o in outs]
