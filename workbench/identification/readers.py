"""Readers of flight logs: every format becomes one :class:`~.log.FlightLog`, or one LogError.

The formats (docs/identification.md#log-formats): ``series``, the workbench's own series CSV
and its sidecar (:meth:`workbench.simulation.SimResult.to_csv`); ``plain``, a CSV of the
columns :data:`PLAIN_COLUMNS`, units in brackets; ``ulog``, a PX4 ULog (``pyulog``), topics
mapped by :func:`ulog_mapping`. Every check fails with one :class:`~workbench.errors.LogError`
whose ``file`` is the log as given and ``key`` the field (a column, or ``topic.field``).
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
    "DEFAULT_ULOG_MAPPING", "FORMATS", "MIN_DURATION", "MIN_SAMPLES", "PLAIN_COLUMNS", "PLAIN_UNITS",
    "UNIFORM_TOLERANCE", "euler_from_quaternion", "read_log", "read_plain_csv", "read_series_csv", "read_ulog",
    "ulog_mapping",
]

#: The fewest samples a log may have.
MIN_SAMPLES = 200
#: The shortest duration a log may have, s.
MIN_DURATION = 2.0
#: A CSV's time steps (and samples) may be off the uniform grid by this fraction of its step.
UNIFORM_TOLERANCE = 0.01
#: The formats of :func:`read_log`.
FORMATS = ("series", "plain", "ulog")

_PathLike = str | PathLike
_DEG, _FT = math.pi / 180.0, 0.3048
_UNITS = {  # per kind of column, unit -> factor to SI; the first unit is the default
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6}, "position": {"m": 1.0, "ft": _FT},
    "velocity": {"m/s": 1.0, "ft/s": _FT}, "angle": {"rad": 1.0, "deg": _DEG}, "rate": {"rad/s": 1.0, "deg/s": _DEG},
}
_KIND = {"t": "time", **dict.fromkeys("xyz", "position"), **dict.fromkeys("uvw", "velocity"),
         **dict.fromkeys(("phi", "theta", "psi", *INPUT_NAMES), "angle"), **dict.fromkeys("pqr", "rate")}
#: The columns of a plain CSV, in the documented order (a file may have them in any order).
PLAIN_COLUMNS: tuple[str, ...] = ("t", *OUTPUT_NAMES, *INPUT_NAMES)
#: Accepted units of each plain-CSV column: unit -> factor to SI (the first is the default).
PLAIN_UNITS: dict[str, dict[str, float]] = {n: _UNITS[_KIND[n]] for n in PLAIN_COLUMNS}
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
    format : {"series", "plain", "ulog"}, optional
        Default: from the file: ``.ulg`` is a ULog; a ``.csv`` whose sidecar ``<name>.json``
        holds a ``"columns"`` list is a series CSV, any other ``.csv`` a plain CSV.
    ulog_mapping : dict or path-like, optional
        For a ULog, overrides of :data:`DEFAULT_ULOG_MAPPING` (:func:`ulog_mapping`); ignored
        for a CSV.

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
        format = {".ulg": "ulog", ".csv": "series" if _sidecar(p) is not None else "plain"}.get(p.suffix.lower())
        if format is None:
            raise LogError(f"unknown kind of log: suffix {p.suffix!r}; expected .ulg (PX4 ULog) or .csv (a workbench "
                           "series CSV with its .json sidecar, or a plain CSV); docs/identification.md#log-formats",
                           file=file)
    if format not in FORMATS:
        raise ConfigError(f"unknown log format {format!r}; expected one of {', '.join(FORMATS)}", key="format")
    if format == "ulog":
        return read_ulog(path, ulog_mapping)
    return read_series_csv(path) if format == "series" else read_plain_csv(path)


# ============================================================================ checks
def _check_time(file: str, key: str, t: np.ndarray, *, uniform: bool) -> None:
    """t strictly increasing, and (``uniform``) every step within 1 % of the median."""
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if bad.size:
        i = int(bad[0])
        raise LogError(f"time not strictly increasing: sample {i + 1} at {t[i + 1]:.9g} s follows sample {i} "
                       f"at {t[i]:.9g} s", file=file, key=key)
    off = np.flatnonzero(np.abs(d - np.median(d)) > UNIFORM_TOLERANCE * np.median(d)) if uniform and d.size else []
    if len(off):
        i = off[0]
        raise LogError(f"time not uniform: the step from sample {i} ({t[i]:.9g} s) to {i + 1} is {d[i]:.6g} s, more "
                       f"than {UNIFORM_TOLERANCE:.0%} from the median step {np.median(d):.6g} s; resample it onto a "
                       "uniform grid", file=file, key=key)


def _check_finite(file: str, fields, hint: str = "") -> None:
    """Each of ``fields`` (key, times or None, values) finite; the error names the earliest bad one."""
    bad = [(i if t is None else t[i], key, i, t, int((~np.isfinite(v)).sum()))
           for key, t, v in fields for i in np.flatnonzero(~np.isfinite(v))[:1]]
    if bad:
        _, key, i, t, n = min(bad, key=lambda b: b[0])
        at = f"sample {i}" if t is None else f"t = {t[i]:.9g} s (sample {i})"
        raise LogError(f"{n} non-finite samples (NaN or inf), the first at {at}; expected finite numbers{hint}",
                       file=file, key=key)


def _check_length(file: str, key: str, t: np.ndarray) -> None:
    n, duration = int(t.size), float(t[-1] - t[0]) if t.size else 0.0
    if n < MIN_SAMPLES or duration < MIN_DURATION:
        raise LogError(f"too short: {n} samples over {duration:.6g} s; identification needs at least MIN_SAMPLES = "
                       f"{MIN_SAMPLES} samples and MIN_DURATION = {MIN_DURATION:g} s", file=file, key=key)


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
    """The header names (stripped) and the data as text cells (N, n_columns), empty cells NaN."""
    import pandas as pd

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            header = next(csv.reader(fh), [])
        try:
            df = pd.read_csv(path, header=None, skiprows=1, dtype=str, skipinitialspace=True, keep_default_na=False,
                             na_values=[""])
        except pd.errors.EmptyDataError:  # a header and no data, or nothing at all
            df = pd.DataFrame(np.empty((0, len(header)), dtype=object))
    except OSError as exc:
        raise LogError(f"cannot read the file: {exc.strerror or exc}", file=file) from None
    except (UnicodeDecodeError, csv.Error, pd.errors.ParserError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise LogError(f"not a CSV (expected a text file: a header line, then one line per sample): {first}",
                       file=file) from None
    if not header:
        raise LogError("not a CSV: the file is empty (expected a header line of column names, then one line per "
                       "sample)", file=file)
    if df.shape[1] != len(header):
        raise LogError(f"not a CSV of this header: the header has {len(header)} names, the lines {df.shape[1]} "
                       "fields", file=file)
    return [h.strip() for h in header], df.to_numpy(dtype=object)


def _numbers(file: str, key: str, cells: np.ndarray, factor: float = 1.0) -> np.ndarray:
    """A column of text cells as floats (an empty cell, "nan": NaN); text that is no number fails."""
    import pandas as pd

    values = pd.to_numeric(pd.Series(cells, dtype=object), errors="coerce").to_numpy(dtype=float)
    text = [i for i in np.flatnonzero(np.isnan(values) & ~pd.isna(pd.Series(cells, dtype=object)).to_numpy())
            if str(cells[i]).strip().lower().lstrip("+-") != "nan"]
    if text:
        raise LogError(f"not a number: {cells[text[0]]!r} in data line {text[0] + 1} (expected a number, or an "
                       "empty cell for a missing sample)", file=file, key=key)
    return values * factor


def _sidecar(path: Path) -> dict | None:
    """The series sidecar ``<name>.json`` if it exists and holds a ``"columns"`` list."""
    try:
        meta = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) and isinstance(meta.get("columns"), list) else None


def _csv_time(file: str, t: np.ndarray, dt: float | None = None) -> np.ndarray:
    """The column t checked (finite, strictly increasing, uniform) and taken on the grid
    ``t[0] + k dt`` (``dt`` default: end to end), each sample within 1 % of dt of it."""
    _check_finite(file, [("t", None, t)])
    _check_time(file, "t", t, uniform=True)
    if t.size < 2:
        return t
    dt = dt or (t[-1] - t[0]) / (t.size - 1)
    grid = t[0] + dt * np.arange(t.size)
    off = np.flatnonzero(np.abs(t - grid) > UNIFORM_TOLERANCE * dt)
    if off.size:
        i = int(off[0])
        raise LogError(f"time off the uniform grid of step {dt:.6g} s: sample {i} at {t[i]:.9g} s, expected "
                       f"{grid[i]:.9g} s (within {UNIFORM_TOLERANCE:.0%} of the step); resample it", file=file, key="t")
    return grid


def read_series_csv(path: _PathLike) -> FlightLog:
    """A workbench series CSV (:meth:`SimResult.to_csv`) and its sidecar as a log: outputs
    ``meas_x`` .. ``meas_r`` when present (what the sensors read), else the state ``x`` ..
    ``r``; inputs ``u_col`` .. ``u_ped``; the last row (empty per-step columns) dropped; times
    ``t[0] + k Ts every`` (the sidecar's). A diverged run (NaN after it) fails the NaN check."""
    file, p = str(path), Path(path)
    meta, side = _sidecar(p), p.with_suffix(".json").name
    if meta is None:
        raise LogError(f"no series sidecar: expected {side} beside it, a JSON object with a \"columns\" list "
                       "(SimResult.to_csv writes one)", file=file, key="columns")
    header, cells = _read_table(p, file)
    listed = [c.get("name") if isinstance(c, dict) else c for c in meta["columns"]]
    if listed != header:
        raise LogError(f"the sidecar {side} lists {len(listed)} columns that are not this CSV's header "
                       f"({len(header)} names): is it the sidecar of another run?", file=file, key="columns")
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
    every, ts = meta.get("every", 1), (meta.get("settings") or {}).get("sample_time")
    known = isinstance(ts, numbers.Real) and isinstance(every, numbers.Integral) and ts > 0 and every >= 1
    t = _csv_time(file, col["t"], float(ts) * int(every) if known else None)
    if known and every > 1:
        notes.append(f"every {every}th sample of the run (Ts = {ts:g} s): each input is the command held over "
                     f"[t_k, t_k + {ts:g} s) of the run, read every {ts * every:g} s")
    hint = (f" (the sidecar says the run diverged at t = {meta.get('divergence_time')} s: "
            f"{meta.get('divergence_reason')}; use the part before it)") if meta.get("diverged") else ""
    _check_finite(file, [(n, t, col[n]) for n in (*outs, *ins)], hint)
    return _finish(file, "series", "t", t, np.column_stack([col[n] for n in ins]),
                   np.column_stack([col[n] for n in outs]), notes)


_HEADER = re.compile(r"^(?P<name>[^\[\]]*?)\s*(?:\[(?P<unit>[^\[\]]*)\])?$")


def read_plain_csv(path: _PathLike) -> FlightLog:
    """A plain CSV: the columns :data:`PLAIN_COLUMNS` in any order, each optionally with one of
    its :data:`PLAIN_UNITS` in brackets (``phi [deg]``; none: SI); other columns ignored. Time
    uniform to 1 % of its step, taken on the grid ``t[0] + k dt``; conversions in the notes."""
    file = str(path)
    header, cells = _read_table(path, file)
    found: dict[str, tuple[int, str | None]] = {}
    for j, h in enumerate(header):
        m = _HEADER.match(h)
        if m and m["name"] in found:
            raise LogError(f"two columns named {m['name']} (headers {header[found[m['name']][0]]!r} and {h!r}); "
                           "expected one", file=file, key=m["name"])
        if m and m["name"] in PLAIN_UNITS:
            found[m["name"]] = (j, None if m["unit"] is None else m["unit"].strip())
    col, converted = {}, {}
    for name in PLAIN_COLUMNS:
        if name not in found:
            raise LogError(f"missing column (expected the columns {', '.join(PLAIN_COLUMNS)} in any order, each "
                           f"optionally with a unit in brackets as in 'phi [deg]'); the header has: "
                           f"{', '.join(header)}", file=file, key=name)
        j, unit = found[name]
        accepted = PLAIN_UNITS[name]
        unit = next(iter(accepted)) if unit is None else unit
        if unit not in accepted:
            raise LogError(f"unknown unit {unit!r}; accepted units of {name}: {', '.join(accepted)}", file=file,
                           key=name)
        col[name] = _numbers(file, name, cells[:, j], accepted[unit])
        if accepted[unit] != 1.0:
            converted.setdefault(unit, []).append(name)
    notes = ["plain CSV", *(f"converted from {unit} to SI: {', '.join(names)}" for unit, names in converted.items())]
    ignored = [h for j, h in enumerate(header) if j not in {v[0] for v in found.values()}]
    if ignored:
        notes.append(f"columns ignored: {', '.join(ignored)}")
    t = _csv_time(file, col["t"])
    _check_finite(file, [(n, t, col[n]) for n in (*OUTPUT_NAMES, *INPUT_NAMES)])
    return _finish(file, "plain", "t", t, np.column_stack([col[n] for n in INPUT_NAMES]),
                   np.column_stack([col[n] for n in OUTPUT_NAMES]), notes)


# ============================================================================ ULog
def _real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)


