"""The work of one process of a campaign: run samples on built closed loops.

The controllers are the study's designs, built for the study's airframe: only the plant
varies. Each design's closed loop is compiled once with the plant's numbers as an input
(:class:`workbench.simulation.ClosedLoop` with ``parametric=True``) and reused for every
sample. The loops come either from the client, shipped with their compiled libraries
(:func:`run_kit_samples`, :mod:`~workbench.campaign.shipping`), or are built by the worker
from the study files (:func:`run_samples`: the files at the same path, a C compiler).

A run ends in one of three rows (:mod:`~workbench.campaign.rows`): a result; a
divergence (or an invalid perturbed airframe: a property of the design and the sample);
or a *failed* row when the run could not be made at all: no compiler, a full or read-only
cache, no memory, a worker that cannot load the study. A failed row names the worker and
the cause, and is never a result.
"""

from __future__ import annotations

import copy
import ctypes
import ctypes.util
import dataclasses
import os
import signal
import socket
import sys
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from ..design.build import load_design
from ..errors import CodegenError, ConfigError, WorkbenchError
from ..simulation.closed_loop import ClosedLoop
from ..simulation.lanes import loop_lanes, run_lanes
from ..simulation.metrics import compute_metrics
from ..simulation.sensors import SensorModel
from ..study.loading import Study, load_study
from .rows import failed_row, infrastructure_row, sample_row
from .sampling import draw_sample
from .shipping import WorkerKit, unpack_kit

__all__ = [
    "INFRASTRUCTURE_ERRORS",
    "build_loops",
    "install_kit",
    "loop_for",
    "loop_structure",
    "run_kit_samples",
    "run_rows",
    "run_samples",
    "worker_name",
]

#: Errors of the machine, not of the design or the sample: the run could not be made.
INFRASTRUCTURE_ERRORS: tuple[type[BaseException], ...] = (CodegenError, OSError, MemoryError)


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


def worker_name() -> str:
    """This process as a failure names it: its Dask worker address, else pid and host."""
    dist = sys.modules.get("distributed")  # imported by a Dask worker; never imported here
    if dist is not None:
        try:
            return f"dask worker {dist.get_worker().address}"
        except ValueError:
            pass
    return f"process {os.getpid()} on {socket.gethostname()}"


def _cause(exc: BaseException) -> str:
    return f"{worker_name()}: {type(exc).__name__}: {exc}"


def build_loops(study: Study) -> dict[str, ClosedLoop]:
    """Each design of ``study`` as its parametric closed loop (synthesis; not compiled yet)."""
    loops = {}
    for path, name in zip(study.design_paths, study.design_names):
        design = load_design(path, airframe=study.airframe)
        loops[name] = ClosedLoop.for_scenario(design, study.scenario, parametric=True)
    return loops


# ------------------------------------------------------------------ loops per sensor structure
def loop_structure(sensors: SensorModel) -> tuple:
    """What of a sensor model is built into a closed loop (its graph and memory): ideal or
    not (the size of ``exo``), the latency and read period of each entry, the computation
    delay. Sigma, bias and the noise seed are data (the ``exo`` input): loops of equal
    structure are one compiled Function."""
    return (bool(sensors.is_ideal), tuple(int(v) for v in sensors.latency_vector()),
            tuple(int(v) for v in sensors.every_vector()), int(sensors.computation_delay))


def variant_loop(loop: ClosedLoop, sensors: SensorModel) -> ClosedLoop:
    """A new (unbuilt) parametric ClosedLoop of ``loop``'s design and plant with ``sensors``
    (a plain ClosedLoop: a shipped library is for its own loop's structure only)."""
    fields = {f.name: getattr(loop, f.name) for f in dataclasses.fields(ClosedLoop) if f.init}
    return ClosedLoop(**(fields | {"sensors": sensors}))


def with_sensors(loop: ClosedLoop, sensors: SensorModel) -> ClosedLoop:
    """``loop`` flying ``sensors`` of its own structure (:func:`loop_structure`): a shallow copy
    that shares its built Functions and compiled libraries, and draws the ``exo`` input
    (noise, bias) and states its settings from ``sensors``."""
    if loop.sensors == sensors:
        return loop
    if loop_structure(loop.sensors) != loop_structure(sensors):
        raise ValueError("with_sensors: the sensors' structure (latency, read periods, delay) is not the loop's")
    out = copy.copy(loop)
    object.__setattr__(out, "sensors", sensors)
    return out


