"""The single-level NLP: weights, denoised trajectories and inner multipliers in one CasADi problem.

For demo d (N steps, n states, m inputs, q features) the decision variables are the trajectory
X_d = [x_0 .. x_N] (n, N+1), U_d = [u_0 .. u_{N-1}] (m, N) and the costates L_d = [l_1 .. l_N]
(n, N), the multipliers of the dynamics in the inner Lagrangian; p (P,) the weight-model parameters
shared by all demos. With the discrete Hamiltonian H_k = Theta(t_k) . phi(x_k, u_k) + l_{k+1}^T f(x_k, u_k)
the inner problem's KKT conditions (x_0, x_N fixed to the demo's endpoints, no inequality constraints) are

    x_{k+1} = f(x_k, u_k)                      k = 0 .. N-1   (N n rows)
    dH_k/du_k = 0                              k = 0 .. N-1   (N m rows)
    dH_k/dx_k - l_k = 0                        k = 1 .. N-1   ((N-1) n rows)

(the rows of x_0 and x_N only define the endpoint multipliers and are dropped). Given p and the
endpoints these are N(2n+m) - n equations in as many unknowns (interior states, inputs, costates).

Residual of demo d (SI units of the recorded samples; bilevel's noise model):
r_d = [x_dk - x_dk^obs (k = 1..N-1), u_dk - u_dk^obs (k = 0..N-1), sqrt(rho) (x_d0 - x_d0^obs),
sqrt(rho) (x_dN - x_dN^obs)], the last two only with estimated endpoints (fixed endpoints: x_d0, x_dN
are bounded to the recorded values). NLP objective (sum_d ||r_d||^2 + D N prox) / s, bilevel's F
(prox its proximal term, ``prox_function``) times D N / s,
with s the mean square residual at the start (a noise-variance estimate, floored at 1e-8 times the
samples' mean square): the objective is then a likelihood in units of the noise, large against
the barrier terms of Ipopt's bounds, which on the unscaled objective (of order D N sigma^2) pushed
the weights away from their lower bound 0 along a flat valley (sys2, constant weights: max weight
error 11 instead of bilevel's 0.2).

Built once per (system, Ts, N, D, model, endpoints, number of distinct instants) and cached: an MX
graph over the per-demo SX function mapped over the demos, with the constraint Jacobian and the
Lagrangian Hessian given to Ipopt in their block-arrow form (each demo couples only its own variables
and the weights). On sys2 (N = 30, 5 demos) that cut Ipopt's setup from 5.1 to 0.3 s and halved the
time per Hessian and Jacobian evaluation against CasADi's differentiation of the MX graph; expanding
everything to SX instead took 15 s to build.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iocbench.core import solvebounds
from iocbench.core.discretize import discrete_function, symbols
from iocbench.core.ocp import ipopt_options

_CACHE: dict = {}


def theta_function(model) -> ca.Function:
    """Theta(p, t) -> (q, 1) for a bilevel WeightModel, symbolically (same layout as model.theta)."""
    p, t = ca.SX.sym("p", model.size), ca.SX.sym("t")
    free = model.free
    if model.kind == "constant":
        cols = {j: p[c] for c, j in enumerate(free)}
    else:
        E, R = model.E, 2 * model.E + 1
        W = p[:E]
        om = [ca.SX(1.0)]
        for e in range(E):
            om += [ca.cos(W[e] * t), ca.sin(W[e] * t)]
        om = ca.vertcat(*om)
        cols = {j: ca.dot(p[E + c * R : E + (c + 1) * R], om) for c, j in enumerate(free)}
    cols[model.norm_index] = ca.SX(model.value)
    return ca.Function("theta", [p, t], [ca.vertcat(*[cols[j] for j in range(model.q)])])


@dataclass(eq=False)
class SingleLevelNLP:
    """The cached NLP and its per-demo functions (for the Gauss-Newton covariance).

    Variable layout: w = [p (P,), w_1, ..., w_D], w_d = [vec(X_d), vec(U_d), vec(L_d)] (column-major).
    Parameters: [xobs_d vec (n, N+1), uobs_d vec (m, N), t_d (N,)] per demo, then the T distinct instants.
    """

    system: object
    N: int
    D: int
    P: int
    T: int
    estimate_endpoints: bool
    solver: ca.Function
    demo: ca.Function  # (p, w_d, par_d) -> (c_d, r_d)
    demo_jac: ca.Function  # (p, w_d, par_d) -> (dc/dw_d, dc/dp, dr/dw_d)
    n_con: int  # equality rows per demo
    n_nonneg: int  # Theta >= 0 rows (trig) at the T instants

    @property
    def n_demo(self) -> int:
        n, m, N = self.system.n, self.system.m, self.N
        return n * (N + 1) + m * N + n * N

    def endpoint_index(self) -> np.ndarray:
        """Indices of x_0 and x_N inside w_d."""
        n, N = self.system.n, self.N
        return np.r_[np.arange(n), N * n + np.arange(n)]

    def split(self, w):
        """(p, X (D, N+1, n), U (D, N, m), L (D, N, n)) of the NLP vector w."""
        n, m, N, D = self.system.n, self.system.m, self.N, self.D
        w = np.asarray(w, float).ravel()
        blocks = w[self.P :].reshape(D, self.n_demo)
        nx, nu = n * (N + 1), m * N
        X = blocks[:, :nx].reshape(D, N + 1, n)
        U = blocks[:, nx : nx + nu].reshape(D, N, m)
        L = blocks[:, nx + nu :].reshape(D, N, n)
        return w[: self.P], X, U, L

    def pack(self, p, X, U, L) -> np.ndarray:
        D = self.D
        blocks = np.concatenate([X.reshape(D, -1), U.reshape(D, -1), L.reshape(D, -1)], axis=1)
        return np.r_[np.asarray(p, float), blocks.ravel()]

    def parameters(self, demos, instants, theta0, kappa: float, scale: float) -> np.ndarray:
        """The NLP's parameter vector for recorded demos (Demonstrations), the distinct instants (T,), the
        start's Theta_0 there (T, q), the prox weight kappa and the objective's scale s (last entry)."""
        per = [np.r_[demos.x[d].ravel(), demos.u[d].ravel(), demos.t[d, :-1]] for d in range(demos.D)]
        extra = [np.asarray(instants, float), np.asarray(theta0, float).ravel(), [float(kappa), float(scale)]]
        return np.r_[np.concatenate(per), np.concatenate(extra)]

    def residual_square(self, w, par) -> float:
        """sum_d ||r_d||^2 at w."""
        p, blocks = np.asarray(w[: self.P]), np.asarray(w[self.P :]).reshape(self.D, self.n_demo)
        return float(
            sum(
                np.sum(np.asarray(self.demo(p, blocks[d], self.demo_parameters(par, d))[1]) ** 2) for d in range(self.D)
            )
        )

    def constraint_violation(self, w, par) -> float:
        """max |c_d| over the demos' equality constraints at w."""
        p, blocks = np.asarray(w[: self.P]), np.asarray(w[self.P :]).reshape(self.D, self.n_demo)
        c = [np.asarray(self.demo(p, blocks[d], self.demo_parameters(par, d))[0]) for d in range(self.D)]
        return float(max(np.abs(cd).max(initial=0.0) for cd in c))

    def demo_parameters(self, par, d: int) -> np.ndarray:
        n, m, N = self.system.n, self.system.m, self.N
        size = n * (N + 1) + m * N + N
        return par[d * size : (d + 1) * size]


