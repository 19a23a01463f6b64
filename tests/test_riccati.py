"""Riccati solve of fixed-end LQ problems (iocbench.core.riccati) and the bilevel sensitivities built on it.

LQ problems: random stage data (seeded), checked against the dense KKT system solved by numpy.
Sensitivities: sys2 (profile theta_m1) and the damped pendulum of tests/plugins, Ts = 0.1 s, N = 30,
one demonstration's endpoints and weights; the Riccati derivatives against the sparse KKT solve of
the whole NLP and against central finite differences of Ipopt solves (tolerance 1e-12, warm-started
at the solution). Measured (2-core VM): Riccati vs sparse KKT 3e-13 (sys2) and 1e-15 (pendulum)
relative; vs finite differences (h = 1e-5) at most 1e-10 relative per column on both. The shipped
quadrotor (N = 20, constant profile) checks the singular terminal map of a unit quaternion.
"""

from pathlib import Path

import numpy as np
import pytest

from iocbench.core.generate import generate_demos
from iocbench.core.ocp import ipopt_solver, solve_shortest_path
from iocbench.core.riccati import RiccatiError, solve_lq, solve_lq_many
from iocbench.plugins import get_profile, get_system

ROOT = Path(__file__).resolve().parents[1]
PENDULUM = str(ROOT / "tests" / "plugins" / "damped_pendulum.py") + ":DampedPendulum"


def random_problem(seed, N=12, n=4, m=2, c=3, affine=True):
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.5 * rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, m))
    M = rng.standard_normal((N, n + m, n + m))
    H = M @ M.transpose(0, 2, 1) + 0.1 * np.eye(n + m)
    r = rng.standard_normal((N, n + m, c))
    D0, DN = rng.standard_normal((n, c)), rng.standard_normal((n, c))
    e = rng.standard_normal((N, n, c)) if affine else np.zeros((N, n, c))
    return A, B, H, r, D0, DN, e


def dense_kkt(A, B, H, r, D0, DN, e):
    """[[H, C^T], [C, 0]] and [-r; d] over w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, x_N], constraints
    x_0 = D0, x_{k+1} - A_k x_k - B_k u_k = e_k, x_N = DN."""
    N, n, m = B.shape
    nz, nw, c = n + m, N * (n + m) + n, r.shape[2]
    Hb, rb = np.zeros((nw, nw)), np.zeros((nw, c))
    C, d = np.zeros((n * (N + 2), nw)), np.zeros((n * (N + 2), c))
    C[:n, :n], d[:n] = np.eye(n), D0
    for k in range(N):
        Hb[k * nz : (k + 1) * nz, k * nz : (k + 1) * nz], rb[k * nz : (k + 1) * nz] = H[k], r[k]
        rows = slice(n * (k + 1), n * (k + 2))
        C[rows, k * nz : (k + 1) * nz] = -np.hstack([A[k], B[k]])
        C[rows, (k + 1) * nz : (k + 1) * nz + n] = np.eye(n)
        d[rows] = e[k]
    C[-n:, N * nz :], d[-n:] = np.eye(n), DN
    K = np.block([[Hb, C.T], [C, np.zeros((C.shape[0], C.shape[0]))]])
    return K, np.vstack([-rb, d])


def split(sol, N, n, m):
    """Dense KKT solution -> X (N+1, n, c), U (N, m, c), costates (N+1, n, c) in solve_lq's sign convention."""
    nz, c = n + m, sol.shape[1]
    stages = sol[: N * nz].reshape(N, nz, c)
    X = np.concatenate([stages[:, :n], sol[None, N * nz : N * nz + n]])
    y = sol[N * nz + n :]  # multipliers of [x_0 = D0; dynamics; x_N = DN] with L = cost + y^T (C w - d)
    lam = np.concatenate([-y[:n][None], -y[n : n * (N + 1)].reshape(N, n, c)])
    return X, stages[:, n:], lam, y[-n:]


