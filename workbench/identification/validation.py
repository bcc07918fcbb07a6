"""Validation of an identified model on data it was not fitted to.

The identified model predicts each validation window from an initial state that is itself
estimated (Gauss-Newton on the 14 states with the parameters fixed, from the measured state
and the steady flapping of its first sample): the practice of MATLAB's ``compare`` with
estimated initial conditions. A helicopter about hover is marginally stable (attitude and
position integrate), so a prediction is judged over windows of a few seconds
(``window``, default 5 s), not over a whole flight from one state. Per output:

* variance accounted for, ``VAF_j = max(0, 1 - var(y_j - yhat_j) / var(y_j)) x 100 %``;
* the residual's RMS and its power spectral density (Welch), where unmodelled dynamics show
  as coloured peaks and a good model leaves the flat floor of the sensor noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import welch

from ..model.helicopter import PARAMETER_NAMES
from .equation_error import flapping_states
from .log import OUTPUT_NAMES, FlightLog
from .shooting import NX, NY, OutputErrorModel, cut_intervals

__all__ = ["Validation", "validate", "variance_accounted_for", "DEFAULT_WINDOW"]

#: Default prediction window, s.
DEFAULT_WINDOW = 5.0
_GN_ITERATIONS = 6


@dataclass(frozen=True, eq=False)
class Validation:
    """Measured against predicted outputs of the validation data.

    Attributes
    ----------
    t, measured, predicted : tuple of ndarray
        Per window: times (n,), measured and predicted outputs (n, 12).
    sources : tuple of str
        The log of each window.
    vaf : ndarray (12,)
        Variance accounted for per output over all windows, %.
    rms : ndarray (12,)
        RMS of the residual per output.
    frequency : ndarray, psd : ndarray (n_f, 12)
        Welch PSD of the residual per output (units^2/Hz), pooled over windows.
    window : float
    """

    t: tuple[np.ndarray, ...]
    measured: tuple[np.ndarray, ...]
    predicted: tuple[np.ndarray, ...]
    sources: tuple[str, ...]
    vaf: np.ndarray
    rms: np.ndarray
    frequency: np.ndarray
    psd: np.ndarray
    window: float
    output_names: tuple[str, ...] = OUTPUT_NAMES

    @property
    def residuals(self) -> tuple[np.ndarray, ...]:
        return tuple(m - p for m, p in zip(self.measured, self.predicted))


def variance_accounted_for(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """VAF per column, %: ``max(0, 1 - var(e) / var(y)) x 100`` (100 for a constant output predicted exactly)."""
    e = measured - predicted
    vy = np.var(measured, axis=0)
    ve = np.var(e, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        vaf = np.where(vy > 0, 1.0 - ve / np.where(vy > 0, vy, 1.0), np.where(ve > 0, 0.0, 1.0))
    return 100.0 * np.clip(vaf, 0.0, 1.0)


def _windows(log: FlightLog, window: float) -> list[FlightLog]:
    n = max(2, int(round(window / log.sample_time)))
    out = []
    for k0 in range(0, log.n_samples - 1, n):
        k1 = min(k0 + n, log.n_samples)
        if k1 - k0 >= 10:
            out.append(log.segment(k0, k1, suffix=f"[{k0}:{k1}]"))
    return out


def validate(logs: list[FlightLog], p: np.ndarray, sigma: np.ndarray, *, window: float = DEFAULT_WINDOW,
             substeps: int = 1, compiled: bool = True) -> Validation:
    """Predict every window of ``logs`` with the model of parameter vector ``p`` (module docstring).

    ``sigma`` (12,) weighs the outputs in the initial-state estimate (the noise of the fit).
    """
    pieces = [w for lg in logs for w in _windows(lg, window)]
    if not pieces:
        raise ValueError("no validation window of at least 10 samples")
    M = max(w.n_samples for w in pieces)
    model = OutputErrorModel((), M, substeps=substeps, compiled=compiled)
    weights = 1.0 / np.square(sigma)
    tau = float(p[PARAMETER_NAMES.index("tau_f")])
    ts, ys, yh, src = [], [], [], []
    for w in pieces:
        iv = cut_intervals([w], weights, M)
        x0 = np.concatenate([w.y[0], flapping_states(w, tau)[0]])
        empty = np.zeros(0)
        fn = model.interval_function
        for _ in range(_GN_ITERATIONS):
            out = fn(x0, empty, iv.data[:, :M], p, empty)
            g, H = np.array(out[3]).ravel(), np.array(out[4])
            step = np.linalg.lstsq(H, g, rcond=1e-12)[0]
            x0 = x0 - step
            if np.max(np.abs(step)) < 1e-12 * max(1.0, np.max(np.abs(x0))):
                break
        U = np.vstack([iv.data[0:4, :M], iv.data[28:29, :M]])
        X = np.array(model.simulate_function(x0, U, p))
        pred = np.vstack([x0[None, :NX], X.T])[: w.n_samples, :NY]
        ts.append(w.t)
        ys.append(w.y)
        yh.append(pred)
        src.append(w.source)
    Y, P = np.vstack(ys), np.vstack(yh)
    E = Y - P
    fs = 1.0 / pieces[0].sample_time
    nper = min(1024, min(len(t) for t in ts))
    spectra = [welch(y - q, fs=fs, nperseg=nper, axis=0) for y, q in zip(ys, yh)]
    freq = spectra[0][0]
    psd = np.mean([s[1] for s in spectra if s[1].shape == spectra[0][1].shape], axis=0)
    return Validation(t=tuple(ts), measured=tuple(ys), predicted=tuple(yh), sources=tuple(src),
                      vaf=variance_accounted_for(Y, P), rms=np.sqrt(np.mean(E ** 2, axis=0)),
                      frequency=freq, psd=psd, window=float(window))
