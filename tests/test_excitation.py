"""Identification inputs (workbench.identification.excitation) and their injection in the loop.

Each test names its source: the definition of the signal (Tischler & Remple, "Aircraft and
Rotorcraft System Identification": the 3-2-1-1 and the exponential sweep), Table 1 of the
paper for the default amplitudes, the airframe files for the limits, the flight-test
computer's sum (command + excitation before the servos, docs/excitation.md) for the loop.
The bug planted once to watch the injection tests fail is named in their docstring.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.cli import main
from workbench.design import load_design
from workbench.errors import ConfigError
from workbench.identification.excitation import (
    LIMIT_FRACTION,
    InputSequence,
    doublet_3211,
    excitation_sequence,
    frequency_sweep,
    sweep_frequency,
)
from workbench.model import load_airframe
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.build_cache import compile_count
from workbench.simulation.disturbances import WindModel
from workbench.simulation.linear import linearize_loop
from workbench.simulation.references import hover
from workbench.simulation.sensors import SensorChannel, SensorModel
from workbench.study import load_study

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "jiang2019.yaml"
SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
COUPLED = ROOT / "tests" / "data" / "coupled.yaml"
DESIGN = ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml"
NO_WIND = WindModel(mean=(0.0, 0.0), sigma=0.0)
TS = 0.001


# ============================================================================ the signals
def _runs(x: np.ndarray) -> list[tuple[float, int]]:
    """(value, length) of each run of equal consecutive samples."""
    edges = np.flatnonzero(np.diff(x) != 0) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, x.size]
    return [(float(x[a]), int(b - a)) for a, b in zip(starts, ends)]


def test_3211_has_widths_3_2_1_1_and_alternating_signs():
    """Source: the definition of the 3-2-1-1 (Tischler & Remple; Koehler): pulses of widths
    3T, 2T, T, T with signs +, -, +, -, amplitude a. T = 0.2 s at 1 ms is 200 samples; a
    pulse that is not a whole number of samples is refused."""
    a = 0.05
    assert _runs(doublet_3211(0.2, a, TS)) == [(a, 600), (-a, 400), (a, 200), (-a, 200)]
    assert _runs(doublet_3211(0.03, 0.1, 0.01)) == [(0.1, 9), (-0.1, 6), (0.1, 3), (-0.1, 3)]
    with pytest.raises(ConfigError, match="whole number"):
        doublet_3211(0.2005, a, TS)


def test_3211_energy_is_flat_over_a_decade_around_1_6_over_t():
    """Source: the pulse-width rule of docs/excitation.md (T = 1.6 / omega for a corner omega):
    the energy spectrum |U(omega)|^2 of a 3-2-1-1 of T = 1 s, computed here by its Fourier
    integral, is within 3 dB of its peak from 0.28 to 2.6 rad/s, one band that holds 1.6/T."""
    u = doublet_3211(1.0, 1.0, TS)
    t = np.arange(u.size) * TS
    w = np.linspace(0.05, 6.0, 1200)
    power = np.abs(np.exp(-1j * np.outer(w, t)) @ u * TS) ** 2
    band = w[power >= power.max() / 10 ** 0.3]
    assert band.size == np.ptp(np.flatnonzero(power >= power.max() / 10 ** 0.3)) + 1  # one interval
    assert band[0] == pytest.approx(0.285, abs=0.01) and band[-1] == pytest.approx(2.64, abs=0.01)
    assert band[0] < 1.6 < band[-1]


def test_sweep_frequency_measured_from_zero_crossings_runs_from_f_min_to_f_max():
    """Source: Tischler's sweep (two periods at f_min, then f = f_min + K (f_max - f_min),
    K = (exp(4 tau / T_s) - 1) / (exp(4) - 1)). Measured: the frequency between successive
    zero crossings (linearly interpolated), 1 / (2 dt), against the formula at the midpoint:
    within 0.5 % everywhere (measured 0.41 %; the mean correction moves the crossings of
    the slow start a little); 0.2 Hz during the low periods, 5 Hz (to 2 %) at the end;
    never above the amplitude, reaching it; zero mean; 0 at both ends."""
    f_min, f_max, a = 0.2, 5.0, 0.1
    s = frequency_sweep(30.0, TS, f_min, f_max, a)
    t = np.arange(s.size) * TS
    assert s.size == 30000 and s[0] == 0.0 and s[-1] == 0.0
    assert np.max(np.abs(s)) <= a and np.max(np.abs(s)) > 0.99 * a
    assert abs(np.mean(s)) < 1e-12 * a
    k = np.flatnonzero(np.sign(s[1:-1]) * np.sign(s[2:]) < 0) + 1
    tc = t[k] - s[k] / (s[k + 1] - s[k]) * TS
    f = 0.5 / np.diff(tc)
    mid = 0.5 * (tc[1:] + tc[:-1])
    want = sweep_frequency(mid, t[-1], f_min, f_max)
    assert np.max(np.abs(f / want - 1)) < 5e-3
    assert np.all(np.abs(f[mid < 2 / f_min] / f_min - 1) < 5e-3)
    assert abs(f[-1] / f_max - 1) < 0.02 and np.all(np.diff(want) >= 0)
    with pytest.raises(ConfigError, match="samples per"):
        frequency_sweep(30.0, 0.01, f_min, 25.0, a)  # 25 Hz at 100 Hz: 4 samples per period


def test_default_amplitudes_follow_table_1_without_limits():
    """Source: Table 1 (models/jiang2019.yaml) and the rules of docs/excitation.md: the steady
    rate |B_ij / A_ii| a = 0.5 rad/s, i.e. a_lon = 0.5 x 25.5048 / 894.5, a_lat = 0.5 x 48.1757
    / 1689.5, a_ped = 0.5 x 0.9808 / 135.8; the vertical acceleration |Z_col| a_col = 1 m/s^2.
    Pulse widths 1.6 (1/|A_ii| + tau_f) for the cyclics: 1.6 x (1/25.5048 + 0.1) s, rounded to
    the sample."""
    af = load_airframe(PAPER)
    seq = excitation_sequence(af, kind="3211", sample_time=TS)
    peak = np.max(np.abs(seq.u), axis=0)
    want = [1 / 131.4125, 0.5 * 25.5048 / 894.5, 0.5 * 48.1757 / 1689.5, 0.5 * 0.9808 / 135.8]
    assert np.allclose(peak, want, rtol=1e-12)
    lon = seq.settings["per_input"]["lon"]
    assert lon["pulse"] == pytest.approx(round(1.6 * (1 / 25.5048 + 0.1) / TS) * TS, abs=1e-12)
    assert np.all(np.count_nonzero(seq.u, axis=1) <= 1)  # one input at a time


@pytest.mark.parametrize("path", [SERVOS, COUPLED], ids=["jiang2019_servos", "coupled"])
def test_amplitudes_stay_inside_the_actuator_limits(path):
    """Source: the actuator limits of models/jiang2019_servos.yaml and tests/data/coupled.yaml:
    every sample of the default sequence (3-2-1-1 and sweep of every input), and of one with
    the largest explicit amplitude allowed, is within LIMIT_FRACTION (0.5) of the distance
    from trim (0) to the nearer limit; one input at a time."""
    af = load_airframe(path)
    bound = LIMIT_FRACTION * np.minimum(-af.actuator_lower, af.actuator_upper)
    seq = excitation_sequence(af, kind="both", sample_time=0.01)
    assert np.all(np.abs(seq.u) <= bound * (1 + 1e-12))
    assert np.all(np.count_nonzero(seq.u, axis=1) <= 1)
    big = excitation_sequence(af, kind="3211", sample_time=0.01, amplitude=dict(zip(("col", "lon", "lat", "ped"), bound)))
    assert np.allclose(np.max(np.abs(big.u), axis=0), bound, rtol=1e-12)


def test_explicit_amplitude_over_a_limit_is_a_config_error_naming_the_input():
    """Source: models/jiang2019_servos.yaml, lon limits [-0.30, 0.30] rad: at most 0.15 rad
    (half the distance to the nearer limit); 0.2 rad on lon is refused with a one-line error
    naming lon, also when given for every input."""
    af = load_airframe(SERVOS)
    with pytest.raises(ConfigError) as info:
        excitation_sequence(af, inputs=("lon",), kind="3211", sample_time=TS, amplitude={"lon": 0.2})
    assert "lon" in str(info.value) and "0.15" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="col"):  # col: nearer limit -0.15 rad, so at most 0.075
        excitation_sequence(af, kind="3211", sample_time=TS, amplitude=0.1)
    with pytest.raises(ConfigError, match="inputs"):
        excitation_sequence(af, inputs=("lon", "roll"), sample_time=TS)


# ============================================================================ the sequence
def test_csv_round_trip_and_held_values(tmp_path):
    """Source: the format of docs/excitation.md (t, col, lon, lat, ped in s and rad, %.17g):
    written and read back bit for bit, with its descriptions and settings; value_at holds the
    latest sample, 0 before the start and from the end (last sample + one interval) on;
    shifted moves it in time. A header with units as in a plain-CSV log (``lon [deg]``) is
    converted."""
    seq = excitation_sequence(load_airframe(COUPLED), inputs=("lat", "col"), kind="both", sample_time=0.01)
    seq.to_csv(tmp_path / "e.csv")
    assert (tmp_path / "e.csv").read_text().splitlines()[0] == "t,col,lon,lat,ped"
    back = InputSequence.from_csv(tmp_path / "e.csv")
    assert np.array_equal(back.t, seq.t) and np.array_equal(back.u, seq.u)
    assert back.descriptions == seq.descriptions and back.settings["per_input"] == seq.settings["per_input"]
    s = InputSequence([0.0, 0.1, 0.2], [[0, 1, 0, 0], [0, 2, 0, 0], [0, 3, 0, 0]])
    got = s.value_at(np.array([-0.01, 0.0, 0.05, 0.1, 0.2999, 0.3, 1.0]))[:, 1]
    assert got.tolist() == [0, 1, 1, 2, 3, 0, 0]
    assert s.shifted(2.0).value_at(2.1)[1] == 2 and s.shifted(2.0).value_at(0.1)[1] == 0
    (tmp_path / "deg.csv").write_text("t [s],col,lon [deg],lat,ped\n0,0,180,0,0\n1,0,0,0,0\n")
    assert InputSequence.from_csv(tmp_path / "deg.csv").u[0, 1] == np.pi


@pytest.mark.parametrize("text, key, what", [
    (None, None, "file not found"),
    ("t,col,lon,lat\n0,0,0,0\n1,0,0,0\n", "ped", "expected one column ped"),
    ("t,col,lon,lat,ped\n0,0,x,0,0\n1,0,0,0,0\n", "lon", "row 2"),
    ("t,col,lon,lat,ped\n0,0,0,0,0\n1,0,0,nan,0\n", "lat", "row 3"),
    ("t,col,lon,lat,ped\n0,0,0,0,0\n0,0,0,0,0\n", "t", "strictly increasing"),
    ("t,col,lon,lat,ped\n0,0,0,0,0\n", None, "at least 2"),
    ("t,col [rad/s],lon,lat,ped\n0,0,0,0,0\n1,0,0,0,0\n", "col", "unknown unit"),
])
def test_bad_csv_is_one_config_error_naming_file_and_column(tmp_path, text, key, what):
    """Source: the CSV rules of docs/excitation.md: each bad file is one ConfigError of one
    line naming the file and (where there is one) the column."""
    p = tmp_path / "bad.csv"
    if text is not None:
        p.write_text(text)
    with pytest.raises(ConfigError, match=what) as info:
        InputSequence.from_csv(p)
    assert info.value.file == str(p) and info.value.key == key and "\n" not in str(info.value)


# ============================================================================ injection
@pytest.fixture(scope="module")
def paper_loop():
    """PP + output ISM on Table 1 at hover, no wind, no model error; excited loop and plain loop."""
    design = load_design(DESIGN, airframe=load_airframe(PAPER))
    base = Scenario(duration=1.5, reference=hover(), wind=NO_WIND, uncertainty="none")
    seq = excitation_sequence(design.airframe, inputs=("lon",), kind="3211", sample_time=TS)
    excited = Scenario(duration=1.5, reference=hover(), wind=NO_WIND, uncertainty="none", excitation=seq)
    return design, base, excited, ClosedLoop.for_scenario(design, base), ClosedLoop.for_scenario(design, excited)


def test_injected_sample_is_the_sequence_until_the_controller_reacts(paper_loop):
    """Source: the flight-test computer's sum u = u_controller + e (docs/excitation.md): with
    the same plant state at the first sample k0 of the 3-2-1-1 (1 s, after the quiet lead),
    ``u_excited[k0] == u_plain[k0] + e[k0]`` to the bit; before k0 the two runs are equal to
    the bit; after k0 the controller reacts (the difference is no longer e).

    Planted: the excitation read one sample late (``t[:N] - Ts`` in realism.run_inputs): the
    difference at k0 is 0, fails."""
    _, base, excited, plain, loop = paper_loop
    r0, r1 = plain.run(base), loop.run(excited)
    e = excited.excitation.value_at(r1.t[:-1])
    k0 = int(np.flatnonzero(e[:, 1])[0])
    assert k0 == 1000 and e[k0, 1] > 0
    assert np.array_equal(r1.u[:k0], r0.u[:k0]) and np.array_equal(r1.x[: k0 + 1], r0.x[: k0 + 1])
    assert np.array_equal(r1.u[k0], r0.u[k0] + e[k0])
    assert not np.allclose(r1.u[k0 + 50] - r0.u[k0 + 50], e[k0 + 50], atol=1e-6)
    assert r1.settings["excitation"]["sha256"] == excited.excitation.digest() and "excitation" not in r0.settings


def test_one_loop_serves_every_sequence(paper_loop):
    """Source: the excitation is data of ``exo`` (docs/excitation.md): a second, different
    sequence runs on the same built loop without compiling (compile_count unchanged, the same
    library key), and a loop built afresh for it generates the same C (same key)."""
    design, _, excited, _, loop = paper_loop
    loop.run(excited)
    other = Scenario(duration=1.5, reference=hover(), wind=NO_WIND, uncertainty="none",
                     excitation=excitation_sequence(design.airframe, inputs=("ped", "lat"), kind="3211",
                                                    sample_time=0.01, lead=0.5))
    assert other != excited and hash(other) != hash(excited) and loop.matches(other)
    before = compile_count()
    r1, r2 = loop.run(excited), loop.run(other)
    r3 = ClosedLoop.for_scenario(design, other).run(other)
    assert compile_count() == before
    assert r1.settings["build"]["key"] == r2.settings["build"]["key"] == r3.settings["build"]["key"]
    assert not np.array_equal(r1.u, r2.u)


def test_without_excitation_the_loop_is_unchanged(paper_loop):
    """Source: the rule that excitation=None changes nothing (tests/test_pinned.py and
    tests/test_behaviour_unchanged.py pin the numbers): the plain loop keeps the wind alone as
    its per-sample input and its Function names; an excited loop flying an all-zero sequence
    gives the plain loop's results to the bit; a scenario with an excitation does not match a
    plain loop."""
    design, base, _, plain, loop = paper_loop
    assert plain.n_exo == 2 and plain.step.name_in() == ["x", "ctrl_state", "ref", "wind"]
    assert "excited" not in plain.step.name() and loop.n_exo == 6 and loop.step.name().endswith("_excited")
    zero = Scenario(duration=1.5, reference=hover(), wind=NO_WIND, uncertainty="none",
                    excitation=InputSequence([0.0, 1.0], np.zeros((2, 4))))
    r0, rz = plain.run(base), loop.run(zero)
    assert np.array_equal(r0.u, rz.u) and np.array_equal(r0.x, rz.x)
    assert not plain.matches(zero) and not loop.matches(base)


def test_sum_goes_through_delay_and_limits_and_linearisation_ignores_it():
    """Source: docs/excitation.md, the injection point: the sum is the command, so with one
    sample of computation delay it reaches the servos one sample later (plant states equal
    through k0 + 1, not at k0 + 2), and it is clipped to the actuator limits
    (models/jiang2019_servos.yaml, lon at most 0.30 rad); the exo layout with sensors is
    [wind | excitation | bias + noise | flags] (a position bias and latency here: equal runs
    before k0). The hover linearisation of the excited loop is the plain loop's."""
    af = load_airframe(SERVOS)
    design = load_design(DESIGN, airframe=af)
    sens = SensorModel(position=SensorChannel(bias=(0.01, 0.0, 0.0), latency=1), computation_delay=1)
    kw = dict(duration=0.5, reference=hover(), wind=NO_WIND, uncertainty="none", sensors=sens)
    e = np.zeros((2, 4))
    e[0, 1] = 0.01
    base, exc = Scenario(**kw), Scenario(**kw, excitation=InputSequence([0.2, 0.3], e))
    plain, loop = ClosedLoop.for_scenario(design, base), ClosedLoop.for_scenario(design, exc)
    r0, r1 = plain.run(base), loop.run(exc)
    k0 = 200
    assert np.array_equal(r1.u[:k0], r0.u[:k0]) and np.array_equal(r1.u[k0], r0.u[k0] + e[0])
    assert np.array_equal(r1.x[: k0 + 2], r0.x[: k0 + 2]) and not np.array_equal(r1.x[k0 + 2], r0.x[k0 + 2])
    big = e.copy()
    big[0, 1] = 0.5
    rb = loop.run(Scenario(**kw, excitation=InputSequence([0.2, 0.3], big)))
    assert rb.u[k0, 1] == 0.30
    la, lb = linearize_loop(plain), linearize_loop(loop)
    assert np.array_equal(la.jacobian, lb.jacobian) and np.array_equal(la.B, lb.B) and np.array_equal(la.C, lb.C)


