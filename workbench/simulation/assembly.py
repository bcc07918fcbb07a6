"""A rollout's raw outputs turned into a :class:`~workbench.simulation.result.SimResult`.

The rollout of a :class:`~workbench.simulation.closed_loop.ClosedLoop` returns, per sample,
the loop state after it, the controller state, the command, the aux output, the controller
status and the health code (and, for a loop with a sensor model, the measurement the
controller saw). Here they become one result: the initial state prepended, the loop's memory
(:mod:`workbench.simulation.realism`) dropped, and everything after the first unhealthy
sample set to NaN with the reason of the divergence in words.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import signals as sig
from ..model.helicopter import PARAMETER_NAMES
from ..design.controller import COS_MIN, STATUS_ATTITUDE, STATUS_THRUST, T_MIN_FRACTION
from .health import (
    HEALTH_ATTITUDE,
    HEALTH_CONTROLLER,
    HEALTH_NONFINITE,
    HEALTH_OK,
    HEALTH_POSITION,
    HEALTH_THRUST,
)
from .result import SimResult

__all__ = ["assemble_result", "divergence_reason", "run_settings"]


def assemble_result(loop, name, t, x0, c0, refs, winds, raw, settings, timing, keep_cs) -> SimResult:
    """The :class:`SimResult` of one run of ``loop`` (module docstring)."""
    X, C, U, AUX, STATUS, HEALTH = raw[:6]
    n_phys = loop.layout.n_physical
    N = U.shape[0]
    x = np.vstack([x0[None, :n_phys], X[:, :n_phys]])
    cs = np.vstack([c0[None, :], C]) if keep_cs else None
    status = np.rint(STATUS.reshape(N)).astype(np.int64)
    health = np.rint(HEALTH.reshape(N)).astype(np.int64)
    # the rollout's own output arrays (``_chunked`` and ``_python_loop`` allocate them per run): not copied
    aux = np.asarray(AUX, dtype=float)
    u = np.asarray(U, dtype=float)
    meas = np.asarray(raw[6], dtype=float) if len(raw) > 6 else None
    bad = np.flatnonzero(health != HEALTH_OK)
    k = None
    code = HEALTH_OK
    if bad.size:
        k = int(bad[0])
        code = int(health[k])
    else:
        final = int(np.asarray(loop.state_check(x[N, : loop.nx], refs[N])).item())
        if final != HEALTH_OK:
            k, code = N, final
    reason = None
    if k is not None:
        reason = divergence_reason(loop, code, k, x, refs, u, status)
        x[k + 1:] = np.nan
        if cs is not None:
            cs[k + 1:] = np.nan
        u[k:] = np.nan
        aux[k:] = np.nan
        if meas is not None:
            meas[k:] = np.nan
        status[k + 1:] = -1
        health[k + 1:] = code  # the run ended there (the rollout stops evaluating, module health)
    af = loop.airframe
    act = loop.actuators
    return SimResult(
        design=name, t=t, x=x, u=u, ref=refs, aux=aux, aux_names=tuple(loop.controller.aux_names),
        wind=np.array(winds), status=status, health=health,
        diverged=k is not None, divergence_time=None if k is None else float(t[k]),
        divergence_index=k, divergence_reason=reason, settings=settings,
        state_names=tuple(loop.plant.state_names) + tuple(act.state_names),
        controller_state=cs,
        controller_state_names=tuple(loop.controller.state_names) if keep_cs else (),
        actuator_lower=af.actuator_lower, actuator_upper=af.actuator_upper, timing=timing,
        actuator_rate_limit=None if np.all(np.isinf(act.rate_limits)) else act.rate_limits,
        actuator_bandwidth=None if np.all(np.isnan(act.bandwidths)) else act.bandwidths,
        measurement=meas,
    )


def divergence_reason(loop, code, k, x, refs, u, status) -> str:
    """The reason of health ``code`` at sample ``k``, in words, with its numbers."""
    tk = k * loop.sample_time
    head = f"t = {tk:.6g} s: "
    if code == HEALTH_NONFINITE:
        bad = [loop.plant.state_names[i] for i in np.flatnonzero(~np.isfinite(x[k, : loop.nx]))]
        return head + f"non-finite plant state ({', '.join(bad)})"
    if code == HEALTH_POSITION:
        e = float(np.linalg.norm(x[k, sig.P] - refs[k, sig.REF_P]))
        return head + f"position error {e:.4g} m above the divergence bound {loop.divergence_bound:g} m"
    if code == HEALTH_ATTITUDE:
        return head + (f"attitude left Assumption 6 (|phi|, |theta| < pi/2): phi = {x[k, sig.PHI]:.4g}, "
                       f"theta = {x[k, sig.THETA_ANGLE]:.4g} rad")
    if code == HEALTH_CONTROLLER:
        s = int(status[k])
        what = {
            STATUS_THRUST: f"the controller's T_m <= {T_MIN_FRACTION:g} m g (Eq. 33 divides by T_m)",
            STATUS_ATTITUDE: f"|cos phi| or |cos theta| < {COS_MIN:g} (Eqs. 7, 34 singular)",
        }.get(s, "unknown status")
        return head + f"controller status {s}: {what}"
    if code == HEALTH_THRUST:
        rotor = loop.rotor_input(x[k], u[k])
        T = float(np.asarray(loop.plant.thrust(x[k, sig.V], rotor[sig.COL])).item())
        where = "commanded collective" if loop.actuators.is_ideal else "collective the servo gives the rotor"
        return head + f"plant thrust T_m = {T:.4g} N <= 0 at the {where}"
    return head + f"health code {code}"  # pragma: no cover


def run_settings(loop, scenario, Ts, N, backend, chunk, expand, info, plant=None) -> dict:
    """What a result states about its run: the scenario's settings, the sample time and
    horizon, the backend, the airframe (with its actuator model) and, for a parametric loop
    given ``plant`` numbers, the perturbed plant."""
    settings = scenario.settings() | {
        "sample_time": Ts,
        "n_steps": N,
        "plant_step": loop.plant_step,
        "backend": backend,
        "chunk": None if backend == "python" else (N if chunk is None else int(chunk)),
        "expand": bool(expand),
        "airframe": loop.airframe.name,
        "casadi": ca.__version__,
    } | ({"build": info} if info else {}) | (
        {} if loop.actuators.is_ideal else {"actuators": loop.actuators.settings()}
    )
    if loop.parametric and plant is not None:  # the plant is not the scenario's nominal one
        n_p = len(PARAMETER_NAMES)
        settings |= {
            "airframe": f"{loop.airframe.name}, perturbed (plant parameters given)",
            "uncertainty": "given with the plant parameters",
            "plant_parameters": dict(zip(PARAMETER_NAMES, map(float, plant[:n_p]))),
            "uncertainty_matrix": plant[n_p : n_p + 54].reshape(9, 6).T.tolist(),
        }
        act = loop.actuators
        if not act.is_ideal:  # the servo numbers this run flew (the tail of the plant vector)
            settings["actuators"] = act.with_parameters(plant[plant.size - act.N_PARAMETERS :]).settings()
    return settings
