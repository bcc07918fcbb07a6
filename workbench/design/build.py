"""Building a Design from its file: synthesis, manifolds, laws and the controller.

:func:`load_design` reads a file and returns a :class:`Design`: the synthesised gains,
the manifolds, the laws, and the :class:`~workbench.design.controller.Controller`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from os import PathLike
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..errors import ConfigError, DesignError, SynthesisError
from ..model.airframe import Airframe, load_airframe
from ..model.helicopter import HeliModel
from ..model.linearization import FeedbackLinearization
from .bsdo import BacksteppingObserverLaw
from .controller import Controller
from .error_systems import ErrorSystem, ErrorSystems, error_systems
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
@dataclass(frozen=True)
class ChannelDesign:
    """The designed law of one error subsystem."""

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


@dataclass(frozen=True)
class Design:
    """A design built from its file: gains, manifolds, laws, and the controller."""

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
        )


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
            named = type(exc)(f"{source}: {key}: {exc}")
            named.__dict__.update(exc.__dict__)  # keep solver, status, hint ...
            raise named from exc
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
