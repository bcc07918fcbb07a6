"""The study report of `workbench compare` (issue: simulation and comparison report).

The report is parsed as HTML: every table and figure the issue names must be there, every
figure a non-blank PNG, and the files beside it (metrics.csv, CSV and MAT series) readable.
"""

from __future__ import annotations

import base64
import csv
import io
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import scipy.io
import yaml

from tests.test_study import DESIGNS, ROOT, design_variant
from workbench.cli import main

FIGURE_KEYS = ("wind", "trajectory_3d", "position", "position_error", "velocity", "angles", "rates", "inputs")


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
        assert float(np.std(img[..., :3])) > 0.01, f"figure {key} is blank"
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
