"""Compile CasADi Functions to shared libraries, cached by the hash of their C source.

The simulator (:mod:`workbench.simulation`) rolls the closed loop out with one CasADi
Function; for speed it is turned into C by :class:`casadi.CodeGenerator`, compiled by
``$CC -O2 -shared -fPIC`` (``gcc`` when ``CC`` is unset) and loaded back with
:func:`casadi.external`. Compiling takes
about half a second, so the library is kept in a cache directory under a name that contains
the SHA-256 of

    the generated C source + the compiler command line + the CasADi version.

An unchanged Function therefore never recompiles (across runs and processes), and any
change of the design, the airframe or the simulation settings that changes the generated
code changes the key. The cache directory is, in this order: the ``cache_dir`` argument,
the environment variable ``WORKBENCH_CACHE``, or ``.workbench_cache/`` in the current
working directory.

Libraries are written to a temporary name and moved into place with :func:`os.replace`,
so concurrent processes (``pytest -n 2``) can build the same key safely: the last one wins
with identical content. A library built elsewhere (a campaign's client ships its bytes to
the workers) is put in place under its key by :func:`install_library`, with no compiler.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import casadi as ca

from ..errors import CodegenError

__all__ = [
    "CACHE_ENV",
    "COMPILER_ENV",
    "DEFAULT_FLAGS",
    "CompiledFunction",
    "build_library",
    "cache_dir",
    "compile_count",
    "compile_function",
    "compile_source",
    "default_compiler",
    "generate_source",
    "install_library",
    "place_library",
    "source_key",
]

#: Environment variable naming the build cache directory.
CACHE_ENV = "WORKBENCH_CACHE"
#: Environment variable naming the C compiler (as make does), e.g. ``CC=clang`` or
#: ``CC="ccache gcc"``; ``gcc`` when it is unset or empty.
COMPILER_ENV = "CC"
#: Optimisation flags handed to the compiler (before ``-shared -fPIC``). No
#: ``-ffast-math``: the simulator relies on IEEE NaN/inf semantics to detect divergence.
DEFAULT_FLAGS: tuple[str, ...] = ("-O2",)

_lock = threading.Lock()
_compiles = 0


def compile_count() -> int:
    """Number of compiler invocations made by this process so far (cache misses)."""
    return _compiles


def cache_dir(path: str | PathLike[str] | None = None) -> Path:
    """The build cache directory (created if missing).

    Parameters
    ----------
    path : path, optional
        Explicit directory. Default: ``$WORKBENCH_CACHE`` if set and non-empty, else
        ``.workbench_cache`` in the current working directory.
    """
    if path is None:
        env = os.environ.get(CACHE_ENV, "").strip()
        path = env if env else Path.cwd() / ".workbench_cache"
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CodegenError(f"cannot create the build cache directory {p}: {exc}") from exc
    return p


_directory = cache_dir  # the parameter of compile_function shadows the name


def default_compiler() -> tuple[str, ...]:
    """The C compiler command: ``$CC`` split as a shell would (``"ccache gcc"`` is two
    words), or ``("gcc",)`` when ``CC`` is unset or empty."""
    words = shlex.split(os.environ.get(COMPILER_ENV, ""))
    return tuple(words) if words else ("gcc",)


def generate_source(function: ca.Function) -> str:
    """The C source of ``function`` (and every Function it calls), as one string.

    The code generator is named after the Function, so the exported symbols are
    ``<name>``, ``<name>_n_in``, ... as :func:`casadi.external` expects.
    """
    cg = ca.CodeGenerator(function.name(), {"with_header": False})
    cg.add(function)
    return cg.dump()


@functools.lru_cache(maxsize=8)
def compiler_version(compiler: str) -> str:
    """``COMPILER -dumpfullversion`` (or ``--version``), for the cache key."""
    for flag in ("-dumpfullversion", "--version"):
        try:
            out = subprocess.run([compiler, flag], check=True, capture_output=True, text=True).stdout.strip()
            if out:
                return out.splitlines()[0]
        except (OSError, subprocess.CalledProcessError):
            continue
    return "unknown"


def source_key(source: str, command: tuple[str, ...]) -> str:
    """SHA-256 (hex) of the C source, the compiler command line, the compiler's version,
    the machine architecture and the CasADi version (a shared cache on a cluster of mixed
    hosts never serves a library built for another)."""
    h = hashlib.sha256()
    h.update(source.encode())
    h.update(b"\0")
    h.update("\0".join(command).encode())
    h.update(b"\0" + compiler_version(command[0]).encode() + b"\0" + platform.machine().encode())
    h.update(b"\0casadi " + ca.__version__.encode())
    return h.hexdigest()


@dataclass(frozen=True)
class CompiledFunction:
    """A compiled, loaded Function and where it came from.

    Attributes
    ----------
    function : casadi.Function
        The :func:`casadi.external` Function (same signature as the source Function).
    key : str
        SHA-256 of the source, compiler command and CasADi version.
    library, source : Path
        The shared library and its C source in the cache directory.
    source_size : int
        Size of the C source in bytes.
    compiled : bool
        True when this call ran the compiler (cache miss), False on a cache hit.
    build_time : float
        Seconds spent in this call (code generation, hashing, compiling if needed, loading).
    """

    function: ca.Function
    key: str
    library: Path
    source: Path
    source_size: int
    compiled: bool
    build_time: float


@contextlib.contextmanager
def _file_lock(path: Path):
    """An exclusive lock on ``path`` (fcntl; a no-op where it is not available), so that
    worker processes sharing a cache build each library once."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def compile_function(
    function: ca.Function,
    *,
    cache_dir: str | PathLike[str] | None = None,
    compiler: str | None = None,
    flags: tuple[str, ...] = DEFAULT_FLAGS,
) -> CompiledFunction:
    """Generate C for ``function``, compile it unless cached, and load it back.

    Parameters
    ----------
    function : casadi.Function
        Any CasADi Function (SX or MX; Functions it calls are generated with it).
    cache_dir : path, optional
        Cache directory (see :func:`cache_dir`).
    compiler : str, optional
        Compiler executable; default :func:`default_compiler` (``$CC``, else ``gcc``). Run
        by :func:`subprocess.run` with an argument list (no shell): ``[compiler, *flags,
        "-shared", "-fPIC", src, "-o", lib, "-lm"]``.
    flags : tuple of str
        Optimisation flags (default ``("-O2",)``).

    Returns
    -------
    CompiledFunction

    Raises
    ------
    CodegenError
        If the compiler is missing or fails (its stderr is in the message), the cache
        cannot be written (read-only, full disk: the message names the directory), or the
        library cannot be loaded.
    """
    t0 = time.perf_counter()
    return compile_source(function.name(), generate_source(function), cache_dir=cache_dir, compiler=compiler,
                          flags=flags, started=t0)


