"""Simulation studies: a YAML file naming designs and one scenario, and running it.

- :mod:`~workbench.study.spec`: the study file's schema (including its Monte Carlo section).
- :mod:`~workbench.study.loading`: :func:`load_study` and the checks across files.
- :mod:`~workbench.study.run`: :func:`run_study`, which builds, verifies and simulates each
  design and never stops at a failing one.
"""

from .loading import Study, load_study, study_from_spec
from .run import StudyEntry, StudyResult, run_study
from .spec import StudySpec

__all__ = ["Study", "StudyEntry", "StudyResult", "StudySpec", "load_study", "run_study", "study_from_spec"]
