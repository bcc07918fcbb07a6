"""What ``workbench identify`` writes: the identified airframe file, identify.json and the HTML report.

Sources, per test:

* the airframe file: the loader of the workbench (``load_airframe``: its strict YAML parser and
  schema) and the layout of the repository's airframe files (``models/jiang2019.yaml``,
  ``models/jiang2019_servos.yaml``, ``tests/data/coupled.yaml``: comment block, key order,
  matrices as rows ``- [a, b, c]``); the estimated numbers are the ``IdentificationResult``'s
  (``estimate``, ``uncertainty.lower`` / ``upper``, ``initial``), the non-free numbers and the
  other sections those initial files' own, read here with plain ``yaml.safe_load``;
* PyYAML's float resolver (YAML 1.1: ``1e-05`` is a string, ``1.0e-05`` a float) for
  :func:`yaml_float`;
* identify.json: Python's ``json`` in strict mode (NaN and Infinity refused) against the result's
  arrays, and a log read from an absolute path that the file must not name;
* the HTML report: ``html.parser`` (the tables parsed back as tests/test_report.py parses the
  study report, each number within half a unit of its last printed digit of the result's), and
  its figures as matplotlib objects (as tests/test_report.py checks the study figures: every
  line's data equal to the result's arrays); the rule "an output whose validation variance is
  below 4 sigma^2 was not excited" computed here from the validation windows.

The result is one identification of a simulated log (the pattern of
workbench/identification/simulate.py): 24 free parameters, 8 of them not determined, outputs
both excited and not in the validation data, and two validation windows.

Planted once each, and reverted: the initial value shown in the estimate column of the report
(test_parameters_table_shows_the_result failed: thrust.Z_w, cell -0.9138 against the estimate
-0.76152); the interval's bounds swapped in the airframe file's comments
(test_interval_comments_match_the_uncertainty); the excitation threshold at 1 sigma^2 instead of
4 (test_fit_table_marks_the_outputs_that_did_not_move); the PSD drawn from the zero frequency
(test_figures_show_the_result); ``1e-05`` written without its ``.0`` (test_yaml_float_round_trips);
a log named by its full path (test_outputs_name_no_machine_path).
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import re
import struct
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.config import parse_yaml
from workbench.identification.log import OUTPUT_NAMES
from workbench.identification.output import (airframe_text, file_name, write_airframe, write_results_json,
                                             yaml_float)
from workbench.identification.run import IdentificationSettings, airframe_with, identify
from workbench.identification.simulate import simulated_log
from workbench.model.airframe import load_airframe
from workbench.model.helicopter import PARAMETER_NAMES, airframe_parameters
from workbench.report import identification as R

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "jiang2019.yaml"
SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
COUPLED = ROOT / "tests" / "data" / "coupled.yaml"
SIGMA = [0.02] * 6 + [0.002] * 3 + [0.005] * 3
DATE = "2025-01-02 03:04 UTC"


def _3211(t, t0, T, a):
    s = np.zeros_like(t)
    for w, sg in [(3, 1), (2, -1), (1, 1), (1, -1)]:
        m = (t >= t0) & (t < t0 + w * T)
        s[m] = sg * a
        t0 += w * T
    return s


@pytest.fixture(scope="module")
def result():
    """One identification (about 5 s): 3-2-1-1 inputs on every axis, a wrong initial airframe
    (every parameter from Z_w on 20 % off), two validation windows of 0.75 s."""
    af = load_airframe(PAPER)
    t = np.arange(6000) * 1e-3
    u = np.column_stack([_3211(t, 0.1, 0.15, 0.03), _3211(t, 1.1, 0.1, 0.012), _3211(t, 2.1, 0.1, 0.006),
                         _3211(t, 3.0, 0.1, 0.03)])
    log = simulated_log(af, t, u, sigma=SIGMA, seed=1)
    p0 = airframe_parameters(af)
    p0[6:] *= 1.2
    return identify([log], airframe_with(af, p0, suffix=""), IdentificationSettings(validation=0.25, window=0.75))


@pytest.fixture(scope="module")
def written(result, tmp_path_factory):
    out = tmp_path_factory.mktemp("identify")
    return dict(yaml=write_airframe(result, out / "identified.yaml", generated=DATE),
                json=write_results_json(result, out / "identify.json", generated=DATE),
                html=R.write_identification_report(result, out / "report", generated=DATE))


def test_the_fixture_has_every_case(result):
    """The checks below have teeth: determined and undetermined parameters, excited and
    unexcited outputs, more than one validation window."""
    d = result.uncertainty.determined
    assert d.any() and not d.all() and len(result.uncertainty.warnings) == int((~d).sum())
    assert len(result.validation.t) == 2
    ratio = _variance_ratio(result)
    assert (ratio >= 4).any() and (ratio < 4).any()


# ----------------------------------------------------------------------------- the airframe file
_INDEX = re.compile(r"\[(\d+)\]")


def _at(data: dict, key: str):
    """The number at a key path (``rotor.control_matrix[0][2]``) of a plain airframe mapping."""
    head = key.split("[")[0]
    node = data
    for part in head.split("."):
        node = node[part]
    for i in _INDEX.findall(key[len(head):]):
        node = node[int(i)]
    return node


def _numbers(data, prefix=""):
    """key path -> number, every number of a plain airframe mapping."""
    out = {}
    if isinstance(data, dict):
        for k, v in data.items():
            out.update(_numbers(v, f"{prefix}.{k}" if prefix else k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out.update(_numbers(v, f"{prefix}[{i}]"))
    elif isinstance(data, (int, float)) and not isinstance(data, bool):
        out[prefix] = float(data)
    return out


def _key_order(data, prefix=""):
    if not isinstance(data, dict):
        return []
    out = [f"{prefix}{k}" for k in data]
    for k, v in data.items():
        out += _key_order(v, f"{prefix}{k}.")
    return out


def test_airframe_file_loads_with_the_estimates(result, written):
    """load_airframe reads the file as exactly the estimated airframe: every free number is the
    estimate, bit for bit (repr round trip), every other number the initial file's."""
    back = load_airframe(written["yaml"])
    assert back == result.airframe
    data = yaml.safe_load(written["yaml"].read_text())
    for i, f in enumerate(result.free):
        assert _at(data, f.key) == result.estimate[i], f.key
        assert math.isclose(_at(data, f.key), result.estimate[i], rel_tol=1e-15, abs_tol=0.0)
    free = {f.key for f in result.free}
    paper = _numbers(yaml.safe_load(PAPER.read_text()))
    written_numbers = _numbers(data)
    assert set(written_numbers) == set(paper)
    for key, value in paper.items():
        if key not in free:
            assert written_numbers[key] == value, key  # mass, gravity, inertia: the file's


