"""The paper's study in a realistic world (designs/jiang2019/study_realistic.yaml) and the
side-by-side comparison of worlds (`workbench compare STUDY STUDY2 ... --side-by-side DIR`,
`workbench.report.compare_side_by_side`); docs/realistic.md.

Sources: the study file must be the paper study (designs/jiang2019/study.yaml) with only the
airframe and `scenario.sensors` changed (its header and docs/realistic.md say so); the
sensors' numbers are the file's own (read here by plain YAML, not by the workbench); the
servo airframe's by models/jiang2019_servos.yaml. The side-by-side cells must be the numbers
of each run's `Metrics` and `SimResult` (docs/actuation.md for the verdicts).

Planted bugs, each watched failing (then reverted), one per test: the realistic file's
`computation_delay` set to 0 (test_file_is_the_paper_study_plus_servos_and_sensors: 0 == 1);
its airframe set to the paper's models/jiang2019.yaml (test_short_realistic_run_states_its_settings:
KeyError 'actuators'); `WorldCell.of` taking `rms_position_error` for `rms_window`
(test_side_by_side_has_both_worlds_and_flags_actuation: 0.2809 against 0.1896); the output
directories' check removed from `compare_side_by_side` (test_rejected_side_by_side_writes_nothing:
the old report overwritten by the first study's before the second's directory is refused).
"""

from __future__ import annotations

import csv
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest
import yaml

from workbench.cli import main
from workbench.report import compare_side_by_side, side_by_side
from workbench.simulation.sensors import GROUPS
from workbench.study import load_study

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "designs" / "jiang2019"
IDEAL, REALISTIC = STUDIES / "study.yaml", STUDIES / "study_realistic.yaml"
SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
#: first_order_output_ism chatters in the ideal world from the start (docs/actuation.md);
#: lqr_output_ism survives the realistic world (docs/realistic.md)
SHORT_DESIGNS = ("first_order_output_ism", "lqr_output_ism")


