"""TTD-IOC (methods/ttd_ioc/, iocbench/core/trig.py): recovery, solvers, boxes, noise.

sys1 (and sys2), Ts = 0.1 s, N = 60, 10 training demos (seed 1) and 5 validation demos (seed 2).
The Ipopt solver runs from one start near the truth, W0 = (1.5, 2.5) (omega grid 1.5..2.5 step 1),
to keep the test time small; the default 3-start grid is exercised by the varpro tests and by the asv
benchmarks in benchmarks/bench_ttd.py.
"""

import numpy as np
import pytest

from iocbench import load_estimate, save_estimate
from iocbench.core import trig
from iocbench.core.generate import generate_demos
from iocbench.core.metrics import validation_error, weight_error
from iocbench.core.problem import Problem
from iocbench.methods.ttd_ioc.varpro import TTDSetup, inner_solve
from iocbench.plugins import get_profile, get_system, method_class

TTD = method_class("ttd-ioc")
NEAR = {"omega_i": 1.5, "omega_f": 2.5, "omega_s": 1.0}  # one Ipopt start near W = (2, 3)
_CACHE: dict = {}


def problem(system_name="sys1", profile="theta_m1", noise=0.0, *, D_train=10, D_val=5, **system_params):
    key = (system_name, profile, noise, D_train, D_val, tuple(sorted((k, tuple(v)) for k, v in system_params.items())))
    if key not in _CACHE:
        system = get_system(system_name, **system_params)
        prof = get_profile(profile)
        train = generate_demos(system, prof, 0.1, 60, D_train, seed=1, noise=noise)
        val = generate_demos(system, prof, 0.1, 60, D_val, seed=2, noise=noise)
        _CACHE[key] = Problem.build(system, train, val)
    return _CACHE[key]


def true_theta(prob, profile, t):
    return prob.system.true_theta(get_profile(profile), t)


def max_weight_error(est, prob, profile):
    t = prob.train.t[0, :-1]
    return weight_error(est.theta(t), true_theta(prob, profile, t))["max"]


# -- the basis ---------------------------------------------------------------------------
def test_omega_matches_the_paper_row_vector_and_its_derivative():
    W, t = np.array([2.0, 3.0]), np.array([0.0, 0.3, 1.7])
    Om = trig.omega(W, t)
    assert Om.shape == (3, 5)
    np.testing.assert_allclose(Om[1], [1, np.cos(0.6), np.sin(0.6), np.cos(0.9), np.sin(0.9)])
    h = 1e-6
    for e in range(2):
        fd = (trig.omega(W + h * np.eye(2)[e], t) - trig.omega(W - h * np.eye(2)[e], t)) / (2 * h)
        np.testing.assert_allclose(trig.omega_dW(W, t)[e], fd, atol=1e-8)


def test_free_entries_round_trip_and_fixed_column():
    A = trig.assemble_A(np.arange(5 * 8, dtype=float), 2, 9, 3, 7.0)
    np.testing.assert_array_equal(A[:, 3], [7.0, 0, 0, 0, 0])
    np.testing.assert_array_equal(trig.free_entries(A, 3), np.arange(40.0))
    assert trig.lasso_mask(2, 9).sum() == 4 * 8 and not trig.lasso_mask(2, 9)[0]


def test_sorting_frequencies_keeps_theta():
    rng = np.random.default_rng(0)
    W, A, t = np.array([3.0, 0.7, 2.0]), rng.normal(size=(7, 4)), np.linspace(0, 5, 11)
    Ws, As = trig.sort_frequencies(W, A)
    np.testing.assert_array_equal(Ws, [0.7, 2.0, 3.0])
    np.testing.assert_allclose(trig.omega(Ws, t) @ As, trig.omega(W, t) @ A, atol=1e-13)


def test_frequency_starts():
    np.testing.assert_allclose(trig.frequency_starts(2, 0.5, 2.5, 1.0, 0.05, 5.0), [[0.5, 1.5], [0.5, 2.5], [1.5, 2.5]])
    np.testing.assert_allclose(trig.frequency_starts(1, 0.8, 0.8, 0.0, 0.05, 5.0), [[0.8]])
    s = trig.frequency_starts(3, 0.5, 1.5, 1.0, 0.05, 5.0)  # fewer grid values than E
    assert s.shape[1] == 3 and np.all(np.diff(s, axis=1) > 0)


