"""C code generation (`workbench.codegen`): the emitted library compiles strictly, allocates
nothing, links beside another design, and equals the CasADi Function it came from.

The pattern is CasADi's own ``check_codegen`` (casadi ``test/python/helpers.py``): compile
with ``-std=c99 -pedantic -Wall -Wextra -Werror``, load the library back, compare every
output with the interpreted Function to ~1e-12, and run it under valgrind. The reference
of every equality test is ``Controller.step``, the one Function the workbench simulates
(docs/design.md#one-control-law: "there is no second, hand-written copy of the control law").

C versus the Function it was generated from checks the translation (wiring) only: a wrong
law would be wrong on both sides. :func:`test_c_pp_step_equals_the_hand_computed_law`
compares the C library with a one-step value computed by hand from the paper's printed
gains and Table 1, independently of the Function.
Each design is compiled once per test session (per xdist worker).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import COUPLED_AIRFRAME, ROOT
from workbench.model import load_airframe
from workbench.codegen import CFLAGS, LAW_CFLAGS, STATUS_NONFINITE, build_c, generate_c, load_c
from workbench.design.controller import STATUS_ATTITUDE, STATUS_OK, STATUS_THRUST
from workbench.design import load_design
from workbench.errors import CodegenError
from workbench.simulation import figure_eight

DESIGNS = ROOT / "designs" / "jiang2019"
#: The six controllers compared in Sec. 4.1 of Jiang, Lin & Song (2019).
PAPER_DESIGNS = ["pp", "pp_ism", "pp_output_ism", "hinf_ism", "first_order_output_ism", "bsdo"]
RTOL = ATOL = 1e-12  # CasADi's check_codegen compares generated code to ~1e-12

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
pytestmark = needs_gcc


# ----------------------------------------------------------------------------- fixtures
class _Built:
    """One design, generated and compiled: the Design, the CodegenResult, the ctypes handle."""

    def __init__(self, design, result, lib):
        self.design = design
        self.result = result
        self.lib = lib
        self.c = load_c(lib)
        self.f = design.controller.step


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """``built(stem, airframe="jiang2019")``: generate + compile once per session."""
    cache: dict[tuple[str, str], _Built] = {}
    coupled = {}

    def get(stem: str, airframe: str = "jiang2019") -> _Built:
        key = (stem, airframe)
        if key not in cache:
            af = None
            if airframe == "coupled":
                af = coupled.setdefault("af", load_airframe(COUPLED_AIRFRAME))
            design = load_design(DESIGNS / f"{stem}.yaml", airframe=af)
            out = tmp_path_factory.mktemp(f"cg_{stem}_{airframe}")
            result = generate_c(design, out)
            cache[key] = _Built(design, result, build_c(out))
        return cache[key]

    return get


def _admissible(rng, n, design):
    """Random inputs where the law is defined: |phi|, |theta| < 1.2 rad, T_m near m g."""
    af = design.airframe
    x0 = design.controller.initial_state()
    for _ in range(n):
        x = x0 + rng.normal(size=x0.size) * 0.5
        x[0] = af.mass * af.gravity * rng.uniform(0.3, 2.0)
        x[1] = rng.normal() * 5.0
        x[2] = rng.integers(0, 2)  # started flag: both branches of the first-sample logic
        meas = np.concatenate([rng.normal(size=3) * 5, rng.normal(size=3) * 2,
                               rng.uniform(-1.2, 1.2, 2), rng.uniform(-np.pi, np.pi, 1), rng.normal(size=3)])
        ref = rng.normal(size=18) * np.repeat([5.0, 2.0, 1.0, 1.0, 1.0, 1.0], 3)
        yield x, meas, ref


def _assert_step_equal(cstep, fout, where):
    u, xn, aux, status = (np.asarray(v, dtype=float).ravel() for v in fout)
    assert cstep.status == int(status[0]) == STATUS_OK, where
    np.testing.assert_allclose(cstep.u_c, u, rtol=RTOL, atol=ATOL, err_msg=f"u_c {where}")
    np.testing.assert_allclose(cstep.state_next, xn, rtol=RTOL, atol=ATOL, err_msg=f"state {where}")
    np.testing.assert_allclose(cstep.aux, aux, rtol=RTOL, atol=ATOL, err_msg=f"aux {where}")


def _rk4(f, x, u, h):
    z = np.zeros(3)
    k1 = np.asarray(f(x, u, z, z)).ravel()
    k2 = np.asarray(f(x + h / 2 * k1, u, z, z)).ravel()
    k3 = np.asarray(f(x + h / 2 * k2, u, z, z)).ravel()
    k4 = np.asarray(f(x + h * k3, u, z, z)).ravel()
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _closed_loop(b: _Built, n_steps: int = 300):
    """Eq. (39) reference from hover, the rigid-body plant (Eqs. 1-11) integrated by RK4 at Ts
    and driven by the CasADi commands; the C runs beside it on its own fed-back state."""
    design = b.design
    plant = design.linearization.model.dynamics
    Ts = design.sample_time
    ref_fn = figure_eight()
    xp = np.zeros(12)
    xp[0], xp[8] = 0.3, 0.05  # off the reference, so every channel works
    x_py = design.controller.initial_state()
    x_c = b.c.initial_state()
    np.testing.assert_array_equal(x_c, x_py)
    for k in range(n_steps):
        ref = np.asarray(ref_fn.evaluate(k * Ts), dtype=float).ravel()
        fout = b.f(x_py, xp, ref)
        cstep = b.c.step(x_c, xp, ref)
        _assert_step_equal(cstep, fout, f"{design.name} closed loop, step {k}")
        x_py = np.asarray(fout[1]).ravel()
        x_c = cstep.state_next
        xp = _rk4(plant, xp, np.asarray(fout[0]).ravel(), Ts)
    return xp


def _cc(args, cwd):
    """Run a compiler/tool; on failure show its stderr."""
    proc = subprocess.run(args, cwd=cwd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, f"{' '.join(map(str, args))}\n{proc.stdout}\n{proc.stderr}"
    return proc


def _objects(b: _Built, out: Path, extra=()):
    """Compile the design's two C files into out/ with the library's flags (plus extra)."""
    res = b.result
    objs = []
    for src, flags in ((res.files["source"], ()), (res.files["law_source"], LAW_CFLAGS)):
        obj = out / (src.stem + ".o")
        _cc(["gcc", *CFLAGS, *flags, *extra, "-I", str(res.out_dir), "-c", str(src), "-o", str(obj)], out)
        objs.append(str(obj))
    return objs


# ----------------------------------------------------------------------------- generation
def test_generate_lists_files_and_is_deterministic(tmp_path):
    """Source: the issue's file list (header, glue, CasADi file, Makefile, CMakeLists.txt,
    main.c, README.md); and reproducibility: the same design generates the same bytes."""
    design = load_design(DESIGNS / "pp_ism.yaml")
    a = generate_c(design, tmp_path / "a")
    b = generate_c(design, tmp_path / "b")
    names = {p.name for p in a.paths}
    assert {"pp_ism.h", "pp_ism.c", "pp_ism_law.c", "pp_ism_law.h", "main.c", "example_clock.c", "example_clock.h",
            "Makefile", "CMakeLists.txt", "cortex-m4f.cmake", "README.md", "pp_ism.json", "example_input.csv"} == names
    assert names == {p.name for p in a.out_dir.iterdir()}
    for p in a.paths:
        assert p.read_bytes() == (b.out_dir / p.name).read_bytes(), p.name
    readme = a.files["readme"].read_text()
    for n in names - {"README.md"}:
        assert f"`{n}`" in readme, n
    desc = json.loads(a.files["manifest"].read_text())
    assert desc["state_names"] == list(design.controller.state_names)
    assert desc["aux_names"] == list(design.controller.aux_names)
    assert desc["initial_state"] == list(design.controller.initial_state())
    assert desc["airframe"]["content_hash"] == design.airframe.content_hash()
    assert desc["design_source"] == "pp_ism.yaml"  # the file name: no machine's path (tests/test_exports.py)
    assert desc["design_sha256"] == hashlib.sha256((DESIGNS / "pp_ism.yaml").read_bytes()).hexdigest()
    header = a.files["header"].read_text()
    assert '#define PP_ISM_AIRFRAME_HASH "' + design.airframe.content_hash() + '"' in header
    assert "#define PP_ISM_N_STATE 15" in header


def test_generate_uses_casadi_code_generator_prefixed(tmp_path):
    """Source: STYLE.md (acados_template habit): the math through CasADi's CodeGenerator,
    every C symbol prefixed with the model's name."""
    res = generate_c(load_design(DESIGNS / "pp.yaml"), tmp_path, name="heli_a")
    law = res.files["law_source"].read_text()
    assert "automatically generated by CasADi" in law
    assert "CASADI_PREFIX(ID) heli_a_law_ ## ID" in law
    assert "int heli_a_law(const casadi_real** arg" in law
    header = res.files["header"].read_text()
    assert "int heli_a_step(heli_a_state *state" in header
    assert "malloc" not in res.files["source"].read_text()


