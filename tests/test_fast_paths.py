"""The fast paths give the optimum of the paths they replace (sys1, theta_m1, Ts = 0.1 s, N = 60,
10 training demos seed 1, 5 validation demos seed 2; the acceptance case of tests/conftest.py).

- TTD-IOC: the compressed, D-independent inner system (methods/ttd_ioc/gram.py) against the D*Nm
  full rows, at a fixed W (objective, gradient, z) and for a whole varpro fit (W, Theta at the
  training instants, validation error);
- the feature Gram of the KKT structure against the dense projected Jacobians;
- per-step KKT (row-compressed, least squares when feasible) against the exact bounded solver on the
  dense rows, as the method solved it before;
- iocbench.core.threads: the BLAS limit applies inside and is undone after.
"""

import dataclasses

import numpy as np
import pytest

from iocbench.core import trig
from iocbench.core.generate import generate_demos
from iocbench.core.kkt import feature_gram, forward_sweep
from iocbench.core.lstsq import bounded_lstsq
from iocbench.core.problem import Problem
from iocbench.methods.per_step_kkt import PerStepKKT
from iocbench.methods.ttd_ioc.gram import CompressedSystem
from iocbench.methods.ttd_ioc.varpro import TTDSetup, fit_varpro, inner_solve
from iocbench.plugins import get_profile, get_system, method_class


@pytest.fixture(scope="module")
def prob(acceptance_problem):
    return acceptance_problem


def test_feature_gram_equals_dense_projected_jacobians(prob):
    kkt = prob.kkt
    Mp = kkt.Mp.reshape(kkt.D * kkt.Nm, -1)
    fg = feature_gram(kkt)
    np.testing.assert_allclose(fg.G, Mp.T @ Mp, rtol=0, atol=1e-13 * np.abs(Mp.T @ Mp).max())
    assert fg.digits_lost < 1
    V = np.random.default_rng(0).normal(size=(kkt.D, kkt.Nm, 3))
    F = forward_sweep(kkt.fx, kkt.fu, kkt.px, kkt.pu, V)
    dense = np.einsum("dkiq,dkc->diqc", kkt.M, V)
    np.testing.assert_allclose(F, dense, rtol=0, atol=1e-12 * np.abs(dense).max())


