"""The system contract split into a plant, a cost and data defaults (iocbench/system_parts.py): a
composed System exposes every attribute of the one-class form, a one-class System is its own plant and
cost, a plant pairs with another cost, the mismatch stage swaps only the plant, and a subclass's
attributes reach the parts."""

import pickle

import casadi as ca
import numpy as np
import pytest

from iocbench.checks import check_system
from iocbench.core.generate import generate_demos
from iocbench.scenario import mismatch
from iocbench.system import Cost, DataDefaults, Plant, System
from iocbench.systems.robotarm import RobotArm
from iocbench.systems.sys1 import Sys1, Sys1Cost, Sys1Plant


def _step(system, Ts=0.1):
    x, u = ca.SX.sym("x", system.n), ca.SX.sym("u", system.m)
    f = ca.Function("f", [x, u], [system.discrete(x, u, Ts), system.features(x, u)])
    rng = np.random.default_rng(3)
    xv, uv = rng.uniform(-1, 1, system.n), rng.normal(size=system.m)
    return [np.asarray(o).ravel() for o in f(xv, uv)]


class PositionCost(Cost):
    """Another cost for sys1's plant: the squared positions and the squared sum of the forces."""

    weights = {"x1": 1.0, "x2": 2.0, "x3": 3.0, "effort": 0.5}
    varying = "x2"

    def features(self, x, u):
        return ca.vertcat(x[0] ** 2, x[2] ** 2, x[4] ** 2, (u[0] + u[1] + u[2]) ** 2)


class Sys1Positions(System):
    name = "sys1-positions"
    plant_class = Sys1Plant
    cost_class = PositionCost
    defaults = DataDefaults(x0_low=(-0.5,) * 6, x0_high=(0.5,) * 6, Ts=0.05, N=30)


def test_a_composed_system_keeps_every_attribute_of_the_one_class_form():
    s = Sys1()
    assert isinstance(s.plant, Sys1Plant) and isinstance(s.cost, Sys1Cost) and s.cost.plant is s.plant
    assert Sys1.state_names == Sys1Plant.state_names and Sys1.parameters is Sys1Plant.parameters
    assert Sys1.weights is Sys1Cost.weights and Sys1.varying == "f3" and Sys1.x0_low == (-1.0,) * 6
    assert s.params is s.plant.params and s.n == 6 and s.m == 3 and s.q == 9
    assert s.weight_names == s.cost.weight_names == Sys1.state_names + Sys1.input_names
    assert s.data_defaults == DataDefaults(x0_low=(-1.0,) * 6, x0_high=(1.0,) * 6)
    t = np.linspace(0, 2, 5)
    assert np.array_equal(s.true_theta(None, t), s.cost.true_theta(None, t))
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    assert str(s.dynamics(x, u)) == str(s.plant.dynamics(x, u))
    assert s.describe()["class"] == "iocbench.systems.sys1.Sys1"


def test_a_one_class_system_is_its_own_plant_and_cost():
    s = RobotArm()
    assert s.plant is s and s.cost is s
    assert s.data_defaults.x0_low == tuple(RobotArm.x0_low) and s.data_defaults.Ts == DataDefaults().Ts


def test_a_plant_paired_with_another_cost():
    """sys1's plant with PositionCost: sys1's dynamics exactly, another cost, and demonstrations from it."""
    paired, nominal = Sys1Positions(), Sys1()
    step_p, feat_p = _step(paired)
    step_n, feat_n = _step(nominal)
    assert np.array_equal(step_p, step_n)  # the same plant
    assert paired.q == 4 and feat_p.shape == (4,) and feat_n.shape == (9,)
    assert paired.weights == PositionCost.weights and paired.data_defaults.N == 30
    check_system(paired)
    demos = generate_demos(paired, None, 0.1, 8, 2, seed=0)
    assert demos.x.shape[-1] == 6 and np.allclose(demos.theta[0, 0], [1.0, 2.0, 3.0, 0.5])


