"""``check_system`` checks every hook of each part of the system contract (iocbench/checks.py): each
check fails, in one line naming the hook and the value, on a system built to break it; every shipped
and test-plugin system, either form, passes. (The observation hook's checks: tests/test_system_observed.py.)"""

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from iocbench.checks import check_system
from iocbench.system import Cost, DataDefaults, Plant, System

PLUGINS = Path(__file__).parent / "plugins"


class SpringPlant(Plant):
    state_names, state_units = ("p", "v"), ("m", "m/s")
    input_names, input_units = ("f",), ("N",)
    parameters = {"k": 1.0}

    def dynamics(self, x, u):
        return ca.vertcat(x[1], -self.params["k"] * x[0] + u[0])


class SpringCost(Cost):
    weights = {"p": 1.0, "v": 1.0, "f": 1.0}
    varying = "f"


class Spring(System):
    name = "spring-check"
    plant_class = SpringPlant
    cost_class = SpringCost
    defaults = DataDefaults(x0_low=(-1.0, -1.0), x0_high=(1.0, 1.0), Ts=0.1, N=20)


def _plant(**attrs):
    return type("P", (SpringPlant,), attrs)


def _cost(**attrs):
    return type("C", (SpringCost,), attrs)


def _system(plant=SpringPlant, cost=SpringCost, defaults=Spring.defaults, **attrs):
    return type(
        "S", (System,), {"name": "broken", "plant_class": plant, "cost_class": cost, "defaults": defaults, **attrs}
    )


def _data(**changes):
    return _system(defaults=dataclasses.replace(Spring.defaults, **changes))


def _mutated(**attrs):
    system = Spring()
    for key, value in attrs.items():
        setattr(system, key, value)
    return system


BROKEN = [
    # data defaults
    (_data(x0_low=(-1.0,)), r"data_defaults\.x0_low=\[-1\.0\]: needs n = 2 finite numbers"),
    (_data(x0_high=(1.0, float("inf"))), r"data_defaults\.x0_high=\[1\.0, inf\]: needs n = 2 finite"),
    (_data(x0_high=("a", "b")), r"data_defaults\.x0_high=\('a', 'b'\) is not a sequence of numbers"),
    (_data(x0_low=(2.0, -1.0)), r"data_defaults\.x0_low=\[2\.0, -1\.0\] exceeds x0_high"),
    (_data(Ts=0.0), r"data_defaults\.Ts=0\.0 must be a finite number > 0"),
    (_data(Ts=float("nan")), r"data_defaults\.Ts=nan must be"),
    (_data(N=1), r"data_defaults\.N=1 must be an integer >= 2"),
    (_data(N=2.5), r"data_defaults\.N=2\.5 must be an integer"),
    # plant: names, units, boxes
    (_system(_plant(input_names=(), input_units=())), r"plant\.input_names=\(\) must be a non-empty tuple"),
    (_system(_plant(state_units=("m",))), r"plant\.state_units=\('m',\) needs one unit per name \(2\)"),
    (_system(_plant(input_units=())), r"plant\.input_units=\(\) needs one unit per name \(1\)"),
    (_mutated(u_low_=np.zeros(3)), r"plant\.u_low has shape \(3,\); expected \(1,\)"),
    # plant: dynamics
    (_system(_plant(dynamics=lambda self, x, u: x[0])), r"plant\.dynamics returned shape \(1, 1\); expected \(2, 1\)"),
    (_system(_plant(dynamics=lambda self, x, u: [x[1], u[0]])), r"plant\.dynamics returned list; expected a CasADi"),
    (
        _system(_plant(dynamics=lambda self, x, u: ca.vertcat(x[1], ca.SX.sym("z")))),
        r"plant\.dynamics is not a function of x and u alone",
    ),
    (
        _system(_plant(dynamics=lambda self, x, u: ca.vertcat(x[1], ca.log(-(x[0] ** 2) - 1)))),
        r"plant\.dynamics is not finite at x = \[",
    ),
    # plant: discrete, its roll-out, constraints
    (
        _system(_plant(discrete=lambda self, x, u, Ts: x[:1])),
        r"plant\.discrete returned shape \(1, 1\); expected \(2, 1\)",
    ),
    (
        _system(_plant(discrete=lambda self, x, u, Ts: 1e200 * x + 1)),
        r"plant\.discrete rolled out from the box with u = \[0\.0\] is not finite after 2 steps of Ts = 0\.1 s",
    ),
    (
        _system(_plant(constraints=lambda self, x, u: ca.horzcat(u[0], -u[0]))),
        r"plant\.constraints returned shape \(1, 2\); expected \(P, 1\)",
    ),
    (
        _system(_plant(constraints=lambda self, x, u: ca.vertcat(u[0] - ca.inf))),
        r"plant\.constraints is not finite at x = ",
    ),
    # cost
    (
        _system(cost=_cost(features=lambda self, x, u: x**2)),
        r"cost\.features returned shape \(2, 1\); expected \(3, 1\)",
    ),
    (_system(cost=_cost(features=lambda self, x, u: np.ones(3))), r"cost\.features returned ndarray; expected"),
    (
        _system(cost=_cost(features=lambda self, x, u: ca.vertcat(x, u) / 0)),
        r"cost\.features is not finite at x = ",
    ),
    (_system(cost=_cost(weights={}, varying=None)), r"cost\.weights=\{\} has no true weight for \['p', 'v', 'f'\]"),
    (
        _system(cost=_cost(weight_names=property(lambda self: ("p", "p", "f")))),
        r"cost\.weight_names=\['p', 'p', 'f'\] must be q >= 1 unique names",
    ),
    (
        _system(cost=_cost(true_theta=lambda self, profile, t: np.ones((2, 3)))),
        r"cost\.true_theta \(None, t\) gave shape \(2, 3\); expected finite \(8, 3\)",
    ),
]


