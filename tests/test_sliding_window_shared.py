"""The sliding-window KF's shared work (methods/sliding_window_kf.py): the windows of every stride of one
length measured once, the filters of every process noise advanced together (iocbench/core/kalman.py,
against filterpy, the reference implementation), and the candidate-major validation order."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from iocbench.core.generate import generate_demos
from iocbench.core.kalman import random_walk_filter, random_walk_smoother
from iocbench.core.problem import Problem
from iocbench.core.windows import window_starts
from iocbench.methods.sliding_window_kf import SlidingWindowKF, _take_windows, select_by_validation
from iocbench.plugins import get_profile, get_system

N = 60


@pytest.fixture(scope="module")
def boxed():
    """sys1 with |u| <= 0.3: active input constraints in many windows (10 train / 3 val demos)."""
    system = get_system("sys1", u_low=(-0.3,) * 3, u_high=(0.3,) * 3)
    demos = generate_demos(system, get_profile("theta_m1"), 0.1, N, 13, seed=3)
    return Problem.build(system, demos.subset(slice(0, 10)), demos.subset(slice(10, 13)))


@pytest.mark.parametrize("window", [10, 30])
def test_windows_of_every_stride_measured_once_are_each_strides_own(boxed, window):
    """Each stride's windows taken from the measurements of the union of all strides' starts equal
    the measurements of that stride alone, number for number (also the active-constraint count)."""
    kf = SlidingWindowKF()
    sets = [window_starts(N, window, s) for s in kf.strides(window)]
    every = kf._window_measurements(boxed, window, np.unique(np.concatenate(sets)))
    assert every["n_active"].sum() > 0  # the constraint elimination is exercised
    for stride, starts in zip(kf.strides(window), sets):
        own = kf._window_measurements(boxed, window, starts)
        taken = _take_windows(every, starts, stride)
        for key in ("starts", "centers", "zs", "Hs"):
            np.testing.assert_array_equal(taken[key], own[key], err_msg=key)
        assert taken["n_active"] == int(own["n_active"].sum()) == kf._window_kkt(boxed, starts, window).n_active
        assert taken["stride"] == stride and taken["window"] == window


def test_taking_windows_that_were_not_measured_is_refused(boxed):
    every = SlidingWindowKF()._window_measurements(boxed, 10, np.array([0, 10, 20]))
    with pytest.raises(ValueError, match=r"window starts \[0, 5\] are not all among \[0, 10, 20\]"):
        _take_windows(every, np.array([0, 5]), 5)
    with pytest.raises(ValueError, match="not all among"):
        _take_windows(every, np.array([30]), 10)


def _filterpy(zs, Hs, x0, p0, q, r, smoother):
    k = x0.size
    kf = KalmanFilter(dim_x=k, dim_z=k)
    kf.x, kf.P, kf.F, kf.Q = x0.reshape(k, 1).copy(), p0 * np.eye(k), np.eye(k), q * np.eye(k)
    means, covs, _, _ = kf.batch_filter([z.reshape(k, 1) for z in zs], Hs=list(Hs), Rs=[r * np.eye(k)] * len(zs))
    if smoother:
        means, covs, _, _ = kf.rts_smoother(means, covs)
    return means[:, :, 0], covs


def test_batched_random_walk_filter_and_smoother_are_filterpys():
    """The stacked numpy filter and RTS smoother give filterpy's means and covariances (to 1e-10) for
    every process noise of a batch, on random measurements with rank-deficient and zero matrices."""
    rng = np.random.default_rng(3)
    W, k = 25, 4
    Hs = rng.normal(size=(W, k, k))
    Hs[3, 2:] = 0.0  # a window measuring two directions only
    Hs[7] = 0.0  # a window without information
    zs = rng.normal(size=(W, k))
    qs, x0 = [0.0, 1e-4, 0.1, 1e4], rng.normal(size=k)
    fm, fc = random_walk_filter(zs, Hs, x0, 100.0, qs, 1e-2)
    sm, sc = random_walk_smoother(fm, fc, qs)
    assert fm.shape == (len(qs), W, k) and sc.shape == (len(qs), W, k, k)
    for i, q in enumerate(qs):
        for smooth, (m, c) in ((False, (fm[i], fc[i])), (True, (sm[i], sc[i]))):
            ref_m, ref_c = _filterpy(zs, Hs, x0, 100.0, q, 1e-2, smooth)
            np.testing.assert_allclose(m, ref_m, rtol=0, atol=1e-10 * np.abs(ref_m).max())
            np.testing.assert_allclose(c, ref_c, rtol=0, atol=1e-10 * np.abs(ref_c).max())
    assert np.abs(sm[1] - fm[1]).max() > 1e-3  # the smoother changes the estimate (the test can fail)


def test_filter_grid_is_the_filterpy_reference_on_a_problem(boxed):
    """Every (smoother, q_process) candidate of the batched filter has the filterpy path's weights and
    standard deviations (to 1e-10) on a problem's window measurements."""
    kf = SlidingWindowKF()
    prep = kf._measurements(boxed, 10, 5)
    qs = [0.0, 1e-2, 1e6]
    grid = kf._filter_grid(boxed, prep, qs, [False, True])
    assert set(grid) == {(sm, q) for sm in (False, True) for q in qs}
    for (sm, q), got in grid.items():
        ref = kf._filter(boxed, prep, q, sm)
        assert (got["q_process"], got["smoother"]) == (q, sm)
        for key in ("theta", "std"):
            np.testing.assert_allclose(got[key], ref[key], rtol=0, atol=1e-10 * np.abs(ref[key]).max(), err_msg=key)


