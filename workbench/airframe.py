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
* ``actuator_limits`` (optional), saturation bounds of the four commands.

Every number in the file is checked: finite, of the right type and shape, and
physically usable by the controller (positive mass, gravity and :math:`\\tau_f`;
symmetric positive definite :math:`J`; :math:`Z_{col} \\neq 0` because Eq. (35)
divides by it; an invertible, well conditioned block :math:`B_{(2)}` = columns 2-4
of :math:`B` because Eq. (36) solves with it). Every failure is a
:class:`~workbench.errors.ConfigError` naming the file, the dotted key path (with list
indices, e.g. ``rotor.control_matrix[1][2]``), what was expected and what was found.

Examples
--------
>>> from workbench.airframe import load_airframe
>>> af = load_airframe("models/jiang2019.yaml")   # doctest: +SKIP
>>> af.inertia_matrix                               # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import re
import reprlib
from os import PathLike
from pathlib import Path
from typing import Annotated, Any, ClassVar

import numpy as np
import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from workbench.errors import ConfigError

__all__ = [
    "Airframe",
    "Inertia",
    "Thrust",
    "Rotor",
    "Flapping",
    "ActuatorLimits",
    "load_airframe",
    "airframe_from_dict",
    "MAX_CONDITION_B2",
]

#: Largest accepted 2-norm condition number of B(2) = columns 2-4 of the control
#: matrix (the cyclic/pedal block inverted in Eq. (36)).
MAX_CONDITION_B2 = 1e8

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

_repr = reprlib.Repr()
_repr.maxstring = 60
_repr.maxother = 60
_repr.maxlist = 6
_repr.maxtuple = 6
_repr.maxdict = 6
_repr.maxlevel = 3


def _found(value: Any) -> str:
    """Describe a found value for an error message: its type and a short repr."""
    if value is None:
        return "null"
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "infinity" if value > 0 else "-infinity"
    if isinstance(value, (list, tuple)):
        return f"{type(value).__name__} {_repr.repr(list(value))}"
    return f"{type(value).__name__} {_repr.repr(value)}"


# --------------------------------------------------------------------------- numbers