def test_basis_map_feeds_kkt_linear_system_and_fast_matrix_agrees():
    prob = problem()
    setup = TTDSetup.from_problem(prob, 2)
    W = np.array([1.7, 3.2])
    basis, offset = trig.basis_map(W, prob.kkt.t, prob.system.q, prob.norm_index, prob.normalization.value)
    A, b, C = prob.kkt.linear_system(basis, offset)
    np.testing.assert_allclose(setup.matrix(W), A, rtol=0, atol=1e-12 * np.abs(A).max())
    np.testing.assert_allclose(setup.b, b)
    # z of the true A gives a zero projected residual (exact data)
    Atrue = np.zeros((5, prob.system.q))
    Atrue[0] = [prob.system.weights[w] for w in prob.system.weight_names]
    Atrue[[1, 3], prob.system.weight_names.index("f3")] = 1.5
    z = trig.free_entries(Atrue, prob.norm_index)
    Bt, ot = trig.basis_map([2.0, 3.0], prob.kkt.t, prob.system.q, prob.norm_index, 7.0)
    At, bt, _ = prob.kkt.linear_system(Bt, ot)
    assert np.linalg.norm(At @ z - bt) < 1e-10 * np.linalg.norm(bt)


# -- the inner problem -------------------------------------------------------------------
@pytest.mark.parametrize(
    "beta, nonneg, W", [(0.0, False, [2.1, 2.8]), (0.05, True, [2.1, 2.8]), (0.0, True, [0.4, 0.9])]
)
def test_envelope_gradient_matches_finite_differences(beta, nonneg, W):
    setup = TTDSetup.from_problem(problem(), 2)
    lw = setup.lasso_weights(beta, relative=True)
    W = np.asarray(W)
    sol = inner_solve(setup, W, lw, nonneg)
    if W[0] < 1:
        assert sol.method.endswith("+nonneg")  # Theta >= 0 binds at this far start
    h = 1e-6
    fd = [
        (inner_solve(setup, W + h * e, lw, nonneg).objective - inner_solve(setup, W - h * e, lw, nonneg).objective)
        / (2 * h)
        for e in np.eye(2)
    ]
    np.testing.assert_allclose(sol.grad, fd, rtol=1e-4, atol=1e-9)


def test_qp_path_equals_least_squares_when_nothing_binds():
    setup = TTDSetup.from_problem(problem(), 2)
    W = np.array([2.1, 2.8])
    ls = inner_solve(setup, W, 0.0, False)
    for solver in ("active-set", "qpoases"):
        qp = inner_solve(setup, W, 1e-300, False, qp=solver)  # positive lasso weight forces the QP path
        assert ls.method == "lstsq" and qp.method == solver
        np.testing.assert_allclose(qp.z, ls.z, rtol=0, atol=1e-7 * np.abs(ls.z).max())


# -- acceptance: exact recovery of theta_m1 -----------------------------------------------
@pytest.mark.parametrize(
    "solver, extra",
    [
        ("varpro", {}),
        pytest.param("ipopt", NEAR, marks=pytest.mark.slow),
        pytest.param("ipopt", {**NEAR, "ipopt_form": "multipliers"}, marks=pytest.mark.slow),
    ],
    ids=["varpro", "ipopt-projected", "ipopt-multipliers"],
)
def test_recovers_theta_m1_exactly(solver, extra):
    """Measured: varpro frequencies to 1.4e-14 and max weight error 1.5e-13;
    Ipopt weight error 1.7e-9. The bounds below are 100x those for varpro, 1e-6 for Ipopt."""
    prob = problem()
    est = TTD(E=2, solver=solver, **extra).fit(prob)
    assert est.diagnostics_["status"] == "ok", est.diagnostics_
    tol = 1e-12 if solver == "varpro" else 1e-6
    np.testing.assert_allclose(est.frequencies_, [2.0, 3.0], atol=tol)
    assert max_weight_error(est, prob, "theta_m1") < (1.5e-11 if solver == "varpro" else 1e-6)
    assert prob.validation_error(est.theta) < 1e-8
    j = prob.system.weight_names.index("f3")
    np.testing.assert_allclose(est.A_[[1, 3], j], [1.5, 1.5], atol=1e-6)
    assert est.A_.shape == (5, prob.system.q)


