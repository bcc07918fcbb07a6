"""Closed-loop simulation (workbench.simulate), metrics and the build cache.

Sources: Jiang, Lin & Song (2019), Sec. 4 (plant with Eq. (37) disturbances, Eq. (38)
flapping, Eq. (39) reference) and Theorem 2 (output ISM rejects the unmatched disturbance
in the output); docs/paper-notes.md for the conventions the paper leaves open; the issue
"Closed-loop simulation of the paper's study, compiled for speed" for the backend, cache and
divergence requirements.

Independent of the package's code: the closed loop with the numpy plant of
tests/reference/numpy_helicopter.py (test_closed_loop_matches_numpy_plant), the reference
of Eq. (39) written out by hand, hand-made SimResults for the derived quantities and the
metrics. The backend comparisons (compiled, VM, Python loop, MX vs SX) evaluate the same
step graph: they check wiring only, and say so.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from workbench.simulation import build_cache as cache
from workbench.design import load_design
from workbench.simulation import WindModel
from workbench.errors import SimulationError
from workbench.simulation import compute_metrics
from workbench.simulation import figure_eight, hover
from workbench.simulation.references import step
from workbench.simulation.health import HEALTH_ATTITUDE, HEALTH_OK
from workbench.simulation.result import REF_NAMES
from workbench.simulation import ClosedLoop, Scenario, SimResult, simulate

from tests.reference.numpy_helicopter import NumpyHelicopter, rk4

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs" / "jiang2019"


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def build_cache(tmp_path_factory):
    """One build cache for the session: each library is compiled once per worker."""
    return tmp_path_factory.mktemp("workbench_cache")


@pytest.fixture(scope="session")
def designs(jiang_airframe):
    """The designs of Sec. 4.1 used here, built once."""
    return {n: load_design(DESIGNS / f"{n}.yaml") for n in ("pp", "pp_ism", "pp_output_ism")}


@pytest.fixture(scope="session")
def paper_loop(designs):
    """PP + output ISM in the paper's plant: flapping (38), Delta of (37)."""
    return ClosedLoop.for_scenario(designs["pp_output_ism"], Scenario())


def paper_scenario(duration=3.0, seed=7, **kw) -> Scenario:
    """Sec. 4: Eq. (39), printed Delta (37), exact Gauss-Markov wind, flapping (38)."""
    return Scenario(reference=figure_eight(), duration=duration, seed=seed, **kw)


def unstable_design_file(tmp_path: Path) -> Path:
    """PP (Sec. 4.1.1) with a position pole in the right half plane: poles [3, -4, -15, -30]
    (an unstable yaw pole no longer diverges: with the heading error wrapped, the loop
    settles pointing backwards, e_psi1 = pi, which verify flags as not Hurwitz)."""
    text = (DESIGNS / "pp.yaml").read_text()
    text = text.replace("name: pp\n", "name: pp_unstable\n")
    text = text.replace("poles: [-1, -4, -15, -30]", "poles: [3, -4, -15, -30]")
    text = text.replace("../../models/jiang2019.yaml", str(ROOT / "models" / "jiang2019.yaml"))
    p = tmp_path / "pp_unstable.yaml"
    p.write_text(text)
    return p


# ----------------------------------------------------------------------------- Theorem 2
def test_output_ism_removes_steady_offset_in_nonlinear_loop(designs):
    """Theorem 2 in the nonlinear loop (Sec. 3.1, Eq. 27; docs/paper-notes.md residual 0.65 vs 1e-16).

    Hover, constant wind (5, 5) m/s, the printed Delta of Eq. (37), no flapping: the
    disturbance is constant at the equilibrium, so the output manifold G = C (A+BK)^-1
    drives the steady position error to zero, while G = B^T (PP+ISM) and PP keep an
    offset. Measured: ~2.5e-8 m for PP+output ISM, ~0.286 m for PP and PP+ISM at 15 s.
    """
    sc = Scenario(reference=hover(), duration=15.0, flapping=False,
                  wind=WindModel.constant((5.0, 5.0)), uncertainty="paper")
    final = {}
    for name, d in designs.items():
        r = simulate(d, sc, backend="vm")
        assert not r.diverged, r.divergence_reason
        e = r.position_error_norm
        final[name] = e
    late = slice(12_000, None)  # t >= 12 s
    assert np.max(final["pp_output_ism"][late]) < 1e-2
    assert final["pp_output_ism"][-1] < 1e-5
    assert np.min(final["pp"][late]) > 0.1
    assert np.min(final["pp_ism"][late]) > 0.1


