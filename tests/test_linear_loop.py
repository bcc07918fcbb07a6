"""The linearised loop of workbench/simulation/linear.py: quantiser, sliding-law states, slow sensors.

Sources, each independent of the code path it checks:

* a quantiser has derivative 0 almost everywhere; the analyses must see it as the identity.
  The servo airframe (models/jiang2019_servos.yaml, with quantisation) is compared with the
  same airframe without quantisation steps (written here): same Jacobian to rounding.
  (Planted: J taken from the step as simulated, quantiser included -> the loop is open at
  the servos and its spectral radius is 1.00144: fails.)
* the states removed by ``LoopLinearization.without`` must not change the broken loop's
  transfer function: L(z) of the full and of the reduced realisation are compared at
  frequencies on the unit circle (planted: a driven and acting state removed -> differs).
* the monodromy of a loop whose position is read every 4 samples: its per-sample spectral
  radius equals the one of the explicit dense product of the 4 phase Jacobians, each taken
  by central differences of the simulated step with that phase's read flags (an
  independent path: numeric differences, dense products).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

import workbench as wb
from tests.conftest import ROOT
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.linear import hover_fixed_point, linearize_loop, periodic_spectral_radius
from workbench.simulation.sensors import SensorChannel, SensorModel

SERVOS = ROOT / "models" / "jiang2019_servos.yaml"
DESIGNS = ROOT / "designs" / "jiang2019"


def _loop(design, scenario):
    return ClosedLoop.for_scenario(design, scenario)


def test_quantiser_is_the_identity_in_the_linearisation(tmp_path):
    spec = yaml.safe_load(SERVOS.read_text())
    for cmd in spec["actuators"].values():
        cmd.pop("quantization", None)
    smooth = tmp_path / "servos_smooth.yaml"
    smooth.write_text(yaml.safe_dump(spec))
    sc = Scenario(duration=1e-3)
    d_q = wb.load_design(DESIGNS / "pp.yaml", airframe=wb.load_airframe(SERVOS))
    d_s = wb.load_design(DESIGNS / "pp.yaml", airframe=wb.load_airframe(smooth))
    Jq = linearize_loop(_loop(d_q, sc)).jacobian
    Js = linearize_loop(_loop(d_s, sc)).jacobian
    np.testing.assert_allclose(Jq, Js, rtol=0, atol=1e-12)
    assert np.max(np.abs(np.linalg.eigvals(Jq))) < 1


def test_removed_sliding_states_leave_the_transfer_function_unchanged():
    d = wb.load_design(DESIGNS / "pp_output_ism.yaml")
    full = linearize_loop(_loop(d, Scenario(duration=1e-3)))
    red, removed = full.without(d.controller.discontinuous_state_names)
    assert set(removed) == set(d.controller.discontinuous_state_names)
    assert full.spectral_radius == pytest.approx(1.0, abs=1e-12) and red.spectral_radius < 1

    def L(lin, w):
        z = np.exp(1j * w * lin.sample_time)
        n = lin.A.shape[0]
        return lin.C @ np.linalg.solve(z * np.eye(n) - lin.A, lin.B) + lin.D

    for w in (0.3, 3.0, 30.0, 300.0):
        np.testing.assert_allclose(L(red, w), L(full, w), rtol=1e-9, atol=1e-12)
    # nothing else is removable: a state that is driven and acts stays
    again, more = red.without(red.state_names)
    assert set(more) <= {"started"} | {n for n in red.state_names if n.startswith(("psi_s_prev", "P_s_prev"))}


def _fd_jacobian(loop, x, c, ref, exo, h=1e-7):
    f = loop.step_function(True)
    z0 = np.concatenate([x, c])
    n = z0.size

    def g(z):
        out = f(z[: x.size], z[x.size :], ref, exo)
        return np.concatenate([np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()])

    J = np.empty((n, n))
    for j in range(n):
        dz = np.zeros(n)
        dz[j] = h * (1 + abs(z0[j]))
        J[:, j] = (g(z0 + dz) - g(z0 - dz)) / (2 * dz[j])
    return J


def test_periodic_loop_radius_equals_the_product_of_phase_jacobians():
    d = wb.load_design(DESIGNS / "pp.yaml")
    sens = SensorModel(position=SensorChannel(every=4), velocity=SensorChannel(every=2))
    loop = _loop(d, Scenario(duration=1e-3, sensors=sens))
    lin = linearize_loop(loop)
    rho = periodic_spectral_radius(loop, lin)
    x, c = hover_fixed_point(loop)
    ref = np.asarray(wb.simulation.references.hover().function()(0.0)).ravel()
    Phi = np.eye(x.size + c.size)
    for k in range(4):
        exo = np.zeros(loop.n_exo)
        held = list(loop.layout.held)  # exo ends with the read flags of the held entries
        exo[len(exo) - len(held):] = (k % sens.every_vector()[held] == 0).astype(float)
        Phi = _fd_jacobian(loop, x, c, ref, exo) @ Phi
    rho_fd = np.max(np.abs(np.linalg.eigvals(Phi))) ** 0.25
    assert rho == pytest.approx(rho_fd, abs=1e-7)
    assert rho < 1
    # a different read period is another loop: the radius differs
    other = _loop(d, Scenario(duration=1e-3, sensors=dataclasses.replace(sens, position=SensorChannel(every=40))))
    assert periodic_spectral_radius(other, linearize_loop(other)) != pytest.approx(rho, abs=1e-9)
