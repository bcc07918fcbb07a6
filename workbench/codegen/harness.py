"""The bare-metal PIL harness of a generated controller, and QEMU to run it.

:func:`build_harness` renders ``templates/pil`` for one generated library (``pil_startup.c``:
the vector table, a Reset_Handler that enables the FPU, copies ``.data``, zeroes ``.bss``
and calls ``main``; ``pil_link.ld``: the memory map of QEMU's ``mps2-an386``;
``pil_harness.c``: ``main``, which reads the test vectors from a host file, steps the
controller over them and writes its outputs) and links it with the cross-built
``lib<name>.a``, newlib-nano, librdimon (semihosting) and libm. :func:`run_qemu` runs the
ELF; the harness's exit code is QEMU's exit status.

The board (QEMU ``hw/arm/mps2.c``, AN385/AN386 map): 4 MB ZBT SSRAM1 at ``0x00000000``
(code, the vector table), 4 MB ZBT SSRAM2/3 at ``0x20000000`` (data, heap, stack), a 25 MHz
system clock that drives SysTick (CLKSOURCE = processor clock).

Instructions per step: QEMU is run with ``-icount shift=N``: virtual time advances exactly
``2**N`` ns per executed instruction, so SysTick (25 MHz, 40 ns a tick) counts
``ticks = instructions * 2**N / 40``; the harness reads SysTick around each
``<name>_step`` call and :func:`instructions_from_ticks` converts back. The conversion is
checked in every run on a loop of known length (``subs``/``bne``, 2 instructions a turn):
:func:`analyse_ticks` reports the count only when the calibration agrees, else "not
measured". They are instructions, not cycles: QEMU models no pipeline, no wait states, no
cache, no bus.

Every tool is run with ``subprocess.run([...])``, no shell, and QEMU under a timeout.
"""

from __future__ import annotations

import struct
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from ..errors import CodegenError
from .build import read_manifest
from .cross import CORTEX_M4F, CrossBuild, _run, cross_tool, parse_size, require_tool
from .vectors import read_file_header

__all__ = [
    "BOARD",
    "EXIT",
    "Harness",
    "Instructions",
    "QemuRun",
    "Ticks",
    "analyse_ticks",
    "build_harness",
    "instructions_from_ticks",
    "qemu_command",
    "read_ticks",
    "render_harness",
    "run_qemu",
]

_TEMPLATES = Path(__file__).with_name("templates") / "pil"

#: QEMU's mps2-an386 as the harness uses it (QEMU hw/arm/mps2.c).
BOARD: Mapping[str, Any] = {
    "machine": "mps2-an386",
    "cpu": "Cortex-M4F",
    "cpu_hz": 25_000_000,  # SYSCLK_FRQ of mps2.c: SysTick's processor clock
    "rom_origin": 0x00000000, "rom_size": 0x400000,  # ZBT SSRAM1
    "ram_origin": 0x20000000, "ram_size": 0x400000,  # ZBT SSRAM2/3
    "stack_size": 0x10000,  # 64 kB
}
#: Exit codes of the harness (the host sees them as QEMU's exit status).
EXIT: Mapping[str, int] = {"ok": 0, "io": 2, "fault": 3, "data_init": 4}
#: Samples per block: the harness reads a block, steps through it, writes its outputs.
BLOCK = 64
#: Loop counts of the calibration (after three empty measurements): twice each.
CALIBRATION_LOOPS: tuple[int, ...] = (1000, 1000, 101000, 101000)
#: QEMU -icount shift: 2**6 = 64 ns per instruction, 1.6 SysTick ticks per instruction.
ICOUNT_SHIFT = 6
#: The files of a harness run, relative to QEMU's working directory (the harness directory).
INPUT, OUTPUT, TICKS, ELF = "pil_in.bin", "pil_out.bin", "pil_ticks.bin", "pil_app.elf"
QEMU = "qemu-system-arm"
QEMU_INSTALL = "apt-get install qemu-system-arm"
_TICKS_MAGIC = 0x4B544257
_UNMEASURED = 0xFFFFFFFF
_LINK = ("-nostartfiles", "--specs=nano.specs", "--specs=rdimon.specs", "-Wl,--gc-sections")