def test_one_directory_per_design(tmp_path):
    """Source: the generated Makefile, main.c and README are per design; a second design in
    the same directory is refused rather than silently mixed."""
    generate_c(load_design(DESIGNS / "pp.yaml"), tmp_path)
    generate_c(load_design(DESIGNS / "pp.yaml"), tmp_path)  # regenerating the same one is fine
    with pytest.raises(CodegenError, match="one directory per design"):
        generate_c(load_design(DESIGNS / "bsdo.yaml"), tmp_path)


@pytest.mark.parametrize("bad", ["1abc", "a-b", "", "static", "_x"])
def test_bad_prefix_is_a_codegen_error(tmp_path, bad):
    """Source: STYLE.md, errors state expected versus got."""
    with pytest.raises(CodegenError, match="got"):
        generate_c(load_design(DESIGNS / "pp.yaml"), tmp_path, name=bad)


def test_build_failure_carries_compiler_stderr(tmp_path, built):
    """Source: the issue (build_c raises CodegenError with the compiler's stderr)."""
    b = built("pp")
    out = tmp_path / "broken"
    shutil.copytree(b.result.out_dir, out)
    glue = out / "pp.c"
    glue.write_text(glue.read_text() + "\nstatic int unused_function(void) { return 0; }\n")
    with pytest.raises(CodegenError, match="unused_function"):
        build_c(out)
    with pytest.raises(CodegenError, match="no generated controller"):
        build_c(tmp_path / "empty_dir_that_is_missing")


# ----------------------------------------------------------------------------- compile
#: C99 <math.h> functions (and glibc's sincos) the generated code may call: nothing else.
_LIBM = {
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
    "exp", "expm1", "log", "log1p", "log10", "pow", "sqrt", "cbrt", "fabs", "fmin", "fmax", "floor", "ceil",
    "fmod", "erf", "erfc", "hypot", "copysign", "sincos",
}


