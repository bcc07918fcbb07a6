"""Loop margins at the plant input of a sampled multi-input loop.

The loop is given broken at the plant input (:class:`BrokenLoop`): ``a`` is the command the
plant gets, ``u`` the command the controller computes; the loop that runs closes it with
``a = u``. With python-control's convention (negative feedback, closed loop L / (1 + L)) the
loop transfer at the plant input is ``L(z) = -(C (zI - A)^-1 B + D)``. Frequencies are in
rad/s and ``z = exp(j w Ts)``, as in python-control; the grid runs from 1e-3 rad/s to the
Nyquist frequency pi / Ts.

* :func:`disk_margins`: the disk margin alpha of each loop break (loop i broken, the others
  closed) and of all loops at once (simultaneous, through the structured singular value of
  ``S + (skew - 1) I / 2`` with one complex scalar per input: python-control's
  ``disk_margins``, which uses slycot's AB13MD, an upper bound of mu, exact up to three
  inputs), with its gain interval and phase equivalents;
* :func:`loop_margins`: per loop break the classical gain margins (upper and lower), phase
  margin, crossover and delay margin;
* :func:`delay_margin`: the smallest extra delay common to all inputs that destabilises the
  loop, from the eigen-loci of ``L(e^{j w Ts})`` crossing the unit circle;
* :func:`margin_checks`: each margin against :class:`MarginThresholds`, as plain dicts with
  the fields of ``checks.Check``.

A delay here multiplies the sampled loop by ``exp(-j w tau)``: exact for a whole number of
samples (``z^-d``); a fraction of a sample is the band-limited delay of the sampled signals,
which a ZOH-held plant delayed in continuous time follows up to its aliases (the exact model
is the modified z-transform, which needs the continuous plant: see tests/test_margins.py).
All margins assume the nominal loop is stable; for an unstable one each margin is 0.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass, fields

import control
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..errors import ConfigError

__all__ = ["BrokenLoop", "DiskMargin", "DiskMargins", "LoopBreak", "DelayMargin", "MarginThresholds",
           "loop_transfer", "closed_loop_matrix", "frequency_grid", "disk_equivalents", "disk_margins",
           "loop_margins", "delay_margin", "margin_checks", "thresholds_from_mapping"]


@dataclass(frozen=True)
class BrokenLoop:
    """The sampled loop broken at the plant input: x+ = A x + B a, u = C x + D a, where a (m) is the
    command applied to the plant and u (m) the command the controller computes from the
    measurements it got; the loop that runs closes it with a = u. Sample time Ts (s)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    sample_time: float
    input_names: tuple[str, ...] = ("col", "lon", "lat", "ped")

    @property
    def m(self) -> int:  # number of inputs
        return np.atleast_2d(self.B).shape[1]


def _matrices(loop: BrokenLoop):
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (loop.A, loop.B, loop.C, loop.D))
    n, m = A.shape[0], B.shape[1]
    if A.shape != (n, n) or B.shape != (n, m) or C.shape != (m, n) or D.shape != (m, m):
        raise ConfigError(f"expected A {n}x{n}, B {n}x{m}, C {m}x{n}, D {m}x{m}; found "
                          f"{A.shape}, {B.shape}, {C.shape}, {D.shape}", key="loop")
    if len(loop.input_names) != m:
        raise ConfigError(f"{m} inputs but {len(loop.input_names)} names {loop.input_names}", key="loop.input_names")
    if not loop.sample_time > 0:
        raise ConfigError(f"expected a positive sample time, found {loop.sample_time!r}", key="loop.sample_time")
    return A, B, C, D


