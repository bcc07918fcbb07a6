"""The generated C library as a package a firmware engineer drops in: CMake subproject,
install + ``find_package``, a bare-metal cross build (CMake toolchain file, ``make lib``), and
the host example whose POSIX clock is kept out of the library.

Sources: CMake's documentation (``add_subdirectory``: a subproject must not impose its build
type or global flags on the parent; ``install(EXPORT)`` + CMakePackageConfigHelpers:
``find_package(<name> CONFIG)`` and an imported ``<name>::<name>``; cmake-toolchains(7):
``CMAKE_SYSTEM_NAME Generic``, ``CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY`` for bare
metal); the issue "Embedded target" (items 1 and 3): the library builds with
``arm-none-eabi-gcc`` for a Cortex-M4F and reads no clock.

One design is generated once for the module; every test works on its own copy.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT
from workbench.codegen import generate_c
from workbench.design import load_design

DESIGN = ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml"
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
CLOCK_SYMBOLS = ("clock_gettime", "clock_nanosleep", "nanosleep")

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
needs_cmake = pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
ARM_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-ar", "arm-none-eabi-objdump", "arm-none-eabi-nm")
needs_arm = pytest.mark.skipif(
    any(shutil.which(t) is None for t in ARM_TOOLS),
    reason="the arm-none-eabi toolchain (gcc, ar, objdump, nm) is not installed "
    "(Debian/Ubuntu: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)",
)
pytestmark = needs_gcc

#: A program calling the library at hover (measurements and references zero, as the first
#: row of the example input): prints and returns the status.
HOVER_APP = r"""
#include <stdio.h>
#include <string.h>
#include "{name}.h"

int main(void)
{{
    {name}_state s;
    {name}_meas meas;
    {name}_ref ref;
    {name}_out out;
    int status;
    memset(&meas, 0, sizeof meas);
    memset(&ref, 0, sizeof ref);
    {name}_init(&s);
    status = {name}_step(&s, &meas, &ref, &out);
    printf("status %d u_col %.17g\n", status, (double)out.u_c[0]);
    return status;
}}
"""


# ----------------------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """The design's generated directory (read only: tests copy it)."""
    out = tmp_path_factory.mktemp("package") / "gen"
    return generate_c(load_design(DESIGN), out)


def _copy(res, dest: Path) -> Path:
    shutil.copytree(res.out_dir, dest)
    return dest


def _run(args, cwd=None, env=None, ok=True):
    proc = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, check=False)
    if ok:
        assert proc.returncode == 0, f"{' '.join(map(str, args))}\n{proc.stdout}\n{proc.stderr}"
    return proc


def _host_env():
    return dict(os.environ, CC="gcc")


def _cache(build: Path) -> dict[str, str]:
    """CMakeCache.txt as {name: value}."""
    entries = {}
    for line in (build / "CMakeCache.txt").read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+):[A-Z_]+=(.*)$", line)
        if m:
            entries[m.group(1)] = m.group(2)
    return entries


def _compile_commands(build: Path) -> dict[str, str]:
    """compile_commands.json as {source file name: command}."""
    return {Path(e["file"]).name: e["command"] for e in json.loads((build / "compile_commands.json").read_text())}


def _targets(build: Path) -> str:
    """The targets of a Makefile-generator build tree (`cmake --build . --target help`)."""
    return _run(["cmake", "--build", build, "--target", "help"]).stdout


def _built_files(build: Path, pattern: str) -> list[str]:
    return sorted(p.name for p in build.rglob(pattern))


def _parent(tmp_path: Path, res, head: str) -> Path:
    """A parent project: ``head`` (its build-type line), the library under gen/, an app."""
    parent = tmp_path / "parent"
    parent.mkdir()
    _copy(res, parent / "gen")
    (parent / "app.c").write_text(HOVER_APP.format(name=res.name))
    (parent / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\n"
        f"{head}\n"
        "project(parent LANGUAGES C)\n"
        "add_subdirectory(gen)\n"
        "add_executable(app app.c)\n"
        f"target_link_libraries(app PRIVATE {res.name}::{res.name})\n"
    )
    return parent


def _assert_no_clock(nm_output: str, what: str):
    for sym in CLOCK_SYMBOLS:
        assert not re.search(rf"\b{sym}\b", nm_output), f"{what} references {sym}:\n{nm_output}"


