"""Figures of a study, like the paper's Figs. 2-8; they read result objects only.

Every function takes the per-design runs (objects with ``name`` and ``result``, a
:class:`~workbench.simulation.SimResult`) and returns a matplotlib Figure. Designs that did
not produce a result are skipped; diverged runs are drawn up to their divergence time.
"""

from __future__ import annotations

import io

import matplotlib
import numpy as np
from matplotlib import cycler
from matplotlib.figure import Figure

from .. import signals as sig
from ..simulation.metrics import amplitude_spectrum, default_window_start, high_frequency_cutoff

__all__ = ["FIGURES", "actuation_window", "fig_actuation", "figure_png"]

#: One colour and line style per design, in the study's order: ten colours (tab10) and four
#: dash patterns, so 8 designs (the demo study) or more stay told apart when lines overlap.
DESIGN_STYLES = cycler(color=[matplotlib.colormaps["tab10"](i) for i in range(10)] * 2) + cycler(
    linestyle=["-", "--", "-.", ":"] * 5)


def _styled(axes) -> None:
    for ax in axes:
        ax.set_prop_cycle(DESIGN_STYLES)


def _legend_outside(fig: Figure, ax) -> None:
    """One legend for the figure, right of the axes (constrained layout makes room): it
    never hides a line, whatever the number of designs."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", fontsize=8, frameon=False)


def _runs_with_results(runs):
    return [r for r in runs if getattr(r, "result", None) is not None]


def _cut(res, arr, t):
    """The samples before the divergence, finite rows only (for axes autoscaling)."""
    n = min(len(t), len(arr))
    t, arr = np.asarray(t[:n]), np.asarray(arr[:n], dtype=float)
    if getattr(res, "diverged", False) and res.divergence_time is not None:
        keep = t < res.divergence_time
        t, arr = t[keep], arr[keep]
    finite = np.all(np.isfinite(arr.reshape(len(arr), -1)), axis=1)
    return t[finite], arr[finite]


def _timeplot(runs, title, labels, getter, reference=None, ylabel_units=""):
    runs = _runs_with_results(runs)
    fig = Figure(figsize=(10, 1.2 + 1.9 * len(labels)), layout="constrained")
    axes = fig.subplots(len(labels), 1, sharex=True, squeeze=False)
    _styled(axes[:, 0])
    for i, lab in enumerate(labels):
        ax = axes[i, 0]
        if reference is not None and runs:
            res = runs[0].result
            t, ref = reference(res)
            if ref is not None:
                ax.plot(t, ref[:, i], "k--", lw=1.2, label="reference")
        for run in runs:
            t, data = getter(run.result)
            t, data = _cut(run.result, data, t)
            ax.plot(t, data[:, i], lw=1.0, label=run.name + (" (diverged)" if run.result.diverged else ""))
        ax.set_ylabel(f"{lab}{ylabel_units}")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t (s)")
    _legend_outside(fig, axes[0, 0])
    return fig


def fig_wind(runs):
    """Fig. 2: the wind d_wind = d_c + d_r in body x and y (of the first run)."""
    runs = _runs_with_results(runs)
    fig = Figure(figsize=(10, 3), layout="constrained")
    ax = fig.subplots()
    if runs:
        res = runs[0].result
        w = np.asarray(res.wind)
        t = np.asarray(res.t)[: len(w)]
        ax.plot(t, w[:, 0], label="d_wind x_b")
        ax.plot(t, w[:, 1], label="d_wind y_b")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("wind (m/s)")
    ax.set_title("Wind disturbance (cf. Fig. 2)")
    ax.grid(alpha=0.3)
    _legend_outside(fig, ax)
    return fig


def fig_trajectory_3d(runs):
    """Fig. 3: 3-D trajectories with the reference (z down, drawn as height -z)."""
    runs = _runs_with_results(runs)
    fig = Figure(figsize=(10, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    _styled([ax])
    if runs:
        ref = np.asarray(runs[0].result.ref)
        P_d = ref[:, sig.REF_P]
        ax.plot(P_d[:, 0], P_d[:, 1], -P_d[:, 2], "k--", lw=1.2, label="reference")
    for run in runs:
        t, P = _cut(run.result, np.asarray(run.result.position), np.asarray(run.result.t))
        ax.plot(P[:, 0], P[:, 1], -P[:, 2], lw=1.0, label=run.name)
    ax.set_xlabel("x north (m)")
    ax.set_ylabel("y east (m)")
    ax.set_zlabel("height -z (m)")
    ax.set_title("Trajectory tracking (cf. Fig. 3)")
    _legend_outside(fig, ax)
    return fig


def _states(idx):
    def get(res):
        return np.asarray(res.t), np.asarray(res.x)[:, idx]

    return get


def _ref_position(res):
    ref = np.asarray(res.ref)
    return np.asarray(res.t)[: len(ref)], ref[:, sig.REF_P]


def _ref_velocity(res):
    ref = np.asarray(res.ref)
    return np.asarray(res.t)[: len(ref)], ref[:, sig.REF_V]


def fig_position(runs):
    return _timeplot(runs, "Position (cf. Fig. 4)", ["x", "y", "z"], _states(sig.P), _ref_position, " (m)")


def fig_position_error(runs):
    """||P - P_d|| per design (the integrand of Table 2's RMS index), log scale."""
    runs = _runs_with_results(runs)
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax = fig.subplots()
    _styled([ax])
    for run in runs:
        res = run.result
        t, err = _cut(res, np.asarray(res.position_error_norm).reshape(-1, 1), np.asarray(res.t))
        ax.semilogy(t, np.maximum(err[:, 0], 1e-6), lw=1.0, label=run.name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("||P - P_d|| (m)")
    ax.set_title("Position tracking error (the integrand of Table 2)")
    ax.grid(alpha=0.3, which="both")
    _legend_outside(fig, ax)
    return fig


def fig_velocity(runs):
    return _timeplot(runs, "Velocity, earth frame (cf. Fig. 5)", ["u", "v", "w"], _states(sig.V), _ref_velocity, " (m/s)")


def fig_angles(runs):
    def get(res):
        return np.asarray(res.t), np.degrees(np.asarray(res.x)[:, sig.THETA])

    return _timeplot(runs, "Euler angles (cf. Fig. 6)", ["phi", "theta", "psi"], get, None, " (deg)")


def fig_rates(runs):
    def get(res):
        return np.asarray(res.t), np.degrees(np.asarray(res.x)[:, sig.OMEGA])

    return _timeplot(runs, "Angular rates (cf. Fig. 7)", ["p", "q", "r"], get, None, " (deg/s)")


def fig_inputs(runs):
    def get(res):
        u = np.asarray(res.u)
        return np.asarray(res.t)[: len(u)], u

    return _timeplot(runs, "Control inputs (cf. Fig. 8)", ["col", "lon", "lat", "ped"], get, None, " (rad)")


#: Length of the zoomed time window of :func:`fig_actuation`, s (chattering is at kHz).
ACTUATION_ZOOM = 0.5


def actuation_window(run):
    """What :func:`fig_actuation` shows of one run: ``(t, u, f, amplitude, cutoff_hz)``, the
    commands over ``[window_start, window_start + ACTUATION_ZOOM)`` (before any divergence)
    and the amplitude spectrum of the commands over the whole metrics window
    (:func:`workbench.simulation.metrics.amplitude_spectrum`, the zero frequency left out);
    empty arrays when the window holds fewer than two commands. ``window_start`` is the
    run's Metrics' when it has them, else the default rule of the metrics."""
    res = run.result
    u_all = np.asarray(res.u, dtype=float)
    t, u = _cut(res, u_all, np.asarray(res.t))
    metrics = getattr(run, "metrics", None)
    start = metrics.window_start if metrics is not None else default_window_start(np.asarray(res.t))
    settings = getattr(res, "settings", None) or {}
    ts = float(settings["sample_time"]) if "sample_time" in settings else float(res.t[1] - res.t[0])
    cut = high_frequency_cutoff(res)
    w = t >= start - 1e-12
    if np.count_nonzero(w) < 2:
        empty = np.zeros((0, 4))
        return np.zeros(0), empty, np.zeros(0), empty, cut
    tw, uw = t[w], u[w]
    f, amp = amplitude_spectrum(uw, ts)
    zoom = tw < tw[0] + ACTUATION_ZOOM - 1e-12
    return tw[zoom], uw[zoom], f[1:], amp[1:], cut


def fig_actuation(runs):
    """Actuator usage: per command (rows) the commands of every design over a zoomed window
    of ``ACTUATION_ZOOM`` s from the metrics window's start (left), and their amplitude
    spectra over the window (right, log-log) with the high-frequency cut-off of the
    actuation verdict marked (docs/actuation.md)."""
    runs = _runs_with_results(runs)
    names = sig.COMMAND.names
    fig = Figure(figsize=(11, 1.2 + 2.0 * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 2, squeeze=False)
    _styled(axes[:, 0])
    _styled(axes[:, 1])
    cutoffs = set()
    for run in runs:
        t, u, f, amp, cut = actuation_window(run)
        cutoffs.add(tuple(cut))
        verdict = getattr(getattr(run, "metrics", None), "actuation", None)
        label = run.name + (f" ({verdict})" if verdict not in (None, "ok") else "") + \
            (" (no sample in the window)" if t.size == 0 else "")
        for i in range(len(names)):
            axes[i, 0].plot(t, u[:, i], lw=0.8, label=label)
            axes[i, 1].loglog(f, np.maximum(amp[:, i], 1e-300) if f.size else amp[:, i], lw=0.6, label=label)
    for i, lab in enumerate(names):
        for k, cut in enumerate(sorted(cutoffs)):
            axes[i, 1].axvline(cut[i], color="k", ls=":", lw=1.0, label="cut-off" if k == 0 else None)
        axes[i, 0].set_ylabel(f"{lab} (rad)")
        axes[i, 1].set_ylabel(f"|{lab}| (rad)")
        for ax in axes[i]:
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_title(f"Commands, {ACTUATION_ZOOM:g} s from the window's start")
    axes[0, 1].set_title("Amplitude spectrum over the window (cut-off dotted)")
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("f (Hz)")
    _legend_outside(fig, axes[0, 1])
    return fig


#: (key, caption, function): the figures of the report, in order.
FIGURES = (
    ("wind", "Wind disturbance d_wind (Fig. 2)", fig_wind),
    ("trajectory_3d", "3-D trajectory (Fig. 3)", fig_trajectory_3d),
    ("position", "Position against the reference (Fig. 4)", fig_position),
    ("position_error", "Position tracking error ||P - P_d||", fig_position_error),
    ("velocity", "Velocity (Fig. 5)", fig_velocity),
    ("angles", "Euler angles (Fig. 6)", fig_angles),
    ("rates", "Angular rates (Fig. 7)", fig_rates),
    ("inputs", "Control inputs (Fig. 8)", fig_inputs),
    ("actuation", "Actuator usage: commands zoomed after the transient and their amplitude spectra, "
                  "with the high-frequency cut-off of the actuation verdict", fig_actuation),
)


def figure_png(fig) -> bytes:
    """Render a figure (Agg, through :class:`matplotlib.figure.Figure`: no pyplot, no
    backend switch); PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()

