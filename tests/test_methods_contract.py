"""The method contract, checked for every discovered method plus a user method loaded by path.

Each method class must expose ``invalid_parameters``: a non-empty list of dicts, each a setting its
constructor rejects with a ValueError naming the parameter. Tiny data: spring1, Ts = 0.1, N = 20,
3 training and 2 validation demos of profile nonlin1.
"""

from pathlib import Path

import numpy as np
import pytest

from iocbench import load_estimate, save_estimate
from iocbench.estimate import to_dict
from iocbench.generate import generate_demos
from iocbench.method import Method
from iocbench.plugins import get_profile, get_system, method_class, methods
from iocbench.problem import Problem

TINY = f"{Path(__file__).parent / 'plugins' / 'tiny_method.py'}:TinyLSQ"
SPECS = [pytest.param(m, id=m) for m in sorted(methods())] + [pytest.param(TINY, id="tiny-lsq-by-path")]
BASELINES = ["spioc", "per-step-kkt", "sliding-window-kf"]
T_ANY = np.array([3.7, -1.0, 0.0, 0.05, 1.234, 1.9, 2.5, 100.0])  # unsorted, outside the span too


@pytest.fixture(scope="module")
def tiny():
    system = get_system("spring1")
    demos = generate_demos(system, get_profile("nonlin1"), 0.1, 20, 5, seed=7)
    return Problem.build(system, demos.subset(slice(0, 3)), demos.subset(slice(3, 5)))


@pytest.fixture(scope="module")
def fitted(tiny):
    cache = {}

    def get(spec):
        if spec not in cache:
            cls = method_class(spec)
            est = cls()
            skip, reason = est.skip(tiny)
            assert not skip, f"{spec} skips the tiny contract problem: {reason}"
            x = tiny.train.x.copy()
            assert est.fit(tiny) is est
            np.testing.assert_array_equal(tiny.train.x, x)  # fit does not modify the data
            cache[spec] = est
        return cache[spec]

    return get


def test_discovery_includes_baselines_and_path_plugin():
    assert set(BASELINES) <= set(methods())
    cls = method_class(TINY)
    assert issubclass(cls, Method) and cls.name == "tiny-lsq" and "tiny-lsq" not in methods()


@pytest.mark.parametrize("spec", SPECS)
def test_class_attributes(spec):
    cls = method_class(spec)
    assert isinstance(cls.name, str) and cls.name
    assert isinstance(cls.parameters, dict)
    assert isinstance(cls.extension, str) and cls.extension
    bad = getattr(cls, "invalid_parameters", None)
    assert isinstance(bad, list) and bad and all(isinstance(b, dict) and b for b in bad), (
        f"{spec}: define invalid_parameters, a non-empty list of rejected settings"
    )
    assert set().union(*bad) <= set(cls.parameters)


@pytest.mark.parametrize("spec", SPECS)
def test_rejected_hyperparameters(spec):
    cls = method_class(spec)
    for bad in cls.invalid_parameters:
        with pytest.raises(ValueError) as info:
            cls(**bad)
        for key, value in bad.items():
            msg = str(info.value)
            assert key in msg and (repr(value) in msg or str(value) in msg), (bad, msg)
    with pytest.raises(ValueError, match="no_such_parameter"):
        cls(no_such_parameter=1)


@pytest.mark.parametrize("spec", SPECS)
def test_skip_returns_pair(spec, tiny):
    skip = method_class(spec)().skip(tiny)
    assert isinstance(skip, tuple) and len(skip) == 2
    assert isinstance(skip[0], (bool, np.bool_)) and isinstance(skip[1], str)


@pytest.mark.parametrize("spec", SPECS)
def test_fit_and_theta_shape(spec, tiny, fitted):
    est = fitted(spec)
    q = tiny.system.q
    assert est.theta_.shape == (est.theta_t_.size, q)
    np.testing.assert_array_equal(est.theta_t_, tiny.train.t[0, :-1])
    for key in ("status", "iterations", "objective", "wall_s"):
        assert key in est.diagnostics_
    th = est.theta(T_ANY)
    assert th.shape == (T_ANY.size, q) and np.all(np.isfinite(th))
    assert est.theta([]).shape == (0, q)
    np.testing.assert_array_equal(est.theta(est.theta_t_), est.theta_)
    j = tiny.norm_index
    np.testing.assert_allclose(th[:, j], tiny.normalization.value, rtol=1e-9)


