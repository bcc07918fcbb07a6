"""What the client of a campaign ships to its workers: the built closed loops, compiled.

Before, every worker process loaded the study files (at the client's absolute path),
re-synthesised every design and compiled every closed loop itself (about 18 s cold, a C
compiler on every worker). Now the client builds each design's parametric closed loop once
and ships a :class:`WorkerKit`: the study (its scenario and draws), and per design a
:class:`ShippedLoop`, the :class:`~workbench.simulation.ClosedLoop` with its plant, its
controller and the bytes of its compiled rollout library keyed by their build-cache key.
A worker unpickles the kit once and puts each library in its build cache under that key
(:func:`workbench.simulation.build_cache.install_library`): no study file, no synthesis,
no compiler. A worker on another machine type or CasADi version (where the shipped
library cannot run) builds the loop itself and then needs a compiler. For tasks of several
samples the loop also carries its lane rollout (:mod:`workbench.simulation.lanes`, loaded by
:mod:`ctypes`), installed the same way; a worker whose processor lacks its vector
instructions runs each sample alone.

The kit is one ``bytes`` object (CasADi's SX graphs are pickled in one
:func:`casadi.global_pickle_context`), so Dask and process pools move it unchanged.
"""

from __future__ import annotations

import dataclasses
import hashlib
import pickle
import platform
import sys
from dataclasses import dataclass, field

import casadi as ca

from ..errors import SimulationError
from ..simulation.build_cache import CompiledFunction, install_library
from ..simulation.closed_loop import ClosedLoop
from ..simulation.lanes import LaneRollout, install_lanes, lane_description, loop_lanes
from ..study.loading import Study

__all__ = [
    "ShippedLoop",
    "WorkerKit",
    "pack_kit",
    "runtime_tag",
    "ship_loop",
    "unpack_kit",
]


def runtime_tag() -> str:
    """Where a compiled library runs: operating system, machine type and CasADi version."""
    return f"{sys.platform} {platform.machine()} casadi {ca.__version__}"


@dataclass(frozen=True, eq=False)
class ShippedLoop(ClosedLoop):
    """A :class:`~workbench.simulation.ClosedLoop` that carries its compiled rollout.

    :meth:`compiled` of the shipped horizon installs the carried library (no compiler)
    when the worker's :func:`runtime_tag` is the client's; any other horizon, or another
    runtime, builds as a ClosedLoop does.
    """

    library: bytes = b""
    library_key: str = ""
    library_function: str = ""
    library_steps: int = 0
    library_source_size: int = 0
    library_runtime: str = ""
    lanes_library: bytes = b""
    lanes: dict = field(default_factory=dict)  # workbench.simulation.lanes.lane_description of it
    _installed: dict = field(default_factory=dict, init=False, repr=False)

    def shipped_lanes(self, cache_dir=None) -> LaneRollout | None:
        """The carried lane rollout, installed in this process's cache (no compiler), or None
        when none is carried or this runtime is not the client's
        (:func:`workbench.simulation.lanes.loop_lanes` then builds one)."""
        if not self.lanes_library or self.library_runtime != runtime_tag():
            return None
        return install_lanes(self.lanes, self.lanes_library, cache_dir=cache_dir)

    def compiled(self, n_steps: int, *, expand: bool = True, cache_dir=None) -> CompiledFunction:
        usable = self.library and expand and int(n_steps) == self.library_steps and self.library_runtime == runtime_tag()
        if not usable:
            return super().compiled(n_steps, expand=expand, cache_dir=cache_dir)
        where = None if cache_dir is None else str(cache_dir)
        if where not in self._installed:
            self._installed[where] = install_library(self.library_function, self.library_key, self.library,
                                                     cache_dir=cache_dir, source_size=self.library_source_size)
        return self._installed[where]


def ship_loop(loop: ClosedLoop, n_steps: int, *, cache_dir=None, lanes: bool = False) -> ShippedLoop:
    """Build ``loop``'s rollout of ``n_steps`` here (compiler and cache of this process) and
    return the :class:`ShippedLoop` that carries it, its initial state and health check
    computed once. ``lanes``: its lane rollout too (:mod:`workbench.simulation.lanes`, for
    tasks of several samples), unless the generator does not write its step."""
    comp = loop.compiled(n_steps, cache_dir=cache_dir)
    fields = {f.name: getattr(loop, f.name) for f in dataclasses.fields(ClosedLoop) if f.init}
    lane_bytes, lane_desc = b"", {}
    if lanes:
        try:
            built = loop_lanes(loop, cache_dir=cache_dir)
        except SimulationError:  # an operation the lane generator does not write: scalar runs
            pass
        else:
            lane_bytes, lane_desc = built.library.read_bytes(), lane_description(built)
    shipped = ShippedLoop(
        **fields, library=comp.library.read_bytes(), library_key=comp.key, library_function=comp.function.name(),
        library_steps=int(n_steps), library_source_size=comp.source_size, library_runtime=runtime_tag(),
        lanes_library=lane_bytes, lanes=lane_desc,
    )
    shipped.initial_state()  # the hover trim (a Newton solve), once, on the client
    _ = shipped.state_check, shipped.plant.state_names
    return shipped


@dataclass(frozen=True, eq=False)
class WorkerKit:
    """Everything a worker needs to run samples: the study (scenario, draws, design names),
    the hash of its files, and the shipped loop of each design by name."""

    study: Study
    study_hash: str
    loops: dict  # design name -> ShippedLoop; (name, sensor structure) -> the loop of a drawn latency


def pack_kit(kit: WorkerKit) -> tuple[bytes, str]:
    """``(data, sha256 of data)``: the kit as bytes (one CasADi pickle context)."""
    with ca.global_pickle_context():
        data = pickle.dumps(kit, protocol=pickle.HIGHEST_PROTOCOL)
    return data, hashlib.sha256(data).hexdigest()


def unpack_kit(data: bytes) -> WorkerKit:
    """The :class:`WorkerKit` of :func:`pack_kit`'s bytes."""
    with ca.global_unpickle_context():
        kit = pickle.loads(data)
    if not isinstance(kit, WorkerKit):
        raise TypeError(f"expected a campaign WorkerKit, found {type(kit).__name__}")
    return kit
