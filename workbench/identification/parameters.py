"""Which airframe numbers an identification estimates: key paths, units, scales, the input that excites each.

A free parameter is named by its key path in the airframe file (docs/files.md#airframe-file):
``thrust.Z_w``, ``rotor.control_matrix[2][3]``, ``flapping.tau_f``, ``inertia.Jxz``,
``mass``. A group key frees all its entries: ``rotor.omega_coefficient`` (the 9 entries of
A), ``rotor.control_matrix`` (the 12 of B), ``inertia`` (J_xx, J_yy, J_zz, J_xz). The default
set is the one a grey-box identification of a small helicopter starts from (Z_w, Z_col, A,
B, tau_f): 24 numbers. Each maps to one entry of the model's parameter vector
(:data:`workbench.model.helicopter.PARAMETER_NAMES`), so the estimator works on
:attr:`~workbench.model.helicopter.HeliModel.dynamics_parametric` and never on a copy of
the equations.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..model.helicopter import PARAMETER_NAMES

__all__ = ["DEFAULT_FREE", "FreeParameter", "KEY_PATHS", "parameter_scales", "resolve_free"]

#: The default free parameters (the issue of the identification: Z_w, Z_col, A, B, tau_f).
DEFAULT_FREE: tuple[str, ...] = ("thrust.Z_w", "thrust.Z_col", "rotor.omega_coefficient",
                                 "rotor.control_matrix", "flapping.tau_f")

_INPUTS = ("col", "lon", "lat", "ped")
_RATE_INPUT = {0: ("p", "lat"), 1: ("q", "lon"), 2: ("r", "ped")}


def _entries() -> dict[str, tuple[str, str, str]]:
    """key path -> (PARAMETER_NAMES entry, unit, what excites it)."""
    out = {
        "mass": ("mass", "kg", "none: the model's motion depends on T_m / m only, so mass is not identifiable "
                 "from motion (fix it from a scale)"),
        "thrust.Z_w": ("Z_w", "1/s", "col (heave velocity w: a collective 3-2-1-1 or sweep)"),
        "thrust.Z_col": ("Z_col", "m/(rad s^2)", "col (a collective 3-2-1-1 or sweep)"),
        "flapping.tau_f": ("tau_f", "s", "lon and lat sweeps reaching 1/tau_f rad/s (the flapping lag, Eq. 38)"),
    }
    for name in ("Jxx", "Jyy", "Jzz", "Jxz"):
        out[f"inertia.{name}"] = (name, "kg m^2", "large simultaneous body rates (the gyroscopic term of Eq. 11: "
                                  "lat or lon together with ped)")
    for i in range(3):
        for j in range(3):
            rate, inp = _RATE_INPUT[j]
            out[f"rotor.omega_coefficient[{i}][{j}]"] = (f"A[{i}][{j}]", "1/s",
                                                        f"{inp} (the body rate {rate}: a {inp} 3-2-1-1 or sweep)")
        for j in range(4):
            out[f"rotor.control_matrix[{i}][{j}]"] = (f"B[{i}][{j}]", "1/s^2",
                                                     f"{_INPUTS[j]} (a {_INPUTS[j]} 3-2-1-1 or sweep)")
    return out


#: Every key path that can be freed: key -> (model parameter name, unit, the input that excites it).
KEY_PATHS: dict[str, tuple[str, str, str]] = _entries()

_GROUPS = {
    "rotor.omega_coefficient": [k for k in KEY_PATHS if k.startswith("rotor.omega_coefficient[")],
    "rotor.control_matrix": [k for k in KEY_PATHS if k.startswith("rotor.control_matrix[")],
    "rotor": [k for k in KEY_PATHS if k.startswith("rotor.")],
    "inertia": [k for k in KEY_PATHS if k.startswith("inertia.")],
    "thrust": ["thrust.Z_w", "thrust.Z_col"],
}
_INDEX_RE = re.compile(r"\[(\d+)\]")


@dataclass(frozen=True)
class FreeParameter:
    """One estimated number.

    Attributes
    ----------
    key : str
        Its key path in the airframe file (``rotor.control_matrix[0][2]``).
    name : str
        Its entry of :data:`~workbench.model.helicopter.PARAMETER_NAMES` (``B[0][2]``).
    index : int
        Position in the model's parameter vector.
    unit : str
    excited_by : str
        The input (and manoeuvre) that would determine it: named in the warnings of a
        parameter the data do not determine.
    """

    key: str
    name: str
    index: int
    unit: str
    excited_by: str


def _normalise(key: str) -> str:
    return _INDEX_RE.sub(lambda m: f"[{int(m.group(1))}]", key.strip().replace(" ", ""))


def resolve_free(keys: Iterable[str] | None = None) -> tuple[FreeParameter, ...]:
    """The free parameters named by ``keys`` (default :data:`DEFAULT_FREE`), groups expanded,
    duplicates dropped, in the order of the model's parameter vector.

    Raises
    ------
    ConfigError
        For a key that is not a parameter of the model (``key`` = ``--free``), naming the
        accepted keys; for an empty set.
    """
    keys = DEFAULT_FREE if keys is None else tuple(keys)
    chosen: set[str] = set()
    for raw in keys:
        if not isinstance(raw, str):
            raise ConfigError(f"expected a key path of the airframe file, found {raw!r}", key="--free")
        key = _normalise(raw)
        if key in _GROUPS:
            chosen.update(_GROUPS[key])
        elif key in KEY_PATHS:
            chosen.add(key)
        else:
            groups = ", ".join(sorted(_GROUPS))
            raise ConfigError(
                f"{raw!r} is not an identifiable parameter; expected one of mass, thrust.Z_w, thrust.Z_col, "
                f"flapping.tau_f, inertia.Jxx/Jyy/Jzz/Jxz, rotor.omega_coefficient[i][j], "
                f"rotor.control_matrix[i][j], or a group ({groups})", key="--free")
    if not chosen:
        raise ConfigError("no free parameter: give at least one key", key="--free")
    out = []
    for key in chosen:
        name, unit, excited = KEY_PATHS[key]
        out.append(FreeParameter(key, name, PARAMETER_NAMES.index(name), unit, excited))
    return tuple(sorted(out, key=lambda f: f.index))


def parameter_scales(free: tuple[FreeParameter, ...], p0: np.ndarray) -> np.ndarray:
    """The scale of each free parameter, so that the optimiser works on numbers of order 1:
    its initial magnitude, or for an initial zero the largest magnitude of its matrix row
    (A, B) times 1e-2, or 1."""
    scales = np.empty(len(free))
    for i, f in enumerate(free):
        v = abs(p0[f.index])
        if v > 0:
            scales[i] = v
            continue
        if f.name.startswith("J"):  # a product of inertia: a tenth of the largest moment
            scales[i] = 0.1 * max(abs(p0[PARAMETER_NAMES.index(n)]) for n in ("Jxx", "Jyy", "Jzz"))
            continue
        row = [abs(p0[PARAMETER_NAMES.index(n)]) for n in PARAMETER_NAMES if n[:4] == f.name[:4]]
        scales[i] = 1e-2 * max(row) if row and max(row) > 0 else 1.0
    return scales
