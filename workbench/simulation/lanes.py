"""Rolling one closed loop out for several runs at once, one run per SIMD lane.

A campaign flies the same design on many perturbed plants, winds and sensor draws; a
tuner flies many gains on one scenario. Every such run executes the same operations in
the same order on other numbers, which is what a SIMD register does: here ``L`` runs
(*lanes*) are evaluated together by the same instructions, four to an AVX2 register.

The C is written from the step Function's own operations (:func:`lanes_source`): the SX
Function's instructions (``instruction_id``, ``instruction_input``, ...) become
statements on ``L``-wide vectors of doubles (gcc's vector extension), one per work
variable of the Function. What each operation computes in a lane is what CasADi's C of
the same operation computes for one run, so each lane gives the bits of the scalar
compiled rollout (:func:`workbench.simulation.rollout.rollout_source`), whose numbers are
those of CasADi's virtual machine:

* ``+ - * /``, negation, ``sq`` (``x*x``), ``twice`` (``2.*x``), ``inv`` (``1./x``): the
  vector instructions, which round each lane as the scalar ones do (no ``-ffast-math``,
  ``-ffp-contract=off``, so no fused multiply-add either);
* comparisons and ``not``/``and``/``or``: a lane mask turned into 1.0 or +0.0 (C's
  ``(x<y)`` as a double), NaN compared as C compares it;
* ``if_else(c, b, 0)``: the bits of ``b`` where ``c != 0`` (NaN counts as true), else +0;
* ``fmin``/``fmax`` as the scalar rollout's rewrite writes them (:data:`~workbench.simulation.rollout._MINMAX`);
* the C library's functions (``sin``, ``cos``, ``tan``, ``atan2``, ``sqrt``, ``floor``,
  ...): called once per lane, the same function on the same double, so the same result
  (gcc pairs a lane's ``sin`` and ``cos`` into one ``sincos``, as it does for the scalar
  code).

tests/test_lanes.py checks each operation on special values against the scalar rollout's
C of it, bit for bit (and against CasADi's virtual machine, number for number: its ``log`` of a
negative number is +NaN where the C library's is -NaN), and whole closed loops (ideal, with
servos and sensors, diverging) lane by lane against the scalar compiled rollout, bit for bit.

The loop over the samples is in the C as well: the state and the controller state stay
in vectors from one sample to the next, and the run stops at the first sample at which
every lane is unhealthy (:mod:`workbench.simulation.health`: a lane's state is frozen
from its first unhealthy sample on, so nothing after it is read).

Calling convention of the exported ``int <name>(int n, const double **in, double **out)``
(:mod:`ctypes`, no CasADi): ``in`` holds ``refs`` (one ``n x 18`` array, the reference
that every lane flies), then per lane its ``x0``, ``ctrl_state0``, per-sample input
(``n x n_exo``) and held inputs; ``out`` per output and lane an ``n x size`` array
(row ``k`` = sample ``k``, as the scalar rollout's). It returns the number of samples
evaluated (``n``, or fewer when every lane diverged), or -1 when the processor lacks the
instructions the library was built for (checked before anything is read).

Speed: the C library's functions cost per lane as before; the arithmetic, most of a step,
is shared by the lanes (benchmarks/bench_montecarlo.py prints the campaign's throughput).
"""

from __future__ import annotations

import ctypes
import functools
import platform
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import CodegenError, SimulationError
from ..model.linearization import REF_SIZE
from .assembly import assemble_result, run_settings
from .build_cache import build_library, place_library

if TYPE_CHECKING:
    from .closed_loop import ClosedLoop
    from .result import SimResult
    from .scenario import Scenario

__all__ = ["LANES", "LaneRollout", "compile_lanes", "install_lanes", "lane_description", "lane_flags", "lanes_source", "loop_lanes", "run_lanes", "supported_lanes"]

#: Runs per call: four doubles fill an AVX2 register.
LANES = 4

