"""TTD-IOC's fast inner solves give the estimates of the generic QP path: the dense active-set QP
(``qp_solver="active-set"``, the default) against qpOASES through CasADi, and the full rows' least squares
by their QR against the rows themselves, on cells where the lasso and Theta >= 0 bind (weights within
1e-8 relative at the training instants where the data determine them to that, the same selected beta,
an objective never above qpOASES's)."""

import numpy as np
import pytest

from iocbench.core.generate import generate_demos
from iocbench.core.problem import Problem
from iocbench.methods.ttd_ioc import varpro
from iocbench.plugins import get_profile, get_system, method_class

CELLS = [
    ("sys1", "theta_m1", 0.01, {"E": 2, "beta_f": 0.3, "beta_s": 0.15}, 1e-8),
    ("sys1", "theta_m2", 0.0, {"E": 2, "beta_f": 0.02, "beta_s": 0.01}, 1e-8),
    # sys2's lasso inner problems are flat to ~1e-15 of the objective over ~1e-8 of z (K^T K has
    # cond ~1e13): the solvers' z agree to that, and the active-set one's objective is the lower
    ("sys2", "theta_m1", 0.0, {"E": 1, "beta_f": 0.02, "beta_s": 0.01}, 1e-7),
]


def _problem(system_name, profile, noise):
    system, prof = get_system(system_name), get_profile(profile)
    train = generate_demos(system, prof, 0.1, 30, 5, seed=1, noise=noise)
    val = generate_demos(system, prof, 0.1, 30, 3, seed=2, noise=noise)
    return Problem.build(system, train, val)


def _fit(prob, qp_solver, params):
    est = method_class("ttd-ioc")(omega_i=0.5, omega_f=2.5, omega_s=1.0, qp_solver=qp_solver, **params)
    return est.fit(prob)


@pytest.mark.parametrize("cell", CELLS, ids=lambda c: f"{c[0]}-{c[1]}-{c[2]}")
def test_active_set_fit_matches_the_qpoases_fit(cell):
    prob = _problem(*cell[:3])
    fast, ref = _fit(prob, "active-set", cell[3]), _fit(prob, "qpoases", cell[3])
    t = prob.train.t[:, :-1].ravel()
    assert fast.beta_ == ref.beta_
    for a, b in zip(fast.per_beta_, ref.per_beta_):  # every beta of the line search, not only the chosen
        th_a = _theta(a, t)
        th_b = _theta(b, t)
        np.testing.assert_allclose(th_a, th_b, rtol=0, atol=cell[4] * np.abs(th_b).max())
        assert a["objective"] <= b["objective"] * (1 + 1e-12) + 1e-20  # never a worse optimum
    assert any(r["inner"].startswith("active-set") for e in fast.per_beta_ for r in e["starts"])  # the QP ran


def _theta(entry, t):
    from iocbench.core import trig

    return trig.omega(np.asarray(entry["frequencies"]), t) @ np.asarray(entry["A"])


def test_qr_rows_match_the_rows_themselves():
    """The exact setup's QR system (``TTDSetup.exact``) and the D*Nm rows give the same inner solutions."""
    prob = _problem("sys2", "theta_m1", 0.0)
    setup = varpro.TTDSetup.from_problem(prob, 2)
    qr, rows = setup.exact(), varpro.TTDSetup.from_problem(prob, 2, compress=False)
    assert qr.compressed is not None and qr.compressed.exact and rows.compressed is None
    for W in ([0.5, 1.5], [1.0, 2.2]):
        for lw in (0.0, 1e-2 * setup.scale / setup.value):
            a, b = varpro.inner_solve(qr, W, lw, True), varpro.inner_solve(rows, W, lw, True)
            np.testing.assert_allclose(a.z, b.z, rtol=0, atol=1e-8 * np.abs(b.z).max())
            np.testing.assert_allclose(a.objective, b.objective, rtol=1e-9)
            np.testing.assert_allclose(a.grad, b.grad, rtol=1e-6, atol=1e-9 * np.abs(b.grad).max())
