"""``workbench tune --nominal`` without a compilation per candidate: the law's matrices as runtime numbers.

Source: issue 13 ("workbench tune"), item 3: "A new candidate must not trigger a
recompilation. The compiled closed loop takes the tunable numbers as runtime parameters: one
CasADi Function, compiled once per design structure." With ``--nominal`` a candidate moves
the poles or the LQR weights, hence K, G = C (A + B K)^-1, G (A + B K) and (G B)^-1:
``Controller.with_runtime_matrices`` makes them entries of ``gains`` (one per nonzero of the
design's matrix; G (A + B K) with the product pattern of G and A + B K), and
``NominalProblem`` (workbench/tuning/nominal.py) runs every candidate in that one loop
(docs/tuning.md, "Speed").

The independent side of (b) is the candidate's own design, written as a file and loaded
(``load_design``: its own synthesis and its own baked loop, the code path of
``workbench simulate``), or the committed tuned file of the paper run.

Planted (each once, seen failing, reverted exactly): ``_times`` of ism.py without its
``numbers`` argument (the boundary-layer loop is no longer the baked one bit for bit: (a)
fails); ``IsmLaw.values_for`` returning the structure's own matrices instead of the
candidate's ((b) fails); ``NominalProblem.sub`` building each candidate's own tunable loop,
the old way ((c) counts 3 compilations); the structural-zero check of ``IsmLaw.values_for``
removed ((d) fails: no error).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.studies import short_hover_study
from tests.test_tunable_gains import _random_inputs
from workbench.design import load_design
from workbench.errors import DesignError
from workbench.simulation import ClosedLoop, build_cache
from workbench.study.loading import load_study
from workbench.tuning.nominal import apply_nominal, nominal_layout
from workbench.tuning.run import TuningSettings, build_problem

ROOT = Path(__file__).resolve().parents[1]
JIANG = ROOT / "designs" / "jiang2019"
AIRFRAME = (ROOT / "models" / "jiang2019.yaml").resolve()
#: The ISM designs of the paper whose nominal --nominal tunes (pole placement or LQR).
DESIGNS = ("pp_ism", "pp_output_ism", "first_order_output_ism", "lqr_output_ism")


@pytest.fixture(scope="module")
def paper():
    """The paper's study (designs/jiang2019/study.yaml): the 30 s figure-eight scenario."""
    return load_study(JIANG / "study.yaml")


def _spec(name: str) -> dict:
    spec = yaml.safe_load((JIANG / f"{name}.yaml").read_text(encoding="utf-8"))
    return dict(spec, airframe=str(AIRFRAME))


def _candidate(name: str, values, path: Path, airframe):
    """``name`` with its knobs set to ``values``, written as a file and loaded (its own synthesis)."""
    spec = _spec(name)
    knobs = nominal_layout(spec)
    path.write_text(yaml.safe_dump(apply_nominal(spec, [k.name for k in knobs], values), sort_keys=False),
                    encoding="utf-8")
    return load_design(path, airframe=airframe)


# ----------------------------------------------------------------------------- (a) at the design's numbers
@pytest.mark.parametrize("name", DESIGNS)
def test_runtime_matrices_at_the_design_values_are_the_baked_loop_bit_for_bit(name, paper):
    """(a) The runtime-matrices loop at the design's own numbers is the baked loop, bit for bit:
    one step on 200 random admissible inputs, and ``ClosedLoop.run`` over the 30 s paper
    scenario (x and u, ``np.array_equal``; first_order_output_ism is chaotic, one ulp grows to
    metres: tests/test_behaviour_unchanged.py). The names follow the sliding gains, one per
    nonzero (``P_K[0,0]``, ...), and ``step`` itself is untouched."""
    design = load_design(JIANG / f"{name}.yaml", airframe=paper.airframe)
    ctrl = design.controller
    runtime = ctrl.with_runtime_matrices()
    names, values = runtime.tunable_names, runtime.tunable_values()
    assert [n for n in names if n in ctrl.tunable_names] == list(ctrl.tunable_names)
    assert "P_K[0,0]" in names and "psi_G_Acl[0,0]" in names and values.shape == (len(names),)
    assert runtime.step.serialize() == ctrl.step.serialize()
    rng = np.random.default_rng(5)
    for _ in range(200):
        state, meas, ref = _random_inputs(ctrl, rng)
        for want, got in zip(ctrl.step(state, meas, ref), runtime.step_tunable(state, meas, ref, values)):
            np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    sc = paper.scenario
    baked = ClosedLoop.for_scenario(design, sc).run(sc)
    run = ClosedLoop.for_scenario(runtime, sc, tunable=True).run(sc)
    assert baked.valid_samples == run.valid_samples == 30001
    np.testing.assert_array_equal(run.x, baked.x)
    np.testing.assert_array_equal(run.u, baked.u)


