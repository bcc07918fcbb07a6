"""Simulation studies: a YAML file naming designs and one scenario, and running it.

- :mod:`~workbench.study.spec`: the study file's schema (including its Monte Carlo section).
- :mod:`~workbench.study.loading`: :func:`load_study` and the checks across files.
- :mod:`~workbench.study.run`: :func:`run_study`, which builds, verifies and simulates each
  design and never stops at a failing one.
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "Study": "loading",
    "StudyEntry": "run",
    "StudyResult": "run",
    "StudySpec": "spec",
    "load_study": "loading",
    "run_study": "run",
    "study_from_spec": "loading",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
