"""workbench: a design workbench for flight controllers of small unmanned helicopters.

The first method implemented is the integral sliding-mode control of Jiang, Lin & Song
(2019), J. Franklin Inst. 356, 2668-2689. Public names are re-exported here; the heavier
ones (synthesis needs cvxpy, simulation compiles C) are imported on first use.

>>> import workbench as wb
>>> design = wb.load_design("designs/jiang2019/pp_output_ism.yaml")     # doctest: +SKIP
>>> print(wb.verify(design).to_text())                                  # doctest: +SKIP
>>> result = wb.simulate(design, wb.Scenario(duration=30.0))            # doctest: +SKIP
"""

import sys
import types
from importlib import import_module

from .airframe import Airframe, airframe_from_dict, load_airframe
from .errors import (
    CodegenError,
    ConfigError,
    DesignError,
    ModelError,
    SimulationError,
    SynthesisError,
    WorkbenchError,
)
from .inspection import AirframeInspection, inspect_airframe
from .linearization import FeedbackLinearization, HoverTrim, reference_vector
from .model import HeliModel

#: name -> module, imported on first access (PEP 562)
_LAZY = {
    "Design": "designs",
    "load_design": "designs",
    "design_from_spec": "designs",
    "Controller": "controllers",
    "error_systems": "error_systems",
    "verify": "verify",
    "Verification": "verify",
    "Scenario": "simulate",
    "SimResult": "simulate",
    "ClosedLoop": "simulate",
    "simulate": "simulate",
    "compute_metrics": "metrics",
    "Metrics": "metrics",
    "load_study": "study",
    "run_study": "study",
    "write_study_report": "report",
    "generate_c": "codegen",
    "build_c": "codegen",
    "load_c": "codegen",
    "run_campaign": "montecarlo",
    "load_campaign": "montecarlo",
    "rerun_sample": "montecarlo",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'workbench' has no attribute {name!r}")


class _Package(types.ModuleType):
    """Importing a submodule sets it as an attribute of the package, so ``workbench.verify``,
    ``workbench.simulate`` and ``workbench.error_systems`` (functions named like their
    modules) would become the modules once those are imported; return the functions."""

    def __getattribute__(self, name):
        value = super().__getattribute__(name)
        if isinstance(value, types.ModuleType) and _LAZY.get(name) == name:
            return getattr(value, name)
        return value


sys.modules[__name__].__class__ = _Package


__all__ = [
    "Airframe",
    "AirframeInspection",
    "CodegenError",
    "ConfigError",
    "DesignError",
    "FeedbackLinearization",
    "HeliModel",
    "HoverTrim",
    "ModelError",
    "SimulationError",
    "SynthesisError",
    "WorkbenchError",
    "airframe_from_dict",
    "inspect_airframe",
    "load_airframe",
    "reference_vector",
    *_LAZY,
]
