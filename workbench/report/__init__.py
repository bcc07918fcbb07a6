"""Study reports: one self-contained HTML file (figures embedded), plus CSV and MAT files.

:func:`compare` runs a study and writes its report; :func:`write_study_report` reads a study result (designs, verifications, simulation
results, metrics) and writes ``index.html``, ``metrics.csv`` and each design's time series
(``<design>.csv``, ``<design>.mat``). Figures are drawn from the result objects only.
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "Comparison": "comparison",
    "Report": "html",
    "SideBySide": "comparison",
    "WorldCell": "comparison",
    "compare": "comparison",
    "compare_side_by_side": "comparison",
    "side_by_side": "comparison",
    "write_identification": "identification",
    "write_identification_report": "identification",
    "write_robustness_report": "robustness",
    "write_side_by_side": "html",
    "write_study_report": "html",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
