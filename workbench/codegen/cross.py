"""Cross-compile a generated controller library for a Cortex-M4F and say what it costs there.

:func:`cross_build` compiles the two C files of the library (the guarded API and the
CasADi-generated law) with ``arm-none-eabi-gcc`` for a Cortex-M4 with its single-precision
FPU (FPv4-SP: hardware ``float``, software ``double``), archives ``lib<name>.a`` and reports:

* the code and data size of each object (``arm-none-eabi-size``);
* the worst-case stack of ``<name>_step``, from gcc's own call graph
  (``-fcallgraph-info=su``: one ``.ci`` file per object, each function's frame size from
  ``-fstack-usage``): the maximum over the call paths from ``<name>_step`` of the sum of
  the frames. What the call graph cannot bound is said, never dropped: a dynamic frame, an
  indirect call, a recursion, a call to a function that is neither in the library nor a
  known runtime function. The runtime functions (libm's ``sin``, ``cos``...; libgcc's
  soft-double helpers ``__aeabi_d*``; libc's ``memcpy``) are outside the library, so the
  bound is "N bytes plus libm, plus libgcc, plus libc" with their names. The PIL harness
  (:mod:`workbench.codegen.pil`) measures the whole stack of a run as well;
* the soft-double helpers the library calls (``arm-none-eabi-nm -u``) and the number of call
  sites of each (relocations of the calls, ``arm-none-eabi-objdump -r``): every double
  operation on this FPU is a library call, which the single-precision build removes.

Every tool is run with ``subprocess.run([...])``, no shell.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

from ..errors import CodegenError
from .build import read_manifest

__all__ = [
    "APT_INSTALL",
    "CORTEX_M4F",
    "CrossBuild",
    "StackBound",
    "cross_build",
    "cross_tool",
    "stack_bound",
]

#: Cortex-M4 with FPv4-SP (hardware single precision), hard-float ABI, Thumb-2.
CORTEX_M4F: tuple[str, ...] = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
#: Optimisation of the cross build: the host's (no FMA contraction: the target rounds as the
#: host does; the manifest's own optimisation flags are added after these), each function in
#: its own section so that the linker of a firmware drops what it does not call.
CROSS_OPTIMIZE: tuple[str, ...] = ("-O2", "-ffp-contract=off", "-ffunction-sections", "-fdata-sections")
#: The analysis flags: ``<obj>.su`` (frame sizes) and ``<obj>.ci`` (the call graph with them).
ANALYSIS_FLAGS: tuple[str, ...] = ("-fstack-usage", "-fcallgraph-info=su")
#: The one command that installs the cross compiler and its C library (Debian, Ubuntu).
APT_INSTALL = "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"

#: <math.h> functions (and their float forms): outside the library, in libm.
_LIBM = frozenset(
    f + s
    for f in ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "expm1",
              "log", "log1p", "log10", "log2", "pow", "sqrt", "cbrt", "hypot", "fabs", "floor", "ceil", "fmod",
              "round", "trunc", "fmin", "fmax", "copysign", "erf", "erfc", "sincos")
    for s in ("", "f")
)
_LIBC = frozenset({"memcpy", "memset", "memmove", "memcmp"})
_LIBGCC = re.compile(r"^__(aeabi_|gnu_|aeabi$)")  # __aeabi_dmul, __aeabi_memcpy, __gnu_...
#: Soft-double helpers of the ARM run-time ABI: add, sub, mul, div, compare, convert.
_SOFT_DOUBLE = re.compile(r"^__aeabi_(?!div)(d[a-z0-9]+|[a-z0-9]+2d)$")
_CALL_RELOCS = ("R_ARM_THM_CALL", "R_ARM_THM_JUMP24", "R_ARM_CALL", "R_ARM_JUMP24", "R_ARM_THM_PC22")


def cross_tool(cc: str, tool: str) -> str:
    """The binutils tool ``tool`` (``size``, ``nm``, ``objdump``, ``ar``) beside ``cc``:
    ``arm-none-eabi-gcc`` -> ``arm-none-eabi-size``; a path keeps its directory."""
    path = Path(cc)
    m = re.match(r"^(.*-)(gcc|cc|clang)(-[0-9.]+)?$", path.name)
    prefix = m.group(1) if m else "arm-none-eabi-"
    return str(path.with_name(prefix + tool)) if path.parent != Path(".") else prefix + tool


def require_tool(exe: str, what: str = "the cross compiler", install: str = APT_INSTALL) -> str:
    """``exe`` on PATH (or as a path), else a one-line :class:`CodegenError` naming it and ``install``."""
    found = shutil.which(exe)
    if found is None:
        raise CodegenError(f"{what} {exe!r} is not installed: {install}")
    return found


def _run(cmd: Sequence[str], cwd: Path, what: str) -> str:
    try:
        proc = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True, check=False)
    except FileNotFoundError as exc:
        raise CodegenError(f"{cmd[0]!r} is not installed: {APT_INSTALL}") from exc
    except OSError as exc:
        raise CodegenError(f"cannot run {cmd[0]!r} in {cwd}: {exc.strerror or exc}") from exc
    if proc.returncode != 0:
        raise CodegenError(f"{what} failed in {cwd} (exit {proc.returncode}):\n  {' '.join(cmd)}\n{proc.stderr.strip()}")
    return proc.stdout


# ----------------------------------------------------------------------------- stack analysis
@dataclass(frozen=True)
class StackBound:
    """The worst-case stack of one function from gcc's call graph (``-fcallgraph-info=su``).

    Attributes
    ----------
    function : str
    bytes : int
        Max over the call paths from ``function`` through the library's own functions of the
        sum of their frames (``-fstack-usage``). Exact for those functions when ``bounded``.
    path : tuple of str
        The worst path, ``function`` first.
    external : Mapping[str, tuple of str]
        Functions outside the library called on some path, by where they live: ``libm``,
        ``libgcc`` (soft-float helpers), ``libc``. Their frames are NOT in ``bytes``.
    unknown : tuple of str
        Called functions that are neither in the library nor known runtime functions
        (``__indirect_call`` for a call through a pointer): the bound does not hold.
    dynamic : tuple of str
        The library's functions whose frame is dynamic (``alloca``, a VLA): "(dynamic)"
        unbounded, "(dynamic,bounded)" bounded by gcc.
    recursive : tuple of str
        Functions on a call cycle: the bound does not hold.
    """

    function: str
    bytes: int
    path: tuple[str, ...]
    external: Mapping[str, tuple[str, ...]]
    unknown: tuple[str, ...] = ()
    dynamic: tuple[str, ...] = ()
    recursive: tuple[str, ...] = ()

    @property
    def bounded(self) -> bool:
        """The library's own part is bounded: no unknown callee, no unbounded frame, no cycle."""
        unbounded = [d for d in self.dynamic if not d.endswith("(dynamic,bounded)")]
        return not self.unknown and not unbounded and not self.recursive

    def to_text(self) -> str:
        text = f"{self.bytes} bytes ({' -> '.join(self.path)})"
        for where in ("libm", "libgcc", "libc"):
            names = self.external.get(where, ())
            if names:
                shown = ", ".join(names[:6]) + (f", ... ({len(names)} functions)" if len(names) > 6 else "")
                text += f" plus {where} ({shown})"
        if self.unknown:
            text += f"; NOT BOUNDED: calls unknown functions {', '.join(self.unknown)}"
        if self.dynamic:
            text += f"; dynamic frames: {', '.join(self.dynamic)}"
        if self.recursive:
            text += f"; NOT BOUNDED: recursion through {', '.join(self.recursive)}"
        return text

    def to_dict(self) -> dict[str, Any]:
        return {
            "function": self.function, "bytes": self.bytes, "path": list(self.path), "bounded": self.bounded,
            "external": {k: list(v) for k, v in self.external.items()}, "unknown": list(self.unknown),
            "dynamic": list(self.dynamic), "recursive": list(self.recursive),
            "source": "gcc -fcallgraph-info=su -fstack-usage (static call graph; external frames not included)",
        }


