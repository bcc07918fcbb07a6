"""Sensor and servo realism as Monte Carlo perturbations of a campaign (``montecarlo.realism``).

Sources: the issue "sensor and actuator realism as Monte Carlo perturbations, resume
identical", and the documented contract (docs/files.md#monte-carlo, the module
docstring of workbench/campaign/sampling.py): per sample, from the streams
``default_rng([S, i, REALISM_STREAM, k])`` (one key per quantity), sigma (relative
half-width f: the scenario's sigma times a factor uniform on (1 - f, 1 + f) per axis; or
uniform on [lo, hi]), bias (uniform on [lo, hi] per axis), latency (a uniform integer
lo..hi per group), a noise seed, and per command the servo's time constant or natural
frequency, damping, rate limit (factor uniform on (1 - f, 1 + f)); every draw of a study
without realism unchanged; the drawn values in the ``realism`` column; one built loop per
distinct latency structure, the servo numbers as data of the parametric loop (the
controller not perturbed); an interrupted and resumed campaign ends with the
uninterrupted one's ``samples.csv``; a changed range refuses to resume; a bad key is one
ConfigError line naming the file and the key path.

Reference of "flies its perturbed sensors and servos": a non-parametric ClosedLoop built
from the sample's perturbed airframe (its ActuatorModel with the drawn servo numbers) and
its SensorModel, run with the VM backend. The parametric loop computes the same arithmetic
with the numbers as inputs; parametric and non-parametric loops differ by rounding only
(CasADi folds the constants of the non-parametric one: measured 1e-16 m on the states of
the ideal paper loop, before this change too), hence ``rel=1e-9``, far below the effect of
the perturbation (checked in the same test).

Planted bugs (each made once, the named test failed, then reverted):
* every realism stream keyed alike (``REALISM_KEYS[key]`` -> 0): test_draws_replay_the_documented_streams
  (test_a_changed_range_changes_that_quantity_only still passes: each quantity draws from a
  fresh generator, so equal keys leave the other quantities unchanged);
* realism drawn from the sample's main stream ``rng`` (before the airframe factors):
  test_existing_draws_are_unchanged;
* ``ActuatorModel.derivative_parametric`` using the model's own numbers (servos not data):
  test_a_sample_flies_its_sensors_and_servos;
* ``loop_for`` returning the scenario's loop for every sample (sensors ignored):
  test_a_sample_flies_its_sensors_and_servos;
* the noise seed drawn unseeded (``default_rng()``): test_draws_replay_the_documented_streams,
  test_interrupted_campaign_resumes_to_the_same_table;
* the realism column left empty: test_draws_are_recorded_in_the_rows;
* the study's check of a servo number the servo lacks removed: test_bad_keys_are_one_line.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.conftest import ROOT
from workbench.campaign import draw_sample, run_campaign
from workbench.campaign.rows import read_rows
from workbench.campaign.sampling import REALISM_KEYS, REALISM_STREAM
from workbench.design import load_design
from workbench.errors import ConfigError
from workbench.simulation import ClosedLoop
from workbench.simulation.disturbances import LumpedDisturbance
from workbench.simulation.metrics import compute_metrics
from workbench.study import load_study

SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
DESIGN = ROOT / "designs" / "jiang2019" / "pp.yaml"
SEED = 11

REALISM = {
    "sensors": {
        "position": {"sigma": 0.5, "bias": [-0.02, 0.02], "latency": [0, 1]},
        "attitude": {"sigma": [0.0, 0.002], "bias": [[-0.001, 0.0], [0.0, 0.001], [0.0, 0.0]]},
    },
    "actuators": {"col": {"time_constant": 0.3, "rate_limit": 0.4},
                  "lon": {"natural_frequency": 0.2, "damping": 0.1, "rate_limit": 0.2}},
}
NOMINAL_SIGMA = 0.01  # scenario.sensors.position.sigma of the test study


def _spec(realism=None, duration=1.0) -> dict:
    spec = {
        "name": "realism_test",
        "airframe": str(SERVOS),
        "designs": [str(DESIGN)],
        "scenario": {"duration": duration, "sample_time": 0.001, "reference": {"type": "hover"},
                     "sensors": {"position": {"sigma": NOMINAL_SIGMA}}},
        "montecarlo": {"uncertainty": "random", "perturbations": {"mass": 0.1, "control_matrix": 0.1}},
    }
    if realism is not None:
        spec["montecarlo"]["realism"] = realism
    return spec


def _write(path: Path, spec: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def realism_study(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("realism") / "study.yaml", _spec(REALISM))


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("realism_cache")


@pytest.fixture(scope="module")
def campaign(realism_study, cache, tmp_path_factory):
    """4 samples; position latency drawn from {0, 1}: two built loops (both occur, checked below)."""
    return run_campaign(realism_study, 4, tmp_path_factory.mktemp("realism_run") / "mc", seed=SEED, workers=1,
                        cache_dir=cache)


class _GivenPlant(ClosedLoop):
    """A non-parametric loop with the sample's Delta (the scenario's ``uncertainty: random``
    would draw another; ``matches`` compares the disturbance, so it is skipped here)."""

    def matches(self, scenario) -> bool:
        return scenario.sensors == self.sensors


# ============================================================================== the draws
def test_draws_respect_the_ranges_and_the_seed(realism_study):
    """Every drawn number inside its range; same (seed, id) same draws; another seed others."""
    study = load_study(realism_study)
    nominal = study.airframe.actuator_model()
    latencies = set()
    for sid in range(40):
        s = draw_sample(study, SEED, sid)
        pos, att = s.sensors.position, s.sensors.attitude
        assert all(0.5 * NOMINAL_SIGMA <= v <= 1.5 * NOMINAL_SIGMA for v in pos.sigma)
        assert all(-0.02 <= v <= 0.02 for v in pos.bias)
        assert pos.latency in (0, 1) and isinstance(pos.latency, int)
        latencies.add(pos.latency)
        assert all(0.0 <= v <= 0.002 for v in att.sigma)
        assert -0.001 <= att.bias[0] <= 0 and 0 <= att.bias[1] <= 0.001 and att.bias[2] == 0.0
        assert s.sensors.velocity == study.scenario.sensors.velocity  # not drawn: the scenario's
        act = s.airframe.actuator_model()
        col, lon = act.channels[0], act.channels[1]
        assert 0.7 < col.time_constant / nominal.channels[0].time_constant < 1.3
        assert 0.6 < col.rate_limit / nominal.channels[0].rate_limit < 1.4
        assert 0.8 < lon.natural_frequency / nominal.channels[1].natural_frequency < 1.2
        assert 0.9 < lon.damping / nominal.channels[1].damping < 1.1
        assert act.channels[2] == nominal.channels[2] and act.channels[3] == nominal.channels[3]
        assert col.quantization == nominal.channels[0].quantization
    assert latencies == {0, 1}
    a, b, c = draw_sample(study, SEED, 3), draw_sample(study, SEED, 3), draw_sample(study, SEED + 1, 3)
    assert a.sensors == b.sensors and a.airframe == b.airframe and a.realism == b.realism
    assert a.sensors.position.sigma != c.sensors.position.sigma and a.sensors.seed != c.sensors.seed


def test_draws_replay_the_documented_streams(realism_study):
    """Replayed with plain numpy from the documented streams [S, i, REALISM_STREAM, k]."""
    study = load_study(realism_study)
    for sid in (0, 7):
        s = draw_sample(study, SEED, sid)

        def rng(key):
            return np.random.default_rng([SEED, sid, REALISM_STREAM, REALISM_KEYS[key]])

        sigma = NOMINAL_SIGMA * (1.0 + rng("sensors.position.sigma").uniform(-0.5, 0.5, size=3))
        assert list(s.sensors.position.sigma) == sigma.tolist()
        assert list(s.sensors.position.bias) == rng("sensors.position.bias").uniform(-0.02, 0.02, size=3).tolist()
        assert s.sensors.position.latency == int(rng("sensors.position.latency").integers(0, 1, endpoint=True))
        assert list(s.sensors.attitude.sigma) == rng("sensors.attitude.sigma").uniform(0.0, 0.002, size=3).tolist()
        assert s.sensors.seed == int(rng("noise_seed").integers(0, 2**63 - 1))
        tau = 0.03 * float(1.0 + rng("actuators.col.time_constant").uniform(-0.3, 0.3, size=()))
        assert s.airframe.actuator_model().channels[0].time_constant == tau


def test_existing_draws_are_unchanged(realism_study, tmp_path):
    """Delta, wind seed, airframe factors and numbers are those of the study without realism."""
    with_r = load_study(realism_study)
    without = load_study(_write(tmp_path / "plain.yaml", _spec(None)))
    for sid in range(10):
        a, b = draw_sample(with_r, SEED, sid), draw_sample(without, SEED, sid)
        assert np.array_equal(a.delta, b.delta) and a.wind_seed == b.wind_seed
        assert all(np.array_equal(a.factors[k], b.factors[k]) for k in b.factors)
        da, db = a.airframe.to_dict(), b.airframe.to_dict()
        da.pop("actuators"), db.pop("actuators")
        da.pop("description", None), db.pop("description", None)
        assert da == db
        assert b.sensors is None and b.realism == {}
        n_af = len(a.plant()) - 12  # the servo numbers are the tail of the plant vector
        assert np.array_equal(a.plant()[:n_af], b.plant()[:n_af])
        assert not np.array_equal(a.plant()[n_af:], b.plant()[n_af:])


def test_a_changed_range_changes_that_quantity_only(realism_study, tmp_path):
    """Another bias range: other bias draws; sigma, latency, seed and servos as before."""
    other = copy.deepcopy(REALISM)
    other["sensors"]["position"]["bias"] = [-0.03, 0.01]
    a = load_study(realism_study)
    b = load_study(_write(tmp_path / "other.yaml", _spec(other)))
    for sid in range(5):
        sa, sb = draw_sample(a, SEED, sid), draw_sample(b, SEED, sid)
        assert sa.sensors.position.bias != sb.sensors.position.bias
        assert sa.sensors.position.sigma == sb.sensors.position.sigma
        assert sa.sensors.position.latency == sb.sensors.position.latency
        assert sa.sensors.attitude == sb.sensors.attitude and sa.sensors.seed == sb.sensors.seed
        assert sa.airframe == sb.airframe and np.array_equal(sa.delta, sb.delta)


# ============================================================================== the campaign
def test_draws_are_recorded_in_the_rows(campaign, realism_study):
    """samples.csv's realism column states the drawn sigma, bias, latency, seed, servo numbers."""
    study = load_study(realism_study)
    rows = read_rows(campaign.directory / "samples.csv")
    assert len(rows) == 4 and {draw_sample(study, SEED, r["sample"]).sensors.position.latency for r in rows} == {0, 1}
    for r in rows:
        s = draw_sample(study, SEED, r["sample"])
        got = json.loads(r["realism"])
        assert got == json.loads(json.dumps(s.realism))
        assert got["sensors"]["position"]["sigma"] == list(s.sensors.position.sigma)
        assert got["sensors"]["position"]["latency"] == s.sensors.position.latency
        assert got["sensors"]["seed"] == s.sensors.seed
        col = s.airframe.actuator_model().channels[0]
        assert got["actuators"]["col"] == {"time_constant": col.time_constant, "rate_limit": col.rate_limit}


