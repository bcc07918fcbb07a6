"""The lane rollout's (workbench.simulation.lanes) inputs, refusals, builds and what its
results state: the gaps that mutation run U of lanes.py found (docs/mutation.md).

Sources: CasADi's virtual machine, sample by sample, for an analytic toy step (every
operation in it, ``+ - *`` and a comparison, is one IEEE operation, so the VM's numbers
are the C's, bit for bit); :meth:`ClosedLoop.run` with the VM backend (the numbers of the
scalar compiled rollout, tests/test_rollout.py, tests/test_simulate.py) for whole loops; the
docstrings of lanes.py and of the build cache for the messages, names and places.
"""

from __future__ import annotations

import copy
import dataclasses
import platform
import re

import casadi as ca
import numpy as np
import pytest

from tests.conftest import ROOT
from workbench.design import load_design
from workbench.errors import CodegenError, SimulationError
from workbench.model.linearization import REF_SIZE
from workbench.simulation import ClosedLoop, Scenario
from workbench.simulation import lanes as lanes_mod
from workbench.simulation.build_cache import build_library, default_compiler, source_key
from workbench.simulation.lanes import (
    LaneRollout,
    compile_lanes,
    install_lanes,
    lane_description,
    lane_flags,
    lanes_source,
    loop_lanes,
    run_lanes,
    supported_lanes,
)
from workbench.simulation.references import hover

N = 7  # samples of the toy runs


def _whole(message: str) -> str:
    """A ``pytest.raises`` pattern that matches ``message`` and nothing more."""
    return "^" + re.escape(message) + "$"


def _toy_step() -> ca.Function:
    """``x+ = x + w``, ``c+ = c + ref[0]``, ``u = (p x0, q0 + 2 q1 + 4 q2, ref[5] - ref[17], NaN)``,
    ``aux = w1 - c``, status 0, health ``x0 >= 1e6``: every input reaches an output, two
    held inputs of different sizes (1 and 3) beside a per-sample input of 2, and a NaN
    constant."""
    x, c = ca.SX.sym("x", 2), ca.SX.sym("c")
    ref, w = ca.SX.sym("ref", REF_SIZE), ca.SX.sym("w", 2)
    p, q = ca.SX.sym("p"), ca.SX.sym("q", 3)
    u = ca.vertcat(p * x[0], q[0] + 2 * q[1] + 4 * q[2], ref[5] - ref[17], ca.SX(np.nan))
    return ca.Function("toy", [x, c, ref, w, p, q], [x + w, c + ref[0], u, w[1] - c, 0 * c, x[0] >= 1e6])


def _vm(step: ca.Function, refs, run) -> list[np.ndarray]:
    """The toy's outputs by CasADi's VM, one call per sample (rows = samples)."""
    x, c, w, *held = run
    rows = []
    for k in range(len(refs)):
        out = [np.asarray(o, dtype=float).reshape(-1) for o in step(x, c, refs[k], w[k], *held)]
        rows.append(out)
        x, c = out[0], out[1]
    return [np.array([r[o] for r in rows]) for o in range(step.n_out())]


def _runs(n_runs: int, seed: int = 0) -> tuple[np.ndarray, list[tuple]]:
    rng = np.random.default_rng(seed)
    refs = rng.normal(size=(N, REF_SIZE))
    runs = [(rng.normal(size=2), rng.normal(size=1), rng.normal(size=(N, 2)), rng.normal(size=1), rng.normal(size=3))
            for _ in range(n_runs)]
    return refs, runs


def _same_bits(outs_a, outs_b) -> None:
    assert len(outs_a) == len(outs_b)
    for lane_a, lane_b in zip(outs_a, outs_b):
        assert [o.shape for o in lane_a] == [o.shape for o in lane_b]
        for a, b in zip(lane_a, lane_b):
            assert a.tobytes() == b.tobytes()


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("lanes_checks_cache")


