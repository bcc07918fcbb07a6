"""Statistics of a campaign: per-design medians, quantiles and bootstrap intervals.

In a notebook a :class:`CampaignResult` shows as one line or as its ranking table
(``_repr_html_``), and :meth:`CampaignResult.to_dataframe` gives its rows (the columns of ``samples.csv``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from html import escape
from pathlib import Path

import numpy as np

from ..notebook import html_table
from ..study.loading import Study
from .rows import ROW_FIELDS, is_failed

__all__ = [
    "CampaignResult",
    "DesignSummary",
    "summarise",
]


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
    #: The most severe actuation verdict of the runs that did not diverge ("chattering" over
    #: "saturated" over "ok"; "ok" also when no row states one, e.g. a file of before them).
    actuation: str = "ok"
    #: How many of those runs had each verdict that is not "ok" (``{"chattering": 17}``).
    actuation_counts: dict = field(default_factory=dict)

    @property
    def failure_rate(self) -> float:
        return self.failures / self.samples if self.samples else math.nan

    @property
    def actuation_text(self) -> str:
        """The verdict with its count (``"chattering 17/20"``), or ``"ok"``."""
        if self.actuation == "ok":
            return "ok"
        runs = self.samples - self.failures
        return ", ".join(f"{v} {self.actuation_counts[v]}/{runs}" for v in _SEVERITY if v in self.actuation_counts)


#: Actuation verdicts, most severe first (docs/actuation.md).
_SEVERITY = ("chattering", "saturated")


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
    and the worst sample (the first failure, else the largest RMS).

    Failed rows (runs that could not be made, :func:`~workbench.campaign.rows.is_failed`)
    are no samples: they count neither as runs nor as failures."""
    rows = [r for r in rows if not is_failed(r)]
    out = []
    for k, name in enumerate(order):
        mine = sorted((r for r in rows if r["design"] == name), key=lambda r: r["sample"])
        ok = [r for r in mine if not r["diverged"]]
        fails = [r["sample"] for r in mine if r["diverged"]]
        v = np.array([r["rms_position_error"] for r in ok], dtype=float)
        rng = np.random.default_rng([seed, k])
        pct = {f"p{q}": (float(np.percentile(v, q)) if v.size else math.nan) for q in (5, 25, 50, 75, 95)}
        worst = fails[0] if fails else (ok[int(np.argmax(v))]["sample"] if v.size else None)
        counts = {a: sum(r.get("actuation") == a for r in ok) for a in _SEVERITY}
        counts = {a: n for a, n in counts.items() if n}
        verdict = next((a for a in _SEVERITY if a in counts), "ok")
        out.append(DesignSummary(
            design=name, samples=len(mine), failures=len(fails), failure_ids=tuple(fails),
            percentiles=pct, mean=float(v.mean()) if v.size else math.nan,
            mean_ci=_bootstrap_ci(v, np.mean, rng), median=pct["p50"],
            median_ci=_bootstrap_ci(v, np.median, rng), worst_sample=worst, actuation=verdict,
            actuation_counts=counts,
        ))
    return out


@dataclass(frozen=True, repr=False)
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
        """Designs whose actuation is "ok" in every run first, then those with a run
        "saturated" or "chattering" (docs/actuation.md); each group ordered by failure rate,
        then median RMS. A design that tracks best by commanding what no servo follows is
        never ranked above one whose actuation is ok, and the ranking shows its verdict."""
        return sorted(self.summaries(), key=lambda s: (s.actuation != "ok", s.failure_rate,
                                                       s.median if math.isfinite(s.median) else math.inf))

    def __repr__(self) -> str:
        failures = sum(bool(r.get("diverged")) for r in self.rows)
        return (f"CampaignResult({self.study.name!r}, {self.samples} samples x {len(self.designs)} designs, "
                f"seed {self.seed}, {len(self.rows)} rows, {failures} diverged or failed)")

    def _repr_html_(self) -> str:
        """The ranking of :meth:`to_text`: median RMS with its bootstrap interval, p95, failures."""
        head = ("rank", "design", "median RMS [m]", "95% CI [m]", "p95 [m]", "failures", "worst sample", "actuation")
        rows = [(i, s.design, f"{s.median:.4g}", f"[{s.median_ci[0]:.4g}, {s.median_ci[1]:.4g}]",
                 f"{s.percentiles['p95']:.4g}", f"{s.failures}/{s.samples}", s.worst_sample, s.actuation_text)
                for i, s in enumerate(self.ranking(), 1)]
        title = f"Campaign <b>{escape(self.study.name)}</b>: {self.samples} samples x {len(self.designs)} designs, seed {self.seed}"
        return html_table(head, rows, title=title)

    def to_dataframe(self):
        """The rows, one per sample and design, sorted as in ``samples.csv``.

        Returns
        -------
        pandas.DataFrame
            Columns :data:`workbench.campaign.rows.ROW_FIELDS`, named as in ``samples.csv``
            (``sample``, ``design``, ``rms_position_error`` in m, ..., ``mass_factor``), so
            that the frame and ``pandas.read_csv`` of that file agree; None is NaN.
        """
        # pandas is needed only here (see workbench.simulation.SimResult.to_dataframe)
        import pandas as pd

        return pd.DataFrame([{k: r.get(k) for k in ROW_FIELDS} for r in self.rows], columns=list(ROW_FIELDS))

    def to_text(self) -> str:
        lines = [f"campaign: {self.samples} samples x {len(self.designs)} designs, seed {self.seed}",
                 f"{'rank':<5}{'design':<24}{'median RMS':>11}{'95% CI':>20}{'p95':>9}{'failures':>10}  worst sample"
                 "  actuation"]
        for i, s in enumerate(self.ranking(), 1):
            ci = f"[{s.median_ci[0]:.3f}, {s.median_ci[1]:.3f}]"
            lines.append(f"{i:<5}{s.design:<24}{s.median:11.3f}{ci:>20}{s.percentiles['p95']:9.3f}"
                         f"{s.failures:>5}/{s.samples:<4}  {str(s.worst_sample):<12}  {s.actuation_text}")
        return "\n".join(lines)
