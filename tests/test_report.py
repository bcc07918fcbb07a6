"""The study report of `workbench compare` (issue: simulation and comparison report).

The report is parsed as HTML: every table and figure the issue names must be there, every
embedded PNG must show data (coloured pixels: the axes, text and grid are grey, the design
lines are coloured), and the files beside it (metrics.csv, CSV and MAT series) readable.
On the demo study (one shared run, tests/pinned.py): every number of the report's tables
and of metrics.csv is checked against the ``Metrics`` of the results, and every line of
every figure against the ``SimResult`` arrays it should show.
"""

from __future__ import annotations

import base64
import csv
import io
import math
from html.parser import HTMLParser

import matplotlib.image as mpimg
import numpy as np
import pytest
import scipy.io
import yaml

from tests.test_study import DESIGNS, ROOT, design_variant
from workbench.cli import main

#: An empty plot (axes, labels, grid, no line) has no pixel with channel spread > 0.25 (its
#: colours are black, greys and white); measured on the demo study: 0 for every figure drawn
#: with no run, 0.35 % (3-D trajectory, one run) to 7.9 % (wind) with runs.
COLOURED_SPREAD = 0.25
MIN_COLOURED = 5e-4


def _coloured_fraction(img) -> float:
    rgb = np.asarray(img, dtype=float)[..., :3]
    if rgb.max() > 1.0:
        rgb = rgb / 255.0
    return float(np.mean(rgb.max(axis=-1) - rgb.min(axis=-1) > COLOURED_SPREAD))


FIGURE_KEYS = ("wind", "trajectory_3d", "position", "position_error", "velocity", "angles", "rates", "inputs",
               "actuation")


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids: set[str] = set()
        self.images: dict[str, str] = {}
        self.tables: list[str] = []
        self._figure = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "figure":
            self._figure = a.get("id")
        if tag == "img" and self._figure:
            self.images[self._figure] = a.get("src", "")
        if tag == "table":
            self.tables.append(a.get("id") or a.get("class") or "")


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    unstable = design_variant(tmp, "pp", "pp_unstable", ("poles: [-1, -4, -15, -30]", "poles: [3, -4, -15, -30]"))
    study = {
        "name": "report_test",
        "airframe": str(ROOT / "models" / "jiang2019.yaml"),
        "designs": [str(DESIGNS / "pp.yaml"), str(DESIGNS / "pp_output_ism.yaml"), str(unstable)],
        "scenario": {"duration": 8.0, "sample_time": 0.001},
        "published": {"rms_position_error": {"pp": 2.151, "pp_output_ism": 0.453}},
    }
    path = tmp / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    out = tmp / "out"
    assert main(["compare", str(path), "-o", str(out), "--quiet"]) == 0
    return out


def test_report_has_every_table_and_figure(report_dir):
    html = (report_dir / "index.html").read_text()
    p = _Collector()
    p.feed(html)
    for table in ("scenario-table", "rms-table", "metrics-table"):
        assert table in p.ids
    assert p.tables.count("verification-table") == 3
    assert {f"fig-{k}" for k in FIGURE_KEYS} <= set(p.images)
    for key in FIGURE_KEYS:
        src = p.images[f"fig-{key}"]
        assert src.startswith("data:image/png;base64,")  # embedded: the file opens offline
        img = mpimg.imread(io.BytesIO(base64.b64decode(src.split(",", 1)[1])), format="png")
        assert img.shape[0] > 100 and img.shape[1] > 100
        assert _coloured_fraction(img) > MIN_COLOURED, f"figure {key} shows no data"
    assert "http://" not in html and "https://" not in html.replace("https://doi", "")


def test_report_shows_table2_and_divergence(report_dir):
    html = (report_dir / "index.html").read_text()
    assert "2.151" in html and "0.453" in html  # Table 2 beside the workbench's numbers
    assert "pp_unstable" in html and "diverged at t =" in html


def test_report_files(report_dir):
    rows = list(csv.DictReader((report_dir / "metrics.csv").open()))
    assert [r["design"] for r in rows] == ["pp", "pp_output_ism", "pp_unstable"]
    assert float(rows[0]["table2_rms"]) == 2.151
    for name in ("pp", "pp_output_ism", "pp_unstable"):
        assert (report_dir / "series" / f"{name}.csv").stat().st_size > 0
        mat = scipy.io.loadmat(report_dir / "series" / f"{name}.mat")
        assert mat["x"].shape[1] == 14 and mat["t"].shape[0] == mat["x"].shape[0]


