"""Time one controller step: the generated C against CasADi, printed as ratios.

    .venv/bin/python benchmarks/bench_codegen.py [--design pp_ism] [--calls 1000000]

Measured, per step (median over batches):

* ``C <name>_step``: the generated library, from a C harness (``clock_gettime``, batches of
  1000 calls, >= 10^6 calls in all), 64 admissible state/measurement/reference vectors
  cycled (each call starts from a copy of one of the states, so none ends at a guard);
  the baseline (1.0x). Target: <= 500 ns.
* ``C <name>_law``: the CasADi-generated function alone (no guards, no copies).
* ``CasADi VM, mapaccum``: the same Function evaluated step by step by CasADi's virtual
  machine, state carried from step to step inside one ``mapaccum`` call (no Python).
* ``CasADi from Python``: ``Controller.step(state, meas, ref)`` called from Python.
* ``ctypes from Python``: the C library called per step through ``workbench.codegen.load_c``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "@name@.h"
#include "@name@_law.h"

#define P(x) @name@_##x
#define M(x) @NAME@_##x
#define NV 64
#define BATCH 1000

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    long calls = argc > 1 ? atol(argv[1]) : 1000000L;
    long batches = calls / BATCH, b, i;
    double *t_step = malloc(sizeof(double) * (size_t)batches);
    double *t_law = malloc(sizeof(double) * (size_t)batches);
    static P(meas) meas[NV];
    static P(ref) ref[NV];
    static P(state) states[NV];
    P(state) s;
    P(out) o;
    volatile double sink = 0.0;
    int k, j;
    long bad = 0;
    /* law-only buffers */
    double xn[M(N_STATE)], u[M(N_U)], a[M(N_AUX)], st, w[@sz_w@ + 1];
    long long iw[@sz_iw@ + 1];
    const double *arg[@sz_arg@];
    double *res[@sz_res@];

    if (!t_step || !t_law) return 2;
    /* NV admissible inputs near hover; every call starts from one of NV admissible states
     * (a struct copy), so no call ends at a guard and the full law is timed */
    for (k = 0; k < NV; ++k) {
        memset(&meas[k], 0, sizeof meas[k]);
        memset(&ref[k], 0, sizeof ref[k]);
        for (j = 0; j < 3; ++j) {
            meas[k].P[j] = 0.01 * (double)((k * 7 + j * 3) % 11 - 5);
            meas[k].V[j] = 0.002 * (double)((k * 5 + j) % 7 - 3);
            meas[k].omega[j] = 0.001 * (double)((k * 3 + j * 2) % 9 - 4);
            ref[k].P_d[0][j] = 0.02 * (double)((k + j) % 5 - 2);
        }
        meas[k].Theta[0] = 0.001 * (double)(k % 13 - 6);
        meas[k].Theta[1] = 0.001 * (double)(k % 17 - 8);
        meas[k].Theta[2] = 0.001 * (double)(k % 19 - 9);
        P(init)(&states[k]);
        states[k].x[M(STATE_T_M)] *= 1.0 + 0.001 * (double)(k % 7 - 3);
        states[k].x[M(STATE_STARTED)] = (double)(k % 2);
        for (j = 3; j < M(N_STATE); ++j) states[k].x[j] = 1e-3 * (double)((k + j) % 5 - 2);
    }
    for (i = 0; i < 20000; ++i) { /* warm-up */
        s = states[i % NV];
        bad += P(step)(&s, &meas[i % NV], &ref[i % NV], &o) != M(STATUS_OK);
        sink += o.u_c[0];
    }
    for (b = 0; b < batches; ++b) {
        double t0 = now();
        for (i = 0; i < BATCH; ++i) {
            s = states[i % NV];
            bad += P(step)(&s, &meas[i % NV], &ref[i % NV], &o) != M(STATUS_OK);
            sink += o.u_c[0] + s.x[0];
        }
        t_step[b] = (now() - t0) / BATCH;
    }
    for (j = 0; j < @sz_arg@; ++j) arg[j] = 0;
    for (j = 0; j < @sz_res@; ++j) res[j] = 0;
    res[0] = u; res[1] = xn; res[2] = a; res[3] = &st;
    for (b = 0; b < batches; ++b) {
        double t0 = now();
        for (i = 0; i < BATCH; ++i) {
            arg[0] = states[i % NV].x;
            arg[1] = meas[i % NV].P;
            arg[2] = ref[i % NV].P_d[0];
            P(law)(arg, res, iw, w, 0);
            sink += u[0] + xn[0] + st;
        }
        t_law[b] = (now() - t0) / BATCH;
    }
    qsort(t_step, (size_t)batches, sizeof(double), cmp);
    qsort(t_law, (size_t)batches, sizeof(double), cmp);
    printf("%ld %.6e %.6e %.6e %ld %g\n", batches * BATCH, t_step[batches / 2], t_law[batches / 2],
           t_step[batches / 10], bad, (double)sink);
    free(t_step);
    free(t_law);
    return 0;
}
"""


