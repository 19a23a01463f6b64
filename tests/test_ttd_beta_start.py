"""Where TTD-IOC's searches begin at each beta (parameter ``beta_start``, methods/ttd_ioc/method.py) and the
sharing of coinciding searches (``fit_varpro``, ``same_start`` in methods/ttd_ioc/varpro.py).

- "continue" (default) begins each later beta at every start's end point of the previous beta and gives
  the estimates of "grid" (every beta from the frequency grid) with fewer inner solves on the
  acceptance case (sys1, theta_m1, Ts = 0.1 s, N = 60, 10 training and 5 validation demos);
- starts that coincide to SAME_START_RTOL are searched once (the copy records which start it shares),
  starts further apart are searched each.
"""

import numpy as np
import pytest

import iocbench.methods.ttd_ioc.varpro as varpro
from iocbench.core import trig
from iocbench.plugins import method_class

TTD = method_class("ttd-ioc")


@pytest.fixture(scope="module")
def prob(acceptance_problem):
    return acceptance_problem


def test_same_start_tolerance():
    W = np.array([2.0, 3.0])
    assert varpro.same_start(W, W + 1e-10)
    assert not varpro.same_start(W, W + np.array([0.0, 1e-7]))
    assert not varpro.same_start(W, np.array([2.0, 3.5]))


def test_coinciding_starts_share_one_search(prob, count_inner_solves):
    setup = varpro.TTDSetup.from_problem(prob, 2)
    lw = setup.lasso_weights(0.01, True)
    starts = np.array([[2.0, 3.0], [2.0, 3.0 + 1e-11], [0.5, 2.5], [2.0, 3.0 + 1e-6]])
    calls = count_inner_solves()
    best, runs = varpro.fit_varpro(setup, starts, lw, True, 0.05, 5.0)
    shared_calls = len(calls)
    assert [r.shared for r in runs] == [None, 0, None, None]
    assert runs[1].iterations == 0 and np.array_equal(runs[1].W, runs[0].W)
    np.testing.assert_array_equal(runs[1].W0, starts[1])  # the copy keeps its own start point
    assert runs[3].iterations > 0  # 1e-6 away: searched (and ends at the same optimum)
    np.testing.assert_allclose(runs[3].W, runs[0].W, rtol=0, atol=1e-7)
    calls.clear()
    varpro.fit_varpro(varpro.TTDSetup.from_problem(prob, 2), starts[[0, 2, 3]], lw, True, 0.05, 5.0)
    assert shared_calls == len(calls)  # the shared start cost no inner solve


def test_continuation_gives_the_grid_estimates_with_fewer_inner_solves(prob, count_inner_solves):
    out = {}
    for mode in ("grid", "continue"):
        calls = count_inner_solves()
        est = TTD(beta_f=0.02, beta_s=0.01, beta_start=mode).fit(prob)
        out[mode] = (est, len(calls))
    (grid, n_grid), (cont, n_cont) = out["grid"], out["continue"]
    t = prob.train.t[0, :-1]
    assert cont.beta_ == grid.beta_
    scale = np.abs(grid.theta(t)).max()
    np.testing.assert_allclose(cont.theta(t), grid.theta(t), rtol=0, atol=1e-8 * scale)
    for new, old in zip(cont.per_beta_, grid.per_beta_):
        th_new = trig.omega(np.asarray(new["frequencies"]), t) @ np.asarray(new["A"])
        th_old = trig.omega(np.asarray(old["frequencies"]), t) @ np.asarray(old["A"])
        np.testing.assert_allclose(th_new, th_old, rtol=0, atol=1e-8 * np.abs(th_old).max())
        assert new["objective"] <= old["objective"] * (1 + 1e-12) + 1e-20
    for e in grid.per_beta_:  # grid: every search begins at its grid start
        assert all(r["W_init"] == r["W0"] and r["shared"] is None for r in e["starts"])
    first, later = cont.per_beta_[0], cont.per_beta_[1:]
    assert all(r["W_init"] == r["W0"] for r in first["starts"])
    for prev, e in zip(cont.per_beta_, later):  # continue: each start begins where it ended at the beta before
        for a, b in zip(prev["starts"], e["starts"]):
            assert b["W_init"] == a["W"] and b["W0"] == a["W0"]
    assert any(r["shared"] is not None for e in later for r in e["starts"])  # the starts met at beta = 0
    assert n_cont <= 0.5 * n_grid, (n_cont, n_grid)