# ============================================================================ study and CLI
def _study(tmp_path: Path, excitation: dict | None, duration: float = 10.0) -> Path:
    data = {"name": "t", "airframe": os.path.relpath(PAPER, tmp_path), "designs": [os.path.relpath(DESIGN, tmp_path)],
            "scenario": {"duration": duration, "reference": {"type": "hover"}}}
    if excitation is not None:
        data["scenario"]["excitation"] = excitation
    p = tmp_path / "study.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_study_excitation_block(tmp_path):
    """Source: the study file's ``scenario.excitation`` (docs/excitation.md): ``file`` relative
    to the study, ``start`` shifts it; a missing file, a bad column, start < 0, or a sequence
    ending after the run are one-line ConfigErrors naming the key."""
    InputSequence([0.0, 0.5, 1.0], [[0, 0.01, 0, 0], [0, -0.01, 0, 0], [0, 0, 0, 0]]).to_csv(tmp_path / "e.csv")
    study = load_study(_study(tmp_path, {"file": "e.csv", "start": 2.0}))
    assert study.scenario.excitation.t[0] == 2.0 and study.scenario.excitation.value_at(2.6)[1] == -0.01
    (tmp_path / "bad.csv").write_text("t,col,lon,lat\n0,0,0,0\n1,0,0,0\n")
    for block, key, what in [({"file": "none.csv"}, "scenario.excitation.file", "not found"),
                             ({"file": "bad.csv"}, "scenario.excitation.file", "column ped"),
                             ({"file": "e.csv", "start": -1.0}, "scenario.excitation.start", "greater than or equal to 0"),
                             ({"file": "e.csv", "start": 9.5}, "scenario.excitation.start", "end by the end")]:
        with pytest.raises(ConfigError, match=what) as info:
            load_study(_study(tmp_path, block))
        assert info.value.key == key and "\n" not in str(info.value)


