"""Numerical verification of a design: every check with its value, threshold and verdict."""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "Check": "checks",
    "Verification": "checks",
    "verify": "checks",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
