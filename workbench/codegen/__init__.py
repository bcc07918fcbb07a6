"""C code of a controller, for the flight computer, proven equal to the simulated one.

``generate_c(design, out_dir)`` writes a C99 library of ``design.controller.step`` (the
math through CasADi's code generator, the API and build files from templates),
``build_c(out_dir)`` compiles its shared library, ``load_c(lib)`` calls it from Python.
``generate_c(..., precision="single")`` writes it in ``float`` throughout and
``measure_precision`` measures it against the double controller; ``cross_build`` compiles it
for a Cortex-M4F (size, stack, soft-double calls) and ``run_pil`` runs it on an emulated
board against the host controller (docs/embedded.md).

>>> from workbench.design import load_design                     # doctest: +SKIP
>>> from workbench.codegen import generate_c, build_c, load_c    # doctest: +SKIP
>>> res = generate_c(load_design("designs/jiang2019/pp_ism.yaml"), "out/pp_ism")  # doctest: +SKIP
>>> ctrl = load_c(build_c(res.out_dir))                           # doctest: +SKIP
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "CFLAGS": "build",
    "CStep": "binding",
    "CStepFunction": "binding",
    "CodegenResult": "emit",
    "CompiledController": "binding",
    "LAW_CFLAGS": "build",
    "STATUS_BAD_ARGUMENT": "emit",
    "STATUS_CODES": "emit",
    "STATUS_NONFINITE": "emit",
    "PRECISIONS": "emit",
    "CrossBuild": "cross",
    "PilReport": "pil",
    "cross_build": "cross",
    "run_pil": "pil",
    "PrecisionReport": "precision",
    "STRICT_FLAGS": "emit",
    "TestVectors": "vectors",
    "attach_precision": "emit",
    "measure_precision": "precision",
    "record_vectors": "vectors",
    "build_c": "build",
    "describe": "emit",
    "generate_c": "emit",
    "load_c": "binding",
    "read_manifest": "build",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
