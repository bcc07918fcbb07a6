"""The loop that runs, linearised at hover: the Jacobian of the simulated step and the loop
broken at the plant input.

Both come from the closed loop's own step Function (:class:`~workbench.simulation.closed_loop.ClosedLoop`),
differentiated by CasADi: the plant's RK4 discretisation at the scenario's plant step, the
servos, the sensors' latency, hold and computation delay, and the controller Function as
built. Nothing is re-modelled, so the numbers of :mod:`workbench.verification` are those of
the loop that is simulated (and, through the same controller Function, flown).

* :func:`hover_fixed_point`: hover at the origin with the hover reference, the loop state
  after one sample (the controller's ``started`` flag set, its integrals started at
  ``G e = 0``). No wind, no noise, no bias: the linearisation point is the nominal one
  (a constant bias moves the equilibrium, not the loop's dynamics to first order).
* :func:`linearize_loop`: ``J = d(x_next, ctrl_state_next) / d(x, ctrl_state)`` at that
  point (its spectral radius is ``sampled_stability``), and the loop broken at the plant
  input (the matrices of :class:`workbench.verification.margins.BrokenLoop`) from the applied command ``a`` (4)
  to the command ``u`` the loop would apply (:attr:`ClosedLoop.analysis_step`), whose loop
  closed by ``a = u`` is ``J`` again (a test checks it).

A quantiser has a zero derivative almost everywhere: the analyses see it as the identity
(its describing function for small steps). A rate limit or a saturation that is not
active at hover is the identity too; one that is active at hover is a zero gain, and the
analyses say so through ``J``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.linearization import REF_SIZE
from .references import hover

__all__ = ["LoopLinearization", "hover_fixed_point", "linearize_loop"]


@dataclass(frozen=True)
class LoopLinearization:
    """The loop that runs, linearised at hover (module docstring).

    Attributes
    ----------
    jacobian : ndarray (n, n)
        d(x_next, ctrl_state_next) / d(x, ctrl_state) of the step as simulated, loop state
        (plant, servos, memory) first, then the controller state.
    A, B, C, D : ndarray
        The loop broken at the plant input: ``z+ = A z + B a``, ``u = C z + D a``.
    state_names : tuple of str
        Names of the entries of ``z`` (the loop's, then the controller's).
    sample_time : float
    point : ndarray
        The hover fixed point ``z*``.
    """

    jacobian: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    sample_time: float
    point: np.ndarray

    @property
    def spectral_radius(self) -> float:
        """max |eig(J)|: below 1 when the sampled loop is asymptotically stable at hover."""
        return float(np.max(np.abs(np.linalg.eigvals(self.jacobian))))

    def dominant_state(self) -> str:
        """The state the eigenvector of the largest eigenvalue of J weighs most."""
        w, v = np.linalg.eig(self.jacobian)
        k = int(np.argmax(np.abs(w)))
        return self.state_names[int(np.argmax(np.abs(v[:, k])))]


def _hover_inputs(loop, psi: float = 0.0):
    ref = np.asarray(hover((0.0, 0.0, 0.0), psi).function()(0.0)).ravel()
    exo = np.zeros(loop.n_exo)
    return ref, exo


def hover_fixed_point(loop, psi: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(x*, c*)``: the loop state and controller state at hover after one sample (module docstring)."""
    ref, exo = _hover_inputs(loop, psi)
    x0, c0 = loop.initial_state()
    f = loop.step_function(True)
    extra = [loop.plant_parameters] if loop.parametric else []
    out = f(x0, c0, ref, exo, *extra)
    return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()


def linearize_loop(loop, psi: float = 0.0) -> LoopLinearization:
    """Linearise ``loop`` (a :class:`~workbench.simulation.closed_loop.ClosedLoop`) at hover.

    Returns
    -------
    LoopLinearization
        Exact derivatives (CasADi's algorithmic differentiation of the expanded step).
    """
    x_star, c_star = hover_fixed_point(loop, psi)
    ref, exo = _hover_inputs(loop, psi)
    nz, nc = x_star.size, c_star.size
    extra_val = [loop.plant_parameters] if loop.parametric else []

    step = loop.step_expanded
    x = ca.SX.sym("x", nz)
    c = ca.SX.sym("c", nc)
    r = ca.SX.sym("ref", REF_SIZE)
    w = ca.SX.sym("exo", loop.n_exo)
    extra = [ca.SX.sym("plant", v.size) for v in extra_val]
    out = step(x, c, r, w, *extra)
    z = ca.vertcat(x, c)
    z_next = ca.vertcat(out[0], out[1])
    jac = ca.Function("loop_jacobian", [x, c, r, w, *extra], [ca.jacobian(z_next, z)])
    J = np.asarray(jac(x_star, c_star, ref, exo, *extra_val))

    broken = loop.analysis_step.expand()
    a = ca.SX.sym("applied", broken.size1_in(4))
    bo = broken(x, c, r, w, a, *extra)
    zb_next = ca.vertcat(bo[0], bo[1])
    lin = ca.Function("loop_broken_jacobians", [x, c, r, w, a, *extra], [
        ca.jacobian(zb_next, z), ca.jacobian(zb_next, a), ca.jacobian(bo[2], z), ca.jacobian(bo[2], a), bo[2],
    ])
    # the command the loop applies at the fixed point is the operating point of a
    a_star = np.asarray(ca.Function("cmd", [x, c, r, w, a, *extra], [bo[2]])(x_star, c_star, ref, exo, np.zeros(a.numel()), *extra_val)).ravel()
    A, B, C, D, _ = (np.asarray(m) for m in lin(x_star, c_star, ref, exo, a_star, *extra_val))
    names = tuple(loop.plant.state_names) + tuple(loop.actuators.state_names) + loop.layout.memory_names() + tuple(loop.controller.state_names)
    return LoopLinearization(
        jacobian=J, A=A, B=B, C=C, D=D, state_names=names, sample_time=loop.sample_time,
        point=np.concatenate([x_star, c_star]),
    )
