"""The ``plant`` input of a parametric closed loop: every number of the simulated plant as data.

A campaign builds one parametric :class:`~workbench.simulation.closed_loop.ClosedLoop` and
gives each sample its own plant vector, so nothing is rebuilt per sample: the airframe's
numbers (:data:`workbench.model.helicopter.PARAMETER_NAMES`), Delta and B_wind of Eq. (37)
(:func:`workbench.simulation.disturbances.disturbance_parameters`), then the servo numbers
(:meth:`workbench.model.actuators.ActuatorModel.parameters`).
"""

from __future__ import annotations

import numpy as np

from ..model.actuators import ActuatorModel
from ..model.airframe import Airframe
from ..model.helicopter import PARAMETER_NAMES, airframe_parameters
from .disturbances import N_DISTURBANCE_PARAMETERS, LumpedDisturbance

__all__ = ["N_PLANT_PARAMETERS", "plant_parameters"]

#: Length of the ``plant`` input of a parametric :class:`ClosedLoop`: the airframe's
#: numbers, Delta and B_wind, the servo numbers (:meth:`ActuatorModel.parameters`).
N_PLANT_PARAMETERS = len(PARAMETER_NAMES) + N_DISTURBANCE_PARAMETERS + ActuatorModel.N_PARAMETERS


def plant_parameters(airframe: Airframe, disturbance: LumpedDisturbance,
                     actuators: ActuatorModel | None = None) -> np.ndarray:
    """The ``plant`` input of a parametric :class:`ClosedLoop`: the airframe's numbers
    (:func:`workbench.model.helicopter.airframe_parameters`), Delta and B_wind, then the
    servo numbers of ``actuators`` (default the airframe's :meth:`Airframe.actuator_model`;
    :meth:`ActuatorModel.parameters`). A loop uses the servo numbers of the channels its
    own actuator model has (the structure is built in, the numbers are data)."""
    act = airframe.actuator_model() if actuators is None else actuators
    return np.concatenate([airframe_parameters(airframe), disturbance.parameters, act.parameters()])
