"""Hard constraints of a candidate's sliding-law gains, and the disturbance rate a study produces.

* :func:`gain_layout`: a design's tunable gains in the runtime-gains controller's order
  (``Controller.tunable_names``): position law then yaw law; per second-order law (Eq. 23)
  every ``alpha[i]`` then every ``beta[i]``, per boundary layer (Sec. 4.1.5) ``rho``,
  ``epsilon``. Named ``position.alpha[0]``, ..., ``yaw.beta[0]``, ``position.rho``;
  :attr:`GainSlot.law_name` is the controller's name of the entry (``P_alpha[0]``).
* :func:`admissibility`: analytic checks of a candidate, no simulation: every gain finite
  and > 0; Theorem 1 per sliding variable, ``r_i = alpha_i - ||(G B_d)_i|| C_d - beta_i^2/2
  > margin`` (:meth:`SecondOrderLaw.reachability_margin`); the layer's forward-Euler loop
  gain ``rho Ts / eps lambda_max(G B (G B)^T) < 2 - margin``
  (:meth:`BoundaryLayerLaw.discrete_loop_gain`). The values are verify's ``reachability``
  (min_i r_i) and ``layer_loop_gain``, by the same functions.
* :func:`disturbance_rate`: the rate of the error systems' disturbance d along simulated
  runs, the number Theorem 1's ``C_d`` is supposed to bound.

**Margin semantics.** An absolute slack, strict (exactly at it fails); a float applies to
both kinds: ``r_i > margin`` (units of alpha), ``g < 2 - margin`` (the map inside the layer
has eigenvalue ``1 - g``, kept ``margin`` from -1); a mapping ``{"reachability": a,
"layer_loop_gain": b}`` sets them apart (missing: 0). Finite and >= 0 (the layer's < 2).

**What d is.** In x' = A x + B u + B_d d, d is what ``FeedbackLinearization.
disturbance_channels`` (E_e) makes of the lumped disturbance of Eq. (37) on the rows B_d
selects: ``d = B_d^T E_e(xi) [Delta_F; Delta_M]`` (B_d's columns are unit vectors; that E_e
reaches no other row is checked, ``outside_rows``). Position: ``d_P = [Delta_F; M_p]``,
``M_p = d(e_P4)/d(omega) Delta_M`` (depends on attitude and T_m; at hover ``g (-Delta_M[q],
Delta_M[p], 0)``); yaw: ``d_psi = M_psi``; ``Delta_F = R F_Delta / m``, ``Delta_M = J^-1
M_Delta``, ``[F_Delta; M_Delta] = Delta [V; Theta; omega] + B_wind d_wind``, on the
simulated state and wind, with the controller's T_m (its dynamic extension). Model errors
Eq. (37) does not name (flapping, Eq. 38; servos; a perturbed airframe) are not in this d.

**Which norm.** Theorem 1's proof bounds ``|(G B_d)_i d'| <= ||(G B_d)_i|| C_d`` with the
Euclidean row norm (ism.py); by Cauchy-Schwarz ``||d'||_2 <= C_d`` gives it in every
direction, so C_d bounds the Euclidean norm of the channel's d' (6 entries for position,
m/s^3 and m/s^5 mixed as the theorem mixes them): the reported statistic. Beside it: the
per-entry maxima, the state and wind parts, and the tightest bound the proof needs along the
runs, ``max |(G B_d)_i d'| / ||(G B_d)_i||`` per sliding variable.

d' is the forward difference ``(d[k+1] - d[k]) / Ts`` (the wind is held over each period).
The study's wind is Gauss-Markov driven by white noise, its increments scale as sqrt(h): the
wind part of d' grows as 1/sqrt(Ts), unbounded as Ts -> 0 (Assumption 3 fails for it). The
maximum keeps every spike (the reference's jump at t = 7 s), the quantile shows the bulk.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..design.ism import BoundaryLayerLaw, SecondOrderLaw
from ..errors import ConfigError
from ..model.helicopter import PARAMETER_NAMES, airframe_parameters
from ..simulation.disturbances import (B_WIND_UNIT, LumpedDisturbance, delta_matrix, disturbance_parameters,
                                       lumped_disturbance_parametric)

__all__ = ["Admissibility", "AdmissibilityCheck", "ChannelRate", "DisturbanceRate", "GainSlot", "RunSignals",
           "admissibility", "disturbance_rate", "disturbance_signals", "gain_layout", "gain_values"]

CHANNELS = ("position", "yaw")
#: The violation of a failed check whose amount rounds to 0 (exactly at the margin):
#: ``worst_violation`` is positive whenever ``ok`` is False.
MIN_VIOLATION = float(np.finfo(float).eps)
_LAW_PREFIX = {"position": "P_", "yaw": "psi_"}


# ----------------------------------------------------------------------------- layout
@dataclass(frozen=True)
class GainSlot:
    """One tunable gain: ``name`` (``position.alpha[0]``), ``channel`` (position, yaw),
    ``kind`` (alpha, beta, rho, epsilon), ``index`` (the sliding variable; 0 for rho and
    epsilon), ``value`` (the design's), ``law_name`` (the controller's name of the entry,
    ``Controller.tunable_names``: ``P_alpha[0]``, ``psi_rho``)."""

    name: str
    channel: str
    kind: str
    index: int
    value: float
    law_name: str = ""


def gain_layout(design) -> tuple[GainSlot, ...]:
    """The tunable gains of ``design`` (module docstring); none for a channel without ISM."""
    slots: list[GainSlot] = []
    for channel in CHANNELS:
        ch = design.channel(channel)
        law = ch.sliding_law if ch.kind == "ism" else None
        pre = getattr(ch.law, "prefix", _LAW_PREFIX[channel])
        if isinstance(law, SecondOrderLaw):
            m = int(ch.G.shape[0])
            for kind in ("alpha", "beta"):
                vals = np.broadcast_to(np.asarray(getattr(law, kind), dtype=float), (m,))
                slots += [GainSlot(f"{channel}.{kind}[{i}]", channel, kind, i, float(vals[i]), f"{pre}{kind}[{i}]")
                          for i in range(m)]
        elif isinstance(law, BoundaryLayerLaw):
            slots += [GainSlot(f"{channel}.{kind}", channel, kind, 0, float(getattr(law, kind)), f"{pre}{kind}")
                      for kind in ("rho", "epsilon")]
    return tuple(slots)


def gain_values(design) -> np.ndarray:
    """The design's own gains in :func:`gain_layout` order."""
    return np.array([s.value for s in gain_layout(design)], dtype=float)