def _finite_real(value: Any) -> float:
    """Accept an int or float (not a bool), finite; return it as a float.

    ``-0.0`` is normalised to ``0.0`` so that equal airframes hash equally.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise PydanticCustomError(
            "not_a_number", "expected a finite real number, found {found}", {"found": _found(value)}
        )
    try:
        result = float(value)
    except (OverflowError, ValueError, TypeError):
        raise PydanticCustomError(
            "not_a_number",
            "expected a finite real number, found {found} (not representable as a float)",
            {"found": _found(value)},
        ) from None
    if not math.isfinite(result):
        raise PydanticCustomError(
            "not_finite", "expected a finite real number, found {found}", {"found": _found(result)}
        )
    return result + 0.0


def _positive(value: float) -> float:
    if not value > 0.0:
        raise PydanticCustomError(
            "not_positive", "expected a positive number (> 0), found {found}", {"found": repr(value)}
        )
    return value


Real = Annotated[float, BeforeValidator(_finite_real)]
"""A finite float; ints are accepted, booleans, strings, NaN and infinities are not."""

PositiveReal = Annotated[Real, AfterValidator(_positive)]
"""A finite float strictly greater than zero."""


def _matrix_shape(rows: int, cols: int):
    """Build a before-validator that checks a ``rows x cols`` nested list shape."""

    def check(value: Any) -> Any:
        expected = f"expected {rows}x{cols} matrix (a list of {rows} rows of {cols} numbers)"
        if not isinstance(value, (list, tuple)):
            raise PydanticCustomError("matrix_shape", expected + ", found {found}", {"found": _found(value)})
        if not all(isinstance(row, (list, tuple)) for row in value):
            kinds = [type(row).__name__ for row in value]
            raise PydanticCustomError(
                "matrix_shape",
                expected + ", found {n} rows of types {kinds}",
                {"n": len(value), "kinds": _repr.repr(kinds)},
            )
        lengths = [len(row) for row in value]
        if len(value) != rows or any(n != cols for n in lengths):
            raise PydanticCustomError(
                "matrix_shape",
                expected + ", found {n} rows of lengths {lengths}",
                {"n": len(value), "lengths": _repr.repr(lengths)},
            )
        return value

    return check


def _pair(value: Any) -> Any:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise PydanticCustomError(
            "limit_shape",
            "expected a pair [lower, upper] of numbers in rad, found {found}",
            {"found": _found(value)},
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


Matrix3x3 = Annotated[tuple[tuple[Real, ...], ...], BeforeValidator(_matrix_shape(3, 3))]
Matrix3x4 = Annotated[tuple[tuple[Real, ...], ...], BeforeValidator(_matrix_shape(3, 4))]
Limit = Annotated[tuple[Real, Real], BeforeValidator(_pair), AfterValidator(_ordered)]


# --------------------------------------------------------------------------- schema


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Inertia(_Frozen):
    """Entries of the approximate inertia matrix of Eq. (5), in kg m^2.

    :math:`J = [[J_{xx}, 0, -J_{xz}], [0, J_{yy}, 0], [-J_{xz}, 0, J_{zz}]]` must be
    symmetric positive definite (it is symmetric by construction).
    """

    Jxx: Real = Field(description="roll moment of inertia J_xx in kg m^2 (Eq. 5)")
    Jyy: Real = Field(description="pitch moment of inertia J_yy in kg m^2 (Eq. 5)")
    Jzz: Real = Field(description="yaw moment of inertia J_zz in kg m^2 (Eq. 5)")
    Jxz: Real = Field(description="product of inertia J_xz in kg m^2 (enters J as -J_xz, Eq. 5)")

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


class Thrust(_Frozen):
    """Main-rotor thrust model, :math:`T_m = m (g - Z_w w - Z_{col} \\delta_{col})` (Eq. 8).

    :math:`Z_{col}` must be non-zero: the collective command of Eq. (35) divides by it.
    """

    Z_w: Real = Field(description="linkage gain ratio of T_m to w in 1/s (Table 1)")
    Z_col: Real = Field(description="linkage gain ratio of T_m to delta_col in m/(rad s^2) (Table 1)")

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


class Rotor(_Frozen):
    """Coefficient matrices of the moment model :math:`M_b = J (A \\omega + B u_c)` (Eq. 9).

    ``omega_coefficient`` is :math:`A` (3x3, 1/s); ``control_matrix`` is :math:`B`
    (3x4, 1/s^2) with columns :math:`u_c = [\\delta_{col}, \\delta_{lon}, \\delta_{lat},
    \\delta_{ped}]`. Its columns 2-4, :math:`B_{(2)}` of Eq. (36), must be invertible
    with a condition number at most :data:`MAX_CONDITION_B2`.
    """

    omega_coefficient: Matrix3x3 = Field(
        description="coefficient A of the body rate omega in Eq. (9), 3x3 matrix in 1/s"
    )
    control_matrix: Matrix3x4 = Field(
        description="coefficient B of u_c = [col, lon, lat, ped] in Eq. (9), 3x4 matrix in 1/s^2"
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


class Flapping(_Frozen):
    """Flapping (servo-loop) dynamics of Eq. (38)."""

    tau_f: PositiveReal = Field(description="main-rotor flapping time constant tau_f in s (Eq. 38)")


class ActuatorLimits(_Frozen):
    """Saturation bounds ``[lower, upper]`` in rad of the four commands of :math:`u_c`."""

    col: Limit = Field(description="collective pitch delta_col bounds [lower, upper] in rad")
    lon: Limit = Field(description="longitudinal cyclic delta_lon bounds [lower, upper] in rad")
    lat: Limit = Field(description="lateral cyclic delta_lat bounds [lower, upper] in rad")
    ped: Limit = Field(description="tail-rotor collective delta_ped bounds [lower, upper] in rad")


class Airframe(_Frozen):
    """A validated, frozen airframe of the Jiang, Lin & Song (2019) model, Eqs. (1)-(11).

    Build one with :func:`load_airframe` or :func:`airframe_from_dict`. The matrix
    properties return fresh float64 arrays on every call. :attr:`source` (the file the
    airframe was loaded from) is not part of equality, hashing or :meth:`to_dict`.
    """

    name: str = Field(
        description="identifier [A-Za-z_][A-Za-z0-9_]* (used as a C symbol prefix)"
    )
    description: str | None = Field(default=None, description="optional free text")
    mass: PositiveReal = Field(description="helicopter mass m in kg (Eq. 2)")
    gravity: PositiveReal = Field(description="gravitational acceleration g in m/s^2 (Eq. 2)")
    inertia: Inertia = Field(description="inertia matrix entries in kg m^2 (Eq. 5)")
    thrust: Thrust = Field(description="thrust model coefficients (Eq. 8)")
    rotor: Rotor = Field(description="moment model matrices A and B (Eq. 9)")
    flapping: Flapping = Field(description="flapping dynamics (Eq. 38)")
    actuator_limits: ActuatorLimits | None = Field(
        default=None, description="optional command bounds [lower, upper] in rad"
    )

    _source: str | None = PrivateAttr(default=None)

    _COMMANDS: ClassVar[tuple[str, ...]] = ("col", "lon", "lat", "ped")

    @field_validator("name", mode="before")
    @classmethod
    def _identifier(cls, value: Any) -> Any:
        if not isinstance(value, str) or _NAME_RE.fullmatch(value) is None:
            raise PydanticCustomError(
                "not_identifier",
                "expected an identifier matching [A-Za-z_][A-Za-z0-9_]* (used as a C symbol "
                "prefix), found {found}",
                {"found": _found(value)},
            )
        return value

    @field_validator("description", mode="before")
    @classmethod
    def _text(cls, value: Any) -> Any:
        if value is not None and not isinstance(value, str):
            raise PydanticCustomError(
                "not_text", "expected free text (a string), found {found}", {"found": _found(value)}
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


# --------------------------------------------------------------------------- errors


def _key_path(loc: tuple[Any, ...]) -> str:
    """Format a pydantic location as a dotted key path with list indices."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The schema model found at key path ``loc`` (``()`` is :class:`Airframe`)."""
    model: type[BaseModel] = Airframe
    for part in loc:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            return None
        ann = field.annotation
        candidates = getattr(ann, "__args__", (ann,))
        nested = [c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)]
        if not nested:
            return None
        model = nested[0]
    return model


