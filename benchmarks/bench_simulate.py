"""Benchmark: one design on the paper's scenario (Sec. 4 of Jiang, Lin & Song 2019).

30 s of Eq. (39) at Ts = 1 ms (30 000 samples), printed Delta of Eq. (37), exact wind
(seed 0), flapping of Eq. (38). Times, in one process:

* the build of the compiled rollout (code generation + gcc -O2 + load, into a fresh
  cache), and the load from the cache;
* the compiled rollout (after the build), the CasADi-VM rollout of the same Function, a
  plain Python loop over the same step Function, and python-control's
  ``input_output_response`` on the same closed loop (the step wrapped as a discrete-time
  ``NonlinearIOSystem`` with dt = Ts);
* the size of the generated C for horizons of N = 1000 and N = 30000 samples.

Targets (the issue): 30 s simulated in <= 30 ms after the build, >= 100x faster than the
Python loop. The numbers printed are the ones measured on this machine; nothing is scaled.

Run:  .venv/bin/python benchmarks/bench_simulate.py [--design pp_output_ism] [--repeat 15]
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

from workbench.simulation import build_cache as cache
from workbench.design import load_design
from workbench.simulation import DEFAULT_CHUNK, ClosedLoop, Scenario


def ms(s: float) -> str:
    return f"{1e3 * s:10.1f} ms"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default="pp_output_ism")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=15, help="repetitions of the compiled rollout")
    ap.add_argument("--skip-control", action="store_true", help="skip python-control")
    args = ap.parse_args(argv)

    import casadi as ca

    print(f"casadi {ca.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")
    t0 = time.perf_counter()
    design = load_design(ROOT / "designs" / "jiang2019" / f"{args.design}.yaml")
    t_design = time.perf_counter() - t0
    sc = Scenario(duration=args.duration, seed=args.seed)
    loop = ClosedLoop.for_scenario(design, sc)
    N = sc.n_steps(loop.sample_time)
    print(f"design {design.name}: {N} samples (Ts = {loop.sample_time:g} s, {args.duration:g} s), "
          f"RK4 h = {loop.plant_step:g} s, flapping, paper Delta, exact wind seed {args.seed}")
    print(f"step Function: {loop.step_expanded.n_instructions()} SX instructions per sample")
    print(f"design synthesis + load: {ms(t_design)}")

    with tempfile.TemporaryDirectory() as tmp:
        # ---------------------------------------------------------------- build
        t0 = time.perf_counter()
        comp = loop.compiled(DEFAULT_CHUNK, cache_dir=tmp)
        t_build = time.perf_counter() - t0
        assert comp.compiled
        t0 = time.perf_counter()
        again = ClosedLoop.for_scenario(design, sc).compiled(DEFAULT_CHUNK, cache_dir=tmp)
        t_cached = time.perf_counter() - t0
        assert not again.compiled and again.key == comp.key
        print(f"build (expand, codegen, gcc -O2, load), fresh cache: {ms(t_build)}")
        print(f"build from the cache (no compiler run):             {ms(t_cached)}")

        # ---------------------------------------------------------------- rollouts
        runs = [loop.run(sc, backend="compiled", cache_dir=tmp) for _ in range(args.repeat)]
        comp_times = [r.timing["run"] for r in runs]
        t_comp = min(comp_times)
        wall = [sum(r.timing.values()) for r in runs]
        ref = runs[0]
        vm_runs = [loop.run(sc, backend="vm") for _ in range(3)]
        t_vm = min(r.timing["run"] for r in vm_runs)
        py = loop.run(sc, backend="python")
        t_py = py.timing["run"]

        t_ctl = None
        ctl_note = ""
        if args.skip_control:
            ctl_note = "skipped (--skip-control)"
        else:
            try:
                t_ctl, ctl_err = _python_control(loop, sc, ref)
                ctl_note = f"max |x - x_compiled| = {ctl_err:.1e}"
            except Exception as exc:  # noqa: BLE001 - report and go on
                ctl_note = f"skipped: {type(exc).__name__}: {exc}"

        err_vm = float(np.nanmax(np.abs(vm_runs[0].x - ref.x)))
        err_py = float(np.nanmax(np.abs(py.x - ref.x)))
        print()
        print(f"{'rollout of ' + str(N) + ' samples':<44}{'time':>13}{'x compiled':>12}")
        print(f"{'compiled (min of ' + str(args.repeat) + ')':<44}{ms(t_comp)}{1.0:11.1f}x")
        print(f"{'compiled (median)':<44}{ms(statistics.median(comp_times))}"
              f"{statistics.median(comp_times) / t_comp:11.1f}x")
        print(f"{'compiled, whole run() call (median)':<44}{ms(statistics.median(wall))}"
              f"{statistics.median(wall) / t_comp:11.1f}x   (reference + wind + assembly)")
        print(f"{'CasADi VM, same Function (min of 3)':<44}{ms(t_vm)}{t_vm / t_comp:11.1f}x   "
              f"max |dx| = {err_vm:.1e}")
        print(f"{'Python loop over the step Function':<44}{ms(t_py)}{t_py / t_comp:11.1f}x   "
              f"max |dx| = {err_py:.1e}")
        if t_ctl is not None:
            print(f"{'python-control input_output_response':<44}{ms(t_ctl)}{t_ctl / t_comp:11.1f}x   {ctl_note}")
        else:
            print(f"{'python-control input_output_response':<44}   {ctl_note}")
        print()
        ok_time = t_comp <= 0.030 * args.duration / 30.0
        ok_ratio = t_py / t_comp >= 100
        print(f"target: {args.duration:g} s simulated in <= {30 * args.duration / 30:g} ms: "
              f"{'met' if ok_time else 'NOT met'} ({1e3 * t_comp:.1f} ms)")
        print(f"target: >= 100x faster than the Python loop: {'met' if ok_ratio else 'NOT met'} "
              f"({t_py / t_comp:.0f}x)")
        print(f"RMS position error of this run: {np.sqrt(np.mean(ref.position_error_norm ** 2)):.4f} m "
              f"(diverged: {ref.diverged})")

        # ---------------------------------------------------------------- C size
        print()
        r1 = loop.run(Scenario(duration=1.0, seed=args.seed), cache_dir=tmp)
        print("generated C of the rollout the simulator uses (fixed chunk of "
              f"{DEFAULT_CHUNK} samples, called ceil(N/{DEFAULT_CHUNK}) times):")
        print(f"  N = {r1.n_steps:6d}: {r1.settings['build']['c_source_bytes']:8d} bytes  key {r1.settings['build']['key'][:16]}")
        print(f"  N = {ref.n_steps:6d}: {ref.settings['build']['c_source_bytes']:8d} bytes  key {ref.settings['build']['key'][:16]}"
              f"  -> {'equal' if r1.settings['build']['key'] == ref.settings['build']['key'] else 'DIFFERENT'}")
        step_bytes = len(cache.generate_source(loop.step_expanded))
        whole = {n: len(cache.generate_source(loop.rollout(n))) for n in (1000, 30000)}
        print(f"for comparison, one step alone: {step_bytes} bytes; CasADi's whole-horizon mapaccum(N) "
              f"(tower of unrolled loops, base 10):")
        print(f"  N =   1000: {whole[1000]:8d} bytes;  N =  30000: {whole[30000]:8d} bytes "
              f"(grows with log10 N, not with N)")
    return 0


def _python_control(loop: ClosedLoop, sc: Scenario, ref) -> tuple[float, float]:
    """The same closed loop as a discrete-time NonlinearIOSystem (dt = Ts)."""
    import control as ct

    step = loop.step_expanded
    nx, nc = loop.nx, loop.controller.n_state
    N = ref.n_steps

    def update(t, z, u, params):
        out = step(z[:nx], z[nx:], u[:18], u[18:])
        return np.concatenate([np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()])

    system = ct.NonlinearIOSystem(update, None, inputs=20, outputs=nx + nc, states=nx + nc,
                                  dt=loop.sample_time, name="closed_loop")
    U = np.hstack([ref.ref[:N], ref.wind]).T
    z0 = np.concatenate([ref.x[0], ref.controller_state[0]])
    t0 = time.perf_counter()
    resp = ct.input_output_response(system, ref.t[:N], U, z0)
    elapsed = time.perf_counter() - t0
    err = float(np.nanmax(np.abs(resp.states[:nx].T - ref.x[:N])))
    return elapsed, err


if __name__ == "__main__":
    raise SystemExit(main())
