"""The lane rollout (workbench.simulation.lanes): several runs in SIMD lanes, each with the
bits of the scalar rollout.

Sources: CasADi's virtual machine, an independent evaluation of each operation (its C++
``std::`` functions), on special values; and the scalar compiled rollout of whole closed
loops (itself bit-identical to the VM, tests/test_rollout.py, tests/test_simulate.py), one
run at a time, for an ideal loop, a loop with servos and sensors, and lanes that diverge
while others fly on.
"""

from __future__ import annotations

import copy
import dataclasses

import casadi as ca
import numpy as np
import pytest

from tests.conftest import ROOT
from workbench.design import load_design
from workbench.errors import SimulationError
from workbench.model import load_airframe
from workbench.model.helicopter import PARAMETER_NAMES
from workbench.signals import REFERENCE
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation.build_cache import compile_source, generate_source
from workbench.simulation.lanes import compile_lanes, lanes_source, loop_lanes, run_lanes, supported_lanes
from workbench.simulation.rollout import without_branches
from workbench.simulation.sensors import SensorChannel, SensorModel

SPECIAL = [0.0, -0.0, 1.0, -1.0, 2.5, -0.75, np.inf, -np.inf, np.nan, 1e-310, -1e-310, 3e300]


def _op_step():
    """A step whose ``u`` output is every operation the lane generator writes, of the
    per-sample input ``w = (a, b)``; state carried unchanged, health 0."""
    x, c = ca.SX.sym("x"), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", len(REFERENCE)), ca.SX.sym("w", 2)
    a, b = w[0], w[1]
    ops = [a + b, a - b, a * b, a / b, -a, a**2, 2 * a, 1 / a, a < b, a <= b, a == b, a != b,
           ca.logic_not(a), ca.logic_and(a, b), ca.logic_or(a, b), ca.if_else(a, b, 0), ca.fmin(a, b),
           ca.fmax(a, b), ca.sign(a), ca.fabs(a), ca.sqrt(a), ca.sin(a), ca.cos(a), ca.tan(a), ca.asin(a),
           ca.acos(a), ca.atan(a), ca.exp(a), ca.log(a), ca.sinh(a), ca.cosh(a), ca.tanh(a), ca.asinh(a),
           ca.acosh(a), ca.atanh(a), ca.erf(a), ca.floor(a), ca.ceil(a), ca.log1p(a), ca.expm1(a),
           a**b, a**3.5, ca.atan2(a, b), ca.fmod(a, b), ca.hypot(a, b), ca.copysign(a, b), ca.remainder(a, b),
           ca.SX(0.1), ca.SX(np.inf), ca.SX(-np.inf)]
    u = ca.vertcat(*ops)
    return ca.Function("ops", [x, c, ref, w], [x, c, u, a, c, 0 * c]), len(ops)


@pytest.mark.parametrize("lanes", [None, 2])
def test_each_operation_gives_the_bits_of_the_scalar_rollouts_c(tmp_path, lanes):
    """Every pair of special values (signed zeros, infinities, NaN, subnormals, a huge
    number), one pair per sample, a different order in each lane: each lane's outputs are
    those of CasADi's C of the same Function as the scalar rollout compiles it
    (``without_branches``), bit for bit, NaN signs included; and CasADi's VM's numbers (the
    VM's ``log`` of a negative number is +NaN where the C library's is -NaN, the one
    difference of sign). ``lanes=None`` is this machine's width (4 with AVX2), 2 the
    baseline registers every x86-64 processor has."""
    step, n_ops = _op_step()
    lr = compile_lanes(step, f"ops_{lanes}", lanes=lanes, cache_dir=tmp_path)
    pairs = np.array([(p, q) for p in SPECIAL for q in SPECIAL])
    N = len(pairs)
    rng = np.random.default_rng(0)
    orders = [rng.permutation(N) for _ in range(lr.lanes)]
    refs = np.zeros((N, len(REFERENCE)))
    outs, done = lr(refs, [(np.zeros(1), np.zeros(1), pairs[o]) for o in orders])
    assert done == N
    scalar = compile_source("ops", without_branches(generate_source(step)), cache_dir=tmp_path).function
    want = np.asarray(scalar.map(N)(0, 0, 0, pairs.T)[2]).T  # (N, n_ops)
    vm = np.asarray(step.map(N)(0, 0, 0, pairs.T)[2]).T
    assert np.array_equal(want, vm, equal_nan=True)
    for o, out in zip(orders, outs):
        assert out[2].shape == (N, n_ops)
        assert out[2].tobytes() == want[o].tobytes()


