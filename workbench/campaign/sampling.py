"""Drawing the samples of a campaign: Delta, the wind seed and the perturbed airframe.

Monte Carlo robustness campaigns over a study, on local cores or a Dask cluster.

A campaign runs every design of a study on the same ``N`` samples. Sample ``i`` of a
campaign with seed ``S`` is drawn from ``numpy.random.default_rng([S, i])`` (a
``SeedSequence`` keyed by the pair), so it does not depend on the order of execution, on
the number of workers or on the scheduler:

* Delta of Eq. (37), uniform on (-0.5, 0.5) as the paper describes (``montecarlo.
  uncertainty: random``; or the paper's matrix, or ``none``: Delta = 0; the wind always
  acts through B_wind, as in a study scenario);
* the seed of the sample's wind realisation (the study's wind model);
* the plant's airframe perturbations of ``montecarlo.perturbations`` (a factor uniform on
  (1 - f, 1 + f) per entry); B_wind scales with the perturbed mass.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..model.airframe import Airframe, airframe_from_dict
from ..simulation.closed_loop import plant_parameters
from ..simulation.disturbances import LumpedDisturbance, delta_matrix
from ..study.loading import Study

__all__ = [
    "Sample",
    "draw_sample",
]


# ============================================================================== samples
@dataclass(frozen=True)
class Sample:
    """One drawn sample: Delta, the wind seed, and the perturbed plant airframe."""

    id: int
    delta: np.ndarray
    wind_seed: int
    airframe: Airframe
    factors: dict

    def plant(self) -> np.ndarray:
        """The ``plant`` input of a parametric closed loop for this sample."""
        lump = LumpedDisturbance.with_delta(self.airframe, self.delta)
        return plant_parameters(self.airframe, lump)


def _factor(rng: np.random.Generator, f: float, shape=()) -> np.ndarray:
    return 1.0 + rng.uniform(-f, f, size=shape) if f > 0 else np.ones(shape)


def draw_sample(study: Study, seed: int, sample_id: int) -> Sample:
    """Sample ``sample_id`` of the campaign with ``seed`` (module docstring).

    Raises
    ------
    ConfigError
        The perturbed airframe is not valid (e.g. its cyclic/pedal block became singular).
    """
    spec = study.spec.montecarlo
    rng = np.random.default_rng([int(seed), int(sample_id)])
    delta = np.array(delta_matrix(spec.uncertainty, rng))
    wind_seed = int(rng.integers(0, 2**31 - 1))
    pert = spec.perturbations
    base = study.airframe.to_dict()
    f = {
        "mass": float(_factor(rng, pert.mass)),
        "inertia": _factor(rng, pert.inertia, (4,)),
        "Z_w": float(_factor(rng, pert.Z_w)),
        "Z_col": float(_factor(rng, pert.Z_col)),
        "omega_coefficient": _factor(rng, pert.omega_coefficient, (3, 3)),
        "control_matrix": _factor(rng, pert.control_matrix, (3, 4)),
        "tau_f": float(_factor(rng, pert.tau_f)),
    }
    d = json.loads(json.dumps(base))
    d["mass"] *= f["mass"]
    for k, key in enumerate(("Jxx", "Jyy", "Jzz", "Jxz")):
        d["inertia"][key] *= f["inertia"][k]
    d["thrust"]["Z_w"] *= f["Z_w"]
    d["thrust"]["Z_col"] *= f["Z_col"]
    d["rotor"]["omega_coefficient"] = (np.array(d["rotor"]["omega_coefficient"]) * f["omega_coefficient"]).tolist()
    d["rotor"]["control_matrix"] = (np.array(d["rotor"]["control_matrix"]) * f["control_matrix"]).tolist()
    d["flapping"]["tau_f"] *= f["tau_f"]
    af = airframe_from_dict(d, source=f"{study.source}: montecarlo sample {sample_id}")
    return Sample(id=int(sample_id), delta=delta, wind_seed=wind_seed, airframe=af, factors=f)
