"""Controller designs: error systems, nominal gains, sliding manifolds and laws, the controller.

- :mod:`~workbench.design.error_dynamics`: the linear error systems (29)-(30) (:func:`error_systems`).
- :mod:`~workbench.design.synthesis`: pole placement, LQR, H-infinity by LMI.
- :mod:`~workbench.design.laws`: the law interface and the nominal law u = K e.
- :mod:`~workbench.design.ism`: ISM manifolds (projection, output Eq. 27) and sliding laws.
- :mod:`~workbench.design.bsdo`: the backstepping disturbance-observer baseline (Sec. 4.1.6).
- :mod:`~workbench.design.controller`: one discrete-time CasADi Function per design.
- :mod:`~workbench.design.spec` and :mod:`~workbench.design.build`: the design file and the
  :class:`Design` built from it (:func:`load_design`).
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "ChannelDesign": "build",
    "Controller": "controller",
    "Design": "build",
    "DesignSpec": "spec",
    "ErrorSystem": "error_dynamics",
    "ErrorSystems": "error_dynamics",
    "design_from_spec": "build",
    "error_systems": "error_dynamics",
    "load_design": "build",
    "load_spec": "spec",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