def test_nominal_law_takes_k_at_run_time():
    """The design without ISM (pp.yaml, NominalLaw u = K e): with runtime matrices its gains are
    the 12 + 2 nonzeros of K (names prefixed position./yaw., the laws' names collide) and at
    the design's K the step is the baked one bit for bit; K doubled is the law K doubled."""
    ctrl = load_design(JIANG / "pp.yaml").controller
    runtime = ctrl.with_runtime_matrices()
    assert runtime.tunable_names[:2] == ("position.K[0,0]", "position.K[0,3]") and len(runtime.tunable_names) == 14
    values = runtime.tunable_values()
    np.testing.assert_array_equal(values[:4], ctrl.position_law.K[0, [0, 3, 6, 9]])
    np.testing.assert_allclose(values[:4], [-1800, -2430, -679, -50], rtol=1e-15)
    rng = np.random.default_rng(2)
    for _ in range(50):
        state, meas, ref = _random_inputs(ctrl, rng)
        for want, got in zip(ctrl.step(state, meas, ref), runtime.step_tunable(state, meas, ref, values)):
            np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    double = dataclasses.replace(ctrl, position_law=dataclasses.replace(ctrl.position_law, K=2 * ctrl.position_law.K),
                                 yaw_law=dataclasses.replace(ctrl.yaw_law, K=2 * ctrl.yaw_law.K))
    np.testing.assert_array_equal(runtime.values_for(double), 2 * values)


# ----------------------------------------------------------------------------- (b) other poles, other weights
@pytest.mark.parametrize("name, values", [
    ("pp_ism", [2.0, 5.0, 12.0, 40.0, 20.0, 25.0]),
    ("first_order_output_ism", [2.0, 5.0, 12.0, 40.0, 20.0, 25.0]),
    ("lqr_output_ism", [3e6, 2e7, 5e5, 4e4, 2.0, 1e5, 3000.0, 0.5]),
])
def test_a_candidate_in_the_one_loop_is_its_own_baked_loop(name, values, paper, tmp_path):
    """(b) A candidate with other poles (or Q, R) run through the structure's one loop, with
    ``values_for`` its own design, equals the baked loop of that design built the old way (a
    file with the knobs in place, loaded: its own synthesis), bit for bit over the 30 s paper
    scenario; and it differs from the structure's own run (the matrices did act)."""
    base = load_design(JIANG / f"{name}.yaml", airframe=paper.airframe)
    cand = _candidate(name, values, tmp_path / f"{name}_moved.yaml", paper.airframe)
    assert not np.allclose(cand.position.K, base.position.K)
    structure = base.controller.with_runtime_matrices()
    sc = paper.scenario
    loop = ClosedLoop.for_scenario(structure, sc, tunable=True)
    got = loop.run(sc, gains=structure.values_for(cand.controller))
    want = ClosedLoop.for_scenario(cand, sc).run(sc)
    assert got.valid_samples == want.valid_samples == 30001
    np.testing.assert_array_equal(got.x, want.x)
    np.testing.assert_array_equal(got.u, want.u)
    assert np.max(np.abs(loop.run(sc).x - got.x)) > 1e-3


def test_the_tuned_paper_design_in_the_one_loop_is_its_own_baked_loop(paper):
    """(b) The committed result of the paper's --nominal run
    (designs/jiang2019/tuned/ideal/pp_output_ism/pp_output_ism_tuned.yaml: other poles, other
    sliding gains) in pp_output_ism's one loop is that file's own baked loop, bit for bit over
    30 s, and its windowed RMS is the 0.0099 m docs/tuning.md reports."""
    base = load_design(JIANG / "pp_output_ism.yaml", airframe=paper.airframe)
    tuned = load_design(JIANG / "tuned" / "ideal" / "pp_output_ism" / "pp_output_ism_tuned.yaml",
                        airframe=paper.airframe)
    structure = base.controller.with_runtime_matrices()
    sc = paper.scenario
    got = ClosedLoop.for_scenario(structure, sc, tunable=True).run(sc, gains=structure.values_for(tuned.controller))
    want = ClosedLoop.for_scenario(tuned, sc).run(sc)
    np.testing.assert_array_equal(got.x, want.x)
    np.testing.assert_array_equal(got.u, want.u)
    from workbench.simulation import compute_metrics

    assert round(compute_metrics(got, window_start=paper.window_start).rms_position_error_window, 4) == 0.0099