# ----------------------------------------------------------------------------- backends
@pytest.mark.parametrize("duration", [3.0, 2.5])
def test_compiled_equals_python_loop(paper_loop, build_cache, duration):
    """The compiled mapaccum rollout equals a step-by-step loop over the same Function
    (2.5 s: the last chunk of 1000 samples is padded and cut). Both evaluate one step
    graph: this checks wiring only (chunking, padding, buffers), not the physics."""
    sc = paper_scenario(duration)
    a = paper_loop.run(sc, backend="compiled", cache_dir=build_cache)
    b = paper_loop.run(sc, backend="python")
    assert not a.diverged and not b.diverged
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.aux, b.aux, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.controller_state, b.controller_state, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.status, b.status)


def test_vm_equals_compiled(paper_loop, build_cache):
    """CasADi's VM (the uncompiled fallback) evaluates the same Function as the library
    (same graph: checks wiring only, i.e. the code generation and loading)."""
    sc = paper_scenario(2.0)
    a = paper_loop.run(sc, backend="compiled", cache_dir=build_cache)
    b = paper_loop.run(sc, backend="vm")
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)


def test_mx_step_equals_expanded(paper_loop):
    """The MX step (SX Functions called in an MX graph) and its SX expansion agree
    (same graph: checks wiring only, i.e. the expansion)."""
    sc = paper_scenario(0.5)
    a = paper_loop.run(sc, backend="vm", expand=False)
    b = paper_loop.run(sc, backend="vm", expand=True)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_compiled_equals_python_loop_full_horizon(paper_loop, build_cache):
    """As above over the paper's 30 s (docs/paper-notes.md study default) at Ts = 1 ms
    (same graph: checks wiring only)."""
    sc = paper_scenario(30.0)
    a = paper_loop.run(sc, backend="compiled", cache_dir=build_cache)
    b = paper_loop.run(sc, backend="python")
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)


def test_result_layout(paper_loop, build_cache):
    """Shapes and alignment: x and ref at the N+1 samples t_k = k Ts, u held over periods."""
    sc = paper_scenario(1.0)
    r = paper_loop.run(sc, cache_dir=build_cache)
    N = 1000
    assert isinstance(r, SimResult)
    assert r.t.shape == (N + 1,) and r.t[-1] == pytest.approx(1.0)
    assert r.x.shape == (N + 1, 14) and r.ref.shape == (N + 1, 18)
    assert r.u.shape == (N, 4) and r.wind.shape == (N, 2) and r.status.shape == (N,)
    assert r.aux.shape == (N, len(r.aux_names))
    assert r.controller_state.shape == (N + 1, len(r.controller_state_names))
    np.testing.assert_allclose(r.ref, eq39_takeoff(r.t), rtol=1e-13, atol=1e-14)
    # the controller's e_P1 (Eq. 12) at sample k is the plant's position error there
    np.testing.assert_allclose(r.aux[:, 0:3], r.position_error[:-1], atol=1e-12)
    assert r.settings["sample_time"] == 0.001 and r.settings["n_steps"] == N
    assert r.settings["flapping"] is True and r.settings["seed"] == 7
    assert not r.diverged and r.divergence_time is None
    assert np.all(r.health == HEALTH_OK)