_UNARY_LIBM = {
    ca.OP_SQRT: "sqrt", ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_ASIN: "asin",
    ca.OP_ACOS: "acos", ca.OP_ATAN: "atan", ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_SINH: "sinh",
    ca.OP_COSH: "cosh", ca.OP_TANH: "tanh", ca.OP_ASINH: "asinh", ca.OP_ACOSH: "acosh",
    ca.OP_ATANH: "atanh", ca.OP_ERF: "erf", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil",
    ca.OP_FABS: "fabs", ca.OP_LOG1P: "log1p", ca.OP_EXPM1: "expm1",
}
_BINARY_LIBM = {
    ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_ATAN2: "atan2", ca.OP_FMOD: "fmod",
    ca.OP_HYPOT: "hypot", ca.OP_COPYSIGN: "copysign", ca.OP_REMAINDER: "remainder",
}
#: Each other operation's statement on the lane vectors ``a``, ``b``: what CasADi's C of it
#: computes for one run (module docstring; the ``wb_`` helpers are in :func:`_prelude`).
_TEMPLATES = {
    ca.OP_ASSIGN: "{a}", ca.OP_ADD: "{a} + {b}", ca.OP_SUB: "{a} - {b}", ca.OP_MUL: "{a} * {b}",
    ca.OP_DIV: "{a} / {b}", ca.OP_NEG: "-{a}", ca.OP_SQ: "{a} * {a}", ca.OP_TWICE: "2. * {a}",
    ca.OP_INV: "1. / {a}", ca.OP_LT: "wb_bool({a} < {b})", ca.OP_LE: "wb_bool({a} <= {b})",
    ca.OP_EQ: "wb_bool({a} == {b})", ca.OP_NE: "wb_bool({a} != {b})", ca.OP_NOT: "wb_bool({a} == 0)",
    ca.OP_AND: "wb_bool(({a} != 0) & ({b} != 0))", ca.OP_OR: "wb_bool(({a} != 0) | ({b} != 0))",
    ca.OP_IF_ELSE_ZERO: "wb_select({a}, {b})", ca.OP_FMIN: "wb_fmin({a}, {b})", ca.OP_FMAX: "wb_fmax({a}, {b})",
    ca.OP_SIGN: "wb_sign({a})",
}


def _prelude(lanes: int, guard: str | None) -> str:
    width = 8 * lanes
    check = (f'  __builtin_cpu_init();\n  if (!__builtin_cpu_supports("{guard}")) return -1;\n' if guard else "")
    return f"""/* workbench.simulation.lanes: {lanes} runs per vector (generated, do not edit) */
#include <math.h>
#include <stddef.h>
#define WB_L {lanes}
typedef double wb_v __attribute__((vector_size({width})));
typedef long wb_m __attribute__((vector_size({width})));
static inline wb_v wb_set1(double x) {{ wb_v r; for (int l = 0; l < WB_L; ++l) r[l] = x; return r; }}
/* C's (x<y) as a double: 1.0 where the mask is set, +0.0 elsewhere */
static inline wb_v wb_bool(wb_m m) {{ return (wb_v)(m & (wb_m)wb_set1(1.0)); }}
/* if_else(c, b, 0): the bits of b where c != 0 (NaN counts as true), else +0 */
static inline wb_v wb_select(wb_v c, wb_v b) {{ return (wb_v)((c != 0) & (wb_m)b); }}
static inline wb_v wb_fmax(wb_v x, wb_v y) {{
  wb_v r; for (int l = 0; l < WB_L; ++l) r[l] = x[l] != x[l] ? y[l] : (y[l] != y[l] ? x[l] : (x[l] >= y[l] ? x[l] : y[l]));
  return r;
}}
static inline wb_v wb_fmin(wb_v x, wb_v y) {{
  wb_v r; for (int l = 0; l < WB_L; ++l) r[l] = x[l] != x[l] ? y[l] : (y[l] != y[l] ? x[l] : (x[l] <= y[l] ? x[l] : y[l]));
  return r;
}}
static inline wb_v wb_sign(wb_v x) {{
  wb_v r; for (int l = 0; l < WB_L; ++l) r[l] = x[l] < 0 ? -1 : x[l] > 0 ? 1 : x[l];
  return r;
}}
static int wb_cpu_ok(void) {{
{check}  return 0;
}}
"""


