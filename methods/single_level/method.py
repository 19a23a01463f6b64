"""The ``single-level`` method: bilevel IOC with the inner problem's KKT conditions as constraints."""

from __future__ import annotations

import time

import numpy as np

from iocbench.core import solvebounds
from iocbench.core.problem import Problem
from iocbench.method import Method
from iocbench.methods.bilevel.method import EXACT_FLOOR, Bilevel
from iocbench.methods.bilevel.model import model_from_state, model_state
from iocbench.params import Param

from . import nlp as nlpmod
from .covariance import gauss_newton
from .start import costates

MODELS = ("constant", "trig")
ENDPOINTS = ("estimated", "fixed")
INIT_METHODS = ("ttd-ioc", "spioc")


def _finite_or_none(v):
    return float(v) if v is not None and np.isfinite(v) else None


class SingleLevel(Method):
    """Single-level IOC: weights, denoised trajectories and inner multipliers estimated jointly.

    Bečanović, Jovanović, Bonnet, "Reliability of Single-Level Equality-Constrained Inverse Optimal
    Control", IEEE-RAS Humanoids 2024 (the bilevel problem with its lower level replaced by its KKT
    conditions, weights and trajectory-multiplier pairs optimised in one NLP); Menner and Zeilinger,
    "Maximum Likelihood Methods for Inverse Learning of Optimal Controllers", IFAC World Congress 2020
    (KKT conditions combined with maximum-likelihood estimation for noisy data; under Gaussian
    observation noise the objective below is that likelihood up to scale). Implemented (``nlp.py``):

        min_{p, X_d, U_d, L_d}  sum_d ||r_d||^2       (bilevel's objective F times D N)
        s.t.  x_{d,k+1} = f(x_dk, u_dk),  dH_dk/du_dk = 0,  dH_dk/dx_dk = l_dk   (k >= 1)
              H_dk = Theta_p(t_dk) . phi(x_dk, u_dk) + l_{d,k+1}^T f(x_dk, u_dk)
              Theta_p(t_i) >= 0 at the training instants, the normalised weight fixed at its value

    r_d the deviations of every interior state and every input from the recorded samples plus
    sqrt(prior) times those of the endpoints (``endpoints="estimated"``, bilevel's endpoint prior;
    ``"fixed"``: x_d0, x_dN equal the recorded ones). Units: SI units of the samples; prior 1.

    Choices the papers leave open, stated: the weight models and normalisation are bilevel's
    (``"constant"``: theta (q,); ``"trig"``: Omega(W, t) A with W in [omega_min, omega_max] rad/s);
    default ``"constant"`` (on noisy constant-weight data the trig model fits the noise); bilevel's
    proximal term towards the start, kappa / (T q) sum_i ||(Theta_p(t_i) - Theta_0(t_i)) / v||^2 on
    the scale of F (``prox_grid``; several values: each warm-started from the previous, largest
    first, the validation error on ``problem.val`` selects; the covariance below ignores it);
    constant weights >= 0 by bounds, trig Theta >= 0 by constraints at the distinct training
    instants. Start: the fit of a residual method (``init``, with ``init_params``; bilevel's
    ``_p0`` turns it into model parameters, a constant start of the trig model at W = 1..E
    rad/s), with ``start="forward"`` the forward solutions at those weights from the recorded
    endpoints (a feasible point, the one bilevel starts from) or ``"recorded"`` the recorded samples,
    and the least-squares costates of ``start.py`` at those trajectories. Measured on sys2, constant
    weights, 5 demos, N = 30, noise 1e-2 (seed 3): from TTD-IOC and the forward solutions the fit
    reaches bilevel's optimum (objective equal to 9 digits, max weight error 0.196); from the
    recorded samples it does not (spIOC's weights: no convergence in 500 iterations, weight error
    1.0; TTD-IOC's, before the objective scaling of ``nlp.py``: weight error 12). Hence the
    defaults ``init="ttd-ioc"`` (bilevel's start, also for the constant model), ``start="forward"``.
    Solver: CasADi + Ipopt with the exact Hessian (the block-arrow Jacobian and Hessian assembled
    from per-demo SX derivatives, ``nlp.py``; built once per problem shape and cached), MUMPS, the
    barrier parameter starting at 1e-6 (the start is feasible; from Ipopt's 0.1, 71 instead of 26
    iterations on sys2), tolerance ``tol``; a fit whose objective is below bilevel's exact-data floor with the
    constraints met to 1e-9 counts as converged (on exact data Ipopt's last step fails on the
    degenerate optimum). Bounds: ``max_iter`` Ipopt iterations and at most
    :data:`iocbench.core.solvebounds.FIT_WALL_TIME` of wall time per Ipopt call (status
    ``Maximum_WallTime_Exceeded``); the prox sequence stops once the fit, its start included, has used
    that budget (status :data:`~iocbench.core.solvebounds.FIT_BUDGET_STATUS`, naming how many prox
    values ran): at most the start's fit (bounded by that method's own limits) plus the budget plus one
    Ipopt call. fatrop is not used: its stage-wise structure has no place for weights
    shared by every stage of every demo (they would have to be carried as extra states). Only systems
    without inequality constraints (their complementarity would make this an MPCC): others are
    skipped. For a nonlinear inner problem the constraints admit every stationary point, not only
    minimisers (the feasible start from forward solutions begins at minimisers).

    Uncertainty (``covariance.py``): the Gauss-Newton covariance at the optimum, sigma^2 =
    ||r||^2 / (n - P_eff), Cov = sigma^2 (J^T J)^+ with J the residual Jacobian along the
    constraints, restricted to the weight parameters. ``uncertainty_ = {"std", "kind":
    "gauss-newton", "noise_std", "names", "undetermined"}``: std per weight in weight_names order
    (constant; the normalised weight 0) or per model parameter (trig: W then A's free entries).

    Fitted: ``p_`` (P,), ``model_``, ``prox_``, ``runs_`` (one per prox), ``uncertainty_``,
    ``endpoints_`` (D, 2, n) or None.
    """

    name = "single-level"
    label = "single-level"
    parameters = {
        "model": Param("constant", "str", choices=MODELS, doc="weight model: constant or TTD-IOC's trig basis"),
        **{k: Bilevel.parameter_specs[k] for k in ("E", "endpoints", "prior")},  # bilevel's own, the same noise model
        "init": Param("ttd-ioc", "str", choices=INIT_METHODS, doc="the residual method whose fit is the start"),
        "init_params": Param({}, "dict", doc="hyperparameters of the start method"),
        "start": Param(
            "forward",
            "str",
            choices=("forward", "recorded"),
            doc="start trajectories: the recorded samples or the forward solutions at the start weights",
        ),
        **{k: Bilevel.parameter_specs[k] for k in ("prox_grid", "nonneg", "omega_min", "omega_max")},
        "max_iter": Param(500, "int", low=1, doc="Ipopt iteration limit"),
        "tol": Param(1e-10, "float", low=0, high=1, low_open=True, high_open=True, unit="1", doc="Ipopt tolerance"),
    }
    extension = "the fitted model: a constant vector or Omega(W, t) A, defined for all t"
    invalid_parameters = [
        {"omega_min": 3.0, "omega_max": 2.0},
        {"init_params": {"no_such_hyperparameter": 1}},
    ]

    # -- hyperparameters --------------------------------------------------------------
    def _validate(self, p: dict) -> None:
        if p["omega_max"] <= p["omega_min"]:
            raise ValueError(
                f"single-level: parameter omega_max={p['omega_max']!r} must be a number > omega_min={p['omega_min']!r}"
            )
        try:
            self._init_method(p)
        except ValueError as exc:
            raise ValueError(f"single-level: parameter init_params={p['init_params']!r} is rejected: {exc}") from None

    def _start(self, problem: Problem, t: np.ndarray):
        """(model, p0, Theta_0 at t, label) of bilevel's start for this model (its ``_starts``, ``_p0``)."""
        bl = self._init_method(self.params)
        start = bl._starts(problem, t)[0]
        model, p0, theta0 = bl._p0(problem, self.params["model"], start, t)
        return model, p0, theta0, start["label"]

    def _init_method(self, p: dict) -> Bilevel:
        """bilevel with the same model and start (:meth:`_start`)."""
        return Bilevel(
            model=p["model"],
            E=p["E"],
            init=p["init"],
            init_params=p["init_params"],
            omega_min=p["omega_min"],
            omega_max=p["omega_max"],
        )

    def skip(self, problem: Problem) -> tuple[bool, str]:
        from iocbench.core.discretize import symbols

        x, u = symbols(problem.system)
        if problem.system.constraints(x, u).shape[0]:
            return True, "inequality constraints g(x, u) <= 0 are not supported (complementarity)"
        if len(self.params["prox_grid"]) > 1 and problem.val is None:
            return True, "the prox search needs validation demonstrations"
        return self._init_method(self.params).skip(problem)

    # -- fitting ----------------------------------------------------------------------
    def fit(self, problem: Problem) -> SingleLevel:
        prm = self.params
        deadline = time.monotonic() + solvebounds.FIT_WALL_TIME  # the start's fit counts too
        grid = sorted((float(v) for v in prm["prox_grid"]), reverse=True)
        if len(grid) > 1 and problem.val is None:
            raise ValueError(
                f"single-level: the prox search over {len(grid)} values (prox_grid={prm['prox_grid']!r}) "
                "needs validation demonstrations (problem.val / --val)"
            )
        skip, why = self.skip(problem)
        if skip:
            raise ValueError(f"single-level: cannot fit system {problem.system.name!r}: {why}")
        train, system = problem.train, problem.system
        if train.N < 2:
            raise ValueError(f"single-level: demonstrations have N={train.N}; need N >= 2 steps")
        t = np.unique(train.t[:, :-1].ravel())
        model, p0, theta0, label = self._start(problem, t)
        if prm["nonneg"] and model.theta(p0, t).min() < 0:
            p0 = model.lift(p0, t, 0.1 * model.value)
        estimated = prm["endpoints"] == "estimated"
        prob = nlpmod.build(
            system,
            train.Ts,
            train.N,
            train.D,
            model,
            estimated,
            float(prm["prior"]),
            t.size,
            bool(prm["nonneg"]),
            nlpmod.options(int(prm["max_iter"]), float(prm["tol"])),
        )
        X0, U0, L0 = self._start_trajectories(problem, model, p0)
        lbx, ubx = self._bounds(prob, model, train, estimated)
        w0 = np.clip(prob.pack(p0, X0, U0, L0), lbx, ubx)
        par = prob.parameters(train, t, theta0, 0.0, 1.0)
        mean_square = float((np.sum(train.x**2) + np.sum(train.u**2)) / (train.x.size + train.u.size))
        rows = train.D * (train.N * (train.n + train.m) + (train.n if estimated else -train.n))
        par[-1] = max(prob.residual_square(w0, par) / rows, 1e-8 * mean_square)  # the objective's scale s
        ng = train.D * prob.n_con
        lbg = np.r_[np.zeros(ng), np.zeros(prob.n_nonneg)]
        ubg = np.r_[np.zeros(ng), np.full(prob.n_nonneg, np.inf)]
        DN = train.D * train.N

        def prox_cost(q_, kappa):
            T, q = theta0.shape
            return kappa / (T * q) * float(np.sum(((model.theta(q_, t) - theta0) / model.value) ** 2))

        runs, best, w = [], None, w0
        exact = prob.residual_square(w0, par) / DN <= EXACT_FLOOR * mean_square
        stopped = False
        for kappa in grid:
            if runs and time.monotonic() >= deadline:  # the fit's wall-time budget: keep the runs so far
                stopped = True
                break
            par[-2] = kappa
            if exact and prob.constraint_violation(w0, par) <= 1e-9:  # the start fits exact data already
                w, status, iterations, solver = w0.copy(), "ok", 0, "none (the start fits the exact data)"
            else:
                sol, solver = prob.solver(x0=w, p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg), "ipopt"
                stats = prob.solver.stats()
                w, iterations = np.asarray(sol["x"]).ravel(), int(stats.get("iter_count", -1))
                status = "ok" if stats["success"] else str(stats["return_status"])
                fit_ok = prob.residual_square(w, par) / DN <= EXACT_FLOOR * mean_square
                if status != "ok" and fit_ok and prob.constraint_violation(w, par) <= 1e-9:
                    status = "ok"  # exact data fitted to rounding: Ipopt's last step fails on the degenerate optimum
            q_ = w[: model.size].copy()
            cost = prob.residual_square(w, par) / DN + prox_cost(q_, kappa)
            run = {"prox": kappa, "cost": _finite_or_none(cost), "status": status, "iterations": iterations}
            run["val_error"] = None
            if len(grid) > 1:
                e = float(problem.validation_error(lambda tt, q=q_: model.theta(q, tt)))
                run["val_error"] = _finite_or_none(e)
                if np.isfinite(e) and (best is None or e < runs[best]["val_error"]):
                    best = len(runs)
            runs.append({**run, "solver": solver, "w": w.copy()})
        chosen = runs[best if best is not None else 0]
        w = chosen.pop("w")
        for r in runs:
            r.pop("w", None)
        par[-2] = chosen["prox"]
        p, X, _, _ = prob.split(w)
        if model.kind == "trig":
            from iocbench.core import trig

            p = model.pack(*trig.sort_frequencies(*model.split(p)))  # Theta unchanged
            w[: model.size] = p
        self.model_, self.p_, self.prox_, self.runs_ = model, np.asarray(p, float), chosen["prox"], runs
        self.endpoints_ = np.stack([X[:, 0], X[:, -1]], axis=1) if estimated else None
        self.uncertainty_ = self._uncertainty(prob, w, par, model, problem)
        status = chosen["status"]
        if len(grid) > 1 and chosen["val_error"] is None:
            status = "every validation forward solve failed"
        if stopped:
            status = f"{solvebounds.FIT_BUDGET_STATUS} (after {len(runs)} of {len(grid)} prox values)"
        self.diagnostics_ = dict(
            status=status,
            iterations=int(sum(r["iterations"] for r in runs)),
            objective=chosen["cost"],
            prox=self.prox_,
            val_error=chosen["val_error"],
            init=label,
            solver=chosen["solver"],
            noise_std=self.uncertainty_["noise_std"],
        )
        return self

    def _start_trajectories(self, problem, model, p0):
        """(X (D, N+1, n), U (D, N, m), L (D, N, n)): the recorded samples ("recorded") or the forward
        solutions at the start weights from the recorded endpoints ("forward", falling back to the
        recorded samples for a demo whose solve fails), with the costates of ``start.py`` at them."""
        from iocbench.core.kkt import build_kkt
        from iocbench.core.ocp import solve_shortest_path

        train = problem.train
        theta = np.stack([model.theta(p0, train.t[d, :-1]) for d in range(train.D)])
        X, U = train.x.copy(), train.u.copy()
        if self.params["start"] == "recorded":
            return X, U, costates(problem.kkt, theta)
        for d in range(train.D):
            sol = solve_shortest_path(problem.system, train.Ts, train.x[d, 0], train.x[d, -1], theta[d])
            if sol.ok:
                X[d], U[d] = sol.X, sol.U
        from dataclasses import replace

        kkt = build_kkt(problem.system, replace(train, x=X, u=U))
        return X, U, costates(kkt, theta)

    def _bounds(self, prob, model, train, estimated: bool):
        """lbx, ubx of the NLP: the model's box (W in [omega_min, omega_max], constant weights >= 0),
        free trajectories and costates, x_d0 and x_dN at the recorded values when fixed."""
        prm = self.params
        lo_p, hi_p = model.bounds(prm["omega_min"], prm["omega_max"], bool(prm["nonneg"]))
        D = train.D
        lo = np.full((D, prob.n_demo), -np.inf)
        hi = np.full((D, prob.n_demo), np.inf)
        if not estimated:
            ends = prob.endpoint_index()
            fixed = np.concatenate([train.x[:, 0], train.x[:, -1]], axis=1)  # (D, 2n)
            lo[:, ends], hi[:, ends] = fixed, fixed
        return np.r_[lo_p, lo.ravel()], np.r_[hi_p, hi.ravel()]

    def _uncertainty(self, prob, w, par, model, problem) -> dict:
        gn = gauss_newton(prob, w, par)
        names = self._parameter_names(model, problem.system.weight_names)
        std = gn["std"]
        if model.kind == "constant":  # one per weight in weight_names order; the normalised weight is fixed
            full: list = [0.0] * model.q
            for c, j in enumerate(model.free):
                full[j] = std[c]
            std, names = full, list(problem.system.weight_names)
            undetermined = [problem.system.weight_names[model.free[i]] for i in gn["undetermined"]]
        else:
            undetermined = [names[i] for i in gn["undetermined"]]
        return {
            "std": std,
            "kind": "gauss-newton",
            "noise_std": gn["noise_std"],
            "names": names,
            "undetermined": undetermined,
            "dof": gn["dof"],
        }

    @staticmethod
    def _parameter_names(model, weight_names) -> list[str]:
        if model.kind == "constant":
            return [weight_names[j] for j in model.free]
        rows = ["1"] + [f"{fn}(w{e + 1} t)" for e in range(model.E) for fn in ("cos", "sin")]
        return [f"w{e + 1}" for e in range(model.E)] + [
            f"A[{row}, {weight_names[j]}]" for j in model.free for row in rows
        ]

    # -- the estimate -------------------------------------------------------------------
    def theta(self, t) -> np.ndarray:
        """Theta_hat(t): (len(t), q)."""
        if not hasattr(self, "p_"):
            raise RuntimeError("single-level is not fitted")
        return self.model_.theta(self.p_, np.asarray(t, dtype=float).reshape(-1))

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        return Bilevel.linear_basis(model, t, q, norm_index, value, weight_names)

    def get_state(self) -> dict:
        state = model_state(self.model_, self.p_, self.endpoints_)
        state.update(prox=self.prox_, runs=self.runs_, uncertainty=self.uncertainty_)
        return state

    def set_state(self, state: dict) -> None:
        self.model_, self.p_, self.endpoints_ = model_from_state(state, "single-level")
        self.uncertainty_ = state.get("uncertainty")
        self.prox_ = float(state.get("prox", 0.0))
        self.runs_ = list(state.get("runs", []))