def _translate(err: dict[str, Any]) -> tuple[str, str]:
    """Turn one pydantic error into (key path, message)."""
    loc = tuple(err.get("loc", ()))
    kind = err.get("type", "")
    value = err.get("input")
    if kind == "missing":
        model = _model_at(loc[:-1])
        field = model.model_fields.get(loc[-1]) if model is not None and loc else None
        what = f": {field.description}" if field is not None and field.description else ""
        return _key_path(loc), f"missing required key; expected {loc[-1]!r}{what}, found nothing"
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1])
        allowed = ", ".join(model.model_fields) if model is not None else "?"
        return _key_path(loc), f"unknown key {loc[-1]!r}; expected one of the allowed keys: {allowed}"
    if kind == "invalid_key":
        return _key_path(loc[:-1]), f"expected string keys, found key {_found(value)}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        model = _model_at(loc)
        keys = f" with keys {', '.join(model.model_fields)}" if model is not None else ""
        return _key_path(loc), f"expected a mapping{keys}, found {_found(value)}"
    if kind.startswith(("not_", "matrix_", "limit_", "inertia_", "zero_", "b2_")):
        return _key_path(loc), err["msg"]
    return _key_path(loc), f"{err.get('msg', 'invalid value')}; found {_found(value)}"


def _config_error(exc: ValidationError, source: str) -> ConfigError:
    errors = exc.errors(include_url=False)
    if not errors:  # pragma: no cover - pydantic always reports at least one
        return ConfigError("invalid airframe", file=source)
    translated = [_translate(e) for e in errors]
    key, message = translated[0]
    rest = translated[1:]
    if rest:
        shown = "; ".join(f"{k or '<top level>'}: {m}" for k, m in rest[:4])
        more = f"; and {len(rest) - 4} more" if len(rest) > 4 else ""
        message += f" [{len(rest)} more error{'s' if len(rest) > 1 else ''}: {shown}{more}]"
    if not key:
        message = "top level: " + message
    return ConfigError(message, file=source, key=key or None)


# --------------------------------------------------------------------------- loading


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader that rejects duplicate keys in a mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    break  # unhashable key: let PyYAML report it
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"found duplicate key {key!r} (first defined at line {first.line + 1})",
                        key_node.start_mark,
                    )
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


def _parse_yaml(text: str, source: str) -> Any:
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = ": ".join(p for p in (exc.context, exc.problem) if p) or "syntax error"
        raise ConfigError(f"malformed YAML{where}: {problem}", file=source) from exc
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow
        before = text[: exc.position]
        line = before.count("\n") + 1
        column = exc.position - (before.rfind("\n") + 1) + 1
        char = exc.character if isinstance(exc.character, int) else ord(str(exc.character)[:1] or "\0")
        raise ConfigError(
            f"malformed YAML at line {line}, column {column}: expected printable text, "
            f"found character #x{char:04x} ({exc.reason})",
            file=source,
        ) from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML: {' '.join(str(exc).split())}", file=source) from exc
    except RecursionError as exc:
        raise ConfigError("malformed YAML: nested too deeply", file=source) from exc
    except (ValueError, TypeError, OverflowError) as exc:  # e.g. a timestamp 2019-02-30
        raise ConfigError(f"malformed YAML: cannot construct a value: {exc}", file=source) from exc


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
    if not isinstance(data, dict):
        found = "an empty document" if data is None else _found(data)
        raise ConfigError(
            f"top level: expected a mapping with keys {', '.join(Airframe.model_fields)}, found {found}",
            file=source,
        )
    try:
        airframe = Airframe.model_validate(data)
    except ValidationError as exc:
        raise _config_error(exc, source) from exc
    except RecursionError as exc:
        raise ConfigError("nested too deeply (cyclic data?)", file=source) from exc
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
    p = Path(path)
    if p.is_dir():
        raise ConfigError("expected an airframe YAML file, found a directory", file=source)
    if not p.exists():
        raise ConfigError("file not found; expected an existing airframe YAML file", file=source)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror or exc}", file=source) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        bad = raw[exc.start : exc.start + 1].hex()
        raise ConfigError(
            f"expected UTF-8 text, found byte 0x{bad} at offset {exc.start} that is not valid UTF-8",
            file=source,
        ) from exc
    data = _parse_yaml(text, source)
    return airframe_from_dict(data, source=source)
