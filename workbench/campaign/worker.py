"""The work of one process of a campaign: build the closed loops once, run samples.

The controllers are the study's designs, built for the study's airframe: only the plant
varies. Each design's closed loop is compiled once with the plant's numbers as an input
(:class:`workbench.simulation.ClosedLoop` with ``parametric=True``) and reused for every
sample.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import dataclasses
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from ..design.build import load_design
from ..errors import ConfigError, WorkbenchError
from ..simulation.closed_loop import ClosedLoop
from ..simulation.metrics import compute_metrics
from ..study.loading import load_study
from .rows import failed_row, sample_row
from .sampling import draw_sample

__all__ = [
    "run_samples",
]


@lru_cache(maxsize=1)
def _keep_arrays_in_heap() -> bool:
    """Ask glibc to keep this process's multi-megabyte per-sample arrays in its heap.

    glibc serves allocations above a (dynamic) threshold with mmap and gives memory back on
    free; Dask workers start with MALLOC_TRIM_THRESHOLD_=65536, so every sample paid page
    faults for its trajectories. Measured per run of the paper scenario (six designs, 3 x 5
    samples, this shared machine): with Dask's setting 46-54 ms without these options and
    33-45 ms with them; without Dask's setting no difference beyond the noise (33-45 ms).
    A no-op where mallopt is unavailable.
    """
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
        return bool(libc.mallopt(M_TRIM_THRESHOLD, 256 * 2**20)) and bool(libc.mallopt(M_MMAP_THRESHOLD, 32 * 2**20))
    except (OSError, AttributeError):
        return False


@lru_cache(maxsize=4)
def _context(study_path: str, study_hash: str, cache_dir: str | None):
    """Per process: the study, its designs and their compiled parametric loops (built once).

    Keyed by the study's content hash, so a changed file is never served stale.
    """
    study = load_study(study_path)
    loops = {}
    for path, name in zip(study.design_paths, study.design_names):
        design = load_design(path, airframe=study.airframe)
        loop = ClosedLoop.for_scenario(design, study.scenario, parametric=True)
        loops[name] = loop
    return study, loops


def run_samples(
    study_path: str,
    study_hash: str,
    seed: int,
    sample_ids: Sequence[int],
    designs: Sequence[str] | None = None,
    cache_dir: str | None = None,
) -> list[dict]:
    """Run ``designs`` (default all) on ``sample_ids``: the task a worker executes.

    A module-level function of plain arguments, so that local process pools and Dask
    workers can run it unchanged. Returns one row per (sample, design); a sample whose
    perturbed airframe is invalid is a failure row for every design, never an exception.
    """
    _keep_arrays_in_heap()
    study, loops = _context(str(study_path), study_hash, cache_dir)
    names = list(designs) if designs is not None else list(study.design_names)
    window = study.window_start
    rows = []
    for sid in sample_ids:
        try:
            sample = draw_sample(study, seed, sid)
        except ConfigError as exc:
            rows += [failed_row(sid, n, f"invalid perturbed airframe: {exc}") for n in names]
            continue
        plant = sample.plant()
        scenario = dataclasses.replace(study.scenario, seed=sample.wind_seed)
        for name in names:
            try:
                res = loops[name].run(
                    scenario, backend="compiled", cache_dir=cache_dir, keep_controller_state=False,
                    design_name=name, plant=plant,
                )
                rows.append(sample_row(sample, name, compute_metrics(res, window_start=window)))
            except (WorkbenchError, np.linalg.LinAlgError, FloatingPointError) as exc:
                rows.append(failed_row(sid, name, f"{type(exc).__name__}: {exc}"))
    return rows