@pytest.mark.parametrize("initial", [SERVOS, COUPLED], ids=["servos", "coupled"])
def test_airframe_file_keeps_the_initial_files_layout_and_sections(result, tmp_path, initial):
    """The initial file's keys in its order, its non-free numbers (J_xz, mass, gravity of the
    coupled airframe) and its other sections (actuator_limits, the servos) unchanged; the
    estimates in place of the free numbers."""
    af = load_airframe(initial)
    p = airframe_parameters(af)
    for f, v in zip(result.free, result.estimate):
        p[PARAMETER_NAMES.index(f.name)] = v
    variant = dataclasses.replace(result, initial_airframe=af, airframe=airframe_with(af, p))
    path = write_airframe(variant, tmp_path / "x.yaml", generated=DATE)
    assert load_airframe(path) == variant.airframe
    original, data = yaml.safe_load(initial.read_text()), yaml.safe_load(path.read_text())
    assert _key_order(data) == _key_order(original)
    free = {f.key for f in result.free}
    for key, value in _numbers(original).items():
        expected = result.estimate[[f.key for f in result.free].index(key)] if key in free else value
        assert _numbers(data)[key] == expected, key
    for section in ("actuator_limits", "actuators"):
        if section in original:
            assert data[section] == original[section], section


def test_airframe_file_layout(result, written):
    """Like the files of models/: a top comment block (identified, from which log by file name,
    the date, the settings, sigma per output, the warnings), then name and description, the
    matrices as rows ``- [a, b, c]`` (a row with estimates spread over lines, one entry each)."""
    text = written["yaml"].read_text()
    lines = text.splitlines()
    header = []
    for ln in lines:
        if not ln.startswith("#"):
            break
        header.append(ln)
    block = " ".join(h[1:].strip() for h in header)
    assert lines[len(header)].startswith("name: jiang2019_identified")
    assert "identified by workbench identify" in block and DATE in block
    assert "Logs: simulated (fit: 4500 samples" in block
    s = result.settings
    assert (f"validation fraction {s.validation:g}, shooting interval {s.interval:g} s" in block
            and f"validation window {s.window:g} s" in block and f"max_iter {s.max_iter}" in block)
    for name, sigma in zip(OUTPUT_NAMES, result.sigma):
        assert f"{name} {sigma:.4g} " in block, name
    for w in result.uncertainty.warnings:
        assert " ".join(w.split()) in block
    body = lines[len(header):]
    rows = [ln.strip() for ln in body if ln.strip().startswith("- [")]
    assert len(rows) == 3 + 3  # A and B, one sequence per row
    assert all(re.fullmatch(r"- \[[-0-9.e+]+(,| #.*)?.*", r) for r in rows)
    assert "\t" not in text and all(len(ln) < 400 for ln in lines)


