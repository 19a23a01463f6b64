"""sliding-window-kf (methods/sliding_window_kf.py): the paper's "where it fails" trend and the mechanics.

Trend (spring1, Ts = 0.1, N = 60, 10 train / 5 val demos, default parameters window = 20,
q_process = 0.1, r_meas = 1e-2; validation error averaged over seeds 0..5), profiles
nonlin0..nonlin4 = 3 + 1.5 sin(k t): mean e_v = 4.0e-5, 3.0e-2, 4.4e-2, 1.0e-1, 1.1e-1 (monotone;
over seeds 0..2 alone 1.9e-5, 2.7e-2, 3.8e-2, 5.6e-2, 8.5e-2; over seeds 3..5 nonlin3 and nonlin4 swap,
0.144 vs 0.133, so only the six-seed mean is asserted monotone).
"""

import numpy as np
import pytest

from iocbench.generate import generate_demos
from iocbench.methods.sliding_window_kf import SlidingWindowKF, window_starts
from iocbench.methods.spioc import SpIOC
from iocbench.metrics import weight_error
from iocbench.plugins import get_profile, get_system
from iocbench.problem import Problem

TS, N = 0.1, 60
SEEDS = range(6)


def _problem(system, profile, seed, count=15):
    demos = generate_demos(system, get_profile(profile), TS, N, count, seed)
    return Problem.build(system, demos.subset(slice(0, 10)), demos.subset(slice(10, count)))


@pytest.fixture(scope="module")
def spring():
    return get_system("spring1")


def test_validation_error_grows_with_nonlinearity(spring):
    def error(k, seed):
        problem = _problem(spring, f"nonlin{k}", seed)
        return problem.validation_error(SlidingWindowKF().fit(problem).theta)

    ev = np.array([[error(k, s) for s in SEEDS] for k in range(5)]).mean(axis=1)
    print("sliding-window-kf mean validation error nonlin0..4:", ev)
    assert ev[0] < 1e-3  # constant weights: only the filter prior's bias
    assert np.all(np.diff(ev) > 0), ev  # monotone in the order k
    assert ev[4] > 2 * ev[1]


def test_constant_weights_and_one_window_equals_spioc(spring):
    problem = _problem(spring, "nonlin2", 0)
    t = problem.train.t[0, :-1]
    one = SlidingWindowKF(window=N, r_meas=1e-10, p0=1e6).fit(problem)
    np.testing.assert_allclose(one.theta(t), SpIOC().fit(problem).theta(t), rtol=1e-6)
    const = _problem(spring, "nonlin0", 0)
    est = SlidingWindowKF().fit(const)
    assert weight_error(est.theta(t), spring.true_theta(get_profile("nonlin0"), t))["max"] < 1e-3


def test_piecewise_constant_and_extension(spring):
    est = SlidingWindowKF(window=25).fit(_problem(spring, "nonlin1", 0))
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
    base = SlidingWindowKF(window=10).fit(problem)
    smooth = SlidingWindowKF(window=10, smoother=True).fit(problem)
    slide = SlidingWindowKF(window=10, stride=5).fit(problem)
    assert slide.window_starts_.size == 11
    assert not np.allclose(base.theta_windows_, smooth.theta_windows_)
    for est in (base, smooth, slide):
        assert np.all(np.isfinite(est.theta_)) and np.all(est.theta_ >= 0)


def test_fit_does_not_build_the_dense_jacobians(monkeypatch):
    """The windowed fit uses the O(N) adjoint products only: the O(N^2) dense M is never formed."""
    from iocbench import kkt as kkt_module
    from iocbench.plugins import get_profile, get_system

    def refuse(self):
        raise AssertionError("dense M built")

    monkeypatch.setattr(kkt_module.KKTStructure, "M", property(refuse))
    system = get_system("spring1")
    demos = generate_demos(system, get_profile("nonlin1"), 0.1, 40, 3, seed=0)
    est = SlidingWindowKF().fit(Problem.build(system, demos))
    assert est.diagnostics_["status"] == "ok"
