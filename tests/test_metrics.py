"""workbench.simulation.metrics.compute_metrics on hand-made runs, against plain-Python sums.

Source of every expected value: the definitions in the metrics module docstring and in
``Metrics`` (Table 2's index is the RMS over the samples of ||P - P_d||, Jiang, Lin & Song
2019, Table 2; docs/paper-notes.md#open-rms-index for how the three axes are combined), evaluated
here with explicit Python loops over short hand-chosen runs, not with numpy's vectorised
forms the module uses. The runs are synthetic ``SimResult`` objects (no simulation), so
each case is an analytic one: numbers are exact or rounded only by a few floating-point
operations, and the tolerance is ``rel=1e-12`` (a few ulps of those sums) unless stated.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from workbench.simulation import Metrics, compute_metrics
from workbench.simulation import SimResult

EXACT = dict(rel=1e-12, abs=1e-15)


def run(t, pos, u, *, ref=None, psi=None, psi_ref=None, divergence_index=None, lower=None, upper=None,
        reason=None, design="hand"):
    """A SimResult with the given sample times, positions P, commands, references and yaw."""
    t = np.asarray(t, float)
    n1 = t.size
    x = np.zeros((n1, 12))
    x[:, 0:3] = pos
    if psi is not None:
        x[:, 8] = psi
    r = np.zeros((n1, 18))
    if ref is not None:
        r[:, 0:3] = ref
    if psi_ref is not None:
        r[:, 15] = psi_ref
    u = np.asarray(u, float).reshape(n1 - 1, 4)
    n = u.shape[0]
    diverged = divergence_index is not None
    return SimResult(
        design=design, t=t, x=x, u=u, ref=r, aux=np.zeros((n, 0)), aux_names=(), wind=np.zeros((n, 2)),
        status=np.zeros(n, int), health=np.zeros(n, int), diverged=diverged,
        divergence_time=float(t[divergence_index]) if diverged else None, divergence_index=divergence_index,
        divergence_reason=reason, settings={"sample_time": float(t[1] - t[0])}, state_names=tuple("x" * 12),
        actuator_lower=lower, actuator_upper=upper,
    )


def rms(values):
    values = list(values)
    return math.sqrt(sum(v * v for v in values) / len(values))


def norm(v):
    return math.sqrt(sum(c * c for c in v))


# a 5-sample run (t = 0, 0.5, ..., 2), errors and commands chosen by hand
T5 = [0.0, 0.5, 1.0, 1.5, 2.0]
P5 = [[1.0, 2.0, 2.0], [0.0, 3.0, 1.0], [0.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [1.0, 1.0, 1.0]]
REF5 = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]
U5 = [[1.0, 0.0, -1.0, 0.5], [3.0, 0.0, 1.0, 0.5], [2.0, 1.0, 1.0, -0.5], [2.0, -1.0, 0.0, 0.5]]


def test_position_and_control_indices_of_a_full_run():
    """Every index of a run without divergence, against the definitions summed by hand."""
    r = run(T5, P5, U5, ref=REF5)
    m = compute_metrics(r, window_start=1.0)
    e = [[p - q for p, q in zip(P5[k], REF5[k])] for k in range(5)]
    en = [norm(v) for v in e]  # 3, 3, 0, 2, sqrt(3)
    assert en[:4] == [3.0, 3.0, 0.0, 2.0]
    assert m.design == "hand"
    assert m.rms_position_error == pytest.approx(rms(en), **EXACT)
    assert m.rms_position_error_axes == pytest.approx(tuple(rms(v[i] for v in e) for i in range(3)), **EXACT)
    assert m.rms_position_error_window == pytest.approx(rms(en[2:]), **EXACT)  # t >= 1.0: k = 2, 3, 4
    assert m.window_start == 1.0
    assert m.max_position_error == 3.0
    assert m.final_position_error == pytest.approx(math.sqrt(3.0), **EXACT)
    assert m.rms_control == pytest.approx(tuple(rms(row[i] for row in U5) for i in range(4)), **EXACT)
    assert m.rms_control_total == pytest.approx(rms(norm(row) for row in U5), **EXACT)
    chat = tuple(sum(abs(U5[k][i] - U5[k - 1][i]) for k in range(1, 4)) / 3 for i in range(4))
    assert chat == pytest.approx((1.0, 1.0, 1.0, 2.0 / 3.0))
    assert m.chattering == pytest.approx(chat, **EXACT)
    assert m.chattering_total == pytest.approx(sum(chat), **EXACT)
    assert m.saturation_fraction == (0.0, 0.0, 0.0, 0.0)  # no limits
    assert m.samples == 5 and isinstance(m.samples, int)
    assert m.duration == 2.0
    assert m.diverged is False and m.divergence_time is None and m.divergence_reason is None


def test_window_boundary_and_default():
    """The window includes its start sample; its default is 10 s for runs longer than 10 s
    and 0 for runs of 10 s or less (a run of exactly 10 s is one of those)."""
    r = run(T5, P5, U5, ref=REF5)
    en = [3.0, 3.0, 0.0, 2.0, math.sqrt(3.0)]
    # start between samples (1.2 s: k = 3, 4) and at a sample (1.5 s: k = 3, 4 too)
    assert compute_metrics(r, window_start=1.2).rms_position_error_window == pytest.approx(rms(en[3:]), **EXACT)
    assert compute_metrics(r, window_start=1.5).rms_position_error_window == pytest.approx(rms(en[3:]), **EXACT)
    assert compute_metrics(r, window_start=1.5 + 1e-9).rms_position_error_window == pytest.approx(en[4], **EXACT)
    assert compute_metrics(r).window_start == 0.0
    # a sample within 1e-12 below the start is in the window (t_k = k Ts carries round-off):
    # 1e-12 - 1e-12 == 0.0 exactly, so the sample t = 0 is in a window starting at 1e-12
    assert compute_metrics(r, window_start=1e-12).rms_position_error_window == pytest.approx(rms(en), **EXACT)
    assert compute_metrics(r, window_start=1e-11).rms_position_error_window == pytest.approx(rms(en[1:]), **EXACT)
    # 10 s exactly: default 0; 10.5 s: default 10 (window = the samples t >= 10)
    t10 = np.arange(21) * 0.5
    pos = np.zeros((21, 3))
    pos[:, 0] = np.arange(21)  # error k at sample k
    u = np.zeros((20, 4))
    m10 = compute_metrics(run(t10, pos, u))
    assert m10.window_start == 0.0 and m10.rms_position_error_window == m10.rms_position_error
    t105 = np.arange(22) * 0.5
    pos = np.zeros((22, 3))
    pos[:, 0] = np.arange(22)
    m105 = compute_metrics(run(t105, pos, np.zeros((21, 4))))
    assert m105.window_start == 10.0
    assert m105.rms_position_error_window == pytest.approx(rms([20.0, 21.0]), **EXACT)


def test_yaw_error_is_wrapped():
    """psi - psi_d is wrapped to [-pi, pi) (SimResult.yaw_error): 3 rad against -3 rad is an
    error of 6 - 2 pi = -0.283 rad."""
    psi = [0.0, 3.0, 0.1, -0.2, 0.0]
    psi_ref = [0.0, -3.0, 0.0, 0.0, 0.0]
    m = compute_metrics(run(T5, P5, U5, psi=psi, psi_ref=psi_ref))
    ey = [0.0, 6.0 - 2.0 * math.pi, 0.1, -0.2, 0.0]
    assert m.rms_yaw_error == pytest.approx(rms(ey), rel=1e-12)
    assert m.max_yaw_error == pytest.approx(2.0 * math.pi - 6.0, rel=1e-12)  # |6 - 2 pi| = 0.283 > 0.2


def test_diverged_run_uses_the_samples_before_the_divergence():
    """Divergence at sample 3: the indices are those of samples 0..2 and commands 0..2."""
    r = run(T5, P5, U5, ref=REF5, divergence_index=3, reason="attitude")
    m = compute_metrics(r, window_start=0.5)
    en = [3.0, 3.0, 0.0]
    assert m.samples == 3
    assert m.rms_position_error == pytest.approx(rms(en), **EXACT)
    assert m.rms_position_error_window == pytest.approx(rms(en[1:]), **EXACT)
    assert m.max_position_error == 3.0 and m.final_position_error == 0.0
    assert m.duration == 1.0
    assert m.rms_control == pytest.approx(tuple(rms(row[i] for row in U5[:3]) for i in range(4)), **EXACT)
    assert m.chattering == pytest.approx(tuple(sum(abs(U5[k][i] - U5[k - 1][i]) for k in (1, 2)) / 2
                                               for i in range(4)), **EXACT)
    assert m.diverged is True and m.divergence_time == 1.5 and m.divergence_reason == "attitude"


def test_divergence_after_the_last_command_keeps_every_command():
    """Divergence at the last state sample (k = N): all N commands were issued before it."""
    m = compute_metrics(run(T5, P5, U5, ref=REF5, divergence_index=4))
    assert m.samples == 4
    assert m.rms_control == pytest.approx(tuple(rms(row[i] for row in U5) for i in range(4)), **EXACT)


def test_no_valid_sample_gives_nan_not_an_error():
    """A run that diverged at its first sample: NaN indices, zero duration, no saturation."""
    lim = np.full(4, 10.0)
    m = compute_metrics(run(T5, P5, U5, divergence_index=0, lower=-lim, upper=lim), window_start=0.0)
    for v in (m.rms_position_error, m.rms_position_error_window, m.max_position_error, m.final_position_error,
              m.rms_yaw_error, m.max_yaw_error, m.rms_control_total, m.chattering_total,
              *m.rms_position_error_axes, *m.rms_control, *m.chattering):
        assert math.isnan(v)
    assert len(m.rms_control) == 4 and len(m.rms_position_error_axes) == 3 and len(m.chattering) == 4
    assert m.samples == 0 and m.duration == 0.0
    assert m.saturation_fraction == (0.0, 0.0, 0.0, 0.0)


def test_one_valid_sample_has_no_chattering():
    """One sample: indices of that sample; chattering (a difference of commands) is NaN."""
    m = compute_metrics(run(T5, P5, U5, ref=REF5, divergence_index=1))
    assert m.rms_position_error == 3.0 and m.max_position_error == 3.0 and m.duration == 0.0
    assert m.rms_control == pytest.approx((1.0, 0.0, 1.0, 0.5), **EXACT)
    assert len(m.chattering) == 4
    assert all(math.isnan(c) for c in m.chattering) and math.isnan(m.chattering_total)


@pytest.mark.parametrize("divergence_index", [0, 1, 2])
def test_short_runs_warn_nothing(divergence_index):
    """Runs with 0, 1 or 2 valid samples are measured without a numpy warning (an empty
    mean or max is not taken: NaN is set explicitly), and the per-channel tuples keep their
    lengths (3 axes, 4 channels)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = compute_metrics(run(T5, P5, U5, ref=REF5, divergence_index=divergence_index), window_start=1.9)
    assert (len(m.rms_position_error_axes), len(m.rms_control), len(m.chattering)) == (3, 4, 4)
    assert len(m.saturation_fraction) == 4


