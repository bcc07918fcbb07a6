"""Numerical verification of a design: each check with its value, threshold and verdict.

Checks, per error subsystem (position, Eq. 29; yaw, Eq. 30), on the design's linear error
systems:

* ``hurwitz``: the largest real part of eig(A + B K) (for BSDO: of the closed loop of the
  error chain with its observers), must be < 0;
* ``gb_condition`` (ISM): det and condition number of G B (Eq. 21 needs G B invertible);
* ``output_residual`` (ISM): the steady output residual of Theorem 2,
  ||C (A+BK)^-1 [-B (GB)^-1 G B_d + B_d]||_F, must vanish (< 1e-9) for the output manifold
  of Eq. (27); for other manifolds it is reported (informational);
* ``reachability`` (second-order law): Theorem 1, min_i alpha_i - ||(G B_d)_i|| C_d -
  beta_i^2 / 2 > 0 for the design's disturbance-rate bound C_d;
* ``layer_loop_gain`` (boundary-layer law): rho Ts / eps * lambda_max(GB GB^T) < 2, the
  forward-Euler stability limit inside the layer;
* ``hinf_gamma`` (H-infinity designs): the nominal loop's norm, recomputed from K,
  must not exceed gamma by more than 1 %; ``hinf_sliding`` (informational) is the norm of
  the loop that runs with ISM, the sliding motion of Eq. (26): with the output manifold
  the equivalent control reshapes the disturbance path, so the LMI's bound does not carry
  over.

Checks of channel ``estimator``, for a design with a state estimator (docs/estimator.md):
``translation_error_dynamics`` and ``attitude_error_dynamics``, the spectral radius of the
estimation error's transition of each steady-state Kalman filter (< 1), and ``schedule``:
the scenario's GNSS (position and velocity) reads on the estimator's schedule (every,
latency) and has its computation delay.

Checks of channel ``loop``, on the loop that runs (:mod:`workbench.simulation.linear`: the
simulated step, the plant's RK4 at its step, the servos and sensors of the scenario and the
controller Function, linearised at hover by CasADi):

* ``sampled_stability``: the spectral radius of the Jacobian J of the step, must be < 1 by
  more than :data:`UNIT_CIRCLE_TOL` (an eigenvalue on the unit circle to rounding fails); the
  detail names the dominant state, the eigenvalues on the circle, the plant step, the
  actuators and the sensors. The states of a sign() sliding law (Eq. 23), which neither
  move nor act in a linearisation at hover, are removed first (their stability is
  Theorem 1's, the ``reachability`` check) and named in the detail; a loop whose sensors
  are read every n > 1 samples is periodic and is judged by its monodromy matrix
  (:func:`workbench.simulation.linear.periodic_spectral_radius`). A derivative that is not
  finite at hover fails the check and says so;
* for a periodic loop (a sensor or the estimator every n > 1 samples) the LTI margins do not
  apply; its margins are checked in the time domain, on the monodromy matrix of the loop
  broken at the plant input at each sample of the period
  (:func:`workbench.simulation.linear.perturbed_spectral_radius`): ``periodic_gain_margin``
  per input and ``all``, the spectral radius with the gain multiplied by the gain margin's
  factor and by its inverse (the worse of the two, < 1), and ``periodic_delay_margin``, with
  the delay margin's samples (rounded up) added at every input (< 1). Phase and disk margins
  are not defined for it (one ``margins`` info check says so);
* at the plant input (the loop broken there, :class:`~workbench.verification.margins.BrokenLoop`),
  only when ``sampled_stability`` passes (otherwise one ``margins`` info check says why):
  ``disk_margin`` per input and ``all`` (simultaneous), ``gain_margin`` and
  ``phase_margin`` per input, ``delay_margin`` common to all inputs, against
  :class:`~workbench.verification.margins.MarginThresholds` (defaults, then the design file's
  ``verification:`` section, then the ``thresholds`` argument of :func:`verify`).

A value that is infinite (a phase margin without gain crossover, say) is ``null`` in
:meth:`Verification.to_json` (strict JSON) and its detail says ``value inf``.

In a notebook a :class:`Verification` shows as one line (its verdict and counts) or as the
checks table with value, threshold and verdict (``_repr_html_``).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from html import escape

import casadi as ca
import numpy as np

from ..design.build import ChannelDesign, Design
from ..design.ism import BoundaryLayerLaw, SecondOrderLaw, theorem2_residual
from ..design.synthesis import hinf_norm
from ..errors import ConfigError
from ..notebook import html_table
from ..simulation.closed_loop import ClosedLoop
from ..simulation.linear import linearize_loop, periodic_spectral_radius, perturbed_spectral_radius, phase_matrices, read_period
from ..simulation.scenario import Scenario
from ..simulation.sensors import GROUPS
from .margins import BrokenLoop, MarginThresholds, frequency_grid, margin_checks, thresholds_from_mapping

__all__ = ["Check", "MARGIN_GRID_PER_DECADE", "UNIT_CIRCLE_TOL", "Verification", "verify"]

#: ``sampled_stability`` passes when the spectral radius is below 1 - UNIT_CIRCLE_TOL: an
#: eigenvalue on the unit circle (PP at Ts = 40 ms, the ISM integrals) comes out as
#: 1 +- 1e-15 and must not pass by rounding; a real pole this close to the circle would be
#: slower than 1e-9 / Ts rad/s (1e-6 rad/s at 1 ms).
UNIT_CIRCLE_TOL = 1e-9

#: Frequency grid of the disk and delay margins in verify (points per decade; margins.py
#: uses 400). The minima and crossings are refined between grid points (Brent), so the
#: grid only has to bracket them: at 25 per decade every margin of pp agrees with the
#: 400-per-decade one to 1e-13 (tests/test_verify_loop.py), at a sixteenth of the time.
MARGIN_GRID_PER_DECADE = 25


@dataclass(frozen=True)
class Check:
    """One numerical check. ``passed`` is None for an informational entry."""

    channel: str
    name: str
    value: float
    threshold: str
    passed: bool | None
    detail: str = ""

    @property
    def verdict(self) -> str:
        return {True: "pass", False: "FAIL", None: "info"}[self.passed]


@dataclass(frozen=True, repr=False)
class Verification:
    """All checks of one design.

    Attributes
    ----------
    design : str
    sample_time : float
        The design's Ts, s.
    checks : tuple of Check
        Position checks first, then yaw (see the module docstring).
    """

    design: str
    sample_time: float
    checks: tuple[Check, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        return all(c.passed is not False for c in self.checks)

    def failures(self) -> list[Check]:
        return [c for c in self.checks if c.passed is False]

    def check(self, channel: str, name: str) -> Check:
        """The check ``name`` of ``channel`` (KeyError naming the ones there are)."""
        for c in self.checks:
            if c.channel == channel and c.name == name:
                return c
        raise KeyError(f"{self.design} has no check {channel}/{name}; it has "
                       + ", ".join(f"{c.channel}/{c.name}" for c in self.checks))

    def _counts(self) -> str:
        n = Counter(c.verdict for c in self.checks)
        return ", ".join(f"{n[v]} {v}" for v in ("pass", "FAIL", "info") if n[v])

    def __repr__(self) -> str:
        return (f"Verification({self.design!r}, Ts={self.sample_time:g}, "
                f"{'passed' if self.passed else 'FAILED'}: {len(self.checks)} checks, {self._counts()})")

    def _repr_html_(self) -> str:
        rows = [(c.channel, c.name, f"{c.value:.4g}", c.threshold, c.verdict, c.detail) for c in self.checks]
        verdict = "all checks pass" if self.passed else f"{len(self.failures())} check(s) FAIL"
        return html_table(("channel", "check", "value", "threshold", "verdict", "detail"), rows,
                          title=f"Verification of <b>{escape(self.design)}</b> (Ts = {self.sample_time:g} s): {verdict}",
                          strong=lambda i, j: j == 4 and self.checks[i].passed is False)

    def to_dict(self) -> dict:
        return {
            "design": self.design,
            "sample_time": self.sample_time,
            "passed": self.passed,
            "checks": [asdict(c) | {"verdict": c.verdict} for c in self.checks],
        }

    def to_json(self) -> str:
        """Strict JSON: a value that is not finite is null (its detail says ``value inf``)."""
        return json.dumps(_finite_or_null(self.to_dict()), indent=2, allow_nan=False)

    def to_text(self) -> str:
        rows = [("channel", "check", "value", "threshold", "verdict", "detail")]
        for c in self.checks:
            rows.append((c.channel, c.name, f"{c.value:.4g}", c.threshold, c.verdict, c.detail))
        widths = [max(len(r[i]) for r in rows) for i in range(5)]
        lines = [f"design {self.design} (Ts = {self.sample_time:g} s)"]
        for r in rows:
            lines.append("  " + "  ".join(r[i].ljust(widths[i]) for i in range(5)) + "  " + r[5])
        lines.append(f"  => {'all checks pass' if self.passed else f'{len(self.failures())} check(s) FAIL'}")
        return "\n".join(lines)


def _linear_law(ch: ChannelDesign, Ts: float):
    """(L_e, L_c, M_e, M_c): nu = L_e e + L_c c, c+ = M_e e + M_c c, at steady operation."""
    sys = ch.system
    if ch.kind == "ism":  # the linear part of ISM is the nominal gain
        return ch.K, np.zeros((sys.m, 0)), np.zeros((0, sys.n)), np.zeros((0, 0))
    nc = len(ch.law.state_names)
    e = ca.SX.sym("e", sys.n)
    c = ca.SX.sym("c", nc)
    nu, c_next, _ = ch.law.expressions(c, e, 0, Ts)
    f = ca.Function("lin", [e, c], [ca.jacobian(nu, e), ca.jacobian(nu, c), ca.jacobian(c_next, e), ca.jacobian(c_next, c)])
    return tuple(np.asarray(M) for M in f(np.zeros(sys.n), np.zeros(nc)))


def _channel_checks(label: str, ch: ChannelDesign, Ts: float) -> list[Check]:
    sys = ch.system
    out: list[Check] = []
    Le, Lc, Me, Mc = _linear_law(ch, Ts)
    nc = Mc.shape[0]
    # continuous-time closed loop: e' = A e + B (Le e + Lc c), c' = ((Me e + Mc c) - c) / Ts
    Acl = np.block([[sys.A + sys.B @ Le, sys.B @ Lc], [Me / Ts, (Mc - np.eye(nc)) / Ts]])
    eig = np.linalg.eigvals(Acl)
    worst = float(np.max(eig.real))
    shown = ", ".join(f"{z.real:.4g}{z.imag:+.3g}j" if abs(z.imag) > 1e-9 else f"{z.real:.4g}" for z in sorted(set(np.round(eig, 9)), key=lambda z: z.real)[-4:])
    out.append(Check(label, "hurwitz", worst, "< 0", worst < 0, f"largest eigenvalues {shown}"))
    if ch.kind != "ism":
        if ch.gain is not None and ch.gain.gamma is not None:
            out.append(_gamma_check(label, ch))
        return out
    G, B = ch.G, sys.B
    GB = G @ B
    cond = float(np.linalg.cond(GB))
    out.append(Check(label, "gb_condition", cond, "< 1e10", cond < 1e10, f"det(GB) = {np.linalg.det(GB):.4g}, manifold {ch.manifold}"))
    fro, two = theorem2_residual(sys, ch.K, G, "fro"), theorem2_residual(sys, ch.K, G, 2)
    out.append(Check(
        label, "output_residual", fro, "< 1e-9" if ch.manifold == "output" else "(reported)",
        (fro < 1e-9) if ch.manifold == "output" else None,
        f"Theorem 2, Frobenius norm; induced 2-norm {two:.4g}",
    ))
    law = ch.sliding_law
    if isinstance(law, SecondOrderLaw):
        margin = law.reachability_margin(G, sys.Bd, ch.disturbance_rate_bound)
        worst = float(np.min(margin))
        slack = float(np.min(np.asarray(law.alpha) - np.asarray(law.beta) ** 2 / 2))
        if slack <= 0:
            note = (f"alpha - beta^2/2 = {slack:.4g}: on the edge of Theorem 1, no disturbance-rate"
                    " bound C_d > 0 is covered" if slack == 0 else f"alpha - beta^2/2 = {slack:.4g} < 0")
        else:
            rows = np.linalg.norm(G @ sys.Bd, axis=1)
            slacks = np.asarray(law.alpha) - np.asarray(law.beta) ** 2 / 2
            bound = float(np.min(np.where(rows > 0, slacks / np.where(rows > 0, rows, 1), np.inf)))
            note = f"covers C_d up to {bound:.4g}"
        out.append(Check(
            label, "reachability", worst, "> 0", worst > 0,
            f"Theorem 1 with C_d = {ch.disturbance_rate_bound:g}, ||G B_d|| = {np.linalg.norm(G @ sys.Bd, 2):.4g}; {note}",
        ))
    elif isinstance(law, BoundaryLayerLaw):
        g = law.discrete_loop_gain(GB, Ts)
        out.append(Check(label, "layer_loop_gain", g, "< 2", g < 2, f"rho Ts / eps = {law.rho * Ts / law.epsilon:.4g} times lambda_max(GB GB^T)"))
    if ch.gain is not None and ch.gain.gamma is not None:
        out.append(_gamma_check(label, ch))
        out.append(_sliding_hinf_check(label, ch))
    return out


def _gamma_check(label: str, ch: ChannelDesign) -> Check:
    """The nominal loop's H-inf norm, recomputed here from K (independently of the LMI)."""
    g = ch.gain.gamma
    Bw, Cz, Dz = ch.hinf_plant
    sys = ch.system
    achieved = hinf_norm(sys.A + sys.B @ ch.K, Bw, Cz + Dz @ ch.K, np.zeros((Cz.shape[0], Bw.shape[1])))
    return Check(label, "hinf_gamma", achieved, f"<= 1.01 gamma = {1.01 * g:.5g}", achieved <= 1.01 * g,
                 f"nominal loop A + B K (the LMI's); gamma of the LMI {g:.5g}")


