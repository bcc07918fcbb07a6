"""workbench: a design workbench for flight controllers of small unmanned helicopters.

The first method implemented is the integral sliding-mode control of Jiang, Lin & Song
(2019), J. Franklin Inst. 356, 2668-2689. Public names are re-exported here.
"""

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
]
