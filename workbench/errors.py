"""The workbench's exception hierarchy.

Every error the workbench raises on purpose derives from :class:`WorkbenchError`, so a
caller (the CLI, a notebook) can catch one type. Each subclass also derives from the
builtin it refines, as python-control does (``ControlDimension(ValueError)``).
"""

from __future__ import annotations

__all__ = [
    "WorkbenchError",
    "ConfigError",
    "ModelError",
    "DesignError",
    "SynthesisError",
    "SimulationError",
    "CodegenError",
]


class WorkbenchError(Exception):
    """Base of every error raised on purpose by the workbench."""


class ConfigError(WorkbenchError, ValueError):
    """A YAML file is missing, malformed, or does not match its schema.

    The message names the file, the key path, what was expected and what was found.
    """

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        self.file = file
        self.key = key
        prefix = ""
        if file is not None:
            prefix = f"{file}"
            if key:
                prefix += f": {key}"
            prefix += ": "
        super().__init__(prefix + message)


class ModelError(WorkbenchError, ValueError):
    """The model cannot be evaluated or linearised at the requested point."""


class DesignError(WorkbenchError, ValueError):
    """A controller design is inconsistent (e.g. a singular G B)."""


class SynthesisError(WorkbenchError, RuntimeError):
    """A gain synthesis failed (infeasible LMI, solver failure, unstable result)."""


class SimulationError(WorkbenchError, RuntimeError):
    """A simulation could not be set up or run."""


class CodegenError(WorkbenchError, RuntimeError):
    """C code generation or compilation failed."""
