"""The loop around the controller as it runs on a helicopter: servos, sensors, delays.

:class:`~workbench.simulation.closed_loop.ClosedLoop` simulates the plant with the actuator
model of its airframe (:class:`workbench.model.actuators.ActuatorModel`: quantisation, servo
dynamics with rate limits, integrated by the same RK4 steps as the rotor) and the sensor and
timing model of its scenario (:class:`workbench.simulation.sensors.SensorModel`: noise,
bias, latency, slower sensors held, a computation delay). This module owns the layout of
the loop's state beyond the plant and the per-sample inputs those models need.

The loop state ``x`` (what the rollout accumulates)::

    x = [plant state (nx) | servo states (n_servo) | memory]
    memory = [held readings (one per entry read every > 1 samples)
              | per delayed entry i, its readings of the last latency_i samples, newest first
              | the command computed last sample (4, if computation_delay = 1)]

Only the entries that need it have memory (a 2-sample latency on position is 6 states, not
24): the loop state, hence the rollout's work per sample, grows with what is modelled.
The physical part (plant and servos) is what a :class:`~workbench.simulation.result.SimResult`
holds; the memory is the loop's bookkeeping and is dropped from results.

The per-sample input ``exo`` of a loop with sensors::

    exo = [wind (2) | excitation (4, if any) | bias + noise (12) | read flags of the held entries (one each)]

(:meth:`SensorModel.bias_vector`, :meth:`SensorModel.noise`, :meth:`SensorModel.updates`):
the bias and the noise are data, so one built loop serves every sigma and bias (a
campaign's perturbations); latency, hold and computation delay shape the loop's memory and
are built in. An ideal-sensor loop takes the wind alone, as the paper's loop always did,
or ``[wind | excitation]``. The excitation (:attr:`Scenario.excitation
<workbench.simulation.scenario.Scenario.excitation>`, rad about trim in command order) is
there only in a loop built with ``excited=True``: it is added to the controller's command
(docs/excitation.md), and being data, one built loop flies every sequence. One sample, in the order of the
:mod:`workbench.simulation.sensors` docstring: read or hold, latency, control, delay, then
quantise and integrate the plant with its servos over the sample.
"""

from __future__ import annotations

import threading

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import signals as sig
from .rollout import reference_samples
from .sensors import SensorModel

__all__ = ["LoopLayout", "N_EXCITATION", "exogenous_samples", "initial_memory", "inject", "run_inputs", "sense"]

#: Entries of the measurement (the rigid-body state, Assumption 2).
N_MEAS = len(sig.MEASUREMENT)
#: Entries of the excitation in ``exo`` (one per command), in a loop that has one.
N_EXCITATION = len(sig.COMMAND)


@dataclass(frozen=True)
class LoopLayout:
    """Sizes and places of the loop state beyond the plant (module docstring).

    ``held`` lists the measurement entries read every > 1 samples; ``delayed`` the entries
    with a latency, and ``depth`` their latencies (same order).
    """

    n_plant: int
    n_servo: int
    held: tuple[int, ...] = ()
    delayed: tuple[int, ...] = ()
    depth: tuple[int, ...] = ()
    n_delay: int = 0

    @classmethod
    def of(cls, n_plant: int, n_servo: int, sensors: SensorModel) -> LoopLayout:
        every, lat = sensors.every_vector(), sensors.latency_vector()
        delayed = tuple(int(i) for i in np.flatnonzero(lat > 0))
        return cls(n_plant, n_servo, tuple(int(i) for i in np.flatnonzero(every > 1)), delayed,
                   tuple(int(lat[i]) for i in delayed), len(sig.COMMAND) if sensors.computation_delay else 0)

    @property
    def n_physical(self) -> int:
        """Plant and servo states: what results keep."""
        return self.n_plant + self.n_servo

    @property
    def n_held(self) -> int:
        return len(self.held)

    @property
    def n_history(self) -> int:
        return int(sum(self.depth))

    @property
    def n_memory(self) -> int:
        return self.n_held + self.n_history + self.n_delay

    @property
    def n_total(self) -> int:
        return self.n_physical + self.n_memory

    @property
    def held_slice(self) -> slice:
        a = self.n_physical
        return slice(a, a + self.n_held)

    @property
    def history(self) -> slice:
        a = self.n_physical + self.n_held
        return slice(a, a + self.n_history)

    @property
    def delayed_command(self) -> slice:
        a = self.n_physical + self.n_held + self.n_history
        return slice(a, a + self.n_delay)

    def memory_names(self) -> tuple[str, ...]:
        meas = sig.MEASUREMENT.names
        names = [f"held[{meas[i]}]" for i in self.held]
        for i, d in zip(self.delayed, self.depth):
            names += [f"reading[k-{j + 1}][{meas[i]}]" for j in range(d)]
        names += [f"command[k-1][{n}]" for n in sig.COMMAND.names][: self.n_delay]
        return tuple(names)


