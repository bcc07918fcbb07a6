"""workbench: a design workbench for flight controllers of small unmanned helicopters.

The first method implemented is the integral sliding-mode control of Jiang, Lin & Song
(2019), J. Franklin Inst. 356, 2668-2689. The packages follow the flow of data:
:mod:`~workbench.model` (airframe, symbolic model, linearization) ->
:mod:`~workbench.design` (error systems, gains, manifolds, laws, the controller) ->
:mod:`~workbench.verification` -> :mod:`~workbench.simulation` -> :mod:`~workbench.study` and
:mod:`~workbench.campaign` -> :mod:`~workbench.report`, and :mod:`~workbench.codegen` for
the flight computer (``docs/architecture.md``). The names a notebook needs are here; the
heavier ones (synthesis needs cvxpy, simulation compiles C) are imported on first use.

>>> import workbench as wb
>>> design = wb.load_design("designs/jiang2019/pp_output_ism.yaml")
>>> design
Design('pp_output_ism', airframe='jiang2019', Ts=0.001, position=pole_placement + output ISM (second_order), yaw=pole_placement + output ISM (second_order))
>>> wb.verify(design).check("position", "hurwitz").passed
True
>>> import control, numpy as np
>>> sliding = design.closed_loop("position", sliding=True)  # Eqs. (24)-(27): d -> e_P1
>>> bool(np.abs(control.dcgain(sliding)).max() < 1e-12)  # Theorem 2
True
>>> result = wb.simulate(design, wb.Scenario(duration=1.0))
>>> result
SimResult('pp_output_ism', N=1000 samples, Ts=0.001, t=0..1 s, not diverged)
>>> result.diverged, result.n_steps
(False, 1000)

In a notebook the designs, verifications and results show as HTML tables, and results
give ``to_dataframe()`` (pandas) with the columns named with their units.
"""

from importlib import metadata

try:
    __version__ = metadata.version("workbench")
except metadata.PackageNotFoundError:  # pragma: no cover - a source tree that is not installed
    __version__ = "unknown"

from .errors import (  # noqa: E402
    CodegenError,
    ConfigError,
    DesignError,
    ModelError,
    SimulationError,
    SynthesisError,
    WorkbenchError,
)
from .lazy import lazy_exports  # noqa: E402

#: name -> package that defines it, imported on first access (PEP 562). No subpackage of
#: workbench shares a name with one of these, so importing a subpackage never replaces them.
_LAZY = {
    "Airframe": "model",
    "AirframeInspection": "model",
    "FeedbackLinearization": "model",
    "HeliModel": "model",
    "HoverTrim": "model",
    "airframe_from_dict": "model",
    "inspect_airframe": "model",
    "load_airframe": "model",
    "reference_vector": "model",
    "Design": "design",
    "load_design": "design",
    "design_from_spec": "design",
    "Controller": "design",
    "error_systems": "design",
    "verify": "verification",
    "Verification": "verification",
    "Scenario": "simulation",
    "SimResult": "simulation",
    "ClosedLoop": "simulation",
    "WindModel": "simulation",
    "figure_eight": "simulation",
    "hover": "simulation",
    "simulate": "simulation",
    "compute_metrics": "simulation",
    "Metrics": "simulation",
    "Study": "study",
    "load_study": "study",
    "run_study": "study",
    "compare": "report",
    "write_study_report": "report",
    "generate_c": "codegen",
    "build_c": "codegen",
    "load_c": "codegen",
    "run_campaign": "campaign",
    "load_campaign": "campaign",
    "rerun_sample": "campaign",
    "place_poles": "design.synthesis",
    "lqr_riccati": "design.synthesis",
    "hinf_state_feedback": "design.synthesis",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


__all__ = [
    "CodegenError",
    "ConfigError",
    "DesignError",
    "ModelError",
    "SimulationError",
    "SynthesisError",
    "WorkbenchError",
    *_LAZY,
]