@pytest.mark.parametrize("stem", PAPER_DESIGNS)
def test_compiles_strict_without_allocation_or_globals(built, stem):
    """Source: casadi check_codegen flags (-std=c99 -pedantic -Wall -Wextra -Werror, built by
    build_c); the issue: nm shows no malloc/free/calloc/realloc; no global mutable state
    (no .data/.bss symbol) and every exported symbol carries the design's prefix."""
    b = built(stem)
    nm = _cc(["nm", str(b.lib)], b.result.out_dir).stdout
    for fn in ("malloc", "free", "calloc", "realloc"):
        assert not any(line.split()[-1].split("@")[0] == fn for line in nm.splitlines() if line.split()), fn
    for obj in (f"{stem}.o", f"{stem}_law.o"):
        symbols = _cc(["nm", obj], b.result.out_dir).stdout.splitlines()
        kinds = {line.split()[-2] for line in symbols if len(line.split()) == 3}
        assert not kinds & set("BbDdCGgSs"), (obj, kinds)  # no writable data
        exported = [line.split()[-1] for line in symbols if len(line.split()) == 3 and line.split()[-2] == "T"]
        assert exported and all(s.startswith(f"{stem}_") for s in exported), exported
        undefined = {line.split()[-1] for line in symbols if line.split()[0] == "U"}
        assert undefined <= _LIBM | {"memcpy", "memset", "memmove", f"{stem}_law"}, undefined


def test_bounded_stack_and_no_recursion(built, tmp_path):
    """Source: the issue (no dynamic allocation, no recursion, work vectors on the stack) and
    gcc's own call graph (-fcallgraph-info=su): every function has a static frame size, the
    call graph of the library is acyclic, and the deepest path fits in a few KiB."""
    import re

    b = built("pp_output_ism")
    _objects(b, tmp_path, extra=["-fcallgraph-info=su"])
    frames, edges = {}, {}
    for ci in tmp_path.glob("*.ci"):
        text = ci.read_text()
        for title, size, kind in re.findall(r'node: \{ title: "(\w+)" label: "[^"]*\\n(\d+) bytes \((\w+)', text):
            frames[title] = (int(size), kind)
        for src, dst in re.findall(r'edge: \{ sourcename: "(\w+)" targetname: "(\w+)"', text):
            edges.setdefault(src, set()).add(dst)
    assert {"pp_output_ism_step", "pp_output_ism_init", "pp_output_ism_law"} <= set(frames)
    assert all(kind == "static" for _, kind in frames.values()), frames  # no VLA, no alloca

    def depth(f, path=()):
        assert f not in path, f"recursion: {path + (f,)}"
        own = frames.get(f, (0, "static"))[0]  # libm leaves count as 0
        return own + max((depth(g, path + (f,)) for g in edges.get(f, ())), default=0)

    worst = depth("pp_output_ism_step")
    assert worst < 8192, worst


