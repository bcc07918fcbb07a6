"""Closed-loop simulation of a design on the nonlinear helicopter.

- :mod:`~workbench.simulation.scenario`: :class:`Scenario`, what is simulated.
- :mod:`~workbench.simulation.references`, :mod:`~workbench.simulation.expressions`: the
  reference trajectories (Eq. 39 and others).
- :mod:`~workbench.simulation.disturbances`: the lumped disturbance of Eq. (37) and the wind.
- :mod:`~workbench.simulation.sensors`: :class:`SensorModel`, the sensors' noise, bias,
  latency and read period, and the computation delay of the command.
- :mod:`~workbench.simulation.closed_loop`: :class:`ClosedLoop`, the plant, the disturbance and
  the controller as one step Function; divergence detection.
- :mod:`~workbench.simulation.rollout`: the backends that roll the step out over a horizon;
  :mod:`~workbench.simulation.build_cache` compiles and caches them.
- :mod:`~workbench.simulation.result`: :class:`SimResult` and its exports;
  :mod:`~workbench.simulation.metrics`: :class:`Metrics` of a result.
- :func:`simulate`: the one-call entry point.
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "BACKENDS": "rollout",
    "ClosedLoop": "closed_loop",
    "DEFAULT_CHUNK": "rollout",
    "HEALTH_CODES": "health",
    "LumpedDisturbance": "disturbances",
    "Metrics": "metrics",
    "Scenario": "scenario",
    "SensorChannel": "sensors",
    "SensorModel": "sensors",
    "SimResult": "result",
    "WindModel": "disturbances",
    "compute_metrics": "metrics",
    "figure_eight": "references",
    "from_expressions": "references",
    "hover": "references",
    "plant_parameters": "closed_loop",
    "reference_samples": "rollout",
    "simulate": "run",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
