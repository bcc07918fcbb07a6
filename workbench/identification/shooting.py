"""The output-error problem of an identification, by multiple shooting, as compiled CasADi Functions.

The model is the workbench's own plant, :attr:`HeliModel.dynamics_parametric` (Eqs. 1-11, 38),
with no disturbance, integrated by the classical RK4 of the simulator over each sample with
the logged command held (``substeps`` RK4 steps per sample). Its output is the measured
rigid-body state, ``y_k = x_k[:12]`` (Assumption 2). The free parameters ``theta`` enter as
``p[free] = scale * xi`` (``xi`` of order 1, :func:`.parameters.parameter_scales`); the
others stay at the initial airframe's values.

Each log is cut into intervals of ``M`` samples. The state at the start of every interval (a
*node*) is a decision variable, and continuity (the end of interval i equals node i+1) is a
constraint: multiple shooting (Bock 1983), so a long log of a marginally stable helicopter
never has to be integrated in one piece from a wrong start. The cost of one interval is

    c_i = 1/2 sum_k (y_k - x_k[:12])^T W (y_k - x_k[:12]),     W = diag(1 / sigma_j^2)

and :func:`interval_function` returns, in one compiled pass over the interval, its end
state, the sensitivity ``S = d x_end / d (node, xi)``, the cost, its gradient and its
Gauss-Newton Hessian ``sum_k S_k[:12]^T W S_k[:12]``: everything the optimiser
(:mod:`.estimator`) and the Fisher information (:mod:`.uncertainty`) need.

Every number of the airframe is an input, so the compiled library depends only on which
parameters are free and on ``substeps``: it is built once and cached
(:mod:`workbench.simulation.build_cache`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..model.airframe import airframe_from_dict
from ..model.helicopter import PARAMETER_NAMES, HeliModel
from ..simulation.build_cache import compile_function
from .log import FlightLog
from .parameters import FreeParameter

__all__ = ["COMPILE_FLAGS", "NX", "NY", "DATA_ROWS", "OutputErrorModel", "Intervals", "cut_intervals"]

#: Plant states with flapping (the identification always models Eq. 38).
NX = 14
#: Measured outputs (the rigid-body state).
NY = 12
#: Rows of the per-sample data: u (4), y (12), the weights (12, zero on padding), h (1).
DATA_ROWS = 4 + NY + NY + 1
_NP = len(PARAMETER_NAMES)
#: Compiler flags of the identification's Functions: -O1 compiles the 45,000-instruction
#: per-sample pass in a third of the time of -O2, and -fno-math-errno lets the compiler
#: inline sin, cos and sqrt (measured: 10 s to compile, 22 us per sample, against 40 s and
#: 36 us with -O2 alone; benchmarks/bench_identify.py).
COMPILE_FLAGS = ("-O1", "-fno-math-errno")


@dataclass(frozen=True)
class Intervals:
    """The shooting intervals of a set of logs.

    ``data`` is ``DATA_ROWS x (n_intervals * M)``: the samples of interval i in columns
    ``i*M : (i+1)*M`` (a log's last interval is padded with zero weights). ``log_of[i]`` is the
    log of interval i, ``first[i]`` its first sample in that log, ``count[i]`` its real samples;
    ``starts`` lists the first interval of each log (a log's first node is its initial state,
    free and unconstrained).
    """

    M: int
    data: np.ndarray
    log_of: np.ndarray
    first: np.ndarray
    count: np.ndarray
    starts: tuple[int, ...]

    @property
    def n(self) -> int:
        return int(self.log_of.shape[0])

    def continuity_pairs(self) -> list[tuple[int, int]]:
        """(i, i+1) for every interval i followed by one of the same log."""
        return [(i, i + 1) for i in range(self.n - 1) if self.log_of[i + 1] == self.log_of[i]]


def cut_intervals(logs: list[FlightLog], weights: np.ndarray, M: int) -> Intervals:
    """Cut ``logs`` into intervals of ``M`` samples, with the output weights ``weights`` (12,)."""
    blocks, log_of, first, count, starts = [], [], [], [], []
    for j, log in enumerate(logs):
        starts.append(len(log_of))
        n = log.n_samples
        h = np.diff(log.t)
        h = np.append(h, h[-1])
        for k0 in range(0, n - 1, M):
            k1 = min(k0 + M, n)
            block = np.zeros((DATA_ROWS, M))
            m = k1 - k0
            block[0:4, :m] = log.u[k0:k1].T
            block[4:16, :m] = log.y[k0:k1].T
            block[16:28, :m] = weights[:, None]
            block[28, :] = h[k0] if m < M else 0.0
            block[28, :m] = h[k0:k1]
            blocks.append(block)
            log_of.append(j)
            first.append(k0)
            count.append(m)
    return Intervals(M, np.hstack(blocks), np.array(log_of), np.array(first), np.array(count), tuple(starts))


class OutputErrorModel:
    """The compiled pieces of the output-error problem for one set of free parameters.

    Parameters
    ----------
    free : tuple of FreeParameter
    M : int
        Samples per shooting interval.
    substeps : int
        RK4 steps per sample (1: the simulator's default plant step).
    compiled : bool
        Compile to C (default; :mod:`workbench.simulation.build_cache`) or evaluate in
        CasADi's virtual machine.
    """

    def __init__(self, free: tuple[FreeParameter, ...], M: int, *, substeps: int = 1, compiled: bool = True,
                 workers: int = 1):
        self.free = free
        self.M = int(M)
        self.substeps = int(substeps)
        self.compiled = compiled
        self.workers = max(1, int(workers))
        self.n_theta = len(free)
        self.nz = NX + self.n_theta

    # ------------------------------------------------------------------ symbols
    def _parameters(self, xi, p_fixed, scale):
        """The model's parameter vector: the fixed numbers, with ``scale * xi`` in the free places."""
        entries = [p_fixed[i] for i in range(_NP)]
        for j, f in enumerate(self.free):
            entries[f.index] = scale[j] * xi[j]
        return ca.vertcat(*entries)

    @cached_property
    def _plant(self) -> ca.Function:
        return _parametric_dynamics()

    @cached_property
    def step(self) -> ca.Function:
        """``step(x, u, h, p) -> x_next``: ``substeps`` RK4 steps of the plant with ``u`` held."""
        x, u, h, p = ca.SX.sym("x", NX), ca.SX.sym("u", 4), ca.SX.sym("h"), ca.SX.sym("p", _NP)
        f = self._plant
        zero = ca.DM.zeros(3)
        hs = h / self.substeps
        xn = x
        for _ in range(self.substeps):
            k1 = f(xn, u, zero, zero, p)
            k2 = f(xn + hs / 2 * k1, u, zero, zero, p)
            k3 = f(xn + hs / 2 * k2, u, zero, zero, p)
            k4 = f(xn + hs * k3, u, zero, zero, p)
            xn = xn + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("ident_step", [x, u, h, p], [xn], ["x", "u", "h", "p"], ["x_next"])

    @cached_property
    def _step_sensitivity(self) -> ca.Function:
        """``(x, xi, d, p_fixed, scale) -> (x_next, A = dx_next/dx, B = dx_next/dxi, r, w)``."""
        x, xi = ca.SX.sym("x", NX), ca.SX.sym("xi", self.n_theta)
        d, pf, sc = ca.SX.sym("d", DATA_ROWS), ca.SX.sym("p_fixed", _NP), ca.SX.sym("scale", self.n_theta)
        p = self._parameters(xi, pf, sc)
        xn = self.step(x, d[0:4], d[28], p)
        r = d[4:16] - x[:NY]
        return ca.Function("ident_step_sens", [x, xi, d, pf, sc],
                           [xn, ca.jacobian(xn, x), ca.jacobian(xn, xi), r, d[16:28]])

    # ------------------------------------------------------------------ interval passes
    @cached_property
    def interval_function(self) -> ca.Function:
        """``(node, xi, D, p_fixed, scale) -> (x_end, S_end, cost, grad, H)`` over one interval.

        ``D`` is ``DATA_ROWS x M``. ``S_end`` (14 x nz) is ``d x_end / d (node, xi)``; ``grad``
        (nz) and ``H`` (nz x nz, Gauss-Newton) are those of ``cost`` with respect to
        ``(node, xi)``. One sample is a single SX Function (the RK4 step, its Jacobians, the
        sensitivity update and the upper triangle of the Gauss-Newton update as scalar
        code: the compiler sees every structural zero), folded over the M samples.
        """
        nz, nth = self.nz, self.n_theta
        n_tri = nz * (nz + 1) // 2
        sizes = (NX, NX * nz, 1, nz, n_tri, nth, _NP, nth)
        acc = ca.SX.sym("acc", sum(sizes))
        d = ca.SX.sym("d", DATA_ROWS)
        x, S, c, g, Ht, xi, pf, sc = ca.vertsplit(acc, list(np.cumsum((0,) + sizes)))
        S = ca.reshape(S, NX, nz)
        p = self._parameters(xi, pf, sc)
        xn = self.step(x, d[0:4], d[28], p)
        A, B = ca.jacobian(xn, x), ca.jacobian(xn, xi)
        r, w = d[4:16] - x[:NY], d[16:28]
        Sy = S[:NY, :]
        wr = w * r
        WS = Sy * ca.repmat(w, 1, nz)
        rows, cols = ca.Sparsity.upper(nz).get_triplet()  # column-major, as the output below
        H_inc = ca.vertcat(*[ca.dot(Sy[:, int(a)], WS[:, int(b)]) for a, b in zip(rows, cols)])
        S_next = ca.horzcat(ca.mtimes(A, S[:, :NX]), ca.mtimes(A, S[:, NX:]) + B)
        acc_next = ca.vertcat(xn, ca.vec(S_next), c + 0.5 * ca.dot(r, wr), g - ca.mtimes(Sy.T, wr), Ht + H_inc,
                              xi, pf, sc)
        fold = ca.Function("ident_acc", [acc, d], [acc_next]).fold(self.M)
        node, xi0 = ca.MX.sym("node", NX), ca.MX.sym("xi", nth)
        D = ca.MX.sym("D", DATA_ROWS, self.M)
        pf0, sc0 = ca.MX.sym("p_fixed", _NP), ca.MX.sym("scale", nth)
        S0 = ca.horzcat(ca.DM.eye(NX), ca.DM.zeros(NX, nth))
        a0 = ca.vertcat(node, ca.vec(S0), 0, ca.DM.zeros(nz), ca.DM.zeros(n_tri), xi0, pf0, sc0)
        out = ca.vertsplit(fold(a0, D), list(np.cumsum((0,) + sizes)))
        upper = ca.MX(ca.Sparsity.upper(nz), out[4])  # column-major nonzeros of the upper triangle
        H = upper + ca.triu(upper, False).T
        fn = ca.Function(f"ident_interval_{nth}_{self.M}_{self.substeps}", [node, xi0, D, pf0, sc0],
                         [out[0], ca.reshape(out[1], NX, nz), out[2], out[3], ca.densify(H)],
                         ["node", "xi", "D", "p_fixed", "scale"], ["x_end", "S_end", "cost", "grad", "H"])
        return self._ready(fn)

    @cached_property
    def cost_function(self) -> ca.Function:
        """``(node, xi, D, p_fixed, scale) -> (x_end, cost)`` over one interval, no derivatives
        (the optimiser's trial points)."""
        nth = self.n_theta
        sizes = (NX, 1, nth, _NP, nth)
        acc, d = ca.SX.sym("acc", sum(sizes)), ca.SX.sym("d", DATA_ROWS)
        x, c, xi, pf, sc = ca.vertsplit(acc, list(np.cumsum((0,) + sizes)))
        xn = self.step(x, d[0:4], d[28], self._parameters(xi, pf, sc))
        r = d[4:16] - x[:NY]
        step = ca.Function("ident_cost_acc", [acc, d], [ca.vertcat(xn, c + 0.5 * ca.dot(r, d[16:28] * r), xi, pf, sc)])
        fold = step.fold(self.M)
        node, D = ca.MX.sym("node", NX), ca.MX.sym("D", DATA_ROWS, self.M)
        xi0, pf0, sc0 = ca.MX.sym("xi", nth), ca.MX.sym("p_fixed", _NP), ca.MX.sym("scale", nth)
        last = fold(ca.vertcat(node, 0, xi0, pf0, sc0), D)
        fn = ca.Function(f"ident_cost_{nth}_{self.M}_{self.substeps}", [node, xi0, D, pf0, sc0],
                         [last[:NX], last[NX]], ["node", "xi", "D", "p_fixed", "scale"], ["x_end", "cost"])
        return self._ready(fn)

    @cached_property
    def simulate_function(self) -> ca.Function:
        """``(x0, U (4 x M), H (1 x M), p) -> X (14 x M+1)``: the model's prediction from ``x0``."""
        x, d, p = ca.SX.sym("x", NX), ca.SX.sym("d", 5), ca.SX.sym("p", _NP)
        step = ca.Function("ident_sim_step", [x, d, p], [self.step(x, d[0:4], d[4], p)])
        return step.mapaccum("ident_sim", self.M, [0], [0])

    def _ready(self, fn: ca.Function) -> ca.Function:
        fn = compile_function(fn, flags=COMPILE_FLAGS).function if self.compiled else fn
        return fn

    # ------------------------------------------------------------------ mapped over intervals
    def mapped(self, which: str, n: int) -> ca.Function:
        """``which`` (``"interval"`` or ``"cost"``) mapped over ``n`` intervals (threads: ``workers``)."""
        key = (which, n)
        cache = self.__dict__.setdefault("_maps", {})
        if key not in cache:
            fn = self.interval_function if which == "interval" else self.cost_function
            par = "thread" if self.workers > 1 else "serial"
            cache[key] = fn.map(n, par, self.workers) if par == "thread" else fn.map(n)
        return cache[key]


def _parametric_dynamics() -> ca.Function:
    """The model's ``dynamics_parametric`` (any airframe: its numbers are the input ``p``)."""
    return HeliModel(airframe_from_dict(_STRUCTURE_AIRFRAME, source="<structure>"), flapping=True).dynamics_parametric


#: An airframe whose numbers are never used (``dynamics_parametric`` takes them as ``p``):
#: it only fixes the model's structure, flapping included.
_STRUCTURE_AIRFRAME = {
    "name": "structure", "mass": 1.0, "gravity": 9.8,
    "inertia": {"Jxx": 1.0, "Jyy": 1.0, "Jzz": 1.0, "Jxz": 0.0},
    "thrust": {"Z_w": -1.0, "Z_col": -1.0},
    "rotor": {"omega_coefficient": [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
              "control_matrix": [[0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]},
    "flapping": {"tau_f": 0.1},
}