def build(system, Ts: float, N: int, D: int, model, estimate_endpoints: bool, rho: float, T: int, nonneg: bool, opts):
    """The cached :class:`SingleLevelNLP` (equations of the module docstring)."""
    key = (system.key(), float(Ts), N, D, model, estimate_endpoints, float(rho), T, bool(nonneg))
    key += (repr(sorted(opts.items())),)
    if key in _CACHE:
        return _CACHE[key]
    n, m, q, P = system.n, system.m, system.q, model.size
    x, u = symbols(system)
    lam, th = ca.SX.sym("l", n), ca.SX.sym("theta", q)
    H = ca.dot(th, system.features(x, u)) + ca.dot(lam, discrete_function(system, Ts)(x, u))
    f = discrete_function(system, Ts)(x, u)
    step = ca.Function("step", [x, u, lam, th], [f, ca.gradient(H, x), ca.gradient(H, u)])
    theta_fn = theta_function(model)

    p = ca.SX.sym("p", P)
    wd = ca.SX.sym("w", n * (N + 1) + m * N + n * N)
    pard = ca.SX.sym("par", n * (N + 1) + m * N + N)
    nx, nu = n * (N + 1), m * N
    X = ca.reshape(wd[:nx], n, N + 1)
    U = ca.reshape(wd[nx : nx + nu], m, N)
    L = ca.reshape(wd[nx + nu :], n, N)
    Xo = ca.reshape(pard[:nx], n, N + 1)
    Uo = ca.reshape(pard[nx : nx + nu], m, N)
    td = pard[nx + nu :]
    TH = theta_fn.map(N)(ca.repmat(p, 1, N), td.T)  # (q, N)
    fx, Hx, Hu = step.map(N)(X[:, :N], U, L, TH)
    cons = [ca.vec(fx - X[:, 1:]), ca.vec(Hu), ca.vec(Hx[:, 1:] - L[:, : N - 1])]
    c = ca.vertcat(*cons)
    res = [ca.vec(X[:, 1:N] - Xo[:, 1:N]), ca.vec(U - Uo)]
    if estimate_endpoints:
        res += [np.sqrt(rho) * (X[:, 0] - Xo[:, 0]), np.sqrt(rho) * (X[:, N] - Xo[:, N])]
    r = ca.vertcat(*res)
    demo = ca.Function("demo", [p, wd, pard], [c, r])
    demo_jac = ca.Function("demo_jac", [p, wd, pard], [ca.jacobian(c, wd), ca.jacobian(c, p), ca.jacobian(r, wd)])

    # the whole problem in MX over the mapped per-demo function: building it (and its Hessian) stays
    # cheap, where one expanded SX graph of all demos took seconds to differentiate
    nd, npd = wd.numel(), pard.numel()
    wall = ca.MX.sym("w_all", P + D * nd)
    parall = ca.MX.sym("par_all", D * npd + T + T * q + 2)  # ..., instants, Theta_0, kappa, scale s
    pall = wall[:P]
    C, R = demo.map(D)(pall, ca.reshape(wall[P:], nd, D), ca.reshape(parall[: D * npd], npd, D))
    prox = prox_function(theta_fn, model, T, D * N)
    inst, th0 = parall[D * npd : D * npd + T], parall[D * npd + T : D * npd + T + T * q]
    g, obj = [ca.vec(C)], (ca.sumsqr(R) + prox(pall, inst, th0, parall[-2])) / parall[-1]
    n_nonneg = 0
    if nonneg and model.kind == "trig":
        ths = theta_fn.map(T)(pall, inst.T)  # (q, T)
        g.append(ca.vec(ths[model.free, :]) / model.value)
        n_nonneg = T * len(model.free)
    nlp = {"x": wall, "p": parall, "f": obj, "g": ca.vertcat(*g)}
    custom = _derivatives(p, wd, pard, c, r, demo_jac, theta_fn, model, wall, parall, D, T, n_nonneg, nlp, prox)
    solver = ca.nlpsol("single_level", "ipopt", nlp, {**opts, **custom})
    out = SingleLevelNLP(system, N, D, P, T, estimate_endpoints, solver, demo, demo_jac, int(c.numel()), n_nonneg)
    _CACHE[key] = out
    return out


