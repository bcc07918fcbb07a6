"""Readers of flight logs: every format becomes one :class:`~.log.FlightLog`, or one LogError.

Three formats (docs/identification.md#log-formats):

* ``series``: the workbench's own series CSV (:meth:`workbench.simulation.SimResult.to_csv`)
  with its JSON sidecar, so that a software-in-the-loop run is a log. The outputs are the
  ``meas_*`` columns (what the sensors read) when the run had a sensor model, else the state;
* ``plain``: a CSV with the columns ``t, x, y, z, u, v, w, phi, theta, psi, p, q, r, col,
  lon, lat, ped`` in any order, each optionally with a unit in brackets (``phi [deg]``);
* ``ulog``: a PX4 ULog (through ``pyulog``), topics mapped to signals by
  :data:`DEFAULT_ULOG_MAPPING` (or the user's, :func:`ulog_mapping`), resampled onto a
  uniform grid at the rate of the input topic.

Every check fails with one :class:`~workbench.errors.LogError` whose ``file`` is the log as
given and ``key`` the field (a column, or ``topic.field``); its message says what was expected
and what was found: an unreadable file, a missing column / topic / field, time that is not
strictly increasing (or, in a CSV, not uniform), NaN or inf, a log shorter than
:data:`MIN_SAMPLES` samples or :data:`MIN_DURATION` s, inputs that never change.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import io
import json
import math
import numbers
import re
from os import PathLike
from pathlib import Path

import numpy as np

from ..errors import ConfigError, LogError
from .log import INPUT_NAMES, OUTPUT_NAMES, FlightLog

__all__ = [
    "DEFAULT_ULOG_MAPPING",
    "FORMATS",
    "MIN_DURATION",
    "MIN_SAMPLES",
    "PLAIN_COLUMNS",
    "PLAIN_UNITS",
    "UNIFORM_TOLERANCE",
    "euler_from_quaternion",
    "read_log",
    "read_plain_csv",
    "read_series_csv",
    "read_ulog",
    "ulog_mapping",
]

#: The fewest samples a log may have.
MIN_SAMPLES = 200
#: The shortest duration a log may have, s.
MIN_DURATION = 2.0
#: A CSV's time steps may differ from their median by this fraction of it.
UNIFORM_TOLERANCE = 0.01
#: The formats of :func:`read_log`.
FORMATS = ("series", "plain", "ulog")

_PathLike = str | PathLike
_DEG = math.pi / 180.0
_FT = 0.3048
_KIND_UNITS = {  # unit -> factor to SI; the first unit of each kind is its default
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "position": {"m": 1.0, "ft": _FT},
    "velocity": {"m/s": 1.0, "ft/s": _FT},
    "angle": {"rad": 1.0, "deg": _DEG},
    "rate": {"rad/s": 1.0, "deg/s": _DEG},
}
_KIND = {"t": "time", **dict.fromkeys("xyz", "position"), **dict.fromkeys("uvw", "velocity"),
         **dict.fromkeys(("phi", "theta", "psi"), "angle"), **dict.fromkeys("pqr", "rate"),
         **dict.fromkeys(INPUT_NAMES, "angle")}
#: The columns of a plain CSV, in the documented order (a file may have them in any order).
PLAIN_COLUMNS: tuple[str, ...] = ("t", *OUTPUT_NAMES, *INPUT_NAMES)
#: Accepted units of each plain-CSV column: unit -> factor to SI (the first is the default).
PLAIN_UNITS: dict[str, dict[str, float]] = {n: _KIND_UNITS[_KIND[n]] for n in PLAIN_COLUMNS}
_PSI = OUTPUT_NAMES.index("psi")


def _group(topic: str, fields: list[str], **extra) -> dict:
    return {"topic": topic, "instance": 0, "timestamp": "timestamp", "fields": fields, **extra}


#: The default ULog mapping: per signal group, the topic (its instance), the timestamp field
#: (microseconds) and the fields, in the order of the group's signals. The inputs' ``scale``
#: (rad per normalised unit) and ``offset`` (rad) are an ASSUMPTION: they map -1..1 onto the
#: actuator limits of models/jiang2019_servos.yaml; set your helicopter's (:func:`ulog_mapping`).
DEFAULT_ULOG_MAPPING: dict[str, dict] = {
    "position": _group("vehicle_local_position", ["x", "y", "z"]),
    "velocity": _group("vehicle_local_position", ["vx", "vy", "vz"]),
    "attitude": _group("vehicle_attitude", ["q[0]", "q[1]", "q[2]", "q[3]"]),
    "rates": _group("vehicle_angular_velocity", ["xyz[0]", "xyz[1]", "xyz[2]"]),
    "inputs": _group("actuator_servos", [f"control[{i}]" for i in range(4)],
                     scale=[0.225, 0.30, 0.30, 0.50], offset=[0.075, 0.0, 0.0, 0.0]),
}
#: The workbench signals of each group (attitude: the quaternion w, x, y, z gives phi, theta, psi).
_SIGNALS = {"position": ("x", "y", "z"), "velocity": ("u", "v", "w"), "attitude": ("phi", "theta", "psi"),
            "rates": ("p", "q", "r"), "inputs": INPUT_NAMES}


# ============================================================================ dispatch
def read_log(path: _PathLike, *, format: str | None = None, ulog_mapping: dict | _PathLike | None = None
             ) -> FlightLog:
    """Read a flight log of any supported format.

    Parameters
    ----------
    path : str or path-like
        The log.
    format : {"series", "plain", "ulog"}, optional
        Default: from the file: ``.ulg`` is a ULog; a ``.csv`` whose sidecar ``<name>.json``
        holds a ``"columns"`` list is a series CSV, any other ``.csv`` a plain CSV.
    ulog_mapping : dict or path-like, optional
        For a ULog: overrides of :data:`DEFAULT_ULOG_MAPPING` (:func:`ulog_mapping`); ignored
        for the CSV formats.

    Returns
    -------
    FlightLog

    Raises
    ------
    LogError
        The file is missing, of an unknown kind, or fails a check of its reader.
    ConfigError
        ``format`` is not one of :data:`FORMATS`, or the mapping is malformed.
    """
    file, p = str(path), Path(path)
    if format is None:
        if not p.is_file():
            raise LogError("no such file (expected a flight log)", file=file)
        suffix = p.suffix.lower()
        if suffix == ".ulg":
            format = "ulog"
        elif suffix == ".csv":
            format = "series" if _sidecar(p) is not None else "plain"
        else:
            raise LogError(f"unknown kind of log: suffix {p.suffix!r}; expected .ulg (PX4 ULog) or .csv (a "
                           "workbench series CSV with its .json sidecar, or a plain CSV); see "
                           "docs/identification.md#log-formats", file=file)
    if format == "ulog":
        return read_ulog(path, ulog_mapping)
    if format == "series":
        return read_series_csv(path)
    if format == "plain":
        return read_plain_csv(path)
    raise ConfigError(f"unknown log format {format!r}; expected one of {', '.join(FORMATS)}", key="format")


# ============================================================================ checks
def _check_time(file: str, key: str, t: np.ndarray, *, uniform: bool) -> None:
    """t strictly increasing, and (``uniform``) every step within 1 % of the median."""
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if bad.size:
        i = int(bad[0])
        raise LogError(f"time not strictly increasing: sample {i + 1} at {t[i + 1]:.9g} s follows sample {i} "
                       f"at {t[i]:.9g} s", file=file, key=key)
    if uniform and d.size:
        dt = float(np.median(d))
        off = np.flatnonzero(np.abs(d - dt) > UNIFORM_TOLERANCE * dt)
        if off.size:
            i = int(off[0])
            raise LogError(f"time not uniform: the step from sample {i} ({t[i]:.9g} s) to {i + 1} is {d[i]:.6g} s, "
                           f"more than {UNIFORM_TOLERANCE:.0%} from the median step {dt:.6g} s; resample it onto "
                           "a uniform grid", file=file, key=key)


def _check_finite(file: str, fields, hint: str = "") -> None:
    """Each of ``fields`` (key, times, values) finite; the error names the earliest bad one."""
    worst = None
    for key, t, v in fields:
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.argmax(bad))
            if worst is None or t[i] < worst[1]:
                worst = (key, float(t[i]), int(bad.sum()), i)
    if worst is not None:
        key, ti, n, i = worst
        raise LogError(f"{n} non-finite samples (NaN or inf), the first at t = {ti:.9g} s (sample {i}); expected "
                       f"finite numbers{hint}", file=file, key=key)


def _check_length(file: str, key: str, t: np.ndarray) -> None:
    n = int(t.size)
    duration = float(t[-1] - t[0]) if n else 0.0
    if n < MIN_SAMPLES or duration < MIN_DURATION:
        raise LogError(f"too short: {n} samples over {duration:.6g} s; identification needs at least "
                       f"MIN_SAMPLES = {MIN_SAMPLES} samples and MIN_DURATION = {MIN_DURATION:g} s",
                       file=file, key=key)


def _finish(file: str, fmt: str, tkey: str, t, u, y, notes: list[str]) -> FlightLog:
    """The checks common to every reader (length, inputs that vary), psi unwrapped, the log."""
    _check_length(file, tkey, t)
    if np.all(np.ptp(u, axis=0) == 0.0):
        values = ", ".join(f"{n} = {v:.6g}" for n, v in zip(INPUT_NAMES, u[0]))
        raise LogError(f"constant: nothing to identify (expected at least one input that varies; found {values} "
                       "rad over the whole log)", file=file, key="inputs")
    y = np.array(y, dtype=float)
    psi = np.unwrap(y[:, _PSI])
    if np.any(psi != y[:, _PSI]):
        notes.append("psi unwrapped (jumps of 2 pi removed); it is kept unwrapped")
        y[:, _PSI] = psi
    return FlightLog(file, np.asarray(t, dtype=float), np.asarray(u, dtype=float), y, fmt, tuple(notes))


# ============================================================================ CSV
def _read_table(path: _PathLike, file: str) -> tuple[list[str], np.ndarray]:
    """The header names (stripped) and the data as text cells, (N, n_columns), object."""
    import pandas as pd

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            header = next(csv.reader(fh), None)
        if not header:
            raise LogError("not a CSV: the file is empty (expected a header line of column names, then one "
                           "line per sample)", file=file)
        try:
            df = pd.read_csv(path, header=None, skiprows=1, dtype=str, skipinitialspace=True,
                             keep_default_na=False, na_values=[""])
        except pd.errors.EmptyDataError:
            df = pd.DataFrame(np.empty((0, len(header)), dtype=object))
    except OSError as exc:
        raise LogError(f"cannot read the file: {exc.strerror or exc}", file=file) from None
    except (UnicodeDecodeError, csv.Error, pd.errors.ParserError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise LogError(f"not a CSV (expected a text file: a header line, then one line per sample): {first}",
                       file=file) from None
    header = [h.strip() for h in header]
    if df.shape[1] != len(header):
        raise LogError(f"not a CSV of this header: the header has {len(header)} names, the lines "
                       f"{df.shape[1]} fields", file=file)
    return header, df.to_numpy(dtype=object)


def _numbers(file: str, key: str, cells: np.ndarray, factor: float = 1.0) -> np.ndarray:
    """A column of text cells as floats (an empty cell is NaN); text that is no number fails."""
    import pandas as pd

    values = pd.to_numeric(pd.Series(cells, dtype=object), errors="coerce").to_numpy(dtype=float)
    text = [i for i in np.flatnonzero(np.isnan(values) & ~pd.isna(pd.Series(cells, dtype=object)).to_numpy())
            if str(cells[i]).strip().lower().lstrip("+-") != "nan"]
    if text:
        i = int(text[0])
        raise LogError(f"not a number: {cells[i]!r} in data line {i + 1} (expected a number, or an empty cell "
                       "for a missing sample)", file=file, key=key)
    return values * factor


def _sidecar(path: Path) -> dict | None:
    """The series sidecar ``<name>.json`` if it exists and holds a ``"columns"`` list."""
    side = path.with_suffix(".json")
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) and isinstance(meta.get("columns"), list) else None


def _regular(file: str, key: str, t: np.ndarray, dt: float) -> np.ndarray:
    """``t[0] + k dt`` once ``t`` is on it to 1 % of dt."""
    grid = t[0] + dt * np.arange(t.size)
    off = np.flatnonzero(np.abs(t - grid) > UNIFORM_TOLERANCE * dt)
    if off.size:
        i = int(off[0])
        raise LogError(f"time off the grid of step {dt:.6g} s: sample {i} at {t[i]:.9g} s, expected "
                       f"{grid[i]:.9g} s; resample it", file=file, key=key)
    return grid


def read_series_csv(path: _PathLike) -> FlightLog:
    """A workbench series CSV (:meth:`SimResult.to_csv`) and its sidecar as a log.

    Outputs: the ``meas_x`` .. ``meas_r`` columns when present (what the sensors read:
    noise, bias, latency), else the state columns ``x`` .. ``r``; inputs ``u_col`` ..
    ``u_ped``. The last row, whose per-step columns are empty, is dropped; a diverged run,
    NaN after the divergence, fails the NaN check. Times are ``t[0] + k Ts every`` with the
    sidecar's ``settings.sample_time`` and ``every``.
    """
    file, p = str(path), Path(path)
    meta = _sidecar(p)
    if meta is None:
        raise LogError(f"no series sidecar: expected {p.with_suffix('.json').name} beside it, a JSON object with a "
                       "\"columns\" list (SimResult.to_csv writes one)", file=file, key="columns")
    header, cells = _read_table(p, file)
    listed = [c.get("name") if isinstance(c, dict) else c for c in meta["columns"]]
    if listed != header:
        raise LogError(f"the sidecar {p.with_suffix('.json').name} lists {len(listed)} columns that are not this "
                       f"CSV's header ({len(header)} names): is it the sidecar of another run?", file=file,
                       key="columns")
    measured = all(f"meas_{n}" in header for n in OUTPUT_NAMES)
    outs = [f"meas_{n}" if measured else n for n in OUTPUT_NAMES]
    ins = [f"u_{n}" for n in INPUT_NAMES]
    for name in ("t", *outs, *ins):
        if name not in header:
            raise LogError(f"missing column (a series CSV has t, the state x .. r and u_col .. u_ped); the header "
                           f"has: {', '.join(header)}", file=file, key=name)
    col = {n: _numbers(file, n, cells[:, header.index(n)]) for n in ("t", *outs, *ins)}
    notes = [f"workbench series CSV of design {meta.get('design', '?')!r}: outputs from "
             + ("the meas_* columns (what the controller saw: the run's sensor model)" if measured else
                "the state columns x .. r (the run had no sensor model: the exact state)")]
    if col["t"].size and all(np.isnan(col[n][-1]) for n in ins):
        col = {n: v[:-1] for n, v in col.items()}
        notes.append("last row dropped (its per-step columns are empty: no step after it)")
    t = col["t"]
    _check_finite(file, [("t", np.arange(t.size, dtype=float), t)])
    _check_time(file, "t", t, uniform=True)
    every = meta.get("every", 1)
    ts = (meta.get("settings") or {}).get("sample_time")
    if isinstance(ts, numbers.Real) and isinstance(every, numbers.Integral) and ts > 0 and every >= 1:
        t = _regular(file, "t", t, float(ts) * int(every))
        if every > 1:
            notes.append(f"every {every}th sample of the run (Ts = {ts:g} s): each input is the command held "
                         f"over [t_k, t_k + {ts:g} s) of the run, read every {ts * every:g} s")
    hint = ""
    if meta.get("diverged"):
        hint = (f" (the sidecar says the run diverged at t = {meta.get('divergence_time')} s: "
                f"{meta.get('divergence_reason')}; use the part before it)")
    _check_finite(file, [(n, t, col[n]) for n in (*outs, *ins)], hint)
    y = np.column_stack([col[n] for n in outs])
    u = np.column_stack([col[n] for n in ins])
    return _finish(file, "series", "t", t, u, y, notes)


_HEADER = re.compile(r"^(?P<name>[^\[\]]*?)\s*(?:\[(?P<unit>[^\[\]]*)\])?$")


def read_plain_csv(path: _PathLike) -> FlightLog:
    """A plain CSV: the columns :data:`PLAIN_COLUMNS` in any order, units in brackets.

    Each header name is a column of :data:`PLAIN_COLUMNS`, optionally followed by one of its
    :data:`PLAIN_UNITS` in brackets (``phi [deg]``, ``t [ms]``; none: SI). Other columns are
    ignored. Time must be uniform to 1 % of its median step; the samples are taken on the
    uniform grid ``t[0] + k dt``. Conversions go to :attr:`FlightLog.notes`.
    """
    file = str(path)
    header, cells = _read_table(path, file)
    found: dict[str, tuple[int, str | None]] = {}
    for j, h in enumerate(header):
        m = _HEADER.match(h)
        name, unit = (m["name"], m["unit"]) if m else (h, None)
        if name in PLAIN_UNITS:
            if name in found:
                raise LogError(f"two columns named {name} (headers {header[found[name][0]]!r} and {h!r}); expected "
                               "one", file=file, key=name)
            found[name] = (j, None if unit is None else unit.strip())
    for name in PLAIN_COLUMNS:
        if name not in found:
            raise LogError(f"missing column (expected the columns {', '.join(PLAIN_COLUMNS)} in any order, each "
                           f"optionally with a unit in brackets as in 'phi [deg]'); the header has: "
                           f"{', '.join(header)}", file=file, key=name)
    col, converted = {}, {}
    for name in PLAIN_COLUMNS:
        j, unit = found[name]
        accepted = PLAIN_UNITS[name]
        if unit is None:
            unit = next(iter(accepted))
        if unit not in accepted:
            raise LogError(f"unknown unit {unit!r}; accepted units of {name}: {', '.join(accepted)}", file=file,
                           key=name)
        col[name] = _numbers(file, name, cells[:, j], accepted[unit])
        if accepted[unit] != 1.0:
            converted.setdefault(unit, []).append(name)
    notes = ["plain CSV"]
    notes += [f"converted from {unit} to SI: {', '.join(names)}" for unit, names in converted.items()]
    ignored = [h for j, h in enumerate(header) if j not in {v[0] for v in found.values()}]
    if ignored:
        notes.append(f"columns ignored: {', '.join(ignored)}")
    t = col["t"]
    _check_finite(file, [("t", np.arange(t.size, dtype=float), t)])
    _check_time(file, "t", t, uniform=True)
    if t.size > 1:
        grid = t[0] + (t[-1] - t[0]) / (t.size - 1) * np.arange(t.size)
        jitter = float(np.max(np.abs(t - grid)))
        if jitter > 1e-9 * max(1.0, abs(t[-1])):
            notes.append(f"time jitter up to {jitter:.3g} s: samples taken on the uniform grid")
        t = grid
    _check_finite(file, [(n, t, col[n]) for n in (*OUTPUT_NAMES, *INPUT_NAMES)])
    y = np.column_stack([col[n] for n in OUTPUT_NAMES])
    u = np.column_stack([col[n] for n in INPUT_NAMES])
    return _finish(file, "plain", "t", t, u, y, notes)


# ============================================================================ ULog
def ulog_mapping(mapping: dict | _PathLike | None = None, *, file: str | None = None) -> dict:
    """:data:`DEFAULT_ULOG_MAPPING` with the overrides of ``mapping``, validated.

    Parameters
    ----------
    mapping : dict or path-like, optional
        ``{group: {key: value}}`` for the groups ``position``, ``velocity``, ``attitude``,
        ``rates``, ``inputs`` and the keys ``topic``, ``instance``, ``timestamp``, ``fields``
        (a list, one field per signal of the group) and, for ``inputs`` only, ``scale``
        (rad per normalised unit) and ``offset`` (rad), each a number or a list of four.
        A path is read as a YAML file of that content.
    file : str, optional
        The file the mapping came from, for messages (set when ``mapping`` is a path).

    Raises
    ------
    ConfigError
        Naming the key (``inputs.scale``), what was expected and what was found.
    """
    out = copy.deepcopy(DEFAULT_ULOG_MAPPING)
    if mapping is None:
        return out
    if isinstance(mapping, (str, PathLike)):
        import yaml

        file = str(mapping)
        try:
            mapping = yaml.safe_load(Path(mapping).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"cannot read the ULog mapping: {' '.join(str(exc).split())}", file=file) from None
    if not isinstance(mapping, dict):
        raise ConfigError(f"expected a mapping {{group: {{key: value}}}}, found {type(mapping).__name__}", file=file)
    for group, entries in mapping.items():
        if group not in out:
            raise ConfigError(f"unknown group; expected one of {', '.join(out)}", file=file, key=str(group))
        if not isinstance(entries, dict):
            raise ConfigError(f"expected a mapping of keys, found {type(entries).__name__}", file=file, key=group)
        n = len(out[group]["fields"])
        for k, v in entries.items():
            key = f"{group}.{k}"
            if k not in out[group]:
                raise ConfigError(f"unknown key; expected one of {', '.join(out[group])}", file=file, key=key)
            if k in ("topic", "timestamp") and not (isinstance(v, str) and v):
                raise ConfigError(f"expected a name, found {v!r}", file=file, key=key)
            if k == "instance" and not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
                raise ConfigError(f"expected an integer >= 0, found {v!r}", file=file, key=key)
            if k == "fields" and not (isinstance(v, list) and len(v) == n and all(isinstance(f, str) and f for f in v)):
                raise ConfigError(f"expected a list of {n} field names ({', '.join(_SIGNALS[group])}), found {v!r}",
                                  file=file, key=key)
            if k in ("scale", "offset"):
                v = [v] * n if isinstance(v, numbers.Real) and not isinstance(v, bool) else v
                if not (isinstance(v, list) and len(v) == n and all(
                        isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
                    raise ConfigError(f"expected a finite number or a list of {n}, found {entries[k]!r}", file=file,
                                      key=key)
                if k == "scale" and any(x == 0 for x in v):
                    raise ConfigError(f"expected non-zero scales (rad per normalised unit), found {v!r}", file=file,
                                      key=key)
                v = [float(x) for x in v]
            out[group][k] = v
    return out


def _open_ulog(path: _PathLike, file: str, topics):
    """pyulog's ULog of the file (only ``topics`` loaded, or all if None); any failure is a
    LogError. pyulog's own prints (corruption warnings) are captured and returned."""
    from pyulog import ULog

    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            ulog = ULog(str(path), message_name_filter_list=topics)
    except OSError as exc:
        raise LogError(f"cannot read the file: {exc.strerror or exc}", file=file) from None
    except Exception as exc:  # pyulog raises ULogException, and struct / index errors on garbage
        raise LogError(f"not a ULog (pyulog: {exc or type(exc).__name__})", file=file) from None
    return ulog, printed.getvalue().strip()