def test_window_without_valid_sample_is_nan():
    """Diverged before the window starts: the window RMS is NaN, the whole-run RMS is not."""
    m = compute_metrics(run(T5, P5, U5, ref=REF5, divergence_index=2), window_start=1.5)
    assert math.isnan(m.rms_position_error_window) and m.rms_position_error == 3.0


def test_saturation_fraction_counts_commands_at_a_limit_within_tolerance():
    """A command counts as saturated at a limit or within 1e-12 relative of it (relative to
    max(1, |limits|)): here limits +-1000, so within 1e-9; 1e-8 inside the range is not."""
    lo, hi = np.full(4, -1000.0), np.full(4, 1000.0)
    u = [[1000.0, -1000.0, 0.0, 1000.0 - 1e-8],
         [1000.0 - 2e-10, -1000.0 + 2e-10, 0.0, 999.0],
         [0.0, 1000.0, 0.0, -1000.0 + 1e-8],
         [1500.0, -2000.0, 0.0, 0.0]]  # beyond the limit counts too
    m = compute_metrics(run(T5, P5, u, lower=lo, upper=hi))
    assert m.saturation_fraction == (0.75, 1.0, 0.0, 0.0)
    # limits of magnitude below 1: the tolerance is absolute, 1e-12
    small = compute_metrics(run(T5, P5, [[0.1 - 5e-13, 0.1 - 1.5e-12, -0.1 + 5e-13, -0.1 + 1.5e-12]] * 4,
                                lower=np.full(4, -0.1), upper=np.full(4, 0.1)))
    assert small.saturation_fraction == (1.0, 0.0, 1.0, 0.0)
    # the tolerance band is closed: a command exactly at limit -+ tolerance counts
    tol = 1e-12 * 1000.0
    edge = compute_metrics(run(T5, P5, [[-1000.0 + tol, 1000.0 - tol, -1000.0 + 2 * tol, 0.0]] * 4,
                               lower=lo, upper=hi))
    assert edge.saturation_fraction == (1.0, 1.0, 0.0, 0.0)
    # only one side given: no saturation is counted
    one = compute_metrics(run(T5, P5, u, lower=lo, upper=None))
    assert one.saturation_fraction == (0.0, 0.0, 0.0, 0.0)


