"""The ``maxent-ioc`` method: continuous maximum-entropy IOC with the Laplace approximation."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from iocbench.core import trig
from iocbench.core.lstsq import bounded_lstsq
from iocbench.core.threads import limit_blas
from iocbench.core.uncertainty import band, failed, record, residual_variance
from iocbench.method import Method
from iocbench.methods.spioc import SpIOC
from iocbench.params import Param

from .laplace import LaplaceTerms, laplace_terms, nll, psi, terms_at, whitened_rows

MODELS = ("constant", "trig")
REJECT = 1e30  # Psi / Psi(start) returned where some H_d is not positive definite
REWEIGHT = 5  # reweighting steps before the likelihood's minimisation
INITS = ("spioc", "uniform")


class MaxEntIOC(Method):
    """Maximum-entropy IOC for continuous systems (Levine and Koltun, "Continuous inverse optimal control
    with locally optimal examples", ICML 2012): the weights maximise the Laplace-approximated likelihood
    of the demonstrations, P(U) ~ exp(-beta J(U)) expanded to second order around each recorded U
    (``laplace.py``: the paper's log-likelihood 1/2 g^T H^{-1} g + 1/2 log|-H| - (k/2) log 2 pi of
    the reward -beta J, g and H its gradient and Hessian w.r.t. the inputs with the dynamics
    linearised, on the inputs that join the recorded endpoints). Only local optimality of each
    demonstration is assumed: a suboptimal (noisy-rational) demonstrator, whose inputs scatter around
    the optimum with covariance (beta H)^{-1}, is the model itself, and beta measures its scatter.

    Choices the paper leaves open, stated:
    - normalisation: the suite's (one weight fixed at its value); the overall scale beta (the
      temperature, the norm the normalisation removes) is profiled out in closed form,
      beta* = K / sum_d g_d^T H_d^{-1} g_d, so the fit minimises the profiled NLL (``laplace.nll``)
      through its monotone transform Psi (``laplace.psi``), finite and smooth at exact data;
    - regulariser: none (the paper's linear-reward likelihood has none; its Gaussian-process prior
      belongs to its nonlinear reward);
    - optimiser: L-BFGS-B on Psi with the analytic gradient, constant weights >= 0 by bounds
      (``nonneg``), started from the spIOC estimate (``init="spioc"``) or from every free weight at
      the normalisation value (``"uniform"``); a point where some H_d is not positive definite is
      rejected (Psi = inf);
    - noisy states: g and H come from local derivatives at the recorded states and inputs, as in the
      suite's KKT structure; observation noise is not modelled (errors in variables bias the estimate
      like the residual methods'); the endpoints are the recorded ones;
    - time-varying model (``model="trig"``): TTD-IOC's Omega(W, t) A with the E frequencies fixed at
      ``frequencies`` (default 1..E rad/s, single-level's constant start of that model), so the model is
      linear in A's free entries; Theta >= 0 is then not imposed (only H_d > 0).

    Uncertainty: ``uncertainty_`` (kind ``"likelihood"``): the inverse of the Hessian of the profiled
    NLL w.r.t. the free coefficients at the estimate (central differences of the analytic gradient,
    ``iocbench.core.uncertainty`` conventions: std per weight in weight_names order with the normalised
    one 0 for the constant model, per coefficient and a pointwise band for trig); noise_std =
    beta*^{-1/2}. On noise-free data (the scatter is zero to rounding) there is none.

    Fitted: ``z_`` (P,), ``model_``, ``frequencies_``, ``theta_const_`` (constant), ``A_`` (trig),
    ``beta_``, ``uncertainty_``.
    """

    name = "maxent-ioc"
    label, color, marker = "MaxEnt IOC", "goldenrod", "*"
    parameters = {
        "model": Param("constant", "str", choices=MODELS, doc="weight model: constant or TTD-IOC's trig basis"),
        "E": Param(2, "int", low=1, high=6, doc="number of frequencies of the trig model"),
        "frequencies": Param(
            None,
            "float_list",
            optional=True,
            low=0,
            low_open=True,
            unit="rad/s",
            doc="fixed frequencies of the trig model (None: 1..E rad/s)",
        ),
        "init": Param("spioc", "str", choices=INITS, doc="start: the spIOC estimate or all weights at the norm value"),
        "nonneg": Param(True, "bool", doc="keep the constant weights >= 0"),
        "max_iter": Param(500, "int", low=1, doc="L-BFGS-B iteration limit"),
    }
    extension = "the fitted model: a constant vector or Omega(W, t) A, defined for all t"
    invalid_parameters = [{"E": 2, "frequencies": [1.0]}]

    def _validate(self, p: dict) -> None:
        f = p["frequencies"]
        if f is not None and len(f) != int(p["E"]):
            raise ValueError(f"maxent-ioc: parameter frequencies={f!r} must have E={p['E']!r} entries")

    # -- the model ---------------------------------------------------------------------
    def _W(self) -> np.ndarray:
        f = self.params["frequencies"]
        return np.asarray(f, float) if f is not None else np.arange(1.0, int(self.params["E"]) + 1.0)

    def _basis(self, problem, t: np.ndarray):
        """(basis (D, N, q, P), offset (D, N, q)) of the weight model at the times t (D, N)."""
        q, j0, v = problem.system.q, problem.norm_index, problem.normalization.value
        if self.params["model"] == "trig":
            return trig.basis_map(self._W(), t, q, j0, v)
        D, N = t.shape
        free = [j for j in range(q) if j != j0]
        basis = np.zeros((D, N, q, q - 1))
        basis[:, :, free, np.arange(q - 1)] = 1.0
        offset = np.zeros((D, N, q))
        offset[:, :, j0] = v
        return basis, offset

    def _start(self, problem) -> np.ndarray:
        q, j0, v = problem.system.q, problem.norm_index, problem.normalization.value
        free = [j for j in range(q) if j != j0]
        const = np.full(q - 1, v)
        if self.params["init"] == "spioc":
            const = np.maximum(SpIOC().fit(problem).theta_const_[free], 1e-3 * v)
        if self.params["model"] == "constant":
            return const
        R = 2 * int(self.params["E"]) + 1
        z = np.zeros((q - 1, R))
        z[:, 0] = const
        return z.ravel()

    # -- fit -----------------------------------------------------------------------------
    def fit(self, problem) -> MaxEntIOC:
        """Fit on ``problem`` with BLAS limited to one thread (:func:`iocbench.core.threads.limit_blas`)."""
        with limit_blas():
            return self._fit(problem)

    def _fit(self, problem) -> MaxEntIOC:
        t = problem.train.t[:, :-1]
        basis, offset = self._basis(problem, t)
        terms = laplace_terms(problem, basis, offset)
        z0 = self._start(problem)
        bounded = np.full(z0.size, self.params["model"] == "constant" and bool(self.params["nonneg"]))
        z0, M = self._reweight(terms, z0, bounded)
        f0 = max(psi(terms, z0)[0], 1e-300)
        # preconditioner: y = R (z - z0) with R^T R = M (the reweighted normal matrix, ~ the Hessian of Q);
        # with bounds a diagonal R keeps them boxes
        if bounded.any():
            R = np.diag(np.sqrt(np.maximum(np.diag(M), 1e-300)))
        else:
            R = np.linalg.cholesky(M + 1e-12 * np.trace(M) / M.shape[0] * np.eye(M.shape[0])).T
        Rinv = np.linalg.inv(R)

        def fun(y):  # Psi / Psi(z0) of z = z0 + R^{-1} y; without positive-definite Hessians a large value
            v, g = psi(terms, z0 + Rinv @ y)  # (the line search then backtracks; inf would end it)
            if not np.isfinite(v):
                return REJECT, np.zeros_like(y)
            return v / f0, Rinv.T @ g / f0

        bounds = None
        if bounded.any():
            lo = -np.diag(R) * z0
            bounds = [(lo[p], None) for p in range(z0.size)]
        res = minimize(
            fun,
            np.zeros(z0.size),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": int(self.params["max_iter"]), "ftol": 1e-16, "gtol": 1e-14, "maxcor": 30},
        )
        z = z0 + Rinv @ np.asarray(res.x, float)
        if bounded.any():
            z = np.maximum(z, 0.0)
        self._set_z(problem, z)
        value, _ = nll(terms, self.z_, grad=False)
        self.beta_ = self._beta(terms)
        self.uncertainty_ = self._uncertainty(problem, terms)
        status = "ok" if res.success or np.isfinite(res.fun) else "failed"
        self.diagnostics_ = dict(
            status=status,
            iterations=int(res.nit),
            objective=float(value) if np.isfinite(value) else None,
            message=str(res.message)[:120],
            dimension=terms.K,
            temperature=1.0 / self.beta_ if self.beta_ > 0 else None,
        )
        return self

    @staticmethod
    def _reweight(terms: LaplaceTerms, z: np.ndarray, bounded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """REWEIGHT steps z <- argmin sum_d g_d(z')^T H_d(z)^{-1} g_d(z') (bounded entries >= 0), each
        halved towards z until every H_d stays positive definite; returns (z, the normal matrix A^T A)."""
        rows = whitened_rows(terms, z)
        if rows is None:
            raise ValueError("maxent-ioc: the start has a Hessian H_d that is not positive definite")
        for _ in range(REWEIGHT):
            A, b = rows
            step = bounded_lstsq(A, b, bounded)[0] - z
            for _ in range(30):
                nxt = whitened_rows(terms, z + step)
                if nxt is not None:
                    break
                step = step / 2
            else:
                break
            z, rows = z + step, nxt
        return z, rows[0].T @ rows[0]

    def _beta(self, terms: LaplaceTerms) -> float:
        """beta* = K / Q at the estimate (inf on data fitted exactly)."""
        out = terms_at(terms, self.z_, grad=False)
        if out is None or out[0] <= 0:
            return float("inf")
        return terms.K / out[0]

    def _set_z(self, problem, z: np.ndarray) -> None:
        q, j0, v = problem.system.q, problem.norm_index, problem.normalization.value
        self.z_ = z
        self.model_ = self.params["model"]
        self.frequencies_ = self._W() if self.model_ == "trig" else np.zeros(0)
        self.norm_ = (j0, v)
        if self.model_ == "trig":
            self.A_ = trig.assemble_A(z, self.frequencies_.size, q, j0, v)
        else:
            th = np.empty(q)
            th[j0] = v
            th[[j for j in range(q) if j != j0]] = z
            self.theta_const_ = th

    # -- uncertainty ---------------------------------------------------------------------
    def _uncertainty(self, problem, terms: LaplaceTerms) -> dict:
        """Inverse Hessian of the profiled NLL w.r.t. z (central differences of its gradient)."""
        system, j0 = problem.system, problem.norm_index
        z = self.z_
        try:
            Q = terms_at(terms, z, grad=False)
            if Q is None:
                raise ValueError("uncertainty: the likelihood's Hessian H_d is not positive definite at the estimate")
            sigma2 = residual_variance(Q[0], terms.K, 0, terms.ref / terms.K)
            h = 1e-5 * np.maximum(np.abs(z), problem.normalization.value)
            Hs = np.empty((z.size, z.size))
            for p in range(z.size):
                e = np.zeros(z.size)
                e[p] = h[p]
                Hs[:, p] = (nll(terms, z + e)[1] - nll(terms, z - e)[1]) / (2 * h[p])
            Hs = 0.5 * (Hs + Hs.T)
            w, V = np.linalg.eigh(Hs)
            if w.min() <= 1e-12 * max(abs(w).max(), 1e-300):
                bad = np.abs(V[:, w <= 1e-12 * max(abs(w).max(), 1e-300)]).max(axis=1) > 1e-6
            else:
                bad = np.zeros(z.size, bool)
            good = w > 1e-12 * max(abs(w).max(), 1e-300)
            cov = (V[:, good] / w[good]) @ V[:, good].T
            cov[bad, :] = np.inf
            cov[:, bad] = np.inf
            std = np.where(bad, np.inf, np.sqrt(np.clip(np.diag(cov), 0.0, None)))
        except ValueError as exc:
            return failed("likelihood", exc)
        names = self._names(system.weight_names, j0)
        gn = {"sigma2": sigma2, "dof": terms.K - z.size, "std": std, "cov": cov, "undetermined": []}
        gn["undetermined"] = [nm for nm, b in zip(names, bad) if b]
        note = "inverse Hessian of the Laplace likelihood with the temperature profiled out; noise_std = beta^-1/2"
        if self.model_ == "constant":
            free = [j for j in range(system.q) if j != j0]
            full = np.zeros(system.q)
            full[free] = std
            return record("likelihood", {**gn, "std": full}, list(system.weight_names), self.theta_const_, note=note)
        tu = np.unique(problem.train.t[:, :-1].ravel())
        basis, _ = trig.basis_map(self.frequencies_, tu[None, :], system.q, j0, self.norm_[1])
        return record("likelihood", gn, names, z, tu, band(basis[0], cov), note=note)

    def _names(self, weight_names, j0) -> list[str]:
        free = [w for j, w in enumerate(weight_names) if j != j0]
        if self.model_ == "constant":
            return free
        rows = ["1"] + [f"{f}{e + 1}" for e in range(self.frequencies_.size) for f in ("cos", "sin")]
        return [f"{w}:{r}" for w in free for r in rows]

    # -- the estimate ----------------------------------------------------------------------
    def theta(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        if self.model_ == "trig":
            return trig.omega(self.frequencies_, t) @ self.A_
        return np.tile(self.theta_const_, (t.size, 1))

    def get_state(self) -> dict:
        state = {"model": self.model_, "z": self.z_.tolist(), "beta": _finite(self.beta_)}
        if self.model_ == "trig":
            state.update(frequencies=self.frequencies_.tolist(), A=self.A_.tolist())
        else:
            state["theta_const"] = self.theta_const_.tolist()
        return state

    def set_state(self, state: dict) -> None:
        self.model_ = state["model"]
        self.z_ = np.asarray(state["z"], float)
        self.beta_ = float("inf") if state.get("beta") is None else float(state["beta"])
        if self.model_ == "trig":
            self.frequencies_ = np.asarray(state["frequencies"], float)
            self.A_ = np.asarray(state["A"], float)
        else:
            self.frequencies_ = np.zeros(0)
            self.theta_const_ = np.asarray(state["theta_const"], float)


def _finite(v: float):
    return float(v) if v is not None and np.isfinite(v) else None
