"""Monte Carlo robustness campaigns over a study, on local cores or a Dask cluster.

A campaign runs every design of a study on the same ``N`` samples. Sample ``i`` of a
campaign with seed ``S`` is drawn from ``numpy.random.default_rng([S, i])`` (a
``SeedSequence`` keyed by the pair), so it does not depend on the order of execution, on
the number of workers or on the scheduler:

* Delta of Eq. (37), uniform on (-0.5, 0.5) as the paper describes (``montecarlo.
  uncertainty: random``; or the paper's matrix, or ``none``: Delta = 0; the wind always
  acts through B_wind, unlike a study scenario's ``uncertainty: none``);
* the seed of the sample's wind realisation (the study's wind model);
* the plant's airframe perturbations of ``montecarlo.perturbations`` (a factor uniform on
  (1 - f, 1 + f) per entry); B_wind scales with the perturbed mass.

The controllers are the study's designs, built for the study's airframe: only the plant
varies. Each design's closed loop is compiled once with the plant's numbers as an input
(:class:`workbench.simulate.ClosedLoop` with ``parametric=True``) and reused for every
sample.

Rows (one per sample and design) are appended to ``DIR/samples.csv`` as they arrive; a
campaign that is stopped and started again with the same ``DIR`` runs only the missing
rows (a partly written last line is dropped), and at the end the file is rewritten sorted
by sample and design, so it is the same file whatever the execution.
"""

from __future__ import annotations

import csv
import ctypes
import ctypes.util
import dataclasses
import hashlib
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from functools import lru_cache
from multiprocessing import get_context
from os import PathLike
from pathlib import Path

import numpy as np

from .airframe import Airframe, airframe_from_dict
from .designs import load_design
from .disturbances import B_WIND_UNIT, PAPER_DELTA, LumpedDisturbance, random_delta
from .errors import ConfigError, SimulationError, WorkbenchError
from .metrics import compute_metrics
from .simulate import ClosedLoop, plant_parameters
from .study import Study, StudyEntry, StudyResult, load_study
from .verify import verify

__all__ = [
    "Sample",
    "draw_sample",
    "run_samples",
    "run_campaign",
    "load_campaign",
    "rerun_sample",
    "CampaignResult",
    "DesignSummary",
    "ROW_FIELDS",
    "MANIFEST",
]

#: Columns of ``samples.csv``.
ROW_FIELDS = (
    "sample", "design", "rms_position_error", "rms_position_error_window", "max_position_error",
    "rms_yaw_error", "rms_control_total", "chattering_total", "diverged", "divergence_time",
    "divergence_reason", "wind_seed", "mass_factor",
)
RESULTS = "samples.csv"
MANIFEST = "campaign.json"


# ============================================================================== samples
@dataclass(frozen=True)
class Sample:
    """One drawn sample: Delta, the wind seed, and the perturbed plant airframe."""

    id: int
    delta: np.ndarray
    wind_seed: int
    airframe: Airframe
    factors: dict

    def plant(self) -> np.ndarray:
        """The ``plant`` input of a parametric closed loop for this sample."""
        lump = LumpedDisturbance(self.delta, self.airframe.mass * B_WIND_UNIT, self.airframe)
        return plant_parameters(self.airframe, lump)


def _factor(rng: np.random.Generator, f: float, shape=()) -> np.ndarray:
    return 1.0 + rng.uniform(-f, f, size=shape) if f > 0 else np.ones(shape)


