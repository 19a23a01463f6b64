"""Per-step KKT IOC (Englert et al. 2017): a free weight vector theta_i (q,) for every step index i.

theta_i is shared by all demonstrations at step index i (they must share one time grid). With nu_d
projected out by the KKT structure (iocbench.kkt), this is the bounded least squares over
z = [theta_0; ...; theta_{N-1}] (free weights only, the normalised one fixed) and lambda >= 0:

    min  ||A z + C lambda - b||^2 + s * sum_i ||theta_{i+1} - theta_i||^2,
    s = smooth * trace(A^T A) / p   (p = number of free weights in z),

so ``smooth`` is dimensionless: the smoothing relative to the mean squared column norm of A.
``nonneg`` adds theta >= 0. Unidentifiable entries are not estimated (without smoothing): the
state weights at step 0 (their features depend on the fixed x_0 only) and the weights whose column
of A lies in the span of the active-constraint Jacobians (e.g. the weight of an input that sits on
its bound at that step in every demo, which the multiplier absorbs). They copy the nearest
identifiable step of the same weight.

Extension: linear interpolation between training instants, the end values held outside them.
"""

from __future__ import annotations

import time

import numpy as np

from iocbench.data import step_times
from iocbench.identifiability import without_multipliers
from iocbench.lstsq import bounded_lstsq
from iocbench.method import Method, check_bool


def fill_unidentified(theta: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Copy, per weight (column), each unknown row from the nearest known row; theta, known (N, q)."""
    theta = theta.copy()
    idx = np.arange(theta.shape[0])
    for j in range(theta.shape[1]):
        k = idx[known[:, j]]
        if k.size and k.size < idx.size:
            nearest = k[np.abs(idx[:, None] - k[None, :]).argmin(axis=1)]
            theta[:, j] = theta[nearest, j]
    return theta


def identifiable(A: np.ndarray, Ap: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Columns of A that keep a share (> rtol of their norm) in Ap = without_multipliers(A); the
    others (a feature of the fixed x_0, or the weight of an input on its bound at that step in
    every demo, which the multiplier absorbs) are not determined by the data."""
    full, perp = np.linalg.norm(A, axis=0), np.linalg.norm(Ap, axis=0)
    return (full > 0) & (perp > rtol * full)


def rank_deficit(Ap: np.ndarray, rtol: float = 1e-10) -> int:
    """Number of columns of Ap (identifiable ones) minus its numerical rank."""
    if Ap.shape[1] == 0:
        return 0
    sv = np.linalg.svd(Ap, compute_uv=False)
    return int(Ap.shape[1] - np.sum(sv > rtol * sv[0])) if sv[0] > 0 else Ap.shape[1]


class PerStepKKT(Method):
    """Free weights per step index, optionally smoothed (Englert et al. 2017)."""

    name = "per-step-kkt"
    label, color, marker = "per-step KKT", "tab:green", "^"
    parameters = {"smooth": 0.0, "nonneg": True}
    extension = "linear interpolation between the training instants; the first/last values are held before/after them"
    invalid_parameters = [{"smooth": -1.0}, {"smooth": "much"}, {"nonneg": "no"}]

    def _validate(self, p: dict) -> None:
        s = p["smooth"]
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not np.isfinite(s) or s < 0:
            raise ValueError(f"method {self.name!r}: parameter smooth={s!r} must be a finite number >= 0")
        check_bool(p, "nonneg", self.name)

    def skip(self, problem):
        try:
            step_times(problem.train)
        except ValueError as exc:
            return True, str(exc)
        return False, ""

    def fit(self, problem) -> PerStepKKT:
        start = time.perf_counter()
        t_steps = step_times(problem.train)
        kkt, q, j0, v = problem.kkt, problem.system.q, problem.norm_index, problem.normalization.value
        D, N, Nm = kkt.D, kkt.N, kkt.Nm
        free = np.array([j for j in range(q) if j != j0])
        offset = np.zeros((D, N, q))
        offset[:, :, j0] = v
        _, b, C = kkt.linear_system(np.zeros((D, N, q, 0)), offset)
        # linear_system with the identity basis over (step, free weight), formed by slicing
        A = kkt.Mp[:, :, :, free].reshape(D * Nm, N * free.size)
        Ap = without_multipliers(A, kkt.Gp)
        known = identifiable(A, Ap)
        p = A.shape[1]
        s = float(self.params["smooth"]) * float(np.sum(A * A)) / p
        rows = [np.hstack([A, C])]
        rhs = [b]
        if s > 0 and N > 1:
            Dm = np.zeros(((N - 1) * free.size, p + C.shape[1]))
            r = np.arange((N - 1) * free.size)
            Dm[r, r] = -np.sqrt(s)
            Dm[r, r + free.size] = np.sqrt(s)
            rows.append(Dm)
            rhs.append(np.zeros(Dm.shape[0]))
        bounded = np.r_[np.full(p, bool(self.params["nonneg"])), np.ones(C.shape[1], bool)]
        use = np.r_[known | (s > 0), np.ones(C.shape[1], bool)]
        sol = np.zeros(use.size)
        sol[use], obj = bounded_lstsq(np.vstack(rows)[:, use], np.concatenate(rhs), bounded[use])
        theta = np.full((N, q), v, dtype=float)
        theta[:, free] = sol[:p].reshape(N, free.size)
        known_full = np.ones((N, q), bool)
        known_full[:, free] = known.reshape(N, free.size) | (s > 0)
        self.t_steps_ = t_steps
        self.theta_steps_ = fill_unidentified(theta, known_full)
        return self._finish(
            problem,
            start,
            objective=obj,
            smoothing_weight=s,
            unidentified=int((~known_full).sum()),
            n_active=int(C.shape[1]),
            rank_deficit=rank_deficit(Ap[:, known]) if s == 0 else None,
        )

    def theta(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.stack(
            [np.interp(t, self.t_steps_, self.theta_steps_[:, j]) for j in range(self.theta_steps_.shape[1])], axis=1
        )

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """The model as a linear basis at the training instants t (D, N): one free weight vector per
        step index (coefficient names ``weight@step``); for :mod:`iocbench.identifiability`."""
        D, N = np.asarray(t).shape
        free = [j for j in range(q) if j != norm_index]
        basis = np.zeros((D, N, q, N * len(free)))
        for k in range(N):
            basis[:, k, free, k * len(free) + np.arange(len(free))] = 1.0
        offset = np.zeros((D, N, q))
        offset[:, :, norm_index] = value
        return basis, offset, [f"{weight_names[j]}@{k}" for k in range(N) for j in free]

    def get_state(self) -> dict:
        return {"t_steps": self.t_steps_.tolist(), "theta_steps": self.theta_steps_.tolist()}

    def set_state(self, state: dict) -> None:
        self.t_steps_ = np.asarray(state["t_steps"], dtype=float)
        self.theta_steps_ = np.asarray(state["theta_steps"], dtype=float)
