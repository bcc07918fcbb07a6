"""The generated C under strict flags, and in single precision against the double controller.

Sources: the issue's flag list (gcc ``-std=c99 -Wall -Wextra -Wpedantic -Wconversion
-Wdouble-promotion -Wmissing-prototypes -Wstrict-prototypes -Wshadow -Werror`` and
``clang -Weverything``) for the C hygiene; CasADi's own evaluation of a Function for the
rewritten law (an analytic oracle: the same operations in the same order give the same
doubles); the paper study (Sec. 4) for the measured single-precision error, checked on a
wind realisation it was not measured on.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from workbench.codegen import STRICT_FLAGS, build_c, generate_c, load_c
from workbench.codegen.emit import attach_precision
from workbench.codegen.law import check_clean, clean_law, clean_law_header
from workbench.codegen.precision import BOUND_FACTOR, REALISATIONS, measure_precision, replay_c
from workbench.codegen.vectors import record_vectors
from workbench.design import load_design
from workbench.errors import CodegenError
from workbench.study import load_study

from tests.conftest import ROOT

PAPER = ROOT / "designs" / "jiang2019"
ALL_DESIGNS = ["pp", "pp_ism", "pp_output_ism", "hinf_ism", "first_order_output_ism", "bsdo", "lqr_output_ism",
               "hinf_output_ism"]
#: the constructs differ by law: smooth PP, the second-order sliding law, the boundary layer, the observer
FAST_DESIGNS = ["pp", "pp_output_ism", "first_order_output_ism", "bsdo"]
CLANG = shutil.which("clang")
#: clang -Weverything groups that are documented as harmless (none needed today; kept explicit)
CLANG_ALLOWED: tuple[str, ...] = ()


@pytest.fixture(scope="module")
def study():
    return load_study(PAPER / "study.yaml")


@pytest.fixture(scope="module")
def generated(tmp_path_factory, study):
    cache = {}

    def get(stem, precision):
        key = (stem, precision)
        if key not in cache:
            out = tmp_path_factory.mktemp(f"{stem}_{precision}")
            design = load_design(PAPER / f"{stem}.yaml", airframe=study.airframe)
            cache[key] = (design, generate_c(design, out, precision=precision))
        return cache[key]

    return get


def _compile(cmd, cwd):
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)


def _library_sources(res):
    """Every generated C file: the API, the CasADi law, the example and its clock."""
    return [res.files["source"], res.files["law_source"], res.files["example"], res.files["example_clock"]]


def _strict_gcc(res, extra=()):
    for src in _library_sources(res):
        r = _compile(["gcc", *STRICT_FLAGS, *extra, "-c", str(src), "-o", "/dev/null"], res.out_dir)
        assert r.returncode == 0, f"{src.name}:\n{r.stderr[:3000]}"


def _strict_clang(res):
    for src in _library_sources(res):
        r = _compile(["clang", "-std=c99", "-Weverything", "-Werror", *(f"-Wno-{g}" for g in CLANG_ALLOWED),
                      "-c", str(src), "-o", "/dev/null"], res.out_dir)
        assert r.returncode == 0, f"{src.name}:\n{r.stderr[:3000]}"


# ----------------------------------------------------------------------------- strict flags
@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("stem", FAST_DESIGNS)
def test_library_compiles_clean_under_strict_gcc(generated, stem, precision):
    """The issue's gcc flags, as errors, on the guarded API and the CasADi-generated law
    (before the rewrite of codegen/law.py the law gave 20 missing-prototype, 20
    float-conversion and 4 unused-parameter warnings)."""
    _, res = generated(stem, precision)
    _strict_gcc(res, extra=("-Wfloat-conversion",) if precision == "single" else ())


@pytest.mark.skipif(CLANG is None, reason="clang is not installed (apt-get install clang)")
@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("stem", FAST_DESIGNS)
def test_library_compiles_clean_under_clang_weverything(generated, stem, precision):
    """clang -Weverything -Werror on both library files, no group disabled."""
    _, res = generated(stem, precision)
    _strict_clang(res)


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("stem", sorted(set(ALL_DESIGNS) - set(FAST_DESIGNS)))
def test_every_paper_design_compiles_clean(generated, stem, precision):
    """The other four designs of the paper study, both compilers."""
    _, res = generated(stem, precision)
    _strict_gcc(res)
    if CLANG is not None:
        _strict_clang(res)


def test_single_library_has_no_double_arithmetic(generated):
    """Single precision means float throughout: no double literal, no double math call and
    no ``double`` in the law or the API's structs (the object is checked for soft-double
    calls on the target by the cross-build tests)."""
    _, res = generated("pp_output_ism", "single")
    law = res.files["law_source"].read_text()
    assert check_clean(law, single=True) == []
    code = re.sub(r"/\*.*?\*/", "", law, flags=re.S)
    assert not re.search(r"\bdouble\b", code)
    assert re.search(r"\bsinf\(|\bcosf\(", code)
    header = re.sub(r"/\*.*?\*/", "", res.files["header"].read_text(), flags=re.S)
    assert "double" not in header and "float x[" in header
    assert json.loads(res.files["manifest"].read_text())["real"] == "float"


# ----------------------------------------------------------------------------- the rewrite
def _toy_function():
    """Every construct the rewrite touches: comparisons stored in reals, a real as a
    condition, a negated real, logical and/or, fmin/fmax, math calls, literals."""
    x = ca.SX.sym("x", 3)
    c = x[0] > 0.25
    y = ca.if_else(c, ca.sin(x[1]) * 1.5, ca.fmax(x[2], -0.3))
    z = ca.if_else(ca.logic_and(x[0] < 2.0, x[1] >= -1.0), ca.sqrt(x[2] ** 2 + 1e-3), 2.0)
    w = ca.if_else(ca.logic_not(c), ca.fmin(ca.fabs(x[0]), 0.7) + ca.sign(x[1]), ca.floor(x[2] * 3.0))
    v = ca.if_else(ca.logic_or(x[0] == 1.0, x[2] <= 0.5), ca.exp(-x[0]) * ca.tan(0.1 * x[1]), ca.atan2(x[1], x[2]))
    return ca.Function("toy", [x], [ca.vertcat(y, z, w, v)], {"cse": True})


def _build_toy(tmp_path, single):
    f = _toy_function()
    cg = ca.CodeGenerator("toy.c", {"with_header": True, "prefix": "toy", "casadi_real": "float" if single else "double"})
    cg.add(f)
    cg.generate(str(tmp_path) + "/")
    src = tmp_path / "toy.c"
    raw = src.read_text()
    src.write_text(clean_law(raw, single=single, law_name="toy"))
    (tmp_path / "toy.h").write_text(clean_law_header((tmp_path / "toy.h").read_text(), "toy"))
    r = _compile(["gcc", *STRICT_FLAGS, *(("-Wfloat-conversion",) if single else ()), "-O2", "-ffp-contract=off",
                  "-fPIC", "-shared", "toy.c", "-o", "libtoy.so", "-lm"], tmp_path)
    assert r.returncode == 0, r.stderr[:3000]
    return f, raw, ctypes.CDLL(str(tmp_path / "libtoy.so"))


def _call_toy(lib, x, single):
    t = ctypes.c_float if single else ctypes.c_double
    xin = (t * 3)(*x)
    out = (t * 4)()
    arg = (ctypes.c_void_p * 4)(ctypes.cast(xin, ctypes.c_void_p))
    res = (ctypes.c_void_p * 4)(ctypes.cast(out, ctypes.c_void_p))
    iw = (ctypes.c_longlong * 64)()
    w = (t * 256)()
    assert lib.toy(arg, res, iw, w, 0) == 0
    return np.array(out[:], dtype=float)


def test_rewritten_law_equals_casadi_in_double(tmp_path):
    """Analytic oracle: the rewrite changes only types and casts, so the double C gives
    CasADi's own numbers on points on both sides of every branch (to 1 ulp of libm)."""
    f, raw, lib = _build_toy(tmp_path, single=False)
    assert check_clean(raw) != []  # CasADi's own output has the constructs the rewrite removes
    rng = np.random.default_rng(3)
    points = [[1.0, 0.2, 0.4], [0.25, -1.0, 0.5], [0.0, 0.0, 0.0], [3.0, -2.0, -1.0]] + rng.uniform(-3, 3, (40, 3)).tolist()
    for x in points:
        np.testing.assert_allclose(_call_toy(lib, x, False), np.asarray(f(x)).ravel(), rtol=4e-16, atol=1e-300)