_COMMENT = re.compile(r"^\s*(?:- \[|\w+: )?\s*(?P<value>[-0-9.e+]+)[,\]]*\s+# (?P<what>estimated|not determined: (?P<why>.*?)); "
                      r"95 % CI \[(?P<lo>\S+), (?P<hi>\S+)\]; initial (?P<initial>\S+); (?P<unit>.+?)"
                      r"(?: \((?P<entry>[AB]\[\d\]\[\d\])\))?$")


def test_interval_comments_match_the_uncertainty(result, written):
    """Every estimated number has its comment on its own line: 'estimated' or 'not determined:
    <the warning's reason>', its 95 % interval and initial value exactly as in the result."""
    lines = written["yaml"].read_text().splitlines()
    found = {}
    for ln in lines:
        m = _COMMENT.match(ln)
        if m:
            entry = m["entry"]
            key = (f"rotor.{'omega_coefficient' if entry[0] == 'A' else 'control_matrix'}{entry[1:]}" if entry
                   else {"Z_w": "thrust.Z_w", "Z_col": "thrust.Z_col", "tau_f": "flapping.tau_f"}[ln.split(":")[0].strip()])
            found[key] = m
    assert set(found) == {f.key for f in result.free}
    u = result.uncertainty
    for i, f in enumerate(result.free):
        m = found[f.key]
        assert float(m["value"]) == result.estimate[i], f.key  # the comment is on its number's line
        assert (float(m["lo"]), float(m["hi"])) == (u.lower[i], u.upper[i]), f.key
        assert float(m["initial"]) == result.initial[i] and m["unit"] == f.unit, f.key
        if u.determined[i]:
            assert m["what"] == "estimated", f.key
        else:
            (w,) = [w for w in u.warnings if w.startswith(f.key + " ")]
            assert m["why"] and m["why"] in w, f.key


def test_yaml_float_round_trips():
    """Every float, written by yaml_float, reads back as itself through the loader's parser,
    including those whose repr is a bare exponent (1e-05), which YAML 1.1 reads as a string."""
    rng = np.random.default_rng(0)
    values = [1e-05, -1e20, 0.1, -0.0, 5e-324, 1.7976931348623157e308, 123456789012345680.0]
    values += list(rng.standard_normal(200) * 10.0 ** rng.integers(-30, 30, 200))
    for v in values:
        back = parse_yaml(f"a: {yaml_float(v)}\n", "x")["a"]
        assert isinstance(back, float) and back == v and math.copysign(1, back) == math.copysign(1, v), v
    assert yaml.safe_load("a: 1e-05")["a"] == "1e-05"  # why the .0 is needed
    with pytest.raises(ValueError):
        yaml_float(math.inf)


# ----------------------------------------------------------------------------- identify.json
def _strict(text: str):
    def refuse(c):
        raise AssertionError(f"not strict JSON: {c}")

    return json.loads(text, parse_constant=refuse)