def compile_source(
    name: str,
    src: str,
    *,
    cache_dir: str | PathLike[str] | None = None,
    compiler: str | None = None,
    flags: tuple[str, ...] = DEFAULT_FLAGS,
    started: float | None = None,
) -> CompiledFunction:
    """Compile the C source ``src`` of a Function named ``name`` unless cached, and load it back.

    ``src`` must export what :func:`casadi.external` loads (``<name>``, ``<name>_n_in``,
    ... as CasADi's code generator writes them): :func:`generate_source`, or a source built
    around it (:func:`workbench.simulation.rollout.rollout_source`). The other parameters,
    the return value and the errors are those of :func:`compile_function`; ``started`` is
    the :func:`time.perf_counter` reading that ``build_time`` counts from (default: now).
    """
    t0 = time.perf_counter() if started is None else started
    key, lib, c_file, compiled = build_library(name, src, cache_dir=cache_dir, compiler=compiler, flags=flags)
    try:
        ext = ca.external(name, str(lib))
    except RuntimeError as exc:
        raise CodegenError(f"cannot load the compiled library {lib}: {exc}") from exc
    return CompiledFunction(
        function=ext, key=key, library=lib, source=c_file, source_size=len(src.encode()),
        compiled=compiled, build_time=time.perf_counter() - t0,
    )