def test_duration_is_the_span_of_the_valid_samples():
    """duration = t_last - t_first of the samples used (here a run whose clock starts at
    5 s, so the span is not the last time)."""
    t = [5.0 + v for v in T5]
    assert compute_metrics(run(t, P5, U5)).duration == 2.0
    assert compute_metrics(run(t, P5, U5, divergence_index=2)).duration == 0.5


def test_to_dict_is_plain_data():
    """to_dict: every field, tuples as lists, values unchanged."""
    m = compute_metrics(run(T5, P5, U5, ref=REF5))
    d = m.to_dict()
    assert list(d) == [f for f in Metrics.__dataclass_fields__]
    assert d["rms_position_error_axes"] == list(m.rms_position_error_axes)
    assert d["rms_control"] == list(m.rms_control) and isinstance(d["chattering"], list)
    assert d["design"] == "hand" and d["samples"] == 5 and d["divergence_time"] is None


# ----------------------------------------------------------------------- display forms
# Source: the docstrings of Metrics.flat / to_dataframe (one flat row, every index named
# with its unit, tuples split by axis x, y, z or channel col, lon, lat, ped; design,
# diverged and divergence_reason without a unit) and the units of the Metrics attributes
# (m, rad, s; commands u_c are angles, Sec. 2; fractions and counts "-").

