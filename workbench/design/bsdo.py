"""Backstepping with disturbance observers (BSDO), the baseline of Sec. 4.1.6.

For an error chain e_1' = e_2, ..., e_k' = e_{k+1} + Delta_k, ..., e_r' = f + u + Delta_r
(Eqs. 29-30), with u = -f + nu:

    e_{j+1,d} = -k_j (e_j - e_{j,d})                (e_{1,d} = 0)
    ...minus Delta_hat_k in the virtual control that follows the disturbed row k,
    nu = -k_r (e_r - e_{r,d}) - Delta_hat_r

and each estimate is Delta_hat_k = k_f / (s + k_f) (e_k' - e_{k+1}) (or (e_r' - nu) for the
input row), as printed. The estimate is realised without differentiating e_k: with
chi_k = Delta_hat_k - k_f e_k, chi_k' = -k_f Delta_hat_k - k_f e_{k+1} (or - k_f nu);
forward Euler at the sample time. On the first sample chi_k = -k_f e_k (Delta_hat = 0).

docs/paper-notes.md#fact-bsdo-divergence: driven from e_P2, e_P4 and e_psi2, the observers see the reference's velocity
jump at t = 7 s as a disturbance impulse of about k_f * 5.46 m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import DesignError
from .error_dynamics import ErrorSystem
from .laws import ErrorLaw

__all__ = ["BacksteppingObserverLaw"]


@dataclass(frozen=True)
class BacksteppingObserverLaw(ErrorLaw):
    """BSDO for one error chain (all axes share the gains).

    Parameters
    ----------
    system : ErrorSystem
        The chain; its B_d columns say which rows carry disturbances.
    gains : tuple of float
        k_1 .. k_r (Sec. 4.1.6: 1, 4, 15, 30 for position; 15, 30 for yaw).
    k_f : float
        Observer bandwidth (Sec. 4.1.6: 2).
    """

    system: ErrorSystem
    gains: tuple[float, ...]
    k_f: float
    prefix: str = ""

    def values_for(self, other: ErrorLaw) -> np.ndarray:
        """No runtime numbers (the gains and k_f are baked into the Function): ``other`` is
        represented only when it is this law's structure with the same numbers; DesignError
        otherwise, never a loop that silently flies this law's gains."""
        values = super().values_for(other)
        if tuple(map(float, other.gains)) != tuple(map(float, self.gains)) or float(other.k_f) != float(self.k_f):
            raise DesignError(f"the candidate's backstepping gains {tuple(other.gains)}, k_f {other.k_f} are not this "
                              f"law's {tuple(self.gains)}, k_f {self.k_f}, which are baked into its Function")
        return values

    def __post_init__(self):
        r = self.system.n // self.system.m
        if len(self.gains) != r:
            raise DesignError(
                f"{self.system.name}: backstepping needs {r} gains (one per chain level), "
                f"found {len(self.gains)}"
            )

    @property
    def _levels(self) -> list[int]:
        """Chain levels (0-based) whose rows the disturbances reach."""
        m = self.system.m
        lv = []
        for c in range(0, self.system.Bd.shape[1], m):
            rows = np.nonzero(np.any(self.system.Bd[:, c : c + m] != 0, axis=1))[0]
            lv.append(int(rows[0]) // m)
        return lv

    @property
    def state_names(self) -> tuple[str, ...]:  # type: ignore[override]
        m = self.system.m
        return tuple(f"{self.prefix}chi{k + 1}[{i}]" for k in self._levels for i in range(m))

    def expressions(self, state, e, first, Ts, gains=None):
        """One sample of the law; it has no run-time numbers (``tunable_names`` is empty:
        ``gains`` is None or empty; the backstepping ``gains`` field is baked)."""
        self._checked_gains(gains)
        m = self.system.m
        r = self.system.n // m
        lv = self._levels
        ek = [e[j * m : (j + 1) * m] for j in range(r)]
        hats = {}
        for idx, k in enumerate(lv):
            chi = ca.if_else(first, -self.k_f * ek[k], state[idx * m : (idx + 1) * m])
            hats[k] = (chi, chi + self.k_f * ek[k])
        desired = ca.DM.zeros(m)
        for j in range(r):
            nxt = -self.gains[j] * (ek[j] - desired)
            if j in hats:
                nxt = nxt - hats[j][1]
            desired = nxt
        nu = desired  # after the last level this is the input
        chi_next = []
        for k in lv:
            chi, hat = hats[k]
            drive = nu if k == r - 1 else ek[k + 1]
            chi_next.append(chi + Ts * (-self.k_f * hat - self.k_f * drive))
        return nu, ca.vertcat(*chi_next) if chi_next else state, ca.SX(0, 1)
