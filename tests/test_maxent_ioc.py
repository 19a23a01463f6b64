"""maxent-ioc (methods/maxent_ioc): the Laplace likelihood's derivatives, its Hessian against a direct
CasADi shooting Hessian, exact recovery on clean data, and standard errors that cover the truth on data
drawn from the method's own model (a noisy-rational demonstrator)."""

import casadi as ca
import numpy as np
import pytest

from iocbench.checks import check_method
from iocbench.core.data import Demonstrations
from iocbench.core.discretize import discrete_function
from iocbench.core.generate import generate_demos
from iocbench.core.metrics import weight_error
from iocbench.core.problem import Problem
from iocbench.methods.maxent_ioc import MaxEntIOC
from iocbench.methods.maxent_ioc.laplace import laplace_terms, nll, psi, reduced_basis
from iocbench.plugins import get_system

TS, N = 0.1, 60


def _constant_basis(problem):
    return MaxEntIOC()._basis(problem, problem.train.t[:, :-1])


def _problem(name, count=4, n_steps=20, noise=0.0, seed=1, **sys_kw):
    system = get_system(name, **sys_kw)
    return Problem.build(system, generate_demos(system, None, TS, n_steps, count, seed, noise=noise))


@pytest.mark.parametrize("fn", [nll, psi])
def test_likelihood_gradient_matches_finite_differences(fn):
    problem = _problem("sys2", noise=1e-2)
    terms = laplace_terms(problem, *_constant_basis(problem))
    z = np.linspace(1.0, 3.0, terms.P) + 0.1
    value, grad = fn(terms, z)
    assert np.isfinite(value)
    for p in range(z.size):
        h = 1e-6 * max(1.0, abs(z[p]))
        e = np.zeros(z.size)
        e[p] = h
        fd = (fn(terms, z + e)[0] - fn(terms, z - e)[0]) / (2 * h)
        assert abs(fd - grad[p]) <= 1e-5 * max(1.0, abs(grad[p])), (p, fd, grad[p])


def test_hessian_matches_a_direct_shooting_hessian():
    """H_d (chained local derivatives, costate curvature) equals Z^T d^2/dU^2 [J + nu^T x_N] Z of a
    single-shooting CasADi rollout on a nonlinear system, with nu the least-squares multiplier."""
    problem = _problem("robotarm", count=1, n_steps=8)
    system, demos, kkt = problem.system, problem.train, problem.kkt
    basis, offset = _constant_basis(problem)
    terms = laplace_terms(problem, basis, offset)
    theta = np.array([system.weights[w] for w in system.weight_names])
    z = np.delete(theta, problem.norm_index)
    H_chain = terms.H0[0] + np.tensordot(z, terms.H[0], axes=1)
    f = discrete_function(system, TS)
    n_steps, m = demos.N, system.m
    U = ca.SX.sym("U", n_steps * m)
    nu = ca.SX.sym("nu", system.n)
    x = ca.DM(demos.x[0, 0])
    J = 0
    for i in range(n_steps):
        u = U[i * m : (i + 1) * m]
        J += ca.dot(ca.DM(theta), system.features(x, u))
        x = f(x, u)
    L = J + ca.dot(nu, x)
    grad_fn = ca.Function("g", [U], [ca.gradient(J, U)])
    hess_fn = ca.Function("h", [U, nu], [ca.hessian(L, U)[0]])
    U0 = demos.u[0].reshape(-1)
    gJ = np.asarray(grad_fn(U0)).ravel()
    nu_ls = np.linalg.lstsq(kkt.JN[0].T, -gJ, rcond=None)[0]
    Z = reduced_basis(kkt.Q[0], kkt.Ga[0])
    H_direct = Z.T @ np.asarray(hess_fn(U0, nu_ls)) @ Z
    assert np.max(np.abs(H_chain - H_direct)) < 1e-8 * np.max(np.abs(H_direct))
    # the costate curvature matters on this system: without it the Hessians differ
    H_no_nu = Z.T @ np.asarray(hess_fn(U0, np.zeros(system.n))) @ Z
    assert np.max(np.abs(H_no_nu - H_direct)) > 1e-4 * np.max(np.abs(H_direct))


