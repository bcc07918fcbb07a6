"""Building a Design from its file: synthesis, manifolds, laws and the controller.

:func:`load_design` reads a file and returns a :class:`Design`: the synthesised gains,
the manifolds, the laws, and the :class:`~workbench.design.controller.Controller`.

In a notebook a :class:`Design` shows as one line (``repr``) or a small table
(``_repr_html_``), and gives the linear closed loops of its error subsystems as
python-control ``StateSpace`` objects (:meth:`Design.closed_loop`): the nominal loop
x' = (A + B K) x + B_d d of Eq. (20), and for ISM the ideal sliding motion
x' = (A + B K) x + (I - B (G B)^-1 G) B_d d of Eqs. (24)-(26).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from html import escape
from os import PathLike
from pathlib import Path
from typing import Any, Literal

import control
import numpy as np

from ..errors import ConfigError, DesignError, SynthesisError
from ..model.airframe import Airframe, load_airframe
from ..model.helicopter import HeliModel
from ..model.linearization import FeedbackLinearization
from ..notebook import html_table
from .bsdo import BacksteppingObserverLaw
from .controller import Controller
from .estimator import NavigationFilter
from .error_dynamics import ErrorSystem, ErrorSystems, error_systems
from .ism import BoundaryLayerLaw, IsmLaw, SecondOrderLaw, check_gb, output_manifold, projection_manifold
from .laws import ErrorLaw, NominalLaw
from .spec import (
    ChannelSpec,
    DesignSpec,
    HinfSpec,
    LqrSpec,
    ObserverSpec,
    PolePlacementSpec,
    SecondOrderSpec,
    load_spec,
)
from .synthesis import GainResult, hinf_state_feedback, lqr_lmi, lqr_riccati, place_poles

__all__ = [
    "ChannelDesign",
    "Design",
    "design_from_spec",
    "load_design",
]


# ----------------------------------------------------------------------------- results
#: How a nominal method reads in a summary; an explicit ``K`` reads "explicit gain".
_METHOD_WORDS = {"pole_placement": "pole_placement", "lqr": "lqr", "hinf": "hinf", "gain": "explicit gain"}


def _eigenvalues(M: np.ndarray) -> str:
    eig = sorted(np.linalg.eigvals(M), key=lambda z: (z.real, z.imag))
    return ", ".join(f"{z.real:.4g}{z.imag:+.3g}j" if abs(z.imag) > 1e-9 else f"{z.real:.4g}" for z in eig)


@dataclass(frozen=True, repr=False)
class ChannelDesign:
    """The designed law of one error subsystem.

    Attributes
    ----------
    system : ErrorSystem
        The error subsystem x' = A x + B u + B_d d, y = C x (Eq. 29 or 30).
    kind : {"nominal", "ism", "backstepping"}
    law : ErrorLaw
        The discrete-time law the controller runs.
    K : ndarray (m, n) or None
        The nominal gain u0 = K x (Eq. 20); None for backstepping.
    gain : GainResult or None
        The synthesis and its evidence (None for an explicit gain or backstepping).
    G : ndarray (m, n) or None
        The ISM manifold of Eq. (21) (ISM only).
    manifold : {"projection", "output", "matrix", None}
    sliding_law : SecondOrderLaw or BoundaryLayerLaw or None
    disturbance_rate_bound : float
        C_d of Theorem 1.
    synthesis_spec : object
        The ``nominal`` section of the design file.
    hinf_plant : tuple or None
        (B_w, C_z, D_z) of an H-infinity synthesis.
    """

    system: ErrorSystem
    kind: Literal["nominal", "ism", "backstepping"]
    law: ErrorLaw
    K: np.ndarray | None = None
    gain: GainResult | None = None
    G: np.ndarray | None = None
    manifold: str | None = None
    sliding_law: SecondOrderLaw | BoundaryLayerLaw | None = None
    disturbance_rate_bound: float = 0.0
    synthesis_spec: Any = None
    hinf_plant: tuple | None = None  # (Bw, Cz, Dz) of an H-inf synthesis

    @property
    def summary(self) -> str:
        """The law in words: the nominal method (or ``explicit gain``, or ``backstepping``),
        then the manifold and the sliding law of an ISM, e.g.
        ``pole_placement + output ISM (second_order)``."""
        if self.kind == "backstepping":
            return "backstepping"
        method = getattr(self.synthesis_spec, "method", None)
        words = _METHOD_WORDS.get(method, "explicit gain" if method is None else str(method))
        if self.kind == "ism":
            words += f" + {self.manifold} ISM ({self.sliding_law.kind})"
        return words

    def __repr__(self) -> str:
        return f"ChannelDesign({self.system.name!r}, {self.summary}, n={self.system.n}, m={self.system.m})"

    def closed_loop(self, *, sliding: bool = False, name: str | None = None) -> control.StateSpace:
        """The linear closed loop of this error subsystem, input d, output y = C x.

        Parameters
        ----------
        sliding : bool
            False: the nominal loop x' = (A + B K) x + B_d d (u = u0 = K x, Eq. 20; for ISM
            the loop without u1, i.e. off the manifold's equivalent control). True (ISM
            only): the ideal sliding motion, where u1 is the equivalent control
            u1_eq = -(G B)^-1 G B_d d that keeps s' = 0 (Eqs. 24-26), so
            x' = (A + B K) x + (I - B (G B)^-1 G) B_d d. With the output manifold
            G = C (A + B K)^-1 of Eq. (27) its DC gain from d to y is zero (Theorem 2).
        name : str, optional
            The system's name; default ``<system>_nominal`` or ``<system>_sliding``.

        Returns
        -------
        control.StateSpace
            States named as the error coordinates, inputs as the disturbances
            (``Delta_F[x]``, ``M_p[x]``, ... or ``M_psi``), outputs as the error coordinates
            that C picks (``e_P1x``, ...).

        Raises
        ------
        DesignError
            For backstepping (BSDO), whose loop with its observers is not a static gain
            A + B K; for ``sliding=True`` on a channel without ISM.
        """
        sys = self.system
        if self.kind == "backstepping":
            raise DesignError(
                f"{sys.name}: a backstepping (BSDO) channel has no linear closed loop A + B K to give "
                "(its virtual controls and observers are a dynamic law, Sec. 4.1.6)"
            )
        if sliding and self.kind != "ism":
            raise DesignError(f"{sys.name}: sliding=True needs an ISM channel; this one is {self.summary}")
        Acl = sys.A + sys.B @ self.K
        Bd = sys.Bd
        if sliding:
            Bd = (np.eye(sys.n) - sys.B @ np.linalg.solve(self.G @ sys.B, self.G)) @ sys.Bd  # Eq. (26)
        outputs = [
            sys.state_names[int(np.argmax(row))] if np.count_nonzero(row) == 1 and row.max() == 1 else f"y[{i}]"
            for i, row in enumerate(sys.C)
        ]
        return control.ss(
            Acl, Bd, sys.C, np.zeros((sys.C.shape[0], Bd.shape[1])),
            inputs=list(sys.disturbance_names), states=list(sys.state_names), outputs=outputs,
            name=name or f"{sys.name}_{'sliding' if sliding else 'nominal'}",
        )

    def _html_row(self, channel: str) -> tuple:
        if self.kind == "backstepping":
            loop = "gains " + ", ".join(f"{k:g}" for k in self.law.gains) + f"; k_f = {self.law.k_f:g}"
        else:
            loop = _eigenvalues(self.system.A + self.system.B @ self.K)
        return (channel, self.summary, f"{self.system.n} x {self.system.m}", loop)


@dataclass(frozen=True, repr=False)
class Design:
    """A design built from its file: gains, manifolds, laws, and the controller.

    Attributes
    ----------
    spec : DesignSpec
        The design file, validated.
    airframe : Airframe
    systems : ErrorSystems
        The error subsystems (29)-(30).
    linearization : FeedbackLinearization
    position, yaw : ChannelDesign
        The designed law of each error subsystem.
    source : str or None
        The design file (for messages).
    """

    spec: DesignSpec
    airframe: Airframe
    systems: ErrorSystems
    linearization: FeedbackLinearization
    position: ChannelDesign
    yaw: ChannelDesign
    source: str | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def sample_time(self) -> float:
        return self.spec.sample_time

    @property
    def margin_thresholds(self) -> dict[str, float]:
        """The design file's ``verification`` overrides of the margin thresholds of ``verify``
        (keys of ``workbench.verification.margins.MarginThresholds``; empty: the defaults).
        A mapping, not a MarginThresholds: the design stage does not import verification."""
        return {} if self.spec.verification is None else self.spec.verification.overrides()

    def __repr__(self) -> str:
        return (f"Design({self.name!r}, airframe={self.airframe.name!r}, Ts={self.sample_time:g}, "
                f"position={self.position.summary}, yaw={self.yaw.summary})")

    def _repr_html_(self) -> str:
        title = f"Design <b>{escape(self.name)}</b> (airframe {escape(self.airframe.name)}, Ts = {self.sample_time:g} s)"
        desc = f"<br>{escape(self.spec.description)}" if self.spec.description else ""
        rows = [self.position._html_row("position"), self.yaw._html_row("yaw")]
        return html_table(("channel", "law", "n x m", "closed loop: eig(A + B K), or the BSDO gains"), rows,
                          title=title + desc)

    def channel(self, channel: str) -> ChannelDesign:
        """The :class:`ChannelDesign` named ``"position"`` or ``"yaw"``."""
        if channel not in ("position", "yaw"):
            raise ConfigError(f"channel: expected 'position' or 'yaw', found {channel!r:.40}")
        return getattr(self, channel)

    def closed_loop(self, channel: str, *, sliding: bool = False) -> control.StateSpace:
        """The linear closed loop of one error subsystem (:meth:`ChannelDesign.closed_loop`).

        Parameters
        ----------
        channel : {"position", "yaw"}
        sliding : bool
            False: x' = (A + B K) x + B_d d, y = C x (Eq. 20 with u = K x). True (ISM
            channels): the ideal sliding motion x' = (A + B K) x + (I - B (G B)^-1 G) B_d d
            (Eqs. 24-26); zero DC gain from d to y for the output manifold (Eq. 27,
            Theorem 2).

        Raises
        ------
        DesignError
            A backstepping (BSDO) channel, or ``sliding=True`` without ISM.
        """
        return self.channel(channel).closed_loop(sliding=sliding, name=f"{self.name}_{channel}_{'sliding' if sliding else 'nominal'}")

    @cached_property
    def controller(self) -> Controller:
        """The one discrete-time controller Function of this design."""
        return Controller(
            name=self.name,
            linearization=self.linearization,
            position_law=self.position.law,
            yaw_law=self.yaw.law,
            sample_time=self.sample_time,
            actuator_lower=self.airframe.actuator_lower,
            actuator_upper=self.airframe.actuator_upper,
            rate_limit=self.airframe.actuator_model().rate_limits,
            estimator=self.estimator,
        )

    @cached_property
    def estimator(self) -> NavigationFilter | None:
        """The design file's state estimator (its ``estimator`` section), or None."""
        e = self.spec.estimator
        if e is None:
            return None
        try:
            return NavigationFilter(
                sample_time=self.sample_time, gnss_every=e.gnss.every, gnss_latency=e.gnss.latency,
                position_sigma=e.gnss.position_sigma, velocity_sigma=e.gnss.velocity_sigma,
                acceleration_noise=e.acceleration_noise, disturbance_drift=e.disturbance_drift,
                attitude_sigma=e.ahrs.attitude_sigma, rate_sigma=e.ahrs.rate_sigma,
                angular_acceleration_noise=e.angular_acceleration_noise, computation_delay=e.computation_delay)
        except DesignError as exc:
            raise exc.located(self.source or "<design>") from exc