# ----------------------------------------------------------------------------- equality
def test_c_pp_step_equals_the_hand_computed_law(built):
    """Independent of the CasADi Function: one step of the compiled PP controller (Sec.
    4.1.1) from hover trim (T_m = m g, T_m' = 0) with position error e = (0.3, -0.2, 0.1) m
    and heading error 0.05 rad (psi = 0, psi_d = -0.05), by hand. The printed gains K_Pe =
    -[1800, 2430, 679, 50] I and K_psi_e = -[450, 45] give the snap P^(4) and psi'' as
    v = K e (at hover only e_P1 and e_psi1 are non-zero). At hover (NED, P'' = g e3 -
    R e3 T_m / m): P^(4) = -(T_m / m) [q', -p', 0] - [0, 0, T_m''] / m, psi'' = r', and
    omega' = B u_c (Table 1: M_lon = 894.5, L_lat = 1689.5, N_ped = 135.8; m = 8.2, g = 9.8):
        lon = 1800 * 0.3 / (g * 894.5),  lat = 1800 * 0.2 / (g * 1689.5),
        ped = -450 * 0.05 / 135.8,       col = 0 (T_m = m g now),
        T_m'' = 1800 * 0.1 * m;  next T_m = m g + Ts^2/2 T_m'', next T_m' = Ts T_m''.
    Tolerance 1e-12 relative: measured below 1e-15 (rounding only)."""
    b = built("pp")
    g, m, Ts = 9.8, 8.2, 0.001
    meas, ref = np.zeros(12), np.zeros(18)
    meas[0:3] = [0.3, -0.2, 0.1]
    ref[15] = -0.05
    c = b.c.step(b.c.initial_state(), meas, ref)
    assert c.status == STATUS_OK
    Tdd = 1800 * 0.1 * m
    want_u = [0.0, 1800 * 0.3 / (g * 894.5), 1800 * 0.2 / (g * 1689.5), -450 * 0.05 / 135.8]
    np.testing.assert_allclose(c.u_c, want_u, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(c.state_next, [m * g + 0.5 * Ts**2 * Tdd, Ts * Tdd, 1.0], rtol=1e-12, atol=0)


@pytest.mark.parametrize("stem", PAPER_DESIGNS)
def test_c_equals_casadi_random_admissible(built, stem):
    """Source: Controller.step (the Function the workbench simulates) at 300 random
    admissible points; tolerance 1e-12 relative + absolute, as casadi check_codegen.
    Wiring/translation only: both sides are the same law."""
    b = built(stem)
    rng = np.random.default_rng(20190326)
    for i, (x, m, r) in enumerate(_admissible(rng, 300, b.design)):
        _assert_step_equal(b.c.step(x, m, r), b.f(x, m, r), f"{stem} sample {i}")


@pytest.mark.parametrize("stem", PAPER_DESIGNS)
def test_c_equals_casadi_closed_loop(built, stem):
    """Source: Controller.step fed back on its own state_next over 300 samples of the
    Eq. (39) take-off from an offset hover, the rigid-body plant (Eqs. 1-11) in the loop;
    the C chain feeds back its own state. Wiring/translation only (same law both sides)."""
    xp = _closed_loop(built(stem))
    assert np.all(np.isfinite(xp))


def test_c_init_is_initial_state(built):
    """Source: Controller.initial_state, and independently hover: T_m = m g = 8.2 x 9.8 N,
    T_m' = 0, not started, law states zero (docs/paper-notes.md#open-initial-state)."""
    for stem in ("pp", "bsdo"):
        b = built(stem)
        np.testing.assert_array_equal(b.c.initial_state(), b.design.controller.initial_state())
        x0 = b.c.initial_state()
        assert x0[0] == pytest.approx(8.2 * 9.8, rel=1e-15) and np.all(x0[1:] == 0.0)


def test_guards_match_function_status_and_leave_state(built):
    """Source: the Function's status output (0 ok, 1 thrust, 2 attitude; controllers.py)
    and the issue: a guard returns its code without writing the state or the outputs;
    3 for a non-finite input."""
    b = built("pp_ism")
    af = b.design.airframe
    x0 = b.design.controller.initial_state()
    m0, r0 = np.zeros(12), np.zeros(18)
    t_min = 0.05 * af.mass * af.gravity
    cases = []
    for T in (t_min, 0.999 * t_min, 0.0, -1.0):
        x = x0.copy()
        x[0] = T
        cases.append((x, m0, r0, STATUS_THRUST))
    for idx in (6, 7):
        for ang in (np.pi / 2, -np.pi / 2, np.pi / 2 + 5e-4, 3 * np.pi / 2):
            m = m0.copy()
            m[idx] = ang
            cases.append((x0, m, r0, STATUS_ATTITUDE))
    x = x0.copy()
    x[0] = 0.0
    m = m0.copy()
    m[7] = np.pi / 2
    cases.append((x, m, r0, STATUS_THRUST))  # thrust has priority, as in the Function
    for bad in (np.nan, np.inf, -np.inf):
        for where in ("state", "meas", "ref"):
            x, m, r = x0.copy(), m0.copy(), r0.copy()
            {"state": x, "meas": m, "ref": r}[where][3] = bad
            cases.append((x, m, r, STATUS_NONFINITE))
    for x, m, r, expected in cases:
        c = b.c.step(x, m, r)
        assert c.status == expected, (x[0], m[6:8], expected)
        if expected != STATUS_NONFINITE:
            assert int(np.asarray(b.f(x, m, r)[3]).item()) == expected
        np.testing.assert_array_equal(c.state_next, x)  # not written
        assert np.all(np.isnan(c.u_c)) and np.all(np.isnan(c.aux))  # not written
    # just inside the attitude guard the law is defined and equal
    m = m0.copy()
    m[7] = np.arccos(2e-3)
    _assert_step_equal(b.c.step(x0, m, r0), b.f(x0, m, r0), "near pitch 90 deg")
    # a finite input that overflows the law is caught after the call
    m, r = m0.copy(), r0.copy()
    m[0], r[0] = -1.7e308, 1.7e308  # e_P1 = P - P_d overflows
    assert not np.all(np.isfinite(np.asarray(b.f(x0, m, r)[2])))
    c = b.c.step(x0, m, r)
    assert c.status == STATUS_NONFINITE and np.all(np.isnan(c.u_c))
    np.testing.assert_array_equal(c.state_next, x0)


def test_null_pointers_are_rejected(built):
    """Source: the header's contract (STATUS_BAD_ARGUMENT for a NULL pointer)."""
    b = built("pp")
    step = b.c._lib.pp_step
    init = b.c._lib.pp_init
    assert init(None) == -1
    assert step(None, None, None, None) == -1


# ----------------------------------------------------------------------------- linking
TWO_DESIGNS_MAIN = r"""
/* Two designs in one binary, two instances of one design at once, and two threads. */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "pp.h"
#include "pp_ism.h"

#define K_MAX 400
static int K;
/* read-only after main has loaded it */
static double MEAS[K_MAX][12], REF[K_MAX][18];

static void fill(int k, double dx, pp_ism_meas *m, pp_ism_ref *r)
{
    memcpy(m, MEAS[k], sizeof *m);
    memcpy(r, REF[k], sizeof *r);
    m->P[0] += dx;
}

typedef struct { double dT, dx; double u[K_MAX][4]; int status[K_MAX]; } job;

static void *run(void *arg)
{
    job *j = (job *)arg;
    pp_ism_state s; pp_ism_meas m; pp_ism_ref r; pp_ism_out o;
    int k, i;
    pp_ism_init(&s);
    s.x[PP_ISM_STATE_T_M] += j->dT;
    for (k = 0; k < K; ++k) {
        fill(k, j->dx, &m, &r);
        j->status[k] = pp_ism_step(&s, &m, &r, &o);
        for (i = 0; i < 4; ++i) j->u[k][i] = o.u_c[i];
    }
    return 0;
}

int main(int argc, char **argv)
{
    FILE *f;
    pp_state a; pp_ism_state b1, b2;
    pp_meas ma; pp_ref ra; pp_out oa;
    pp_ism_meas mb; pp_ism_ref rb; pp_ism_out ob1, ob2;
    static job seq[2], par[2];
    pthread_t th[2];
    int k, i;
    if (argc != 2 || (f = fopen(argv[1], "rb")) == 0) return 2;
    for (K = 0; K < K_MAX; ++K) {
        if (fread(MEAS[K], sizeof(double), 12, f) != 12 || fread(REF[K], sizeof(double), 18, f) != 18) break;
    }
    fclose(f);
    pp_init(&a); pp_ism_init(&b1); pp_ism_init(&b2);
    b2.x[PP_ISM_STATE_T_M] += 1.0;
    for (k = 0; k < K; ++k) {
        memcpy(&ma, MEAS[k], sizeof ma); memcpy(&ra, REF[k], sizeof ra);
        printf("A %d", pp_step(&a, &ma, &ra, &oa));
        for (i = 0; i < 4; ++i) printf(" %.17g", oa.u_c[i]);
        for (i = 0; i < PP_N_STATE; ++i) printf(" %.17g", a.x[i]);
        fill(k, 0.0, &mb, &rb);
        printf("\nB1 %d", pp_ism_step(&b1, &mb, &rb, &ob1));
        for (i = 0; i < 4; ++i) printf(" %.17g", ob1.u_c[i]);
        for (i = 0; i < PP_ISM_N_STATE; ++i) printf(" %.17g", b1.x[i]);
        fill(k, 0.5, &mb, &rb);
        printf("\nB2 %d", pp_ism_step(&b2, &mb, &rb, &ob2));
        for (i = 0; i < 4; ++i) printf(" %.17g", ob2.u_c[i]);
        for (i = 0; i < PP_ISM_N_STATE; ++i) printf(" %.17g", b2.x[i]);
        printf("\n");
    }
    /* re-entrancy: the two instances run concurrently in two threads, and again one
     * after the other; the commands must be bit-identical */
    seq[0].dT = par[0].dT = 0.0; seq[0].dx = par[0].dx = 0.0;
    seq[1].dT = par[1].dT = 1.0; seq[1].dx = par[1].dx = 0.5;
    run(&seq[0]); run(&seq[1]);
    for (i = 0; i < 2; ++i) if (pthread_create(&th[i], 0, run, &par[i]) != 0) return 3;
    for (i = 0; i < 2; ++i) pthread_join(th[i], 0);
    for (i = 0; i < 2; ++i) {
        if (memcmp(seq[i].u, par[i].u, sizeof seq[i].u) != 0 || memcmp(seq[i].status, par[i].status, sizeof seq[i].status) != 0) {
            printf("THREADS DIFFER %d\n", i);
            return 4;
        }
    }
    printf("THREADS OK\n");
    return 0;
}
"""


def _write_inputs(path: Path, rows):
    with open(path, "wb") as fh:
        fh.writelines(struct.pack("<30d", *m, *r) for m, r in rows)


def test_two_designs_one_binary_and_reentrant_instances(built, tmp_path):
    """Source: the issue: two designs linked into one binary (no symbol clash), two instances
    of one design with different states at once; compared to Controller.step of each."""
    pp, ism = built("pp"), built("pp_ism")
    objs = _objects(pp, tmp_path) + _objects(ism, tmp_path)
    main_c = tmp_path / "two.c"
    main_c.write_text(TWO_DESIGNS_MAIN)
    exe = tmp_path / "two"
    _cc(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-pthread",
         "-I", str(pp.result.out_dir), "-I", str(ism.result.out_dir),
         str(main_c), *objs, "-o", str(exe), "-lm"], tmp_path)
    rng = np.random.default_rng(7)
    rows = [(m, r) for _, m, r in _admissible(rng, 120, pp.design)]
    _write_inputs(tmp_path / "in.bin", rows)
    lines = _cc([str(exe), str(tmp_path / "in.bin")], tmp_path).stdout.splitlines()
    assert lines[-1] == "THREADS OK"
    got = {"A": [], "B1": [], "B2": []}
    for line in lines[:-1]:
        tag, *vals = line.split()
        got[tag].append((int(vals[0]), np.array(vals[1:], dtype=float)))
    for tag, b, dT, dx in (("A", pp, 0.0, 0.0), ("B1", ism, 0.0, 0.0), ("B2", ism, 1.0, 0.5)):
        x = b.design.controller.initial_state()
        x[0] += dT
        assert len(got[tag]) == len(rows)
        for k, ((m, r), (status, vals)) in enumerate(zip(rows, got[tag], strict=True)):
            m = m.copy()
            m[0] += dx
            u, xn, _, st = (np.asarray(v).ravel() for v in b.f(x, m, r))
            assert status == int(st[0]) == STATUS_OK
            np.testing.assert_allclose(vals[:4], u, rtol=RTOL, atol=ATOL, err_msg=f"{tag} step {k}")
            np.testing.assert_allclose(vals[4:], xn, rtol=RTOL, atol=ATOL, err_msg=f"{tag} step {k}")
            x = xn
    # the two instances really differ (the test would be vacuous otherwise)
    assert not np.allclose(got["B1"][-1][1], got["B2"][-1][1])