def test_cli_excite_writes_the_csv_and_a_hover_study_and_leaves_outputs_on_bad_input(tmp_path, capsys):
    """Source: the ``workbench excite`` contract (docs/excitation.md): OUT/excitation.csv, its
    settings (excitation.json) and OUT/<stem>_excite.yaml, a copy of the study at hover in zero
    wind with ``excitation:`` pointing at the CSV relative to it, which loads; bad input is one
    line on stderr, exit 2, and the outputs already there are unchanged."""
    study = _study(tmp_path, None)
    out = tmp_path / "out"
    assert main(["excite", "--airframe", str(PAPER), "-o", str(out), "--inputs", "lon,lat", "--kind", "3211",
                 "--study", str(study)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["excitation.csv", "excitation.json", "study_excite.yaml"]
    loaded = load_study(out / "study_excite.yaml")
    sc = loaded.scenario
    assert sc.excitation.t[0] == 2.0 and sc.wind.sigma == 0 and tuple(sc.wind.mean) == (0.0, 0.0)
    assert np.array_equal(sc.excitation.u, InputSequence.from_csv(out / "excitation.csv").u)
    assert sc.excitation.end <= sc.duration and sc.reference.function()(0.0).full().ravel()[:3].tolist() == [0, 0, 0]
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    for bad in (["--amplitude", "x"], ["--inputs", "lon,roll"], ["--sample-time", "-1"]):
        assert main(["excite", "--airframe", str(SERVOS), "-o", str(out), "--study", str(study), *bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1
    assert main(["excite", "--airframe", str(SERVOS), "-o", str(out), "--amplitude", "lon=0.2"]) == 2
    assert "lon" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_campaigns_study_hash_covers_the_excitation_csv(tmp_path):
    """A resumed campaign must be of the same study: the excitation CSV is one of the files a
    study names, so new samples in it change campaign.run.study_hash (the same samples do not)."""
    from workbench.campaign.run import study_hash

    study = yaml.safe_load((ROOT / "designs" / "jiang2019" / "study_hover.yaml").read_text())
    study.pop("montecarlo", None)
    study |= {"airframe": str(PAPER), "designs": [str(DESIGN)]}
    study["scenario"]["excitation"] = {"file": "e.csv", "start": 1.0}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(study))
    af = load_airframe(PAPER)
    excitation_sequence(af, kind="3211", sample_time=TS, pulse=0.1, gap=0.5).to_csv(tmp_path / "e.csv")
    first = study_hash(tmp_path / "s.yaml")
    excitation_sequence(af, kind="3211", sample_time=TS, pulse=0.1, gap=0.5).to_csv(tmp_path / "e.csv")
    assert study_hash(tmp_path / "s.yaml") == first
    excitation_sequence(af, kind="3211", sample_time=TS, pulse=0.1, gap=0.5, amplitude=0.001).to_csv(tmp_path / "e.csv")
    assert study_hash(tmp_path / "s.yaml") != first
