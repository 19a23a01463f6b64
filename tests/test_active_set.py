"""The exact dense lasso QP solver (iocbench.core.active_set) against qpOASES, and its refusals."""

import numpy as np
import pytest

from iocbench.core.active_set import ActiveSet, lasso_qp
from iocbench.core.qp import qp_solver


def _random_qp(seed, n=14, m=12, k=8, nb=2):
    rng = np.random.default_rng(seed)
    K = rng.standard_normal((3 * n, n))
    b = rng.standard_normal(3 * n)
    G = rng.standard_normal((m, n))
    lasso = np.arange(k)
    lw = np.full(k, 0.5 + rng.random())
    nonneg = np.arange(n - nb, n)
    return K.T @ K, K.T @ b, lasso, lw, nonneg, G


def _qpoases(H, f, lasso, lw, nonneg, G):
    """The same QP with slacks s >= |x_L| solved by qpOASES (the TTD-IOC path before the dense solver)."""
    n, k, m = H.shape[0], lasso.size, G.shape[0]
    N = n + k
    HH = np.zeros((N, N))
    HH[:n, :n] = 2 * H
    g = np.r_[-2 * f, lw]
    L = np.eye(n)[lasso]
    A = np.vstack([np.hstack([G, np.zeros((m, k))]), np.hstack([-L, np.eye(k)]), np.hstack([L, np.eye(k)])])
    lbx = np.full(N, -np.inf)
    lbx[nonneg] = 0.0
    sol = qp_solver("qpoases", N, A.shape[0])(
        h=HH, g=g, a=A, lba=np.zeros(A.shape[0]), uba=np.full(A.shape[0], np.inf), lbx=lbx, ubx=np.full(N, np.inf)
    )
    return np.asarray(sol["x"]).ravel()[:n], -np.asarray(sol["lam_a"]).ravel()[:m]


def _objective(H, f, lasso, lw, x):
    return x @ H @ x - 2 * f @ x + lw @ np.abs(x[lasso])


