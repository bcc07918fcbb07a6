"""The readers of flight logs (workbench.identification.readers): every format becomes the same
FlightLog, and every bad log one LogError that names the file and the field.

Sources: the workbench's own series CSV (SimResult.to_csv and its sidecar, workbench/simulation/
result.py), whose numbers the simulation gives; the plain-CSV format and its units of
docs/identification.md#log-formats, with numbers built here; PX4 ULogs written by
tests/ulog_files.py after https://docs.px4.io/main/en/dev_log/ulog_file_format.html from known
signals, and read back through pyulog; the Z-Y-X Euler convention of workbench/signals.py checked
against scipy.spatial.transform.Rotation (an independent implementation); the error contract of
workbench/errors.py (the message "file: key: message").

Planted once (in readers.py, reverted): the sign of the quaternion's x y product in psi
(``w * z - x * y``): the ULog round trip failed (psi 0.0225 rad off, the tolerance 1.9e-6) and so
did the scipy check.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.ulog_files import write_ulog
from workbench.design import load_design
from workbench.errors import ConfigError, LogError
from workbench.identification.log import INPUT_NAMES, OUTPUT_NAMES
from workbench.identification.readers import (
    DEFAULT_ULOG_MAPPING,
    MIN_DURATION,
    MIN_SAMPLES,
    euler_from_quaternion,
    read_log,
    read_plain_csv,
    read_ulog,
    ulog_mapping,
)
from workbench.model import load_airframe
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.references import step
from workbench.simulation.sensors import SensorChannel, SensorModel

ROOT = Path(__file__).resolve().parents[1]
MOVE = step(0.05, (0.0, 0.0, 0.0), (1.0, -1.0, -1.0))


def _error(call, file, key, cls=LogError) -> str:
    """The one error of ``call()``: of class ``cls``, naming ``file`` and ``key`` first."""
    with pytest.raises(cls) as info:
        call()
    e = info.value
    assert (e.file, e.key) == (str(file) if file is not None else None, key), str(e)
    assert str(e).startswith((f"{file}: " if file is not None else "") + (f"{key}: " if key else "")), str(e)
    return e.message


# ============================================================================ series CSV
@pytest.fixture(scope="module")
def runs():
    """Two 2.5 s runs of PP + output ISM on Table 1 with a moving reference (vm backend): one
    with a sensor model (position noise and bias, attitude noise), one with ideal sensors."""
    design = load_design(ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml",
                         airframe=load_airframe(ROOT / "models" / "jiang2019.yaml"))
    sens = SensorModel(position=SensorChannel(sigma=0.02, bias=(0.1, -0.1, 0.05)),
                       attitude=SensorChannel(sigma=0.005), seed=3)
    out = {}
    for name, sensors in (("sensors", sens), ("ideal", None)):
        kw = {"sensors": sensors} if sensors is not None else {}
        sc = Scenario(duration=2.5, reference=MOVE, seed=5, **kw)
        out[name] = ClosedLoop.for_scenario(design, sc).run(sc, backend="vm")
    assert out["sensors"].measurement is not None and out["ideal"].measurement is None
    return out


def test_series_round_trip_reads_what_the_sensors_read(runs, tmp_path):
    """Source: the simulation. to_csv writes 17 significant digits (exact for float64), so the
    log's outputs are SimResult.measurement bit for bit (not the state: the noise and the bias
    are in them) and its inputs SimResult.u; the last row (empty per-step columns) is dropped.
    The sidecar describes meas_x .. meas_r ("measured ..."), in the state's units. With
    every = 2 the log is every other sample, its time step 2 Ts."""
    r = runs["sensors"]
    r.to_csv(tmp_path / "run.csv")
    log = read_log(tmp_path / "run.csv")
    assert log.format == "series" and log.source == str(tmp_path / "run.csv")
    assert np.array_equal(log.y, r.measurement) and np.array_equal(log.u, r.u)
    assert not np.array_equal(log.y, r.x[:-1, :12])
    np.testing.assert_allclose(log.t, r.t[:-1], rtol=0, atol=1e-12)
    assert any("meas_*" in n for n in log.notes) and any("last row dropped" in n for n in log.notes)
    columns = {c["name"]: c for c in json.loads((tmp_path / "run.json").read_text())["columns"]}
    assert columns["meas_phi"]["unit"] == "rad" and columns["meas_w"]["unit"] == "m/s"
    assert columns["meas_z"]["description"].startswith("measured down position")

    r.to_csv(tmp_path / "every2.csv", every=2)  # N + 1 = 2501 rows -> 1251, the last one empty
    log2 = read_log(tmp_path / "every2.csv")
    assert np.array_equal(log2.y, r.measurement[::2]) and np.array_equal(log2.u, r.u[::2])
    assert log2.sample_time == pytest.approx(2 * r.sample_time, rel=1e-12)


def test_series_without_sensors_reads_the_state(runs, tmp_path):
    """Source: the simulation. No sensor model: no meas_* columns (the CSV is the one written
    before they existed), and the outputs are the state x .. r, bit for bit."""
    r = runs["ideal"]
    r.to_csv(tmp_path / "run.csv")
    with open(tmp_path / "run.csv", newline="") as fh:
        assert not [c for c in next(csv.reader(fh)) if c.startswith("meas_")]
    log = read_log(tmp_path / "run.csv", format="series")
    assert np.array_equal(log.y, r.x[:-1, :12]) and np.array_equal(log.u, r.u)


def test_diverged_series_is_a_nan_gap(runs, tmp_path):
    """Source: workbench/simulation/assembly.py (after a divergence at sample k, x[k+1:], u[k:]
    and measurement[k:] are NaN). A copy of the sensor run made to diverge at k = 2000
    (t = 2 s): the first NaN is at 2 s, 500 samples (rows 2000 .. 2499) in meas_* and u_*; the
    error names the first of them in the log's order (meas_x) and points at the divergence the
    sidecar records."""
    r = runs["sensors"]
    k = 2000
    x, u, m = r.x.copy(), r.u.copy(), r.measurement.copy()
    x[k + 1:], u[k:], m[k:] = np.nan, np.nan, np.nan
    bad = dataclasses.replace(r, x=x, u=u, measurement=m, diverged=True, divergence_index=k,
                              divergence_time=float(r.t[k]), divergence_reason="t = 2 s: planted")
    bad.to_csv(tmp_path / "diverged.csv")
    msg = _error(lambda: read_log(tmp_path / "diverged.csv"), tmp_path / "diverged.csv", "meas_x")
    assert "500 non-finite samples" in msg and "t = 2 s" in msg and "diverged" in msg


# ============================================================================ plain CSV
T = np.arange(300) * 0.01  # 3 s at 100 Hz: above MIN_SAMPLES and MIN_DURATION


def _signals(t: np.ndarray) -> dict[str, np.ndarray]:
    """Known SI signals: a different smooth curve per column; psi crosses pi (from 2.9 rad)."""
    out = {n: 0.1 * (i + 1) * np.sin((0.7 + 0.13 * i) * t + 0.2 * i) for i, n in enumerate(OUTPUT_NAMES)}
    out["psi"] = 2.9 + 0.6 * t
    out.update({n: 0.05 * np.cos((1.1 + 0.3 * i) * t + i) for i, n in enumerate(INPUT_NAMES)})
    return out


def _write_plain(path: Path, columns: dict[str, np.ndarray]) -> Path:
    """A CSV of ``columns`` (header -> values), numbers as repr (17 digits), NaN as empty."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for row in zip(*columns.values()):
            w.writerow([v if isinstance(v, str) else "" if math.isnan(v) else repr(float(v)) for v in row])
    return path