def test_mismatch_scales_the_plant_and_keeps_the_cost():
    nominal = Sys1()
    scaled = mismatch.plant(nominal, {"m1": 1.2, "k2": 0.5})
    assert scaled.params["m1"] == pytest.approx(1.2) and scaled.params["k2"] == pytest.approx(0.5)
    assert nominal.params["m1"] == 1.0  # the nominal system is untouched
    assert type(scaled.cost) is Sys1Cost and scaled.cost.plant is scaled.plant and scaled.weights == nominal.weights
    # what the one-class form did before: a fresh system of the scaled parameters
    fresh = Sys1(**{**nominal.params, "m1": 1.2, "k2": 0.5})
    assert scaled.key() == fresh.key() and np.array_equal(_step(scaled)[0], _step(fresh)[0])
    assert not np.array_equal(_step(scaled)[0], _step(nominal)[0])
    arm = mismatch.plant(RobotArm(), {"m2": 2.0})  # one-class form: a new system of the same class
    assert type(arm) is RobotArm and arm.key() == RobotArm(m2=2.0).key()


def test_a_scaled_plant_that_breaks_its_checks_names_the_system():
    with pytest.raises(ValueError, match=r"^system 'sys1': parameter m1=0\.0 must be > 0"):
        Sys1().plant.with_params(m1=0.0)
    with pytest.raises(ValueError, match=r"^system 'sys1': parameter m1=0 must be > 0"):
        Sys1(m1=0)


def test_a_subclass_attribute_reaches_the_parts():
    class EulerSys1(Sys1):
        name = "sys1-euler"
        discretization = "euler"
        weights = {**Sys1.weights, "x1": 3.0}

    s = EulerSys1()
    assert s.plant.discretization_ == s.discretization_ == "euler" and s.cost.weights["x1"] == 3.0
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 3)
    euler = ca.Function("e", [x, u], [x + 0.1 * Sys1().dynamics(x, u)])
    xv, uv = np.linspace(-1, 1, 6), np.array([0.3, -0.2, 0.1])
    assert np.allclose(_eval(s.discrete(x, u, 0.1), x, u, xv, uv), np.asarray(euler(xv, uv)).ravel(), rtol=0)
    assert s.true_theta(None, [0.0])[0, 0] == 3.0


def _eval(expr, x, u, xv, uv):
    return np.asarray(ca.Function("g", [x, u], [expr])(xv, uv)).ravel()


def test_a_hook_beside_a_composed_part_is_refused_at_class_creation():
    with pytest.raises(TypeError, match=r"defines \['dynamics'\] and composes plant_class=Sys1Plant"):

        class Twice(System):
            name = "twice"
            plant_class = Sys1Plant

            def dynamics(self, x, u):
                return x

    with pytest.raises(TypeError, match=r"defines \['features'\] and composes cost_class=Sys1Cost"):
        type("Twice", (RobotArm,), {"name": "twice", "cost_class": Sys1Cost})


def test_one_class_plant_with_a_composed_cost():
    """A part may be composed alone: the one-class plant of a system without features, sys1's cost."""

    class Chain(System):
        name = "chain"
        state_names, state_units = Sys1Plant.state_names, Sys1Plant.state_units
        input_names, input_units = Sys1Plant.input_names, Sys1Plant.input_units
        parameters = Sys1Plant.parameters
        cost_class = Sys1Cost
        x0_low, x0_high = (-1.0,) * 6, (1.0,) * 6

        def dynamics(self, x, u):
            return Sys1Plant.dynamics(self, x, u)

    s = Chain()
    assert s.plant is s and isinstance(s.cost, Sys1Cost) and s.cost.plant is s
    assert np.array_equal(_step(s)[0], _step(Sys1())[0]) and s.weights == Sys1.weights
    check_system(s)


def test_with_plant_refuses_a_plant_of_other_states():
    class Other(Plant):
        state_names, state_units = ("a",), ("m",)
        input_names, input_units = ("b",), ("N",)

    with pytest.raises(ValueError, match=r"system 'sys1': with_plant: states \['a'\]"):
        Sys1().with_plant(Other())
    with pytest.raises(ValueError, match="with_plant needs a RobotArm"):
        RobotArm().with_plant(Sys1Plant())