def _list(v, n: int, item) -> bool:
    return isinstance(v, list) and len(v) == n and all(item(x) for x in v)


_NAME = lambda v, n=0: isinstance(v, str) and v != ""  # noqa: E731
#: Mapping key -> (what it must be, the test of a value for a group of n signals).
_MAPPING_CHECKS = {
    "topic": ("a topic name", _NAME), "timestamp": ("a field name", _NAME),
    "instance": ("an integer >= 0", lambda v, n: isinstance(v, int) and not isinstance(v, bool) and v >= 0),
    "fields": ("a list of {n} field names ({signals})", lambda v, n: _list(v, n, _NAME)),
    "scale": ("a non-zero finite number or a list of {n} (rad per normalised unit)",
              lambda v, n: _list(v, n, _real) and 0 not in v),
    "offset": ("a finite number or a list of {n} (rad)", lambda v, n: _list(v, n, _real)),
}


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
    if isinstance(mapping, (str, PathLike)):
        import yaml

        file = str(mapping)
        try:
            mapping = yaml.safe_load(Path(mapping).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"cannot read the ULog mapping: {' '.join(str(exc).split())}", file=file) from None
    if mapping is not None and not isinstance(mapping, dict):
        raise ConfigError(f"expected a mapping {{group: {{key: value}}}}, found {mapping!r}", file=file)
    for group, entries in (mapping or {}).items():
        if group not in out:
            raise ConfigError(f"unknown group; expected one of {', '.join(out)}", file=file, key=str(group))
        if not isinstance(entries, dict):
            raise ConfigError(f"expected a mapping of keys, found {entries!r}", file=file, key=group)
        n = len(out[group]["fields"])
        for k, v in entries.items():
            if k not in out[group]:
                raise ConfigError(f"unknown key; expected one of {', '.join(out[group])}", file=file,
                                  key=f"{group}.{k}")
            v = [v] * n if k in ("scale", "offset") and _real(v) else v
            what, ok = _MAPPING_CHECKS[k]
            if not ok(v, n):
                raise ConfigError(f"expected {what.format(n=n, signals=', '.join(_SIGNALS[group]))}, found "
                                  f"{entries[k]!r}", file=file, key=f"{group}.{k}")
            out[group][k] = [float(x) for x in v] if k in ("scale", "offset") else v
    return out