@pytest.fixture(scope="module")
def toy(cache):
    """The toy step's lane rollout for this machine, compiled in a fresh cache."""
    return compile_lanes(_toy_step(), "toy_checks", 2, cache_dir=cache)


@pytest.fixture
def default_cache(tmp_path, monkeypatch):
    """``$WORKBENCH_CACHE`` pointed at an empty directory of this test (the default cache)."""
    d = tmp_path / "default_cache"
    monkeypatch.setenv("WORKBENCH_CACHE", str(d))
    return d


# ---------------------------------------------------------------------------- the toy step


def test_every_input_reaches_its_lane_as_the_vm_computes_it(toy):
    """Source: CasADi's VM. A group one short of the lane width (the last lane repeats the
    first run, its outputs dropped): every run's outputs, the held inputs of 1 and 3 entries
    and the NaN constant included, are the VM's, bit for bit."""
    step = _toy_step()
    assert "wb_set1(NAN)" in lanes_source(step, "toy_checks", toy.lanes, 2)  # the NaN constant is written
    refs, runs = _runs(toy.lanes - 1)
    outs, done = toy(refs, runs)
    assert done == N and len(outs) == len(runs)
    _same_bits(outs, [_vm(step, refs, run) for run in runs])
    assert np.isnan(outs[0][2][:, 3]).all()


def test_integer_inputs_are_read_as_doubles(toy):
    """Source: the calling convention (doubles). Integer arrays for the reference and every
    input of a run give the bits of the same numbers as floats."""
    rng = np.random.default_rng(1)
    refs = rng.integers(1, 9, size=(N, REF_SIZE))
    runs = [(rng.integers(1, 9, 2), rng.integers(1, 9, 1), rng.integers(1, 9, (N, 2)), rng.integers(1, 9, 1),
             rng.integers(1, 9, 3)) for _ in range(toy.lanes)]
    got, _ = toy(refs, runs)
    want, _ = toy(refs.astype(float), [tuple(a.astype(float) for a in run) for run in runs])
    _same_bits(got, want)


def test_inputs_other_than_the_per_sample_one_are_taken_in_any_shape_of_their_size(toy):
    """Source: the check in ``LaneRollout.__call__`` (an input other than the per-sample
    one needs its size only): ``x0``, ``c0`` and the held inputs as columns or rows give
    the same bits as flat vectors."""
    refs, runs = _runs(2, seed=2)
    flat, _ = toy(refs, runs)
    shaped = [(x.reshape(2, 1), c.reshape(1, 1), w, p.reshape(1, 1), q.reshape(1, 3)) for x, c, w, p, q in runs]
    got, _ = toy(refs, shaped)
    _same_bits(got, flat)


def test_wrong_calls_are_refused_by_whole_messages(toy):
    """Source: ``LaneRollout.__call__``'s docstring (1 to ``lanes`` runs, ``refs`` N x 18,
    a run's inputs of their sizes, the per-sample one N x width)."""
    refs, runs = _runs(1, seed=3)
    x, c, w, p, q = runs[0]
    L = toy.lanes
    with pytest.raises(SimulationError, match=_whole(f"a lane rollout takes 1 to {L} runs, found 0")):
        toy(refs, [])
    with pytest.raises(SimulationError, match=_whole(f"a lane rollout takes 1 to {L} runs, found {L + 1}")):
        toy(refs, runs * (L + 1))
    with pytest.raises(SimulationError, match=_whole(f"refs: expected N x {REF_SIZE}, found ({N}, {REF_SIZE - 1})")):
        toy(refs[:, 1:], runs)
    with pytest.raises(SimulationError, match=_whole(f"refs: expected N x {REF_SIZE}, found ({N * REF_SIZE},)")):
        toy(refs.reshape(-1), runs)
    with pytest.raises(SimulationError, match=_whole("a lane run has 5 inputs, found 4")):
        toy(refs, [(x, c, w, p)])
    with pytest.raises(SimulationError, match=_whole("lane input 0: expected shape (2,), found (3,)")):
        toy(refs, [runs[0], (np.zeros(3), c, w, p, q)])  # the second run is checked too
    with pytest.raises(SimulationError, match=_whole("lane input 4: expected shape (3,), found (2,)")):
        toy(refs, [(x, c, w, p, q[:2])])
    with pytest.raises(SimulationError, match=_whole(f"lane input 2: expected shape ({N}, 2), found ({N}, 3)")):
        toy(refs, [(x, c, np.zeros((N, 3)), p, q)])
    with pytest.raises(SimulationError, match=_whole(f"lane input 2: expected shape ({N}, 2), found (2, {N})")):
        toy(refs, [(x, c, w.T.copy(), p, q)])  # the right size, not the right layout


