"""Closed-loop simulation of a design on the nonlinear helicopter.

- :mod:`~workbench.simulation.scenario`: :class:`Scenario`, what is simulated.
- :mod:`~workbench.simulation.references`, :mod:`~workbench.simulation.expressions`: the
  reference trajectories (Eq. 39 and others).
- :mod:`~workbench.simulation.disturbances`: the lumped disturbance of Eq. (37) and the wind.
- :mod:`~workbench.simulation.closed_loop`: :class:`ClosedLoop`, the plant, the disturbance and
  the controller as one step Function; divergence detection.
- :mod:`~workbench.simulation.rollout`: the backends that roll the step out over a horizon;
  :mod:`~workbench.simulation.build_cache` compiles and caches them.
- :mod:`~workbench.simulation.result`: :class:`SimResult` and its exports;
  :mod:`~workbench.simulation.metrics`: :class:`Metrics` of a result.
- :func:`simulate`: the one-call entry point.
"""

from .closed_loop import ClosedLoop, plant_parameters
from .disturbances import LumpedDisturbance, WindModel
from .health import HEALTH_CODES
from .metrics import Metrics, compute_metrics
from .references import figure_eight, from_expressions, hover
from .result import SimResult
from .rollout import BACKENDS, DEFAULT_CHUNK, reference_samples
from .run import simulate
from .scenario import Scenario

__all__ = [
    "BACKENDS",
    "DEFAULT_CHUNK",
    "HEALTH_CODES",
    "ClosedLoop",
    "LumpedDisturbance",
    "Metrics",
    "Scenario",
    "SimResult",
    "WindModel",
    "compute_metrics",
    "figure_eight",
    "from_expressions",
    "hover",
    "plant_parameters",
    "reference_samples",
    "simulate",
]
