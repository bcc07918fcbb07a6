"""An independent sympy derivation of the feedback linearization of Sec. 2.1.

Written from the paper's equations (Eqs. 6, 7, 10, 12-17) with the corrections of
docs/paper-notes.md#misprints, by hand, in sympy: it shares no code with ``workbench.linearization``. The
tests compare the two numerically at random states.
"""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

phi, theta, psi, p, q, r, T, Td, m, g = sp.symbols("phi theta psi p q r T Td m g", real=True)
Mphi, Mtheta, Mpsi, Tdd = sp.symbols("Mphi Mtheta Mpsi Tdd", real=True)
dM1, dM2, dM3 = sp.symbols("dM1 dM2 dM3", real=True)
Cf, Sf, Ct, St, Cp, Sp = sp.cos(phi), sp.sin(phi), sp.cos(theta), sp.sin(theta), sp.cos(psi), sp.sin(psi)

# Eq. (6)
R = sp.Matrix(
    [
        [Ct * Cp, Sf * St * Cp - Cf * Sp, Cf * St * Cp + Sf * Sp],
        [Ct * Sp, Sf * St * Sp + Cf * Cp, Cf * St * Sp - Sf * Cp],
        [-St, Sf * Ct, Cf * Ct],
    ]
)
# Eq. (7)
Phi = sp.Matrix([[1, Sf * St / Ct, Cf * St / Ct], [0, Cf, -Sf], [0, Sf / Ct, Cf / Ct]])
omega = sp.Matrix([p, q, r])
e3 = sp.Matrix([0, 0, 1])
Theta = sp.Matrix([phi, theta, psi])
Thetadot = Phi * omega


def S(a):
    return sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def ddt(expr, omegadot=(0, 0, 0), Tddot=0):
    """Time derivative along Theta' = Phi omega, omega' = omegadot, T' = Td, Td' = Tddot."""
    wd = sp.Matrix(omegadot)
    out = expr.jacobian(Theta) * Thetadot + expr.jacobian(omega) * wd
    out += expr.diff(T) * Td + expr.diff(Td) * Tddot
    return out


@lru_cache
def derivation():
    """Return the reference quantities as sympy expressions (earth-frame, zero reference)."""
    e_P3 = g * e3 - R * e3 * T / m  # docs/paper-notes.md#item-1 (with e3)
    e_P4 = ddt(e_P3)
    e_P4_printed = -R * S(omega) * e3 * T / m - R * e3 * Td / m  # text before Eq. (15)
    f_Pe = ddt(e_P4)
    f_Pe_printed = -R * S(omega) ** 2 * e3 * T / m - 2 * R * S(omega) * e3 * Td / m  # Eq. (15)
    u_P_total = ddt(e_P4, (Mphi, Mtheta, Mpsi), Tdd) - f_Pe
    u_P_printed = -R * sp.Matrix([T * Mtheta, -T * Mphi, Tdd]) / m  # Eq. (15)
    M_p = -R * sp.Matrix([T * dM2, -T * dM1, 0]) / m  # docs/paper-notes.md#item-2
    e_psi2 = (Sf * q + Cf * r) / Ct  # Eq. (16)
    phid, thetad = Thetadot[0], Thetadot[1]
    # docs/paper-notes.md#item-3: the paper's f_psi_e (it contains the M_theta term)
    f_psi_paper = (Cf * phid * q + Sf * Mtheta - Sf * phid * r) / Ct + (Sf * q + Cf * r) * St * thetad / Ct**2
    u_psi_paper = Cf / Ct * Mpsi  # Eq. (17)
    e_psi2_dot = ddt(sp.Matrix([e_psi2]), (Mphi, Mtheta, Mpsi))[0]
    return dict(
        e_P3=e_P3, e_P4=e_P4, e_P4_printed=e_P4_printed, f_Pe=f_Pe, f_Pe_printed=f_Pe_printed,
        u_P_total=u_P_total, u_P_printed=u_P_printed, M_p=M_p, e_psi2=e_psi2,
        f_psi_paper=f_psi_paper, u_psi_paper=u_psi_paper, e_psi2_dot=e_psi2_dot,
    )


SYMBOLS = (phi, theta, psi, p, q, r, T, Td, m, g, Mphi, Mtheta, Mpsi, Tdd, dM1, dM2, dM3)


@lru_cache
def numeric(name: str):
    """A numpy function of SYMBOLS for one reference quantity."""
    return sp.lambdify(SYMBOLS, derivation()[name], "numpy")
