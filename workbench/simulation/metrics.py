"""Performance indices of a closed-loop run (:class:`workbench.simulation.SimResult`).

The index of Table 2 of Jiang, Lin & Song (2019) is "the RMS of the position tracking
errors" (e_P1 of Eq. 12). The paper does not say how three axes are combined; here it is
the RMS over the samples of the Euclidean norm,

    RMS = sqrt( (1/K) sum_k ||P(t_k) - P_d(t_k)||^2 ),

over the samples t_k = k Ts of the whole run (k = 0..N, Table 2's index) and over a window
after the transient (t_k >= ``window_start``). The per-axis RMS values are reported too
(their root-sum-square equals the norm RMS).

Control indices use the commands u_c = [col, lon, lat, ped] held over each period:
RMS per channel and of ||u_c||, the *chattering index* mean_k |u_k - u_{k-1}| per channel
(the sample-to-sample variation, large for the boundary-layer law of Sec. 4.1.5), and the
fraction of samples at an actuator limit (0 when the airframe has no limits, as the
paper's).

Actuation indices (docs/actuation.md), per command over the window ``t_k >= window_start``:
the RMS of the rate (u_k - u_{k-1})/Ts, the total variation sum |u_k - u_{k-1}| per second,
the fraction of samples at an amplitude limit and at a rate limit, and the fraction of the
command's variance above its servo bandwidth (a periodogram); from them the verdict
``actuation`` ("ok", "saturated" or "chattering") with ``actuation_detail`` saying which
command and what number.

A diverged run is measured on its samples before the divergence sample only, and the
metrics carry the flag, the time and the reason.

In a notebook :class:`Metrics` shows as one line with the main numbers, or as a table
(``_repr_html_``); :meth:`Metrics.flat` and :meth:`Metrics.to_dataframe` give one row with
the columns named with their units.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .. import signals as sig
from ..model.helicopter import COMMAND_NAMES
from ..notebook import html_fields

__all__ = [
    "CHATTERING_HIGH_FREQUENCY",
    "CHATTERING_VARIATION",
    "DEFAULT_COMMAND_RANGE",
    "DEFAULT_CUTOFF_HZ",
    "Metrics",
    "RATE_TOLERANCE",
    "SATURATED_FRACTION",
    "actuation_indices",
    "amplitude_spectrum",
    "compute_metrics",
    "default_window_start",
    "high_frequency_cutoff",
]

#: Cut-off of ``high_frequency_power`` where the servo bandwidth of a command is not known,
#: Hz. An assumption (the paper models no actuator): the order of a small helicopter's
#: servo bandwidth. The paper study's verdicts do not depend on it between 5 and 20 Hz
#: (docs/actuation.md).
DEFAULT_CUTOFF_HZ = 10.0
#: The range of a command without amplitude limits, rad, that scales the total variation.
#: An assumption: about the full throw of a small helicopter's swashplate or tail pitch.
DEFAULT_COMMAND_RANGE = 1.0
#: Chattering: a command with more than this fraction of its variance above the cut-off ...
CHATTERING_HIGH_FREQUENCY = 0.1
#: ... and a total variation above this many command ranges per second (a full-range
#: square wave of 50 Hz). Both measured on the paper study (docs/actuation.md).
CHATTERING_VARIATION = 100.0
#: Saturated: a command at an amplitude or a rate limit for more than this fraction of the window.
SATURATED_FRACTION = 0.05
#: A sample is at its rate limit R when |rate| >= R (1 - RATE_TOLERANCE): the rounding of a
#: difference of two samples, eps |u| / Ts, is below 1e-9 R for |u| < 1e3 rad at Ts = 1 ms.
RATE_TOLERANCE = 1e-6


#: Unit of each index of :class:`Metrics` (commands u_c are angles, rad; Sec. 2).
_UNITS = {
    "rms_position_error": "m", "rms_position_error_axes": "m", "rms_position_error_window": "m",
    "window_start": "s", "max_position_error": "m", "final_position_error": "m",
    "rms_yaw_error": "rad", "max_yaw_error": "rad", "rms_control": "rad", "rms_control_total": "rad",
    "chattering": "rad", "chattering_total": "rad", "saturation_fraction": "-", "samples": "-",
    "duration": "s", "divergence_time": "s",
    "rms_rate": "rad/s", "total_variation": "rad/s", "at_amplitude_limit": "-", "at_rate_limit": "-",
    "high_frequency_power": "-", "high_frequency_cutoff": "Hz",
}

#: The per-command actuation indices (tuples of 4, one per command), in field order.
ACTUATION_FIELDS = ("rms_rate", "total_variation", "at_amplitude_limit", "at_rate_limit",
                    "high_frequency_power", "high_frequency_cutoff")


def _number(v) -> str:
    return "-" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)


@dataclass(frozen=True, repr=False)
class Metrics:
    """Indices of one run (floats; NaN when not computable, e.g. no valid sample).

    Attributes
    ----------
    design : str
    rms_position_error : float
        Table 2's index over the (valid part of the) run, m.
    rms_position_error_axes : tuple of 3 floats
        RMS of x, y, z errors, m.
    rms_position_error_window : float
        Same over ``t >= window_start`` (NaN if the window holds no valid sample), m.
    window_start : float
        s.
    max_position_error : float
        max_k ||P - P_d||, m.
    final_position_error : float
        ||P - P_d|| at the last valid sample, m.
    rms_yaw_error, max_yaw_error : float
        psi - psi_d (wrapped), rad.
    rms_control : tuple of 4 floats
        RMS of each command (col, lon, lat, ped).
    rms_control_total : float
        sqrt(mean ||u_c||^2).
    chattering : tuple of 4 floats
        mean |u_k - u_{k-1}| per channel.
    chattering_total : float
        Sum of the channels' chattering.
    saturation_fraction : tuple of 4 floats
        Fraction of samples with the command at (within 1e-12 relative of) a limit.
    samples : int
        Number of plant samples used.
    duration : float
        Time span of those samples, s.
    diverged : bool
    divergence_time : float or None
    divergence_reason : str or None
    rms_rate : tuple of 4 floats
        Over the window: RMS of the backward difference (u_k - u_{k-1}) / Ts, rad/s.
    total_variation : tuple of 4 floats
        Over the window: sum |u_k - u_{k-1}| per second of window, rad/s.
    at_amplitude_limit : tuple of 4 floats
        Over the window: fraction of samples at an amplitude limit (the rule of
        ``saturation_fraction``); 0 without limits.
    at_rate_limit : tuple of 4 floats
        Over the window: fraction of rates with |rate| >= R (1 - RATE_TOLERANCE) for the
        command's rate limit R; 0 without one.
    high_frequency_power : tuple of 4 floats
        Over the window: fraction of the command's variance (mean removed) above
        ``high_frequency_cutoff`` (periodogram, boxcar window).
    high_frequency_cutoff : tuple of 4 floats
        The servo bandwidth of each command, Hz, or :data:`DEFAULT_CUTOFF_HZ`.
    actuation : str
        "chattering", "saturated" or "ok" (thresholds in docs/actuation.md); "ok" also when
        the window holds fewer than two commands (then the indices are NaN, the detail says so).
    actuation_detail : str
        Which command and what number decided the verdict.
    """

    design: str
    rms_position_error: float
    rms_position_error_axes: tuple[float, float, float]
    rms_position_error_window: float
    window_start: float
    max_position_error: float
    final_position_error: float
    rms_yaw_error: float
    max_yaw_error: float
    rms_control: tuple[float, float, float, float]
    rms_control_total: float
    chattering: tuple[float, float, float, float]
    chattering_total: float
    saturation_fraction: tuple[float, float, float, float]
    samples: int
    duration: float
    diverged: bool
    divergence_time: float | None
    divergence_reason: str | None
    rms_rate: tuple[float, float, float, float]
    total_variation: tuple[float, float, float, float]
    at_amplitude_limit: tuple[float, float, float, float]
    at_rate_limit: tuple[float, float, float, float]
    high_frequency_power: tuple[float, float, float, float]
    high_frequency_cutoff: tuple[float, float, float, float]
    actuation: str
    actuation_detail: str

    command_names = COMMAND_NAMES

    def to_dict(self) -> dict:
        """Plain data (tuples as lists)."""
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    def flat(self) -> dict:
        """One flat row: each index named with its unit (``"rms_position_error [m]"``), the
        per-axis and per-channel tuples split (``"rms_position_error_x [m]"``,
        ``"chattering_col [rad]"``, ...); ``design`` and the divergence flag and reason
        without a unit."""
        out: dict = {}
        for k, v in asdict(self).items():
            if k == "design":
                continue
            unit = _UNITS.get(k)
            if isinstance(v, tuple):
                parts = "xyz" if k == "rms_position_error_axes" else self.command_names
                base = "rms_position_error" if k == "rms_position_error_axes" else k
                out.update({f"{base}_{p} [{unit}]": x for p, x in zip(parts, v)})
            elif k == "divergence_time":
                out[f"{k} [{unit}]"] = math.nan if v is None else v
            else:
                out[k if unit is None else f"{k} [{unit}]"] = v
        return out

    def to_dataframe(self):
        """One row (index ``design``) with the columns of :meth:`flat`.

        Returns
        -------
        pandas.DataFrame
        """
        # pandas is needed only here (see SimResult.to_dataframe)
        import pandas as pd

        return pd.DataFrame([self.flat()], index=pd.Index([self.design], name="design"))

    def _divergence_words(self) -> str:
        if not self.diverged:
            return "not diverged"
        return f"diverged at t={self.divergence_time:g} s" if self.divergence_time is not None else "diverged"

    def __repr__(self) -> str:
        return (f"Metrics({self.design!r}, rms={self.rms_position_error:.4g} m, "
                f"rms_window={self.rms_position_error_window:.4g} m (t >= {self.window_start:g} s), "
                f"max={self.max_position_error:.4g} m, rms_yaw={self.rms_yaw_error:.4g} rad, "
                f"chattering={self.chattering_total:.4g} rad, samples={self.samples}, {self._divergence_words()})")

    def _repr_html_(self) -> str:
        return html_fields([(k, _number(v)) for k, v in [("design", self.design), *self.flat().items()]],
                           caption="Metrics")


def _per_command(name: str, i: int) -> property:
    return property(lambda self: getattr(self, name)[i], doc=f"``{name}[{i}]`` ({COMMAND_NAMES[i]}), {_UNITS[name]}")


# The actuation indices per command as attributes named as their columns (``rms_rate_ped``),
# the names of metrics.csv and of the campaign's samples.csv.
for _name in ACTUATION_FIELDS:
    for _i, _c in enumerate(COMMAND_NAMES):
        setattr(Metrics, f"{_name}_{_c}", _per_command(_name, _i))
del _name, _i, _c


def default_window_start(t) -> float:
    """The default start of the metrics window: 10 s, or 0 for runs of 10 s or less."""
    return 10.0 if t[-1] > 10.0 else 0.0


def high_frequency_cutoff(result) -> np.ndarray:
    """The cut-off of ``high_frequency_power`` per command, Hz: the servo bandwidth
    (``result.actuator_bandwidth`` / 2 pi) where it is known and positive, else
    :data:`DEFAULT_CUTOFF_HZ`."""
    bw = getattr(result, "actuator_bandwidth", None)
    out = np.full(4, DEFAULT_CUTOFF_HZ)
    if bw is not None:
        hz = np.asarray(bw, float).reshape(4) / (2.0 * math.pi)
        known = np.isfinite(hz) & (hz > 0)
        out[known] = hz[known]
    return out


def amplitude_spectrum(u, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of commands ``u`` (K, m) sampled at ``sample_time``, mean
    removed: frequencies (Hz) and amplitudes (rad; a sine of amplitude A on a bin shows A),
    ``sqrt(2 P)`` of :func:`scipy.signal.periodogram` with ``scaling="spectrum"``."""
    # scipy.signal is imported on first use (start-up time of every campaign worker)
    from scipy.signal import periodogram

    f, p = periodogram(np.asarray(u, float), fs=1.0 / sample_time, window="boxcar", detrend="constant",
                       scaling="spectrum", axis=0)
    return f, np.sqrt(2.0 * p)


