"""The generated controller on the host and on the Cortex-M4F target, double against single.

    .venv/bin/python benchmarks/bench_embedded.py [--design pp_output_ism] [--seconds 2] [--passes 200] [--no-pil]

For each precision of ``generate_c`` (double, and single where ``generate_c`` takes it):

* host step time: a small C timing loop compiled with the library (gcc, the manifest's
  flags), driven by the inputs the controller saw in the first ``--seconds`` of the paper
  study (``record_vectors``: a real trajectory, not random points); each pass runs the whole
  trajectory from ``<name>_init``; the median over ``--passes`` passes of the time per step
  (``clock_gettime``);
* target (arm-none-eabi-gcc, Cortex-M4F, ``workbench.codegen.cross.cross_build``): text,
  data and bss of the library, the worst-case stack of ``<name>_step`` from gcc's call graph,
  the soft-double call sites;
* with the PIL (QEMU mps2-an386, ``run_pil``; skipped by ``--no-pil`` or without qemu):
  instructions per step (QEMU -icount, not cycles) and the equality verdict.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

TIMING = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "@name@.h"

typedef @real@ real_t;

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
    uint32_t hdr[5];
    FILE *f;
    double *rows, *t, sink = 0.0;
    @name@_meas *m;
    @name@_ref *r;
    @name@_state s;
    @name@_out o;
    long passes, p, k, bad = 0;
    uint32_t n, i;
    int j;

    if (argc != 3 || (f = fopen(argv[1], "rb")) == NULL || fread(hdr, 4, 5, f) != 5) return 2;
    n = hdr[2];
    passes = atol(argv[2]);
    rows = malloc(sizeof(double) * n * (hdr[3] + hdr[4]));
    m = malloc(sizeof(*m) * n);
    r = malloc(sizeof(*r) * n);
    t = malloc(sizeof(double) * (size_t)passes);
    if (!rows || !m || !r || !t || fread(rows, sizeof(double) * (hdr[3] + hdr[4]), n, f) != n) return 2;
    fclose(f);
    for (i = 0; i < n; ++i) { /* the struct layout is the C API's: n_meas then n_ref reals */
        const double *row = rows + (size_t)i * (hdr[3] + hdr[4]);
        real_t *pm = &m[i].P[0], *pr = &r[i].P_d[0][0];
        for (j = 0; j < (int)hdr[3]; ++j) pm[j] = (real_t)row[j];
        for (j = 0; j < (int)hdr[4]; ++j) pr[j] = (real_t)row[hdr[3] + (uint32_t)j];
    }
    for (p = -3; p < passes; ++p) { /* 3 warm-up passes */
        double t0 = now();
        @name@_init(&s);
        for (k = 0; k < (long)n; ++k) {
            bad += @name@_step(&s, &m[k], &r[k], &o) != @NAME@_STATUS_OK;
            sink += (double)o.u_c[0];
        }
        if (p >= 0) t[p] = (now() - t0) / (double)n;
    }
    qsort(t, (size_t)passes, sizeof(double), cmp);
    printf("%.6e %.6e %ld %g\n", t[passes / 2], t[passes / 10], bad, sink);
    return 0;
}
"""


def host_step_time(out: Path, desc: dict, inputs: Path, passes: int) -> tuple[float, float, int]:
    """(median, 10th percentile) seconds per step of the library in ``out``, steps not OK."""
    name = desc["name"]
    src = out / "bench_timing.c"
    src.write_text(TIMING.replace("@name@", name).replace("@NAME@", desc["NAME"]).replace("@real@", desc.get("real", "double")))
    exe = out / "bench_timing"
    flags = [f for f in (*desc["flags"]["std"], *desc["flags"]["optimize"]) if not f.startswith("-W")]
    subprocess.run(["gcc", *flags, "-I", str(out), str(src), str(out / desc["files"]["source"]),
                    str(out / desc["files"]["law_source"]), "-o", str(exe), "-lm"], check=True)
    res = subprocess.run([str(exe), str(inputs), str(passes)], check=True, capture_output=True, text=True).stdout.split()
    return float(res[0]), float(res[1]), int(res[2])


