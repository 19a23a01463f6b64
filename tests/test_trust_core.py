"""Forward solves that cannot mislead, scores against the truth, identifiability at the estimate."""

import math

import numpy as np
import pytest

from iocbench.core.generate import generate_demo_pair, generate_demos
from iocbench.core.identifiability import diagnose, regressor_diagnostic
from iocbench.core.metrics import validation_report
from iocbench.core.ocp import ipopt_solver, solve_shortest_path
from iocbench.core.problem import Problem
from iocbench.plugins import get_profile, get_system

TS, N = 0.1, 60


def test_negative_weight_is_not_convex_and_scores_nan():
    """A negative input weight has no minimiser: the LQ path says "not convex" (Ipopt diverges), and a
    score from it is NaN with a reason, never a number."""
    system = get_system("sys1")
    theta = system.true_theta(get_profile("theta_m1"), TS * np.arange(N))
    theta[:, system.weight_names.index(system.varying)] = -1.0
    x0, xN = np.ones(6), np.zeros(6)
    sol = solve_shortest_path(system, TS, x0, xN, theta)
    assert (sol.solver, sol.status, sol.ok) == ("lq", "not convex", False)
    assert not ipopt_solver(system, N, TS).solve(x0, xN, theta).ok  # the NLP has no minimiser either
    good = system.true_theta(get_profile("theta_m1"), TS * np.arange(N))
    assert solve_shortest_path(system, TS, x0, xN, good).status == "ok"
    demos = generate_demos(system, get_profile("theta_m1"), TS, N, 2, seed=3)
    rep = validation_report(system, demos, lambda t: np.tile(theta[0], (len(t), 1)))
    assert math.isnan(rep["error"]) and rep["failed"] == 2 and "not convex" in rep["reason"]


def test_noise_free_pair_shares_the_truth():
    system = get_system("spring1")
    clean, noisy = generate_demo_pair(system, get_profile("nonlin1"), TS, 20, 3, seed=5, noise=0.01)
    again = generate_demos(system, get_profile("nonlin1"), TS, 20, 3, seed=5, noise=0.0)
    assert clean.equals(again) and not noisy.equals(clean)
    assert 0.005 < np.std(noisy.x - clean.x) < 0.02


def test_regressor_diagnostic_names_the_null_space():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((50, 3))
    A = np.c_[A, A[:, 0] + A[:, 1], np.zeros(50)]  # column 3 = 0 + 1; column 4 zero
    d = regressor_diagnostic(A, ["a", "b", "c", "d", "e"])
    assert d["p"] == 5 and d["rank"] == 3 and d["cond"] == math.inf
    assert {"a", "b", "d", "e"} <= set(d["null"]) and "c" not in d["null"]
    full = regressor_diagnostic(rng.standard_normal((50, 3)), ["a", "b", "c"])
    assert full["rank"] == 3 and full["null"] == [] and 1 <= full["cond"] < 10


@pytest.mark.parametrize("method", ["spioc", "per-step-kkt"])
def test_identifiability_of_constant_and_per_step_models(method):
    """sys1 constant weights are determined (full rank); per-step weights at step 0 are not (their
    state features depend on the fixed x_0 only)."""
    from iocbench.plugins import method_class

    system = get_system("sys1")
    demos = generate_demos(system, get_profile("theta_m1"), TS, 30, 5, seed=1)
    problem = Problem.build(system, demos)
    cls = method_class(method)
    est = cls().fit(problem)
    diag = diagnose(
        problem.kkt, system.weight_names, problem.norm_index, problem.normalization.value, cls, est.get_state()
    )
    assert diag["const"]["rank"] == system.q - 1 and diag["const"]["null"] == []
    if method == "spioc":
        assert diag["model"] is None
    else:
        assert diag["model"]["rank"] < diag["model"]["p"]
        assert any(n.endswith("@0") for n in diag["model"]["null"])


