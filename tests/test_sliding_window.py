"""sliding-window-kf (methods/sliding_window_kf.py): selection of window and process noise on the
validation demos, the sliding (stride 1) windows, the paper's fixed-block construction and the mechanics.

Fixed blocks (spring1, Ts = 0.1, N = 60, 10 train / 5 val demos, window = 20 = stride, q_process =
0.1, r_meas = 1e-2; validation error averaged over seeds 0..5), profiles nonlin0..nonlin4 =
3 + 1.5 sin(k t): mean e_v = 4.0e-5, 3.0e-2, 4.4e-2, 1.0e-1, 1.1e-1 (over seeds 3..5 nonlin3 and
nonlin4 swap, so only first < second < last is asserted).
"""

import numpy as np
import pytest

from iocbench.core.generate import generate_demos
from iocbench.core.metrics import weight_error
from iocbench.core.problem import Problem
from iocbench.core.windows import window_starts
from iocbench.methods.sliding_window_kf import SlidingWindowKF, select_by_validation
from iocbench.methods.spioc import SpIOC
from iocbench.plugins import get_profile, get_system

TS, N = 0.1, 60
SEEDS = range(6)


def _problem(system, profile, seed, count=15):
    demos = generate_demos(system, get_profile(profile), TS, N, count, seed)
    return Problem.build(system, demos.subset(slice(0, 10)), demos.subset(slice(10, count)))


@pytest.fixture(scope="module")
def spring():
    return get_system("spring1")


def _least_error(table):
    """The candidate of least validation error among those computed in full; every pruned one's lower
    bound of its error exceeds that error (so it could not have been chosen)."""
    done = [r for r in table if r["val_error"] is not None]
    best = min(done, key=lambda r: r["val_error"])
    assert all(r["val_error_bound"] > best["val_error"] for r in table if r["val_error"] is None)
    return best


def test_pruned_selection_is_the_exhaustive_one():
    """select_by_validation picks what evaluating every candidate on every demo picks (the first of the
    least mean error; NaN never wins; ties to the first), with fewer demo solves, on random tables."""
    rng = np.random.default_rng(0)
    solved = exhaustive = 0
    for trial in range(200):
        n, D = int(rng.integers(1, 9)), int(rng.integers(1, 6))
        err = np.round(rng.exponential(1.0, (n, D)) * rng.choice([1.0, 100.0], (n, 1)), 1)  # rounding: ties
        err[rng.random((n, D)) < 0.05] = np.nan
        if trial % 7 == 0:
            err[:] = np.nan
        calls = []
        out = select_by_validation(n, D, lambda c, d, calls=calls, err=err: calls.append((c, d)) or err[c, d])
        full = [np.mean(err[c]) for c in range(n)]
        finite = [c for c in range(n) if np.isfinite(full[c])]
        want = min(finite, key=lambda c: (full[c], c)) if finite else 0
        got = int(np.argmin([np.inf if e is None or not np.isfinite(e) else e for e, _ in out]))
        assert got == want and len(set(calls)) == len(calls) <= n * D
        solved, exhaustive = solved + len(calls), exhaustive + n * D
        for c, (e, bound) in enumerate(out):
            if e is not None:
                assert e == full[c] or (np.isnan(e) and np.isnan(full[c]))
            if bound is not None:
                assert full[want] < bound and (bound <= full[c] * (1 + 1e-12) or np.isnan(full[c]))
    assert solved < 0.8 * exhaustive  # the pruning saves solves


def test_selection_on_validation_demos(spring):
    """window and q_process are selected on the validation demos: the chosen pair has the smallest
    validation error of the grid, the record lists every candidate, and the window slides by 1."""
    problem = _problem(spring, "nonlin1", 0)
    est = SlidingWindowKF(window_grid=[10, 20, 30], q_grid=[1e-3, 1e-1], stride=1).fit(problem)
    table = est.selection_
    assert len(table) == 6 and {r["window"] for r in table} == {10, 20, 30}
    best = _least_error(table)
    assert (est.window_, est.q_process_) == (best["window"], best["q_process"])
    assert est.diagnostics_["val_error"] == pytest.approx(problem.validation_error(est.theta), rel=1e-9)
    np.testing.assert_array_equal(est.window_starts_, np.arange(N - est.window_ + 1))  # stride 1
    skip, reason = SlidingWindowKF().skip(Problem.build(spring, problem.train))
    assert skip and "validation" in reason


