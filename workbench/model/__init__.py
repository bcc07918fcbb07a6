"""The helicopter: its airframe file, its symbolic model and the derived feedback linearization.

- :mod:`~workbench.model.airframe`: the validated airframe YAML (:func:`load_airframe`).
- :mod:`~workbench.model.actuators`: :class:`ActuatorModel`, the servos between command and rotor
  (dynamics, rate limits, quantisation, amplitude limits; :meth:`Airframe.actuator_model`).
- :mod:`~workbench.model.helicopter`: :class:`HeliModel`, Eqs. (1)-(11) and (38) as CasADi
  Functions, numeric and parametric.
- :mod:`~workbench.model.linearization`: :class:`FeedbackLinearization`, derived by CasADi
  differentiation (Lie derivatives with the dynamic extension on T_m), Eqs. (12)-(19), (33)-(36).
- :mod:`~workbench.model.inspection`, :mod:`~workbench.model.latex`,
  :mod:`~workbench.model.symbolic`: ``workbench inspect`` and the derived expressions in LaTeX.
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "ActuatorModel": "actuators",
    "Airframe": "airframe",
    "AirframeInspection": "inspection",
    "FeedbackLinearization": "linearization",
    "HeliModel": "helicopter",
    "HoverTrim": "linearization",
    "airframe_from_dict": "airframe",
    "drift_expressions": "latex",
    "inspect_airframe": "inspection",
    "load_airframe": "airframe",
    "reference_vector": "linearization",
    "ServoChannel": "actuators",
    "write_drift_latex": "latex",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
