"""The sensor and timing model of a scenario (workbench.simulation.sensors, scenario.sensors).

Sources: the module docstring of workbench/simulation/sensors.py (the order of one sample,
the noise stream ``SeedSequence([seed, SENSOR_STREAM])``); the layout of the measurement in
workbench/signals.py (P, V, Theta, omega); the wind's stream in
workbench/simulation/disturbances.py (``WindModel.samples``: ``default_rng(seed)``, one
``standard_normal((n - 1, 2))`` block, exact discretisation); normal theory for the sample
standard deviation (standard error ``sigma / sqrt(2 n)``); docs/files.md (the
``scenario.sensors`` keys and their bounds) and docs/design.md#errors (one line naming the
file and the key); the study hash of workbench/campaign/run.py (sha256 over the files).

Each test names the bug planted once to see it fail (the code was made wrong, the test run,
the code restored).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.campaign.run import study_hash
from workbench.cli import main
from workbench.errors import ConfigError
from workbench.signals import MEASUREMENT, OMEGA, P, THETA, V
from workbench.simulation.disturbances import WindModel
from workbench.simulation.scenario import Scenario
from workbench.simulation.sensors import GROUPS, SENSOR_STREAM, SensorChannel, SensorModel
from workbench.study import load_study

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "designs" / "jiang2019" / "study.yaml"
N = 20_000


def std_within(x: np.ndarray, sigma: float, n_se: float = 4.0) -> bool:
    """Normal theory: the sample std of n draws of N(0, sigma^2) has standard error
    sigma / sqrt(2 n); True when it is within ``n_se`` of them."""
    return abs(x.std(ddof=1) - sigma) <= n_se * sigma / math.sqrt(2 * x.size)


# ============================================================================ noise
def test_noise_has_the_stated_sigma_and_zero_sigma_gives_exact_zeros():
    """Source: normal theory (sample std within 4 standard errors sigma / sqrt(2 n), mean
    within 4 sigma / sqrt(n), n = 20000 per channel); the module docstring (an entry of sigma
    0 is exactly 0.0). A sigma 5 % off (10 standard errors) must fail the same check.
    Planted: ``z * sigma * 1.05`` in ``noise`` (failed: the std check), and ``z * sigma``
    without the ``np.where`` (failed: -0.0 entries)."""
    model = SensorModel(position=SensorChannel(sigma=(0.5, 1.0, 2.0)),
                        velocity=SensorChannel(sigma=(0.1, 0.0, 0.3)),
                        attitude=SensorChannel(sigma=0.01),
                        body_rates=SensorChannel(sigma=(0.0, 0.0, 0.0)), seed=3)
    noise = model.noise(N)
    sigma = model.sigma_vector()
    assert noise.shape == (N, len(MEASUREMENT))
    for i, s in enumerate(sigma):
        col = noise[:, i]
        if s == 0.0:
            assert np.all(col == 0.0) and not np.any(np.signbit(col)), MEASUREMENT.names[i]
            continue
        assert std_within(col, s), (MEASUREMENT.names[i], col.std(), s)
        assert abs(col.mean()) <= 4 * s / math.sqrt(N)
        assert not std_within(col, 1.05 * s) and not std_within(col, s / 1.05)  # the check can fail


def test_noise_entries_follow_the_measurement_layout():
    """Source: workbench/signals.py (P, V, Theta, omega) and the SensorModel API (per entry
    vectors). Planted: the attitude and body-rate slices swapped in ``_SLICES`` (failed)."""
    model = SensorModel(position=SensorChannel(sigma=1.0, bias=(1, 2, 3), latency=1, every=2),
                        velocity=SensorChannel(sigma=2.0, latency=2, every=3),
                        attitude=SensorChannel(sigma=3.0, bias=-1, latency=3, every=4),
                        body_rates=SensorChannel(sigma=4.0, latency=4, every=5))
    for k, sl in enumerate((P, V, THETA, OMEGA)):
        assert np.all(model.sigma_vector()[sl] == k + 1)
        assert np.all(model.latency_vector()[sl] == k + 1) and np.all(model.every_vector()[sl] == k + 2)
    assert MEASUREMENT.names[P][0] == "x" and MEASUREMENT.names[OMEGA][2] == "r"
    assert list(model.bias_vector()[P]) == [1, 2, 3] and list(model.bias_vector()[THETA]) == [-1, -1, -1]
    assert model.latency_vector().dtype.kind == "i" and model.every_vector().dtype.kind == "i"
    assert model.max_latency == 4 and not model.is_ideal
    assert SensorModel().is_ideal and SensorModel().max_latency == 0
    assert not SensorModel(computation_delay=1).is_ideal


def test_same_seed_is_bit_identical_and_another_seed_differs():
    """Source: the module docstring (one standard_normal block from a seeded SeedSequence;
    the first rows do not depend on n_steps; an entry's draws do not depend on the other
    sigmas). Planted: ``default_rng()`` without a seed (failed: not identical)."""
    a = SensorModel(position=SensorChannel(sigma=0.1), body_rates=SensorChannel(sigma=0.2), seed=11)
    b = SensorModel(position=SensorChannel(sigma=0.1), body_rates=SensorChannel(sigma=0.2), seed=11)
    assert np.array_equal(a.noise(500), b.noise(500))
    assert np.array_equal(a.noise(500)[:100], a.noise(100))
    c = SensorModel(position=SensorChannel(sigma=0.1), body_rates=SensorChannel(sigma=0.2), seed=12)
    assert not np.any(a.noise(500)[:, P] == c.noise(500)[:, P])
    d = SensorModel(position=SensorChannel(sigma=0.1), seed=11)  # body rates now ideal
    assert np.array_equal(a.noise(500)[:, P], d.noise(500)[:, P])


@pytest.mark.parametrize("seed", [0, 1, 2**32 + 5, 2**63 - 1])
def test_noise_is_independent_of_the_wind_of_the_same_seed(seed):
    """Source: disturbances.WindModel.samples (``default_rng(seed)``, innovations
    ``w_k = d_r[k+1] - a d_r[k]`` of the exact discretisation, a = exp(-h / tau_c)) and the
    module docstring (its own stream). The wind's standardised innovations, in the order
    they were drawn, are correlated with the sensors' draws in theirs: |r| < 4 / sqrt(n).
    Planted: ``default_rng(self.seed)`` in ``noise`` (failed: r = 1)."""
    n, h = 5001, 0.001
    wind = WindModel(mean=(0.0, 0.0))
    dr = wind.samples(n, h, seed)
    a = math.exp(-h / wind.tau_c)
    innovations = (dr[1:] - a * dr[:-1]).ravel()  # row-major: the order of standard_normal
    noise = SensorModel(position=SensorChannel(sigma=1.0), velocity=SensorChannel(sigma=1.0),
                        attitude=SensorChannel(sigma=1.0), body_rates=SensorChannel(sigma=1.0),
                        seed=seed).noise(n).ravel()[: innovations.size]
    r = np.corrcoef(innovations, noise)[0, 1]
    assert abs(r) < 4 / math.sqrt(innovations.size), r
    # and the wind's own seed reproduces the wind: the recovery above is right
    z = np.random.default_rng(seed).standard_normal((n - 1, 2)).ravel()
    assert np.corrcoef(innovations, z)[0, 1] > 0.999999
    assert SENSOR_STREAM >= 2**31 and SENSOR_STREAM < 2**32


# ============================================================================ updates
def test_updates_have_the_period_and_phase_of_every():
    """Source: the SensorModel API (1 at samples k with k % every == 0; sample 0 is always a
    reading). Planted: ``(k + 1) % every == 0`` (failed: row 0 not a reading, phase)."""
    model = SensorModel(position=SensorChannel(every=3), velocity=SensorChannel(every=1),
                        attitude=SensorChannel(every=10), body_rates=SensorChannel(every=7))
    n = 50
    u = model.updates(n)
    assert u.shape == (n, 12) and set(np.unique(u)) <= {0.0, 1.0}
    assert np.all(u[0] == 1.0)
    for sl, every in ((P, 3), (V, 1), (THETA, 10), (OMEGA, 7)):
        rows = np.flatnonzero(u[:, sl.start])
        assert list(rows) == list(range(0, n, every))
        assert np.all(u[:, sl] == u[:, [sl.start]])  # the 3 axes of a group together
        assert u[:, sl.start].sum() == math.ceil(n / every)
    assert np.all(SensorModel().updates(5) == 1.0)


# ============================================================================ validation
@pytest.mark.parametrize(("make", "message"), [
    (lambda: SensorChannel(sigma=-0.1), "sigma: expected a non-negative finite number, found -0.1"),
    (lambda: SensorChannel(sigma=(0.1, -1.0, 0.0)), "sigma[1]: expected a non-negative finite number, found -1.0"),
    (lambda: SensorChannel(sigma=math.nan), "sigma: expected a non-negative finite number, found nan"),
    (lambda: SensorChannel(bias=(0.0, math.inf, 0.0)), "bias[1]: expected a finite number, found inf"),
    (lambda: SensorChannel(bias=(1.0, 2.0)), "bias: expected a finite number or a list of 3"),
    (lambda: SensorChannel(sigma="0.1"), "sigma: expected a non-negative finite number or a list of 3, found str"),
    (lambda: SensorChannel(latency=-1), "latency: expected an integer >= 0, found -1"),
    (lambda: SensorChannel(latency=1001), "latency: expected an integer <= 1000, found 1001"),
    (lambda: SensorChannel(latency=1.5), "latency: expected an integer >= 0, found 1.5"),
    (lambda: SensorChannel(every=0), "every: expected an integer >= 1, found 0"),
    (lambda: SensorModel(computation_delay=2), "computation_delay: expected an integer <= 1, found 2"),
    (lambda: SensorModel(computation_delay=True), "computation_delay: expected an integer >= 0, found True"),
    (lambda: SensorModel(seed=-1), "seed: expected an integer >= 0, found -1"),
    (lambda: SensorModel(position={"sigma": 0.1}), "position: expected a SensorChannel, found dict"),
    (lambda: Scenario(sensors={"position": {}}), "sensors: expected a SensorModel, found dict"),
    (lambda: SensorModel.from_mapping({"velocity": {"latency": -1}}),
     "sensors.velocity.latency: expected an integer >= 0, found -1"),
    (lambda: SensorModel.from_mapping({"attitude": {"lag": 1}}),
     "sensors.attitude.lag: unknown key 'lag'; expected one of the allowed keys: sigma, bias, latency, every"),
    (lambda: SensorModel.from_mapping({"computation_delay": 2}, where="scenario.sensors"),
     "scenario.sensors.computation_delay: expected an integer <= 1, found 2"),
])
def test_bad_arguments_are_config_errors_naming_the_field(make, message):
    """Source: docs/architecture.md#rules (a bad argument is a ConfigError naming it) and the
    bounds of the SensorModel API. Planted: the ``nonnegative`` test dropped from
    ``_triple`` (failed: the negative sigmas), and ``check_int(..., 0, 2)`` for
    ``computation_delay`` (failed: 2 accepted)."""
    with pytest.raises(ConfigError) as info:
        make()
    assert str(info.value).startswith(message), str(info.value)


def test_settings_state_every_field_as_json_and_enter_the_scenario():
    """Source: the SensorModel API (settings: every field, JSON-able) and the Scenario
    (results state it). Planted: ``"sensors"`` left out of ``Scenario.settings`` (failed)."""
    model = SensorModel.from_mapping({"position": {"sigma": 0.02, "bias": [0, 0, 0.05], "latency": 20,
                                                   "every": 100}, "computation_delay": 1, "seed": 9})
    assert model == SensorModel(position=SensorChannel(sigma=(0.02,) * 3, bias=(0.0, 0.0, 0.05), latency=20,
                                                       every=100), computation_delay=1, seed=9)
    s = json.loads(json.dumps(model.settings()))
    assert s["position"] == {"sigma": [0.02] * 3, "bias": [0.0, 0.0, 0.05], "latency": 20, "every": 100, "unit": "m"}
    assert s["body_rates"]["unit"] == "rad/s" and s["computation_delay"] == 1 and s["seed"] == 9
    assert s["ideal"] is False and set(GROUPS) <= set(s)
    sc = Scenario(duration=1.0, sensors=model)
    assert json.loads(json.dumps(sc.settings()["sensors"])) == s
    assert Scenario(duration=1.0).settings()["sensors"]["ideal"] is True


# ============================================================================ study file
def study_copy(directory: Path, sensors: dict | None) -> Path:
    """designs/jiang2019/study.yaml written into ``directory`` with absolute paths and
    ``scenario.sensors`` set (left out when None)."""
    data = yaml.safe_load(STUDY.read_text())
    data["airframe"] = str((STUDY.parent / data["airframe"]).resolve())
    data["designs"] = [str((STUDY.parent / d).resolve()) for d in data["designs"]]
    if sensors is not None:
        data["scenario"]["sensors"] = sensors
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "study.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


SENSORS = {
    "position": {"sigma": 0.02, "bias": [0.0, 0.0, 0.05], "latency": 20, "every": 100},
    "velocity": {"sigma": [0.05, 0.05, 0.1], "latency": 20, "every": 100},
    "attitude": {"sigma": 0.002},
    "body_rates": {"bias": 0.001},
    "computation_delay": 1,
    "seed": 4,
}


def test_a_study_with_sensors_loads_and_its_hash_follows_sigma(tmp_path):
    """Source: docs/files.md (the scenario.sensors keys, defaults from the library) and
    campaign.run.study_hash (sha256 over the study file and the files it names, by name and
    content). Planted: ``sensors=sensors`` dropped from the Scenario of ``study_from_spec``
    (failed: ideal sensors), and ``study_hash`` hashing the named files only (failed: equal
    hashes)."""
    study = load_study(study_copy(tmp_path / "a", SENSORS))
    s = study.scenario.sensors
    assert s.position == SensorChannel(sigma=(0.02,) * 3, bias=(0.0, 0.0, 0.05), latency=20, every=100)
    assert s.velocity.sigma == (0.05, 0.05, 0.1) and s.attitude.sigma == (0.002,) * 3
    assert s.body_rates == SensorChannel(bias=0.001) and s.computation_delay == 1 and s.seed == 4
    assert study.scenario.settings()["sensors"] == s.settings()
    assert load_study(study_copy(tmp_path / "ideal", None)).scenario.sensors == SensorModel()
    assert load_study(study_copy(tmp_path / "empty", {})).scenario.sensors == SensorModel()

    same = study_hash(study_copy(tmp_path / "b", SENSORS))
    other = study_hash(study_copy(tmp_path / "c", SENSORS | {"attitude": {"sigma": 0.003}}))
    assert study_hash(tmp_path / "a" / "study.yaml", study) == same != other


@pytest.mark.parametrize(("sensors", "key", "message"), [
    ({"position": {"sigma": -0.1}}, "scenario.sensors.position.sigma",
     "expected a non-negative finite number or a list of 3, found float -0.1"),
    ({"position": {"sigma": [0.1, 0.2]}}, "scenario.sensors.position.sigma", "or a list of 3, found list"),
    ({"velocity": {"bias": math.nan}}, "scenario.sensors.velocity.bias", "expected a finite number or a list of 3"),
    ({"attitude": {"latency": -1}}, "scenario.sensors.attitude.latency", "greater than or equal to 0"),
    ({"attitude": {"latency": 2.0}}, "scenario.sensors.attitude.latency", "found float 2.0"),
    ({"body_rates": {"every": 0}}, "scenario.sensors.body_rates.every", "greater than or equal to 1"),
    ({"computation_delay": 2}, "scenario.sensors.computation_delay", "less than or equal to 1"),
    ({"seed": 2**64}, "scenario.sensors.seed", "< 2**63"),
    ({"gps": {"sigma": 1}}, "scenario.sensors.gps", "unknown key 'gps'; expected one of the allowed keys: position"),
    ({"position": {"noise": 1}}, "scenario.sensors.position.noise", "unknown key 'noise'"),
    ({"position": 0.1}, "scenario.sensors.position", "expected a mapping with keys sigma, bias, latency, every"),
])
def test_bad_sensors_keys_are_one_line_naming_file_and_key(tmp_path, capsys, sensors, key, message):
    """Source: docs/design.md#errors and tests/test_bad_input.py (one line, file and key
    path, exit 2 from the CLI). Planted: ``sigma: Vector3`` without the scalar form in
    ``SensorChannelSpec`` (failed: the messages), and ``extra="allow"`` on SensorsSpec
    (failed: 'gps' accepted)."""
    data = {"name": "t", "airframe": str(ROOT / "models" / "jiang2019.yaml"),
            "designs": [str(ROOT / "designs" / "jiang2019" / "pp.yaml")],
            "scenario": {"duration": 1.0, "sample_time": 0.001, "sensors": sensors}}
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ConfigError) as info:
        load_study(path)
    err = info.value
    assert err.file == str(path) and err.key == key, (err.file, err.key)
    assert message in str(err) and "\n" not in str(err), str(err)
    assert main(["compare", str(path), "-o", str(tmp_path / "out")]) == 2
    out = capsys.readouterr().err
    assert out.startswith("error: ") and out.count("\n") == 1 and f"{path}: {key}: " in out
    assert not (tmp_path / "out").exists()