def test_an_operation_it_does_not_write_is_refused_by_name():
    """Source: the module docstring (the caller then uses the scalar rollout)."""
    x, c = ca.SX.sym("x"), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", len(REFERENCE)), ca.SX.sym("w", 1)
    f = ca.Function("erfinv", [x, c, ref, w], [x, c, ca.erfinv(w), w, c, 0 * c])
    with pytest.raises(SimulationError, match="does not write CasADi operation"):
        lanes_source(f, "erfinv_l")
    with pytest.raises(SimulationError, match="needs a step of 4"):
        lanes_source(ca.Function("two", [x, c], [x, c, x, x, x, x]), "two_l")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("lanes_cache")


def _same(got, want) -> None:
    for name in ("x", "u", "aux", "status", "health", "controller_state", "measurement", "wind"):
        g, w = getattr(got, name), getattr(want, name)
        assert (g is None) == (w is None), name
        if g is not None:
            assert np.asarray(g).tobytes() == np.asarray(w).tobytes(), name
    assert (got.diverged, got.divergence_index, got.divergence_reason) == \
        (want.diverged, want.divergence_index, want.divergence_reason)


def test_parametric_loop_lanes_equal_scalar_runs_and_a_diverging_lane_does_not_touch_the_others(cache, jiang_airframe):
    """The paper's PP design (Sec. 4.1.1), parametric: five runs (a group of four and one
    alone) of different wind seeds and plants, one of them with the lateral cyclic's sign
    flipped (B[0][2] < 0: positive feedback, it diverges) beside healthy lanes. Each
    result is the scalar compiled run's, bit for bit, its divergence included."""
    design = load_design(ROOT / "designs" / "jiang2019" / "pp.yaml", airframe=jiang_airframe)
    sc = Scenario(duration=3.0)
    loop = ClosedLoop.for_scenario(design, sc, parametric=True)
    base = loop.plant_parameters
    flipped = base.copy()
    flipped[PARAMETER_NAMES.index("B[0][2]")] *= -1
    heavy = base.copy()
    heavy[PARAMETER_NAMES.index("mass")] *= 1.1
    plants = [base, flipped, heavy, base, heavy]
    scenarios = [dataclasses.replace(sc, seed=s) for s in (0, 1, 2, 3, 4)]
    got = run_lanes(loop, scenarios, plants=plants, cache_dir=cache)
    assert [r.settings["lanes"] for r in got] == [loop_lanes(loop, cache_dir=cache).lanes] * 5
    assert [r.diverged for r in got] == [False, True, False, False, False]
    for r, s, p in zip(got, scenarios, plants):
        _same(r, loop.run(s, plant=p, cache_dir=cache))


def test_loop_with_servos_and_sensors_lanes_equal_scalar_runs(cache):
    """The servo airframe (models/jiang2019_servos.yaml) with noisy, delayed sensors read
    every 5 samples: three runs of different sensor seeds and noise levels (per-run loops
    that share the builds, as a campaign makes them) equal the scalar runs bit for bit,
    the measurement included."""
    af = load_airframe(ROOT / "models" / "jiang2019_servos.yaml")
    design = load_design(ROOT / "designs" / "jiang2019" / "pp.yaml", airframe=af)
    sensors = SensorModel(position=SensorChannel(sigma=0.02, latency=2, every=5), velocity=SensorChannel(sigma=0.05),
                          attitude=SensorChannel(sigma=0.002), body_rates=SensorChannel(sigma=0.01),
                          computation_delay=1, seed=1)
    sc = Scenario(duration=2.0, sensors=sensors)
    loop = ClosedLoop.for_scenario(design, sc)
    variants = [dataclasses.replace(sensors, seed=k, attitude=SensorChannel(sigma=0.002 * (k + 1))) for k in range(3)]
    scenarios = [dataclasses.replace(sc, sensors=v, seed=k) for k, v in enumerate(variants)]
    loops = []
    for v in variants:  # as workbench.campaign.worker.with_sensors makes them
        lp = copy.copy(loop)
        object.__setattr__(lp, "sensors", v)
        loops.append(lp)
    got = run_lanes(loop, scenarios, loops=loops, cache_dir=cache)
    assert all(r.measurement is not None for r in got)
    for r, s, lp in zip(got, scenarios, loops):
        _same(r, lp.run(s, cache_dir=cache))


