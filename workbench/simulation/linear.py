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
  point (its spectral radius is ``sampled_stability``; the quantiser as the identity, see
  below), and the loop broken at the plant
  input (the matrices of :class:`workbench.verification.margins.BrokenLoop`) from the applied command ``a`` (4)
  to the command ``u`` the loop would apply (:attr:`ClosedLoop.analysis_step`), whose loop
  closed by ``a = u`` is ``J`` again (a test checks it).

A quantiser has a zero derivative almost everywhere: the analyses see it as the identity
(its describing function for small steps). A rate limit or a saturation that is not
active at hover is the identity too; one that is active at hover is a zero gain, and the
analyses say so through ``J``.

Two cases need more than one Jacobian:

* **A discontinuous sliding law** (the second-order law of Eq. 23 acts through ``sign``,
  whose derivative is 0): at hover its states (sigma, w, s_prev) neither move nor act in
  the linearisation, i.e. eigenvalues 1 that say nothing about the loop.
  :meth:`LoopLinearization.without` removes such states when (and only when) they are not
  driven by any other state or input, or act on no other state and no output; the
  transfer function of the broken loop is then unchanged. Their stability is Theorem 1's
  (the reachability check of verify), not a linear one.
* **A sensor read every n > 1 samples**, or an estimator that applies a GNSS fix every n
  samples, makes the loop periodic (period P, the least common multiple of the ``every``
  of the groups and of the estimator's fix period): its stability is the spectral radius of
  the monodromy matrix ``J_{P-1} ... J_0`` (one Jacobian per phase of the reads), reported
  per sample as ``rho(Phi)^(1/P)`` (:func:`periodic_spectral_radius`). Margins of a
  periodic loop are not those of an LTI loop and are not computed.
"""

from __future__ import annotations

from dataclasses import dataclass

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..model.linearization import REF_SIZE
from .references import hover

__all__ = ["LoopLinearization", "hover_fixed_point", "linearize_loop", "periodic_spectral_radius", "perturbed_spectral_radius",
           "phase_matrices", "read_period"]

#: Above this many states the spectral radius is found by ARPACK (scipy.sparse.linalg.eigs)
#: on the sparse Jacobian instead of a dense eigendecomposition.
DENSE_LIMIT = 400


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
        return spectral_radius(self.jacobian)

    def without(self, candidates) -> tuple[LoopLinearization, tuple[str, ...]]:
        """The linearisation without those of ``candidates`` (state names) that are not
        driven (their rows of A and B are zero but for themselves) or act on nothing (their
        columns of A and C are zero but for themselves), removed one after the other until
        none is left; and the names removed. The broken loop's transfer function is
        unchanged by such a removal (an unreachable or unobservable state)."""
        keep = list(range(len(self.state_names)))
        removed = []
        todo = [self.state_names.index(n) for n in candidates if n in self.state_names]
        changed = True
        while changed:
            changed = False
            for j in list(todo):
                others = [i for i in keep if i != j]
                driven = np.any(self.A[j, others] != 0) or np.any(self.B[j] != 0)
                acts = np.any(self.A[others, j] != 0) or np.any(self.C[:, j] != 0)
                if not driven or not acts:
                    keep.remove(j)
                    todo.remove(j)
                    removed.append(self.state_names[j])
                    changed = True
        k = np.array(keep, dtype=int)
        return replace(
            self, jacobian=self.jacobian[np.ix_(k, k)], A=self.A[np.ix_(k, k)], B=self.B[k], C=self.C[:, k],
            state_names=tuple(self.state_names[i] for i in keep), point=self.point[k],
        ), tuple(removed)

    def dominant_state(self) -> str:
        """The state the eigenvector of the largest eigenvalue of J weighs most."""
        w, v = np.linalg.eig(self.jacobian)
        k = int(np.argmax(np.abs(w)))
        return self.state_names[int(np.argmax(np.abs(v[:, k])))]


def spectral_radius(J: np.ndarray) -> float:
    """max |eig(J)|, dense up to :data:`DENSE_LIMIT` states, else by ARPACK on sparse J."""
    if J.shape[0] <= DENSE_LIMIT:
        return float(np.max(np.abs(np.linalg.eigvals(J))))
    vals = spla.eigs(sp.csr_matrix(J), k=6, which="LM", return_eigenvectors=False, tol=1e-10)
    return float(np.max(np.abs(vals)))


def read_period(loop) -> int:
    """P: the loop repeats every P samples (the least common multiple of the sensors' ``every``
    and of the controller's estimator's fix period, whose correction runs at one phase)."""
    est = getattr(loop.controller, "estimator", None)
    periods = [int(e) for e in loop.sensors.every_vector()] + ([int(est.gnss_every)] if est is not None else [])
    return int(math.lcm(*periods))


def _at_phase(loop, c_star: np.ndarray, phase: int) -> np.ndarray:
    """The controller state ``c_star`` with its estimator's receiver phase set to that of
    sample ``phase`` (``phase mod every``; the filter's phase is 0 at sample 0): the
    fixed point's own phase (1, after one sample) would put every Jacobian at one phase."""
    est = getattr(loop.controller, "estimator", None)
    if est is None:
        return c_star
    c = np.array(c_star, dtype=float)
    c[loop.controller.n_state - est.n_state + est.phase_index] = phase % est.gnss_every
    return c


def _hover_inputs(loop, psi: float = 0.0, phase: int = 0):
    ref = np.asarray(hover((0.0, 0.0, 0.0), psi).function()(0.0)).ravel()
    exo = np.zeros(loop.n_exo)
    held = list(loop.layout.held)
    if held:  # the read flags of sample ``phase`` (sample 0 reads every group)
        exo[len(exo) - len(held):] = (phase % loop.sensors.every_vector()[held] == 0).astype(float)
    return ref, exo


def periodic_spectral_radius(loop, lin: LoopLinearization, psi: float = 0.0) -> float:
    """rho(J_{P-1} ... J_0)^(1/P) of a loop whose sensors are read every n > 1 samples
    (module docstring), on the states of ``lin`` (which may have had states removed by
    :meth:`LoopLinearization.without`): the per-sample spectral radius of the periodic loop.
    Equal to ``lin.spectral_radius`` when P = 1."""
    P = read_period(loop)
    if P == 1:
        return lin.spectral_radius
    names = _state_names(loop)
    keep = [names.index(n) for n in lin.state_names]
    x_star, c_star = hover_fixed_point(loop, psi)
    jac = _jacobian_function(loop)
    extra_val = [loop.plant_parameters] if loop.parametric else []
    mats = []
    for k in range(P):
        ref, exo = _hover_inputs(loop, psi, phase=k)
        Jk = jac(x_star, _at_phase(loop, c_star, k), ref, exo, *extra_val).sparse().tocsr()  # CasADi's sparse Jacobian
        mats.append(Jk[keep][:, keep])
    n = len(keep)

    def monodromy(v):
        for M in mats:
            v = M @ v
        return v

    op = spla.LinearOperator((n, n), matvec=monodromy, dtype=float)
    vals = spla.eigs(op, k=min(6, n - 2), which="LM", return_eigenvectors=False, tol=1e-10)
    return float(np.max(np.abs(vals)) ** (1.0 / P))


def phase_matrices(loop, lin: LoopLinearization, psi: float = 0.0) -> list[tuple]:
    """The loop broken at the plant input at each sample of its period: ``(A_k, B_k, C_k,
    D_k)`` for ``k = 0 .. P-1`` (scipy sparse, on the states of ``lin``), each at the hover
    fixed point with the sensors' read flags and the estimator's phase of sample ``k``, as
    :func:`periodic_spectral_radius` takes its Jacobians; with the loop closed by ``a = u``
    their product is its monodromy matrix."""
    names = _state_names(loop)
    keep = [names.index(n) for n in lin.state_names]
    x_star, c_star = hover_fixed_point(loop, psi)
    f = _broken_function(loop)
    extra_val = [loop.plant_parameters] if loop.parametric else []
    a_star = None
    out = []
    for k in range(read_period(loop)):
        ref, exo = _hover_inputs(loop, psi, phase=k)
        ck = _at_phase(loop, c_star, k)
        if a_star is None:  # the command at the fixed point, as in linearize_loop
            a_star = np.asarray(f(x_star, ck, ref, exo, np.zeros(f.size1_in(4)), *extra_val)[4]).ravel()
        A, B, C, D = (m.sparse().tocsr() for m in f(x_star, ck, ref, exo, a_star, *extra_val)[:4])
        out.append((A[keep][:, keep], B[keep], C[:, keep], D.toarray()))
    return out


def perturbed_spectral_radius(phases, gains=None, delay: int = 0) -> float:
    """rho(monodromy)^(1/P) of the periodic loop ``phases`` (:func:`phase_matrices`) closed
    by ``a_k = G u_{k - delay}``: ``G = diag(gains)`` (default 1) multiplies the commands
    at the plant input, ``delay`` whole samples are added to all of them (a delay line of
    4 ``delay`` states). ``gains`` 1 and ``delay`` 0 is the loop that runs."""
    A0, B0, _, _ = phases[0]
    n, m = B0.shape
    G = np.ones(m) if gains is None else np.asarray(gains, dtype=float)
    d = int(delay)
    P = len(phases)

    # without delay, a = G (C z + D a), i.e. a = (I - G D)^-1 G C z: the 4 x 4 factor of each
    # phase once per call, not once per product of the eigensolver
    close = None if d else [np.linalg.solve(np.eye(m) - G[:, None] * D, np.diag(G)) for _, _, _, D in phases]

    def step(v, k):
        A, B, C, D = phases[k]
        z = v[:n]
        if d:
            line = v[n:].reshape(d, m)
            a = G * line[-1]
            u = C @ z + D @ a
            return np.concatenate([A @ z + B @ a, u, line[:-1].ravel()])
        return A @ z + B @ (close[k] @ (C @ z))

    def monodromy(v):
        for k in range(P):
            v = step(v, k)
        return v

    size = n + d * m
    if size < 20:  # ARPACK needs k < size - 1: small loops (tests, toys) dense
        M = np.column_stack([monodromy(e) for e in np.eye(size)])
        return float(np.max(np.abs(np.linalg.eigvals(M))) ** (1.0 / P))
    op = spla.LinearOperator((size, size), matvec=monodromy, dtype=float)
    vals = spla.eigs(op, k=min(6, size - 2), which="LM", return_eigenvectors=False, tol=1e-10)
    return float(np.max(np.abs(vals)) ** (1.0 / P))


def _broken_function(loop) -> ca.Function:
    """(x, c, ref, exo, a) -> (dz+/dz, dz+/da, du/dz, du/da, u) of the loop broken at the plant
    input (:attr:`ClosedLoop.analysis_step`, sparse Jacobians by CasADi); derived once per
    loop (kept in its builds: verify asks for it twice on a periodic loop)."""
    builds = getattr(loop, "_built", None)
    if builds is not None and "broken jacobians" in builds:
        return builds["broken jacobians"]
    f = _derive_broken_function(loop)
    if builds is not None:
        builds["broken jacobians"] = f
    return f


def _derive_broken_function(loop) -> ca.Function:
    broken = loop.analysis_step.expand()
    x = ca.SX.sym("x", loop.layout.n_total)
    c = ca.SX.sym("c", loop.controller.n_state)
    r = ca.SX.sym("ref", REF_SIZE)
    w = ca.SX.sym("exo", loop.n_exo)
    extra = [ca.SX.sym("plant", loop.plant_parameters.size)] if loop.parametric else []
    a = ca.SX.sym("applied", broken.size1_in(4))
    bo = broken(x, c, r, w, a, *extra)
    z, zn = ca.vertcat(x, c), ca.vertcat(bo[0], bo[1])
    return ca.Function("loop_broken_phase", [x, c, r, w, a, *extra], [
        ca.jacobian(zn, z), ca.jacobian(zn, a), ca.jacobian(bo[2], z), ca.jacobian(bo[2], a), bo[2]])


def _state_names(loop) -> tuple[str, ...]:
    """Names of the linearised state: the loop's (plant, servos, memory), then the controller's."""
    return (tuple(loop.plant.state_names) + tuple(loop.actuators.state_names) + loop.layout.memory_names()
            + tuple(loop.controller.state_names))


def _jacobian_function(loop) -> ca.Function:
    """J of the loop that runs, from :attr:`ClosedLoop.analysis_step` closed by its own
    command (the applied command is the loop's: the step as simulated, but with the
    quantiser as the identity, whose derivative would otherwise be 0 and open the loop)."""
    broken = loop.analysis_step.expand()
    nz = loop.layout.n_total
    x = ca.SX.sym("x", nz)
    c = ca.SX.sym("c", loop.controller.n_state)
    r = ca.SX.sym("ref", REF_SIZE)
    w = ca.SX.sym("exo", loop.n_exo)
    extra = [ca.SX.sym("plant", loop.plant_parameters.size)] if loop.parametric else []
    command = broken(x, c, r, w, ca.SX.zeros(broken.size1_in(4)), *extra)[2]  # does not depend on ``applied``
    out = broken(x, c, r, w, command, *extra)
    z = ca.vertcat(x, c)
    return ca.Function("loop_jacobian", [x, c, r, w, *extra], [ca.jacobian(ca.vertcat(out[0], out[1]), z)])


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
    extra_val = [loop.plant_parameters] if loop.parametric else []
    J = np.asarray(_jacobian_function(loop)(x_star, c_star, ref, exo, *extra_val))
    broken = _broken_function(loop)
    # the command the loop applies at the fixed point is the operating point of a
    # (the command does not depend on ``a``: any value gives it)
    a_star = np.asarray(broken(x_star, c_star, ref, exo, np.zeros(broken.size1_in(4)), *extra_val)[4]).ravel()
    A, B, C, D, _ = (np.asarray(m) for m in broken(x_star, c_star, ref, exo, a_star, *extra_val))
    names = _state_names(loop)
    return LoopLinearization(
        jacobian=J, A=A, B=B, C=C, D=D, state_names=names, sample_time=loop.sample_time,
        point=np.concatenate([x_star, c_star]),
    )
