"""The HTML report of an identification (``workbench identify``).

:func:`write_identification_report` writes one self-contained ``index.html`` (figures embedded
as PNG, as in the study report): the warnings first, the parameters (initial, equation error,
estimate, standard error, interval, determined or why not), the correlation matrix as a heat
map, the fit per output (VAF beside whether the output moved at all in the validation data,
residual RMS, noise level), measured against predicted outputs of the validation windows, the
residuals and their power spectral densities, the data used and the timing. The figures read
the :class:`~workbench.identification.run.IdentificationResult` only; :data:`FIGURES` lists
them, each a function of the result that returns a matplotlib Figure.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import math
import os
import struct
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from .. import signals as sig
from ..config import write_text_atomic
from ..errors import ConfigError
from ..identification.output import (EXCITATION_VARIANCE, excitation, file_name, free_text, warning_of, write_airframe,
                                     write_results_json)
from ..identification.run import IdentificationResult
from ..identification.uncertainty import CORRELATION_LIMIT
from .environment import ENVIRONMENT, package_version
from .figures import figure_png
from .paths import shown_path

__all__ = ["FIGURES", "NOT_EXCITED", "fig_correlation", "fig_residual_psd", "fig_residuals", "fig_validation",
           "noise_floor", "write_identification", "write_identification_report"]

#: What the fit table says beside the VAF of an output that did not move in the validation data.
NOT_EXCITED = "not excited in the validation data"

_NAMES = sig.MEASUREMENT.names
_UNITS = sig.MEASUREMENT.units
_MEASURED, _PREDICTED = "tab:blue", "tab:orange"


def _grid(title: str) -> tuple[Figure, np.ndarray]:
    """One small subplot per output, four rows (position, velocity, angles, rates) of three."""
    # a fixed layout: the constrained one takes seconds over twelve axes (their ticks), and
    # twelve equal axes need none
    fig = Figure(figsize=(11, 9))
    fig.subplots_adjust(left=0.07, right=0.985, bottom=0.09, top=0.92, wspace=0.28, hspace=0.42)
    axes = fig.subplots(4, 3, sharex=True, squeeze=False).ravel()
    fig.suptitle(title)
    for j, ax in enumerate(axes):
        ax.set_title(f"{_NAMES[j]} ({_UNITS[j]})", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    return fig, axes


def _legend(fig: Figure, ax) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncols=len(handles), fontsize=8, frameon=False)


def fig_correlation(result: IdentificationResult) -> Figure:
    """The correlation matrix of the free parameters as a heat map (-1 blue to +1 red), the
    keys on both axes; a parameter the data hold no information on is grey (NaN), and every
    off-diagonal entry beyond the limit of the warnings is printed in its cell."""
    keys = [f.key for f in result.free]
    corr = np.asarray(result.uncertainty.correlation, dtype=float)
    n = len(keys)
    fig = Figure(figsize=(4.5 + 0.3 * n, 3.5 + 0.3 * n), layout="constrained")
    ax = fig.subplots()
    cmap = matplotlib.colormaps["RdBu_r"].with_extremes(bad="0.7")
    image = ax.imshow(np.ma.masked_invalid(corr), cmap=cmap, vmin=-1.0, vmax=1.0, interpolation="nearest")
    ax.set_xticks(range(n), keys, rotation=90, fontsize=7)
    ax.set_yticks(range(n), keys, fontsize=7)
    for i in range(n):
        for j in range(n):
            if i != j and np.isfinite(corr[i, j]) and abs(corr[i, j]) > CORRELATION_LIMIT:
                ax.text(j, i, f"{corr[i, j]:+.2f}", ha="center", va="center", fontsize=6, color="w")
    fig.colorbar(image, ax=ax, label="correlation", shrink=0.8)
    ax.set_title(f"Correlation of the estimates (|r| > {CORRELATION_LIMIT:g} printed; grey: no information)")
    return fig


def fig_validation(result: IdentificationResult) -> Figure:
    """Measured (solid) and predicted (dashed) outputs of every validation window, one subplot
    per output; the VAF in each title, flagged when the output was not excited."""
    fig, axes = _grid("Validation: measured and predicted outputs (each window from its estimated state)")
    v = result.validation
    if v is None:
        return fig
    ratio = excitation(result)
    for j, ax in enumerate(axes):
        for k, (t, y, yh) in enumerate(zip(v.t, v.measured, v.predicted)):
            ax.plot(t, y[:, j], color=_MEASURED, lw=0.8, label="measured" if k == 0 else "_nolegend_")
            ax.plot(t, yh[:, j], color=_PREDICTED, lw=1.0, ls="--", label="predicted" if k == 0 else "_nolegend_")
        flag = "" if ratio[j] >= EXCITATION_VARIANCE else ", not excited"
        ax.set_title(f"{_NAMES[j]} ({_UNITS[j]}): VAF {v.vaf[j]:.1f} %{flag}", fontsize=9)
    for ax in axes[-3:]:
        ax.set_xlabel("t (s)", fontsize=8)
    _legend(fig, axes[0])
    return fig


def fig_residuals(result: IdentificationResult) -> Figure:
    """The residual (measured - predicted) of every validation window, one subplot per
    output, with the band +- sigma (the noise level of the fit)."""
    fig, axes = _grid("Validation residuals, measured - predicted (dotted: +- sigma of the fit)")
    v = result.validation
    if v is None:
        return fig
    for j, ax in enumerate(axes):
        for k, (t, e) in enumerate(zip(v.t, v.residuals)):
            ax.plot(t, e[:, j], color="tab:red", lw=0.6, label="residual" if k == 0 else "_nolegend_")
        s = float(result.sigma[j])
        ax.axhline(s, color="k", ls=":", lw=1.0, label="+- sigma")
        ax.axhline(-s, color="k", ls=":", lw=1.0, label="_nolegend_")
    for ax in axes[-3:]:
        ax.set_xlabel("t (s)", fontsize=8)
    _legend(fig, axes[0])
    return fig


def noise_floor(result: IdentificationResult) -> np.ndarray | None:
    """The one-sided PSD of white noise of the fit's sigma, ``2 sigma^2 dt`` per output
    (units^2/Hz): the floor a residual of a right model sits on; None without validation."""
    if not result.validation_logs:
        return None
    return 2.0 * np.square(np.asarray(result.sigma, dtype=float)) * result.validation_logs[0].sample_time


def fig_residual_psd(result: IdentificationResult) -> Figure:
    """The Welch PSD of the validation residuals per output (log-log, the zero frequency left
    out), with the white-noise floor of the fit's sigma (:func:`noise_floor`, dashed)."""
    fig, axes = _grid("Residual power spectral density (dashed: white noise of the fit's sigma)")
    v = result.validation
    if v is None:
        return fig
    floor = noise_floor(result)
    f = np.asarray(v.frequency, dtype=float)[1:]
    for j, ax in enumerate(axes):
        ax.loglog(f, np.asarray(v.psd, dtype=float)[1:, j], color="tab:red", lw=0.8, label="residual PSD")
        ax.xaxis.set_minor_locator(NullLocator())  # minor log ticks cost seconds over twelve axes
        ax.yaxis.set_minor_locator(NullLocator())
        ax.axhline(floor[j], color="k", ls="--", lw=1.0, label="2 sigma^2 dt")
        ax.set_ylabel(f"{_UNITS[j]}^2/Hz", fontsize=7)
    for ax in axes[-3:]:
        ax.set_xlabel("f (Hz)", fontsize=8)
    _legend(fig, axes[0])
    return fig