def _libm1(fn: str, a: str, lanes: int) -> str:
    return "(wb_v){" + ", ".join(f"{fn}({a}[{lane}])" for lane in range(lanes)) + "}"


def _libm2(fn: str, a: str, b: str, lanes: int) -> str:
    return "(wb_v){" + ", ".join(f"{fn}({a}[{lane}], {b}[{lane}])" for lane in range(lanes)) + "}"


def _constant(v: float) -> str:
    if np.isnan(v):
        return "wb_set1(NAN)"
    if np.isinf(v):
        return f"wb_set1({'-' if v < 0 else ''}INFINITY)"
    return f"wb_set1({float(v).hex()})"


def lanes_source(step: ca.Function, name: str, lanes: int = LANES, n_held: int = 0,
                 guard: str | None = None) -> str:
    """The C source of a rollout of ``step`` for ``lanes`` runs at once (module docstring).

    Parameters
    ----------
    step : casadi.Function
        A closed-loop step (:attr:`workbench.simulation.ClosedLoop.step_expanded`): inputs
        ``x, ctrl_state, ref, <per-sample>, *held``, its first two outputs the next ``x``
        and ``ctrl_state``, an output ``health`` (index 5) whose nonzero value freezes a
        lane. Expanded to SX if it is not; every input must be dense.
    name : str
        The exported C function's name.
    lanes : int
        Runs per call (the vector width in doubles).
    n_held : int
        How many inputs after the per-sample one are held over the horizon.
    guard : str, optional
        A ``__builtin_cpu_supports`` feature (``"avx2"``) the library checks before it runs.

    Raises
    ------
    SimulationError
        A step of another shape, or an operation this generator does not write (the
        caller then uses the scalar rollout).
    """
    f = step if step.is_a("SXFunction") else step.expand()
    sym = f.sx_in()
    f = ca.Function(f"{name}_step", sym, [ca.densify(o) for o in f.call(sym)])
    n_in, n_out = f.n_in(), f.n_out()
    if n_in != 4 + n_held or n_out < 6:
        raise SimulationError(f"a lane rollout needs a step of 4 + {n_held} inputs and at least 6 outputs, "
                              f"found {n_in} and {n_out}")
    if any(not f.sparsity_in(i).is_dense() for i in range(n_in)):
        raise SimulationError("a lane rollout needs dense step inputs")
    size_in = [f.nnz_in(i) for i in range(n_in)]
    size_out = [f.nnz_out(i) for i in range(n_out)]
    nx, nc = size_out[0], size_out[1]
    if size_in[:2] != [nx, nc] or size_in[2] != REF_SIZE or size_out[5] != 1:
        raise SimulationError("a lane rollout needs a step whose first two outputs are its first two inputs' "
                              f"next values, a reference of {REF_SIZE} and a scalar health output")
    L = int(lanes)
    n_exo = size_in[3]
    body: list[str] = []
    used: set[int] = set()
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i, o = f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_OUTPUT:
            src = f"w{i[0]}"
            out, nz = o[0], o[1]
            if out == 0:
                body.append(f"    Xn[{nz}] = {src};")
            elif out == 1:
                body.append(f"    Cn[{nz}] = {src};")
            if out == 5:
                body.append(f"    H = {src};")
            if out >= 2:
                body.append(f"    for (l = 0; l < WB_L; ++l) out[{out * L} + l][k * {size_out[out]} + {nz}] = {src}[l];")
            continue
        r = f"w{o[0]}"
        used.add(o[0])
        a = f"w{i[0]}" if len(i) else ""
        b = f"w{i[1]}" if len(i) > 1 else ""
        if op == ca.OP_INPUT:
            inp, nz = i[0], i[1]
            if inp == 0:
                e = f"X[{nz}]"
            elif inp == 1:
                e = f"C[{nz}]"
            elif inp == 2:
                e = f"wb_set1(refs[k * {REF_SIZE} + {nz}])"
            elif inp == 3:
                e = "(wb_v){" + ", ".join(f"in[{1 + (3 + n_held) * lane + 2}][k * {n_exo} + {nz}]"
                                          for lane in range(L)) + "}"
            else:
                e = f"P{inp - 4}[{nz}]"
        elif op == ca.OP_CONST:
            e = _constant(f.instruction_constant(k))
        elif op in _TEMPLATES:
            e = _TEMPLATES[op].format(a=a, b=b)
        elif op in _UNARY_LIBM:
            e = _libm1(_UNARY_LIBM[op], a, L)
        elif op in _BINARY_LIBM:
            e = _libm2(_BINARY_LIBM[op], a, b, L)
        else:
            raise SimulationError(f"the lane rollout does not write CasADi operation {op}; use the scalar rollout")
        body.append(f"    {r} = {e};")
    held_decl = []
    for j in range(n_held):
        m = size_in[4 + j]
        held_decl.append(f"  wb_v P{j}[{max(m, 1)}];")
        held_decl.append(f"  for (i = 0; i < {m}; ++i) for (l = 0; l < WB_L; ++l) P{j}[i][l] = in[1 + {3 + n_held} * l + {3 + j}][i];")
    per_lane = 3 + n_held
    work = "  wb_v " + ", ".join(f"w{j}" for j in sorted(used)) + ";" if used else ""
    return _prelude(L, guard) + f"""
/* {name}: {L} runs of {f.name()} ({f.n_instructions()} instructions per sample) */
int {name}(int n, const double **in, double **out) {{
  const double *refs = in[0];
  wb_v X[{nx}], C[{nc}], Xn[{nx}], Cn[{nc}], H;
  int i, l, k, alive;
{work}
  if (wb_cpu_ok()) return -1;
  for (i = 0; i < {nx}; ++i) for (l = 0; l < WB_L; ++l) X[i][l] = in[1 + {per_lane} * l + 0][i];
  for (i = 0; i < {nc}; ++i) for (l = 0; l < WB_L; ++l) C[i][l] = in[1 + {per_lane} * l + 1][i];
{chr(10).join(held_decl)}
  for (k = 0; k < n; ++k) {{
{chr(10).join(body)}
    for (l = 0; l < WB_L; ++l) {{
      for (i = 0; i < {nx}; ++i) out[0 * WB_L + l][k * {nx} + i] = Xn[i][l];
      for (i = 0; i < {nc}; ++i) out[1 * WB_L + l][k * {nc} + i] = Cn[i][l];
    }}
    for (i = 0; i < {nx}; ++i) X[i] = Xn[i];
    for (i = 0; i < {nc}; ++i) C[i] = Cn[i];
    alive = 0;
    for (l = 0; l < WB_L; ++l) alive |= H[l] == 0;
    if (!alive) return k + 1;
  }}
  return n;
}}
"""


