"""What ``workbench identify`` writes: the identified airframe file and ``identify.json``.

* :func:`write_airframe`: the estimated :class:`~workbench.model.airframe.Airframe` as a YAML
  file that :func:`~workbench.model.airframe.load_airframe` reads, laid out like the airframe
  files of ``models/`` (docs/files.md#airframe-file): a comment block on top (identified from
  which logs, when, with which settings, the noise level of each output, the warnings), the
  keys in the schema's order, matrices as rows ``- [a, b, c]``. Every estimated number ends
  with ``# estimated; 95 % CI [lower, upper]; initial X; unit`` (``# not determined: why; ...``
  for one with a warning); a matrix row holding an estimate is written over several lines
  (one entry per line, still one flow sequence ``[a, b, c]``) so that each entry has its
  comment. Numbers are written with :func:`repr` (they read back bit for bit); the numbers
  that were not free keep the initial airframe's values, and its other sections
  (``actuator_limits``, ``actuators``) are written as plain YAML.
* :func:`write_results_json`: the same as data (:func:`results_dict`): the parameters with
  their intervals, the correlation matrix, the noise levels, the validation's VAF and RMS per
  output, the warnings, the timing and the settings. Logs are named by file name only, never
  by a machine's path; the JSON is strict (a non-finite number is ``null``).

Both files are written through a temporary name and :func:`os.replace`: a reader sees the old
file or the new one, never half of one.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import re
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .. import __version__
from ..config import parse_yaml, write_text_atomic
from ..errors import IdentificationError
from ..model.airframe import airframe_from_dict
from .log import OUTPUT_NAMES
from .parameters import KEY_PATHS
from .run import IdentificationResult

__all__ = ["EXCITATION_VARIANCE", "airframe_text", "excitation", "file_name", "free_text", "log_parts", "results_dict",
           "warning_of", "write_airframe", "write_results_json", "yaml_float"]

#: An output counts as excited in the validation data when its variance there is at least
#: this many noise variances sigma^2 of the fit; below it the output did not move beyond its
#: noise, and its VAF says nothing about the model.
EXCITATION_VARIANCE = 4.0

_OUTPUT_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s")
_COLUMN = 32  # end-of-line comments start after this column, as in models/jiang2019.yaml
_SEPARATOR = re.compile(r"[/\\]")
_SECTION_COMMENTS = {
    "inertia": "kg m^2; Eq. (5): J = [[Jxx, 0, -Jxz], [0, Jyy, 0], [-Jxz, 0, Jzz]]",
    "thrust": "T_m = m (g - Z_w w - Z_col delta_col), after Eq. (11)",
    "rotor": "M_b = J (A omega + B u_c), Eq. (9)",
    "omega_coefficient": "A, 1/s",
    "control_matrix": "B, 1/s^2, columns u_c = [col, lon, lat, ped]",
    "flapping": "Eq. (38)",
}


# --------------------------------------------------------------------------- shared pieces


def file_name(label: str | None) -> str:
    """What a written record names a file by: the part of ``label`` after its last ``/`` or
    ``\\`` (``/a/b/log.csv (validation)`` -> ``log.csv (validation)``), never a machine's path."""
    if label is None:
        return "-"
    return _SEPARATOR.split(str(label))[-1]


def yaml_float(value: float) -> str:
    """A finite float as YAML that reads back as the same float: its :func:`repr`, with ``.0``
    before a bare exponent (YAML 1.1 reads ``1e-05`` as a string, ``1.0e-05`` as a number)."""
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"an airframe number must be finite, found {x!r}")
    text = repr(x)
    if "e" in text and "." not in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


def warning_of(result: IdentificationResult, i: int) -> str | None:
    """The warning of free parameter ``i`` without its key (``its 95 % interval is ...``), or
    None for a determined one."""
    if bool(result.uncertainty.determined[i]):
        return None
    prefix = f"{result.free[i].key} is "
    for w in result.uncertainty.warnings:
        if w.startswith(prefix) and " by these logs: " in w:
            return w.split(" by these logs: ", 1)[1]
    return "the data do not determine it"