def _gains_vector(layout: tuple[GainSlot, ...], gains) -> np.ndarray:
    names = [s.name for s in layout]
    shown = ", ".join(names) if len(names) <= 8 else ", ".join(names[:3]) + ", ..., " + names[-1]
    if isinstance(gains, Mapping):
        missing, extra = [n for n in names if n not in gains], [k for k in gains if k not in names]
        if missing or extra:
            raise ConfigError(f"expected the gains {shown}; missing {missing or 'none'}, unknown {extra or 'none'}",
                              key="gains")
        gains = [gains[n] for n in names]
    try:
        g = np.asarray(gains, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"expected {len(names)} numbers in gain_layout order ({shown}), "
                          f"found {type(gains).__name__} {gains!r:.60}", key="gains") from None
    if g.ndim != 1 or g.size != len(names):
        found = f"{g.size}" if g.ndim == 1 else f"an array of shape {g.shape}"
        raise ConfigError(f"expected {len(names)} gains in gain_layout order ({shown}), found {found}", key="gains")
    return g


# ----------------------------------------------------------------------------- admissibility
@dataclass(frozen=True)
class AdmissibilityCheck:
    """One hard constraint: ``name`` (``position.reachability``, ``yaw.layer_loop_gain``,
    ``position.alpha[0].positive``), ``value``, ``requirement`` (``> 0.05``), ``passed``,
    ``detail``; ``slack`` the signed distance inside the requirement (passes iff > 0),
    ``violation`` 0 when it passes, else ``max(-slack, MIN_VIOLATION)`` (inf: not finite)."""

    channel: str
    name: str
    value: float
    requirement: str
    passed: bool
    detail: str = ""
    violation: float = 0.0
    slack: float = 0.0


def _check(channel, name, value, requirement, slack, detail) -> AdmissibilityCheck:
    slack = float(slack) if math.isfinite(slack) else -math.inf
    passed = bool(slack > 0)  # == the strict comparison: a - b > 0 iff a > b for finite floats
    return AdmissibilityCheck(channel, name, float(value), requirement, passed, detail,
                              0.0 if passed else (math.inf if slack == -math.inf else max(-slack, MIN_VIOLATION)), slack)