def test_rewritten_law_in_single_is_float_accurate(tmp_path):
    """The same toy law in float: within a few float ulps of the double Function away from
    its discontinuities (branch switches and floor are excluded by the chosen points)."""
    f, _, lib = _build_toy(tmp_path, single=True)
    rng = np.random.default_rng(4)
    for x in rng.uniform(-3, 3, (40, 3)):
        x = np.float32(x).astype(float)  # the float the C receives
        if min(abs(x[0] - 0.25), abs(x[0] - 2.0), abs(x[1] + 1.0), abs(x[2] - 0.5), abs(x[1])) < 1e-3:
            continue
        if abs(x[2] * 3 - np.round(x[2] * 3)) < 1e-3:
            continue
        ref = np.asarray(f(x)).ravel()
        np.testing.assert_allclose(_call_toy(lib, x, True), ref, rtol=2e-6, atol=2e-6)


def test_check_clean_names_what_is_left():
    """A construct the rewrite does not know is reported, not silently kept."""
    assert check_clean("  a1=(a2?a3:0);\n") == ["real as a condition: a1=(a2?a3:0);"]
    assert check_clean("  a1=(!a2);\n")[0].startswith("negated real")
    assert check_clean("  a1=sin(a2);\n", single=True)[0].startswith("double math call")
    assert check_clean("  a1=1.5e+00;\n", single=True)[0].startswith("double literal")
    assert check_clean("  a1=1.5e+00f;\n  a2=sinf(a1);\n", single=True) == []
    assert check_clean("/* a1=(a2?a3:0); */\n") == []  # comments are not code
    assert check_clean("casadi_real casadi_sq(casadi_real x) { return x*x;}\n")[0].startswith("helper without static")


