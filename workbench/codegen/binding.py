"""Load a compiled controller library into Python through ctypes (for tests and SIL runs)."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ..errors import CodegenError
from .build import read_manifest

__all__ = ["CStep", "CStepFunction", "CompiledController", "load_c"]

_D = ctypes.c_double
#: The C real type of a generated library (its manifest's ``real``) in ctypes and NumPy.
_REAL = {"double": (ctypes.c_double, np.float64), "float": (ctypes.c_float, np.float32)}


def _real(desc: dict[str, Any]):
    real = desc.get("real", "double")
    if real not in _REAL:
        raise CodegenError(f"expected the manifest's real type 'double' or 'float', found {real!r}")
    return _REAL[real]


class CStep(NamedTuple):
    """One call of ``<name>_step``: what the C wrote, and its return code.

    On a status other than 0 the C writes nothing: ``state_next`` is then the input state
    and ``u_c``, ``aux`` are NaN.
    """

    u_c: np.ndarray
    state_next: np.ndarray
    aux: np.ndarray
    status: int


class CStepFunction(ca.Callback):
    """The C ``<name>_step`` as a CasADi Function with the signature of ``Controller.step``.

    ``(state, meas, ref) -> (u_c, state_next, aux, status)``, evaluated by one ctypes call,
    so the C library can stand in for the CasADi Function inside a CasADi graph (the
    simulator's closed loop: software in the loop). On a guard status the C writes nothing:
    ``state_next`` is ``state`` and ``u_c``, ``aux`` are NaN. No derivatives. Keep this
    object alive as long as a Function built on it is used (CasADi's Callback rule).
    """

    def __init__(self, compiled: CompiledController, name: str | None = None):
        ca.Callback.__init__(self)
        self._compiled = compiled
        d = compiled.description
        self._sizes_in = (d["n_state"], d["n_meas"], d["n_ref"])
        self._sizes_out = (d["n_u"], d["n_state"], d["n_aux"], 1)
        self.construct(name or f"{compiled.name}_c_step", {})

    def get_n_in(self):
        return 3

    def get_n_out(self):
        return 4

    def get_name_in(self, i):
        return ("state", "meas", "ref")[i]

    def get_name_out(self, i):
        return ("u_c", "state_next", "aux", "status")[i]

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._sizes_in[i], 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self._sizes_out[i], 1)

    def eval(self, arg):
        r = self._compiled.step(*(np.asarray(a, dtype=float).ravel() for a in arg))
        return [ca.DM(r.u_c), ca.DM(r.state_next), ca.DM(r.aux), ca.DM(float(r.status))]


def _structs(desc: dict[str, Any]):
    def struct(name, fields):
        return type(name, (ctypes.Structure,), {"_fields_": fields})

    _D, _ = _real(desc)
    state = struct(f"{desc['name']}_state", [("x", _D * desc["n_state"])])
    meas = struct(f"{desc['name']}_meas", [(f["name"], _D * f["size"]) for f in desc["meas_fields"]])
    ref_fields = []
    for f in desc["ref_fields"]:
        t = _D
        for k in reversed(f["shape"]):
            t = t * k
        ref_fields.append((f["name"], t))
    ref = struct(f"{desc['name']}_ref", ref_fields)
    out = struct(f"{desc['name']}_out", [("u_c", _D * desc["n_u"]), ("aux", _D * desc["n_aux"])])
    return state, meas, ref, out


@dataclass(frozen=True, eq=False)
class CompiledController:
    """The C controller of one generated directory, callable from Python.

    Use :func:`load_c`. :meth:`step` mirrors ``Controller.step``: (state, meas, ref) in,
    (u_c, state_next, aux, status) out, as numpy arrays, one C call per step.
    """

    name: str
    library: Path
    description: dict
    _lib: Any
    _types: tuple

    @property
    def n_state(self) -> int:
        return int(self.description["n_state"])

    @property
    def sample_time(self) -> float:
        return float(self.description["sample_time"])

    def initial_state(self) -> np.ndarray:
        """The state ``<name>_init`` writes."""
        state_t = self._types[0]
        s = state_t()
        rc = self._init(ctypes.byref(s))
        if rc != 0:
            raise CodegenError(f"{self.name}_init returned {rc}")
        return np.ctypeslib.as_array(s.x).copy()

    @property
    def _init(self):
        return getattr(self._lib, f"{self.name}_init")

    @property
    def _step(self):
        return getattr(self._lib, f"{self.name}_step")

    def casadi_function(self, name: str | None = None) -> CStepFunction:
        """This library's step as a CasADi Function (see :class:`CStepFunction`)."""
        return CStepFunction(self, name)

    def step(self, state, meas, ref) -> CStep:
        """One ``<name>_step`` on copies of the inputs (the caller's arrays are not touched).

        The structs are plain arrays of the library's real type (their sizes are checked
        when loading), so contiguous arrays of it are passed as they are: a single-precision
        library gets its inputs rounded to float (as a caller in C would pass them) and its
        outputs are widened exactly to float64.
        """
        d = self.description
        _, dt = _real(d)
        x = np.array(state, dtype=dt).reshape(-1)
        m = np.ascontiguousarray(meas, dtype=dt).reshape(-1)
        r = np.ascontiguousarray(ref, dtype=dt).reshape(-1)
        for label, v, n in (("state", x, d["n_state"]), ("meas", m, d["n_meas"]), ("ref", r, d["n_ref"])):
            if v.size != n:
                raise ValueError(f"{label} must have length {n}, got {v.size}")
        nu = d["n_u"]
        o = np.full(nu + d["n_aux"], np.nan, dtype=dt)
        status = int(self._step(x.ctypes.data, m.ctypes.data, r.ctypes.data, o.ctypes.data))
        o = o.astype(np.float64)
        return CStep(u_c=o[:nu].copy(), state_next=x.astype(np.float64), aux=o[nu:].copy(), status=status)


def load_c(library: str | PathLike[str]) -> CompiledController:
    """Load ``lib<name>.so`` (or the directory holding it and its ``<name>.json``).

    Parameters
    ----------
    library : path
        The shared library from :func:`~workbench.codegen.build_c`, or its directory.
    """
    path = Path(library)
    directory = path if path.is_dir() else path.parent
    desc = read_manifest(directory)
    lib_path = directory / desc["libraries"]["shared"] if path.is_dir() else path
    try:
        lib = ctypes.CDLL(str(lib_path.resolve()))
    except OSError as exc:
        raise CodegenError(f"cannot load {lib_path}: {exc} (run build_c first?)") from exc
    types = _structs(desc)
    state_t = types[0]
    name = desc["name"]
    init = getattr(lib, f"{name}_init")
    init.argtypes = [ctypes.POINTER(state_t)]
    init.restype = ctypes.c_int
    step = getattr(lib, f"{name}_step")
    step.argtypes = [ctypes.c_void_p] * 4  # addresses of contiguous arrays of the real type (see step)
    step.restype = ctypes.c_int
    for t, n in zip(types, (desc["n_state"], desc["n_meas"], desc["n_ref"], desc["n_u"] + desc["n_aux"]), strict=True):
        size = ctypes.sizeof(_real(desc)[0])
        if ctypes.sizeof(t) != size * n:
            raise CodegenError(f"{t.__name__} has {ctypes.sizeof(t)} bytes, expected {size * n}")
    return CompiledController(name=name, library=lib_path, description=desc, _lib=lib, _types=types)
