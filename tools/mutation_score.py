"""Mutation score of the core modules, measured with mutmut 3 (``make mutation``).

The one list of what ``make mutation`` measures is ``only_mutate`` in ``[tool.mutmut]`` of
pyproject.toml (mutmut generates mutants for those files only); a module is named by its
file stem (``make mutation MODULES="metrics disturbances"``). FUNCTIONS below restricts a
file to some of its functions (mutmut 3 only mutates code inside functions; its mutant ids
are ``<dotted module>.x_<function>__mutmut_N`` for a function and ``<dotted
module>.xǁ<Class>ǁ<method>__mutmut_N`` for a method). When the package layout changes,
only ``only_mutate`` (and a path key of FUNCTIONS) changes.

Commands (run from the project root)::

    python tools/mutation_score.py patterns [NAME ...]   # mutant-id patterns for `mutmut run`
    python tools/mutation_score.py report [NAME ...]     # the per-module table from mutants/

``report`` reads mutmut's result files (``mutants/<source file>.meta``, JSON with an exit
code per mutant id) and prints, per module: killed / total, the score in %, the other
outcomes, and the ids of the surviving mutants. The score counts killed, timed-out and
segfaulted mutants as detected, and is taken over the mutants that were run (total minus
"not checked"; a module with unchecked mutants is reported as partly measured).
Exit status: 0, or 2 for an unknown module name or missing results.
"""

from __future__ import annotations

import fnmatch
import json
import sys
import time
import tomllib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Files of ``only_mutate`` of which only some functions are measured: ``f`` for a function,
#: ``Class.method`` or ``Class.*`` for methods (none since the campaign's sampling has a
#: module of its own, workbench/campaign/sampling.py).
FUNCTIONS: dict[str, tuple[str, ...]] = {}


@dataclass(frozen=True)
class Module:
    """One measured file; ``functions`` empty means every function of it."""

    name: str
    file: str
    functions: tuple[str, ...] = ()


def load_modules(pyproject: Path = ROOT / "pyproject.toml") -> tuple[Module, ...]:
    """The modules of ``[tool.mutmut] only_mutate`` (the one list), named by file stem."""
    cfg = tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["mutmut"]
    mods = []
    for f in cfg["only_mutate"]:
        if not f.endswith(".py"):
            raise SystemExit(f"only_mutate: expected .py files, found {f!r}")
        mods.append(Module(Path(f).stem, f, FUNCTIONS.get(f, ())))
    return tuple(mods)


#: mutmut 3's exit codes of a mutant's test run (mutmut/stats.py ``status_by_exit_code``).
STATUS = {
    1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests", 2: "interrupted",
    None: "not checked", 34: "skipped", 36: "timeout", 24: "timeout", -24: "timeout",
    152: "timeout", 255: "timeout", 37: "type check", -11: "segfault", -9: "segfault",
}
DETECTED = ("killed", "timeout", "segfault")


def dotted(file: str) -> str:
    """``workbench/simulation/run.py`` -> ``workbench.simulation.run``."""
    p = Path(file).with_suffix("")
    parts = p.parts[:-1] if p.name == "__init__" else p.parts
    return ".".join(parts)


def patterns(module: Module) -> list[str]:
    """The ``mutmut run`` patterns (fnmatch on mutant ids) of one module."""
    base = dotted(module.file)
    if not module.functions:
        return [f"{base}.*"]
    out = []
    for f in module.functions:
        if "." in f:
            cls, meth = f.split(".", 1)
            out.append(f"{base}.x\u01c1{cls}\u01c1{meth}__mutmut_*")
        else:
            out.append(f"{base}.x_{f}__mutmut_*")
    return out


def select(names: list[str]) -> list[Module]:
    modules = load_modules()
    if not names:
        return list(modules)
    by_name = {m.name: m for m in modules}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        print(f"unknown module(s) {', '.join(unknown)}; known: {', '.join(by_name)}", file=sys.stderr)
        raise SystemExit(2)
    return [by_name[n] for n in names]


def results(module: Module, mutants_dir: Path) -> dict[str, int | None]:
    """Exit code per mutant id of ``module`` (only its measured functions)."""
    meta = mutants_dir / (module.file + ".meta")
    if not meta.is_file():
        return {}
    for attempt in range(5):  # mutmut rewrites the file after every mutant: retry a torn read
        try:
            codes = json.loads(meta.read_text(encoding="utf-8"))["exit_code_by_key"]
            break
        except json.JSONDecodeError:
            if attempt == 4:
                raise
            time.sleep(0.2)
    pats = patterns(module)
    return {k: v for k, v in codes.items() if any(fnmatch.fnmatchcase(k, p) for p in pats)}


def status(code: int | None) -> str:
    return STATUS.get(code, "suspicious")


def report(mods: list[Module], mutants_dir: Path, out=sys.stdout) -> int:
    rows = []
    survivors: dict[str, list[str]] = {}
    missing = []
    for m in mods:
        r = results(m, mutants_dir)
        if not r:
            missing.append(m.name)
            continue
        c = Counter(status(v) for v in r.values())
        run = len(r) - c["not checked"]
        detected = sum(c[s] for s in DETECTED)
        other = {k: v for k, v in c.items() if k not in ("killed", "survived", "not checked")}
        rows.append((m.name, detected, run, len(r), c["survived"], other))
        survivors[m.name] = sorted((k for k, v in r.items() if status(v) == "survived"), key=_natural)
    print(f"{'module':<14} {'killed/run':>11} {'score':>7} {'survived':>8} {'unchecked':>9}  other", file=out)
    tot_d = tot_run = 0
    for name, det, run, total, surv, other in rows:
        score = f"{100.0 * det / run:.1f}%" if run else "-"
        extra = ", ".join(f"{k} {v}" for k, v in sorted(other.items()))
        print(f"{name:<14} {det:>5}/{run:<5} {score:>7} {surv:>8} {total - run:>9}  {extra}", file=out)
        tot_d += det
        tot_run += run
    if tot_run:
        print(f"{'all':<14} {tot_d:>5}/{tot_run:<5} {100.0 * tot_d / tot_run:>6.1f}%", file=out)
    for name, ids in survivors.items():
        if ids:
            print(f"\nsurvivors of {name} ({len(ids)}):", file=out)
            for k in ids:
                print(f"  {k}", file=out)
    if missing:
        print(f"\nno mutmut results for: {', '.join(missing)} (run `make mutation` first)", file=out)
        return 2
    return 0


def _natural(key: str):
    head, _, n = key.rpartition("__mutmut_")
    return (head, int(n) if n.isdigit() else 0)


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("patterns", "report"):
        print(__doc__.split("Commands", 1)[1].split("``report``")[0].strip(), file=sys.stderr)
        return 2
    mods = select(argv[1:])
    if argv[0] == "patterns":
        print(" ".join(p for m in mods for p in patterns(m)))  # the Makefile turns globbing off
        return 0
    return report(mods, ROOT / "mutants")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