def excitation(result: IdentificationResult) -> np.ndarray | None:
    """Per output, its variance over the validation windows in units of its noise variance
    sigma^2 (an output with less than :data:`EXCITATION_VARIANCE` was not excited); None
    without validation."""
    v = result.validation
    if v is None:
        return None
    measured = np.vstack(v.measured)
    return np.var(measured, axis=0) / np.square(np.asarray(result.sigma, dtype=float))


def log_parts(result: IdentificationResult) -> list[dict[str, Any]]:
    """The data used, one dict per part of a log: ``name`` (file name only), ``part`` ("fit"
    or "validation"), ``samples``, ``duration`` (s), ``sample_time`` (s), ``start`` (s)."""
    rows = []
    for part, logs in (("fit", result.fit_logs), ("validation", result.validation_logs)):
        for lg in logs:
            rows.append(dict(name=file_name(lg.source.removesuffix(" (validation)")), part=part,
                             samples=lg.n_samples, duration=lg.duration, sample_time=lg.sample_time,
                             start=float(lg.t[0])))
    return rows


def _now(generated: str | None) -> str:
    return generated or _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def _settings(result: IdentificationResult) -> dict[str, Any]:
    s = dataclasses.asdict(result.settings)
    s["free"] = None if s["free"] is None else list(s["free"])
    return s


# --------------------------------------------------------------------------- the airframe file


def _interval(result: IdentificationResult, i: int) -> str:
    u = result.uncertainty
    return f"{100 * u.level:g} % CI [{float(u.lower[i])!r}, {float(u.upper[i])!r}]"


def _number_comments(result: IdentificationResult) -> dict[str, str]:
    """key path -> the end-of-line comment of each estimated number."""
    out = {}
    for i, f in enumerate(result.free):
        tail = f"{_interval(result, i)}; initial {float(result.initial[i])!r}; {f.unit}"
        why = warning_of(result, i)
        if why is None:
            out[f.key] = f"estimated; {tail}"
        else:
            reason = why.split(". Excite it with")[0].rstrip(".")
            out[f.key] = f"not determined: {reason}; {tail}"
    return out


def _line(indent: int, text: str, comment: str | None) -> str:
    left = " " * indent + text
    return left if comment is None else f"{left:<{_COLUMN}} # {comment}"


def _not_free(unit: str) -> str:
    return f"{unit}; not free: the initial airframe's value"


def free_text(result: IdentificationResult) -> str:
    """The free keys, a matrix whose every entry is free named once (``rotor.control_matrix (12)``)."""
    keys = [f.key for f in result.free]
    out = []
    for k in keys:
        group = k.split("[")[0]
        if "[" in k:
            members = [x for x in KEY_PATHS if x.startswith(group + "[")]
            if all(m in keys for m in members):
                if f"{group} ({len(members)})" not in out:
                    out.append(f"{group} ({len(members)})")
                continue
        out.append(k)
    return ", ".join(out)


def _by_output(values: list[str]) -> list[str]:
    """Per-output texts, three to a line (position, velocity, angles, rates)."""
    return ["  " + ", ".join(values[k:k + 3]) for k in range(0, len(values), 3)]