# ----------------------------------------------------------------------------- building
def _array(values, key: str, source: str) -> np.ndarray:
    """A numeric array of a design file; a ragged matrix is a ConfigError naming the key."""
    try:
        return np.asarray(values, dtype=float)
    except ValueError:
        lengths = [len(r) if isinstance(r, (list, tuple)) else 1 for r in values]
        raise ConfigError(f"expected a matrix with rows of equal length, found row lengths {lengths}",
                          file=source, key=key) from None


def _per_axis(values, sys: ErrorSystem, what: str, key: str, source: str) -> np.ndarray:
    """Expand r per-axis values to n (repeat for every axis), or accept n values."""
    v = _array(values, key, source)
    r = sys.n // sys.m
    if v.ndim == 1 and v.size == r:
        return np.kron(v, np.ones(sys.m)) if what == "poles" else np.kron(np.diag(v), np.eye(sys.m))
    if what == "poles" and v.ndim == 1 and v.size == sys.n:
        return v
    if what != "poles" and v.shape == (sys.n, sys.n):
        return v
    expected = f"{r} values (one per chain level, applied to every axis)" + (
        f" or {sys.n}" if what == "poles" else f" or an {sys.n}x{sys.n} matrix"
    )
    raise ConfigError(f"expected {expected}, found shape {v.shape}", file=source, key=key)


