"""Identification manoeuvres: the frequency sweep, the 3-2-1-1, and a sequence of them.

The inputs a flight-test engineer flies to identify a rotorcraft (Tischler & Remple,
"Aircraft and Rotorcraft System Identification", the CIFER practice): one control at a time,
the others at trim, each manoeuvre followed by a quiet gap. Every signal is in rad about the
hover trim, columns in :data:`workbench.signals.COMMAND` order (col, lon, lat, ped), one
sample per ``sample_time``, held over ``[t_k, t_k+1)``: :func:`frequency_sweep` (Tischler's
exponential sweep), :func:`doublet_3211`, :func:`excitation_sequence` (both, for the inputs
asked, with amplitudes, pulse widths and bands derived from the airframe and kept inside its
actuator limits) and :class:`InputSequence` (the samples and their CSV, which a scenario
injects: :attr:`workbench.simulation.scenario.Scenario.excitation`). docs/excitation.md
gives the equations and the default rules.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from ..config import check_real
from ..errors import ConfigError
from ..signals import COMMAND
from ..simulation.scenario import whole_samples
from .readers import PLAIN_UNITS

__all__ = [
    "ACCEL_TARGET", "CSV_COLUMNS", "InputSequence", "KINDS", "LIMIT_FRACTION", "PULSE_FACTOR", "RATE_TARGET",
    "doublet_3211", "excitation_sequence", "frequency_sweep", "limit_amplitudes", "sweep_frequency",
]

#: Columns of the CSV file, as in the plain-CSV log format: time (s), then the commands (rad).
CSV_COLUMNS = ("t",) + COMMAND.names
#: The manoeuvres :func:`excitation_sequence` flies per input.
KINDS = ("3211", "sweep", "both")
#: Largest amplitude as a fraction of the distance from trim (0) to the nearer actuator limit.
LIMIT_FRACTION = 0.5
#: Default amplitude of a cyclic or pedal input: the one whose steady body rate is this, rad/s.
RATE_TARGET = 0.5
#: Default amplitude of the collective: the one whose vertical acceleration is this, m/s^2.
ACCEL_TARGET = 1.0
#: 3-2-1-1 pulse width T = PULSE_FACTOR x the input's equivalent time constant (Delta t = 1.6 / omega).
PULSE_FACTOR = 1.6
#: The sweep band spans the input's corner frequencies, BAND_FACTOR below the slowest and above the fastest.
BAND_FACTOR = 3.0
#: Default sweep length, in periods of f_min (Tischler: the record is 4 to 5 of the longest period).
SWEEP_PERIODS = 5.0
#: Long periods at f_min before the exponential sweep (Tischler); the fewest samples per period at f_max.
LOW_PERIODS, SAMPLES_PER_PERIOD = 2.0, 5
#: Quiet gap after a manoeuvre: GAP_FACTOR x the input's slowest time constant, at least GAP_MIN s;
#: LEAD s quiet before the first; C1 the exponent of Tischler's sweep.
GAP_FACTOR, GAP_MIN, LEAD, C1 = 3.0, 1.0, 1.0, 4.0

_UNITS = {"t": "s", **dict(zip(COMMAND.names, COMMAND.units))}
_HEADER = re.compile(r"\s*(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*(?:\[(?P<unit>[^\]]*)\])?\s*$")


def _samples(duration: float, sample_time: float, what: str) -> int:
    if (n := whole_samples(duration, sample_time)) is None:
        raise ConfigError(f"expected a whole number (>= 1) of sample times {sample_time:g} s, found {duration:g} s", key=what)
    return n


# ============================================================================== signals
def sweep_frequency(t: np.ndarray, t_end: float, f_min: float, f_max: float,
                    low_periods: float = LOW_PERIODS) -> np.ndarray:
    """The instantaneous frequency (Hz) at times ``t`` of :func:`frequency_sweep` whose last
    sample is at ``t_end``: ``f_min`` for ``low_periods / f_min``, then
    ``f_min + (exp(C1 tau / T_s) - 1) / (exp(C1) - 1) (f_max - f_min)`` (Tischler's C2 = 0.0187
    is ``1 / (exp(4) - 1)``), ``tau`` the time since the low periods, ``T_s`` their rest."""
    t = np.asarray(t, dtype=float)
    t_low = low_periods / f_min
    tau = np.clip((t - t_low) / (t_end - t_low), 0.0, 1.0)
    return f_min + np.expm1(C1 * tau) / math.expm1(C1) * (f_max - f_min)


def _sweep_phase(t, t_end, f_min, f_max, low_periods):
    t_low = low_periods / f_min
    ts = t_end - t_low
    tau = np.clip(t - t_low, 0.0, None)
    chirp = (f_max - f_min) / math.expm1(C1) * (ts / C1 * np.expm1(C1 * tau / ts) - tau)
    return 2.0 * np.pi * (f_min * t + chirp)


def _fade(t: np.ndarray, t_end: float, fade_in: float, fade_out: float) -> np.ndarray:
    w = np.ones_like(t)
    if fade_in > 0:
        w *= np.where(t < fade_in, 0.5 * (1.0 - np.cos(np.pi * np.clip(t / fade_in, 0, 1))), 1.0)
    if fade_out > 0:
        w *= np.where(t > t_end - fade_out, 0.5 * (1.0 - np.cos(np.pi * np.clip((t_end - t) / fade_out, 0, 1))), 1.0)
    return w


def frequency_sweep(duration: float, sample_time: float, f_min: float, f_max: float, amplitude: float, *,
                    low_periods: float = LOW_PERIODS, fade_in: float | None = None,
                    fade_out: float | None = None) -> np.ndarray:
    """Tischler's logarithmic frequency sweep, sampled: ``N = duration / sample_time`` values.

    Parameters
    ----------
    duration : float
        Length, s: a whole number of sample times, longer than ``low_periods / f_min``.
    sample_time : float
        s; the samples are at ``t_k = k sample_time``, ``k = 0 .. N - 1``.
    f_min, f_max : float
        Band, Hz, ``0 < f_min < f_max <= 1 / (5 sample_time)`` (five samples per period).
    amplitude : float
        Largest absolute value, rad (> 0).
    low_periods : float
        Periods at ``f_min`` first (default 2).
    fade_in, fade_out : float, optional
        Raised-cosine fades, s (default half a period of ``f_min``, three of ``f_max``).

    Returns
    -------
    ndarray (N,)
        ``w sin(theta) - c w`` scaled to ``|u| <= amplitude`` (``theta`` the integral of
        :func:`sweep_frequency`, ``w`` the fades, ``c`` for a zero mean); 0 first and last.
    """
    Ts = check_real(sample_time, "sample_time", positive=True)
    T = check_real(duration, "duration", positive=True)
    lo, hi = check_real(f_min, "f_min", positive=True), check_real(f_max, "f_max", positive=True)
    a = check_real(amplitude, "amplitude", positive=True)
    if not lo < hi:
        raise ConfigError(f"expected f_min < f_max, found {lo:g} and {hi:g} Hz", key="f_max")
    if hi > 1.0 / (SAMPLES_PER_PERIOD * Ts) * (1 + 1e-12):
        raise ConfigError(f"expected at most {1 / (SAMPLES_PER_PERIOD * Ts):g} Hz ({SAMPLES_PER_PERIOD} samples per "
                          f"period at sample time {Ts:g} s), found {hi:g} Hz", key="f_max")
    n = _samples(T, Ts, "duration")
    t_end = (n - 1) * Ts
    if not t_end > low_periods / lo:
        raise ConfigError(f"expected a sweep longer than its {low_periods:g} periods at f_min = {lo:g} Hz "
                          f"({low_periods / lo:g} s), found {T:g} s", key="duration")
    t = np.arange(n) * Ts
    w = _fade(t, t_end, 0.5 / lo if fade_in is None else fade_in, 3.0 / hi if fade_out is None else fade_out)
    s = w * np.sin(_sweep_phase(t, t_end, lo, hi, low_periods))
    s = s - w * (s.sum() / w.sum())
    s *= a / max(1.0, float(np.max(np.abs(s))))
    return s


def doublet_3211(pulse: float, amplitude: float, sample_time: float) -> np.ndarray:
    """The 3-2-1-1: ``+a`` for 3T, ``-a`` for 2T, ``+a`` for T, ``-a`` for T (7T / Ts samples);
    ``pulse`` (T, s) a whole number of sample times, ``amplitude`` (a, rad) > 0."""
    Ts = check_real(sample_time, "sample_time", positive=True)
    a = check_real(amplitude, "amplitude", positive=True)
    n = _samples(check_real(pulse, "pulse", positive=True), Ts, "pulse")
    return np.concatenate([np.full(w * n, s * a) for w, s in ((3, 1.0), (2, -1.0), (1, 1.0), (1, -1.0))])


# ============================================================================== the sequence
@dataclass(frozen=True, eq=False)
class InputSequence:
    """Samples of the four commands about trim, held: what a scenario injects.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times, s, strictly increasing (N >= 2).
    u : ndarray (N, 4)
        ``[col, lon, lat, ped]``, rad about the hover trim (:data:`workbench.signals.COMMAND`).
    descriptions : tuple of 4 str
        What each input flies, in command order.
    settings : dict
        The settings that made it (plain data).

    Notes
    -----
    ``u[k]`` holds over ``[t_k, t_k+1)``, the last one over ``t[-1] - t[-2]`` (to :attr:`end`);
    0 outside (:meth:`value_at`). Equal samples, descriptions and settings compare equal.
    """

    t: np.ndarray
    u: np.ndarray
    descriptions: tuple[str, ...] = ("",) * 4
    settings: dict = field(default_factory=dict)

    def __post_init__(self):
        t = np.array(self.t, dtype=float).reshape(-1)
        u = np.array(self.u, dtype=float)
        if t.size < 2 or u.shape != (t.size, len(COMMAND)):
            raise ConfigError(f"expected t (N,) and u (N, 4) with N >= 2, found {t.shape} and {u.shape}", key="u")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
            raise ConfigError("expected finite times and commands", key="u")
        if not np.all(np.diff(t) > 0):
            raise ConfigError("expected strictly increasing times", key="t")
        d = tuple(str(s) for s in self.descriptions)
        if len(d) != len(COMMAND):
            raise ConfigError(f"expected one description per input ({', '.join(COMMAND.names)}), found {len(d)}",
                              key="descriptions")
        t.setflags(write=False)
        u.setflags(write=False)
        settings = json.loads(json.dumps(dict(self.settings), default=lambda o: getattr(o, "tolist", lambda: str(o))()))
        for name, value in (("t", t), ("u", u), ("descriptions", d), ("settings", settings)):
            object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ values
    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    @property
    def end(self) -> float:
        """The time from which the sequence is 0: the last sample held one interval, s."""
        return float(self.t[-1] + (self.t[-1] - self.t[-2]))

    @property
    def sample_time(self) -> float:
        """The median interval between samples, s."""
        return float(np.median(np.diff(self.t)))

    def value_at(self, t) -> np.ndarray:
        """The held commands at time(s) ``t``: (4,) for a number, (len(t), 4) for an array.

        The latest sample at or before ``t`` (to 1e-9 relative, so that ``k Ts`` of a loop
        meets the sample it means), 0 before ``t[0]`` and from :attr:`end` on.
        """
        tt = np.asarray(t, dtype=float)
        flat = np.atleast_1d(tt).reshape(-1)
        tol = 1e-9 * np.maximum(1.0, np.abs(flat))
        k = np.searchsorted(self.t, flat + tol, side="right") - 1
        inside = (k >= 0) & (flat + tol < self.end)
        out = np.zeros((flat.size, len(COMMAND)))
        out[inside] = self.u[k[inside]]
        return out[0] if tt.ndim == 0 else out

    def shifted(self, start: float) -> InputSequence:
        """The same sequence ``start`` s later (``start >= 0``)."""
        s = check_real(start, "start")
        if s < 0:
            raise ConfigError(f"expected a start >= 0 s, found {s:g}", key="start")
        return InputSequence(self.t + s, self.u, self.descriptions, self.settings | {"shifted_by": s})

    def digest(self) -> str:
        """SHA-256 (hex) of the samples (``t`` and ``u`` as float64)."""
        return hashlib.sha256(self.t.tobytes() + b"\0" + np.ascontiguousarray(self.u).tobytes()).hexdigest()

    def summary(self) -> dict:
        """The sequence as a scenario states it: span, sample time, peaks, hash, descriptions, settings."""
        peak = np.max(np.abs(self.u), axis=0)
        return {
            "samples": self.n_samples, "start": float(self.t[0]), "end": self.end, "sample_time": self.sample_time,
            "peak": dict(zip(COMMAND.names, map(float, peak))), "sha256": self.digest(),
            "descriptions": dict(zip(COMMAND.names, self.descriptions)), "settings": self.settings,
            "injected": "added to the controller's command before the servos (docs/excitation.md)",
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, InputSequence):
            return NotImplemented
        return (np.array_equal(self.t, other.t) and np.array_equal(self.u, other.u)
                and self.descriptions == other.descriptions and self.settings == other.settings)

    def __hash__(self) -> int:
        return hash(self.digest())

    def __repr__(self) -> str:
        return f"InputSequence({self.n_samples} samples, {self.t[0]:g} to {self.end:g} s)"

    # ------------------------------------------------------------------ files
    def to_csv(self, path: str | PathLike[str]) -> Path:
        """Write ``t, col, lon, lat, ped`` (s, rad; ``%.17g``: read back bit for bit) and the
        sidecar ``<name>.json`` (units, descriptions, settings, hash); each file through a
        temporary name and a rename. Returns the sidecar's path."""
        path = Path(path)
        sidecar = path.with_suffix(".json")
        if sidecar == path:
            raise ConfigError("a CSV path must not end in .json (its settings go to <name>.json)", file=str(path))
        meta = {"csv": path.name, "columns": [{"name": n, "unit": _UNITS[n]} for n in CSV_COLUMNS],
                "descriptions": dict(zip(COMMAND.names, self.descriptions)), "settings": self.settings,
                "sha256": self.digest()}
        _atomic_write(path, lambda fh: (csv.writer(fh).writerow(CSV_COLUMNS),
                                        np.savetxt(fh, np.column_stack([self.t, self.u]), delimiter=",", fmt="%.17g")))
        _atomic_write(sidecar, lambda fh: fh.write(json.dumps(meta, indent=1, allow_nan=False) + "\n"))
        return sidecar

    @classmethod
    def from_csv(cls, path: str | PathLike[str]) -> InputSequence:
        """Read a CSV of columns ``t, col, lon, lat, ped`` (others are ignored, e.g. a log's
        outputs), with its sidecar's descriptions and settings if the sidecar's hash is the
        samples'. ConfigError (the file, the column) for a missing file, a missing column,
        a value that is not a finite number, times not strictly increasing, fewer than 2 rows."""
        source = str(path)
        try:
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
        except FileNotFoundError:
            raise ConfigError("file not found; expected a CSV of columns t, col, lon, lat, ped", file=source) from None
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise ConfigError(f"cannot read the CSV: {exc}", file=source) from None
        rows = rows or [[]]
        header = [(m["name"], m["unit"]) if (m := _HEADER.match(h)) else (h, None) for h in rows[0]]
        cols, scale = [], []
        for name in CSV_COLUMNS:
            found = [j for j, (n, _) in enumerate(header) if n == name]
            if len(found) != 1:
                raise ConfigError(f"expected one column {name} (the columns {', '.join(CSV_COLUMNS)}, units as in "
                                  f"a plain-CSV log), found {len(found)} in {', '.join(rows[0])[:200]}",
                                  file=source, key=name)
            units, unit = PLAIN_UNITS[name], header[found[0]][1]
            if unit is not None and unit.strip() not in units:
                raise ConfigError(f"unknown unit {unit!r}; expected one of {', '.join(units)}", file=source, key=name)
            cols.append(found[0])
            scale.append(units[unit.strip()] if unit is not None else 1.0)
        try:
            data = np.array([[row[c] for c in cols] for row in rows[1:]], dtype=float).reshape(-1, len(cols)) * scale
        except (IndexError, ValueError):
            data = None
        if data is None or not np.all(np.isfinite(data)):  # the first bad cell, for the message
            i, j, cell = next((i, j, cell) for i, row in enumerate(rows[1:]) for j, c in enumerate(cols)
                              if not _finite(cell := row[c] if c < len(row) else ""))
            raise ConfigError(f"row {i + 2}: expected a finite number, found {cell!r:.40}", file=source,
                              key=CSV_COLUMNS[j])
        if data.shape[0] < 2:
            raise ConfigError(f"expected at least 2 samples, found {data.shape[0]}", file=source)
        bad = np.flatnonzero(np.diff(data[:, 0]) <= 0)
        if bad.size:
            raise ConfigError(f"row {bad[0] + 3}: expected strictly increasing times, found {data[bad[0] + 1, 0]!r} "
                              f"after {data[bad[0], 0]!r}", file=source, key="t")
        seq = cls(data[:, 0], data[:, 1:], settings={"file": Path(path).name})
        try:
            meta = json.loads(Path(path).with_suffix(".json").read_text())
            if meta.get("sha256") == seq.digest():
                desc = tuple(str(meta["descriptions"].get(n, "")) for n in COMMAND.names)
                seq = cls(seq.t, seq.u, desc, {"file": Path(path).name, **meta.get("settings", {})})
        except (OSError, ValueError, AttributeError, KeyError, TypeError):
            pass  # no sidecar, or not this CSV's: the samples alone
        return seq


