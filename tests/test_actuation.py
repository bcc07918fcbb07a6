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


# ----------------------------------------------------------------------- mutation survivors
# Written for the survivors of the mutation run of 2026-12-17, fourth session (2)
# (docs/mutation.md); each was seen to fail with its mutant planted.

def _limited_run(t0: float):
    """40 commands of Ts = 1 ms from t0 on, clipped to +-1 (so at both limits) with jumps
    beyond a 5 rad/s rate limit on three commands, as a SimResult stating its limits."""
    t = t0 + np.arange(41) * TS
    u = np.clip(np.random.default_rng(7).uniform(-1.3, 1.3, size=(40, 4)), -1.0, 1.0)
    res = run(t, np.zeros((t.size, 3)), u, lower=np.full(4, -1.0), upper=np.full(4, 1.0))
    return dataclasses.replace(res, actuator_rate_limit=np.array([5.0, np.inf, 5.0, 5.0]), settings={"sample_time": TS}), t, u


def _plain_indices(u, ts, lo=-1.0, hi=1.0, rate=(5.0, math.inf, 5.0, 5.0)):
    """rms_rate, at_amplitude_limit and at_rate_limit of commands u (K, 4) by plain loops
    (the definitions of docs/actuation.md; the 1e-12 amplitude tolerance for limits of magnitude
    1, the rate tolerance RATE_TOLERANCE = 1e-6)."""
    rms_rate, at_amp, at_rate = [], [], []
    for i in range(4):
        col = [float(v) for v in u[:, i]]
        d = [b - a for a, b in zip(col, col[1:])]
        rms_rate.append(math.sqrt(sum(v * v for v in d) / len(d)) / ts)
        at_amp.append(sum(1 for v in col if v <= lo + 1e-12 or v >= hi - 1e-12) / len(col))
        at_rate.append(sum(1 for v in d if abs(v) / ts >= rate[i] * (1 - 1e-6)) / len(d) if math.isfinite(rate[i]) else 0.0)
    return rms_rate, at_amp, at_rate


def test_metrics_take_the_stated_sample_time_limits_and_rate_limits():
    """Source: plain loops over the window's commands (`_plain_indices`) and the docstrings
    of compute_metrics / SimResult: the actuation indices use the result's stated sample
    time (``settings["sample_time"]``), else the first step of its clock, and the result's
    amplitude and rate limits. A clock starting at 10 s has ``t[1] - t[0]`` =
    0.000999999999999446, 5.5e-13 relative off Ts: the rates (rel 1e-14) tell the two apart."""
    res, t, u = _limited_run(10.0)
    assert t[1] - t[0] != TS
    m = compute_metrics(res, window_start=t[10])
    rms_rate, at_amp, at_rate = _plain_indices(u[10:], TS)
    assert m.rms_rate == pytest.approx(tuple(rms_rate), rel=1e-14, abs=0)
    assert m.at_amplitude_limit == pytest.approx(tuple(at_amp), rel=1e-15) and min(at_amp[:3]) > 0
    assert m.at_rate_limit == pytest.approx(tuple(at_rate), rel=1e-15) and at_rate[1] == 0 and min(at_rate[2:]) > 0
    # what actuation_indices says of the window, the detail too
    want = actuation_indices(u[10:], TS, lower=res.actuator_lower, upper=res.actuator_upper,
                             rate_limit=res.actuator_rate_limit)
    assert (m.actuation, m.actuation_detail) == (want["actuation"], want["actuation_detail"])
    assert not m.actuation_detail.startswith("not measured")
    # without a stated sample time: the first step of the clock
    bare = compute_metrics(dataclasses.replace(res, settings={}), window_start=t[10])
    assert bare.rms_rate == pytest.approx(tuple(r * TS / (t[1] - t[0]) for r in rms_rate), rel=1e-14, abs=0)
    # exactly two commands in the window are measured; one is not
    two = compute_metrics(res, window_start=t[38])
    assert not two.actuation_detail.startswith("not measured") and not math.isnan(two.rms_rate_col)
    one = compute_metrics(res, window_start=t[39])
    assert one.actuation_detail == f"not measured: fewer than two commands in the window t >= {t[39]:g} s"