def test_standalone_parts_name_themselves():
    plant = Sys1Plant(m2=2.0)
    assert plant.params["m2"] == 2.0 and plant.n == 6 and Sys1Cost(plant).q == 9
    with pytest.raises(ValueError, match="plant Sys1Plant: parameter m2=-1.0 must be > 0"):
        Sys1Plant(m2=-1.0)

    class Bad(Cost):
        weights = {"x1": float("nan")}

    with pytest.raises(ValueError, match="cost Bad: true weight x1=nan"):
        Bad(plant)


def test_a_composed_system_survives_pickle():
    s = Sys1(k1=2.0, u_high=(1.0, 1.0, 1.0))
    back = pickle.loads(pickle.dumps(s))
    assert back.key() == s.key() and back.cost.plant is back.plant
    assert np.array_equal(_step(back)[0], _step(s)[0])
    assert ca.vertcat(back.constraints(ca.SX.sym("x", 6), ca.SX.sym("u", 3))).shape == (3, 1)


USER_FILE = """
from iocbench.system import DataDefaults, System
from iocbench.systems.sys1 import Sys1Cost, Sys1Plant


class ShortSys1(System):
    name = "short-sys1"
    plant_class = Sys1Plant
    cost_class = Sys1Cost
    defaults = DataDefaults(x0_low=(-1.0,) * 6, x0_high=(1.0,) * 6, Ts=0.05, N=7)
"""


def test_the_demos_command_takes_ts_and_n_from_the_data_defaults(tmp_path):
    from iocbench.cli import main
    from iocbench.core.demofiles import load_demos

    (tmp_path / "short.py").write_text(USER_FILE)
    spec = f"{tmp_path / 'short.py'}:ShortSys1"
    assert main(["demos", "--system", spec, "--count", "2", "--out", str(tmp_path / "a.npz")]) == 0
    demos = load_demos(tmp_path / "a.npz")
    assert (demos.N, demos.Ts) == (7, 0.05)
    assert main(["demos", "--system", spec, "--count", "2", "--N", "4", "--out", str(tmp_path / "b.npz")]) == 0
    demos = load_demos(tmp_path / "b.npz")
    assert (demos.N, demos.Ts) == (4, 0.05)  # a flag wins over the default


class CirclePlant(Plant):
    """A point on the unit circle turned at the rate u: a plant with a state manifold."""

    state_names, state_units = ("c", "s"), ("1", "1")
    input_names, input_units = ("w",), ("rad/s",)

    def dynamics(self, x, u):
        return ca.vertcat(-u[0] * x[1], u[0] * x[0])

    def discrete(self, x, u, Ts):
        step = super().discrete(x, u, Ts)
        return step / ca.norm_2(step)

    def project_observed(self, x):
        return x / np.linalg.norm(x, axis=-1, keepdims=True)


class CircleCost(Cost):
    weights = {"c": 1.0, "s": 1.0, "w": 0.1}


class Circle(System):
    name = "circle"
    plant_class = CirclePlant
    cost_class = CircleCost
    defaults = DataDefaults(x0_low=(1.0, 0.0), x0_high=(1.0, 0.0))


def test_a_hook_the_plant_overrides_is_seen_on_the_class():
    """Class-level tests of a hook (``declares_manifold``: project_observed overridden) see the plant's."""
    from iocbench.core.manifold import declares_manifold

    s = Circle()
    assert declares_manifold(s) and not declares_manifold(Sys1())
    assert np.allclose(s.project_observed(np.array([[3.0, 4.0]])), [[0.6, 0.8]])
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    assert np.isclose(np.linalg.norm(_eval(s.discrete(x, u, 0.1), x, u, [1.0, 0.0], [2.0])), 1.0, rtol=1e-14)
    check_system(s)

    class Sub(Circle):  # a subclass inherits the forwarded hooks without being refused
        name = "circle-sub"
        discretization = "euler"

    assert declares_manifold(Sub()) and Sub().plant.discretization_ == "euler"
