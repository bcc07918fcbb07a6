"""The per-sample draws of a Monte Carlo campaign (workbench.campaign.sampling).

Source: the documented contract of the campaign (module docstring of
workbench/campaign/sampling.py, PerturbationSpec of the study schema, and docs/files.md's
``montecarlo`` section): sample ``i`` of seed ``S`` is drawn from
``numpy.random.default_rng([S, i])``; Delta of Eq. (37) uniform on (-0.5, 0.5) for
``uncertainty: random`` (Jiang, Lin & Song 2019, Sec. 4), the paper's matrix for
``paper``, zero for ``none``; then the wind seed; then one factor uniform on (1 - f, 1 + f)
per perturbed entry, in the order of the schema's fields (mass, inertia Jxx, Jyy, Jzz,
Jxz, Z_w, Z_col, omega_coefficient 3x3, control_matrix 3x4, tau_f), a parameter with f = 0
drawing nothing; the plant airframe is the study's with each entry times its factor.

The expected samples are replayed here with plain numpy from that description. This pins
the layout of the random stream: a campaign's sample is the same sample in every version
that keeps the layout (a changed layout changes every campaign's samples, so it must be a
deliberate change of this test). Numbers are compared exactly: the replay makes the same
draws and the same single products.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from workbench.campaign import draw_sample
from workbench.simulation.disturbances import PAPER_DELTA
from workbench.study import load_study
from tests.conftest import PAPER_AIRFRAME, ROOT

ALL = {"mass": 0.1, "inertia": 0.2, "Z_w": 0.05, "Z_col": 0.3, "omega_coefficient": 0.15,
       "control_matrix": 0.25, "tau_f": 0.4}
ORDER = (("mass", ()), ("inertia", (4,)), ("Z_w", ()), ("Z_col", ()), ("omega_coefficient", (3, 3)),
         ("control_matrix", (3, 4)), ("tau_f", ()))


def study(tmp_path, uncertainty="random", perturbations=ALL):
    spec = {
        "name": "draws",
        "airframe": str(PAPER_AIRFRAME),
        "designs": [str(ROOT / "designs" / "jiang2019" / "pp.yaml")],
        "scenario": {"duration": 0.01, "sample_time": 0.001, "reference": {"type": "hover"}},
        "montecarlo": {"uncertainty": uncertainty, "perturbations": dict(perturbations)},
    }
    path = tmp_path / f"study_{uncertainty}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return load_study(path)


def replay(seed, sample_id, uncertainty, perturbations):
    """The documented stream, drawn with numpy: (delta, wind_seed, factors)."""
    rng = np.random.default_rng([seed, sample_id])
    if uncertainty == "random":
        delta = rng.uniform(-0.5, 0.5, (6, 9))
    else:
        delta = PAPER_DELTA if uncertainty == "paper" else np.zeros((6, 9))
    wind_seed = int(rng.integers(0, 2**31 - 1))
    factors = {}
    for name, shape in ORDER:
        f = perturbations.get(name, 0.0)
        factors[name] = 1.0 + rng.uniform(-f, f, size=shape) if f > 0 else np.ones(shape)
    return delta, wind_seed, factors


def check_sample(s, study_, seed, sample_id, uncertainty, perturbations):
    delta, wind_seed, factors = replay(seed, sample_id, uncertainty, perturbations)
    assert s.id == sample_id
    assert s.delta.shape == (6, 9) and np.array_equal(s.delta, delta)
    assert s.wind_seed == wind_seed
    for name, shape in ORDER:
        assert np.shape(s.factors[name]) == shape, name
        assert np.array_equal(s.factors[name], factors[name]), name
    base, got = study_.airframe, s.airframe
    assert got.mass == base.mass * factors["mass"]
    for k, key in enumerate(("Jxx", "Jyy", "Jzz", "Jxz")):
        assert got.to_dict()["inertia"][key] == base.to_dict()["inertia"][key] * factors["inertia"][k], key
    b, g = base.to_dict(), got.to_dict()
    assert g["thrust"]["Z_w"] == b["thrust"]["Z_w"] * factors["Z_w"]
    assert g["thrust"]["Z_col"] == b["thrust"]["Z_col"] * factors["Z_col"]
    assert np.array_equal(g["rotor"]["omega_coefficient"],
                          np.array(b["rotor"]["omega_coefficient"]) * factors["omega_coefficient"])
    assert np.array_equal(g["rotor"]["control_matrix"],
                          np.array(b["rotor"]["control_matrix"]) * factors["control_matrix"])
    assert g["flapping"]["tau_f"] == b["flapping"]["tau_f"] * factors["tau_f"]


@pytest.mark.parametrize("sample_id", [0, 1, 2, 3, 17])
def test_every_perturbation_follows_the_documented_stream(tmp_path, sample_id):
    """Every parameter perturbed (distinct half-widths): Delta, wind seed, factors and the
    perturbed airframe are the replayed ones; the factors stay inside (1 - f, 1 + f)."""
    st = study(tmp_path)
    s = draw_sample(st, 7, sample_id)
    check_sample(s, st, 7, sample_id, "random", ALL)
    # the perturbed airframe says where it came from (an invalid one is reported by it)
    assert s.airframe.source == f"{st.source}: montecarlo sample {sample_id}"
    for name, _ in ORDER:
        f = ALL[name]
        assert np.all(np.abs(np.asarray(s.factors[name]) - 1.0) < f), name
    assert np.all(np.abs(s.delta) < 0.5)


def test_unperturbed_parameters_draw_nothing(tmp_path):
    """With f = 0 for Z_w, Z_col, omega_coefficient and tau_f their factors are exactly 1 and
    they take no draw: the control-matrix factors after them are the replayed ones."""
    pert = {"mass": 0.1, "inertia": 0.1, "control_matrix": 0.1}
    st = study(tmp_path, perturbations=pert)
    for i in range(3):
        s = draw_sample(st, 11, i)
        check_sample(s, st, 11, i, "random", pert)
        for name in ("Z_w", "Z_col", "omega_coefficient", "tau_f"):
            assert np.all(np.asarray(s.factors[name]) == 1.0), name


@pytest.mark.parametrize("uncertainty", ["paper", "none"])
def test_fixed_uncertainty_draws_no_delta(tmp_path, uncertainty):
    """``paper``: Delta is the printed matrix of Eq. (37); ``none``: zero (6 x 9); neither
    draws from the stream, so the wind seed is its first draw."""
    st = study(tmp_path, uncertainty=uncertainty)
    for i in range(3):
        s = draw_sample(st, 5, i)
        check_sample(s, st, 5, i, uncertainty, ALL)
    if uncertainty == "paper":
        assert np.array_equal(s.delta, PAPER_DELTA)
    else:
        assert not np.any(s.delta)


def test_wind_seeds_are_valid_and_distinct(tmp_path):
    """The wind seed is an integer in [0, 2**31 - 1) (a valid WindModel seed); twenty
    samples of one campaign get twenty different seeds, and the seed of a sample depends on
    the campaign's seed."""
    st = study(tmp_path, perturbations={})
    seeds = [draw_sample(st, 3, i).wind_seed for i in range(20)]
    assert all(isinstance(v, int) and 0 <= v < 2**31 - 1 for v in seeds)
    assert len(set(seeds)) == 20
    assert draw_sample(st, 4, 0).wind_seed != seeds[0]
