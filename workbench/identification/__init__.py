"""System identification: airframe parameters from flight logs, with confidence intervals.

The workbench's own symbolic model (:mod:`workbench.model.helicopter`) is the grey box. A
log (:func:`read_log`: the workbench's series CSV, a documented plain CSV, or a PX4 ULog) is
fitted by output error with multiple shooting and IPOPT, started from equation-error least
squares; the Fisher information gives standard errors, 95 % intervals, correlations and a
warning, naming the input to excite, for every parameter the data do not determine; the
identified model is validated on data it was not fitted to. :func:`excitation_sequence`
writes the manoeuvres (3-2-1-1 doublets, frequency sweeps) that make a log informative.
docs/identification.md and docs/excitation.md say how, and why.

>>> from workbench.identification import read_log, identify          # doctest: +SKIP
>>> from workbench.model import load_airframe                         # doctest: +SKIP
>>> result = identify([read_log("flight.ulg")], load_airframe("models/jiang2019.yaml"))  # doctest: +SKIP
>>> result.rows()                                                     # doctest: +SKIP
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "FlightLog": "log",
    "read_log": "readers",
    "read_series_csv": "readers",
    "read_plain_csv": "readers",
    "read_ulog": "readers",
    "ulog_mapping": "readers",
    "DEFAULT_FREE": "parameters",
    "FreeParameter": "parameters",
    "resolve_free": "parameters",
    "IdentificationSettings": "run",
    "IdentificationResult": "run",
    "identify": "run",
    "airframe_with": "run",
    "Uncertainty": "uncertainty",
    "Validation": "validation",
    "simulated_log": "simulate",
    "InputSequence": "excitation",
    "doublet_3211": "excitation",
    "excitation_sequence": "excitation",
    "frequency_sweep": "excitation",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
