"""Actuator usage and the chattering verdict (docs/actuation.md).

Sources, per test below: the analytic values of a sampled sine, a clipped signal and a
ramp (the definitions of the indices in workbench/simulation/metrics.py: backward
difference / Ts, total variation per second, fraction of samples at a limit, fraction of
the variance above the cut-off); the paper study (``make demo``), whose
``first_order_output_ism`` chatters its pedal by +-80 rad at 1 kHz (docs/paper-notes.md:
its boundary-layer yaw loop has discrete loop gain 1e4 at Ts = 1 ms) while the other
designs do not; the brief of the actuation issue for the columns of metrics.csv, samples.csv
and the report, and for the ranking rule (a design whose actuation is not "ok" is never
ranked above an "ok" one without its flag).
"""

from __future__ import annotations

import csv
import dataclasses
import math
from html.parser import HTMLParser
from types import SimpleNamespace

import numpy as np
import pytest

from tests.test_metrics import run
from workbench.simulation import compute_metrics
from workbench.simulation.metrics import (
    CHATTERING_HIGH_FREQUENCY,
    CHATTERING_VARIATION,
    DEFAULT_COMMAND_RANGE,
    DEFAULT_CUTOFF_HZ,
    actuation_indices,
    amplitude_spectrum,
)

TS = 1e-3
COMMANDS = ("col", "lon", "lat", "ped")


def _sine(amplitude, freq, n=2001, ts=TS):
    """(n, 4) commands: a sine on every channel, n samples of ts."""
    t = np.arange(n) * ts
    return np.repeat((amplitude * np.sin(2 * np.pi * freq * t))[:, None], 4, axis=1)


# ----------------------------------------------------------------------- analytic cases
# Source: a sampled sine u_k = A sin(w k Ts) over whole periods. Its backward difference is
# 2 A sin(w Ts / 2) cos(w (t_k - Ts / 2)), so the RMS rate is (2 A / Ts) sin(w Ts / 2) / sqrt(2)
# (-> A w / sqrt(2) as Ts -> 0); sampled at its peaks (20 samples per period) it travels 4 A
# per period: total variation 4 A f per second; all of its variance is at f.

def test_sine_rate_and_total_variation():
    A, f = 0.3, 50.0
    got = actuation_indices(_sine(A, f), TS)
    w = 2 * np.pi * f
    discrete = (2 * A / TS) * math.sin(w * TS / 2) / math.sqrt(2)
    assert got["rms_rate"] == pytest.approx((discrete,) * 4, rel=1e-9)
    assert discrete == pytest.approx(A * w / math.sqrt(2), rel=0.01)  # the continuous form, to O((w Ts)^2)
    assert got["total_variation"] == pytest.approx((4 * A * f,) * 4, rel=1e-9)


def test_sine_high_frequency_power_above_and_below_the_cut_off():
    fast = actuation_indices(_sine(0.3, 50.0), TS)["high_frequency_power"]
    slow = actuation_indices(_sine(0.3, 2.0), TS)["high_frequency_power"]
    assert min(fast) > 0.999 and max(slow) < 1e-3  # default cut-off 10 Hz
    assert actuation_indices(_sine(0.3, 50.0), TS)["high_frequency_cutoff"] == (DEFAULT_CUTOFF_HZ,) * 4
    # the cut-off of one command moved above the sine: that command's power is below it
    moved = actuation_indices(_sine(0.3, 50.0), TS, cutoff_hz=[10.0, 10.0, 10.0, 100.0])["high_frequency_power"]
    assert moved[3] < 1e-3 and moved[0] > 0.999


def test_servo_bandwidth_is_the_cut_off():
    """actuator_bandwidth (rad/s) / 2 pi is the cut-off (Hz); NaN falls back to the default."""
    t = np.arange(2001) * TS
    u = _sine(0.3, 50.0)[:-1]
    res = run(t, np.zeros((t.size, 3)), u)
    res = dataclasses.replace(res, actuator_bandwidth=np.array([np.nan, 2 * np.pi * 100, np.nan, np.nan]))
    m = compute_metrics(res, window_start=0.0)
    assert m.high_frequency_cutoff == pytest.approx((DEFAULT_CUTOFF_HZ, 100.0, DEFAULT_CUTOFF_HZ, DEFAULT_CUTOFF_HZ))
    assert m.high_frequency_power_lon < 1e-3 < 0.999 < m.high_frequency_power_col