@dataclass(frozen=True)
class Admissibility:
    """The analytic verdict of one candidate (:func:`admissibility`): ``ok`` (all checks
    pass), ``checks``, ``worst_violation`` (0 when ok, else the largest violation: the tuner's
    penalty), ``margins`` name -> slack of every check and of every sliding variable's
    Theorem 1 (``position.reachability[0]``), ``gains`` name -> value, the C_d used per
    channel (``disturbance_rate_bound``) and the ``margin`` per kind."""

    ok: bool
    checks: tuple[AdmissibilityCheck, ...]
    worst_violation: float
    margins: dict[str, float]
    gains: dict[str, float] = field(default_factory=dict)
    disturbance_rate_bound: dict[str, float] = field(default_factory=dict)
    margin: dict[str, float] = field(default_factory=dict)

    def check(self, name: str) -> AdmissibilityCheck:
        found = [c for c in self.checks if c.name == name]
        if not found:
            raise KeyError(f"no check {name!r}; there are " + ", ".join(c.name for c in self.checks))
        return found[0]

    def failures(self) -> list[AdmissibilityCheck]:
        return [c for c in self.checks if not c.passed]

    def to_text(self) -> str:
        return "\n".join([f"{'admissible' if self.ok else 'NOT admissible'} (worst violation {self.worst_violation:.4g})"]
                         + [f"  {c.name:32s} {c.value:12.6g}  {c.requirement:10s} {'pass' if c.passed else 'FAIL'}  "
                            f"{c.detail}" for c in self.checks])


def _nonnegative(v, what: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)) or float(v) < 0:
        raise ConfigError(f"{what}: expected a finite number >= 0, found {v!r:.40}", key=key)
    return float(v)


def _per_key(value, keys: tuple[str, ...], default: dict[str, float], key: str) -> dict[str, float]:
    """A float for every key, or a mapping overriding some keys of ``default``."""
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in keys]
        if unknown:
            raise ConfigError(f"expected the keys {', '.join(keys)}, found {unknown}", key=key)
        items = dict(value)
    else:
        items = dict.fromkeys(keys, value)
    return default | {k: _nonnegative(v, k, key) for k, v in items.items()}


