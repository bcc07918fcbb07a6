"""The pieces of workbench/simulation/metrics.py behind the actuation verdict, on analytic cases.

Source: the docstrings of metrics.py and docs/actuation.md: a command is at an amplitude
limit within 1e-12 relative of it, the tolerance scaled by the larger *finite* limit (at
least 1); the verdict is "chattering" (more than CHATTERING_HIGH_FREQUENCY of the variance
above the cut-off *and* more than CHATTERING_VARIATION ranges per second, the command with
the most ranges named) over "saturated" (more than SATURATED_FRACTION of the window at an
amplitude or rate limit, the command most at a limit named, "amplitude" on a tie) over "ok";
the cut-off is the servo bandwidth / 2 pi where known and positive, else DEFAULT_CUTOFF_HZ;
the window starts at 10 s for runs longer than 10 s; the amplitude spectrum shows a sine of
amplitude A on a bin as A (scipy.signal.periodogram, and an independent numpy rfft here).

Written for the mutation measurement of 2026-12-18 (docs/mutation.md): each test kills
mutants that survived the fast selection.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from workbench.simulation.metrics import (
    ACTUATION_FIELDS,
    CHATTERING_HIGH_FREQUENCY,
    CHATTERING_VARIATION,
    DEFAULT_CUTOFF_HZ,
    SATURATED_FRACTION,
    Metrics,
    _at_amplitude_limit,
    _per_command,
    _verdict,
    amplitude_spectrum,
    default_window_start,
    high_frequency_cutoff,
)

CUT = np.array([5.0, 6.0, 7.0, 8.0])
TV = np.array([10.0, 20.0, 30.0, 40.0])
SPAN = np.array([1.0, 2.0, 0.5, 0.25])
ZERO = np.zeros(4)


# ----------------------------------------------------------------------------- _verdict
def test_thresholds_are_the_ones_the_tests_assume():
    assert (CHATTERING_HIGH_FREQUENCY, CHATTERING_VARIATION, SATURATED_FRACTION) == (0.1, 100.0, 0.05)


def test_chattering_needs_both_shares_above_and_names_the_command_with_most_ranges():
    """Only lat (hf 0.5 > 0.1 and 300 > 100 ranges per second) and ped chatter: col has 150
    ranges but hf exactly 0.1, lon hf 0.5 but exactly 100 ranges, and a command with much
    variation and no high-frequency power does not chatter; lat has the most ranges."""
    hf = np.array([0.1, 0.5, 0.5, 0.3])
    swings = np.array([150.0, 100.0, 300.0, 200.0])
    verdict, detail = _verdict(hf, swings, ZERO, ZERO, CUT, TV, SPAN)
    assert verdict == "chattering"
    assert detail == ("lat: 50 % of the variance above 7 Hz, total variation 30 rad/s = 300 ranges of 0.5 rad "
                      "per s")
    # exactly at the thresholds alone: not chattering (and no command at a limit: ok)
    assert _verdict(np.array([0.1, 0.5, 0.0, 0.0]), np.array([1e4, 100.0, 1e4, 0.0]), ZERO, ZERO,
                    CUT, TV, SPAN)[0] == "ok"
    # the first command chatters, the others more but without power above the cut-off
    assert _verdict(np.array([0.2, 0.0, 0.0, 0.0]), np.array([101.0, 1e4, 1e4, 1e4]), ZERO, ZERO,
                    CUT, TV, SPAN)[1].startswith("col: 20 % of the variance")


def test_saturated_names_the_command_most_at_a_limit_and_which_limit():
    """col is at a limit exactly 5 % (not more: not saturated), lon 20 %, lat 30 % (its rate
    limit, 10 % at the amplitude), ped 6 %: lat, rate. On a tie the amplitude limit is named."""
    at_amp = np.array([0.05, 0.2, 0.1, 0.0])
    at_rate = np.array([0.0, 0.2, 0.3, 0.06])
    assert _verdict(ZERO, ZERO, at_amp, at_rate, CUT, TV, SPAN) == (
        "saturated", "lat: at its rate limit 30 % of the window")
    assert _verdict(ZERO, ZERO, np.array([0.0, 0.2, 0.0, 0.0]), np.array([0.0, 0.2, 0.0, 0.0]), CUT, TV, SPAN) == (
        "saturated", "lon: at its amplitude limit 20 % of the window")
    assert _verdict(ZERO, ZERO, np.array([0.07, 0.0, 0.0, 0.0]), np.array([0.0, 0.06, 0.0, 0.0]), CUT, TV, SPAN) == (
        "saturated", "col: at its amplitude limit 7 % of the window")
    assert _verdict(ZERO, ZERO, np.array([0.05, 0.0, 0.0, 0.0]), ZERO, CUT, TV, SPAN)[0] == "ok"
    # chattering wins over saturated
    assert _verdict(np.array([0.0, 0.0, 0.0, 0.5]), np.array([0.0, 0.0, 0.0, 200.0]), at_amp, at_rate,
                    CUT, TV, SPAN)[0] == "chattering"


def test_ok_states_the_largest_high_frequency_power_and_the_largest_share_at_a_limit():
    verdict, detail = _verdict(np.array([0.01, 0.05, 0.02, 0.0]), ZERO, np.array([0.0, 0.01, 0.04, 0.0]),
                               np.array([0.02, 0.0, 0.0, 0.03]), CUT, TV, SPAN)
    assert (verdict, detail) == ("ok", "largest high-frequency power lon 5 %, at a limit at most 4 %")


# ----------------------------------------------------------------------------- _at_amplitude_limit
def test_at_amplitude_limit_band_is_1e_12_of_the_larger_finite_limit():
    """Per command the band is [lo, lo + tol] and [hi - tol, hi] (and beyond), tol = 1e-12
    max(1, |lo|, |hi|) over the finite limits: col [-1000, 1] (tol 1e-9), lon [-0.5, 0.25]
    (tol 1e-12: the floor), lat [-inf, 1000] (tol 1e-9: the infinite limit does not count
    and is never reached), ped [0, inf] (tol 1e-12). Five samples per command: at lo + tol,
    lo + tol / 2 and at hi - tol / 2 (in), at lo + 2 tol and hi - 2 tol (out)."""
    lo = np.array([-1000.0, -0.5, -np.inf, 0.0])
    hi = np.array([1.0, 0.25, 1000.0, np.inf])
    tol = 1e-12 * np.array([1000.0, 1.0, 1000.0, 1.0])
    base_lo = np.where(np.isfinite(lo), lo, -5.0)
    base_hi = np.where(np.isfinite(hi), hi, 5.0)
    uT = np.stack([base_lo + tol, base_lo + tol / 2, base_hi - tol / 2, base_lo + 2 * tol, base_hi - 2 * tol], axis=1)
    want = np.array([[True, True, True, False, False],
                     [True, True, True, False, False],
                     [False, False, True, False, False],   # no lower limit; hi - tol/2 in
                     [True, True, False, False, False]])   # no upper limit
    np.testing.assert_array_equal(_at_amplitude_limit(uT, lo, hi), want)
    # the limits may be given as any sequence of 4 (the result is per command and sample)
    np.testing.assert_array_equal(_at_amplitude_limit(uT, list(lo), tuple(hi)), want)


def test_at_amplitude_limit_is_never_reached_through_an_infinite_limit():
    """An infinite limit is never reached, and a command beyond a finite limit is at it."""
    uT = np.array([[-1e300, 0.0, 1e300]] * 4)
    got = _at_amplitude_limit(uT, [-np.inf, -1.0, -np.inf, -np.inf], [np.inf, 1.0, 2.0, np.inf])
    np.testing.assert_array_equal(got, [[False, False, False], [True, False, True],
                                        [False, False, True], [False, False, False]])


# ----------------------------------------------------------------------------- cut-off, window
def test_cutoff_is_the_known_positive_servo_bandwidth_in_hz():
    """bandwidth (rad/s) / 2 pi where finite and positive: 2 pi 5 -> 5 Hz, 2 pi 0.5 -> 0.5 Hz;
    0 and inf -> the default; the same for a column of bandwidths; no bandwidth (None or no
    attribute) -> the default everywhere."""
    res = SimpleNamespace(actuator_bandwidth=[2 * math.pi * 5.0, 0.0, math.inf, 2 * math.pi * 0.5])
    np.testing.assert_allclose(high_frequency_cutoff(res), [5.0, DEFAULT_CUTOFF_HZ, DEFAULT_CUTOFF_HZ, 0.5],
                               rtol=1e-15)
    column = SimpleNamespace(actuator_bandwidth=np.array(res.actuator_bandwidth).reshape(4, 1))
    np.testing.assert_array_equal(high_frequency_cutoff(column), high_frequency_cutoff(res))
    for res in (SimpleNamespace(actuator_bandwidth=None), SimpleNamespace()):
        np.testing.assert_array_equal(high_frequency_cutoff(res), np.full(4, DEFAULT_CUTOFF_HZ))
    assert high_frequency_cutoff(SimpleNamespace()).shape == (4,)


def test_default_window_starts_at_10_s_for_runs_longer_than_10_s():
    assert default_window_start(np.array([0.0, 5.0, 10.0])) == 0.0
    assert default_window_start(np.array([0.0, 5.0, 10.5])) == 10.0
    assert default_window_start(np.array([0.0, 10.5, 10.75])) == 10.0
    assert default_window_start(np.array([0.0, 1.0, 2.0, 30.0])) == 10.0
    assert default_window_start(np.array([0.0, 0.001])) == 0.0


# ----------------------------------------------------------------------------- amplitude spectrum
def test_amplitude_spectrum_per_column_against_numpy():
    """Two commands of 200 samples at Ts = 0.01 s (bins of 0.5 Hz): 0.3 + 2 sin(2 pi 5 t) and
    0.5 cos(2 pi 12.5 t). The spectrum is per column (axis 0), the mean removed (bin 0 is 0),
    the frequencies those of numpy's rfftfreq at fs = 100 Hz, and the amplitudes numpy's
    2 |X_k| / K (a sine of amplitude A on a bin shows A): 2 at 5 Hz, 0.5 at 12.5 Hz."""
    ts, n = 0.01, 200
    t = np.arange(n) * ts
    u = np.stack([0.3 + 2.0 * np.sin(2 * np.pi * 5.0 * t), 0.5 * np.cos(2 * np.pi * 12.5 * t)], axis=1)
    f, amp = amplitude_spectrum(u, ts)
    np.testing.assert_allclose(f, np.fft.rfftfreq(n, d=ts), rtol=1e-15)
    assert amp.shape == (n // 2 + 1, 2)
    X = np.fft.rfft(u - u.mean(axis=0), axis=0)
    want = 2.0 * np.abs(X) / n
    want[0] /= 2.0
    want[-1] /= 2.0
    np.testing.assert_allclose(amp[1:-1], want[1:-1], rtol=1e-9, atol=1e-12)
    assert np.all(amp[0] < 1e-12)
    assert amp[10, 0] == pytest.approx(2.0, rel=1e-9) and amp[25, 1] == pytest.approx(0.5, rel=1e-9)


def test_amplitude_spectrum_is_computed_in_double_precision():
    """Commands in float32 (a log's channels) give the spectrum of their exact double values,
    in float64 (as the actuation indices: tests/test_actuation.py)."""
    u = np.random.default_rng(4).normal(size=(64, 4)).astype(np.float32)
    f, amp = amplitude_spectrum(u, 0.01)
    f64, amp64 = amplitude_spectrum(u.astype(float), 0.01)
    assert amp.dtype == np.float64
    np.testing.assert_array_equal(f, f64)
    np.testing.assert_array_equal(amp, amp64)


# ----------------------------------------------------------------------------- per-command attributes
def test_per_command_attributes_read_their_entry_and_state_it():
    """``_per_command(name, i)`` is the attribute ``<name>_<command>`` of Metrics (the columns
    of metrics.csv): it reads entry i of the tuple ``name`` and its doc names the entry, the
    command and the unit (metrics.py builds them at import; called here at test time too)."""
    row = SimpleNamespace(**{f: (1.0, 2.0, 3.0, 4.0) for f in ACTUATION_FIELDS})
    p = _per_command("rms_rate", 2)
    assert isinstance(p, property) and p.fget(row) == 3.0
    assert p.__doc__ == "``rms_rate[2]`` (lat), rad/s"
    assert _per_command("high_frequency_cutoff", 0).__doc__ == "``high_frequency_cutoff[0]`` (col), Hz"
    assert Metrics.at_rate_limit_ped.fget(row) == 4.0 and Metrics.at_rate_limit_ped.__doc__ == "``at_rate_limit[3]`` (ped), -"
