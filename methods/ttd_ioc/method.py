"""TTD-IOC (the paper's Algorithm 1 (TTD-IOC), eq. (14)).

Theta(t) = Omega(W, t) A (eqs. (10) and (13)), E
frequencies W [rad/s], A (2E+1, q) with the normalised weight's column fixed to v_alpha =
[value, 0, ..., 0], lasso on the non-constant rows of the other columns (the paper's
A(2:2E+1, 2:q)), optional Theta(t) >= 0 at the training instants (paper remark on convexity).
Line search over beta = beta_i, beta_i + beta_s, ..., <= beta_f, selected by the validation error
(paper eq. (9)) on ``problem.val``; a single beta (beta_s = 0 or beta_f = beta_i) needs
no validation data. Selection: the smallest beta whose validation error is within ``beta_tie_rtol``
(relative, default 1e-3) of the smallest error. Algorithm 1's ``e_beta <= e_bar`` keeps the largest of
equal errors; once the lasso has zeroed every oscillatory coefficient the error is flat in beta (equal
to 1e-4 relative) and that choice followed rounding (a rerun in another process picked 1.05 instead of
0.6): with the tolerance the least regularisation that reaches the best error is chosen, and a beta on
the grid's upper edge means the error still fell there by more than the tolerance (grid too narrow).
The betas' validation forward solves stop once a beta cannot be chosen
(:func:`iocbench.core.selection.select_by_validation` with factor PRUNE_FACTOR = 2): the betas are
validated in grid order, and a beta whose partial sum of demo errors exceeds twice D times the best
error found is not solved further; ``per_beta`` then records ``val_error`` None and ``val_error_bound``, a
lower bound of its error above twice the least one, so the choice (and any comparison within a
relative tolerance below 1, e.g. whether a choice on the grid's edge is one) is that of the errors of
every demo.
Grid of initial frequencies: every w_1 < ... < w_E from
arange(omega_i, omega_f, omega_s) (omega_s = 0: the single value omega_i), W bounded to
[omega_min, omega_max]. Where the searches at each beta begin (``beta_start``; the paper's Algorithm 1
says "solve with beta" and leaves the initialisation of each solve open): ``"continue"`` (default,
solver ``varpro``) searches the first beta from the grid and each later beta from every start's end
point at the previous beta (a continuation along the line search: the minima move little from one
beta to the next, so a search needs a few inner solves instead of a descent from the grid, and a
local minimum found at one beta is followed to the next); starts that ended at the same point
(``varpro.same_start``) are searched once. ``"grid"``: every beta from the grid, as before this
parameter existed (the solver ``ipopt`` always does this). The estimates of the two agree on the
paper's compare and E cells (tests); where the grid finds another local minimum at a later beta they
can differ.

Solvers (parameter ``solver``):
- ``varpro`` (default): exact convex inner solve for (A, lambda) given W; over W Gauss-Newton
  (without a lasso) then L-BFGS-B (``varpro.py`` here);
- ``ipopt``: the paper's joint Ipopt NLP over (W, A, lambda[, nu]) with L1 slacks
  (``ipopt.py`` here); ``ipopt_form="projected"`` (default: nu eliminated by the KKT
  structure's orthonormal projection, same minimisers, well scaled on unstable systems) or
  ``"multipliers"`` (nu_d as NLP variables, the paper's formulation verbatim).

beta convention (``beta_scale``): ``"absolute"`` is the paper's raw beta on
||r||^2 + beta |A_L|_1. ``"relative"`` (default) multiplies beta by ||b||^2 / value, with b the
projected residual of the normalised weight alone, i.e. the objective is
||r||^2/||b||^2 + beta |A_L|_1 / value: invariant to the residual's scale (the same raw
beta biases sys1 and wipes out sys2, whose residuals are ~1e3 smaller). On sys1, relative beta
shifts the amplitudes by roughly 0.8 beta relative.

``uncertainty_``: the regression covariance of the residual least squares linearised at the estimate
in the free entries of A and the frequencies (:func:`iocbench.core.uncertainty.kkt_regression`; the lasso
and the bounds are not part of it, errors in variables are ignored), or with ``bootstrap`` = B > 0 the
scatter of that linearised least squares over B resamples of the demonstrations: per coefficient and a
pointwise band of Theta(t).
"""

from __future__ import annotations

import numpy as np