def _broken_at(loop: BrokenLoop, keep) -> control.StateSpace:
    """L of the inputs ``keep`` broken, the other inputs closed (a_j = u_j): from a_keep to -u_keep."""
    A, B, C, D = _matrices(loop)
    keep = list(keep)
    o = [j for j in range(B.shape[1]) if j not in keep]
    M = np.linalg.inv(np.eye(len(o)) - D[np.ix_(o, o)])  # a_o = M (C_o x + D_ok a_k)
    Ak = A + B[:, o] @ M @ C[o]
    Bk = B[:, keep] + B[:, o] @ M @ D[np.ix_(o, keep)]
    Ck = C[keep] + D[np.ix_(keep, o)] @ M @ C[o]
    Dk = D[np.ix_(keep, keep)] + D[np.ix_(keep, o)] @ M @ D[np.ix_(o, keep)]
    return control.ss(Ak, Bk, -Ck, -Dk, loop.sample_time)


def loop_transfer(loop: BrokenLoop) -> control.StateSpace:
    """L(z) = -(C (zI - A)^-1 B + D), discrete with dt = Ts: the loop at the plant input in
    python-control's negative-feedback convention."""
    return _broken_at(loop, range(loop.m))


def closed_loop_matrix(loop: BrokenLoop) -> np.ndarray:
    """The state matrix of the loop closed by a = u: A + B (I - D)^-1 C."""
    A, B, C, D = _matrices(loop)
    return A + B @ np.linalg.solve(np.eye(D.shape[0]) - D, C)


def _stable(loop: BrokenLoop) -> bool:
    return bool(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(loop))), initial=0.0) < 1.0)


def frequency_grid(sample_time: float, per_decade: int = 400) -> np.ndarray:
    """Logarithmic grid (rad/s) from 1e-3 rad/s to the Nyquist frequency pi / Ts, both included."""
    top = math.log10(math.pi / sample_time)
    return np.logspace(-3.0, top, max(int(math.ceil((top + 3.0) * per_decade)), 2) + 1)


