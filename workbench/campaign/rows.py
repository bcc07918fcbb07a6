"""The rows of ``samples.csv``: one per sample and design, written as they arrive.

Rows (one per sample and design) are appended to ``DIR/samples.csv`` as they arrive; a
campaign that is stopped and started again with the same ``DIR`` runs only the missing
rows (a partly written last line is dropped), and at the end the file is rewritten sorted
by sample and design, so it is the same file whatever the execution.

Three kinds of row: a run that produced a result (``diverged`` 0), a run that diverged or
a sample whose perturbed airframe is invalid (``diverged`` 1, with the reason), and a run
that could not be made (``failure`` holds the worker and the cause: no compiler, a full
disk, a lost worker; no metric is set). A *failed* row is not a result: a resumed
campaign runs it again, and no statistic reads it.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import signals as sig
from ..errors import ConfigError
from ..simulation.metrics import ACTUATION_FIELDS
from .sampling import Sample

__all__ = [
    "RESULTS",
    "ROW_FIELDS",
    "RowWriter",
    "failed_row",
    "infrastructure_row",
    "is_failed",
    "read_rows",
    "realism_text",
    "sample_row",
    "unique_rows",
    "write_sorted",
]


#: The actuation columns (docs/actuation.md): per command (``rms_rate_col``, ...) every
#: index of :data:`workbench.simulation.metrics.ACTUATION_FIELDS` but the cut-off, the verdict
#: and its detail. Empty in failed and infrastructure rows.
ACTUATION_ROW_FIELDS = (*(f"{name}_{c}" for name in ACTUATION_FIELDS if name != "high_frequency_cutoff"
                          for c in sig.COMMAND.names), "actuation", "actuation_detail")
#: Columns of ``samples.csv``.
ROW_FIELDS = (
    "sample", "design", "rms_position_error", "rms_position_error_window", "max_position_error",
    "rms_yaw_error", "rms_control_total", "chattering_total", "diverged", "divergence_time",
    "divergence_reason", "wind_seed", "mass_factor", "failure", *ACTUATION_ROW_FIELDS, "realism",
)
#: The columns of files written before the ``realism`` column (read as rows without it).
_ACTUATION_FIELDS = ROW_FIELDS[: ROW_FIELDS.index("realism")]
#: The columns of files written before the actuation columns (read as rows without them).
_FAILURE_FIELDS = ROW_FIELDS[: ROW_FIELDS.index("failure") + 1]
#: The columns of files written before the ``failure`` column (read as rows without one).
_OLD_FIELDS = _FAILURE_FIELDS[:-1]
#: Headers of earlier versions that are read (and rewritten with every column on resume).
_EARLIER_FIELDS = (_ACTUATION_FIELDS, _FAILURE_FIELDS, _OLD_FIELDS)


RESULTS = "samples.csv"


def sample_row(sample: Sample, design: str, metrics) -> dict:
    """The row of one sample flown by one design: its :class:`~workbench.simulation.Metrics`
    and the sample's wind seed, mass factor and realism draws (:data:`ROW_FIELDS`)."""
    m = metrics
    return {
        "sample": sample.id,
        "design": design,
        "rms_position_error": m.rms_position_error,
        "rms_position_error_window": m.rms_position_error_window,
        "max_position_error": m.max_position_error,
        "rms_yaw_error": m.rms_yaw_error,
        "rms_control_total": m.rms_control_total,
        "chattering_total": m.chattering_total,
        "diverged": bool(m.diverged),
        "divergence_time": m.divergence_time,
        "divergence_reason": m.divergence_reason or "",
        "wind_seed": sample.wind_seed,
        "mass_factor": sample.factors["mass"],
        "failure": "",
        **{k: getattr(m, k) for k in ACTUATION_ROW_FIELDS},
        "realism": realism_text(sample),
    }


def realism_text(sample: Sample) -> str:
    """The sample's realism draws (:attr:`Sample.realism`) as compact JSON, one line (the
    ``realism`` column; floats as the shortest text that reads back to the same double);
    empty for a campaign without ``montecarlo.realism``."""
    realism = getattr(sample, "realism", None)  # a sample-like record without draws: none
    if not realism:
        return ""
    return json.dumps(realism, separators=(",", ":"), sort_keys=True)


def failed_row(sample_id: int, design: str, reason: str) -> dict:
    """The row of a sample that produced no result (``reason`` says why); no metric is set."""
    row = {k: None for k in ROW_FIELDS}
    row.update(sample=sample_id, design=design, diverged=True, divergence_time=0.0, divergence_reason=reason,
               failure="")
    return row


def infrastructure_row(sample_id: int, design: str, cause: str) -> dict:
    """The row of a run that could not be made (no compiler, full disk, lost worker):
    ``failure`` is ``cause`` on one line, ``diverged`` and every metric are empty."""
    row = {k: None for k in ROW_FIELDS}
    cause = " | ".join(line.strip() for line in str(cause).splitlines() if line.strip()) or "unknown cause"
    row.update(sample=sample_id, design=design, divergence_reason="", failure=cause)
    return row


def is_failed(row: dict) -> bool:
    """True for a row of a run that could not be made (:func:`infrastructure_row`)."""
    return bool(row.get("failure"))


