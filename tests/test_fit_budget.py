"""Every iterative fit is bounded by iterations and by a wall-time budget (solvebounds.FIT_WALL_TIME):
past the budget bilevel's Levenberg-Marquardt searches and single-level's prox sequence stop at the
best point so far with a status saying so (asserted on statuses and iteration counts, not on times)."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from iocbench.core import solvebounds
from iocbench.core.generate import generate_demos
from iocbench.core.problem import Problem
from iocbench.methods.bilevel.lm import levenberg_marquardt
from iocbench.plugins import get_profile, get_system, method_class

Bilevel = method_class("bilevel")
SingleLevel = method_class("single-level")


def _least_squares(n: int = 6):
    rng = np.random.default_rng(0)
    A, b = rng.normal(size=(20, n)), rng.normal(size=20)

    def evaluate(x):
        r = A @ x - b
        return SimpleNamespace(cost=float(r @ r), ok=True, status="ok", r=r)

    return evaluate, (lambda x, ev: (A.T @ ev.r, A.T @ A)), np.zeros(n), np.full(n, -np.inf), np.full(n, np.inf)


def test_lm_past_its_deadline_stops_with_the_budget_status_at_the_start():
    evaluate, linearize, x0, lo, hi = _least_squares()
    res = levenberg_marquardt(evaluate, linearize, x0, lo, hi, deadline=time.monotonic() - 1.0)
    assert res.status == solvebounds.FIT_BUDGET_STATUS
    assert res.iterations == 0 and not res.converged
    np.testing.assert_array_equal(res.x, x0)


def test_lm_within_its_deadline_converges_as_without_one():
    evaluate, linearize, x0, lo, hi = _least_squares()
    free = levenberg_marquardt(evaluate, linearize, x0, lo, hi)
    bounded = levenberg_marquardt(evaluate, linearize, x0, lo, hi, deadline=time.monotonic() + 3600.0)
    assert free.converged and bounded.converged
    assert bounded.iterations == free.iterations and bounded.status == free.status


def _tiny(noise: float = 0.0):
    """spring1, N = 20, 3 training and 2 validation demos (nonlin1, seed 7), as bilevel's contract tests."""
    system = get_system("spring1")
    demos = generate_demos(system, get_profile("nonlin1"), 0.1, 20, 5, seed=7, noise=noise)
    return Problem.build(system, demos.subset(slice(0, 3)), demos.subset(slice(3, 5)))


def test_a_bilevel_fit_past_its_budget_ends_with_the_budget_status(monkeypatch):
    monkeypatch.setattr(solvebounds, "FIT_WALL_TIME", 0.0)  # used up before the first iteration
    est = Bilevel(init="auto", model="auto", prox_grid=[1e-3, 0.0]).fit(_tiny())
    assert solvebounds.FIT_BUDGET_STATUS in est.diagnostics_["status"]
    assert est.diagnostics_["iterations"] == 0
    assert len(est.runs_) >= 2 and all(r["status"] == solvebounds.FIT_BUDGET_STATUS for r in est.runs_)
    assert np.all(np.isfinite(est.theta(np.linspace(0, 2, 5))))  # the start: an estimate, not a crash


def test_single_level_past_its_budget_stops_the_prox_sequence(monkeypatch):
    monkeypatch.setattr(solvebounds, "FIT_WALL_TIME", 1e-6)  # > 0: it is Ipopt's max_wall_time too
    est = SingleLevel(prox_grid=[1e-2, 1e-3, 0.0]).fit(_tiny(noise=0.01))
    assert len(est.runs_) == 1  # the first prox value runs, then the used-up budget stops the sequence
    assert est.diagnostics_["status"].startswith(solvebounds.FIT_BUDGET_STATUS)
    assert "after 1 of 3 prox values" in est.diagnostics_["status"]


def test_single_level_ipopt_calls_get_the_budget_as_their_wall_time(monkeypatch):
    from iocbench.methods.single_level import nlp

    monkeypatch.setattr(solvebounds, "FIT_WALL_TIME", 7.0)
    assert nlp.options(500, 1e-10)["ipopt.max_wall_time"] == 7.0
    monkeypatch.setattr(solvebounds, "FIT_WALL_TIME", 1e9)
    assert nlp.options(500, 1e-10)["ipopt.max_wall_time"] == solvebounds.MAX_WALL_TIME


def test_a_single_level_ipopt_call_past_the_budget_ends_with_ipopts_wall_time_status(monkeypatch):
    """sys1, constant weights, N = 30, 5 demos, noise 1e-2: unbounded the fit converges after some Ipopt
    iterations; with a 1 ms budget Ipopt stops at its wall time, with its status, after fewer (the
    solver is cached per option set, so the budget builds its own)."""
    system = get_system("sys1")
    demos = generate_demos(system, get_profile("constant"), 0.1, 30, 5, seed=3, noise=0.01)
    prob = Problem.build(system, demos)
    free = SingleLevel().fit(prob)
    assert free.diagnostics_["status"] == "ok" and free.diagnostics_["iterations"] > 1
    monkeypatch.setattr(solvebounds, "FIT_WALL_TIME", 1e-3)  # far below one iteration of this NLP
    bounded = SingleLevel().fit(prob)
    assert bounded.diagnostics_["status"] == "Maximum_WallTime_Exceeded"
    assert bounded.diagnostics_["iterations"] < free.diagnostics_["iterations"]
