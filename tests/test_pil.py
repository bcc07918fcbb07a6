"""Processor in the loop (`workbench.codegen.pil`, `workbench.codegen.cross`): the generated C
on an emulated Cortex-M4F (QEMU mps2-an386) equals the host controller; what it costs there.

The reference of every equality test is the host controller, ``Controller.step`` replayed
over the inputs the controller saw in a run of the paper study
(:func:`workbench.codegen.vectors.record_vectors`): the one Function the workbench designs,
simulates and verifies. The target runs the same C from the same inputs; in double precision
its outputs must equal the host's to 1e-9 (abs + rel), statuses exactly. The harness's
measurements (instructions per step, stack) are checked against what they claim to measure:
a loop of known length, the run at another -icount scale, gcc's own frame sizes.
docs/embedded.md describes the flow.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT
from workbench.codegen import generate_c
from workbench.codegen.cross import APT_INSTALL, cross_build, stack_bound
from workbench.codegen.harness import INPUT, OUTPUT, analyse_ticks, instructions_from_ticks, read_ticks, run_qemu
from workbench.codegen.pil import DOUBLE_TOLERANCE, Tolerance, compare_outputs, run_pil
from workbench.codegen import vectors as wv
from workbench.codegen.vectors import read_outputs, record_vectors
from workbench.design import load_design
from workbench.errors import CodegenError
from workbench.study import load_study

DESIGNS = ROOT / "designs" / "jiang2019"
STUDY = DESIGNS / "study.yaml"
DURATION = 2.0  # s: 2000 samples of the paper study (take-off, wind, sensors as the study has them)

needs_arm = pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None,
    reason=f"arm-none-eabi-gcc is not installed: {APT_INSTALL}",
)
needs_qemu = pytest.mark.skipif(
    shutil.which("qemu-system-arm") is None, reason="qemu-system-arm is not installed: apt-get install qemu-system-arm"
)
HAS_SINGLE = "precision" in inspect.signature(generate_c).parameters
needs_single = pytest.mark.skipif(not HAS_SINGLE, reason="generate_c has no precision= yet (single precision)")


@pytest.fixture(scope="session")
def study():
    return load_study(STUDY)


@pytest.fixture(scope="session")
def pil(tmp_path_factory, study):
    """``pil(stem, precision="double")`` -> (design, vectors, report): one PIL run per session."""
    cache = {}

    def get(stem: str, precision: str = "double"):
        key = (stem, precision)
        if key not in cache:
            design = load_design(DESIGNS / f"{stem}.yaml", airframe=study.airframe)
            scenario = dataclasses.replace(study.scenario, duration=DURATION)
            vectors = record_vectors(design, scenario, source=f"{stem}, paper study, {DURATION} s")
            out = tmp_path_factory.mktemp(f"pil_{stem}_{precision}")
            report = run_pil(design, scenario, out, precision=precision, vectors=vectors)
            cache[key] = (design, vectors, report)
        return cache[key]

    return get


def _raw_outputs(report, vectors):
    """The harness's output file read here with numpy alone (not through compare_outputs)."""
    n_state = vectors.state.shape[1]
    return read_outputs(report.out_dir / "pil" / OUTPUT, 4, n_state)


# ----------------------------------------------------------------------------- equality
@needs_arm
@needs_qemu
@pytest.mark.parametrize("stem", ["pp_output_ism", "bsdo"])
def test_pil_double_equals_the_host_controller(pil, stem):
    """Source: the host controller (Controller.step replayed over 2 s of the paper study's
    inputs); criterion 1e-9 abs + rel on every command and state, statuses exactly.
    pp_output_ism is the paper's method (Sec. 4.1.3), bsdo the disturbance-observer law
    (Sec. 4.1.6): two laws of different structure through the same harness."""
    design, vectors, report = pil(stem)
    assert report.equal, report.to_text()
    assert report.comparison.n_samples == vectors.n_samples == int(DURATION / design.sample_time)
    u, x, status = _raw_outputs(report, vectors)
    np.testing.assert_array_equal(status, vectors.status)
    assert np.all(status == 0)  # the short run flies inside the guards: every command compared
    atol, rtol = DOUBLE_TOLERANCE
    np.testing.assert_allclose(u, vectors.u, atol=atol, rtol=rtol)
    np.testing.assert_allclose(x, vectors.state[1:], atol=atol, rtol=rtol)
    saved = json.loads((report.out_dir / "pil_report.json").read_text())
    assert saved["equal"] is True and saved["comparison"]["n_samples"] == vectors.n_samples
    assert "EQUAL" in (report.out_dir / "pil_report.md").read_text()


