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

from ..model.helicopter import COMMAND_NAMES
from ..notebook import html_fields

__all__ = ["Metrics", "compute_metrics"]


#: Unit of each index of :class:`Metrics` (commands u_c are angles, rad; Sec. 2).
_UNITS = {
    "rms_position_error": "m", "rms_position_error_axes": "m", "rms_position_error_window": "m",
    "window_start": "s", "max_position_error": "m", "final_position_error": "m",
    "rms_yaw_error": "rad", "max_yaw_error": "rad", "rms_control": "rad", "rms_control_total": "rad",
    "chattering": "rad", "chattering_total": "rad", "saturation_fraction": "-", "samples": "-",
    "duration": "s", "divergence_time": "s",
}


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


def _rms(a: np.ndarray, axis=None) -> float | np.ndarray:
    if a.size == 0:
        return math.nan if axis is None else np.full(a.shape[1], math.nan)
    return np.sqrt(np.mean(np.square(a), axis=axis))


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
        window_start = 10.0 if t[-1] > 10.0 else 0.0
    window_start = float(window_start)
    n_valid = result.valid_samples  # plant samples 0..n_valid-1 are before the divergence
    e = result.position_error[:n_valid]
    en = np.linalg.norm(e, axis=1)
    ey = result.yaw_error[:n_valid]
    tv = t[:n_valid]
    u = np.asarray(result.u)[: min(n_valid, result.n_steps)]
    in_window = tv >= window_start - 1e-12

    rms = float(_rms(en))
    axes = tuple(float(v) for v in _rms(e, axis=0))
    rms_w = float(_rms(en[in_window]))
    du = np.abs(np.diff(u, axis=0))
    chat = tuple(float(v) for v in (du.mean(axis=0) if du.shape[0] else np.full(4, math.nan)))
    lo, hi = result.actuator_lower, result.actuator_upper
    if lo is not None and hi is not None and u.shape[0]:
        lo = np.asarray(lo, float)
        hi = np.asarray(hi, float)
        tol = 1e-12 * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
        at = (u <= lo + tol) | (u >= hi - tol)
        sat = tuple(float(v) for v in at.mean(axis=0))
    else:
        sat = (0.0, 0.0, 0.0, 0.0)
    return Metrics(
        design=result.design,
        rms_position_error=rms,
        rms_position_error_axes=axes,  # type: ignore[arg-type]
        rms_position_error_window=rms_w,
        window_start=window_start,
        max_position_error=float(en.max()) if en.size else math.nan,
        final_position_error=float(en[-1]) if en.size else math.nan,
        rms_yaw_error=float(_rms(ey)),
        max_yaw_error=float(np.abs(ey).max()) if ey.size else math.nan,
        rms_control=tuple(float(v) for v in _rms(u, axis=0)),  # type: ignore[arg-type]
        rms_control_total=float(_rms(np.linalg.norm(u, axis=1))) if u.shape[0] else math.nan,
        chattering=chat,  # type: ignore[arg-type]
        chattering_total=float(sum(chat)),
        saturation_fraction=sat,  # type: ignore[arg-type]
        samples=int(n_valid),
        duration=float(tv[-1] - tv[0]) if tv.size else 0.0,
        diverged=bool(result.diverged),
        divergence_time=result.divergence_time,
        divergence_reason=result.divergence_reason,
    )
