"""Nominal gain synthesis for the error systems (29)-(30) of Jiang, Lin & Song (2019).

Pure numpy-in / :class:`GainResult`-out functions; the convention is ``u = K x`` (closed
loop ``A + B K``, negative gains for the integrator chains, like the paper's
``K_Pe = -[1800 I, 2430 I, 679 I, 50 I]`` of Sec. 4.1.1).

- :func:`place_poles` -- pole placement (Sec. 4.1.1).
- :func:`lqr_riccati`, :func:`lqr_lmi` -- LQR by Riccati equation and by SDP.
- :func:`hinf_state_feedback` -- H-infinity state feedback by the bounded-real-lemma LMI,
  central gain at a fixed gamma or minimum gamma (Sec. 4.1.4).
- :func:`hinf_norm` -- independent closed-loop H-infinity norm (slycot / Hamiltonian).

Every LMI result is verified a posteriori (recomputed LMI, ``X > 0``, Hurwitz closed loop,
independent norm); failures raise :class:`~workbench.errors.SynthesisError`, bad inputs
:class:`~workbench.errors.DesignError`.
"""

from .checks import hinf_norm, hinf_norm_hamiltonian, uncontrollable_modes, unstabilisable_modes
from .hinf import hinf_central_riccati_residual, hinf_lmi_matrix, hinf_state_feedback
from .lqr import lqr_lmi, lqr_lmi_matrix, lqr_riccati, riccati_residual
from .pole_placement import place_poles
from .result import METHODS, GainResult

__all__ = [
    "GainResult",
    "METHODS",
    "place_poles",
    "lqr_riccati",
    "lqr_lmi",
    "lqr_lmi_matrix",
    "riccati_residual",
    "hinf_state_feedback",
    "hinf_lmi_matrix",
    "hinf_central_riccati_residual",
    "hinf_norm",
    "hinf_norm_hamiltonian",
    "uncontrollable_modes",
    "unstabilisable_modes",
]