@needs_arm
@needs_qemu
def test_pil_double_equals_the_host_on_inputs_that_excite_every_channel(study, tmp_path):
    """Source: the host controller replayed (vectors.replay) over 400 samples of random
    inputs near hover in which every one of the 12 measurements and 18 references varies:
    the study's run leaves the yaw reference at zero throughout and the horizontal
    references at zero for its first seconds, so a harness that dropped one of those inputs
    would still pass the tests above."""
    design = load_design(DESIGNS / "pp_output_ism.yaml", airframe=study.airframe)
    rng = np.random.default_rng(7)
    n = 400
    meas = rng.normal(size=(n, 12)) * np.repeat([0.5, 0.2, 0.05, 0.1], 3)
    meas[:, 8] = rng.uniform(-3.0, 3.0, n)  # heading: any
    ref = rng.normal(size=(n, 18)) * np.repeat([0.5, 0.3, 0.2, 0.2, 0.2, 0.1], 3)
    ctrl = design.controller
    u, x, status = wv.replay(ctrl.step, ctrl.initial_state(), meas, ref)
    assert np.mean(status == 0) > 0.9  # commands compared on most samples
    vectors = wv.TestVectors(design=design.name, sample_time=design.sample_time, meas=meas, ref=ref, u=u,
                          state=x, status=status, source="random inputs near hover, every channel")
    assert np.all(np.std(np.hstack([meas, ref]), axis=0) > 0)
    report = run_pil(design, None, tmp_path, vectors=vectors)
    assert report.equal, report.to_text()