def test_the_reference_system_passes():
    check_system(Spring)


@pytest.mark.parametrize(("system", "match"), BROKEN, ids=[m.split(" ")[0].replace("\\", "") for _, m in BROKEN])
def test_each_check_fails_on_the_system_it_must_reject(system, match):
    with pytest.raises(AssertionError, match=r"^check_system\('(broken|spring-check)'\): " + match) as err:
        check_system(system)
    assert "\n" not in str(err.value)


class OneClass(System):
    """The one-class form of Spring: the same checks reach its hooks."""

    name = "one-class"
    state_names, state_units = ("p", "v"), ("m", "m/s")
    input_names, input_units = ("f",), ("N",)
    weights = {"p": 1.0, "v": 1.0, "f": 1.0}
    x0_low, x0_high = (-1.0, -1.0), (1.0, 1.0)

    def dynamics(self, x, u):
        return ca.vertcat(x[1], -x[0] + u[0])


@pytest.mark.parametrize(
    ("attrs", "match"),
    [
        ({"dynamics": lambda self, x, u: x[0]}, r"plant\.dynamics returned shape \(1, 1\)"),
        ({"features": lambda self, x, u: x**2}, r"cost\.features returned shape \(2, 1\)"),
        ({"x0_high": (1.0,)}, r"data_defaults\.x0_high=\[1\.0\]"),
        ({"weights": {}}, r"cost\.weights=\{\} has no true weight"),
    ],
)
def test_the_one_class_form_is_checked_alike(attrs, match):
    check_system(OneClass)
    with pytest.raises(AssertionError, match=r"^check_system\('one-class'\): " + match):
        check_system(type("Broken", (OneClass,), attrs))


def test_a_discrete_time_plant_needs_no_dynamics():
    plant = _plant(dynamics=Plant.dynamics, discrete=lambda self, x, u, Ts: ca.vertcat(x[1], 0.5 * x[0] + u[0]))
    check_system(_system(plant))


@pytest.mark.parametrize(
    "spec",
    [
        "quadrotor_euler.py:QuadrotorEuler",
        "quadrotor.py:Quadrotor",
        "damped_pendulum.py:DampedPendulum",
        "entrypoint_dist/ep_plugins.py:EPMass",
    ],
)
def test_the_test_plugins_written_the_one_class_way_pass(spec):
    check_system(str(PLUGINS / spec))