def test_figures_draw_every_run():
    """Each time-series figure draws one line per design with a result (plus the
    reference where it has one); a diverged run is drawn up to its divergence."""
    from types import SimpleNamespace

    from workbench.report.figures import fig_inputs, fig_position

    t = np.linspace(0, 1, 11)
    x = np.zeros((11, 14))
    u = np.zeros((10, 4))
    ok = SimpleNamespace(t=t, x=x, u=u, ref=np.zeros((11, 18)), diverged=False, divergence_time=None)
    bad = SimpleNamespace(t=t, x=x.copy(), u=np.full((10, 4), np.nan), ref=np.zeros((11, 18)), diverged=True, divergence_time=0.5)
    runs = [SimpleNamespace(name="a", result=ok), SimpleNamespace(name="b", result=bad), SimpleNamespace(name="c", result=None)]
    fig = fig_position(runs)
    assert [len(ax.lines) for ax in fig.axes] == [3, 3, 3]  # reference + a + b
    assert len(fig.axes[0].lines[2].get_xdata()) == 5  # b before t = 0.5
    fig = fig_inputs(runs)
    assert [len(ax.lines) for ax in fig.axes] == [2, 2, 2, 2]  # b has no finite command: an empty line


def test_compare_bad_study_is_one_line(tmp_path, capsys):
    p = tmp_path / "s.yaml"
    p.write_text("name: x\ndesigns: [nope.yaml]\n")
    assert main(["compare", str(p), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "s.yaml" in err


# ----------------------------------------------------------------------------- the demo study's report
class _Tables(HTMLParser):
    """Every <table> with an id: its rows as lists of cell texts (th and td)."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self._table = None
        self._row = None
        self._cell = None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self._table = dict(attrs).get("id")
            if self._table:
                self.tables[self._table] = []
        elif tag == "tr" and self._table:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.tables[self._table].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None


@pytest.fixture(scope="session")
def demo(tmp_path_factory):
    """The demo study, run once per test process (tests/pinned.py; shared with
    test_study and test_pinned)."""
    from tests.pinned import demo_study

    return demo_study(str(tmp_path_factory.getbasetemp() / "pinned_cache"))


@pytest.fixture(scope="module")
def demo_report(demo, tmp_path_factory):
    """The report of the demo study, figures left out: they are checked from their Figure
    objects (test_figures_show_the_results); rendering 8 PNGs of 8 x 30001 samples takes
    about 10 s and adds nothing to the tables."""
    from workbench.report import html as report_html

    out = tmp_path_factory.mktemp("demo_report")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report_html, "FIGURES", ())
        report_html.write_study_report(demo, out)
    p = _Tables()
    p.feed((out / "index.html").read_text())
    return out, p.tables


def _shown(cell: str, value) -> bool:
    """``cell`` shows ``value`` as the report prints it (4 significant digits): within half a
    unit of the 4th digit (plus 1e-12 relative for the float representation)."""
    if value is None:
        return cell == "-"
    if isinstance(value, bool):
        return cell == ("yes" if value else "no")
    if isinstance(value, int):
        return cell == str(value)
    if isinstance(value, str):
        return cell == value
    if not math.isfinite(value):
        return cell == str(value)
    try:
        shown = float(cell)
    except ValueError:
        return False
    if value == 0:
        return shown == 0
    half_unit = 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - 3)
    return abs(shown - value) <= half_unit * (1 + 1e-12)


@pytest.mark.slow
def test_rms_table_shows_the_metrics(demo, demo_report):
    """The table beside Table 2: each design's full-horizon RMS (Table 2's index, not the
    windowed one), the published value, the windowed RMS, the max error, the yaw RMS and the
    status, each equal to its Metrics / SimResult value as printed (4 digits)."""
    _, tables = demo_report
    rows = tables["rms-table"]
    assert rows[0][:4] == ["design", "RMS ||P - P_d|| (m), this run", "Table 2 (m)", "RMS after transient (m)"]
    body = {r[0]: r for r in rows[1:]}
    assert list(body) == [e.name for e in demo]
    for e in demo:
        m, r = e.metrics, body[e.name]
        expected = [m.rms_position_error, e.published_rms, m.rms_position_error_window,
                    m.max_position_error, m.rms_yaw_error]
        for col, (cell, value) in enumerate(zip(r[1:6], expected), start=1):
            assert _shown(cell, value), (e.name, rows[0][col], cell, value)
        if e.diverged:
            assert r[6] == f"diverged at t = {e.result.divergence_time:.3f} s ({e.result.divergence_reason})"
        else:
            assert r[6] == "ok"
    # the columns are told apart: every finite windowed RMS differs from the full one by
    # far more than the printing (pp: 0.529 against 0.389)
    for e in demo:
        w = e.metrics.rms_position_error_window
        if math.isfinite(w):
            assert not _shown(body[e.name][1], w), e.name


@pytest.mark.slow
def test_metrics_table_and_csv_show_the_metrics(demo, demo_report):
    """The metrics table and metrics.csv: every column is a Metrics field of that name (or
    Table 2) with its unit as Metrics.flat names it ("rms_position_error [m]"), every cell
    its value: printed with 4 digits in the HTML, exactly (repr) in the CSV."""
    out, tables = demo_report
    rows = tables["metrics-table"]
    header_cells = rows[0]
    assert header_cells[0] == "design"
    header = [c.split(" [", 1)[0] for c in header_cells]
    flat_names = set(demo.entries[0].metrics.flat())
    for cell in header_cells[1:]:
        assert cell in flat_names, cell  # the field and its unit
    assert {"rms_position_error", "rms_position_error_window", "max_position_error", "rms_yaw_error",
            "rms_control_total", "chattering_total", "samples"} <= set(header)
    body = {r[0]: r for r in rows[1:]}
    assert list(body) == [e.name for e in demo]
    for e in demo:
        for key, cell in zip(header[1:], body[e.name][1:]):
            assert _shown(cell, getattr(e.metrics, key)), (e.name, key, cell)
    with (out / "metrics.csv").open(newline="") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert [r["design"] for r in csv_rows] == [e.name for e in demo]
    assert set(csv_rows[0]) >= set(header)
    for e, r in zip(demo, csv_rows):
        for key, cell in r.items():
            if key == "design":
                continue
            value = e.published_rms if key == "table2_rms" else getattr(e.metrics, key)
            if value is None:
                assert cell == "", (e.name, key)
            elif isinstance(value, str):
                assert cell == value, (e.name, key)
            elif isinstance(value, float) and math.isnan(value):
                assert math.isnan(float(cell)), (e.name, key)
            else:
                assert float(cell) == value, (e.name, key, cell, value)


def _expected_cut(res, t, data):
    """What a figure may show of a run: the samples before the divergence, finite rows."""
    n = min(len(t), len(data))
    t, data = np.asarray(t[:n]), np.asarray(data[:n], float)
    if res.diverged:
        keep = t < res.divergence_time
        t, data = t[keep], data[keep]
    finite = np.all(np.isfinite(data.reshape(len(data), -1)), axis=1)
    return t[finite], data[finite]


def _check_line(line, x, y, label):
    assert line.get_label() == label
    np.testing.assert_array_equal(np.asarray(line.get_xdata(), float), x, err_msg=label)
    np.testing.assert_array_equal(np.asarray(line.get_ydata(), float), y, err_msg=label)


@pytest.mark.slow
def test_figures_show_the_results(demo):
    """Every line of every report figure is the SimResult data it names: wind (Fig. 2),
    3-D trajectory (Fig. 3), position, error norm, velocity, Euler angles (deg), rates
    (deg/s), inputs (Figs. 4-8), each run up to its divergence, with the reference where
    the figure has one. Expected arrays come from SimResult's named properties and
    columns (REF_NAMES), not from the figures' own indexing."""
    import matplotlib.pyplot as plt

    from workbench.report import figures as F
    from workbench.simulation.result import REF_NAMES

    runs = list(demo.entries)
    first = runs[0].result
    iv = REF_NAMES.index("ref_dx")
    label = {e.name: e.name + (" (diverged)" if e.diverged else "") for e in runs}
    bsdo = demo.entry("bsdo")
    assert bsdo.diverged and len(_expected_cut(bsdo.result, bsdo.result.t, bsdo.result.position)[0]) \
        == bsdo.metrics.samples  # the figures stop where the metrics stop

    fig = F.fig_wind(runs)
    (ax,) = fig.axes
    n = len(first.wind)
    assert len(ax.lines) == 2 and n == first.n_steps
    _check_line(ax.lines[0], first.t[:n], first.wind[:, 0], "d_wind x_b")
    _check_line(ax.lines[1], first.t[:n], first.wind[:, 1], "d_wind y_b")
    plt.close(fig)

    fig = F.fig_trajectory_3d(runs)
    (ax,) = fig.axes
    assert len(ax.lines) == 1 + len(runs)
    got = np.asarray(ax.lines[0].get_data_3d(), float)
    np.testing.assert_array_equal(got, np.array([first.reference_position[:, 0], first.reference_position[:, 1],
                                                 -first.reference_position[:, 2]]))
    for line, e in zip(ax.lines[1:], runs):
        _, P = _expected_cut(e.result, e.result.t, e.result.position)
        assert line.get_label() == e.name
        np.testing.assert_array_equal(np.asarray(line.get_data_3d(), float), np.array([P[:, 0], P[:, 1], -P[:, 2]]))
    plt.close(fig)

    fig = F.fig_position_error(runs)
    (ax,) = fig.axes
    assert len(ax.lines) == len(runs)
    for line, e in zip(ax.lines, runs):
        r = e.result
        t, en = _expected_cut(r, r.t, np.linalg.norm(r.position - r.reference_position, axis=1))
        assert line.get_label() == e.name
        np.testing.assert_allclose(line.get_xdata(), t, rtol=0, atol=0)
        # the norm is computed here by numpy too: equal to rounding (1e-15 relative)
        np.testing.assert_allclose(line.get_ydata(), np.maximum(en, 1e-6), rtol=1e-14, atol=0)
    plt.close(fig)

    timeplots = [
        (F.fig_position, lambda r: r.position, lambda r: r.reference_position),
        (F.fig_velocity, lambda r: r.velocity, lambda r: r.ref[:, iv:iv + 3]),
        (F.fig_angles, lambda r: np.degrees(r.attitude), None),
        (F.fig_rates, lambda r: np.degrees(r.rates), None),
        (F.fig_inputs, lambda r: r.u, None),
    ]
    # the actuation figure (tests/test_actuation.py checks its construction on a sine): per
    # command the zoomed commands and their spectra of every run, the chattering one flagged
    fig = F.fig_actuation(runs)
    axes = np.array(fig.axes).reshape(4, 2)
    for e in runs:
        t, u, f, amp, _ = F.actuation_window(e)
        name = e.name + (f" ({e.metrics.actuation})" if e.metrics.actuation != "ok" else "") + \
            (" (no sample in the window)" if t.size == 0 else "")
        start = e.metrics.window_start
        keep = (e.result.t[:-1] >= start - 1e-12) & (e.result.t[:-1] < start + F.ACTUATION_ZOOM - 1e-12)
        if not e.diverged:
            np.testing.assert_array_equal(u, e.result.u[keep], err_msg=e.name)
        for i in range(4):
            (line,) = [ln for ln in axes[i, 0].lines if ln.get_label() == name]
            np.testing.assert_array_equal(line.get_ydata(), u[:, i], err_msg=name)
            (spec,) = [ln for ln in axes[i, 1].lines if ln.get_label() == name]
            np.testing.assert_array_equal(spec.get_xdata(), f, err_msg=name)
    assert "first_order_output_ism (chattering)" in [ln.get_label() for ln in axes[0, 0].lines]
    plt.close(fig)

    checked = {F.fig_wind, F.fig_trajectory_3d, F.fig_position_error, F.fig_actuation} | {fn for fn, _, _ in timeplots}
    assert checked == {fn for _, _, fn in F.FIGURES}  # a new figure of the report needs its check here
    for fn, data, ref in timeplots:
        fig = fn(runs)
        width = data(first).shape[1]
        assert len(fig.axes) == width, fn.__name__
        for i, ax in enumerate(fig.axes):
            lines = list(ax.lines)
            assert len(lines) == len(runs) + (ref is not None), fn.__name__
            if ref is not None:
                _check_line(lines.pop(0), first.t, ref(first)[:, i], "reference")
            for line, e in zip(lines, runs):
                t, d = _expected_cut(e.result, e.result.t, data(e.result))
                _check_line(line, t, d[:, i], label[e.name])
        plt.close(fig)


@pytest.mark.filterwarnings("ignore:No artists with labels found")
def test_coloured_pixel_check_fails_on_an_empty_plot():
    """The data check of the embedded figures: a figure drawn without any run (axes,
    labels, grid only) has no coloured pixel; the same figure with one small run has."""
    from types import SimpleNamespace

    from workbench.report.figures import fig_position_error, figure_png

    t = np.linspace(0.0, 1.0, 101)
    ref = np.zeros((101, 18))
    x = np.zeros((101, 14))
    x[:, 0] = 0.1 + t
    res = SimpleNamespace(t=t, x=x, ref=ref, diverged=False, divergence_time=None,
                          position_error_norm=np.abs(x[:, 0]))
    empty = mpimg.imread(io.BytesIO(figure_png(fig_position_error([]))), format="png")
    drawn = mpimg.imread(io.BytesIO(figure_png(fig_position_error([SimpleNamespace(name="a", result=res)]))),
                         format="png")
    assert _coloured_fraction(empty) == 0.0
    assert _coloured_fraction(drawn) > MIN_COLOURED
