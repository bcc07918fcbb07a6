"""Running, resuming, loading and re-running campaigns, on local cores or a Dask cluster.

:func:`run_campaign` draws every sample of every design (:mod:`~workbench.campaign.sampling`),
builds each design's compiled closed loop once, here, and hands the samples in tasks to the
workers (:mod:`~workbench.campaign.worker`): the same process, a process pool, or a Dask
scheduler, which receive the built loops (:mod:`~workbench.campaign.shipping`) and append
their rows to ``samples.csv`` as they arrive (:mod:`~workbench.campaign.rows`). A campaign
directory holds ``campaign.json`` (:mod:`~workbench.campaign.manifest`: the study, its
hash, the seed) so that a stopped campaign resumes with the same draws, and
:func:`load_campaign` reads it back as a :class:`~workbench.campaign.CampaignResult`.
:func:`rerun_sample` runs one sample alone with its full time series.

A run that could not be made (no compiler, a full disk, a lost worker) is a *failed* row:
the campaign then raises :class:`CampaignFailed` after writing every row it has, a resume
runs the failed rows again, and no statistic is computed while one is left.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from os import PathLike
from pathlib import Path

from ..config import check_int, check_seed
from ..errors import ConfigError, SimulationError
from ..simulation.lanes import LANES
from ..simulation.rollout import DEFAULT_CHUNK
from ..study.loading import Study, load_study
from ..study.run import StudyResult, run_design
from .manifest import MANIFEST, check_campaign_directory, read_manifest, write_manifest
from .pool import worker_pool
from .rows import RESULTS, RowWriter, infrastructure_row, is_failed, read_rows, unique_rows, write_sorted
from .sampling import draw_sample, sample_sensors
from .shipping import WorkerKit, pack_kit, ship_loop
from .summary import CampaignResult
from .worker import (
    INFRASTRUCTURE_ERRORS,
    build_loops,
    install_kit,
    loop_structure,
    run_kit_samples,
    run_rows,
    run_samples,
    variant_loop,
    worker_name,
)

__all__ = [
    "MAX_ROWS",
    "CampaignFailed",
    "campaign_samples",
    "campaign_seed",
    "check_campaign_of",
    "MANIFEST",
    "load_campaign",
    "rerun_sample",
    "run_campaign",
    "study_hash",
]


class CampaignFailed(SimulationError):
    """Runs of a campaign could not be made (no compiler, a full disk, a lost worker).

    Every row that was made is on disk, the failed ones as *failed* rows; running the same
    campaign again runs those. Attributes: ``directory``, ``failed`` (number of failed
    runs), ``total`` (runs of the campaign) and ``cause`` (the first failure: the worker
    and the error).
    """

    def __init__(self, message: str = "", *, directory: str | None = None, failed: int = 0, total: int = 0,
                 cause: str = "", file: str | None = None, key: str | None = None):
        super().__init__(message, file=file, key=key)
        self.directory, self.failed, self.total, self.cause = directory, failed, total, cause


# ============================================================================== the study
def study_hash(path: str | PathLike[str], study: Study | None = None) -> str:
    """sha256 over the study file and every file it names (the excitation CSV by its samples),
    by file name and content (not by path): a resumed campaign is the same, and a moved one
    still is."""
    study = load_study(path) if study is None else study
    h = hashlib.sha256()
    files = [Path(path), Path(study.airframe.source or "")] + list(study.design_paths)
    for p in files:
        h.update(str(p.name).encode())
        h.update(Path(p).read_bytes())
    excitation = study.scenario.excitation
    if excitation is not None:  # its CSV is a file the study names too: by content
        h.update(b"excitation")
        h.update(excitation.digest().encode())
    return h.hexdigest()


def _check_resume(out: Path, manifest, shash: str, seed: int) -> None:
    if manifest is not None and (manifest.study_hash != shash or manifest.seed != int(seed)):
        raise ConfigError(
            f"holds a campaign of another study or seed ({manifest.stored}, seed {manifest.seed}); "
            "expected the same study files and seed to resume, or use another directory", file=str(out),
        )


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


class _Bar:
    """The progress bar of a campaign: one tick per sample, the time left from the samples
    completed since the first one (not from the start-up, which builds the loops)."""

    def __init__(self, total: int, done: int):
        from tqdm import tqdm  # only when a bar is asked for

        self.done = done
        self.bar = tqdm(total=total, initial=done, unit="sample", desc="campaign")
        self.bar.set_postfix_str("building the closed loops")
        self.started = False

    def __call__(self, done: int, total: int) -> None:
        if not self.started:  # the clock starts at the first completed sample
            self.started = True
            self.bar.set_postfix_str("")
            self.bar.reset(total=total)
            self.bar.initial = self.bar.n = self.bar.last_print_n = done
            self.bar.refresh()
        else:
            self.bar.update(done - self.bar.n)

    def close(self) -> None:
        self.bar.close()


#: Default largest campaign, in rows (samples x designs), that :func:`run_campaign` accepts.
MAX_ROWS = 10_000_000
#: Bytes of one row of ``samples.csv``, about (13 numbers and a short reason), for the estimate.
ROW_BYTES = 200


# ============================================================================== running
def run_campaign(
    study_path: str | PathLike[str],
    samples: int,
    out_dir: str | PathLike[str],
    *,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    samples_per_task: int = LANES,
    cache_dir: str | PathLike[str] | None = None,
    progress: Callable[[int, int], None] | bool = False,
    ship: bool = True,
    max_rows: int | None = MAX_ROWS,
) -> CampaignResult:
    """Run (or resume) a campaign and return its rows.

    Parameters
    ----------
    study_path : path
        The study file; its ``montecarlo`` section sets the draws.
    samples : int
        Number of samples N (ids 0 .. N-1).
    out_dir : path
        Results directory (``samples.csv``, ``campaign.json``); an existing campaign is
        resumed (its missing and failed rows are run). A directory that holds a study
        report or rows of no campaign is refused before anything is written.
    seed : int
        Campaign seed.
    workers : int, optional
        Local worker processes (default: the number of cores); 1 runs in this process.
        Not used with ``scheduler``.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://HOST:PORT``).
    samples_per_task : int
        Samples per task sent to a worker (default :data:`~workbench.simulation.lanes.LANES`,
        4: a worker flies a task's samples of one design together, one per SIMD lane, and a
        crash loses at most the running tasks).
    cache_dir : path, optional
        Build cache of this process and of the workers (default ``$WORKBENCH_CACHE`` or
        ``./.workbench_cache`` of each process).
    progress : callable or bool
        ``progress(done, total)`` in samples, after each completed sample, or True for a
        progress bar with the time left.
    ship : bool
        Build the compiled loops here and ship them to the workers (default), which then
        need neither the study files nor a compiler (a worker of another machine type
        builds for itself). False: every worker process loads the study from its path
        and builds (the same files at the same path, a C compiler on every worker).
    max_rows : int or None
        Refuse a campaign of more than this many rows (samples x designs) before anything
        runs or is written (default :data:`MAX_ROWS`: ten million rows are about 2 GB of
        ``samples.csv`` and as much memory for the bookkeeping); None for no limit.

    Raises
    ------
    CampaignFailed
        Runs could not be made (their rows are *failed*, with the worker and the cause);
        every other row is kept, and running the campaign again runs the failed ones.
        Also when this process cannot build the loops (no compiler here).
    ConfigError
        Bad arguments, study files, or a directory that is not a campaign's (nothing is
        written then).
    KeyboardInterrupt
        Ctrl-C: the rows made so far are on disk; running the campaign again resumes it.
    """
    t0 = time.perf_counter()
    check_int(samples, "samples", 1)
    check_seed(seed, "seed")
    check_int(samples_per_task, "samples_per_task", 1)
    if workers is not None:
        check_int(workers, "workers", 1)
    study_path = Path(study_path).resolve()
    study = load_study(study_path)
    n_rows = samples * len(study.design_names)
    if max_rows is not None and n_rows > check_int(max_rows, "max_rows", 1):
        raise ConfigError(
            f"{samples} samples x {len(study.design_names)} designs = {n_rows} rows (about "
            f"{n_rows * ROW_BYTES / 1e9:.3g} GB of samples.csv); expected at most max_rows = {max_rows} rows: "
            "raise max_rows (--max-rows) to run a campaign this large", key="samples")
    shash = study_hash(study_path, study)
    out = Path(out_dir)
    manifest = check_campaign_directory(out, RESULTS)
    _check_resume(out, manifest, shash, seed)
    results = out / RESULTS
    rows = unique_rows(read_rows(results))  # every row on disk is kept, also beyond `samples`
    done = {(r["sample"], r["design"]) for r in rows if not is_failed(r)}
    missing: dict[int, list[str]] = {}
    for sid in range(samples):
        names = [n for n in study.design_names if (sid, n) not in done]
        if names:
            missing[sid] = names
    tasks = _chunks(missing, samples_per_task)
    cache = None if cache_dir is None else str(Path(cache_dir).resolve())
    local = scheduler is None and (workers or os.cpu_count() or 1) == 1
    bar = _Bar(samples, samples - len(missing)) if progress is True and tasks else None
    report = bar if bar is not None else (progress or None)
    try:
        kit = loops = None
        if tasks and (ship or local):
            try:
                loops = build_loops(study)
                loops |= _variant_loops(study, seed, missing, loops)
                shipped = {n: ship_loop(loop, DEFAULT_CHUNK, cache_dir=cache, lanes=samples_per_task > 1)
                           for n, loop in loops.items()}
            except INFRASTRUCTURE_ERRORS as exc:
                raise CampaignFailed(f"this process ({worker_name()}) cannot build the closed loops: "
                                     f"{type(exc).__name__}: {exc}", directory=str(out), total=len(study.design_names) * samples,
                                     cause=str(exc), file=str(out)) from exc
            loops = shipped
            if not local:
                kit = pack_kit(WorkerKit(study=study, study_hash=shash, loops=shipped))
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"cannot create the campaign directory: {exc.strerror}", file=str(out)) from exc
        if manifest is None:
            write_manifest(out, study_path, shash, seed)
        rows = _execute(study, study_path, shash, seed, samples, tasks, rows, missing, results, cache, scheduler,
                        workers, local, loops, kit, report)
    finally:
        if bar is not None:
            bar.close()
    write_sorted(results, rows, study.design_names)
    rows = [r for r in read_rows(results) if r["sample"] < samples]
    failed = [r for r in rows if is_failed(r)]
    if failed:
        raise CampaignFailed(
            f"{len(failed)} of {samples * len(study.design_names)} runs could not be made and are failed rows "
            f"(first: sample {failed[0]['sample']}, {failed[0]['design']}: {failed[0]['failure']:.400}); "
            "fix the workers and run the same campaign again to run them",
            directory=str(out), failed=len(failed), total=samples * len(study.design_names),
            cause=failed[0]["failure"], file=str(out),
        )
    return CampaignResult(study=study, seed=seed, samples=samples, rows=tuple(rows), directory=out,
                          timing={"total": time.perf_counter() - t0})


def _variant_loops(study: Study, seed: int, missing: dict[int, list[str]], loops: dict) -> dict:
    """The loops of every other sensor structure the missing samples fly (a drawn latency:
    one loop per design and distinct :func:`~workbench.campaign.worker.loop_structure`),
    keyed ``(design, structure)`` as :func:`~workbench.campaign.worker.loop_for` looks them up."""
    if study.spec.montecarlo.realism is None or study.spec.montecarlo.realism.sensors is None:
        return {}
    nominal = loop_structure(study.scenario.sensors)
    variants: dict[tuple, object] = {}
    for sid in sorted(missing):
        sensors = sample_sensors(study, seed, sid)
        key = loop_structure(sensors)
        if key != nominal and key not in variants:
            variants[key] = sensors
    return {(name, key): variant_loop(loops[name], sensors) for key, sensors in variants.items()
            for name in study.design_names}


def _execute(study, study_path, shash, seed, n_samples, tasks, rows, missing, results, cache, scheduler, workers,
             local, loops, kit, report) -> list[dict]:
    """Run the tasks where they go and take their rows as they arrive; returns every row."""
    pending = {sid: set(names) for sid, names in missing.items()}
    done_samples = [n_samples - len(pending)]
    by_key = {(r["sample"], r["design"]): i for i, r in enumerate(rows)}
    writer = RowWriter(results)

    def take(new_rows):
        fresh, seen = [], set()
        for r in new_rows:
            key = (r["sample"], r["design"])
            if key in seen or (key in by_key and not is_failed(rows[by_key[key]])):  # never twice (a task retried by Dask)
                continue
            seen.add(key)
            fresh.append(r)
        writer.write_rows(fresh)  # the task's rows on disk (one fsync) before they count as done
        for r in fresh:
            key = (r["sample"], r["design"])
            if key in by_key:
                rows[by_key[key]] = r  # a failed row run again
            else:
                by_key[key] = len(rows)
                rows.append(r)
            left = pending.get(r["sample"])
            if left is not None:
                left.discard(r["design"])
                if not left:
                    del pending[r["sample"]]
                    done_samples[0] += 1
                    if report:
                        report(done_samples[0], n_samples)

    def lost(sids, names, what, exc):
        take([infrastructure_row(s, n, f"{what}: {type(exc).__name__}: {exc}") for s in sids for n in names])

    try:
        if not tasks:
            return rows
        if local:
            for sids, names in tasks:
                take(run_rows(study, loops, seed, sids, names, cache))
        elif scheduler is not None:
            _dask(scheduler, tasks, kit, (str(study_path), shash, int(seed)), cache, take, lost)
        else:
            n = workers or os.cpu_count() or 1
            init = {} if kit is None else {"initializer": install_kit, "initargs": kit}
            with worker_pool(n, **init) as pool:  # on an error or Ctrl-C it does not wait for the queued tasks
                if kit is None:
                    futures = {pool.submit(run_samples, str(study_path), shash, int(seed), sids, names, cache): (sids, names)
                               for sids, names in tasks}
                else:
                    futures = {pool.submit(run_kit_samples, None, kit[1], int(seed), sids, names, cache): (sids, names)
                               for sids, names in tasks}
                for fut in as_completed(futures):
                    try:
                        got = fut.result()
                    except Exception as exc:  # a local worker process lost (killed, out of memory)
                        lost(*futures[fut], "a local worker process", exc)
                        continue
                    take(got)
    finally:
        writer.close()
    return rows


def _dask(scheduler, tasks, kit, args, cache, take, lost) -> None:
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
        if kit is None:
            futures = {client.submit(run_samples, *args, sids, names, cache, pure=False): (sids, names)
                       for sids, names in tasks}
        else:
            data = client.scatter(kit[0], broadcast=True)  # once to every worker, not once per task
            futures = {client.submit(run_kit_samples, data, kit[1], args[2], sids, names, cache, pure=False): (sids, names)
                       for sids, names in tasks}
        for fut in dask_completed(list(futures)):
            try:
                got = fut.result()
            except Exception as exc:  # e.g. KilledWorker: the task's workers kept dying
                lost(*futures[fut], f"dask task {fut.key} at {scheduler}", exc)
                continue
            take(got)
    finally:
        client.close()


# ============================================================================== reading
def load_campaign(out_dir: str | PathLike[str], study: str | PathLike[str] | None = None) -> CampaignResult:
    """Read a campaign directory written by :func:`run_campaign`.

    Parameters
    ----------
    out_dir : path
        The campaign directory.
    study : path, optional
        The study file to read it with (default: the one ``campaign.json`` names, relative
        to the directory); its files must be the ones the campaign ran (same hash).

    Raises
    ------
    ConfigError
        Not a campaign directory, a corrupt ``campaign.json`` or ``samples.csv`` (the file,
        the line, the field), or study files that changed.
    CampaignFailed
        The campaign holds failed rows (runs that could not be made): resume it first.
    """
    out = Path(out_dir)
    manifest = read_manifest(out)
    if manifest is None:
        raise ConfigError(f"not a campaign directory (no {MANIFEST})", file=str(out))
    path = manifest.study if study is None else Path(study)
    if not path.is_file():
        raise ConfigError(f"names the study {manifest.stored}, found no such file ({path}); expected the campaign's "
                          "study beside it as when it ran, or pass the study file", file=str(out / MANIFEST), key="study")
    loaded = load_study(path)
    if study_hash(path, loaded) != manifest.study_hash:
        raise ConfigError(f"the study files of this campaign ({path}) changed since it ran; "
                          "expected the files it was run with", file=str(out))
    rows = unique_rows(read_rows(out / RESULTS))
    failed = [r for r in rows if is_failed(r)]
    if failed:
        raise CampaignFailed(f"holds {len(failed)} failed rows (runs that could not be made, first: "
                             f"{failed[0]['failure']:.300}); run the campaign again to complete it",
                             directory=str(out), failed=len(failed), total=len(rows), cause=failed[0]["failure"],
                             file=str(out))
    n = 1 + max((r["sample"] for r in rows), default=-1)
    return CampaignResult(study=loaded, seed=manifest.seed, samples=n, rows=tuple(rows), directory=out)


def campaign_seed(out_dir: str | PathLike[str]) -> int | None:
    """The seed of the campaign in ``out_dir``, or None when it holds no campaign."""
    manifest = read_manifest(out_dir)
    return None if manifest is None else manifest.seed


def campaign_samples(out_dir: str | PathLike[str]) -> int:
    """The number of samples of the campaign in ``out_dir`` (1 + its largest sample id in
    ``samples.csv``; 0 when it has none)."""
    rows = read_rows(Path(out_dir) / RESULTS)
    return 1 + max((r["sample"] for r in rows), default=-1)


def check_campaign_of(campaign: CampaignResult, study_path: str | PathLike[str]) -> None:
    """Raise :class:`ConfigError` unless ``campaign`` was run on the study ``study_path``:
    the same files by name and content (:func:`study_hash`), wherever they are now."""
    if Path(campaign.study.source).resolve() == Path(study_path).resolve():
        return
    if study_hash(campaign.study.source, campaign.study) != study_hash(study_path):
        raise ConfigError(f"is a campaign of {campaign.study.source}, not of {study_path} (other files)",
                          file=str(campaign.directory))


def rerun_sample(study_path: str | PathLike[str], seed: int, sample_id: int, *, designs: Sequence[str] | None = None,
                 cache_dir: str | PathLike[str] | None = None, samples: int | None = None) -> StudyResult:
    """Re-run one sample alone, with full time series, as a :class:`StudyResult` (for the
    study report): the worst sample of a design, found by its id.

    ``samples``, when given (the campaign's, :func:`campaign_samples`), bounds the id:
    a sample the campaign does not have is a :class:`ConfigError`."""
    check_seed(seed, "seed")
    check_int(sample_id, "rerun", 0)
    if samples is not None and sample_id >= samples:
        raise ConfigError(f"rerun: expected a sample id of the campaign (0 .. {samples - 1}), found {sample_id}")
    study = load_study(study_path)
    names = list(designs) if designs else list(study.design_names)
    unknown = [n for n in names if n not in study.design_names]
    if unknown:
        raise ConfigError(f"expected design names of the study ({', '.join(study.design_names)}), found {', '.join(unknown)}",
                          file=str(study_path), key="designs")
    sample = draw_sample(study, seed, sample_id)
    plant = sample.plant()
    scenario = dataclasses.replace(study.scenario, seed=sample.wind_seed)
    if sample.sensors is not None:  # montecarlo.realism: the sample's sensors
        scenario = dataclasses.replace(scenario, sensors=sample.sensors)
    note = f"montecarlo sample {sample_id} (seed {seed}), wind seed {sample.wind_seed}"
    entries = tuple(
        run_design(study, i, scenario=scenario, plant=plant, cache_dir=cache_dir, notes=(note,))
        for i, name in enumerate(study.design_names) if name in names
    )
    return StudyResult(study=study, entries=entries)