def actuation_indices(u, sample_time: float, *, lower=None, upper=None, rate_limit=None,
                      cutoff_hz=None) -> dict:
    """The per-command actuation indices of commands ``u`` (K, 4) held over periods of
    ``sample_time`` (the samples of the metrics window), and the verdict.

    Parameters
    ----------
    u : array (K, 4)
    sample_time : float
        Ts, s.
    lower, upper : array (4,), optional
        Amplitude limits (the ``saturation_fraction`` rule: within 1e-12 relative).
    rate_limit : array (4,), optional
        Rate limits, rad/s (inf where none).
    cutoff_hz : array (4,), optional
        High-frequency cut-off per command, Hz (default :data:`DEFAULT_CUTOFF_HZ`).

    Returns
    -------
    dict
        The :data:`ACTUATION_FIELDS` (tuples of 4; NaN when fewer than two samples),
        ``actuation`` and ``actuation_detail``.

    Notes
    -----
    ``high_frequency_power`` is the periodogram (that of :func:`scipy.signal.periodogram`,
    boxcar window, mean removed: :func:`_periodogram`) summed above the cut-off over its sum: by Parseval the sum of a
    boxcar periodogram is the variance exactly, so the ratio is a fraction of the variance;
    Welch's averaging would trade this for a smoother estimate and a coarser frequency grid
    (its segments), which the index does not need.
    """
    u = np.asarray(u, float).reshape(-1, 4)
    ts = float(sample_time)
    cut = np.full(4, DEFAULT_CUTOFF_HZ) if cutoff_hz is None else np.asarray(cutoff_hz, float).reshape(4)
    nan4 = (math.nan,) * 4
    if u.shape[0] < 2:
        return dict(rms_rate=nan4, total_variation=nan4, at_amplitude_limit=nan4, at_rate_limit=nan4,
                    high_frequency_power=nan4, high_frequency_cutoff=tuple(float(c) for c in cut),
                    actuation="ok", actuation_detail="not measured: fewer than two commands in the window")
    # one row per command: numpy reduces a contiguous row pairwise, a (K, 4) column with a
    # stride (measured: the reductions of the column layout took half of this function)
    uT = np.ascontiguousarray(u.T)
    du = np.diff(uT, axis=1)
    adu = np.abs(du)
    n_du = du.shape[1]
    rms_rate = np.sqrt(np.einsum("ij,ij->i", du, du) / n_du) / ts
    tv = adu.sum(axis=1) / (n_du * ts)
    span = np.full(4, DEFAULT_COMMAND_RANGE)
    if lower is not None and upper is not None:
        at_amp = np.count_nonzero(_at_amplitude_limit(uT, lower, upper), axis=1) / uT.shape[1]
        lo, hi = np.asarray(lower, float).reshape(4), np.asarray(upper, float).reshape(4)
        finite = np.isfinite(hi - lo) & (hi > lo)
        span[finite] = (hi - lo)[finite]
    else:
        at_amp = np.zeros(4)
    at_rate = np.zeros(4)
    if rate_limit is not None:
        r = np.asarray(rate_limit, float).reshape(4)
        for i in np.flatnonzero(np.isfinite(r)):  # |du| / Ts >= R (1 - tol), as a step bound
            at_rate[i] = np.count_nonzero(adu[i] / ts >= r[i] * (1.0 - RATE_TOLERANCE)) / n_du
    f, p = _periodogram(uT, ts)
    total = p.sum(axis=1)
    above = np.array([p[i, f > cut[i]].sum() for i in range(4)])
    hf = np.divide(above, total, out=np.zeros(4), where=total > 0)
    verdict, detail = _verdict(hf, tv / span, at_amp, at_rate, cut, tv, span)
    tup = lambda a: tuple(float(v) for v in a)
    return dict(rms_rate=tup(rms_rate), total_variation=tup(tv), at_amplitude_limit=tup(at_amp),
                at_rate_limit=tup(at_rate), high_frequency_power=tup(hf), high_frequency_cutoff=tup(cut),
                actuation=verdict, actuation_detail=detail)


