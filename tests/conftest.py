"""Shared fixtures: the paper's airframe and a second, coupled one."""

from __future__ import annotations

from pathlib import Path

import pytest

from workbench.model import load_airframe

ROOT = Path(__file__).resolve().parents[1]
PAPER_AIRFRAME = ROOT / "models" / "jiang2019.yaml"
COUPLED_AIRFRAME = ROOT / "tests" / "data" / "coupled.yaml"


@pytest.fixture(scope="session")
def jiang_airframe():
    """Table 1 of Jiang, Lin & Song (2019)."""
    return load_airframe(PAPER_AIRFRAME)


@pytest.fixture(scope="session")
def coupled_airframe():
    """A second airframe: J_xz != 0 and every entry of B non-zero."""
    return load_airframe(COUPLED_AIRFRAME)


@pytest.fixture(scope="session", params=["jiang2019", "coupled"])
def any_airframe(request, jiang_airframe, coupled_airframe):
    """Both airframes, for checks that must hold for any airframe the schema accepts."""
    return jiang_airframe if request.param == "jiang2019" else coupled_airframe