_NODE = re.compile(r'^node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"(.*)\}\s*$')
_EDGE = re.compile(r'^edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"')
_FRAME = re.compile(r"\\n(\d+) bytes \(([a-z,]+)\)")


def _parse_ci(text: str, where: str):
    """(defined {name: (bytes, kind)}, edges [(src, dst)]) of one ``.ci`` file (VCG)."""
    defined: dict[str, tuple[int, str]] = {}
    edges: list[tuple[str, str]] = []
    for line in text.splitlines():
        line = line.strip()
        m = _NODE.match(line)
        if m:
            title, label, rest = m.groups()
            f = _FRAME.search(label)
            if f is not None:
                defined[title] = (int(f.group(1)), f.group(2))
            elif "ellipse" not in rest:
                raise CodegenError(f"{where}: expected a frame size in the node of {title!r} "
                                   f"(compiled with -fstack-usage?), found {label!r}")
            continue
        m = _EDGE.match(line)
        if m:
            edges.append((m.group(1), m.group(2)))
    return defined, edges


def _where_external(name: str) -> str | None:
    if name in _LIBM:
        return "libm"
    if _LIBGCC.match(name):
        return "libgcc"
    if name in _LIBC:
        return "libc"
    return None


def stack_bound(ci_files: Sequence[str | PathLike[str]], function: str) -> StackBound:
    """The worst-case stack of ``function`` from the ``.ci`` files of every object of a library.

    Raises
    ------
    CodegenError
        A file cannot be read or has no frame sizes, or ``function`` is not defined in them.
    """
    defined: dict[str, tuple[int, str]] = {}
    calls: dict[str, set[str]] = {}
    for path in ci_files:
        try:
            text = Path(path).read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            raise CodegenError(f"cannot read the call graph {path}: {exc.strerror or exc}") from exc
        d, e = _parse_ci(text, str(path))
        defined.update(d)
        for src, dst in e:
            calls.setdefault(src, set()).add(dst)
    if function not in defined:
        raise CodegenError(f"{function!r} is not defined in the call graphs {[str(p) for p in ci_files]}")

    external: dict[str, set[str]] = {}
    unknown: set[str] = set()
    dynamic: set[str] = set()
    recursive: set[str] = set()
    memo: dict[str, tuple[int, tuple[str, ...]]] = {}
    on_path: list[str] = []

    def worst(fn: str) -> tuple[int, tuple[str, ...]]:
        if fn in memo:
            return memo[fn]
        if fn in on_path:  # a cycle: every function on it is recursive
            recursive.update(on_path[on_path.index(fn):])
            return 0, (fn,)
        frame, kind = defined[fn]
        if kind != "static":
            dynamic.add(f"{fn} ({kind})")
        on_path.append(fn)
        best: tuple[int, tuple[str, ...]] = (0, ())
        for callee in sorted(calls.get(fn, ())):
            if callee in defined:
                sub = worst(callee)
                if sub[0] > best[0] or not best[1]:
                    best = sub
                continue
            where = _where_external(callee)
            if where is None:
                unknown.add(callee)
            else:
                external.setdefault(where, set()).add(callee)
        on_path.pop()
        memo[fn] = (frame + best[0], (fn, *best[1]))
        return memo[fn]

    total, path = worst(function)
    return StackBound(
        function=function, bytes=total, path=path,
        external={k: tuple(sorted(v)) for k, v in sorted(external.items())},
        unknown=tuple(sorted(unknown)), dynamic=tuple(sorted(dynamic)), recursive=tuple(sorted(recursive)),
    )