def test_overlap_and_smoother_are_selected_on_validation_demos(spring):
    """stride="select" tries every overlap of overlap_grid per window (1 step, half a window, disjoint
    blocks; the whole-horizon window once), smoother=None tries filter and smoother; the choice is the
    candidate of least validation error."""
    problem = _problem(spring, "nonlin1", 0)
    est = SlidingWindowKF(window_grid=[10, 20, N], q_grid=[1e-4, 1e-2], smoother=None).fit(problem)
    table = est.selection_
    pairs = {(10, 1), (10, 5), (10, 10), (20, 1), (20, 10), (20, 20), (N, 1)}
    assert {(r["window"], r["stride"]) for r in table} == pairs
    assert {r["smoother"] for r in table} == {False, True} and len(table) == 7 * 2 * 2
    best = _least_error(table)
    chosen = (est.window_, est.stride_, est.smoother_, est.q_process_)
    assert chosen == (best["window"], best["stride"], best["smoother"], best["q_process"])
    assert est.window_starts_[1] - est.window_starts_[0] == est.stride_


def test_default_grid_reaches_spioc_on_a_slowly_varying_weight(spring):
    """The defaults contain the whole-horizon window (spIOC's model): on nonlin1 (one slow period)
    the tuned window's held-out error is not worse than constant weights (seed 0, 10 / 5 / 5 demos)."""
    demos = generate_demos(spring, get_profile("nonlin1"), TS, N, 20, 0)
    train, val, test = demos.subset(slice(0, 10)), demos.subset(slice(10, 15)), demos.subset(slice(15, 20))
    problem, held_out = Problem.build(spring, train, val), Problem.build(spring, train, test)
    est = SlidingWindowKF().fit(problem)
    assert {r["window"] for r in est.selection_} >= {3, N}
    assert held_out.validation_error(est.theta) <= held_out.validation_error(SpIOC().fit(problem).theta)


def test_old_fixed_blocks_trend(spring):
    """The paper's construction with fixed blocks (window = 20, stride = window, q_process = 0.1):
    the validation error grows from constant weights to the fastest profile (6-seed mean)."""

    def error(k, seed):
        problem = _problem(spring, f"nonlin{k}", seed)
        est = SlidingWindowKF(window=20, stride=None, q_process=0.1, smoother=False).fit(problem)
        return problem.validation_error(est.theta)

    ev = np.array([[error(k, s) for s in SEEDS] for k in (0, 1, 4)]).mean(axis=1)
    assert ev[0] < 1e-3 and ev[2] > 2 * ev[1] > 0, ev


def test_constant_weights_and_one_window_equals_spioc(spring):
    problem = _problem(spring, "nonlin2", 0)
    t = problem.train.t[0, :-1]
    one = SlidingWindowKF(window=N, q_process=0.1, r_meas=1e-10, p0=1e6).fit(problem)
    np.testing.assert_allclose(one.theta(t), SpIOC().fit(problem).theta(t), rtol=1e-6)
    const = _problem(spring, "nonlin0", 0)
    est = SlidingWindowKF(window=20, q_process=0.1).fit(const)
    assert weight_error(est.theta(t), spring.true_theta(get_profile("nonlin0"), t))["max"] < 1e-3


def test_piecewise_constant_and_extension(spring):
    est = SlidingWindowKF(window=25, stride=None, q_process=0.1).fit(_problem(spring, "nonlin1", 0))
    np.testing.assert_array_equal(est.window_starts_, [0, 25, 35])
    t = np.array([-10.0, 0.0, 2.4, 2.6, 5.9, 99.0])
    th = est.theta(t)
    assert th.shape == (6, spring.q)
    w = est.theta_windows_
    np.testing.assert_array_equal(th, w[[0, 0, 0, 1, 2, 2]])
    assert np.all(th[:, spring.weight_names.index("x")] == 5.0)  # normalised weight fixed


def test_window_starts():
    assert window_starts(60, 20, 20).tolist() == [0, 20, 40]
    assert window_starts(60, 25, 25).tolist() == [0, 25, 35]
    assert window_starts(10, 4, 3).tolist() == [0, 3, 6]
    assert window_starts(10, 10, 10).tolist() == [0]


