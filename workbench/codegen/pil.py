"""Processor-in-the-loop: the generated C on an emulated Cortex-M4F, equal to the host controller.

:func:`run_pil` generates the C library of a design, records the inputs its controller saw
in a host study run and the host controller's outputs on them
(:func:`~workbench.codegen.vectors.record_vectors`), cross-compiles the library
(:func:`~workbench.codegen.cross.cross_build`), links it into the bare-metal harness
(:mod:`workbench.codegen.harness`), runs it on QEMU's ``mps2-an386`` board (Cortex-M4 with
FPv4-SP) under semihosting, and compares the target's commands, states and statuses with
the host's sample by sample (:func:`compare_outputs`). :class:`PilReport` says whether they
are equal, by how much they differ, and what the controller costs on the target (code size,
stack, instructions per step, soft-double calls); docs/embedded.md describes the flow.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CodegenError
from .cross import cross_build, require_tool
from .emit import attach_precision, generate_c
from .harness import (
    BOARD, ICOUNT_SHIFT, INPUT, OUTPUT, QEMU, QEMU_INSTALL, TICKS, Instructions, analyse_ticks, build_harness,
    read_ticks, run_qemu,
)
from .precision import measure_precision
from .vectors import TestVectors, read_outputs, record_vectors

__all__ = [
    "DOUBLE_TOLERANCE",
    "Comparison",
    "PilReport",
    "Tolerance",
    "compare_outputs",
    "run_pil",
    "stated_bound",
]

#: Pass criterion of a double build: |target - host| <= atol + rtol |host|, every output.
DOUBLE_TOLERANCE: tuple[float, float] = (1e-9, 1e-9)


# ----------------------------------------------------------------------------- comparison
@dataclass(frozen=True)
class Tolerance:
    """The pass criterion of a comparison.

    Each command passes where ``|d| <= atol + rtol |host|``, or, when ``u_bound`` is given,
    ``|d| <= u_bound[command]`` (the per-command bound that the single-precision build states);
    each state passes on ``atol + rtol |host|`` when ``judge_state`` (not in single precision:
    no bound on the states is stated, their error is reported only). ``source`` says where
    the numbers come from.
    """

    atol: float
    rtol: float
    u_bound: tuple[float, ...] | None = None
    judge_state: bool = True
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"atol": self.atol, "rtol": self.rtol, "u_bound": None if self.u_bound is None else list(self.u_bound),
                "judge_state": self.judge_state, "source": self.source}

    def to_text(self) -> str:
        u = (f"|du| <= {', '.join(f'{b:.2g}' for b in self.u_bound)} rad per command" if self.u_bound is not None
             else f"{self.atol:g} + {self.rtol:g} |host|")
        x = f", states {self.atol:g} + {self.rtol:g} |host|" if self.judge_state and self.u_bound is not None else (
            "" if self.judge_state else ", states reported, not judged")
        return u + x + (f" ({self.source})" if self.source else "")


@dataclass(frozen=True)
class Comparison:
    """Target versus host, sample by sample.

    ``max_du`` is the largest |u_target - u_host| of each command over the samples where both
    statuses are OK; ``max_dstate`` the largest |x_target - x_host| of the state after each
    step; ``worst_excess`` the largest error over its tolerance (<= 1 passes) over what is
    judged; ``bit_identical`` the fraction of the compared values equal to the last bit.
    """

    equal: bool
    n_samples: int
    tolerance: Tolerance
    max_du: Mapping[str, float]
    max_dstate: float
    worst_state: str
    worst_excess: float
    status_equal: bool
    status_mismatches: int
    first_mismatch: int | None
    reason: str = ""
    bit_identical: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"equal": self.equal, "n_samples": self.n_samples, "tolerance": self.tolerance.to_dict(),
                "max_du": dict(self.max_du), "max_dstate": self.max_dstate, "worst_state": self.worst_state,
                "worst_excess": self.worst_excess, "status_equal": self.status_equal,
                "status_mismatches": self.status_mismatches, "first_mismatch": self.first_mismatch,
                "reason": self.reason, "bit_identical": self.bit_identical}


def compare_outputs(vectors: TestVectors, u: np.ndarray, state: np.ndarray, status: np.ndarray, *,
                    tolerance: Tolerance, u_names: Sequence[str] | None = None,
                    state_names: Sequence[str] | None = None) -> Comparison:
    """Compare a harness's outputs (:func:`~workbench.codegen.vectors.read_outputs`) with the
    host controller's in ``vectors``, sample by sample.

    Equal: the same status every sample; where it is OK, every command within the tolerance
    (NaN on one side only is an infinite error); the state after every step within it (when
    judged). The target's state after step k is compared with the host's ``state[k + 1]``.
    """
    n = vectors.n_samples
    hu, hx, hs = vectors.u, vectors.state[1:], vectors.status
    if u.shape != hu.shape or state.shape != hx.shape or status.shape != hs.shape:
        raise CodegenError(f"expected outputs of {n} samples ({hu.shape[1]} commands, {hx.shape[1]} states), found "
                           f"u {u.shape}, state {state.shape}, status {status.shape}")
    tol = tolerance
    u_names = list(u_names or [f"u{i}" for i in range(hu.shape[1])])
    state_names = list(state_names or [f"x{i}" for i in range(hx.shape[1])])
    bad = status != hs
    ok = (~bad) & (hs == 0)
    tu, hu_ok = u[ok], hu[ok]
    du = np.abs(tu - hu_ok)
    du = np.where(np.isnan(tu) & np.isnan(hu_ok), 0.0, np.where(np.isnan(du), np.inf, du))
    dx = np.abs(state - hx)
    dx = np.where(np.isnan(state) & np.isnan(hx), 0.0, np.where(np.isnan(dx), np.inf, dx))
    if tol.u_bound is not None:
        bound = np.broadcast_to(np.asarray(tol.u_bound, dtype=float), du.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            ex_u = np.where(du == 0.0, 0.0, du / bound)
    else:
        ex_u = du / (tol.atol + tol.rtol * np.abs(np.nan_to_num(hu_ok)))
    if tol.judge_state:
        ex_x = dx / (tol.atol + tol.rtol * np.abs(np.nan_to_num(hx)))
    else:
        ex_x = np.zeros_like(dx)
    worst = float(max(np.max(ex_u, initial=0.0), np.max(ex_x, initial=0.0)))
    rows = bad | np.any(ex_x > 1.0, axis=1)
    rows[np.flatnonzero(ok)] |= np.any(ex_u > 1.0, axis=1)
    equal = not rows.any()
    first = int(np.flatnonzero(rows)[0]) if rows.any() else None
    reason = "" if equal else "; ".join(filter(None, [
        f"{int(bad.sum())} statuses differ" if bad.any() else "",
        f"a command or state differs by {worst:.3g} times its tolerance" if worst > 1.0 else "",
    ])) + f" (first at sample {first})"
    same = int(np.sum(tu == hu_ok)) + int(np.sum(state == hx))
    total = int(tu.size + state.size)
    j = int(np.argmax(np.max(dx, axis=0))) if dx.size else 0
    return Comparison(
        equal=equal, n_samples=n, tolerance=tol,
        max_du={name: float(np.max(du[:, i], initial=0.0)) for i, name in enumerate(u_names)},
        max_dstate=float(np.max(dx, initial=0.0)), worst_state=state_names[j], worst_excess=worst,
        status_equal=not bad.any(), status_mismatches=int(bad.sum()), first_mismatch=first, reason=reason,
        bit_identical=same / total if total else 1.0,
    )


# ----------------------------------------------------------------------------- report
@dataclass(frozen=True)
class PilReport:
    """One processor-in-the-loop run (:func:`run_pil`)."""

    design: str
    name: str
    precision: str
    real: str
    comparison: Comparison
    library_size: Mapping[str, int]
    elf_size: Mapping[str, int]
    stack: Mapping[str, Any]
    stack_measured: Mapping[str, int]
    instructions: Instructions
    soft_double: Mapping[str, int]
    qemu_command: tuple[str, ...]
    wall_time: Mapping[str, float]
    board: Mapping[str, Any]
    compiler: str
    out_dir: Path
    source: str = ""

    @property
    def equal(self) -> bool:
        return self.comparison.equal

    def to_dict(self) -> dict[str, Any]:
        return {
            "design": self.design, "name": self.name, "precision": self.precision, "real": self.real,
            "equal": self.equal, "comparison": self.comparison.to_dict(),
            "size": {"library": dict(self.library_size), "elf": dict(self.elf_size)},
            "stack": {"step_static": dict(self.stack), "measured": dict(self.stack_measured)},
            "instructions_per_step": self.instructions.to_dict(), "soft_double": dict(self.soft_double),
            "soft_double_calls": int(sum(self.soft_double.values())), "qemu_command": list(self.qemu_command),
            "wall_time_s": dict(self.wall_time), "board": dict(self.board), "compiler": self.compiler,
            "out_dir": str(self.out_dir), "source": self.source,
        }

    def to_text(self) -> str:
        c = self.comparison
        verdict = "EQUAL" if c.equal else f"NOT EQUAL: {c.reason}"
        st = self.stack
        plus = "".join(f" plus {k} ({', '.join(v)})" for k, v in st["external"].items() if v)
        unb = "" if st["bounded"] else f" NOT BOUNDED (unknown {st['unknown']}, dynamic {st['dynamic']}, recursive {st['recursive']})"
        lib, elf = self.library_size, self.elf_size
        soft = (", ".join(f"{k} {v}" for k, v in sorted(self.soft_double.items(), key=lambda kv: -kv[1]))
                or "none")
        du = ", ".join(f"{k} {v:.3g}" for k, v in c.max_du.items())
        return "\n".join([
            f"PIL {self.design} ({self.precision}, {self.real}) on QEMU {self.board['machine']} ({self.board['cpu']}): {verdict}",
            f"  samples        {c.n_samples} (tolerance {c.tolerance.to_text()}; worst {c.worst_excess:.3g} of it)",
            f"  max |du|       {du} rad",
            f"  max |dstate|   {c.max_dstate:.3g} ({c.worst_state}); statuses {'equal' if c.status_equal else f'{c.status_mismatches} differ'}; "
            f"{100 * c.bit_identical:.1f} % of the values identical to the last bit",
            f"  library size   text {lib['text']} B, data {lib['data']} B, bss {lib['bss']} B",
            f"  ELF size       text {elf['text']} B, data {elf['data']} B, bss {elf['bss']} B (harness, newlib-nano, libm)",
            f"  stack of step  {st['bytes']} B worst case from the call graph ({' -> '.join(st['path'])}){plus}{unb}",
            f"  stack measured {self.stack_measured['high_water']} B high-water below the step's caller over the run "
            f"(libm and libgcc included)",
            f"  per step       {self.instructions.to_text()}",
            f"  soft double    {int(sum(self.soft_double.values()))} call sites: {soft}",
            f"  qemu           {' '.join(self.qemu_command)}",
            f"  wall time      qemu {self.wall_time['qemu']:.2f} s, total {self.wall_time['total']:.2f} s",
        ])

    def to_markdown(self) -> str:
        return f"# Processor-in-the-loop: {self.design}\n\n```\n{self.to_text()}\n```\n\nSource: {self.source}\n"

    def write(self, out_dir: str | PathLike[str] | None = None) -> tuple[Path, Path]:
        """Write ``pil_report.md`` and ``pil_report.json`` into ``out_dir`` (default: the run's)."""
        out = Path(self.out_dir if out_dir is None else out_dir)
        md, js = out / "pil_report.md", out / "pil_report.json"
        try:
            md.write_text(self.to_markdown(), encoding="utf-8")
            js.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n", encoding="utf-8")
        except OSError as exc:
            raise CodegenError(f"cannot write the PIL report into {out}: {exc.strerror or exc}") from exc
        return md, js


def stated_bound(desc: Mapping[str, Any]) -> tuple[float, ...] | None:
    """The per-command bound a single-precision library states, or None.

    The hook of the single-precision build: :func:`~workbench.codegen.emit.attach_precision`
    writes the measured :class:`~workbench.codegen.precision.PrecisionReport` into the
    manifest as ``precision_error``; its ``bound`` is ``{command: rad}``.
    """
    err = desc.get("precision_error")
    bound = err.get("bound") if isinstance(err, Mapping) else None
    if not isinstance(bound, Mapping):
        return None
    return tuple(float(bound[name]) for name in desc["u_names"])


def _tolerance(desc: Mapping[str, Any], precision: str, tolerance) -> Tolerance:
    """``tolerance`` if given (a number for both atol and rtol, or a pair); else a double build
    :data:`DOUBLE_TOLERANCE`, a single build the per-command bound its manifest states."""
    judge_state = precision == "double"
    if tolerance is not None:
        atol, rtol = (tolerance, tolerance) if np.isscalar(tolerance) else tolerance
        return Tolerance(float(atol), float(rtol), judge_state=judge_state, source="given")
    if precision == "double":
        return Tolerance(*DOUBLE_TOLERANCE, source="double: the same IEEE arithmetic; only libm may differ in the last bits")
    bound = stated_bound(desc)
    if bound is None:
        raise CodegenError("no tolerance for a single-precision build: its manifest states no precision_error bound "
                           "(workbench.codegen.emit.attach_precision); pass tolerance=")
    return Tolerance(0.0, 0.0, u_bound=bound, judge_state=False,
                     source=f"the bound the single-precision library states ({desc['precision_error'].get('scenario', '')})")


def run_pil(design, scenario, out_dir: str | PathLike[str], *, precision: str = "double",
            n_samples: int | None = None, tolerance=None, cc: str = "arm-none-eabi-gcc", qemu: str = QEMU,
            icount_shift: int = ICOUNT_SHIFT, timeout: float = 600.0, vectors: TestVectors | None = None,
            cache_dir=None) -> PilReport:
    """Run the generated C of ``design`` on the emulated Cortex-M4F against the host controller.

    Parameters
    ----------
    design : Design
    scenario : Scenario
        The host run whose controller inputs are replayed (e.g. a study's, shortened with
        ``dataclasses.replace(scenario, duration=2.0)``).
    out_dir : path
        ``c/`` (the generated library), ``c/cross/`` (its objects), ``pil/`` (the harness,
        ELF, the input, output and ticks files), ``pil_report.md`` and ``pil_report.json``.
    precision : {"double", "single"}
        Of the generated library (:func:`~workbench.codegen.generate_c`).
    n_samples : int, optional
        The first samples of the run only.
    tolerance : float or (atol, rtol), optional
        Default: :data:`DOUBLE_TOLERANCE` in double; in single, the per-command bound the
        library states (:func:`stated_bound`): measured here first, when its manifest has
        none, by :func:`~workbench.codegen.precision.measure_precision` on the replayed
        inputs of ``scenario`` (no closed loop) and attached to the generated README and
        manifest. A single build's states are reported, not judged (no bound is stated).
    vectors : TestVectors, optional
        Recorded ones (then ``scenario`` and ``n_samples`` are not used).

    Raises
    ------
    CodegenError
        A tool is missing (one line with its apt command), a build fails, the harness ends
        with a non-zero code (its message), QEMU hangs past ``timeout``.
    """
    t_start = time.perf_counter()
    require_tool(cc)
    require_tool(qemu, what="the emulator", install=QEMU_INSTALL)
    out = Path(out_dir).resolve()
    gen_dir, hdir = out / "c", out / "pil"
    res = generate_c(design, gen_dir, precision=precision)  # refuses another precision
    desc = res.description
    real = desc.get("real", "double")
    if precision == "single" and tolerance is None and stated_bound(desc) is None:
        measured = measure_precision(design, scenario, closed_loop=False, n_samples=n_samples, cache_dir=cache_dir,
                                     label=f"replayed inputs of the PIL scenario ({getattr(scenario, 'duration', '?')} s)")
        res = attach_precision(res, measured)
        desc = res.description
    tol = _tolerance(desc, precision, tolerance)
    if vectors is None:
        vectors = record_vectors(design, scenario, n_samples=n_samples, cache_dir=cache_dir,
                                 source=f"{design.name} in its scenario ({getattr(scenario, 'duration', '?')} s)")
    cross = cross_build(gen_dir, cc=cc)
    harness = build_harness(gen_dir, cross, hdir, cc=cc)
    vectors.write_inputs(hdir / INPUT)
    for stale in (OUTPUT, TICKS):
        (hdir / stale).unlink(missing_ok=True)
    run = run_qemu(harness.elf, cwd=hdir, qemu=qemu, icount_shift=icount_shift, timeout=timeout)
    if run.returncode != 0:
        raise CodegenError(f"the PIL harness ended with exit code {run.returncode}: "
                           f"{(run.stderr.strip() or run.stdout.strip() or 'no message')}")
    u, x, status = read_outputs(hdir / OUTPUT, desc["n_u"], desc["n_state"])
    ticks = read_ticks(hdir / TICKS, vectors.n_samples)
    comparison = compare_outputs(vectors, u, x, status, tolerance=tol, u_names=desc["u_names"],
                                 state_names=desc["state_names"])
    report = PilReport(
        design=design.name, name=desc["name"], precision=precision, real=real, comparison=comparison,
        library_size=dict(cross.sizes["total"]), elf_size=dict(harness.sizes), stack=cross.stack.to_dict(),
        stack_measured={"high_water": ticks.stack_high_water, "painted": ticks.stack_painted},
        instructions=analyse_ticks(ticks, icount_shift), soft_double=dict(cross.soft_double),
        qemu_command=run.command, wall_time={"qemu": run.wall_time, "total": time.perf_counter() - t_start},
        board=dict(BOARD), compiler=cross.compiler, out_dir=out, source=vectors.source,
    )
    report.write(out)
    return report