# ----------------------------------------------------------------------------- harness
def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(_TEMPLATES)), undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False,
    )


def render_harness(desc: Mapping[str, Any], harness_dir: str | PathLike[str]) -> dict[str, Path]:
    """Write ``pil_startup.c``, ``pil_harness.c`` and ``pil_link.ld`` for the library ``desc``."""
    hdir = Path(harness_dir)
    hdir.mkdir(parents=True, exist_ok=True)
    ctx = {
        "d": desc, "real": desc.get("real", "double"), "board": BOARD, "exit": EXIT, "block": BLOCK,
        "calibration": list(CALIBRATION_LOOPS),
    }
    env = _environment()
    files = {"startup": hdir / "pil_startup.c", "harness": hdir / "pil_harness.c", "linker": hdir / "pil_link.ld"}
    templates = {"startup": "startup.c.j2", "harness": "harness.c.j2", "linker": "link.ld.j2"}
    try:
        for role, path in files.items():
            path.write_text(env.get_template(templates[role]).render(**ctx), encoding="utf-8")
    except OSError as exc:
        raise CodegenError(f"cannot write the PIL harness into {hdir}: {exc.strerror or exc}") from exc
    except jinja2.TemplateError as exc:
        raise CodegenError(f"PIL template {getattr(exc, 'name', '?')} failed to render: {exc}") from exc
    return files


@dataclass(frozen=True)
class Harness:
    """The linked PIL application: ``elf``, its directory, sizes (``size -B``) and link command."""

    elf: Path
    directory: Path
    sizes: Mapping[str, int]
    command: tuple[str, ...]


def build_harness(gen_dir: str | PathLike[str], cross: CrossBuild, harness_dir: str | PathLike[str], *,
                  cc: str = "arm-none-eabi-gcc", cpu_flags: Sequence[str] = CORTEX_M4F) -> Harness:
    """Render, compile and link the harness around ``cross.library`` into ``harness_dir/pil_app.elf``.

    The harness compiles under the library's own warning flags (the manifest's) as errors;
    it is linked with newlib-nano and librdimon (semihosting: the host's files), libm.
    """
    gen = Path(gen_dir).resolve()
    desc = read_manifest(gen)
    hdir = Path(harness_dir).resolve()
    files = render_harness(desc, hdir)
    flags = [*cpu_flags, *desc["flags"]["std"], "-O2", "-ffp-contract=off", "-ffunction-sections", "-fdata-sections"]
    objects = []
    for role in ("startup", "harness"):
        obj = files[role].with_suffix(".o").name
        _run([cc, *flags, f"-I{gen}", "-c", files[role].name, "-o", obj], hdir, f"compilation of {files[role].name}")
        objects.append(obj)
    link = [cc, *cpu_flags, *_LINK, "-T", files["linker"].name, f"-Wl,-Map={ELF[:-4]}.map", "-o", ELF,
            *objects, str(cross.library), "-lm"]
    _run(link, hdir, "link of the PIL harness")
    sizes = parse_size(_run([cross_tool(cc, "size"), "-B", ELF], hdir, "size"))[ELF]
    return Harness(elf=hdir / ELF, directory=hdir, sizes=sizes, command=tuple(link))


# ----------------------------------------------------------------------------- qemu
def qemu_command(elf: str | PathLike[str], args: Sequence[str] = (INPUT, OUTPUT, TICKS), *, qemu: str = QEMU,
                 icount_shift: int | None = ICOUNT_SHIFT) -> list[str]:
    """The QEMU command line of a harness run: no display, no monitor, no serial port (nothing
    waits on a terminal), semihosting on the host's files, deterministic instruction counting."""
    cmd = [qemu, "-M", BOARD["machine"], "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native"]
    if icount_shift is not None:
        cmd += ["-icount", f"shift={int(icount_shift)}"]
    cmd += ["-kernel", str(elf)]
    if args:
        cmd += ["-append", " ".join(args)]
    return cmd


