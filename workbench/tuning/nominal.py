"""``workbench tune --nominal``: the nominal design's knobs searched with the sliding gains.

**The knobs** (:func:`nominal_layout`), per subsystem (position, then yaw), all in log scale
within [value / 10, value x 10] of the design file's (:data:`KNOB_FACTOR`):

* ``pole_placement``: the magnitude of each pole of the file (``position.poles[i]``,
  ``yaw.poles[i]``, the poles in the file's order); a candidate's pole i is ``-value``, so
  every pole stays real and negative. The poles are kept distinct: two poles of a
  subsystem closer than :data:`POLE_GAP` (relative) make a candidate infeasible (constraint
  ``position.poles.distinct``), for a near-double pole is a nearly defective A + B K whose
  eigenvalues move as the square root of a perturbation.
* ``lqr``: each diagonal entry of Q that is > 0 (``position.Q[i]``: the file's per-level
  entries, or the diagonal of a matrix; zeros and off-diagonal entries stay) and R
  (``position.R``, or ``position.R[i]`` for the diagonal of a matrix). Scaling Q and R
  together leaves K unchanged: one direction of the search is flat, which CMA-ES tolerates.
* ``hinf``, an explicit ``gain`` and backstepping are not supported (ConfigError).

**A candidate** is the sliding gains (:func:`~workbench.tuning.admissible.gain_layout`) then
the knobs. :class:`NominalProblem` judges it, cheapest first, and stops at the first step
that fails:

1. the design of the candidate's knobs, synthesised in Python from the file's mapping
   with the knobs in place (:func:`apply_nominal`), on the study's airframe (a synthesis
   failure: stage ``nominal``);
2. the analytic admissibility of the gains with *this* design's G (Theorem 1, the layer);
3. the whole of ``verify`` on the candidate's design (knobs, gains and the C_d in use) in
   the study's scenario: a failing check (margins, sampled stability, Hurwitz, ...) makes
   it infeasible at stage ``verify``, without simulating, with a violation per failed check
   (the relative shortfall against its threshold, at most 1; :data:`MARGINS_UNKNOWN` when the
   loop is too unstable for verify to compute margins; a periodic loop, with sensors slower
   than the controller, has no LTI margins and is judged by its monodromy matrix, as verify
   does: :func:`verify_violations`);
4. the nominal scenario and the draws in the one compiled loop of the design structure, the
   same objective and constraints as without ``--nominal``
   (:meth:`workbench.tuning.problem.TuningProblem.evaluate`).

An infeasible candidate's penalty grows with how early it stopped (:data:`RANKING`).

**One compiled loop for every candidate.** K, hence G = C (A + B K)^-1, G (A + B K) and
(G B)^-1 (or (G B)^T), change with the knobs. The loop's controller is the file's own design
with those matrices in its runtime ``gains`` (:attr:`NominalProblem.structure`,
``Controller.with_runtime_matrices``: one number per nonzero of the file's matrix, G (A + B K)
with the product pattern of G and A + B K), so a candidate passes its design's matrices
(``Controller.values_for``) with its sliding gains and nothing is compiled after the first
run (tests/test_nominal_runtime.py counts; at a design's own numbers the loop is the baked
one bit for bit, and a candidate in it is its own baked loop bit for bit). A candidate whose
matrix had a nonzero where the file's is exactly 0 could not be represented: it is
infeasible at stage ``nominal`` (constraint ``nominal.structure``, :class:`OutsideStructure`);
none was found in 300 random candidates of each of the paper's four PP and LQR ISM designs
(each knob in its box; tests/test_nominal_runtime.py samples 20 of each). Step 3 builds and linearises the candidate's own (baked) loop
in CasADi's virtual machine, compiling nothing (about 0.7 s, most of it the disk-margin
sweep). The designs of the last :data:`CACHE_SIZE` knob sets are kept per process.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import re
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import validate
from ..design.build import design_from_spec
from ..design.spec import DesignSpec
from ..errors import ConfigError, DesignError, SynthesisError
from ..verification import verify
from .admissible import gain_layout
from .problem import TuningProblem

__all__ = ["CACHE_SIZE", "KNOB_FACTOR", "MARGINS_UNKNOWN", "POLE_GAP", "RANKING", "Knob", "NominalProblem",
           "OutsideStructure", "apply_nominal", "nominal_layout", "nominal_names", "pole_separation",
           "verify_violations"]

KNOB_FACTOR = 10.0  #: the search box of a knob: [value / KNOB_FACTOR, value * KNOB_FACTOR]
POLE_GAP = 1e-2  #: two poles of a subsystem with |p_i - p_j| <= POLE_GAP max(|p_i|, |p_j|) coincide
CACHE_SIZE = 8  #: designs (and their law matrices) kept per process, one per knob set
CHANNELS = ("position", "yaw")
#: The violation of "the margins were not computed" (verify computes them only for a loop that
#: is asymptotically stable): more than all the margin shortfalls (at most 1 each, 14 checks)
#: can add up to, so that an unstable loop never ranks ahead of a stable one that misses margins.
MARGINS_UNKNOWN = 20.0
#: Infeasible candidates rank by stage reached (the penalty adds ``RANKING[stage]``, the
#: constraint ``stages not reached``): one stopped by the analytic checks, whose verify is
#: unknown, behind every one that verify rejected (at most ~40 of shortfalls), which is behind
#: every one that failed in simulation (1). CMA-ES then mends the gains before the poles.
RANKING = {"nominal": 1e6, "admissibility": 100.0, "verify": 1.0}
_NAME = re.compile(r"^(position|yaw)\.(poles|Q|R)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Knob:
    """One nominal knob: ``name`` (``position.poles[0]``), ``channel``, ``kind`` (poles, Q,
    R), ``index`` (None for a scalar R), ``value`` (> 0: a pole's magnitude, a weight),
    ``lower``, ``upper`` (the search box), searched in log scale."""

    name: str
    channel: str
    kind: str
    index: int | None
    value: float
    lower: float
    upper: float
    log: bool = True


def _knob(channel: str, kind: str, index: int | None, value: float) -> Knob:
    name = f"{channel}.{kind}" + ("" if index is None else f"[{index}]")
    return Knob(name, channel, kind, index, float(value), float(value) / KNOB_FACTOR, float(value) * KNOB_FACTOR)


def _diagonal(w, channel: str, kind: str, source: str) -> list[tuple[int | None, float]]:
    """(index, value) of the tunable entries of a weight: a scalar, a vector, or a matrix's diagonal."""
    if isinstance(w, (int, float)) and not isinstance(w, bool):
        return [(None, float(w))] if w > 0 else []
    rows = list(w)
    if rows and all(isinstance(r, (list, tuple)) for r in rows):
        return [(i, float(r[i])) for i, r in enumerate(rows) if float(r[i]) > 0]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rows):
        return [(i, float(v)) for i, v in enumerate(rows) if float(v) > 0]
    raise ConfigError(f"--nominal: expected a number, a vector or a matrix, found {w!r:.60}",
                      file=source, key=f"{channel}.nominal.{kind}")