def test_runs_of_another_reference_or_a_foreign_loop_are_refused(cache, jiang_airframe):
    """Source: run_lanes' docstring: every lane flies the same reference over the same
    horizon, and every loop shares the builds of the first."""
    design = load_design(ROOT / "designs" / "jiang2019" / "pp.yaml", airframe=jiang_airframe)
    sc = Scenario(duration=1.0)
    loop = ClosedLoop.for_scenario(design, sc)
    with pytest.raises(SimulationError, match="same reference over the same horizon"):
        run_lanes(loop, [sc, dataclasses.replace(sc, duration=0.5)], cache_dir=cache)
    other = ClosedLoop.for_scenario(design, sc)
    with pytest.raises(SimulationError, match="shares its builds|share"):
        run_lanes(loop, [sc, sc], loops=[loop, other], cache_dir=cache)


def test_this_machine_gets_four_lanes_where_it_has_avx2():
    """Source: /proc/cpuinfo, read here independently of the module."""
    try:
        flags = next(line for line in open("/proc/cpuinfo") if line.startswith("flags")).split()
    except (OSError, StopIteration):
        pytest.skip("no /proc/cpuinfo")
    lanes, extra, guard = supported_lanes()
    assert (lanes, guard) == ((4, "avx2") if "avx2" in flags else (2, None))


def test_the_lane_source_of_a_loop_built_twice_is_the_same_text(jiang_airframe):
    """Source: the build cache's contract (a library is found by the hash of its source):
    the same design and plant, synthesised and built twice, write the same C, so that a
    campaign's second run (or a second worker) does not compile again."""
    path = ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml"
    sources = []
    for _ in range(2):
        loop = ClosedLoop.for_scenario(load_design(path, airframe=jiang_airframe), Scenario(duration=1.0), parametric=True)
        sources.append(lanes_source(loop.step_expanded, "twice", 4, 1, "avx2"))
    assert sources[0] == sources[1]


def test_the_run_stops_when_every_lane_has_diverged_and_the_rest_is_zero(tmp_path):
    """Source: an analytic case and the module docstring. ``x+ = x + w`` from ``x0 = 0``
    with the health ``x >= 3``: lane ``l`` driven by ``w = l + 1`` is unhealthy from sample
    ``ceil(3 / (l + 1))`` on; the call returns after the sample where the last lane (w = 1,
    sample 3) is, having evaluated 4 samples, each by the closed form ``x_{k+1} = (k + 1) w``,
    and the rows after them are 0."""
    x, c = ca.SX.sym("x"), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", len(REFERENCE)), ca.SX.sym("w", 1)
    step = ca.Function("stop", [x, c, ref, w], [x + w, c, x, ca.vertcat(x, x), c, x >= 3])
    lr = compile_lanes(step, "stop_l", cache_dir=tmp_path)
    N = 10
    runs = [(np.zeros(1), np.zeros(1), np.full((N, 1), lane + 1.0)) for lane in range(lr.lanes)]
    outs, done = lr(np.zeros((N, len(REFERENCE))), runs)
    assert done == 4
    for lane, out in enumerate(outs):
        np.testing.assert_array_equal(out[0][:4, 0], (lane + 1.0) * np.arange(1, 5))
        assert not out[0][4:].any() and not out[5][4:].any()


def test_a_shipped_loop_flies_lanes_with_no_compiler(cache, jiang_airframe, monkeypatch, tmp_path):
    """Source: the scalar compiled run. A campaign's shipped loop (ship_loop with lanes, then
    pickled and unpickled as the kit is) in a process whose compiler is missing and whose
    cache is empty: its lane rollout is installed from the carried bytes, nothing is
    compiled, and its lanes give the scalar runs' bits."""
    import pickle

    from workbench.campaign.shipping import ship_loop
    from workbench.simulation import build_cache

    design = load_design(ROOT / "designs" / "jiang2019" / "pp.yaml", airframe=jiang_airframe)
    sc = Scenario(duration=1.0)
    loop = ClosedLoop.for_scenario(design, sc, parametric=True)
    with ca.global_pickle_context():
        data = pickle.dumps(ship_loop(loop, 1000, cache_dir=cache, lanes=True))
    with ca.global_unpickle_context():
        worker = pickle.loads(data)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    empty = tmp_path / "worker_cache"
    before = build_cache.compile_count()
    scenarios = [dataclasses.replace(sc, seed=s) for s in (3, 4)]
    got = run_lanes(worker, scenarios, plants=[loop.plant_parameters] * 2, cache_dir=empty)
    assert build_cache.compile_count() == before and loop_lanes(worker, cache_dir=empty).compiled is False
    assert all(r.settings["lanes"] == loop_lanes(loop, cache_dir=cache).lanes for r in got)
    for r, s in zip(got, scenarios):
        _same(r, loop.run(s, plant=loop.plant_parameters, cache_dir=cache))