def _gain_matrix(K, sys: ErrorSystem, key: str, source: str) -> np.ndarray:
    K = _array(K, key, source)
    r = sys.n // sys.m
    if K.ndim == 1 and K.size == r:
        return np.kron(K.reshape(1, r), np.eye(sys.m))
    if K.shape == (sys.m, sys.n):
        return K
    raise ConfigError(
        f"expected {r} gains per axis or an {sys.m}x{sys.n} matrix, found shape {K.shape}",
        file=source, key=key,
    )


def _axis_system(sys: ErrorSystem) -> tuple[np.ndarray, np.ndarray] | None:
    """(A1, B1) of one axis when the system is m identical decoupled chains (Eq. 29)."""
    m = sys.m
    A1, B1 = sys.A[::m, ::m], sys.B[::m, ::m]
    if np.array_equal(np.kron(A1, np.eye(m)), sys.A) and np.array_equal(np.kron(B1, np.eye(m)), sys.B):
        return A1, B1
    return None


def _synthesise(spec, sys: ErrorSystem, key: str, source: str):
    """(K, GainResult or None, H-inf plant (Bw, Cz, Dz) or None)."""
    if isinstance(spec, PolePlacementSpec):
        axis = _axis_system(sys)
        r = sys.n // sys.m
        if axis is not None and len(spec.poles) == r:
            # per axis: place on one chain and repeat (a pole repeated within an axis
            # would otherwise appear m * k times, more than rank B allows)
            res1 = place_poles(axis[0], axis[1], spec.poles)
            K = np.kron(np.asarray(res1.K), np.eye(sys.m))
            res = GainResult(K=K, method="pole_placement", closed_loop_eigenvalues=np.linalg.eigvals(sys.A + sys.B @ K),
                             solver=res1.solver, solver_status=res1.solver_status, info=dict(res1.info, per_axis=True))
        else:
            res = place_poles(sys.A, sys.B, _per_axis(spec.poles, sys, "poles", f"{key}.poles", source))
    elif isinstance(spec, LqrSpec):
        Q = _per_axis(spec.Q, sys, "Q", f"{key}.Q", source)
        R = np.atleast_2d(_array(spec.R, f"{key}.R", source))
        R = R[0, 0] * np.eye(sys.m) if R.size == 1 else R
        if R.shape != (sys.m, sys.m):
            raise ConfigError(f"expected a scalar or {sys.m}x{sys.m} R, found shape {R.shape}", file=source, key=f"{key}.R")
        res = (lqr_riccati if spec.solver == "riccati" else lqr_lmi)(sys.A, sys.B, Q, R)
    elif isinstance(spec, HinfSpec):
        Qw = _per_axis(spec.Q, sys, "Q", f"{key}.Q", source)
        cols = ~sys.matched_columns if spec.disturbance == "unmatched" else np.ones(sys.Bd.shape[1], bool)
        if not np.any(cols):
            raise ConfigError("this subsystem has no unmatched disturbance; use disturbance: all", file=source, key=f"{key}.disturbance")
        Bw = sys.Bd[:, cols]
        Cz = np.vstack([Qw, np.zeros((sys.m, sys.n))])
        Dz = np.vstack([np.zeros((sys.n, sys.m)), np.sqrt(spec.R) * np.eye(sys.m)])
        res = hinf_state_feedback(sys.A, sys.B, Bw, Cz, Dz, gamma=None if spec.gamma == "min" else spec.gamma)
        return np.asarray(res.K), res, (Bw, Cz, Dz)
    else:
        return _gain_matrix(spec.K, sys, f"{key}.K", source), None, None
    return np.asarray(res.K), res, None