from iocbench.core import trig
from iocbench.core.problem import Problem
from iocbench.core.selection import demo_error, select_by_validation
from iocbench.core.threads import limit_blas
from iocbench.core.uncertainty import kkt_regression
from iocbench.method import Method
from iocbench.methods.ttd_ioc.varpro import QP_SOLVERS, TTDSetup, fit_varpro
from iocbench.params import Param

SOLVERS = ("varpro", "ipopt")
BETA_SCALES = ("relative", "absolute")
BETA_STARTS = ("continue", "grid")
#: a beta's validation stops once its error is known to exceed this times the best (class docstring)
PRUNE_FACTOR = 2.0
IPOPT_FORMS = ("projected", "multipliers")


def select_beta(errors: list, tie_rtol: float) -> tuple[int, float]:
    """(index, error) of the selected beta for validation errors over an ascending beta grid (None: no
    search, NaN: failed forward solves): the first index whose error is <= min * (1 + tie_rtol)."""
    e = np.array([np.nan if v is None else v for v in errors], dtype=float)
    finite = np.isfinite(e)
    if not finite.any():
        return 0, np.inf
    k = int(np.flatnonzero(finite & (e <= np.nanmin(e) * (1 + tie_rtol)))[0])
    return k, float(e[k])


class TTDIOC(Method):
    """Time-varying weights as trigonometric basis functions in a KKT-residual IOC (the paper's method)."""

    name = "ttd-ioc"
    label, color, marker = "TTD-IOC", "tab:blue", "o"
    parameters = {
        "E": Param(2, "int", low=1, doc="number of frequencies of the trigonometric model (eq. (10))"),
        "solver": Param("varpro", "str", choices=SOLVERS, doc="variable projection, or the paper's joint Ipopt NLP"),
        "beta_i": Param(0.0, "float", low=0, unit="1", doc="first lasso weight of the line search (Algorithm 1)"),
        "beta_f": Param(0.0, "float", low=0, unit="1", doc="last lasso weight of the line search (>= beta_i)"),
        "beta_s": Param(0.0, "float", low=0, unit="1", doc="step of the beta line search (0: the single beta_i)"),
        "beta_scale": Param(
            "relative", "str", choices=BETA_SCALES, doc="beta relative to the residual's scale, or the paper's raw beta"
        ),
        "beta_start": Param(
            "continue",
            "str",
            choices=BETA_STARTS,
            doc="each later beta searched from the previous beta's end points, or every beta from the grid",
        ),
        "omega_i": Param(0.5, "float", low=0, unit="rad/s", doc="first value of the grid of frequency starts"),
        "omega_f": Param(2.5, "float", low=0, unit="rad/s", doc="last value of the grid of frequency starts"),
        "omega_s": Param(1.0, "float", low=0, unit="rad/s", doc="step of the grid of frequency starts (0: one value)"),
        "omega_min": Param(0.05, "float", low=0, low_open=True, unit="rad/s", doc="lower bound of every frequency"),
        "omega_max": Param(5.0, "float", low=0, low_open=True, unit="rad/s", doc="upper bound of every frequency"),
        "nonneg": Param(True, "bool", doc="keep Theta(t) >= 0 at the training instants (the paper's convexity remark)"),
        "qp_solver": Param(
            "active-set",
            "str",
            choices=QP_SOLVERS,
            doc="QP solver of the lasso's inner problem (active-set: exact, dense)",
        ),
        "ipopt_form": Param(
            "projected", "str", choices=IPOPT_FORMS, doc="Ipopt NLP with nu projected out, or nu as variables"
        ),
        "max_iter": Param(1000, "int", low=1, doc="iteration limit of the outer search over W"),
        "bootstrap": Param(
            0, "int", low=0, doc="resamples of the demonstrations for the standard errors (0: regression covariance)"
        ),
        "beta_tie_rtol": Param(
            1e-3,
            "float",
            low=0,
            high=1,
            high_open=True,
            unit="1",
            doc="validation errors within this relative tolerance of the best count as equal (smallest beta wins)",
        ),
    }
    extension = "theta(t) = Omega(W, t) A is defined for all t (trigonometric model)"
    invalid_parameters = [
        {"beta_i": 0.02, "beta_f": 0.01},
        {"beta_f": 0.05, "beta_s": 0.0},
        {"omega_min": 3.0, "omega_max": 2.0},
        {"omega_i": 0.01},
        {"omega_f": 9.0},
        {"omega_i": 2.0, "omega_f": 1.0},
        {"omega_f": 2.5, "omega_s": 0.0},
        {"E": 1_000_000_000},
        {"E": 65},
        {"E": 10, "omega_s": 0.001},
        {"beta_f": 1.0, "beta_s": 1e-9},
        {"beta_start": "warm"},
    ]

    # -- hyperparameters --------------------------------------------------------------
    def _validate(self, p: dict) -> None:
        """Relations between the parameters (each alone is checked by its spec)."""

        def num(key, cond, what):
            if not cond(p[key]):
                raise ValueError(f"ttd-ioc: parameter {key}={p[key]!r} must be {what}")

        num("omega_max", lambda v: v > p["omega_min"], f"a number > omega_min={p['omega_min']!r}")
        num(
            "omega_i",
            lambda v: p["omega_min"] <= v <= p["omega_max"],
            f"in [omega_min, omega_max] = [{p['omega_min']!r}, {p['omega_max']!r}]",
        )
        num(
            "omega_f",
            lambda v: p["omega_i"] <= v <= p["omega_max"],
            f"in [omega_i, omega_max] = [{p['omega_i']!r}, {p['omega_max']!r}]",
        )
        num("beta_f", lambda v: v >= p["beta_i"], f"a number >= beta_i={p['beta_i']!r}")
        if p["beta_f"] > p["beta_i"] and p["beta_s"] == 0:
            raise ValueError(
                f"ttd-ioc: parameter beta_s={p['beta_s']!r} with beta_f={p['beta_f']!r} > "
                f"beta_i={p['beta_i']!r}: give a step beta_s > 0"
            )
        if p["omega_f"] > p["omega_i"] and p["omega_s"] == 0:
            raise ValueError(
                f"ttd-ioc: parameter omega_s={p['omega_s']!r} with omega_f={p['omega_f']!r} > "
                f"omega_i={p['omega_i']!r}: give a step omega_s > 0"
            )
        self._validate_sizes(p)

    @staticmethod
    def _validate_sizes(p: dict) -> None:
        """Upper bounds (:mod:`iocbench.core.limits`) before any work: every increasing E-tuple of the start
        grid is fitted, so E and the grid decide the work combinatorially."""
        from iocbench.core import limits

        if p["E"] > limits.MAX_E:
            raise ValueError(f"ttd-ioc: parameter E={p['E']!r} exceeds the limit {limits.MAX_E}")
        if p["max_iter"] > 10**7:
            raise ValueError(f"ttd-ioc: parameter max_iter={p['max_iter']!r} exceeds the limit {10**7}")
        grid = limits.grid_size(p["omega_i"], p["omega_f"], p["omega_s"])
        why = limits.check_starts(int(p["E"]), grid)
        if why:
            raise ValueError(
                f"ttd-ioc: parameters E={p['E']!r}, omega_i={p['omega_i']!r}, omega_f={p['omega_f']!r}, "
                f"omega_s={p['omega_s']!r}: {why}"
            )
        n_beta = limits.grid_size(p["beta_i"], p["beta_f"], p["beta_s"])
        if n_beta > limits.MAX_BETAS:
            raise ValueError(
                f"ttd-ioc: parameters beta_i={p['beta_i']!r}, beta_f={p['beta_f']!r}, beta_s={p['beta_s']!r} give "
                f"{n_beta} line-search points, exceeding the limit {limits.MAX_BETAS}"
            )

    def betas(self) -> np.ndarray:
        """The line search beta_i, beta_i + beta_s, ..., <= beta_f (Algorithm 1 (TTD-IOC))."""
        p = self.params
        if p["beta_s"] == 0 or p["beta_f"] == p["beta_i"]:
            return np.array([float(p["beta_i"])])
        n = int(np.floor((p["beta_f"] - p["beta_i"]) / p["beta_s"] + 1e-9)) + 1
        return p["beta_i"] + p["beta_s"] * np.arange(n)

    def starts(self) -> np.ndarray:
        """Initial frequency vectors (S, E) [rad/s]."""
        p = self.params
        return trig.frequency_starts(
            int(p["E"]), p["omega_i"], p["omega_f"], p["omega_s"], p["omega_min"], p["omega_max"]
        )

    def skip(self, problem: Problem) -> tuple[bool, str]:
        if len(self.betas()) > 1 and problem.val is None:
            return True, "the beta line search needs validation demonstrations"
        return False, ""

    # -- fitting ----------------------------------------------------------------------
    def fit(self, problem: Problem) -> TTDIOC:
        """Fit on ``problem`` with BLAS limited to one thread (:func:`iocbench.core.threads.limit_blas`)."""
        with limit_blas():
            return self._fit(problem)

    def _fit(self, problem: Problem) -> TTDIOC:
        p = self.params
        betas = self.betas()
        if len(betas) > 1 and problem.val is None:
            raise ValueError(
                f"ttd-ioc: the beta line search over {len(betas)} values "
                f"(beta_i={p['beta_i']}, beta_f={p['beta_f']}, beta_s={p['beta_s']}) "
                "needs validation demonstrations (problem.val / --val)"
            )
        E = int(p["E"])
        setup = TTDSetup.from_problem(problem, E)
        starts = self.starts()
        joint = None
        if p["solver"] == "ipopt":
            from iocbench.methods.ttd_ioc.ipopt import JointData

            joint = JointData.from_problem(problem, setup, p["ipopt_form"])
        per_beta = []
        inits = starts  # where this beta's searches begin (class docstring: beta_start)
        for beta in betas:
            lw = setup.lasso_weights(float(beta), p["beta_scale"] == "relative")
            W, A, lam, obj, runs = self._solve(problem, setup, joint, starts, inits, lw)
            if p["solver"] == "varpro" and p["beta_start"] == "continue":
                inits = np.array([r["W"] for r in runs], dtype=float).reshape(starts.shape)
            entry = {
                "beta": float(beta),
                "beta_eff": float(lw[0]) if lw.size else 0.0,
                "frequencies": W.tolist(),
                "A": A.tolist(),
                "objective": obj,
                "n_active": int(setup.n_active),
                "lambda_max": float(lam.max(initial=0.0)),
                "starts": runs,
                "val_error": None,
            }
            per_beta.append(entry)
        if len(betas) > 1:
            self._validate_betas(problem, per_beta)
        best_k, best_e = select_beta([e["val_error"] for e in per_beta], float(p["beta_tie_rtol"]))
        chosen = per_beta[best_k]
        self.frequencies_ = np.asarray(chosen["frequencies"], dtype=float)
        self.A_ = np.asarray(chosen["A"], dtype=float)
        self.beta_ = chosen["beta"]
        self.beta_eff_ = chosen["beta_eff"]
        self.per_beta_ = per_beta
        q, j0, v = problem.system.q, problem.norm_index, float(problem.normalization.value)
        basis, offset, names = trig.linearised_basis(
            self.frequencies_, self.A_, problem.train.t[:, :-1], q, j0, v, problem.system.weight_names
        )
        self.uncertainty_ = kkt_regression(problem, self.theta, basis, names, offset, int(p["bootstrap"]))
        best_run = min(chosen["starts"], key=lambda r: r["objective"])
        status = best_run["status"]
        if len(betas) > 1 and not np.isfinite(best_e):
            status = "every validation forward solve failed"
        self.diagnostics_ = dict(
            status=status,
            iterations=int(sum(r["iterations"] for b in per_beta for r in b["starts"])),
            objective=chosen["objective"],
            beta=self.beta_,
            val_error=chosen["val_error"],
            n_starts=len(starts),
            n_betas=len(betas),
        )
        return self

    @staticmethod
    def _validate_betas(problem: Problem, per_beta: list) -> None:
        """Each entry's ``val_error`` (paper eq. (9) on ``problem.val``), or for a beta that cannot be chosen
        ``val_error`` None and ``val_error_bound`` (class docstring)."""

        def theta_fn(k):
            W, A = np.asarray(per_beta[k]["frequencies"]), np.asarray(per_beta[k]["A"])
            return lambda t: trig.omega(W, t) @ A

        fns = [theta_fn(k) for k in range(len(per_beta))]
        errors = select_by_validation(
            len(per_beta), problem.val.D, lambda c, d: demo_error(problem, fns[c], d), factor=PRUNE_FACTOR
        )
        for entry, (e, bound) in zip(per_beta, errors):
            entry["val_error"] = e
            if bound is not None:
                entry["val_error_bound"] = bound

    def _solve(self, problem, setup, joint, starts, inits, lw):
        """One beta: (W, A, lam, objective, per-start diagnostics) of the best start; the searches of the
        grid ``starts`` (S, E) begin at ``inits`` (S, E) (varpro; ipopt begins at the starts). Per start:
        W0 its grid start, W_init where this beta's search began, ``shared`` the index of the start whose
        search it shares (its W_init coincided with that one's) or None."""
        p = self.params
        lo, hi = p["omega_min"], p["omega_max"]
        if p["solver"] == "varpro":
            best, runs = fit_varpro(setup, inits, lw, bool(p["nonneg"]), lo, hi, p["qp_solver"], int(p["max_iter"]))
            A = trig.assemble_A(best.inner.z, setup.E, setup.q, setup.norm_index, setup.value)
            diag = [
                {
                    "W0": np.asarray(W0, dtype=float).tolist(),
                    "W_init": r.W0.tolist(),
                    "W": r.W.tolist(),
                    "objective": r.inner.objective,
                    "iterations": r.iterations,
                    "status": r.status,
                    "inner": r.inner.method,
                    "rows": r.rows,
                    "shared": r.shared,
                }
                for W0, r in zip(starts, runs)
            ]
            return best.W, A, best.inner.lam, best.inner.objective, diag
        from iocbench.methods.ttd_ioc.ipopt import fit_joint

        best, runs = fit_joint(problem, setup, joint, starts, lw, bool(p["nonneg"]), lo, hi, int(p["max_iter"]))
        diag = [
            {
                "W0": r.W0.tolist(),
                "W": r.W.tolist(),
                "objective": r.objective,
                "nlp_objective": r.nlp_objective,
                "iterations": r.iterations,
                "status": r.status,
            }
            for r in runs
        ]
        return best.W, best.A, best.lam, best.objective, diag

    # -- the estimate -------------------------------------------------------------------
    def theta(self, t) -> np.ndarray:
        """Theta_hat(t) = Omega(W, t) A: (len(t), q)."""
        if not hasattr(self, "A_"):
            raise RuntimeError("ttd-ioc is not fitted")
        return trig.omega(self.frequencies_, np.asarray(t, dtype=float).reshape(-1)) @ self.A_

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """Omega(W, t) A linearised at the estimate: the free entries of A and the frequencies."""
        return trig.linearised_basis(model["frequencies"], model["A"], t, q, norm_index, value, weight_names)

    @classmethod
    def selection(cls, model: dict) -> dict | None:
        """The beta of Algorithm 1's line search, when it searched more than one."""
        grid = [float(b["beta"]) for b in model.get("per_beta") or []]
        return {"param": "beta", "value": float(model["beta"]), "grid": grid} if len(grid) > 1 else None

    @classmethod
    def quantities(cls, model: dict) -> dict:
        """Per weight (column j of A), its E (cos, sin) coefficient pairs' norms, ascending
        (``pair_norms``, (q, E) nested lists), and ``amplitude_bounds`` |A[0, j]| + the sum of its pair
        norms, an upper bound of max_t |theta_j(t)| (q,): an unused frequency's pair is ~0 of it."""
        A = np.asarray(model["A"], dtype=float)
        E = (A.shape[0] - 1) // 2
        pairs = np.sort(np.hypot(A[1::2][:E], A[2::2][:E]), axis=0)  # (E, q), ascending per weight
        return {"pair_norms": pairs.T.tolist(), "amplitude_bounds": (np.abs(A[0]) + pairs.sum(axis=0)).tolist()}

    def get_state(self) -> dict:
        return {
            "frequencies": self.frequencies_.tolist(),
            "A": self.A_.tolist(),
            "beta": self.beta_,
            "beta_eff": self.beta_eff_,
            "per_beta": self.per_beta_,
        }

    def set_state(self, state: dict) -> None:
        self.frequencies_ = np.asarray(state["frequencies"], dtype=float).reshape(-1)
        self.A_ = np.asarray(state["A"], dtype=float)
        if self.A_.shape[0] != 2 * self.frequencies_.size + 1:
            raise ValueError(
                f"ttd-ioc state: A has {self.A_.shape[0]} rows, expected 2E+1 = {2 * self.frequencies_.size + 1}"
            )
        self.beta_ = float(state.get("beta", 0.0))
        self.beta_eff_ = float(state.get("beta_eff", 0.0))
        self.per_beta_ = list(state.get("per_beta", []))
