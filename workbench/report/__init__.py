"""Study reports: one self-contained HTML file (figures embedded), plus CSV and MAT files.

:func:`write_study_report` reads a study result (designs, verifications, simulation
results, metrics) and writes ``index.html``, ``metrics.csv`` and each design's time series
(``<design>.csv``, ``<design>.mat``). Figures are drawn from the result objects only.
"""

from .html import Report, write_study_report

__all__ = ["Report", "write_study_report"]
