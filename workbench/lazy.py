"""Lazy public names of a package (PEP 562): a package's ``__init__`` names its API without
importing the modules that define it until a name is first used.

Importing ``workbench.simulation.closed_loop`` then costs the closed loop's own imports, not
those of every sibling (python-control, cvxpy and sympy are a second of start-up each); a
campaign worker, which needs only the closed loop, starts that much sooner.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from importlib import import_module

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for ``package``, whose name ``n`` lives in its submodule
    ``exports[n]`` (relative, e.g. ``"closed_loop"``)."""

    def __getattr__(name: str):
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)  # later lookups are plain attributes
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
