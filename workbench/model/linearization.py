"""Approximate input-output feedback linearization of the helicopter, Sec. 2.1, derived.

Nothing here is typed from the paper's printed expressions. The paper's construction is
rebuilt and CasADi differentiates it:

* the **dynamic extension**: the thrust ``T_m`` and its rate become states and ``T_m''`` an
  input, and the transition control variables ``M = [M_phi, M_theta, M_psi]`` (the
  undisturbed ``omega'`` of Eq. (11)) are inputs. The extended state is
  ``xi = [P, V, Theta, omega, T_m, T_m']`` (14) with input ``v = [M, T_m'']`` (4) and
  disturbance ``d = [Delta_F, Delta_M]`` (6); ``V'`` is the model's Eq. (10) in its thrust
  form (the model composes it with its thrust map; the collective that produces ``T_m``,
  Eq. 35, is that thrust map solved for the collective);
* the outputs ``h = [P; psi]`` are differentiated along ``xi' = f(xi) + g(xi) v + E(xi) d``
  (Lie derivatives) until the input appears: that gives the relative degrees (4, 4, 4, 2),
  the error coordinates ``e_P1..e_P4`` (Eqs. 12-15) and ``e_psi1, e_psi2`` (Eqs. 16-17),
  the drifts ``f_Pe``, ``f_psi_e``, the decoupling matrix ``D(xi)`` with
  ``[u_P; u_psi] = D(xi) v``, and the disturbance channels (``Delta_F``, ``M_p``, ``M_psi``
  of Eq. 18);
* the **inverse map** (Eqs. 33-36): ``v = D^-1 [u_P; u_psi]``, then the commands from the
  model's own thrust map (collective) and the affine dependence of Eq. (11) on ``u_c``
  (cyclics and pedal through the block ``B(2)``).

Convention on the yaw drift: here ``f_psi_e = L_f^2 psi - psi_d''`` is the pure drift and
``u_psi = D_psi v`` contains every input term. The paper moves the ``M_theta`` term of
``D_psi`` into ``f_psi_e`` (Eq. 17, corrected in docs/paper-notes.md#item-3) and keeps
``u_psi = (C_phi / C_theta) M_psi``. Both give the same closed loop; the tests check the
paper's form from these Functions.

The reference vector is ``ref = [P_d, P_d', P_d'', P_d''', P_d'''', psi_d, psi_d', psi_d'']``
(18 entries).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from .. import signals as sig
from ..errors import ModelError
from .helicopter import HeliModel

__all__ = ["FeedbackLinearization", "HoverTrim", "REF_SIZE", "reference_vector"]

#: Length of the reference vector (:data:`workbench.signals.REFERENCE`).
REF_SIZE = len(sig.REFERENCE)
NXI = 14  # extended state: P, V, Theta, omega, T_m, T_m'
NV = 4  # transition inputs: M_phi, M_theta, M_psi, T_m''
ND = 6  # Delta_F (3), Delta_M (3)


def reference_vector(P_derivs, psi_derivs) -> np.ndarray:
    """Stack ``[P_d, ..., P_d''''] (5x3)`` and ``[psi_d, psi_d', psi_d'']`` into ``ref``."""
    P = np.asarray(P_derivs, dtype=float).reshape(5, 3)
    psi = np.asarray(psi_derivs, dtype=float).reshape(3)
    return np.concatenate([P.reshape(-1), psi])


@dataclass(frozen=True)
class HoverTrim:
    """Hover at the origin: plant state, commands, thrust, and the residual of x' = 0."""

    state: np.ndarray
    commands: np.ndarray
    thrust: float
    residual: float


def _is_identically_zero(expr: ca.SX, sym: ca.SX, samples: np.ndarray) -> bool:
    """True when ``expr(sym)`` is structurally zero or zero at every sample point."""
    if expr.nnz() == 0 or all(ca.is_equal(e, 0) for e in ca.vertsplit(ca.vec(expr))):
        return True
    f = ca.Function("probe", [sym], [expr])
    return all(float(np.max(np.abs(np.asarray(f(s))))) < 1e-12 for s in samples)


@dataclass(frozen=True)
class FeedbackLinearization:
    """The derived feedback linearization of Sec. 2.1 for one :class:`HeliModel`.

    Parameters
    ----------
    model : HeliModel
        The plant. Only its rigid-body Functions are used (flapping, Eq. (38), is a model
        error the linearization does not see, as in the paper).
    """

    model: HeliModel

    # ------------------------------------------------------------ extended model
    @cached_property
    def _symbols(self):
        xi = ca.SX.sym("xi", NXI)
        v = ca.SX.sym("v", NV)
        d = ca.SX.sym("d", ND)
        ref = ca.SX.sym("ref", REF_SIZE)
        return xi, v, d, ref

    @cached_property
    def collective_for_thrust(self) -> ca.Function:
        """delta_col(V, T_m), Eq. (35): the model's thrust map solved for the collective.

        The thrust is affine in the collective; its slope and offset are taken from the
        model by differentiation, so the formula holds for any airframe.
        """
        V = ca.SX.sym("V", 3)
        T = ca.SX.sym("T_m")
        col = ca.SX.sym("col")
        Tm = self.model.thrust(V, col)
        slope = ca.jacobian(Tm, col)
        if not ca.depends_on(Tm, col) or ca.depends_on(slope, col):
            raise ModelError("the thrust map must be affine and non-constant in the collective")
        offset = ca.substitute(Tm, col, 0)
        sol = (T - offset) / ca.substitute(slope, col, 0)
        return ca.Function("collective_for_thrust", [V, T], [sol], ["V", "T_m"], ["col"])

    @cached_property
    def extended_dynamics(self) -> ca.Function:
        """xi' = F(xi, v, d) of the dynamically extended model (affine in v and d)."""
        xi, v, d, _ = self._symbols
        m = self.model
        V, Theta, omega = xi[sig.V], xi[sig.THETA], xi[sig.OMEGA]
        T, Tdot = xi[sig.RIGID_STATE_SIZE], xi[sig.RIGID_STATE_SIZE + 1]
        Vdot = m.translational_thrust(Theta, T, d[0:3])
        rhs = ca.vertcat(
            V,
            Vdot,
            m.attitude_kinematics(Theta, omega),
            v[0:3] + d[3:6],
            Tdot,
            v[3],
        )
        return ca.Function(
            "extended_dynamics", [xi, v, d], [rhs], ["xi", "v", "d"], ["xi_dot"]
        )

    @cached_property
    def _lie(self):
        """Symbolic Lie derivatives of the outputs and the derived quantities."""
        xi, v, d, ref = self._symbols
        F = self.extended_dynamics(xi, v, d)
        f = ca.substitute(F, ca.vertcat(v, d), ca.DM.zeros(NV + ND))
        g = ca.jacobian(F, v)
        E = ca.jacobian(F, d)
        if ca.depends_on(g, v) or ca.depends_on(E, d):
            raise ModelError("the extended model is not affine in its inputs")
        samples = self._sample_points()

        outputs = [xi[sig.P][0], xi[sig.P][1], xi[sig.P][2], xi[sig.PSI]]  # x, y, z, psi
        chains, degrees = [], []
        for h in outputs:
            chain = [h]
            for k in range(1, NXI + 1):
                if not _is_identically_zero(ca.jtimes(chain[-1], xi, g), xi, samples):
                    degrees.append(k)
                    break
                chain.append(ca.jtimes(chain[-1], xi, f))  # L_f: forward-mode directional derivative
            else:
                raise ModelError("an output has no finite relative degree")
            chains.append(chain)
        return dict(xi=xi, ref=ref, f=f, g=g, E=E, chains=chains, degrees=tuple(degrees))

    def _sample_points(self, n: int = 4) -> list[np.ndarray]:
        rng = np.random.default_rng(20190201)
        return [self.random_extended_state(rng) for _ in range(n)]

    def random_extended_state(self, rng: np.random.Generator) -> np.ndarray:
        """A random admissible xi: |phi|, |theta| < 1.2 rad (Assumption 6), T_m > 0."""
        mg = self.model.airframe.mass * self.model.airframe.gravity
        return np.concatenate(
            [
                rng.uniform(-10, 10, 3),
                rng.uniform(-5, 5, 3),
                rng.uniform(-1.2, 1.2, 2),
                rng.uniform(-np.pi, np.pi, 1),
                rng.uniform(-2, 2, 3),
                [mg * rng.uniform(0.5, 1.5)],
                [mg * rng.uniform(-0.5, 0.5)],
            ]
        )

    @property
    def relative_degrees(self) -> tuple[int, int, int, int]:
        """Relative degrees found for (x, y, z, psi): (4, 4, 4, 2) for this helicopter."""
        return self._lie["degrees"]

    @cached_property
    def _derived(self):
        L = self._lie
        xi, ref, f, g, E = L["xi"], L["ref"], L["f"], L["g"], L["E"]
        chains, degrees = L["chains"], L["degrees"]
        if degrees[:3] != (4, 4, 4) or degrees[3] != 2:
            raise ModelError(
                f"relative degrees (x, y, z, psi) = {degrees}; the error systems (29)-(30) "
                "need (4, 4, 4, 2)"
            )
        Pd = [ref[3 * k : 3 * k + 3] for k in range(5)]  # P_d^(k), k = 0..4
        psid = [ref[15 + k] for k in range(3)]
        pos = [ca.vertcat(*[chains[i][k] for i in range(3)]) for k in range(4)]
        e_P = ca.vertcat(*[pos[k] - Pd[k] for k in range(4)])  # e_P1..e_P4 stacked
        # the heading error wrapped to (-pi, pi]: a flight computer reports psi modulo 2 pi
        dpsi = chains[3][0] - psid[0]
        e_psi = ca.vertcat(ca.atan2(ca.sin(dpsi), ca.cos(dpsi)), chains[3][1] - psid[1])
        f_Pe = ca.jtimes(pos[3], xi, f) - Pd[4]
        f_psi = ca.jtimes(chains[3][1], xi, f) - psid[2]
        D = ca.vertcat(ca.jtimes(pos[3], xi, g), ca.jtimes(chains[3][1], xi, g))
        e = ca.vertcat(e_P, e_psi)
        dist = ca.jtimes(e, xi, E)  # how d enters e' (Eq. 18)
        return dict(e_P=e_P, e_psi=e_psi, f_Pe=f_Pe, f_psi=f_psi, D=D, dist=dist)

    # ------------------------------------------------------------ public Functions
    @cached_property
    def error_coordinates(self) -> ca.Function:
        """(xi, ref) -> (e_P [12], e_psi [2]); e_P = [e_P1; e_P2; e_P3; e_P4], Eqs. (12)-(17).

        e_psi1 = psi - psi_d is wrapped to (-pi, pi] (atan2 of its sine and cosine), so a
        heading measured modulo 2 pi gives the same command; its derivative is unchanged.
        """
        xi, ref = self._lie["xi"], self._lie["ref"]
        D = self._derived
        return ca.Function(
            "error_coordinates", [xi, ref], [D["e_P"], D["e_psi"]],
            ["xi", "ref"], ["e_P", "e_psi"],
        )

    @cached_property
    def drift(self) -> ca.Function:
        """(xi, ref) -> (f_Pe [3], f_psi_e [1]): e_P4' and e_psi2' at v = 0, d = 0 (Eqs. 15, 17)."""
        xi, ref = self._lie["xi"], self._lie["ref"]
        D = self._derived
        return ca.Function(
            "drift", [xi, ref], [D["f_Pe"], D["f_psi"]], ["xi", "ref"], ["f_Pe", "f_psi_e"]
        )

    @cached_property
    def decoupling(self) -> ca.Function:
        """xi -> D (4x4): [u_P; u_psi] = D(xi) v, v = [M_phi, M_theta, M_psi, T_m'']."""
        xi = self._lie["xi"]
        return ca.Function("decoupling", [xi], [self._derived["D"]], ["xi"], ["D"])

    @cached_property
    def disturbance_channels(self) -> ca.Function:
        """xi -> E_e (14x6): how d = [Delta_F; Delta_M] enters e = [e_P; e_psi]' (Eq. 18).

        The rows of e_P2 carry ``Delta_F`` (unmatched), the rows of e_P4 carry ``M_p``
        and the row of e_psi2 carries ``M_psi`` (matched); all other rows are zero.
        """
        xi = self._lie["xi"]
        return ca.Function(
            "disturbance_channels", [xi], [self._derived["dist"]], ["xi"], ["E_e"]
        )

    @cached_property
    def transition_inputs(self) -> ca.Function:
        """(xi, u_P, u_psi) -> v = D(xi)^-1 [u_P; u_psi]: Eqs. (33)-(34) solved generally."""
        xi = self._lie["xi"]
        uP = ca.SX.sym("u_P", 3)
        upsi = ca.SX.sym("u_psi")
        v = ca.solve(self._derived["D"], ca.vertcat(uP, upsi))
        return ca.Function(
            "transition_inputs", [xi, uP, upsi], [v], ["xi", "u_P", "u_psi"], ["v"]
        )

    @cached_property
    def commands_from_transition(self) -> ca.Function:
        """(x_plant, T_m, v) -> u_c = [col, lon, lat, ped], Eqs. (35)-(36).

        The collective produces ``T_m`` through the model's thrust map; cyclics and pedal
        solve ``omega'(omega, u_c) = M`` with the model's Eq. (11), which is affine in u_c:
        ``B(2) [lon, lat, ped] = M - omega'(omega, [col, 0, 0, 0])``.
        """
        m = self.model
        x = ca.SX.sym("x", m.nx)
        T = ca.SX.sym("T_m")
        v = ca.SX.sym("v", NV)
        V, omega = x[sig.V], x[sig.OMEGA]
        col = self.collective_for_thrust(V, T)
        u = ca.SX.sym("u", 4)
        wdot = m.rotational(omega, u, ca.DM.zeros(3))
        B_sym = ca.jacobian(wdot, u)
        if ca.depends_on(B_sym, ca.vertcat(omega, u)):
            raise ModelError("Eq. (11) must be affine in u_c with a constant B for the inverse map (36)")
        B_num = np.asarray(ca.Function("B_of_u", [omega, u], [B_sym])(np.zeros(3), np.zeros(4)))
        B2 = B_num[:, 1:4]
        free = ca.substitute(wdot, u, ca.vertcat(col, 0, 0, 0))
        rest = ca.DM(np.linalg.solve(B2, np.eye(3))) @ (v[0:3] - free)
        uc = ca.vertcat(col, rest)
        return ca.Function(
            "commands_from_transition", [x, T, v], [uc], ["x", "T_m", "v"], ["u_c"]
        )

    @cached_property
    def commands(self) -> ca.Function:
        """(x_plant, T_m, T_m', u_P, u_psi) -> u_c: the whole inverse map of Eqs. (33)-(36)."""
        m = self.model
        x = ca.SX.sym("x", m.nx)
        T = ca.SX.sym("T_m")
        Tdot = ca.SX.sym("T_m_dot")
        uP = ca.SX.sym("u_P", 3)
        upsi = ca.SX.sym("u_psi")
        xi = self.extended_state(x, T, Tdot)
        v = self.transition_inputs(xi, uP, upsi)
        uc = self.commands_from_transition(x, T, v)
        return ca.Function(
            "commands", [x, T, Tdot, uP, upsi], [uc],
            ["x", "T_m", "T_m_dot", "u_P", "u_psi"], ["u_c"],
        )

    @staticmethod
    def extended_state(x, T_m, T_m_dot):
        """xi = [P, V, Theta, omega, T_m, T_m'] from a plant state (flapping states dropped)."""
        if isinstance(x, np.ndarray):
            return np.concatenate([x[:12], [T_m, T_m_dot]])
        return ca.vertcat(x[: sig.RIGID_STATE_SIZE], T_m, T_m_dot)

    # ------------------------------------------------------------ trim and checks
    def hover_trim(self, psi: float = 0.0) -> HoverTrim:
        """Hover at the origin: T_m = m g, T_m' = 0, v = 0, commands from Eqs. (35)-(36).

        The residual is the largest |x'| of the plant at that state and those commands.
        With flapping the applied cyclics are set to their steady values (Eq. 38 at rest).
        """
        m = self.model
        af = m.airframe
        x = m.hover_state(psi)
        T = af.mass * af.gravity
        uc = np.asarray(self.commands_from_transition(x, T, np.zeros(NV))).ravel()
        if m.flapping:
            x[sig.FLAP] = uc[sig.CYCLIC]
        xdot = np.asarray(m.dynamics(x, uc, np.zeros(3), np.zeros(3))).ravel()
        return HoverTrim(state=x, commands=uc, thrust=T, residual=float(np.max(np.abs(xdot))))