@pytest.mark.parametrize(
    "bad",
    [
        {"window": 0},
        {"window": 2.5},
        {"window": True},
        {"stride": 0},
        {"q_process": -1.0},
        {"r_meas": 0.0},
        {"p0": float("inf")},
        {"smoother": "yes"},
        {"stride": "sometimes"},
        {"overlap_grid": [1.5]},
        {"window_grid": []},
        {"q_grid": [-1.0]},
    ],
)
def test_rejects_bad_parameters(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SlidingWindowKF(**bad)


def test_window_longer_than_N_or_uninformative_is_skipped(spring):
    problem = _problem(spring, "nonlin1", 0)
    skip, reason = SlidingWindowKF(window=N + 1).skip(problem)
    assert skip and f"window={N + 1}" in reason and f"N={N}" in reason
    with pytest.raises(ValueError, match="window=61"):
        SlidingWindowKF(window=N + 1).fit(problem)
    skip, reason = SlidingWindowKF(window=2).skip(problem)  # 2 steps x 1 input <= n = 2
    assert skip and "window=2" in reason


def test_smoother_and_overlap_run(spring):
    problem = _problem(spring, "nonlin2", 1)
    base = SlidingWindowKF(window=10, stride=None, q_process=0.1, smoother=False).fit(problem)
    smooth = SlidingWindowKF(window=10, stride=None, q_process=0.1, smoother=True).fit(problem)
    slide = SlidingWindowKF(window=10, stride=5, q_process=0.1).fit(problem)
    assert slide.window_starts_.size == 11
    assert not np.allclose(base.theta_windows_, smooth.theta_windows_)
    for est in (base, smooth, slide):
        assert np.all(np.isfinite(est.theta_)) and np.all(est.theta_ >= 0)


def test_fit_does_not_build_the_dense_jacobians(monkeypatch):
    """The windowed fit uses the O(N) adjoint products only: the O(N^2) dense M is never formed."""
    from iocbench.core import kkt as kkt_module
    from iocbench.plugins import get_profile, get_system

    def refuse(self):
        raise AssertionError("dense M built")

    monkeypatch.setattr(kkt_module.KKTStructure, "M", property(refuse))
    system = get_system("spring1")
    demos = generate_demos(system, get_profile("nonlin1"), 0.1, 40, 3, seed=0)
    est = SlidingWindowKF(window=20, stride=1, q_process=0.1).fit(Problem.build(system, demos))
    assert est.diagnostics_["status"] == "ok"


def test_linear_basis_is_the_fitted_model(spring):
    """The identifiability hook: basis @ (the fitted free weights per window) + offset = theta_ at the data."""
    problem = _problem(spring, "nonlin2", 0)
    est = SlidingWindowKF(window=20, q_process=0.1).fit(problem)
    t = problem.train.t[:, :-1]
    j0 = problem.norm_index
    basis, offset, names = SlidingWindowKF.linear_basis(
        est.get_state(), t, spring.q, j0, problem.normalization.value, spring.weight_names
    )
    idx = sorted({int(n.split("@w")[1]) for n in names})
    z = est.theta_windows_[idx][:, [j for j in range(spring.q) if j != j0]].ravel()
    np.testing.assert_allclose(basis @ z + offset, np.broadcast_to(est.theta(t[0]), basis.shape[:3]), atol=1e-12)


@pytest.mark.parametrize("window, stride", [(10, 1), (10, 5), (30, 30), (60, 1)])
def test_window_kkt_is_the_kkt_of_the_cut_windows(spring, window, stride):
    """The windows' KKT structure sliced from the local derivatives at the training points equals
    build_kkt on the cut sub-demonstrations, number for number."""
    from iocbench.core.kkt import build_kkt
    from iocbench.methods.sliding_window_kf import cut_windows

    prob = _problem(spring, "nonlin2", 0)
    starts = window_starts(prob.train.N, window, stride)
    fast = SlidingWindowKF()._window_kkt(prob, starts, window)
    ref = build_kkt(prob.system, cut_windows(prob.train, starts, window))
    for name in ("t", "fx", "fu", "px", "pu", "JN", "Q", "g", "active"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    assert len(fast.Gp) == len(ref.Gp) and all(np.array_equal(a, b) for a, b in zip(fast.Gp, ref.Gp))
