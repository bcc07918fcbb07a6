"""Pinned results of the demo study (``make demo``), and the one shared run of it.

``make demo`` runs ``workbench compare designs/jiang2019/study.yaml``: the study of Sec. 4
of Jiang, Lin & Song (2019) (eight designs, 30 s at 1 ms, Eq. (37) uncertainty, the Sec. 4
wind with seed 0, flapping). :func:`demo_study` runs the same study once per test process
(``workbench.study.run_study``, compiled backend, the code path of ``workbench compare``)
and every test that needs it reuses that run.

``tests/data/pinned/jiang2019_study.yaml`` holds its metrics: per design every column of
the report's tables and of ``metrics.csv`` (every field of ``workbench.metrics.Metrics``,
the per-axis and per-channel tuples entry by entry, the verification verdict, the published
Table 2 value), with how it was produced, why it is trusted, and a tolerance per column.

Regenerate (a reviewed decision: the diff of the file shows every number that moved)::

    .venv/bin/python -m tests.pinned            # writes tests/data/pinned/jiang2019_study.yaml
    .venv/bin/python -m tests.pinned --check    # compares only, exit 1 on a mismatch

Tolerances are measured, not guessed: the generator re-runs the study with the wind
samples multiplied by (1 + k * 2^-52), k = +-1, +-2, +-4 (rounding-level perturbations,
like a different libm or FMA contraction on another machine would make) and records, per
design and column, the largest relative change. A column whose change is below 1e-9 gets
the default rtol 1e-6 (a thousand times that); a column that moves more is *chaotic* (the
first-order output ISM, whose boundary-layer yaw loop has discrete loop gain 1e4 at
Ts = 1 ms, docs/paper-notes.md, "Facts that tests can rely on") and gets 10 times its
measured change, with that measurement written beside it.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import functools
import math
import platform
import subprocess
import sys
import tempfile
from dataclasses import fields
from importlib import metadata
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "designs" / "jiang2019" / "study.yaml"
PINNED = ROOT / "tests" / "data" / "pinned" / "jiang2019_study.yaml"

DEFAULT_RTOL = 1e-6
#: Absolute floor, for columns whose value is 0 (saturation fractions) or near it.
DEFAULT_ATOL = 1e-12
#: Relative change under rounding-level perturbations above which a column is chaotic.
CHAOTIC_THRESHOLD = 1e-9
#: Chaotic columns get this many times their measured change.
CHAOTIC_FACTOR = 10.0
#: Wind perturbations of the tolerance measurement: factor (1 + k eps), eps = 2^-52.
PERTURBATIONS = (1, -1, 2, -2, 4, -4)

TRUST = [
    "tests/test_study.py::test_paper_study_runs: the ranking Theorem 2 predicts (output ISM below "
    "the projection ISM on the same PP gains), every design but BSDO survives, BSDO diverges at "
    "7.74 s (controller T_m <= 0.05 m g) after the velocity jump of Eq. (39) at t = 7 s",
    "tests/test_oracles.py: the closed loop against a plain-numpy plant oracle written from the "
    "paper's equations (Eqs. 1-11, 37, 38)",
    "tests/reference/sympy_helicopter.py: the feedback linearization (Sec. 2.1) re-derived in sympy, "
    "used by tests/test_linearization.py",
    "tests/test_designs.py, tests/test_synthesis.py: the design files reproduce the gains printed "
    "in Sec. 4.1 (PP poles, the H-infinity gain, Eq. (27) manifolds)",
    "tests/test_pinned.py::test_constant_asymmetric_wind_offset: the steady offset of PP under a "
    "constant [4, -2] m/s wind equals the prediction of the linear error system (29) with its B_d",
    "Table 2 of the paper is pinned beside each design (published_rms) for comparison only: the "
    "literal model gives PP, PP+ISM and H-inf+ISM 2-4 times below it (docs/paper-notes.md, "
    "'Where the paper is silent'); the report shows both",
]


# ----------------------------------------------------------------------------- the run
@functools.cache
def demo_study(cache_dir: str | None = None):
    """The demo study run once per process (the first caller's ``cache_dir`` wins)."""
    from workbench.study import load_study, run_study

    if cache_dir is None:
        cache_dir = tempfile.mkdtemp(prefix="workbench_pinned_")
    return run_study(load_study(STUDY), cache_dir=cache_dir)


#: Metrics fields not pinned, with the reason.
NOT_PINNED = {
    "actuation_detail": "a sentence that prints pinned numbers (high_frequency_power, total_variation) to 3 "
                        "digits: exact text would fail on the chaotic first-order output ISM within its tolerance",
}
#: Tuple fields of Metrics and their lengths.
TUPLES = {"rms_position_error_axes": 3, "rms_control": 4, "chattering": 4, "saturation_fraction": 4,
          "rms_rate": 4, "total_variation": 4, "at_amplitude_limit": 4, "at_rate_limit": 4,
          "high_frequency_power": 4, "high_frequency_cutoff": 4}


def columns(entry) -> dict:
    """Every pinned column of one study entry, flat (tuples as ``name[i]``)."""
    m = entry.metrics
    out: dict = {}
    if m is not None:
        for f in fields(m):
            if f.name == "design" or f.name in NOT_PINNED:
                continue
            v = getattr(m, f.name)
            if isinstance(v, tuple):
                for i, x in enumerate(v):
                    out[f"{f.name}[{i}]"] = float(x)
            elif isinstance(v, float):
                out[f.name] = v
            else:
                out[f.name] = v  # int, bool, str or None
    out["verified"] = None if entry.verification is None else bool(entry.verification.passed)
    out["published_rms"] = entry.published_rms
    out["error"] = entry.error
    return out


def metric_columns() -> list[str]:
    """The names :func:`columns` produces for a full Metrics (the file must have them all)."""
    from workbench.simulation import Metrics

    names = []
    for f in fields(Metrics):
        if f.name == "design" or f.name in NOT_PINNED:
            continue
        n = TUPLES.get(f.name)
        names += [f"{f.name}[{i}]" for i in range(n)] if n else [f.name]
    return names + ["verified", "published_rms", "error"]


def _is_real(v) -> bool:
    return isinstance(v, float) and not isinstance(v, bool)


# ----------------------------------------------------------------------------- comparison
def tolerance(pinned: dict, design: str, column: str) -> tuple[float, float]:
    """(rtol, atol) of one column: the default, or the design's measured override."""
    over = pinned["tolerances"].get("chaotic", {}).get(design, {}).get(column)
    if over is not None:
        return float(over["rtol"]), DEFAULT_ATOL
    return float(pinned["tolerances"]["default"]["rtol"]), float(pinned["tolerances"]["default"]["atol"])


def compare(result, pinned: dict) -> list[str]:
    """Every difference between a study run and the pinned file, one line each."""
    bad = []
    names = [e.name for e in result]
    if names != list(pinned["designs"]):
        bad.append(f"designs: run has {names}, pinned {list(pinned['designs'])}")
    for e in result:
        want = pinned["designs"].get(e.name)
        if want is None:
            continue
        got = columns(e)
        for col in sorted(set(got) | set(want)):
            if col not in got or col not in want:
                bad.append(f"{e.name}.{col}: only in {'run' if col in got else 'pinned file'}")
                continue
            g, w = got[col], want[col]
            if _is_real(g) and isinstance(w, (int, float)) and not isinstance(w, bool):
                w = float(w)
                if math.isnan(g) and math.isnan(w):
                    continue
                rtol, atol = tolerance(pinned, e.name, col)
                if not abs(g - w) <= atol + rtol * abs(w):
                    rel = abs(g - w) / abs(w) if w else math.inf
                    bad.append(f"{e.name}.{col}: run {g!r}, pinned {w!r} (relative {rel:.2e} > rtol {rtol:g})")
            elif g != w or type(g) is not type(w):
                bad.append(f"{e.name}.{col}: run {g!r}, pinned {w!r} (exact)")
    return bad


def load_pinned(path: Path = PINNED) -> dict:
    return yaml.safe_load(path.read_text())


# ----------------------------------------------------------------------------- generation
def _measure_spread(cache_dir: str, base) -> dict:
    """Largest relative change of every real column under rounding-level wind perturbations."""
    from workbench.simulation import disturbances as D
    from workbench.study import load_study, run_study

    base_cols = {e.name: columns(e) for e in base}
    spread = {name: {c: 0.0 for c, v in cols.items() if _is_real(v)} for name, cols in base_cols.items()}
    original = D.WindModel.samples
    try:
        for k in PERTURBATIONS:
            factor = 1.0 + k * np.finfo(float).eps

            def samples(self, n_steps, h, seed, _f=factor):
                return original(self, n_steps, h, seed) * _f

            D.WindModel.samples = samples
            run = run_study(load_study(STUDY), cache_dir=cache_dir)
            for e in run:
                for c, v in columns(e).items():
                    w = base_cols[e.name].get(c)
                    if c in spread[e.name] and _is_real(v) and math.isfinite(w) and w != 0:
                        spread[e.name][c] = max(spread[e.name][c], abs(v - w) / abs(w))
    finally:
        D.WindModel.samples = original
    return spread


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "workbench", "designs", "models"],
                               cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        return out.stdout.strip() + (" (with uncommitted changes in workbench/, designs/ or models/)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _gcc() -> str:
    try:
        return subprocess.run(["gcc", "--version"], capture_output=True, text=True, check=True).stdout.splitlines()[0]
    except (OSError, subprocess.CalledProcessError, IndexError):
        return "unknown"


def generate(path: Path = PINNED) -> dict:
    """Run the study (and the perturbed runs of the tolerance measurement); write the file."""
    import casadi

    cache_dir = tempfile.mkdtemp(prefix="workbench_pinned_")
    from workbench.study import load_study, run_study

    base = run_study(load_study(STUDY), cache_dir=cache_dir)
    spread = _measure_spread(cache_dir, base)
    chaotic: dict = {}
    for name, cols in spread.items():
        for c, s in cols.items():
            if s > CHAOTIC_THRESHOLD:
                chaotic.setdefault(name, {})[c] = {
                    "rtol": float(f"{CHAOTIC_FACTOR * s:.2g}"),
                    "measured_relative_change": float(f"{s:.3g}"),
                }
    quiet = max((s for name, cols in spread.items() if name not in chaotic for s in cols.values()), default=0.0)
    w = load_study(STUDY).spec.scenario.wind
    doc = {
        "study": "designs/jiang2019/study.yaml",
        "produced_by": {
            "command": ".venv/bin/python -m tests.pinned",
            "function": "tests.pinned.generate: workbench.study.run_study(load_study('designs/jiang2019/study.yaml')), "
                        "compiled backend: the run of `make demo` (`workbench compare designs/jiang2019/study.yaml`), "
                        "whose metrics.csv and report tables show these columns",
            "wind_seed": w.seed,
            "wind_discretisation": w.discretisation,
            "uncertainty": "paper (Delta printed after Eq. 37)",
            "workbench_version": metadata.version("workbench"),
            "git_commit": _git_commit(),
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d"),
            "platform": f"{platform.system()} {platform.machine()}, Python {platform.python_version()}, "
                        f"numpy {np.__version__}, casadi {casadi.__version__}, {_gcc()}",
        },
        "trusted_because": TRUST,
        "tolerances": {
            "default": {
                "rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL,
                "reason": "the run is deterministic (seeded wind, fixed-step RK4) and bit-identical on one machine; "
                          "rounding-level perturbations of the wind (factor 1 + k 2^-52, k = +-1, +-2, +-4) move "
                          f"no column of the non-chaotic designs by more than {quiet:.1e} relative, so rtol 1e-6 "
                          "leaves room for libm / compiler (FMA) differences across machines and still catches "
                          "any change of the model, the controller or the metrics; atol 1e-12 for zero columns "
                          "(saturation fractions: the paper's airframe has no actuator limits)",
            },
            "exact": "integers (samples), booleans (diverged, verified), strings (divergence_reason, error) and "
                     "None compare exactly; NaN equals NaN (BSDO has no sample in the t >= 10 s window); "
                     "divergence_time is a real and compares with the default rtol (it is a sample time k Ts)",
            "chaotic": chaotic,
            "chaotic_reason": "columns that rounding-level perturbations move by more than "
                              f"{CHAOTIC_THRESHOLD:g} relative (measured_relative_change, the largest over the "
                              f"{len(PERTURBATIONS)} perturbed runs): rtol = {CHAOTIC_FACTOR:g} x that change. These "
                              "are the first-order output ISM's: its boundary-layer yaw loop has discrete loop gain "
                              "rho Ts / eps = 1e4 >> 2 at Ts = 1 ms (docs/paper-notes.md, 'Facts that tests can rely "
                              "on'), so its pedal chatter is chaotic and every number it feeds is only reproducible "
                              "to that spread",
        },
        "designs": {e.name: columns(e) for e in base},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    header = ("# Pinned metrics of the demo study (make demo). Generated by `.venv/bin/python -m tests.pinned`;\n"
              "# do not edit by hand: regenerate, and review the diff (every moved number is a decision).\n"
              "# Checked by tests/test_pinned.py. Provenance, trust and tolerances below.\n")
    path.write_text(header + yaml.safe_dump(doc, sort_keys=False, width=110, allow_unicode=False))
    return doc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.pinned", description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare a fresh run with the file; do not write")
    ap.add_argument("--output", type=Path, default=PINNED)
    args = ap.parse_args(argv)
    if args.check:
        bad = compare(demo_study(), load_pinned(args.output))
        print("\n".join(bad) if bad else f"{args.output.name}: every column matches")
        return 1 if bad else 0
    doc = generate(args.output)
    n = sum(len(v) for v in doc["designs"].values())
    print(f"wrote {args.output} ({len(doc['designs'])} designs, {n} values; "
          f"chaotic columns: {sum(len(v) for v in doc['tolerances']['chaotic'].values())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