FLAT_COLUMNS = [
    "rms_position_error [m]", "rms_position_error_x [m]", "rms_position_error_y [m]",
    "rms_position_error_z [m]", "rms_position_error_window [m]", "window_start [s]",
    "max_position_error [m]", "final_position_error [m]", "rms_yaw_error [rad]", "max_yaw_error [rad]",
    "rms_control_col [rad]", "rms_control_lon [rad]", "rms_control_lat [rad]", "rms_control_ped [rad]",
    "rms_control_total [rad]",
    "chattering_col [rad]", "chattering_lon [rad]", "chattering_lat [rad]", "chattering_ped [rad]",
    "chattering_total [rad]",
    "saturation_fraction_col [-]", "saturation_fraction_lon [-]", "saturation_fraction_lat [-]",
    "saturation_fraction_ped [-]",
    "samples [-]", "duration [s]", "diverged", "divergence_time [s]", "divergence_reason",
    # the actuation indices (docs/actuation.md), per command
    *(f"{name}_{c} [{unit}]" for name, unit in (("rms_rate", "rad/s"), ("total_variation", "rad/s"),
                                                ("at_amplitude_limit", "-"), ("at_rate_limit", "-"),
                                                ("high_frequency_power", "-"), ("high_frequency_cutoff", "Hz"))
      for c in ("col", "lon", "lat", "ped")),
    "actuation", "actuation_detail",
]