# ----------------------------------------------------------------------------- new airframe
@pytest.mark.parametrize("stem", PAPER_DESIGNS)
def test_coupled_airframe_regenerates_and_is_equal(built, stem):
    """Source: the issue (changing the airframe and re-running is all it takes):
    tests/data/coupled.yaml (J_xz != 0, coupled B, actuator limits) rebuilds the design;
    the new C equals the new Function (wiring/translation) and differs from the paper
    airframe's."""
    b = built(stem, "coupled")
    paper = built(stem)
    assert b.result.description["airframe"]["content_hash"] == b.design.airframe.content_hash()
    assert b.result.description["airframe"]["content_hash"] != paper.result.description["airframe"]["content_hash"]
    assert b.result.description["actuator_limits"] is not None
    rng = np.random.default_rng(11)
    pts = list(_admissible(rng, 100, b.design))
    for i, (x, m, r) in enumerate(pts):
        _assert_step_equal(b.c.step(x, m, r), b.f(x, m, r), f"{stem}/coupled sample {i}")
    _closed_loop(b, 200)
    x, m, r = pts[0]
    assert not np.allclose(b.c.step(x, m, r).u_c, paper.c.step(x, m, r).u_c)


# ----------------------------------------------------------------------------- build files
needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")


@needs_make
def test_makefile_builds_and_example_matches_library(built, tmp_path):
    """Source: the issue (Makefile: static and shared library, the example; main.c runs the
    controller over a CSV, one row per sample, u_c rows out); compared to the library
    called step by step."""
    b = built("pp_output_ism")
    out = tmp_path / "src"
    shutil.copytree(b.result.out_dir, out, ignore=shutil.ignore_patterns("*.o", "*.so"))
    _cc(["make", "CC=gcc"], out)
    for f in ("libpp_output_ism.a", "libpp_output_ism.so", "pp_output_ism_example"):
        assert (out / f).is_file(), f
    rng = np.random.default_rng(3)
    rows = [(m, r) for _, m, r in _admissible(rng, 40, b.design)]
    rows.insert(5, (np.r_[rows[0][0][:7], np.pi / 2, rows[0][0][8:]], rows[0][1]))  # a guard row
    csv = out / "in.csv"
    csv.write_text("# comment\n" + "\n".join(",".join(repr(float(v)) for v in np.r_[m, r]) for m, r in rows) + "\n")
    text = _cc(["./pp_output_ism_example", "in.csv", "u.csv"], out).stdout
    assert text == ""
    lines = (out / "u.csv").read_text().splitlines()
    assert lines[0] == "t,status,u_col,u_lon,u_lat,u_ped"
    assert len(lines) == len(rows) + 1
    x = b.c.initial_state()
    hold = np.zeros(4)
    for k, ((m, r), line) in enumerate(zip(rows, lines[1:], strict=True)):
        vals = np.array(line.split(","), dtype=float)
        c = b.c.step(x, m, r)
        assert int(vals[1]) == c.status
        assert vals[0] == pytest.approx(k * b.design.sample_time, rel=1e-15)
        if c.status == STATUS_OK:
            hold, x = c.u_c, c.state_next
        np.testing.assert_array_equal(vals[2:], hold)
    assert int(lines[6].split(",")[1]) == STATUS_ATTITUDE
    run = _cc(["make", "run"], out).stdout
    assert "t,status,u_col" in run


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_cmake_builds(built, tmp_path):
    """Source: the issue (CMakeLists.txt: static and shared library, the example)."""
    b = built("pp")
    build = tmp_path / "build"
    env = dict(os.environ, CC="gcc")
    for cmd in (["cmake", "-S", str(b.result.out_dir), "-B", str(build)], ["cmake", "--build", str(build)]):
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    for f in ("libpp.a", "libpp.so", "pp_example"):
        assert (build / f).is_file(), f
    out = _cc([str(build / "pp_example"), str(b.result.files["example_input"])], tmp_path).stdout
    assert len(out.splitlines()) == 51