def test_an_empty_horizon_evaluates_no_sample(toy):
    """Source: the calling convention: the C returns the number of samples evaluated, here
    0 (a refusal is -1 only)."""
    refs, runs = _runs(2, seed=4)
    outs, done = toy(refs[:0], [(x, c, w[:0], p, q) for x, c, w, p, q in runs])
    assert done == 0
    assert [[o.shape for o in lane] for lane in outs] == [[(0, 2), (0, 1), (0, 4), (0, 1), (0, 1), (0, 1)]] * 2


_GCC_TO_CPUINFO = {"avx512f": "avx512f", "avx512vnni": "avx512_vnni", "avx512bf16": "avx512_bf16",
                   "avx5124vnniw": "avx512_4vnniw"}


def _absent_feature() -> str:
    """A ``__builtin_cpu_supports`` feature this processor lacks (/proc/cpuinfo)."""
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip("the features tried are x86-64's")
    try:
        flags = next(line for line in open("/proc/cpuinfo") if line.startswith("flags")).split()
    except (OSError, StopIteration):
        pytest.skip("no /proc/cpuinfo")
    absent = [g for g, name in _GCC_TO_CPUINFO.items() if name not in flags]
    if not absent:
        pytest.skip("this processor has every feature tried")
    return absent[0]


def test_a_library_guarded_by_a_feature_this_processor_lacks_refuses_to_run(cache, monkeypatch):
    """Source: the module docstring (-1 when the processor lacks the instructions, checked
    before anything is read) and /proc/cpuinfo: a source guarded by a feature this machine
    lacks refuses, by its message; the same source guarded by ``sse2`` (every x86-64 has it)
    runs. compile_lanes guards its library by :func:`supported_lanes`' feature."""
    absent = _absent_feature()
    step = _toy_step()
    refs, runs = _runs(2, seed=5)
    sizes_in, sizes_out = (2, 1, 2, 1, 3), (2, 1, 4, 1, 1, 1)
    message = _whole("this processor lacks the vector instructions the lane rollout was built for")
    for guard, refused in ((absent, True), ("sse2", False)):
        name = f"toy_guard_{guard}"
        key, lib, _, compiled = build_library(name, lanes_source(step, name, 2, 2, guard), cache_dir=cache,
                                              flags=lane_flags())
        lr = LaneRollout(name=name, lanes=2, library=lib, sizes_in=sizes_in, sizes_out=sizes_out, compiled=compiled)
        if refused:
            with pytest.raises(SimulationError, match=message):
                lr(refs, runs)
        else:
            _same_bits(lr(refs, runs)[0], [_vm(step, refs, run) for run in runs])
    monkeypatch.setattr(lanes_mod, "supported_lanes", lambda: (2, (), absent))
    guarded = compile_lanes(step, "toy_guard_compiled", 2, cache_dir=cache)
    with pytest.raises(SimulationError, match=message):
        guarded(refs, runs)
    # with a lane width given, the baseline registers and no guard
    _same_bits(compile_lanes(step, "toy_guard_given", 2, lanes=2, cache_dir=cache)(refs, runs)[0],
               [_vm(step, refs, run) for run in runs])