# ============================================================================== results file
def _format(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # shortest string that reads back to the same double
    return str(v)


_FLOATS = ("rms_position_error", "rms_position_error_window", "max_position_error", "rms_yaw_error",
           "rms_control_total", "chattering_total", "divergence_time", "mass_factor", *ACTUATION_ROW_FIELDS[:-2])
_TEXTS = (*ACTUATION_ROW_FIELDS[-2:], "realism")


def _parse(row: dict, path: Path, line: int) -> dict:
    """One line of the file as a row; ConfigError naming the file, the line and the field otherwise."""
    out = dict(row)
    out.setdefault("failure", "")
    for k in _TEXTS:  # the verdict and its detail: nothing in a failed row, or in a file of before them
        out[k] = row.get(k) or None

    def bad(field: str, expected: str):
        return ConfigError(f"expected {expected}, found {row.get(field)!r:.40}", file=str(path), key=f"line {line}: {field}")

    try:
        out["sample"] = int(row["sample"])
    except ValueError:
        raise bad("sample", "a sample id (an integer >= 0)") from None
    if out["sample"] < 0:
        raise bad("sample", "a sample id (an integer >= 0)")
    if not row["design"]:
        raise bad("design", "a design name")
    for k in _FLOATS:
        try:
            out[k] = float(row[k]) if row.get(k) not in (None, "") else None
        except ValueError:
            raise bad(k, "a number or nothing") from None
    try:
        out["wind_seed"] = int(row["wind_seed"]) if row.get("wind_seed") not in (None, "") else None
    except ValueError:
        raise bad("wind_seed", "an integer seed or nothing") from None
    if out["failure"]:
        if row["diverged"] != "":
            raise bad("diverged", "nothing in a failed row (a run that could not be made)")
        out["diverged"] = None
    elif row["diverged"] in ("0", "1"):
        out["diverged"] = row["diverged"] == "1"
    else:
        raise bad("diverged", "0 or 1")
    return out


def read_rows(path: Path) -> list[dict]:
    """Complete rows of a results file; a partly written last line is dropped (and cut).

    Raises
    ------
    ConfigError
        The file is not UTF-8 text, has other columns, or a line holds a field that does
        not read back (the message names the file, the line and the field).
    """
    if not path.exists():
        return []
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the campaign rows: {exc.strerror or exc}", file=str(path)) from exc
    keep = raw[: raw.rfind(b"\n") + 1] if raw else b""
    try:
        text = keep.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = keep[: exc.start].count(b"\n") + 1
        raise ConfigError(f"line {line}: expected UTF-8 text of campaign rows, found the byte 0x{keep[exc.start]:02x}",
                          file=str(path)) from None
    if "\0" in text:
        line = text[: text.index("\0")].count("\n") + 1
        raise ConfigError(f"line {line}: expected text of campaign rows, found a NUL byte", file=str(path))
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        if reader.fieldnames is None:
            return []
        if tuple(reader.fieldnames) not in (ROW_FIELDS, *_EARLIER_FIELDS):
            raise ConfigError(f"line 1: expected the columns {', '.join(ROW_FIELDS)}, found {', '.join(reader.fieldnames):.200}",
                              file=str(path))
        rows = []
        for r in reader:
            if len(r) != len(reader.fieldnames) or None in r.values():
                raise ConfigError(f"line {reader.line_num}: expected {len(reader.fieldnames)} fields, found another number",
                                  file=str(path))
            rows.append(_parse(r, path, reader.line_num))
    except csv.Error as exc:
        raise ConfigError(f"line {reader.line_num}: expected CSV rows, found {exc}", file=str(path)) from None
    if len(keep) != len(raw):  # only once the rest reads back: a refused file is left as it was
        with path.open("r+b") as fh:
            fh.truncate(len(keep))
    return rows


class RowWriter:
    """Appends rows, each batch flushed and synced to disk (an interrupted campaign keeps
    what it ran: a task's rows arrive together and are written together)."""

    def __init__(self, path: Path):
        new = not path.exists() or path.stat().st_size == 0
        if not new:
            with path.open(encoding="utf-8", newline="") as fh:
                header = next(csv.reader(fh), None)
            if header is not None and tuple(header) in _EARLIER_FIELDS:  # a file of before the failure or actuation columns
                write_sorted(path, read_rows(path), ())
        self._fh = path.open("a", newline="", encoding="utf-8")
        self._w = csv.writer(self._fh)
        if new:
            self._w.writerow(ROW_FIELDS)
            self._fh.flush()

    def write(self, row: dict) -> None:
        self.write_rows([row])

    def write_rows(self, rows) -> None:
        """Append ``rows`` (dicts of ROW_FIELDS), then one flush and one fsync (a few ms
        each on a disk: once per task, not once per row)."""
        rows = list(rows)
        if not rows:
            return
        self._w.writerows([_format(r[k]) for k in ROW_FIELDS] for r in rows)
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def write_sorted(path: Path, rows: list[dict], order: Sequence[str]) -> None:
    """Rewrite ``path`` with ``rows`` sorted by sample, then by design in ``order``
    (through a temporary file and an atomic rename)."""
    rank = {n: i for i, n in enumerate(order)}
    rows = sorted(rows, key=lambda r: (r["sample"], rank.get(r["design"], len(rank))))
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(ROW_FIELDS)
        for r in rows:
            w.writerow([_format(r.get(k)) for k in ROW_FIELDS])  # rows of an earlier file lack the newer columns
    os.replace(tmp, path)


def unique_rows(rows: list[dict]) -> list[dict]:
    """The first row of each (sample, design), a result preferred to a failed row (a run
    made again after a failure replaces it)."""
    first: dict[tuple, dict] = {}
    for r in rows:
        key = (r["sample"], r["design"])
        if key not in first or (is_failed(first[key]) and not is_failed(r)):
            first[key] = r
    return list(first.values())