def _finite(cell: str) -> bool:
    try:
        return math.isfinite(float(cell))
    except ValueError:
        return False


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # a file of the usual permissions, then renamed
    try:
        with open(tmp, "w", newline="") as fh:
            write(fh)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


# ============================================================================== defaults
def _axis(airframe, j: int) -> tuple[int | None, float]:
    """The body-rate row the input ``j`` drives most, and its steady rate per rad |B_ij / A_ii|."""
    A, B = airframe.omega_coefficient, airframe.control_matrix
    gains = [abs(B[i, j] / A[i, i]) if A[i, i] != 0 else math.inf for i in range(3)]
    return (i := int(np.argmax(gains))), gains[i]


def _time_constants(airframe, name: str) -> tuple[float, ...]:
    """The input's lags, s: heave 1/|Z_w| (col); rotor damping 1/|A_ii| of its axis, and the
    flapping tau_f for the cyclics (Eq. 38)."""
    if name == "col":
        zw = abs(float(airframe.thrust.Z_w))
        lags = (1.0 / zw,) if zw > 0 else ()
    else:
        i, _ = _axis(airframe, COMMAND.index(name))
        a = abs(float(airframe.omega_coefficient[i, i]))
        lags = ((1.0 / a,) if a > 0 else ()) + ((float(airframe.flapping.tau_f),) if name in ("lon", "lat") else ())
    if not lags:
        raise ConfigError(f"the airframe gives {name} no damping to derive a pulse width or a band from; "
                          "expected pulse, f_min and f_max", key=name)
    return lags


