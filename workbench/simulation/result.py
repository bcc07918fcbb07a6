"""One closed-loop run as a result object, and its CSV, MAT and pandas exports.

In a notebook a :class:`SimResult` shows as one line (design, samples, Ts, divergence) or
as a summary table with its metrics (``_repr_html_``); :meth:`SimResult.to_dataframe`
gives one row per sample time with the columns named with their units, taken from
:mod:`workbench.signals` (:func:`column_unit`).
"""

from __future__ import annotations

import csv
import json
import math
import numbers
from dataclasses import dataclass, field
from functools import cached_property
from os import PathLike
from pathlib import Path

import numpy as np

from .. import signals as sig
from ..config import check_int
from ..errors import ConfigError
from ..notebook import html_fields
from .metrics import compute_metrics

__all__ = [
    "MEAS_NAMES",
    "REF_NAMES",
    "SimResult",
    "column_unit",
]


#: Column names of the reference vector ``ref`` (18), :mod:`workbench.model.linearization`.
REF_NAMES: tuple[str, ...] = sig.REFERENCE.names


_LAYOUT_UNITS = {
    **dict(zip(sig.STATE.names, sig.STATE.units)),
    **dict(zip(sig.REFERENCE.names, sig.REFERENCE.units)),
    **{f"u_{n}": u for n, u in zip(sig.COMMAND.names, sig.COMMAND.units)},
    **dict(zip(sig.WIND.names, sig.WIND.units)),
    **{f"meas_{n}": u for n, u in zip(sig.MEASUREMENT.names, sig.MEASUREMENT.units)},
}

#: Column names of the measurement (:attr:`SimResult.measurement`, a run with a sensor model).
MEAS_NAMES: tuple[str, ...] = tuple(f"meas_{n}" for n in sig.MEASUREMENT.names)


def column_unit(name: str, *, position_degree: int = 4, yaw_degree: int = 2) -> str:
    """The unit of a column of :meth:`SimResult.to_dataframe` (and of the CSV of ``to_csv``).

    State, reference, command (``u_col`` ...) and wind columns take theirs from the
    layouts of :mod:`workbench.signals`, the measurement columns (``meas_x`` ...) those of
    the state they measure. The aux output (:func:`workbench.signals.aux_names`)
    is derived from its meaning: e_Pk is the (k-1)-th derivative of the position error, m/s^(k-1)
    (Eq. 12); e_psik that of the yaw error, rad/s^(k-1) (Eq. 16); u_P and u_psi are the
    virtual inputs of the chains, the ``position_degree``-th (4) derivative of position,
    m/s^4, and the ``yaw_degree``-th (2) of yaw, rad/s^2 (Eqs. 29-30). The sliding
    variables s have the unit of G e, which depends on the manifold (m/s^3 for G = B^T,
    m s for G = C (A+BK)^-1, Eq. 27): "-". The controller state ``ctrl_T_m`` is in N,
    ``ctrl_T_m_dot`` in N/s; the laws' own states, ``status`` and ``health`` are "-".
    """
    if name in _LAYOUT_UNITS:
        return _LAYOUT_UNITS[name]
    if name.startswith("ctrl_"):
        return sig.CONTROLLER_STATE_UNITS.get(name[len("ctrl_"):], "-")
    return sig.aux_unit(name, position_degree=position_degree, yaw_degree=yaw_degree)