def _channel(spec: ChannelSpec, sys: ErrorSystem, observer: ObserverSpec | None, key: str, source: str, prefix: str) -> ChannelDesign:
    if spec.backstepping is not None:
        law = BacksteppingObserverLaw(sys, tuple(spec.backstepping.gains), observer.k_f, prefix=prefix)
        return ChannelDesign(system=sys, kind="backstepping", law=law)
    K, gain, hinf_plant = _synthesise(spec.nominal, sys, f"{key}.nominal", source)
    if spec.ism is None:
        return ChannelDesign(system=sys, kind="nominal", law=NominalLaw(sys, K), K=K, gain=gain,
                             synthesis_spec=spec.nominal, hinf_plant=hinf_plant)
    ism = spec.ism
    if ism.manifold == "projection":
        G, manifold = projection_manifold(sys), "projection"
    elif ism.manifold == "output":
        G, manifold = output_manifold(sys, K), "output"
    else:
        G, manifold = _array(ism.manifold.matrix, f"{key}.ism.manifold.matrix", source), "matrix"
        if G.shape != (sys.m, sys.n):
            raise ConfigError(f"expected a {sys.m}x{sys.n} matrix G, found shape {G.shape}", file=source, key=f"{key}.ism.manifold.matrix")
    check_gb(G, sys, label=f"G of {key}")
    lspec = ism.law
    if isinstance(lspec, SecondOrderSpec):
        gains = {}
        for gname in ("alpha", "beta"):
            g = np.atleast_1d(np.asarray(getattr(lspec, gname), dtype=float))
            if g.size not in (1, sys.m):
                raise ConfigError(f"expected one value or {sys.m} values (one per sliding variable), found {g.size}",
                                  file=source, key=f"{key}.ism.law.{gname}")
            gains[gname] = tuple(np.broadcast_to(g, (sys.m,)))
        law = SecondOrderLaw(gains["alpha"], gains["beta"])
    else:
        law = BoundaryLayerLaw(lspec.rho, lspec.epsilon)
    return ChannelDesign(
        system=sys, kind="ism", law=IsmLaw(sys, K, G, law, prefix=prefix), K=K, gain=gain, G=G,
        manifold=manifold, sliding_law=law, disturbance_rate_bound=ism.disturbance_rate_bound,
        synthesis_spec=spec.nominal, hinf_plant=hinf_plant,
    )