@pytest.mark.parametrize("spec", SPECS)
def test_json_round_trip(spec, fitted, tmp_path):
    est = fitted(spec)
    path = tmp_path / "estimate.json"
    save_estimate(est, path)
    back = load_estimate(path)
    assert type(back).__name__ == type(est).__name__ and back.params == est.params
    np.testing.assert_array_equal(back.theta(T_ANY), est.theta(T_ANY))
    np.testing.assert_array_equal(back.theta(est.theta_t_), est.theta_)
    d = to_dict(back)
    for key in (
        "method",
        "parameters",
        "system",
        "weight_names",
        "normalization",
        "t",
        "theta",
        "model",
        "diagnostics",
        "extension",
    ):
        assert key in d
    assert d["theta"] == to_dict(est)["theta"]


@pytest.fixture(scope="module")
def noisy():
    system = get_system("sys1")
    demos = generate_demos(system, get_profile("theta_m1"), 0.1, 60, 15, seed=1, noise=1e-2)
    return Problem.build(system, demos.subset(slice(0, 10)), demos.subset(slice(10, 15)))


@pytest.mark.parametrize("spec", BASELINES + ["ttd-ioc", pytest.param(TINY, id="tiny-lsq-by-path")])
def test_noisy_theta_m1_returns_an_estimate(spec, noisy):
    """sigma = 1e-2 on sys1 / theta_m1: every method returns a finite, non-negative estimate."""
    est = method_class(spec)()
    assert est.skip(noisy) == (False, "")
    est.fit(noisy)
    assert est.diagnostics_["status"] == "ok"
    th = est.theta(noisy.val.t[0, :-1])
    assert th.shape == (60, noisy.system.q) and np.all(np.isfinite(th))
    if spec != TINY:  # Theta >= 0 holds to the solvers' tolerance
        assert np.all(th >= -1e-9 * np.abs(th).max())


def test_estimate_json_is_strict_json_and_keeps_half_open_boxes(tmp_path):
    """Unbounded box entries are written as null (no Infinity) and rebuilt as +-inf."""
    import json

    from iocbench.estimate import system_from_description

    system = get_system("sys1", u_low=[-0.4, -np.inf, -0.4])
    demos = generate_demos(system, get_profile("constant"), 0.1, 20, 3, seed=0)
    est = method_class("spioc")().fit(Problem.build(system, demos))
    save_estimate(est, tmp_path / "e.json")

    def reject(name):
        raise ValueError(f"non-standard JSON constant {name}")

    d = json.loads((tmp_path / "e.json").read_text(), parse_constant=reject)
    assert d["system"]["u_low"] == [-0.4, None, -0.4] and d["system"]["u_high"] == [None] * 3
    back = system_from_description(d["system"])
    np.testing.assert_array_equal(back.u_low_, [-0.4, -np.inf, -0.4])
    np.testing.assert_array_equal(back.u_high_, [np.inf] * 3)


def test_estimate_carries_provenance_through_a_round_trip(tmp_path):
    """Estimate files record the code version and package versions they were fitted with."""
    import json

    import casadi

    import iocbench

    system = get_system("spring1")
    est = method_class("spioc")().fit(Problem.build(system, generate_demos(system, None, 0.1, 20, 3, seed=0)))
    save_estimate(est, tmp_path / "e.json")
    prov = json.loads((tmp_path / "e.json").read_text())["provenance"]
    assert prov["iocbench"] == iocbench.__version__ and prov["casadi"] == casadi.__version__
    assert {"git_commit", "git_dirty", "python", "numpy", "machine"} <= set(prov)
    save_estimate(load_estimate(tmp_path / "e.json"), tmp_path / "again.json")
    assert json.loads((tmp_path / "again.json").read_text())["provenance"] == prov