@functools.lru_cache(maxsize=1)
def _cpu_flags() -> frozenset[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return frozenset()
    for line in text.splitlines():
        if line.startswith("flags"):
            return frozenset(line.split(":", 1)[1].split())
    return frozenset()


def supported_lanes() -> tuple[int, tuple[str, ...], str | None]:
    """``(lanes, compiler flags, cpu feature)`` for this machine: 4 lanes in AVX2 registers
    on an x86-64 processor that has AVX2 (the library then checks the feature before it
    runs), else 2 lanes in the SSE2 registers every x86-64 (and other 64-bit) processor has."""
    if platform.machine() in ("x86_64", "AMD64") and "avx2" in _cpu_flags():
        return LANES, ("-mavx2",), "avx2"
    return 2, (), None


def lane_flags(extra: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The compiler flags of a lane rollout: ``-O2``, no contraction into fused multiply-adds
    and no ``errno`` for the C library's functions (neither changes a result's bits), and
    ``extra`` (the vector extension)."""
    return ("-O2", "-ffp-contract=off", "-fno-math-errno", *extra)


@dataclass
class LaneRollout:
    """A compiled lane rollout, called through :mod:`ctypes`.

    Attributes
    ----------
    name : str
        The C function's name.
    lanes : int
        Runs per call.
    library : Path
        The shared library in the build cache.
    sizes_in : tuple of int
        Per lane: ``x0``, ``ctrl_state0``, the per-sample input's width, and the held inputs'.
    sizes_out : tuple of int
        Each output's rows per sample.
    compiled : bool
        Whether this build ran the compiler.
    key : str
        The build cache's key of the library (:func:`~workbench.simulation.build_cache.source_key`).
    """

    name: str
    lanes: int
    library: Path
    sizes_in: tuple[int, ...]
    sizes_out: tuple[int, ...]
    compiled: bool
    key: str = ""

    def __post_init__(self):
        try:
            self._lib = ctypes.CDLL(str(self.library))
        except OSError as exc:
            raise CodegenError(f"cannot load the lane rollout {self.library} (built for another machine?): {exc}") from exc
        fn = getattr(self._lib, self.name)
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_void_p)]
        self._fn = fn
        self._lock = threading.Lock()

    def __call__(self, refs: np.ndarray, runs: list[tuple]) -> tuple[list[list[np.ndarray]], int]:
        """Roll ``len(runs) <= lanes`` runs out over the horizon of ``refs`` (``N x 18``).

        Each run is ``(x0, ctrl_state0, per_sample, *held)`` (``per_sample`` is ``N x
        width``). Returns per run its outputs (``N x size`` arrays, as the scalar rollout's,
        zero after the sample where every lane had diverged) and the number of samples
        evaluated. Lanes beyond ``len(runs)`` repeat the first run; their outputs are dropped.
        """
        n_runs = len(runs)
        if not 1 <= n_runs <= self.lanes:
            raise SimulationError(f"a lane rollout takes 1 to {self.lanes} runs, found {n_runs}")
        refs = np.ascontiguousarray(refs, dtype=float)
        N = refs.shape[0]
        if refs.ndim != 2 or refs.shape[1] != REF_SIZE:
            raise SimulationError(f"refs: expected N x {REF_SIZE}, found {refs.shape}")
        keep = [refs]
        lanes = list(runs) + [runs[0]] * (self.lanes - n_runs)
        for run in lanes:
            if len(run) != len(self.sizes_in):
                raise SimulationError(f"a lane run has {len(self.sizes_in)} inputs, found {len(run)}")
            for j, (arr, size) in enumerate(zip(run, self.sizes_in)):
                a = np.ascontiguousarray(arr, dtype=float)
                want = (N, size) if j == 2 else (size,)
                if a.shape != want and not (j != 2 and a.size == size):
                    raise SimulationError(f"lane input {j}: expected shape {want}, found {a.shape}")
                keep.append(a)
        # not zeroed here (a memset of every output, about a millisecond a run): the C writes
        # every row it evaluates, and the rows after the last are zeroed below
        outs = [[np.empty((N, s)) for s in self.sizes_out] for _ in range(self.lanes)]
        ptr_in = (ctypes.c_void_p * len(keep))(*[a.ctypes.data for a in keep])
        ptr_out = (ctypes.c_void_p * (self.lanes * len(self.sizes_out)))(
            *[outs[lane][o].ctypes.data for o in range(len(self.sizes_out)) for lane in range(self.lanes)])
        with self._lock:  # one call at a time per library (the arrays are this call's own)
            done = self._fn(N, ptr_in, ptr_out)
        del keep
        if done < 0:
            raise SimulationError("this processor lacks the vector instructions the lane rollout was built for")
        for lane in outs[:n_runs]:
            for o in lane:
                o[done:] = 0.0
        return outs[:n_runs], done


def compile_lanes(step: ca.Function, name: str, n_held: int = 0, *, lanes: int | None = None,
                  cache_dir=None) -> LaneRollout:
    """:func:`lanes_source` for this machine (:func:`supported_lanes`, or ``lanes`` runs
    in baseline registers), compiled into the build cache unless there, and loaded."""
    if lanes is None:
        L, extra, guard = supported_lanes()
    else:
        L, extra, guard = int(lanes), (), None
    src = lanes_source(step, name, L, n_held, guard)
    f = step if step.is_a("SXFunction") else step.expand()
    key, lib, _, compiled = build_library(name, src, cache_dir=cache_dir, flags=lane_flags(extra))
    sizes_in = tuple(f.nnz_in(i) for i in range(f.n_in()) if i != 2)  # x0, ctrl_state0, per sample, held
    sizes_out = tuple(f.size1_out(i) * f.size2_out(i) for i in range(f.n_out()))
    return LaneRollout(name=name, lanes=L, library=lib, sizes_in=sizes_in, sizes_out=sizes_out, compiled=compiled,
                       key=key)


def install_lanes(description: dict, data: bytes, *, cache_dir=None) -> LaneRollout:
    """A lane rollout built elsewhere, put in this process's cache under its key and loaded,
    with no compiler (:func:`~workbench.simulation.build_cache.place_library`): ``data`` is
    its library's bytes and ``description`` the :func:`lane_description` of it (a campaign's
    client ships both)."""
    d = dict(description)
    lib = place_library(d["name"], d["key"], data, cache_dir=cache_dir)
    return LaneRollout(name=d["name"], lanes=int(d["lanes"]), library=lib, sizes_in=tuple(d["sizes_in"]),
                       sizes_out=tuple(d["sizes_out"]), compiled=False, key=d["key"])


def lane_description(built: LaneRollout) -> dict:
    """What :func:`install_lanes` needs besides the library's bytes (plain data, picklable)."""
    return {"name": built.name, "key": built.key, "lanes": built.lanes, "sizes_in": list(built.sizes_in),
            "sizes_out": list(built.sizes_out)}