@pytest.mark.parametrize("c, affine", [(3, True), (1, True), (5, False)])
def test_matches_the_dense_kkt_solve(c, affine):
    A, B, H, r, D0, DN, e = random_problem(c, c=c, affine=affine)
    N, n, m = B.shape
    lq = solve_lq(A, B, H, r, D0, DN, e if affine else None)
    X, U, lam, nu = split(np.linalg.solve(*dense_kkt(A, B, H, r, D0, DN, e)), N, n, m)
    assert lq.rank == n
    for got, want in ((lq.dx, X), (lq.du, U), (lq.lam, lam)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.abs(want).max())
    np.testing.assert_allclose(lq.lam[N], nu, rtol=0, atol=1e-10 * np.abs(nu).max())  # lambda_N = nu
    np.testing.assert_allclose(lq.dx[0], D0, atol=1e-12)
    np.testing.assert_allclose(lq.dx[N], DN, atol=1e-10)


def conserving_problem(seed, c=3):
    """Dynamics that conserve v^T x (v the first column of an orthogonal T): the inputs cannot move x_N along v."""
    A, B, H, r, D0, DN, e = random_problem(seed, c=c)
    N, n, m = B.shape
    T = np.linalg.qr(np.random.default_rng(seed + 100).standard_normal((n, n)))[0]
    A[:, 0, :], B[:, 0, :] = 0.0, 0.0
    A[:, 0, 0] = 1.0
    return T @ A @ T.T, T @ B, H, r, D0, DN, e


def reachable_end(A, B, D0, DN, e):
    """The x_N closest to DN over all inputs (x_0 = D0 and the dynamics exact), by np.linalg.lstsq."""
    N, n, m = B.shape

    def end(U, x, ek):
        for k in range(N):
            x = A[k] @ x + B[k] @ U[k] + ek[k]
        return x

    free = end(np.zeros((N, m, DN.shape[1])), D0, e)
    T = np.stack([end(u.reshape(N, m, 1), np.zeros((n, 1)), np.zeros((N, n, 1)))[:, 0] for u in np.eye(N * m)], 1)
    return free + T @ np.linalg.lstsq(T, DN - free, rcond=None)[0]


@pytest.mark.parametrize("reachable", [True, False])
def test_singular_terminal_map_gives_the_least_squares_end(reachable):
    """x_N along v is fixed by x_0 and the dynamics: when DN asks for another value (reachable=False) the
    answer ends at the reachable state closest to DN; the dense KKT matrix is singular, solved by lstsq."""
    A, B, H, r, D0, DN, e = conserving_problem(7)
    N, n, m = B.shape
    end = reachable_end(A, B, D0, DN, e)
    if reachable:
        DN = end
    else:
        assert np.abs(end - DN).max() > 0.1  # DN itself is not reachable
    lq = solve_lq(A, B, H, r, D0, DN, e)
    assert lq.rank == n - 1
    K, rhs = dense_kkt(A, B, H, r, D0, end, e)
    assert np.linalg.matrix_rank(K) < K.shape[0]
    X, U, lam, nu = split(np.linalg.lstsq(K, rhs, rcond=None)[0], N, n, m)
    np.testing.assert_allclose(lq.dx, X, rtol=0, atol=1e-10 * np.abs(X).max())
    np.testing.assert_allclose(lq.du, U, rtol=0, atol=1e-10 * np.abs(U).max())
    np.testing.assert_allclose(lq.dx[N], end, atol=1e-10)
    # the multipliers are not unique; solve_lq's still satisfy stationarity: H z + r + [A B]^T lam' - [lam; 0] = 0
    z = np.concatenate([lq.dx[:N], lq.du], axis=1)
    stat = H @ z + r + np.concatenate([A, B], axis=2).transpose(0, 2, 1) @ lq.lam[1:]
    stat[:, :n] -= lq.lam[:N]
    np.testing.assert_allclose(stat, 0.0, atol=1e-9 * np.abs(lq.lam).max())


@pytest.mark.parametrize("stage", [11, 4])
def test_indefinite_input_hessian_raises(stage):
    A, B, H, r, D0, DN, e = random_problem(3)
    n = A.shape[1]
    H[stage, n:, n:] = np.diag([1.0, -1e3])  # at the last stage Q_uu = H_uu; earlier B^T P B cannot fix -1e3
    with pytest.raises(RiccatiError, match=f"stage {stage}: Q_uu"):
        solve_lq(A, B, H, r, D0, DN, e)


def test_bad_shapes_name_the_argument():
    A, B, H, r, D0, DN, e = random_problem(0)
    with pytest.raises(ValueError, match=r"DN has shape \(3, 3\), expected \(4, 3\)"):
        solve_lq(A, B, H, r, D0, DN[:3], e)
    with pytest.raises(ValueError, match=r"^e has shape"):
        solve_lq(A, B, H, r, D0, DN, e[:, :, :1])