def draw_sample(study: Study, seed: int, sample_id: int) -> Sample:
    """Sample ``sample_id`` of the campaign with ``seed`` (module docstring).

    Raises
    ------
    ConfigError
        The perturbed airframe is not valid (e.g. its cyclic/pedal block became singular).
    """
    spec = study.spec.montecarlo
    rng = np.random.default_rng([int(seed), int(sample_id)])
    delta = {"random": None, "paper": PAPER_DELTA, "none": np.zeros((6, 9))}[spec.uncertainty]
    delta = random_delta(rng) if delta is None else np.array(delta)
    wind_seed = int(rng.integers(0, 2**31 - 1))
    pert = spec.perturbations
    base = study.airframe.to_dict()
    f = {
        "mass": float(_factor(rng, pert.mass)),
        "inertia": _factor(rng, pert.inertia, (4,)),
        "Z_w": float(_factor(rng, pert.Z_w)),
        "Z_col": float(_factor(rng, pert.Z_col)),
        "omega_coefficient": _factor(rng, pert.omega_coefficient, (3, 3)),
        "control_matrix": _factor(rng, pert.control_matrix, (3, 4)),
        "tau_f": float(_factor(rng, pert.tau_f)),
    }
    d = json.loads(json.dumps(base))
    d["mass"] *= f["mass"]
    for k, key in enumerate(("Jxx", "Jyy", "Jzz", "Jxz")):
        d["inertia"][key] *= f["inertia"][k]
    d["thrust"]["Z_w"] *= f["Z_w"]
    d["thrust"]["Z_col"] *= f["Z_col"]
    d["rotor"]["omega_coefficient"] = (np.array(d["rotor"]["omega_coefficient"]) * f["omega_coefficient"]).tolist()
    d["rotor"]["control_matrix"] = (np.array(d["rotor"]["control_matrix"]) * f["control_matrix"]).tolist()
    d["flapping"]["tau_f"] *= f["tau_f"]
    af = airframe_from_dict(d, source=f"{study.source}: montecarlo sample {sample_id}")
    return Sample(id=int(sample_id), delta=delta, wind_seed=wind_seed, airframe=af, factors=f)


# ============================================================================== workers
def _study_hash(path: Path, study: Study | None = None) -> str:
    """sha256 over the study file and every file it names (so a resumed campaign is the same)."""
    study = load_study(path) if study is None else study
    h = hashlib.sha256()
    files = [Path(path), Path(study.airframe.source or "")] + list(study.design_paths)
    for p in files:
        h.update(str(p.name).encode())
        h.update(Path(p).read_bytes())
    return h.hexdigest()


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


def _row(sample: Sample, design: str, metrics) -> dict:
    m = metrics
    return {
        "sample": sample.id,
        "design": design,
        "rms_position_error": m.rms_position_error,
        "rms_position_error_window": m.rms_position_error_window,
        "max_position_error": m.max_position_error,
        "rms_yaw_error": m.rms_yaw_error,
        "rms_control_total": m.rms_control_total,
        "chattering_total": m.chattering_total,
        "diverged": bool(m.diverged),
        "divergence_time": m.divergence_time,
        "divergence_reason": m.divergence_reason or "",
        "wind_seed": sample.wind_seed,
        "mass_factor": sample.factors["mass"],
    }


def _failed_row(sample_id: int, design: str, reason: str) -> dict:
    row = {k: None for k in ROW_FIELDS}
    row.update(sample=sample_id, design=design, diverged=True, divergence_time=0.0, divergence_reason=reason)
    return row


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
            rows += [_failed_row(sid, n, f"invalid perturbed airframe: {exc}") for n in names]
            continue
        plant = sample.plant()
        scenario = dataclasses.replace(study.scenario, seed=sample.wind_seed)
        for name in names:
            try:
                res = loops[name].run(
                    scenario, backend="compiled", cache_dir=cache_dir, keep_controller_state=False,
                    design_name=name, plant=plant,
                )
                rows.append(_row(sample, name, compute_metrics(res, window_start=window)))
            except (WorkbenchError, np.linalg.LinAlgError, FloatingPointError) as exc:
                rows.append(_failed_row(sid, name, f"{type(exc).__name__}: {exc}"))
    return rows