@pytest.mark.parametrize("seed", range(6))
def test_lasso_qp_matches_qpoases(seed):
    H, f, lasso, lw, nonneg, G = _random_qp(seed)
    sol = lasso_qp(H, f, lasso, lw, nonneg, G)
    assert sol is not None
    x_ref, nu_ref = _qpoases(H, f, lasso, lw, nonneg, G)
    scale = np.abs(x_ref).max()
    np.testing.assert_allclose(sol.x, x_ref, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(sol.nu, nu_ref, rtol=0, atol=1e-7 * max(1.0, np.abs(nu_ref).max()))
    assert _objective(H, f, lasso, lw, sol.x) <= _objective(H, f, lasso, lw, x_ref) + 1e-12 * abs(f @ x_ref)
    assert np.all(G @ sol.x >= -1e-12 * scale) and np.all(sol.x[nonneg] >= 0)
    assert np.all(sol.nu >= 0)
    # some constraint of each kind binds, so the test exercises every branch
    assert np.any(sol.x[lasso] == 0) or np.any(sol.nu > 0)


@pytest.mark.parametrize("seed", range(4))
def test_warm_start_and_start_point_do_not_change_the_solution(seed):
    H, f, lasso, lw, nonneg, G = _random_qp(seed)
    cold = lasso_qp(H, f, lasso, lw, nonneg, G)
    H2, f2 = H * (1 + 1e-3), f * (1 - 2e-3)  # a nearby problem, started from the first one's working set
    ref = lasso_qp(H2, f2, lasso, lw, nonneg, G)
    warm = lasso_qp(H2, f2, lasso, lw, nonneg, G, cold.active, x0=cold.x)
    np.testing.assert_allclose(warm.x, ref.x, rtol=0, atol=1e-12 * np.abs(ref.x).max())
    assert warm.iterations <= ref.iterations
    wrong = ActiveSet(~cold.active.fixed, -cold.active.sign, list(range(G.shape[0])))  # a bad guess
    np.testing.assert_allclose(lasso_qp(H2, f2, lasso, lw, nonneg, G, wrong).x, ref.x, atol=1e-12 * np.abs(ref.x).max())
    infeasible = -10 * np.abs(ref.x) - 1.0  # ignored: not a feasible start
    out = lasso_qp(H2, f2, lasso, lw, nonneg, G, x0=infeasible)
    np.testing.assert_allclose(out.x, ref.x, rtol=0, atol=1e-12 * np.abs(ref.x).max())


def test_lasso_qp_declines_a_singular_problem():
    H, f, lasso, lw, nonneg, G = _random_qp(0)
    H = H.copy()
    H[:, -3] = H[-3, :] = 0.0  # a free direction without curvature: the optimum is not unique
    assert lasso_qp(H, f, lasso, lw, np.zeros(0, int), G[:, :0].reshape(0, H.shape[0])) is None


def test_lasso_qp_without_constraints_is_the_least_squares():
    H, f, *_ = _random_qp(3)
    sol = lasso_qp(H, f, np.zeros(0, int), np.zeros(0), np.zeros(0, int), np.zeros((0, H.shape[0])))
    np.testing.assert_allclose(sol.x, np.linalg.solve(H, f), rtol=1e-10)
    assert sol.iterations == 1


@pytest.mark.parametrize("seed", range(12))
def test_orthant_least_squares_is_the_lasso_qp(seed):
    """iocbench.core.lstsq.lasso_inequality_lstsq (orthants, a working subset of G's rows) reaches the
    optimum of the dense active-set QP and of qpOASES: the same x, multipliers and objective, from any
    start orthant and row set (the sign rows of the nonneg coordinates go into G)."""
    from iocbench.core.lstsq import lasso_inequality_lstsq, triangular_reduce

    rng = np.random.default_rng(100 + seed)
    n, m, k = 14, 40, 8
    K = rng.standard_normal((3 * n, n))
    b = rng.standard_normal(3 * n) * 3
    xc = rng.standard_normal(n)  # an interior point of the cone G x >= 0: g_j . xc >= 0.1 |xc|
    G = rng.standard_normal((m, n)) * 0.3
    G += np.maximum(0.1 * np.linalg.norm(xc) - G @ xc, 0.0)[:, None] * xc / (xc @ xc)
    H, f = K.T @ K, K.T @ b
    lasso, lw = np.arange(k), np.full(k, (0.05 + 0.3 * rng.random()) * np.abs(f).max())
    ref = lasso_qp(H, f, lasso, lw, np.zeros(0, int), G)
    qx, _ = _qpoases(H, f, lasso, lw, np.zeros(0, int), G)
    R, c = triangular_reduce(K, b)
    starts = [(None, None), (rng.choice([-1.0, 1.0], k), rng.choice(m, 5, replace=False))]
    for signs, rows in starts:
        out = lasso_inequality_lstsq(R, c, G, lasso, lw, signs, rows)
        assert out is not None
        x, lam, _, _ = out
        scale = max(1.0, np.abs(ref.x).max())
        np.testing.assert_allclose(x, ref.x, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(x, qx, rtol=0, atol=1e-6 * scale)
        if np.sum(ref.nu > 0) + np.sum(ref.x[lasso] == 0) <= n:  # else the multipliers are not unique
            np.testing.assert_allclose(lam, ref.nu, rtol=0, atol=1e-7 * max(1.0, np.abs(ref.nu).max()))
        assert np.all(G @ x >= -1e-10 * scale * np.abs(G).max())
        assert _objective(H, f, lasso, lw, x) <= _objective(H, f, lasso, lw, ref.x) + 1e-12 * np.abs(f).max() * scale
    assert np.any(ref.nu > 0)  # the rows bind (the lasso zeroes coordinates in some seeds)


@pytest.mark.parametrize("seed", range(4))
def test_verify_accepts_only_the_optimal_working_set(seed):
    """active_set.verify returns lasso_qp's optimum from its own final working set (one KKT solve) and
    refuses a working set that is not optimal (a bound row dropped, a zero lasso coordinate freed)."""
    from iocbench.core.active_set import verify

    H, f, lasso, lw, nonneg, G = _random_qp(seed)
    ref = lasso_qp(H, f, lasso, lw, nonneg, G)
    sol = verify(H, f, lasso, lw, nonneg, G, ref.active)
    assert sol is not None and sol.iterations == 1
    np.testing.assert_allclose(sol.x, ref.x, rtol=0, atol=1e-12 * np.abs(ref.x).max())
    wrong = []
    if ref.active.rows:
        wrong.append(ActiveSet(ref.active.fixed, ref.active.sign, ref.active.rows[1:]))
    zero = [j for j in lasso if ref.active.fixed[j]]
    if zero:
        fixed, sign = ref.active.fixed.copy(), ref.active.sign.copy()
        fixed[zero[0]], sign[zero[0]] = False, 1 if (2 * H @ ref.x - 2 * f)[zero[0]] < 0 else -1
        sign[zero[0]] *= -1  # the orthant that the gradient does not point into
        wrong.append(ActiveSet(fixed, sign, ref.active.rows))
    assert wrong
    for ws in wrong:
        assert verify(H, f, lasso, lw, nonneg, G, ws) is None


@pytest.mark.parametrize("seed", range(4))
def test_verify_repairs_a_nearby_working_set(seed):
    """With max_changes, verify changes a wrong guess (a bound row dropped, a zero lasso coordinate freed)
    one condition at a time until every optimality condition holds: lasso_qp's optimum; a guess too far
    for the allowed changes gives None."""
    from iocbench.core.active_set import verify

    H, f, lasso, lw, nonneg, G = _random_qp(seed)
    ref = lasso_qp(H, f, lasso, lw, nonneg, G)
    fixed, sign = ref.active.fixed.copy(), ref.active.sign.copy()
    zero = [j for j in lasso if fixed[j]]
    changes = 0
    if zero:
        fixed[zero[0]], sign[zero[0]] = False, 1
        changes += 1
    rows = ref.active.rows[1:]
    changes += len(ref.active.rows) - len(rows)
    guess = ActiveSet(fixed, sign, rows)
    assert changes and verify(H, f, lasso, lw, nonneg, G, guess) is None
    sol = verify(H, f, lasso, lw, nonneg, G, guess, max_changes=10)
    assert sol is not None and 1 < sol.iterations <= 11
    np.testing.assert_allclose(sol.x, ref.x, rtol=0, atol=1e-12 * np.abs(ref.x).max())
    far = ActiveSet(np.zeros_like(fixed), np.where(np.isin(np.arange(fixed.size), lasso), 1, 0), [])
    assert verify(H, f, lasso, lw, nonneg, G, far, max_changes=0) is None
