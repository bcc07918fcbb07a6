"""Controller designs: error systems, nominal gains, sliding manifolds and laws, the controller.

- :mod:`~workbench.design.error_systems`: the linear error systems (29)-(30).
- :mod:`~workbench.design.synthesis`: pole placement, LQR, H-infinity by LMI.
- :mod:`~workbench.design.laws`: the law interface and the nominal law u = K e.
- :mod:`~workbench.design.ism`: ISM manifolds (projection, output Eq. 27) and sliding laws.
- :mod:`~workbench.design.bsdo`: the backstepping disturbance-observer baseline (Sec. 4.1.6).
- :mod:`~workbench.design.controller`: one discrete-time CasADi Function per design.
- :mod:`~workbench.design.spec` and :mod:`~workbench.design.build`: the design file and the
  :class:`Design` built from it (:func:`load_design`).
"""

from .build import ChannelDesign, Design, design_from_spec, load_design
from .controller import Controller
from .error_systems import ErrorSystem, ErrorSystems, error_systems
from .spec import DesignSpec, load_spec

__all__ = [
    "ChannelDesign",
    "Controller",
    "Design",
    "DesignSpec",
    "ErrorSystem",
    "ErrorSystems",
    "design_from_spec",
    "error_systems",
    "load_design",
    "load_spec",
]
