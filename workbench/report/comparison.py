"""Comparing the designs of a study: run it, and write its report (``workbench compare``)."""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from ..campaign.run import check_campaign_of
from ..campaign.summary import CampaignResult
from ..errors import ConfigError
from ..study.loading import Study, load_study
from ..study.run import Progress, StudyResult, run_study
from .html import Report, write_study_report

__all__ = ["Comparison", "compare"]


@dataclass(frozen=True)
class Comparison:
    """A study's run and, when one was written, its report."""

    result: StudyResult
    report: Report | None = None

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
        A bad study, campaign or output directory; checked before anything runs or is
        written.
    """
    study = study if isinstance(study, Study) else load_study(study)
    if isinstance(series_every, bool) or not isinstance(series_every, int) or series_every < 1:
        raise ConfigError(f"series_every: expected an integer >= 1, found {series_every!r}")
    if campaign is not None:
        check_campaign_of(campaign, study.source)
    if output_dir is not None and Path(output_dir).exists() and not Path(output_dir).is_dir():
        raise ConfigError("expected a report directory, found a file", file=str(output_dir))
    result = run_study(study, progress=progress)
    report = None
    if output_dir is not None:
        report = write_study_report(result, output_dir, series_every=series_every, campaign=campaign)
    return Comparison(result, report)