@dataclass(frozen=True)
class QemuRun:
    """One QEMU run: its exit status (the harness's exit code), output, command, wall time (s)."""

    returncode: int
    stdout: str
    stderr: str
    command: tuple[str, ...]
    wall_time: float


def run_qemu(elf: str | PathLike[str], args: Sequence[str] = (INPUT, OUTPUT, TICKS), *, cwd=None, qemu: str = QEMU,
             icount_shift: int | None = ICOUNT_SHIFT, timeout: float = 600.0) -> QemuRun:
    """Run ``elf`` on QEMU in ``cwd`` (default: the ELF's directory); the file names in ``args``
    are relative to it (QEMU splits -append at spaces). Never raises on a non-zero exit.

    Raises
    ------
    CodegenError
        QEMU is not installed, or did not end within ``timeout`` seconds (it is killed).
    """
    require_tool(qemu, what="the emulator", install=QEMU_INSTALL)
    elf = Path(elf).resolve()
    if any(" " in a for a in args):
        raise CodegenError(f"the harness's file names must not contain spaces (QEMU splits -append at them): {list(args)}")
    cwd = elf.parent if cwd is None else Path(cwd)
    cmd = qemu_command(elf.name if elf.parent == cwd.resolve() else elf, args, qemu=qemu, icount_shift=icount_shift)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                              check=False)
    except subprocess.TimeoutExpired as exc:
        raise CodegenError(f"QEMU did not end within {timeout:g} s (killed): {' '.join(cmd)}") from exc
    except OSError as exc:
        raise CodegenError(f"cannot run {qemu!r} in {cwd}: {exc.strerror or exc}") from exc
    return QemuRun(proc.returncode, proc.stdout, proc.stderr, tuple(cmd), time.perf_counter() - t0)


# ----------------------------------------------------------------------------- ticks
@dataclass(frozen=True)
class Ticks:
    """The harness's ticks file: calibration records, SysTick ticks of each step, stack use."""

    calibration: tuple[tuple[int | None, int], ...]  # (loop count or None for an empty measurement, ticks)
    steps: np.ndarray  # uint32 ticks per step, _UNMEASURED where SysTick wrapped
    stack_high_water: int  # bytes below the caller of <name>_step, over the whole run
    stack_painted: int  # bytes of the painted region (the high-water mark cannot exceed it)


def read_ticks(path: str | PathLike[str], n_samples: int) -> Ticks:
    """Read the ticks file a harness wrote (layout: ``templates/pil/harness.c.j2``)."""
    path = Path(path)
    data, (magic, version, n, n_cal, _reload) = read_file_header(path, "ticks")
    expected = 20 + 8 * n_cal + 4 * n + 8
    if magic != _TICKS_MAGIC or version != 1 or n != n_samples or len(data) != expected:
        raise CodegenError(f"{path}: expected a ticks file (magic {_TICKS_MAGIC:#x}, version 1, {n_samples} samples, "
                           f"{expected} bytes), found ({magic:#x}, {version}, {n} samples, {len(data)} bytes)")
    cal = np.frombuffer(data, dtype="<u4", count=2 * n_cal, offset=20).reshape(n_cal, 2)
    steps = np.frombuffer(data, dtype="<u4", count=n, offset=20 + 8 * n_cal).copy()
    high, painted = struct.unpack("<2I", data[-8:])
    calibration = tuple((None if int(a) == _UNMEASURED else int(a), int(b)) for a, b in cal)
    return Ticks(calibration=calibration, steps=steps, stack_high_water=int(high), stack_painted=int(painted))


