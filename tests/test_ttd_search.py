"""TTD-IOC's outer search and its exact, stateless inner pieces (methods/ttd_ioc/varpro.py, iocbench/core/lstsq.py).

- the Gauss-Newton phase reaches the optimum of the L-BFGS-B search with fewer inner solves (sys1,
  theta_m1, Ts = 0.1 s, N = 60, 10 training demos seed 1, 5 validation demos seed 2: the
  acceptance case);
- the (E+1)-row Gauss-Newton model equals the full-row one for every step;
- the inequality-constrained least squares (Lawson-Hanson LSI -> NNLS) satisfies the KKT conditions,
  is at least as good as qpOASES and declines rank-deficient systems;
- a fit gives the same bits whatever the process solved before (no solver state shared across fits).
"""

import numpy as np
import pytest

import iocbench.methods.ttd_ioc.varpro as varpro
from iocbench.core import trig
from iocbench.core.generate import generate_demos
from iocbench.core.lstsq import inequality_lstsq, triangular_reduce
from iocbench.core.problem import Problem
from iocbench.plugins import get_profile, get_system, method_class

TTD = method_class("ttd-ioc")


@pytest.fixture(scope="module")
def prob(acceptance_problem):
    return acceptance_problem


def test_gauss_newton_phase_reaches_the_lbfgsb_optimum_with_fewer_inner_solves(prob, count_inner_solves):
    starts = TTD(E=2).starts()
    out = {}
    for gn in (False, True):
        setup = varpro.TTDSetup.from_problem(prob, 2)
        calls = count_inner_solves()
        best, runs = varpro.fit_varpro(setup, starts, setup.lasso_weights(0.0, True), True, 0.05, 5.0, gauss_newton=gn)
        A = trig.assemble_A(best.inner.z, 2, setup.q, setup.norm_index, setup.value)
        t = prob.train.t[0, :-1]
        err = prob.validation_error(lambda s, W=best.W, A=A: trig.omega(W, s) @ A)
        out[gn] = (best.W, trig.omega(best.W, t) @ A, err, len(calls), [r.W for r in runs])
        assert all(r.status == "ok" for r in runs)
    (W0, th0, e0, n0, ws0), (W1, th1, e1, n1, ws1) = out[False], out[True]
    np.testing.assert_allclose(W1, W0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(W1, [2.0, 3.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(th1, th0, rtol=0, atol=1e-9 * np.abs(th0).max())
    assert e0 < 1e-12 and e1 < 1e-12
    for a, b in zip(ws0, ws1):  # every start ends at the same optimum
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-8)
    assert n1 <= 0.6 * n0, (n1, n0)  # measured: 21 vs 51 (the code before the phase: 54, one re-solve per start)


def test_gauss_newton_rows_reproduce_the_full_model():
    rng = np.random.default_rng(3)
    J, r = rng.normal(size=(200, 2)), rng.normal(size=200)
    const, s = 0.7, 4.0
    r_gn, J_gn = varpro._gauss_newton_rows(J, r, const, s)
    assert r_gn.shape == (3,) and J_gn.shape == (3, 2)
    for h in rng.normal(size=(5, 2)):
        full = (np.sum((r + J @ h) ** 2) + const) / s
        np.testing.assert_allclose(np.sum((r_gn + J_gn @ h) ** 2), full, rtol=1e-12)


def _random_lsi(seed, m=5, k=8, rows=60):
    rng = np.random.default_rng(seed)
    K = rng.normal(size=(rows, k))
    b = K @ rng.normal(size=k) + 0.1 * rng.normal(size=rows)
    G = rng.normal(size=(m, k))
    return K, b, G


@pytest.mark.parametrize("seed", range(5))
def test_inequality_lstsq_satisfies_kkt_and_beats_qpoases(seed):
    import casadi as ca

    from iocbench.core.qp import qp_solver

    K, b, G = _random_lsi(seed)
    R, c = triangular_reduce(K, b)
    w, lam = inequality_lstsq(R, c, G)
    w_ls = np.linalg.lstsq(K, b, rcond=None)[0]
    assert np.any(G @ w_ls < -1e-6)  # the constraints matter on this data
    grad = 2 * K.T @ (K @ w - b)
    scale = np.abs(grad).max() + np.abs(K.T @ b).max()
    assert np.all(G @ w >= -1e-10 * np.abs(w).max() * np.abs(G).max())  # feasible
    assert np.all(lam >= 0) and np.any(lam > 0)  # dual feasible, some constraint active
    np.testing.assert_allclose(grad, G.T @ lam, rtol=0, atol=1e-9 * scale)  # stationary
    np.testing.assert_allclose(lam * (G @ w), 0.0, rtol=0, atol=1e-9 * scale * np.abs(w).max())  # complementary
    solver = qp_solver("qpoases", K.shape[1], G.shape[0])
    res = solver(h=2 * K.T @ K, g=-2 * K.T @ b, a=G, lba=np.zeros(G.shape[0]), uba=np.full(G.shape[0], np.inf))
    wq = np.asarray(ca.DM(res["x"])).ravel()
    f, fq = np.sum((K @ w - b) ** 2), np.sum((K @ wq - b) ** 2)
    assert f <= fq * (1 + 1e-12) + 1e-14
    np.testing.assert_allclose(w, wq, rtol=0, atol=1e-6 * max(np.abs(wq).max(), 1.0))


def test_inequality_lstsq_returns_the_least_squares_solution_when_it_is_feasible():
    K, b, _ = _random_lsi(0)
    w_ls = np.linalg.lstsq(K, b, rcond=None)[0]
    G = np.sign(w_ls)[None, :] * np.eye(K.shape[1])[:1]  # one constraint the LS solution satisfies
    w, lam = inequality_lstsq(*triangular_reduce(K, b), G)
    np.testing.assert_allclose(w, w_ls, rtol=1e-12)
    assert not lam.any()


def test_inequality_lstsq_declines_non_finite_input():
    K, b, G = _random_lsi(0)
    R, c = triangular_reduce(K, b)
    R[1, 2] = np.nan
    assert inequality_lstsq(R, c, G) is None
    R[1, 2] = 0.0
    assert inequality_lstsq(R, c * np.inf, G) is None


def test_triangular_reduce_declines_rank_deficient_or_wide_systems():
    K, b, _ = _random_lsi(1)
    K[:, 3] = K[:, 2] * 2.0  # rank k - 1
    assert triangular_reduce(K, b) is None
    assert triangular_reduce(np.ones((2, 3)), np.ones(2)) is None  # fewer rows than columns
    assert triangular_reduce(np.zeros((5, 0)), np.ones(5)) is None


def test_triangular_reduce_equals_the_reduced_qr():
    K, b, _ = _random_lsi(2)
    Q, R = np.linalg.qr(K)
    c = Q.T @ b
    R2, c2 = triangular_reduce(K, b)  # reflectors applied to b, Q never formed
    signs = np.sign(np.diag(R)) * np.sign(np.diag(R2))  # rows of R are unique up to sign
    np.testing.assert_allclose(R2 * signs[:, None], R, rtol=0, atol=1e-13 * np.abs(R).max())
    np.testing.assert_allclose(c2 * signs, c, rtol=0, atol=1e-13 * np.abs(c).max())


def test_spd_inverse_inverts_and_declines_indefinite_matrices():
    X = np.random.default_rng(3).normal(size=(30, 8))
    H = X.T @ X
    Hi = varpro._spd_inverse(H)
    np.testing.assert_allclose(Hi @ H, np.eye(8), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(Hi, Hi.T)
    H[0, 0] = -1.0
    assert varpro._spd_inverse(H) is None


@pytest.mark.parametrize(
    "x, g",
    [
        ([1.0, 2.0], [1e-14, -2e-14]),  # interior, tiny gradient: stops
        ([1.0, 2.0], [1e-12, 0.0]),  # interior, gradient above gtol: iterates
        ([0.05, 2.0], [0.3, 0.0]),  # at the lower bound pushing out: projected to 0, stops
        ([5.0, 2.0], [-0.3, 0.0]),  # at the upper bound pushing out: stops
        ([0.05, 2.0], [-0.3, 0.0]),  # at the lower bound pointing inside: iterates
        ([0.05 + 1e-14, 2.0], [0.3, 0.0]),  # 1e-14 from the bound: projected to 1e-14, stops
        ([0.05 + 1e-12, 2.0], [0.3, 0.0]),  # 1e-12 from the bound: iterates
    ],
)
def test_skipped_polish_is_exactly_where_l_bfgs_b_stops_at_its_first_evaluation(x, g):
    from scipy.optimize import minimize

    x, g = np.asarray(x), np.asarray(g)
    lo, hi, gtol = 0.05, 5.0, 1e-13
    res = minimize(
        lambda w: (float(g @ (w - x) + 0.5 * (w - x) @ (w - x)), g + (w - x)),
        x,
        jac=True,
        method="L-BFGS-B",
        bounds=[(lo, hi)] * 2,
        options={"ftol": 1e-15, "gtol": gtol, "maxcor": 20},
    )
    stops = varpro._projected_gradient(x, g, lo, hi) <= gtol
    assert stops == (res.nit == 0 and res.nfev == 1)
    if stops:
        assert res.message == varpro.LBFGSB_CONVERGED


@pytest.mark.parametrize("solver", ["active-set", "qpoases"])
def test_inner_solve_with_theta_nonneg_uses_the_exact_solver_and_matches_the_qp(prob, solver):
    setup = varpro.TTDSetup.from_problem(prob, 2)
    W = [0.5, 1.5]  # far from the truth: the least squares violates Theta >= 0
    lsi = varpro.inner_solve(setup, W, 0.0, True)
    qp = varpro.inner_solve(setup, W, 1e-300, True, qp=solver)  # a positive lasso weight forces the QP path
    assert lsi.method == "lsi+nonneg" and qp.method.startswith(solver)
    assert lsi.objective <= qp.objective * (1 + 1e-9)
    np.testing.assert_allclose(lsi.objective, qp.objective, rtol=1e-6)
    np.testing.assert_allclose(lsi.grad, qp.grad, rtol=1e-4, atol=1e-8 * np.abs(qp.grad).max())
    A = trig.assemble_A(lsi.z, 2, setup.q, setup.norm_index, setup.value)
    assert (trig.omega(W, setup.tu) @ A).min() >= -1e-12 * setup.value


def _noisy_problem():
    system, prof = get_system("sys1"), get_profile("theta_m1")
    return Problem.build(
        system,
        generate_demos(system, prof, 0.1, 60, 10, seed=1, noise=1e-2),
        generate_demos(system, prof, 0.1, 60, 5, seed=2, noise=1e-2),
    )


def test_a_fit_gives_the_same_bits_whatever_was_solved_before(prob):
    """The QP path (lasso) and the LSI path (Theta >= 0 active) with a different fit in between: no solver
    state (qpOASES hot starts) carries from one fit to the next."""
    noisy = _noisy_problem()
    lasso = TTD(E=2, beta_i=0.0, beta_f=0.3, beta_s=0.15)
    first = lasso.fit(noisy)
    A1, W1, per1 = first.A_.copy(), first.frequencies_.copy(), [e["objective"] for e in first.per_beta_]
    TTD(E=2, beta_i=0.05, beta_f=0.05).fit(prob)  # other QPs of the same sizes in between
    again = lasso.fit(noisy)
    assert np.array_equal(again.A_, A1) and np.array_equal(again.frequencies_, W1)
    assert [e["objective"] for e in again.per_beta_] == per1


def test_factor_takes_the_accurate_path_for_each_conditioning():
    """Well-conditioned K: the corrected semi-normal equations (Hi kept for the Jacobian); cond ~1e9:
    the reduced QR (the normal equations would lose everything); rank-deficient: minimum-norm lstsq."""
    rng = np.random.default_rng(5)
    U, _ = np.linalg.qr(rng.normal(size=(300, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    x = rng.normal(size=6)
    for sv, path in (([1, 2, 3, 4, 5, 6], "normal"), ([1, 1e-3, 1e-5, 1e-7, 1e-8, 1e-9], "qr")):
        K = U @ np.diag(sv) @ V.T
        b = K @ x
        fac = varpro._Factor(K, b)
        w = fac.lstsq()
        assert (fac.Hi is not None) == (path == "normal"), path
        np.testing.assert_allclose(w, x, rtol=0, atol=1e-6 if path == "qr" else 1e-12)
        np.testing.assert_allclose(fac.pinv(K @ np.eye(6)), np.eye(6), rtol=0, atol=1e-5)
    K = U @ np.diag([1, 2, 3, 4, 5, 0.0]) @ V.T  # rank 5
    w = varpro._Factor(K, K @ x).lstsq()
    np.testing.assert_allclose(w, np.linalg.pinv(K) @ (K @ x), rtol=0, atol=1e-10)
