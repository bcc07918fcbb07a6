"""Compile a generated controller library with ``$CC`` (default gcc; ``subprocess.run([...])``, no shell)."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

from ..errors import CodegenError
from ..simulation.build_cache import default_compiler
from .emit import STRICT_FLAGS

__all__ = ["CFLAGS", "LAW_CFLAGS", "build_c", "read_manifest"]

#: Flags of every C file: ISO C99, the strict warnings of :data:`~workbench.codegen.emit.STRICT_FLAGS`
#: as errors, position independent. No FMA contraction (already the default of gcc in ISO
#: mode; explicit for other targets), so the C rounds exactly as the CasADi Function does.
CFLAGS: tuple[str, ...] = (*STRICT_FLAGS, "-O2", "-ffp-contract=off", "-fPIC")
#: Added for the CasADi-generated file only: none since :mod:`workbench.codegen.law` cleans it
#: (kept so that callers passing it keep working).
LAW_CFLAGS: tuple[str, ...] = ()


def read_manifest(out_dir: str | PathLike[str]) -> dict:
    """The description ``generate_c`` wrote as ``<name>.json`` in ``out_dir``."""
    out = Path(out_dir)
    found = sorted(p for p in out.glob("*.json") if p.is_file())
    for path in found:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and data.get("files", {}).get("manifest") == path.name:
            return data
    raise CodegenError(f"no generated controller in {out}: expected the <name>.json that generate_c writes")


def _run(cmd: list[str], cwd: Path) -> None:
    try:
        subprocess.run(cmd, cwd=cwd, check=True, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise CodegenError(f"compiler {cmd[0]!r} not found: install it, set CC, or pass compiler=") from exc
    except OSError as exc:  # e.g. a read-only or full output directory
        raise CodegenError(f"cannot run {cmd[0]!r} in {cwd}: {exc.strerror or exc}") from exc
    except subprocess.CalledProcessError as exc:
        raise CodegenError(
            f"compilation failed in {cwd} (exit {exc.returncode}):\n  {' '.join(cmd)}\n{exc.stderr.strip()}"
        ) from exc


def build_c(
    out_dir: str | PathLike[str], *, compiler: str | None = None, extra_flags: Sequence[str] = ()
) -> Path:
    """Compile the generated library in ``out_dir`` into ``out_dir/lib<name>.so``.

    ``gcc`` with :data:`CFLAGS` (ISO C99, strict warnings as errors, ``-O2
    -ffp-contract=off -fPIC``) per file, then ``-shared``.

    Parameters
    ----------
    out_dir : path
        A directory written by :func:`~workbench.codegen.generate_c`.
    compiler : str, optional
        The C compiler executable; default ``$CC`` split into words (e.g. ``"ccache gcc"``),
        else ``gcc`` (:func:`workbench.simulation.build_cache.default_compiler`).
    extra_flags : sequence of str
        Appended to every compile and the link (e.g. sanitizer flags).

    Returns
    -------
    Path
        The shared library.

    Raises
    ------
    CodegenError
        No generated controller in ``out_dir``, no compiler, or the compiler failed (the
        message holds its stderr).
    """
    out = Path(out_dir).resolve()
    desc = read_manifest(out)
    files, libs = desc["files"], desc["libraries"]
    cc = list(default_compiler()) if compiler is None else [compiler]
    extra = [str(f) for f in extra_flags]
    objects = []
    for role, flags in (("source", ()), ("law_source", LAW_CFLAGS)):
        src = files[role]
        obj = Path(src).with_suffix(".o").name
        _run([*cc, *CFLAGS, *flags, *extra, "-c", src, "-o", obj], out)
        objects.append(obj)
    lib = out / libs["shared"]
    _run([*cc, "-shared", *CFLAGS, *extra, "-o", lib.name, *objects, "-lm"], out)
    return lib