#: (key, caption, function): the figures of the report, in order.
FIGURES = (
    ("correlation", "Correlation matrix of the estimates", fig_correlation),
    ("validation", "Measured and predicted outputs of the validation windows", fig_validation),
    ("residuals", "Validation residuals with the noise level sigma of the fit", fig_residuals),
    ("psd", "Power spectral density of the validation residuals, with the white-noise floor of sigma",
     fig_residual_psd),
)


def _num(v, digits: int = 6) -> str:
    """A number as the tables show it: ``digits`` significant digits; inf, -inf, nan spelled."""
    if v is None:
        return "-"
    v = float(v)
    return f"{v:.{digits}g}" if math.isfinite(v) else str(v)


def _parameter_rows(result: IdentificationResult) -> list[dict]:
    rows = []
    for i, r in enumerate(result.rows()):
        why = warning_of(result, i)
        rows.append(dict(key=r["key"], unit=r["unit"], initial=_num(r["initial"]),
                         equation_error=_num(r["equation_error"]), estimate=_num(r["estimate"]),
                         standard_error=_num(r["standard_error"]),
                         interval=f"[{_num(r['lower'])}, {_num(r['upper'])}]",
                         determined="yes" if why is None else f"no: {why}", bad=why is not None))
    return rows


def _fit_rows(result: IdentificationResult) -> list[dict]:
    v = result.validation
    ratio = excitation(result)
    rows = []
    for j, name in enumerate(_NAMES):
        row = dict(name=name, unit=_UNITS[j], sigma=_num(result.sigma[j], 4), vaf="-", rms="-", moved="-",
                   excited=True)
        if v is not None:
            excited = bool(ratio[j] >= EXCITATION_VARIANCE)
            row.update(vaf=f"{float(v.vaf[j]):.1f}", rms=_num(v.rms[j], 4), excited=excited,
                       moved=f"{float(ratio[j]):.3g} sigma^2")
        rows.append(row)
    return rows


