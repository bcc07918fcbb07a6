"""The interface of the Eq. (37) CasADi Functions (workbench.simulation.disturbances).

Source: the docstrings of ``lumped_disturbance_parametric`` ("``(x, d_wind, q, p) ->
(Delta_F, Delta_M)``", q the 54 + 12 entries of vec(Delta) and vec(B_wind), p the airframe
numbers of PARAMETER_NAMES, nx = 14 by default) and ``LumpedDisturbance.function``
("``lumped_disturbance``: (x, d_wind) -> (Delta_F, Delta_M)", nx = 14 by default with
flapping, 12 without; nx < 12 refused). These names are what callers use to call the
Functions by keyword and what the generated C is named after. The numbers of Eq. (37)
themselves are checked against numpy in tests/test_disturbances.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import ConfigError
from workbench.model.helicopter import PARAMETER_NAMES
from workbench.simulation.disturbances import LumpedDisturbance, lumped_disturbance_parametric


def test_parametric_function_names_and_sizes():
    f = lumped_disturbance_parametric()  # default: 14 plant states (flapping)
    assert f.name() == "lumped_disturbance_parametric"
    assert f.name_in() == ["x", "d_wind", "q", "p"] and f.name_out() == ["Delta_F", "Delta_M"]
    assert [f.size1_in(i) for i in range(4)] == [14, 2, 54 + 12, len(PARAMETER_NAMES)]
    assert [f.size1_out(i) for i in range(2)] == [3, 3]
    assert lumped_disturbance_parametric(12).size1_in(0) == 12


def test_fixed_function_names_sizes_and_keyword_call(jiang_airframe):
    """Called by keyword with the documented names, at a state of 12 and of 14 entries, it
    gives what evaluate gives (the one-state convenience)."""
    lump = LumpedDisturbance.paper(jiang_airframe)
    f = lump.function()
    assert f.name() == "lumped_disturbance"
    assert f.name_in() == ["x", "d_wind"] and f.name_out() == ["Delta_F", "Delta_M"]
    assert f.size1_in(0) == 14 and lump.function(12).size1_in(0) == 12
    rng = np.random.default_rng(5)
    for nx in (12, 14):
        x, w = rng.normal(size=nx), rng.normal(size=2)
        out = lump.function(nx)(x=x, d_wind=w)
        dF, dM = lump.evaluate(x, w)
        assert np.array_equal(np.asarray(out["Delta_F"]).ravel(), dF)
        assert np.array_equal(np.asarray(out["Delta_M"]).ravel(), dM)
    with pytest.raises(ConfigError, match="nx"):
        lump.function(11)