def nominal_layout(spec: dict, *, source: str = "<design>") -> tuple[Knob, ...]:
    """The nominal knobs of a design file's mapping (module docstring).

    Raises
    ------
    ConfigError
        A subsystem without a ``nominal`` section (backstepping), a method that is not
        ``pole_placement`` or ``lqr`` (``hinf``, ``gain``), a pole that is not negative, two
        coinciding poles.
    """
    knobs: list[Knob] = []
    for channel in CHANNELS:
        nominal = (spec.get(channel) or {}).get("nominal")
        if not isinstance(nominal, dict):
            raise ConfigError("--nominal tunes pole placement or LQR weights: this subsystem has no nominal section "
                              "(backstepping is not supported)", file=source, key=channel)
        method = nominal.get("method")
        if method == "pole_placement":
            poles = [float(p) for p in nominal.get("poles", [])]
            if not poles or any(not (math.isfinite(p) and p < 0) for p in poles):
                raise ConfigError(f"--nominal: expected negative real poles, found {poles}", file=source,
                                  key=f"{channel}.nominal.poles")
            if pole_separation(poles) <= POLE_GAP:
                raise ConfigError(f"--nominal: two poles coincide (relative gap <= {POLE_GAP:g}): {poles}",
                                  file=source, key=f"{channel}.nominal.poles")
            knobs += [_knob(channel, "poles", i, -p) for i, p in enumerate(poles)]
        elif method == "lqr":
            for kind in ("Q", "R"):
                knobs += [_knob(channel, kind, i, v)
                          for i, v in _diagonal(nominal.get(kind, 1.0), channel, kind, source)]
        else:
            raise ConfigError(f"--nominal tunes pole_placement poles or lqr weights (Q, R); the nominal method "
                              f"{method!r} is not supported" + (" (its weights and gamma are left to a later step)"
                                                                if method == "hinf" else ""),
                              file=source, key=f"{channel}.nominal.method")
    return tuple(knobs)


