"""The HTML study report (``workbench compare``)."""

from __future__ import annotations

import base64
import csv
import datetime as _dt
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

from ..campaign.summary import CampaignResult
from ..errors import ConfigError
from .. import signals as sig
from ..simulation.metrics import ACTUATION_FIELDS
from ..study.loading import Study
from ..study.run import StudyResult
from .environment import ENVIRONMENT, package_version
from .figures import FIGURES, figure_png
from .paths import shown_path
from .robustness import robustness_context

__all__ = ["ACTUATION_COLUMNS", "Report", "rank_designs", "write_side_by_side", "write_study_report"]

#: The actuation columns of metrics.csv (after ``table2_rms``: the columns before them are
#: those of the files written before them) and of the metrics table: per command every
#: index of docs/actuation.md (``rms_rate_col`` ...), then the verdict and its detail.
ACTUATION_COLUMNS = (*(f"{name}_{c}" for name in ACTUATION_FIELDS for c in sig.COMMAND.names), "actuation",
                     "actuation_detail")


@dataclass(frozen=True)
class Report:
    """Where a report was written."""

    directory: Path
    index: Path
    metrics_csv: Path
    series: tuple[Path, ...]
    figures: tuple[str, ...]


def _fmt(v, digits=4) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}g}" if math.isfinite(v) else str(v)
    return str(v)


def _flatten(prefix: str, value, rows: list) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, rows)
    else:
        rows.append((prefix, _fmt(value) if not isinstance(value, (list, tuple)) else str(list(value))))


def _scenario_rows(study: Study) -> list[tuple[str, str]]:
    rows: list = [("study file", shown_path(study.source)),
                  ("airframe", f"{study.airframe.name} ({shown_path(study.airframe.source)})")]
    _flatten("", study.scenario.settings(), rows)
    return rows


def _actuation_values(metrics) -> list:
    """The :data:`ACTUATION_COLUMNS` of one design's Metrics (None each without metrics)."""
    return [None if metrics is None else getattr(metrics, c) for c in ACTUATION_COLUMNS]


def _values(m: dict, metrics, keys) -> list:
    return [m.get(k) if k in m else (None if metrics is None else getattr(metrics, k)) for k in keys]


def _metric_units(metrics) -> dict[str, str]:
    """The unit of each scalar index, as :meth:`Metrics.flat` names it (``"rms_position_error [m]"``)."""
    units: dict[str, str] = {}
    for m in metrics:
        if m is not None:
            for name in m.flat():
                key, sep, unit = name.partition(" [")
                if sep and unit.endswith("]"):
                    units.setdefault(key, unit[:-1])
    return units


def rank_designs(runs) -> dict[str, int]:
    """The rank of each design with a result (1 = best), by the RMS after the transient
    (``rms_position_error_window``; the full-run RMS where the window is empty): designs
    whose ``actuation`` is "ok" first, then the "saturated" or "chattering" ones, then the
    diverged ones. A failed design has no rank. A design that tracks best by commanding
    what no servo follows is therefore never ranked above one that does not."""
    def key(item):
        i, run = item
        m = run.metrics
        rms = m.rms_position_error_window if math.isfinite(m.rms_position_error_window) else m.rms_position_error
        return (bool(m.diverged), m.actuation != "ok", rms if math.isfinite(rms) else math.inf, i)

    ranked = sorted(((i, r) for i, r in enumerate(runs) if r.metrics is not None), key=key)
    return {run.name: k for k, (_, run) in enumerate(ranked, 1)}


