"""A flight log as the identification sees it: uniform samples of inputs and measured outputs.

Every reader (:mod:`workbench.identification.readers`) returns a :class:`FlightLog`, whatever
the file's format: the workbench's own series CSV, the documented plain CSV, or a PX4 ULog
(docs/identification.md#log-formats). Units are SI and the frames those of the model
(:mod:`workbench.signals`): position and velocity in the earth frame (north, east, down),
Z-Y-X Euler angles, body rates, and the four commands ``[col, lon, lat, ped]`` in rad
about the hover trim, each held over ``[t_k, t_k+1)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import signals as sig

__all__ = ["FlightLog", "OUTPUT_NAMES", "INPUT_NAMES"]

#: The measured outputs of a log, in order: the rigid-body state (Assumption 2).
OUTPUT_NAMES: tuple[str, ...] = sig.MEASUREMENT.names
#: The inputs of a log, in order.
INPUT_NAMES: tuple[str, ...] = sig.COMMAND.names


@dataclass(frozen=True, eq=False)
class FlightLog:
    """Uniformly sampled inputs and measured outputs of one flight (or one part of it).

    Attributes
    ----------
    source : str
        The file it was read from, as given (for messages), or a name.
    t : ndarray (N,)
        Sample times, s, uniform (``t[k] = t[0] + k dt``).
    u : ndarray (N, 4)
        Commands ``[col, lon, lat, ped]``, rad, held over ``[t_k, t_k+1)`` (:data:`INPUT_NAMES`).
    y : ndarray (N, 12)
        Measured ``[P (m), V (m/s), Theta (rad), omega (rad/s)]`` at ``t_k`` (:data:`OUTPUT_NAMES`).
    format : str
        ``"series"``, ``"plain"``, ``"ulog"`` or ``"memory"``.
    notes : tuple of str
        What the reader did that the user should know (a resampling, a unit conversion).
    """

    source: str
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    format: str = "memory"
    notes: tuple[str, ...] = field(default=())

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def sample_time(self) -> float:
        """dt, s."""
        return float((self.t[-1] - self.t[0]) / (self.n_samples - 1))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def segment(self, start: int, stop: int, *, suffix: str = "") -> FlightLog:
        """Samples ``start:stop`` as a log of their own (a fit or a validation part)."""
        return FlightLog(self.source + suffix, self.t[start:stop], self.u[start:stop], self.y[start:stop],
                         self.format, self.notes)

    def __repr__(self) -> str:
        return (f"FlightLog({self.source!r}, {self.n_samples} samples, dt = {self.sample_time:g} s, "
                f"{self.duration:g} s, {self.format})")
