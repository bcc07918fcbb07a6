"""identify on software-in-the-loop logs: the workbench's closed loop flies the excitation, its series CSV is the log.

Sources: the logs come from a path independent of the estimator (the closed loop of
:mod:`workbench.simulation.closed_loop`: its own RK4 step in MX, the controller in the
loop, the excitation injected at the command, the CSV written and read back), the model is
exact (no wind, no model error), so noise-free data have the true airframe as their
optimum; with the realism issue's sensor model (white noise per group, seeded) the
Cramér-Rao intervals of the output-error estimate cover the truth at their level. The
controller acts on the noisy measurement, so the inputs depend on past noise: output error
stays consistent (the noise at sample k is independent of the commands before it).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from workbench.design import load_design
from workbench.identification.excitation import excitation_sequence
from workbench.identification.readers import read_log
from workbench.identification.run import IdentificationSettings, identify
from workbench.model import load_airframe
from workbench.model.helicopter import airframe_parameters
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.disturbances import WindModel
from workbench.simulation.references import hover
from workbench.simulation.sensors import SensorChannel, SensorModel

from test_identify import _check_coverage, relative_errors, wrong_airframe  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "jiang2019.yaml"
DESIGN = ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml"
NO_WIND = WindModel(mean=(0.0, 0.0), sigma=0.0)
TS = 0.001


def _sensors(seed: int) -> SensorModel:
    """2 cm, 2 cm/s, 0.1 deg, 0.3 deg/s white noise (a small helicopter's GNSS-INS)."""
    return SensorModel(position=SensorChannel(sigma=0.02), velocity=SensorChannel(sigma=0.02),
                       attitude=SensorChannel(sigma=0.002), body_rates=SensorChannel(sigma=0.005), seed=seed)


@pytest.fixture(scope="module")
def excited():
    """PP + output ISM on Table 1 at hover, 3-2-1-1s of 0.1 s pulses on every input, about 3x
    the default amplitudes (the paper's airframe has no limits)."""
    af = load_airframe(PAPER)
    design = load_design(DESIGN, airframe=af)
    seq = excitation_sequence(af, kind="3211", sample_time=TS, pulse=0.1, gap=0.6,
                              amplitude={"col": 0.02, "lon": 0.04, "lat": 0.04, "ped": 0.01})
    duration = math.ceil(seq.end) + 1.0
    return af, design, seq, duration


def _fly(excited, tmp_path, sensors=None, name="run"):
    af, design, seq, duration = excited
    kw = dict(duration=duration, reference=hover(), wind=NO_WIND, uncertainty="none", excitation=seq)
    if sensors is not None:
        kw["sensors"] = sensors
    scenario = Scenario(**kw)
    result = ClosedLoop.for_scenario(design, scenario).run(scenario)
    assert not result.diverged
    path = tmp_path / f"{name}.csv"
    result.to_csv(path)
    return read_log(path), result


def test_a_noise_free_closed_loop_log_gives_the_airframe_back(excited, tmp_path):
    """The closed loop's series CSV (states, commands incl. the excitation): the 24 default
    parameters from a file 20 % off, recovered to 1e-6 relative."""
    af = excited[0]
    log, result = _fly(excited, tmp_path)
    assert log.format == "series" and np.array_equal(log.u, result.u)
    res = identify([log], wrong_airframe(af), IdentificationSettings(validation=0.2, window=1.0))
    err = relative_errors(res, airframe_parameters(af))
    assert err.max() < 1e-6, dict(zip([f.key for f in res.free], err))


@pytest.mark.slow
def test_intervals_cover_the_truth_with_the_sensor_model(excited, tmp_path):
    """20 seeds of the sensor model (the controller in the loop sees the noise too): the 95 %
    intervals of 8 parameters cover the truth at their level and E|z| is about 0.8."""
    from test_identify import SMALL_FREE
    af = excited[0]
    truth = airframe_parameters(af)
    z = []
    for seed in range(20):
        log, _ = _fly(excited, tmp_path, sensors=_sensors(seed), name=f"seed{seed}")
        res = identify([log], wrong_airframe(af, seed=2000 + seed), IdentificationSettings(free=SMALL_FREE, validation=0.0))
        true = np.array([truth[f.index] for f in res.free])
        z.append((res.estimate - true) / res.uncertainty.standard_error)
    _check_coverage(np.array(z))
