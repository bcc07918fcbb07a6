"""The helicopter: its airframe file, its symbolic model and the derived feedback linearization.

- :mod:`~workbench.model.airframe`: the validated airframe YAML (:func:`load_airframe`).
- :mod:`~workbench.model.helicopter`: :class:`HeliModel`, Eqs. (1)-(11) and (38) as CasADi
  Functions, numeric and parametric.
- :mod:`~workbench.model.linearization`: :class:`FeedbackLinearization`, derived by CasADi
  differentiation (Lie derivatives with the dynamic extension on T_m), Eqs. (12)-(19), (33)-(36).
- :mod:`~workbench.model.inspection`, :mod:`~workbench.model.latex`,
  :mod:`~workbench.model.symbolic`: ``workbench inspect`` and the derived expressions in LaTeX.
"""

from .airframe import Airframe, airframe_from_dict, load_airframe
from .helicopter import HeliModel
from .inspection import AirframeInspection, inspect_airframe
from .latex import drift_expressions, write_drift_latex
from .linearization import FeedbackLinearization, HoverTrim, reference_vector

__all__ = [
    "Airframe",
    "AirframeInspection",
    "FeedbackLinearization",
    "HeliModel",
    "HoverTrim",
    "airframe_from_dict",
    "drift_expressions",
    "inspect_airframe",
    "load_airframe",
    "reference_vector",
    "write_drift_latex",
]