def test_substeps_converge(designs):
    """RK4 at h = Ts and h = Ts/4 agree to the 4th-order truncation (the plant step is a
    setting). Measured over 1 s of the paper's loop: 6.2e-11 m in position and 9.2e-9 in
    the state (rad/s, in p); an RK4 with a wrong stage (k3 from k1 instead of k2, so only
    2nd order) gives 1.5e-7 m and 1.8e-3 rad/s. The bounds sit ~15x above the measured
    values and ~100x below the wrong stage."""
    d = designs["pp_output_ism"]
    a = simulate(d, paper_scenario(1.0, substeps=1), backend="vm")
    b = simulate(d, paper_scenario(1.0, substeps=4), backend="vm")
    assert b.settings["plant_step"] == pytest.approx(0.00025)
    assert np.max(np.abs(a.position_error - b.position_error)) < 1e-9
    assert np.max(np.abs(a.x - b.x)) < 1.5e-7


def eq39_takeoff(t):
    """ref (18) of Eq. (39) for t <= 7 s, written out by hand: P_d = [0, 0, -7 (1 -
    e^{-0.3 t})], its k-th derivative 7 (-0.3)^k e^{-0.3 t} (k = 1..4), psi_d = 0."""
    t = np.asarray(t, dtype=float)
    assert np.all(t <= 7.0)
    out = np.zeros((t.size, 18))
    E = np.exp(-0.3 * t)
    out[:, 2] = -7.0 * (1.0 - E)
    for k in range(1, 5):
        out[:, 3 * k + 2] = 7.0 * (-0.3) ** k * E  # d^k/dt^k of -7 + 7 e^{-0.3 t}
    return out


def test_derived_quantities_of_a_hand_made_result():
    """position_error (e_P1 = P - P_d, Eq. 12), its norm and yaw_error (e_psi1 wrapped to
    [-pi, pi)) on a SimResult with hand-picked numbers (expected values worked by hand)."""
    x = np.zeros((3, 12))
    x[:, 0:3] = [[1.0, 2.0, -3.0], [0.5, 0.0, 0.0], [4.0, -1.0, 2.0]]
    x[:, 8] = [3.0, 0.1, -3.1]
    ref = np.zeros((3, 18))
    ref[:, 0:3] = [[0.0, 0.0, 0.0], [0.5, 3.0, 4.0], [1.0, 3.0, 2.0]]
    ref[:, 15] = [-3.0, 0.3, 3.1]
    r = SimResult(
        design="hand", t=np.array([0.0, 0.5, 1.0]), x=x, u=np.zeros((2, 4)), ref=ref,
        aux=np.zeros((2, 0)), aux_names=(), wind=np.zeros((2, 2)), status=np.zeros(2, int),
        health=np.zeros(2, int), diverged=False, divergence_time=None, divergence_index=None,
        divergence_reason=None, settings={"sample_time": 0.5}, state_names=tuple("x" * 12),
    )
    np.testing.assert_array_equal(r.position_error, [[1.0, 2.0, -3.0], [0.0, -3.0, -4.0], [3.0, -4.0, 0.0]])
    np.testing.assert_allclose(r.position_error_norm, [math.sqrt(14.0), 5.0, 5.0], rtol=1e-15)
    # 3 - (-3) = 6 -> 6 - 2 pi; 0.1 - 0.3 = -0.2; -3.1 - 3.1 = -6.2 -> 2 pi - 6.2
    np.testing.assert_allclose(r.yaw_error, [6.0 - 2 * math.pi, -0.2, 2 * math.pi - 6.2], rtol=0, atol=1e-15)