def _same(a, b) -> bool:
    """JSON value a is the float b (null for a non-finite b)."""
    return a is None if not math.isfinite(b) else a == b


def test_results_json_holds_the_result(result, written):
    """identify.json: every number equal to the result's (parameters, correlation with its
    keys, sigma, VAF and RMS per output, timing, settings), strict JSON."""
    data = _strict(written["json"].read_text())
    assert [p["key"] for p in data["parameters"]] == [f.key for f in result.free]
    for p, row in zip(data["parameters"], result.rows()):
        for field in ("unit", "initial", "equation_error", "estimate", "standard_error", "lower", "upper",
                      "determined"):
            assert p[field] == row[field], (row["key"], field)
    assert data["correlation"]["keys"] == [f.key for f in result.free]
    C = result.uncertainty.correlation
    assert all(_same(data["correlation"]["matrix"][i][j], C[i, j]) for i in range(len(C)) for j in range(len(C)))
    for j, name in enumerate(OUTPUT_NAMES):
        assert data["sigma"][name] == result.sigma[j]
        assert data["validation"]["outputs"][name]["vaf"] == result.validation.vaf[j]
        assert data["validation"]["outputs"][name]["rms"] == result.validation.rms[j]
    assert data["warnings"] == list(result.uncertainty.warnings)
    assert data["timing"] == result.timing
    assert data["settings"] == {**dataclasses.asdict(result.settings), "free": None}
    assert data["logs"][0] == dict(name="simulated", part="fit", samples=4500, duration=result.fit_logs[0].duration,
                                   sample_time=result.fit_logs[0].sample_time, start=0.0)
    assert data["generated"] == DATE


def test_outputs_name_no_machine_path(result, tmp_path):
    """A log read from an absolute path is named by its file name only in identify.json, the
    airframe file and the report; a non-finite number is null in identify.json."""
    where = tmp_path / "flights"
    rename = [dataclasses.replace(lg, source=str(where / "flight one.csv") + lg.source[len("simulated"):])
              for lg in result.fit_logs]
    val = [dataclasses.replace(lg, source=str(where / "flight one.csv") + " (validation)")
           for lg in result.validation_logs]
    u = result.uncertainty
    se = u.standard_error.copy()
    se[0] = math.inf
    corr = u.correlation.copy()
    corr[0, 1:] = corr[1:, 0] = math.nan
    variant = dataclasses.replace(result, fit_logs=tuple(rename), validation_logs=tuple(val),
                                  initial_airframe=load_airframe(PAPER),
                                  uncertainty=dataclasses.replace(u, standard_error=se, correlation=corr))
    j = write_results_json(variant, tmp_path / "identify.json").read_text()
    y = write_airframe(variant, tmp_path / "a.yaml").read_text()
    with pytest.MonkeyPatch.context() as mp:  # the figures name no file; rendering them takes seconds
        mp.setattr(R, "FIGURES", ())
        h = R.write_identification_report(variant, tmp_path / "report").read_text()
    for text in (j, y, h):
        assert str(tmp_path) not in text and "flights" not in text and "flight one.csv" in text
    assert "jiang2019.yaml" in j and str(ROOT) not in j + y + h
    data = _strict(j)
    assert data["parameters"][0]["standard_error"] is None and data["correlation"]["matrix"][0][1] is None
    assert {p["name"] for p in data["logs"]} == {"flight one.csv"}
    assert file_name(str(where / "x.csv") + " (validation)[0:10]") == "x.csv (validation)[0:10]"
    assert file_name("C:\\logs\\a.ulg") == "a.ulg"


def test_without_validation(result, tmp_path):
    """validation = 0: no VAF anywhere, the report without the validation figures, null in JSON."""
    variant = dataclasses.replace(result, validation=None, validation_logs=())
    assert _strict(write_results_json(variant, tmp_path / "i.json").read_text())["validation"] is None
    assert "No validation (validation fraction 0)." in airframe_text(variant)
    p = _Html()
    p.feed(R.write_identification_report(variant, tmp_path / "r").read_text())
    assert set(p.images) == {"fig-correlation"}
    assert all(r[2] == "-" for r in p.tables["fit-table"][1:])