def loop_for(loops: dict, name: str, sensors: SensorModel | None):
    """The loop of design ``name`` for a sample's ``sensors`` (None: the scenario's).

    ``loops[name]`` is the design's loop for the scenario's sensors; ``loops[(name,
    structure)]`` the one for another :func:`loop_structure` (a latency drawn by the
    campaign), built by the client, or here (once per process) when missing.
    """
    base = loops[name]
    if sensors is None:
        return base
    key = loop_structure(sensors)
    loop = base if loop_structure(base.sensors) == key else loops.get((name, key))
    if loop is None:
        loop = loops[(name, key)] = variant_loop(base, sensors)
    return with_sensors(loop, sensors)


@lru_cache(maxsize=4)
def _context(study_path: str, study_hash: str, cache_dir: str | None):
    """Per process: the study and its designs' loops (built once), keyed by the study's
    content hash, so a changed file is never served stale."""
    study = load_study(study_path)
    return study, build_loops(study)


def run_rows(study: Study, loops: dict, seed: int, sample_ids: Sequence[int], names: Sequence[str],
             cache_dir: str | None = None) -> list[dict]:
    """Run ``names`` on ``sample_ids`` with built ``loops``: one row per (sample, design),
    sample by sample and in the order of ``names``.

    The samples a design flies in one loop structure are run together, one per SIMD lane
    (:func:`workbench.simulation.lanes.run_lanes`: the bits of one run at a time). Where
    that cannot be (no lane build, a step it does not write), each sample is run alone.
    A sample whose perturbed airframe is invalid is a diverged row for every design; a
    run that raises :data:`INFRASTRUCTURE_ERRORS` (or any error that is not the
    workbench's) is a failed row naming this worker and the cause; never an exception.
    """
    _keep_arrays_in_heap()
    window = study.window_start
    rows: dict[tuple[int, str], dict] = {}
    drawn = []
    for sid in sample_ids:
        try:
            sample = draw_sample(study, seed, sid)
        except ConfigError as exc:
            rows.update({(sid, n): failed_row(sid, n, f"invalid perturbed airframe: {exc}") for n in names})
            continue
        scenario = dataclasses.replace(study.scenario, seed=sample.wind_seed)
        if sample.sensors is not None:
            scenario = dataclasses.replace(scenario, sensors=sample.sensors)
        drawn.append((sample, sample.plant(), scenario))
    for name in names:
        groups: dict[int, list] = {}  # per loop structure (its builds): the samples and their loops
        for sample, plant, scenario in drawn:
            loop = loop_for(loops, name, sample.sensors)
            groups.setdefault(id(getattr(loop, "_built", loop)), []).append((sample, plant, scenario, loop))
        for members in groups.values():
            results = _lane_results(members, name, cache_dir)
            for j, (sample, plant, scenario, loop) in enumerate(members):
                sid = sample.id
                try:
                    res = results[j] if results is not None else loop.run(
                        scenario, backend="compiled", cache_dir=cache_dir, keep_controller_state=False,
                        design_name=name, plant=plant,
                    )
                    rows[sid, name] = sample_row(sample, name, compute_metrics(res, window_start=window))
                except INFRASTRUCTURE_ERRORS as exc:
                    _raise_if_interrupted(exc)
                    rows[sid, name] = infrastructure_row(sid, name, _cause(exc))
                except (WorkbenchError, np.linalg.LinAlgError, FloatingPointError) as exc:
                    rows[sid, name] = failed_row(sid, name, f"{type(exc).__name__}: {exc}")
                except Exception as exc:  # not a result whatever it is: the run could not be made
                    _raise_if_interrupted(exc)
                    rows[sid, name] = infrastructure_row(sid, name, _cause(exc))
    return [rows[sid, n] for sid in sample_ids for n in names]