def _sliding_hinf_check(label: str, ch: ChannelDesign) -> Check:
    """The H-inf norm from w to z of the loop that runs: the sliding motion (26)."""
    Bw, Cz, Dz = ch.hinf_plant
    sys, G = ch.system, ch.G
    P = np.linalg.solve(G @ sys.B, G @ Bw)  # equivalent control u1 = -(GB)^-1 G Bw w
    n = hinf_norm(sys.A + sys.B @ ch.K, Bw - sys.B @ P, Cz + Dz @ ch.K, -Dz @ P)
    return Check(label, "hinf_sliding", n, "(reported)", None,
                 f"w -> z with the ISM equivalent control (Eq. 26), manifold {ch.manifold}; gamma of the LMI {ch.gain.gamma:.5g}")


def _finite_or_null(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_null(v) for v in obj]
    return obj


def _thresholds(design: Design, thresholds) -> MarginThresholds:
    """Defaults, then the design file's ``verification:`` section, then ``thresholds``."""
    if isinstance(thresholds, MarginThresholds):
        return thresholds
    if thresholds is not None and not isinstance(thresholds, Mapping):
        raise ConfigError(f"thresholds: expected a MarginThresholds or a mapping of overrides, "
                          f"found {type(thresholds).__name__}")
    where = f"{design.source or design.name}: verification"
    t = thresholds_from_mapping(design.margin_thresholds, where)  # checked by the schema already
    return t if thresholds is None else thresholds_from_mapping(asdict(t) | dict(thresholds), "thresholds")