def test_cell_scores_noise_against_the_truth(tmp_path):
    """With noise, test_error is e_v on the noise-free test demos (same seed, noise 0), the observed
    score and the noise floor sit beside it, and every row carries identifiability columns."""
    from iocbench.core.metrics import validation_error
    from iocbench.study.cell import demo_seed, run_cell
    from iocbench.study.spec import parse_study

    data = {
        "name": "noisecell",
        "systems": ["spring1"],
        "profiles": ["nonlin1"],
        "Ts": 0.1,
        "N": 20,
        "D_train": 4,
        "D_val": 2,
        "D_test": 2,
        "noise": 0.01,
        "methods": ["spioc"],
    }
    cell = parse_study(data, tmp_path / "s.toml").cells()[0]
    row = run_cell(cell)[0]
    system, profile = get_system("spring1"), get_profile("nonlin1")
    clean = generate_demos(system, profile, 0.1, 20, 2, demo_seed(cell, "test"), 0.0)
    theta = np.asarray(__import__("json").loads(row["estimate"])["theta"])[0]
    expected = validation_error(system, clean, lambda t: np.tile(theta, (len(t), 1)))
    assert row["test_error"] == pytest.approx(expected, rel=1e-9)
    assert row["test_error_observed"] > row["test_error"]
    assert row["noise_floor"] == pytest.approx(0.01 * math.sqrt(system.n + system.m))
    assert row["test_error_truth"] < 1e-10 and row["error_floor"] >= 10 * row["test_error_truth"]
    assert row["ident_const_rank"] == system.q - 1 and row["score_reason"] == ""


def test_report_metrics_key(tmp_path):
    """[report] metrics names the row columns a section's table shows; it must be a list of names."""
    from iocbench.study.spec import REPORT_KEYS, StudyError, parse_study

    base = {
        "name": "m",
        "systems": ["spring1"],
        "profiles": ["constant"],
        "Ts": 0.1,
        "N": 10,
        "D_train": 2,
        "D_val": 1,
        "D_test": 1,
        "methods": ["spioc"],
    }
    assert "metrics" in REPORT_KEYS
    study = parse_study({**base, "report": {"metrics": ["test_error", "weight_error_max"]}}, tmp_path / "m.toml")
    assert study.report["metrics"] == ["test_error", "weight_error_max"]
    with pytest.raises(StudyError, match="metrics"):
        parse_study({**base, "report": {"metrics": "test_error"}}, tmp_path / "m.toml")


def test_every_shipped_full_study_has_five_seeds_and_figures_are_registered():
    from iocbench.report.registry import get_claim, get_figure
    from iocbench.report.studies import report_studies

    for profile in ("quick", "full"):
        for study in report_studies(profile):
            for name in study.report["figures"]:
                get_figure(name)
            for name in study.report["claims"]:
                get_claim(name)
            if profile == "full" and study.name.startswith("paper_"):
                assert len(study.seeds) >= 5, study.name


def test_validation_error_starts_each_solve_from_its_demonstration():
    """The quadrotor's fixed-end problem is nonconvex: from the straight line Ipopt stops at another
    local minimum on one of these segments (0.36 away), from the demonstration it stays there, so the
    validation error with the true weights is zero whichever solver runs."""
    quad = get_system("quadrotor")
    demos = generate_demos(quad, None, TS, 25, 10, seed=11)
    truth = lambda t: quad.true_theta(None, t)  # noqa: E731
    far = [
        np.abs(
            solve_shortest_path(quad, TS, demos.x[d, 0], demos.x[d, -1], truth(demos.t[d, :-1]), "ipopt").X - demos.x[d]
        ).max()
        for d in range(demos.D)
    ]
    assert max(far) > 0.1  # the case exists
    for solver in ("ipopt", "auto"):
        rep = validation_report(quad, demos, truth, solver=solver)
        assert rep["failed"] == 0 and rep["error"] < 1e-6, (solver, rep)