def _raise_if_interrupted(exc: BaseException) -> None:
    """Raise KeyboardInterrupt when ``exc`` comes of one: a Ctrl-C that lands inside a C
    extension's call (CasADi's ``DM.__array__``, say) reaches Python as a SystemError
    ("returned a result with an exception set") whose cause is the KeyboardInterrupt. It is
    the user's interrupt, not a run that could not be made: the campaign stops and keeps its
    rows (exit 130), it does not write a failed row and go on."""
    seen = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            raise KeyboardInterrupt from exc
        seen.add(id(e))
        e = e.__cause__ or e.__context__


#: The key under which a loop's builds remember that its lane rollout cannot be made in this
#: process (the cause): its samples are then run one at a time, without trying again.
NO_LANES = "lanes unavailable"


def _lane_results(members: list, name: str, cache_dir: str | None) -> list | None:
    """The results of ``members`` (``(sample, plant, scenario, loop)`` of one loop
    structure) run in lanes, or None when they are not (one sample; a loop without builds;
    a lane rollout that cannot be built or run here: the caller then runs each sample
    alone, which reports its own errors)."""
    loop = members[0][3]
    built = getattr(loop, "_built", None)
    if len(members) < 2 or built is None or NO_LANES in built:
        return None
    try:
        loop_lanes(loop, cache_dir=cache_dir)
    except Exception as exc:  # noqa: BLE001 - no lanes for this loop here (no compiler, an operation not written)
        _raise_if_interrupted(exc)
        built[NO_LANES] = _cause(exc)
        return None
    try:
        return run_lanes(loop, [m[2] for m in members], plants=[m[1] for m in members], loops=[m[3] for m in members],
                         cache_dir=cache_dir, keep_controller_state=False, design_name=name)
    except Exception as exc:  # noqa: BLE001 - the runs one by one report their own errors
        _raise_if_interrupted(exc)
        return None


def run_samples(
    study_path: str,
    study_hash: str,
    seed: int,
    sample_ids: Sequence[int],
    designs: Sequence[str] | None = None,
    cache_dir: str | None = None,
) -> list[dict]:
    """Run ``designs`` (default all) on ``sample_ids``, building the loops here from the
    study file (the worker sees the files and has a compiler).

    A module-level function of plain arguments, so that local process pools and Dask
    workers can run it unchanged. Returns one row per (sample, design); a worker that
    cannot load the study or build a loop returns failed rows (:func:`run_rows`).
    """
    try:
        study, loops = _context(str(study_path), study_hash, cache_dir)
    except Exception as exc:  # the study builds on the client: here it is the worker's environment
        if designs is None:
            raise
        return [infrastructure_row(sid, n, _cause(exc)) for sid in sample_ids for n in designs]
    names = list(designs) if designs is not None else list(study.design_names)
    return run_rows(study, loops, seed, sample_ids, names, cache_dir)


# ------------------------------------------------------------------ shipped loops
_KITS: dict[str, WorkerKit] = {}
_INSTALLED: dict[str, bytes] = {}


def install_kit(data: bytes, digest: str) -> None:
    """Keep a kit's bytes in this process (the initializer of a local worker process,
    which also leaves Ctrl-C to the client: the client stops the campaign)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _INSTALLED[digest] = data


def _kit(data: bytes | None, digest: str) -> WorkerKit:
    kit = _KITS.get(digest)
    if kit is None:
        data = _INSTALLED.get(digest) if data is None else data
        if data is None:
            raise LookupError(f"no campaign kit {digest[:12]} in this process")
        kit = unpack_kit(data)
        _KITS.clear()  # one campaign at a time per process
        _KITS[digest] = kit
    return kit


def run_kit_samples(data: bytes | None, digest: str, seed: int, sample_ids: Sequence[int],
                    designs: Sequence[str], cache_dir: str | None = None) -> list[dict]:
    """Run ``designs`` on ``sample_ids`` with the loops the client shipped.

    ``data`` is the kit's bytes (:func:`~workbench.campaign.shipping.pack_kit`), or None for
    the kit :func:`install_kit` put in this process; it is unpickled once per process.
    A kit that cannot be loaded gives failed rows naming this worker.
    """
    try:
        kit = _kit(data, digest)
    except Exception as exc:
        return [infrastructure_row(sid, n, _cause(exc)) for sid in sample_ids for n in designs]
    return run_rows(kit.study, kit.loops, seed, sample_ids, list(designs), cache_dir)
