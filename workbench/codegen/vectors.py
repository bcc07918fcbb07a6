"""Test vectors of a controller: what it read and produced in a host study run.

The inputs of every sample of a simulated run (the measurement the controller saw and the
reference) are recorded with the outputs of the host controller replayed over them (the
CasADi Function ``Controller.step``, from its initial state). Any other implementation of
the controller (the generated C in double or single precision on the host, the same C on
the target processor) is driven by the same inputs and compared with these outputs, sample
by sample: the software-in-the-loop and processor-in-the-loop equality tests.

The vectors are written to a small binary file that a bare-metal harness can read with
``fread`` (:meth:`TestVectors.write_inputs`): little-endian doubles, one row of
``n_meas + n_ref`` per sample, after a header of five ``uint32`` (magic, version, n_samples,
n_meas, n_ref).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import casadi as ca
import numpy as np

from ..design.controller import N_MEAS
from ..errors import CodegenError
from ..model.linearization import REF_SIZE
from ..simulation import ClosedLoop

__all__ = ["INPUT_MAGIC", "OUTPUT_MAGIC", "TestVectors", "read_file_header", "read_outputs", "record_vectors", "replay"]

#: First word of an input file ("WBIN") and of an output file ("WBOU"), little endian.
INPUT_MAGIC = 0x4E494257
OUTPUT_MAGIC = 0x554F4257
_VERSION = 1


@dataclass(frozen=True)
class TestVectors:
    """Inputs of a controller over a run, and the host controller's outputs on them.

    Attributes
    ----------
    design : str
    sample_time : float
    meas : ndarray (N, 12)
        The measurement of sample k (``SimResult.measurement``: with sensors, what the
        controller saw; otherwise the plant state).
    ref : ndarray (N, 18)
        The reference of sample k.
    u : ndarray (N, 4)
        The commands of the host controller replayed over ``meas``, ``ref``.
    state : ndarray (N + 1, n_state)
        Its state before each sample and after the last.
    status : ndarray (N,) int
        Its status output.
    source : str
        Where the inputs come from (study and design).
    """

    design: str
    sample_time: float
    meas: np.ndarray
    ref: np.ndarray
    u: np.ndarray
    state: np.ndarray
    status: np.ndarray
    source: str = ""

    @property
    def n_samples(self) -> int:
        return int(self.meas.shape[0])

    def write_inputs(self, path: str | PathLike[str]) -> Path:
        """Write ``meas`` and ``ref`` as the binary input file of a harness (module docstring)."""
        path = Path(path)
        rows = np.ascontiguousarray(np.hstack([self.meas, self.ref]), dtype="<f8")
        header = struct.pack("<5I", INPUT_MAGIC, _VERSION, self.n_samples, N_MEAS, REF_SIZE)
        try:
            path.write_bytes(header + rows.tobytes())
        except OSError as exc:
            raise CodegenError(f"cannot write the test vectors to {path}: {exc.strerror or exc}") from exc
        return path


def read_file_header(path: Path, what: str) -> tuple[bytes, tuple[int, ...]]:
    """The bytes of a harness file and its header of five little-endian ``uint32``."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise CodegenError(f"cannot read the {what} {path}: {exc.strerror or exc}") from exc
    if len(data) < 20:
        raise CodegenError(f"{path}: expected a header of 20 bytes, found {len(data)} bytes")
    return data, struct.unpack("<5I", data[:20])


def read_outputs(path: str | PathLike[str], n_u: int, n_state: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a harness's output file: ``(u (N, n_u), state (N, n_state), status (N,))``.

    Layout: five ``uint32`` (``OUTPUT_MAGIC``, version, n_samples, n_u, n_state), then per
    sample one ``int32`` status, ``n_u`` commands and ``n_state`` states as little-endian
    doubles (whatever the controller's precision; a float is widened exactly).
    """
    path = Path(path)
    data, (magic, version, n, nu, nx) = read_file_header(path, "outputs")
    if magic != OUTPUT_MAGIC or version != _VERSION or (nu, nx) != (n_u, n_state):
        raise CodegenError(f"{path}: expected an output file (magic {OUTPUT_MAGIC:#x}, version {_VERSION}, "
                           f"{n_u} commands, {n_state} states), found ({magic:#x}, {version}, {nu}, {nx})")
    row = np.dtype([("status", "<i4"), ("u", "<f8", (nu,)), ("x", "<f8", (nx,))])
    body = data[20:]
    if len(body) != n * row.itemsize:
        raise CodegenError(f"{path}: expected {n} samples of {row.itemsize} bytes, found {len(body)} bytes")
    rec = np.frombuffer(body, dtype=row, count=n)
    return rec["u"].reshape(n, nu).copy(), rec["x"].reshape(n, nx).copy(), rec["status"].astype(int)


def replay(step: ca.Function, x0, meas: np.ndarray, ref: np.ndarray):
    """Run ``step(state, meas, ref) -> (u, state_next, aux, status)`` over the inputs.

    The state is advanced only on status 0 (what the C API does: on a guard status it
    writes nothing). Returns ``(u (N, 4), state (N + 1, n_state), status (N,))``; ``u`` is
    NaN where the status is not 0.
    """
    n = meas.shape[0]
    x = np.asarray(x0, dtype=float).copy()
    U = np.full((n, step.size1_out(0)), np.nan)
    X = np.empty((n + 1, x.size))
    S = np.zeros(n, dtype=int)
    X[0] = x
    for k in range(n):
        u, xn, _aux, st = step(x, meas[k], ref[k])
        S[k] = int(float(st))
        if S[k] == 0:
            U[k] = np.asarray(u).ravel()
            x = np.asarray(xn).ravel()
        X[k + 1] = x
    return U, X, S


def record_vectors(design, scenario, *, n_samples: int | None = None, cache_dir=None, source: str = "") -> TestVectors:
    """Simulate ``design`` in ``scenario`` and record its controller's inputs and outputs.

    Parameters
    ----------
    design : Design
    scenario : Scenario
        The study's scenario (sensors included: the controller then sees noisy, delayed data).
    n_samples : int, optional
        Keep the first ``n_samples`` samples only (default: the whole run, up to a divergence).
    cache_dir : path, optional
        Build cache of the compiled rollout.
    source : str
        Stated in the vectors.

    Raises
    ------
    CodegenError
        The run diverged before its first sample, or ``n_samples`` is not positive.
    """
    loop = ClosedLoop.for_scenario(design, scenario)
    res = loop.run(scenario, cache_dir=cache_dir, design_name=design.name)
    n = res.valid_samples if res.diverged else res.n_steps
    n = min(n, res.n_steps)
    if n_samples is not None:
        if int(n_samples) < 1:
            raise CodegenError(f"expected a positive number of samples, got {n_samples}")
        n = min(n, int(n_samples))
    if n < 1:
        raise CodegenError(f"the run of {design.name} has no valid sample to record ({res.divergence_reason})")
    meas = np.ascontiguousarray(res.measurement[:n] if res.measurement is not None else res.x[:n, :N_MEAS], dtype=float)
    ref = np.ascontiguousarray(res.ref[:n], dtype=float)
    ctrl = design.controller
    u, state, status = replay(ctrl.step, ctrl.initial_state(), meas, ref)
    return TestVectors(design=design.name, sample_time=float(design.sample_time), meas=meas, ref=ref, u=u,
                       state=state, status=status, source=source or f"{design.name} in {scenario!r}"[:200])
