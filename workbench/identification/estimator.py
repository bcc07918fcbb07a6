"""The output-error fit: multiple shooting solved by IPOPT with a Gauss-Newton Hessian.

The decision vector is ``z = [node_0, ..., node_{n-1}, xi]``: the plant state at the start
of every shooting interval (:mod:`.shooting`) and the scaled free parameters. IPOPT (which
ships with CasADi) minimises

    f(z) = (1 / n_r) sum_i c_i(node_i, xi)          subject to  x_end_i(node_i, xi) = node_{i+1}

(``n_r`` the number of weighted residuals, so ``f`` is of order one at the optimum) for
every pair of consecutive intervals of a log. Its derivatives come from one compiled pass
per interval (:attr:`.shooting.OutputErrorModel.interval_function`): the exact gradient and
constraint Jacobian, and for the Hessian of the Lagrangian the Gauss-Newton matrix
``sum_k S_k^T W S_k`` (the constraints' curvature is left out: the constrained Gauss-Newton
method of Bock, exact at a zero residual and quadratically convergent near one). The
interval passes of one point are computed once and shared by the gradient, Jacobian and
Hessian callbacks; trial points of IPOPT's line search use the cheaper pass without
derivatives.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..errors import IdentificationError
from .shooting import NX, Intervals, OutputErrorModel

__all__ = ["ShootingFit", "fit_output_error"]

_SUCCESS = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


@dataclass(frozen=True)
class ShootingFit:
    """The optimum of one output-error fit.

    Attributes
    ----------
    xi : ndarray (n_theta,)
        Scaled free parameters (``theta = scale * xi``).
    nodes : ndarray (n, 14)
        The shooting nodes.
    cost : float
        ``sum_i c_i`` (unscaled: half the weighted sum of squared residuals).
    S_end : ndarray (n, 14, nz), H : ndarray (n, nz, nz)
        Interval sensitivities and Gauss-Newton blocks at the optimum (the Fisher information,
        :mod:`.uncertainty`).
    iterations : int
    status : str
        IPOPT's return status.
    max_defect : float
        Largest continuity violation at the optimum.
    seconds : float
    """

    xi: np.ndarray
    nodes: np.ndarray
    cost: float
    S_end: np.ndarray
    H: np.ndarray
    iterations: int
    status: str
    max_defect: float
    seconds: float


class _Problem:
    """Callbacks' arithmetic: the shared interval passes and their assembly into IPOPT's pieces."""

    def __init__(self, model: OutputErrorModel, iv: Intervals, p_fixed: np.ndarray, scale: np.ndarray):
        self.model, self.iv, self.pf, self.scale = model, iv, p_fixed, scale
        self.n, self.nth, self.nz = iv.n, model.n_theta, model.nz
        self.nvar = NX * self.n + self.nth
        self.pairs = iv.continuity_pairs()
        self.ng = NX * len(self.pairs)
        self.n_res = max(1.0, float(np.count_nonzero(iv.data[16:28])))
        self._full = self.model.mapped("interval", self.n)
        self._cheap = self.model.mapped("cost", self.n)
        self._key = None
        self._jac_sp, self._jac_map = self._jacobian_pattern()
        self._hess_sp, self._hess_map = self._hessian_pattern()

    # -------------------------------------------------------------- evaluations
    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return z[: NX * self.n].reshape(self.n, NX), z[NX * self.n :]

    def cheap(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        nodes, xi = self.split(z)
        x_end, cost = self._cheap(nodes.T, xi, self.iv.data, self.pf, self.scale)
        return float(np.array(cost).sum()), np.array(x_end).T

    def full(self, z: np.ndarray):
        key = z.tobytes()
        if key != self._key:
            nodes, xi = self.split(z)
            out = self._full(nodes.T, xi, self.iv.data, self.pf, self.scale)
            n, nz = self.n, self.nz
            x_end = np.array(out[0]).T
            S = np.array(out[1]).reshape(NX, n, nz).transpose(1, 0, 2)
            cost = float(np.sum(np.array(out[2])))
            grad = np.array(out[3]).T
            H = np.array(out[4]).reshape(nz, n, nz).transpose(1, 0, 2)
            self._key, self._val = key, (x_end, S, cost, grad, H)
        return self._val

    def defects(self, nodes: np.ndarray, x_end: np.ndarray) -> np.ndarray:
        return np.concatenate([x_end[i] - nodes[j] for i, j in self.pairs]) if self.pairs else np.zeros(0)

    # -------------------------------------------------------------- patterns
    def _jacobian_pattern(self):
        rows, cols = [], []
        for r, (i, j) in enumerate(self.pairs):
            base = NX * r
            for a in range(NX):
                rows += [base + a] * (NX + self.nth + 1)
                cols += [NX * i + b for b in range(NX)] + [NX * self.n + b for b in range(self.nth)] + [NX * j + a]
        return self._pattern(self.ng, self.nvar, rows, cols)

    def _hessian_pattern(self):
        rows, cols = [], []
        xi0 = NX * self.n
        for i in range(self.n):
            for a in range(NX):
                for b in range(a, NX):
                    rows.append(NX * i + a)
                    cols.append(NX * i + b)
                for b in range(self.nth):
                    rows.append(NX * i + a)
                    cols.append(xi0 + b)
        for a in range(self.nth):
            for b in range(a, self.nth):
                rows.append(xi0 + a)
                cols.append(xi0 + b)
        return self._pattern(self.nvar, self.nvar, rows, cols)

    @staticmethod
    def _pattern(nr, nc, rows, cols):
        """A CasADi sparsity of the listed (rows, cols), and for each of its column-major
        nonzeros the index of its value in that list."""
        rows, cols = np.asarray(rows), np.asarray(cols)
        spm = sp.csc_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)), shape=(nr, nc))
        spm.sort_indices()
        sparsity = ca.Sparsity(nr, nc, spm.indptr.tolist(), spm.indices.tolist())
        return sparsity, spm.data.astype(int) - 1  # nonzero k holds listed value order[k]

    def jacobian_values(self, z: np.ndarray) -> np.ndarray:
        _, S, _, _, _ = self.full(z)
        vals = []
        for i, _j in self.pairs:
            for a in range(NX):
                vals.append(np.concatenate([S[i, a, :NX], S[i, a, NX:], [-1.0]]))
        data = np.concatenate(vals) if vals else np.zeros(0)
        return data[self._jac_map] if len(data) else data

    def hessian_values(self, z: np.ndarray, lam_f: float) -> np.ndarray:
        _, _, _, _, H = self.full(z)
        blocks = []
        for i in range(self.n):
            Hi = H[i]
            for a in range(NX):
                blocks.append(Hi[a, a:NX])
                blocks.append(Hi[a, NX:])
        Hxi = H[:, NX:, NX:].sum(axis=0)
        for a in range(self.nth):
            blocks.append(Hxi[a, a:])
        return (lam_f / self.n_res) * np.concatenate(blocks)[self._hess_map]

    def gradient(self, z: np.ndarray) -> np.ndarray:
        _, _, _, grad, _ = self.full(z)
        return np.concatenate([grad[:, :NX].ravel(), grad[:, NX:].sum(axis=0)]) / self.n_res


class _Callback(ca.Callback):
    """A CasADi Function evaluated in Python (IPOPT's callbacks), with given output sparsities."""

    def __init__(self, name, n_in_sizes, out_sparsities, fn, jacobian=None):
        ca.Callback.__init__(self)
        self._sizes, self._outs, self._fn, self._jac = n_in_sizes, out_sparsities, fn, jacobian
        self.construct(name, {})

    def get_n_in(self):
        return len(self._sizes)

    def get_n_out(self):
        return len(self._outs)

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(*self._sizes[i])

    def get_sparsity_out(self, i):
        return self._outs[i]

    def eval(self, arg):
        return self._fn(*[np.array(a, dtype=float) for a in arg])

    def has_jacobian(self):
        return self._jac is not None

    def get_jacobian(self, name, inames, onames, opts):
        fn, outs = self._jac
        sizes = list(self._sizes) + [(s.size1(), s.size2()) for s in self._outs]
        self._jac_cb = _Callback(name, sizes, outs, fn)
        return self._jac_cb


def fit_output_error(model: OutputErrorModel, iv: Intervals, p_fixed: np.ndarray, scale: np.ndarray,
                     nodes0: np.ndarray, xi0: np.ndarray, *, max_iter: int = 100, tol: float = 1e-9,
                     print_level: int | None = None, lower: np.ndarray | None = None) -> ShootingFit:
    """Solve the multiple-shooting output-error problem from ``(nodes0, xi0)``; ``lower``
    bounds the scaled parameters from below (IPOPT keeps them strictly inside).

    Raises
    ------
    IdentificationError
        If IPOPT stops without a solution (its status in the message), or the continuity
        defects at its answer exceed 1e-6 of the state's scale.
    """
    t0 = time.perf_counter()
    if print_level is None:
        print_level = int(os.environ.get("WORKBENCH_IPOPT_PRINT", "0") or 0)
    pb = _Problem(model, iv, p_fixed, scale)
    nv, ng = pb.nvar, pb.ng
    dense = ca.Sparsity.dense

    def fg(z):
        cost, x_end = pb.cheap(z.ravel())
        nodes, _ = pb.split(z.ravel())
        return [ca.DM(cost / pb.n_res), ca.DM(pb.defects(nodes, x_end))]

    def grad_f(z, _p):
        z = z.ravel()
        x_end, _, cost, _, _ = pb.full(z)
        return [ca.DM(cost / pb.n_res), ca.DM(pb.gradient(z))]

    def jac_g(z, _p):
        z = z.ravel()
        x_end, _, _, _, _ = pb.full(z)
        nodes, _ = pb.split(z)
        return [ca.DM(pb.defects(nodes, x_end)), ca.DM(pb._jac_sp, pb.jacobian_values(z))]

    def hess(z, _p, lam_f, _lam_g):
        return [ca.DM(pb._hess_sp, pb.hessian_values(z.ravel(), float(np.asarray(lam_f).item())))]

    def jac_fg(z, _f, _g):
        z = z.ravel()
        return [ca.DM(pb.gradient(z)).T, ca.DM(pb._jac_sp, pb.jacobian_values(z))]

    fg_cb = _Callback("ident_fg", [(nv, 1)], [dense(1, 1), dense(ng, 1)], fg,
                      jacobian=(jac_fg, [dense(1, nv), pb._jac_sp]))
    keep = [
        fg_cb,
        _Callback("ident_grad_f", [(nv, 1), (0, 1)], [dense(1, 1), dense(nv, 1)], grad_f),
        _Callback("ident_jac_g", [(nv, 1), (0, 1)], [dense(ng, 1), pb._jac_sp], jac_g),
        _Callback("ident_hess", [(nv, 1), (0, 1), (1, 1), (ng, 1)], [pb._hess_sp], hess),
    ]
    z = ca.MX.sym("z", nv)
    f_expr, g_expr = keep[0](z)
    p = ca.MX.sym("p", 0)
    names = {"grad_f": (["x", "p"], ["f", "grad_f_x"]), "jac_g": (["x", "p"], ["g", "jac_g_x"]),
             "hess_lag": (["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}
    wrapped = {}
    for key, cb in zip(("grad_f", "jac_g", "hess_lag"), keep[1:]):
        ins = [ca.MX.sym(n, cb.get_sparsity_in(k)) for k, n in enumerate(names[key][0])]
        out = cb(*ins)
        wrapped[key] = ca.Function(f"ident_{key}", ins, list(out) if isinstance(out, (list, tuple)) else [out],
                                   *names[key])
    opts = {"print_time": 0, "show_eval_warnings": print_level > 0, "ipopt.print_level": print_level, "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter,
            "ipopt.tol": tol, "ipopt.acceptable_tol": 1e4 * tol, "ipopt.acceptable_iter": 2,
            "ipopt.mu_strategy": "adaptive",
            **wrapped}
    solver = ca.nlpsol("ident_ipopt", "ipopt", {"x": z, "p": p, "f": f_expr, "g": g_expr}, opts)
    z0 = np.concatenate([nodes0.ravel(), xi0])
    lbx = np.full(nv, -np.inf)
    if lower is not None:
        lbx[NX * pb.n :] = lower
    sol = solver(x0=z0, lbg=0.0, ubg=0.0, lbx=lbx)
    stats = solver.stats()
    status = str(stats.get("return_status"))
    zs = np.array(sol["x"]).ravel()
    if status not in _SUCCESS:
        raise IdentificationError(f"IPOPT stopped without a solution ({status}, {stats.get('iter_count')} "
                                  "iterations): the initial airframe may be too far from the data, the data may not "
                                  "excite the free parameters, or the model cannot explain them (a large model error "
                                  "or wind: fit shorter logs, docs/identification.md#limits)")
    x_end, S, cost, _, H = pb.full(zs)
    nodes, xi = pb.split(zs)
    defect = pb.defects(nodes, x_end)
    max_defect = float(np.max(np.abs(defect))) if defect.size else 0.0
    state_scale = max(1.0, float(np.max(np.abs(nodes))))
    if max_defect > 1e-6 * state_scale:
        raise IdentificationError(f"the fit's shooting intervals do not join (largest defect {max_defect:.3g}): "
                                  "not a solution")
    del keep
    return ShootingFit(xi=xi.copy(), nodes=nodes.copy(), cost=cost, S_end=S, H=H,
                       iterations=int(stats.get("iter_count", 0)), status=status, max_defect=max_defect,
                       seconds=time.perf_counter() - t0)