def _header(result: IdentificationResult, generated: str) -> list[str]:
    s = result.settings
    initial = result.initial_airframe
    level = f"{100 * result.uncertainty.level:g} %"
    text = [
        f"Airframe identified by workbench identify {__version__} on {generated}: a grey-box output-error fit "
        f"of the model of Jiang, Lin & Song (2019), Eqs. (1)-(11) and (38), to flight logs.",
        f"Initial airframe: {initial.name} ({file_name(initial.source)}); this file has its structure and "
        f"its numbers, the {len(result.free)} free ones replaced by their estimates.",
        "Logs: " + "; ".join(f"{p['name']} ({p['part']}: {p['samples']} samples, {p['duration']:g} s at dt = "
                            f"{p['sample_time']:g} s)" for p in log_parts(result)) + ".",
        f"Settings: validation fraction {s.validation:g}, shooting interval {s.interval:g} s, substeps "
        f"{s.substeps}, validation window {s.window:g} s, confidence level {s.level:g}, workers {s.workers}, "
        f"max_iter {s.max_iter}; free ({'the default' if s.free is None else 'as given'}): {free_text(result)}.",
        f"Fit: {result.passes} pass(es) of the output-error fit (the noise levels re-estimated between "
        f"them), {result.iterations} IPOPT iterations, cost {float(result.cost):.6g}; {level} intervals from "
        "the Fisher information (normal approximation).",
    ]
    lines = []
    for paragraph in text:
        lines += textwrap.wrap(paragraph, 98, subsequent_indent="  ")
    lines.append("Noise sigma per output (RMS residual of the fit):")
    lines += _by_output([f"{n} {float(v):.4g} {u}" for n, v, u in zip(OUTPUT_NAMES, result.sigma, _OUTPUT_UNITS)])
    if result.validation is not None:
        ratio = excitation(result)
        lines.append(f"Validation VAF per output ({len(result.validation.t)} window(s) of "
                     f"{result.validation.window:g} s):")
        lines += _by_output([f"{n} {float(v):.1f} %" + ("" if r >= EXCITATION_VARIANCE else " (not excited)")
                             for n, v, r in zip(OUTPUT_NAMES, result.validation.vaf, ratio)])
        if np.any(ratio < EXCITATION_VARIANCE):
            lines.append(f"  (not excited in the validation data: its variance there is below "
                         f"{EXCITATION_VARIANCE:g} sigma^2, so its VAF says nothing of the model)")
    else:
        lines.append("No validation (validation fraction 0).")
    warnings = result.uncertainty.warnings
    lines.append(f"Warnings: {len(warnings)} parameter(s) not determined by these logs:" if warnings
                 else "Warnings: none; every free parameter is determined by these logs.")
    for w in warnings:
        lines += textwrap.wrap(w, 98, initial_indent="- ", subsequent_indent="  ")
    lines += textwrap.wrap(
        f"Each estimated number ends with '# estimated; {level} CI [lower, upper]; initial X; unit' (or "
        "'# not determined: why; ...'); the others are the initial airframe's. Format and validation: "
        "docs/files.md#airframe-file.", 98)
    return ["# " + ln for ln in lines]


def _matrix(name: str, symbol: str, rows, unit: str, comments: dict[str, str]) -> list[str]:
    lines = [_line(2, f"{name}:", _SECTION_COMMENTS[name])]
    for i, row in enumerate(rows):
        keys = [f"rotor.{name}[{i}][{j}]" for j in range(len(row))]
        if not any(k in comments for k in keys):
            text = "- [" + ", ".join(yaml_float(v) for v in row) + "]"
            lines.append(_line(4, text, _not_free(unit) + f" (row {i})"))
            continue
        for j, (v, k) in enumerate(zip(row, keys)):
            lead = "- [" if j == 0 else "   "
            end = "]" if j == len(row) - 1 else ","
            comment = comments.get(k, _not_free(unit))
            lines.append(_line(4, f"{lead}{yaml_float(v)}{end}", f"{comment} ({symbol}[{i}][{j}])"))
    return lines


