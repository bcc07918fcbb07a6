"""C code of a controller, for the flight computer, proven equal to the simulated one.

``generate_c(design, out_dir)`` writes a C99 library of ``design.controller.step`` (the
math through CasADi's code generator, the API and build files from templates),
``build_c(out_dir)`` compiles its shared library, ``load_c(lib)`` calls it from Python.

>>> from workbench.design import load_design                     # doctest: +SKIP
>>> from workbench.codegen import generate_c, build_c, load_c    # doctest: +SKIP
>>> res = generate_c(load_design("designs/jiang2019/pp_ism.yaml"), "out/pp_ism")  # doctest: +SKIP
>>> ctrl = load_c(build_c(res.out_dir))                           # doctest: +SKIP
"""

from .binding import CompiledController, CStep, CStepFunction, load_c
from .build import CFLAGS, LAW_CFLAGS, build_c, read_manifest
from .emit import STATUS_BAD_ARGUMENT, STATUS_CODES, STATUS_NONFINITE, CodegenResult, describe, generate_c

__all__ = [
    "CFLAGS",
    "LAW_CFLAGS",
    "STATUS_BAD_ARGUMENT",
    "STATUS_CODES",
    "STATUS_NONFINITE",
    "CStep",
    "CStepFunction",
    "CodegenResult",
    "CompiledController",
    "build_c",
    "describe",
    "generate_c",
    "load_c",
    "read_manifest",
]
