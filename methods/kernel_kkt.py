"""Time-kernel inverse KKT: the suite's own method (registry name ``kernel-kkt``, kept for the studies and
stored results that name it).

It borrows the construction of Englert, Vien, Toussaint, "Inverse KKT: learning cost functions of
manipulation tasks from demonstrations", IJRR 2017: the inverse-KKT loss (the squared norm of the
Lagrangian's gradient at the demonstrations, minimised over the weights and the multipliers) with the
cost given by a kernel expansion and the RKHS norm as regulariser (their non-parametric variant: a
kernel ridge regression of the KKT residual). Their kernel is over the state / features (the cost is a
non-parametric function of where the system is); this method's kernel is over *time* instead (the
weights are a non-parametric function of when), which is not theirs: it models time-varying weights on
the features of the system. With a bandwidth under one step and no regularisation it is per-step KKT
(the selection-edge check of ``iocbench.report.claims.grids`` flags that choice as degenerate). For
every weight j except the normalised one,

    Theta_j(t) = c_j + sum_c alpha_{j,c} k(t, t_c),   k(t, t') = exp(-(t - t')^2 / (2 h^2)),

with centres t_c the training step times (the representer theorem's points), and

    min_{c, alpha, lambda >= 0}  ||A z + C lambda - b||^2 + s * sum_j alpha_j^T K alpha_j,
    s = reg * trace(A^T A) / p,   K_{cc'} = k(t_c, t_c'),

A z + C lambda - b the projected KKT residual of iocbench.core.kkt (``linear_system`` with this basis;
terminal multiplier projected out, active-constraint multipliers lambda >= 0), z = (c, alpha), p its
size. Choices the paper leaves open, made here: the unpenalised constant c_j (so strong regularisation
tends to spIOC's constant weights rather than to zero); the bandwidth as a share of the training span,
h = bandwidth * (t_N-1 - t_0); ``reg`` relative to the mean squared column norm of A (dimensionless);
Theta >= 0 (``nonneg``) imposed at the centres as linear inequalities (Lawson-Hanson,
iocbench.core.lstsq.inequality_lstsq) when the unconstrained solution breaks it; bandwidth and reg selected
on the validation demos from ``bandwidth_grid`` x ``reg_grid`` (``None``: select; smallest validation
error, paper eq. (9); ties: the first in grid order; a candidate whose constrained least squares has no
solution is recorded as failed and skipped). The default grids reach the models' limits: a
bandwidth of 0.01 of the span is under one step for N <= 100 (a per-step model), 1.0 a trend over the
whole span; reg 0 is no smoothing, 1 pulls towards the constant weights (the narrower grids
{0.05..0.4} x {1e-6..1e-2} had the choice on an edge in 70-100 % of the paper studies' cells).

Extension: the kernel expansion is evaluated at t clipped to the training span (the end values are
held outside it, instead of the expansion's decay to the constant c).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cholesky

from iocbench.core.data import step_times
from iocbench.core.lstsq import bounded_lstsq, inequality_lstsq, triangular_reduce
from iocbench.method import Method
from iocbench.params import Param


def rbf(t: np.ndarray, centres: np.ndarray, h: float) -> np.ndarray:
    """k(t, centres) (len(t), len(centres)) of the Gaussian kernel with bandwidth h [s]."""
    d = np.asarray(t, float).reshape(-1, 1) - np.asarray(centres, float).reshape(1, -1)
    return np.exp(-0.5 * (d / h) ** 2)


def features(t, centres, h: float) -> np.ndarray:
    """[1, k(t, t_1), ..., k(t, t_C)] (len(t), 1 + C): the coefficients of (c_j, alpha_j)."""
    return np.hstack([np.ones((np.asarray(t).size, 1)), rbf(t, centres, h)])


def kernel_basis(t: np.ndarray, centres, h: float, q: int, norm_index: int, value: float):
    """basis (D, N, q, (q-1)(1+C)) and offset (D, N, q) of the model at stage times t (D, N)."""
    D, N = t.shape
    F = features(t.ravel(), centres, h).reshape(D, N, -1)
    k = F.shape[2]
    free = [j for j in range(q) if j != norm_index]
    basis = np.zeros((D, N, q, len(free) * k))
    for i, j in enumerate(free):
        basis[:, :, j, i * k : (i + 1) * k] = F
    offset = np.zeros((D, N, q))
    offset[:, :, norm_index] = value
    return basis, offset


def solve(A, b, C, K, reg: float, G: np.ndarray | None):
    """min ||A z + C lambda - b||^2 + s sum_j alpha_j^T K alpha_j (s = reg trace(A^T A)/p), lambda >= 0,
    and G z >= 0 when G is given; z = (c_j, alpha_j) per free weight. Returns z."""
    p, k = A.shape[1], K.shape[0] + 1
    s = reg * float(np.sum(A * A)) / max(p, 1)
    L = cholesky(K + 1e-10 * np.trace(K) / K.shape[0] * np.eye(K.shape[0]), lower=False)  # K = L^T L
    pen = np.zeros((p, p))
    for i in range(p // k):
        pen[i * k + 1 : (i + 1) * k, i * k + 1 : (i + 1) * k] = np.sqrt(s) * L
    na = C.shape[1]
    K_all = np.vstack([np.hstack([A, C]), np.hstack([pen, np.zeros((p, na))])])
    rhs = np.r_[b, np.zeros(p)]
    lam_rows = np.hstack([np.zeros((na, p)), np.eye(na)])
    rows = lam_rows if G is None else np.vstack([np.hstack([G, np.zeros((G.shape[0], na))]), lam_rows])
    if rows.shape[0] == 0:
        return np.linalg.lstsq(K_all, rhs, rcond=None)[0][:p]
    red = triangular_reduce(K_all, rhs)
    out = inequality_lstsq(*red, rows) if red is not None else None
    if out is not None:
        return out[0][:p]
    if G is None:  # only lambda >= 0: a bounded least squares
        return bounded_lstsq(K_all, rhs, np.r_[np.zeros(p, bool), np.ones(na, bool)])[0][:p]
    raise ValueError("kernel-kkt: the inequality-constrained least squares failed (rank-deficient rows)")


class KernelKKT(Method):
    """Inverse KKT with a Gaussian kernel over time (the suite's own, after Englert et al.'s kernel form)."""

    name = "kernel-kkt"
    label, color, marker = "time-kernel KKT", "tab:olive", "v"
    parameters = {
        "bandwidth": Param(
            None, "float", low=0, low_open=True, optional=True, unit="share of the training span", doc="kernel width"
        ),
        "bandwidth_grid": Param(
            [0.01, 0.03, 0.1, 0.3, 1.0], "float_list", low=0, low_open=True, unit="1", doc="candidates of bandwidth"
        ),
        "reg": Param(None, "float", low=0, optional=True, unit="1", doc="RKHS-norm weight relative to the residual"),
        "reg_grid": Param([0.0, 1e-6, 1e-4, 1e-2, 1.0], "float_list", low=0, unit="1", doc="candidates of reg"),
        "nonneg": Param(True, "bool", doc="keep every weight >= 0 at the training instants"),
    }
    extension = "the kernel expansion at t clipped to the training span: the end values are held outside it"

    def _grid(self) -> list[tuple[float, float]]:
        p = self.params
        hs = [p["bandwidth"]] if p["bandwidth"] is not None else p["bandwidth_grid"]
        rs = [p["reg"]] if p["reg"] is not None else p["reg_grid"]
        return [(float(h), float(r)) for h in hs for r in rs]

    def skip(self, problem):
        try:
            t = step_times(problem.train)
        except ValueError as exc:
            return True, str(exc)
        if t.size < 2:
            return True, "a kernel over time needs at least 2 steps"
        if len(self._grid()) > 1 and problem.val is None:
            return True, "selecting the bandwidth / regularisation needs validation demonstrations"
        return False, ""

    def fit(self, problem) -> KernelKKT:
        skip, reason = self.skip(problem)
        if skip:
            raise ValueError(f"method {self.name!r}: {reason}")
        kkt, q = problem.kkt, problem.system.q
        j0, v = problem.norm_index, problem.normalization.value
        centres = step_times(problem.train)
        span = float(centres[-1] - centres[0])
        grid = self._grid()
        best, table, built = None, [], {}
        for hr, reg in grid:
            h = hr * span
            if hr not in built:
                basis, offset = kernel_basis(kkt.t, centres, h, q, j0, v)
                A, b, C = kkt.linear_system(basis, offset)
                built = {hr: (A, b, C)}
            A, b, C = built[hr]
            try:
                model = self._candidate(A, b, C, centres, h, reg, q, j0, v)
            except ValueError as exc:  # this (bandwidth, reg) has no solution: the others may
                if len(grid) == 1:
                    raise
                table.append({"bandwidth": hr, "reg": reg, "val_error": None, "failed": str(exc)})
                continue
            e = problem.validation_error(lambda t, m=model: self._eval(m, t)) if len(grid) > 1 else float("nan")
            table.append({"bandwidth": hr, "reg": reg, "val_error": None if np.isnan(e) else float(e)})
            if best is None or e < best[0]:
                best = (e, hr, reg, model)
        if best is None:
            why = table[-1]["failed"]
            raise ValueError(f"method {self.name!r}: no (bandwidth, reg) candidate could be solved: {why}")
        e, hr, reg, model = best
        self.centres_, self.h_, self.coef_ = model["centres"], model["h"], model["coef"]
        self.norm_index_, self.value_ = j0, v
        self.bandwidth_, self.reg_, self.selection_ = hr, reg, table
        self.diagnostics_ = dict(
            iterations=len(table),
            bandwidth=hr,
            bandwidth_s=model["h"],
            reg=reg,
            val_error=None if np.isnan(e) else float(e),
            n_centres=int(centres.size),
        )
        return self

    def _candidate(self, A, b, C, centres, h: float, reg: float, q: int, j0: int, v: float) -> dict:
        """The model of one (bandwidth h [s], reg) candidate; ValueError when its least squares fails."""
        K = rbf(centres, centres, h)
        z = solve(A, b, C, K, reg, None)
        model = {"centres": centres, "h": h, "coef": z.reshape(q - 1, -1), "norm_index": j0, "value": v}
        if self.params["nonneg"] and np.any(self._eval(model, centres) < 0):
            G = np.kron(np.eye(q - 1), features(centres, centres, h))
            model["coef"] = solve(A, b, C, K, reg, G).reshape(q - 1, -1)
        return model

    @staticmethod
    def _eval(model: dict, t) -> np.ndarray:
        c = model["centres"]
        t = np.clip(np.asarray(t, dtype=float).reshape(-1), c[0], c[-1])
        free = features(t, c, model["h"]) @ np.asarray(model["coef"]).T  # (len(t), q-1)
        return np.insert(free, model["norm_index"], model["value"], axis=1)

    def theta(self, t) -> np.ndarray:
        m = {
            "centres": self.centres_,
            "h": self.h_,
            "coef": self.coef_,
            "norm_index": self.norm_index_,
            "value": self.value_,
        }
        return self._eval(m, t)

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """The model at the training instants t (D, N): per free weight its constant and one coefficient
        per kernel centre (names ``weight:c`` and ``weight:kK``); for :mod:`iocbench.core.identifiability`."""
        c = np.asarray(model["centres"], float)
        t = np.clip(np.asarray(t, dtype=float), c[0], c[-1])
        basis, offset = kernel_basis(t, c, float(model["h"]), q, norm_index, value)
        names = [
            f"{weight_names[j]}:{k}"
            for j in range(q)
            if j != norm_index
            for k in ["c"] + [f"k{i}" for i in range(c.size)]
        ]
        return basis, offset, names

    @classmethod
    def selection(cls, model: dict) -> dict | None:
        grid = sorted({r["bandwidth"] for r in model.get("selection") or []})
        return {"param": "bandwidth", "value": model["bandwidth"], "grid": grid} if len(grid) > 1 else None

    def get_state(self) -> dict:
        return {
            "centres": self.centres_.tolist(),
            "h": self.h_,
            "coef": self.coef_.tolist(),
            "norm_index": self.norm_index_,
            "value": self.value_,
            "bandwidth": self.bandwidth_,
            "reg": self.reg_,
            "selection": self.selection_,
        }

    def set_state(self, state: dict) -> None:
        self.centres_ = np.asarray(state["centres"], float)
        self.h_ = float(state["h"])
        self.coef_ = np.asarray(state["coef"], float)
        self.norm_index_, self.value_ = int(state["norm_index"]), float(state["value"])
        self.bandwidth_, self.reg_ = state.get("bandwidth"), state.get("reg")
        self.selection_ = list(state.get("selection", []))
