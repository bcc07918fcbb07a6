"""Comparing the designs of a study: run it, and write its report (``workbench compare``)."""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from ..campaign.run import MANIFEST, check_campaign_of
from ..campaign.summary import CampaignResult
from ..errors import ConfigError
from ..study.loading import Study, load_study
from ..study.run import Progress, StudyEntry, StudyResult, run_study
from .html import Report, write_study_report

__all__ = ["Comparison", "compare"]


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
        out = Path(output_dir)
        if out.exists() and not out.is_dir():
            raise ConfigError("expected a report directory, found a file", file=str(output_dir))
        if (out / MANIFEST).exists():
            raise ConfigError(f"expected a report directory, found a Monte Carlo campaign's directory ({MANIFEST} "
                              "there): a report written into it would mix with the campaign's files; choose another "
                              "directory (pass the campaign with --campaign)", file=str(output_dir))
    result = run_study(study, progress=progress)
    report = None
    if output_dir is not None:
        report = write_study_report(result, output_dir, series_every=series_every, campaign=campaign)
    return Comparison(result, report)
