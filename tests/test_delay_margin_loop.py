"""The delay margin of verify on the helicopter loop itself, against the loop with the delay in it.

Source: the flight-realism issue ("add the measured delay and the loop is on the edge of
stability; add half of it and the loop is clearly stable"). A latency of d samples on every
measured group delays the whole loop by d samples, which for a scalar delay common to all
channels has the same characteristic equation det(I + L z^-d) = 0 as d samples at the plant
input. The loop with that latency is built by the simulator (its memory states) and
linearised on its own: an independent path from the frequency-domain eigen-locus computation
of ``workbench.verification.margins.delay_margin``. PP on the paper plant (Ts = 1 ms): the
margin is 29.27 samples (measured); the loop with 29 samples of latency has spectral radius
0.99976, with 30 it has 1.00064, and with 14 (about half) the delayed mode is far inside
and the slowest mode of the undelayed loop (0.99909) dominates.
(Planted: delay_margin reporting twice the delay -> the bracket fails.)
"""

from __future__ import annotations

import math

import pytest

import workbench as wb
from tests.conftest import ROOT
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.linear import linearize_loop
from workbench.simulation.sensors import SensorChannel, SensorModel
from workbench.verification.margins import BrokenLoop, delay_margin


def _radius(design, latency: int) -> float:
    ch = SensorChannel(latency=latency)
    sens = SensorModel(position=ch, velocity=ch, attitude=ch, body_rates=ch)
    return linearize_loop(ClosedLoop.for_scenario(design, Scenario(duration=1e-3, sensors=sens))).spectral_radius


@pytest.mark.slow
def test_pp_delay_margin_brackets_the_edge_of_the_delayed_loop():
    d = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml")
    lin = linearize_loop(ClosedLoop.for_scenario(d, Scenario(duration=1e-3)))
    dm = delay_margin(BrokenLoop(lin.A, lin.B, lin.C, lin.D, d.sample_time))
    assert 20 < dm.samples < 40 and dm.seconds == pytest.approx(dm.samples * d.sample_time, rel=1e-12)
    below, above = math.floor(dm.samples), math.ceil(dm.samples)
    assert _radius(d, below) < 1 < _radius(d, above)
    assert _radius(d, below // 2) == pytest.approx(lin.spectral_radius, abs=1e-5)