def apply_nominal(spec: dict, names, values) -> dict:
    """A copy of a design file's mapping with the knobs of ``names`` set to ``values``.

    Names that are not knobs (the sliding gains of a whole candidate) are ignored; a knob
    whose entry the file does not have is a ConfigError. A pole knob v writes the pole -v.
    """
    out = copy.deepcopy(spec)
    for name, value in zip(names, values, strict=True):
        m = _NAME.match(str(name))
        if m is None:
            continue
        channel, kind, index = m.group(1), m.group(2), None if m.group(3) is None else int(m.group(3))
        nominal = (out.get(channel) or {}).get("nominal") or {}
        v = float(value)
        target = -v if kind == "poles" else v
        entry = nominal.get(kind, 1.0 if kind == "R" else None)
        if entry is None or (index is None) != isinstance(entry, (int, float)):
            raise ConfigError(f"the design has no nominal entry {name} (its nominal is {nominal.get('method')!r})",
                              key=name)
        if index is None:
            nominal[kind] = target
            continue
        if index >= len(entry):
            raise ConfigError(f"the design has no nominal entry {name} ({len(entry)} entries)", key=name)
        if isinstance(entry[index], (list, tuple)):  # a matrix: its diagonal
            entry[index][index] = target
        else:
            entry[index] = target
    return out


def pole_separation(poles) -> float:
    """The smallest relative gap min |p_i - p_j| / max(|p_i|, |p_j|) of a subsystem's poles (inf for one)."""
    p = np.abs(np.asarray(poles, dtype=float))
    gaps = [abs(a - b) / max(a, b) for i, a in enumerate(p) for b in p[i + 1:]]
    return float(min(gaps)) if gaps else math.inf


def _with_gains(spec: dict, slots, gains, cd: dict | None) -> dict:
    """``spec`` with the sliding gains (gain_layout order) and the C_d per channel in place (in place)."""
    for slot, g in zip(slots, gains, strict=True):
        law = spec[slot.channel]["ism"]["law"]
        if slot.kind in ("alpha", "beta"):
            n = sum(1 for s in slots if s.channel == slot.channel and s.kind == slot.kind)
            vals = law[slot.kind] if isinstance(law[slot.kind], list) else [law[slot.kind]] * n
            vals[slot.index] = float(g)
            law[slot.kind] = vals
        else:
            law[slot.kind] = float(g)
    for channel, v in (cd or {}).items():
        ism = (spec.get(channel) or {}).get("ism")
        if ism is not None and ism.get("law", {}).get("type") == "second_order":
            ism["disturbance_rate_bound"] = float(v)
    return spec


_THRESHOLD = re.compile(r"^\s*(>=|>|<=|<)\s*([-+0-9.eE]+)")


def _shortfall(check) -> float:
    """A failed verify check's violation: the relative shortfall against its threshold, in (0, 1]."""
    m = _THRESHOLD.match(str(check.threshold))
    value = float(check.value)
    if m is None or not math.isfinite(value):
        return 1.0
    need = float(m.group(2))
    gap = (need - value) if m.group(1).startswith(">") else (value - need)
    return float(min(1.0, max(gap / max(abs(need), 1e-12), 1e-6)))


def verify_violations(checks) -> dict[str, float]:
    """The violations of verify's ``checks`` (step 3 of the module docstring): the shortfall
    of each failed check, and :data:`MARGINS_UNKNOWN` when the margins were not computed
    because the sampled loop is not stable. A loop whose sensors (or estimator) read slower
    than the controller runs is periodic: verify judges it by its monodromy matrix, checks
    its gain and delay margins in the time domain (``periodic_*``: failed ones are
    violations like any other) and states its phase and disk margins as not defined
    ("info", not a failure); with ``sampled_stability`` passed that is no violation, as
    verify's own verdict says."""
    checks = list(checks)
    failed = {f"verify {c.channel}/{c.name}": _shortfall(c) for c in checks if c.passed is False}
    stable = any(c.name == "sampled_stability" and c.passed is True for c in checks)
    if not stable and any(c.name == "margins" and c.passed is None for c in checks):
        failed["verify loop/margins (not computed)"] = MARGINS_UNKNOWN
    return failed