def test_flat_row_names_every_index_with_its_unit():
    """flat(): the columns above in field order, values unchanged; a run without divergence
    has divergence_time NaN (not None, so the column stays numeric), a diverged one its time."""
    m = compute_metrics(run(T5, P5, U5, ref=REF5), window_start=1.0)
    flat = m.flat()
    assert list(flat) == FLAT_COLUMNS
    assert flat["rms_position_error [m]"] == m.rms_position_error
    assert [flat[f"rms_position_error_{a} [m]"] for a in "xyz"] == list(m.rms_position_error_axes)
    assert [flat[f"chattering_{c} [rad]"] for c in ("col", "lon", "lat", "ped")] == list(m.chattering)
    assert flat["samples [-]"] == 5 and flat["diverged"] is False and flat["divergence_reason"] is None
    assert math.isnan(flat["divergence_time [s]"])
    d = compute_metrics(run(T5, P5, U5, ref=REF5, divergence_index=3, reason="attitude"))
    assert d.flat()["divergence_time [s]"] == 1.5 and d.flat()["divergence_reason"] == "attitude"


def test_dataframe_is_one_row_indexed_by_design():
    pd = pytest.importorskip("pandas")
    m = compute_metrics(run(T5, P5, U5, ref=REF5, design="pp"))
    df = m.to_dataframe()
    assert isinstance(df, pd.DataFrame) and df.shape == (1, len(FLAT_COLUMNS))
    assert df.index.name == "design" and list(df.index) == ["pp"]
    assert list(df.columns) == FLAT_COLUMNS
    assert df.loc["pp", "rms_position_error [m]"] == m.rms_position_error


def test_repr_says_whether_and_when_the_run_diverged():
    """One line: design, the main indices to 4 significant digits, and the divergence in
    words ("not diverged", "diverged at t=1.5 s", or "diverged" when the time is unknown)."""
    m = compute_metrics(run(T5, P5, U5, ref=REF5, design="pp"), window_start=1.0)
    text = repr(m)
    assert text.startswith("Metrics('pp', rms=") and text.endswith(", samples=5, not diverged)")
    assert f"rms={m.rms_position_error:.4g} m" in text and "(t >= 1 s)" in text
    d = compute_metrics(run(T5, P5, U5, ref=REF5, divergence_index=3))
    assert repr(d).endswith(", samples=3, diverged at t=1.5 s)")
    unknown = dataclasses.replace(d, divergence_time=None)
    assert repr(unknown).endswith(", samples=3, diverged)")


def test_html_table_has_the_design_and_every_flat_value():
    """_repr_html_: a table captioned "Metrics" whose rows are the design then the flat
    columns, floats to 4 significant digits, None as "-"."""
    m = compute_metrics(run(T5, P5, U5, ref=REF5, design="pp"), window_start=1.0)
    html = m._repr_html_()
    assert html.startswith("<table><caption>Metrics</caption><tbody><tr><th>design</th><td>pp</td></tr>")
    assert html.count("<tr>") == 1 + len(FLAT_COLUMNS)
    assert f"<tr><th>rms_position_error [m]</th><td>{m.rms_position_error:.4g}</td></tr>" in html
    assert "<tr><th>samples [-]</th><td>5</td></tr>" in html
    assert "<tr><th>divergence_reason</th><td>-</td></tr>" in html
    assert "<tr><th>diverged</th><td>False</td></tr>" in html
