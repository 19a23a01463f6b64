"""Bilevel trajectory matching on partly observed demonstrations (the observation masks).

Data: sys1, constant true weights, Ts = 0.1 s, N = 20, 5 training demos (seed 4); the observation
stage keeps the positions x1, x2, x3 (the velocities are NaN, mask_x False) and, in one case, drops
the inputs too. The constant model is fitted (the start: spIOC on the smoothed demonstrations, since
spIOC and TTD-IOC cannot run on positions only).
"""

import dataclasses

import numpy as np
import pytest

from iocbench import plugins
from iocbench.core.generate import generate_demo_pair
from iocbench.core.metrics import weight_error
from iocbench.core.problem import Problem
from iocbench.scenario import capabilities, observation

Bilevel = plugins.method_class("bilevel")
POSITIONS = ["x1", "x2", "x3"]


@pytest.fixture(scope="module")
def sys1():
    return plugins.get_system("sys1")


def _observed(sys1, noise=0.0, seed=4, **spec):
    truth, gen = generate_demo_pair(sys1, None, 0.1, 20, 5, seed=seed, noise=noise)
    spec = observation.check(spec, sys1, "t.toml", 20)
    return truth, observation.observe(truth, gen, spec, sys1, np.random.default_rng(0))


def _fit(sys1, demos, **params):
    est = Bilevel(model="constant", **params).fit(Problem.build(sys1, demos))
    return est


def _error(est, truth):
    t = truth.t[0, :-1]
    return weight_error(est.theta(t), truth.theta[0])["max"]


def test_bilevel_declares_it_runs_on_partial_observations(sys1):
    _, pos = _observed(sys1, states=POSITIONS, inputs=False, missing=0.2)
    assert capabilities.not_applicable(Bilevel, pos) == ""
    assert capabilities.not_applicable(plugins.method_class("spioc"), pos) != ""


@pytest.mark.parametrize(("noise", "tol"), [(0.0, 1e-6), (1e-3, 0.02)])
def test_positions_only_recovers_the_weights(sys1, noise, tol):
    truth, pos = _observed(sys1, noise=noise, states=POSITIONS)
    assert np.isnan(pos.x[:, :, 1::2]).all() and not np.isnan(pos.x[:, :, ::2]).any()
    est = _fit(sys1, pos)
    assert "smoothed" in est.diagnostics_["init"]
    assert est.endpoints_ is not None and np.isfinite(est.endpoints_).all()
    assert _error(est, truth) < tol, (_error(est, truth), est.diagnostics_)


def test_positions_only_without_inputs_recovers_the_weights(sys1):
    truth, pos = _observed(sys1, states=POSITIONS, inputs=False)
    est = _fit(sys1, pos)
    assert _error(est, truth) < 1e-6, (_error(est, truth), est.diagnostics_)


def test_missing_segment_recovers_the_weights(sys1):
    truth, obs = _observed(sys1, missing=0.3)
    est = _fit(sys1, obs)
    assert _error(est, truth) < 1e-6, (_error(est, truth), est.diagnostics_)


def test_ignoring_the_mask_breaks_the_recovery(sys1):
    """The same positions-only data with the hidden velocities filled by 0 and declared observed (a
    mask handling that trusts the values): the fit must go wrong, so the masked fit's success above
    comes from the mask."""
    truth, pos = _observed(sys1, states=POSITIONS)
    broken = dataclasses.replace(pos, x=np.nan_to_num(pos.x), meta={**pos.meta, "mask_x": np.ones(pos.x.shape, bool)})
    assert _error(_fit(sys1, broken), truth) > 0.1


def test_fixed_endpoints_skip_when_an_endpoint_is_hidden(sys1):
    _, pos = _observed(sys1, states=POSITIONS)
    skip, why = Bilevel(endpoints="fixed").skip(Problem.build(sys1, pos))
    assert skip and "endpoint" in why
    # an explicit start method that needs the full state runs on the smoothed demonstrations instead
    assert Bilevel(init="spioc").skip(Problem.build(sys1, pos)) == (False, "")


def test_an_explicit_start_method_runs_on_the_smoothed_demonstrations(sys1):
    """init="ttd-ioc" (the robustness study's setting): TTD-IOC cannot run on positions only, so the
    fit does not skip but starts from TTD-IOC fitted on the smoothed demonstrations."""
    truth, pos = _observed(sys1, states=POSITIONS)
    _, val = _observed(sys1, seed=5, states=POSITIONS)  # TTD-IOC's beta search: other demonstrations
    assert not np.allclose(np.nan_to_num(val.x), np.nan_to_num(pos.x))
    params = {"init": "ttd-ioc", "init_params": {"beta_i": 0.0, "beta_f": 1.2, "beta_s": 0.6}}
    problem = Problem.build(sys1, pos, val)
    assert Bilevel(model="constant", **params).skip(problem) == (False, "")
    est = Bilevel(model="constant", **params).fit(problem)
    assert "ttd-ioc" in est.diagnostics_["init"] and "smoothed" in est.diagnostics_["init"]
    assert _error(est, truth) < 1e-6, (_error(est, truth), est.diagnostics_)
