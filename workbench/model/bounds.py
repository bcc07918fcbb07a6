"""The physical ranges of the airframe numbers, and the validators that check them.

One table, :data:`BOUNDS`, for every number of the airframe file (docs/files.md#airframe-file);
:mod:`workbench.model.airframe` builds its schema fields from it. A range ``(lower, upper,
unit, reason)`` is checked by :func:`_range`, a magnitude ``(limit, unit, reason)`` by
:func:`_magnitude`; :func:`_described` words either for the schema's field descriptions.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator
from pydantic_core import PydanticCustomError

from ..config import Real

__all__ = ["BOUNDS"]


#: Physical ranges of the airframe numbers (SI units). They are wide (a 1 g toy to a
#: heavy-lift helicopter of 56 t is inside), and they keep every product the model forms
#: (m g, J B u_c, T_m / m, ...) far from overflow: ``mass: 1e308`` would make m g infinite.
BOUNDS = {
    "mass": (1e-3, 1e5, "kg", "from a 1 g model to beyond the heaviest helicopter built (56 t)"),
    "gravity": (0.1, 100.0, "m/s^2", "from a small moon to beyond Jupiter's 24.8 m/s^2"),
    "inertia": (1e6, "kg m^2", "a heavy-lift rotorcraft is below 1e6 kg m^2"),
    "Z_w": (1e4, "1/s", "a linkage gain, Table 1 has 0.76 1/s"),
    "Z_col": (1e6, "m/(rad s^2)", "a linkage gain, Table 1 has 131 m/(rad s^2)"),
    "omega_coefficient": (1e4, "1/s", "rate damping, Table 1 has at most 48 1/s"),
    "control_matrix": (1e6, "1/s^2", "control derivatives, Table 1 has at most 1690 1/s^2"),
    "tau_f": (1e-4, 100.0, "s", "a rotor time constant, Eq. (38) has 0.1 s"),
    "actuator_limits": (100.0, "rad", "a command angle"),
    "rate_limit": (1e-3, 1e4, "rad/s", "a servo slew rate; hobby servos slew about 10 rad/s at the arm"),
    "time_constant": (1e-4, 10.0, "s", "a servo time constant, small servos have 0.01-0.1 s"),
    "natural_frequency": (0.1, 1e4, "rad/s", "a servo bandwidth, small servos have 10-100 rad/s"),
    "damping": (1e-3, 100.0, "dimensionless", "a damping ratio, servos have about 0.5-1"),
    "quantization": (1e-9, 1.0, "rad", "a command resolution, a 12-bit servo has about 1e-4 rad"),
}


def _range(name: str):
    """After-validator: ``lower <= value <= upper`` of :data:`BOUNDS` ``[name]``."""
    lower, upper, unit, reason = BOUNDS[name]

    def check(value: float) -> float:
        if not lower <= value <= upper:
            raise PydanticCustomError(
                "limit_range", "expected a number in [{lo}, {hi}] {unit} ({reason}), found {found}",
                {"lo": f"{lower:g}", "hi": f"{upper:g}", "unit": unit, "reason": reason, "found": repr(value)},
            )
        return value

    return check


def _magnitude(name: str):
    """After-validator: ``|value| <= limit`` of :data:`BOUNDS` ``[name]``."""
    limit, unit, reason = BOUNDS[name]

    def check(value: float) -> float:
        if not abs(value) <= limit:
            raise PydanticCustomError(
                "limit_magnitude", "expected a number of magnitude <= {limit} {unit} ({reason}), found {found}",
                {"limit": f"{limit:g}", "unit": unit, "reason": reason, "found": repr(value)},
            )
        return value

    return check


def _described(name: str) -> str:
    bound = BOUNDS[name]
    if len(bound) == 4:
        return f"in [{bound[0]:g}, {bound[1]:g}] {bound[2]}: {bound[3]}"
    return f"magnitude <= {bound[0]:g} {bound[1]}: {bound[2]}"


def _bounded(name: str):
    return Annotated[Real, AfterValidator(_magnitude(name))]