def _topic(ulog, path, file: str, g: dict):
    found = [d for d in ulog.data_list if d.name == g["topic"] and d.multi_id == g["instance"]]
    if found:
        return found[0]
    every, _ = _open_ulog(path, file, None)
    have = sorted({f"{d.name}" + (f" (instance {d.multi_id})" if d.multi_id else "") for d in every.data_list})
    raise LogError(f"topic {g['topic']} (instance {g['instance']}) is not in the log; it has: "
                   f"{', '.join(have) or 'no data'}", file=file, key=f"{g['topic']}.{g['fields'][0]}")


def _field(ds, file: str, name: str) -> np.ndarray:
    if name not in ds.data:
        raise LogError(f"no field {name} in topic {ds.name}; it has: {', '.join(ds.data)}", file=file,
                       key=f"{ds.name}.{name}")
    return np.asarray(ds.data[name])


def euler_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles ``[phi, theta, psi]`` (N, 3) of unit Hamilton quaternions
    ``[w, x, y, z]`` (N, 4) rotating the body frame to the earth frame:
    ``R = Rz(psi) Ry(theta) Rx(phi)``."""
    w, x, y, z = np.asarray(q, dtype=float).T
    phi = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.column_stack([phi, theta, psi])


def read_ulog(path: _PathLike, mapping: dict | _PathLike | None = None) -> FlightLog:
    """A PX4 ULog as a log, its topics mapped by :func:`ulog_mapping` (``mapping``).

    Timestamps are microseconds; times of the log are the log's own, in s. The grid is
    uniform at the median step of the input topic, from its first sample in the span that
    every topic covers to the span's end: inputs are held (the latest sample at or before
    each grid time), outputs linearly interpolated; the attitude quaternion becomes Z-Y-X
    Euler angles before that, and psi is unwrapped first (and kept unwrapped).
    """
    file = str(path)
    m = ulog_mapping(mapping)
    ulog, printed = _open_ulog(path, file, sorted({g["topic"] for g in m.values()}))
    raw = {}
    for name, g in m.items():
        ds = _topic(ulog, path, file, g)
        tkey = f"{g['topic']}.{g['timestamp']}"
        ts = _field(ds, file, g["timestamp"]).astype(np.float64)
        _check_time(file, tkey, ts * 1e-6, uniform=False)
        raw[name] = (ts, np.column_stack([_field(ds, file, f).astype(np.float64) for f in g["fields"]]), tkey)
    ts_in, _, key_in = raw["inputs"]
    if ts_in.size < 2:
        _check_length(file, key_in, ts_in * 1e-6)
    start = max(r[0][0] for r in raw.values())
    end = min(r[0][-1] for r in raw.values())
    if end <= start:
        spans = "; ".join(f"{m[n]['topic']} {r[0][0] * 1e-6:.6g} .. {r[0][-1] * 1e-6:.6g} s" for n, r in raw.items())
        late = max(raw, key=lambda n: raw[n][0][0])
        raise LogError(f"the topics do not overlap in time (expected a common span): {spans}", file=file,
                       key=raw[late][2])
    for name, (ts, v, tkey) in raw.items():  # the samples used: those at and around the span
        lo, hi = max(np.searchsorted(ts, start, "right") - 1, 0), np.searchsorted(ts, end, "left") + 1
        g = m[name]
        _check_finite(file, [(f"{g['topic']}.{f}", ts[lo:hi] * 1e-6, v[lo:hi, i]) for i, f in enumerate(g["fields"])])
        raw[name] = (ts[lo:hi], v[lo:hi], tkey)
    ts_in = raw["inputs"][0]
    ts_q, q, _ = raw["attitude"]
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > 0.01)
    if bad.size:
        i = int(bad[0])
        raise LogError(f"expected a unit quaternion (w, x, y, z), found the norm {norm[i]:.6g} at t = "
                       f"{ts_q[i] * 1e-6:.9g} s ({bad.size} samples off by more than 1 %)", file=file,
                       key=f"{m['attitude']['topic']}.{m['attitude']['fields'][0]}")
    euler = euler_from_quaternion(q / norm[:, None])
    euler[:, 2] = np.unwrap(euler[:, 2])
    raw["attitude"] = (ts_q, euler, raw["attitude"][2])

    dt = float(np.median(np.diff(ts_in)))
    t0 = ts_in[np.searchsorted(ts_in, start, "left")]
    grid = t0 + dt * np.arange(int(np.floor((end - t0) / dt)) + 1)
    held = np.searchsorted(ts_in, grid, "right") - 1
    g_in = m["inputs"]
    u = np.asarray(g_in["offset"]) + np.asarray(g_in["scale"]) * raw["inputs"][1][held]
    y = np.column_stack([np.interp(grid, raw[n][0], raw[n][1][:, i])
                         for n in ("position", "velocity", "attitude", "rates") for i in range(3)])
    default = (g_in["scale"], g_in["offset"]) == (DEFAULT_ULOG_MAPPING["inputs"]["scale"],
                                                  DEFAULT_ULOG_MAPPING["inputs"]["offset"])
    instances = ", ".join(sorted({f"{g['topic']} {g['instance']}" for g in m.values()}))
    notes = [
        f"PX4 ULog; times are the log's (s since the autopilot's boot); topic instances: {instances}",
        f"inputs from {g_in['topic']}.{', '.join(g_in['fields'])}: rad = offset {g_in['offset']} + scale "
        f"{g_in['scale']} x normalised"
        + (" (the DEFAULT scale and offset, an assumed servo travel: set your helicopter's in the ULog mapping)"
           if default else ""),
        f"resampled onto a uniform grid of dt = {dt * 1e-6:.6g} s (the median step of {g_in['topic']}) over "
        f"{grid[0] * 1e-6:.6g} .. {grid[-1] * 1e-6:.6g} s, the span every topic covers: inputs held (the latest "
        "sample at or before each time), outputs linearly interpolated",
        "attitude: quaternion to Z-Y-X Euler angles, psi unwrapped before interpolating (kept unwrapped)",
    ]
    jitter = float(np.max(np.abs(np.diff(ts_in) - dt))) / dt if ts_in.size > 1 else 0.0
    if jitter > UNIFORM_TOLERANCE:
        notes.append(f"{g_in['topic']} timestamps jitter by up to {jitter:.0%} of dt")
    if ulog.file_corruption or printed:
        notes.append(f"pyulog found corrupt data and skipped it{': ' + printed.splitlines()[0] if printed else ''}")
    return _finish(file, "ulog", key_in, grid * 1e-6, u, y, notes)