def test_validation_visits_candidates_in_order_and_demos_by_the_best_error():
    """select_by_validation evaluates one candidate's demos in a row, the candidates in ``order``, and
    after the first complete candidate its demos in decreasing order of the best candidate's errors."""
    err = np.array([[0.5, 0.1, 0.9], [0.2, 0.3, 0.1], [5.0, 5.0, 5.0], [0.2, 0.3, 0.1]])
    calls = []
    out = select_by_validation(4, 3, lambda c, d: calls.append((c, d)) or err[c, d], order=[1, 0, 2, 3])
    # candidate 1 first (demos 0, 1, 2), then the others with demo 1 (its largest error) first
    assert calls[:3] == [(1, 0), (1, 1), (1, 2)] and calls[3] == (0, 1)
    assert [c for c, _ in calls] == sorted((c for c, _ in calls), key=[1, 0, 2, 3].index)  # candidate-major
    assert calls.count((2, 1)) == 1 and [c for c, _ in calls].count(2) == 1  # 5.0 > 3 x 0.2: pruned at once
    assert out[2] == (None, pytest.approx(5.0 / 3))
    assert out[1][0] == pytest.approx(0.2) and out[3][0] == pytest.approx(0.2)  # a tie is computed in full
    assert int(np.argmin([np.inf if e is None else e for e, _ in out])) == 1


@pytest.mark.parametrize("order", [[0, 0, 1], [0, 2], [1, 2, 3]])
def test_validation_order_must_be_a_permutation(order):
    with pytest.raises(ValueError, match=r"order=\[.*\] is not a permutation of 0..2"):
        select_by_validation(3, 2, lambda c, d: 1.0, order=order)