@dataclass(frozen=True, eq=False, repr=False)
class SimResult:
    """One closed-loop run, sampled at the controller's sample times.

    Attributes
    ----------
    design : str
        Design name.
    t : ndarray (N+1,)
        Sample times ``t_k = k Ts``.
    x : ndarray (N+1, nx)
        Plant state at the samples (:attr:`state_names`; 14 with flapping).
    u : ndarray (N, 4)
        Command ``u_c = [col, lon, lat, ped]`` held over ``[t_k, t_k+1)``.
    ref : ndarray (N+1, 18)
        Reference vector at the samples (:data:`REF_NAMES`).
    aux : ndarray (N, n_aux)
        The controller's ``aux`` output (:attr:`aux_names`: e_P, e_psi, s, u_P, u_psi).
    wind : ndarray (N, 2)
        ``d_wind`` held over each period, m/s (body x_b, y_b).
    status : ndarray (N,) int
        Controller status; ``-1`` after the divergence sample.
    health : ndarray (N,) int
        Simulator verdict per sample (:data:`HEALTH_CODES`), as computed in the step.
    diverged : bool
    divergence_time : float or None
        ``t_k`` of the first unhealthy sample.
    divergence_index : int or None
        Its index ``k`` (``x[k]`` is kept; ``x[k+1:]`` and ``u[k:]`` are NaN).
    divergence_reason : str or None
    settings : dict
        Scenario settings plus the resolved sample time, number of steps, plant step,
        backend.
    controller_state : ndarray (N+1, n_c) or None
        The controller's internal state at the samples (:attr:`controller_state_names`).
    actuator_lower, actuator_upper : ndarray (4,) or None
        The airframe's command limits, if it has any.
    actuator_rate_limit : ndarray (4,) or None
        The command rate limits, rad/s (inf where a command has none); None when the run
        has no actuator model. Read by the actuation indices of :mod:`.metrics`.
    actuator_bandwidth : ndarray (4,) or None
        The servo bandwidths, rad/s (NaN where unknown); None when the run has no actuator
        model. Its Hz value is the high-frequency cut-off of :mod:`.metrics`.
    measurement : ndarray (N, 12) or None
        What the controller saw at each sample (:data:`workbench.signals.MEASUREMENT`) when
        the scenario has a sensor model (noise, bias, latency, hold); None for ideal sensors,
        where it is ``x[:-1, :12]``.
    timing : dict
        Seconds: ``prepare`` (reference and wind samples, initial state), ``build``
        (building / compiling / loading the Function; ~0 when already built), ``run`` (the
        rollout alone), ``assemble`` (divergence detection, packing this result).
    """

    design: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    ref: np.ndarray
    aux: np.ndarray
    aux_names: tuple[str, ...]
    wind: np.ndarray
    status: np.ndarray
    health: np.ndarray
    diverged: bool
    divergence_time: float | None
    divergence_index: int | None
    divergence_reason: str | None
    settings: dict
    state_names: tuple[str, ...]
    controller_state: np.ndarray | None = None
    controller_state_names: tuple[str, ...] = ()
    actuator_lower: np.ndarray | None = None
    actuator_upper: np.ndarray | None = None
    timing: dict = field(default_factory=dict)
    actuator_rate_limit: np.ndarray | None = None
    actuator_bandwidth: np.ndarray | None = None
    measurement: np.ndarray | None = None

    command_names = sig.COMMAND.names

    # ------------------------------------------------------------------ conveniences
    @property
    def n_steps(self) -> int:
        """Number of controller samples N."""
        return int(self.u.shape[0])

    @property
    def sample_time(self) -> float:
        return float(self.settings["sample_time"])

    @property
    def valid_samples(self) -> int:
        """Number of leading samples of ``x`` before the divergence (N+1 if none)."""
        return self.t.size if self.divergence_index is None else int(self.divergence_index)

    @property
    def position(self) -> np.ndarray:
        """P (N+1, 3), m, NED."""
        return self.x[:, sig.P]

    @property
    def velocity(self) -> np.ndarray:
        """V (N+1, 3), m/s, earth frame."""
        return self.x[:, sig.V]

    @property
    def attitude(self) -> np.ndarray:
        """Theta = [phi, theta, psi] (N+1, 3), rad."""
        return self.x[:, sig.THETA]

    @property
    def rates(self) -> np.ndarray:
        """omega = [p, q, r] (N+1, 3), rad/s."""
        return self.x[:, sig.OMEGA]

    @property
    def reference_position(self) -> np.ndarray:
        """P_d (N+1, 3)."""
        return self.ref[:, sig.REF_P]

    @property
    def position_error(self) -> np.ndarray:
        """P - P_d (N+1, 3), m (e_P1 of Eq. 12)."""
        return self.x[:, sig.P] - self.ref[:, sig.REF_P]

    @property
    def position_error_norm(self) -> np.ndarray:
        """||P - P_d|| (N+1,), m."""
        return np.linalg.norm(self.position_error, axis=1)

    @cached_property
    def yaw_error(self) -> np.ndarray:
        """psi - psi_d wrapped to [-pi, pi) (N+1,), rad (e_psi1 of Eq. 16); computed once
        (read-only: the metrics and the tuner's objective both read it)."""
        e = self.x[:, sig.PSI] - self.ref[:, sig.REF_PSI]
        out = (e + np.pi) % (2.0 * np.pi) - np.pi
        out.setflags(write=False)
        return out

    # ------------------------------------------------------------------ notebook
    def _divergence_words(self) -> str:
        if not self.diverged:
            return "not diverged"
        reason = f" ({self.divergence_reason})" if self.divergence_reason else ""
        return f"diverged at t={self.divergence_time:g} s{reason}"

    def __repr__(self) -> str:
        return (f"SimResult({self.design!r}, N={self.n_steps} samples, Ts={self.sample_time:g}, "
                f"t=0..{self.t[-1]:g} s, {self._divergence_words()})")

    def _repr_html_(self) -> str:
        """The run in a table: design, samples, divergence, and its :class:`Metrics`."""
        m = compute_metrics(self)
        ref = self.settings.get("reference", "-")
        rows = [
            ("design", self.design),
            ("samples", f"N = {self.n_steps} of Ts = {self.sample_time:g} s (t = 0 .. {self.t[-1]:g} s)"),
            ("reference", ref.get("name", "-") if isinstance(ref, dict) else ref),
            ("backend", self.settings.get("backend", "-")),
            ("divergence", self._divergence_words()),
        ]
        return f"<div>SimResult<br>{html_fields(rows)}{m._repr_html_()}</div>"

    def to_dataframe(self):
        """One row per sample time (N+1 rows), columns named with their units.

        Returns
        -------
        pandas.DataFrame
            Index ``"t [s]"``; columns ``"x [m]"``, ..., ``"ref_x [m]"``, ...,
            ``"u_col [rad]"``, ..., the aux output (``"e_P1x [m]"``, ``"s_P[0] [-]"``, ...),
            ``"wind_x [m/s]"``, ``"status [-]"``, ``"health [-]"``, the controller state
            (``"ctrl_T_m [N]"``, ...) and, for a run with a sensor model, the measurement
            (``"meas_x [m]"``, ...), in the order of :meth:`to_csv`; units from
            :func:`column_unit`. Per-step columns (u, aux, wind, status, health, meas) are NaN
            in the last row.
        """
        # pandas is needed only here; importing it on first use keeps it out of every
        # simulation and campaign worker that never builds a frame
        import pandas as pd

        names, data = self._columns()
        degree_P = sum(1 for n in self.aux_names if n.startswith("e_P") and n.endswith("x"))
        degree_psi = sum(1 for n in self.aux_names if n.startswith("e_psi"))
        labels = [f"{n} [{column_unit(n, position_degree=degree_P, yaw_degree=degree_psi)}]" for n in names[1:]]
        return pd.DataFrame(data[:, 1:], columns=labels, index=pd.Index(data[:, 0], name="t [s]"))

    # ------------------------------------------------------------------ export
    def _per_step(self, a) -> np.ndarray:
        """A per-step array (N rows) as N+1 rows, the last one NaN: row k holds what was
        applied over ``[t_k, t_k+1)``, and the last sample time has no step after it."""
        a = np.asarray(a, dtype=float)
        a = a.reshape(a.shape[0], -1)
        out = np.full((self.t.size, a.shape[1]), np.nan)
        out[: a.shape[0]] = a
        return out

    def _columns(self) -> tuple[list[str], np.ndarray]:
        names = ["t", *self.state_names, *REF_NAMES, *(f"u_{c}" for c in sig.COMMAND.names),
                 *self.aux_names, *sig.WIND.names, "status", "health"]
        blocks = [self.t.reshape(-1, 1), self.x, self.ref, self._per_step(self.u), self._per_step(self.aux),
                  self._per_step(self.wind), self._per_step(self.status), self._per_step(self.health)]
        if self.controller_state is not None:
            names += [f"ctrl_{n}" for n in self.controller_state_names]
            blocks.append(self.controller_state)
        if self.measurement is not None:
            names += list(MEAS_NAMES)
            blocks.append(self._per_step(self.measurement))
        return names, np.hstack(blocks)

    def column_units(self, names) -> list[str]:
        """The unit of each column name of :meth:`to_csv` / :meth:`to_dataframe`
        (:func:`column_unit`, with this design's chain degrees for u_P and u_psi)."""
        degree_P = sum(1 for n in self.aux_names if n.startswith("e_P") and n.endswith("x"))
        degree_psi = sum(1 for n in self.aux_names if n.startswith("e_psi"))
        return ["s" if n == "t" else column_unit(n, position_degree=degree_P, yaw_degree=degree_psi) for n in names]

    def metadata(self) -> dict:
        """Design, divergence and settings, as plain data."""
        return {
            "design": self.design,
            "diverged": self.diverged,
            "divergence_time": self.divergence_time,
            "divergence_reason": self.divergence_reason,
            "settings": self.settings,
            "timing": self.timing,
        }

    def to_csv(self, path: str | PathLike[str], *, every: int = 1) -> Path:
        """Write one row per sample time (N+1 rows), or every ``every``-th sample, and its
        metadata beside it.

        The first line of the CSV is the header (column names as in :meth:`to_dataframe`,
        without units); every other line is one sample time. Per-step columns (u, aux, wind,
        status, health: what was applied over ``[t_k, t_k+1)``; and ``meas_x`` ... ``meas_r``,
        what the controller saw at ``t_k``, written only for a run with a sensor model,
        :attr:`measurement`) are empty (NaN) in the last row, which has no step after it.
        ``pandas.read_csv(path)`` and the ``csv`` module read it as it is; so does MATLAB's
        ``readtable``.

        The sidecar ``<name>.json`` (the CSV's path with the suffix ``.json``) holds
        :meth:`metadata` (design, divergence, settings, timing), the ``csv`` file name, the
        ``every`` step, and per column its ``name``, ``unit`` (:func:`column_unit`) and, for
        the state, reference, command, wind and measurement columns, its ``description``
        from :mod:`workbench.signals` (``"measured <description>"`` for ``meas_*``).
        Non-finite numbers are written as ``null`` (strict JSON).

        Returns
        -------
        Path
            The sidecar JSON file.

        Raises
        ------
        ConfigError
            If ``path`` ends in ``.json`` (the CSV would be its own sidecar).
        """
        path = Path(path)
        sidecar = path.with_suffix(".json")
        if sidecar == path:
            raise ConfigError("a CSV path must not end in .json (its metadata goes to <name>.json)", file=str(path))
        k = _every(every)
        names, data = self._columns()
        data = data[::k]
        units = self.column_units(names)
        columns = [{"name": n, "unit": u, **({"description": _DESCRIPTIONS[n]} if n in _DESCRIPTIONS else {})}
                   for n, u in zip(names, units)]
        meta = {"csv": path.name, "every": k, "rows": int(data.shape[0]), **self.metadata(), "columns": columns}
        with open(path, "w", newline="") as fh:
            csv.writer(fh).writerow(names)
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")
        sidecar.write_text(json.dumps(_plain(meta), indent=1, allow_nan=False) + "\n", encoding="utf-8")
        return sidecar

    def to_mat(self, path: str | PathLike[str], *, every: int = 1) -> None:
        """Write a MATLAB ``.mat`` file (:func:`scipy.io.savemat`, compressed), with every
        ``every``-th sample time.

        Every time series has one row per sample time (N+1 rows, like ``t``), so
        ``[t u]`` and ``plot(t, u)`` work: ``t`` (column, s), ``x``, ``ref``,
        ``controller_state`` are the values at ``t_k``; ``u``, ``aux``, ``wind``,
        ``status``, ``health`` are what was applied over ``[t_k, t_k+1)`` (zero-order
        hold; use ``stairs``), NaN in the last row, which has no step after it. Beside
        them: the name lists (``state_names``, ``ref_names``, ``command_names``,
        ``aux_names``, ``controller_state_names``, ``wind_names``, cell arrays); ``units``, a
        struct with one field per series (a cell array with the unit of each column,
        ``units.t`` = 's'); ``descriptions``, a struct with one sentence per variable
        (which sample each row is); ``design``, ``diverged``, ``divergence_time`` (NaN if
        none), ``divergence_reason`` and ``settings`` (struct).
        """
        from scipy.io import savemat

        cell = lambda names: np.array(list(names), dtype=object)
        k = _every(every)
        units_of = lambda names: cell(self.column_units(names))
        data = {
            "design": self.design,
            "t": self.t[::k].reshape(-1, 1),
            "x": self.x[::k],
            "u": self._per_step(self.u)[::k],
            "ref": self.ref[::k],
            "aux": self._per_step(self.aux)[::k],
            "wind": self._per_step(self.wind)[::k],
            "status": self._per_step(self.status)[::k],
            "health": self._per_step(self.health)[::k],
            "state_names": cell(self.state_names),
            "ref_names": cell(REF_NAMES),
            "command_names": cell(sig.COMMAND.names),
            "aux_names": cell(self.aux_names),
            "wind_names": cell(sig.WIND.names),
            "diverged": bool(self.diverged),
            "divergence_time": math.nan if self.divergence_time is None else self.divergence_time,
            "divergence_reason": self.divergence_reason or "",
            "settings": _matlab(self.settings),
        }
        units = {
            "t": "s", "x": units_of(self.state_names), "u": units_of(f"u_{c}" for c in sig.COMMAND.names),
            "ref": units_of(REF_NAMES), "aux": units_of(self.aux_names), "wind": units_of(sig.WIND.names),
            "status": "-", "health": "-",
        }
        descriptions = dict(_MAT_DESCRIPTIONS)
        if self.controller_state is not None:
            data["controller_state"] = self.controller_state[::k]
            data["controller_state_names"] = cell(self.controller_state_names)
            units["controller_state"] = units_of(f"ctrl_{n}" for n in self.controller_state_names)
        else:
            del descriptions["controller_state"]
        data["units"] = units
        data["descriptions"] = descriptions
        savemat(str(path), data, oned_as="column", do_compression=True)


