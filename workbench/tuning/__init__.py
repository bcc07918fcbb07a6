"""Gain tuning: a seeded, resumable CMA-ES driver over a bounded, log-scaled search space.

``tune(space, evaluate_batch, seed=..., budget=..., state_dir=...)`` asks CMA-ES for a
generation of candidates, hands the whole batch to ``evaluate_batch`` (which may run it in
parallel with ``local_map`` on local processes or ``dask_map`` on a Dask cluster), tells CMA
the (penalised) objectives and writes its state to ``state_dir`` after every generation, so
that ``tune(..., resume=True)`` continues a crashed or interrupted run to the result an
uninterrupted one gives. Why CMA-ES, the internal coordinates and the files:
:mod:`workbench.tuning.optimizer`.

>>> from workbench.tuning import Parameter, SearchSpace, Evaluation, tune   # doctest: +SKIP
>>> space = SearchSpace([Parameter("k1", 1e-2, 1e2, 1.0), Parameter("k2", 1e-2, 1e2, 1.0)])  # doctest: +SKIP
>>> def evaluate_batch(cands):                                                 # doctest: +SKIP
...     return [Evaluation(c, objective=float(sum(c.values))) for c in cands]
>>> res = tune(space, evaluate_batch, seed=1, budget=200, state_dir="out/tune")  # doctest: +SKIP
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "Candidate": "optimizer",
    "Evaluation": "optimizer",
    "OPTIMIZER": "optimizer",
    "Parameter": "optimizer",
    "SearchSpace": "optimizer",
    "TuneResult": "optimizer",
    "dask_map": "optimizer",
    "local_map": "optimizer",
    "penalised_objectives": "optimizer",
    "tqdm_progress": "optimizer",
    "tune": "optimizer",
    "Admissibility": "admissible",
    "DisturbanceRate": "admissible",
    "TuningOutcome": "run",
    "TuningProblem": "problem",
    "TuningSettings": "run",
    "Weights": "problem",
    "admissibility": "admissible",
    "build_problem": "run",
    "disturbance_rate": "admissible",
    "gain_layout": "admissible",
    "tune_design": "run",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