# --------------------------------------------------------------------------- disk margins
def disk_equivalents(alpha: float, skew: float = 0.0) -> tuple[float, float, float]:
    """(gain_lower, gain_upper, phase_deg) of a disk margin: the real-axis intercepts of the
    disk and the phase it covers at unit gain. For skew 0: gains (1 - alpha/2) / (1 + alpha/2)
    and its inverse, phase 2 atan(alpha / 2)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = (1 - 0.5 * alpha * (1 - skew)) / (1 + 0.5 * alpha * (1 + skew))
        hi = (1 + 0.5 * alpha * (1 - skew)) / (1 - 0.5 * alpha * (1 + skew))
    if not 0 < hi < np.inf:  # the disk reaches past infinity: every gain increase is covered
        return float(max(lo, 0.0)), math.inf, 90.0 if alpha > 0 else 0.0
    c = (1 + lo * hi) / (lo + hi)
    return float(lo), float(hi), float(np.degrees(np.arccos(c))) if abs(c) < 1 else 0.0


@dataclass(frozen=True)
class DiskMargin:
    """One disk margin: alpha, the frequency (rad/s) of the worst point and its equivalents.

    ``gain_lower``/``gain_upper`` are ratios (``*_db`` in dB), ``phase_deg`` the phase (deg)
    covered in either direction; channel is the input name, or "all" for the simultaneous one.
    """

    channel: str
    alpha: float
    frequency: float
    skew: float
    gain_lower: float
    gain_upper: float
    phase_deg: float

    @property
    def gain_lower_db(self) -> float:
        return 20 * math.log10(self.gain_lower) if self.gain_lower > 0 else -math.inf

    @property
    def gain_upper_db(self) -> float:
        return 20 * math.log10(self.gain_upper)

    @property
    def gain_db(self) -> float:
        """The smaller of the two gain margins in dB magnitude."""
        return min(-self.gain_lower_db, self.gain_upper_db)


@dataclass(frozen=True)
class DiskMargins:
    """Disk margins of every loop break (``loops``, in input order) and of all loops at once."""

    loops: tuple[DiskMargin, ...]
    simultaneous: DiskMargin
    stable: bool


def _alpha(L: control.StateSpace, omega: np.ndarray, skew: float) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.atleast_1d(control.disk_margins(L, np.atleast_1d(omega), skew=skew, returnall=True)[0])


def _refined_min(f, omega: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """(argmin, min) of f, the grid minimum refined between its neighbours (bounded Brent)."""
    i = int(np.argmin(values))
    lo, hi = omega[max(i - 1, 0)], omega[min(i + 1, len(omega) - 1)]
    best = (float(omega[i]), float(values[i]))
    if hi > lo:
        r = minimize_scalar(lambda w: float(f(w)), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-10 * hi})
        if r.fun < best[1]:
            best = (float(r.x), float(r.fun))
    return best


def _disk(L, name: str, omega, skew: float, stable: bool) -> DiskMargin:
    if not stable:
        w, alpha = math.nan, 0.0
    else:
        w, alpha = _refined_min(lambda x: _alpha(L, x, skew)[0], omega, _alpha(L, omega, skew))
    return DiskMargin(name, alpha, w, skew, *disk_equivalents(alpha, skew))


def disk_margins(loop: BrokenLoop, skew: float = 0.0, omega: np.ndarray | None = None) -> DiskMargins:
    """Disk margins at the plant input, per loop break and simultaneous (python-control).

    Parameters
    ----------
    loop : BrokenLoop
    skew : float
        0 the balanced disk (``(S - T) / 2``), 1 for S, -1 for T (python-control's sigma).
    omega : array, optional
        Frequency grid (rad/s); :func:`frequency_grid` by default. The minimum is refined
        between its grid neighbours.

    Returns
    -------
    DiskMargins
        alpha is 0 when the nominal loop is unstable.
    """
    omega = frequency_grid(loop.sample_time) if omega is None else np.asarray(omega, dtype=float)
    stable = _stable(loop)
    loops = tuple(_disk(_broken_at(loop, [i]), name, omega, skew, stable) for i, name in enumerate(loop.input_names))
    return DiskMargins(loops, _disk(loop_transfer(loop), "all", omega, skew, stable), stable)


# --------------------------------------------------------------------------- classical margins
@dataclass(frozen=True)
class LoopBreak:
    """Classical margins of one loop break (input ``channel`` broken, the others closed).

    Gains are ratios (``*_db`` in dB; ``gain_lower`` is 0 when no gain decrease destabilises),
    ``gain_margin_db`` the one of smaller dB magnitude, ``phase_margin_deg`` the one of smaller
    magnitude over the gain crossovers (at ``crossover`` rad/s), ``delay_margin`` the smallest
    PM(w_c) / w_c (s; ``delay_margin_samples`` in samples). inf where there is no crossover.
    """

    channel: str
    gain_upper: float
    gain_lower: float
    phase_crossover: float
    phase_margin_deg: float
    crossover: float
    delay_margin: float
    delay_margin_samples: float
    stable: bool

    @property
    def gain_upper_db(self) -> float:
        return 20 * math.log10(self.gain_upper)

    @property
    def gain_lower_db(self) -> float:
        return 20 * math.log10(self.gain_lower) if self.gain_lower > 0 else -math.inf

    @property
    def gain_margin_db(self) -> float:
        return min(self.gain_upper_db, -self.gain_lower_db)


def _siso_response(L: control.StateSpace, omega) -> np.ndarray:
    """L(e^{j w Ts}) of a SISO loop, by one linear solve per frequency."""
    return _response(L, np.atleast_1d(np.asarray(omega, dtype=float)))[:, 0, 0]


def _roots(f, omega: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The zeros of the real function ``f`` between the grid points where it changes sign."""
    k = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
    return np.array([brentq(f, omega[i], omega[i + 1], xtol=1e-12 * omega[i + 1]) for i in k])


def _one_break(L: control.StateSpace, name: str, stable: bool, omega: np.ndarray | None = None) -> LoopBreak:
    """Classical margins of one SISO loop from its frequency response (no polynomials).

    Gain crossovers are the zeros of |L| - 1, phase crossovers the zeros of Im L with
    Re L < 0 (plus the band's ends z = 1 and z = -1, where L is real), each refined by
    brentq between grid points. (python-control 0.10.2's ``stability_margins`` works on the
    loop's polynomials, whose roots are inaccurate for the 30-state loops here: it found a
    gain crossover at 550 rad/s where |L| = 0.08 on PP's pedal break.)
    """
    Ts = L.dt
    if not stable:
        return LoopBreak(name, 1.0, 1.0, math.nan, 0.0, math.nan, 0.0, 0.0, False)
    omega = frequency_grid(Ts) if omega is None else np.asarray(omega, dtype=float)
    resp = _siso_response(L, omega)
    mag = np.abs(resp)
    wgc = _roots(lambda w: abs(_siso_response(L, w)[0]) - 1.0, omega, mag - 1.0)
    wpc = _roots(lambda w: _siso_response(L, w)[0].imag, omega, resp.imag)
    Lpc = _siso_response(L, wpc) if wpc.size else np.zeros(0, complex)
    neg = Lpc.real < 0
    wpc, gm = wpc[neg], -1.0 / Lpc.real[neg]
    ends = np.array([0.0, math.pi / Ts])
    Lend = []
    for w in ends:  # a pole at z = 1 (an integrator) or z = -1: no crossover there
        try:
            Lend.append(_siso_response(L, w)[0])
        except np.linalg.LinAlgError:
            Lend.append(complex(math.inf))
    for w, v in zip(ends, Lend):  # phase crossovers at the ends of the band
        if np.isfinite(v) and v.real < 0 and abs(v.imag) < 1e-9 * max(1.0, abs(v)):
            gm, wpc = np.append(gm, -1.0 / v.real), np.append(wpc, w)
    ok = np.isfinite(gm) & (gm > 0)
    gm, wpc = gm[ok], wpc[ok]
    up, low = gm > 1, gm < 1
    upper = float(np.min(gm[up])) if up.any() else math.inf
    lower = float(np.max(gm[low])) if low.any() else 0.0
    db = np.abs(20 * np.log10(gm)) if gm.size else np.array([])
    w_pc = float(wpc[np.argmin(db)]) if gm.size else math.nan
    if wgc.size:
        pm = np.mod(np.degrees(np.angle(_siso_response(L, wgc))) + 180.0 + 180.0, 360.0) - 180.0  # in [-180, 180)
        k = int(np.argmin(np.abs(pm)))
        pm_deg, w_c = float(pm[k]), float(wgc[k])
        lag = np.radians(np.mod(pm, 360.0))  # the phase a delay must add, in [0, 2 pi)
        tau = float(np.min(lag / wgc))
    else:
        pm_deg, w_c, tau = math.inf, math.nan, math.inf
    return LoopBreak(name, upper, lower, w_pc, pm_deg, w_c, tau, tau / Ts, True)


def loop_margins(loop: BrokenLoop, omega: np.ndarray | None = None) -> list[LoopBreak]:
    """Gain, phase and delay margins of each loop break (the SISO loop from a_i to -u_i,
    the other inputs closed), from its frequency response on ``omega`` (default
    :func:`frequency_grid`), crossings refined by root finding (:func:`_one_break`)."""
    stable = _stable(loop)
    return [_one_break(_broken_at(loop, [i]), name, stable, omega) for i, name in enumerate(loop.input_names)]


# --------------------------------------------------------------------------- delay margin
@dataclass(frozen=True)
class DelayMargin:
    """The smallest extra delay common to all inputs that destabilises the loop.

    ``seconds`` (``samples`` = seconds / Ts), the frequency (rad/s) where the eigen-locus
    ``locus`` (rank by modulus at that frequency, 0 the largest) crosses the unit circle, the
    ``eigenvalue`` of L there and ``direction``, the input its eigenvector weighs most.
    ``seconds`` is inf when no eigen-locus crosses the circle, 0 when the loop is unstable.
    """

    seconds: float
    samples: float
    frequency: float
    locus: int
    eigenvalue: complex
    direction: str


def _response(L: control.StateSpace, omega: np.ndarray) -> np.ndarray:
    """L(e^{j w Ts}) for each w: array (len(omega), m, m)."""
    z = np.exp(1j * np.asarray(omega) * L.dt)
    n = L.A.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(n) - L.A, np.broadcast_to(L.B, (len(z),) + L.B.shape))
    return L.C @ X + L.D