#: The meaning of each column of the state, reference, command and wind layouts
#: (:mod:`workbench.signals`), by CSV column name.
_DESCRIPTIONS = {
    "t": "sample time t_k = k Ts",
    **{n: m for n, _, m in sig.STATE.entries},
    **{n: m for n, _, m in sig.REFERENCE.entries},
    **{f"u_{n}": f"command {m}, held over [t_k, t_k+1)" for n, _, m in sig.COMMAND.entries},
    **{n: f"{m}, held over [t_k, t_k+1)" for n, _, m in sig.WIND.entries},
    **{f"meas_{n}": f"measured {m}: what the controller saw at t_k (sensor model)"
       for n, _, m in sig.MEASUREMENT.entries},
    "status": "controller status of the step from t_k (0 ok; -1 after the divergence sample)",
    "health": "simulator verdict of the step from t_k (0 healthy)",
}

_HELD = "held over [t_k, t_k+1) (zero-order hold); NaN in the last row, which has no step after it"
#: One sentence per variable of :meth:`SimResult.to_mat`.
_MAT_DESCRIPTIONS = {
    "t": "sample times t_k = k Ts, s (one row per sample time; every series has as many rows)",
    "x": "plant state at t_k (columns: state_names, units: units.x)",
    "u": f"command u_c = [col, lon, lat, ped], rad, {_HELD}",
    "ref": "reference vector at t_k: P_d and its first four derivatives, psi_d, psi_d', psi_d'' (ref_names)",
    "aux": f"the controller's aux output of the step from t_k (aux_names), {_HELD}",
    "wind": f"d_wind along body x_b, y_b, m/s, {_HELD}",
    "status": f"controller status of the step from t_k (0 ok, -1 after the divergence sample), {_HELD}",
    "health": f"simulator verdict of the step from t_k (0 healthy), {_HELD}",
    "controller_state": "the controller's internal state at t_k (controller_state_names)",
    "settings": "scenario settings, resolved sample time, number of steps, plant step, backend",
}


def _plain(value):
    """Plain JSON data: arrays as lists, numpy scalars as numbers, non-finite floats as None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (numbers.Integral, np.integer)):
        return int(value)
    if isinstance(value, (numbers.Real, np.floating)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    return str(value)


def _every(every: int) -> int:
    return check_int(every, "every", 1)


def _matlab(value):
    """Plain data -> something savemat accepts (None -> empty, nested dicts -> structs)."""
    if value is None:
        return np.zeros((0, 0))
    if isinstance(value, dict):
        return {str(k): _matlab(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
            return np.asarray(value, dtype=float)
        return np.array([_matlab(v) for v in value], dtype=object)
    return value