def _describe_loop(loop: ClosedLoop) -> str:
    act = loop.actuators
    if act.is_ideal:
        a = "ideal actuators"
    else:
        kinds = [f"{c.name}: order {c.order}" + (f", rate {c.rate_limit:g}" if c.rate_limit else "")
                 + (f", q {c.quantization:g} (as identity)" if c.quantization else "") for c in act.channels]
        a = f"servos ({'; '.join(kinds)})"
    sens = loop.sensors
    if sens.is_ideal:
        s = "ideal sensors"
    else:
        parts = [f"{g} latency {c.latency} every {c.every}" for g, c in zip(GROUPS, sens.channels)
                 if c.latency or c.every != 1]
        s = f"sensors ({'; '.join(parts) or 'noise/bias only'}; computation delay {sens.computation_delay})"
    return f"plant RK4 step {loop.plant_step:g} s ({loop.substeps} per sample), {a}, {s}"


def _estimator_checks(design: Design, scenario: Scenario | None) -> list[Check]:
    """The estimator's (docs/estimator.md): its two error dynamics converge, and its GNSS
    schedule is the one the scenario's sensors read on (default scenario: ideal sensors)."""
    est = design.estimator
    if est is None:
        return []
    out = []
    for name, M in est.error_dynamics().items():
        rho = float(np.max(np.abs(np.linalg.eigvals(M))))
        per = f"per fix (every {est.gnss_every} samples)" if name == "translation" else "per sample"
        out.append(Check("estimator", f"{name}_error_dynamics", rho, "< 1", bool(rho < 1.0 - UNIT_CIRCLE_TOL),
                         f"spectral radius of the estimation error's transition {per}, F (I - K H) of the steady-state "
                         f"Kalman gain; steady-state sigma {np.round(est.steady_state_sigma()[name], 6).tolist()}"))
    sensors = (Scenario(duration=design.sample_time) if scenario is None else scenario).sensors
    found = [(g, c.every, c.latency) for g, c in zip(GROUPS, sensors.channels) if g in ("position", "velocity")]
    wrong = [f"{g} every {e} latency {lat}" for g, e, lat in found if (e, lat) != (est.gnss_every, est.gnss_latency)]
    if est.computation_delay != sensors.computation_delay:
        wrong.append(f"computation delay {sensors.computation_delay}")
    expected = f"GNSS every {est.gnss_every} latency {est.gnss_latency}, computation delay {est.computation_delay}"
    out.append(Check("estimator", "schedule", float(len(wrong)), "0 mismatches", not wrong,
                     f"the estimator expects {expected}; the scenario's sensors: "
                     + ("as expected" if not wrong else "; ".join(wrong) + " (its fixes would be applied at the wrong "
                        "phase or age: verify with the study of the sensors it was designed for, --study)")))
    return out