def delay_margin(loop: BrokenLoop, omega: np.ndarray | None = None) -> DelayMargin:
    """Delay margin common to all inputs, from the eigen-loci of L crossing the unit circle.

    On the grid (:func:`frequency_grid` by default) the k-th largest eigenvalue modulus of
    ``L(e^{j w Ts})``, continuous in w, is scanned for crossings of 1, each refined by
    ``brentq``. At a crossing w with eigenvalue lambda the delay that turns lambda into -1 is
    ``tau = mod(arg(lambda) + pi, 2 pi) / w``; the margin is the smallest tau.
    """
    Ts = loop.sample_time
    omega = frequency_grid(Ts) if omega is None else np.asarray(omega, dtype=float)
    if not _stable(loop):
        return DelayMargin(0.0, 0.0, math.nan, -1, complex("nan"), "")
    L = loop_transfer(loop)

    def moduli(w):
        return np.sort(np.abs(np.linalg.eigvals(_response(L, np.atleast_1d(w)))), axis=-1)[..., ::-1]

    grid = moduli(omega) - 1.0
    best = DelayMargin(math.inf, math.inf, math.nan, -1, complex("nan"), "")
    for k in range(grid.shape[1]):
        f = grid[:, k]
        roots = list(omega[f == 0.0])
        for i in np.flatnonzero(f[:-1] * f[1:] < 0):
            roots.append(brentq(lambda w: moduli(w)[0, k] - 1.0, omega[i], omega[i + 1], xtol=1e-14, rtol=1e-14))
        for w in roots:
            lam, vec = np.linalg.eig(_response(L, np.atleast_1d(w))[0])
            j = int(np.argmin(np.abs(np.abs(lam) - 1.0)))
            tau = float(np.mod(np.angle(lam[j]) + math.pi, 2 * math.pi) / w) if w > 0 else math.inf
            if tau < best.seconds:
                best = DelayMargin(tau, tau / Ts, float(w), k, complex(lam[j]),
                                   loop.input_names[int(np.argmax(np.abs(vec[:, j])))])
    return best