def design_from_spec(spec: DesignSpec, airframe: Airframe, *, source: str = "<design>") -> Design:
    """Build a :class:`Design`: linearization, error systems, gains, manifolds, laws."""
    lin = FeedbackLinearization(HeliModel(airframe, flapping=False))
    systems = error_systems(lin)
    channels = {}
    for key, prefix in (("position", "P_"), ("yaw", "psi_")):
        try:
            channels[key] = _channel(getattr(spec, key), getattr(systems, key), spec.observer, key, source, prefix)
        except (DesignError, SynthesisError) as exc:
            raise exc.located(source, key) from exc  # keeps solver, status, hint ...
    position, yaw = channels["position"], channels["yaw"]
    return Design(spec=spec, airframe=airframe, systems=systems, linearization=lin, position=position, yaw=yaw, source=source)


def load_design(path: str | PathLike[str], *, airframe: Airframe | None = None) -> Design:
    """Read a design file and build the design.

    Parameters
    ----------
    path : path
        Design YAML.
    airframe : Airframe, optional
        Use this airframe instead of the file's ``airframe`` (e.g. a perturbed one).
    """
    source = str(path)
    spec = load_spec(path)
    if airframe is None:
        af_path = (Path(path).parent / spec.airframe)
        try:
            airframe = load_airframe(af_path)
        except ConfigError as exc:
            raise ConfigError(f"airframe {spec.airframe!r} could not be loaded: {exc}", file=source, key="airframe") from exc
    return design_from_spec(spec, airframe, source=source)