def _open_ulog(path: _PathLike, file: str, topics):
    """pyulog's ULog of the file (only ``topics``, or all if None) and what pyulog printed
    (its corruption warnings); any failure is a LogError."""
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


def _topic_data(ulog, path, file: str, g: dict) -> tuple[np.ndarray, np.ndarray]:
    """The group's timestamps (us, float) and fields (n, k) from its topic instance."""
    found = [d for d in ulog.data_list if d.name == g["topic"] and d.multi_id == g["instance"]]
    if not found:
        every = _open_ulog(path, file, None)[0].data_list
        have = sorted({d.name + (f" (instance {d.multi_id})" if d.multi_id else "") for d in every})
        raise LogError(f"topic {g['topic']} (instance {g['instance']}) is not in the log; it has: "
                       f"{', '.join(have) or 'no data'}", file=file, key=f"{g['topic']}.{g['fields'][0]}")
    ds = found[0]
    for name in (g["timestamp"], *g["fields"]):
        if name not in ds.data:
            raise LogError(f"no field {name} in topic {ds.name}; it has: {', '.join(ds.data)}", file=file,
                           key=f"{ds.name}.{name}")
    return (np.asarray(ds.data[g["timestamp"]], dtype=np.float64),
            np.column_stack([np.asarray(ds.data[f], dtype=np.float64) for f in g["fields"]]))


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

    Timestamps are in us; times stay the log's, in s. The grid is uniform at the median step
    of the input topic, from its first sample in the span all topics cover to its end: inputs
    held (the latest sample at or before), outputs linearly interpolated, the quaternion made
    Z-Y-X Euler angles first and psi unwrapped before interpolating (kept unwrapped)."""
    file = str(path)
    m = ulog_mapping(mapping)
    ulog, printed = _open_ulog(path, file, sorted({g["topic"] for g in m.values()}))
    raw = {name: _topic_data(ulog, path, file, g) for name, g in m.items()}
    tkey = {name: f"{g['topic']}.{g['timestamp']}" for name, g in m.items()}
    for name, (ts, _) in raw.items():
        _check_time(file, tkey[name], ts * 1e-6, uniform=False)
    if raw["inputs"][0].size < 2:
        _check_length(file, tkey["inputs"], raw["inputs"][0] * 1e-6)
    start, end = max(ts[0] for ts, _ in raw.values()), min(ts[-1] for ts, _ in raw.values())
    if end <= start:
        spans = "; ".join(f"{m[n]['topic']} {ts[0] * 1e-6:.6g} .. {ts[-1] * 1e-6:.6g} s" for n, (ts, _) in raw.items())
        raise LogError(f"the topics do not overlap in time (expected a common span): {spans}", file=file,
                       key=tkey[max(raw, key=lambda n: raw[n][0][0])])
    for name, (ts, v) in raw.items():  # the samples used: those in and around the span
        lo, hi = max(np.searchsorted(ts, start, "right") - 1, 0), np.searchsorted(ts, end, "left") + 1
        _check_finite(file, [(f"{m[name]['topic']}.{f}", ts[lo:hi] * 1e-6, v[lo:hi, i])
                             for i, f in enumerate(m[name]["fields"])])
        raw[name] = (ts[lo:hi], v[lo:hi])
    ts_q, q = raw["attitude"]
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > 0.01)
    if bad.size:
        raise LogError(f"expected a unit quaternion (w, x, y, z), found the norm {norm[bad[0]]:.6g} at t = "
                       f"{ts_q[bad[0]] * 1e-6:.9g} s ({bad.size} samples off by more than 1 %)", file=file,
                       key=f"{m['attitude']['topic']}.{m['attitude']['fields'][0]}")
    euler = euler_from_quaternion(q / norm[:, None])
    euler[:, 2] = np.unwrap(euler[:, 2])
    raw["attitude"] = (ts_q, euler)
    ts_in, g_in = raw["inputs"][0], m["inputs"]
    dt = float(np.median(np.diff(ts_in)))
    t0 = ts_in[np.searchsorted(ts_in, start, "left")]
    grid = t0 + dt * np.arange(int(np.floor((end - t0) / dt)) + 1)
    held = np.searchsorted(ts_in, grid, "right") - 1
    u = np.asarray(g_in["offset"]) + np.asarray(g_in["scale"]) * raw["inputs"][1][held]
    y = np.column_stack([np.interp(grid, raw[n][0], raw[n][1][:, i])
                         for n in ("position", "velocity", "attitude", "rates") for i in range(3)])
    default = all(g_in[k] == DEFAULT_ULOG_MAPPING["inputs"][k] for k in ("scale", "offset"))
    notes = [
        "PX4 ULog; times are the log's (s since the autopilot's boot); topic instances: "
        + ", ".join(sorted({f"{g['topic']} {g['instance']}" for g in m.values()})),
        f"inputs from {g_in['topic']}.{', '.join(g_in['fields'])}: rad = offset {g_in['offset']} + scale "
        f"{g_in['scale']} x normalised" + (" (the DEFAULT scale and offset, an assumed servo travel: set your "
                                            "helicopter's in the ULog mapping)" if default else ""),
        f"resampled onto a uniform grid of dt = {dt * 1e-6:.6g} s (the median step of {g_in['topic']}) over "
        f"{grid[0] * 1e-6:.6g} .. {grid[-1] * 1e-6:.6g} s, the span every topic covers: inputs held (the latest "
        "sample at or before each time), outputs linearly interpolated",
        "attitude: quaternion to Z-Y-X Euler angles, psi unwrapped before interpolating (kept unwrapped)",
    ]
    if ulog.file_corruption or printed:
        notes.append("pyulog found corrupt data and skipped it" + (f": {printed.splitlines()[0]}" if printed else ""))
    return _finish(file, "ulog", tkey["inputs"], grid * 1e-6, u, y, notes)
