"""Comparing the designs of a study: run it, and write its report (``workbench compare``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from ..campaign.run import MANIFEST, check_campaign_of
from ..campaign.summary import CampaignResult
from ..errors import ConfigError
from ..study.loading import Study, load_study
from ..study.run import Progress, StudyEntry, StudyResult, run_study
from .html import Report, rank_designs, write_side_by_side, write_study_report

__all__ = ["Comparison", "SideBySide", "WorldCell", "compare", "compare_side_by_side", "side_by_side"]


@dataclass(frozen=True)
class Comparison:
    """A study's run and, when one was written, its report."""

    result: StudyResult
    report: Report | None = None

    @property
    def failed(self) -> tuple[StudyEntry, ...]:
        """The entries of designs that failed to synthesise or to simulate (no result)."""
        return tuple(e for e in self.result.entries if e.error is not None)

    def failure_summary(self) -> str | None:
        """One line naming every failed design, its stage and error; None if none failed.

        A failed design is no result: ``workbench compare`` prints this line on stderr and
        exits 1 (the report, when written, shows the same failures in its table).
        """
        failed = self.failed
        if not failed:
            return None
        each = "; ".join(f"{e.name} ({e.error_stage}): {' '.join(e.error.split())[:200]}" for e in failed)
        return f"{len(failed)} of {len(self.result.entries)} designs failed: {each}"

    def to_text(self) -> str:
        text = self.result.to_text()
        return text if self.report is None else f"{text}\n\nreport: {self.report.index}"

    def __repr__(self) -> str:
        where = "" if self.report is None else f", report={str(self.report.index)!r}"
        return f"Comparison({self.result!r}{where})"

    def _repr_html_(self) -> str:
        return self.result._repr_html_()


def _check_report_directory(output_dir) -> None:
    """A directory a report may be written into (or create): not a file, not a campaign's."""
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("expected a report directory, found a file", file=str(output_dir))
    if (out / MANIFEST).exists():
        raise ConfigError(f"expected a report directory, found a Monte Carlo campaign's directory ({MANIFEST} "
                          "there): a report written into it would mix with the campaign's files; choose another "
                          "directory (pass the campaign with --campaign)", file=str(output_dir))


def compare(
    study: Study | str | PathLike[str],
    output_dir: str | PathLike[str] | None = None,
    *,
    campaign: CampaignResult | None = None,
    series_every: int = 10,
    progress: Progress | None = None,
) -> Comparison:
    """Run every design of a study and, with ``output_dir``, write the comparison report.

    Parameters
    ----------
    study : Study or path
        A loaded study (:func:`workbench.study.load_study`) or its YAML file.
    output_dir : path, optional
        Where to write ``index.html``, ``metrics.csv`` and the series; nothing is written
        without it.
    campaign : CampaignResult, optional
        A Monte Carlo campaign of this study (:func:`workbench.campaign.load_campaign`),
        shown as the report's robustness section.
    series_every : int
        Keep every n-th sample in the CSV / MAT series (default 10).
    progress : callable, optional
        ``progress(index, total, design, stage)``, called as the study runs.

    Returns
    -------
    Comparison
        The :class:`~workbench.study.StudyResult` and the report (or None).

    Raises
    ------
    ConfigError
        A bad study, campaign or output directory (a file, or a campaign's directory:
        ``campaign.json`` there); checked before anything runs or is written.

    Notes
    -----
    A design that fails to synthesise or simulate is an entry with its error, not an
    exception: see :meth:`Comparison.failure_summary`.
    """
    study = study if isinstance(study, Study) else load_study(study)
    if isinstance(series_every, bool) or not isinstance(series_every, int) or series_every < 1:
        raise ConfigError(f"series_every: expected an integer >= 1, found {series_every!r}")
    if campaign is not None:
        check_campaign_of(campaign, study.source)
    if output_dir is not None:
        _check_report_directory(output_dir)
    result = run_study(study, progress=progress)
    report = None
    if output_dir is not None:
        report = write_study_report(result, output_dir, series_every=series_every, campaign=campaign)
    return Comparison(result, report)


