"""Shared machinery for the workbench's YAML files: validated numbers, error messages, loading.

Every file the workbench reads (airframes, designs, studies) is parsed once, with a safe
YAML loader that rejects duplicate keys, into a frozen pydantic model with
``extra="forbid"``. Every failure is one :class:`~workbench.errors.ConfigError` that names
the file, the dotted key path (with list indices), what was expected and what was found.
"""

from __future__ import annotations

import dataclasses
import inspect
import keyword
import math
import numbers
import os
import re
import reprlib
import stat
from os import PathLike
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import yaml
from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, StrictInt, ValidationError
from pydantic_core import PydanticCustomError

from .errors import ConfigError

__all__ = [
    "write_text_atomic",
    "Frozen",
    "MAX_FILE_BYTES",
    "MAX_SEED",
    "Seed",
    "c_identifier_problem",
    "check_int",
    "check_matrix",
    "check_real",
    "check_seed",
    "defaults",
    "Real",
    "PositiveReal",
    "found",
    "matrix_shape",
    "config_error",
    "parse_yaml",
    "read_yaml_file",
    "validate",
]

_repr = reprlib.Repr()
_repr.maxstring = 60
_repr.maxother = 60
_repr.maxlist = 6
_repr.maxtuple = 6
_repr.maxdict = 6
_repr.maxlevel = 3