# ----------------------------------------------------------------------------- CMake subproject
@needs_cmake
def test_subproject_keeps_the_parents_debug_build(generated, tmp_path):
    """Source: CMake's add_subdirectory use (a subproject honours the parent's
    CMAKE_BUILD_TYPE and sets no global flags) and the generated CMakeLists.txt's options
    (example and shared library OFF under add_subdirectory); the parent links
    ``<name>::<name>`` and its program steps the controller at hover (status 0)."""
    name, NAME = generated.name, generated.name.upper()
    parent = _parent(tmp_path, generated, 'set(CMAKE_BUILD_TYPE Debug CACHE STRING "the parent\'s build type")')
    build = tmp_path / "build"
    _run(["cmake", "-S", parent, "-B", build, "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"], env=_host_env())
    _run(["cmake", "--build", build], env=_host_env())
    cache = _cache(build)
    assert cache["CMAKE_BUILD_TYPE"] == "Debug"
    assert cache[f"{NAME}_BUILD_EXAMPLE"] == "OFF" and cache[f"{NAME}_BUILD_SHARED"] == "OFF"
    # Debug's -g on the library, not its Release -O2; its strict flags on its own targets only
    commands = _compile_commands(build)
    lib_cmd, app_cmd = commands[generated.files["source"].name], commands["app.c"]
    assert re.search(r"(^|\s)-g(\s|$)", lib_cmd) and "-O2" not in lib_cmd, lib_cmd
    assert "-ffp-contract=off" in lib_cmd and "-Werror" in lib_cmd, lib_cmd
    assert "-Werror" not in app_cmd and "-ffp-contract=off" not in app_cmd, app_cmd
    # the options OFF: neither the example nor the shared library exists
    targets = _targets(build)
    assert f"{name}_example" not in targets and f"{name}_shared" not in targets, targets
    assert _built_files(build, f"{name}_example*") == [] and _built_files(build, "*.so*") == []
    assert _built_files(build, generated.description["libraries"]["static"]) != []
    run = _run([build / "app"])
    assert run.stdout.startswith("status 0 "), run.stdout


@needs_cmake
def test_subproject_imposes_no_build_type(generated, tmp_path):
    """Source: CMake's add_subdirectory use: a subproject must not choose the build type of
    a parent that set none (the generated CMakeLists.txt defaults to Release only as the
    top-level project) nor override CMAKE_C_FLAGS_RELEASE; its options turn the example
    and the shared library on."""
    name, NAME = generated.name, generated.name.upper()
    parent = _parent(tmp_path, generated, "# no build type")
    build = tmp_path / "build"
    _run(["cmake", "-S", parent, "-B", build, f"-D{NAME}_BUILD_EXAMPLE=ON", f"-D{NAME}_BUILD_SHARED=ON"],
         env=_host_env())
    cache = _cache(build)
    assert cache["CMAKE_BUILD_TYPE"] == ""
    assert cache["CMAKE_C_FLAGS_RELEASE"] == "-O3 -DNDEBUG"  # CMake's own for GNU
    targets = _targets(build)
    assert f"{name}_example" in targets and f"{name}_shared" in targets, targets