# Source: the definition of at_amplitude_limit (the saturation_fraction rule of metrics.py):
# a command that sits on its upper limit for 30 % of the samples gives 0.3.
def test_command_at_a_limit_for_30_percent():
    u = np.zeros((1000, 4))
    u[:300, 1] = 0.2  # lon at its upper limit
    u[700:, 3] = -0.5  # ped at its lower limit
    got = actuation_indices(u, TS, lower=[-1, -0.2, -1, -0.5], upper=[1, 0.2, 1, 0.5])
    assert got["at_amplitude_limit"] == pytest.approx((0.0, 0.3, 0.0, 0.3))
    assert got["actuation"] == "saturated" and got["actuation_detail"].startswith("lon: at its amplitude limit 30 %")
    assert actuation_indices(u, TS)["at_amplitude_limit"] == (0.0,) * 4  # no limits: 0


# Source: the definition of at_rate_limit: a command ramping at its rate limit R is at it on
# every sample; at half of it, on none; without a rate limit (inf), 0.
def test_ramp_at_the_rate_limit():
    R = 2.5
    k = np.arange(1000)[:, None]
    u = np.hstack([0.1 + R * k * TS, 0.1 + 0.5 * R * k * TS, 0.3 + R * k * TS, np.zeros((1000, 1))])
    got = actuation_indices(u, TS, rate_limit=[R, R, np.inf, R])
    assert got["at_rate_limit"] == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-12)
    assert got["actuation"] == "saturated" and "rate limit" in got["actuation_detail"]


# Source: the verdict's rule (docs/actuation.md): chattering needs both a high-frequency
# share and a meaningful amplitude; chattering wins over saturated.
def test_chattering_needs_power_above_the_cut_off_and_amplitude():
    alt = np.where(np.arange(2000) % 2 == 0, 1.0, -1.0)[:, None] * np.ones((1, 4))
    big = actuation_indices(80.0 * alt, TS)
    assert big["actuation"] == "chattering" and big["actuation_detail"].startswith("col: 100 % of the variance above 10 Hz")
    tiny = actuation_indices(1e-4 * alt, TS)  # high frequency, but 2e-4 rad per sample: 0.2 ranges/s
    assert min(tiny["high_frequency_power"]) > 0.99 and tiny["actuation"] == "ok"
    slow = actuation_indices(_sine(0.5, 5.0), TS)  # large, but below the cut-off
    assert slow["actuation"] == "ok"
    both = actuation_indices(80.0 * alt, TS, lower=[-80] * 4, upper=[80] * 4)
    assert both["at_amplitude_limit"] == (1.0,) * 4 and both["actuation"] == "chattering"


def test_metrics_use_the_window():
    """Source: the brief (the window of the RMS, window_start). Chattering before the window
    is not seen; the indices equal actuation_indices of the window's commands."""
    t = np.arange(4001) * TS
    u = 0.01 * np.ones((4000, 4))
    u[:1000] = 80.0 * np.where(np.arange(1000) % 2 == 0, 1.0, -1.0)[:, None]
    res = run(t, np.zeros((t.size, 3)), u)
    assert compute_metrics(res, window_start=0.0).actuation == "chattering"
    m = compute_metrics(res, window_start=1.0)
    assert m.actuation == "ok"
    want = actuation_indices(u[1000:], TS)
    assert m.rms_rate == want["rms_rate"] and m.high_frequency_power == want["high_frequency_power"]
    short = compute_metrics(res, window_start=3.9995)  # one command in the window
    assert math.isnan(short.rms_rate_col) and short.actuation == "ok" and "not measured" in short.actuation_detail


def test_amplitude_spectrum_of_a_sine():
    """Source: the amplitude spectrum's definition (a sine of amplitude A on a bin shows A)."""
    f, amp = amplitude_spectrum(_sine(0.3, 50.0, n=2000), TS)
    k = int(np.argmax(amp[:, 0]))
    assert f[k] == pytest.approx(50.0) and amp[k, 0] == pytest.approx(0.3, rel=1e-9)


# ----------------------------------------------------------------------- the paper study
# Source: the paper study (make demo): first_order_output_ism chatters its pedal (156 rad
# mean |du| against <= 0.013 for the others); the thresholds must tell it apart by a wide
# factor (docs/actuation.md, measured: 10x on the high-frequency share, 1500x on the variation).

@pytest.fixture(scope="session")
def demo(tmp_path_factory):
    """The demo study, run once per test process (tests/pinned.py)."""
    from tests.pinned import demo_study

    return demo_study(str(tmp_path_factory.getbasetemp() / "pinned_cache"))


