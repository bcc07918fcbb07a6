"""The robustness report of a Monte Carlo campaign (``workbench montecarlo``)."""

from __future__ import annotations

import base64
import datetime as _dt
import math
from pathlib import Path

from matplotlib.figure import Figure

from ..campaign.summary import CampaignResult
from .environment import ENVIRONMENT, package_version
from .figures import figure_png
from .paths import shown_path

__all__ = ["write_robustness_report", "rms_boxplot"]


def rms_boxplot(campaign: CampaignResult) -> Figure:
    """Box plot of the RMS position error per design (runs that did not diverge)."""
    names = list(campaign.designs)
    data = [[r["rms_position_error"] for r in campaign.rows if r["design"] == n and not r["diverged"]] for n in names]
    fig = Figure(figsize=(9, 4))
    ax = fig.subplots()
    pos = [i + 1 for i, d in enumerate(data) if d]
    if pos:
        ax.boxplot([d for d in data if d], positions=pos, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(names) + 1))
    ax.set_xticklabels(names, rotation=25, ha="right", fontsize=8)
    ax.set_ylabel("RMS ||P - P_d|| (m)")
    ax.set_yscale("log")
    ax.set_title(f"RMS position error over {campaign.samples} samples")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


def _f(v, d=4):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{d}g}"


def robustness_context(campaign: CampaignResult) -> dict:
    """What the robustness section shows (ranking, percentiles, failures, box plot)."""
    rows = []
    for s in campaign.ranking():
        fails = [r for r in campaign.rows if r["design"] == s.design and r["diverged"]]
        rows.append(dict(
            design=s.design, median=_f(s.median), median_ci=f"[{_f(s.median_ci[0])}, {_f(s.median_ci[1])}]",
            mean=_f(s.mean), mean_ci=f"[{_f(s.mean_ci[0])}, {_f(s.mean_ci[1])}]", failures=f"{s.failures}/{s.samples}",
            failure_rate=_f(100 * s.failure_rate, 3) + " %", worst=s.worst_sample, ok=s.samples - s.failures,
            pct=[_f(s.percentiles[f"p{q}"]) for q in (5, 25, 50, 75, 95)],
            examples=", ".join(str(i) for i in s.failure_ids[:8]) + (" ..." if len(s.failure_ids) > 8 else ""),
            reason=fails[0]["divergence_reason"] if fails else "",
            actuation=s.actuation_text, flagged=s.actuation != "ok",
        ))
    mc = campaign.study.spec.montecarlo
    pert = {k: v for k, v in mc.perturbations.model_dump().items() if v}
    draws = f"Delta of Eq. (37): {mc.uncertainty}; a wind realisation; airframe factors uniform on (1 - f, 1 + f) with f = {pert or 'none'}"
    png = figure_png(rms_boxplot(campaign))
    return dict(samples=campaign.samples, seed=campaign.seed, draws=draws, ranking=rows,
                box=base64.b64encode(png).decode("ascii"), directory=shown_path(campaign.directory))


def write_robustness_report(campaign: CampaignResult, out_dir: str | Path | None = None) -> Path:
    """Write ``index.html`` (the robustness section) into the campaign's directory."""
    out = Path(out_dir) if out_dir is not None else campaign.directory
    out.mkdir(parents=True, exist_ok=True)
    ctx = robustness_context(campaign)
    html = ENVIRONMENT.get_template("robustness.html.j2").render(
        title=f"Robustness campaign: {campaign.study.name}", version=package_version(),
        generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        study=shown_path(campaign.study.source), **ctx,
    )
    index = out / "index.html"
    index.write_text(html, encoding="utf-8")
    return index
