"""What is simulated: reference, lumped disturbance, wind, horizon and plant settings.

:class:`Scenario` is a value object; :func:`whole_samples` is the one rule that a horizon is a
whole number of controller samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config import check_int, check_real, check_seed
from ..errors import ConfigError, SimulationError
from ..model.airframe import Airframe
from ..signals import COMMAND, REFERENCE, STATE, WIND
from .disturbances import UNCERTAINTIES, LumpedDisturbance, WindModel, delta_matrix
from .references import figure_eight
from .sensors import SensorModel

if TYPE_CHECKING:  # the sequence's module imports this one
    from ..identification.excitation import InputSequence

__all__ = [
    "DEFAULT_MEMORY_LIMIT",
    "GRAPH_BYTES_PER_SUBSTEP",
    "MAX_SUBSTEPS",
    "SAMPLE_FLOATS",
    "Scenario",
    "same_sample_time",
    "whole_samples",
]

#: Floats held per controller sample during a run, per design: the plant state, the
#: reference (18), the command, the wind, status and health, and up to 40 aux and
#: controller-state entries, twice (the rollout's outputs and the assembled result).
SAMPLE_FLOATS = 2 * (len(STATE) + len(REFERENCE) + len(COMMAND) + len(WIND) + 2 + 40)

#: Memory of one RK4 substep in the closed-loop step: the substeps are unrolled into the
#: CasADi graph (about 1000 nodes each), measured as 1.5 GB for 10**6 substeps.
GRAPH_BYTES_PER_SUBSTEP = 1500

#: Most RK4 substeps per controller sample: each is unrolled into the compiled step (1000
#: substeps are 10**6 graph nodes and a C file a compiler takes minutes over).
MAX_SUBSTEPS = 1000

#: Default limit of :meth:`Scenario.memory_estimate`, GB (1e9 bytes); None lifts it.
DEFAULT_MEMORY_LIMIT = 4.0



# =============================================================================== scenario
def same_sample_time(a: float, b: float) -> bool:
    """The one rule for a scenario's and a design's sample times: equal to 1e-12 relative
    (a design's discrete-time law is built for its own Ts; nothing is ever resampled)."""
    return math.isclose(a, b, rel_tol=1e-12)


def whole_samples(duration: float, sample_time: float) -> int | None:
    """``duration / sample_time`` when it is a whole number >= 1 (to 1e-9), else None."""
    n = round(duration / sample_time)
    if n < 1 or abs(n * sample_time - duration) > 1e-9 * max(1.0, duration):
        return None
    return int(n)


@dataclass(frozen=True)
class Scenario:
    """What is simulated: reference, disturbances, wind, horizon and plant settings.

    Parameters
    ----------
    reference : Reference
        A :mod:`workbench.simulation.references` trajectory (``.function()``: t -> ref (18)); default
        Eq. (39), :func:`~workbench.simulation.references.figure_eight`.
    duration : float
        Final time, s (default 30 s: take-off plus one 23 s figure-8; docs/paper-notes.md#open-duration-sample-time). Must be a
        whole number of sample times.
    sample_time : float or None
        Controller sample time Ts, s. ``None`` (default): the design's own. Otherwise it
        must equal the design's (the law's discrete-time gains are built for it): a
        mismatch is a :class:`~workbench.errors.SimulationError`, never a silent resample.
    substeps : int
        RK4 steps per controller sample (plant step ``h = Ts / substeps``), default 1.
    flapping : bool
        Include the flapping / servo lag of Eq. (38) in the plant (default True).
    uncertainty : {"paper", "random", "none"} or 6x9 array
        ``Delta`` of Eq. (37): the printed matrix, a random one (entries uniform on
        (-0.5, 0.5), seeded by ``uncertainty_seed``), zero, or an explicit matrix.
        ``B_wind`` is the paper's in every case: ``"none"`` means no model error (Delta = 0),
        as it does in a campaign; for no wind, give a ``WindModel`` with zero mean and
        ``sigma = 0``.
    uncertainty_seed : int
        Seed of the ``"random"`` Delta.
    wind : WindModel
        The wind of Sec. 4 (default: mean (5, 5) m/s, tau_c = 3.2 s, sigma = 20 ft/s,
        rho = 1/2, exact discretisation).
    seed : int
        Seed of the wind samples (stated in every result).
    divergence_bound : float
        Position error, m, above which the run is declared diverged (default 100 m).
    memory_limit : float or None
        Largest memory estimate (:meth:`memory_estimate`) of one design's run, GB (1e9
        bytes; default :data:`DEFAULT_MEMORY_LIMIT`). A longer horizon is refused before
        anything is allocated (:meth:`n_steps`); ``None`` allows any size.
    sensors : SensorModel
        Noise, bias, latency and read period of the measured groups, and the computation
        delay of the command (:mod:`workbench.simulation.sensors`, whose docstring gives the
        order of one sample). Default :class:`~workbench.simulation.sensors.SensorModel` ``()``:
        the paper's exact, undelayed state feedback (Assumption 2).
    excitation : InputSequence or None
        Identification inputs added to the controller's command at each sample, before the
        servos (:class:`workbench.identification.excitation.InputSequence`, or any object
        with its ``value_at(t) -> (len(t), 4)`` and ``summary()``); its values are data of the
        loop's ``exo`` input (:mod:`workbench.simulation.realism`), so one built loop flies
        every sequence. Default None: the controller's command alone.
    """

    reference: Any = None
    duration: float = 30.0
    sample_time: float | None = None
    substeps: int = 1
    flapping: bool = True
    uncertainty: Any = "paper"
    uncertainty_seed: int = 0
    wind: WindModel = field(default_factory=WindModel)
    seed: int = 0
    divergence_bound: float = 100.0
    memory_limit: float | None = DEFAULT_MEMORY_LIMIT
    sensors: SensorModel = field(default_factory=SensorModel)
    excitation: InputSequence | None = None

    def __post_init__(self):
        if self.reference is None:
            object.__setattr__(self, "reference", figure_eight())
        if not callable(getattr(self.reference, "function", None)):
            raise ConfigError(
                f"reference: expected a workbench.simulation.references trajectory with .function(), "
                f"found {type(self.reference).__name__}"
            )
        object.__setattr__(self, "duration", check_real(self.duration, "duration", positive=True))
        if self.sample_time is not None:
            object.__setattr__(self, "sample_time", check_real(self.sample_time, "sample_time", positive=True))
        object.__setattr__(self, "substeps", check_int(self.substeps, "substeps", 1, MAX_SUBSTEPS))
        if not isinstance(self.flapping, bool):
            raise ConfigError(f"flapping: expected true or false, found {self.flapping!r}")
        unc = self.uncertainty
        if isinstance(unc, str):
            if unc not in UNCERTAINTIES:
                raise ConfigError(
                    f"uncertainty: expected one of {', '.join(UNCERTAINTIES)} or a 6x9 matrix, "
                    f"found {unc!r}"
                )
        else:
            arr = np.asarray(unc, dtype=float)
            if arr.shape != (6, 9) or not np.all(np.isfinite(arr)):
                raise ConfigError(f"uncertainty: expected a finite 6x9 matrix, found shape {arr.shape}")
            object.__setattr__(self, "uncertainty", tuple(tuple(float(v) for v in row) for row in arr))
        object.__setattr__(self, "uncertainty_seed", check_seed(self.uncertainty_seed, "uncertainty_seed"))
        if not isinstance(self.wind, WindModel):
            raise ConfigError(f"wind: expected a WindModel, found {type(self.wind).__name__}")
        object.__setattr__(self, "seed", check_seed(self.seed, "seed"))
        object.__setattr__(self, "divergence_bound", check_real(self.divergence_bound, "divergence_bound", positive=True))
        object.__setattr__(self, "memory_limit", check_real(self.memory_limit, "memory_limit", positive=True,
                                                            allow_none=True))
        if not isinstance(self.sensors, SensorModel):
            raise ConfigError(f"sensors: expected a SensorModel, found {type(self.sensors).__name__}")
        exc = self.excitation
        if exc is not None and not (callable(getattr(exc, "value_at", None)) and callable(getattr(exc, "summary", None))):
            raise ConfigError(f"excitation: expected an InputSequence (workbench.identification.excitation) or None, "
                              f"found {type(exc).__name__}")

    # ------------------------------------------------------------------ helpers
    def lumped(self, airframe: Airframe) -> LumpedDisturbance:
        """The lumped disturbance of Eq. (37) for ``airframe``."""
        if isinstance(self.uncertainty, str):
            return LumpedDisturbance.with_delta(airframe, delta_matrix(self.uncertainty, self.uncertainty_seed))
        return LumpedDisturbance.with_delta(airframe, np.asarray(self.uncertainty))

    def resolve_sample_time(self, design_sample_time: float) -> float:
        """The sample time to use with a design of sample time ``design_sample_time``.

        Raises
        ------
        SimulationError
            If this scenario fixes a different sample time.
        """
        Ts = float(design_sample_time)
        if self.sample_time is not None and not same_sample_time(self.sample_time, Ts):
            raise SimulationError(
                f"the scenario's sample time {self.sample_time:g} s differs from the design's "
                f"{Ts:g} s; the design's discrete-time law is built for its own Ts"
            )
        return Ts

    def memory_estimate(self, sample_time: float) -> float:
        """Bytes one design's run at ``sample_time`` holds: ``(N + 1) x SAMPLE_FLOATS x 8``
        for the ``N = duration / Ts`` samples, plus the unrolled substeps of the step
        (``substeps x GRAPH_BYTES_PER_SUBSTEP``)."""
        samples = self.duration / check_real(sample_time, "sample_time", positive=True) + 1.0
        return samples * SAMPLE_FLOATS * 8.0 + self.substeps * GRAPH_BYTES_PER_SUBSTEP

    def memory_problem(self, sample_time: float) -> str | None:
        """Why a run at ``sample_time`` is refused by :attr:`memory_limit`, or None."""
        if self.memory_limit is None:
            return None
        need = self.memory_estimate(sample_time)
        if need <= self.memory_limit * 1e9:
            return None
        return (f"a run of {self.duration:g} s at Ts = {sample_time:g} s with {self.substeps} substep(s) needs "
                f"about {need / 1e9:.3g} GB ({self.duration / sample_time + 1:.4g} samples x {SAMPLE_FLOATS} "
                f"floats x 8 bytes per design), above the memory limit of {self.memory_limit:g} GB; shorten "
                "the run, or raise the limit (memory_limit, null for none)")

    def n_steps(self, sample_time: float) -> int:
        """Number of controller samples ``N = duration / Ts`` (must be a whole number).

        Raises
        ------
        SimulationError
            ``N`` is not whole, or the run would exceed :attr:`memory_limit`
            (:meth:`memory_problem`), checked before anything is allocated.
        """
        problem = self.memory_problem(sample_time)
        if problem is not None:
            raise SimulationError(problem)
        n = whole_samples(self.duration, sample_time)
        if n is None:
            raise SimulationError(
                f"duration {self.duration:g} s is not a whole number of sample times "
                f"Ts = {sample_time:g} s"
            )
        return n

    def settings(self) -> dict:
        """The scenario as plain data (stated with every result)."""
        ref = self.reference
        ref_info = ref.summary() if callable(getattr(ref, "summary", None)) else {"name": getattr(ref, "name", "?")}
        unc = self.uncertainty if isinstance(self.uncertainty, str) else "matrix"
        out = {
            "duration": self.duration,
            "sample_time": self.sample_time,
            "substeps": self.substeps,
            "integrator": "rk4",
            "flapping": self.flapping,
            "uncertainty": unc,
            "uncertainty_seed": self.uncertainty_seed if unc == "random" else None,
            "wind": self.wind.settings() | {"held": "zero-order hold over each controller period"},
            "seed": self.seed,
            "divergence_bound": self.divergence_bound,
            "reference": ref_info,
            "sensors": self.sensors.settings(),
            "initial_state": "hover trim at the origin (T_m = m g, T_m' = 0)",
        }
        if unc == "matrix":
            out["uncertainty_matrix"] = [list(r) for r in self.uncertainty]
        if self.excitation is not None:  # stated only when there is one (results without it are unchanged)
            out["excitation"] = self.excitation.summary()
        return out

    def excitation_samples(self, t: np.ndarray) -> np.ndarray | None:
        """The excitation at the sample times ``t`` (len(t), 4), rad, or None without one."""
        if self.excitation is None:
            return None
        values = np.ascontiguousarray(self.excitation.value_at(np.asarray(t, dtype=float)), dtype=float)
        if values.shape != (len(t), len(COMMAND)) or not np.all(np.isfinite(values)):
            raise SimulationError(f"excitation: expected {len(t)} x {len(COMMAND)} finite values, found {values.shape}")
        return values