# ----------------------------------------------------------------------------- (c) one compilation
def test_nominal_candidates_compile_once(tmp_path):
    """(c) Three --nominal candidates with different poles that reach the simulation (PP +
    output ISM, admissible gains, a 4 s hover study) compile exactly one library
    (``build_cache.compile_count``, a fresh cache), run in one loop object, and give three
    different objectives."""
    study = short_hover_study(tmp_path)
    spec = _spec("pp_output_ism")
    for ch in ("position", "yaw"):
        spec[ch]["ism"]["law"] = {"type": "second_order", "alpha": 5, "beta": 1}
    design = tmp_path / "pp_adm.yaml"
    design.write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")

    before = build_cache.compile_count()
    problem = build_problem(TuningSettings(design=str(design), study=str(study), nominal=True),
                            cache_dir=tmp_path / "cache")
    objectives, loops = [], set()
    for poles in ((1, 4, 15, 60), (1, 4, 15, 70), (1, 4, 18, 60)):
        v = problem.initial.copy()
        v[8:12] = poles
        ev = problem.evaluate(v)
        assert ev["stage"] == "done", ev["constraints"]
        objectives.append(ev["objective"])
        loops.add(id(problem.sub(tuple(float(x) for x in v[8:])).loop_for(problem.cases[0])))
    assert problem.simulated == 3 and problem.verified == 3
    assert build_cache.compile_count() - before == 1
    assert len(loops) == 1 and len(set(objectives)) == 3


# ----------------------------------------------------------------------------- (d) structural zeros
def test_a_nonzero_at_a_structural_zero_is_refused(tmp_path):
    """(d) A candidate whose K has a nonzero where the design's K is exactly 0 (the x axis
    gain acting on the y error) cannot be represented in the one Function: ``values_for``
    raises a DesignError naming the entry; in ``NominalProblem`` such a candidate is
    infeasible at stage ``nominal`` (constraint ``nominal.structure``), not simulated.
    The synthesis does not make one for the supported knobs: 20 random candidates (each knob
    in its log box) of every design of (a) are all represented."""
    base = load_design(JIANG / "pp_output_ism.yaml")
    structure = base.controller.with_runtime_matrices()
    law = base.controller.position_law
    assert law.K[0, 1] == 0
    K = law.K.copy()
    K[0, 1] = 1e-3
    odd = dataclasses.replace(base.controller, position_law=dataclasses.replace(law, K=K))
    with pytest.raises(DesignError, match=r"^P_K\[0,1\] = 0\.001 is nonzero where the compiled law has a "
                                          r"structural zero"):
        structure.values_for(odd)
    with pytest.raises(DesignError, match="not of this structure"):
        structure.values_for(load_design(JIANG / "first_order_output_ism.yaml").controller)

    # in the problem: a structure whose K[0,0] is 0 cannot run the file's own K
    problem = build_problem(TuningSettings(design=str(JIANG / "pp_output_ism.yaml"),
                                           study=str(JIANG / "study_hover.yaml"), nominal=True),
                            cache_dir=tmp_path / "cache")
    K0 = law.K.copy()
    K0[0, 0] = 0.0
    holed = dataclasses.replace(base.controller, position_law=dataclasses.replace(law, K=K0))
    problem._structure = holed.with_runtime_matrices()
    ev = problem.evaluate(problem.initial)
    assert ev["stage"] == "nominal" and ev["constraints"]["nominal.structure"] == 1.0
    assert ev["detail"].startswith("P_K[0,0] = -1800.0000000000011 is nonzero where") and problem.simulated == problem.verified == 0

    rng = np.random.default_rng(0)
    for name in DESIGNS:
        spec = _spec(name)
        knobs = nominal_layout(spec)
        structure = load_design(JIANG / f"{name}.yaml").controller.with_runtime_matrices()
        for i in range(20):
            values = [k.value * np.exp(rng.uniform(np.log(k.lower / k.value), np.log(k.upper / k.value)))
                      for k in knobs]
            cand = _candidate(name, values, tmp_path / f"{name}_{i}.yaml", None)
            structure.values_for(cand.controller)  # raises if not represented