# ----------------------------------------------------------------------------- the build
@dataclass(frozen=True)
class CrossBuild:
    """What :func:`cross_build` made and measured.

    Attributes
    ----------
    name : str
    build_dir : Path
    objects : tuple of Path
        The two objects (the API, the law), each with its ``.su`` and ``.ci`` beside it.
    library : Path
        ``lib<name>.a``.
    sizes : Mapping[str, Mapping[str, int]]
        ``{object file name: {"text", "data", "bss"}}`` and ``"total"``, bytes.
    stack : StackBound
        Of ``<name>_step``.
    soft_double : Mapping[str, int]
        Each soft-double helper (``__aeabi_d*`` and the conversions) the library leaves
        undefined, with its number of call sites in the library.
    undefined : Mapping[str, tuple of str]
        Every undefined symbol of the library by where it lives (libm, libgcc, libc, other).
    command : tuple of str
        The compile command of the law (the API's differs only by its file names).
    compiler : str
        ``cc --version``'s first line.
    """

    name: str
    build_dir: Path
    objects: tuple[Path, ...]
    library: Path
    sizes: Mapping[str, Mapping[str, int]]
    stack: StackBound
    soft_double: Mapping[str, int]
    undefined: Mapping[str, tuple[str, ...]]
    command: tuple[str, ...] = field(default=())
    compiler: str = ""

    @property
    def soft_double_calls(self) -> int:
        return int(sum(self.soft_double.values()))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "build_dir": str(self.build_dir), "library": str(self.library),
            "sizes": {k: dict(v) for k, v in self.sizes.items()}, "stack_step": self.stack.to_dict(),
            "soft_double": dict(self.soft_double), "soft_double_calls": self.soft_double_calls,
            "undefined": {k: list(v) for k, v in self.undefined.items()},
            "command": list(self.command), "compiler": self.compiler,
        }

    def to_text(self) -> str:
        tot = self.sizes["total"]
        lines = [
            f"cross build of {self.name} ({self.compiler})",
            f"  code/data   text {tot['text']} B, data {tot['data']} B, bss {tot['bss']} B (lib{self.name}.a)",
            f"  stack       {self.name}_step: {self.stack.to_text()}",
        ]
        if self.soft_double:
            calls = ", ".join(f"{k} {v}" for k, v in sorted(self.soft_double.items(), key=lambda kv: -kv[1]))
            lines.append(f"  soft double {self.soft_double_calls} call sites of {len(self.soft_double)} helpers: {calls}")
        else:
            lines.append("  soft double none (no __aeabi_d* helper is called)")
        return "\n".join(lines)


