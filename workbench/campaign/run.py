"""Running, resuming, loading and re-running campaigns, on local cores or a Dask cluster.

:func:`run_campaign` draws every sample of every design (:mod:`~workbench.campaign.sampling`),
hands them in tasks to the workers (:mod:`~workbench.campaign.worker`): the same process, a
process pool, or a Dask scheduler, and appends their rows to ``samples.csv`` as they arrive
(:mod:`~workbench.campaign.rows`). A campaign directory holds ``campaign.json`` (the study,
its hash, the seed) so that a stopped campaign resumes with the same draws, and
:func:`load_campaign` reads it back as a :class:`~workbench.campaign.CampaignResult`.
:func:`rerun_sample` runs one sample alone with its full time series.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from os import PathLike
from pathlib import Path

from ..config import check_int
from ..errors import ConfigError, SimulationError
from ..study.loading import Study, load_study
from ..study.run import StudyResult, run_design
from .rows import RESULTS, read_rows, unique_rows, write_sorted, RowWriter
from .sampling import draw_sample
from .summary import CampaignResult
from .worker import run_samples

__all__ = [
    "campaign_seed",
    "check_campaign_of",
    "MANIFEST",
    "load_campaign",
    "rerun_sample",
    "run_campaign",
]


MANIFEST = "campaign.json"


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


# ============================================================================== running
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
    check_int(samples, "samples", 1)
    check_int(seed, "seed", 0)
    check_int(samples_per_task, "samples_per_task", 1)
    if workers is not None:
        check_int(workers, "workers", 1)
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
    rows = unique_rows(read_rows(results))  # every row on disk is kept, also beyond `samples`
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
    writer = RowWriter(results)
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
    write_sorted(results, rows, study.design_names)
    rows = [r for r in read_rows(results) if r["sample"] < samples]
    return CampaignResult(study=study, seed=seed, samples=samples, rows=tuple(rows), directory=out,
                          timing={"total": time.perf_counter() - t0})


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
    rows = unique_rows(read_rows(out / RESULTS))
    n = 1 + max((r["sample"] for r in rows), default=-1)
    return CampaignResult(study=study, seed=int(info["seed"]), samples=n, rows=tuple(rows), directory=out)


def campaign_seed(out_dir: str | PathLike[str]) -> int | None:
    """The seed of the campaign in ``out_dir``, or None when it holds no campaign."""
    man = Path(out_dir) / MANIFEST
    if not man.exists():
        return None
    return int(json.loads(man.read_text())["seed"])


def check_campaign_of(campaign: CampaignResult, study_path: str | PathLike[str]) -> None:
    """Raise :class:`ConfigError` unless ``campaign`` was run on the study file ``study_path``."""
    if Path(campaign.study.source).resolve() != Path(study_path).resolve():
        raise ConfigError(f"is a campaign of {campaign.study.source}, not of {study_path}",
                          file=str(campaign.directory))


def rerun_sample(study_path: str | PathLike[str], seed: int, sample_id: int, *, designs: Sequence[str] | None = None,
                 cache_dir: str | PathLike[str] | None = None) -> StudyResult:
    """Re-run one sample alone, with full time series, as a :class:`StudyResult` (for the
    study report): the worst sample of a design, found by its id."""
    check_int(seed, "seed", 0)
    check_int(sample_id, "rerun", 0)
    study = load_study(study_path)
    names = list(designs) if designs else list(study.design_names)
    unknown = [n for n in names if n not in study.design_names]
    if unknown:
        raise ConfigError(f"expected design names of the study ({', '.join(study.design_names)}), found {', '.join(unknown)}",
                          file=str(study_path), key="designs")
    sample = draw_sample(study, seed, sample_id)
    plant = sample.plant()
    scenario = dataclasses.replace(study.scenario, seed=sample.wind_seed)
    note = f"montecarlo sample {sample_id} (seed {seed}), wind seed {sample.wind_seed}"
    entries = tuple(
        run_design(study, i, scenario=scenario, plant=plant, cache_dir=cache_dir, notes=(note,))
        for i, name in enumerate(study.design_names) if name in names
    )
    return StudyResult(study=study, entries=entries)
