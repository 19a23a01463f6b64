"""Scenario stages as pure functions: observation, demonstrator, mismatch, capabilities, recorded split."""

import numpy as np
import pytest

from iocbench import plugins
from iocbench.core.generate import generate_demo_pair
from iocbench.scenario import ScenarioError, capabilities, demonstrator, mismatch, observation, recorded


@pytest.fixture(scope="module")
def sys1():
    return plugins.get_system("sys1")


@pytest.fixture(scope="module")
def pair(sys1):
    return generate_demo_pair(sys1, None, 0.1, 20, 3, seed=4)


def _observe(sys1, pair, **spec):
    spec = observation.check(spec, sys1, "t.toml", 20)
    return observation.observe(pair[0], pair[1], spec, sys1, np.random.default_rng(0))


def test_positions_only_masks_and_hides_the_velocities(sys1, pair):
    obs = _observe(sys1, pair, states=["x3", "x1", "x2"])
    hidden = [1, 3, 5]
    assert np.isnan(obs.x[:, :, hidden]).all() and not obs.meta["mask_x"][:, :, hidden].any()
    np.testing.assert_array_equal(obs.x[:, :, [0, 2, 4]], pair[0].x[:, :, [0, 2, 4]])
    assert obs.meta["mask_u"].all() and obs.meta["observation"]["states"] == ["x1", "x2", "x3"]


def test_every_k_keeps_every_kth_sample_on_the_coarse_grid(sys1, pair):
    obs = _observe(sys1, pair, every=3)
    assert obs.N == 6 and obs.Ts == pytest.approx(0.3)
    np.testing.assert_array_equal(obs.x, pair[0].x[:, :19:3])
    np.testing.assert_array_equal(obs.u, pair[0].u[:, :18:3])


def test_missing_drops_one_contiguous_segment_per_demo(sys1, pair):
    obs = _observe(sys1, pair, missing=0.25)
    gone = ~obs.meta["mask_x"].any(axis=2)
    for row in gone:
        k = np.flatnonzero(row)
        assert k.size == round(0.25 * 21) and np.all(np.diff(k) == 1)
    assert np.isnan(obs.x[gone]).all()


def test_per_channel_noise_touches_only_the_named_channels(sys1, pair):
    obs = _observe(sys1, pair, noise={"x2": 0.1, "f3": 0.2})
    dx, du = obs.x - pair[0].x, obs.u - pair[0].u
    assert np.all(dx[:, :, [0, 1, 3, 4, 5]] == 0) and 0.05 < dx[:, :, 2].std() < 0.2
    assert np.all(du[:, :, :2] == 0) and 0.1 < du[:, :, 2].std() < 0.4


def test_outliers_hit_about_the_fraction_and_are_deterministic(sys1, pair):
    a = _observe(sys1, pair, outliers={"fraction": 0.2, "scale": 1.0})
    b = _observe(sys1, pair, outliers={"fraction": 0.2, "scale": 1.0})
    hit = (a.x != pair[0].x).mean()
    assert 0.1 < hit < 0.3 and np.array_equal(a.x, b.x)


@pytest.mark.parametrize(
    "spec, key, value",
    [
        ({"states": ["x1", "q9"]}, "observation.states", "'q9'"),
        ({"every": 0}, "observation.every", "0"),
        ({"every": 11}, "observation.every", "11"),
        ({"missing": 1.5}, "observation.missing", "1.5"),
        ({"noise": {"x7": 0.1}}, "observation.noise", "'x7'"),
        ({"outliers": {"fraction": 2, "scale": 1}}, "observation.outliers.fraction", "2"),
        ({"seen": True}, "observation.seen", "True"),
    ],
)
def test_bad_observation_values_name_key_and_value(sys1, spec, key, value):
    with pytest.raises(ScenarioError, match=rf"^t.toml: key '{key}': value {value}: [^\n]+$"):
        observation.check(spec, sys1, "t.toml", 20)