def test_closed_loop_matches_numpy_plant(paper_loop, build_cache):
    """The compiled closed loop against a loop whose plant side is independent.

    PP + output ISM (Sec. 4.1.3) in the paper's plant (flapping Eq. 38, printed Delta of
    Eq. 37), a position step at 0.3 s and a constant asymmetric wind (5, -3) m/s, 1.5 s.
    The independent loop: the numpy plant of tests/reference/numpy_helicopter.py (Eqs.
    1-9, 37, 38 written from the paper, Delta transcribed again) integrated by its own
    RK4 at h = Ts, the command held over each period from one call per sample of the
    controller's CasADi step Function (the same controller, so this checks the plant, the
    disturbance, the integrator and the sampling of the rollout, not the law).

    Measured: the trajectories agree to 5.6e-16 on states of order 1 (positions up to
    0.72 m). Tolerance 1e-11: room for another compiler's rounding through 1500 samples,
    while a gyroscopic term of Eq. (11) with the wrong sign moves the trajectory by 3.9e-3
    (2e-5 m in position) and the sign of Z_w by 0.19.
    """
    sc = Scenario(reference=step(0.3, (0.0, 0.0, 0.0), (0.5, -0.3, -0.4)), duration=1.5,
                  wind=WindModel.constant((5.0, -3.0)), seed=0)
    r = paper_loop.run(sc, backend="compiled", cache_dir=build_cache)
    assert not r.diverged, r.divergence_reason
    # the reference by hand: all derivatives of a step are zero (references.step)
    ref = np.zeros((r.t.size, 18))
    ref[r.t >= 0.3, 0:3] = [0.5, -0.3, -0.4]
    np.testing.assert_array_equal(r.ref, ref)
    np.testing.assert_array_equal(r.wind, np.tile([5.0, -3.0], (r.n_steps, 1)))

    controller = paper_loop.controller
    plant = NumpyHelicopter.from_airframe(paper_loop.airframe, flapping=True)
    Ts = controller.sample_time
    x = np.zeros(14)  # hover at rest: for Table 1, B u = 0 and T_m = m g need u_c = 0
    np.testing.assert_array_equal(paper_loop.initial_state()[0], x)
    c = controller.initial_state()
    X, U = [x], []
    wind = np.array([5.0, -3.0])
    for k in range(r.n_steps):
        u, c, _, status = controller.step(c, x[:12], ref[k])
        assert int(status) == 0
        u, c = np.asarray(u).ravel(), np.asarray(c).ravel()
        x = rk4(lambda xx: plant.rhs_eq37(xx, u, wind), x, Ts)
        X.append(x)
        U.append(u)
    X = np.array(X)
    assert np.max(np.abs(X[:, 0:3])) > 0.3  # the loop really moved
    np.testing.assert_allclose(r.x, X, rtol=0, atol=1e-11)
    np.testing.assert_allclose(r.u, np.array(U), rtol=0, atol=1e-11)


# ----------------------------------------------------------------------------- seeds
def test_same_seed_same_result_bit_for_bit(paper_loop, build_cache):
    """Results carry the seed and are reproducible (docs/paper-notes.md: state the seed)."""
    a = paper_loop.run(paper_scenario(1.0, seed=3), cache_dir=build_cache)
    b = paper_loop.run(paper_scenario(1.0, seed=3), cache_dir=build_cache)
    c = paper_loop.run(paper_scenario(1.0, seed=4), cache_dir=build_cache)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u) and np.array_equal(a.wind, b.wind)
    assert not np.array_equal(a.wind, c.wind)
    assert not np.array_equal(a.x, c.x)


# ----------------------------------------------------------------------------- divergence
def test_unstable_design_is_reported_diverged(tmp_path, jiang_airframe):
    """A position pole at +3 (Sec. 4.1.1 design perturbed) diverges; nothing is raised.

    The run is marked at the first unhealthy sample with its reason; results after it are
    NaN, and the metrics use the part before it and carry the flag.
    """
    d = load_design(unstable_design_file(tmp_path), airframe=jiang_airframe)
    r = simulate(d, paper_scenario(6.0, seed=0), backend="vm")
    assert r.diverged
    k = r.divergence_index
    assert 0 < k < r.n_steps
    assert r.divergence_time == pytest.approx(r.t[k])
    assert 0.1 < r.divergence_time < 6.0
    assert r.divergence_reason and f"t = {r.divergence_time:.6g} s" in r.divergence_reason
    assert r.health[k] != HEALTH_OK and np.all(r.health[:k] == HEALTH_OK)
    assert np.all(r.health[k:] == r.health[k])  # the run ended there (health module)
    assert np.all(np.isfinite(r.x[:k])) and np.all(np.isnan(r.x[k + 1:]))
    assert np.all(np.isnan(r.u[k:])) and np.all(np.isfinite(r.u[:k]))
    assert np.all(r.status[k + 1:] == -1)
    m = compute_metrics(r)
    assert m.diverged and m.divergence_time == r.divergence_time
    assert m.samples == k and math.isfinite(m.rms_position_error)