def build_library(
    name: str,
    src: str,
    *,
    cache_dir: str | PathLike[str] | None = None,
    compiler: str | None = None,
    flags: tuple[str, ...] = DEFAULT_FLAGS,
) -> tuple[str, Path, Path, bool]:
    """Compile the C source ``src`` to a shared library in the cache unless it is there.

    What :func:`compile_source` does before loading the library with
    :func:`casadi.external`, for a source that is loaded otherwise (by :mod:`ctypes`:
    :mod:`workbench.simulation.lanes`). Returns ``(key, library, source, compiled)``;
    raises :class:`~workbench.errors.CodegenError` as :func:`compile_function` does.
    """
    global _compiles
    words = default_compiler() if compiler is None else (compiler,)
    compiler = " ".join(words)
    exe = shutil.which(words[0])
    if exe is None:
        where = f" (from ${COMPILER_ENV})" if os.environ.get(COMPILER_ENV, "").strip() else ""
        raise CodegenError(f"C compiler {words[0]!r}{where} not found on PATH; install one, set {COMPILER_ENV}, "
                           "or use the 'vm' backend")
    command = (*words, *flags, "-shared", "-fPIC")
    key = source_key(src, command)
    root = _directory(cache_dir)
    stem = f"{name}_{key[:24]}"
    lib = root / f"{stem}.so"
    c_file = root / f"{stem}.c"
    compiled = False
    try:
        with _lock, _file_lock(root / f"{stem}.lock"):  # threads of this process, and other processes
            if not lib.is_file():
                fd, tmp_c = tempfile.mkstemp(prefix=stem, suffix=".c", dir=root)
                with os.fdopen(fd, "w") as fh:
                    fh.write(src)
                tmp_so = tmp_c[:-2] + ".so"
                try:
                    subprocess.run(
                        [exe, *words[1:], *flags, "-shared", "-fPIC", tmp_c, "-o", tmp_so, "-lm"],
                        check=True, capture_output=True, text=True,
                    )
                    os.replace(tmp_c, c_file)
                    os.replace(tmp_so, lib)
                except subprocess.CalledProcessError as exc:
                    raise CodegenError(
                        f"compiling {name} failed ({compiler} exit {exc.returncode}): "
                        f"{(exc.stderr or '').strip()[:2000]}"
                    ) from exc
                finally:
                    Path(tmp_c).unlink(missing_ok=True)
                    Path(tmp_so).unlink(missing_ok=True)
                _compiles += 1
                compiled = True
            elif not c_file.is_file():  # library present, source removed: restore it
                c_file.write_text(src)
    except OSError as exc:  # read-only or full cache, a compiler that cannot be started
        raise CodegenError(f"cannot build {name} in the build cache {root}: {exc.strerror or exc}") from exc
    return key, lib, c_file, compiled


def install_library(name: str, key: str, data: bytes, *, cache_dir: str | PathLike[str] | None = None,
                    source_size: int = 0) -> CompiledFunction:
    """Load a library built elsewhere (e.g. shipped by a campaign's client) from its bytes.

    The bytes are written, unless a file of the same content is already there, to the name
    :func:`compile_function` gives that key (``<name>_<key[:24]>.so`` in the cache
    directory), through a temporary file and :func:`os.replace`; no compiler is run.

    Parameters
    ----------
    name : str
        The Function's name (the library's exported symbol).
    key : str
        The :func:`source_key` of the library, as :class:`CompiledFunction` gave it.
    data : bytes
        The shared library.
    cache_dir : path, optional
        Cache directory (see :func:`cache_dir`).
    source_size : int
        Size of the C source the library was built from (reported only).

    Raises
    ------
    CodegenError
        The library cannot be written (read-only cache, full disk) or loaded (built for
        another machine).
    """
    t0 = time.perf_counter()
    lib = place_library(name, key, data, cache_dir=cache_dir)
    try:
        ext = ca.external(name, str(lib))
    except RuntimeError as exc:
        raise CodegenError(f"cannot load the library {lib} (built for another machine?): {exc}") from exc
    return CompiledFunction(function=ext, key=key, library=lib, source=lib.with_suffix(".c"),
                            source_size=int(source_size), compiled=False, build_time=time.perf_counter() - t0)


def place_library(name: str, key: str, data: bytes, *, cache_dir: str | PathLike[str] | None = None) -> Path:
    """Write a library built elsewhere into the cache under its key (what
    :func:`install_library` does before loading it; for a library loaded by :mod:`ctypes`,
    :mod:`workbench.simulation.lanes`). Returns its path; CodegenError if it cannot be written."""
    root = _directory(cache_dir)
    lib = root / f"{name}_{key[:24]}.so"
    digest = hashlib.sha256(data).digest()
    try:
        with _lock:
            if not (lib.is_file() and hashlib.sha256(lib.read_bytes()).digest() == digest):
                fd, tmp = tempfile.mkstemp(prefix=lib.stem, suffix=".so", dir=root)
                try:
                    with os.fdopen(fd, "wb") as fh:
                        fh.write(data)
                    os.chmod(tmp, 0o755)
                    os.replace(tmp, lib)
                finally:
                    Path(tmp).unlink(missing_ok=True)
    except OSError as exc:
        raise CodegenError(f"cannot write the library of {name} to the build cache {root}: "
                           f"{exc.strerror or exc}") from exc
    return lib