def _plain(tmp_path, t=T, name="log.csv", **change) -> Path:
    """A valid plain CSV in SI (column order shuffled), with the columns of ``change`` replaced
    (a value None drops the column)."""
    s = _signals(t)
    cols = {"t": t, **s}
    order = ["psi", "t", *reversed(OUTPUT_NAMES[:8]), "ped", "col", *OUTPUT_NAMES[9:], "lat", "lon"]
    cols = {n: cols[n] for n in order}
    for k, v in change.items():
        cols.pop(k.split(" ")[0], None)
        if v is not None:
            cols[k] = v
    return _write_plain(tmp_path / name, cols)


def test_plain_csv_units_are_converted_to_si(tmp_path):
    """Source: docs/identification.md#log-formats (units in brackets; ms, deg, deg/s, ft,
    ft/s) and numbers built here: the file holds the SI signals converted to those units
    (numpy's degrees, / 0.3048, x 1000), the log must give the SI signals back to 1e-14
    relative (two roundings), psi unwrapped across pi, extra columns ignored, the
    conversions listed in the notes."""
    s = _signals(T)
    wrapped = (s["psi"] + np.pi) % (2 * np.pi) - np.pi
    ft = lambda v: v / 0.3048
    cols = {"t [ms]": T * 1e3, "battery [V]": 12 + T, "x [ft]": ft(s["x"]), "y [m]": s["y"], "z": s["z"],
            "u [ft/s]": ft(s["u"]), "v": s["v"], "w [m/s]": s["w"], "phi [deg]": np.degrees(s["phi"]),
            "theta [deg]": np.degrees(s["theta"]), "psi [deg]": np.degrees(wrapped), "p [deg/s]": np.degrees(s["p"]),
            "q": s["q"], "r [rad/s]": s["r"], "col [deg]": np.degrees(s["col"]), "lon [rad]": s["lon"],
            "lat [deg]": np.degrees(s["lat"]), "ped": s["ped"]}
    path = _write_plain(tmp_path / "units.csv", cols)
    log = read_log(path)
    assert log.format == "plain"
    np.testing.assert_allclose(log.t, T, rtol=0, atol=1e-12)
    want_y = np.column_stack([s[n] for n in OUTPUT_NAMES])
    want_u = np.column_stack([s[n] for n in INPUT_NAMES])
    np.testing.assert_allclose(log.y, want_y, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(log.u, want_u, rtol=1e-14, atol=1e-15)
    notes = " | ".join(log.notes)
    assert "from deg to SI: phi, theta, psi, col, lat" in notes and "from ms" in notes and "from ft to SI: x" in notes
    assert "battery [V]" in notes and "psi unwrapped" in notes


# ============================================================================ ULog
#: (first timestamp us, step us) per topic: four rates, none aligned with another.
RATES = {"actuator_servos": (100_000, 10_000), "vehicle_attitude": (1_300, 4_000),
         "vehicle_angular_velocity": (700, 2_500), "vehicle_local_position": (5_000, 20_000)}
#: Known signals: name -> (amplitude, omega rad/s, phase, mean); each A sin(omega t + phase) + mean.
WAVES = {
    "x": (2.0, 0.5, 0.1, 1.0), "y": (1.5, 0.7, 0.4, -2.0), "z": (0.8, 0.9, 0.0, -5.0),
    "u": (1.0, 0.5, 1.7, 0.0), "v": (1.05, 0.7, 1.97, 0.0), "w": (0.72, 0.9, 1.57, 0.0),
    "phi": (0.2, 1.3, 0.0, 0.0), "theta": (0.15, 0.9, 1.57, 0.0), "psi": (0.2, 1.0, 0.0, 0.3),
    "p": (0.3, 2.0, 0.3, 0.0), "q": (0.25, 1.7, 0.9, 0.0), "r": (0.4, 1.1, 2.0, 0.05),
    "col": (0.4, 2.1, 0.0, 0.1), "lon": (0.5, 1.4, 1.0, 0.0), "lat": (0.45, 1.9, 2.0, 0.0), "ped": (0.3, 3.1, 0.5, 0.0),
}
PSI_RATE = 1.5  # rad/s on top of its wave: psi goes from 0.3 past pi (and -pi in the quaternion)


def _wave(name: str, t: np.ndarray) -> np.ndarray:
    a, w, ph, mean = WAVES[name]
    return a * np.sin(w * t + ph) + mean + (PSI_RATE * t if name == "psi" else 0.0)


def _stamps(topic: str, until: float = 4.2) -> np.ndarray:
    first, step_us = RATES[topic]
    return (first + step_us * np.arange(int((until * 1e6 - first) // step_us) + 1)).astype(np.uint64)


def _quaternion(phi, theta, psi) -> np.ndarray:
    """[w, x, y, z] of body -> NED from scipy (independent of the reader): intrinsic Z-Y-X."""
    xyzw = Rotation.from_euler("ZYX", np.column_stack([psi, theta, phi])).as_quat()
    return xyzw[:, [3, 0, 1, 2]]


def _topics(drop: str | None = None, **edit) -> dict:
    """The topics of a known flight: inputs 0.1 .. 4.0 s at 100 Hz, the rest 0 .. 4.2 s."""
    ts = {n: _stamps(n, 4.0 if n == "actuator_servos" else 4.2) for n in RATES}
    s = {n: ts[n] * 1e-6 for n in RATES}
    a = s["vehicle_attitude"]
    control = np.zeros((ts["actuator_servos"].size, 8))
    for i, n in enumerate(INPUT_NAMES):
        control[:, i] = _wave(n, s["actuator_servos"])
    lp = s["vehicle_local_position"]
    topics = {
        "actuator_servos": {"timestamp": ts["actuator_servos"], "control[8]": control},
        "vehicle_attitude": {"timestamp": ts["vehicle_attitude"],
                             "q[4]": _quaternion(_wave("phi", a), _wave("theta", a), _wave("psi", a))},
        "vehicle_angular_velocity": {"timestamp": ts["vehicle_angular_velocity"], "xyz[3]": np.column_stack(
            [_wave(n, s["vehicle_angular_velocity"]) for n in "pqr"])},
        "vehicle_local_position": {"timestamp": ts["vehicle_local_position"],
                                   **{f: _wave(n, lp) for f, n in zip(("x", "y", "z", "vx", "vy", "vz"), "xyzuvw")},
                                   "uint8_t xy_valid": np.ones(lp.size)},
    }
    if drop:
        del topics[drop]
    for k, v in edit.items():
        topic, field = k.split("__")
        topics[topic][field] = v
    return topics


def test_ulog_writer_round_trips_exactly_through_pyulog(tmp_path):
    """Source: the ULog format page (via tests/ulog_files.py) read by pyulog: every timestamp,
    float32 array entry, double and uint8 field written comes back bit for bit, both instances
    of a topic; no corruption reported."""
    from pyulog import ULog

    rng = np.random.default_rng(0)
    ts = np.array([10, 2_000, 2_001, 9_000_000_000], dtype=np.uint64)
    q = rng.standard_normal((4, 4)).astype(np.float32)
    write_ulog(tmp_path / "t.ulg", {"a": {"timestamp": ts, "q[4]": q, "double d": [1e-300, -2.5, math.pi, 7.0],
                                          "uint8_t k": [0, 1, 255, 7]},
                                    ("a", 1): {"timestamp": ts + 5, "q[4]": -q, "double d": [0.0] * 4,
                                               "uint8_t k": [9] * 4}})
    log = ULog(str(tmp_path / "t.ulg"))
    assert not log.file_corruption and log.msg_info_dict["sys_name"] == "workbench tests"
    a0, a1 = log.get_dataset("a", 0), log.get_dataset("a", 1)
    assert np.array_equal(a0.data["timestamp"], ts) and np.array_equal(a1.data["timestamp"], ts + 5)
    assert np.array_equal(np.column_stack([a0.data[f"q[{i}]"] for i in range(4)]), q)
    assert np.array_equal(np.column_stack([a1.data[f"q[{i}]"] for i in range(4)]), -q)
    assert a0.data["d"].tolist() == [1e-300, -2.5, math.pi, 7.0] and a0.data["k"].tolist() == [0, 1, 255, 7]


def test_euler_from_quaternion_matches_scipy():
    """Source: scipy.spatial.transform.Rotation (an independent implementation). For 1000
    random attitudes (|theta| < pi/2), the quaternion of intrinsic Z-Y-X (psi, theta, phi)
    gives back (phi, theta, psi) to 1e-12, and Rz(psi) Ry(theta) Rx(phi) built by hand from
    them is scipy's matrix of that quaternion (body to earth)."""
    rng = np.random.default_rng(1)
    n = 1000
    e = np.column_stack([rng.uniform(-3.1, 3.1, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-3.1, 3.1, n)])
    q = _quaternion(e[:, 0], e[:, 1], e[:, 2])
    got = euler_from_quaternion(q)
    np.testing.assert_allclose(got, e, rtol=0, atol=1e-12)
    phi, theta, psi = got.T
    c, s = np.cos, np.sin
    one, zero = np.ones(n), np.zeros(n)
    rx = np.stack([[one, zero, zero], [zero, c(phi), -s(phi)], [zero, s(phi), c(phi)]]).transpose(2, 0, 1)
    ry = np.stack([[c(theta), zero, s(theta)], [zero, one, zero], [-s(theta), zero, c(theta)]]).transpose(2, 0, 1)
    rz = np.stack([[c(psi), -s(psi), zero], [s(psi), c(psi), zero], [zero, zero, one]]).transpose(2, 0, 1)
    np.testing.assert_allclose(rz @ ry @ rx, Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix(), rtol=0, atol=1e-12)


def test_ulog_round_trip_recovers_the_known_signals(tmp_path):
    """Source: the known signals of ``WAVES`` logged at four rates (100, 250, 400, 50 Hz, none
    aligned), the attitude as scipy's quaternion, read through the default mapping.

    The grid is the input topic's own samples (0.1 .. 4.0 s, 391 of them: the span every topic
    covers starts at its first sample), so the inputs are the logged float32 values x scale +
    offset, exactly. Each output is linearly interpolated between samples h apart: its error is
    at most h^2 / 8 max|f''| = h^2 / 8 A omega^2 (the interpolation bound), plus the float32
    storage: half an ulp, 2^-24 relative, per stored number; 4 of them (the quaternion's four
    entries for an angle) of max(1, max|f|): tolerance bound + 4 2^-24 max(1, max|f|). Measured:
    20 to 75 % of the tolerance. psi is continuous past pi."""
    write_ulog(tmp_path / "flight.ulg", _topics())
    log = read_log(tmp_path / "flight.ulg")
    assert log.format == "ulog" and log.n_samples == 391
    t_in = _stamps("actuator_servos", 4.0) * 1e-6
    np.testing.assert_allclose(log.t, t_in, rtol=0, atol=1e-12)
    g = DEFAULT_ULOG_MAPPING["inputs"]
    for i, n in enumerate(INPUT_NAMES):
        want = g["offset"][i] + g["scale"][i] * _wave(n, t_in).astype(np.float32).astype(float)
        np.testing.assert_allclose(log.u[:, i], want, rtol=1e-15, atol=1e-16)
    h = {"position": 0.02, "velocity": 0.02, "attitude": 0.004, "rates": 0.0025}
    for j, n in enumerate(OUTPUT_NAMES):
        a, w, _, _ = WAVES[n]
        want = _wave(n, log.t)
        bound = h[("position", "velocity", "attitude", "rates")[j // 3]] ** 2 / 8 * a * w**2
        bound += 4 * 2.0**-24 * max(1.0, np.abs(want).max())
        err = np.abs(log.y[:, j] - want).max()
        assert err <= bound, f"{n}: error {err:.3g} above the bound {bound:.3g}"
    assert log.y[-1, OUTPUT_NAMES.index("psi")] > 6.0  # unwrapped: 0.3 + 1.5 x 4 + ...
    notes = " | ".join(log.notes)
    assert "uniform grid of dt = 0.01 s" in notes and "psi unwrapped" in notes and "DEFAULT scale" in notes


def test_ulog_uses_instance_zero_and_the_mapping_overrides(tmp_path):
    """Source: the reader's contract (instance 0 of a multi-instance topic; the mapping may
    override topic, field, instance, scale and offset). A second actuator_servos instance
    of other numbers is ignored; mapped to instance 1 with scale 2 and offset -0.1 on every
    command, the inputs are 2 x its values - 0.1."""
    topics = _topics()
    other = topics["actuator_servos"]["control[8]"] * -0.5
    topics[("actuator_servos", 1)] = {"timestamp": topics["actuator_servos"]["timestamp"], "control[8]": other}
    write_ulog(tmp_path / "two.ulg", topics)
    base = read_ulog(tmp_path / "two.ulg")
    t_in = _stamps("actuator_servos", 4.0) * 1e-6
    g = DEFAULT_ULOG_MAPPING["inputs"]
    np.testing.assert_allclose(base.u[:, 0], g["offset"][0] + g["scale"][0] * _wave("col", t_in), atol=1e-7)
    mine = read_log(tmp_path / "two.ulg", ulog_mapping={"inputs": {"instance": 1, "scale": 2.0, "offset": -0.1}})
    np.testing.assert_allclose(mine.u, -0.1 + 2.0 * other[:, :4].astype(np.float32).astype(float), rtol=1e-15)
    assert not any("DEFAULT" in n for n in mine.notes)


# ============================================================================ bad logs
def test_missing_topic_and_field_name_topic_dot_field(tmp_path):
    """Source: the error contract. No vehicle_angular_velocity: key its first mapped field,
    the message lists the log's topics; a vehicle_attitude without q: key vehicle_attitude.q[0],
    the message lists its fields."""
    write_ulog(tmp_path / "a.ulg", _topics(drop="vehicle_angular_velocity"))
    msg = _error(lambda: read_log(tmp_path / "a.ulg"), tmp_path / "a.ulg", "vehicle_angular_velocity.xyz[0]")
    assert "not in the log" in msg and "vehicle_attitude" in msg
    topics = _topics()
    topics["vehicle_attitude"] = {"timestamp": topics["vehicle_attitude"]["timestamp"], "float roll": np.zeros(
        topics["vehicle_attitude"]["timestamp"].size)}
    write_ulog(tmp_path / "b.ulg", topics)
    msg = _error(lambda: read_log(tmp_path / "b.ulg"), tmp_path / "b.ulg", "vehicle_attitude.q[0]")
    assert "roll" in msg


def test_ulog_time_and_nan_checks(tmp_path):
    """Source: the error contract. Two attitude timestamps swapped: not strictly increasing,
    the index and both times in the message; three NaN velocities from 2.005 s: key
    vehicle_local_position.vx, the first time and the count."""
    topics = _topics()
    ts = topics["vehicle_attitude"]["timestamp"].copy()
    ts[[500, 501]] = ts[[501, 500]]
    topics["vehicle_attitude"]["timestamp"] = ts
    write_ulog(tmp_path / "a.ulg", topics)
    msg = _error(lambda: read_log(tmp_path / "a.ulg"), tmp_path / "a.ulg", "vehicle_attitude.timestamp")
    assert "not strictly increasing: sample 501 at 2.0013 s follows sample 500 at 2.0053 s" in msg
    topics = _topics()
    vx = topics["vehicle_local_position"]["vx"].copy()
    vx[100:103] = np.nan  # stamps 5000 + 20000 k us: sample 100 is 2.005 s
    topics["vehicle_local_position"]["vx"] = vx
    write_ulog(tmp_path / "b.ulg", topics)
    msg = _error(lambda: read_log(tmp_path / "b.ulg"), tmp_path / "b.ulg", "vehicle_local_position.vx")
    assert "3 non-finite samples" in msg and "t = 2.005 s" in msg


def test_not_a_log(tmp_path):
    """Source: the error contract (file-level errors name the file, no key). A text file named
    .ulg, binary bytes named .csv, an empty file, a header without data (too short), a .txt,
    a missing file, an unknown format argument (ConfigError, key format)."""
    (tmp_path / "text.ulg").write_text("t,x\n0,1\n")
    assert "not a ULog" in _error(lambda: read_log(tmp_path / "text.ulg"), tmp_path / "text.ulg", None)
    (tmp_path / "bin.csv").write_bytes(b"ULog\x01\x12\x35\x01\xff\xfe\x00\x81" * 20)
    assert "not a CSV" in _error(lambda: read_log(tmp_path / "bin.csv"), tmp_path / "bin.csv", None)
    (tmp_path / "empty.csv").write_text("")
    assert "the file is empty" in _error(lambda: read_log(tmp_path / "empty.csv"), tmp_path / "empty.csv", None)
    (tmp_path / "header.csv").write_text(",".join(["t", *OUTPUT_NAMES, *INPUT_NAMES]) + "\n")
    assert "too short: 0 samples" in _error(lambda: read_log(tmp_path / "header.csv"), tmp_path / "header.csv", "t")
    (tmp_path / "log.txt").write_text("x")
    assert "unknown kind of log" in _error(lambda: read_log(tmp_path / "log.txt"), tmp_path / "log.txt", None)
    assert "no such file" in _error(lambda: read_log(tmp_path / "none.csv"), tmp_path / "none.csv", None)
    _error(lambda: read_log(tmp_path / "log.txt", format="matlab"), None, "format", ConfigError)


@pytest.mark.parametrize("case, key, words", [
    ("missing", "r", ["missing column", "the header has"]),
    ("monotonic", "t", ["not strictly increasing: sample 51 at 0.5 s follows sample 50 at 0.51 s"]),
    ("uniform", "t", ["not uniform", "resample it"]),
    ("nan", "theta", ["4 non-finite samples", "t = 1.2 s"]),
    ("short", "t", ["too short: 150 samples", f"MIN_SAMPLES = {MIN_SAMPLES}", f"MIN_DURATION = {MIN_DURATION:g} s"]),
    ("brief", "t", ["too short: 300 samples over 1.495 s", "MIN_SAMPLES", "MIN_DURATION"]),
    ("constant", "inputs", ["constant: nothing to identify", "col = 0.02"]),
    ("unit", "phi", ["unknown unit 'grad'", "accepted units of phi: rad, deg"]),
    ("text", "q", ["not a number: 'n/a' in data line 8"]),
])
def test_bad_plain_csv_is_one_log_error(tmp_path, case, key, words):
    """Source: the error contract and docs/identification.md#log-formats. One defect per file
    (a column dropped, two times swapped, one step 1.5 %, NaN in theta from 1.2 s, 150 samples,
    300 samples of 5 ms, inputs all constant, a unit 'grad', a text cell): one LogError naming
    the file and the field, with what was expected and what was found."""
    t = T.copy()
    change: dict = {}
    if case == "missing":
        change = {"r": None}
    elif case == "monotonic":
        t[[50, 51]] = t[[51, 50]]
    elif case == "uniform":
        t[100:] += 0.00015
    elif case == "nan":
        th = _signals(T)["theta"].copy()
        th[120:124] = np.nan
        change = {"theta": th}
    elif case == "short":
        t = T[:150]
    elif case == "brief":
        t = T * 0.5
    elif case == "constant":
        change = {n: np.full(t.size, 0.02) for n in INPUT_NAMES}
    elif case == "unit":
        change = {"phi [grad]": _signals(T)["phi"]}
    elif case == "text":
        q = _signals(T)["q"].astype(object)
        q[7] = "n/a"
        change = {"q": q}
    path = _plain(tmp_path, t=t, **{n: None if v is None else v[: t.size] for n, v in change.items()})
    msg = _error(lambda: read_plain_csv(path), path, key)
    for w in words:
        assert w in msg, msg


def test_bad_ulog_mapping_is_a_config_error(tmp_path):
    """Source: the mapping's schema (ulog_mapping's docstring): an unknown group, an unknown
    key, a wrong number of fields, a zero scale and a YAML file each give one ConfigError
    naming the key (and the file, when it came from one)."""
    _error(lambda: ulog_mapping({"gps": {}}), None, "gps", ConfigError)
    _error(lambda: ulog_mapping({"inputs": {"gain": 1}}), None, "inputs.gain", ConfigError)
    assert "list of 3 field names" in _error(lambda: ulog_mapping({"rates": {"fields": ["a"]}}), None,
                                             "rates.fields", ConfigError)
    _error(lambda: ulog_mapping({"inputs": {"scale": [1, 0, 1, 1]}}), None, "inputs.scale", ConfigError)
    (tmp_path / "m.yaml").write_text("inputs:\n  offset: [0, 0, 0]\n")
    _error(lambda: ulog_mapping(tmp_path / "m.yaml"), tmp_path / "m.yaml", "inputs.offset", ConfigError)
    fields = "['control[4]', 'control[1]', 'control[2]', 'control[3]']"
    (tmp_path / "ok.yaml").write_text(f"inputs:\n  scale: 0.2\n  fields: {fields}\n")
    m = ulog_mapping(tmp_path / "ok.yaml")
    assert m["inputs"]["scale"] == [0.2] * 4 and m["inputs"]["fields"][0] == "control[4]"
    assert m["attitude"] == DEFAULT_ULOG_MAPPING["attitude"]


def test_docs_examples_are_accepted(tmp_path):
    """Source: docs/identification.md#log-formats. The plain-CSV example's header (with its
    units and an extra column) reads 300 samples built here, converted as the table says; the
    YAML mapping example is a valid mapping."""
    text = (ROOT / "docs" / "identification.md").read_text(encoding="utf-8")
    header = next(line for line in text.splitlines() if line.startswith("t [ms],"))
    yaml_example = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    names = [h.split(" [")[0] for h in header.split(",")]
    s = _signals(T)
    s.update(t=T, battery=np.full(T.size, 24.9))
    deg = {"phi", "theta", "psi", "p", "q", "r", *INPUT_NAMES}
    cols = {h: (s[n] * 1e3 if n == "t" else np.degrees(s[n]) if n in deg else s[n])
            for h, n in zip(header.split(","), names)}
    log = read_plain_csv(_write_plain(tmp_path / "example.csv", cols))
    np.testing.assert_allclose(log.y, np.column_stack([s[n] for n in OUTPUT_NAMES]), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(log.u, np.column_stack([s[n] for n in INPUT_NAMES]), rtol=1e-14, atol=1e-15)
    (tmp_path / "mapping.yaml").write_text(yaml_example)
    m = ulog_mapping(tmp_path / "mapping.yaml")
    assert m["inputs"]["fields"][3] == "control[4]" and m["attitude"]["timestamp"] == "timestamp_sample"
