"""The simulator's verdict on each sample, and what makes a run *diverged*.

Divergence
----------
The run is *diverged* at the first sample ``t_k`` at which (checked in this order, the
``health`` code in brackets)

1. the plant state is not finite [1];
2. the position error ``||P_k - P_d(t_k)||`` exceeds :attr:`Scenario.divergence_bound`
   (default 100 m) [2];
3. the attitude leaves Assumption 6, ``max(|phi|, |theta|) >= pi/2`` [3];
4. the controller's status is not 0 (its T_m <= 5 % m g, or |cos phi| or |cos theta| <
   1e-3; :mod:`workbench.design.controller`) [4];
5. the plant's thrust ``T_m = m (g - Z_w w - Z_col delta_col)`` at the collective that reaches the rotor (the command, or the servo position with servos) is <= 0 [5].

A compiled chunk of samples cannot stop in its middle, so the step Function *freezes*
instead: when ``health != 0`` at sample k, ``x_next = x_k`` and ``ctrl_state_next =
ctrl_state_k`` (``casadi.if_else``, which selects without multiplying, so a NaN in the
discarded branch does not leak). The frozen trajectory is harmless, and not evaluated
further than it must be: the rollout stops after the chunk (the sample, for the
``python`` backend) where health first is nonzero, which saves a diverged run the rest of
its horizon. :class:`SimResult` reports the first unhealthy sample (or the final state,
checked after the rollout), and sets everything after it to NaN (``x[k+1:]``,
``controller_state[k+1:]``, ``u[k:]``, ``aux[k:]``; ``status[k+1:] = -1``) and its health
code after it to the code of sample k, whatever the backend evaluated there. Nothing is
raised: a diverged run is a result.
"""

import casadi as ca
import numpy as np

from .. import signals as sig
from ..model.linearization import REF_SIZE

__all__ = [
    "state_check_function",
    "HEALTH_ATTITUDE",
    "HEALTH_CODES",
    "HEALTH_CONTROLLER",
    "HEALTH_NONFINITE",
    "HEALTH_OK",
    "HEALTH_POSITION",
    "HEALTH_THRUST",
]

HEALTH_OK = 0
HEALTH_NONFINITE = 1
HEALTH_POSITION = 2
HEALTH_ATTITUDE = 3
HEALTH_CONTROLLER = 4
HEALTH_THRUST = 5


HEALTH_CODES = {
    HEALTH_OK: "ok",
    HEALTH_NONFINITE: "non-finite plant state",
    HEALTH_POSITION: "position error above the divergence bound",
    HEALTH_ATTITUDE: "attitude left Assumption 6 (|phi|, |theta| < pi/2)",
    HEALTH_CONTROLLER: "controller status != 0",
    HEALTH_THRUST: "plant thrust T_m <= 0",
}


def state_check_function(nx: int, divergence_bound: float) -> ca.Function:
    """``state_check(x, ref) -> code``: health codes 1-3 of a plant state (``nx`` entries), or 0.

    Non-finite (``sum |x| < inf`` fails, true for NaN and inf), position error above
    ``divergence_bound`` (m), or ``max(|phi|, |theta|) >= pi/2`` (Assumption 6).
    """
    x = ca.SX.sym("x", nx)
    ref = ca.SX.sym("ref", REF_SIZE)
    finite = ca.sum1(ca.fabs(x)) < ca.inf
    far = ca.sumsqr(x[sig.P] - ref[sig.REF_P]) > divergence_bound**2
    tilted = ca.fmax(ca.fabs(x[sig.PHI]), ca.fabs(x[sig.THETA_ANGLE])) >= np.pi / 2
    code = ca.if_else(
        ca.logic_not(finite), HEALTH_NONFINITE,
        ca.if_else(far, HEALTH_POSITION, ca.if_else(tilted, HEALTH_ATTITUDE, HEALTH_OK)),
    )
    return ca.Function("state_check", [x, ref], [code], ["x", "ref"], ["code"])