@dataclass(frozen=True)
class WorldCell:
    """One design in one world (study) of a :class:`SideBySide`: the numbers of its row."""

    rms_window: float
    """RMS of ||P - P_d|| after the transient, m (``Metrics.rms_position_error_window``; NaN when empty)."""
    rms: float
    """RMS of ||P - P_d|| over the run (to a divergence), m."""
    rank: int | None
    """The report's rank (:func:`workbench.report.html.rank_designs`); None for a failed design."""
    actuation: str
    """``ok``, ``saturated`` or ``chattering`` (docs/actuation.md); ``-`` for a failed design."""
    actuation_detail: str
    diverged: bool
    divergence_time: float | None
    divergence_reason: str | None
    error: str | None = None
    """Why the design has no result (failed to synthesise or simulate); None otherwise."""

    @property
    def measured(self) -> bool:
        """Whether the actuation was measured (a run that diverged before the window was not:
        its verdict is ``ok`` with the detail "not measured", docs/actuation.md)."""
        return self.error is None and not self.actuation_detail.startswith("not measured")

    @property
    def status(self) -> str:
        """``ok``, ``diverged at t = ... s`` or ``failed``."""
        if self.error is not None:
            return "failed"
        return f"diverged at t = {self.divergence_time:.3f} s" if self.diverged else "ok"

    @classmethod
    def of(cls, entry: StudyEntry, rank: int | None) -> WorldCell:
        m, r = entry.metrics, entry.result
        if m is None or r is None:
            return cls(math.nan, math.nan, None, "-", "", False, None, None, error=entry.error or "no result")
        return cls(float(m.rms_position_error_window), float(m.rms_position_error), rank, m.actuation,
                   m.actuation_detail, bool(r.diverged), r.divergence_time if r.diverged else None,
                   r.divergence_reason if r.diverged else None)


@dataclass(frozen=True)
class SideBySide:
    """Several studies' runs of the same designs, design by design: e.g. the paper's ideal
    world beside a realistic one (``workbench compare STUDY STUDY2 ... --side-by-side DIR``).

    ``cells[design][label]`` is the :class:`WorldCell` of that design in that world (absent
    when the world's study has no such design); ``labels`` name the worlds (default: the
    studies' names), ``designs`` every design in order of first appearance.
    """

    labels: tuple[str, ...]
    designs: tuple[str, ...]
    cells: dict[str, dict[str, WorldCell]]
    comparisons: tuple[Comparison, ...]
    page: Path | None = None
    """The side-by-side page, when one was written (:func:`write_side_by_side`)."""
    csv: Path | None = None

    def cell(self, design: str, label: str) -> WorldCell | None:
        return self.cells.get(design, {}).get(label)

    @property
    def failed(self) -> tuple[StudyEntry, ...]:
        return tuple(e for c in self.comparisons for e in c.failed)

    def failure_summary(self) -> str | None:
        """One line per world with a failed design (see :meth:`Comparison.failure_summary`); None if none."""
        lines = [f"{label}: {s}" for label, c in zip(self.labels, self.comparisons)
                 if (s := c.failure_summary()) is not None]
        return "; ".join(lines) or None

    def table(self) -> list[dict]:
        """One flat row per design: ``design``, then per world ``<label>.rms_window`` ...
        (the columns of the page's CSV)."""
        rows = []
        for d in self.designs:
            row: dict = {"design": d}
            for label in self.labels:
                c = self.cell(d, label)
                for k in ("rms_window", "rms", "rank", "actuation", "actuation_detail", "status", "divergence_time",
                          "divergence_reason", "error"):
                    row[f"{label}.{k}"] = None if c is None else getattr(c, k)
            rows.append(row)
        return rows

    def to_dataframe(self):
        import pandas as pd  # start-up time: pandas only when asked for

        return pd.DataFrame(self.table()).set_index("design")

    def to_text(self) -> str:
        def num(v):
            return "-" if v is None or not math.isfinite(v) else f"{v:.4g}"

        width = max(len(d) for d in (*self.designs, "design"))
        head = f"{'design':{width}s}" + "".join(f" | {label[:48]:48s}" for label in self.labels)
        sub = " " * width + "".join(f" | {'RMS win':>8s} {'rank':>4s} {'actuation':10s} {'status':23s}"
                                    for _ in self.labels)
        lines = [head, sub]
        for d in self.designs:
            line = f"{d:{width}s}"
            for label in self.labels:
                c = self.cell(d, label)
                if c is None:
                    line += f" | {'(not in this study)':48s}"
                    continue
                rank = "-" if c.rank is None else str(c.rank)
                actuation = c.actuation if c.measured else "-"
                line += f" | {num(c.rms_window):>8s} {rank:>4s} {actuation:10s} {c.status:23s}"
            lines.append(line)
        text = "\n".join(lines)
        return text if self.page is None else f"{text}\n\nside by side: {self.page}"

    def __repr__(self) -> str:
        where = "" if self.page is None else f", page={str(self.page)!r}"
        return f"SideBySide({len(self.designs)} designs in {', '.join(self.labels)}{where})"