def _periodic_margin_checks(loop: ClosedLoop, lin, thresholds: MarginThresholds, period: int) -> list[Check]:
    """A periodic loop's margins in the time domain (module docstring): stability of the
    monodromy matrix with each input's gain, and all inputs' gains at once, multiplied by
    the gain margin's factor both ways, and with the delay margin's samples added."""
    phases = phase_matrices(loop, lin)
    factor = 10.0 ** (thresholds.gain_margin_db / 20.0)
    names = ("col", "lon", "lat", "ped")
    out = []
    how = (f"rho(monodromy)^(1/{period}) of the periodic loop with the gain at the plant input multiplied by "
           f"{factor:.4g} and by 1/{factor:.4g} ({thresholds.gain_margin_db:g} dB both ways; the worse is the value)")
    for i, name in enumerate([*names, "all"]):
        rhos = []
        for g in (factor, 1.0 / factor):
            G = np.full(len(names), g) if name == "all" else np.where(np.arange(len(names)) == i, g, 1.0)
            rhos.append(perturbed_spectral_radius(phases, G))
        worst = max(rhos)
        which = "all inputs at once" if name == "all" else f"input {name} alone"
        out.append(Check("loop", f"periodic_gain_margin[{name}]", worst, "< 1", bool(worst < 1.0 - UNIT_CIRCLE_TOL),
                         f"{how}, {which}: {rhos[0]:.9g} (x{factor:.4g}), {rhos[1]:.9g} (x1/{factor:.4g})"))
    d = int(math.ceil(thresholds.delay_margin_samples))
    rho_d = perturbed_spectral_radius(phases, delay=d)
    out.append(Check("loop", "periodic_delay_margin", rho_d, "< 1", bool(rho_d < 1.0 - UNIT_CIRCLE_TOL),
                     f"rho(monodromy)^(1/{period}) of the periodic loop with {d} more samples of delay at every input "
                     f"(the delay margin's {thresholds.delay_margin_samples:g} samples, rounded up)"))
    out.append(Check("loop", "margins", math.nan, "(phase and disk: not defined)", None,
                     f"the loop is periodic (sensors or estimator every {period} samples): the LTI phase and disk "
                     "margins do not apply to it; its gain and delay margins are checked in the time domain above"))
    return out