def airframe_text(result: IdentificationResult, *, generated: str | None = None) -> str:
    """The identified airframe file's text (module docstring); ``generated`` is its date
    (default now, UTC)."""
    data = result.airframe.to_dict()
    comments = _number_comments(result)
    lines = _header(result, _now(generated))
    lines.append(f"name: {data['name']}")
    if data.get("description") is not None:
        lines.append(f"description: {json.dumps(data['description'], ensure_ascii=False)}")
    lines.append("")

    def scalar(indent, key, path, value):
        unit = "m/s^2" if path == "gravity" else KEY_PATHS[path][1]
        lines.append(_line(indent, f"{key}: {yaml_float(value)}", comments.get(path, _not_free(unit))))

    for key, value in data.items():
        if key in ("name", "description"):
            continue
        if key in ("mass", "gravity"):
            scalar(0, key, key, value)
            if key == "gravity":
                lines.append("")
        elif key in ("inertia", "thrust", "flapping"):
            lines.append(_line(0, f"{key}:", _SECTION_COMMENTS[key]))
            for sub, v in value.items():
                scalar(2, sub, f"{key}.{sub}", v)
            lines.append("")
        elif key == "rotor":
            lines.append(_line(0, "rotor:", _SECTION_COMMENTS["rotor"]))
            lines += _matrix("omega_coefficient", "A", value["omega_coefficient"], "1/s", comments)
            lines += _matrix("control_matrix", "B", value["control_matrix"], "1/s^2", comments)
            lines.append("")
        else:  # actuator_limits, actuators: the initial airframe's, as plain YAML
            lines.append(yaml.safe_dump({key: value}, sort_keys=False, default_flow_style=None).rstrip("\n"))
            lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


def write_airframe(result: IdentificationResult, path: str | os.PathLike, *, generated: str | None = None) -> Path:
    """Write the identified airframe (:func:`airframe_text`) to ``path``, atomically.

    The text is read back through the airframe loader's own parser and schema before it is
    written: the file holds exactly ``result.airframe``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        When the file cannot be written.
    IdentificationError
        When the text would not read back as ``result.airframe`` (a bug, never a user's error).
    """
    text = airframe_text(result, generated=generated)
    back = airframe_from_dict(parse_yaml(text, str(path)), source=str(path))
    if back != result.airframe:
        raise IdentificationError("the identified airframe file does not read back as the estimated airframe")
    return write_text_atomic(path, text)


# --------------------------------------------------------------------------- identify.json


def _finite(value: Any) -> Any:
    """``value`` with numpy types made plain and every non-finite float made None."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def results_dict(result: IdentificationResult, *, generated: str | None = None) -> dict[str, Any]:
    """What ``identify.json`` holds (module docstring), as plain data; strict-JSON ready."""
    params = []
    for i, (row, f) in enumerate(zip(result.rows(), result.free)):
        params.append({**row, "name": f.name, "excited_by": f.excited_by, "warning": warning_of(result, i)})
    v = result.validation
    validation = None
    if v is not None:
        ratio = excitation(result)
        validation = {
            "window": v.window,
            "windows": [{"source": file_name(src), "samples": int(len(t)), "start": float(t[0]), "end": float(t[-1])}
                        for src, t in zip(v.sources, v.t)],
            "outputs": {n: {"vaf": v.vaf[j], "rms": v.rms[j], "variance_over_sigma2": ratio[j],
                            "excited": bool(ratio[j] >= EXCITATION_VARIANCE)} for j, n in enumerate(OUTPUT_NAMES)},
        }
    data = {
        "format": "workbench identify",
        "version": __version__,
        "generated": _now(generated),
        "airframe": {"initial": result.initial_airframe.name, "initial_source": file_name(result.initial_airframe.source),
                     "identified": result.airframe.name},
        "logs": log_parts(result),
        "settings": _settings(result),
        "level": result.uncertainty.level,
        "parameters": params,
        "correlation": {"keys": [f.key for f in result.free], "matrix": result.uncertainty.correlation},
        "sigma": {n: result.sigma[j] for j, n in enumerate(OUTPUT_NAMES)},
        "units": dict(zip(OUTPUT_NAMES, _OUTPUT_UNITS)),
        "validation": validation,
        "warnings": list(result.uncertainty.warnings),
        "fit": {"passes": result.passes, "iterations": result.iterations, "cost": result.cost},
        "timing": dict(result.timing),
    }
    return _finite(data)


def write_results_json(result: IdentificationResult, path: str | os.PathLike, *,
                       generated: str | None = None) -> Path:
    """Write ``identify.json`` (:func:`results_dict`) to ``path``, atomically; returns ``path``.

    Raises
    ------
    ConfigError
        When the file cannot be written.
    """
    text = json.dumps(results_dict(result, generated=generated), indent=1, allow_nan=False) + "\n"
    return write_text_atomic(path, text)