def limit_amplitudes(airframe) -> dict[str, float] | None:
    """Largest amplitude per input, rad: LIMIT_FRACTION x the distance from trim (0) to the
    nearer actuator limit; None without limits."""
    lo, hi = airframe.actuator_lower, airframe.actuator_upper
    if lo is None:
        return None
    d = np.minimum(-lo, hi)
    if (bad := np.flatnonzero(~(d > 0))).size:
        j = bad[0]
        raise ConfigError(f"the hover trim (0) is not inside the {COMMAND.names[j]} limits [{lo[j]:g}, {hi[j]:g}] "
                          "rad", key=COMMAND.names[j])
    return {name: LIMIT_FRACTION * float(d[j]) for j, name in enumerate(COMMAND.names)}


def _default_amplitude(airframe, name: str) -> tuple[float, str]:
    if name == "col":
        return ACCEL_TARGET / abs(float(airframe.thrust.Z_col)), f"|Z_col| a = {ACCEL_TARGET:g} m/s^2"
    i, gain = _axis(airframe, j := COMMAND.index(name))
    if not (gain > 0 and math.isfinite(gain)):
        raise ConfigError(f"the airframe's B and A give {name} no finite steady rate; expected an amplitude", key=name)
    return RATE_TARGET / gain, f"|B_{i + 1}{j + 1} / A_{i + 1}{i + 1}| a = {RATE_TARGET:g} rad/s of {'pqr'[i]}"