def instructions_from_ticks(ticks, icount_shift: int = ICOUNT_SHIFT, cpu_hz: float = BOARD["cpu_hz"]):
    """SysTick ticks -> instructions under ``-icount shift=N``: ``ticks * (1e9 / cpu_hz) / 2**N``
    (a tick is 40 ns at 25 MHz, an instruction 2**N ns of virtual time)."""
    return np.asarray(ticks, dtype=float) * (1e9 / cpu_hz) / float(2**icount_shift)


@dataclass(frozen=True)
class Instructions:
    """Instructions per ``<name>_step`` call (QEMU -icount, not cycles), or why not measured.

    ``min``, ``median``, ``max`` exclude the measurement's own overhead (the empty
    measurement's count, subtracted); ``calibration`` states the check of the conversion:
    the loop's expected and measured instruction difference.
    """

    measured: bool
    reason: str = ""
    min: float | None = None
    median: float | None = None
    max: float | None = None
    n: int = 0
    overhead: float | None = None
    resolution: float | None = None
    calibration: Mapping[str, Any] = field(default_factory=dict)
    unit: str = "instructions (QEMU -icount, not cycles)"

    def to_text(self) -> str:
        if not self.measured:
            return f"not measured ({self.reason})"
        return (f"min {self.min:.0f}, median {self.median:.0f}, max {self.max:.0f} {self.unit} over {self.n} steps "
                f"(+-{self.resolution:.1f}; calibration loop: {self.calibration['expected']} expected, "
                f"{self.calibration['measured']:.1f} measured)")

    def to_dict(self) -> dict[str, Any]:
        return {"measured": self.measured, "reason": self.reason, "min": self.min, "median": self.median,
                "max": self.max, "n": self.n, "overhead": self.overhead, "resolution": self.resolution,
                "calibration": dict(self.calibration), "unit": self.unit}


def analyse_ticks(ticks: Ticks, icount_shift: int | None) -> Instructions:
    """Instructions per step from the ticks, if the calibration loop confirms the conversion."""
    if icount_shift is None:
        return Instructions(False, "QEMU ran without -icount: its time is the host's, not an instruction count")
    empty = [t for loops, t in ticks.calibration if loops is None]
    loops = sorted({loops for loops, _ in ticks.calibration if loops is not None})
    if not empty or len(loops) < 2 or any(t == _UNMEASURED for _, t in ticks.calibration):
        return Instructions(False, "no complete calibration in the ticks file")
    per = {n: [t for m, t in ticks.calibration if m == n] for n in loops}
    lo, hi = loops[0], loops[-1]
    expected = 2 * (hi - lo)  # subs + bne per turn; the call and the reads cancel
    measured = float(instructions_from_ticks(np.median(per[hi]) - np.median(per[lo]), icount_shift))
    resolution = float(instructions_from_ticks(1, icount_shift))  # one tick
    repeat = max(max(v) - min(v) for v in [*per.values(), empty])
    calib = {"loops": [lo, hi], "expected": expected, "measured": measured, "ticks": {str(k): v for k, v in per.items()},
             "empty_ticks": empty, "repeat_spread_ticks": int(repeat), "formula": f"ticks * 40 ns / 2^{icount_shift} ns"}
    if abs(measured - expected) > 2 * resolution + 1e-6 * expected or repeat > 1:
        return Instructions(False, f"the calibration loop disagrees: {expected} instructions expected, "
                            f"{measured:.1f} measured from SysTick (spread {repeat} ticks)", calibration=calib)
    steps = ticks.steps
    if steps.size == 0:
        return Instructions(False, "no step was run", calibration=calib)
    if np.any(steps == _UNMEASURED):
        return Instructions(False, f"SysTick wrapped during {int(np.sum(steps == _UNMEASURED))} steps",
                            calibration=calib)
    overhead = float(instructions_from_ticks(np.median(empty), icount_shift))
    ins = instructions_from_ticks(steps, icount_shift) - overhead
    return Instructions(True, min=float(ins.min()), median=float(np.median(ins)), max=float(ins.max()),
                        n=int(steps.size), overhead=overhead, resolution=resolution, calibration=calib)
