"""The sliding-mode laws' gains as runtime inputs (Controller.step_tunable, ClosedLoop(tunable=True)).

Source: issue "workbench tune", item 3: "A new candidate must not trigger a recompilation.
The compiled closed loop takes the tunable numbers as runtime parameters: one CasADi
Function, compiled once per design structure." So: (1) at the design's own numbers the
tunable step is the baked ``Controller.step``; (2) other numbers give exactly what a design
rebuilt with them gives; (3) one compiled library serves every gains vector; (4) a wrong
``gains`` is refused by name. The baked path itself is guarded by
tests/test_behaviour_unchanged.py and tests/test_codegen.py.

Planted (each once, seen failing, reverted): the second-order law reading alpha from the
beta half of ``gains`` (test 2 fails); the boundary layer reading rho and epsilon swapped
(test 1 fails); the folding-aware product ``_times`` of ism.py replaced by ``k * a`` (the
chaotic boundary-layer loop drifts from the baked one: test 1b fails); ``ClosedLoop.compiled``
building in a fresh directory on every call (test 3 counts 3 compilations); the
length check of ``rollout.held_inputs`` removed (test 4 gets CasADi's error instead).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import yaml

from tests.conftest import ROOT
from workbench.campaign.shipping import WorkerKit, pack_kit, ship_loop, unpack_kit
from workbench.design import load_design
from workbench.errors import SimulationError
from workbench.model.linearization import REF_SIZE
from workbench.simulation import ClosedLoop, Scenario, build_cache

DESIGNS = ROOT / "designs" / "jiang2019"
SHORT = dataclasses.replace(Scenario(), duration=2.0)


def _design(name):
    return load_design(DESIGNS / f"{name}.yaml")


def _rebuilt(tmp_path, name, position_alpha, yaw_alpha):
    """``name`` rebuilt from a copy of its file whose second-order laws have these alpha."""
    d = _design(name)
    spec = yaml.safe_load((DESIGNS / f"{name}.yaml").read_text())
    spec["position"]["ism"]["law"]["alpha"] = list(position_alpha)
    spec["yaw"]["ism"]["law"]["alpha"] = yaw_alpha
    path = tmp_path / f"{name}_{'_'.join(map(str, position_alpha))}_{yaw_alpha}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return load_design(path, airframe=d.airframe)


def _random_inputs(ctrl, rng):
    """Admissible inputs near hover: T_m near m g, started or not, law states and errors
    from 1e-6 to 1e-1 (inside and outside a boundary layer)."""
    state = ctrl.initial_state()
    af = ctrl.linearization.model.airframe
    state[0] = af.mass * af.gravity * (1 + 0.05 * rng.normal())
    state[1] = 0.5 * rng.normal()
    state[2] = float(rng.integers(0, 2))
    n_law = len(ctrl.position_law.state_names) + len(ctrl.yaw_law.state_names)
    state[3 : 3 + n_law] = rng.normal(size=n_law) * 10.0 ** rng.uniform(-6, -1)
    meas = np.asarray(ctrl.linearization.hover_trim().state, dtype=float)[:12].copy()
    meas += rng.normal(size=12) * 10.0 ** rng.uniform(-6, -1)
    ref = rng.normal(size=REF_SIZE) * 10.0 ** rng.uniform(-6, -1)
    return state, meas, ref


@pytest.mark.parametrize("name", ["pp_output_ism", "first_order_output_ism", "pp", "bsdo"])
def test_step_tunable_at_the_design_gains_is_step(name):
    """1: step_tunable(state, meas, ref, tunable_values()) = step(state, meas, ref), to 1e-15
    relative, on 200 random admissible inputs; pp and bsdo take an empty gains vector."""
    ctrl = _design(name).controller
    names, values = ctrl.tunable_names, ctrl.tunable_values()
    expected = {
        "pp_output_ism": tuple(f"P_{g}[{i}]" for g in ("alpha", "beta") for i in range(3)) + ("psi_alpha[0]", "psi_beta[0]"),
        "first_order_output_ism": ("P_rho", "P_epsilon", "psi_rho", "psi_epsilon"),
    }.get(name, ())
    assert names == expected and values.shape == (len(names),)
    assert ctrl.step_tunable.name_in() == ["state", "meas", "ref", "gains"] and ctrl.step_tunable.nnz_in(3) == len(names)
    rng = np.random.default_rng(3)
    for _ in range(200):
        state, meas, ref = _random_inputs(ctrl, rng)
        want = ctrl.step(state, meas, ref)
        got = ctrl.step_tunable(state, meas, ref, values)
        for w, g in zip(want, got):
            np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-15, atol=0)


def test_tunable_loop_at_the_design_gains_is_the_baked_loop_bit_for_bit():
    """1b: the boundary-layer design is chaotic (tests/test_behaviour_unchanged.py: one ulp
    grows to metres), so its tunable loop at the design's gains must be the baked loop to
    the bit over 2 s, not only close (the vm backend on both)."""
    d = _design("first_order_output_ism")
    baked = ClosedLoop.for_scenario(d, SHORT).run(SHORT, backend="vm")
    tuned = ClosedLoop.for_scenario(d, SHORT, tunable=True).run(SHORT, backend="vm")
    np.testing.assert_array_equal(tuned.x, baked.x)
    np.testing.assert_array_equal(tuned.u, baked.u)
    assert tuned.settings["gains"] == {"P_rho": 1e4, "P_epsilon": 1e-3, "psi_rho": 1e4, "psi_epsilon": 1e-3}


def test_a_changed_alpha_in_gains_is_the_design_rebuilt_with_it(tmp_path):
    """2: alpha = (3, 2.5, 4) for position, 3.5 for yaw as gains of pp_output_ism equals the
    design rebuilt from a file with those alpha (beta stays 2): one step to 1e-12, and a 2 s
    closed-loop run to 1e-12 (a run that differs from the design's own numbers)."""
    d = _design("pp_output_ism")
    r = _rebuilt(tmp_path, "pp_output_ism", (3.0, 2.5, 4.0), 3.5)
    gains = r.controller.tunable_values()
    np.testing.assert_array_equal(gains, [3.0, 2.5, 4.0, 2, 2, 2, 3.5, 2])
    rng = np.random.default_rng(7)
    for _ in range(50):
        state, meas, ref = _random_inputs(d.controller, rng)
        for w, g in zip(r.controller.step(state, meas, ref), d.controller.step_tunable(state, meas, ref, gains)):
            np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-12, atol=1e-12)
    loop = ClosedLoop.for_scenario(d, SHORT, tunable=True)
    tuned = loop.run(SHORT, backend="vm", gains=gains)
    rebuilt = ClosedLoop.for_scenario(r, SHORT).run(SHORT, backend="vm")
    np.testing.assert_allclose(tuned.x, rebuilt.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tuned.u, rebuilt.u, rtol=1e-12, atol=1e-12)
    own = loop.run(SHORT, backend="vm")
    assert np.max(np.abs(own.u - tuned.u)) > 1e-6  # the gains did act


