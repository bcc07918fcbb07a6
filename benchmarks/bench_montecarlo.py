"""Benchmark: Monte Carlo campaign throughput, 1 and 2 local workers and a Dask cluster.

The paper scenario (30 s at 1 ms, flapping, Eq. 37 with a random Delta per sample, the
Sec. 4 wind, 10 % airframe perturbations) for the six designs of Sec. 4.1. Prints samples
per second (one sample = all six designs) and ratios against one worker, and extrapolates
the time of 1000 samples (the tuning issue's target: at most 60 s on 2 cores; 2 workers at
least 1.8x one). Builds are done once before timing (the compiled closed loops and their lane
rollouts, workbench.simulation.lanes, are cached on disk). Tasks of 4 samples: a worker flies
a task's samples of one design together, one per SIMD lane.

    .venv/bin/python benchmarks/bench_montecarlo.py [--samples 24]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import yaml

from workbench.campaign import run_campaign

ROOT = Path(__file__).resolve().parents[1]
PAPER = ["pp", "pp_ism", "pp_output_ism", "hinf_ism", "first_order_output_ism", "bsdo"]


def _study(tmp: Path) -> Path:
    data = yaml.safe_load((ROOT / "designs" / "jiang2019" / "study.yaml").read_text())
    base = ROOT / "designs" / "jiang2019"
    data["airframe"] = str((base / data["airframe"]).resolve())
    data["designs"] = [str(base / f"{n}.yaml") for n in PAPER]
    data["published"]["rms_position_error"] = {k: v for k, v in data["published"]["rms_position_error"].items() if k in PAPER}
    p = tmp / "study.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=24)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_mc_"))
    cache = tmp / "cache"
    study = _study(tmp)
    try:
        t = time.perf_counter()
        run_campaign(study, 4, tmp / "warm", seed=99, workers=1, cache_dir=cache)  # one task: the lane builds too
        print(f"build of the 6 compiled parametric closed loops and their lane rollouts (once): {time.perf_counter() - t:.1f} s")
        results = {}

        def timed(label, **kw):
            out = tmp / label.replace(" ", "_")
            t0 = time.perf_counter()
            run_campaign(study, args.samples, out, seed=1, cache_dir=cache, samples_per_task=4, **kw)
            dt = time.perf_counter() - t0
            results[label] = dt
            tables = (out / "samples.csv").read_text()
            return dt, tables

        dt1, tab1 = timed("1 worker", workers=1)
        dt2, tab2 = timed("2 workers", workers=2)
        from distributed import LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as cl:
            dtd, tabd = timed("dask 2 workers", scheduler=cl.scheduler_address)
        n = args.samples
        print(f"\n{n} samples x 6 designs of the paper scenario (30 s at 1 ms each run)")
        print(f"{'execution':<18}{'time (s)':>10}{'samples/s':>11}{'x 1 worker':>12}{'1000 samples (s)':>18}")
        for label, dt in results.items():
            print(f"{label:<18}{dt:10.2f}{n / dt:11.2f}{dt1 / dt:12.2f}{1000 * dt / n:18.1f}")
        print(f"\nsame table for 1 worker, 2 workers and Dask: {tab1 == tab2 == tabd}")
        best = min(results["2 workers"], results["dask 2 workers"])
        how = "measured" if n == 1000 else f"extrapolated linearly from {n} samples, start-up included"
        print(f"target: 1000 samples in <= 60 s on 2 cores: {'met' if 1000 * best / n <= 60 else 'NOT met'} "
              f"({1000 * best / n:.0f} s, {how})")
        print(f"target: 2 workers >= 1.8x one: {'met' if dt1 / results['2 workers'] >= 1.8 else 'NOT met'} "
              f"({dt1 / results['2 workers']:.2f}x; workers start by importing the package and loading the cached builds, "
              "which a longer campaign amortises)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