def admissibility(design, gains, *, disturbance_rate_bound=None, margin=0.0, sample_time=None) -> Admissibility:
    """The hard constraints of the candidate ``gains`` (module docstring), no simulation.

    ``gains``: numbers in :func:`gain_layout` order, or a mapping by name.
    ``disturbance_rate_bound``: C_d of Theorem 1, default the design's; a float for both
    channels, a mapping ``{"position", "yaw"}`` overriding the channels it names, or a
    :class:`DisturbanceRate` (its maxima). ``margin``: "Margin semantics" of the module
    docstring. ``sample_time``: Ts of the layer loop gain, default the design's.
    ConfigError for gains of the wrong length or not numbers, a bad margin, C_d or Ts.
    """
    layout = gain_layout(design)
    g = _gains_vector(layout, gains)
    if isinstance(disturbance_rate_bound, DisturbanceRate):
        disturbance_rate_bound = disturbance_rate_bound.bound_by_channel()
    design_cd = {c: float(design.channel(c).disturbance_rate_bound) for c in CHANNELS}
    cd = design_cd if disturbance_rate_bound is None else \
        _per_key(disturbance_rate_bound, CHANNELS, design_cd, "disturbance_rate_bound")
    kinds = ("reachability", "layer_loop_gain")
    mg = _per_key(margin, kinds, dict.fromkeys(kinds, 0.0), "margin")
    if not mg["layer_loop_gain"] < 2:
        raise ConfigError(f"layer_loop_gain: expected a margin below 2, found {mg['layer_loop_gain']!r}", key="margin")
    Ts = float(design.sample_time) if sample_time is None else _nonnegative(sample_time, "sample time", "sample_time")
    if not Ts > 0:
        raise ConfigError(f"expected a positive sample time, s, found {sample_time!r}", key="sample_time")
    values = {s.name: float(v) for s, v in zip(layout, g)}
    checks: list[AdmissibilityCheck] = []
    margins: dict[str, float] = {}
    for channel in CHANNELS:
        slots = [s for s in layout if s.channel == channel]
        if not slots:
            continue
        ch, finite = design.channel(channel), all(math.isfinite(values[s.name]) for s in slots)
        for s in slots:
            v = values[s.name]
            checks.append(_check(channel, f"{s.name}.positive", v, "> 0", v,
                                 "finite and positive" if v > 0 else "a gain must be finite and > 0"))
        sys = ch.system
        if isinstance(ch.sliding_law, SecondOrderLaw):
            m, need = int(ch.G.shape[0]), mg["reachability"]
            alpha = tuple(values[f"{channel}.alpha[{i}]"] for i in range(m))
            beta = tuple(values[f"{channel}.beta[{i}]"] for i in range(m))
            r = SecondOrderLaw(alpha, beta).reachability_margin(ch.G, sys.Bd, cd[channel]) if finite \
                else np.full(m, math.nan)
            for i in range(m):
                margins[f"{channel}.reachability[{i}]"] = float(r[i]) - need if finite else -math.inf
            value = float(np.min(r))
            rows = ", ".join(f"{x:.4g}" for x in np.linalg.norm(ch.G @ sys.Bd, axis=1))
            checks.append(_check(
                channel, f"{channel}.reachability", value, f"> {need:g}", value - need,
                f"Theorem 1: min_i alpha_i - ||(G B_d)_i|| C_d - beta_i^2/2 with C_d = {cd[channel]:g}, "
                f"||(G B_d)_i|| = {rows}; per sliding variable {', '.join(f'{x:.6g}' for x in r)}"))
        else:  # boundary layer
            rho, eps = values[f"{channel}.rho"], values[f"{channel}.epsilon"]
            limit = 2.0 - mg["layer_loop_gain"]
            value = float(BoundaryLayerLaw(rho, eps).discrete_loop_gain(ch.G @ sys.B, Ts)) if finite and eps != 0 \
                else math.nan
            checks.append(_check(channel, f"{channel}.layer_loop_gain", value, f"< {limit:g}", limit - value,
                                 f"rho Ts / eps lambda_max(GB GB^T) at Ts = {Ts:g} s: the forward-Euler map "
                                 "inside the layer is stable below 2"))
    margins |= {c.name: c.slack for c in checks}
    ok = all(c.passed for c in checks)
    return Admissibility(ok=ok, checks=tuple(checks), worst_violation=0.0 if ok else max(c.violation for c in checks),
                         margins=margins, gains=values, disturbance_rate_bound=cd, margin=mg)