def test_capabilities_name_the_first_unmet_need(sys1, pair):
    class Full:
        pass

    class Partial:
        needs_full_state = False
        needs_inputs = False

    assert capabilities.not_applicable(Full, pair[1]) == ""
    pos = _observe(sys1, pair, states=["x1", "x2", "x3"])
    assert capabilities.not_applicable(Full, pos) == "needs the full state; not observed: x1dot, x2dot, x3dot"
    assert capabilities.not_applicable(Partial, pos) == ""
    assert "inputs" in capabilities.not_applicable(Full, _observe(sys1, pair, inputs=False))
    assert "missing" in capabilities.not_applicable(Partial, _observe(sys1, pair, missing=0.2))


def test_noisy_demonstrator_without_noise_is_the_optimal_one(sys1):
    spec = demonstrator.check({"kind": "noisy", "actuation_noise": 0.0}, sys1, "t.toml")
    opt = generate_demo_pair(sys1, None, 0.1, 8, 2, seed=3)[0]
    closed = demonstrator.generate(sys1, None, 0.1, 8, 2, 3, 0.0, spec)[0]
    np.testing.assert_allclose(closed.x, opt.x, atol=1e-7)
    np.testing.assert_allclose(closed.u, opt.u, atol=1e-7)


def test_mpc_and_actuation_noise_change_the_demonstrations_not_x0(sys1):
    opt = generate_demo_pair(sys1, None, 0.1, 10, 2, seed=3)[0]
    mpc = demonstrator.generate(sys1, None, 0.1, 10, 2, 3, 0.0, {"kind": "mpc", "horizon": 2})[0]
    noisy = demonstrator.generate(sys1, None, 0.1, 10, 2, 3, 0.0, {"kind": "noisy", "actuation_noise": 0.5})[0]
    for d in (mpc, noisy):
        np.testing.assert_allclose(d.x[:, 0], opt.x[:, 0], atol=1e-12)
        assert np.abs(d.u - opt.u).max() > 1e-3
    assert noisy.meta["demonstrator"] == {"kind": "noisy", "actuation_noise": 0.5}


@pytest.mark.parametrize(
    "table, key",
    [
        ({"kind": "greedy"}, "demonstrator.kind"),
        ({"kind": "mpc"}, "demonstrator.horizon"),
        ({"kind": "mpc", "horizon": 0}, "demonstrator.horizon"),
        ({"kind": "optimal", "horizon": 3}, "demonstrator.horizon"),
        ({"kind": "noisy", "actuation_noise": -1}, "demonstrator.actuation_noise"),
    ],
)
def test_bad_demonstrator_values_name_the_key(sys1, table, key):
    with pytest.raises(ScenarioError, match=rf"^t.toml: key '{key}': value "):
        demonstrator.check(table, sys1, "t.toml")


def test_mismatch_scales_the_plant_and_rejects_unknown_parameters(sys1):
    plant = mismatch.plant(sys1, mismatch.check({"m1": 1.5}, sys1, "t.toml"))
    assert plant.params["m1"] == 1.5 * sys1.params["m1"] and sys1.params["m1"] == 1.0
    assert mismatch.plant(sys1, {}) is sys1
    with pytest.raises(ScenarioError, match=r"key 'mismatch.mass': value 2"):
        mismatch.check({"mass": 2}, sys1, "t.toml")
    with pytest.raises(ScenarioError, match=r"key 'mismatch.m1': value -1"):
        mismatch.check({"m1": -1}, sys1, "t.toml")


def test_recorded_split_is_disjoint_and_seeded(pair):
    demos = generate_demo_pair(plugins.get_system("sys1"), None, 0.1, 4, 7, seed=1)[0]
    a = recorded.split(demos, {"train": 3, "val": 2, "test": 2}, seed=5)
    b = recorded.split(demos, {"train": 3, "val": 2, "test": 2}, seed=5)
    c = recorded.split(demos, {"train": 3, "val": 2, "test": 2}, seed=6)
    rows = np.concatenate([a[r].x[:, 0, 0] for r in ("train", "val", "test")])
    assert sorted(rows) == sorted(demos.x[:, 0, 0])
    assert all(a[r].equals(b[r]) for r in a) and not all(a[r].equals(c[r]) for r in a)