def test_lane_flags_are_the_documented_ones():
    """Source: lane_flags' docstring: ``-O2``, no contraction into fused multiply-adds, no
    ``errno``, then the extra flags."""
    assert lane_flags() == ("-O2", "-ffp-contract=off", "-fno-math-errno")
    assert lane_flags(("-mavx2",)) == ("-O2", "-ffp-contract=off", "-fno-math-errno", "-mavx2")


def test_a_compiled_lane_rollout_is_the_build_caches_library(toy, cache):
    """Source: the build cache's contract: the library ``<name>_<key[:24]>.so`` in the
    given directory, its key the hash of the source and the command (flags written out
    here, lane_flags' docstring), compiled once, then found."""
    L, extra, guard = supported_lanes()
    command = (*default_compiler(), "-O2", "-ffp-contract=off", "-fno-math-errno", *extra, "-shared", "-fPIC")
    assert toy.key == source_key(lanes_source(_toy_step(), "toy_checks", L, 2, guard), command)
    assert toy.library == cache / f"toy_checks_{toy.key[:24]}.so"
    assert toy.compiled is True and toy.lanes == L
    assert (toy.sizes_in, toy.sizes_out) == ((2, 1, 2, 1, 3), (2, 1, 4, 1, 1, 1))
    again = compile_lanes(_toy_step(), "toy_checks", 2, cache_dir=cache)
    assert again.compiled is False and (again.library, again.key) == (toy.library, toy.key)


def test_an_mx_step_is_expanded_to_the_same_lanes(toy, cache):
    """Source: lanes_source's docstring ("expanded to SX if it is not"): the toy step as an
    MX Function gives the SX one's bits."""
    sx = _toy_step()
    mx_in = sx.mx_in()
    mx = ca.Function("toy_mx", mx_in, sx.call(mx_in))
    assert not mx.is_a("SXFunction")
    lr = compile_lanes(mx, "toy_mx", 2, cache_dir=cache)
    assert (lr.sizes_in, lr.sizes_out) == (toy.sizes_in, toy.sizes_out)
    refs, runs = _runs(toy.lanes, seed=6)
    _same_bits(lr(refs, runs)[0], toy(refs, runs)[0])


def test_an_installed_lane_rollout_is_the_shipped_library_in_the_given_cache(toy, tmp_path, default_cache):
    """Source: install_lanes' docstring (put in this process's cache under its key, no
    compiler) and the build cache's file name: the library lands in the given directory
    under the name it had where it was built, its description is the shipped one, and its
    lanes give the built library's bits."""
    desc = lane_description(toy)
    elsewhere = tmp_path / "elsewhere"
    got = install_lanes(desc, toy.library.read_bytes(), cache_dir=elsewhere)
    assert got.library == elsewhere / toy.library.name
    assert lane_description(got) == desc and got.compiled is False
    assert not default_cache.exists() or not any(default_cache.iterdir())
    refs, runs = _runs(toy.lanes, seed=7)
    _same_bits(got(refs, runs)[0], toy(refs, runs)[0])


def test_a_file_that_is_no_library_is_refused_naming_it(tmp_path):
    """Source: LaneRollout's loading (a CodegenError that names the file and the reason)."""
    bad = tmp_path / "not_a_library.so"
    bad.write_bytes(b"not a shared library")
    with pytest.raises(CodegenError) as err:
        LaneRollout(name="toy", lanes=2, library=bad, sizes_in=(1,), sizes_out=(1,), compiled=False)
    assert str(err.value).startswith(f"cannot load the lane rollout {bad} (built for another machine?): ")


