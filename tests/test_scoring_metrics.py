"""The IOC metrics, each on cases where its value is known: the scale-free weight error, the regret and
the transfer error (:mod:`iocbench.core.metrics`, ``metrics/``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iocbench import plugins
from iocbench.core.generate import generate_demo_pair
from iocbench.core.metrics import (
    REGRET_TOL,
    regret,
    trajectory_cost,
    validation_report,
    weight_error_scale_free,
)
from iocbench.core.ocp_solution import OCPSolution
from iocbench.metric import ScoringCell, ScoringDemos

RNG = np.random.default_rng(3)


# ---- weight_error_scale_free -------------------------------------------------------------------
@pytest.mark.parametrize("factor", [1.0, 0.01, 3.7, 1e4])
def test_scale_free_error_is_zero_for_any_positive_multiple_of_the_truth(factor):
    true = RNG.uniform(0.1, 2.0, (7, 4))
    assert weight_error_scale_free(factor * true, true) <= 1e-14


def test_scale_free_error_does_not_depend_on_which_weight_was_normalised():
    true = np.array([[1.0, 2.0, 4.0]] * 5)
    hat = true + np.array([0.1, -0.2, 0.05])
    by_first, by_last = hat / hat[0, 0], hat / hat[0, 2] * 4.0
    a, b = weight_error_scale_free(by_first, true), weight_error_scale_free(by_last, true)
    assert a == pytest.approx(b, rel=1e-12) and a > 0.01


def test_scale_free_error_by_hand():
    true = np.array([[1.0, 1.0]])
    hat = np.array([[1.0, 0.0]])  # c = <hat, true> / <hat, hat> = 1: errors (0, 1) over max |true| = 1
    assert weight_error_scale_free(hat, true) == pytest.approx(1.0)
    hat = np.array([[2.0, 1.0]])  # c = 3 / 5: |(1.2, 0.6) - (1, 1)| = (0.2, 0.4)
    assert weight_error_scale_free(hat, true) == pytest.approx(0.4)


def test_scale_free_error_of_an_estimate_opposite_to_the_truth_is_one():
    true = np.array([[1.0, 2.0]])
    assert weight_error_scale_free(-true, true) == pytest.approx(1.0)


def test_scale_free_error_rejects_bad_shapes_and_a_zero_truth():
    with pytest.raises(ValueError, match="shapes differ"):
        weight_error_scale_free(np.ones((2, 3)), np.ones((3, 2)))
    with pytest.raises(ValueError, match="every true weight is zero"):
        weight_error_scale_free(np.ones((2, 3)), np.zeros((2, 3)))


# ---- regret ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sys1_tasks():
    system = plugins.get_system("sys1")
    clean, _ = generate_demo_pair(system, None, 0.1, 30, 3, seed=11)
    return system, clean


def test_trajectory_cost_by_hand():
    system = plugins.get_system("sys1")  # features: squares of the states, then of the inputs
    X = RNG.normal(size=(4, system.n))
    U = RNG.normal(size=(3, system.m))
    theta = RNG.uniform(0.5, 1.5, (3, system.q))
    want = sum(theta[i] @ np.r_[X[i] ** 2, U[i] ** 2] for i in range(3))
    assert trajectory_cost(system, theta, X, U) == pytest.approx(want, rel=1e-12)


def test_regret_of_the_true_weights_is_zero(sys1_tasks):
    system, clean = sys1_tasks
    rep = validation_report(system, clean, lambda t: system.true_theta(None, t))
    out = regret(system, clean, rep["solutions"], clean.theta)
    assert out["reason"] == ""
    assert 0.0 <= out["regret"] <= 1e-10


def test_regret_of_other_weights_is_positive_and_their_true_cost_excess(sys1_tasks):
    system, clean = sys1_tasks
    wrong = system.true_theta(None, [0.0])[0] * np.linspace(0.3, 3.0, system.q)
    rep = validation_report(system, clean, lambda t: np.tile(wrong, (np.size(t), 1)))
    out = regret(system, clean, rep["solutions"], clean.theta)
    d = 0
    best = trajectory_cost(system, clean.theta[d], clean.x[d], clean.u[d])
    got = trajectory_cost(system, clean.theta[d], rep["solutions"][d].X, rep["solutions"][d].U)
    assert out["per_task"][d] == pytest.approx((got - best) / best, rel=1e-12)
    assert out["regret"] > 1e-4


def test_regret_clips_only_negatives_within_the_tolerance(sys1_tasks):
    system, clean = sys1_tasks
    d0 = clean.subset(slice(0, 1))
    best = trajectory_cost(system, d0.theta[0], d0.x[0], d0.u[0])
    # a trajectory whose true cost is lower than the "optimal" one by a factor 1e-10: within tolerance
    tiny = OCPSolution(d0.x[0] * math.sqrt(1 - 1e-10), d0.u[0] * math.sqrt(1 - 1e-10), "ok", 0, "test")
    out = regret(system, d0, [tiny], d0.theta)
    assert out["regret"] == 0.0
    # lower by 1e-6: the reference is not optimal; no value below -REGRET_TOL is ever reported
    big = OCPSolution(d0.x[0] * math.sqrt(1 - 1e-6), d0.u[0] * math.sqrt(1 - 1e-6), "ok", 0, "test")
    out = regret(system, d0, [big], d0.theta)
    assert math.isnan(out["regret"]) and "not optimal" in out["reason"] and REGRET_TOL == 1e-8
    assert best > 0


def test_regret_is_nan_with_a_reason_when_a_solve_failed(sys1_tasks):
    system, clean = sys1_tasks
    failed = OCPSolution(clean.x[0], clean.u[0], "not convex", 0, "test")
    out = regret(system, clean.subset(slice(0, 1)), [failed], clean.theta[:1])
    assert math.isnan(out["regret"]) and "not convex" in out["reason"]


def _context(system, clean, spec=None, options=None):
    return ScoringCell(spec, system, None, options or {}, 5), ScoringDemos(clean, clean, clean, clean, None)


class _Truth:
    def __init__(self, system, factor=1.0):
        self.system, self.factor = system, factor

    def theta(self, t):
        return self.factor * self.system.true_theta(None, np.asarray(t, float).reshape(-1))


def test_regret_metric_is_nan_with_a_reason_where_no_truth_is_known(sys1_tasks):
    system, clean = sys1_tasks
    from dataclasses import replace

    cell, demos = _context(system, replace(clean, theta=None))
    out = plugins.metrics()["regret"]().evaluate(cell, _Truth(system), demos)
    assert "regret" not in out and "no true weights" in out["reason"]
    out = plugins.metrics()["weight_error_scale_free"]().evaluate(cell, _Truth(system), demos)
    assert "no true weights" in out["reason"]


def test_regret_and_scale_free_error_of_a_multiple_of_the_truth_are_zero(sys1_tasks):
    system, clean = sys1_tasks
    cell, demos = _context(system, clean)
    est = _Truth(system, factor=2.5)  # the same optimal trajectories, any positive scale
    assert plugins.metrics()["regret"]().evaluate(cell, est, demos)["regret"] <= 1e-10
    assert plugins.metrics()["weight_error_scale_free"]().evaluate(cell, est, demos)["weight_error_scale_free"] <= 1e-14


# ---- transfer_error ----------------------------------------------------------------------------
class _Spec:
    N, Ts, profile_ref = 20, 0.1, "constant"


def test_transfer_error_of_the_truth_is_at_the_solvers_precision_and_of_a_wrong_estimate_is_not(sys1_tasks):
    system, clean = sys1_tasks
    cell, demos = _context(system, clean, _Spec(), {"transfer_horizons": [0.5, 2.0], "transfer_tasks": 1})
    metric = plugins.metrics()["transfer_error"]()
    assert metric.evaluate(cell, _Truth(system), demos)["transfer_error"] <= 1e-8

    class Wrong(_Truth):
        def theta(self, t):
            th = super().theta(t)
            return th * np.linspace(0.3, 3.0, th.shape[1])

    assert metric.evaluate(cell, Wrong(system), demos)["transfer_error"] > 1e-3


def test_transfer_tasks_have_other_horizons_and_initial_states(sys1_tasks, monkeypatch):
    from iocbench.metrics import transfer_error as te

    system, clean = sys1_tasks
    seen = []
    real = te.transfer_tasks

    def spy(*args):
        demos = real(*args)
        seen.append(demos)
        return demos

    monkeypatch.setattr(te, "transfer_tasks", spy)
    cell, demos = _context(system, clean, _Spec(), {"transfer_horizons": [0.5, 1.5], "transfer_tasks": 2})
    te.TransferError().evaluate(cell, _Truth(system), demos)
    assert [d.N for d in seen] == [10, 30] and all(d.D == 2 for d in seen)
    starts = np.concatenate([d.x[:, 0] for d in seen])
    assert not any(np.allclose(s, c) for s in starts for c in clean.x[:, 0])
