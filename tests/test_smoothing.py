"""The smoothing front end (iocbench.core.smoothing), the `smoothed` method wrapper, and scoring on
partly observed demonstrations (no forward solve from a NaN endpoint).

Data: sys1, constant true weights, Ts = 0.1 s, N = 20, 5 demos (seed 4), observed through the
observation stage (positions x1, x2, x3; with or without the inputs).
"""

import numpy as np
import pytest

from iocbench import plugins
from iocbench.core import smoothing
from iocbench.core.generate import generate_demo_pair
from iocbench.core.metrics import validation_report, weight_error
from iocbench.core.ocp import NONFINITE_ENDPOINT, solve_shortest_path
from iocbench.core.problem import Problem
from iocbench.scenario import capabilities, observation

POSITIONS = ["x1", "x2", "x3"]


@pytest.fixture(scope="module")
def sys1():
    return plugins.get_system("sys1")


def _observed(sys1, noise=0.0, **spec):
    truth, gen = generate_demo_pair(sys1, None, 0.1, 20, 5, seed=4, noise=noise)
    spec = observation.check(spec, sys1, "t.toml", 20)
    return truth, gen, observation.observe(truth, gen, spec, sys1, np.random.default_rng(0))


def _werr(est, truth):
    return weight_error(est.theta(truth.t[0, :-1]), truth.theta[0])["max"]


def test_positions_and_inputs_reconstruct_the_hidden_velocities_exactly(sys1):
    truth, _, pos = _observed(sys1, states=POSITIONS)
    rec = smoothing.reconstruct(sys1, pos)
    assert capabilities.fully_observed(rec) and "mask_x" not in rec.meta
    assert np.max(np.abs(rec.x - truth.x)) < 1e-8 and np.max(np.abs(rec.u - truth.u)) < 1e-8


def test_hidden_inputs_are_recovered_through_the_dynamics(sys1):
    truth, _, pos = _observed(sys1, states=POSITIONS, inputs=False)
    rec = smoothing.reconstruct(sys1, pos, input_walk=1e-4)
    assert np.isfinite(rec.u).all()
    assert np.max(np.abs(rec.x[:, :, ::2] - truth.x[:, :, ::2])) < 1e-3  # the observed positions
    rel = np.sqrt(np.mean((rec.u - truth.u) ** 2) / np.mean(truth.u**2))
    assert rel < 0.1, rel
    # the first guess (observed samples interpolated, inputs 0) is far off: the dynamics did the work
    assert np.sqrt(np.mean(truth.u**2)) > 0.1


def test_a_missing_segment_is_bridged_by_the_dynamics(sys1):
    truth, _, obs = _observed(sys1, missing=0.3)
    assert not capabilities.fully_observed(obs)
    rec = smoothing.reconstruct(sys1, obs)
    interpolated = smoothing.filled(obs.t, obs.x, smoothing.masks(obs)[0])
    err = np.max(np.abs(rec.x - truth.x))
    assert err < 1e-2 and err < 0.1 * np.max(np.abs(interpolated - truth.x)), err
    assert np.max(np.abs(rec.u - truth.u)) < 0.05


def test_fully_observed_data_pass_unchanged(sys1):
    truth, gen, _ = _observed(sys1, states=POSITIONS)
    assert smoothing.reconstruct(sys1, gen) is gen


@pytest.mark.parametrize(("noise", "tol"), [(0.0, 1e-6), (0.01, 0.15)])
def test_smoothed_spioc_recovers_the_weights_from_positions_and_inputs(sys1, noise, tol):
    truth, _, pos = _observed(sys1, noise=noise, states=POSITIONS)
    Smoothed = plugins.method_class("smoothed")
    assert capabilities.not_applicable(Smoothed, pos) == ""
    assert capabilities.not_applicable(plugins.method_class("spioc"), pos) != ""
    est = Smoothed(method="spioc").fit(Problem.build(sys1, pos))
    assert _werr(est, truth) < tol, _werr(est, truth)
    assert est.diagnostics_["smoothing"]["input_walk"] is not None


def test_smoothed_ttd_ioc_recovers_the_weights_from_positions_and_inputs(sys1):
    truth, _, pos = _observed(sys1, states=POSITIONS)
    est = plugins.method_class("smoothed")(method="ttd-ioc", method_params={"E": 1}).fit(Problem.build(sys1, pos))
    assert _werr(est, truth) < 1e-4, _werr(est, truth)
    assert est.get_state()["method"] == "ttd-ioc" and "frequencies" in str(est.get_state()["inner"])


def test_smoothed_wraps_a_rejected_method_with_a_clear_error():
    Smoothed = plugins.method_class("smoothed")
    with pytest.raises(ValueError, match="parameter 'method': value 'no-such'"):
        Smoothed(method="no-such")


def test_no_forward_solve_from_a_nan_endpoint(sys1):
    theta = np.tile(sys1.true_theta(None, np.zeros(1))[0], (20, 1))
    x0 = np.array([0.1, np.nan, 0.2, 0.0, 0.3, 0.0])
    sol = solve_shortest_path(sys1, 0.1, x0, np.zeros(6), theta)
    assert not sol.ok and sol.status.startswith(NONFINITE_ENDPOINT) and "x0 entries [1]" in sol.status
    assert sol.solver == "none" and np.isnan(sol.X).all()


def test_scoring_a_partly_observed_set_uses_the_observed_channels_and_estimated_endpoints(sys1):
    truth, _, pos = _observed(sys1, states=POSITIONS, inputs=False)
    assert np.isnan(pos.x[:, 0, 1]).all()  # the initial velocities are hidden
    rep = validation_report(sys1, pos, lambda t: sys1.true_theta(None, t))
    assert rep["failed"] == 0 and rep["error"] < 1e-3, rep["reason"]
    wrong = validation_report(sys1, pos, lambda t: 3 * sys1.true_theta(None, t) * np.r_[1, 1, 1, 1, 1, 1, 3, 1, 1])
    assert wrong["error"] > 10 * rep["error"] + 1e-3


def test_scoring_says_why_when_the_hidden_endpoints_cannot_be_estimated(sys1, monkeypatch):
    from iocbench.core import metrics

    def broken(system, demos):
        raise ValueError("smoothing: demo 0: the state estimation did not converge (test)")

    monkeypatch.setattr(metrics, "_estimated_states", broken)
    _, _, pos = _observed(sys1, states=POSITIONS)
    rep = validation_report(sys1, pos, lambda t: sys1.true_theta(None, t))
    assert np.isnan(rep["error"]) and NONFINITE_ENDPOINT in rep["reason"]


def test_the_noise_floor_counts_the_observed_channels(sys1):
    _, gen, pos = _observed(sys1, states=POSITIONS, inputs=False)
    assert capabilities.observed_channels(gen) == sys1.n + sys1.m
    assert capabilities.observed_channels(pos) == 3
