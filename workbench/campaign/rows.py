"""The rows of ``samples.csv``: one per sample and design, written as they arrive.

Rows (one per sample and design) are appended to ``DIR/samples.csv`` as they arrive; a
campaign that is stopped and started again with the same ``DIR`` runs only the missing
rows (a partly written last line is dropped), and at the end the file is rewritten sorted
by sample and design, so it is the same file whatever the execution.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .sampling import Sample

__all__ = [
    "RESULTS",
    "ROW_FIELDS",
    "RowWriter",
    "failed_row",
    "read_rows",
    "sample_row",
    "unique_rows",
    "write_sorted",
]


#: Columns of ``samples.csv``.
ROW_FIELDS = (
    "sample", "design", "rms_position_error", "rms_position_error_window", "max_position_error",
    "rms_yaw_error", "rms_control_total", "chattering_total", "diverged", "divergence_time",
    "divergence_reason", "wind_seed", "mass_factor",
)


RESULTS = "samples.csv"


def sample_row(sample: Sample, design: str, metrics) -> dict:
    """The row of one sample flown by one design: its :class:`~workbench.simulation.Metrics`
    and the sample's wind seed and mass factor (:data:`ROW_FIELDS`)."""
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
    }


def failed_row(sample_id: int, design: str, reason: str) -> dict:
    """The row of a sample that produced no result (``reason`` says why); no metric is set."""
    row = {k: None for k in ROW_FIELDS}
    row.update(sample=sample_id, design=design, diverged=True, divergence_time=0.0, divergence_reason=reason)
    return row


# ============================================================================== results file
def _format(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # shortest string that reads back to the same double
    return str(v)


def _parse(row: dict) -> dict:
    out = dict(row)
    out["sample"] = int(row["sample"])
    for k in ("rms_position_error", "rms_position_error_window", "max_position_error", "rms_yaw_error",
              "rms_control_total", "chattering_total", "divergence_time", "mass_factor"):
        out[k] = float(row[k]) if row.get(k) not in (None, "") else None
    out["wind_seed"] = int(row["wind_seed"]) if row.get("wind_seed") not in (None, "") else None
    out["diverged"] = row["diverged"] == "1"
    return out


def read_rows(path: Path) -> list[dict]:
    """Complete rows of a results file; a partly written last line is dropped (and cut)."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    keep = raw[: raw.rfind(b"\n") + 1] if raw else b""
    if len(keep) != len(raw):
        with path.open("r+b") as fh:
            fh.truncate(len(keep))
    text = keep.decode("utf-8")
    reader = csv.DictReader(text.splitlines())
    if reader.fieldnames is None:
        return []
    if tuple(reader.fieldnames) != ROW_FIELDS:
        raise ConfigError(f"expected the columns {', '.join(ROW_FIELDS)}, found {', '.join(reader.fieldnames)}", file=str(path))
    return [_parse(r) for r in reader if len(r) == len(ROW_FIELDS) and None not in r.values()]


class RowWriter:
    """Appends rows and flushes each one (an interrupted campaign keeps what it ran)."""

    def __init__(self, path: Path):
        new = not path.exists() or path.stat().st_size == 0
        self._fh = path.open("a", newline="", encoding="utf-8")
        self._w = csv.writer(self._fh)
        if new:
            self._w.writerow(ROW_FIELDS)
            self._fh.flush()

    def write(self, row: dict) -> None:
        self._w.writerow([_format(row[k]) for k in ROW_FIELDS])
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
            w.writerow([_format(r[k]) for k in ROW_FIELDS])
    os.replace(tmp, path)


def unique_rows(rows: list[dict]) -> list[dict]:
    """The first row of each (sample, design)."""
    seen, out = set(), []
    for r in rows:
        key = (r["sample"], r["design"])
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out