def _loop_checks(design: Design, scenario: Scenario | None, thresholds: MarginThresholds) -> list[Check]:
    Ts = design.sample_time
    scenario = Scenario(duration=Ts) if scenario is None else scenario
    loop = ClosedLoop.for_scenario(design, scenario)
    full = linearize_loop(loop)
    if not all(np.all(np.isfinite(M)) for M in (full.jacobian, full.A, full.B, full.C, full.D)):
        bad = int(np.sum(~np.isfinite(full.jacobian)))
        return [Check("loop", "sampled_stability", math.nan, "< 1", False,
                      f"the derivative of the simulated step at hover has {bad} non-finite entries "
                      f"(a law that is not differentiable there); {_describe_loop(loop)}")]
    lin, removed = full.without(loop.controller.discontinuous_state_names)
    period = read_period(loop)
    how = "Jacobian of the simulated step by CasADi AD"
    if period > 1:
        rho = periodic_spectral_radius(loop, lin)
        how += (f"; the loop is periodic (sensors read every {period} samples): rho(J_{period - 1} ... J_0)^(1/{period}), "
                "the monodromy matrix's spectral radius per sample")
    else:
        rho = lin.spectral_radius
    eig = np.linalg.eigvals(lin.jacobian) if lin.jacobian.shape[0] <= 400 else np.array([rho])
    on_circle = np.abs(np.abs(eig) - 1.0) <= UNIT_CIRCLE_TOL
    # a periodic loop's one-phase Jacobian says nothing about its stability: no count from it
    circle = f"; {int(np.sum(on_circle))} eigenvalue(s) on the unit circle" if np.any(on_circle) and period == 1 else ""
    neutral = ""
    if removed:
        neutral = (f"; the states of the sign() sliding law (Eq. 23: {len(removed)}, {', '.join(removed[:3])}, ...) "
                   "neither move nor act at hover in the linearisation (sign has derivative 0; eigenvalue 1): "
                   "removed, their stability is Theorem 1's (reachability)")
    passed = bool(rho < 1.0 - UNIT_CIRCLE_TOL)
    out = [Check("loop", "sampled_stability", rho, "< 1", passed,
                 f"{how}, {lin.jacobian.shape[0]} states; dominant state {lin.dominant_state() if period == 1 else 'n/a'}"
                 f"{circle}{neutral}; {_describe_loop(loop)}")]
    if not passed:
        out.append(Check("loop", "margins", math.nan, "(not computed)", None,
                         f"the margins at the plant input are not computed: the linearised loop is not "
                         f"asymptotically stable (spectral radius {rho:.6g}), and margins of such a loop mean nothing"))
        return out
    if period > 1:
        return out + _periodic_margin_checks(loop, lin, thresholds, period)
    broken = BrokenLoop(lin.A, lin.B, lin.C, lin.D, lin.sample_time)
    omega = frequency_grid(Ts, MARGIN_GRID_PER_DECADE)
    for d in margin_checks(broken, thresholds, omega=omega):
        detail = d["detail"] if math.isfinite(d["value"]) else f"value {d['value']:g}; {d['detail']}"
        out.append(Check("loop", f"{d['name']}[{d['channel']}]", d["value"], d["threshold"], d["passed"], detail))
    return out


def verify(design: Design, scenario: Scenario | None = None,
           thresholds: MarginThresholds | Mapping | None = None) -> Verification:
    """Run every check that applies to ``design``; see the module docstring.

    Parameters
    ----------
    design : Design
    scenario : Scenario, optional
        The loop's plant settings (substeps, flapping, uncertainty) and sensors; its
        reference and wind do not matter (the loop is linearised at hover, no wind).
        Default ``Scenario(duration=Ts)``: the paper's plant, ideal sensors.
    thresholds : MarginThresholds or mapping, optional
        A MarginThresholds replaces the thresholds; a mapping overrides some keys of the
        design file's (``Design.margin_thresholds`` over the defaults).
    """
    Ts = design.sample_time
    checks = _channel_checks("position", design.position, Ts) + _channel_checks("yaw", design.yaw, Ts)
    checks += _estimator_checks(design, scenario)
    checks += _loop_checks(design, scenario, _thresholds(design, thresholds))
    return Verification(design=design.name, sample_time=Ts, checks=tuple(checks))