def test_pruned_selection_is_the_exhaustive_one_in_any_order():
    """In any candidate order the choice and every computed error are the exhaustive evaluation's, and
    each pruned candidate's bound lies below its error and above the chosen one's (random tables)."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        n, D = int(rng.integers(1, 9)), int(rng.integers(1, 6))
        err = np.round(rng.exponential(1.0, (n, D)) * rng.choice([1.0, 100.0], (n, 1)), 1)
        err[rng.random((n, D)) < 0.05] = np.nan
        order = rng.permutation(n).tolist()
        calls = []
        out = select_by_validation(n, D, lambda c, d, calls=calls, err=err: calls.append((c, d)) or err[c, d], order)
        full = [float(np.mean(err[c])) for c in range(n)]
        finite = [c for c in range(n) if np.isfinite(full[c])]
        want = min(finite, key=lambda c: (full[c], c)) if finite else 0
        got = int(np.argmin([np.inf if e is None or not np.isfinite(e) else e for e, _ in out]))
        assert got == want and len(set(calls)) == len(calls)
        for c, (e, bound) in enumerate(out):
            if e is not None:
                assert e == full[c] or (np.isnan(e) and np.isnan(full[c]))
            if bound is not None:
                assert full[want] < bound and (bound <= full[c] * (1 + 1e-12) or np.isnan(full[c]))


@pytest.mark.parametrize("window, stride", [(10, 1), (30, 15), (60, 1)])
def test_window_rows_from_the_whole_horizon_gradients_are_the_windows_own(window, stride):
    """Bellman's principle: each window's projected constant-weight rows taken from the demos'
    whole-horizon gradients equal constant_system on the cut windows (sys2, no active constraints),
    to rounding of the rows' scale; the rows of the cut windows' costs only, unprojected, would not."""
    system = get_system("sys2")
    demos = generate_demos(system, get_profile("theta_m1"), 0.1, N, 10, seed=1)
    prob = Problem.build(system, demos)
    kf = SlidingWindowKF()
    starts = window_starts(N, window, stride)
    wk = kf._window_kkt(prob, starts, window)
    assert wk.n_active == 0
    A, b, _ = wk.constant_system(prob.norm_index, prob.normalization.value)
    A2, b2 = kf._window_rows(prob, wk, starts, window)
    np.testing.assert_allclose(A2.reshape(A.shape), A, rtol=0, atol=1e-12 * np.abs(A).max())
    np.testing.assert_allclose(b2.reshape(b.shape), b, rtol=0, atol=1e-12 * np.abs(b).max())
    if window < N:  # before projection the later costs are in the rows: the projection removes them
        from iocbench.methods.sliding_window_kf import _demo_gradients

        GA, _ = _demo_gradients(prob)
        dd = np.tile(np.arange(10), starts.size)[:, None]
        rows = np.repeat(starts, 10)[:, None] * system.m + np.arange(window * system.m)
        raw = GA[dd, rows].reshape(A.shape)
        assert np.abs(raw - A).max() > 1e-3 * np.abs(A).max()


def test_windows_with_active_constraints_keep_the_cut_windows_rows(boxed):
    """With active constraints the measurements are those of constant_system on the cut windows, number
    for number (a window the constraints explain entirely is rounding noise: it must not move)."""
    kf = SlidingWindowKF()
    starts = window_starts(N, 3, 1)
    wk = kf._window_kkt(boxed, starts, 3)
    assert wk.n_active > 0
    got = kf._window_measurements(boxed, 3, starts)
    A, b, C = wk.constant_system(boxed.norm_index, boxed.normalization.value)
    D, Mm, p = boxed.train.D, wk.Nm, boxed.system.q - 1
    Hw, yw = A.reshape(starts.size, D * Mm, p), b.reshape(starts.size, D * Mm)
    for w in [0, 11, starts.size - 1]:
        Cw = C[w * D * Mm : (w + 1) * D * Mm]
        Cw = Cw[:, np.any(Cw != 0, axis=0)]
        U = np.linalg.svd(Cw, full_matrices=False)[0] if Cw.shape[1] else np.zeros((D * Mm, 0))
        s = np.linalg.svd(Cw, compute_uv=False) if Cw.shape[1] else np.zeros(0)
        U = U[:, s > s.max(initial=0.0) * max(Cw.shape) * np.finfo(float).eps]
        H, y = Hw[w] - U @ (U.T @ Hw[w]), yw[w] - U @ (U.T @ yw[w])
        scale = np.sqrt(np.sum(H * H) / p)
        Qr, R = np.linalg.qr(H / scale)
        np.testing.assert_array_equal(got["Hs"][w][: R.shape[0]], R)
        np.testing.assert_array_equal(got["zs"][w][: R.shape[0], 0], Qr.T @ (y / scale))
