"""Benchmark: identifying the default parameters from 60 s of 1 kHz data.

The log: the paper's airframe (models/jiang2019.yaml) flown open loop by 3-2-1-1 doublets on
each input in turn, every 4 s, the sign alternating so the helicopter comes back, measured
with white noise of a small GNSS-INS (2 cm, 2 cm/s, 0.1 deg, 0.3 deg/s). The initial airframe
is the paper's with the 24 default free parameters (Z_w, Z_col, A, B, tau_f) 20 % off. The
identification holds back the last 25 % for validation (5 s windows).

Printed, in the same run:

* the whole identification with ``--workers`` threads over the shooting intervals, and its
  split (equation error, build, output-error fit, uncertainty, validation), the IPOPT
  iterations and passes;
* the same with one thread: the ratio is the parallel speed-up of the fit;
* the build from an empty cache (the compile a fresh machine pays once per free-parameter
  set), against the warm build of the runs above.

The issue's target: under 30 s on 2 cores.

    .venv/bin/python benchmarks/bench_identify.py [--duration 60] [--workers 2] [--cold]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from workbench.identification.run import IdentificationSettings, airframe_with, identify  # noqa: E402
from workbench.identification.simulate import simulated_log  # noqa: E402
from workbench.model.airframe import load_airframe  # noqa: E402
from workbench.model.helicopter import airframe_parameters  # noqa: E402

SIGMA = [0.02] * 6 + [0.002] * 3 + [0.005] * 3


def flight(duration: float, dt: float = 1e-3):
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    u = np.zeros((n, 4))
    base = ((0, 0.1, 0.15, 0.03), (1, 1.1, 0.1, 0.012), (2, 2.1, 0.1, 0.006), (3, 3.0, 0.1, 0.03))
    for rep, start in enumerate(np.arange(0.0, duration, 4.0)):
        flip = 1.0 if rep % 2 == 0 else -1.0
        for i, t0, T, a in base:
            t0 += start
            for width, sign in ((3, 1), (2, -1), (1, 1), (1, -1)):
                m = (t >= t0) & (t < t0 + width * T)
                u[m, i] += flip * sign * a
                t0 += width * T
    return t, u


def run(log, initial, workers: int):
    t0 = time.perf_counter()
    res = identify([log], initial, IdentificationSettings(validation=0.25, window=5.0, workers=workers))
    return time.perf_counter() - t0, res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cold", action="store_true", help="also time the build from an empty cache")
    args = ap.parse_args()
    af = load_airframe(ROOT / "models" / "jiang2019.yaml")
    t, u = flight(args.duration)
    t0 = time.perf_counter()
    log = simulated_log(af, t, u, sigma=SIGMA, seed=1)
    print(f"log: {log.n_samples} samples ({args.duration:g} s at 1 kHz), simulated in {time.perf_counter() - t0:.1f} s")
    p0 = airframe_parameters(af)
    p0[6:] *= 1.2  # every rotor, thrust and flapping number 20 % off (mass, g and J kept)
    initial = airframe_with(af, p0, suffix="")
    run(log, initial, args.workers)  # warm the build cache (compiles once per free set)
    wall, res = run(log, initial, args.workers)
    split = ", ".join(f"{k} {v:.2f}" for k, v in res.timing.items() if k != "total")
    print(f"identify, {args.workers} threads: {wall:.1f} s ({split}); {res.iterations} IPOPT iterations in "
          f"{res.passes} pass(es); {int((~res.uncertainty.determined).sum())} of {len(res.free)} not determined")
    print(f"  validation VAF per output: {np.array2string(res.validation.vaf, precision=1)}")
    wall1, res1 = run(log, initial, 1)
    print(f"identify, 1 thread: {wall1:.1f} s (fit {res1.timing['fit']:.2f} s); "
          f"ratio 1 thread / {args.workers} threads: {wall1 / wall:.2f} (fit {res1.timing['fit'] / res.timing['fit']:.2f})")
    if args.cold:
        with tempfile.TemporaryDirectory() as cache:
            os.environ["WORKBENCH_CACHE"] = cache
            wallc, resc = run(log, initial, args.workers)
        print(f"identify from an empty build cache: {wallc:.1f} s (build {resc.timing['build']:.1f} s, warm "
              f"{res.timing['build']:.2f} s)")
    print(f"target: under 30 s on 2 cores -> {'met' if wall < 30 else 'NOT met'} ({wall:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