def loop_lanes(loop: ClosedLoop, *, cache_dir: str | PathLike[str] | None = None) -> LaneRollout:
    """The lane rollout of a :class:`~workbench.simulation.ClosedLoop`'s SX step, built once
    per loop structure (kept with the loop's builds, so shared with its :func:`copy.copy`
    variants, as a campaign makes them for other sensor numbers)."""
    key = ("lanes", None if cache_dir is None else str(cache_dir))
    if key not in loop._built:
        shipped = getattr(loop, "shipped_lanes", None)  # a campaign's shipped loop carries its library
        built = shipped(cache_dir) if shipped is not None else None
        loop._built[key] = built if built is not None else compile_lanes(
            loop.step_expanded, f"{loop.name}_lanes{loop._tag}", len(loop._held), cache_dir=cache_dir)
    return loop._built[key]


def run_lanes(
    loop: ClosedLoop,
    scenarios: Sequence[Scenario],
    *,
    plants: Sequence[np.ndarray] | None = None,
    gains: Sequence[np.ndarray] | None = None,
    loops: Sequence[ClosedLoop] | None = None,
    cache_dir: str | PathLike[str] | None = None,
    keep_controller_state: bool = True,
    design_name: str | None = None,
) -> list[SimResult]:
    """Simulate several scenarios of ``loop`` together, one per SIMD lane: the
    :meth:`~workbench.simulation.ClosedLoop.run` of each, bit for bit (module docstring), in
    less time.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop (any: ideal, with servos and sensors, parametric, tunable).
    scenarios : sequence of Scenario
        One per run, all of the same reference and horizon (their winds, seeds and, with
        ``loops``, sensors differ); any number (called in groups of the lane width).
    plants, gains : sequences of arrays, optional
        Per run, as :meth:`~workbench.simulation.ClosedLoop.run`'s ``plant`` and ``gains``.
    loops : sequence of ClosedLoop, optional
        Per run, the loop it flies: ``loop`` or a copy of it that shares its builds
        (:func:`copy.copy` with other sensor numbers of the same structure, as a campaign
        makes them); default ``loop`` for every run.
    cache_dir, keep_controller_state, design_name
        As :meth:`~workbench.simulation.ClosedLoop.run`'s.

    Returns
    -------
    list of SimResult
        In the order of ``scenarios``; ``settings["lanes"]`` states the lane width.

    Raises
    ------
    SimulationError
        What :meth:`~workbench.simulation.ClosedLoop.run` raises; runs of another reference or horizon; a
        loop not sharing ``loop``'s builds; a step the lane generator does not write (use ``run``).
    CodegenError
        The lane rollout could not be built.
    """
    n = len(scenarios)
    loops = [loop] * n if loops is None else list(loops)
    plants = [None] * n if plants is None else list(plants)
    gains = [None] * n if gains is None else list(gains)
    if not (len(loops) == len(plants) == len(gains) == n):
        raise SimulationError(f"run_lanes: {n} scenarios, {len(plants)} plants, {len(gains)} gains, {len(loops)} loops")
    if any(lp._built is not loop._built for lp in loops):
        raise SimulationError("run_lanes: every loop must be ``loop`` or a copy of it that shares its builds")
    if n == 0:
        return []
    t_build = time.perf_counter()
    lanes = loop_lanes(loop, cache_dir=cache_dir)
    build = time.perf_counter() - t_build
    results: list[SimResult] = []
    for start in range(0, n, lanes.lanes):
        group = range(start, min(n, start + lanes.lanes))
        t_prep = time.perf_counter()
        inputs = [loops[j]._inputs(scenarios[j], plants[j], gains[j]) for j in group]
        first = inputs[0] if start == 0 else first  # every group flies the first run's reference and horizon
        refs = first[3]
        if any(inp[1] != first[1] or not np.array_equal(inp[3], refs) for inp in inputs):
            raise SimulationError("run_lanes: every run must fly the same reference over the same horizon")
        prepare = (time.perf_counter() - t_prep) / len(group)
        N = inputs[0][1]
        t_run = time.perf_counter()
        raw, _ = lanes(refs[:N], [(inp[6], inp[7], inp[5], *inp[8]) for inp in inputs])
        run_time = (time.perf_counter() - t_run) / len(group)
        info = {"library": lanes.library.name, "compiled_now": lanes.compiled}
        for j, inp, out in zip(group, inputs, raw):
            Ts, N, t, refs_j, winds, exo, x0, c0, extra = inp
            lp = loops[j]
            settings = run_settings(lp, scenarios[j], Ts, N, "compiled", None, True, info,
                                    None if plants[j] is None else extra[0])
            settings["lanes"] = lanes.lanes
            if lp.tunable:
                settings["gains"] = dict(zip(lp.controller.tunable_names, map(float, extra[-1])))
            timing = {"prepare": prepare, "build": build, "run": run_time}
            t_post = time.perf_counter()
            results.append(assemble_result(lp, design_name or lp.name, t, x0, c0, refs_j, winds, out, settings,
                                           timing, keep_controller_state))
            timing["assemble"] = time.perf_counter() - t_post
    return results
