"""Numerical verification of a design: each check with its value, threshold and verdict.

Checks, per error subsystem (position, Eq. 29; yaw, Eq. 30):

* ``hurwitz``: the largest real part of eig(A + B K) (for BSDO: of the closed loop of the
  error chain with its observers), must be < 0;
* ``sampled_stability``: the spectral radius of the sampled loop (plant held by a ZOH at the
  design's Ts, the law's linear part at the samples), must be < 1;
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

In a notebook a :class:`Verification` shows as one line (its verdict and counts) or as the
checks table with value, threshold and verdict (``_repr_html_``).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import asdict, dataclass, field
from html import escape

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..design.build import ChannelDesign, Design
from ..design.ism import BoundaryLayerLaw, SecondOrderLaw, theorem2_residual
from ..design.synthesis import hinf_norm
from ..notebook import html_table

__all__ = ["Check", "Verification", "verify"]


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
        return json.dumps(self.to_dict(), indent=2, allow_nan=True)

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
    # sampled loop with ZOH at Ts
    n, m = sys.n, sys.m
    M = expm(np.block([[sys.A, sys.B], [np.zeros((m, n + m))]]) * Ts)
    Phi, Gam = M[:n, :n], M[:n, n:]
    Ad = np.block([[Phi + Gam @ Le, Gam @ Lc], [Me, Mc]])
    rho = float(np.max(np.abs(np.linalg.eigvals(Ad))))
    out.append(Check(label, "sampled_stability", rho, "< 1", rho < 1, f"spectral radius of the ZOH loop at Ts = {Ts:g} s"))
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


def verify(design: Design) -> Verification:
    """Run every check that applies to ``design``; see the module docstring."""
    Ts = design.sample_time
    checks = _channel_checks("position", design.position, Ts) + _channel_checks("yaw", design.yaw, Ts)
    return Verification(design=design.name, sample_time=Ts, checks=tuple(checks))