def test_high_frequency_power_is_the_share_of_scipys_periodogram():
    """Source: scipy.signal.periodogram (boxcar, mean removed, density scaling), an
    independent implementation: the share of its sum strictly above the cut-off, for an even
    length (a bin exactly at the 10 Hz cut-off and a Nyquist bin) and an odd one, with a
    different mean per command (each removed on its own); and `_periodogram` bin by bin."""
    from scipy.signal import periodogram

    from workbench.simulation.metrics import _periodogram

    rng = np.random.default_rng(11)
    for n in (100, 101):
        u = rng.normal(size=(n, 4)) + np.array([0.0, 5.0, -3.0, 40.0])
        u[:, 0] += 3.0 * np.cos(2 * np.pi * 10.0 * np.arange(n) * TS)  # power on the 10 Hz bin (n = 100)
        u[:, 1] += 2.0 * (-1.0) ** np.arange(n)  # power at Nyquist
        f, P = periodogram(u, fs=1 / TS, window="boxcar", detrend="constant", scaling="density", axis=0)
        want = tuple(P[f > DEFAULT_CUTOFF_HZ, i].sum() / P[:, i].sum() for i in range(4))
        assert actuation_indices(u, TS)["high_frequency_power"] == pytest.approx(want, rel=1e-12)
        # _periodogram is scipy's without the density scale Ts / n (its docstring)
        f_own, p_own = _periodogram(np.ascontiguousarray(u.T), TS)
        np.testing.assert_array_equal(f_own, f)
        np.testing.assert_allclose(p_own * TS / n, P.T, rtol=1e-10, atol=1e-12 * P.max())


def test_fewer_than_two_commands_are_not_measured_and_two_are():
    """Source: actuation_indices' docstring (NaN indices when fewer than two samples; the
    cut-offs as given; verdict ok with the reason)."""
    from workbench.simulation.metrics import ACTUATION_FIELDS

    for u in (np.zeros((0, 4)), np.ones((1, 4))):
        got = actuation_indices(u, TS, cutoff_hz=[1.0, 2.0, 3.0, 4.0])
        assert sorted(got) == sorted(ACTUATION_FIELDS + ("actuation", "actuation_detail"))
        for k in ACTUATION_FIELDS[:-1]:
            assert len(got[k]) == 4 and all(math.isnan(v) for v in got[k]), k
        assert got["high_frequency_cutoff"] == (1.0, 2.0, 3.0, 4.0)
        assert (got["actuation"], got["actuation_detail"]) == ("ok", "not measured: fewer than two commands in the window")
    two = actuation_indices([[0.0, 0.0, 0.0, 0.0], [1e-3, 0.0, 0.0, 0.0]], TS)
    assert two["rms_rate"] == pytest.approx((1.0, 0.0, 0.0, 0.0), rel=1e-12)
    assert two["actuation"] == "ok" and two["actuation_detail"].startswith("largest high-frequency power")


def test_amplitude_limit_tolerance_of_actuation_indices():
    """Source: the saturation_fraction rule (within 1e-12 relative to max(1, |limits|), the
    band closed), on constant commands: limits +-1000 give a 1e-9 band, limits +-0.1 an
    absolute 1e-12 one."""
    lo, hi = np.full(4, -1000.0), np.full(4, 1000.0)
    tol = 1e-12 * 1000.0
    u = np.array([[1000.0 - 5e-10, -1000.0 + tol, 1000.0 - tol, 999.0]] * 3)
    assert actuation_indices(u, TS, lower=lo, upper=hi)["at_amplitude_limit"] == (1.0, 1.0, 1.0, 0.0)
    small = np.array([[0.1 - 5e-13, 0.1 - 1.5e-12, -0.1 + 5e-13, -0.1 + 1.5e-12]] * 3)
    got = actuation_indices(small, TS, lower=np.full(4, -0.1), upper=np.full(4, 0.1))
    assert got["at_amplitude_limit"] == (1.0, 0.0, 1.0, 0.0)


@pytest.mark.parametrize(("lo", "hi", "span"), [(-1.0, 1.0, 2.0), (0.5, 0.5, DEFAULT_COMMAND_RANGE),
                                                (-np.inf, 1.0, DEFAULT_COMMAND_RANGE),
                                                (-1e308, 1e308, DEFAULT_COMMAND_RANGE)])
