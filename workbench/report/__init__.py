"""Study reports: one self-contained HTML file (figures embedded), plus CSV and MAT files.

:func:`compare` runs a study and writes its report; :func:`write_study_report` reads a study result (designs, verifications, simulation
results, metrics) and writes ``index.html``, ``metrics.csv`` and each design's time series
(``<design>.csv``, ``<design>.mat``). Figures are drawn from the result objects only.
"""

from .comparison import Comparison, compare
from .html import Report, write_study_report
from .robustness import write_robustness_report

__all__ = ["Comparison", "Report", "compare", "write_robustness_report", "write_study_report"]
