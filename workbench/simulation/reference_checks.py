"""Checks of a reference before a run: finite, bounded values on the grid, and flyable.

A reference is evaluated on the run's sample grid (:func:`check_samples`) and refused when
an entry of ``ref`` (18) is not finite or larger than :data:`REFERENCE_BOUND`
(``exp(1000*t)``, ``t**1e6``, ``log(t)`` at t = 0), or when the acceleration it demands
cannot be flown (:func:`check_flyable`): the rigid body of Eqs. (1)-(2) in NED is
``m P'' = m g e3 - T_m R e3``, so following ``P_d`` needs the thrust
``T_m = m ||g e3 - P_d''||`` with the rotor disc normal along ``g e3 - P_d''``. The thrust
must stay above the controller's guard (:func:`workbench.design.controller.minimum_thrust`)
and the tilt of that vector from ``e3`` below :data:`TILT_LIMIT`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import check_real
from ..design.controller import minimum_thrust
from ..errors import ConfigError
from ..signals import REFERENCE
from .rollout import reference_samples

__all__ = [
    "REFERENCE_BOUND",
    "TILT_LIMIT",
    "FlightDemand",
    "check_flyable",
    "check_samples",
    "flight_demand",
]

#: Largest accepted magnitude of an entry of ``ref`` on the sample grid (m, m/s, ..., rad,
#: rad/s^2): a million metres or a million m/s^4 is no trajectory of a small helicopter,
#: and larger numbers only make the law's products overflow.
REFERENCE_BOUND = 1e6

#: Largest accepted tilt of the demanded specific force from the vertical, deg. Assumption 6
#: needs |phi|, |theta| < 90 deg; 60 deg (a load factor of 2 g in a level turn) leaves the
#: margin the error dynamics need around the reference's attitude.
TILT_LIMIT = 60.0


def _expression_of(reference, index: int) -> str:
    """The reference's own text of the component behind entry ``index`` of ``ref``."""
    summary = reference.summary() if callable(getattr(reference, "summary", None)) else {}
    comp = "xyz"[index % 3] if index < 15 else "psi"
    given = summary.get("parameters", {}).get(comp)  # the user's own text (from_expressions)
    text = given if isinstance(given, str) else summary.get(comp)
    return f"{comp} = {text!r}" if text is not None else comp


def check_samples(reference, t: np.ndarray, *, bound: float = REFERENCE_BOUND) -> np.ndarray:
    """Evaluate ``ref`` (18) on the time grid ``t`` and refuse non-finite or absurd values.

    Parameters
    ----------
    reference : Reference
    t : 1-D array
        The run's sample times, s (``k Ts``, k = 0..N).
    bound : float
        Largest accepted ``|ref|`` entry (default :data:`REFERENCE_BOUND`).

    Returns
    -------
    numpy.ndarray
        ``ref(t_k)``, shape (len(t), 18).

    Raises
    ------
    ConfigError
        Naming the entry (e.g. ``ref_d4x``, the fourth derivative of x_d), the component's
        expression, the first time it fails and the value found.
    """
    bound = check_real(bound, "bound", positive=True)
    t = np.ascontiguousarray(t, dtype=float).reshape(-1)
    with np.errstate(all="ignore"):
        refs = reference_samples(reference, t)
        bad = ~np.isfinite(refs) | (np.abs(refs) > bound)
    rows = np.flatnonzero(bad.any(axis=1))
    if rows.size:
        k = int(rows[0])
        i = int(np.argmax(bad[k]))
        value = float(refs[k, i])
        what = "not finite" if not math.isfinite(value) else f"larger than {bound:g} in magnitude"
        raise ConfigError(
            f"the reference entry {REFERENCE.names[i]} ({_expression_of(reference, i)}) is {value:.6g} "
            f"at t = {t[k]:g} s: {what}; expected finite values of magnitude <= {bound:g} at every "
            "sample time"
        )
    return refs


