"""Vector profiles: several weights as functions of t (shipped families found by discovery), their
validation (one line naming the profile, the key and the value) and the scalar profiles unchanged."""

import numpy as np
import pytest

from iocbench import plugins
from iocbench.profile import VectorProfile, is_vector, vector_profile
from iocbench.study.spec import StudyError, load_study

T = np.linspace(0.0, 2.0, 21)


def sys1():
    return plugins.get_system("sys1")


@pytest.mark.parametrize(
    "name", ["sys1_phases2", "sys1_phases3", "sys1_phases4", "reach_phases3", "sys1_inputs_wave", "sys1_drift",
             "sys1_logistic_phases"],
)  # fmt: skip
def test_shipped_vector_profiles_are_discovered_and_give_every_weight(name):
    p = plugins.profile_object(name)
    assert is_vector(p) and name in plugins.profiles()
    system = plugins.get_system("planar-reach" if name.startswith("reach") else "sys1")
    theta = system.true_theta(p, T)
    assert theta.shape == (T.size, len(system.weight_names))
    free = [w for w in system.weight_names if w not in p.weights]
    for w in free:  # the weights it does not name keep their constant true value
        assert np.all(theta[:, system.weight_names.index(w)] == system.weights[w])
    moving = [w for w in p.weights if np.ptp(theta[:, system.weight_names.index(w)]) > 0]
    assert len(moving) >= 2  # several weights at once
    assert system.weight_names[0] in free  # the normalised weight stays constant
    # a scalar t gives (k,), the row of the array evaluation
    assert np.allclose(p(T[7]), p(T)[7]) and p(T[7]).shape == (len(p.weights),)


def test_multiphase_switches_at_its_instants():
    p = plugins.profile_object("sys1_phases3")
    theta = sys1().true_theta(p, [0.0, 0.69, 0.7, 1.39, 1.4, 2.0])
    f1 = theta[:, sys1().weight_names.index("f1")]
    assert f1.tolist() == [2.0, 2.0, 6.0, 6.0, 3.0, 3.0]
    assert p.phases == 3 and p.switch_times == (0.7, 1.4)


def test_smooth_profiles_outside_the_trigonometric_class():
    bump = plugins.get_profile("bump")
    assert not is_vector(bump)
    vals = bump(np.array([0.0, 3.0, 6.0]))
    assert vals[1] == pytest.approx(7.0) and vals[0] == pytest.approx(vals[2]) and vals[0] < 4.01
    s = plugins.get_profile("logistic2to6")(np.array([0.0, 3.0, 6.0]))
    assert s[0] == pytest.approx(2.0, abs=1e-3) and s[1] == pytest.approx(4.0) and s[2] == pytest.approx(6.0, abs=1e-3)


def test_scalar_profiles_unchanged():
    theta = sys1().true_theta(plugins.get_profile("theta_m1"), T)
    j = sys1().weight_names.index("f3")
    assert np.allclose(theta[:, j], 4 + 1.5 * np.cos(2 * T) + 1.5 * np.cos(3 * T))
    assert np.all(np.delete(theta, j, axis=1) == np.delete(sys1().true_theta(None, T), j, axis=1))


def test_every_weight_profile_in_the_systems_order():
    p = VectorProfile("all9", lambda t: np.tile(np.arange(1.0, 10.0), (t.size, 1)), "1..9")
    assert np.all(sys1().true_theta(p, T) == np.arange(1.0, 10.0))


@pytest.mark.parametrize(
    "fn, weights, message",
    [
        (lambda t: np.ones((t.size, 3)), ("f1", "f3"), "returned shape (21, 3) on t of 21 times"),
        (lambda t: np.ones(t.size), ("f1", "f3"), "returns (21, 2)"),
        (lambda t: np.ones((t.size, 9)), None, None),
        (lambda t: np.ones((t.size, 8)), None, "returns (21, 9)"),
        (lambda t: np.full((t.size, 2), np.nan), ("f1", "f3"), "weight 'f1' = nan at t = 0 s is non-finite"),
        (lambda t: np.where(t[:, None] > 1, -1.0, 1.0) * np.ones((1, 2)), ("f1", "f3"), "is negative"),
        (lambda t: np.ones((t.size, 2)) * 1j, ("f1", "f3"), "complex128 values, not real numbers"),
        (lambda t: np.ones((t.size, 2)), ("f1", "nope"), "key 'weights': value 'nope': not a weight of system 'sys1'"),
        (lambda t: 1 / 0, ("f1",), "failed on t (21 times): ZeroDivisionError"),
    ],
)
def test_a_bad_vector_profile_is_rejected_in_one_line(fn, weights, message):
    p = VectorProfile("bad", fn, "bad", weights)
    if message is None:  # the well-formed control case
        assert sys1().true_theta(p, T).shape == (21, 9)
        return
    with pytest.raises(ValueError) as err:
        sys1().true_theta(p, T)
    text = str(err.value)
    assert "\n" not in text and "'bad'" in text and message in text


@pytest.mark.parametrize(
    "weights, message",
    [("f1", "must be a non-empty list"), ((), "must be a non-empty list"), (("f1", "f1"), "named twice"),
     (("f1", 3), "value 3")],
)  # fmt: skip
def test_a_bad_weights_key_is_rejected_at_construction(weights, message):
    with pytest.raises(ValueError, match=message):
        VectorProfile("bad", lambda t: t, "bad", weights)
    with pytest.raises(ValueError, match="key 'fn'"):
        VectorProfile("bad", None, "bad")


def test_decorator_names_the_profile():
    @vector_profile("f1 = 1 + t", weights=("f1",))
    def ramp(t):
        """f1 = 1 + t."""
        return (1.0 + t)[:, None]

    assert ramp.name == "ramp" and ramp.__doc__ == "f1 = 1 + t." and ramp.weights == ("f1",)
    assert sys1().true_theta(ramp, [0.0, 1.0])[:, 6].tolist() == [1.0, 2.0]


STUDY = """
name = "vp"
systems = ["{system}"]
profiles = ["{profile}"]
Ts = 0.1
N = 10
D_train = 2
D_val = 1
D_test = 1
methods = ["spioc"]
"""


def test_a_study_rejects_a_profile_its_system_cannot_take_before_any_cell(tmp_path):
    path = tmp_path / "vp.toml"
    path.write_text(STUDY.format(system="planar-reach", profile="sys1_phases3"))
    with pytest.raises(StudyError) as err:
        load_study(path)
    text = str(err.value)
    assert "\n" not in text and "key 'profiles': value 'sys1_phases3'" in text and "'f1': not a weight" in text
    path.write_text(STUDY.format(system="sys1", profile="sys1_phases3"))
    assert len(load_study(path).cells()) == 1


def test_the_extending_page_vector_profile_example_runs():
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "extending.md").read_text()
    code = next(c for c in re.findall(r"```python\n(.*?)```", text, re.S) if "@vector_profile(" in c)
    namespace: dict = {}
    exec(compile(code, "docs/extending.md vector profile example", "exec"), namespace)
    theta = sys1().true_theta(namespace["my_ramps"], [0.0, 1.0])
    assert theta[:, 6].tolist() == [2.0, 3.0] and theta[:, 8].tolist() == [6.0, 5.0]
