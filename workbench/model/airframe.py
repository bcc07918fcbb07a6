"""Airframe description: YAML file format, validated frozen schema and loader.

An *airframe* file holds the physical parameters of the helicopter model of
Jiang, Lin & Song (2019), Section 2:

* ``mass`` :math:`m` and ``gravity`` :math:`g` of Eqs. (1)-(2);
* ``inertia``, the approximate inertia matrix :math:`J` of Eq. (5),
  :math:`J = [[J_{xx}, 0, -J_{xz}], [0, J_{yy}, 0], [-J_{xz}, 0, J_{zz}]]`;
* ``thrust``, the main-rotor thrust model of Eq. (8) as rewritten after Eq. (11),
  :math:`T_m = m (g - Z_w w - Z_{col} \\delta_{col})`;
* ``rotor``, the moment model of Eq. (9), :math:`M_b = J (A \\omega + B u_c)` with
  :math:`u_c = [\\delta_{col}, \\delta_{lon}, \\delta_{lat}, \\delta_{ped}]^T`;
* ``flapping``, the time constant :math:`\\tau_f` of the flapping (servo-loop)
  dynamics of Eq. (38);
* ``actuator_limits`` (optional), saturation bounds of the four commands;
* ``actuators`` (optional), per command the servo: first- or second-order dynamics, rate
  limit, quantisation step (:mod:`workbench.model.actuators`, :meth:`Airframe.actuator_model`).

Every number in the file is checked: finite, of the right type and shape, and
physically usable by the controller (positive mass, gravity and :math:`\\tau_f`;
symmetric positive definite :math:`J`; :math:`Z_{col} \\neq 0` because Eq. (35)
divides by it; an invertible, well conditioned block :math:`B_{(2)}` = columns 2-4
of :math:`B` because Eq. (36) solves with it). Every failure is a
:class:`~workbench.errors.ConfigError` naming the file, the dotted key path (with list
indices, e.g. ``rotor.control_matrix[1][2]``), what was expected and what was found.

Examples
--------
>>> from workbench.model.airframe import load_airframe
>>> af = load_airframe("models/jiang2019.yaml")   # doctest: +SKIP
>>> af.inertia_matrix                               # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from os import PathLike
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import (AfterValidator, BeforeValidator, Field, PrivateAttr, ValidationInfo, field_validator,
                      model_validator)
from pydantic_core import PydanticCustomError

from ..config import Frozen, PositiveReal, Real, found, matrix_shape, read_yaml_file, validate
from .actuators import ActuatorModel, ServoChannel
from .bounds import BOUNDS, _bounded, _described, _magnitude, _range

__all__ = [
    "Airframe",
    "Inertia",
    "Thrust",
    "Rotor",
    "Flapping",
    "ActuatorLimits",
    "Servo",
    "Actuators",
    "load_airframe",
    "airframe_from_dict",
    "MAX_CONDITION_B2",
    "BOUNDS",
]

#: Largest accepted 2-norm condition number of B(2) = columns 2-4 of the control
#: matrix (the cyclic/pedal block inverted in Eq. (36)).
MAX_CONDITION_B2 = 1e8

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

def _pair(value: Any) -> Any:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise PydanticCustomError(
            "limit_shape",
            "expected a pair [lower, upper] of numbers in rad, found {found}",
            {"found": found(value)},
        )
    return value


def _ordered(value: tuple[float, float]) -> tuple[float, float]:
    lower, upper = value
    if not lower < upper:
        raise PydanticCustomError(
            "limit_order",
            "expected lower < upper, found lower = {lower} >= upper = {upper}",
            {"lower": repr(lower), "upper": repr(upper)},
        )
    return value


InertiaEntry = _bounded("inertia")
Matrix3x3 = Annotated[tuple[tuple[_bounded("omega_coefficient"), ...], ...], BeforeValidator(matrix_shape(3, 3))]
Matrix3x4 = Annotated[tuple[tuple[_bounded("control_matrix"), ...], ...], BeforeValidator(matrix_shape(3, 4))]
Limit = Annotated[tuple[_bounded("actuator_limits"), _bounded("actuator_limits")], BeforeValidator(_pair),
                  AfterValidator(_ordered)]



# --------------------------------------------------------------------------- schema


class Inertia(Frozen):
    """Entries of the approximate inertia matrix of Eq. (5), in kg m^2.

    :math:`J = [[J_{xx}, 0, -J_{xz}], [0, J_{yy}, 0], [-J_{xz}, 0, J_{zz}]]` must be
    symmetric positive definite (it is symmetric by construction).
    """

    Jxx: InertiaEntry = Field(description="roll moment of inertia J_xx in kg m^2 (Eq. 5); " + _described("inertia"))
    Jyy: InertiaEntry = Field(description="pitch moment of inertia J_yy in kg m^2 (Eq. 5); " + _described("inertia"))
    Jzz: InertiaEntry = Field(description="yaw moment of inertia J_zz in kg m^2 (Eq. 5); " + _described("inertia"))
    Jxz: InertiaEntry = Field(
        description="product of inertia J_xz in kg m^2 (enters J as -J_xz, Eq. 5); " + _described("inertia"))

    def matrix(self) -> np.ndarray:
        """Return :math:`J` of Eq. (5) as a fresh (3, 3) float64 array, kg m^2."""
        return np.array(
            [[self.Jxx, 0.0, 0.0 - self.Jxz], [0.0, self.Jyy, 0.0], [0.0 - self.Jxz, 0.0, self.Jzz]],
            dtype=np.float64,
        )

    @model_validator(mode="after")
    def _positive_definite(self) -> Inertia:
        with np.errstate(all="ignore"):
            try:
                eig = np.linalg.eigvalsh(self.matrix())
            except (np.linalg.LinAlgError, ValueError):  # pragma: no cover - finite input
                eig = np.full(3, np.nan)
        if not (np.all(np.isfinite(eig)) and np.all(eig > 0.0)):
            raise PydanticCustomError(
                "inertia_not_spd",
                "expected a symmetric positive definite inertia matrix J (Eq. 5), "
                "found eigenvalues {eig} kg m^2",
                {"eig": "[" + ", ".join(f"{e:.6g}" for e in eig) + "]"},
            )
        return self


class Thrust(Frozen):
    """Main-rotor thrust model, :math:`T_m = m (g - Z_w w - Z_{col} \\delta_{col})` (Eq. 8).

    :math:`Z_{col}` must be non-zero: the collective command of Eq. (35) divides by it.
    """

    Z_w: Annotated[Real, AfterValidator(_magnitude("Z_w"))] = Field(
        description="linkage gain ratio of T_m to w in 1/s (Table 1); " + _described("Z_w"))
    Z_col: Annotated[Real, AfterValidator(_magnitude("Z_col"))] = Field(
        description="linkage gain ratio of T_m to delta_col in m/(rad s^2) (Table 1); " + _described("Z_col"))

    @field_validator("Z_col")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0.0:
            raise PydanticCustomError(
                "zero_z_col",
                "expected a non-zero number (thrust could not be commanded: Eq. 35 divides "
                "by Z_col), found 0",
            )
        return value


class Rotor(Frozen):
    """Coefficient matrices of the moment model :math:`M_b = J (A \\omega + B u_c)` (Eq. 9).

    ``omega_coefficient`` is :math:`A` (3x3, 1/s); ``control_matrix`` is :math:`B`
    (3x4, 1/s^2) with columns :math:`u_c = [\\delta_{col}, \\delta_{lon}, \\delta_{lat},
    \\delta_{ped}]`. Its columns 2-4, :math:`B_{(2)}` of Eq. (36), must be invertible
    with a condition number at most :data:`MAX_CONDITION_B2`.
    """

    omega_coefficient: Matrix3x3 = Field(
        description="coefficient A of the body rate omega in Eq. (9), 3x3 matrix in 1/s; entries of "
        + _described("omega_coefficient")
    )
    control_matrix: Matrix3x4 = Field(
        description="coefficient B of u_c = [col, lon, lat, ped] in Eq. (9), 3x4 matrix in 1/s^2; entries of "
        + _described("control_matrix")
    )

    @field_validator("control_matrix")
    @classmethod
    def _b2_invertible(cls, value: tuple[tuple[float, ...], ...]) -> tuple[tuple[float, ...], ...]:
        b2 = np.array(value, dtype=np.float64)[:, 1:4]
        with np.errstate(all="ignore"):
            try:
                s = np.linalg.svd(b2, compute_uv=False)
                cond = float(s[0] / s[-1]) if s[-1] > 0.0 else math.inf
            except (np.linalg.LinAlgError, ValueError):
                cond = math.inf
        if not math.isfinite(cond) or cond > MAX_CONDITION_B2:
            what = "singular" if not math.isfinite(cond) else "numerically singular"
            raise PydanticCustomError(
                "b2_singular",
                "expected columns 2-4 (lon, lat, ped) of the control matrix, the block B(2) "
                "inverted in Eq. (36), to have condition number <= {limit}, found {what} "
                "block with condition number {cond}",
                {"limit": f"{MAX_CONDITION_B2:.0e}", "what": what, "cond": f"{cond:.3e}"},
            )
        return value


class Flapping(Frozen):
    """Flapping (servo-loop) dynamics of Eq. (38)."""

    tau_f: Annotated[PositiveReal, AfterValidator(_range("tau_f"))] = Field(
        description="main-rotor flapping time constant tau_f in s (Eq. 38); " + _described("tau_f"))


class ActuatorLimits(Frozen):
    """Saturation bounds ``[lower, upper]`` in rad of the four commands of :math:`u_c`."""

    col: Limit = Field(description="collective pitch delta_col bounds [lower, upper] in rad")
    lon: Limit = Field(description="longitudinal cyclic delta_lon bounds [lower, upper] in rad")
    lat: Limit = Field(description="lateral cyclic delta_lat bounds [lower, upper] in rad")
    ped: Limit = Field(description="tail-rotor collective delta_ped bounds [lower, upper] in rad")


def _servo_number(name: str):
    return Annotated[PositiveReal, AfterValidator(_range(name))] | None


class Servo(Frozen):
    """The servo of one command (:class:`~workbench.model.actuators.ServoChannel`).

    At most one of ``time_constant`` (first order) and ``natural_frequency`` (second order,
    with ``damping``); a ``rate_limit`` needs one of them, because it limits the servo's rate
    state. Every key is optional: an empty mapping is an ideal actuator.
    """

    time_constant: _servo_number("time_constant") = Field(
        default=None, description="time constant tau in s of a first-order servo; " + _described("time_constant"))
    natural_frequency: _servo_number("natural_frequency") = Field(
        default=None, description="natural frequency wn in rad/s of a second-order servo (needs damping); "
        + _described("natural_frequency"))
    damping: _servo_number("damping") = Field(
        default=None, validate_default=True,
        description="damping ratio zeta of the second-order servo (only with natural_frequency); "
        + _described("damping"))
    rate_limit: _servo_number("rate_limit") = Field(
        default=None, validate_default=True,
        description="largest servo rate R in rad/s (needs time_constant or natural_frequency); "
        + _described("rate_limit"))
    quantization: _servo_number("quantization") = Field(
        default=None, description="quantisation step q of the command in rad; " + _described("quantization"))

    @field_validator("natural_frequency")
    @classmethod
    def _one_order(cls, value: float | None, info: ValidationInfo) -> float | None:
        tau = info.data.get("time_constant")
        if value is not None and tau is not None:
            raise PydanticCustomError(
                "not_both_orders",
                "expected either time_constant (a first-order servo) or natural_frequency (a "
                "second-order servo), not both; found time_constant = {tau} and natural_frequency = {wn}",
                {"tau": repr(tau), "wn": repr(value)},
            )
        return value

    @field_validator("damping")
    @classmethod
    def _with_frequency(cls, value: float | None, info: ValidationInfo) -> float | None:
        if "natural_frequency" not in info.data:
            return value  # natural_frequency itself failed; its error is reported
        wn = info.data["natural_frequency"]
        if value is None and wn is not None:
            raise PydanticCustomError(
                "not_given_damping",
                "expected a damping ratio > 0 with natural_frequency = {wn} (a second-order servo), "
                "found nothing",
                {"wn": repr(wn)},
            )
        if value is not None and wn is None:
            raise PydanticCustomError(
                "not_alone_damping",
                "expected damping only with natural_frequency (the damping of a second-order "
                "servo), found damping = {zeta} without natural_frequency",
                {"zeta": repr(value)},
            )
        return value

    @field_validator("rate_limit")
    @classmethod
    def _with_dynamics(cls, value: float | None, info: ValidationInfo) -> float | None:
        if value is None or not {"time_constant", "natural_frequency"} <= set(info.data):
            return value
        if info.data["time_constant"] is None and info.data["natural_frequency"] is None:
            raise PydanticCustomError(
                "not_without_dynamics",
                "expected time_constant or natural_frequency with rate_limit (the rate limit acts "
                "on the servo's rate state, which a servo without dynamics has not), found "
                "rate_limit = {rate} without servo dynamics",
                {"rate": repr(value)},
            )
        return value

    def channel(self, name: str) -> ServoChannel:
        """This servo as the :class:`~workbench.model.actuators.ServoChannel` of command ``name``."""
        return ServoChannel(name, rate_limit=self.rate_limit, time_constant=self.time_constant,
                            natural_frequency=self.natural_frequency, damping=self.damping,
                            quantization=self.quantization)


class Actuators(Frozen):
    """The servos of the four commands; a command left out is an ideal actuator."""

    col: Servo | None = Field(default=None, description="collective pitch delta_col servo")
    lon: Servo | None = Field(default=None, description="longitudinal cyclic delta_lon servo")
    lat: Servo | None = Field(default=None, description="lateral cyclic delta_lat servo")
    ped: Servo | None = Field(default=None, description="tail-rotor collective delta_ped servo")


class Airframe(Frozen):
    """A validated, frozen airframe of the Jiang, Lin & Song (2019) model, Eqs. (1)-(11).

    Build one with :func:`load_airframe` or :func:`airframe_from_dict`. The matrix
    properties return fresh float64 arrays on every call. :attr:`source` (the file the
    airframe was loaded from) is not part of equality, hashing or :meth:`to_dict`.
    """

    name: str = Field(
        description="identifier [A-Za-z_][A-Za-z0-9_]* (names the airframe in reports and the C header)"
    )
    description: str | None = Field(default=None, description="optional free text")
    mass: Annotated[PositiveReal, AfterValidator(_range("mass"))] = Field(
        description="helicopter mass m in kg (Eq. 2); " + _described("mass"))
    gravity: Annotated[PositiveReal, AfterValidator(_range("gravity"))] = Field(
        description="gravitational acceleration g in m/s^2 (Eq. 2); " + _described("gravity"))
    inertia: Inertia = Field(description="inertia matrix entries in kg m^2 (Eq. 5)")
    thrust: Thrust = Field(description="thrust model coefficients (Eq. 8)")
    rotor: Rotor = Field(description="moment model matrices A and B (Eq. 9)")
    flapping: Flapping = Field(description="flapping dynamics (Eq. 38)")
    actuator_limits: ActuatorLimits | None = Field(
        default=None, description="optional command bounds [lower, upper] in rad"
    )
    actuators: Actuators | None = Field(
        default=None, description="optional servo per command: dynamics, rate limit, quantisation"
    )

    _source: str | None = PrivateAttr(default=None)

    _COMMANDS: ClassVar[tuple[str, ...]] = ("col", "lon", "lat", "ped")

    @field_validator("name", mode="before")
    @classmethod
    def _identifier(cls, value: Any) -> Any:
        if not isinstance(value, str) or _NAME_RE.fullmatch(value) is None:
            raise PydanticCustomError(
                "not_identifier",
                "expected an identifier matching [A-Za-z_][A-Za-z0-9_]* (it names the airframe "
                "in reports and in the generated C header), found {found}",
                {"found": found(value)},
            )
        return value

    @field_validator("description", mode="before")
    @classmethod
    def _text(cls, value: Any) -> Any:
        if value is not None and not isinstance(value, str):
            raise PydanticCustomError(
                "not_text", "expected free text (a string), found {found}", {"found": found(value)}
            )
        return value

    # -- identity ---------------------------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Airframe):
            return NotImplemented
        return type(self) is type(other) and self.__dict__ == other.__dict__

    def __hash__(self) -> int:
        return hash((type(self), tuple(self.__dict__.values())))

    @property
    def source(self) -> str | None:
        """The file this airframe was loaded from, or the ``source`` label given to
        :func:`airframe_from_dict` (``None`` when built directly)."""
        return self._source

    # -- numpy views ------------------------------------------------------------------

    @property
    def inertia_matrix(self) -> np.ndarray:
        """:math:`J` of Eq. (5), (3, 3) float64, kg m^2."""
        return self.inertia.matrix()

    @property
    def omega_coefficient(self) -> np.ndarray:
        """:math:`A` of Eq. (9), (3, 3) float64, 1/s."""
        return np.array(self.rotor.omega_coefficient, dtype=np.float64)

    @property
    def control_matrix(self) -> np.ndarray:
        """:math:`B` of Eq. (9), (3, 4) float64, 1/s^2, columns [col, lon, lat, ped]."""
        return np.array(self.rotor.control_matrix, dtype=np.float64)

    @property
    def actuator_lower(self) -> np.ndarray | None:
        """Lower command bounds [col, lon, lat, ped] in rad, (4,) float64, or ``None``."""
        if self.actuator_limits is None:
            return None
        return np.array([getattr(self.actuator_limits, c)[0] for c in self._COMMANDS], dtype=np.float64)

    @property
    def actuator_upper(self) -> np.ndarray | None:
        """Upper command bounds [col, lon, lat, ped] in rad, (4,) float64, or ``None``."""
        if self.actuator_limits is None:
            return None
        return np.array([getattr(self.actuator_limits, c)[1] for c in self._COMMANDS], dtype=np.float64)

    def actuator_model(self) -> ActuatorModel:
        """The :class:`~workbench.model.actuators.ActuatorModel` of this airframe.

        Ideal channels where ``actuators`` says nothing; amplitude limits from
        ``actuator_limits`` (None when absent).
        """
        servos = self.actuators
        channels = tuple(
            ServoChannel(c) if servos is None or getattr(servos, c) is None else getattr(servos, c).channel(c)
            for c in self._COMMANDS
        )
        return ActuatorModel(channels, lower=self.actuator_lower, upper=self.actuator_upper)

    # -- serialisation ----------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Return a plain dict (lists, floats, strings) accepted by :func:`airframe_from_dict`.

        Optional keys whose value is ``None`` are left out.
        """

        def plain(value: Any) -> Any:
            if isinstance(value, dict):
                return {k: plain(v) for k, v in value.items() if v is not None}
            if isinstance(value, (list, tuple)):
                return [plain(v) for v in value]
            return value

        return plain(self.model_dump(mode="python"))

    def content_hash(self) -> str:
        """Hex SHA-256 of a canonical JSON of :meth:`to_dict` (sorted keys, no spaces).

        Two airframes that compare equal have the same hash; :attr:`source` is ignored.
        """
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def airframe_from_dict(data: Any, source: str = "<dict>") -> Airframe:
    """Validate a plain mapping (as read from YAML) and return an :class:`Airframe`.

    Parameters
    ----------
    data : dict
        The airframe keys described in the module docstring.
    source : str, optional
        Name used in error messages and stored as :attr:`Airframe.source`.

    Returns
    -------
    Airframe

    Raises
    ------
    ConfigError
        If ``data`` is not a mapping or does not match the schema.
    """
    airframe = validate(Airframe, data, source)
    airframe._source = source
    return airframe


def load_airframe(path: str | PathLike[str]) -> Airframe:
    """Read, parse and validate an airframe YAML file.

    Parameters
    ----------
    path : str or path-like
        The YAML file, e.g. ``models/jiang2019.yaml``.

    Returns
    -------
    Airframe
        With :attr:`Airframe.source` set to ``str(path)``.

    Raises
    ------
    ConfigError
        If the file is missing, is a directory, is not UTF-8, is not valid YAML, or its
        content does not match the schema (see :func:`airframe_from_dict`).
    """
    source = str(path)
    data = read_yaml_file(path, "airframe")
    return airframe_from_dict(data, source=source)