@dataclass
class NominalProblem:
    """The tuning problem of ``--nominal`` (module docstring): the :class:`TuningProblem` of
    the design's own nominal (``base``: study, scenarios, weights, C_d) and the knobs.

    It answers what :func:`workbench.tuning.run.tune_design` and the outputs ask of a
    problem (``names``, ``initial``, ``evaluate``, ``admissibility``, ``simulate``, ...), on
    whole candidates (gains then knobs). ``simulated`` and ``verified`` count the runs and
    the verify calls of this process.
    """

    base: TuningProblem
    spec: dict
    knobs: tuple[Knob, ...]
    source: str = "<design>"
    simulated: int = 0
    verified: int = 0
    _subs: OrderedDict = field(default_factory=OrderedDict, repr=False)

    def __post_init__(self):
        self.slots = gain_layout(self.base.design)
        self._loops: dict | None = None
        self._structure = None

    @property
    def structure(self):
        """The controller of the design structure (the file's own design, knobs as in the
        file, ``Controller.with_runtime_matrices``): the one compiled loop's, built once."""
        if self._structure is None:
            design = self.design_for(np.concatenate([self.base.initial, self.initial[len(self.base.names):]]),
                                     with_gains=False)
            self._structure = design.controller.with_runtime_matrices()
        return self._structure

    @property
    def loops(self) -> dict:
        """The loops every candidate runs in (``TuningProblem.loops``): the base loop with
        :attr:`structure`'s controller, whose ``gains`` carry the law matrices too."""
        if self._loops is None:
            base = self.base.loops["base"]
            fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(type(base)) if f.init}
            self._loops = {"base": type(base)(**(fields | {"controller": self.structure, "tunable": True}))}
        return self._loops

    def _gain_index(self) -> np.ndarray:
        """Where the sliding gains (``base.names``, the laws' sliding names) sit in the
        structure's ``gains``."""
        names = list(self.structure.tunable_names)
        return np.array([names.index(n) for n in self.base.loops["base"].controller.tunable_names], dtype=int)

    # ------------------------------------------------------------------ what a problem shows
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.base.names) + tuple(k.name for k in self.knobs)

    @property
    def initial(self) -> np.ndarray:
        return np.concatenate([self.base.initial, [k.value for k in self.knobs]])

    def __getattr__(self, name: str) -> Any:  # design, study, cases, weights, margin, ... of the base
        if name.startswith("_") or name in ("base", "slots"):
            raise AttributeError(name)
        return getattr(self.base, name)

    @property
    def disturbance_rate_bound(self):
        return self.base.disturbance_rate_bound

    @disturbance_rate_bound.setter
    def disturbance_rate_bound(self, value) -> None:  # "measured": set once, before the search
        self.base.disturbance_rate_bound = value
        for sub in self._subs.values():
            sub.disturbance_rate_bound = value

    def split(self, values) -> tuple[np.ndarray, tuple[float, ...]]:
        v = np.asarray(values, dtype=float)
        n = len(self.base.names)
        if v.shape != (n + len(self.knobs),):
            raise ConfigError(f"expected {n + len(self.knobs)} values (gains then knobs: {', '.join(self.names)}), "
                              f"found shape {v.shape}", key="values")
        return v[:n], tuple(float(x) for x in v[n:])

    def spec_for(self, values, *, with_gains: bool = True) -> dict:
        """The design file's mapping of a whole candidate (knobs, and gains and C_d when asked)."""
        gains, knobs = self.split(values)
        spec = apply_nominal(self.spec, [k.name for k in self.knobs], knobs)
        if not with_gains:
            return spec
        cd = self.base.admissibility(gains).disturbance_rate_bound  # the C_d in use, per channel
        return _with_gains(spec, self.slots, gains, cd)

    def design_for(self, values, *, with_gains: bool = True):
        spec = validate(DesignSpec, self.spec_for(values, with_gains=with_gains), self.source)
        return design_from_spec(spec, self.base.study.airframe, source=self.source)

    # ------------------------------------------------------------------ the steps
    def sub(self, knobs: tuple[float, ...]) -> TuningProblem:
        """The :class:`TuningProblem` of one knob set: its design, and the one loop of the
        structure (:attr:`loops`) with this design's law matrices in its ``gains`` (cached).

        Raises OutsideStructure (a DesignError) when the design's matrices have a nonzero
        where the structure's have a structural zero (``Controller.values_for``)."""
        if knobs in self._subs:
            self._subs.move_to_end(knobs)
            return self._subs[knobs]
        design = self.design_for(np.concatenate([self.base.initial, knobs]), with_gains=False)
        try:
            full = self.structure.values_for(design.controller)
        except DesignError as exc:
            raise OutsideStructure(str(exc)) from exc
        sub = dataclasses.replace(self.base, design=design, loops=self.loops,
                                  gate=functools.partial(self._verify, knobs),
                                  loop_gains=functools.partial(_loop_gains, full, self._gain_index()))
        self._subs[knobs] = sub
        while len(self._subs) > CACHE_SIZE:
            self._subs.popitem(last=False)
        return sub

    def _verify(self, knobs: tuple[float, ...], gains) -> dict[str, float]:
        """Step 3: the failed checks of the whole verify on the candidate's design."""
        self.verified += 1
        design = self.design_for(np.concatenate([np.asarray(gains, dtype=float), knobs]))
        return verify_violations(verify(design, self.base.study.scenario).checks)

    def admissibility(self, values):
        gains, knobs = self.split(values)
        return self.sub(knobs).admissibility(gains)

    def simulate(self, values, case):
        gains, knobs = self.split(values)
        sub = self.sub(knobs)
        self.simulated += 1
        return sub.simulate(gains, case)

    def evaluate(self, values, *, simulate_inadmissible: bool = False) -> dict[str, Any]:
        """Judge a whole candidate (module docstring); the keys of ``TuningProblem.evaluate``
        plus ``nominal`` (knob name -> value); stage ``nominal`` when its design cannot be made."""
        gains, knobs = self.split(values)
        nominal = {k.name: v for k, v in zip(self.knobs, knobs, strict=True)}
        constraints: dict[str, float] = {}
        for channel in CHANNELS:
            poles = [-v for k, v in zip(self.knobs, knobs, strict=True) if k.channel == channel and k.kind == "poles"]
            if poles:
                gap = pole_separation(poles)
                constraints[f"{channel}.poles.distinct"] = 0.0 if gap > POLE_GAP else float(POLE_GAP - gap + 1e-12)
        sub, detail = None, ""
        if not any(constraints.values()):
            try:
                sub = self.sub(knobs)
            except OutsideStructure as exc:  # a design the one loop cannot represent (module docstring)
                constraints["nominal.structure"] = 1.0
                detail = str(exc).splitlines()[0][:300]
            except (DesignError, SynthesisError, ConfigError) as exc:  # the knobs admit no design
                constraints["nominal.synthesis"] = 1.0
                detail = str(exc).splitlines()[0][:200]
        if sub is None:
            out = {"feasible": False, "objective": math.inf, "stage": "nominal", "constraints": constraints,
                   "violation": float(sum(constraints.values())), "terms": {}, "runs": [], "detail": detail}
        else:
            before = sub.simulated
            out = sub.evaluate(gains, simulate_inadmissible=simulate_inadmissible)
            self.simulated += sub.simulated - before
            out["constraints"] = constraints | out["constraints"]
        if not out["feasible"] and out["stage"] in RANKING:
            out["constraints"]["stages not reached"] = RANKING[out["stage"]]
            out["violation"] = float(out["violation"]) + RANKING[out["stage"]]
        out["nominal"] = nominal
        return out


class OutsideStructure(DesignError):
    """A candidate's design whose law matrices have a nonzero where the loop's structure has a
    structural zero: the one compiled loop cannot run it (module docstring)."""


def _loop_gains(full: np.ndarray, index: np.ndarray, gains) -> np.ndarray:
    """The loop's ``gains``: the candidate design's (``full``) with the sliding gains in place."""
    out = full.copy()
    out[index] = np.asarray(gains, dtype=float)
    return out


def nominal_names(names) -> tuple[str, ...]:
    """The names among ``names`` that are nominal knobs (``position.poles[0]``, ``yaw.R``, ...)."""
    return tuple(n for n in names if _NAME.match(str(n)))
