"""Benchmark: cold start of a campaign worker, re-deriving everything against shipped loops.

A fresh Python process is a new worker (a Dask worker restarting, a new host). It is ready
when it can run a sample: every design's compiled parametric closed loop is loaded.

* before (re-derive, ``ship=False``): import, load the study files, synthesise every design
  (cvxpy LMIs included), generate the C of every closed loop and compile it (empty cache:
  a compiler needed), load it;
* after (shipped, the default): import, unpickle the kit the client built once, put each
  library in the (empty) cache under its key, load it: no study file, no synthesis, no
  compiler.

Both then run sample 0 of every design, and the rows are compared (they must be equal).
Prints the time from process spawn to ready of each, and their ratio, in the same run. The
target: a shipped worker ready in under 3 s.

    .venv/bin/python benchmarks/bench_worker_start.py [--study designs/jiang2019/study.yaml]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
t_spawn = float(sys.argv[1]); mode = sys.argv[2]; cache = sys.argv[3]; arg = sys.argv[4]
t0 = time.time()
from workbench.campaign import worker
from workbench.simulation.rollout import DEFAULT_CHUNK
from workbench.simulation import build_cache
t_import = time.time()
if mode == "rederive":
    study, loops = worker._context(arg, "bench", cache)
else:
    data = open(arg, "rb").read()
    kit = worker.unpack_kit(data)
    study, loops = kit.study, kit.loops
for loop in loops.values():
    loop.compiled(DEFAULT_CHUNK, cache_dir=cache)
t_ready = time.time()
rows = worker.run_rows(study, loops, 0, [0], list(study.design_names), cache)
print(json.dumps({"spawn_to_start": t0 - t_spawn, "import": t_import - t0, "ready": t_ready - t_spawn,
                  "compiles": build_cache.compile_count(),
                  "rows": [[r["design"], r["rms_position_error"], r["diverged"], r["failure"]] for r in rows]}))
"""


def _child(mode: str, cache: Path, arg: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, repr(time.time()), mode, str(cache), arg],
                         capture_output=True, text=True, check=True, cwd=cache.parent)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(ROOT / "designs" / "jiang2019" / "study.yaml"))
    args = ap.parse_args()
    study_path = str(Path(args.study).resolve())
    tmp = Path(tempfile.mkdtemp(prefix="bench_worker_"))
    try:
        from workbench.campaign.run import study_hash
        from workbench.campaign.shipping import WorkerKit, pack_kit, ship_loop
        from workbench.campaign.worker import build_loops
        from workbench.simulation.rollout import DEFAULT_CHUNK
        from workbench.study import load_study

        t = time.perf_counter()
        study = load_study(study_path)
        client_cache = tmp / "client_cache"
        loops = {n: ship_loop(lp, DEFAULT_CHUNK, cache_dir=client_cache) for n, lp in build_loops(study).items()}
        data, _ = pack_kit(WorkerKit(study=study, study_hash=study_hash(study_path, study), loops=loops))
        kit = tmp / "kit.bin"
        kit.write_bytes(data)
        print(f"client: built and packed {len(loops)} designs once in {time.perf_counter() - t:.1f} s; "
              f"kit {len(data) / 2**20:.2f} MiB")
        before = _child("rederive", tmp / "cold_cache", study_path)
        after = _child("shipped", tmp / "empty_cache", str(kit))
        print(f"\n{'worker cold start':<34}{'spawn to ready (s)':>20}{'import (s)':>12}{'compiles':>10}")
        for label, r in (("before: re-derive, empty cache", before), ("after: shipped kit, empty cache", after)):
            print(f"{label:<34}{r['ready']:20.2f}{r['import']:12.2f}{r['compiles']:10d}")
        print(f"\nratio before / after: {before['ready'] / after['ready']:.1f}x")
        print(f"same rows of sample 0: {before['rows'] == after['rows']}")
        print(f"target: shipped worker ready in < 3 s: {'met' if after['ready'] < 3.0 else 'NOT met'} "
              f"({after['ready']:.2f} s, of which {after['import']:.2f} s importing the package)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