def _corrupt(path: Path, out: Path, n_u: int, n_state: int, how: str, k: int, i: int = 0) -> None:
    """Write a copy of an output file with one planted error at sample k."""
    data = bytearray(path.read_bytes())
    row = 4 + 8 * (n_u + n_state)
    base = 20 + k * row
    if how == "u":  # command i off by 1e-7 rad
        (v,) = struct.unpack_from("<d", data, base + 4 + 8 * i)
        struct.pack_into("<d", data, base + 4 + 8 * i, v + 1e-7)
    elif how == "state":  # state i off by 1e-6 relative
        off = base + 4 + 8 * (n_u + i)
        (v,) = struct.unpack_from("<d", data, off)
        struct.pack_into("<d", data, off, v * (1 + 1e-6) + 1e-6)
    elif how == "status":
        struct.pack_into("<i", data, base, 1)
    elif how == "nan":
        struct.pack_into("<d", data, base + 4 + 8 * i, float("nan"))
    elif how == "late":  # the commands written one sample late from sample k on
        for j in range(len(data[20:]) // row - 1, k, -1):
            src, dst = 20 + (j - 1) * row + 4, 20 + j * row + 4
            data[dst:dst + 8 * n_u] = data[src:src + 8 * n_u]
    out.write_bytes(bytes(data))


@needs_arm
@needs_qemu
@pytest.mark.parametrize("how,i", [("u", 0), ("u", 1), ("u", 2), ("u", 3), ("state", 0), ("state", 5),
                                   ("status", 0), ("nan", 3), ("late", 0)])
def test_a_corrupted_output_file_is_not_equal(pil, tmp_path, how, i):
    """Source: the harness's own (equal) output file with one planted error at sample 1234:
    any command off by 1e-7 rad (each of the four: no command is ignored), a state off by
    1e-6, a status, a NaN command, the commands one sample late. Each is found, at 1234."""
    design, vectors, report = pil("pp_output_ism")
    n_state = vectors.state.shape[1]
    path = report.out_dir / "pil" / OUTPUT
    tol = Tolerance(*DOUBLE_TOLERANCE)
    same = compare_outputs(vectors, *read_outputs(path, 4, n_state), tolerance=tol)
    assert same.equal
    bad = tmp_path / "bad.bin"
    _corrupt(path, bad, 4, n_state, how, 1234, i)
    res = compare_outputs(vectors, *read_outputs(bad, 4, n_state), tolerance=tol)
    assert not res.equal
    assert res.first_mismatch == 1234 + (1 if how == "late" else 0), res.reason
    if how == "u":
        names = list(res.max_du)
        assert res.max_du[names[i]] == pytest.approx(1e-7, rel=1e-3)
    if how == "status":
        assert res.status_mismatches == 1 and not res.status_equal


# ----------------------------------------------------------------------------- the exit code
@needs_arm
@needs_qemu
def test_a_nonzero_exit_of_the_harness_reaches_the_host(pil, tmp_path):
    """Source: the harness's contract (templates/pil/harness.c.j2): exit 2 with a message on
    stderr on a file error; QEMU's exit status is the harness's code (SYS_EXIT_EXTENDED).
    A harness that returned 0 on error, or a QEMU that dropped the code, would pass here."""
    _, _, report = pil("pp_output_ism")
    elf = report.out_dir / "pil" / "pil_app.elf"
    missing = run_qemu(elf, ("missing.bin", "o.bin", "t.bin"), timeout=60)
    assert missing.returncode == 2, missing
    assert "pil: cannot open the input file missing.bin" in missing.stderr
    (report.out_dir / "pil" / "bad_magic.bin").write_bytes(struct.pack("<5I", 0x12345678, 1, 3, 12, 18))
    bad = run_qemu(elf, ("bad_magic.bin", "o.bin", "t.bin"), timeout=60)
    assert bad.returncode == 2 and "expected magic 0x4E494257" in bad.stderr
    ok = run_qemu(elf, (INPUT, "o_again.bin", "t_again.bin"), timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert (report.out_dir / "pil" / "o_again.bin").read_bytes() == (report.out_dir / "pil" / OUTPUT).read_bytes()


# ----------------------------------------------------------------------------- instructions
@needs_arm
@needs_qemu
def test_instructions_per_step_are_validated_by_the_calibration_loop(pil):
    """Source: QEMU -icount shift=N advances virtual time 2^N ns per instruction and
    SysTick counts the 25 MHz processor clock (40 ns): instructions = ticks 40 / 2^N. Checked
    on a loop of known length (2 instructions per turn: 200000 between its two sizes), and by
    running the same ELF at shift=8: the same program executes the same instructions. A
    wrong formula, clock or shift fails one of them; a claimed shift that QEMU did not run
    is refused (not measured), not converted."""
    _, vectors, report = pil("pp_output_ism")
    ins = report.instructions
    assert ins.measured, ins.reason
    assert ins.unit == "instructions (QEMU -icount, not cycles)"
    assert ins.calibration["expected"] == 200000
    assert abs(ins.calibration["measured"] - 200000) <= 2
    assert 1000 < ins.min <= ins.median <= ins.max < 1e6
    hdir = report.out_dir / "pil"
    again = run_qemu(hdir / "pil_app.elf", (INPUT, "o8.bin", "t8.bin"), icount_shift=8, timeout=120)
    assert again.returncode == 0, again.stderr
    t8 = read_ticks(hdir / "t8.bin", vectors.n_samples)
    at8 = analyse_ticks(t8, 8)
    assert at8.measured, at8.reason
    assert abs(at8.median - ins.median) <= 2 and abs(at8.max - ins.max) <= 2
    t6 = read_ticks(hdir / "pil_ticks.bin", vectors.n_samples)
    per_step = instructions_from_ticks(t6.steps, 6) - ins.overhead
    per_step8 = instructions_from_ticks(t8.steps, 8) - at8.overhead
    assert np.max(np.abs(per_step - per_step8)) <= 2
    wrong = analyse_ticks(t6, 7)
    assert not wrong.measured and "calibration loop disagrees" in wrong.reason


# ----------------------------------------------------------------------------- size and stack
def _su_frames(build_dir: Path) -> dict[str, int]:
    frames = {}
    for su in build_dir.glob("*.su"):
        for line in su.read_text().splitlines():
            where, size, _kind = line.split("\t")
            frames[where.rsplit(":", 1)[-1]] = int(size)
    return frames


@needs_arm
@needs_qemu
def test_cross_build_size_and_stack_come_from_the_call_graph(pil):
    """Source: arm-none-eabi-size, gcc's -fstack-usage frames (.su, read here on their own)
    and the painted stack of the run. The bound is the sum of the frames on its path
    (<name>_step -> <name>_law); the measured high-water mark, which also holds libm's and
    libgcc's frames, is at least the bound and at most 1 kB above it; < 16 kB."""
    _, _, report = pil("pp_output_ism")
    lib, elf = report.library_size, report.elf_size
    assert lib["text"] > 1000 and lib["data"] == 0 and lib["bss"] == 0  # no static data: re-entrant
    assert elf["text"] > lib["text"]
    st = report.stack
    assert st["path"][:2] == ["pp_output_ism_step", "pp_output_ism_law"]
    assert st["bounded"] and not st["unknown"] and not st["dynamic"] and not st["recursive"]
    frames = _su_frames(report.out_dir / "c" / "cross")
    assert st["bytes"] == sum(frames[f] for f in st["path"])
    assert 0 < st["bytes"] < 16 * 1024
    assert {"sin", "cos"} <= set(st["external"]["libm"])
    measured = report.stack_measured["high_water"]
    assert st["bytes"] <= measured <= st["bytes"] + 1024
    assert measured < report.stack_measured["painted"]


def test_stack_bound_says_what_it_cannot_bound(tmp_path):
    """Source: the VCG format gcc writes with -fcallgraph-info=su (a hand-written graph):
    the worst path is the sum of its frames; an unknown callee, a dynamic frame, a recursion
    and libm are reported by name, never dropped."""
    ci = tmp_path / "a.ci"
    ci.write_text("\n".join([
        'graph: { title: "a.c"',
        'node: { title: "step" label: "step\\na.c:1:5\\n100 bytes (static)" }',
        'node: { title: "law" label: "law\\na.c:9:5\\n40 bytes (static)" }',
        'node: { title: "small" label: "small\\na.c:19:5\\n8 bytes (static)" }',
        'node: { title: "vla" label: "vla\\na.c:29:5\\n16 bytes (dynamic)" }',
        'node: { title: "rec" label: "rec\\na.c:39:5\\n4 bytes (static)" }',
        'node: { title: "sin" label: "sin\\nmath.h:1:1" shape : ellipse }',
        'node: { title: "mystery" label: "mystery\\nx.h:1:1" shape : ellipse }',
        'edge: { sourcename: "step" targetname: "law" }',
        'edge: { sourcename: "step" targetname: "small" }',
        'edge: { sourcename: "law" targetname: "sin" }',
        'edge: { sourcename: "law" targetname: "vla" }',
        'edge: { sourcename: "small" targetname: "mystery" }',
        'edge: { sourcename: "step" targetname: "rec" }',
        'edge: { sourcename: "rec" targetname: "rec" }',
        "}",
    ]) + "\n")
    b = stack_bound([ci], "step")
    assert b.bytes == 156 and b.path == ("step", "law", "vla")
    assert b.external == {"libm": ("sin",)}
    assert b.unknown == ("mystery",) and b.dynamic == ("vla (dynamic)",) and b.recursive == ("rec",)
    assert not b.bounded
    text = b.to_text()
    assert "plus libm (sin)" in text and "NOT BOUNDED" in text and "mystery" in text
    with pytest.raises(CodegenError, match="'nowhere' is not defined"):
        stack_bound([ci], "nowhere")


def test_a_missing_cross_compiler_is_one_line_with_the_apt_command(tmp_path):
    """Source: the issue's requirement: a clear CodegenError naming the compiler and the apt
    command, one line."""
    (tmp_path / "x.json").write_text(json.dumps({"name": "x", "files": {"manifest": "x.json"}}))
    with pytest.raises(CodegenError) as exc:
        cross_build(tmp_path, cc="arm-none-eabi-gcc-not-here")
    msg = str(exc.value)
    assert "\n" not in msg and "'arm-none-eabi-gcc-not-here'" in msg
    assert msg.endswith("apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")


# ----------------------------------------------------------------------------- soft double
@needs_arm
@needs_qemu
def test_double_build_calls_the_soft_double_helpers(pil):
    """Source: the ARM run-time ABI: FPv4-SP has no double arithmetic, so gcc calls
    __aeabi_dmul and friends for every double operation. The call-site counts (relocations)
    are those of `objdump -d` (`bl ... <__aeabi_dmul>`), counted here on their own. This is
    the baseline that the single-precision build removes."""
    _, _, report = pil("pp_output_ism")
    soft = report.soft_double
    assert soft.get("__aeabi_dmul", 0) > 100 and soft.get("__aeabi_dadd", 0) > 0
    objects = sorted((report.out_dir / "c" / "cross").glob("*.o"))
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", *map(str, objects)], capture_output=True, text=True,
                         check=True).stdout
    for helper in ("__aeabi_dmul", "__aeabi_ddiv", "__aeabi_dadd"):
        bl = len(re.findall(rf"\tb(?:l|\.w)\s+[0-9a-f]+ <{helper}>", dis))
        assert soft[helper] == bl, helper


@needs_arm
@needs_single
def test_single_build_calls_no_soft_double_helper(tmp_path, study):
    """Source: as above; generate_c(precision="single") is float throughout, so the FPU
    does all of it: no __aeabi_d* helper is left undefined or called, and the code is smaller."""
    design = load_design(DESIGNS / "pp_output_ism.yaml", airframe=study.airframe)
    builds = {}
    for precision in ("double", "single"):
        generate_c(design, tmp_path / precision, precision=precision)
        builds[precision] = cross_build(tmp_path / precision)
    single, double = builds["single"], builds["double"]
    assert double.soft_double.get("__aeabi_dmul", 0) > 0
    assert single.soft_double == {}
    assert not any(s.startswith("__aeabi_d") for names in single.undefined.values() for s in names)
    assert single.sizes["total"]["text"] < double.sizes["total"]["text"]
    assert single.stack.bounded and single.stack.bytes < double.stack.bytes


@needs_arm
@needs_qemu
@needs_single
def test_pil_single_within_the_bound_it_states(pil):
    """Source: the host controller in double, and the per-command bound the single build
    states (workbench.codegen.precision.measure_precision, 4x the host single library's
    max |du| on the same replayed inputs, attached to the manifest). Statuses exactly."""
    _, vectors, report = pil("pp_output_ism", "single")
    assert report.real == "float"
    assert report.equal, report.to_text()
    tol = report.comparison.tolerance
    assert tol.u_bound is not None and not tol.judge_state
    for (name, du), bound in zip(report.comparison.max_du.items(), tol.u_bound, strict=True):
        assert du <= bound, name
    assert report.soft_double == {}
    assert report.instructions.measured
    _, _, double = pil("pp_output_ism")
    assert report.instructions.median < double.instructions.median / 5


@needs_arm
@needs_qemu
@needs_single
def test_pil_single_equals_the_host_single_library(pil):
    """Source: the same single-precision C compiled for the host (gcc x86-64, SSE float, no
    FMA contraction) and replayed over the same inputs (workbench.codegen.precision.replay_c):
    the target differs from it only where libm does (newlib against glibc), by a few float
    ulps, far below the single-versus-double error the bound is about."""
    from workbench.codegen import build_c, load_c
    from workbench.codegen.precision import replay_c

    _, vectors, report = pil("pp_output_ism", "single")
    host = load_c(build_c(report.out_dir / "c"))
    u_host, _, s_host = replay_c(host, vectors.meas, vectors.ref)
    u, _, status = _raw_outputs(report, vectors)
    np.testing.assert_array_equal(status, s_host)
    assert np.max(np.abs(u - u_host)) <= 1e-6
    assert np.mean(u == u_host) > 0.9


# ----------------------------------------------------------------------------- CLI
@needs_arm
@needs_qemu
def test_cli_pil(tmp_path, capsys):
    """Source: the CLI's contract (workbench/cli.py): exit 0 equal with the report as JSON,
    2 on bad input with one line on stderr and no traceback."""
    from workbench.cli import main

    design = str(DESIGNS / "pp_output_ism.yaml")
    rc = main(["pil", design, "--study", str(STUDY), "--samples", "200", "-o", str(tmp_path / "p"), "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    data = json.loads(out)
    assert data["equal"] is True and data["comparison"]["n_samples"] == 200
    assert (tmp_path / "p" / "pil_report.json").is_file()
    rc = main(["pil", design, "--study", str(STUDY), "--samples", "0", "-o", str(tmp_path / "q")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error: --samples: expected 1 to 30000") and err.count("\n") == 1
    rc = main(["pil", design, "--study", str(tmp_path / "missing.yaml")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error: ") and "Traceback" not in err
