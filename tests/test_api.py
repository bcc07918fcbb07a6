"""The public API: every name of workbench.__all__ resolves (lazy ones included) to the
object of that name defined in the package, and the README's Python example names exist.

Source: README.md ("The same from Python") and workbench/__init__.py (PEP 562 lazy names).
"""

import inspect
import sys

import pytest

import workbench


def test_public_names_resolve():
    for name in workbench.__all__:
        assert getattr(workbench, name) is not None, name


def test_public_names_are_the_package_objects_of_that_name():
    """Each name is a class or function named ``name`` and defined in a workbench module
    (found there under that name): a lazy entry returning a module, or a wrong object, fails."""
    for name in workbench.__all__:
        obj = getattr(workbench, name)
        assert inspect.isclass(obj) or inspect.isfunction(obj), (name, type(obj))
        assert obj.__name__ == name, (name, obj)
        assert obj.__module__.startswith("workbench."), (name, obj.__module__)
        assert getattr(sys.modules[obj.__module__], name) is obj, name


def test_readme_names_and_unknown_names():
    """README.md's example uses load_airframe, FeedbackLinearization, HeliModel; an unknown
    name is an AttributeError (not None)."""
    for name in ("load_airframe", "FeedbackLinearization", "HeliModel", "load_design", "verify", "simulate"):
        assert name in workbench.__all__, name
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        workbench.not_a_name  # noqa: B018