def test_a_sample_flies_its_sensors_and_servos(campaign, realism_study):
    """Each campaign row equals a non-parametric ClosedLoop built from the sample's ActuatorModel
    and SensorModel (both latencies); the nominal servos and sensors give another result."""
    study = load_study(realism_study)
    design = load_design(DESIGN, airframe=study.airframe)
    rows = {r["sample"]: r for r in read_rows(campaign.directory / "samples.csv")}
    for sid in (0, 1, 2, 3):
        s = draw_sample(study, SEED, sid)
        scenario = dataclasses.replace(study.scenario, seed=s.wind_seed, sensors=s.sensors)
        lump = LumpedDisturbance.with_delta(s.airframe, s.delta)

        def fly(actuators, sensors):
            loop = _GivenPlant(controller=design.controller, airframe=s.airframe, disturbance=lump,
                              flapping=scenario.flapping, substeps=scenario.substeps,
                              divergence_bound=scenario.divergence_bound, actuators=actuators, sensors=sensors)
            sc = dataclasses.replace(scenario, sensors=sensors)
            return compute_metrics(loop.run(sc, backend="vm"), window_start=study.window_start).rms_position_error

        got = rows[sid]["rms_position_error"]
        assert got == pytest.approx(fly(s.airframe.actuator_model(), s.sensors), rel=1e-9, abs=0)
        nominal_servos = fly(study.airframe.actuator_model(), s.sensors)
        assert abs(nominal_servos - got) > 1e-6 * got
        if sid == 0:
            nominal_sensors = fly(s.airframe.actuator_model(), study.scenario.sensors)
            assert abs(nominal_sensors - got) > 1e-6 * got