def _shaped(x_out=2, n_ref=REF_SIZE, n_health=1, sparse=False) -> ca.Function:
    x = ca.SX.sym("x", ca.Sparsity.lower(2)) if sparse else ca.SX.sym("x", 2)
    c, ref, w = ca.SX.sym("c"), ca.SX.sym("ref", n_ref), ca.SX.sym("w", 1)
    xn = ca.vec(x)[:x_out] + w
    return ca.Function("shaped", [x, c, ref, w], [xn, c, w, w, c, ca.repmat(c, n_health, 1)])


def test_a_step_of_another_shape_is_refused_by_a_whole_message():
    """Source: lanes_source's docstring: dense inputs; the first two outputs the next
    values of the first two inputs, a reference of 18, a scalar health. Each condition
    alone is refused."""
    assert lanes_source(_shaped(), "ok")  # the right shape is written
    with pytest.raises(SimulationError, match=_whole("a lane rollout needs dense step inputs")):
        lanes_source(_shaped(sparse=True), "sparse")
    shape = _whole("a lane rollout needs a step whose first two outputs are its first two inputs' next values, "
                   f"a reference of {REF_SIZE} and a scalar health output")
    for f in (_shaped(x_out=1), _shaped(n_ref=REF_SIZE - 1), _shaped(n_health=2)):
        with pytest.raises(SimulationError, match=shape):
            lanes_source(f, "shaped")


def test_four_lanes_on_x86_64_with_avx2_only(monkeypatch):
    """Source: supported_lanes' docstring: 4 lanes (``-mavx2``, guarded by ``avx2``) on an
    x86-64 processor (``x86_64``, or ``AMD64`` as Windows names it) with AVX2, else 2 lanes
    in the baseline registers, whatever the processor's flags say elsewhere."""
    cases = [("x86_64", {"avx2", "sse2"}, (4, ("-mavx2",), "avx2")), ("AMD64", {"avx2"}, (4, ("-mavx2",), "avx2")),
             ("x86_64", {"sse2"}, (2, (), None)), ("aarch64", {"avx2"}, (2, (), None)), ("arm64", set(), (2, (), None))]
    for machine, flags, want in cases:
        monkeypatch.setattr(lanes_mod.platform, "machine", lambda m=machine: m)
        monkeypatch.setattr(lanes_mod, "_cpu_flags", lambda f=frozenset(flags): f)
        assert supported_lanes() == want, machine


# ---------------------------------------------------------------------------- closed loops


def _design(name, airframe):
    return load_design(ROOT / "designs" / "jiang2019" / f"{name}.yaml", airframe=airframe)


@pytest.fixture(scope="module")
def scenario():
    return Scenario(duration=0.2)


@pytest.fixture(scope="module")
def tunable(jiang_airframe, scenario):
    """The PP-ISM design (its 8 ISM gains are inputs), tunable, not parametric."""
    return ClosedLoop.for_scenario(_design("pp_ism", jiang_airframe), scenario, tunable=True)


@pytest.fixture(scope="module")
def parametric(jiang_airframe, scenario):
    """The PP design with the plant's numbers as an input."""
    return ClosedLoop.for_scenario(_design("pp", jiang_airframe), scenario, parametric=True)


def _same(got, want) -> None:
    for name in ("t", "x", "u", "ref", "aux", "status", "health", "controller_state", "wind"):
        assert np.asarray(getattr(got, name)).tobytes() == np.asarray(getattr(want, name)).tobytes(), name
    assert (got.design, got.diverged, got.divergence_index) == (want.design, want.diverged, want.divergence_index)


def _lane_settings(loop, vm_result, cache) -> dict:
    """The settings of a lane run: the VM run's, with the lane rollout's backend, horizon in
    one call, library and width (run_lanes' docstring)."""
    lr = loop_lanes(loop, cache_dir=cache)
    return vm_result.settings | {"backend": "compiled", "chunk": vm_result.settings["n_steps"], "lanes": lr.lanes,
                                 "build": {"library": lr.library.name, "compiled_now": lr.compiled}}


