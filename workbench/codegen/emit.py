"""Emit the C library of one design: the math through CasADi, the glue through templates.

Two layers, as acados_template does it:

* the control law, :attr:`Controller.step <workbench.design.controller.Controller.step>`, goes
  through CasADi's own code generator (:class:`casadi.CodeGenerator`); the workbench never
  writes a second copy of the law;
* the glue (the public header, the guarded ``step`` wrapper, the example ``main.c``, the
  ``Makefile``, ``CMakeLists.txt`` and ``README.md``) is rendered from jinja2 templates, all
  from ONE description dict of the design (:func:`describe`), which is also written beside
  the code as ``<name>.json``.

Every C symbol is prefixed with the design's name (the CasADi-generated ones with
``<name>_law``), so several designs link into one binary.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2
import numpy as np

from .. import __version__
from .. import signals as sig
from ..config import c_identifier_problem
from ..design.controller import (
    COS_MIN,
    N_MEAS,
    STATUS_ATTITUDE,
    STATUS_OK,
    STATUS_THRUST,
    T_MIN_FRACTION,
    minimum_thrust,
)
from ..errors import CodegenError
from ..model.linearization import REF_SIZE
from .law import check_clean, clean_law, clean_law_header

__all__ = [
    "MEAS_FIELDS",
    "REF_FIELDS",
    "STATUS_BAD_ARGUMENT",
    "STATUS_CODES",
    "STATUS_NONFINITE",
    "PRECISIONS",
    "STRICT_FLAGS",
    "CodegenResult",
    "attach_precision",
    "describe",
    "generate_c",
]

#: Status of the C step when an input or an output is NaN or infinite (not a status of the
#: CasADi Function, which has no such case: the C wrapper adds it).
STATUS_NONFINITE = 3
#: Returned by the C functions when a pointer argument is NULL (API misuse, not a status).
STATUS_BAD_ARGUMENT = -1
#: The status codes of the C API, by name; 0..2 are those of ``Controller.step``'s output.
STATUS_CODES: Mapping[str, int] = {
    "OK": STATUS_OK,
    "THRUST": STATUS_THRUST,
    "ATTITUDE": STATUS_ATTITUDE,
    "NONFINITE": STATUS_NONFINITE,
}

#: Fields of ``<name>_meas``: (C name, length, meaning); concatenated they are ``meas``.
MEAS_FIELDS: tuple[tuple[str, int, str], ...] = (
    ("P", sig.P.stop - sig.P.start, "position [x, y, z], m, earth frame (z down)"),
    ("V", sig.V.stop - sig.V.start, "velocity [u, v, w], m/s, earth frame (w down)"),
    ("Theta", sig.THETA.stop - sig.THETA.start, "Euler angles [phi, theta, psi], rad (Z-Y-X, body to earth)"),
    ("omega", sig.OMEGA.stop - sig.OMEGA.start, "body rates [p, q, r], rad/s"),
)
#: Fields of ``<name>_ref``: (C name, shape, meaning); concatenated (row major) they are ``ref``.
REF_FIELDS: tuple[tuple[str, tuple[int, ...], str], ...] = (
    ("P_d", (sig.REF_DERIVATIVES, 3), "P_d[k][axis]: k-th time derivative of the position reference, m/s^k, k = 0..4"),
    ("psi_d", (sig.REF_YAW.stop - sig.REF_YAW.start,), "psi_d, psi_d', psi_d'': yaw reference and its derivatives, rad/s^k"),
)

_TEMPLATES = Path(__file__).with_name("templates")

#: Warnings every generated file compiles clean under (gcc and clang), as errors.
STRICT_FLAGS: tuple[str, ...] = (
    "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wmissing-prototypes",
    "-Wstrict-prototypes", "-Wshadow", "-Werror",
)


@dataclass(frozen=True)
class CodegenResult:
    """What :func:`generate_c` wrote.

    Attributes
    ----------
    name : str
        The C prefix of every symbol (``<name>_step``, ``<name>_state``, ...).
    out_dir : Path
        The directory the files are in.
    files : Mapping[str, Path]
        Every file written, by role: ``header``, ``source`` (the guarded API), ``law_source``
        and ``law_header`` (CasADi-generated), ``example`` (``main.c``), ``example_input``
        (a short CSV for it), ``makefile``, ``cmake``, ``readme``, ``manifest`` (the
        description as JSON).
    description : Mapping[str, Any]
        The one description dict every template was rendered from (see :func:`describe`).
    """

    name: str
    out_dir: Path
    files: Mapping[str, Path]
    description: Mapping[str, Any] = field(repr=False)

    @property
    def paths(self) -> tuple[Path, ...]:
        """Every file written, in a stable order."""
        return tuple(self.files.values())

    @property
    def sources(self) -> tuple[Path, ...]:
        """The C sources of the library (without the example)."""
        return (self.files["source"], self.files["law_source"])


# ----------------------------------------------------------------------------- helpers
def _check_name(name: str) -> str:
    problem = c_identifier_problem(name)
    if problem is not None:
        raise CodegenError(f"the C prefix {problem} (it prefixes every C symbol), got {name!r}")
    return name


def _macro(prefix: str, label: str) -> str:
    """``'P_sigma[0]'`` -> ``'P_SIGMA_0'``: a macro-safe upper-case suffix."""
    return prefix + re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_").upper()


def _macros(prefix: str, labels, what: str) -> list[str]:
    macros = [_macro(prefix, s) for s in labels]
    if len(set(macros)) != len(macros):
        dup = sorted({m for m in macros if macros.count(m) > 1})
        raise CodegenError(f"the {what} names {list(labels)} map to clashing C macros {dup}; rename them")
    return macros


def _c_double(value: float) -> str:
    """A C double literal that round-trips exactly (Python's ``repr`` is shortest-exact)."""
    v = float(value)
    if not np.isfinite(v):
        raise CodegenError(f"expected a finite number to bake into the C code, got {v!r}")
    text = repr(v)
    return text if any(c in text for c in ".eE") else text + ".0"


def _c_real(value: float, precision: str) -> str:
    """A C literal of the library's real type: :func:`_c_double`, or the shortest ``float``
    literal that round-trips to the float nearest ``value`` (with the ``f`` suffix)."""
    if precision == "double":
        return _c_double(value)
    v = float(value)
    if not np.isfinite(np.float32(v)):
        raise CodegenError(f"expected a number finite in single precision to bake into the C code, got {v!r}")
    text = str(np.float32(v))  # NumPy's shortest repr that round-trips in float
    return (text if any(c in text for c in ".eE") else text + ".0") + "f"


#: The precisions of :func:`generate_c`: the C type of every real of the library.
PRECISIONS: Mapping[str, str] = {"double": "double", "single": "float"}


def _check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise CodegenError(f"expected precision 'double' or 'single', got {precision!r}")
    return precision


def _sha256_file(path: str | None) -> str | None:
    if path is None:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _law_function(step: ca.Function, law_name: str) -> ca.Function:
    """``step`` under the C name ``law_name``: the same SX graph, traced once more.

    The public C API owns ``<name>_step``, the name CasADi would give the Function, so the
    generated math is named ``<name>_law``. Evaluating an SX Function on its own symbolic
    inputs returns its expression graph, so the algorithm is the Function's, not a copy.
    """
    sym = step.sx_in()
    return ca.Function(law_name, sym, step.call(sym), step.name_in(), step.name_out(), {"cse": True})


def _check_layout(step: ca.Function, controller) -> None:
    expected = {
        "state": controller.n_state, "meas": N_MEAS, "ref": REF_SIZE,
    }
    if controller.state_names[0] != "T_m":
        raise CodegenError(
            f"expected the thrust T_m as controller state 0 (the thrust guard), got {controller.state_names[0]!r}"
        )
    if step.n_in() != 3 or step.name_in() != ["state", "meas", "ref"]:
        raise CodegenError(f"expected step(state, meas, ref), got inputs {step.name_in()}")
    if step.name_out() != ["u_c", "state_next", "aux", "status"]:
        raise CodegenError(f"expected outputs (u_c, state_next, aux, status), got {step.name_out()}")
    for i, (label, n) in enumerate(expected.items()):
        sp = step.sparsity_in(i)
        if sp.shape != (n, 1) or not sp.is_dense():
            raise CodegenError(f"step input {label!r} must be a dense {n}x1 vector, got {sp.dim()}")
    sizes = {"u_c": len(sig.COMMAND.names), "state_next": controller.n_state, "aux": len(controller.aux_names), "status": 1}
    for i, (label, n) in enumerate(sizes.items()):
        sp = step.sparsity_out(i)
        if sp.shape != (n, 1) or not sp.is_dense():
            raise CodegenError(f"step output {label!r} must be a dense {n}x1 vector, got {sp.dim()}")


# ----------------------------------------------------------------------------- description
def describe(design, *, name: str | None = None, precision: str = "double") -> dict[str, Any]:
    """The one description of a design that every template is rendered from.

    Plain data (strings, numbers, lists, dicts), so it is also written as ``<name>.json``.
    :func:`generate_c` adds what only the CasADi Function knows: ``work`` (its work-vector
    sizes), ``n_instructions`` and ``law_sha256`` (of the generated file). The design and
    airframe files are named by file name and sha256 (``design_source``,
    ``design_sha256``, ``airframe.source``, ``airframe.sha256``), never by their path: the
    generated files name no directory of the machine they were generated on.

    Parameters
    ----------
    design : Design
        A design from :func:`workbench.design.load_design`.
    name : str, optional
        The C prefix; the design's name by default.
    precision : {"double", "single"}
        The C type of every real: ``double``, or ``float`` throughout (the law, the API's
        structs, literals and math functions) for an FPU without double precision.
    """
    name = _check_name(design.name if name is None else name)
    precision = _check_precision(precision)
    real = PRECISIONS[precision]
    single = precision == "single"
    ctrl = design.controller
    af = design.airframe
    NAME = name.upper()
    law = f"{name}_law"
    x0 = np.asarray(ctrl.initial_state(), dtype=float)
    if x0.shape != (ctrl.n_state,):
        raise CodegenError(f"initial_state() must have length n_state = {ctrl.n_state}, got {x0.shape}")
    source = design.source
    # the state estimator inside the step (docs/estimator.md): its schedule, noise and gains;
    # the key is absent without one, so the manifests of designs without one are unchanged
    estimator = {} if ctrl.estimator is None else {"estimator": ctrl.estimator.settings()}
    return estimator | {
        "name": name,
        "NAME": NAME,
        "design": design.name,
        "description": design.spec.description or "",
        # the file name and its sha256 identify the design file; its path would name the
        # machine the code was generated on
        "design_source": None if source is None else Path(source).name,
        "design_sha256": _sha256_file(source),
        "law_function": law,
        "step_function": ctrl.step.name(),
        "sample_time": float(design.sample_time),
        "sample_time_c": _c_double(design.sample_time),  # a double macro in either precision (the example's clock)
        "precision": precision,
        "real": real,
        "real_suffix": "f" if single else "",
        "math": {f: f + ("f" if single else "") for f in ("cos", "fabs")},
        "airframe": {
            "name": af.name,
            "content_hash": af.content_hash(),
            "source": None if af.source is None else Path(af.source).name,
            "sha256": _sha256_file(af.source),
            "mass": float(af.mass),
            "gravity": float(af.gravity),
        },
        "thrust_min": minimum_thrust(af),
        "thrust_min_c": _c_real(minimum_thrust(af), precision),
        "thrust_min_fraction": T_MIN_FRACTION,
        "cos_min": COS_MIN,
        "cos_min_c": _c_real(COS_MIN, precision),
        "meas_index_phi": sig.PHI,  # the attitude guard reads phi and theta
        "meas_index_theta": sig.THETA_ANGLE,
        "status": dict(STATUS_CODES),
        "bad_argument": STATUS_BAD_ARGUMENT,
        "n_state": ctrl.n_state,
        "n_meas": N_MEAS,
        "n_ref": REF_SIZE,
        "n_u": len(sig.COMMAND.names),
        "n_aux": len(ctrl.aux_names),
        "state_names": list(ctrl.state_names),
        "state_macros": _macros(f"{NAME}_STATE_", ctrl.state_names, "state"),
        "initial_state": [float(v) for v in x0],
        "initial_state_c": [_c_real(v, precision) for v in x0],
        "aux_names": list(ctrl.aux_names),
        "aux_macros": _macros(f"{NAME}_AUX_", ctrl.aux_names, "aux"),
        "u_names": list(sig.COMMAND.names),
        "u_macros": _macros(f"{NAME}_U_", sig.COMMAND.names, "command"),
        "meas_fields": [{"name": n, "size": k, "doc": d} for n, k, d in MEAS_FIELDS],
        "ref_fields": [{"name": n, "shape": list(s), "size": int(np.prod(s)), "doc": d} for n, s, d in REF_FIELDS],
        "precision_error": None,  # single: set by attach_precision (the measured error)
        "actuator_limits": None if ctrl.actuator_lower is None else {
            "lower": [float(v) for v in ctrl.actuator_lower],
            "upper": [float(v) for v in ctrl.actuator_upper],
        },
        # rad/s per command, null where none (the Function limits the command's change per sample)
        "rate_limits": None if ctrl.rate_limit is None else [
            float(v) if np.isfinite(v) else None for v in ctrl.rate_limit
        ],
        "anti_windup": "conditional integration" if ctrl.limited and ctrl.anti_windup else None,
        "workbench_version": __version__,
        "casadi_version": ca.__version__,
        "files": {
            "header": f"{name}.h",
            "source": f"{name}.c",
            "law_source": f"{law}.c",
            "law_header": f"{law}.h",
            "example": "main.c",
            "example_clock": "example_clock.c",
            "example_clock_header": "example_clock.h",
            "toolchain": "cortex-m4f.cmake",
            "example_input": "example_input.csv",
            "makefile": "Makefile",
            "cmake": "CMakeLists.txt",
            "readme": "README.md",
            "manifest": f"{name}.json",
        },
        "libraries": {"static": f"lib{name}.a", "shared": f"lib{name}.so", "example": f"{name}_example"},
        "flags": {
            # every file, the CasADi-generated law included (workbench.codegen.law cleans it)
            "std": list(STRICT_FLAGS),
            "optimize": ["-O2", "-ffp-contract=off"],
            "law_extra": [],
        },
    }


# ----------------------------------------------------------------------------- templates
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(_TEMPLATES)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["c_string"] = lambda s: json.dumps("" if s is None else str(s))
    env.filters["c_comment"] = lambda s: ("" if s is None else str(s)).replace("*/", "* /")
    return env


_RENDERED = {
    "header": "header.h.j2",
    "source": "glue.c.j2",
    "example": "main.c.j2",
    "example_clock": "example_clock.c.j2",
    "example_clock_header": "example_clock.h.j2",
    "toolchain": "cortex-m4f.cmake.j2",
    "makefile": "Makefile.j2",
    "cmake": "CMakeLists.txt.j2",
    "readme": "README.md.j2",
}


def _example_rows(desc: Mapping[str, Any], n: int = 50) -> str:
    """Hover at the origin with a gentle yaw reference: one CSV row per sample."""
    Ts = desc["sample_time"]
    header = [f"meas_{i}" for i in range(desc["n_meas"])] + [f"ref_{i}" for i in range(desc["n_ref"])]
    lines = [",".join(header)]
    for k in range(n):
        t = k * Ts
        meas = np.zeros(desc["n_meas"])
        ref = np.zeros(desc["n_ref"])
        ref[sig.REF_YAW] = [0.1 * np.sin(t), 0.1 * np.cos(t), -0.1 * np.sin(t)]  # psi_d, psi_d', psi_d''
        lines.append(",".join(repr(float(v)) for v in np.concatenate([meas, ref])))
    return "\n".join(lines) + "\n"


def attach_precision(result: CodegenResult, report) -> CodegenResult:
    """State a measured single-precision error in the generated README and manifest.

    ``report`` is a :class:`workbench.codegen.precision.PrecisionReport` of this design;
    ``README.md`` and ``<name>.json`` are rendered again with it (``precision_error``),
    the C files are not touched.

    Raises
    ------
    CodegenError
        The library is not single precision, or a file cannot be written.
    """
    desc = dict(result.description)
    if desc.get("precision") != "single":
        raise CodegenError(f"expected a single-precision library to state a precision error, got {desc.get('precision')!r}")
    desc["precision_error"] = report.to_dict()
    env = _environment()
    try:
        result.files["readme"].write_text(env.get_template(_RENDERED["readme"]).render(d=desc), encoding="utf-8")
        result.files["manifest"].write_text(json.dumps(desc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    except OSError as exc:
        raise CodegenError(f"cannot write the generated files into {result.out_dir}: {exc}") from exc
    return CodegenResult(name=result.name, out_dir=result.out_dir, files=result.files, description=desc)


# ----------------------------------------------------------------------------- entry point
def generate_c(
    design, out_dir: str | PathLike[str], *, name: str | None = None, precision: str = "double"
) -> CodegenResult:
    """Write the C99 library of ``design`` into ``out_dir``.

    The math is ``design.controller.step`` through :class:`casadi.CodeGenerator`; the API,
    header, example and build files come from the templates in ``codegen/templates``, all
    rendered from :func:`describe`. Gains and airframe parameters are constants of the
    CasADi graph, so changing the airframe and calling this again is all a new airframe
    takes. The design is not modified.

    Parameters
    ----------
    design : Design
        From :func:`workbench.design.load_design` (optionally with another airframe).
    out_dir : path
        Created if missing; the files listed in :attr:`CodegenResult.files` are overwritten.
    name : str, optional
        C prefix of every symbol; the design's name by default.
    precision : {"double", "single"}
        ``"single"``: ``float`` throughout (:func:`describe`); the law is the same CasADi
        Function, generated with ``casadi_real`` = ``float`` and rewritten by
        :func:`workbench.codegen.law.clean_law`. Its error against the double controller is
        measured by :func:`workbench.codegen.precision.measure_precision`.

    Returns
    -------
    CodegenResult

    Raises
    ------
    CodegenError
        The prefix is not an identifier, the Function has an unexpected layout, or a file
        cannot be written.
    """
    desc = describe(design, name=name, precision=precision)
    step = design.controller.step
    _check_layout(step, design.controller)
    law = _law_function(step, desc["law_function"])
    desc["work"] = {
        "sz_arg": int(law.sz_arg()), "sz_res": int(law.sz_res()), "sz_iw": int(law.sz_iw()), "sz_w": int(law.sz_w()),
    }
    desc["n_instructions"] = int(law.n_instructions())

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CodegenError(f"cannot create the output directory {out}: {exc}") from exc
    for other in out.glob("*.json"):
        try:
            prev = json.loads(other.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        ours = isinstance(prev, dict) and prev.get("files", {}).get("manifest") == other.name
        if ours and prev.get("name") != desc["name"]:
            raise CodegenError(
                f"{out} holds the generated code of {prev.get('name')!r} (its Makefile, main.c and README "
                f"would be overwritten); expected one directory per design, got a second one, {desc['name']!r}"
            )
    files = {role: out / fname for role, fname in desc["files"].items()}

    try:
        # CasADi: <law>.c and <law>.h; every internal symbol behind the <law>_ prefix.
        opts = {"with_header": True, "prefix": desc["law_function"], "verbose": False, "casadi_real": desc["real"]}
        cg = ca.CodeGenerator(desc["files"]["law_source"], opts)
        cg.add(law)
        cg.generate(str(out) + "/")
    except RuntimeError as exc:
        raise CodegenError(f"CasADi could not generate C code for {desc['law_function']}: {exc}") from exc
    for role in ("law_source", "law_header"):
        if not files[role].is_file():
            raise CodegenError(f"CasADi did not write the expected {files[role]}")
    try:  # strict-clean (and single-precision) C of the same algorithm: workbench.codegen.law
        single = precision == "single"
        source = clean_law(files["law_source"].read_text(encoding="utf-8"), single=single, law_name=desc["law_function"])
        left = check_clean(source, single=single)
        if left:
            raise CodegenError(f"the CasADi-generated law has constructs the workbench cannot clean: {left[:3]}")
        files["law_source"].write_text(source, encoding="utf-8")
        header = files["law_header"].read_text(encoding="utf-8")
        files["law_header"].write_text(clean_law_header(header, desc["law_function"]), encoding="utf-8")
    except OSError as exc:
        raise CodegenError(f"cannot write the generated files into {out}: {exc}") from exc
    desc["law_sha256"] = hashlib.sha256(files["law_source"].read_bytes()).hexdigest()

    env = _environment()
    try:
        for role, template in _RENDERED.items():
            files[role].write_text(env.get_template(template).render(d=desc), encoding="utf-8")
        files["example_input"].write_text(_example_rows(desc), encoding="utf-8")
        files["manifest"].write_text(json.dumps(desc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    except OSError as exc:
        raise CodegenError(f"cannot write the generated files into {out}: {exc}") from exc
    except jinja2.TemplateError as exc:  # a bug in a template, not in the user's input
        raise CodegenError(f"template {getattr(exc, 'name', '?')} failed to render: {exc}") from exc
    return CodegenResult(name=desc["name"], out_dir=out, files=files, description=desc)