# ----------------------------------------------------------------------------- install
@needs_cmake
def test_install_and_find_package(generated, tmp_path):
    """Source: CMake's install(EXPORT) + CMakePackageConfigHelpers: after ``cmake --install``
    a separate project finds the library with ``find_package(<name> CONFIG REQUIRED)``,
    links ``<name>::<name>`` and its program steps the controller at hover (status 0)."""
    name = generated.name
    src = _copy(generated, tmp_path / "gen")
    build, prefix = tmp_path / "build", tmp_path / "prefix"
    _run(["cmake", "-S", src, "-B", build], env=_host_env())
    assert _cache(build)["CMAKE_BUILD_TYPE"] == "Release"  # top level, none given
    _run(["cmake", "--build", build], env=_host_env())
    _run(["cmake", "--install", build, "--prefix", prefix])
    installed = {p.relative_to(prefix).as_posix() for p in prefix.rglob("*") if p.is_file()}
    libdir = next(p.split("/")[0] for p in installed if p.endswith(f"lib{name}.a"))
    for f in (f"{libdir}/lib{name}.a", f"{libdir}/lib{name}.so", f"include/{name}.h",
              f"share/doc/{name}/README.md", f"share/doc/{name}/{name}.json",
              f"{libdir}/cmake/{name}/{name}Config.cmake", f"{libdir}/cmake/{name}/{name}ConfigVersion.cmake",
              f"{libdir}/cmake/{name}/{name}Targets.cmake"):
        assert f in installed, (f, sorted(installed))
    assert not any("example" in f for f in installed), sorted(installed)

    consumer = tmp_path / "consumer"
    consumer.mkdir()
    (consumer / "app.c").write_text(HOVER_APP.format(name=name))
    (consumer / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\n"
        "project(consumer LANGUAGES C)\n"
        f"find_package({name} CONFIG REQUIRED)\n"
        "add_executable(app app.c)\n"
        f"target_link_libraries(app PRIVATE {name}::{name})\n"
    )
    cbuild = tmp_path / "cbuild"
    _run(["cmake", "-S", consumer, "-B", cbuild, f"-DCMAKE_PREFIX_PATH={prefix}"], env=_host_env())
    _run(["cmake", "--build", cbuild], env=_host_env())
    run = _run([cbuild / "app"])
    assert run.stdout.startswith("status 0 "), run.stdout


# ----------------------------------------------------------------------------- bare metal
def _assert_cortex_m4f_archive(lib: Path, res):
    """lib is an archive of exactly the library's two objects, ARM, hard-float, no clock."""
    members = _run(["arm-none-eabi-ar", "t", lib]).stdout.split()
    stems = sorted(re.sub(r"(\.c)?\.o(bj)?$", "", m) for m in members)  # make: x.o, CMake: x.c.o
    assert stems == sorted(res.files[r].stem for r in ("source", "law_source")), members
    head = _run(["arm-none-eabi-objdump", "-f", lib]).stdout
    formats = re.findall(r"file format (\S+)", head)
    assert len(formats) == 2 and set(formats) == {"elf32-littlearm"}, head
    if shutil.which("arm-none-eabi-readelf"):
        attrs = _run(["arm-none-eabi-readelf", "-A", lib]).stdout
        assert "Tag_CPU_name: \"7E-M\"" in attrs and "Tag_ABI_VFP_args: VFP registers" in attrs, attrs
    _assert_no_clock(_run(["arm-none-eabi-nm", lib]).stdout, lib.name)


@needs_cmake
@needs_arm
def test_cmake_cross_build_with_the_toolchain_file(generated, tmp_path):
    """Source: cmake-toolchains(7) (a Generic-system toolchain file, try-compiles as static
    libraries) and the issue: ``cmake -DCMAKE_TOOLCHAIN_FILE=cortex-m4f.cmake`` with the
    example and shared library OFF builds ``lib<name>.a`` for a Cortex-M4F (hard float)."""
    name, NAME = generated.name, generated.name.upper()
    src = _copy(generated, tmp_path / "gen")
    toolchain = src / generated.description["files"]["toolchain"]
    build = tmp_path / "build"
    _run(["cmake", "-S", src, "-B", build, f"-DCMAKE_TOOLCHAIN_FILE={toolchain}",
          f"-D{NAME}_BUILD_EXAMPLE=OFF", f"-D{NAME}_BUILD_SHARED=OFF", "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"])
    assert _cache(build)["CORTEX_M4F_TOOLCHAIN_PREFIX"] == "arm-none-eabi-"
    for src_name, command in _compile_commands(build).items():
        assert command.split()[0].endswith("arm-none-eabi-gcc"), command
        assert all(f in command.split() for f in M4F + ["-ffp-contract=off", "-O2"]), (src_name, command)
    _run(["cmake", "--build", build])
    lib = build / f"lib{name}.a"
    assert lib.is_file(), _built_files(build, "*")
    _assert_cortex_m4f_archive(lib, generated)