# --------------------------------------------------------------------------- thresholds, checks
@dataclass(frozen=True)
class MarginThresholds:
    """Required margins (every value > 0).

    Attributes
    ----------
    gain_margin_db : float
        6 dB per loop break, both ways (MIL-F-9490D practice for flight control).
    phase_margin_deg : float
        45 deg per loop break (MIL-F-9490D).
    disk_margin_loop, disk_margin_all : float
        alpha of each loop break and of all loops at once: 2/3, the balanced disk that
        covers gains in [1/2, 2] (+-6.02 dB) or +-36.87 deg at once, i.e. the disk through
        the 6 dB points of the classical requirement (a disk allows gain and phase to vary
        together, so it cannot reach 45 deg too without asking more than 6 dB).
    delay_margin_samples : float
        2 samples of extra delay common to all inputs (one of computation and one of
        transport, say, beyond what the loop already models).
    """

    gain_margin_db: float = 6.0
    phase_margin_deg: float = 45.0
    disk_margin_loop: float = 2.0 / 3.0
    disk_margin_all: float = 2.0 / 3.0
    delay_margin_samples: float = 2.0


def thresholds_from_mapping(d: dict, where: str) -> MarginThresholds:
    """MarginThresholds from a mapping of overrides (the other keys keep their defaults).

    Raises
    ------
    ConfigError
        naming ``where`` and the key: a key that is not a field, a value that is not a
        finite real > 0, or a disk margin of 2 or more (no balanced disk is that large).
    """
    if not isinstance(d, dict):
        raise ConfigError(f"expected a mapping, found {type(d).__name__}", file=where)
    names = [f.name for f in fields(MarginThresholds)]
    out = {}
    for key, value in d.items():
        if key not in names:
            raise ConfigError(f"unknown key {key!r}; expected one of {', '.join(names)}", file=where, key=str(key))
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or not value > 0:
            raise ConfigError(f"expected a finite positive number, found {value!r:.40}", file=where, key=key)
        if key.startswith("disk_margin") and value >= 2:
            raise ConfigError(f"expected a disk margin alpha < 2, found {value!r}", file=where, key=key)
        out[key] = float(value)
    return MarginThresholds(**out)


