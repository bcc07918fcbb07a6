"""The public API: every name of workbench.__all__ resolves (lazy ones included)."""

import workbench


def test_public_names_resolve():
    for name in workbench.__all__:
        assert getattr(workbench, name) is not None, name
