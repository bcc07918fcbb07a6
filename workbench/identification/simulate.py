"""An open-loop log of the identification's own model: for quick studies and benchmarks.

:func:`simulated_log` flies a command sequence open loop on an airframe (the model of
:mod:`.shooting`: Eqs. 1-11 and 38, RK4 with the command held) and measures it with white
noise. It is the identification's model by construction, so a fit to it checks the
estimator, not the model: tests that recover parameters from *independent* data fly the
workbench's closed loop (:class:`~workbench.simulation.closed_loop.ClosedLoop`, its
sensors and the excitation of :mod:`.excitation`) and read its series CSV.
"""

from __future__ import annotations

import numpy as np

from ..config import check_seed
from ..errors import ConfigError
from ..model.airframe import Airframe
from ..model.helicopter import airframe_parameters
from .log import FlightLog
from .shooting import NX, NY, OutputErrorModel

__all__ = ["simulated_log"]

_CHUNK = 500


def simulated_log(airframe: Airframe, t: np.ndarray, u: np.ndarray, *, sigma=None, seed: int = 0,
                  x0: np.ndarray | None = None, substeps: int = 1, name: str = "simulated") -> FlightLog:
    """The model's response to the commands ``u`` (N, 4) held over the uniform times ``t`` (N,),
    measured with white Gaussian noise of standard deviation ``sigma`` (scalar or (12,),
    default none), from ``x0`` (14, default hover)."""
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if t.ndim != 1 or u.shape != (t.shape[0], 4):
        raise ConfigError(f"expected t (N,) and u (N, 4), found {t.shape} and {u.shape}", key="u")
    model = OutputErrorModel((), _CHUNK, substeps=substeps, compiled=False)
    p = airframe_parameters(airframe)
    x = np.zeros(NX) if x0 is None else np.asarray(x0, dtype=float)
    h = np.append(np.diff(t), t[-1] - t[-2])
    states = [x[None, :]]
    for k0 in range(0, t.shape[0] - 1, _CHUNK):
        k1 = min(k0 + _CHUNK, t.shape[0] - 1)
        d = np.zeros((5, _CHUNK))
        d[0:4, : k1 - k0] = u[k0:k1].T
        d[4, : k1 - k0] = h[k0:k1]
        X = np.array(model.simulate_function(x, d, p)).T[: k1 - k0]
        states.append(X)
        x = X[-1]
    X = np.vstack(states)
    rng = np.random.default_rng(check_seed(seed, "seed"))
    noise = 0.0 if sigma is None else np.broadcast_to(np.asarray(sigma, dtype=float), (NY,)) * rng.standard_normal((t.shape[0], NY))
    return FlightLog(name, t, u, X[:, :NY] + noise, "memory", ("open-loop simulation of the identification model",))