def _per_input(value, name: str, what: str):
    if isinstance(value, Mapping):
        if unknown := set(value) - set(COMMAND.names):
            raise ConfigError(f"expected inputs of {', '.join(COMMAND.names)}, found {sorted(unknown)}", key=what)
        value = value.get(name)
    return None if value is None else check_real(value, f"{what}[{name}]", positive=True)


def _check_inputs(inputs) -> tuple[str, ...]:
    items = (inputs,) if isinstance(inputs, str) else tuple(inputs)
    if not items or any(n not in COMMAND.names for n in items) or len(set(items)) != len(items):
        raise ConfigError(f"expected distinct inputs of {', '.join(COMMAND.names)}, found {list(items)}", key="inputs")
    return items


def _round(value: float, Ts: float) -> float:  # to whole samples, at least one
    return max(1, round(value / Ts)) * Ts


def _input_settings(airframe, name, Ts, limits, amplitude, pulse, f_min, f_max, sweep_duration, gap) -> dict:
    """The numbers one input flies with (given, or by the default rules of docs/excitation.md)."""
    given = _per_input(amplitude, name, "amplitude")
    if given is not None:
        a, rule = given, "given"
        if limits is not None and a > limits[name] * (1 + 1e-12):
            raise ConfigError(f"{name}: {a:g} rad is above {LIMIT_FRACTION:g} of the distance from trim to the "
                              f"nearer {name} limit, expected at most {limits[name]:g} rad", key="amplitude")
    else:
        a, rule = _default_amplitude(airframe, name)
        if limits is not None and a > limits[name]:
            a, rule = limits[name], f"{LIMIT_FRACTION:g} x the distance to the nearer limit (below {rule})"
    lags = _time_constants(airframe, name)
    corners = sorted(1.0 / (2 * math.pi * tau) for tau in lags)
    lo = corners[0] / BAND_FACTOR if f_min is None else check_real(f_min, "f_min", positive=True)
    hi = min(corners[-1] * BAND_FACTOR, 1.0 / (SAMPLES_PER_PERIOD * Ts)) if f_max is None else \
        check_real(f_max, "f_max", positive=True)
    chosen = {"pulse": PULSE_FACTOR * sum(lags), "sweep_duration": SWEEP_PERIODS / lo,
              "gap": max(GAP_MIN, GAP_FACTOR * max(lags))}
    for key, value in (("pulse", pulse), ("sweep_duration", sweep_duration), ("gap", gap)):
        chosen[key] = _round(chosen[key] if value is None else check_real(value, key, positive=True), Ts)
    return {"amplitude": a, "amplitude_rule": rule, "lags": list(lags), "f_min": lo, "f_max": hi, **chosen}


