"""The ``bilevel`` method: trajectory matching with the forward optimal control problem in the loop."""

from __future__ import annotations

import time

import numpy as np

from iocbench.core import solvebounds, trig
from iocbench.core.problem import Problem
from iocbench.core.smoothing import masked_difference_variance
from iocbench.core.threads import limit_blas
from iocbench.method import Method
from iocbench.params import Param
from iocbench.scenario.capabilities import fully_observed, masks, not_applicable

from .lm import levenberg_marquardt
from .model import WeightModel, model_from_state, model_state
from .objective import TrajectoryObjective

MODELS = ("auto", "constant", "trig")
ENDPOINTS = ("estimated", "fixed")
INIT_METHODS = ("auto", "ttd-ioc", "spioc")
#: the methods init="auto" fits for its starts
INIT_METHODS_AUTO = ("spioc", "ttd-ioc")
EXACT_FLOOR = 1e-20  # F below this times the data's mean square: exact data fitted to rounding
FLOOR_RTOL = 1e-8  # a noise floor below this times the data's mean square is taken as this (exact data)


def _finite_or_none(v):
    """v as a float, or None when not finite (estimates are strict JSON)."""
    return float(v) if np.isfinite(v) else None


def _lower(a, b) -> bool:
    """a < b for objectives where None (a failed search) is the highest."""
    return a is not None and (b is None or a < b)


def bic(cost: float, n_rows: int, n_params: int, floor: float) -> float:
    """Schwarz's criterion n log(RSS / n) + P log n of a Gaussian least-squares fit (Schwarz, "Estimating
    the dimension of a model", Ann. Statist. 1978) with the unknown noise variance profiled out: RSS
    the residual sum of squares (``cost``, floored at ``floor`` so exact fits compare by P alone)."""
    return float(n_rows * np.log(max(cost, floor) / n_rows) + n_params * np.log(n_rows))


