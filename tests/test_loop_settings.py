"""A result states the servos it flew (workbench/simulation/assembly.py run_settings).

Source: "results carry their settings" (docs/design.md#results-carry-evidence): a parametric
loop given perturbed servo numbers (a campaign sample, or its re-run) must state those
numbers, not the airframe's nominal ones. (Planted: the settings taken from the loop's own
actuator model -> the stated time constant is the nominal 0.03 s: fails.)
"""

from __future__ import annotations

import workbench as wb
from tests.conftest import ROOT
from workbench.simulation import ClosedLoop, Scenario


def test_parametric_run_states_the_servo_numbers_it_flew():
    af = wb.load_airframe(ROOT / "models" / "jiang2019_servos.yaml")
    d = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml", airframe=af)
    sc = Scenario(duration=0.01)
    loop = ClosedLoop.for_scenario(d, sc, parametric=True)
    names = af.actuator_model().parameter_names()
    pv = loop.plant_parameters.copy()
    n = pv.size - len(names)
    pv[n + names.index("col.bandwidth")] = 0.05  # a first-order servo's entry is its time constant
    pv[n + names.index("lon.rate_limit")] = 2.5
    r = loop.run(sc, plant=pv, backend="python")
    act = r.settings["actuators"]
    assert act["col"]["time_constant"] == 0.05 and act["lon"]["rate_limit"] == 2.5
    assert act["ped"]["time_constant"] == af.actuator_model().channels[3].time_constant
    nominal = loop.run(sc, backend="python")
    assert nominal.settings["actuators"]["col"]["time_constant"] == 0.03


def test_rotor_input_is_the_servo_position_or_the_quantised_command():
    """ClosedLoop.rotor_input (the divergence reason's thrust): with servos the rotor gets the
    servo positions of the loop state, whatever the command; without them the command,
    quantised where the channel has a step (here none: the paper airframe), so the command
    itself. Source: the actuator chain of workbench/model/actuators.py (a mutation run found
    no test reaching this function)."""
    import numpy as np

    af = wb.load_airframe(ROOT / "models" / "jiang2019_servos.yaml")
    d = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml", airframe=af)
    loop = ClosedLoop.for_scenario(d, Scenario(duration=0.01))
    x, _ = loop.initial_state()
    names = loop.plant.state_names + loop.actuators.state_names
    pos = [names.index(f"servo_{c}") for c in ("col", "lon", "lat", "ped")]
    x[pos] = [0.11, -0.12, 0.13, -0.14]
    np.testing.assert_array_equal(loop.rotor_input(x, np.array([0.3, 0.3, 0.3, 0.3])), [0.11, -0.12, 0.13, -0.14])
    paper = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml")
    ideal = ClosedLoop.for_scenario(paper, Scenario(duration=0.01))
    xi, _ = ideal.initial_state()
    np.testing.assert_array_equal(ideal.rotor_input(xi, np.array([0.01, 0.02, -0.03, 0.04])), [0.01, 0.02, -0.03, 0.04])


def test_compiled_rollouts_are_kept_per_horizon_backend_and_cache(tmp_path):
    """ClosedLoop.compiled memoises one library per (chunk, expand, cache directory): another
    chunk is another Function, the MX rollout another library, another cache directory gets
    its own copy. (Mutation survivors: the memo key dropped or blurred returned the first
    library for every call.)"""
    d = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml")
    loop = ClosedLoop.for_scenario(d, Scenario(duration=0.01))
    a = loop.compiled(5, cache_dir=tmp_path / "a")
    assert loop.compiled(5, cache_dir=tmp_path / "a") is a
    b = loop.compiled(7, cache_dir=tmp_path / "a")
    assert b.function.size2_out(0) == 7 and a.function.size2_out(0) == 5
    c = loop.compiled(5, cache_dir=tmp_path / "b")
    assert c is not a
    assert c.library.resolve().parent == (tmp_path / "b").resolve()
    mx = loop.compiled(5, expand=False, cache_dir=tmp_path / "a")
    assert mx is not a and mx.key != a.key


def test_rollout_functions_are_kept_per_horizon_and_backend_and_checked():
    """ClosedLoop.rollout: n_steps >= 1 (a ConfigError naming it otherwise), one Function per
    (n_steps, expand): 1 and 3 samples are different Functions, the MX one another
    (mutation survivors of its argument check and memo key)."""
    import pytest

    from workbench.errors import ConfigError

    d = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml")
    loop = ClosedLoop.for_scenario(d, Scenario(duration=0.01))
    one, three = loop.rollout(1), loop.rollout(3)
    assert one.size2_out(0) == 1 and three.size2_out(0) == 3 and loop.rollout(3) is three
    mx = loop.rollout(3, expand=False)
    assert mx is not three and mx.name().endswith("_mx")
    with pytest.raises(ConfigError, match=r"^n_steps: "):
        loop.rollout(0)


def test_a_scenario_differing_in_any_one_plant_setting_is_refused():
    """ClosedLoop.matches / run: each of flapping, substeps, divergence bound, sensors and
    uncertainty alone makes another loop; run refuses it with the whole message, and a bad
    backend is named (mutation survivors: `and` -> `or` in matches, the messages)."""
    import dataclasses

    import pytest

    from workbench.errors import SimulationError
    from workbench.simulation.sensors import SensorChannel, SensorModel

    d = wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml")
    base = Scenario(duration=0.01)
    loop = ClosedLoop.for_scenario(d, base)
    assert loop.matches(base)
    others = [dataclasses.replace(base, flapping=False), dataclasses.replace(base, substeps=2),
              dataclasses.replace(base, divergence_bound=50.0),
              dataclasses.replace(base, sensors=SensorModel(position=SensorChannel(latency=1))),
              dataclasses.replace(base, uncertainty="none")]
    for sc in others:
        assert not loop.matches(sc)
        with pytest.raises(SimulationError, match=r"^the scenario's plant settings \(flapping, substeps, divergence "
                           r"bound, uncertainty, sensors\) differ from this closed loop's; build a new ClosedLoop$"):
            loop.run(sc)
    with pytest.raises(SimulationError, match=r"^backend: expected one of compiled, vm, python, found 'gpu'$"):
        loop.run(base, backend="gpu")
