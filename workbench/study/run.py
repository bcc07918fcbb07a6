"""Running a study: build, verify and simulate each design; a failure is an entry, never a stop.

In a notebook a :class:`StudyResult` and its :class:`StudyEntry` objects show as one line
each, the result as a table per design (``_repr_html_``), and
:meth:`StudyResult.to_dataframe` gives one row per design with its metrics.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from html import escape
from os import PathLike
from pathlib import Path

from ..design.build import Design, load_design
from ..errors import SimulationError
from ..notebook import html_table
from ..simulation.closed_loop import ClosedLoop
from ..simulation.metrics import Metrics, compute_metrics
from ..simulation.result import SimResult
from ..simulation.rollout import BACKENDS
from ..simulation.scenario import Scenario
from ..verification.checks import Verification, verify
from .loading import Study

__all__ = [
    "Progress",
    "StudyEntry",
    "StudyResult",
    "run_design",
    "run_study",
]


# ----------------------------------------------------------------------------- results
def _cell(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else "-" if v is None or isinstance(v, float) else str(v)


@dataclass(frozen=True, eq=False, repr=False)
class StudyEntry:
    """One design of a study: what was built, checked and simulated, or why not.

    Attributes
    ----------
    index : int
    name : str
    path : Path
    design : Design or None
        None when the design failed to build.
    verification : Verification or None
    result : SimResult or None
        None when the design or its simulator failed to build.
    metrics : Metrics or None
    published_rms : float or None
        The published RMS (Table 2) for this design, if the study gives one.
    error : str or None
        Why the entry has no result (the exception type and message).
    error_stage : {"design", "simulate", None}
    notes : tuple of str
        Non-fatal problems (e.g. the verifier raised).
    timing : dict
        Seconds per stage.
    """

    index: int
    name: str
    path: Path
    design: Design | None = None
    verification: Verification | None = None
    result: SimResult | None = None
    metrics: Metrics | None = None
    published_rms: float | None = None
    error: str | None = None
    error_stage: str | None = None
    notes: tuple[str, ...] = ()
    timing: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """A result exists (it may still have diverged)."""
        return self.result is not None

    @property
    def diverged(self) -> bool:
        return self.result is not None and self.result.diverged

    @property
    def status(self) -> str:
        """``ok``, ``diverged at t s``, or ``FAILED (stage): the error's first line``."""
        if self.error:
            return f"FAILED ({self.error_stage}): {self.error.splitlines()[0][:80]}"
        if self.diverged:
            return f"diverged at {self.result.divergence_time:.3f} s"
        return "ok"

    def __repr__(self) -> str:
        parts = [f"{self.index}", repr(self.name)]
        if self.metrics is not None:
            parts.append(f"rms={self.metrics.rms_position_error:.4g} m")
        if self.verification is not None:
            parts.append("verified" if self.verification.passed else "verification FAILED")
        parts.append(self.status)
        return f"StudyEntry({', '.join(parts)})"

    def row(self) -> dict:
        """One row of the comparison table (plain data)."""
        m = self.metrics
        return {
            "design": self.name,
            "published_rms": self.published_rms,
            "rms": None if m is None else m.rms_position_error,
            "rms_window": None if m is None else m.rms_position_error_window,
            "max_error": None if m is None else m.max_position_error,
            "verified": None if self.verification is None else self.verification.passed,
            "diverged": None if self.result is None else self.result.diverged,
            "divergence_time": None if self.result is None else self.result.divergence_time,
            "divergence_reason": None if self.result is None else self.result.divergence_reason,
            "error": self.error,
        }