class Bilevel(Method):
    """Bilevel IOC: fit the weights so that the optimal trajectories match the recorded ones.

    Objective (see ``objective.py``), minimised over the model parameters p and, with
    ``endpoints="estimated"``, the endpoints e_d = (x0_d, xN_d) of every training demo:

        F = 1/(D N) sum_d [ sum_k ||x_hat_dk - x_dk||^2 + ||u_hat_dk - u_dk||^2
                            + prior (||x0_d - x_d(0)||^2 + ||xN_d - x_d(N)||^2) ]
            + prox / (T q) sum_i ||(Theta(t_i) - Theta_0(t_i)) / v||^2

    (x_hat, u_hat) the forward solution (iocbench.core.ocp, terminal fixed at xN_d, LQ fast path or
    Ipopt), k over the interior states and all inputs, in the states' and inputs' SI units;
    Theta_0 the start's Theta at the T training instants t_i; v the normalisation value.
    ``endpoints="fixed"`` uses the recorded x_d(0), x_d(N) (as the validation error does) and no
    prior term. Units: prior dimensionless; prox in the squared units of the trajectory error.

    Models (``model``): ``"trig"`` Theta(t) = Omega(W, t) A (TTD-IOC's basis, E frequencies W
    [rad/s] in [omega_min, omega_max], A (2E+1, q)); ``"constant"`` theta (q,); ``"auto"`` (default)
    fits both and chooses: by the validation error of iocbench.core.metrics (forward solves from the
    recorded endpoints) on ``problem.val`` when given, otherwise by the Bayesian information
    criterion (:func:`bic`; n the residual rows, P the model's and the endpoints' parameters). On
    noisy data the trig model lowers the training objective by fitting the noise (sys1, constant
    weights, 5 demos, noise 1e-2: 8.43e-4 against 8.59e-4, weight error 0.81 against 0.010), which
    either criterion sees. The normalised weight is fixed at its value. Theta >= 0 at the training
    instants (``nonneg``) holds at every iterate: box bounds (constant weights) or linearised
    constraints in each Levenberg-Marquardt step (a QP when the plain step leaves them), with steps
    halved back when the frequencies' curvature makes Theta < 0 (trig). An explicit start with
    Theta < 0 is first lifted (constant row of A).

    Gradients and Gauss-Newton matrices are exact: implicit differentiation of the forward problem's
    KKT system (``sensitivity.py``; one Riccati sweep over the stages when no inequality is active).
    Solver: projected Levenberg-Marquardt (``lm.py``), each search at most ``max_iter`` iterations and
    every search of one fit (starts, models, prox values) within one wall-time budget
    (:data:`iocbench.core.solvebounds.FIT_WALL_TIME`; past it each search stops at its best point so far
    with status :data:`~iocbench.core.solvebounds.FIT_BUDGET_STATUS`, not converged).
    Starts (``init``): ``"auto"`` (default) every cheap estimate: the constant model from spIOC and
    from the constant part (mean over t) of TTD-IOC's estimate (with ``init_params``; left out when
    it skips or fails), the trig model from TTD-IOC's (without it: from the constant-model fit; a
    constant start leaves the frequencies where they begin, e.g. sys1 / theta_m1 from spIOC: W drifts
    to 0.05 and 0.08 rad/s, weight error 2.7); ``"ttd-ioc"`` / ``"spioc"`` that fit alone; or
    explicit values {"frequencies": (E,), "A": (2E+1, q)} or {"theta": (q,)}. A constant start of
    the trig model begins at W = 1, ..., E rad/s with the constant row only. Each model keeps
    the start whose search ends at the lowest objective (without the prox term).
    ``prox_grid``: the prox weights tried from each start, each warm-started from the previous one
    (largest first); with more than one, the validation error on ``problem.val`` selects.

    Diagnostics: ``status`` ``"poor-fit"`` when the objective exceeds ``poor_fit_ratio`` times the
    noise floor (``"poor-fit (<the search's status>)"`` when the search did not converge), else "ok"
    or the search's own status when it did not converge. The noise floor is the value F
    would have at the truth under the noise level the data themselves show (third differences of
    every recorded component, :func:`iocbench.core.uncertainty.difference_variance`, times the residual
    degrees of freedom; at least 1e-8 times the data's mean square). ``uncertainty_``: the Gauss-Newton
    covariance at the optimum (:func:`iocbench.core.uncertainty.gauss_newton`, prox term left out, the
    endpoints marginalised, the noise variance ||r||^2 / (n - P) from the residuals: the prior rows
    count as observations of the same noise, exact for prior = 1): one standard error per weight
    (constant) or per coefficient plus a pointwise band of Theta(t) (trig).

    Partial observation (masks ``mask_x`` / ``mask_u``, NaN where unobserved): F sums over the
    observed entries only, so the method needs neither the full state, nor the inputs, nor every
    sample (``needs_* = False``). Choice: with ``endpoints="estimated"`` an unobserved component of
    x0_d or xN_d has no prior term and is an extra decision variable, fitted through the dynamics by
    the observed interior samples (started from the observed samples interpolated in t, 0 when never
    observed); ``endpoints="fixed"`` skips unless every endpoint entry is observed. A start method that
    cannot run on the data (spIOC and TTD-IOC need the full state and the inputs) is left out; in
    its place ``init="auto"`` takes its usual starts (an explicit ``init`` method: that method) fitted on
    the demonstrations reconstructed by the smoothing front end (:mod:`iocbench.core.smoothing`), or, if
    that fails, equal weights (every weight at the normalisation value). Model and prox selection use
    the validation error only on fully observed validation demos (else BIC; a prox search skips). The
    noise floor counts the observed entries only.

    Fitted: ``p_`` (P,), ``prox_``, ``endpoints_`` (D, 2, n) or None, ``runs_`` (one per model,
    start and prox), ``selection_`` (the model choice), ``uncertainty_``.
    """

    name = "bilevel"
    needs_full_state = False
    needs_inputs = False
    needs_uniform_grid = False
    parameters = {
        "model": Param(
            "auto",
            "str",
            choices=MODELS,
            doc="weight model: constant, TTD-IOC's trig basis, or both and choose",
        ),
        "E": Param(2, "int", low=1, doc="number of frequencies of the trig model"),
        "endpoints": Param(
            "estimated", "str", choices=ENDPOINTS, doc="fit each demo's endpoints, or use the recorded ones"
        ),
        "prior": Param(1.0, "float", low=0, low_open=True, unit="1", doc="weight of the endpoint prior"),
        "init": Param(
            "auto",
            choices=INIT_METHODS,
            other=dict,
            doc='start: every cheap estimate, a fit of this method, or explicit {"frequencies", "A"} / {"theta"}',
        ),
        "init_params": Param({}, "dict", doc="hyperparameters of the start method (TTD-IOC's for init=auto)"),
        "prox_grid": Param(
            [0.0],
            "float_list",
            low=0,
            unit="trajectory units^2",
            doc="weights of the proximal term towards the start (several: chosen on validation)",
        ),
        "nonneg": Param(True, "bool", doc="keep Theta(t) >= 0 at the training instants"),
        "omega_min": Param(0.05, "float", low=0, low_open=True, unit="rad/s", doc="lower bound of every frequency"),
        "omega_max": Param(5.0, "float", low=0, low_open=True, unit="rad/s", doc="upper bound of every frequency"),
        "max_iter": Param(100, "int", low=1, doc="Levenberg-Marquardt iteration limit"),
        "tol": Param(1e-6, "float", low=0, high=1, low_open=True, high_open=True, unit="1", doc="relative tolerance"),
        "poor_fit_ratio": Param(
            4.0, "float", low=1, unit="1", doc="objective above this times the noise floor: status poor-fit"
        ),
    }
    extension = "the fitted model: Omega(W, t) A (trig) or a constant vector, defined for all t"
    invalid_parameters = [
        {"init": {"A": [[1.0]]}},
        {"init_params": {"no_such_hyperparameter": 1}},
        {"omega_min": 3.0, "omega_max": 2.0},
    ]

    # -- hyperparameters --------------------------------------------------------------
    def _validate(self, p: dict) -> None:
        """Relations between the parameters (each alone is checked by its spec)."""

        def fail(key, what):
            raise ValueError(f"bilevel: parameter {key}={p[key]!r} {what}")

        if p["omega_max"] <= p["omega_min"]:
            fail("omega_max", f"must be a number > omega_min={p['omega_min']!r}")
        init = p["init"]
        if isinstance(init, dict) and set(init) not in ({"frequencies", "A"}, {"theta"}):
            fail("init", 'as values must be {"frequencies": [...], "A": [[...]]} or {"theta": [...]}')
        if isinstance(init, str):
            try:
                self._init_method("ttd-ioc" if init == "auto" else init, p)
            except ValueError as exc:
                fail("init_params", f"is rejected by {init}: {exc}")

    @staticmethod
    def _init_method(name: str, p: dict) -> Method:
        from iocbench.plugins import method_class

        cls = method_class(name)
        kw = dict(p["init_params"])
        if "E" in cls.parameters:
            kw.setdefault("E", int(p["E"]))
        return cls(**kw)

    def skip(self, problem: Problem) -> tuple[bool, str]:
        if len(self.params["prox_grid"]) > 1 and problem.val is None:
            return True, "the prox search needs validation demonstrations"
        if len(self.params["prox_grid"]) > 1 and not fully_observed(problem.val):
            return True, "the prox search needs fully observed validation demonstrations"
        if self.params["endpoints"] == "fixed":
            mx = masks(problem.train)[0]
            if not (mx[:, 0].all() and mx[:, -1].all()):
                return True, 'endpoints="fixed" needs every endpoint entry observed; use endpoints="estimated"'
        if isinstance(self.params["init"], str) and self.params["init"] != "auto":
            start = self._init_method(self.params["init"], self.params)
            # a start method that cannot run on partly observed data runs on the smoothed demonstrations
            return (False, "") if not_applicable(type(start), problem.train) else start.skip(problem)
        return False, ""

    # -- starts -----------------------------------------------------------------------
    def _model(self, problem: Problem, kind: str, E: int = 0) -> WeightModel:
        value = float(problem.normalization.value)
        return WeightModel(kind, problem.system.q, problem.norm_index, value, int(E) if kind == "trig" else 0)

    def _fit_start(self, name: str, problem: Problem, t) -> dict:
        est = self._init_method(name, self.params).fit(problem)
        W, A = getattr(est, "frequencies_", None), getattr(est, "A_", None)
        return {"label": f"{name} ({est.diagnostics_['status']})", "W": W, "A": A, "theta": est.theta(t)}

    def _starts(self, problem: Problem, t) -> list[dict]:
        """The starts of ``init``: dicts {label, W (E,) or None, A or None, theta (T, q) at t}."""
        init = self.params["init"]
        if isinstance(init, dict):
            W = np.asarray(init["frequencies"], float) if "frequencies" in init else None
            A = np.asarray(init["A"], float) if "A" in init else None
            theta = np.tile(np.asarray(init["theta"], float), (t.size, 1)) if "theta" in init else trig.omega(W, t) @ A
            return [{"label": "explicit values", "W": W, "A": A, "theta": theta}]
        if init != "auto":
            why = not_applicable(type(self._init_method(init, self.params)), problem.train)
            if why:  # partly observed data: the start method on the smoothed demonstrations
                return self._smoothed_starts(problem, t, why)
            return [self._fit_start(init, problem, t)]
        spioc = self._init_method("spioc", self.params)
        why = not_applicable(type(spioc), problem.train)
        if why:  # partly observed data: the starts on the smoothed demonstrations, else equal weights
            return self._smoothed_starts(problem, t, why)
        starts = [self._fit_start("spioc", problem, t)]
        ttd = self._init_method("ttd-ioc", self.params)
        if not ttd.skip(problem)[0]:
            try:
                s = self._fit_start("ttd-ioc", problem, t)
            except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError):
                s = None
            if s is not None and np.all(np.isfinite(s["theta"])):
                mean = s["theta"].mean(axis=0)
                starts += [s, {"label": "constant part of " + s["label"], "W": None, "A": None, "theta": mean[None]}]
        return starts

    def _smoothed_starts(self, problem: Problem, t, why: str) -> list[dict]:
        """The ``init`` starts (``"auto"``: spIOC, TTD-IOC and its constant part) fitted on the training
        demonstrations (and, for the start's own selection, the validation ones) reconstructed by the
        smoothing front end (:mod:`iocbench.core.smoothing`), whose
        states also start the hidden endpoint components; equal weights (each at the normalisation
        value) when the smoother or spIOC fails or gives a non-finite estimate."""
        from iocbench.core.smoothing import reconstruct

        val = None
        if problem.val is not None:  # the start method's own selection (TTD-IOC's beta) needs them
            try:
                val = reconstruct(problem.system, problem.val)
            except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError):
                val = None
        try:
            train = reconstruct(problem.system, problem.train)
            starts = self._starts(Problem.build(problem.system, train, val), t)
            if all(np.all(np.isfinite(st["theta"])) for st in starts):
                self.__dict__["_smoothed_x"] = train.x
                return [{**st, "label": f"{st['label']} on the smoothed demonstrations"} for st in starts]
        except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            pass
        theta = np.full((1, problem.system.q), float(problem.normalization.value))
        return [{"label": f"equal weights (the start methods: {why})", "W": None, "A": None, "theta": theta}]

    def _p0(self, problem: Problem, kind: str, start: dict, t):
        """(model, p0, Theta_0 at t) of a start for the model ``kind``."""
        theta = np.broadcast_to(start["theta"], (t.size, problem.system.q))
        if kind == "constant":
            model = self._model(problem, "constant")
            return model, model.pack(theta=theta.mean(axis=0)), np.array(theta)
        W, A = start["W"], start["A"]
        if W is None:  # constant start: W = 1, 2, ..., E rad/s, constant A
            E = int(self.params["E"])
            W = np.clip(np.arange(1.0, E + 1), self.params["omega_min"], self.params["omega_max"])
            A = np.zeros((2 * E + 1, problem.system.q))
            A[0] = theta.mean(axis=0)
        model = self._model(problem, "trig", W.size)
        if A.shape != (2 * W.size + 1, problem.system.q):
            raise ValueError(f"bilevel: init A has shape {A.shape}, expected {(2 * W.size + 1, problem.system.q)}")
        p0 = model.pack(W=W, A=A)
        return model, p0, model.theta(p0, t)

    # -- fitting ----------------------------------------------------------------------
    def _search(self, problem: Problem, model: WeightModel, p0, theta0, t, label: str) -> dict:
        """The prox sequence of LM searches from p0; the chosen one as a dict (with its objective)."""
        p = self.params
        grid = sorted((float(v) for v in p["prox_grid"]), reverse=True)
        objective = TrajectoryObjective(
            problem.system,
            problem.train,
            model,
            p["endpoints"] == "estimated",
            p["prior"],
            0.0,
            theta0,
            x_start=self.__dict__.get("_smoothed_x"),
        )
        P = model.size
        lo, hi = model.bounds(p["omega_min"], p["omega_max"], bool(p["nonneg"]))
        lo = np.r_[lo, np.full(objective.size - P, -np.inf)]
        hi = np.r_[hi, np.full(objective.size - P, np.inf)]
        lifted = False
        if p["nonneg"] and model.theta(p0, t).min() < 0:  # a start with Theta < 0
            p0, lifted = model.lift(p0, t, 0.1 * model.value), True

        def constraints(x):  # Theta >= 0 at the training instants, linearised (trig; constant: box)
            c, G = model.nonneg_rows(x[:P], t)
            return c, np.hstack([G, np.zeros((G.shape[0], x.size - P))])

        x, runs, best = objective.initial(p0), [], None
        for kappa in grid:
            objective.kappa = kappa
            res = levenberg_marquardt(
                objective.evaluate,
                objective.linearize,
                x,
                lo,
                hi,
                constraints if p["nonneg"] and model.kind == "trig" else None,
                int(p["max_iter"]),
                float(p["tol"]),
                cost_floor=EXACT_FLOOR * objective.data_square(),
                deadline=self.__dict__.get("_deadline"),
            )
            x = res.x
            rp = objective._prox_residual(x[:P])
            run = {
                "model": model.kind,
                "start": label + (" (lifted to Theta >= 0)" if lifted else ""),
                "prox": kappa,
                "cost": _finite_or_none(res.cost),
                "data_cost": _finite_or_none(res.cost - float(rp @ rp)),
                "status": res.status,
                "converged": res.converged,
                "iterations": res.iterations,
                "evaluations": res.evaluations,
                "failed_solves": res.failed_solves,
                "p": x[:P].tolist(),
                "val_error": None,
                "x": x.copy(),
            }
            if len(grid) > 1:
                e = float(problem.validation_error(lambda tt, q=x[:P]: model.theta(q, tt)))
                run["val_error"] = _finite_or_none(e)
                if np.isfinite(e) and (best is None or e < runs[best]["val_error"]):
                    best = len(runs)
            runs.append(run)
        chosen = runs[best or 0] if len(grid) > 1 else runs[0]
        if len(grid) > 1 and chosen["val_error"] is None:
            chosen["status"], chosen["converged"] = "every validation forward solve failed", False
        return {"chosen": chosen, "runs": runs, "objective": objective, "model": model}

    def _tried(self, kind: str, starts: list[dict], constant_fit: dict | None, t) -> list[dict]:
        """The starts a model's search runs from. With init="auto": the constant model from every constant
        start (spIOC, the constant part of TTD-IOC's); the trig model from TTD-IOC's, or without it from
        the constant-model fit. Otherwise every start."""
        if self.params["init"] != "auto":
            return list(starts)
        if kind == "constant":
            return [s for s in starts if s["W"] is None] or list(starts)
        trig_starts = [s for s in starts if s["W"] is not None]
        if trig_starts or constant_fit is None:
            return trig_starts or list(starts)
        th = constant_fit["model"].theta(np.asarray(constant_fit["chosen"]["p"]), t[:1])
        return [{"label": "the constant-model fit", "W": None, "A": None, "theta": th}]

    def _candidates(self, problem: Problem) -> list[str]:
        kind = self.params["model"]
        return ["constant", "trig"] if kind == "auto" else [kind]

    def fit(self, problem: Problem) -> Bilevel:
        """Fit on ``problem`` with BLAS limited to one thread (:func:`iocbench.core.threads.limit_blas`):
        its kernels are small products, solves and SVDs (sys2, N = 30, 5 demos: 1.3 s with OpenBLAS's
        default threads on the busy 2-core VM, 0.6 s of it in small SVDs; 0.67 s with one thread)."""
        with limit_blas():
            return self._fit(problem)

    def _fit(self, problem: Problem) -> Bilevel:
        p = self.params
        if len(p["prox_grid"]) > 1 and problem.val is None:
            raise ValueError(
                f"bilevel: the prox search over {len(p['prox_grid'])} values (prox_grid={p['prox_grid']!r}) "
                "needs validation demonstrations (problem.val / --val)"
            )
        t = np.unique(problem.train.t[:, :-1].ravel())
        # every search of this fit (starts, models, prox values) shares one wall-time budget
        self.__dict__["_deadline"] = time.monotonic() + solvebounds.FIT_WALL_TIME
        self.__dict__["_smoothed_x"] = None  # hidden endpoints' start (partly observed data; see _smoothed_start)
        starts = self._starts(problem, t)
        best: dict[str, dict] = {}
        all_runs: list[dict] = []
        for kind in self._candidates(problem):
            tried = self._tried(kind, starts, best.get("constant"), t)
            for s in tried:
                model, p0, theta0 = self._p0(problem, kind, s, t)
                out = self._search(problem, model, p0, theta0, t, s["label"])
                all_runs += out["runs"]
                cost = out["chosen"]["data_cost"]
                if kind not in best or (
                    cost is not None
                    and (best[kind]["chosen"]["data_cost"] is None or cost < best[kind]["chosen"]["data_cost"])
                ):
                    best[kind] = out
        kind, self.selection_ = self._select(problem, best)
        out = best[kind]
        model, chosen, objective = out["model"], out["chosen"], out["objective"]
        self.model_, self.p_ = model, np.asarray(chosen["p"], float)
        if model.kind == "trig":  # frequencies ascending (Theta unchanged), as TTD-IOC reports them
            self.p_ = model.pack(*trig.sort_frequencies(*model.split(self.p_)))
        self.prox_ = chosen["prox"]
        xs = chosen["x"].copy()
        for r in all_runs:
            r.pop("x", None)
        self.endpoints_ = objective.endpoints(xs) if objective.estimate_endpoints else None
        if self.endpoints_ is not None:
            self.endpoints_ = np.stack(self.endpoints_, axis=1)  # (D, 2, n)
        self.runs_ = all_runs
        xs[: model.size] = self.p_
        self.uncertainty_ = self._uncertainty(problem, objective, xs, t)
        floor, noise = self._noise_floor(problem, objective)
        status = "ok" if chosen["converged"] else chosen["status"]
        ratio = None
        if floor is not None and chosen["data_cost"] is not None:
            ratio = chosen["data_cost"] / floor
            if ratio > float(p["poor_fit_ratio"]):  # a search that did not converge says why in brackets
                status = "poor-fit" if status == "ok" else f"poor-fit ({status})"
        self.diagnostics_ = dict(
            status=status,
            iterations=int(sum(r["iterations"] for r in all_runs)),
            objective=chosen["cost"],
            data_objective=chosen["data_cost"],
            noise_floor=floor,
            noise_std_differences=noise,
            objective_over_floor=ratio,
            model=model.kind,
            model_selection=self.selection_,
            prox=self.prox_,
            val_error=chosen["val_error"],
            init=chosen["start"],
            n_starts=len(starts),
            failed_solves=int(sum(r["failed_solves"] for r in all_runs)),
            search=chosen["status"],
        )
        return self

    def _select(self, problem: Problem, best: dict) -> tuple[str, dict]:
        """(kind, record) of the chosen model: validation error when problem.val is given, else BIC."""
        kinds = list(best)
        if len(kinds) == 1:
            return kinds[0], {"by": "fixed", "scores": {kinds[0]: None}}
        scores = {}
        if problem.val is not None and fully_observed(problem.val):
            by = "validation error"
            for k in kinds:
                m, q = best[k]["model"], np.asarray(best[k]["chosen"]["p"], float)
                scores[k] = _finite_or_none(float(problem.validation_error(lambda tt, m=m, q=q: m.theta(q, tt))))
        else:
            by = "BIC"
            for k in kinds:
                obj, c = best[k]["objective"], best[k]["chosen"]["data_cost"]
                n_rows, scale2 = obj.n_rows, obj.scale**2
                floor = EXACT_FLOOR * obj.data_square() / scale2
                scores[k] = None if c is None else bic(c / scale2, n_rows, obj.size, floor)
        finite = [k for k in kinds if scores[k] is not None]
        kind = min(finite, key=lambda k: scores[k]) if finite else kinds[0]
        return kind, {"by": by, "scores": scores}

    def _uncertainty(self, problem: Problem, objective: TrajectoryObjective, x, t) -> dict:
        """Gauss-Newton covariance at x (prox term left out): the ``uncertainty`` record."""
        from iocbench.core import uncertainty as unc

        model, P = objective.model, objective.model.size
        kappa, objective.kappa = objective.kappa, 0.0
        try:
            r, J = objective.residual_and_jacobian(x)
        except RuntimeError as exc:
            return unc.failed("gauss-newton", exc)
        finally:
            objective.kappa = kappa
        names = self._coefficient_names(problem, model)
        per_row = objective.data_square() / (problem.system.n + problem.system.m)
        try:
            gn = unc.gauss_newton(J / objective.scale, r / objective.scale, names, np.arange(P), per_row)
        except ValueError as exc:
            return unc.failed("gauss-newton", exc)
        p = x[:P]
        if model.kind == "constant":
            q, free = model.q, model.free
            std, cov = np.zeros(q), np.zeros((q, q))
            std[free], cov[np.ix_(free, free)] = gn["std"], gn["cov"]
            theta = model.theta(p, t[:1])[0]
            return unc.record("gauss-newton", {**gn, "std": std, "cov": cov}, problem.system.weight_names, theta)
        rec = unc.record("gauss-newton", gn, names, p, t, unc.band(model.jacobian(p, t), gn["cov"]))
        rec["poorly_determined_coefficients"] = rec["poorly_determined"]
        rec["poorly_determined"] = unc.band_poorly(
            model.theta(p, t), rec, problem.system.weight_names, model.norm_index
        )
        return rec

    @staticmethod
    def _coefficient_names(problem: Problem, model: WeightModel) -> list[str]:
        names = problem.system.weight_names
        if model.kind == "constant":
            return [names[j] for j in model.free]
        rows = ["1"] + [f"{f}{e + 1}" for e in range(model.E) for f in ("cos", "sin")]
        return [f"omega{e + 1}" for e in range(model.E)] + [f"{names[j]}:{r}" for j in model.free for r in rows]

    def _noise_floor(self, problem: Problem, objective: TrajectoryObjective):
        """(F at the truth under the noise the data show, that noise's RMS std) or (None, None) when the
        demos are too short (N < 3) to estimate it. See the class docstring."""
        from iocbench.core import uncertainty as unc

        dm = problem.train
        if dm.N + 1 < unc.DIFF3.size:
            return None, None
        mx, mu = objective.mask_x, objective.mask_u
        sx, su = masked_difference_variance(dm.x, mx), masked_difference_variance(dm.u, mu)
        rows = float(mx[:, 1:-1].sum(axis=(0, 1)) @ sx + mu.sum(axis=(0, 1)) @ su)
        if objective.estimate_endpoints:
            rows += objective.rho * float((mx[:, 0].sum(axis=0) + mx[:, -1].sum(axis=0)) @ sx)
        dof = max(objective.n_rows - objective.size, 1) / objective.n_rows
        floor = max(rows / (dm.D * dm.N) * dof, FLOOR_RTOL * objective.data_square())
        return float(floor), float(np.sqrt(np.mean(np.r_[sx, su])))

    # -- the estimate -------------------------------------------------------------------
    def theta(self, t) -> np.ndarray:
        """Theta_hat(t): (len(t), q)."""
        if not hasattr(self, "p_"):
            raise RuntimeError("bilevel is not fitted")
        return self.model_.theta(self.p_, np.asarray(t, dtype=float).reshape(-1))

    @classmethod
    def uses_methods(cls, params: dict) -> tuple[str, ...]:
        """``init="auto"`` fits spIOC and TTD-IOC for its starts."""
        return INIT_METHODS_AUTO if params.get("init") == "auto" else ()

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """The trig model linearised at the estimate (as TTD-IOC's); None for constant weights."""
        if model.get("model") != "trig":
            return None
        return trig.linearised_basis(model["frequencies"], model["A"], t, q, norm_index, value, weight_names)

    def get_state(self) -> dict:
        state = model_state(self.model_, self.p_, self.endpoints_)
        state.update(prox=self.prox_, runs=self.runs_, selection=self.selection_)
        return state

    def set_state(self, state: dict) -> None:
        self.model_, self.p_, self.endpoints_ = model_from_state(state, "bilevel")
        self.prox_ = float(state.get("prox", 0.0))
        self.runs_ = list(state.get("runs", []))
        self.selection_ = state.get("selection")
