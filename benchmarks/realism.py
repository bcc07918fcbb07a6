"""Benchmark: the realistic closed loop against the ideal one (the issue: within 1.5x).

The paper study's PP + output ISM design (designs/jiang2019/pp_output_ism.yaml) on the
scenario of Sec. 4 (30 s of Eq. (39) at Ts = 1 ms, printed Delta of Eq. (37), exact wind,
flapping of Eq. (38)). Two loops, timed in the same process, compiled rollout only (warm:
the library is built and one run made before timing, so compile time is excluded):

* ideal: Table 1 (models/jiang2019.yaml), ideal sensors: the paper's loop;
* realistic: the airframe with servos (models/jiang2019_servos.yaml: servo dynamics, rate and
  amplitude limits, quantisation) and sensors with noise on every group, latency 2 and a read
  every 5 samples on position, computation delay 1.

Printed: the median of ``--repeat`` runs of each (the rollout alone: the compiled chunk
Function over the horizon on prepared inputs, which is what ``SimResult.timing["run"]``
times, in wall time and in this process's CPU time; and the whole ``ClosedLoop.run`` call),
their ratio against the ideal baseline, and the sizes that explain it (SX instructions per sample, loop state, exo input width, C source size). The runs
of the two loops are interleaved, so that a change of the shared machine's load hits both.

``--rewrites`` also builds each loop without the rewrites of the generated C
(:func:`workbench.simulation.rollout.without_branches`) and prints the CPU time of each
rollout with and without them, and whether the two give the same bits.

Run:  .venv/bin/python benchmarks/realism.py [--repeat 15] [--duration 30] [--rewrites]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from workbench.design import load_design
from workbench.model import load_airframe
from workbench.simulation import DEFAULT_CHUNK, ClosedLoop, Scenario
from workbench.simulation.realism import exogenous_samples
from workbench.simulation.rollout import _chunked, reference_samples
from workbench.simulation.sensors import SensorChannel, SensorModel

SENSORS = SensorModel(
    position=SensorChannel(sigma=0.02, latency=2, every=5),
    velocity=SensorChannel(sigma=0.05),
    attitude=SensorChannel(sigma=0.002),
    body_rates=SensorChannel(sigma=0.01),
    computation_delay=1,
    seed=1,
)


def ms(s: float) -> str:
    return f"{1e3 * s:8.2f} ms"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default="pp_output_ism")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--rewrites", action="store_true", help="A/B of the generated C's rewrites")
    args = ap.parse_args(argv)

    import casadi as ca

    print(f"casadi {ca.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")
    path = ROOT / "designs" / "jiang2019" / f"{args.design}.yaml"
    cases = {
        "ideal": (load_design(path, airframe=load_airframe(ROOT / "models" / "jiang2019.yaml")),
                  Scenario(duration=args.duration)),
        "realistic": (load_design(path, airframe=load_airframe(ROOT / "models" / "jiang2019_servos.yaml")),
                      Scenario(duration=args.duration, sensors=SENSORS)),
    }
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        loops = {}
        for name, (design, sc) in cases.items():
            loop = ClosedLoop.for_scenario(design, sc)
            t0 = time.perf_counter()
            comp = loop.compiled(DEFAULT_CHUNK, cache_dir=tmp)
            t_build = time.perf_counter() - t0
            first = loop.run(sc, backend="compiled", cache_dir=tmp)  # warm-up, not timed
            assert not first.diverged, (name, first.divergence_reason)
            loops[name] = (loop, sc)
            rows[name] = dict(
                run=[], cpu=[], total=[], build=t_build,
                sx=loop.step_expanded.n_instructions(), n_state=loop.layout.n_total, n_exo=loop.n_exo,
                n_ctrl=loop.controller.n_state, c_bytes=comp.source_size, N=sc.n_steps(loop.sample_time),
            )
        # the rollout alone: the compiled chunk Function over the horizon on prepared inputs
        # (the same call ClosedLoop.run times as timing["run"], without a run's allocations
        # and result assembly between the timed calls)
        inputs = {}
        for name, (loop, sc) in loops.items():
            N = sc.n_steps(loop.sample_time)
            refs = reference_samples(sc.reference, np.arange(N + 1) * loop.sample_time)[:N]
            winds = np.ascontiguousarray(sc.wind.samples(N, loop.sample_time, sc.seed), dtype=float)
            exo = winds if loop.sensors.is_ideal else exogenous_samples(winds, loop.sensors, loop.layout)
            x0, c0 = loop.initial_state(None if loop.sensors.is_ideal else exo[0, 2:14])
            inputs[name] = (loop.compiled(DEFAULT_CHUNK, cache_dir=tmp).function, x0, c0, refs, exo)
        # interleaved (ideal, realistic, ideal, ...): a change of the machine's load hits both
        for _ in range(args.repeat):
            for name, (loop, sc) in loops.items():
                f, x0, c0, refs, exo = inputs[name]
                t0, c0_cpu = time.perf_counter(), time.process_time()
                _chunked(f, DEFAULT_CHUNK, x0, c0, refs, exo)
                rows[name]["cpu"].append(time.process_time() - c0_cpu)
                rows[name]["run"].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                loop.run(sc, backend="compiled", cache_dir=tmp)
                rows[name]["total"].append(time.perf_counter() - t0)
        for row in rows.values():
            row["run"], row["total"] = statistics.median(row["run"]), statistics.median(row["total"])
            row["cpu"] = statistics.median(row["cpu"])
    base = rows["ideal"]
    print(f"design {args.design}, {base['N']} samples ({args.duration:g} s at 1 ms), compiled rollout, "
          f"chunk {DEFAULT_CHUNK}, median of {args.repeat}")
    print(f"{'loop':10s} {'rollout':>11s} {'ratio':>6s} {'CPU':>11s} {'ratio':>6s} {'run()':>11s} {'ratio':>6s} "
          f"{'SX/sample':>9s} {'x':>3s} {'ctrl':>4s} {'exo':>3s} {'C bytes':>9s} {'build':>9s}")
    for name, r in rows.items():
        print(f"{name:10s} {ms(r['run'])} {r['run'] / base['run']:6.2f} {ms(r['cpu'])} {r['cpu'] / base['cpu']:6.2f} "
              f"{ms(r['total'])} {r['total'] / base['total']:6.2f} {r['sx']:9d} {r['n_state']:3d} {r['n_ctrl']:4d} "
              f"{r['n_exo']:3d} {r['c_bytes']:9d} {r['build']:8.1f}s")
    if args.rewrites:
        _rewrites_ab(inputs, loops, args.repeat)
    wall = rows["realistic"]["run"] / base["run"]
    cpu = rows["realistic"]["cpu"] / base["cpu"]
    # the verdict on the CPU time of this process: on a shared machine the wall time also
    # counts the time the process waited for a core; on a quiet one the two agree
    print(f"realistic / ideal rollout: {cpu:.2f}x CPU time, {wall:.2f}x wall time "
          f"(target <= 1.5x: {'met' if cpu <= 1.5 else 'NOT met'} on CPU time)")
    return 0


def _rewrites_ab(inputs, loops, repeat) -> None:
    """Each loop's rollout built with and without ``without_branches``, CPU time interleaved."""
    import workbench.simulation.rollout as rollout
    from workbench.simulation.build_cache import compile_source

    with tempfile.TemporaryDirectory() as tmp:
        built = {}
        for name, (loop, _) in loops.items():
            per = "winds" if loop.sensors.is_ideal else "exos"
            keep = rollout.without_branches
            try:
                rollout.without_branches = lambda src: src
                plain = rollout.rollout_source(loop.step_expanded, DEFAULT_CHUNK, f"plain_{name}", per, loop._held)
            finally:
                rollout.without_branches = keep
            built[name] = (loop.compiled(DEFAULT_CHUNK, cache_dir=tmp).function,  # with the rewrites
                           compile_source(f"plain_{name}", plain, cache_dir=tmp).function)
        times = {(n, k): [] for n in built for k in (0, 1)}
        for _ in range(repeat):
            for name, fns in built.items():
                _, x0, c0, refs, exo = inputs[name]
                for k, f in enumerate(fns):
                    t0 = time.process_time()
                    _chunked(f, DEFAULT_CHUNK, x0, c0, refs, exo)
                    times[(name, k)].append(time.process_time() - t0)
        for name, fns in built.items():
            _, x0, c0, refs, exo = inputs[name]
            same = all(np.array_equal(a, b, equal_nan=True) for a, b in
                       zip(_chunked(fns[0], DEFAULT_CHUNK, x0, c0, refs, exo), _chunked(fns[1], DEFAULT_CHUNK, x0, c0, refs, exo)))
            w, o = statistics.median(times[(name, 0)]), statistics.median(times[(name, 1)])
            print(f"rewrites, {name:10s}: with {ms(w)}, without {ms(o)} CPU ({o / w:.2f}x), same bits: {same}")


if __name__ == "__main__":
    raise SystemExit(main())