def test_a_campaign_drawing_nothing_is_the_campaign_without_realism(cache, tmp_path):
    """Realism keys that draw nothing (the study's noise seed, no ranges): every column of
    samples.csv is the one of the same campaign without realism keys."""
    plain = _write(tmp_path / "a" / "study.yaml", _spec(None, duration=0.5))
    empty = _write(tmp_path / "b" / "study.yaml",
                   _spec({"sensors": {"noise_seed": "study"}, "actuators": {"col": {"time_constant": 0.0}}},
                         duration=0.5))
    run_campaign(plain, 2, tmp_path / "a" / "mc", seed=SEED, workers=1, cache_dir=cache)
    run_campaign(empty, 2, tmp_path / "b" / "mc", seed=SEED, workers=1, cache_dir=cache)
    a = (tmp_path / "a" / "mc" / "samples.csv").read_text()
    assert a == (tmp_path / "b" / "mc" / "samples.csv").read_text()
    assert all(r["realism"] is None for r in read_rows(tmp_path / "a" / "mc" / "samples.csv"))


def test_interrupted_campaign_resumes_to_the_same_table(realism_study, campaign, cache, tmp_path):
    """Stopped (KeyboardInterrupt from the progress callback, as Ctrl-C) after 2 of 4 samples
    (one sample per task; the campaign fixture flies its four in lanes), with a row cut in the middle of writing, then resumed: the uninterrupted samples.csv;
    a changed range then refuses to resume (ConfigError naming the directory)."""
    study = tmp_path / "s" / "study.yaml"  # a copy: its range is changed below
    _write(study, _spec(REALISM))
    out = tmp_path / "mc"

    def stop(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(study, 4, out, seed=SEED, workers=1, cache_dir=cache, progress=stop, samples_per_task=1)
    lines = (out / "samples.csv").read_text().splitlines()
    assert 1 + 2 <= len(lines) < 1 + 4
    with (out / "samples.csv").open("a") as fh:
        fh.write("3,pp,0.1")
    run_campaign(study, 4, out, seed=SEED, workers=1, cache_dir=cache)
    assert (out / "samples.csv").read_bytes() == (campaign.directory / "samples.csv").read_bytes()
    other = copy.deepcopy(REALISM)
    other["sensors"]["position"]["latency"] = [0, 2]
    _write(study, _spec(other))
    with pytest.raises(ConfigError, match="another study or seed") as exc:
        run_campaign(study, 4, out, seed=SEED, workers=1, cache_dir=cache)
    assert str(out) in str(exc.value)
    assert (out / "samples.csv").read_bytes() == (campaign.directory / "samples.csv").read_bytes()


# ============================================================================== bad keys
@pytest.mark.parametrize("realism, key", [
    ({"sensors": {"position": {"sigma": 1.5}}}, "montecarlo.realism.sensors.position.sigma"),
    ({"sensors": {"position": {"sigma": [0.2, 0.1]}}}, "montecarlo.realism.sensors.position.sigma"),
    ({"sensors": {"velocity": {"sigma": 0.1}}}, "montecarlo.realism.sensors.velocity.sigma"),
    ({"sensors": {"position": {"bias": [0.1, -0.1]}}}, "montecarlo.realism.sensors.position.bias"),
    ({"sensors": {"position": {"latency": [2, 1]}}}, "montecarlo.realism.sensors.position.latency"),
    ({"sensors": {"position": {"latency": [0, 1.5]}}}, "montecarlo.realism.sensors.position.latency"),
    ({"sensors": {"position": {"sigmaa": 0.1}}}, "montecarlo.realism.sensors.position.sigmaa"),
    ({"sensors": {"noise_seed": "each"}}, "montecarlo.realism.sensors.noise_seed"),
    ({"actuators": {"col": {"time_constant": 1.0}}}, "montecarlo.realism.actuators.col.time_constant"),
    ({"actuators": {"col": {"natural_frequency": 0.1}}}, "montecarlo.realism.actuators.col.natural_frequency"),
    ({"actuators": {"yaw": {"rate_limit": 0.1}}}, "montecarlo.realism.actuators.yaw"),
])
def test_bad_keys_are_one_line(tmp_path, realism, key):
    """One ConfigError line naming the study file and the key path (velocity: a relative
    half-width of a zero scenario sigma; col: a first-order servo has no natural frequency)."""
    path = _write(tmp_path / "bad.yaml", _spec(realism))
    with pytest.raises(ConfigError) as exc:
        load_study(path)
    text = str(exc.value)
    assert "\n" not in text and str(path) in text and key in text, text