# ============================================================================== results file
def _format(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # shortest string that reads back to the same double
    return str(v)


def _parse(row: dict) -> dict:
    out = dict(row)
    out["sample"] = int(row["sample"])
    for k in ("rms_position_error", "rms_position_error_window", "max_position_error", "rms_yaw_error",
              "rms_control_total", "chattering_total", "divergence_time", "mass_factor"):
        out[k] = float(row[k]) if row.get(k) not in (None, "") else None
    out["wind_seed"] = int(row["wind_seed"]) if row.get("wind_seed") not in (None, "") else None
    out["diverged"] = row["diverged"] == "1"
    return out


def _read_rows(path: Path) -> list[dict]:
    """Complete rows of a results file; a partly written last line is dropped (and cut)."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    keep = raw[: raw.rfind(b"\n") + 1] if raw else b""
    if len(keep) != len(raw):
        with path.open("r+b") as fh:
            fh.truncate(len(keep))
    text = keep.decode("utf-8")
    reader = csv.DictReader(text.splitlines())
    if reader.fieldnames is None:
        return []
    if tuple(reader.fieldnames) != ROW_FIELDS:
        raise ConfigError(f"expected the columns {', '.join(ROW_FIELDS)}, found {', '.join(reader.fieldnames)}", file=str(path))
    return [_parse(r) for r in reader if len(r) == len(ROW_FIELDS) and None not in r.values()]


class _Writer:
    """Appends rows and flushes each one (an interrupted campaign keeps what it ran)."""

    def __init__(self, path: Path):
        new = not path.exists() or path.stat().st_size == 0
        self._fh = path.open("a", newline="", encoding="utf-8")
        self._w = csv.writer(self._fh)
        if new:
            self._w.writerow(ROW_FIELDS)
            self._fh.flush()

    def write(self, row: dict) -> None:
        self._w.writerow([_format(row[k]) for k in ROW_FIELDS])
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def _write_sorted(path: Path, rows: list[dict], order: Sequence[str]) -> None:
    rank = {n: i for i, n in enumerate(order)}
    rows = sorted(rows, key=lambda r: (r["sample"], rank.get(r["design"], len(rank))))
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(ROW_FIELDS)
        for r in rows:
            w.writerow([_format(r[k]) for k in ROW_FIELDS])
    os.replace(tmp, path)


# ============================================================================== summary
@dataclass(frozen=True)
class DesignSummary:
    """The RMS distribution and the failures of one design over a campaign."""

    design: str
    samples: int
    failures: int
    failure_ids: tuple[int, ...]
    percentiles: dict
    mean: float
    mean_ci: tuple[float, float]
    median: float
    median_ci: tuple[float, float]
    worst_sample: int | None

    @property
    def failure_rate(self) -> float:
        return self.failures / self.samples if self.samples else math.nan


def _bootstrap_ci(values: np.ndarray, stat, rng: np.random.Generator, n: int = 2000) -> tuple[float, float]:
    if values.size == 0:
        return (math.nan, math.nan)
    idx = rng.integers(0, values.size, size=(n, values.size))
    stats = stat(values[idx], axis=1)
    lo, hi = np.percentile(stats, [2.5, 97.5])
    return (float(lo), float(hi))


def summarise(rows: Iterable[dict], order: Sequence[str], *, seed: int = 0) -> list[DesignSummary]:
    """Per design: percentiles of the RMS of the runs that did not diverge, the failure
    rate with the failing sample ids, mean and median with bootstrap 95 % intervals (seeded),
    and the worst sample (the first failure, else the largest RMS)."""
    rows = list(rows)
    out = []
    for k, name in enumerate(order):
        mine = sorted((r for r in rows if r["design"] == name), key=lambda r: r["sample"])
        ok = [r for r in mine if not r["diverged"]]
        fails = [r["sample"] for r in mine if r["diverged"]]
        v = np.array([r["rms_position_error"] for r in ok], dtype=float)
        rng = np.random.default_rng([seed, k])
        pct = {f"p{q}": (float(np.percentile(v, q)) if v.size else math.nan) for q in (5, 25, 50, 75, 95)}
        worst = fails[0] if fails else (ok[int(np.argmax(v))]["sample"] if v.size else None)
        out.append(DesignSummary(
            design=name, samples=len(mine), failures=len(fails), failure_ids=tuple(fails),
            percentiles=pct, mean=float(v.mean()) if v.size else math.nan,
            mean_ci=_bootstrap_ci(v, np.mean, rng), median=pct["p50"],
            median_ci=_bootstrap_ci(v, np.median, rng), worst_sample=worst,
        ))
    return out


@dataclass(frozen=True)
class CampaignResult:
    """The rows of a campaign (sorted by sample, then design) and their summaries."""

    study: Study
    seed: int
    samples: int
    rows: tuple[dict, ...]
    directory: Path
    timing: dict = field(default_factory=dict)

    @property
    def designs(self) -> tuple[str, ...]:
        return self.study.design_names

    def summaries(self) -> list[DesignSummary]:
        return summarise(self.rows, self.designs, seed=self.seed)

    def ranking(self) -> list[DesignSummary]:
        """Designs ordered by failure rate, then median RMS."""
        return sorted(self.summaries(), key=lambda s: (s.failure_rate, s.median if math.isfinite(s.median) else math.inf))

    def to_text(self) -> str:
        lines = [f"campaign: {self.samples} samples x {len(self.designs)} designs, seed {self.seed}",
                 f"{'rank':<5}{'design':<24}{'median RMS':>11}{'95% CI':>20}{'p95':>9}{'failures':>10}  worst sample"]
        for i, s in enumerate(self.ranking(), 1):
            ci = f"[{s.median_ci[0]:.3f}, {s.median_ci[1]:.3f}]"
            lines.append(f"{i:<5}{s.design:<24}{s.median:11.3f}{ci:>20}{s.percentiles['p95']:9.3f}"
                         f"{s.failures:>5}/{s.samples:<4}  {s.worst_sample}")
        return "\n".join(lines)


# ============================================================================== running
def _count(value, what: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{what}: expected an integer >= {minimum}, found {value!r}")
    return value


def _manifest(out: Path, study_path: Path, study_hash: str, seed: int) -> None:
    man = out / MANIFEST
    want = {"study": str(study_path), "study_hash": study_hash, "seed": int(seed)}
    if not man.exists() and (out / RESULTS).exists():
        raise ConfigError(f"holds a {RESULTS} without {MANIFEST}: its seed and study are unknown; "
                          "expected a campaign directory written by workbench, or an empty one", file=str(out))
    if man.exists():
        have = json.loads(man.read_text())
        if have.get("study_hash") != study_hash or have.get("seed") != int(seed):
            raise ConfigError(
                f"holds a campaign of another study or seed ({have.get('study')}, seed {have.get('seed')}); "
                "expected the same study files and seed to resume, or use another directory", file=str(out),
            )
    else:
        man.write_text(json.dumps(want, indent=2))


def _chunks(pairs: dict[int, list[str]], size: int) -> list[tuple[list[int], list[str]]]:
    """Group the missing (sample, designs) into tasks of ``size`` samples with equal design lists."""
    by_designs: dict[tuple, list[int]] = {}
    for sid, names in sorted(pairs.items()):
        by_designs.setdefault(tuple(names), []).append(sid)
    tasks = []
    for names, sids in by_designs.items():
        for i in range(0, len(sids), size):
            tasks.append((sids[i : i + size], list(names)))
    return tasks


def run_campaign(
    study_path: str | PathLike[str],
    samples: int,
    out_dir: str | PathLike[str],
    *,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    samples_per_task: int = 5,
    cache_dir: str | PathLike[str] | None = None,
    progress: Callable[[int, int], None] | bool = False,
) -> CampaignResult:
    """Run (or resume) a campaign and return its rows.

    Parameters
    ----------
    study_path : path
        The study file; its ``montecarlo`` section sets the draws.
    samples : int
        Number of samples N (ids 0 .. N-1).
    out_dir : path
        Results directory (``samples.csv``, ``campaign.json``); an existing one is resumed.
    seed : int
        Campaign seed.
    workers : int, optional
        Local worker processes (default: the number of cores); 1 runs in this process.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://HOST:PORT``); the workers must see
        the same files (shared file system).
    samples_per_task : int
        Samples per task sent to a worker.
    progress : callable or bool
        ``progress(done, total)`` after each row, or True for a progress bar with the time
        left.
    """
    t0 = time.perf_counter()
    _count(samples, "samples", 1)
    _count(seed, "seed", 0)
    _count(samples_per_task, "samples_per_task", 1)
    if workers is not None:
        _count(workers, "workers", 1)
    study_path = Path(study_path).resolve()
    study = load_study(study_path)
    shash = _study_hash(study_path, study)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the campaign directory: {exc.strerror}", file=str(out)) from exc
    _manifest(out, study_path, shash, seed)
    results = out / RESULTS
    rows = _unique(_read_rows(results))  # every row on disk is kept, also beyond `samples`
    done = {(r["sample"], r["design"]) for r in rows}
    missing: dict[int, list[str]] = {}
    for sid in range(samples):
        names = [n for n in study.design_names if (sid, n) not in done]
        if names:
            missing[sid] = names
    total = samples * len(study.design_names)
    tasks = _chunks(missing, samples_per_task)
    cache = None if cache_dir is None else str(Path(cache_dir).resolve())
    bar = None
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=len(done), unit="run", desc="campaign")
        progress = lambda d, t: bar.update(1)  # noqa: E731
    writer = _Writer(results)
    count = len(rows)

    def take(new_rows):
        nonlocal count
        for r in new_rows:
            if (r["sample"], r["design"]) in done:  # never twice (e.g. a task retried by Dask)
                continue
            done.add((r["sample"], r["design"]))
            writer.write(r)
            rows.append(r)
            count += 1
            if progress:
                progress(count, total)

    try:
        args = (str(study_path), shash, int(seed))
        if tasks and scheduler is not None:
            try:
                from distributed import Client
                from distributed import as_completed as dask_completed
            except ImportError as exc:  # pragma: no cover - a dependency of the project
                raise SimulationError(f"--scheduler needs dask.distributed: {exc}") from exc
            try:
                client = Client(scheduler, timeout=30)
            except (OSError, ValueError, TypeError) as exc:
                raise SimulationError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from exc
            try:
                futures = [client.submit(run_samples, *args, sids, names, cache, pure=False) for sids, names in tasks]
                for fut in dask_completed(futures):
                    take(fut.result())
            finally:
                client.close()
        elif tasks and (workers or os.cpu_count() or 1) == 1:
            for sids, names in tasks:
                take(run_samples(*args, sids, names, cache))
        elif tasks:
            n = workers or os.cpu_count() or 1
            pool = ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"))
            try:
                futures = [pool.submit(run_samples, *args, sids, names, cache) for sids, names in tasks]
                for fut in as_completed(futures):
                    take(fut.result())
            finally:  # on an error or Ctrl-C do not wait for the queued tasks
                pool.shutdown(wait=True, cancel_futures=True)
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    _write_sorted(results, rows, study.design_names)
    rows = [r for r in _read_rows(results) if r["sample"] < samples]
    return CampaignResult(study=study, seed=seed, samples=samples, rows=tuple(rows), directory=out,
                          timing={"total": time.perf_counter() - t0})


def _unique(rows: list[dict]) -> list[dict]:
    """The first row of each (sample, design)."""
    seen, out = set(), []
    for r in rows:
        key = (r["sample"], r["design"])
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


def load_campaign(out_dir: str | PathLike[str]) -> CampaignResult:
    """Read a campaign directory written by :func:`run_campaign`."""
    out = Path(out_dir)
    man = out / MANIFEST
    if not man.exists():
        raise ConfigError("not a campaign directory (no campaign.json)", file=str(out))
    info = json.loads(man.read_text())
    study = load_study(info["study"])
    if _study_hash(Path(info["study"]), study) != info.get("study_hash"):
        raise ConfigError(f"the study files of this campaign ({info['study']}) changed since it ran; "
                          "expected the files it was run with", file=str(out))
    rows = _unique(_read_rows(out / RESULTS))
    n = 1 + max((r["sample"] for r in rows), default=-1)
    return CampaignResult(study=study, seed=int(info["seed"]), samples=n, rows=tuple(rows), directory=out)


def rerun_sample(study_path: str | PathLike[str], seed: int, sample_id: int, *, designs: Sequence[str] | None = None,
                 cache_dir: str | PathLike[str] | None = None) -> StudyResult:
    """Re-run one sample alone, with full time series, as a :class:`StudyResult` (for the
    study report): the worst sample of a design, found by its id."""
    _count(seed, "seed", 0)
    _count(sample_id, "rerun", 0)
    study = load_study(study_path)
    names = list(designs) if designs else list(study.design_names)
    unknown = [n for n in names if n not in study.design_names]
    if unknown:
        raise ConfigError(f"expected design names of the study ({', '.join(study.design_names)}), found {', '.join(unknown)}",
                          file=str(study_path), key="designs")
    sample = draw_sample(study, seed, sample_id)
    plant = sample.plant()
    scenario = dataclasses.replace(study.scenario, seed=sample.wind_seed)
    entries = []
    for i, (path, name) in enumerate(zip(study.design_paths, study.design_names)):
        if name not in names:
            continue
        design = load_design(path, airframe=study.airframe)
        loop = ClosedLoop.for_scenario(design, study.scenario, parametric=True)
        res = loop.run(scenario, cache_dir=cache_dir, design_name=name, plant=plant)
        entries.append(StudyEntry(
            index=i, name=name, path=path, design=design, verification=verify(design), result=res,
            metrics=compute_metrics(res, window_start=study.window_start),
            published_rms=None, notes=(f"montecarlo sample {sample_id} (seed {seed}), wind seed {sample.wind_seed}",),
        ))
    return StudyResult(study=study, entries=tuple(entries))
