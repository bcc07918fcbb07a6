"""The workbench's exception hierarchy.

Every error the workbench raises on purpose derives from :class:`WorkbenchError`, so a
caller (the CLI, a notebook) can catch one type. Each subclass also derives from the
builtin it refines, as python-control does (``ControlDimension(ValueError)``).
"""

from __future__ import annotations

import copy
from typing import Any

__all__ = [
    "WorkbenchError",
    "ConfigError",
    "ModelError",
    "DesignError",
    "SynthesisError",
    "SimulationError",
    "CodegenError",
    "LogError",
    "IdentificationError",
]


def _where(file: str | None, key: str | None) -> str:
    if file is None:
        return f"{key}: " if key else ""
    return f"{file}: {key}: " if key else f"{file}: "


class WorkbenchError(Exception):
    """Base of every error raised on purpose by the workbench.

    Parameters
    ----------
    message : str
        What was expected and what was found.
    file, key : str, optional
        Where: the file and the key path in it; the message is prefixed ``file: key: ``.
    """

    def __init__(self, message: str = "", *, file: str | None = None, key: str | None = None):
        self.message = message
        self.file = file
        self.key = key
        super().__init__(_where(file, key) + message)

    def located(self, file: str | None, key: str | None = None):
        """A copy of this error (same class, same attributes) that names ``file`` and ``key``."""
        new = copy.copy(self)
        new.file, new.key = file, key
        new.args = (_where(file, key) + self.message,)
        return new


class ConfigError(WorkbenchError, ValueError):
    """A YAML file is missing, malformed, or does not match its schema; or a library call got
    a bad argument (then ``key`` is the argument's name).

    The message names the file, the key path, what was expected and what was found.
    """


class ModelError(WorkbenchError, ValueError):
    """The model cannot be evaluated or linearised at the requested point."""


class DesignError(WorkbenchError, ValueError):
    """A controller design is inconsistent (e.g. a singular G B)."""


class SynthesisError(WorkbenchError, RuntimeError):
    """A gain synthesis failed (infeasible LMI, solver failure, unstable result).

    Attributes ``method`` (pole_placement, lqr, hinf), ``check`` (the failed check),
    ``value`` (its value), ``solver``, ``status`` (the SDP solver's) and ``hint`` (what to
    try), each None when it does not apply.
    """

    def __init__(self, message: str = "", *, method: str | None = None, check: str | None = None,
                 value: Any = None, solver: str | None = None, status: str | None = None,
                 hint: str | None = None, file: str | None = None, key: str | None = None):
        super().__init__(message, file=file, key=key)
        self.method, self.check, self.value = method, check, value
        self.solver, self.status, self.hint = solver, status, hint


class SimulationError(WorkbenchError, RuntimeError):
    """A simulation could not be set up or run."""


class CodegenError(WorkbenchError, RuntimeError):
    """C code generation or compilation failed."""


class LogError(WorkbenchError, ValueError):
    """A flight log cannot be used for identification: unreadable, a missing topic or column,
    time that is not monotonic, NaN gaps, too short, or inputs that excite nothing.

    ``file`` is the log, ``key`` the field (a column, or ``topic.field`` of a ULog).
    """


class IdentificationError(WorkbenchError, RuntimeError):
    """A parameter estimation failed (the optimiser did not converge, a singular Fisher
    information where intervals are asked for)."""