@pytest.mark.slow
def test_paper_study_verdicts(demo):
    verdicts = {e.name: e.metrics.actuation for e in demo}
    assert verdicts.pop("first_order_output_ism") == "chattering"
    assert set(verdicts.values()) == {"ok"}
    m = demo.entry("first_order_output_ism").metrics
    assert m.high_frequency_power_ped >= 5 * CHATTERING_HIGH_FREQUENCY
    assert m.total_variation_ped / DEFAULT_COMMAND_RANGE >= 100 * CHATTERING_VARIATION
    assert m.actuation_detail.startswith("ped:")
    for e in demo:
        if e.name == "first_order_output_ism" or not math.isfinite(e.metrics.rms_rate_col):
            continue
        for c in COMMANDS:  # every command fails one of the two conditions by 5x or more
            hf = getattr(e.metrics, f"high_frequency_power_{c}") / CHATTERING_HIGH_FREQUENCY
            swings = getattr(e.metrics, f"total_variation_{c}") / DEFAULT_COMMAND_RANGE / CHATTERING_VARIATION
            assert min(hf, swings) <= 0.2, (e.name, c, hf, swings)


class _Tables(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self._id = None
        self._cell = None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self._id = dict(attrs).get("id")
            self.tables[self._id] = []
        elif tag == "tr" and self._id:
            self.tables[self._id].append([])
        elif tag in ("td", "th") and self._id:
            self._cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self._id:
            self.tables[self._id][-1].append(self._cell.strip())
            self._cell = None
        elif tag == "table":
            self._id = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


@pytest.mark.slow
def test_report_tables_csv_and_ranking_show_the_verdict(demo, tmp_path):
    """metrics.csv and the metrics table carry the actuation columns; the RMS table ranks
    first_order_output_ism (best RMS after the transient) after the ok designs and flags it
    in its row."""
    from workbench.report import html as report_html

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report_html, "FIGURES", ())
        report_html.write_study_report(demo, tmp_path)
    with (tmp_path / "metrics.csv").open(newline="") as fh:
        rows = {r["design"]: r for r in csv.DictReader(fh)}
    assert rows["first_order_output_ism"]["actuation"] == "chattering"
    assert float(rows["first_order_output_ism"]["high_frequency_power_ped"]) > 0.9
    assert {r["actuation"] for n, r in rows.items() if n != "first_order_output_ism"} == {"ok"}
    p = _Tables()
    p.feed((tmp_path / "index.html").read_text())
    header = [c.split(" [")[0] for c in p.tables["metrics-table"][0]]
    assert "actuation" in header and "rms_rate_ped" in header
    rms = p.tables["rms-table"]
    assert rms[0][7:9] == ["rank", "actuation"]
    body = {r[0]: r for r in rms[1:]}
    fo = body["first_order_output_ism"]
    windowed = {e.name: e.metrics.rms_position_error_window for e in demo if not e.diverged}
    assert min(windowed, key=windowed.get) == "first_order_output_ism"  # best by RMS ...
    ok = [n for n in windowed if n != "first_order_output_ism"]
    assert fo[7] == f"{len(ok) + 1} (chattering)"  # ... ranked after every ok design, flagged
    assert fo[8].startswith("chattering: ped:")
    assert body[min(ok, key=windowed.get)][7] == "1"


# ----------------------------------------------------------------------- ranking rules
def _entry(name, rms, actuation, diverged=False):
    m = SimpleNamespace(rms_position_error_window=rms, rms_position_error=rms, actuation=actuation, diverged=diverged)
    return SimpleNamespace(name=name, metrics=m)


def test_study_ranking_puts_ok_designs_first():
    """Source: the brief's ranking rule. The best RMS with a chattering verdict ranks after
    the ok ones, a saturated one too (the two by RMS), a diverged one last, a failed one not at all."""
    from workbench.report.html import rank_designs

    runs = [_entry("a", 0.5, "ok"), _entry("chat", 0.1, "chattering"), _entry("b", 0.3, "ok"),
            _entry("sat", 0.2, "saturated"), _entry("div", 0.05, "ok", diverged=True),
            SimpleNamespace(name="failed", metrics=None)]
    assert rank_designs(runs) == {"b": 1, "a": 2, "chat": 3, "sat": 4, "div": 5}  # not ok: by RMS among them


def _row(sample, design, rms, actuation):
    return dict(sample=sample, design=design, rms_position_error=rms, diverged=False, failure="", actuation=actuation)


def test_campaign_ranking_puts_ok_designs_first():
    """Source: the brief's ranking rule, for the campaign's ranking (summary.py): a design
    with chattering runs ranks after the ok ones whatever its RMS, and shows its count."""
    from workbench.campaign.summary import CampaignResult

    rows = [_row(i, "chat", 0.1, "chattering" if i < 2 else "ok") for i in range(3)]
    rows += [_row(i, "ok", 0.4, "ok") for i in range(3)]
    study = SimpleNamespace(design_names=("chat", "ok"), name="s")
    c = CampaignResult(study=study, seed=0, samples=3, rows=tuple(rows), directory=None)
    ranking = c.ranking()
    assert [s.design for s in ranking] == ["ok", "chat"]
    assert ranking[1].actuation == "chattering" and ranking[1].actuation_text == "chattering 2/3"
    assert "chattering 2/3" in c.to_text() and "chattering 2/3" in c._repr_html_()


