"""The names, order and units of every signal vector; everything else indexes by name from here.

=================  ====  =====================================================================
vector             size  layout
=================  ====  =====================================================================
plant state ``x``  14    P (3), V (3), Theta (3), omega (3), dbar_lon, dbar_lat (Eq. 38);
                         the first 12 without flapping
measurement        12    the rigid-body state P, V, Theta, omega (Assumption 2: full state
``meas``                 feedback of the rigid body; the flapping states are not measured)
reference ``ref``  18    P_d and its first four derivatives (5 x 3, row major), then psi_d,
                         psi_d', psi_d''
command ``u_c``    4     col, lon, lat, ped
wind               2     d_wind along the body x_b, y_b axes (Eq. 37)
controller state   n_c   T_m, T_m', started, then the position and yaw laws' own states,
                         the previous command (rate limits) and the estimator's ``est_*``
                         (:attr:`workbench.design.Controller.state_names`)
aux                n_aux e_P (12), e_psi (2), s_P, s_psi (one per sliding variable), u_P (3),
                         u_psi (:attr:`workbench.design.Controller.aux_names`)
=================  ====  =====================================================================

The controller state and the aux outputs depend on the laws of a design, so their names are
built by :func:`controller_state_names` and :func:`aux_names` below, from the laws' own.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "AUX_HEAD",
    "CONTROLLER_STATE_UNITS",
    "COL",
    "COMMAND",
    "CONTROLLER_STATE_HEAD",
    "CYCLIC",
    "Layout",
    "MEASUREMENT",
    "OMEGA",
    "P",
    "PHI",
    "PSI",
    "REFERENCE",
    "REF_DERIVATIVES",
    "REF_P",
    "REF_PSI",
    "REF_V",
    "REF_YAW",
    "RIGID_STATE_SIZE",
    "STATE",
    "THETA",
    "THETA_ANGLE",
    "FLAP",
    "V",
    "W_DOWN",
    "WIND",
    "aux_names",
    "aux_unit",
    "controller_state_names",
    "derivative_unit",
]


@dataclass(frozen=True)
class Layout:
    """A signal vector: its entries' names, units and meanings, in order."""

    vector: str
    entries: tuple[tuple[str, str, str], ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e[0] for e in self.entries)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(e[1] for e in self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def index(self, name: str) -> int:
        """Position of the entry ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.vector} has no entry {name!r}; it has {', '.join(self.names)}") from None

    def span(self, first: str, last: str) -> slice:
        """The slice from entry ``first`` to entry ``last``, both included."""
        return slice(self.index(first), self.index(last) + 1)

    def table(self) -> str:
        """The layout as a text table (index, name, unit, meaning)."""
        return "\n".join(f"{i:3d}  {n:10s} {u:9s} {m}" for i, (n, u, m) in enumerate(self.entries))


_RIGID = (
    ("x", "m", "north position (earth frame)"),
    ("y", "m", "east position"),
    ("z", "m", "down position"),
    ("u", "m/s", "north velocity (earth frame)"),
    ("v", "m/s", "east velocity"),
    ("w", "m/s", "down velocity (the w of the thrust map T_m = m (g - Z_w w - Z_col col))"),
    ("phi", "rad", "roll angle (Z-Y-X Euler angles, body to earth)"),
    ("theta", "rad", "pitch angle"),
    ("psi", "rad", "yaw angle"),
    ("p", "rad/s", "roll rate (body frame)"),
    ("q", "rad/s", "pitch rate"),
    ("r", "rad/s", "yaw rate"),
)

#: The plant state (Eqs. 1-11 and the flapping states of Eq. 38).
STATE = Layout("plant state", _RIGID + (
    ("dbar_lon", "rad", "applied longitudinal cyclic after the flapping lag (Eq. 38)"),
    ("dbar_lat", "rad", "applied lateral cyclic after the flapping lag (Eq. 38)"),
))
#: The plant state without flapping, and the controller's measurement.
RIGID_STATE_SIZE = len(_RIGID)
MEASUREMENT = Layout("measurement", _RIGID)

P = STATE.span("x", "z")
V = STATE.span("u", "w")
THETA = STATE.span("phi", "psi")
OMEGA = STATE.span("p", "r")
FLAP = STATE.span("dbar_lon", "dbar_lat")
PHI = STATE.index("phi")
THETA_ANGLE = STATE.index("theta")
PSI = STATE.index("psi")
#: Index of ``w``, the down velocity of the thrust map.
W_DOWN = STATE.index("w")

_DERIVATIVE = ("", "d", "dd", "d3", "d4")
#: The reference vector (:func:`workbench.model.reference_vector`).
REFERENCE = Layout("reference", tuple(
    (f"ref_{_DERIVATIVE[k]}{a}", "m" if k == 0 else f"m/s^{k}" if k > 1 else "m/s",
     f"derivative {k} of the {a} position reference" if k else f"{a} position reference")
    for k in range(5) for a in "xyz"
) + (
    ("ref_psi", "rad", "yaw reference"),
    ("ref_dpsi", "rad/s", "its first derivative"),
    ("ref_ddpsi", "rad/s^2", "its second derivative"),
))
#: Number of position derivatives in ``ref`` (P_d, P_d', ..., P_d'''').
REF_DERIVATIVES = 5
REF_P = REFERENCE.span("ref_x", "ref_z")
REF_V = REFERENCE.span("ref_dx", "ref_dz")
REF_YAW = REFERENCE.span("ref_psi", "ref_ddpsi")
REF_PSI = REFERENCE.index("ref_psi")

#: The commands u_c (Sec. 2).
COMMAND = Layout("command", (
    ("col", "rad", "collective pitch delta_col"),
    ("lon", "rad", "longitudinal cyclic delta_lon"),
    ("lat", "rad", "lateral cyclic delta_lat"),
    ("ped", "rad", "pedal (tail rotor collective) delta_ped"),
))
COL = COMMAND.index("col")
CYCLIC = COMMAND.span("lon", "lat")

#: The wind input d_wind of Eq. (37).
WIND = Layout("wind", (
    ("wind_x", "m/s", "wind along the body x_b axis"),
    ("wind_y", "m/s", "wind along the body y_b axis"),
))

#: The first entries of every controller state: the dynamic extension and the start flag.
CONTROLLER_STATE_HEAD = ("T_m", "T_m_dot", "started")
#: The first entries of every aux output: the error coordinates e_P (4 x 3) and e_psi (2).
AUX_HEAD = tuple(f"e_P{k + 1}{a}" for k in range(4) for a in "xyz") + ("e_psi1", "e_psi2")


#: Units of the controller-state head (the dynamic extension of the thrust, Sec. 2.2); the
#: laws' own states have none ("-").
CONTROLLER_STATE_UNITS = {"T_m": "N", "T_m_dot": "N/s", "started": "-"}


def derivative_unit(base: str, k: int) -> str:
    """The unit of the k-th time derivative of a quantity in ``base`` (m -> m/s, m/s^2 ...)."""
    return base if k == 0 else f"{base}/s" if k == 1 else f"{base}/s^{k}"


def aux_unit(name: str, *, position_degree: int = 4, yaw_degree: int = 2) -> str:
    """The unit of an aux entry (:func:`aux_names`), from its meaning.

    e_Pk is the (k-1)-th derivative of the position error, m/s^(k-1) (Eq. 12); e_psik that of
    the yaw error, rad/s^(k-1) (Eq. 16); u_P and u_psi are the virtual inputs of the chains,
    the ``position_degree``-th derivative of position (m/s^4) and the ``yaw_degree``-th of
    yaw (rad/s^2), Eqs. (29)-(30). A sliding variable s has the unit of G e, which depends
    on the manifold (m/s^3 for G = B^T, m s for G = C (A+BK)^-1, Eq. 27): "-".
    """
    for prefix, base in (("e_P", "m"), ("e_psi", "rad")):
        level = name[len(prefix):].rstrip("xyz")
        if name.startswith(prefix) and level.isdigit():
            return derivative_unit(base, int(level) - 1)
    if name.startswith("u_P["):
        return derivative_unit("m", position_degree)
    if name == "u_psi":
        return derivative_unit("rad", yaw_degree)
    return "-"


def controller_state_names(position_law_states, yaw_law_states) -> tuple[str, ...]:
    """The controller state: :data:`CONTROLLER_STATE_HEAD`, then the laws' states."""
    return CONTROLLER_STATE_HEAD + tuple(position_law_states) + tuple(yaw_law_states)


def aux_names(n_position_sliding: int, n_yaw_sliding: int) -> tuple[str, ...]:
    """The aux output: e_P, e_psi, the sliding variables s_P, s_psi, then u_P and u_psi."""
    return AUX_HEAD + tuple(f"s_P[{i}]" for i in range(n_position_sliding)) + tuple(
        f"s_psi[{i}]" for i in range(n_yaw_sliding)
    ) + ("u_P[x]", "u_P[y]", "u_P[z]", "u_psi")