def sense(sensors: SensorModel, layout: LoopLayout, x, noise, updates):
    """The measurement the controller sees at this sample, and the memory's next readings.

    Parameters
    ----------
    sensors : SensorModel
    layout : LoopLayout
    x : casadi.MX
        The loop state (module docstring).
    noise, updates : casadi.MX
        This sample's bias plus its row of :meth:`SensorModel.noise` (12), and the entries
        ``layout.held`` of its row of :meth:`SensorModel.updates`.

    Returns
    -------
    seen : casadi.MX (12)
        ``reading_{k - latency[i]}[i]`` (:mod:`workbench.simulation.sensors`).
    memory_next : list of casadi.MX
        The held readings and the history of the next sample (the delayed command is the
        caller's).
    """
    fresh = x[: N_MEAS] + noise
    held = x[layout.held_slice]
    reading = [fresh[i] for i in range(N_MEAS)]
    for j, i in enumerate(layout.held):
        # flags are exactly 0 or 1, so the blend is exact for finite readings
        reading[i] = updates[j] * fresh[i] + (1 - updates[j]) * held[j]
    hist = x[layout.history]
    seen = list(reading)
    memory_next = [ca.vertcat(*(reading[i] for i in layout.held))] if layout.n_held else []
    a = 0
    for i, d in zip(layout.delayed, layout.depth):
        block = hist[a : a + d]  # reading_{k-1}, ..., reading_{k-d} of entry i
        seen[i] = block[d - 1]
        memory_next.append(ca.vertcat(reading[i], block[: d - 1]) if d > 1 else reading[i])
        a += d
    return ca.vertcat(*seen), memory_next


def initial_memory(sensors: SensorModel, layout: LoopLayout, x0: np.ndarray, noise0: np.ndarray,
                   command0: np.ndarray) -> np.ndarray:
    """The memory before sample 0: every earlier reading is ``reading_0`` (``x0`` plus
    ``noise0``, the first row of bias plus noise of the ``exo`` input), the command of sample
    -1 the hover trim ``command0``."""
    reading0 = np.asarray(x0[:N_MEAS], dtype=float) + np.asarray(noise0, dtype=float)
    parts = [reading0[list(layout.held)]]
    parts += [np.full(d, reading0[i]) for i, d in zip(layout.delayed, layout.depth)]
    if layout.n_delay:
        parts.append(np.asarray(command0, dtype=float))
    return np.concatenate(parts) if parts else np.zeros(0)


def exogenous_samples(winds: np.ndarray, sensors: SensorModel, layout: LoopLayout,
                      excitation: np.ndarray | None = None) -> np.ndarray:
    """The ``exo`` input of every sample, (N, 2 [+ 4] [+ 12 + n_held]): wind, the excitation
    (if given), and with sensors their bias plus noise and the read flags of the held entries."""
    N = winds.shape[0]
    parts = [winds] + ([] if excitation is None else [excitation])
    if not sensors.is_ideal:
        parts += [sensors.bias_vector() + sensors.noise(N), sensors.updates(N)[:, list(layout.held)]]
    return np.ascontiguousarray(np.hstack(parts), dtype=float)


def inject(command, excitation, lower=None, upper=None):
    """The command with the excitation added (both 4 x 1 CasADi), clipped to the amplitude
    limits ``lower``, ``upper`` (4 numbers, or None): what the servos are asked for."""
    total = command + excitation
    return total if lower is None else ca.fmin(ca.fmax(total, ca.DM(lower)), ca.DM(upper))


#: The last 16 wind sample arrays of this process (read-only), by (wind model, N, Ts, seed):
#: a campaign's sample flies its one wind with every design's loop, a tuner repeats its scenarios.
_WIND_SAMPLES: dict = {}
_WIND_LOCK = threading.Lock()


def run_inputs(scenario, t: np.ndarray, Ts: float, sensors: SensorModel, layout: LoopLayout, excited: bool,
               memo: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(refs, winds, exo)`` of a run at the sample times ``t`` (N + 1 of them): the reference
    at every ``t`` (sampled once per reference and horizon), the scenario's wind samples (the
    last 16 kept for the whole process: :data:`_WIND_SAMPLES`) and, with sensors, the loop's
    ``exo`` input (the last 16 kept per loop), N rows each.
    ``memo`` is the loop's dict of built things (read-only arrays are kept in it)."""
    N = len(t) - 1
    rkey = ("reference_samples", id(scenario.reference), N, Ts)
    hit = memo.get(rkey)
    if hit is None or hit[0] is not scenario.reference:  # sample each reference once per horizon
        refs = reference_samples(scenario.reference, t, memo=memo)
        refs.setflags(write=False)
        memo[rkey] = hit = (scenario.reference, refs)  # keeps the reference alive: id is stable
    wkey = (scenario.wind, N, Ts, scenario.seed)  # shared by every loop of the process
    with _WIND_LOCK:
        winds = _WIND_SAMPLES.pop(wkey, None)
    if winds is None:
        winds = np.ascontiguousarray(scenario.wind.samples(N, Ts, scenario.seed), dtype=float)
        winds.setflags(write=False)
    with _WIND_LOCK:
        _WIND_SAMPLES[wkey] = winds
        while len(_WIND_SAMPLES) > 16:
            _WIND_SAMPLES.pop(next(iter(_WIND_SAMPLES)))
    if sensors.is_ideal and not excited:
        return hit[1], winds, winds
    if excited:
        return hit[1], winds, exogenous_samples(winds, sensors, layout, scenario.excitation_samples(t[:N]))
    exo_memo, ekey = memo.setdefault("exo_samples", {}), (wkey, sensors, layout.held)
    if (exo := exo_memo.pop(ekey, None)) is None:  # the noise of 12 channels: milliseconds per run
        exo = exogenous_samples(winds, sensors, layout)
        exo.setflags(write=False)
    exo_memo[ekey] = exo
    if len(exo_memo) > 16:
        exo_memo.pop(next(iter(exo_memo)))
    return hit[1], winds, exo