def test_samples_csv_carries_the_columns(tmp_path):
    """Source: the brief (samples.csv gets the columns; failed rows keep the same columns)
    and rows.py (a file of an earlier version is read and rewritten on resume)."""
    from workbench.campaign.rows import (ACTUATION_ROW_FIELDS, ROW_FIELDS, RowWriter, failed_row,
                                         infrastructure_row, read_rows, sample_row)

    t = np.arange(2001) * TS
    m = compute_metrics(run(t, np.zeros((t.size, 3)), np.repeat(80.0 * np.where(np.arange(2000) % 2, 1.0, -1.0)[:, None], 4, axis=1)),
                        window_start=0)
    sample = SimpleNamespace(id=3, wind_seed=7, factors={"mass": 1.0})
    path = tmp_path / "samples.csv"
    w = RowWriter(path)
    for row in (sample_row(sample, "d", m), failed_row(4, "d", "bad airframe"), infrastructure_row(5, "d", "no gcc")):
        assert set(row) == set(ROW_FIELDS)
        w.write(row)
    w.close()
    assert {"rms_rate_ped", "high_frequency_power_ped", "at_rate_limit_col", "actuation"} <= set(ACTUATION_ROW_FIELDS)
    back = read_rows(path)
    assert back[0]["actuation"] == "chattering" and back[0]["rms_rate_ped"] == m.rms_rate_ped
    assert back[0]["actuation_detail"] == m.actuation_detail
    assert back[1]["actuation"] is None and back[1]["rms_rate_ped"] is None and back[2]["actuation"] is None
    # a file of before the actuation columns: read (no verdict), rewritten with them on resume
    old = tmp_path / "old.csv"
    head = ROW_FIELDS[: ROW_FIELDS.index("failure") + 1]
    with old.open("w", newline="") as fh:
        cw = csv.writer(fh)
        cw.writerow(head)
        cw.writerow(["1", "d", "0.5", "0.4", "1", "0.1", "0.1", "0.01", "0", "", "", "7", "1.0", ""])
    assert read_rows(old)[0]["actuation"] is None
    RowWriter(old).close()
    assert next(csv.reader(old.open())) == list(ROW_FIELDS)


# ----------------------------------------------------------------------- the figure
# Source: tests/test_report_figures.py's rule (a figure is tested for its data): every line
# of the actuation figure is the run's commands in the zoomed window, or their amplitude
# spectrum (metrics.amplitude_spectrum), and the cut-off is drawn where the verdict put it.

def test_actuation_figure_shows_the_commands_and_spectra():
    from workbench.report.figures import ACTUATION_ZOOM, actuation_window, fig_actuation

    t = np.arange(3001) * TS
    u = _sine(0.2, 50.0, n=3000) + 0.1
    res = run(t, np.zeros((t.size, 3)), u)
    m = compute_metrics(res, window_start=1.0)
    runs = [SimpleNamespace(name="a", result=res, metrics=m), SimpleNamespace(name="none", result=None)]
    fig = fig_actuation(runs)
    axes = np.array(fig.axes).reshape(4, 2)
    tw, uw, f, amp, cut = actuation_window(runs[0])
    keep = (t[:-1] >= 1.0 - 1e-12) & (t[:-1] < 1.0 + ACTUATION_ZOOM - 1e-12)
    np.testing.assert_array_equal(tw, t[:-1][keep])
    f_want, amp_want = amplitude_spectrum(u[1000:], TS)
    np.testing.assert_array_equal(f, f_want[1:])
    for i in range(4):
        (line,) = [ln for ln in axes[i, 0].lines if ln.get_label() == "a"]
        np.testing.assert_array_equal(line.get_xdata(), t[:-1][keep])
        np.testing.assert_array_equal(line.get_ydata(), u[keep, i])
        (spec,) = [ln for ln in axes[i, 1].lines if ln.get_label() == "a"]
        np.testing.assert_array_equal(spec.get_xdata(), f_want[1:])
        np.testing.assert_allclose(spec.get_ydata(), amp_want[1:, i], rtol=0, atol=1e-300)
        assert axes[i, 1].get_xscale() == "log" and axes[i, 1].get_yscale() == "log"
        (cutline,) = [ln for ln in axes[i, 1].lines if ln.get_label() == "cut-off"]
        assert cutline.get_xdata()[0] == DEFAULT_CUTOFF_HZ == cut[i]
    flagged = SimpleNamespace(name="c", result=res, metrics=SimpleNamespace(window_start=1.0, actuation="chattering"))
    labels = [ln.get_label() for ln in fig_actuation([flagged]).axes[0].lines]
    assert "c (chattering)" in labels