@dataclass(frozen=True, eq=False, repr=False)
class StudyResult:
    """All entries of a run study, in the study's order."""

    study: Study
    entries: tuple[StudyEntry, ...]
    timing: dict = field(default_factory=dict)

    def __iter__(self) -> Iterator[StudyEntry]:
        return iter(self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def entry(self, name: str) -> StudyEntry:
        """The entry of design ``name`` (KeyError if absent)."""
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(name)

    def table(self) -> list[dict]:
        """The comparison table: one :meth:`StudyEntry.row` per design."""
        return [e.row() for e in self.entries]

    def to_text(self) -> str:
        """The comparison table as fixed-width text."""
        head = f"{'design':<24}{'Table 2':>9}{'RMS':>9}{'RMS win':>9}{'max':>9}  status"
        lines = [head]

        def f(v):
            return f"{v:9.3f}" if isinstance(v, float) and math.isfinite(v) else f"{'-':>9}"

        for e in self.entries:
            r = e.row()
            lines.append(f"{e.name:<24}{f(r['published_rms'])}{f(r['rms'])}{f(r['rms_window'])}"
                         f"{f(r['max_error'])}  {e.status}")
        return "\n".join(lines)

    def _counts(self) -> str:
        failed = sum(e.error is not None for e in self.entries)
        diverged = sum(e.diverged for e in self.entries)
        ok = len(self.entries) - failed - diverged
        return f"{len(self.entries)} designs: {ok} ok, {diverged} diverged, {failed} failed"

    def __repr__(self) -> str:
        return f"StudyResult({self.study.name!r}, {self._counts()})"

    def _repr_html_(self) -> str:
        """The comparison table: one row per design (Table 2's RMS beside the run's)."""
        head = ("design", "Table 2 [m]", "RMS [m]", "RMS window [m]", "max [m]", "verified", "status")
        rows = [
            (e.name, r["published_rms"], r["rms"], r["rms_window"], r["max_error"], r["verified"], e.status)
            for e, r in ((e, e.row()) for e in self.entries)
        ]
        return html_table(head, [[_cell(c) for c in r] for r in rows],
                          title=f"Study <b>{escape(self.study.name)}</b>: {escape(self._counts())}")

    def to_dataframe(self):
        """One row per design (index ``design``), in the study's order.

        Returns
        -------
        pandas.DataFrame
            Columns ``published_rms [m]`` (Table 2, NaN if the study gives none),
            ``verified``, ``status``, ``error``, then the metrics of
            :meth:`workbench.simulation.Metrics.flat` (``rms_position_error [m]``, ...; NaN
            for a design that has no result).
        """
        # pandas is needed only here (see workbench.simulation.SimResult.to_dataframe)
        import pandas as pd

        rows = []
        for e in self.entries:
            row = {
                "published_rms [m]": math.nan if e.published_rms is None else e.published_rms,
                "verified": None if e.verification is None else e.verification.passed,
                "status": e.status,
                "error": e.error,
            }
            rows.append(row | ({} if e.metrics is None else e.metrics.flat()))
        return pd.DataFrame(rows, index=pd.Index([e.name for e in self.entries], name="design"))

    def to_dict(self) -> dict:
        """Study settings, the table, and per design its verification and metrics."""
        return {
            "study": self.study.name,
            "source": self.study.source,
            "scenario": self.study.scenario.settings(),
            "window_start": self.study.window_start,
            "table": self.table(),
            "designs": [
                {
                    "name": e.name,
                    "path": str(e.path),
                    "error": e.error,
                    "error_stage": e.error_stage,
                    "notes": list(e.notes),
                    "verification": None if e.verification is None else e.verification.to_dict(),
                    "metrics": None if e.metrics is None else e.metrics.to_dict(),
                    "timing": e.timing,
                }
                for e in self.entries
            ],
        }


Progress = Callable[[int, int, str, str], None]


def _describe(exc: BaseException) -> str:
    msg = str(exc).strip() or "(no message)"
    return f"{type(exc).__name__}: {msg}"


def run_design(
    study: Study,
    index: int,
    *,
    scenario: Scenario | None = None,
    plant=None,
    backend: str = "compiled",
    chunk: int | None = None,
    cache_dir: str | PathLike[str] | None = None,
    verify_design: bool = True,
    notes: tuple[str, ...] = (),
    progress: Callable[[str], None] | None = None,
) -> StudyEntry:
    """Build, verify and simulate design ``index`` of a study: one :class:`StudyEntry`.

    The one per-design step of :func:`run_study` and of a campaign's re-run of one sample
    (:func:`workbench.campaign.rerun_sample`). A design that fails to build, or whose
    simulator fails to build, is an entry with ``error`` set, never an exception.

    Parameters
    ----------
    study : Study
    index : int
        Position of the design in ``study.design_paths``.
    scenario : Scenario, optional
        Default: the study's.
    plant : array, optional
        The plant numbers of a perturbed airframe (a campaign sample): the design then runs
        in a parametric closed loop (:func:`workbench.simulation.plant_parameters`).
    backend, chunk, cache_dir
        Passed to :meth:`workbench.simulation.ClosedLoop.run` (default chunk: the study's).
    verify_design : bool
        Run :func:`workbench.verification.verify` on the design.
    notes : tuple of str
        Stated in the entry.
    progress : callable, optional
        ``progress(stage)`` with stage ``"design"``, ``"verify"`` or ``"simulate"``.
    """
    path, name = study.design_paths[index], study.design_names[index]
    scenario = study.scenario if scenario is None else scenario
    chunk = study.spec.simulation.chunk if chunk is None else chunk
    published = study.published.get(name) if plant is None else None
    tell = progress or (lambda stage: None)
    timing: dict[str, float] = {}
    notes = list(notes)
    tell("design")
    t0 = time.perf_counter()
    try:
        design = load_design(path, airframe=study.airframe)
    except Exception as exc:  # noqa: BLE001 - a failing design is reported, not fatal
        return StudyEntry(index, name, path, published_rms=published, error=_describe(exc), error_stage="design",
                          notes=tuple(notes), timing={"design": time.perf_counter() - t0})
    timing["design"] = time.perf_counter() - t0
    verification = None
    if verify_design:
        tell("verify")
        t0 = time.perf_counter()
        try:
            verification = verify(design, study.scenario)  # the loop the study runs: its plant settings and sensors
        except Exception as exc:  # noqa: BLE001
            notes.append(f"verify failed: {_describe(exc)}")
        timing["verify"] = time.perf_counter() - t0
    tell("simulate")
    t0 = time.perf_counter()
    try:
        loop = ClosedLoop.for_scenario(design, scenario, airframe=study.airframe, parametric=plant is not None)
        result = loop.run(scenario, backend=backend, chunk=chunk, cache_dir=cache_dir, design_name=design.name,
                          plant=plant)
        metrics = compute_metrics(result, window_start=study.window_start)
    except Exception as exc:  # noqa: BLE001
        return StudyEntry(index, name, path, design=design, verification=verification, published_rms=published,
                          error=_describe(exc), error_stage="simulate", notes=tuple(notes),
                          timing=timing | {"simulate": time.perf_counter() - t0})
    timing["simulate"] = time.perf_counter() - t0
    return StudyEntry(index, name, path, design=design, verification=verification, result=result, metrics=metrics,
                      published_rms=published, notes=tuple(notes), timing=timing)


def run_study(
    study: Study,
    *,
    progress: Progress | None = None,
    backend: str | None = None,
    cache_dir: str | PathLike[str] | None = None,
    verify_designs: bool = True,
) -> StudyResult:
    """Build, verify and simulate every design of a study.

    Parameters
    ----------
    study : Study
        From :func:`load_study`.
    progress : callable, optional
        Called as ``progress(index, total, design_name, stage)`` with ``stage`` one of
        ``"design"``, ``"verify"``, ``"simulate"``, ``"done"``, ``"failed"``.
    backend : {"compiled", "vm", "python"}, optional
        Overrides the study's ``simulation.backend``.
    cache_dir : path, optional
        Build cache of the compiled backend.
    verify_designs : bool
        Run :func:`workbench.verification.verify` on each design (default True).

    Returns
    -------
    StudyResult
        One entry per design, in order. A design that fails to build, or whose simulator
        fails to build, has ``error`` set; a diverging run has a result with
        ``diverged = True``. Only ``KeyboardInterrupt``-like exceptions propagate.
    """
    backend = backend or study.spec.simulation.backend
    if backend not in BACKENDS:
        raise SimulationError(f"backend: expected one of {', '.join(BACKENDS)}, found {backend!r}")
    total = len(study.design_paths)
    entries = []
    t_all = time.perf_counter()
    for i, name in enumerate(study.design_names):
        tell = None if progress is None else (lambda stage, i=i, name=name: progress(i, total, name, stage))
        entry = run_design(study, i, backend=backend, cache_dir=cache_dir, verify_design=verify_designs,
                           progress=tell)
        entries.append(entry)
        if progress is not None:
            progress(i, total, name, "failed" if entry.error is not None else "done")
    return StudyResult(study=study, entries=tuple(entries), timing={"total": time.perf_counter() - t_all})