def excitation_sequence(airframe, *, inputs: Sequence[str] = COMMAND.names, kind: str = "both",
                        sample_time: float, amplitude: float | Mapping[str, float] | None = None,
                        pulse: float | None = None, f_min: float | None = None, f_max: float | None = None,
                        sweep_duration: float | None = None, gap: float | None = None,
                        lead: float = LEAD) -> InputSequence:
    """One manoeuvre after the other, one input at a time, the others at trim (0).

    Parameters
    ----------
    airframe : Airframe
        Gives the default amplitudes, pulse widths and bands, and the actuator limits.
    inputs : sequence of str
        Inputs to excite, in this order (default all four).
    kind : {"3211", "sweep", "both"}
        Per input: a 3-2-1-1, a frequency sweep, or the 3-2-1-1, a gap, then the sweep.
    sample_time : float
        s; every duration below is rounded to whole samples.
    amplitude : float or mapping, optional
        rad, for every input or per input. Default: ``|B_ij / A_ii| a =`` :data:`RATE_TARGET`
        (cyclics, pedal), ``|Z_col| a =`` :data:`ACCEL_TARGET` (collective); never above
        :data:`LIMIT_FRACTION` of the distance from trim to the nearer limit.
    pulse, f_min, f_max, sweep_duration, gap : float, optional
        3-2-1-1 pulse width T (s), sweep band (Hz) and length (s), quiet time after each
        manoeuvre (s). Defaults from the input's lags tau (docs/excitation.md):
        ``PULSE_FACTOR sum(tau)``; the slowest corner ``1 / (2 pi tau)`` over
        :data:`BAND_FACTOR`, the fastest times it (capped at five samples per period);
        ``SWEEP_PERIODS / f_min``; ``GAP_FACTOR max(tau)``, at least ``GAP_MIN``.
    lead : float
        Quiet time before the first manoeuvre, s (default :data:`LEAD`).

    Raises
    ------
    ConfigError
        An unknown input or kind; an explicit amplitude above ``LIMIT_FRACTION`` of an
        input's distance to its nearer limit (the message names the input); a bad number.
    """
    names = _check_inputs(inputs)
    if kind not in KINDS:
        raise ConfigError(f"expected one of {', '.join(KINDS)}, found {kind!r}", key="kind")
    Ts = check_real(sample_time, "sample_time", positive=True)
    limits = limit_amplitudes(airframe)
    n_lead = round(check_real(lead, "lead") / Ts)
    if n_lead < 0:
        raise ConfigError(f"expected a lead >= 0 s, found {lead:g}", key="lead")
    blocks, now = [np.zeros((n_lead, len(COMMAND)))], n_lead  # samples so far
    desc, per = ["not excited (0)"] * len(COMMAND), {}
    for name in names:
        j = COMMAND.index(name)
        p = _input_settings(airframe, name, Ts, limits, amplitude, pulse, f_min, f_max, sweep_duration, gap)
        parts = [("3211", doublet_3211(p["pulse"], p["amplitude"], Ts))] if kind != "sweep" else []
        if kind != "3211":
            parts.append(("sweep", frequency_sweep(p["sweep_duration"], Ts, p["f_min"], p["f_max"], p["amplitude"])))
        p["segments"], text = [], []
        for what, values in parts:
            block = np.zeros((values.size + round(p["gap"] / Ts), len(COMMAND)))
            block[: values.size, j] = values
            p["segments"].append({"kind": what, "start": now * Ts, "end": (now + values.size) * Ts})
            text.append(f"3-2-1-1, T = {p['pulse']:g} s" if what == "3211" else
                        f"sweep {p['f_min']:.3g} to {p['f_max']:.3g} Hz in {p['sweep_duration']:g} s")
            text[-1] += f", from {now * Ts:g} s"
            blocks.append(block)
            now += block.shape[0]
        unused = {"3211": ("f_min", "f_max", "sweep_duration"), "sweep": ("pulse",), "both": ()}[kind]
        per[name] = {k: v for k, v in p.items() if k not in unused}
        desc[j] = "; ".join(text) + f"; amplitude {p['amplitude']:.4g} rad ({p['amplitude_rule']})"
    u = np.vstack(blocks)
    settings = {
        "airframe": getattr(airframe, "name", "?"), "kind": kind, "inputs": list(names), "sample_time": Ts,
        "lead": n_lead * Ts, "per_input": per,
        "rules": {"limit_fraction": LIMIT_FRACTION, "rate_target": RATE_TARGET, "accel_target": ACCEL_TARGET,
                  "pulse_factor": PULSE_FACTOR, "band_factor": BAND_FACTOR, "sweep_periods": SWEEP_PERIODS,
                  "low_periods": LOW_PERIODS, "gap_factor": GAP_FACTOR, "gap_min": GAP_MIN},
    }
    return InputSequence(np.arange(u.shape[0]) * Ts, u, tuple(desc), settings)