def _shown(label: str | None) -> str:
    """A file as the report names it (:func:`~workbench.report.paths.shown_path`: relative to
    the working directory, with its hash); a label that is no file by its file name only."""
    return shown_path(label) if label and Path(label).is_file() else file_name(label)


def _data_rows(result: IdentificationResult) -> list[dict]:
    rows = []
    for part, logs in (("fit", result.fit_logs), ("validation", result.validation_logs)):
        for lg in logs:
            rows.append(dict(log=_shown(lg.source.removesuffix(" (validation)")), format=lg.format, part=part,
                             samples=lg.n_samples,
                             duration=_num(lg.duration, 6), sample_time=_num(lg.sample_time, 6),
                             span=f"{_num(lg.t[0], 6)} to {_num(lg.t[-1], 6)}"))
    return rows


def _figures(result: IdentificationResult) -> list[dict]:
    out = []
    for key, caption, fn in FIGURES:
        if key != "correlation" and result.validation is None:
            continue
        png = figure_png(fn(result))
        width, height = struct.unpack(">II", png[16:24])  # the PNG's IHDR: the browser reserves the space
        out.append(dict(key=key, caption=caption, width=width, height=height,
                        data=base64.b64encode(png).decode("ascii")))
    return out


def _context(result: IdentificationResult, generated: str) -> dict:
    s = result.settings
    n_fit = sum(lg.n_samples for lg in result.fit_logs)
    n_val = sum(lg.n_samples for lg in result.validation_logs)
    v = result.validation
    settings = [(k, f"{'default' if val is None else 'given'}: {free_text(result)}" if k == "free" else str(val))
                for k, val in dataclasses.asdict(s).items()]
    stages = ("equation_error", "build", "fit", "uncertainty", "validation", "total")
    timing = [(k, _num(result.timing[k], 4)) for k in (*stages, *sorted(set(result.timing) - set(stages)))
              if k in result.timing]
    initial = result.initial_airframe
    return dict(
        title=f"Identification of {initial.name}",
        version=package_version(),
        generated=generated,
        initial=f"{initial.name} ({_shown(initial.source)})",
        identified=result.airframe.name,
        n_free=len(result.free),
        n_logs=len(result.fit_logs),
        level=f"{100 * result.uncertainty.level:g}",
        warnings=list(result.uncertainty.warnings),
        parameters=_parameter_rows(result),
        fit_rows=_fit_rows(result),
        excitation_variance=f"{EXCITATION_VARIANCE:g}",
        not_excited=NOT_EXCITED,
        validation=None if v is None else dict(windows=len(v.t), window=f"{v.window:g}"),
        data_rows=_data_rows(result),
        split=(f"the last {s.validation:g} of each log kept for validation: {n_fit} samples fitted, "
               f"{n_val} validated" if result.validation_logs else "no validation part: every sample fitted"),
        settings=settings,
        fit=[("output-error passes", str(result.passes)), ("IPOPT iterations", str(result.iterations)),
             ("cost (half the weighted sum of squared residuals)", _num(result.cost))],
        timing=timing,
        figures=_figures(result),
    )


def write_identification_report(result: IdentificationResult, directory: str | os.PathLike, *,
                                generated: str | None = None) -> Path:
    """Write the report of ``result`` as ``index.html`` in ``directory`` (created if needed).

    Parameters
    ----------
    result : IdentificationResult
        From :func:`workbench.identification.run.identify`.
    directory : path
    generated : str, optional
        The date stamped on the report (default now, UTC).

    Returns
    -------
    Path
        The ``index.html`` written (through a temporary file and a rename).

    Raises
    ------
    ConfigError
        When the directory or the file cannot be written.
    """
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the report directory: {exc.strerror}", file=str(out)) from exc
    stamp = generated or _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    html = ENVIRONMENT.get_template("identification.html.j2").render(**_context(result, stamp))
    return write_text_atomic(out / "index.html", html)


def write_identification(result: IdentificationResult, airframe_path: str | os.PathLike, *,
                         report_dir: str | os.PathLike | None = None, generated: str | None = None) -> dict[str, Path]:
    """Everything ``workbench identify`` writes: the identified airframe YAML at ``airframe_path``,
    ``<stem>.identify.json`` beside it, and the HTML report in ``report_dir`` (default
    ``<stem>_report/`` beside it). Returns the paths by role (``airframe``, ``json``, ``report``)."""
    out = Path(airframe_path)
    report_dir = out.with_name(f"{out.stem}_report") if report_dir is None else Path(report_dir)
    return {
        "airframe": write_airframe(result, out, generated=generated),
        "json": write_results_json(result, out.with_name(f"{out.stem}.identify.json"), generated=generated),
        "report": write_identification_report(result, report_dir, generated=generated),
    }