def _at_amplitude_limit(uT: np.ndarray, lower, upper) -> np.ndarray:
    """Where the commands ``uT`` (4, K) are at an amplitude limit: within 1e-12 relative of
    ``lower`` or ``upper`` (4 each), the tolerance scaled by the larger finite limit of the
    command (an infinite limit is never reached and does not widen the other's tolerance)."""
    lo = np.asarray(lower, float).reshape(4, 1)
    hi = np.asarray(upper, float).reshape(4, 1)
    finite_abs = lambda a: np.where(np.isfinite(a), np.abs(a), 0.0)
    tol = 1e-12 * np.maximum(1.0, np.maximum(finite_abs(lo), finite_abs(hi)))
    return (uT <= lo + tol) | (uT >= hi - tol)


def _periodogram(uT: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided boxcar periodogram of the rows of ``uT`` (one command per row), mean
    removed, up to a constant.

    What ``scipy.signal.periodogram(uT, fs=1/ts, window="boxcar", detrend="constant",
    scaling="density", axis=1)`` computes, without its density scale (it cancels in the
    ratio the index takes) and at a third of its cost (the tuner computes it per candidate):
    ``|rfft(u - mean)|^2``, the bins other than DC and Nyquist doubled (the one-sided sum).
    """
    n = uT.shape[1]
    X = np.fft.rfft(uT - uT.mean(axis=1, keepdims=True), axis=1)
    p = X.real**2 + X.imag**2
    if n % 2:
        p[:, 1:] *= 2.0
    else:
        p[:, 1:-1] *= 2.0
    return np.fft.rfftfreq(n, d=ts), p


def _verdict(hf, swings, at_amp, at_rate, cut, tv, span) -> tuple[str, str]:
    """Chattering wins over saturated, saturated over ok (thresholds: the module constants)."""
    names = COMMAND_NAMES
    chat = [i for i in range(4) if hf[i] > CHATTERING_HIGH_FREQUENCY and swings[i] > CHATTERING_VARIATION]
    if chat:
        i = max(chat, key=lambda k: swings[k])
        return "chattering", (f"{names[i]}: {100 * hf[i]:.3g} % of the variance above {cut[i]:.3g} Hz, total "
                              f"variation {tv[i]:.3g} rad/s = {swings[i]:.3g} ranges of {span[i]:.3g} rad per s")
    limit = np.maximum(at_amp, at_rate)
    sat = [i for i in range(4) if limit[i] > SATURATED_FRACTION]
    if sat:
        i = max(sat, key=lambda k: limit[k])
        which = "amplitude" if at_amp[i] >= at_rate[i] else "rate"
        return "saturated", f"{names[i]}: at its {which} limit {100 * limit[i]:.3g} % of the window"
    i = int(np.argmax(hf))
    return "ok", f"largest high-frequency power {names[i]} {100 * hf[i]:.3g} %, at a limit at most {100 * limit.max():.3g} %"


def compute_metrics(result, *, window_start: float | None = None) -> Metrics:
    """Compute the indices of one run.

    Parameters
    ----------
    result : SimResult
        A run of :func:`workbench.simulation.simulate`.
    window_start : float, optional
        Start of the post-transient window, s. Default: 10 s, or 0 for runs of 10 s or
        less.

    Returns
    -------
    Metrics
        For a diverged run, computed on the samples ``k < divergence_index`` (the state
        samples before the divergence sample, and the commands issued at them) and flagged.
    """
    t = np.asarray(result.t)
    if window_start is None:
        window_start = default_window_start(t)
    window_start = float(window_start)
    n_valid = result.valid_samples  # plant samples 0..n_valid-1 are before the divergence
    x, ref = np.asarray(result.x), np.asarray(result.ref)
    # one row per axis or command (contiguous rows reduce pairwise and fast; see actuation_indices)
    eT = np.empty((3, n_valid))
    np.subtract(x[:n_valid, sig.P].T, ref[:n_valid, sig.REF_P].T, out=eT)
    en2 = np.einsum("ij,ij->j", eT, eT)
    en = np.sqrt(en2)
    ey = result.yaw_error[:n_valid]
    tv = t[:n_valid]
    u = np.asarray(result.u)[: min(n_valid, result.n_steps)]
    uT = np.ascontiguousarray(u.T)
    in_window = tv >= window_start - 1e-12

    def rms_rows(a):  # RMS of each row; NaN for no samples
        return np.sqrt(np.einsum("ij,ij->i", a, a) / a.shape[1]) if a.shape[1] else np.full(a.shape[0], math.nan)

    rms = math.sqrt(en2.mean()) if en2.size else math.nan
    axes = tuple(float(v) for v in rms_rows(eT))
    rms_w = math.sqrt(en2[in_window].mean()) if np.any(in_window) else math.nan
    du = np.abs(np.diff(uT, axis=1))
    chat = tuple(float(v) for v in (du.mean(axis=1) if du.shape[1] else np.full(4, math.nan)))
    lo, hi = result.actuator_lower, result.actuator_upper
    if lo is not None and hi is not None and u.shape[0]:
        sat = tuple(float(v) for v in np.count_nonzero(_at_amplitude_limit(uT, lo, hi), axis=1) / uT.shape[1])
    else:
        sat = (0.0, 0.0, 0.0, 0.0)
    settings = getattr(result, "settings", None) or {}
    ts = float(settings["sample_time"]) if "sample_time" in settings else float(t[1] - t[0])
    act = actuation_indices(u[in_window[: u.shape[0]]], ts, lower=result.actuator_lower, upper=result.actuator_upper,
                            rate_limit=getattr(result, "actuator_rate_limit", None),
                            cutoff_hz=high_frequency_cutoff(result))
    if not np.count_nonzero(in_window[: u.shape[0]]) >= 2:
        act["actuation_detail"] = f"not measured: fewer than two commands in the window t >= {window_start:g} s"
    return Metrics(
        design=result.design,
        rms_position_error=rms,
        rms_position_error_axes=axes,  # type: ignore[arg-type]
        rms_position_error_window=rms_w,
        window_start=window_start,
        max_position_error=float(en.max()) if en.size else math.nan,
        final_position_error=float(en[-1]) if en.size else math.nan,
        rms_yaw_error=math.sqrt(float(np.einsum("i,i->", ey, ey)) / ey.size) if ey.size else math.nan,
        max_yaw_error=float(np.abs(ey).max()) if ey.size else math.nan,
        rms_control=tuple(float(v) for v in rms_rows(uT)),  # type: ignore[arg-type]
        rms_control_total=math.sqrt(float(np.einsum("ij,ij->", uT, uT)) / uT.shape[1]) if u.shape[0] else math.nan,
        chattering=chat,  # type: ignore[arg-type]
        chattering_total=float(sum(chat)),
        saturation_fraction=sat,  # type: ignore[arg-type]
        samples=int(n_valid),
        duration=float(tv[-1] - tv[0]) if tv.size else 0.0,
        diverged=bool(result.diverged),
        divergence_time=result.divergence_time,
        divergence_reason=result.divergence_reason,
        **act,
    )