@pytest.mark.slow
def test_solvers_reach_the_same_lasso_optimum():
    prob = problem()
    kw = dict(E=2, beta_i=0.01, beta_f=0.01, **NEAR)
    vp, ip = TTD(solver="varpro", **kw).fit(prob), TTD(solver="ipopt", **kw).fit(prob)
    assert ip.diagnostics_["status"] == "ok"
    np.testing.assert_allclose(vp.frequencies_, ip.frequencies_, atol=1e-5)
    np.testing.assert_allclose(vp.diagnostics_["objective"], ip.diagnostics_["objective"], rtol=1e-7)
    # the lasso biases the estimate (beta > 0 costs accuracy on exact data)
    assert 1e-4 < max_weight_error(vp, prob, "theta_m1") < 0.05


@pytest.mark.slow
def test_input_boxes_active_at_some_steps():
    # 4 + 2 demos: the boxes are active at 6 % of the steps, in every demo (Ipopt's form takes 5 s, 17 s on 10 + 5)
    prob = problem(u_low=[-0.4] * 3, u_high=[0.4] * 3, D_train=4, D_val=2)
    active = prob.kkt.active
    assert 0 < active.mean() < 0.2 and active.any(axis=(1, 2)).all()
    for solver, extra in (("varpro", {}), ("ipopt", NEAR)):
        est = TTD(solver=solver, **extra).fit(prob)
        assert max_weight_error(est, prob, "theta_m1") < 1e-4, solver
        assert est.per_beta_[0]["n_active"] == prob.kkt.n_active
        assert est.per_beta_[0]["lambda_max"] > 0


# -- the paper's claim: better than constant weights --------------------------------------
CASES = [
    ("sys1", "theta_m1"),
    ("sys1", "theta_m2"),
    ("sys1", "theta_m3"),
    ("sys2", "theta_m1"),
    ("sys2", "theta_m2"),
    ("sys2", "theta_m3"),
]


@pytest.mark.parametrize("system_name, profile", CASES)
def test_validation_error_below_constant_weights(system_name, profile):
    prob = problem(system_name, profile)
    est = TTD().fit(prob)
    e_ttd = prob.validation_error(est.theta)
    const = method_class("spioc")().fit(prob)  # constant weights (methods/spioc.py)
    e_const = prob.validation_error(const.theta)
    assert e_ttd < e_const, (e_ttd, e_const)


# -- noise, line search, contract ---------------------------------------------------------
@pytest.mark.slow
def test_noisy_theta_m1_beats_constant_weights_on_held_out_demos():
    """sigma = 1e-2: the beta line search (selected on the validation demos) keeps the lasso from
    fitting the noise; scored on 5 further held-out demos (seed 3) against spIOC.
    Measured: weight error 0.12 with the search, 0.75 at beta = 0 (the basis fits the noise)."""
    prob = problem(noise=1e-2)
    test = generate_demos(prob.system, get_profile("theta_m1"), 0.1, 60, 5, seed=3, noise=1e-2)
    est = TTD(beta_i=0.0, beta_f=0.02, beta_s=0.01).fit(prob)
    assert est.diagnostics_["status"] == "ok" and np.all(est.theta_ >= -1e-9)
    assert est.beta_ > 0
    const = method_class("spioc")().fit(prob)
    e_ttd, e_const = validation_error(prob.system, test, est.theta), validation_error(prob.system, test, const.theta)
    assert e_ttd < e_const, (e_ttd, e_const)
    assert max_weight_error(est, prob, "theta_m1") < 0.25


@pytest.mark.slow
def test_beta_line_search_selects_by_validation_error():
    prob = problem("sys1", "theta_m1")
    est = TTD(beta_i=0.0, beta_f=0.02, beta_s=0.01).fit(prob)
    errs = [b["val_error"] if b["val_error"] is not None else b["val_error_bound"] for b in est.per_beta_]
    assert [b["beta"] for b in est.per_beta_] == pytest.approx([0.0, 0.01, 0.02])
    assert est.beta_ == est.per_beta_[int(np.argmin(errs))]["beta"] == 0.0
    assert errs[1] > errs[0] and est.diagnostics_["val_error"] == min(errs) == est.per_beta_[0]["val_error"]
    no_val = Problem(prob.system, prob.train, prob.kkt, prob.normalization, None)
    est = TTD(beta_i=0.0, beta_f=0.02, beta_s=0.01)
    assert est.skip(no_val)[0]
    with pytest.raises(ValueError, match="validation"):
        est.fit(no_val)
    TTD(beta_i=0.01, beta_f=0.01).fit(no_val)  # a single beta needs no validation