def test_one_compiled_rollout_serves_every_gains_vector_and_ships(tmp_path):
    """3: the compiled tunable rollout of pp_output_ism runs three gains vectors with one
    compilation (build_cache.compile_count) and equals the rebuilt designs' baked runs to
    1e-9; shipped to a worker (campaign/shipping.py, pickled), it still runs candidates with
    no compiler."""
    d = _design("pp_output_ism")
    loop = ClosedLoop.for_scenario(d, SHORT, tunable=True)
    cache = tmp_path / "cache"
    before = build_cache.compile_count()
    for alpha, yaw_alpha in (((3.0, 2.5, 4.0), 3.5), ((1.5, 1.5, 1.5), 2.5), ((6.0, 5.0, 4.0), 1.0)):
        r = _rebuilt(tmp_path, "pp_output_ism", alpha, yaw_alpha)
        got = loop.run(SHORT, cache_dir=cache, gains=r.controller.tunable_values())
        want = ClosedLoop.for_scenario(r, SHORT).run(SHORT, backend="vm")
        np.testing.assert_allclose(got.x, want.x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(got.u, want.u, rtol=1e-9, atol=1e-9)
    assert build_cache.compile_count() - before == 1
    shipped = ship_loop(loop, 1000, cache_dir=cache)
    assert shipped.tunable and build_cache.compile_count() - before == 1
    worker = unpack_kit(pack_kit(WorkerKit(study=None, study_hash="", loops={"d": shipped}))[0]).loops["d"]
    g = worker.controller.tunable_values() * 1.25
    on_worker = worker.run(SHORT, cache_dir=tmp_path / "worker", gains=g)
    here = loop.run(SHORT, cache_dir=cache, gains=g)
    np.testing.assert_array_equal(on_worker.x, here.x)
    assert build_cache.compile_count() - before == 1


def test_wrong_gains_are_refused_by_name():
    """4: a gains vector of the wrong length, and gains given to a loop that is not tunable:
    SimulationError naming what was expected."""
    d = _design("pp_output_ism")
    tunable = ClosedLoop.for_scenario(d, SHORT, tunable=True)
    with pytest.raises(SimulationError) as err:
        tunable.run(SHORT, backend="python", gains=np.ones(3))
    assert str(err.value) == ("gains: expected 8 numbers (P_alpha[0], P_alpha[1], P_alpha[2], P_beta[0], "
                              "P_beta[1], P_beta[2], psi_alpha[0], psi_beta[0]), found 3")
    baked = ClosedLoop.for_scenario(d, SHORT)
    with pytest.raises(SimulationError, match="^" + re.escape(
            "gains: only a tunable ClosedLoop takes gains; build it with tunable=True") + "$"):
        baked.run(SHORT, backend="python", gains=np.ones(8))
    pp = ClosedLoop.for_scenario(_design("pp"), SHORT, tunable=True)
    with pytest.raises(SimulationError) as err:
        pp.run(SHORT, backend="python", gains=[1.0])
    assert str(err.value) == "gains: expected 0 numbers (none), found 1"


def test_tunable_analysis_step_takes_the_gains_last():
    """The linear analyses' Function (analysis_step) of a tunable loop takes ``gains`` after
    ``plant`` and at the design's gains equals the baked loop's (workbench/simulation/linear.py
    must pass them: ClosedLoop docstring)."""
    d = _design("pp_output_ism")
    sc = Scenario()
    baked = ClosedLoop.for_scenario(d, sc, parametric=True).analysis_step
    tuned_loop = ClosedLoop.for_scenario(d, sc, parametric=True, tunable=True)
    tuned = tuned_loop.analysis_step
    assert tuned.name_in() == baked.name_in() + ["gains"]
    x, c = tuned_loop.initial_state()
    rng = np.random.default_rng(11)
    args = [x + 1e-3 * rng.normal(size=x.size), c, 1e-2 * rng.normal(size=REF_SIZE), np.zeros(2),
            tuned_loop._trim.commands, tuned_loop.plant_parameters]
    for w, g in zip(baked(*args), tuned(*args, d.controller.tunable_values())):
        np.testing.assert_array_equal(np.asarray(g), np.asarray(w))