# ----------------------------------------------------------------------------- disturbance rate
@dataclass(frozen=True)
class RunSignals:
    """What :func:`disturbance_rate` needs of one run, as arrays: ``t`` (N,) uniform sample
    times, ``x`` (N, nx >= 12) plant state, ``wind`` (N, 2) m/s, ``T_m``, ``T_m_dot`` (N,) the
    dynamic extension (N, N/s; d depends on T_m, which scales M_p, not on T_m'), ``q`` =
    ``[vec Delta; vec B_wind]`` (:func:`~workbench.simulation.disturbances.disturbance_parameters`),
    ``p`` the plant's airframe numbers (:data:`~workbench.model.helicopter.PARAMETER_NAMES`),
    ``label``, ``thrust_source`` (``given``, ``controller state``, ``commanded collective``)."""

    t: np.ndarray
    x: np.ndarray
    wind: np.ndarray
    T_m: np.ndarray
    T_m_dot: np.ndarray
    q: np.ndarray
    p: np.ndarray
    label: str = ""
    thrust_source: str = "given"

    @classmethod
    def from_arrays(cls, t, x, wind, T_m, T_m_dot, disturbance: LumpedDisturbance, label: str = "") -> RunSignals:
        """From arrays (T_m, T_m_dot may be scalars) and the run's :class:`LumpedDisturbance`."""
        n = np.asarray(t).size
        col = [np.broadcast_to(np.asarray(v, float), (n,)).copy() for v in (T_m, T_m_dot)]
        return cls(np.asarray(t, float).reshape(-1), np.asarray(x, float).reshape(n, -1),
                   np.asarray(wind, float).reshape(n, 2), *col, disturbance.parameters,
                   airframe_parameters(disturbance.airframe), label)

    @classmethod
    def from_result(cls, result, design, disturbance: LumpedDisturbance | None = None, label: str = "") -> RunSignals:
        """A SimResult's samples before its divergence (the wind held over each period).

        T_m from its controller state; a run kept without it (``keep_controller_state=False``)
        takes the thrust of the commanded collective (the plant's thrust map: the controller's
        T_m to rounding with ideal actuators, 3e-14 N on the study's pp_output_ism run; with
        servos it ignores their lag). ``disturbance`` default: rebuilt from ``result.settings``
        (``uncertainty`` paper, none, random with its seed, or a matrix, with the design's
        airframe; a parametric run's ``plant_parameters`` and ``uncertainty_matrix`` with
        B_wind = its mass x B_WIND_UNIT, as the campaign builds it).
        """
        names, st = tuple(result.controller_state_names), result.settings
        n = min(int(result.valid_samples), int(np.asarray(result.wind).shape[0]))
        if disturbance is not None:
            q, p = disturbance.parameters, airframe_parameters(disturbance.airframe)
        elif "plant_parameters" in st:
            p = np.array([st["plant_parameters"][k] for k in PARAMETER_NAMES], dtype=float)
            q = disturbance_parameters(np.asarray(st["uncertainty_matrix"], float), p[0] * B_WIND_UNIT)
        else:
            unc = st.get("uncertainty")
            if unc == "matrix":
                delta = np.asarray(st["uncertainty_matrix"], float)
            elif unc in ("paper", "none", "random"):
                delta = delta_matrix(unc, st.get("uncertainty_seed") or 0)
            else:
                raise ConfigError(f"cannot rebuild the run's Delta from its settings (uncertainty {unc!r}); "
                                  "pass disturbance=", key="results")
            q, p = LumpedDisturbance.with_delta(design.airframe, delta).parameters, airframe_parameters(design.airframe)
        x = np.asarray(result.x, float)[:n]
        if result.controller_state is not None and "T_m" in names and "T_m_dot" in names:
            cs = np.asarray(result.controller_state, float)
            T, Td, source = cs[:n, names.index("T_m")], cs[:n, names.index("T_m_dot")], "controller state"
        else:
            thrust = design.linearization.model.thrust_parametric.map(n)
            T = np.asarray(thrust(x[:, 3:6].T, np.asarray(result.u, float)[:n, 0].reshape(1, -1),
                                  np.tile(np.asarray(p, float).reshape(-1, 1), (1, n)))).reshape(-1)
            Td, source = (np.gradient(T, float(result.sample_time)) if n > 1 else np.zeros(n)), "commanded collective"
        return cls(np.asarray(result.t, float)[:n], x, np.asarray(result.wind, float)[:n], T, Td,
                   np.asarray(q, float), np.asarray(p, float), label, source)


_D_CACHE: dict = {}


def _d_function(design, nx: int, n: int) -> ca.Function:
    """(x, T_m, T_m', wind, q, p) -> E_e(xi) [Delta_F; Delta_M] (14) and its state part
    (wind zeroed), mapped over n samples."""
    key = (id(design.linearization), nx)
    if key not in _D_CACHE:
        lin = design.linearization
        x, T, Td, w = ca.SX.sym("x", nx), ca.SX.sym("T_m"), ca.SX.sym("T_m_dot"), ca.SX.sym("w", 2)
        q, p = ca.SX.sym("q", 66), ca.SX.sym("p", len(PARAMETER_NAMES))
        lump = lumped_disturbance_parametric(nx)
        E = lin.disturbance_channels(ca.vertcat(x[:12], T, Td))
        (dF, dM), (dF0, dM0) = lump(x, w, q, p), lump(x, ca.DM.zeros(2), q, p)
        f = ca.Function("d_of_run", [x, T, Td, w, q, p], [E @ ca.vertcat(dF, dM), E @ ca.vertcat(dF0, dM0)])
        if len(_D_CACHE) > 16:
            _D_CACHE.clear()
        _D_CACHE[key] = (lin, f, {})  # lin kept alive: its id() stays unique while cached
    _, f, maps = _D_CACHE[key]
    if n not in maps:
        maps.clear()
        maps[n] = f.map(n)
    return maps[n]