@dataclass(frozen=True)
class FlightDemand:
    """What a reference asks of the rotor at each sample time (see the module docstring).

    Attributes
    ----------
    t : numpy.ndarray
        Sample times, s.
    specific_force : numpy.ndarray
        ``||g e3 - P_d''||``, m/s^2.
    tilt : numpy.ndarray
        Angle of ``g e3 - P_d''`` from ``e3`` (down), deg.
    """

    t: np.ndarray
    specific_force: np.ndarray
    tilt: np.ndarray


def flight_demand(reference, t: np.ndarray, gravity: float, *, refs: np.ndarray | None = None) -> FlightDemand:
    """The specific force ``||g e3 - P_d''||`` and its tilt from the vertical on the grid ``t``.

    ``m P'' = m g e3 - T_m R e3`` (Eqs. 1-2, NED, thrust along ``-b3``): following ``P_d``
    needs ``T_m R e3 = m (g e3 - P_d'')``, a thrust ``m ||g e3 - P_d''||`` with the disc
    normal ``b3`` along ``g e3 - P_d''``.

    Parameters
    ----------
    reference : Reference
    t : 1-D array
        Sample times, s.
    gravity : float
        g, m/s^2.
    refs : array, optional
        ``ref(t)`` already evaluated (:func:`check_samples`).

    Returns
    -------
    FlightDemand
    """
    g = check_real(gravity, "gravity", positive=True)
    t = np.ascontiguousarray(t, dtype=float).reshape(-1)
    refs = reference_samples(reference, t) if refs is None else np.asarray(refs, dtype=float)
    f = -refs[:, REFERENCE.span("ref_ddx", "ref_ddz")]
    f[:, 2] += g
    norm = np.linalg.norm(f, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        tilt = np.degrees(np.arccos(np.clip(f[:, 2] / norm, -1.0, 1.0)))
    tilt = np.where(norm > 0, tilt, 90.0)  # free fall: no direction, counted as 90 deg
    return FlightDemand(t=t, specific_force=norm, tilt=tilt)


def check_flyable(
    reference,
    t: np.ndarray,
    airframe,
    *,
    tilt_limit: float = TILT_LIMIT,
    refs: np.ndarray | None = None,
) -> FlightDemand:
    """Refuse a reference whose acceleration the airframe cannot fly (module docstring).

    Parameters
    ----------
    reference : Reference
    t : 1-D array
        Sample times, s.
    airframe : Airframe
        Its mass and gravity; the thrust guard is
        :func:`workbench.design.controller.minimum_thrust`.
    tilt_limit : float
        Largest tilt of ``g e3 - P_d''`` from the vertical, deg (default :data:`TILT_LIMIT`).
    refs : array, optional
        ``ref(t)`` already evaluated.

    Returns
    -------
    FlightDemand

    Raises
    ------
    ConfigError
        With the time and the numbers: the thrust ``m ||g e3 - P_d''||`` (N and in g) and
        the tilt at the worst sample, and the limit it breaks.
    """
    limit = check_real(tilt_limit, "tilt_limit", positive=True)
    m, g = float(airframe.mass), float(airframe.gravity)
    demand = flight_demand(reference, t, g, refs=refs)
    thrust = m * demand.specific_force
    guard = minimum_thrust(airframe)

    def numbers(k: int) -> str:
        return (f"at t = {demand.t[k]:.4g} s it demands the thrust m ||g e3 - P_d''|| = {thrust[k]:.4g} N "
                f"({demand.specific_force[k] / g:.3g} g) tilted {demand.tilt[k]:.3g} deg from the vertical")

    if demand.t.size:
        low = int(np.argmin(thrust))
        if not thrust[low] > guard:
            raise ConfigError(f"the reference cannot be flown: {numbers(low)}, at or below the controller's "
                              f"thrust guard of {guard:.4g} N (the law divides by T_m, Eq. 33)")
        worst = int(np.argmax(demand.tilt))
        if demand.tilt[worst] > limit:
            raise ConfigError(f"the reference cannot be flown: {numbers(worst)}, above the tilt limit of "
                              f"{limit:g} deg (Assumption 6 needs |phi|, |theta| < 90 deg, with a margin)")
    return demand