def _entry(channel, name, value, threshold, passed, detail) -> dict:
    return dict(channel=channel, name=name, value=float(value), threshold=threshold, passed=bool(passed), detail=detail)


def _db(x: float) -> str:
    return f"{x:+.3g} dB"


def margin_checks(loop: BrokenLoop, thresholds: MarginThresholds | None = None,
                  omega: np.ndarray | None = None) -> list[dict]:
    """Each margin against its threshold, as dicts with the fields of ``checks.Check``.

    ``omega`` is the frequency grid of the disk and delay margins (:func:`frequency_grid` by
    default; their minima and crossings are refined between grid points).

    Values: disk_margin alpha (detail: its gain and phase equivalents), gain_margin dB (the
    smaller in magnitude of the upper and lower margins), phase_margin deg, delay_margin s
    (detail: samples). Disk margins per input and "all"; gain and phase margins per input;
    delay margin "all".
    """
    t = MarginThresholds() if thresholds is None else thresholds
    Ts = loop.sample_time
    unstable = "" if _stable(loop) else "closed loop unstable; "
    dm = disk_margins(loop, omega=omega)
    out = []
    for d, need in [(d, t.disk_margin_loop) for d in dm.loops] + [(dm.simultaneous, t.disk_margin_all)]:
        g = disk_equivalents(need)
        out.append(_entry(d.channel, "disk_margin", d.alpha,
                          f">= {need:.4g} (gain {_db(20 * math.log10(g[1]))}, phase {g[2]:.4g} deg)", d.alpha >= need,
                          unstable + f"{'simultaneous, ' if d.channel == 'all' else ''}gain "
                          f"[{_db(d.gain_lower_db)}, {_db(d.gain_upper_db)}] or phase +-{d.phase_deg:.4g} deg, "
                          f"at {d.frequency:.4g} rad/s"))
    for b in loop_margins(loop, omega):
        out.append(_entry(b.channel, "gain_margin", b.gain_margin_db, f">= {t.gain_margin_db:g} dB",
                          b.stable and b.gain_margin_db >= t.gain_margin_db,
                          unstable + f"upper {_db(b.gain_upper_db)}, lower {_db(b.gain_lower_db)}"
                          f" (phase crossover {b.phase_crossover:.4g} rad/s), other loops closed"))
        out.append(_entry(b.channel, "phase_margin", b.phase_margin_deg, f">= {t.phase_margin_deg:g} deg",
                          b.stable and abs(b.phase_margin_deg) >= t.phase_margin_deg,
                          unstable + f"at crossover {b.crossover:.4g} rad/s; delay margin of this break "
                          f"{b.delay_margin:.4g} s = {b.delay_margin_samples:.3g} samples"))
    dl = delay_margin(loop, omega=omega)
    need = t.delay_margin_samples * Ts
    out.append(_entry("all", "delay_margin", dl.seconds, f">= {t.delay_margin_samples:g} samples = {need:.4g} s",
                      dl.seconds >= need,
                      unstable + f"{dl.samples:.4g} samples, common to all inputs; eigen-locus {dl.locus} "
                      f"(mostly {dl.direction or '-'}) crosses |lambda| = 1 at {dl.frequency:.4g} rad/s"))
    return out