def parse_size(text: str) -> dict[str, dict[str, int]]:
    """``size -B`` output -> ``{file name: {"text", "data", "bss"}}``."""
    sizes: dict[str, dict[str, int]] = {}
    for line in text.splitlines()[1:]:
        parts = line.split()
        if len(parts) >= 6 and parts[0].isdigit():
            sizes[Path(parts[5]).name] = {"text": int(parts[0]), "data": int(parts[1]), "bss": int(parts[2])}
    return sizes


def call_sites(objdump_r: str) -> dict[str, int]:
    """Call relocations per target symbol in ``objdump -r`` output: the call sites of each."""
    counts: dict[str, int] = {}
    for line in objdump_r.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in _CALL_RELOCS:
            counts[parts[2]] = counts.get(parts[2], 0) + 1
    return counts


def cross_build(
    out_dir: str | PathLike[str],
    *,
    cc: str = "arm-none-eabi-gcc",
    cpu_flags: Sequence[str] = CORTEX_M4F,
    build_dir: str | PathLike[str] | None = None,
) -> CrossBuild:
    """Compile the generated library in ``out_dir`` for a Cortex-M4F; sizes, stack, soft double.

    Parameters
    ----------
    out_dir : path
        A directory written by :func:`~workbench.codegen.generate_c`.
    cc : str
        The cross compiler; ``size``, ``nm``, ``objdump`` and ``ar`` of the same prefix are used.
    cpu_flags : sequence of str
        The target (default :data:`CORTEX_M4F`).
    build_dir : path, optional
        Where the objects go (default ``out_dir/cross``).

    Raises
    ------
    CodegenError
        No generated controller in ``out_dir``; the cross compiler is missing (one line with
        the apt command); a compile fails (its stderr).
    """
    out = Path(out_dir).resolve()
    desc = read_manifest(out)
    require_tool(cc)
    tools = {t: cross_tool(cc, t) for t in ("size", "nm", "objdump", "ar")}
    for t, exe in tools.items():
        require_tool(exe, what=f"the cross {t}")
    name, files, flags = desc["name"], desc["files"], desc["flags"]
    bdir = (out / "cross") if build_dir is None else Path(build_dir).resolve()
    try:
        bdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CodegenError(f"cannot create the build directory {bdir}: {exc.strerror or exc}") from exc

    optimize = [*CROSS_OPTIMIZE, *(f for f in flags["optimize"] if f not in CROSS_OPTIMIZE)]
    base = [cc, *cpu_flags, *flags["std"], *optimize, *ANALYSIS_FLAGS, f"-I{out}"]
    objects, command = [], ()
    for role, extra in (("source", ()), ("law_source", flags.get("law_extra", ()))):
        src = out / files[role]
        obj = bdir / (Path(files[role]).stem + ".o")
        cmd = [*base, *extra, "-c", str(src), "-o", obj.name]
        _run(cmd, bdir, f"cross compilation of {src.name}")
        objects.append(obj)
        command = tuple(cmd)
    lib = bdir / desc["libraries"]["static"]
    lib.unlink(missing_ok=True)
    _run([tools["ar"], "rcs", lib.name, *(o.name for o in objects)], bdir, "ar")

    sizes = parse_size(_run([tools["size"], "-B", *(o.name for o in objects)], bdir, "size"))
    sizes["total"] = {k: sum(sizes[o.name][k] for o in objects) for k in ("text", "data", "bss")}

    cis = [o.with_suffix(".ci") for o in objects]
    missing = [str(c) for c in cis if not c.is_file()]
    if missing:
        raise CodegenError(f"{cc} wrote no call graph {missing}: expected gcc >= 10 (-fcallgraph-info)")
    stack = stack_bound(cis, f"{name}_step")

    undefined_all = sorted({s for s in _run([tools["nm"], "-u", *(o.name for o in objects)], bdir, "nm").split()
                            if not s.endswith(":") and s != "U"})
    own = set()
    for o in objects:
        for line in _run([tools["nm"], "--defined-only", o.name], bdir, "nm").splitlines():
            parts = line.split()
            if len(parts) == 3:
                own.add(parts[2])
    undefined_ext = [s for s in undefined_all if s not in own]
    groups: dict[str, list[str]] = {}
    for s in undefined_ext:
        groups.setdefault(_where_external(s) or "other", []).append(s)
    sites = call_sites(_run([tools["objdump"], "-r", *(o.name for o in objects)], bdir, "objdump"))
    soft = {s: sites.get(s, 0) for s in undefined_ext if _SOFT_DOUBLE.match(s)}
    version = _run([cc, "--version"], bdir, f"{cc} --version").splitlines()[0].strip()
    return CrossBuild(
        name=name, build_dir=bdir, objects=tuple(objects), library=lib, sizes=sizes, stack=stack,
        soft_double=dict(sorted(soft.items())), undefined={k: tuple(v) for k, v in sorted(groups.items())},
        command=command, compiler=version,
    )