def test_batched_solves_equal_single_ones_and_isolate_failures():
    """solve_lq_many on 3 problems, the middle one with an indefinite Q_uu: the others equal solve_lq."""
    problems = [random_problem(s) for s in (10, 11, 12)]
    n = problems[1][0].shape[1]
    problems[1][2][11, n:, n:] = np.diag([1.0, -1e3])
    stacked = [np.stack(a) for a in zip(*problems)]
    many = solve_lq_many(*stacked)
    assert many[1] is None
    for k in (0, 2):
        one = solve_lq(*problems[k])
        for got, want in ((many[k].dx, one.dx), (many[k].du, one.du), (many[k].lam, one.lam)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    stacked[0][1, 0, 0, 0] = np.nan  # non-finite data: that problem fails, the others do not
    many = solve_lq_many(*stacked)
    assert many[1] is None and many[0] is not None and many[2] is not None


# -- bilevel sensitivities ------------------------------------------------------------------
_CASES: dict = {}


def case(name):
    """(system, x0, xN, theta (N, q), dtheta (N, q, 2), the forward solution) at one demo, N = 30."""
    if name not in _CASES:
        from iocbench.methods.bilevel.sensitivity import forward

        system = get_system(PENDULUM if name == "pendulum" else name)
        demos = generate_demos(system, get_profile("theta_m1"), 0.1, 30, 1, seed=5)
        theta, x0, xN = demos.theta[0], demos.x[0, 0], demos.x[0, -1]
        rng = np.random.default_rng(0)
        dtheta = np.stack([np.ones_like(theta), rng.uniform(-1, 1, theta.shape)], axis=2)  # constant, time-varying
        sol = forward(system, 0.1, x0, xN, theta)
        assert sol.ok and sol.solver in ("fatrop", "ipopt")  # the NLP path
        _CASES[name] = (system, x0, xN, theta, dtheta, sol)
    return _CASES[name]


@pytest.mark.parametrize("name", ["sys2", "pendulum"])
def test_riccati_sensitivities_match_the_sparse_kkt_solve(name):
    from iocbench.methods.bilevel import sensitivity

    system, x0, xN, theta, dtheta, sol = case(name)
    got = sensitivity._riccati_derivatives(system, 0.1, [sol], [theta], [dtheta])[0]
    assert got is not None
    want = sensitivity._nlp_derivatives(ipopt_solver(system, 30, 0.1, "fixed"), sol, x0, xN, theta, dtheta)
    for g, w in zip(got, want):
        assert g.shape == w.shape == (g.shape[0], g.shape[1], 2 + 2 * system.n)
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-7 * np.abs(w).max())
    tr = sensitivity.differentiate(system, 0.1, sol, x0, xN, theta, dtheta)  # the default path is Riccati's
    np.testing.assert_array_equal(tr.dX, got[0])
    # batched with a second demo (another time-varying direction): each equals its own solve
    dth2 = dtheta[:, :, ::-1].copy()
    both = sensitivity.differentiate_many(system, 0.1, [sol, sol], [x0] * 2, [xN] * 2, [theta] * 2, [dtheta, dth2])
    np.testing.assert_allclose(both[0].dX, tr.dX, rtol=0, atol=1e-12 * np.abs(tr.dX).max())
    other = sensitivity.differentiate(system, 0.1, sol, x0, xN, theta, dth2)
    np.testing.assert_allclose(both[1].dU, other.dU, rtol=0, atol=1e-12 * np.abs(other.dU).max())