def main(argv=None) -> int:
    from workbench.codegen import generate_c
    from workbench.codegen.cross import cross_build
    from workbench.codegen.vectors import record_vectors
    from workbench.design import load_design
    from workbench.study import load_study

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--design", default="pp_output_ism", help="design stem in designs/jiang2019 (default pp_output_ism)")
    ap.add_argument("--seconds", type=float, default=2.0, help="seconds of the paper study replayed (default 2)")
    ap.add_argument("--passes", type=int, default=200, help="timed passes over the trajectory on the host")
    ap.add_argument("--no-pil", action="store_true", help="skip the QEMU run (instructions per step)")
    args = ap.parse_args(argv)

    study = load_study(ROOT / "designs" / "jiang2019" / "study.yaml")
    design = load_design(ROOT / "designs" / "jiang2019" / f"{args.design}.yaml", airframe=study.airframe)
    scenario = dataclasses.replace(study.scenario, duration=args.seconds)
    vectors = record_vectors(design, scenario)
    precisions = ["double"] + (["single"] if "precision" in inspect.signature(generate_c).parameters else [])
    have_arm = shutil.which("arm-none-eabi-gcc") is not None
    have_qemu = shutil.which("qemu-system-arm") is not None and not args.no_pil
    print(f"design {design.name}: {vectors.n_samples} samples of the paper study ({args.seconds:g} s); "
          f"host {subprocess.run(['gcc', '--version'], capture_output=True, text=True).stdout.splitlines()[0]}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        inputs = vectors.write_inputs(Path(tmp) / "inputs.bin")
        for precision in precisions:
            out = Path(tmp) / precision
            kw = {"precision": precision} if precision != "double" else {}
            desc = generate_c(design, out, **kw).description
            t_med, t_p10, bad = host_step_time(out, desc, inputs, args.passes)
            row = {"precision": precision, "host_ns": t_med * 1e9, "host_p10_ns": t_p10 * 1e9, "not_ok": bad}
            if have_arm:
                cb = cross_build(out)
                row.update(text=cb.sizes["total"]["text"], data=cb.sizes["total"]["data"], bss=cb.sizes["total"]["bss"],
                           stack=cb.stack.bytes, bounded=cb.stack.bounded, soft=cb.soft_double_calls)
            if have_arm and have_qemu:
                from workbench.codegen.pil import run_pil

                rep = run_pil(design, scenario, Path(tmp) / f"pil_{precision}", precision=precision, vectors=vectors)
                ins = rep.instructions
                row.update(equal=rep.equal, ins_median=ins.median if ins.measured else None,
                           ins_max=ins.max if ins.measured else None, stack_measured=rep.stack_measured["high_water"])
            rows.append(row)
    print(f"{'':8s} {'host ns/step':>12s} {'p10':>8s} {'text B':>8s} {'data':>5s} {'bss':>5s} {'stack B':>8s} "
          f"{'soft-d calls':>12s} {'instr/step':>11s} {'max':>8s} {'stack run':>9s} PIL")
    for r in rows:
        def g(k, fmt="{:.0f}"):
            v = r.get(k)
            return "-" if v is None else fmt.format(v)
        print(f"{r['precision']:8s} {r['host_ns']:12.1f} {r['host_p10_ns']:8.1f} {g('text'):>8s} {g('data'):>5s} "
              f"{g('bss'):>5s} {g('stack'):>8s} {g('soft'):>12s} {g('ins_median'):>11s} {g('ins_max'):>8s} "
              f"{g('stack_measured'):>9s} {('equal' if r.get('equal') else 'NOT EQUAL') if 'equal' in r else '-'}")
    print("stack B: worst case of <name>_step from gcc's call graph, plus libm/libgcc (not included); "
          "stack run: high-water mark of the PIL run (included). instr/step: QEMU -icount, not cycles.")
    if any(r["not_ok"] for r in rows):
        print("warning: some timed host steps were not STATUS_OK", file=sys.stderr)
    if not have_arm:
        print("arm-none-eabi-gcc not installed: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    return 0


if __name__ == "__main__":
    sys.exit(main())