def test_absolute_beta_is_the_papers_raw_weight():
    setup = TTDSetup.from_problem(problem(), 2)
    np.testing.assert_allclose(setup.lasso_weights(0.05, relative=False), 0.05)
    np.testing.assert_allclose(setup.lasso_weights(0.05, relative=True), 0.05 * setup.scale / setup.value)


@pytest.mark.parametrize("E", [1, 3])
def test_other_basis_sizes_and_json_round_trip(E, tmp_path):
    prob = problem()
    est = TTD(E=E).fit(prob)
    assert est.frequencies_.shape == (E,) and est.A_.shape == (2 * E + 1, prob.system.q)
    assert np.all(np.diff(est.frequencies_) >= 0)
    save_estimate(est, tmp_path / "e.json")
    back = load_estimate(tmp_path / "e.json")
    t = np.linspace(-1, 20, 7)
    np.testing.assert_array_equal(back.theta(t), est.theta(t))
    assert back.get_state()["per_beta"][0]["starts"]
    if E == 3:  # the true profile has 2 frequencies: E = 3 fits too
        assert max_weight_error(est, prob, "theta_m1") < 1e-4


@pytest.mark.parametrize("bad", TTD.invalid_parameters)
def test_rejected_hyperparameters_name_parameter_and_value(bad):
    with pytest.raises(ValueError) as info:
        TTD(**bad)
    for key, value in bad.items():
        assert key in str(info.value) and repr(value) in str(info.value)


def test_fit_prints_nothing_to_stdout(capsys):
    """qpOASES' licence banner (printed whenever a CasADi qpOASES solver is built) is swallowed."""
    est = TTD(beta_i=0.01, beta_f=0.01, qp_solver="qpoases").fit(problem())
    assert any(r["inner"].startswith("qpoases") for r in est.per_beta_[0]["starts"])  # a QP was built
    assert capsys.readouterr().out == ""


def test_select_beta_takes_the_smallest_beta_within_the_tie_tolerance():
    from iocbench.methods.ttd_ioc.method import select_beta

    plateau = [0.2, 0.15, 0.1159, 0.1159 * (1 - 1e-5), 0.1159 * (1 - 2e-5)]  # the lasso zeroed everything
    assert select_beta(plateau, 1e-3) == (2, 0.1159)  # Algorithm 1's e <= e_bar would take index 4
    assert select_beta(plateau, 0.0)[0] == 4  # no tolerance: the strict minimum
    assert select_beta([0.3, 0.2, 0.1], 1e-3) == (2, 0.1)  # still falling at the top: the upper edge
    assert select_beta([0.18616, 0.18602], 1e-3)[0] == 0  # 7.5e-4 relative: a tie
    assert select_beta([0.18616, 0.18602], 1e-4)[0] == 1
    assert select_beta([np.nan, 0.5, 0.4], 1e-3) == (2, 0.4)  # failed forward solves are skipped
    k, e = select_beta([np.nan, np.nan], 1e-3)
    assert k == 0 and not np.isfinite(e)
    assert select_beta([None], 1e-3) == (0, np.inf)  # a single beta: no search


def test_beta_search_reports_the_tie_rule_in_its_choice():
    est = TTD(beta_i=0.0, beta_f=0.3, beta_s=0.15).fit(problem(noise=1e-2))
    # a beta whose validation stopped early records a lower bound of its error (above twice the least)
    errors = [e["val_error"] if e["val_error"] is not None else e["val_error_bound"] for e in est.per_beta_]
    k = [e["beta"] for e in est.per_beta_].index(est.beta_)
    assert errors[k] <= min(errors) * (1 + 1e-3)
    assert all(e > min(errors) * (1 + 1e-3) for e in errors[:k])