def test_compressed_inner_solve_matches_full_rows(prob):
    fast, full = TTDSetup.from_problem(prob, 2), TTDSetup.from_problem(prob, 2, compress=False)
    assert fast.compressed is not None and full.compressed is None
    assert fast.grid_is_tu and not full.grid_is_tu  # Omega(W, tu) computed once per inner solve serves both
    assert fast.compressed.rank <= prob.kkt.N * (prob.kkt.q - 1) < prob.kkt.D * prob.kkt.Nm
    lw = fast.lasso_weights(0.0, True)
    for W, nonneg in (([1.0, 2.2], True), ([2.0, 3.0], False), ([0.7, 1.9], True)):
        a, b = inner_solve(fast, W, lw, nonneg), inner_solve(full, W, lw, nonneg)
        assert a.method == b.method
        np.testing.assert_allclose(a.objective, b.objective, rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(a.grad, b.grad, rtol=1e-7, atol=1e-12)
        np.testing.assert_allclose(a.z, b.z, rtol=0, atol=1e-8 * np.abs(b.z).max())


def test_compressed_derivative_is_the_derivative_of_the_compressed_rows(prob):
    setup = TTDSetup.from_problem(prob, 2)
    cs = setup.compressed
    z = np.random.default_rng(4).normal(size=setup.p)
    A = trig.assemble_A(z, 2, setup.q, setup.norm_index, setup.value)
    W, h = np.array([0.9, 2.4]), 1e-6
    K, dK = cs.system(W)
    d = cs.d_system_z(dK, A, setup.free)  # (E, rank)
    for e in range(2):
        step = h * np.eye(2)[e]
        fd = (cs.system(W + step)[0] @ z - cs.system(W - step)[0] @ z) / (2 * h)
        np.testing.assert_allclose(d[e], fd, rtol=0, atol=1e-7 * np.abs(fd).max())
    np.testing.assert_array_equal(setup.d_system(W, A), d)  # without dK at hand: the same product
    assert cs.trusted(W, K.T @ K) == cs.trusted(W)


@pytest.mark.parametrize("case", ["full rank", "zero columns", "rank deficient"])
def test_factor_of_the_gram_reproduces_it(case):
    from iocbench.methods.ttd_ioc.gram import _factor

    rng = np.random.default_rng(5)
    X = rng.normal(size=(60, 12))
    if case == "zero columns":
        X[:, [0, 7]] = 0.0  # features no demo moves: dropped exactly, no pivoting needed
    if case == "rank deficient":
        X[:, 5] = X[:, 3] - 2 * X[:, 4]  # a direction without data: pivoted Cholesky ends before it
    b = rng.normal(size=60)
    H, g = X.T @ X, X.T @ b
    RT, c, y = _factor(H, g)
    rank = {"full rank": 12, "zero columns": 10, "rank deficient": 11}[case]
    assert RT.shape == (12, rank) and RT.flags.c_contiguous
    np.testing.assert_allclose(RT @ RT.T, H, rtol=0, atol=1e-12 * np.abs(H).max())
    np.testing.assert_allclose(RT @ c, g, rtol=0, atol=1e-12 * np.abs(g).max())  # R^T c = g
    np.testing.assert_allclose(RT.T @ y, c, rtol=0, atol=1e-10 * np.abs(c).max())  # R y = c
    y_ls = np.linalg.lstsq(X, b, rcond=None)[0]  # y minimises ||X y - b|| (not unique when deficient)
    np.testing.assert_allclose(X @ y, X @ y_ls, rtol=0, atol=1e-9 * np.abs(b).max())
    if case == "zero columns":
        assert y[0] == 0.0 and y[7] == 0.0


def test_no_compressed_system_when_no_direction_carries_data(prob, monkeypatch):
    from iocbench.methods.ttd_ioc import gram

    n = prob.kkt.N * (prob.kkt.q - 1) + prob.kkt.n_active
    monkeypatch.setattr(gram, "_factor", lambda H, g: (np.zeros((n, 0)), np.zeros(0), np.zeros(n)))
    assert CompressedSystem.build(prob.kkt, prob.norm_index, 1.0) is None  # the full rows are used


def test_varpro_fit_same_optimum_fast_and_full(prob):
    starts = method_class("ttd-ioc")(E=2).starts()
    out = {}
    for compress in (True, False):
        setup = TTDSetup.from_problem(prob, 2, compress=compress)
        best, runs = fit_varpro(setup, starts, setup.lasso_weights(0.0, True), True, 0.05, 5.0)
        A = trig.assemble_A(best.inner.z, 2, setup.q, setup.norm_index, setup.value)
        t = prob.train.t[0, :-1]
        err = prob.validation_error(lambda s, W=best.W, A=A: trig.omega(W, s) @ A)
        out[compress] = (best.W, trig.omega(best.W, t) @ A, err)
        assert {r.rows for r in runs} == {"compressed" if compress else "full"}
    (W1, th1, e1), (W0, th0, e0) = out[True], out[False]
    np.testing.assert_allclose(W1, W0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(th1, th0, rtol=0, atol=1e-9 * np.abs(th0).max())
    assert e1 < 1e-12 and e0 < 1e-12  # both at the noise-free optimum (validation error ~1e-14)


def test_method_fit_uses_compressed_rows_and_recovers_theta(prob):
    est = method_class("ttd-ioc")(E=2).fit(prob)
    runs = est.per_beta_[0]["starts"]
    assert all(r["rows"] == "compressed" for r in runs)
    np.testing.assert_allclose(est.frequencies_, [2.0, 3.0], atol=1e-9)


def test_untrusted_compression_falls_back_to_full_rows():
    system, prof = get_system("sys2"), get_profile("theta_m1")
    prob2 = Problem.build(system, generate_demos(system, prof, 0.1, 60, 10, seed=1))
    setup = TTDSetup.from_problem(prob2, 2)
    assert setup.compressed is not None  # shared grid, 240 columns, few digits lost: it applies
    assert not setup.compressed.trusted([2.0, 3.0])  # cond(K) ~ 2e5 on sys2
    starts = method_class("ttd-ioc")(E=2).starts()
    best, runs = fit_varpro(setup, starts, setup.lasso_weights(0.0, True), True, 0.05, 5.0)
    assert [r.rows for r in runs] == ["full"] * len(runs)
    np.testing.assert_allclose(best.W, [2.0, 3.0], atol=1e-7)


def test_untrusted_search_continues_on_full_rows_from_its_end_point(monkeypatch):
    """The first start's search ends untrusted on the compressed rows; the full rows' search then begins at
    that end point (not at W0 again): the full-row optimum of a search from W0, with fewer full-row inner
    solves, the result keeping W0."""
    import iocbench.methods.ttd_ioc.varpro as varpro

    system, prof = get_system("sys2"), get_profile("theta_m1")
    prob2 = Problem.build(system, generate_demos(system, prof, 0.1, 60, 10, seed=1))
    W0 = np.array([0.5, 1.5])
    calls = []
    inner = varpro.inner_solve

    def counting(setup, *args, **kwargs):
        calls.append(setup.approximate)
        return inner(setup, *args, **kwargs)

    monkeypatch.setattr(varpro, "inner_solve", counting)
    setup = TTDSetup.from_problem(prob2, 2)
    res = varpro.local_search(setup, W0, setup.lasso_weights(0.0, True), True, 0.05, 5.0)
    n_full = calls.count(False)
    assert res.rows == "full" and np.array_equal(res.W0, W0) and calls.count(True) > 0
    calls.clear()
    ref = varpro.local_search(setup.exact(), W0, setup.lasso_weights(0.0, True), True, 0.05, 5.0)
    assert n_full < 0.5 * len(calls), (n_full, len(calls))
    np.testing.assert_allclose(res.W, ref.W, rtol=0, atol=1e-8)
    assert res.status == "ok" and res.iterations > 0


def test_compressed_system_refuses_different_time_grids(prob):
    kkt = prob.kkt
    shifted = dataclasses.replace(kkt, t=kkt.t + np.arange(kkt.D)[:, None] * 0.01)
    assert CompressedSystem.build(shifted, prob.norm_index, 1.0) is None


def test_per_step_matches_the_exact_bounded_solver_on_dense_rows(prob):
    est = PerStepKKT().fit(prob)
    kkt, q, j0, v = prob.kkt, prob.system.q, prob.norm_index, prob.normalization.value
    free = np.array([j for j in range(q) if j != j0])
    A = kkt.Mp[:, :, :, free].reshape(kkt.D * kkt.Nm, -1)
    offset = np.zeros((kkt.D, kkt.N, q))
    offset[:, :, j0] = v
    _, b, _ = kkt.linear_system(np.zeros((kkt.D, kkt.N, q, 0)), offset)
    norms = np.linalg.norm(A, axis=0)
    known = norms > 1e-9 * norms.max()
    x = np.zeros(A.shape[1])
    x[known], obj = bounded_lstsq(A[:, known], b, np.ones(int(known.sum()), bool))
    theta = est.theta_steps_[:, free].reshape(-1)
    np.testing.assert_allclose(theta[known], x[known], rtol=0, atol=1e-9 * np.abs(x).max())
    assert est.diagnostics_["rank_deficit"] == 0 and est.diagnostics_["solver"] == "gram"
    assert abs(est.diagnostics_["objective"] - obj) <= 1e-9 * float(b @ b)


def test_per_step_with_active_constraints_uses_the_factorised_rows():
    system = get_system("sys1", u_low=[-0.5] * 3, u_high=[0.5] * 3)
    demos = generate_demos(system, get_profile("theta_m1"), 0.1, 60, 10, seed=1)
    est = PerStepKKT().fit(Problem.build(system, demos))
    assert est.diagnostics_["n_active"] > 0 and est.diagnostics_["solver"] == "qr"


def test_limit_blas_limits_inside_and_restores():
    pytest.importorskip("threadpoolctl")
    from iocbench.core.threads import blas_threads, limit_blas, single_thread_env

    before = [i["num_threads"] for i in blas_threads()]
    if not before:
        pytest.skip("no BLAS library visible to threadpoolctl")
    with limit_blas(1):
        assert all(i["num_threads"] == 1 for i in blas_threads())
    assert [i["num_threads"] for i in blas_threads()] == before
    env = single_thread_env({"OMP_NUM_THREADS": "3"})
    assert env["OMP_NUM_THREADS"] == "3" and env["OPENBLAS_NUM_THREADS"] == "1"