def test_attitude_bound_and_nan_freeze(paper_loop):
    """Assumption 6 is monitored, and a NaN does not poison the frozen rollout."""
    x = np.zeros(paper_loop.nx)
    ref = np.zeros(18)
    check = paper_loop.state_check
    assert int(check(x, ref)) == HEALTH_OK
    x[7] = 1.6  # theta > pi/2
    assert int(check(x, ref)) == HEALTH_ATTITUDE
    x[7] = np.nan
    assert int(check(x, ref)) == 1
    # the step freezes a NaN state instead of producing a new one
    c0 = paper_loop.controller.initial_state()
    out = paper_loop.step_expanded(x, c0, ref, np.zeros(2))
    assert int(out[5]) == 1
    np.testing.assert_array_equal(np.asarray(out[1]).ravel(), c0)


def test_sample_time_mismatch_is_an_error(designs):
    """The scenario never resamples a design whose Ts differs (study: 'which wins')."""
    with pytest.raises(SimulationError, match="sample time"):
        simulate(designs["pp"], Scenario(duration=1.0, sample_time=0.002), backend="vm")
    with pytest.raises(SimulationError, match="whole number"):
        simulate(designs["pp"], Scenario(duration=1.0005001), backend="vm")


# ----------------------------------------------------------------------------- cache, C size
def test_build_cache_hit_and_key(tmp_path, designs):
    """Second build of an unchanged design does not recompile; a changed design does."""
    sc = Scenario(duration=1.0)
    before = cache.compile_count()
    a = ClosedLoop.for_scenario(designs["pp"], sc).compiled(200, cache_dir=tmp_path)
    assert a.compiled and cache.compile_count() == before + 1
    mtime = a.library.stat().st_mtime_ns
    b = ClosedLoop.for_scenario(designs["pp"], sc).compiled(200, cache_dir=tmp_path)  # fresh loop
    assert not b.compiled and b.key == a.key and b.library == a.library
    assert cache.compile_count() == before + 1
    assert b.library.stat().st_mtime_ns == mtime
    changed = load_design(DESIGNS / "pp.yaml")
    spec = changed.spec.model_copy(update={"position": changed.spec.position.model_copy(
        update={"nominal": changed.spec.position.nominal.model_copy(update={"poles": [-1.0, -4.0, -15.0, -31.0]})})})
    from workbench.design import design_from_spec

    d2 = design_from_spec(spec, changed.airframe)
    src_a = cache.generate_source(ClosedLoop.for_scenario(designs["pp"], sc).rollout(200))
    src_b = cache.generate_source(ClosedLoop.for_scenario(d2, sc).rollout(200))
    key = lambda s: cache.source_key(s, ("gcc", "-O2"))
    assert key(src_a) != key(src_b)
    assert key(src_a) == key(cache.generate_source(ClosedLoop.for_scenario(designs["pp"], sc).rollout(200)))


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    """WORKBENCH_CACHE overrides the default ./.workbench_cache."""
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "c"))
    assert cache.cache_dir() == tmp_path / "c" and (tmp_path / "c").is_dir()
    monkeypatch.delenv(cache.CACHE_ENV)
    monkeypatch.chdir(tmp_path)
    assert cache.cache_dir() == tmp_path / ".workbench_cache"