def test_each_run_flies_its_own_gains_and_its_result_states_them(tunable, scenario, cache):
    """Source: ClosedLoop.run with the VM backend and the same gains (a tunable loop that is
    not parametric: the gains are its only held input). Five runs (a group of the lane width
    and the rest) of other gains; each result is the VM run's, bit for bit, its settings the
    VM run's (the gains by name included) but for the backend and build."""
    base = tunable.controller.tunable_values()
    gains = [base * f for f in (1.0, 0.5, 1.5, 0.8, 1.25)]
    got = run_lanes(tunable, [scenario] * 5, gains=gains, cache_dir=cache)
    assert got[0].x.tobytes() != got[1].x.tobytes()  # the gains matter
    for r, g in zip(got, gains):
        want = tunable.run(scenario, backend="vm", gains=g)
        _same(r, want)
        assert r.settings == _lane_settings(tunable, want, cache)
        assert r.settings["gains"] == dict(zip(tunable.controller.tunable_names, map(float, g)))


def test_each_run_flies_its_own_plant_and_its_result_states_it(parametric, scenario, cache):
    """Source: ClosedLoop.run with the VM backend: runs given plants state those plants
    (``plant_parameters``, the perturbed airframe); runs given none state none."""
    heavy = parametric.plant_parameters.copy()
    heavy[0] *= 1.1
    plants = [parametric.plant_parameters, heavy]
    with_plants = run_lanes(parametric, [scenario] * 2, plants=plants, cache_dir=cache)
    without = run_lanes(parametric, [scenario] * 2, cache_dir=cache)
    for r, p in zip(with_plants, plants):
        want = parametric.run(scenario, backend="vm", plant=p)
        _same(r, want)
        assert r.settings == _lane_settings(parametric, want, cache)
        assert "plant_parameters" in r.settings
    want = parametric.run(scenario, backend="vm")
    for r in without:
        _same(r, want)
        assert r.settings == _lane_settings(parametric, want, cache)
        assert "plant_parameters" not in r.settings


def test_the_results_name_the_design_given_or_the_loops(parametric, scenario, cache):
    """Source: run_lanes' docstring (design_name as ClosedLoop.run's: default the controller's)."""
    assert [r.design for r in run_lanes(parametric, [scenario] * 2, design_name="mine", cache_dir=cache)] == ["mine"] * 2
    assert [r.design for r in run_lanes(parametric, [scenario] * 2, cache_dir=cache)] == [parametric.name] * 2


class _Clock:
    """A perf_counter that advances 1 s per reading."""

    def __init__(self):
        self.now = 1000.0

    def perf_counter(self) -> float:
        self.now += 1.0
        return self.now


def test_the_timing_of_each_run_shares_the_groups_time(parametric, scenario, cache, monkeypatch):
    """Source: ClosedLoop.run's timing (prepare, build, run, assemble, s), read with a clock
    that advances 1 s per reading, so each interval run_lanes measures is 1 s: the build is
    once; preparing a group and its one call are shared by the group's runs, each stating
    its share (1 / group size, the shares adding up to the group's time); assembling is per
    run. Lane width + 1 runs: a full group and a group of one."""
    L = loop_lanes(parametric, cache_dir=cache).lanes
    monkeypatch.setattr(lanes_mod, "time", _Clock())
    got = run_lanes(parametric, [scenario] * (L + 1), cache_dir=cache)
    shared = [1.0 / L] * L + [1.0]
    assert [r.timing for r in got] == [{"prepare": s, "build": 1.0, "run": s, "assemble": 1.0} for s in shared]


