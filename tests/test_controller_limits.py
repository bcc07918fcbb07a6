"""The controller's own argument checks of its limits (workbench/design/controller.py).

Source: its docstring (rate limits: four numbers > 0, inf for none; amplitude limits: both or
neither). Written for the survivors of the mutation run of 2026-12-17 (docs/mutation.md):
`or` -> `and` and `> 0` -> `>= 0` in the rate-limit check (planted by hand: each fails here).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import workbench as wb
from tests.conftest import ROOT
from workbench.errors import DesignError


@pytest.fixture(scope="module")
def controller():
    return wb.load_design(ROOT / "designs" / "jiang2019" / "pp.yaml").controller


def test_rate_limits_are_four_positive_numbers(controller):
    for bad in ([5.0, 4.0, 4.0], [5.0, 4.0, 4.0, 0.0], [5.0, 4.0, -1.0, 8.0], [1.0] * 5):
        with pytest.raises(DesignError, match=r"^rate_limit: expected 4 numbers > 0 \(inf for none\), found \["):
            dataclasses.replace(controller, rate_limit=np.array(bad))
    ok = dataclasses.replace(controller, rate_limit=[5, 4, 4, np.inf])  # a list, ints: fine
    np.testing.assert_array_equal(ok.rate_limit, [5.0, 4.0, 4.0, np.inf])
    assert ok.rate_limit.dtype == np.float64 and ok.limited
    assert dataclasses.replace(controller, rate_limit=[np.inf] * 4).rate_limit is None  # none at all
    assert dataclasses.replace(controller, rate_limit=[0.5, 4, 4, np.inf]).rate_limit[0] == 0.5  # slow, not zero
    assert ok.state_names[-4:] == ("u_prev[col]", "u_prev[lon]", "u_prev[lat]", "u_prev[ped]")


def test_amplitude_limits_come_in_pairs(controller):
    with pytest.raises(DesignError, match=r"^actuator_lower and actuator_upper: give both or neither$"):
        dataclasses.replace(controller, actuator_lower=-np.ones(4))
    with pytest.raises(DesignError, match="give both or neither"):
        dataclasses.replace(controller, actuator_upper=np.ones(4))
    assert dataclasses.replace(controller, actuator_lower=-np.ones(4), actuator_upper=np.ones(4)).limited
    assert not controller.limited