def prox_function(theta_fn, model, T: int, DN: int) -> ca.Function:
    """(p, instants (T,), Theta_0 vec (q T,), kappa) -> D N kappa / (T q) sum_i ||(Theta_p(t_i) - Theta_0(t_i)) / v||^2,
    bilevel's proximal term on the scale of sum_d ||r_d||^2 (bilevel's F times D N)."""
    q = model.q
    pp, inst, th0, kappa = ca.SX.sym("p", model.size), ca.SX.sym("t", T), ca.SX.sym("th0", q * T), ca.SX.sym("k")
    diff = ca.vec(theta_fn.map(T)(pp, inst.T)) - th0
    return ca.Function("prox", [pp, inst, th0, kappa], [DN * kappa / (T * q) * ca.sumsqr(diff) / model.value**2])


def _derivatives(p, wd, pard, c, r, demo_jac, theta_fn, model, wall, parall, D, T, n_nonneg, nlp, prox) -> dict:
    """Ipopt's constraint Jacobian and Lagrangian Hessian assembled from per-demo SX derivatives.

    The NLP is block-arrow: demo d couples only its own w_d and the shared p, so
    J = [dc_d/dp | blockdiag(dc_d/dw_d)] (plus the Theta >= 0 rows in p) and
    H = sum_d H_d over (p, w_d) with H_d the Hessian of lam_f ||r_d||^2 / s + lam_d^T c_d.
    Differentiating the MX graph instead (CasADi's default) took most of the fit on sys2.
    """
    P, nd, npd = p.numel(), wd.numel(), pard.numel()
    nc = c.numel()
    s, lam_f, lam_c = ca.SX.sym("s"), ca.SX.sym("lam_f"), ca.SX.sym("lam_c", nc)
    z = ca.vertcat(p, wd)
    Hd = ca.hessian(lam_f * ca.sumsqr(r) / s + ca.dot(lam_c, c), z)[0]
    hess_demo = ca.Function("hess_demo", [p, wd, pard, s, lam_f, lam_c], [Hd])
    jac_demo = ca.Function("jac_demo", [p, wd, pard], [demo_jac(p, wd, pard)[1], demo_jac(p, wd, pard)[0]])

    lamf, lamg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp["g"].numel())
    pall, W = wall[:P], ca.reshape(wall[P:], nd, D)
    Par = ca.reshape(parall[: D * npd], npd, D)
    Jp, Jw = jac_demo.map(D)(pall, W, Par)  # (nc, D P), (nc, D nd)
    Lc = ca.reshape(lamg[: D * nc], nc, D)
    Hs = hess_demo.map(D)(pall, W, Par, parall[-1], lamf, Lc)  # (P + nd, D (P + nd))
    k = P + nd
    Hpp = sum(Hs[:P, d * k : d * k + P] for d in range(D))
    pn, inst, th0, kap = ca.SX.sym("p", P), ca.SX.sym("t", T), ca.SX.sym("th0", model.q * T), ca.SX.sym("k")
    hprox = ca.Function("hess_prox", [pn, inst, th0, kap], [ca.hessian(prox(pn, inst, th0, kap), pn)[0]])
    q = model.q
    Hpp = (
        Hpp
        + lamf
        * hprox(pall, parall[D * npd : D * npd + T], parall[D * npd + T : D * npd + T + T * q], parall[-2])
        / parall[-1]
    )
    rows_p = [Jp[:, d * P : (d + 1) * P] for d in range(D)]
    Jpp, Jww = ca.vertcat(*rows_p), ca.diagcat(*[Jw[:, d * nd : (d + 1) * nd] for d in range(D)])
    if n_nonneg:
        pn, inst, ln = ca.SX.sym("p", P), ca.SX.sym("t", T), ca.SX.sym("l", n_nonneg)
        gn = ca.vec(theta_fn.map(T)(pn, inst.T)[model.free, :]) / model.value
        jn = ca.Function("jac_nonneg", [pn, inst], [ca.jacobian(gn, pn)])
        hn = ca.Function("hess_nonneg", [pn, inst, ln], [ca.hessian(ca.dot(ln, gn), pn)[0]])
        Jn = jn(pall, parall[D * npd : D * npd + T])
        Hn = hn(pall, parall[D * npd : D * npd + T], lamg[D * nc :])
        Jpp = ca.vertcat(Jpp, Jn)
        Jww = ca.vertcat(Jww, ca.MX(n_nonneg, D * nd))
        Hpp = Hpp + Hn
    J = ca.horzcat(Jpp, Jww)
    Hpw = ca.horzcat(*[Hs[:P, d * k + P : (d + 1) * k] for d in range(D)])
    Hww = ca.diagcat(*[Hs[P:, d * k + P : (d + 1) * k] for d in range(D)])
    H = ca.triu(ca.blockcat([[Hpp, Hpw], [Hpw.T, Hww]]))
    x, par = wall, parall
    return {
        "jac_g": ca.Function("nlp_jac_g", [x, par], [nlp["g"], J], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "nlp_hess_l", [x, par, lamf, lamg], [H], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
        ),
    }


def options(max_iter: int, tol: float) -> dict:
    """Ipopt settings: the suite's (silent, exact Hessian) with this method's tolerance and iteration limit,
    and at most the fit's wall-time budget (:data:`iocbench.core.solvebounds.FIT_WALL_TIME`) per call."""
    base = ipopt_options(max_iter)
    return {
        **base,
        "ipopt.max_wall_time": min(float(base["ipopt.max_wall_time"]), float(solvebounds.FIT_WALL_TIME)),
        "ipopt.tol": float(tol),
        "ipopt.acceptable_tol": float(tol) * 100,
        "ipopt.mu_init": 1e-6,
    }