# ----------------------------------------------------------------------------- the report
class _Html(HTMLParser):
    """Every <table> with an id (its rows as lists of cell texts), every figure's image, and
    the text of the warnings box."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self.images: dict[str, dict] = {}
        self.warnings: list[str] = []
        self._table = self._row = self._cell = self._figure = None
        self._li = None
        self._box = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self._table = a.get("id")
            if self._table:
                self.tables[self._table] = []
        elif tag == "tr" and self._table:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "figure":
            self._figure = a.get("id")
        elif tag == "img" and self._figure:
            self.images[self._figure] = a
        elif tag == "div" and a.get("id") == "warnings-box":
            self._box = 1
        elif tag == "li" and self._box:
            self._li = []

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._li is not None:
            self._li.append(data)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.tables[self._table].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None
        elif tag == "figure":
            self._figure = None
        elif tag == "li" and self._li is not None:
            self.warnings.append("".join(self._li).strip())
            self._li = None
        elif tag == "div" and self._box:
            self._box = 0


@pytest.fixture(scope="module")
def page(written):
    p = _Html()
    p.feed(written["html"].read_text())
    return p


def _shown(cell: str, value: float, digits: int) -> bool:
    """``cell`` shows ``value`` to ``digits`` significant digits (half a unit of the last)."""
    if not math.isfinite(value):
        return cell == str(value)
    shown = float(cell)
    if value == 0:
        return shown == 0
    half = 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - digits + 1)
    return abs(shown - value) <= half * (1 + 1e-12)


def _variance_ratio(result):
    measured = np.concatenate(result.validation.measured)
    return measured.var(axis=0) / result.sigma ** 2


def test_parameters_table_shows_the_result(result, page):
    """Every cell of the parameters table: key, unit, initial, equation error, estimate,
    standard error, the interval (6 digits) and 'yes' or 'no: <the warning>'."""
    rows = page.tables["parameters-table"]
    assert rows[0] == ["key", "unit", "initial", "equation error", "estimate", "standard error", "95 % interval",
                       "determined"]
    assert [r[0] for r in rows[1:]] == [f.key for f in result.free]
    u = result.uncertainty
    for i, (f, r) in enumerate(zip(result.free, rows[1:])):
        assert r[1] == f.unit
        for col, value in ((2, result.initial[i]), (3, result.equation_error[i]), (4, result.estimate[i]),
                           (5, u.standard_error[i])):
            assert _shown(r[col], value, 6), (f.key, rows[0][col], r[col], value)
        lo, hi = r[6].strip("[]").split(", ")
        assert _shown(lo, u.lower[i], 6) and _shown(hi, u.upper[i], 6), (f.key, r[6])
        if u.determined[i]:
            assert r[7] == "yes", f.key
        else:
            (w,) = [w for w in u.warnings if w.startswith(f.key + " ")]
            assert r[7] == "no: " + w.split(" by these logs: ", 1)[1], f.key


def test_warnings_are_shown_first(result, written, page):
    """Every warning in the warnings box, which comes before the parameters table."""
    assert page.warnings == list(result.uncertainty.warnings)
    html = written["html"].read_text()
    assert html.index('id="warnings-box"') < html.index('id="parameters-table"')


def test_fit_table_marks_the_outputs_that_did_not_move(result, page):
    """VAF (1 decimal), residual RMS and sigma (4 digits) per output; beside the VAF of an
    output whose validation variance is below 4 sigma^2, 'not excited in the validation data'."""
    rows = page.tables["fit-table"]
    assert rows[0][:5] == ["output", "unit", "VAF (%)", "residual RMS", "sigma"]
    assert [r[0] for r in rows[1:]] == list(OUTPUT_NAMES)
    v, ratio = result.validation, _variance_ratio(result)
    for j, r in enumerate(rows[1:]):
        vaf, _, note = r[2].partition(" ")
        assert abs(float(vaf) - v.vaf[j]) <= 0.05 + 1e-12, (r[0], r[2])
        assert (note == "(not excited in the validation data)") == (ratio[j] < 4), (r[0], r[2], ratio[j])
        assert note in ("", "(not excited in the validation data)")
        assert _shown(r[3], v.rms[j], 4) and _shown(r[4], result.sigma[j], 4), r


def test_data_and_timing_tables(result, page):
    """The logs used (parts, samples, duration, sample time) and the wall time of every step."""
    rows = page.tables["data-table"][1:]
    logs = [*result.fit_logs, *result.validation_logs]
    assert [(r[0], r[2], int(r[3])) for r in rows] == [("simulated", p, lg.n_samples) for p, lg in
                                                       zip(["fit"] * len(result.fit_logs) + ["validation"], logs)]
    for r, lg in zip(rows, logs):
        assert _shown(r[4], lg.duration, 6) and _shown(r[5], lg.sample_time, 6)
    timing = {r[0]: r[1] for r in page.tables["timing-table"][1:]}
    assert set(timing) == set(result.timing)
    assert all(_shown(timing[k], v, 4) for k, v in result.timing.items())
    settings = {r[0]: r[1] for r in page.tables["settings-table"][1:]}
    assert settings["window"] == str(result.settings.window) and settings["IPOPT iterations"] == str(result.iterations)


def test_figures_are_embedded(page):
    """Each figure is a PNG in the page itself, with the size of its IHDR."""
    assert set(page.images) == {f"fig-{k}" for k, _, _ in R.FIGURES}
    for key, img in page.images.items():
        head, data = img["src"].split(",", 1)
        assert head == "data:image/png;base64", key
        png = base64.b64decode(data)
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", png[16:24]) == (int(img["width"]),
                                                                                      int(img["height"]))


def test_figures_show_the_result(result):
    """Every line of every figure is the result's data: measured and predicted outputs of each
    validation window, the residuals with +- sigma, the residual PSD (zero frequency left out)
    with the white-noise floor 2 sigma^2 dt, and the correlation matrix with the keys."""
    import matplotlib.pyplot as plt

    v = result.validation
    dt = result.validation_logs[0].sample_time
    fig = R.fig_correlation(result)
    ax = fig.axes[0]
    (image,) = ax.images
    np.testing.assert_array_equal(np.ma.filled(image.get_array(), np.nan), result.uncertainty.correlation)
    assert image.get_clim() == (-1.0, 1.0)
    keys = [f.key for f in result.free]
    assert [t.get_text() for t in ax.get_xticklabels()] == keys == [t.get_text() for t in ax.get_yticklabels()]
    plt.close(fig)

    fig = R.fig_validation(result)
    assert len(fig.axes) == 12
    for j, ax in enumerate(fig.axes):
        lines = ax.lines
        assert len(lines) == 2 * len(v.t)
        for k in range(len(v.t)):
            meas, pred = lines[2 * k], lines[2 * k + 1]
            np.testing.assert_array_equal(meas.get_xdata(), v.t[k])
            np.testing.assert_array_equal(meas.get_ydata(), v.measured[k][:, j])
            np.testing.assert_array_equal(pred.get_xdata(), v.t[k])
            np.testing.assert_array_equal(pred.get_ydata(), v.predicted[k][:, j])
        assert ax.get_title().startswith(f"{OUTPUT_NAMES[j]} (")
    plt.close(fig)

    fig = R.fig_residuals(result)
    for j, ax in enumerate(fig.axes):
        for k in range(len(v.t)):
            np.testing.assert_array_equal(ax.lines[k].get_ydata(), v.measured[k][:, j] - v.predicted[k][:, j])
        band = sorted(float(ln.get_ydata()[0]) for ln in ax.lines[len(v.t):])
        assert band == [-result.sigma[j], result.sigma[j]]
    plt.close(fig)

    fig = R.fig_residual_psd(result)
    for j, ax in enumerate(fig.axes):
        psd, floor = ax.lines
        assert ax.get_xscale() == ax.get_yscale() == "log"
        np.testing.assert_array_equal(psd.get_xdata(), v.frequency[1:])
        np.testing.assert_array_equal(psd.get_ydata(), v.psd[1:, j])
        assert floor.get_ydata()[0] == pytest.approx(2 * result.sigma[j] ** 2 * dt, rel=1e-15)
    plt.close(fig)
    assert [k for k, _, _ in R.FIGURES] == ["correlation", "validation", "residuals", "psd"]  # each checked here