@needs_make
@needs_arm
def test_make_lib_cross_compiles_the_static_library_only(generated, tmp_path):
    """Source: the issue: ``make lib CC=arm-none-eabi-gcc CFLAGS=...`` builds only
    ``lib<name>.a``, archived by the cross ``ar`` derived from CC (make's own default AR is
    the host's), unless AR is given."""
    name = generated.name
    src = _copy(generated, tmp_path / "gen")
    proc = _run(["make", "lib", "CC=arm-none-eabi-gcc", f"CFLAGS={' '.join(M4F)}"], cwd=src)
    assert re.search(r"^arm-none-eabi-ar rcs ", proc.stdout, re.M), proc.stdout
    assert (src / f"lib{name}.a").is_file()
    assert not list(src.glob("*.so")) and not (src / f"{name}_example").exists()
    _assert_cortex_m4f_archive(src / f"lib{name}.a", generated)
    # AR: derived from the last word of CC; an AR given on the command line or in the
    # environment wins; CC not a gcc: make's ar
    env = {k: v for k, v in os.environ.items() if k not in ("AR", "CC")}
    for args, extra_env, ar in (
        (["CC=/opt/gcc-arm/bin/arm-none-eabi-gcc"], {}, "/opt/gcc-arm/bin/arm-none-eabi-ar"),
        (["CC=ccache arm-none-eabi-gcc"], {}, "arm-none-eabi-ar"),
        (["CC=arm-none-eabi-gcc", "AR=arm-none-eabi-gcc-ar"], {}, "arm-none-eabi-gcc-ar"),
        (["CC=arm-none-eabi-gcc"], {"AR": "llvm-ar"}, "llvm-ar"),
        (["CC=clang"], {}, "ar"),
    ):
        dry = _run(["make", "-n", "-B", "lib", *args], cwd=src, env={**env, **extra_env}).stdout
        assert re.search(rf"^{re.escape(ar)} rcs lib{name}\.a ", dry, re.M), (args, extra_env, dry)


# ----------------------------------------------------------------------------- host example
@needs_make
def test_host_make_runs_the_example_and_the_clock_stays_out_of_the_library(generated, tmp_path):
    """Source: the issue: ``make`` and ``make run`` as before on the host (one output row per
    input row), ``-r`` still paces one sample per sample time, and the POSIX clock is the
    example's (example_clock.c), not the library's: ``nm lib<name>.a`` shows no clock, and
    where there is no POSIX clock ``-r`` is refused with a message."""
    desc = generated.description
    src = _copy(generated, tmp_path / "gen")
    _run(["make", "CC=gcc"], cwd=src)
    for f in (desc["libraries"]["static"], desc["libraries"]["shared"], desc["libraries"]["example"]):
        assert (src / f).is_file(), f
    n_rows = len((src / desc["files"]["example_input"]).read_text().splitlines()) - 1
    run = _run(["make", "run"], cwd=src).stdout
    rows = [line for line in run.splitlines() if re.match(r"^[0-9.e+-]+,-?[0-9]+,", line)]
    assert len(rows) == n_rows and all(r.split(",")[1] == "0" for r in rows), run

    lib_nm = _run(["nm", src / desc["libraries"]["static"]]).stdout
    _assert_no_clock(lib_nm, desc["libraries"]["static"])
    assert "example_clock" not in lib_nm
    for role in ("source", "law_source", "example"):
        text = generated.files[role].read_text()
        assert not re.search(r"\b(clock_gettime|clock_nanosleep|nanosleep)\s*\(|#\s*define\s+_POSIX_C_SOURCE", text), role

    exe = src / desc["libraries"]["example"]
    t0 = time.monotonic()
    paced = _run([exe, "-r", desc["files"]["example_input"]], cwd=src).stdout
    elapsed = time.monotonic() - t0
    assert paced == _run([exe, desc["files"]["example_input"]], cwd=src).stdout
    assert elapsed >= (n_rows - 1) * desc["sample_time"] * 0.95, elapsed

    # no POSIX: the same sources with the platform macros removed; -r is refused, the rest runs
    bare = src / "bare_example"
    _run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-U__unix__", "-U__unix", "-Uunix", "-U__APPLE__",
          "-o", bare, desc["files"]["example"], desc["files"]["example_clock"], desc["libraries"]["static"], "-lm"],
         cwd=src)
    _assert_no_clock(_run(["nm", bare]).stdout, "the example without POSIX")
    refused = _run([bare, "-r", desc["files"]["example_input"]], cwd=src, ok=False)
    assert refused.returncode == 1 and "-r not supported" in refused.stderr and refused.stdout == "", refused
    assert _run([bare, desc["files"]["example_input"]], cwd=src).stdout == paced