def _raw(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


def test_file_is_the_paper_study_plus_servos_and_sensors():
    """Source: the brief of docs/realistic.md: the paper study, same designs, reference,
    wind, Delta, duration, Ts, on the servo airframe, with every group of scenario.sensors set."""
    ideal, real = _raw(IDEAL), _raw(REALISTIC)
    assert real["designs"] == ideal["designs"]
    for key in ("duration", "sample_time", "substeps", "flapping", "divergence_bound", "reference",
                "disturbances", "wind"):
        assert real["scenario"][key] == ideal["scenario"][key], key
    assert real["metrics"] == ideal["metrics"]
    assert (STUDIES / real["airframe"]).resolve() == SERVOS.resolve()

    study = load_study(REALISTIC)
    assert [p.name for p in study.design_paths] == ideal["designs"]
    af = study.airframe
    assert af.name == "jiang2019_servos"
    servos = _raw(SERVOS)
    model = af.actuator_model()
    assert not model.is_ideal
    settings = model.settings()
    for cmd, spec in servos["actuators"].items():  # every servo of the file reaches the model
        for key, value in spec.items():
            assert settings[cmd][key] == pytest.approx(value), (cmd, key)
    sensors = study.scenario.sensors
    raw = real["scenario"]["sensors"]
    assert set(raw) == {*GROUPS, "computation_delay", "seed"}  # every key of scenario.sensors is set
    for group in GROUPS:
        channel = getattr(sensors, group)
        for key in ("sigma", "bias"):
            want = raw[group][key]
            assert getattr(channel, key) == pytest.approx(want if isinstance(want, list) else [want] * 3), (group, key)
        assert channel.latency == raw[group]["latency"] and channel.every == raw[group]["every"], group
    assert sensors.computation_delay == 1 == raw["computation_delay"]
    assert sensors.position.every == 100 and sensors.velocity.every == 100  # 10 Hz GNSS at 1 kHz
    assert not sensors.is_ideal
    # every number of the sensors carries its source or says "assumption" (docs/realistic.md)
    block = REALISTIC.read_text().split("  sensors:\n", 1)[1].split("\nmetrics:", 1)[0]
    for line in block.splitlines():
        if re.search(r":\s*[-\[0-9]", line):
            assert "#" in line and ("assumption" in line or "datasheet" in line or "as position" in line), line


def _short(tmp_path: Path, source: Path, name: str) -> Path:
    """A 3 s copy of a study with two designs and a window from 1 s (absolute paths)."""
    raw = _raw(source)
    raw["name"] = name
    raw["airframe"] = str((source.parent / raw["airframe"]).resolve())
    raw["designs"] = [str((source.parent / f"{d}.yaml").resolve()) for d in SHORT_DESIGNS]
    raw["scenario"]["duration"] = 3.0
    raw["metrics"] = {"window_start": 1.0}
    raw.pop("published", None)
    raw.pop("montecarlo", None)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture(scope="module")
def short_worlds(tmp_path_factory):
    """The two worlds, 3 s each, run once for the module (compiled loops: slow when not cached)."""
    tmp = tmp_path_factory.mktemp("worlds")
    studies = [_short(tmp, IDEAL, "ideal"), _short(tmp, REALISTIC, "realistic")]
    side = compare_side_by_side(studies, [tmp / "ideal", tmp / "realistic"], side_by_side_dir=tmp)
    return tmp, side


@pytest.mark.slow
def test_short_realistic_run_states_its_settings(short_worlds):
    """Source: docs/files.md (scenario.sensors "Stated in every result's settings") and the
    servo airframe: a realistic run's result states both, equal to the study's."""
    _, side = short_worlds
    real = side.comparisons[1].result
    study = real.study
    assert len(real.entries) == 2
    for entry in real.entries:
        assert entry.error is None, entry.error
        r = entry.result
        assert r.t[-1] == pytest.approx(3.0) or r.diverged
        assert r.settings["sensors"] == study.scenario.sensors.settings()
        assert r.settings["sensors"]["computation_delay"] == 1
        assert r.settings["actuators"] == study.airframe.actuator_model().settings()
        assert r.actuator_rate_limit is not None and list(r.actuator_rate_limit) == pytest.approx([2.3, 3.0, 3.0, 8.0])
    ideal = side.comparisons[0].result
    for entry in ideal.entries:
        assert "actuators" not in entry.result.settings
        assert entry.result.settings["sensors"] == load_study(IDEAL).scenario.sensors.settings()


class _Cells(HTMLParser):
    """The side-by-side table: per design row, its cells' text and classes."""

    def __init__(self):
        super().__init__()
        self.rows: dict[str, list[tuple[str, str]]] = {}
        self._row = None
        self._cell = None
        self.in_table = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.in_table = a.get("id") == "side-by-side-table"
        if self.in_table and tag == "tr" and "data-design" in a:
            self._row = a["data-design"]
            self.rows[self._row] = []
        if self._row and tag == "td":
            self._cell = [a.get("class") or "", ""]

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[1] += data

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.rows[self._row].append(tuple(self._cell))
            self._cell = None
        if tag == "tr":
            self._row = None
        if tag == "table":
            self.in_table = False


def _num(text: str) -> float:
    return math.nan if text.strip() in ("-", "nan") else float(text)


@pytest.mark.slow
def test_side_by_side_has_both_worlds_and_flags_actuation(short_worlds):
    """Source: each run's Metrics and SimResult (the cells must be their numbers) and
    docs/actuation.md (a non-ok verdict is flagged with its detail; rank as the report's)."""
    tmp, side = short_worlds
    assert side.labels == ("ideal", "realistic")
    assert side.designs == SHORT_DESIGNS
    parser = _Cells()
    parser.feed(side.page.read_text())
    with side.csv.open() as fh:
        table = {row["design"]: row for row in csv.DictReader(fh)}
    flagged = 0
    for name in SHORT_DESIGNS:
        cells = parser.rows[name]
        assert len(cells) == 5 * 2  # both worlds for every design
        for w, comparison in enumerate(side.comparisons):
            entry = comparison.result.entry(name)
            m, r = entry.metrics, entry.result
            label = side.labels[w]
            rms_window, rms, rank, actuation, status = cells[5 * w:5 * w + 5]
            assert _num(rms_window[1]) == pytest.approx(m.rms_position_error_window, rel=1e-3, nan_ok=True)
            assert _num(rms[1]) == pytest.approx(m.rms_position_error, rel=1e-3)
            assert float(table[name][f"{label}.rms_window"]) == pytest.approx(m.rms_position_error_window, rel=1e-12,
                                                                           nan_ok=True)
            assert float(table[name][f"{label}.rms"]) == pytest.approx(m.rms_position_error, rel=1e-12)
            assert table[name][f"{label}.actuation"] == m.actuation
            measured = not m.actuation_detail.startswith("not measured")  # diverged before the window
            assert actuation[1].startswith(m.actuation if measured else "not measured")
            if m.actuation != "ok":
                flagged += 1
                assert actuation[0] == "flag" and m.actuation_detail in actuation[1]
            else:
                assert actuation[0] == ""
            assert ("diverged" in status[1]) == bool(r.diverged)
            assert int(rank[1]) == side.cell(name, label).rank
    # the ideal first-order output ISM chatters (docs/actuation.md): at least that one is flagged
    assert side.cell("first_order_output_ism", "ideal").actuation == "chattering"
    assert flagged >= 1
    # ranks as in each world's own report: a non-ok design after the ok ones
    for w, label in enumerate(side.labels):
        ranks = {d: side.cell(d, label).rank for d in SHORT_DESIGNS}
        ok = [d for d in SHORT_DESIGNS if side.cell(d, label).actuation == "ok"
              and not side.cell(d, label).diverged]
        bad = [d for d in SHORT_DESIGNS if d not in ok]
        assert all(ranks[a] < ranks[b] for a in ok for b in bad)
    # the page links each world's report, which exists
    html = side.page.read_text()
    for d in ("ideal", "realistic"):
        assert f'href="{d}/index.html"' in html and (tmp / d / "index.html").is_file()
    # the same table from the library without running anything again
    again = side_by_side(side.comparisons, side.labels)
    assert again.table() == side.table()


def test_rejected_side_by_side_writes_nothing(tmp_path, capsys):
    """Source: README (exit 2: bad input, nothing written): a bad second study, a missing
    -o, a report directory given twice or a campaign directory leave every existing file as
    it was, and nothing runs."""
    out1, out2 = tmp_path / "a", tmp_path / "b"
    out1.mkdir()
    (out1 / "index.html").write_text("old report")
    (tmp_path / "side_by_side.html").write_text("old page")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nairframe: nowhere.yaml\ndesigns: [a.yaml]\n")
    campaign = tmp_path / "camp"
    campaign.mkdir()
    (campaign / "campaign.json").write_text("{}")
    cases = [
        [str(IDEAL), str(bad), "-o", str(out1), "-o", str(out2)],
        [str(IDEAL), str(REALISTIC), "-o", str(out1)],
        [str(IDEAL), str(REALISTIC), "-o", str(out1), "-o", str(out1)],
        [str(IDEAL), str(REALISTIC), "-o", str(out1), "-o", str(campaign)],
        [str(IDEAL), str(REALISTIC), "-o", str(out1), "-o", str(out2), "--side-by-side", str(out1 / "index.html")],
        [str(IDEAL), "-o", str(out1), "--side-by-side", str(tmp_path)],
    ]
    for argv in cases:
        assert main(["compare", *argv, "--side-by-side", str(tmp_path), "--quiet"]
                    if "--side-by-side" not in argv else ["compare", *argv, "--quiet"]) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, err
        assert (out1 / "index.html").read_text() == "old report"
        assert (tmp_path / "side_by_side.html").read_text() == "old page"
        assert not out2.exists() and not (tmp_path / "side_by_side.csv").exists()
        assert sorted(p.name for p in out1.iterdir()) == ["index.html"]