def test_wrong_runs_are_refused_by_whole_messages(parametric, scenario, cache):
    """Source: run_lanes' docstring: one plant, gains and loop per scenario; every loop
    shares the builds of ``loop``; every run flies the same reference (here another one
    over the same horizon, so the horizons agree)."""
    with pytest.raises(SimulationError, match=_whole("run_lanes: 2 scenarios, 1 plants, 2 gains, 2 loops")):
        run_lanes(parametric, [scenario] * 2, plants=[parametric.plant_parameters], cache_dir=cache)
    with pytest.raises(SimulationError, match=_whole("run_lanes: 2 scenarios, 2 plants, 3 gains, 2 loops")):
        run_lanes(parametric, [scenario] * 2, gains=[None] * 3, cache_dir=cache)
    other = ClosedLoop.for_scenario(parametric.controller, scenario, parametric=True)
    with pytest.raises(SimulationError, match=_whole("run_lanes: every loop must be ``loop`` or a copy of it that "
                                                     "shares its builds")):
        run_lanes(parametric, [scenario] * 2, loops=[parametric, other], cache_dir=cache)
    elsewhere = dataclasses.replace(scenario, reference=hover(position=(1.0, 0.0, -2.0)))
    with pytest.raises(SimulationError, match=_whole("run_lanes: every run must fly the same reference over the "
                                                     "same horizon")):
        run_lanes(parametric, [scenario, elsewhere], cache_dir=cache)
    # the other reference in the second group of lanes only: refused too, as the docstring
    # says (each group flew its own reference before, correctly but against the docstring)
    width = loop_lanes(parametric, cache_dir=cache).lanes
    with pytest.raises(SimulationError, match=_whole("run_lanes: every run must fly the same reference over the "
                                                     "same horizon")):
        run_lanes(parametric, [scenario] * width + [elsewhere], cache_dir=cache)


def test_no_scenarios_are_no_runs_and_build_nothing(parametric, tmp_path):
    """run_lanes of zero scenarios returns no result and builds no lane library (its cache
    directory stays empty)."""
    assert run_lanes(parametric, [], cache_dir=tmp_path) == []
    assert list(tmp_path.iterdir()) == []


def test_lanes_are_built_per_cache_directory_in_that_directory(jiang_airframe, scenario, tmp_path, monkeypatch,
                                                               default_cache):
    """Source: loop_lanes' and run_lanes' docstrings (cache_dir as ClosedLoop.run's; built
    once per loop structure and cache, shared with copies) and the build cache's default
    ($WORKBENCH_CACHE): each directory gets its own library, the default one included (and
    a directory literally named ``None`` is not the default); a shipped loop installs its
    library into the given directory without a compiler."""
    monkeypatch.chdir(tmp_path)
    loop = ClosedLoop.for_scenario(_design("pp", jiang_airframe), scenario)  # its own builds
    a = loop_lanes(loop, cache_dir=tmp_path / "a")
    b = loop_lanes(loop, cache_dir=tmp_path / "b")
    d = loop_lanes(loop)
    named_none = loop_lanes(loop, cache_dir="None")
    parents = [lr.library.parent.resolve() for lr in (a, b, d, named_none)]
    assert parents == [tmp_path / "a", tmp_path / "b", default_cache, tmp_path / "None"]
    assert loop_lanes(loop, cache_dir=tmp_path / "a") is a and loop_lanes(copy.copy(loop), cache_dir=tmp_path / "b") is b
    # run_lanes builds in its cache_dir
    got = run_lanes(loop, [scenario], cache_dir=tmp_path / "run")
    assert (tmp_path / "run" / got[0].settings["build"]["library"]).is_file()
    # a shipped loop (workbench.campaign.shipping: shipped_lanes(cache_dir) installs the carried library)
    desc, data = lane_description(a), a.library.read_bytes()
    worker = copy.copy(loop)
    object.__setattr__(worker, "shipped_lanes", lambda cache_dir: install_lanes(desc, data, cache_dir=cache_dir))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    shipped = loop_lanes(worker, cache_dir=tmp_path / "worker")
    assert shipped.library == tmp_path / "worker" / a.library.name and shipped.compiled is False