def found(value: Any) -> str:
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
            "not_a_number", "expected a finite real number, found {found}", {"found": found(value)}
        )
    try:
        result = float(value)
    except (OverflowError, ValueError, TypeError):
        raise PydanticCustomError(
            "not_a_number",
            "expected a finite real number, found {found} (not representable as a float)",
            {"found": found(value)},
        ) from None
    if not math.isfinite(result):
        raise PydanticCustomError(
            "not_finite", "expected a finite real number, found {found}", {"found": found(result)}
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


def matrix_shape(rows: int, cols: int):
    """Build a before-validator that checks a ``rows x cols`` nested list shape."""

    def check(value: Any) -> Any:
        expected = f"expected {rows}x{cols} matrix (a list of {rows} rows of {cols} numbers)"
        if not isinstance(value, (list, tuple)):
            raise PydanticCustomError("matrix_shape", expected + ", found {found}", {"found": found(value)})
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


def _model_at(root: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The schema model found at key path ``loc`` below ``root`` (``()`` is ``root``)."""
    model: type[BaseModel] = root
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


def _translate(err: dict[str, Any], root: type[BaseModel]) -> tuple[str, str]:
    """Turn one pydantic error into (key path, message)."""
    loc = tuple(err.get("loc", ()))
    kind = err.get("type", "")
    value = err.get("input")
    if kind == "missing":
        model = _model_at(root, loc[:-1])
        field = model.model_fields.get(loc[-1]) if model is not None and loc else None
        what = f": {field.description}" if field is not None and field.description else ""
        return _key_path(loc), f"missing required key; expected {loc[-1]!r}{what}, found nothing"
    if kind == "extra_forbidden":
        model = _model_at(root, loc[:-1])
        allowed = ", ".join(model.model_fields) if model is not None else "?"
        return _key_path(loc), f"unknown key {loc[-1]!r}; expected one of the allowed keys: {allowed}"
    if kind == "invalid_key":
        return _key_path(loc[:-1]), f"expected string keys, found key {found(value)}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        model = _model_at(root, loc)
        keys = f" with keys {', '.join(model.model_fields)}" if model is not None else ""
        return _key_path(loc), f"expected a mapping{keys}, found {found(value)}"
    if kind.startswith(("not_", "matrix_", "limit_", "inertia_", "zero_", "b2_")):
        return _key_path(loc), err["msg"]
    return _key_path(loc), f"{err.get('msg', 'invalid value')}; found {found(value)}"


def config_error(exc: ValidationError, source: str, root: type[BaseModel]) -> ConfigError:
    """Translate pydantic's ValidationError into one-line :class:`ConfigError`.

    The first error leads (file, dotted key path with list indices, expected, found);
    up to four more follow on the same line.
    """
    errors = exc.errors(include_url=False)
    if not errors:  # pragma: no cover - pydantic always reports at least one
        return ConfigError("invalid file", file=source)
    translated = [_translate(e, root) for e in errors]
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


class StrictLoader(yaml.SafeLoader):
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


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text (safe loader, duplicate keys rejected); errors give line and column."""
    try:
        return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - a SafeLoader subclass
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



def check_real(value: Any, what: str, *, positive: bool = False, allow_none: bool = False) -> float | None:
    """A finite real argument of a library call (not a file): ConfigError naming ``what``."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{what}: expected a real number, found {type(value).__name__} {value!r:.40}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{what}: expected a finite number, found {value!r}")
    if positive and not value > 0:
        raise ConfigError(f"{what}: expected a positive number (> 0), found {value!r}")
    return value


_C_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
_C_KEYWORDS = frozenset((
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum",
    "extern", "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return",
    "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void",
    "volatile", "while", "_Bool", "_Complex", "_Imaginary",
))

def c_identifier_problem(name: Any) -> str | None:
    """Why ``name`` cannot prefix C symbols, or None: the one rule for design names and C
    prefixes (an identifier ``[A-Za-z][A-Za-z0-9_]*`` that is not a C or Python keyword)."""
    if not isinstance(name, str) or _C_IDENTIFIER.fullmatch(name) is None:
        return "must be an identifier [A-Za-z][A-Za-z0-9_]*"
    if name in _C_KEYWORDS or keyword.iskeyword(name):
        return "must not be a C or Python keyword"
    return None


def check_int(value: Any, what: str, minimum: int = 0, maximum: int | None = None) -> int:
    """An integer argument of a library call, ``>= minimum`` (and ``<= maximum`` if given):
    ConfigError naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ConfigError(f"{what}: expected an integer >= {minimum}, found {value!r:.40}")
    if maximum is not None and value > maximum:
        raise ConfigError(f"{what}: expected an integer <= {maximum}, found {value!r:.40}")
    return int(value)


#: Largest accepted random seed: every seed is stored as a signed 64-bit integer in the
#: results (the ``.mat`` writer refuses integers of 2**64 and more), so seeds are < 2**63.
MAX_SEED = 2**63 - 1

def _seed(value: int) -> int:
    if not value <= MAX_SEED:
        raise PydanticCustomError(
            "limit_seed", "expected an integer seed 0 <= seed < 2**63, found {found}", {"found": repr(value)}
        )
    return value


Seed = Annotated[StrictInt, Field(ge=0), AfterValidator(_seed)]
"""A seed of a file: an integer 0 <= seed < 2**63 (:data:`MAX_SEED`)."""


def check_seed(value: Any, what: str = "seed") -> int:
    """A random seed argument, 0 <= seed <= :data:`MAX_SEED`: ConfigError naming ``what``."""
    return check_int(value, what, 0, MAX_SEED)


def check_matrix(value: Any, shape: tuple[int, int], what: str) -> np.ndarray:
    """A finite matrix argument of a given shape (read-only copy): ConfigError naming ``what``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{what}: expected a {shape[0]}x{shape[1]} matrix of numbers, "
                          f"found {type(value).__name__}") from None
    if arr.shape != shape:
        raise ConfigError(f"{what}: expected shape {shape}, found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what}: every entry must be finite")
    arr.setflags(write=False)
    return arr


def defaults(obj: Any) -> dict[str, Any]:
    """The default values of a library function's or dataclass's parameters, by name.

    The file schemas take their defaults from here, so that the paper's numbers are written
    once, in the library object that uses them.
    """
    if dataclasses.is_dataclass(obj):
        out = {}
        for f in dataclasses.fields(obj):
            if f.default is not dataclasses.MISSING:
                out[f.name] = f.default
            elif f.default_factory is not dataclasses.MISSING:
                out[f.name] = f.default_factory()
        return out
    return {n: p.default for n, p in inspect.signature(obj).parameters.items()
            if p.default is not inspect.Parameter.empty}


class Frozen(BaseModel):
    """Base of every file schema: immutable, unknown keys rejected."""

    model_config = ConfigDict(frozen=True, extra="forbid")


#: Largest YAML file read (bytes): the workbench's files are a few kB; a larger file is
#: refused before it is read (``/dev/zero`` or a log file named by mistake).
MAX_FILE_BYTES = 4 * 1024 * 1024

_FILE_KINDS = (
    (stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"),
)


def read_yaml_file(path: str | PathLike[str], what: str) -> Any:
    """Read and parse a YAML file; ``what`` names the kind of file (``"airframe"``).

    Only a regular file of at most :data:`MAX_FILE_BYTES` is read: a directory, a device
    (``/dev/zero``), a FIFO (which would block) or a socket is refused without opening it,
    and so is a larger file.
    """
    source = str(path)
    p = Path(path)
    article = "an" if what[:1].lower() in "aeiou" else "a"
    try:
        info = os.stat(p)
    except FileNotFoundError:
        raise ConfigError(f"file not found; expected an existing {what} YAML file", file=source) from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read file: {getattr(exc, 'strerror', None) or exc}", file=source) from None
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"expected {article} {what} YAML file, found a directory", file=source)
    if not stat.S_ISREG(info.st_mode):
        kind = next((name for test, name in _FILE_KINDS if test(info.st_mode)), "not a regular file")
        raise ConfigError(f"expected {article} {what} YAML file (a regular file), found {kind}", file=source)
    if info.st_size > MAX_FILE_BYTES:
        raise ConfigError(f"expected {article} {what} YAML file of at most {MAX_FILE_BYTES} bytes, "
                          f"found {info.st_size} bytes", file=source)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror or exc}", file=source) from exc
    if len(raw) > MAX_FILE_BYTES:  # grew after the stat
        raise ConfigError(f"expected {article} {what} YAML file of at most {MAX_FILE_BYTES} bytes, "
                          f"found more", file=source)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        bad = raw[exc.start : exc.start + 1].hex()
        raise ConfigError(
            f"expected UTF-8 text, found byte 0x{bad} at offset {exc.start} that is not valid UTF-8",
            file=source,
        ) from exc
    return parse_yaml(text, source)


def validate(root: type[BaseModel], data: Any, source: str) -> Any:
    """Validate a parsed mapping against ``root``; every failure is one ConfigError."""
    if not isinstance(data, dict):
        what = "an empty document" if data is None else found(data)
        raise ConfigError(
            f"top level: expected a mapping with keys {', '.join(root.model_fields)}, found {what}",
            file=source,
        )
    try:
        return root.model_validate(data)
    except ValidationError as exc:
        raise config_error(exc, source, root) from exc
    except RecursionError as exc:
        raise ConfigError("nested too deeply (cyclic data?)", file=source) from exc


def write_text_atomic(path: str | PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8, ``\n`` line ends) to ``path`` through a temporary name in its
    directory and :func:`os.replace`, so a reader never sees half a file and a failed write
    leaves the old file as it was; the parent directory is created if needed.

    Raises
    ------
    ConfigError
        Naming the file, if it cannot be written (read-only, full disk, a directory there).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tmp.open("w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        raise ConfigError(f"cannot write: {exc.strerror or exc}", file=str(path)) from exc
    finally:
        tmp.unlink(missing_ok=True)
    return path