@pytest.mark.parametrize("name", ["sys2", "pendulum"])
def test_riccati_sensitivities_match_central_finite_differences(name):
    """Every column (two weight directions, x0, xN) against (solve(s + h) - solve(s - h)) / 2h, Ipopt."""
    from iocbench.methods.bilevel import sensitivity

    system, x0, xN, theta, dtheta, sol = case(name)
    tr = sensitivity.differentiate(system, 0.1, sol, x0, xN, theta, dtheta)
    n, h = system.n, 1e-5

    def solve(dx0, dxN, dth):
        s = solve_shortest_path(system, 0.1, x0 + dx0, xN + dxN, theta + dth, solver="ipopt", guess=sol)
        assert s.ok, s.status
        return np.concatenate([s.X.ravel(), s.U.ravel()])

    zero, I = np.zeros(n), np.eye(n)
    steps = [(zero, zero, dtheta[:, :, j]) for j in range(2)]
    steps += [(I[j], zero, 0.0) for j in range(n)] + [(zero, I[j], 0.0) for j in range(n)]
    for col, (a, b, t) in enumerate(steps):
        fd = (solve(h * a, h * b, h * t) - solve(-h * a, -h * b, -h * t)) / (2 * h)
        exact = np.concatenate([tr.dX[:, :, col].ravel(), tr.dU[:, :, col].ravel()])
        err = np.linalg.norm(exact - fd) / np.linalg.norm(fd)
        assert err < 1e-7, (col, err)


def test_active_constraints_and_failed_sweeps_fall_back_to_the_sparse_solve(monkeypatch):
    """An active input box (sys1, |u| <= 0.4) or a Riccati failure: the sparse KKT solve answers."""
    from iocbench.methods.bilevel import sensitivity

    system, x0, xN, theta, dtheta, sol = case("sys2")
    calls = []
    real = sensitivity._nlp_derivatives
    monkeypatch.setattr(sensitivity, "_nlp_derivatives", lambda *a: calls.append(1) or real(*a))

    def fail_on_sensitivities(A, B, H, r, *args):  # the costates' solve (one column, H = I) still runs
        return [None] * len(A) if r.shape[-1] > 1 else solve_lq_many(A, B, H, r, *args)

    monkeypatch.setattr(sensitivity, "solve_lq_many", fail_on_sensitivities)
    tr = sensitivity.differentiate(system, 0.1, sol, x0, xN, theta, dtheta)
    assert calls == [1] and np.all(np.isfinite(tr.dX))
    monkeypatch.undo()

    boxed = get_system("sys1", u_low=[-0.4] * 3, u_high=[0.4] * 3)
    demos = generate_demos(get_system("sys1"), get_profile("theta_m1"), 0.1, 30, 1, seed=5)
    theta = demos.theta[0]
    bsol = sensitivity.forward(boxed, 0.1, demos.x[0, 0], demos.x[0, -1], theta)
    assert bsol.ok and bsol.solver != "lq" and np.any(np.abs(bsol.U) > 0.4 - 1e-8)
    assert sensitivity._riccati_derivatives(boxed, 0.1, [bsol], [theta], [np.ones((30, boxed.q, 1))]) == [None]


def test_unit_quaternion_end_is_met_in_least_squares():
    """The shipped quadrotor (RK4, then the quaternion scaled to unit norm): no input moves x_N along its
    quaternion q_N, so the terminal map is singular and the costates' least squares has no unique
    solution. The Riccati path still answers: the weight and x0 columns equal the sparse KKT solve's,
    and d x_N / d xN is the projector removing q_N (the reachable end closest to xN + h e_j)."""
    from iocbench.methods.bilevel import sensitivity

    system = get_system("quadrotor")
    N, n = 20, system.n
    demos = generate_demos(system, get_profile("constant"), 0.1, N, 1, seed=2)
    theta, x0, xN = demos.theta[0], demos.x[0, 0], demos.x[0, -1]
    dtheta = np.random.default_rng(0).uniform(0.5, 1.5, (N, system.q, 1))
    sol = sensitivity.forward(system, 0.1, x0, xN, theta)
    assert sol.ok
    got = sensitivity._riccati_derivatives(system, 0.1, [sol], [theta], [dtheta])[0]
    assert got is not None
    want = sensitivity._nlp_derivatives(ipopt_solver(system, N, 0.1, "fixed"), sol, x0, xN, theta, dtheta)
    for g, w in zip(got, want):
        np.testing.assert_allclose(g[..., : 1 + n], w[..., : 1 + n], rtol=0, atol=1e-7 * np.abs(w[..., : 1 + n]).max())
    qi = [system.state_names.index(k) for k in ("qw", "qx", "qy", "qz")]
    q = sol.X[N, qi] / np.linalg.norm(sol.X[N, qi])
    projector = np.eye(n)
    projector[np.ix_(qi, qi)] -= np.outer(q, q)
    np.testing.assert_allclose(got[0][N][:, 1 + n :], projector, atol=1e-9)
