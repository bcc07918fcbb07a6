"""What `workbench inspect` reports about an airframe, as a result object.

:func:`inspect_airframe` is the library function; the CLI only prints its result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .airframe import Airframe
from .helicopter import COMMAND_NAMES, HeliModel
from .linearization import FeedbackLinearization, HoverTrim

__all__ = ["AirframeInspection", "inspect_airframe"]


@dataclass(frozen=True)
class AirframeInspection:
    """Hover trim, hover Jacobian eigenvalues and relative degrees of one airframe."""

    airframe: Airframe
    flapping: bool
    trim: HoverTrim
    hover_eigenvalues: np.ndarray
    relative_degrees: tuple[int, int, int, int]

    def to_text(self) -> str:
        """A plain-text summary for the terminal."""
        af = self.airframe
        fmt = lambda M: "\n".join("      [" + ", ".join(f"{v:10.4g}" for v in row) + "]" for row in np.atleast_2d(M))  # noqa: E731
        lines = [
            f"airframe {af.name}" + (f"  ({af.source})" if af.source else ""),
            f"  mass            {af.mass:g} kg",
            f"  gravity         {af.gravity:g} m/s^2",
            "  inertia J (Eq. 5), kg m^2",
            fmt(af.inertia_matrix),
            f"  Z_w             {af.thrust.Z_w:g} 1/s",
            f"  Z_col           {af.thrust.Z_col:g} m/(rad s^2)",
            "  omega coefficient A (Eq. 9), 1/s",
            fmt(af.omega_coefficient),
            "  control matrix B (Eq. 9) over [col, lon, lat, ped], 1/s^2",
            fmt(af.control_matrix),
            f"  tau_f           {af.flapping.tau_f:g} s (Eq. 38)",
        ]
        if af.actuator_limits is not None:
            lo, hi = af.actuator_lower, af.actuator_upper
            lines.append(
                "  actuator limits " + ", ".join(f"{n} [{a:g}, {b:g}]" for n, a, b in zip(COMMAND_NAMES, lo, hi))
            )
        else:
            lines.append("  actuator limits none")
        t = self.trim
        lines += [
            "",
            f"hover trim (T_m = m g = {t.thrust:.4g} N, residual |x'| = {t.residual:.2e})",
            "  commands  " + ", ".join(f"{n} = {u:.6g}" for n, u in zip(COMMAND_NAMES, t.commands)),
            "",
            f"hover Jacobian eigenvalues ({'with' if self.flapping else 'without'} flapping, Eq. 38)",
        ]
        for ev in sorted(self.hover_eigenvalues, key=lambda z: (z.real, z.imag)):
            lines.append(f"  {ev.real:12.5g} {ev.imag:+12.5g}j")
        rd = self.relative_degrees
        lines += [
            "",
            f"relative degrees (x, y, z, psi) = {rd}  (sum {sum(rd)} = dim of the extended state"
            " [P, V, Theta, omega, T_m, T_m'])",
        ]
        return "\n".join(lines)


def inspect_airframe(airframe: Airframe, *, flapping: bool = True) -> AirframeInspection:
    """Trim the helicopter in hover and linearise it there.

    Parameters
    ----------
    airframe : Airframe
    flapping : bool
        Include the flapping lag of Eq. (38) in the hover Jacobian.
    """
    model = HeliModel(airframe, flapping=flapping)
    lin = FeedbackLinearization(model)
    trim = lin.hover_trim()
    A, _ = model.dynamics_jacobians(trim.state, trim.commands)
    eig = np.linalg.eigvals(np.asarray(A))
    return AirframeInspection(
        airframe=airframe,
        flapping=flapping,
        trim=trim,
        hover_eigenvalues=eig,
        relative_degrees=lin.relative_degrees,
    )