def test_c_size_does_not_depend_on_horizon(paper_loop, build_cache):
    """The generated C does not grow with the number of steps N.

    The rollout of N samples calls one mapaccum Function of a fixed chunk; runs of 1 s and
    3 s use the same library. (CasADi's whole-horizon mapaccum(N) is a tower of unrolled
    loops of base 10: its C grows with log10 N only, never with a copy per step.)
    """
    a = paper_loop.run(paper_scenario(1.0), cache_dir=build_cache)
    b = paper_loop.run(paper_scenario(3.0), cache_dir=build_cache)
    assert a.settings["build"]["key"] == b.settings["build"]["key"]
    assert a.settings["build"]["c_source_bytes"] == b.settings["build"]["c_source_bytes"]
    step_src = len(cache.generate_source(paper_loop.step_expanded))
    whole = {n: len(cache.generate_source(paper_loop.rollout(n))) for n in (1000, 30000)}
    assert whole[30000] < 1.5 * whole[1000] < 3 * step_src  # one copy of the step, not N


# ----------------------------------------------------------------------------- export, metrics
def test_exports_csv_and_mat(tmp_path, paper_loop):
    """to_csv (one row per sample, header first, metadata in the sidecar r.json) and
    to_mat (scipy.io.savemat); tests/test_exports.py checks both further."""
    from scipy.io import loadmat

    r = paper_loop.run(paper_scenario(0.2), backend="vm")
    r.to_csv(tmp_path / "r.csv")
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert '"seed": 7' in (tmp_path / "r.json").read_text()
    header = lines[0].split(",")
    assert header[:2] == ["t", "x"] and "ref_psi" in header and "u_col" in header
    data = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=1)
    assert data.shape == (201, len(header))
    np.testing.assert_array_equal(data[:, 1:15], r.x)
    assert np.isnan(data[-1, header.index("u_col")])
    r.to_mat(tmp_path / "r.mat")
    m = loadmat(tmp_path / "r.mat")
    np.testing.assert_array_equal(m["x"], r.x)
    np.testing.assert_array_equal(m["u"][:-1], r.u)
    assert m["ref"].shape == (201, 18) and len(REF_NAMES) == 18
    assert str(m["design"][0]) == "pp_output_ism"


def _synthetic(u, e, lower=None, upper=None) -> SimResult:
    n = len(u)
    x = np.zeros((n + 1, 12))
    x[:, 0:3] = e
    return SimResult(
        design="synthetic", t=np.arange(n + 1) * 0.5, x=x, u=np.asarray(u, float), ref=np.zeros((n + 1, 18)),
        aux=np.zeros((n, 0)), aux_names=(), wind=np.zeros((n, 2)), status=np.zeros(n, int),
        health=np.zeros(n, int), diverged=False, divergence_time=None, divergence_index=None,
        divergence_reason=None, settings={"sample_time": 0.5}, state_names=tuple("x" * 12),
        actuator_lower=lower, actuator_upper=upper,
    )


def test_metrics_definitions():
    """RMS of ||e_P1|| (Table 2's index), chattering mean |u_k - u_k-1|, saturation time."""
    e = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    u = np.array([[0.0, 1.0, 0.0, 0.0], [1.0, -1.0, 0.0, 0.5]])
    m = compute_metrics(_synthetic(u, e), window_start=0.5)
    assert m.rms_position_error == pytest.approx(math.sqrt((25 + 0 + 1) / 3))
    assert m.rms_position_error_window == pytest.approx(math.sqrt(0.5))
    assert m.max_position_error == pytest.approx(5.0)
    assert m.rms_position_error_axes[0] == pytest.approx(math.sqrt(3.0))
    assert m.chattering == pytest.approx((1.0, 2.0, 0.0, 0.5))
    assert m.rms_control[1] == pytest.approx(1.0)
    assert m.saturation_fraction == (0.0, 0.0, 0.0, 0.0)
    m2 = compute_metrics(_synthetic(u, e, lower=np.full(4, -1.0), upper=np.full(4, 1.0)))
    assert m2.saturation_fraction == pytest.approx((0.5, 1.0, 0.0, 0.0))
    d = m.to_dict()
    assert d["rms_position_error"] == m.rms_position_error and isinstance(d["chattering"], list)