@pytest.mark.parametrize("init", ["uniform", "spioc"])
def test_recovers_constant_weights_of_sys1_noise_free(init):
    system = get_system("sys1")
    problem = Problem.build(system, generate_demos(system, None, TS, N, 10, 1))
    est = MaxEntIOC(init=init).fit(problem)
    t = problem.train.t[0, :-1]
    err = weight_error(est.theta(t), system.true_theta(None, t))
    assert err["max"] < 1e-4, err
    assert est.uncertainty_["std"] is None  # no scatter to estimate on exact data
    assert "noise-free" in est.uncertainty_["note"]


def _model_samples(problem, theta, beta, rng):
    """Demonstrations drawn from maxent's own model around clean optimal ones (linear-quadratic: exact):
    U = U* + Z H^{-1/2} xi / sqrt(beta), states rolled out by the discrete dynamics."""
    system, demos = problem.system, problem.train
    basis, offset = _constant_basis(problem)
    terms = laplace_terms(problem, basis, offset)
    z = np.delete(theta, problem.norm_index)
    f = discrete_function(system, demos.Ts)
    X, Uo = demos.x.copy(), demos.u.copy()
    for d in range(demos.D):
        Hd = terms.H0[d] + np.tensordot(z, terms.H[d], axes=1)
        Lc = np.linalg.cholesky(Hd)
        Z = reduced_basis(problem.kkt.Q[d], problem.kkt.Ga[d])
        dU = Z @ np.linalg.solve(Lc.T, rng.standard_normal(Z.shape[1])) / np.sqrt(beta)
        Uo[d] = demos.u[d] + dU.reshape(demos.N, system.m)
        for i in range(demos.N):
            X[d, i + 1] = np.asarray(f(X[d, i], Uo[d, i])).ravel()
    return Demonstrations(
        X, Uo, demos.t, demos.state_names, demos.input_names, demos.Ts, demos.theta, demos.weight_names
    )


def test_standard_errors_cover_the_truth_for_a_noisy_rational_demonstrator():
    system = get_system("sys1")
    clean = Problem.build(system, generate_demos(system, None, TS, N, 10, 2))
    theta = np.array([system.weights[w] for w in system.weight_names])
    demos = _model_samples(clean, theta, beta=1e3, rng=np.random.default_rng(0))
    problem = Problem.build(system, demos)
    est = MaxEntIOC().fit(problem)
    std = np.array(est.uncertainty_["std"], float)
    err = est.theta_const_ - theta
    free = np.arange(system.q) != problem.norm_index
    assert np.all(std[free] > 0)
    assert np.all(np.abs(err[free]) < 3 * std[free]), (err, std)
    assert np.max(np.abs(err[free])) > 1e-3 * np.max(std[free])  # a real scatter, not exact data
    # the profiled temperature estimates the demonstrator's beta
    assert 0.8e3 < est.beta_ < 1.25e3


def test_time_varying_model_recovers_a_trig_profile():
    """The trig model with the true frequencies recovers theta_m1 on clean sys1 data."""
    system = get_system("sys1")
    from iocbench.plugins import get_profile

    prof = get_profile("theta_m1")
    problem = Problem.build(system, generate_demos(system, prof, TS, N, 10, 1))
    est = MaxEntIOC(model="trig", E=2, frequencies=[2.0, 3.0]).fit(problem)
    t = problem.train.t[0, :-1]
    err = weight_error(est.theta(t), system.true_theta(prof, t))
    assert err["max"] < 1e-4, err


def test_contract():
    check_method(MaxEntIOC)


def test_rejects_frequencies_of_the_wrong_length():
    with pytest.raises(ValueError, match="frequencies"):
        MaxEntIOC(model="trig", E=2, frequencies=[1.0])


def test_recovers_constant_weights_of_planar_reach_noise_free():
    system = get_system("planar-reach")
    problem = Problem.build(system, generate_demos(system, None, 0.1, 20, 10, 1))
    est = MaxEntIOC(init="uniform").fit(problem)
    t = problem.train.t[0, :-1]
    err = weight_error(est.theta(t), system.true_theta(None, t))
    assert err["max"] < 1e-4, err


def test_recovers_weights_on_a_state_manifold():
    """quadrotor: the unit quaternion makes J_N rank-deficient; the reduced set removes the KKT
    structure's n directions, so the reduced gradient vanishes at the truth."""
    system = get_system("quadrotor")
    problem = Problem.build(system, generate_demos(system, None, TS, 25, 3, 1))
    est = MaxEntIOC(init="uniform").fit(problem)
    t = problem.train.t[0, :-1]
    assert weight_error(est.theta(t), system.true_theta(None, t))["max"] < 1e-4