def _median_per_call(fn, n_calls: int, batch: int) -> float:
    times = []
    for _ in range(max(1, n_calls // batch)):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        times.append((time.perf_counter() - t0) / batch)
    return statistics.median(times)


def main(argv=None) -> int:
    from workbench.codegen import CFLAGS, LAW_CFLAGS, build_c, generate_c, load_c
    from workbench.design import load_design

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--design", default="pp_ism", help="design file stem in designs/jiang2019 (default pp_ism)")
    ap.add_argument("--calls", type=int, default=1_000_000, help="C calls (>= 10^6 for the report)")
    ap.add_argument("--python-calls", type=int, default=20_000, help="calls from Python")
    args = ap.parse_args(argv)

    design = load_design(ROOT / "designs" / "jiang2019" / f"{args.design}.yaml")
    step = design.controller.step
    name = design.name
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / name
        res = generate_c(design, out)
        lib = build_c(out)
        w = res.description["work"]
        src = (HARNESS.replace("@name@", name).replace("@NAME@", name.upper())
               .replace("@sz_arg@", str(max(1, w["sz_arg"]))).replace("@sz_res@", str(max(1, w["sz_res"])))
               .replace("@sz_iw@", str(w["sz_iw"])).replace("@sz_w@", str(w["sz_w"])))
        harness = out / "bench.c"
        harness.write_text(src)
        exe = out / "bench"
        # the library's flags (the harness's own -Wno-unused-parameter: the law file's relaxation)
        subprocess.run(["gcc", *[f for f in CFLAGS if f != "-fPIC"], "-I", str(out),
                        str(harness), str(out / f"{name}.c"), str(out / f"{name}_law.c"), *LAW_CFLAGS,
                        "-o", str(exe), "-lm"], check=True)
        proc = subprocess.run([str(exe), str(args.calls)], check=True, capture_output=True, text=True)
        calls, t_c, t_law, t_c_p10, bad, _ = proc.stdout.split()
        t_c, t_law, t_c_p10 = float(t_c), float(t_law), float(t_c_p10)

        rng = np.random.default_rng(0)
        x0 = design.controller.initial_state()
        meas = rng.normal(size=12) * 1e-2
        ref = np.zeros(18)
        t_py = _median_per_call(lambda: step(x0, meas, ref), args.python_calls, 500)

        compiled = load_c(lib)
        t_ctypes = _median_per_call(lambda: compiled.step(x0, meas, ref), args.python_calls, 500)

    # the VM, step by step: state first, mapaccum carries it through N steps in one call
    st, m, r = step.sx_in()
    u, xn, _aux, _status = step(st, m, r)
    carried = ca.Function("carried", [st, m, r], [xn, u], ["x", "m", "r"], ["xn", "u"])
    N = 10_000
    acc = carried.mapaccum("acc", N)
    M = np.tile(meas[:, None], (1, N))
    R = np.zeros((18, N))
    acc(x0, M, R)  # warm-up
    vm = []
    for _ in range(5):
        t0 = time.perf_counter()
        acc(x0, M, R)
        vm.append((time.perf_counter() - t0) / N)
    t_vm = statistics.median(vm)

    ns = 1e9
    print(f"design {name}: {step.n_instructions()} SX instructions, sz_w = {step.sz_w()}; "
          f"casadi {ca.__version__}, gcc flags {' '.join(CFLAGS)}")
    print(f"C calls timed: {calls}, of which not STATUS_OK: {int(bad)} (must be 0: the full law is timed)")
    rows = [
        ("C <name>_step (harness, clock_gettime)", t_c),
        ("C <name>_law only (CasADi-generated, no guards)", t_law),
        ("CasADi VM, step by step (mapaccum, no Python)", t_vm),
        ("ctypes from Python (load_c)", t_ctypes),
        ("CasADi Function from Python", t_py),
    ]
    print(f"{'':50s} {'ns/step':>12s} {'x C step':>10s}")
    for label, t in rows:
        print(f"{label:50s} {t * ns:12.1f} {t / t_c:10.2f}")
    print(f"C step 10th percentile of batches: {t_c_p10 * ns:.1f} ns")
    target = 500e-9
    print(f"target <= 500 ns per C step: {'met' if t_c <= target else 'NOT met'} ({t_c * ns:.1f} ns)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
