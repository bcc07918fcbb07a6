"""Closed-loop simulation of a design on the nonlinear helicopter, compiled for speed.

The loop of Sec. 4 of Jiang, Lin & Song (2019):

* **plant**: the rigid body of Eqs. (1)-(11) with the flapping / servo lag of Eq. (38)
  (:attr:`Scenario.flapping`, on by default) and the lumped disturbances of Eq. (37),
  ``[F_Delta; M_Delta] = Delta [V; Theta; omega] + B_wind d_wind``, turned into
  ``Delta_F = R F_Delta / m`` and ``Delta_M = J^-1 M_Delta`` (Eqs. 10-11) by
  :class:`~workbench.simulation.disturbances.LumpedDisturbance`. The disturbance depends on the state,
  so it is re-evaluated at every Runge-Kutta stage;
* **integration**: classical fixed-step RK4 with ``substeps`` steps of ``h = Ts/substeps``
  per controller sample (default ``substeps = 1``: RK4 at the controller's 1 ms);
* **controller**: :attr:`workbench.design.controller.Controller.step`, called once per sample
  ``t_k = k Ts`` on the measured rigid-body state ``x_k[:12]`` and the reference
  ``ref(t_k)`` (Eq. 39 or another :mod:`workbench.simulation.references` trajectory), its command
  ``u_c`` held constant over ``[t_k, t_k+1)`` (zero-order hold);
* **wind**: one sample ``d_wind(t_k)`` of :class:`~workbench.simulation.disturbances.WindModel` per
  controller period, held over the period like ``u_c`` (the wind's correlation time,
  3.2 s, is 3200 periods);
* **Assumption 6** (|phi|, |theta| < pi/2) and the other validity conditions are
  monitored at every sample (see *Divergence*).
"""

from __future__ import annotations

from ..model.airframe import Airframe
from .closed_loop import ClosedLoop
from .result import SimResult
from .scenario import Scenario

__all__ = [
    "simulate",
]


def simulate(
    design,
    scenario: Scenario | None = None,
    *,
    backend: str = "compiled",
    airframe: Airframe | None = None,
    closed_loop: ClosedLoop | None = None,
    **kwargs,
) -> SimResult:
    """Simulate a design closed-loop on the nonlinear helicopter.

    Parameters
    ----------
    design : Design or Controller
        What to simulate (:func:`workbench.design.load_design`).
    scenario : Scenario, optional
        Default :class:`Scenario` (): Eq. (39), paper uncertainty (Eq. 37), exact wind with
        seed 0, flapping (Eq. 38), 30 s.
    backend : {"compiled", "vm", "python"}
    airframe : Airframe, optional
        Plant airframe (default: the design's).
    closed_loop : ClosedLoop, optional
        Reuse a built loop (must match the scenario's plant settings).
    **kwargs
        Passed to :meth:`ClosedLoop.run` (``chunk``, ``expand``, ``cache_dir``,
        ``keep_controller_state``).

    Returns
    -------
    SimResult
    """
    scenario = Scenario() if scenario is None else scenario
    loop = closed_loop if closed_loop is not None else ClosedLoop.for_scenario(design, scenario, airframe=airframe)
    name = getattr(design, "name", None)
    return loop.run(scenario, backend=backend, design_name=name, **kwargs)