def disturbance_signals(design, run: RunSignals) -> dict[str, Any]:
    """d of both channels along one run: ``{"position": (N, 6), "yaw": (N, 1),
    "position_state", "yaw_state" (the Delta-times-state part), "outside_rows": max |E_e d|
    on the error rows B_d does not select}``."""
    n, nx = run.x.shape
    if n == 0:
        raise ConfigError("a run without samples", key="results")
    tot, sta = _d_function(design, nx, n)(run.x.T, run.T_m.reshape(1, -1), run.T_m_dot.reshape(1, -1), run.wind.T,
                                          np.tile(run.q.reshape(-1, 1), (1, n)), np.tile(run.p.reshape(-1, 1), (1, n)))
    tot, sta = np.asarray(tot).T, np.asarray(sta).T  # (N, 14)
    nP = design.systems.position.n
    out: dict[str, Any] = {"outside_rows": 0.0}
    for channel, rows in (("position", slice(0, nP)), ("yaw", slice(nP, nP + design.systems.yaw.n))):
        Bd = design.channel(channel).system.Bd
        out[channel], out[f"{channel}_state"] = tot[:, rows] @ Bd, sta[:, rows] @ Bd
        rest = tot[:, rows] - out[channel] @ Bd.T
        out["outside_rows"] = max(out["outside_rows"], float(np.max(np.abs(rest))))
    return out


@dataclass(frozen=True)
class ChannelRate:
    """d' of one channel over the pooled runs: ``max`` of ||d'||_2 (what C_d bounds) and
    ``where`` (run index, run label, time of the difference's midpoint, s); ``quantile`` its
    ``q``-quantile; ``component_max`` max |d_j'| per entry (``component_names``);
    ``state_max`` / ``wind_max`` max ||d'||_2 of the Delta-times-state part and of the wind
    part (d is their sum); ``projected_max`` per sliding variable max |(G B_d)_i d'| /
    ||(G B_d)_i|| (the tightest C_d Theorem 1's proof needs along these runs); ``d_max`` max
    ||d||_2; ``n_samples`` the pooled differences."""

    channel: str
    max: float
    where: tuple[int, str, float]
    q: float
    quantile: float
    component_names: tuple[str, ...]
    component_max: tuple[float, ...]
    state_max: float
    wind_max: float
    projected_max: tuple[float, ...]
    d_max: float
    n_samples: int


@dataclass(frozen=True)
class DisturbanceRate:
    """The disturbance-rate bound the study produces (:func:`disturbance_rate`)."""

    position: ChannelRate
    yaw: ChannelRate
    sample_time: float
    runs: tuple[str, ...]
    outside_rows: float
    norm: str = "2"
    thrust_sources: tuple[str, ...] = ()

    def channel(self, channel: str) -> ChannelRate:
        if channel not in CHANNELS:
            raise ConfigError(f"channel: expected 'position' or 'yaw', found {channel!r:.40}")
        return getattr(self, channel)

    def bound_by_channel(self, statistic: str = "max") -> dict[str, float]:
        """``{"position": C_d, "yaw": C_d}``: ``max`` (default) of ||d'||_2, its ``quantile``,
        or ``projected`` (the largest :attr:`ChannelRate.projected_max`: the smallest C_d with
        which every row inequality of Theorem 1's proof held along the runs)."""
        if statistic not in ("max", "quantile", "projected"):
            raise ConfigError(f"statistic: expected 'max', 'quantile' or 'projected', found {statistic!r:.40}")
        if statistic == "projected":
            return {c: float(max(self.channel(c).projected_max, default=math.nan)) for c in CHANNELS}
        return {c: float(getattr(self.channel(c), statistic)) for c in CHANNELS}

    @property
    def bound(self) -> dict[str, float]:
        return self.bound_by_channel()

    def to_dict(self) -> dict:
        return {"sample_time": self.sample_time, "norm": self.norm, "runs": list(self.runs),
                "outside_rows": self.outside_rows, "thrust_sources": list(self.thrust_sources),
                **{c: {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self.channel(c)).items()}
                   for c in CHANNELS}}

    def to_text(self) -> str:
        lines = [f"disturbance rate ||d'||_2 over {len(self.runs)} run(s), forward differences at Ts = {self.sample_time:g} s"]
        for c in CHANNELS:
            r = self.channel(c)
            lines.append(f"  {c}: max {r.max:.4g} (run {r.where[0]} {r.where[1]!r}, t = {r.where[2]:.4f} s), "
                         f"q{r.q:g} {r.quantile:.4g}; state part max {r.state_max:.4g}, wind part max {r.wind_max:.4g}; "
                         "per entry " + ", ".join(f"{n} {v:.3g}" for n, v in zip(r.component_names, r.component_max))
                         + "; projected on the G B_d rows " + ", ".join(f"{v:.4g}" for v in r.projected_max))
        return "\n".join(lines)