def test_cli_codegen_single_states_its_measured_error(tmp_path, capsys):
    """``workbench codegen --precision single`` measures (here: replay only, the paper
    scenario by default) and states the bound in the README; exit 0."""
    from workbench.cli import main

    import yaml

    spec = yaml.safe_load((PAPER / "study.yaml").read_text())  # the paper study, 5 s of it (time)
    spec["airframe"] = str((PAPER / spec["airframe"]).resolve())
    spec["designs"] = [str(PAPER / "pp.yaml")]
    spec["published"]["rms_position_error"] = {"pp": spec["published"]["rms_position_error"]["pp"]}
    spec["scenario"]["duration"] = 5.0
    spec["metrics"]["window_start"] = 2.0
    short = tmp_path / "study.yaml"
    short.write_text(yaml.safe_dump(spec, sort_keys=False))
    out = tmp_path / "pp"
    assert main(["codegen", str(PAPER / "pp.yaml"), "--precision", "single", "--replay-only", "--study", str(short),
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "single vs double precision: pp, the study jiang2019_table2, 5000 samples" in text
    assert "stated bound (rad)" in text
    desc = json.loads((out / "pp.json").read_text())
    assert desc["precision"] == "single" and desc["precision_error"]["closed_loop_max_du"] is None
    assert all(0 < v < 1e-4 for v in desc["precision_error"]["bound"].values())
    readme = (out / "README.md").read_text()
    assert "## Single precision" in readme and "not run" in readme


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                    reason="arm-none-eabi-gcc is not installed (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
def test_cli_codegen_cross_prints_size_stack_and_soft_double(tmp_path, capsys):
    """``workbench codegen --cross``: the Cortex-M4F build's text/data/bss, the worst-case
    stack of <name>_step and its soft-double calls (double: many; the count is checked
    against objdump in tests/test_pil.py)."""
    from workbench.cli import main

    assert main(["codegen", str(PAPER / "pp.yaml"), "-o", str(tmp_path / "pp"), "--cross"]) == 0
    text = capsys.readouterr().out
    m = re.search(r"text (\d+) B, data (\d+) B, bss (\d+) B", text)
    assert m and int(m.group(1)) > 1000
    assert re.search(r"pp_step: (\d+) bytes", text)
    assert re.search(r"soft double (\d+) call sites", text)


def test_bad_precision_is_a_codegen_error(tmp_path, study):
    design = load_design(PAPER / "pp.yaml", airframe=study.airframe)
    with pytest.raises(CodegenError, match=r"expected precision 'double' or 'single', got 'half'"):
        generate_c(design, tmp_path / "x", precision="half")


# ----------------------------------------------------------------------------- measured error
def test_single_pp_matches_double_on_replay(generated, study):
    """PP has no discontinuity: the float library stays within float rounding of the double
    Function along the paper study's inputs (measured max 2.3e-6 rad; a law evaluated in
    the wrong precision somewhere, or a dropped term, is far outside)."""
    design, res = generated("pp", "single")
    c = load_c(build_c(res.out_dir))
    vec = record_vectors(design, dataclasses.replace(study.scenario, duration=10.0))
    u, _, status = replay_c(c, vec.meas, vec.ref)
    assert np.array_equal(status, vec.status)
    du = np.max(np.abs(u - vec.u), axis=0)
    assert np.all(du < 2e-5), du
    assert np.all(du > 0), "single and double are different arithmetic: an exact match means double was built"


def _bound_holds_elsewhere(design, res, study, *, closed_loop, scenario=None):
    """Measure on the study (REALISATIONS wind seeds), state it, and check it on a wind
    realisation it was not measured on (``scenario``: the study's, or a shortened one)."""
    scenario = study.scenario if scenario is None else scenario
    report = measure_precision(design, scenario, window_start=min(study.window_start, scenario.duration / 2),
                               label="the paper study", closed_loop=closed_loop)
    stated = attach_precision(res, report)
    readme = stated.files["readme"].read_text()
    manifest = json.loads(stated.files["manifest"].read_text())
    bound = np.array([manifest["precision_error"]["bound"][u] for u in ("col", "lon", "lat", "ped")])
    assert "## Single precision" in readme and "stated bound" in readme
    for u, b in zip(("col", "lon", "lat", "ped"), bound, strict=True):
        assert f"| {u} | " in readme and f"{b:.2g}" in readme
    worst = report.replay_max_du if report.closed_loop_max_du is None else np.maximum(report.replay_max_du,
                                                                                        report.closed_loop_max_du)
    assert np.all(bound >= BOUND_FACTOR * worst)
    assert list(report.replay_seeds) == [study.scenario.seed + k for k in range(REALISATIONS)]
    other = dataclasses.replace(scenario, seed=scenario.seed + REALISATIONS)  # not among the measured
    c = load_c(build_c(res.out_dir))
    vec = record_vectors(design, other)
    u, _, _ = replay_c(c, vec.meas, vec.ref)
    ok = np.isfinite(u).all(axis=1) & np.isfinite(vec.u).all(axis=1)
    du = np.max(np.abs(u[ok] - vec.u[ok]), axis=0)
    assert np.all(du <= bound), (du, bound)
    return report


def test_stated_bound_holds_on_another_wind_pp_output_ism(generated, study):
    """The paper's method (Sec. 4.1.3): the bound measured on the study's wind (replay; the
    first 12 s, past the reference's switch at 7 s, for time: the whole 30 s of every design
    is the slow test below) holds on another wind seed, and it is stated in the README and
    the manifest."""
    design, res = generated("pp_output_ism", "single")
    _bound_holds_elsewhere(design, res, study, closed_loop=False,
                           scenario=dataclasses.replace(study.scenario, duration=12.0))


@pytest.mark.slow
@pytest.mark.parametrize("stem", ALL_DESIGNS)
def test_stated_bound_holds_for_every_paper_design(generated, study, stem):
    """Every design of the paper study, replay and software in the loop: the stated bound
    (BOUND_FACTOR x the measured maximum) holds on another wind realisation."""
    design, res = generated(stem, "single")
    report = _bound_holds_elsewhere(design, res, study, closed_loop=True)
    assert report.closed_loop_max_du is not None and report.diverged_single == report.diverged_double


def test_software_in_the_loop_of_a_controller_without_gains(generated, study):
    """The simulator's loop runs any controller-shaped object (here the compiled single
    library, SilController: no tunable gains, no ``tunable_names``), as the SIL measurement
    needs; a regression of the tunable-gains loop (it asked every controller for its gains)
    made every SIL run fail. 2 s of the paper study, closed loop against the Function."""
    design, res = generated("pp", "single")
    short = dataclasses.replace(study.scenario, duration=2.0)
    report = measure_precision(design, short, window_start=1.0, closed_loop=True, realisations=1)
    assert report.closed_loop_max_du is not None and np.all(report.closed_loop_max_du < 1e-4)
    assert report.diverged_single == report.diverged_double is False


def test_software_in_the_loop_flies_a_study_with_an_excitation(generated, study):
    """A study whose scenario injects identification inputs (scenario.excitation): the SIL
    loop around the single library is built with the same excitation input as the simulator's
    (it was built without it and refused the scenario), and both fly the same commands."""
    from workbench.identification.excitation import excitation_sequence

    design, res = generated("pp", "single")
    seq = excitation_sequence(design.airframe, inputs=("lon",), kind="3211", sample_time=design.sample_time,
                              pulse=0.1, gap=0.2)
    short = dataclasses.replace(study.scenario, duration=2.0, excitation=seq.shifted(0.5))
    report = measure_precision(design, short, window_start=1.0, closed_loop=True, realisations=1)
    assert report.closed_loop_max_du is not None and np.all(report.closed_loop_max_du < 1e-4)
    assert report.diverged_single == report.diverged_double is False
