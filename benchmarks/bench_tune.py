"""Benchmark: evaluations of the tuning objective per minute, runtime gains against recompiling.

The paper scenario (designs/jiang2019/study.yaml: 30 s at 1 ms, flapping, Eq. 37, the Sec. 4
wind) and the paper's method (pp_output_ism). One evaluation = the analytic admissibility of
the candidate, one closed-loop run of the nominal scenario, its metrics and the objective
(workbench.tuning.problem.TuningProblem.evaluate). Two ways, in the same run:

* runtime gains: the one compiled closed loop that takes the gains as an input (built once,
  before timing), ``--evals`` candidates on one core, then the same spread over ``--workers``
  processes (each builds its problem once: the library comes from the build cache);
* recompiling: for each of ``--recompile`` candidates a design file with the gains baked in
  is written, loaded, and its closed loop compiled and run (what a tuner without runtime
  gains must do).

Printed: evaluations per minute of each, their ratio, and the split of one runtime-gains
evaluation (admissibility, run() as prepare / rollout / assemble, metrics and objective).
The issue's target: at least 3000 evaluations per minute on 2 cores.

    .venv/bin/python benchmarks/bench_tune.py [--evals 60] [--workers 2] [--recompile 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from workbench.tuning.problem import objective_terms  # noqa: E402
from workbench.tuning.run import TuningSettings, build_problem, evaluate_gains  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default="pp_output_ism")
    ap.add_argument("--evals", type=int, default=60)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--recompile", type=int, default=3)
    args = ap.parse_args(argv)

    design = ROOT / "designs" / "jiang2019" / f"{args.design}.yaml"
    study = ROOT / "designs" / "jiang2019" / "study.yaml"
    settings = TuningSettings(design=str(design), study=str(study), disturbance_rate_bound=1.0, margin=0.0)
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        problem = build_problem(settings, cache_dir=cache)
        # gains per channel: position alpha[3], beta[3]; yaw alpha[1], beta[1]
        names = problem.names
        cands = []
        rng = np.random.default_rng(1)
        for _ in range(args.evals):
            v = np.array([(4.0 if ".alpha" in n else 1.0) * np.exp(rng.uniform(-0.2, 0.2)) for n in names])
            cands.append(v)
        t0 = time.perf_counter()
        problem.evaluate(cands[0])  # builds (compiles) the one library: not timed
        t_build = time.perf_counter() - t0

        # split of one evaluation
        split = {"admissibility": [], "prepare": [], "rollout": [], "assemble": [], "metrics+J": []}
        t0 = time.perf_counter()
        for c in cands:
            a0 = time.perf_counter()
            adm = problem.admissibility(c)
            split["admissibility"].append(time.perf_counter() - a0)
            if not adm.ok:
                continue
            from workbench.simulation import compute_metrics

            case = problem.cases[0]
            loop = problem.loop_for(case)
            res = loop.run(case.scenario, cache_dir=problem.cache_dir, keep_controller_state=False,
                           design_name=problem.design.name, plant=case.plant, gains=c)
            m0 = time.perf_counter()
            m = compute_metrics(res, window_start=problem.study.window_start)
            objective_terms(res, m, problem.weights, problem.rate_limits)
            split["metrics+J"].append(time.perf_counter() - m0)
            split["prepare"].append(res.timing["prepare"])
            split["rollout"].append(res.timing["run"])
            split["assemble"].append(res.timing.get("assemble", 0.0))
        one_core = time.perf_counter() - t0
        per_min_1 = 60.0 * len(cands) / one_core

        # the same over W worker processes (each builds its problem once, from the cache)
        from workbench.campaign.pool import worker_pool
        from workbench.tuning.optimizer import local_map

        items = [(settings, str(cache), c) for c in cands]
        with worker_pool(args.workers) as pool:
            # one pool for the run, as tune_design keeps it: each worker builds its problem once
            local_map(evaluate_gains, items[: 4 * args.workers], executor=pool)  # warm-up: not timed
            t0 = time.perf_counter()
            local_map(evaluate_gains, items, executor=pool)
            wall = time.perf_counter() - t0
        per_min_w = 60.0 * len(cands) / wall

        # recompiling per candidate
        from workbench.design import load_design
        from workbench.simulation import ClosedLoop, compute_metrics

        spec = yaml.safe_load(design.read_text())
        spec["airframe"] = str((design.parent / spec["airframe"]).resolve())
        times = []
        for i, c in enumerate(cands[: args.recompile]):
            r0 = time.perf_counter()
            for ch, sl_a, sl_b in (("position", slice(0, 3), slice(3, 6)), ("yaw", slice(6, 7), slice(7, 8))):
                spec[ch]["ism"]["law"]["alpha"] = [float(v) for v in c[sl_a]]
                spec[ch]["ism"]["law"]["beta"] = [float(v) for v in c[sl_b]]
            p = Path(tmp) / f"cand{i}.yaml"
            p.write_text(yaml.safe_dump(spec, sort_keys=False))
            d = load_design(p, airframe=problem.study.airframe)
            loop = ClosedLoop.for_scenario(d, problem.study.scenario, parametric=True)
            res = loop.run(problem.study.scenario, cache_dir=cache)
            compute_metrics(res, window_start=problem.study.window_start)
            times.append(time.perf_counter() - r0)
        per_min_r = 60.0 / statistics.median(times) if times else float("nan")

    print(f"design {args.design}, paper scenario 30 s at 1 ms, {len(cands)} candidates; library built once in {t_build:.1f} s")
    print(f"{'way':34s} {'evals/min':>10s} {'ratio':>7s}")
    print(f"{'recompiling per candidate (1 core)':34s} {per_min_r:10.1f} {1.0:7.2f}")
    print(f"{'runtime gains, 1 core':34s} {per_min_1:10.1f} {per_min_1 / per_min_r:7.1f}")
    print(f"{'runtime gains, ' + str(args.workers) + ' workers':34s} {per_min_w:10.1f} {per_min_w / per_min_r:7.1f}")
    print("split of one runtime-gains evaluation (median, ms):")
    for k, v in split.items():
        if v:
            print(f"  {k:14s} {1e3 * statistics.median(v):8.2f}")
    print(f"target >= 3000 evaluations/min on 2 cores: {'met' if per_min_w >= 3000 else 'NOT met'} ({per_min_w:.0f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