@pytest.mark.filterwarnings("ignore:overflow encountered in subtract:RuntimeWarning")  # 1e308 - -1e308
@pytest.mark.filterwarnings("ignore:invalid value encountered in add:RuntimeWarning")  # -inf + an inf tolerance
def test_the_chattering_range_is_the_finite_positive_span_of_the_limits(lo, hi, span):
    """Source: docs/actuation.md (the total variation counted in ranges of the command: its
    amplitude span hi - lo where that is finite and positive, else DEFAULT_COMMAND_RANGE; the
    last case's span overflows),
    the detail's text computed here: +-80 rad alternating every 1 ms travels 160 rad per
    sample, 1.6e5 rad/s, all of it above the cut-off."""
    alt = np.zeros((2000, 4))
    alt[:, 0] = 80.0 * np.where(np.arange(2000) % 2 == 0, 1.0, -1.0)
    got = actuation_indices(alt, TS, lower=[lo, -1, -1, -1], upper=[hi, 1, 1, 1])
    tv = 160.0 / TS
    assert got["actuation"] == "chattering"
    assert got["actuation_detail"] == (f"col: 100 % of the variance above 10 Hz, total variation {tv:.3g} rad/s = "
                                       f"{tv / span:.3g} ranges of {span:.3g} rad per s")


def test_a_command_exactly_at_the_rate_threshold_is_at_the_limit():
    """Source: the definition of at_rate_limit, |du| / Ts >= R (1 - RATE_TOLERANCE), a closed
    bound in double precision: with Ts = 0.5 s (a power of two, so the division is exact) a
    step of exactly R (1 - RATE_TOLERANCE) Ts counts."""
    from workbench.simulation.metrics import RATE_TOLERANCE

    R, ts = 2.0, 0.5
    step = R * (1.0 - RATE_TOLERANCE) * ts
    u = np.zeros((3, 4))
    u[1, 0] = step
    assert step / ts == R * (1.0 - RATE_TOLERANCE)
    assert actuation_indices(u, ts, rate_limit=[R] * 4)["at_rate_limit"] == (1.0, 0.0, 0.0, 0.0)
    # a float32 rate limit is taken at its double value: 3 (1 - 1e-6) rounded to float32 is
    # 3.1e-7 below the double threshold, and a step between the two does not count
    R32 = np.float32(3.0)
    below = 0.5 * (float(R32 * (1.0 - RATE_TOLERANCE)) + 3.0 * (1.0 - RATE_TOLERANCE))
    assert float(R32 * (1.0 - RATE_TOLERANCE)) < below < 3.0 * (1.0 - RATE_TOLERANCE)
    u[1, 0] = below * ts
    assert actuation_indices(u, ts, rate_limit=np.full(4, R32))["at_rate_limit"] == (0.0,) * 4


def test_indices_are_computed_in_double_precision_for_any_input_layout():
    """Source: actuation_indices' parameters (commands (K, 4), cut-offs and rate limits of 4
    values): float32 commands and rate limits give the indices of their exact float64 values,
    and cut-offs or rate limits given as a column or a row those of the flat arrays."""
    rng = np.random.default_rng(5)
    u = rng.normal(scale=0.01, size=(500, 4)).astype(np.float32)
    r = np.array([3.0, 7.0, np.inf, 11.0], dtype=np.float32)
    want = actuation_indices(u.astype(float), TS, rate_limit=r.astype(float), cutoff_hz=[10.0, 20.0, 30.0, 40.0])
    assert actuation_indices(u, TS, rate_limit=r, cutoff_hz=[10.0, 20.0, 30.0, 40.0]) == want
    assert min(want["at_rate_limit"][:2]) > 0
    shaped = actuation_indices(u.astype(float), TS, rate_limit=r.astype(float).reshape(1, 4),
                               cutoff_hz=np.array([[10.0], [20.0], [30.0], [40.0]]))
    assert shaped == want


def test_an_infinite_amplitude_limit_is_never_reached():
    """Source: the definition (a sample is at a limit within 1e-12 relative of it). A command
    at 0 with limits [-inf, 1] is at neither; one at exactly 1 is at the upper one. Before the
    tolerance was scaled by the finite limits only, the infinite one made it infinite and
    every sample counted as at the limit (found by the mutation run of the fourth session)."""
    from workbench.simulation.metrics import actuation_indices

    u = np.zeros((10, 4))
    u[5:, 1] = 1.0
    got = actuation_indices(u, 0.01, lower=[-np.inf, -np.inf, -1.0, -1.0], upper=[1.0, 1.0, np.inf, 1.0])
    assert got["at_amplitude_limit"] == (0.0, 0.5, 0.0, 0.0)