# ----------------------------------------------------------------------------- memory tools
@pytest.mark.slow
@needs_make
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_example_valgrind_clean(built, tmp_path):
    """Source: casadi check_codegen (optionally under valgrind); the issue: memcheck on the
    example main over a short CSV reports no errors."""
    b = built("hinf_ism")
    out = tmp_path / "src"
    shutil.copytree(b.result.out_dir, out, ignore=shutil.ignore_patterns("*.o", "*.so"))
    _cc(["make", "CC=gcc", "OPTFLAGS=-O1 -g -ffp-contract=off", "hinf_ism_example"], out)
    rng = np.random.default_rng(5)
    rows = [np.r_[m, r] for _, m, r in _admissible(rng, 30, b.design)]
    rows[3][7] = np.pi / 2  # one guard row
    (out / "short.csv").write_text("\n".join(",".join(repr(float(v)) for v in row) for row in rows) + "\n")
    proc = subprocess.run(
        ["valgrind", "--tool=memcheck", "--error-exitcode=1", "--leak-check=full",
         "--errors-for-leak-kinds=definite", "--track-origins=yes", "./hinf_ism_example", "short.csv"],
        cwd=out, capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "ERROR SUMMARY: 0 errors" in proc.stderr
    assert len(proc.stdout.splitlines()) == 31


FUZZ_HARNESS = r"""
/* Fuzz harness: random and extreme inputs; the step must never read out of bounds
 * (ASan), never hit undefined behaviour or a float division by zero (UBSan), return the
 * guard status the inputs call for, write nothing on a guard, and never output NaN/inf. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "@name@.h"

#define P(x) @name@_##x
#define M(x) @NAME@_##x
#define N_ITER @n_iter@

static unsigned long long rng = 0x9E3779B97F4A7C15ULL;
static unsigned long long next_u64(void) { rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17; return rng; }
static double uniform(void) { return (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0); }
static double sym(double s) { return s * (2.0 * uniform() - 1.0); }
static int below(int n) { return (int)(next_u64() % (unsigned long long)n); }

static const double extremes[] = {
    0.0, -0.0, DBL_MIN, -DBL_MIN, 4.9406564584124654e-324, DBL_MAX, -DBL_MAX,
    1e300, -1e300, 1e154, -1e154, 1e20, -1e20, 0.0, 0.0, 0.0
};
#define N_EXTREMES ((int)(sizeof extremes / sizeof extremes[0]))

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) if (!isfinite(v[i])) return 0;
    return 1;
}

static int expected(const P(state) *s, const P(meas) *m, const P(ref) *r)
{
    double mv[M(N_MEAS)], rv[M(N_REF)];
    memcpy(mv, m, sizeof mv);
    memcpy(rv, r, sizeof rv);
    if (!all_finite(s->x, M(N_STATE)) || !all_finite(mv, M(N_MEAS)) || !all_finite(rv, M(N_REF)))
        return M(STATUS_NONFINITE);
    if (s->x[M(STATE_T_M)] <= M(THRUST_MIN)) return M(STATUS_THRUST);
    if (!(fabs(cos(m->Theta[0])) > M(COS_MIN) && fabs(cos(m->Theta[1])) > M(COS_MIN))) return M(STATUS_ATTITUDE);
    return M(STATUS_OK);
}

static void poke(double *v, int n, double value) { v[below(n)] = value; }

int main(void)
{
    long counts[4] = {0, 0, 0, 0}, failures = 0, it;
    P(state) *s = malloc(sizeof *s), *s0 = malloc(sizeof *s0);
    P(meas) *m = malloc(sizeof *m);
    P(ref) *r = malloc(sizeof *r);
    P(out) *o = malloc(sizeof *o), *o0 = malloc(sizeof *o0);
    double mv[M(N_MEAS)], rv[M(N_REF)];
    const double half_pi = 1.5707963267948966;
    int i, j, steps, rc, ex, mode;
    if (!s || !s0 || !m || !r || !o || !o0) return 2;

    if (P(init)(0) != M(STATUS_BAD_ARGUMENT) || P(step)(0, m, r, o) != M(STATUS_BAD_ARGUMENT)
        || P(step)(s, 0, r, o) != M(STATUS_BAD_ARGUMENT) || P(step)(s, m, 0, o) != M(STATUS_BAD_ARGUMENT)
        || P(step)(s, m, r, 0) != M(STATUS_BAD_ARGUMENT)) {
        printf("NULL pointer not rejected\n");
        return 1;
    }
    for (it = 0; it < N_ITER; ++it) {
        P(init)(s);
        steps = 1 + below(8);
        for (j = 0; j < steps; ++j) {
            for (i = 0; i < 3; ++i) {
                m->P[i] = sym(50.0); m->V[i] = sym(10.0); m->omega[i] = sym(3.0);
            }
            m->Theta[0] = sym(1.2); m->Theta[1] = sym(1.2); m->Theta[2] = sym(4.0);
            for (i = 0; i < 15; ++i) r->P_d[i / 3][i % 3] = sym(i < 3 ? 50.0 : 5.0);
            for (i = 0; i < 3; ++i) r->psi_d[i] = sym(2.0);
            mode = below(10);
            switch (mode) {
            case 0: { /* thrust near zero / at the guard, via the state */
                const double t[] = {0.0, -0.0, -1.0, 1e-300, M(THRUST_MIN), M(THRUST_MIN) * (1.0 + 1e-15),
                                    M(THRUST_MIN) * (1.0 - 1e-15), M(THRUST_MIN) * (1.0 + sym(1e-6)), sym(10.0)};
                s->x[M(STATE_T_M)] = t[below((int)(sizeof t / sizeof t[0]))];
                break;
            }
            case 1: /* pitch near +-90 degrees */
                m->Theta[1] = (below(2) ? half_pi : -half_pi) + sym(3e-3) + (below(4) == 0 ? 2.0 * half_pi * below(5) : 0.0);
                break;
            case 2: /* roll near +-90 degrees */
                m->Theta[0] = (below(2) ? half_pi : -half_pi) + sym(3e-3);
                break;
            case 3: /* NaN / inf anywhere */
                memcpy(mv, m, sizeof mv); memcpy(rv, r, sizeof rv);
                {
                    const double bad[] = {NAN, -NAN, INFINITY, -INFINITY};
                    double v = bad[below(4)];
                    switch (below(3)) {
                    case 0: poke(s->x, M(N_STATE), v); break;
                    case 1: poke(mv, M(N_MEAS), v); break;
                    default: poke(rv, M(N_REF), v); break;
                    }
                }
                memcpy(m, mv, sizeof mv); memcpy(r, rv, sizeof rv);
                break;
            case 4: /* huge, tiny and signed-zero values anywhere (finite) */
            case 5:
                memcpy(mv, m, sizeof mv); memcpy(rv, r, sizeof rv);
                for (i = 0; i < 1 + below(4); ++i) {
                    double v = extremes[below(N_EXTREMES)];
                    switch (below(3)) {
                    case 0: poke(s->x, M(N_STATE), v); break;
                    case 1: poke(mv, M(N_MEAS), v); break;
                    default: poke(rv, M(N_REF), v); break;
                    }
                }
                memcpy(m, mv, sizeof mv); memcpy(r, rv, sizeof rv);
                break;
            case 6: /* a wild controller state */
                for (i = 0; i < M(N_STATE); ++i) s->x[i] = sym(1e3);
                break;
            default:
                break;
            }
            memcpy(s0, s, sizeof *s);
            for (i = 0; i < M(N_U); ++i) o->u_c[i] = 12345.678;
            for (i = 0; i < M(N_AUX); ++i) o->aux[i] = -12345.678;
            memcpy(o0, o, sizeof *o);
            ex = expected(s, m, r);
            rc = P(step)(s, m, r, o);
            if (rc < 0 || rc > 3) {
                printf("iteration %ld: unknown status %d\n", it, rc);
                ++failures;
                continue;
            }
            ++counts[rc];
            if (rc != M(STATUS_OK)) {
                if (memcmp(s, s0, sizeof *s) != 0 || memcmp(o, o0, sizeof *o) != 0) {
                    printf("iteration %ld: status %d but state/outputs written\n", it, rc);
                    ++failures;
                }
                if (ex != M(STATUS_OK) ? rc != ex : rc != M(STATUS_NONFINITE)) {
                    printf("iteration %ld: status %d, expected %d\n", it, rc, ex);
                    ++failures;
                }
            } else {
                if (ex != M(STATUS_OK)) {
                    printf("iteration %ld: status OK, expected %d\n", it, ex);
                    ++failures;
                }
                if (!all_finite(o->u_c, M(N_U)) || !all_finite(o->aux, M(N_AUX)) || !all_finite(s->x, M(N_STATE))) {
                    printf("iteration %ld: status OK with a non-finite output\n", it);
                    ++failures;
                }
            }
        }
    }
    printf("ok %ld thrust %ld attitude %ld nonfinite %ld failures %ld\n",
           counts[0], counts[1], counts[2], counts[3], failures);
    free(s); free(s0); free(m); free(r); free(o); free(o0);
    return failures != 0;
}
"""


def _sanitizers_work(tmp_path: Path) -> str | None:
    probe = tmp_path / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    proc = subprocess.run(["gcc", "-fsanitize=address,undefined", str(probe), "-o", str(tmp_path / "probe")],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        return proc.stderr.strip() or "gcc -fsanitize=address,undefined does not link"
    if subprocess.run([str(tmp_path / "probe")], capture_output=True, check=False).returncode != 0:
        return "a sanitized binary does not run here"
    return None


@pytest.mark.slow
@pytest.mark.parametrize("stem", ["pp_ism", "bsdo", "first_order_output_ism"])
def test_fuzz_under_asan_ubsan(built, tmp_path, stem):
    """Source: the issue: random and extreme inputs (T_m near 0 via the state, pitch/roll
    near 90 degrees, NaN/inf, huge values) under -fsanitize=address,undefined: no
    out-of-bounds access or UB, a guard status instead of NaN outputs."""
    why = _sanitizers_work(tmp_path)
    if why:
        pytest.skip(f"sanitizers unavailable: {why}")
    b = built(stem)
    san = ["-g", "-O1", "-fsanitize=address,undefined,float-divide-by-zero", "-fno-sanitize-recover=all",
           "-fno-omit-frame-pointer"]
    objs = _objects(b, tmp_path, extra=san)
    harness = tmp_path / "fuzz.c"
    harness.write_text(FUZZ_HARNESS.replace("@name@", stem).replace("@NAME@", stem.upper()).replace("@n_iter@", "60000"))
    exe = tmp_path / "fuzz"
    _cc(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", *san, "-I", str(b.result.out_dir),
         str(harness), *objs, "-o", str(exe), "-lm"], tmp_path)
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    proc = subprocess.run([str(exe)], capture_output=True, text=True, env=env, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr, proc.stderr
    last = proc.stdout.splitlines()[-1].split()
    counts = dict(zip(last[0::2], map(int, last[1::2]), strict=True))
    assert counts["failures"] == 0
    for status in ("ok", "thrust", "attitude", "nonfinite"):
        assert counts[status] > 100, (status, counts)  # every path was exercised


# ----------------------------------------------------------------------------- software in the loop
class _CController:
    """The compiled C controller, shaped like a Controller for the simulator's ClosedLoop."""

    def __init__(self, b: _Built):
        ctrl = b.design.controller
        self.name = ctrl.name
        self.n_state = ctrl.n_state
        self.sample_time = ctrl.sample_time
        self.state_names = ctrl.state_names
        self.aux_names = ctrl.aux_names
        self.step = b.c.casadi_function()  # one ctypes call of <name>_step per sample
        self._c = b.c

    def initial_state(self):
        return self._c.initial_state()


@pytest.mark.slow
@pytest.mark.parametrize("stem", PAPER_DESIGNS)
def test_software_in_the_loop_paper_scenario(built, stem):
    """Source: Sec. 4 of Jiang, Lin & Song (2019), the paper scenario of the simulator
    (Eq. 39 reference, Eq. 37 uncertainty, the wind of Sec. 4, flapping Eq. 38, 30 s):
    the simulator's closed loop driven by the compiled C controller equals the one driven by
    Controller.step, per sample to 1e-9 and in Table 2's RMS index to 1e-9. Wiring/
    translation only: both controllers are the same law."""
    from workbench.simulation import compute_metrics
    from workbench.simulation import ClosedLoop, Scenario

    b = built(stem)
    scenario = Scenario()
    ref_loop = ClosedLoop.for_scenario(b.design, scenario)
    sil_loop = ClosedLoop(
        controller=_CController(b), airframe=ref_loop.airframe, disturbance=ref_loop.disturbance,
        flapping=ref_loop.flapping, substeps=ref_loop.substeps, divergence_bound=ref_loop.divergence_bound,
    )
    # the same (MX, python-loop) path for both, so only the controller differs
    sim = ref_loop.run(scenario, backend="python", expand=False)
    sil = sil_loop.run(scenario, backend="python", expand=False)
    assert sil.diverged == sim.diverged and sil.divergence_index == sim.divergence_index
    n = sim.valid_samples
    np.testing.assert_allclose(sil.x[:n], sim.x[:n], rtol=1e-9, atol=1e-9)
    m = min(n, sim.n_steps)
    np.testing.assert_allclose(sil.u[:m], sim.u[:m], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(sil.controller_state[:n], sim.controller_state[:n], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(sil.status[:m], sim.status[:m])
    rms_sim, rms_sil = compute_metrics(sim).rms_position_error, compute_metrics(sil).rms_position_error
    assert abs(rms_sil - rms_sim) <= 1e-9 * (1 + abs(rms_sim))