def disturbance_rate(design, results, *, quantile: float = 0.99, disturbance=None) -> DisturbanceRate:
    """The rate of the error systems' disturbance d along simulated runs (module docstring).

    ``results``: SimResults (:meth:`RunSignals.from_result`) or RunSignals, pooled;
    ``quantile`` in (0, 1]; ``disturbance``: the runs' Eq. (37), a LumpedDisturbance or one
    per run (default rebuilt from each result's settings; ignored for RunSignals). The
    design gives E_e (its linearization), B_d and the manifolds G.
    """
    if isinstance(quantile, bool) or not isinstance(quantile, numbers.Real) or not 0 < float(quantile) <= 1:
        raise ConfigError(f"expected a number in (0, 1], found {quantile!r:.40}", key="quantile")
    runs_in = list(results) if isinstance(results, Sequence) and not isinstance(results, (str, bytes)) else [results]
    dist = [disturbance] * len(runs_in) if disturbance is None or isinstance(disturbance, LumpedDisturbance) \
        else list(disturbance)
    if len(dist) != len(runs_in):
        raise ConfigError(f"expected one disturbance per run ({len(runs_in)}), found {len(dist)}", key="disturbance")
    runs = [r if isinstance(r, RunSignals) else RunSignals.from_result(r, design, d, label=f"run {i}")
            for i, (r, d) in enumerate(zip(runs_in, dist))]
    runs = [r for r in runs if r.t.size > 1]
    if not runs:
        raise ConfigError("expected at least one run of two samples or more", key="results")
    h = float(np.median(np.concatenate([np.diff(r.t) for r in runs])))
    for r in runs:
        if np.max(np.abs(np.diff(r.t) - h)) > 1e-9 * max(h, 1.0):
            raise ConfigError(f"{r.label or 'a run'}: samples not uniform at {h:g} s", key="results")
    pooled = {c: {"rate": [], "state": [], "d": [], "where": []} for c in CHANNELS}
    outside = 0.0
    for i, r in enumerate(runs):
        sig = disturbance_signals(design, r)
        outside = max(outside, sig["outside_rows"])
        mid = 0.5 * (r.t[1:] + r.t[:-1])
        for c in CHANNELS:
            rate, rs = np.diff(sig[c], axis=0) / h, np.diff(sig[f"{c}_state"], axis=0) / h
            good = np.all(np.isfinite(rate), axis=1)
            P = pooled[c]
            P["rate"].append(rate[good])
            P["state"].append(rs[good])
            P["d"].append(sig[c][np.all(np.isfinite(sig[c]), axis=1)])
            P["where"] += [(i, r.label, float(t)) for t in mid[good]]
    out = {}
    for c in CHANNELS:
        P, ch = pooled[c], design.channel(c)
        rate, rs = np.concatenate(P["rate"]), np.concatenate(P["state"])
        if rate.shape[0] == 0:
            raise ConfigError("no finite disturbance rate in the runs", key="results")
        norm = np.linalg.norm(rate, axis=1)
        k = int(np.argmax(norm))
        proj: tuple[float, ...] = ()
        if ch.G is not None:
            GBd = ch.G @ ch.system.Bd
            rows = np.linalg.norm(GBd, axis=1)
            peak = np.max(np.abs(rate @ GBd.T), axis=0)
            proj = tuple(float(v / rw) if rw > 0 else 0.0 for v, rw in zip(peak, rows))
        out[c] = ChannelRate(
            channel=c, max=float(norm[k]), where=P["where"][k], q=float(quantile),
            quantile=float(np.quantile(norm, float(quantile))), component_names=tuple(ch.system.disturbance_names),
            component_max=tuple(float(v) for v in np.max(np.abs(rate), axis=0)),
            state_max=float(np.max(np.linalg.norm(rs, axis=1))), wind_max=float(np.max(np.linalg.norm(rate - rs, axis=1))),
            projected_max=proj, d_max=float(np.max(np.linalg.norm(np.concatenate(P["d"]), axis=1))),
            n_samples=int(rate.shape[0]))
    return DisturbanceRate(position=out["position"], yaw=out["yaw"], sample_time=h, runs=tuple(r.label for r in runs),
                           outside_rows=outside, thrust_sources=tuple(r.thrust_source for r in runs))