def write_study_report(study_result: StudyResult, out_dir: str | Path, *, series_every: int = 10,
                       campaign: CampaignResult | None = None) -> Report:
    """Write the report of a study run into ``out_dir`` (created if needed).

    Parameters
    ----------
    study_result : StudyResult
        From :func:`workbench.study.run_study`: ``.study`` and ``.entries`` (each with
        ``name``, ``design``, ``verification``, ``result``, ``metrics``, ``error``).
    out_dir : path
    series_every : int
        The time series files keep every ``series_every``-th sample (default 10: 100 Hz
        at Ts = 1 ms; 1 keeps every sample). Metrics and figures use every sample.
    campaign : CampaignResult, optional
        A Monte Carlo campaign of the same study: the report gains its robustness section.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the report directory: {exc.strerror}", file=str(out)) from exc
    study = study_result.study
    runs = list(study_result.entries)
    table2 = dict(study.published)

    series = []
    if any(run.result is not None for run in runs):
        (out / "series").mkdir(exist_ok=True)
    for run in runs:
        if run.result is not None:
            csv_path, mat_path = out / "series" / f"{run.name}.csv", out / "series" / f"{run.name}.mat"
            sidecar = run.result.to_csv(csv_path, every=series_every)
            run.result.to_mat(mat_path, every=series_every)
            series += [csv_path, sidecar, mat_path]

    metric_dicts = [(run.name, run.metrics.to_dict() if run.metrics is not None else {}) for run in runs]
    keys: list[str] = []
    for _, m in metric_dicts:
        for k, v in m.items():
            if k not in keys and k not in ("diverged", "divergence_time") and (isinstance(v, (int, float)) or v is None):
                keys.append(k)
    units = _metric_units(run.metrics for run in runs)
    metrics_csv = out / "metrics.csv"
    with metrics_csv.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["design", *keys, "table2_rms", *ACTUATION_COLUMNS])
        for (name, m), run in zip(metric_dicts, runs):
            w.writerow([name, *[m.get(k) for k in keys], table2.get(name), *_actuation_values(run.metrics)])
    table_keys = [*keys, *ACTUATION_COLUMNS[:-1]]  # the detail is shown in the RMS table
    ranks = rank_designs(runs)

    rms_rows = []
    for run in runs:
        m = run.metrics.to_dict() if run.metrics is not None else {}
        if run.error:
            status = f"failed: {run.error}"
        elif run.result is not None and run.result.diverged:
            status = f"diverged at t = {run.result.divergence_time:.3f} s ({run.result.divergence_reason})"
        else:
            status = "ok"
        rms_rows.append(
            dict(
                name=run.name,
                rms=_fmt(m.get("rms_position_error")),
                table2=_fmt(table2.get(run.name)),
                rms_window=_fmt(m.get("rms_position_error_window")),
                max_error=_fmt(m.get("max_position_error")),
                yaw_rms=_fmt(m.get("rms_yaw_error")),
                diverged=bool(run.result is not None and run.result.diverged) or bool(run.error),
                status=status,
                rank=ranks.get(run.name),
                actuation=m.get("actuation") or "-",
                actuation_detail=m.get("actuation_detail") or "",
            )
        )

    verifications = []
    for run in runs:
        v = run.verification
        verifications.append(
            dict(name=run.name, error=None if v is not None else (run.error or "not verified"),
                 checks=v.checks if v is not None else [], notes=list(getattr(run, "notes", ()) or ()))
        )

    figures = []
    for key, caption, fn in FIGURES:
        png = figure_png(fn(runs))
        width, height = struct.unpack(">II", png[16:24])  # the PNG's IHDR: the browser reserves the space
        figures.append(dict(key=key, caption=caption, width=width, height=height,
                            data=base64.b64encode(png).decode("ascii")))

    html = ENVIRONMENT.get_template("study.html.j2").render(
        title=f"Study {study.name}",
        version=package_version(),
        generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        scenario=_scenario_rows(study),
        rms_rows=rms_rows,
        table2_note=(
            "Table 2 of the paper is shown for comparison only: the model is implemented literally "
            "(docs/paper-notes.md#open-literal-model), not tuned to reproduce it; the paper gives neither its final time, its sample "
            "time nor its wind realisation."
        ),
        metric_header=[("design", None), *((k, units.get(k)) for k in table_keys)],
        metric_rows=[[name, *[_fmt(v) for v in _values(m, run.metrics, table_keys)]]
                     for (name, m), run in zip(metric_dicts, runs)],
        verifications=verifications,
        figures=figures,
        files=["metrics.csv"] + [f"series/{p.name}" for p in series],
        robustness=None if campaign is None else robustness_context(campaign),
    )
    index = out / "index.html"
    index.write_text(html, encoding="utf-8")
    return Report(directory=out, index=index, metrics_csv=metrics_csv, series=tuple(series), figures=tuple(f["key"] for f in figures))


def _write_replacing(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: a reader (or an
    interrupted run) sees the old file or the new one, never half of one."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with tmp.open("w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_side_by_side(side, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``side_by_side.html`` and ``side_by_side.csv`` of a
    :class:`~workbench.report.comparison.SideBySide` into ``out_dir`` (created if needed).

    The page has one row per design and, per world (study), the RMS after the transient,
    the whole-run RMS, the rank, the actuation verdict (a non-ok one flagged with its
    detail) and the status (the divergence time and reason); it links each world's report.
    The CSV holds the same columns in full precision (:meth:`SideBySide.table`).

    Returns
    -------
    (Path, Path)
        The page and the CSV.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the side-by-side directory: {exc.strerror}", file=str(out)) from exc
    worlds = []
    for label, c in zip(side.labels, side.comparisons):
        study = c.result.study
        link = None
        if c.report is not None:
            link = Path(os.path.relpath(c.report.index.resolve(), out.resolve())).as_posix()
        worlds.append(dict(label=label, study=shown_path(study.source),
                           airframe=f"{study.airframe.name} ({shown_path(study.airframe.source)})",
                           sensors="ideal" if study.scenario.sensors.is_ideal else str(study.scenario.sensors.settings()),
                           link=link))
    rows = []
    for d in side.designs:
        cells = []
        for label in side.labels:
            c = side.cell(d, label)
            if c is None:
                cells.append(None)
                continue
            status = ("failed: " + c.error) if c.error else (
                f"diverged at t = {c.divergence_time:.3f} s ({c.divergence_reason})" if c.diverged else "ok")
            cells.append(dict(rms_window=_fmt(c.rms_window), rms=_fmt(c.rms), rank=c.rank,
                              actuation=c.actuation if c.measured else "not measured",
                              actuation_detail=c.actuation_detail,
                              flagged=c.actuation not in ("ok", "-"), status=status,
                              bad=bool(c.diverged or c.error)))
        rows.append(dict(name=d, cells=cells))
    html = ENVIRONMENT.get_template("side_by_side.html.j2").render(
        title=f"Side by side: {', '.join(side.labels)}",
        version=package_version(),
        generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        worlds=worlds,
        rows=rows,
    )
    table = side.table()
    lines = []
    if table:
        import io

        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
        lines = buf.getvalue()
    page, csv_path = out / "side_by_side.html", out / "side_by_side.csv"
    _write_replacing(csv_path, lines or "")
    _write_replacing(page, html)
    return page, csv_path