def side_by_side(comparisons: Sequence[Comparison], labels: Sequence[str] | None = None) -> SideBySide:
    """The designs of several :class:`Comparison` s, world beside world (nothing is run or written).

    Parameters
    ----------
    comparisons : sequence of Comparison
        From :func:`compare`, one per world (study).
    labels : sequence of str, optional
        The worlds' names (default: the studies' names); distinct.
    """
    comparisons = tuple(comparisons)
    labels = tuple(c.result.study.name for c in comparisons) if labels is None else tuple(labels)
    _check_labels(labels, len(comparisons))
    designs: list[str] = []
    cells: dict[str, dict[str, WorldCell]] = {}
    for label, c in zip(labels, comparisons):
        ranks = rank_designs(c.result.entries)
        for e in c.result.entries:
            if e.name not in cells:
                designs.append(e.name)
                cells[e.name] = {}
            cells[e.name][label] = WorldCell.of(e, ranks.get(e.name))
    return SideBySide(labels, tuple(designs), cells, comparisons)


def _check_labels(labels, n: int) -> None:
    if len(labels) != n:
        raise ConfigError(f"labels: expected {n} (one per study), found {len(labels)}")
    for label in labels:
        if not isinstance(label, str) or not label.strip():
            raise ConfigError(f"labels: expected non-empty strings, found {label!r}")
    if len(set(labels)) != len(labels):
        raise ConfigError(f"labels: expected distinct names (default: the studies' names), found {list(labels)}")


def compare_side_by_side(
    studies: Sequence[Study | str | PathLike[str]],
    output_dirs: Sequence[str | PathLike[str]] | None = None,
    *,
    labels: Sequence[str] | None = None,
    side_by_side_dir: str | PathLike[str] | None = None,
    series_every: int = 10,
    progress: Progress | None = None,
) -> SideBySide:
    """Run several studies (worlds) with :func:`compare`, and show their designs side by side.

    Every study, output directory and label is checked before anything runs or is written, so
    a rejected call leaves every existing report as it was.

    Parameters
    ----------
    studies : sequence of Study or path
        E.g. ``["designs/jiang2019/study.yaml", "designs/jiang2019/study_realistic.yaml"]``.
    output_dirs : sequence of path, optional
        One report directory per study (as :func:`compare`'s ``output_dir``), distinct; none
        written without them.
    labels : sequence of str, optional
        The worlds' names (default: the studies' names).
    side_by_side_dir : path, optional
        Where to write ``side_by_side.html`` and ``side_by_side.csv`` (the page links each
        world's report); may be a report directory or their parent.
    series_every, progress
        As :func:`compare` (``progress`` is called per study with that study's indices).

    Returns
    -------
    SideBySide
    """
    studies = [s if isinstance(s, Study) else load_study(s) for s in studies]
    if not studies:
        raise ConfigError("studies: expected at least one study")
    if labels is None:
        labels = [s.name for s in studies]
    _check_labels(tuple(labels), len(studies))
    if isinstance(series_every, bool) or not isinstance(series_every, int) or series_every < 1:
        raise ConfigError(f"series_every: expected an integer >= 1, found {series_every!r}")
    if output_dirs is not None:
        output_dirs = list(output_dirs)
        if len(output_dirs) != len(studies):
            raise ConfigError(f"output directories: expected {len(studies)} (one per study), found {len(output_dirs)}")
        resolved = [Path(d).resolve() for d in output_dirs]
        if len(set(resolved)) != len(resolved):
            raise ConfigError(f"output directories: expected one distinct directory per study, found "
                              f"{[str(d) for d in output_dirs]}")
        for d in output_dirs:
            _check_report_directory(d)
    if side_by_side_dir is not None:
        where = Path(side_by_side_dir)
        if where.exists() and not where.is_dir():
            raise ConfigError("expected a directory for the side-by-side page, found a file", file=str(where))
    comparisons = [compare(s, None if output_dirs is None else output_dirs[i], series_every=series_every,
                           progress=progress) for i, s in enumerate(studies)]
    side = side_by_side(comparisons, labels)
    if side_by_side_dir is None:
        return side
    page, table = write_side_by_side(side, side_by_side_dir)
    return SideBySide(side.labels, side.designs, side.cells, side.comparisons, page=page, csv=table)
