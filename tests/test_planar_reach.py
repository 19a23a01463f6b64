"""planar-reach (systems/planar_reach.py): the torque is a state driven by its rate, the features are
the candidate cost terms, the demonstrations reach the goal, and the weights are identifiable."""

import casadi as ca
import numpy as np

from iocbench.checks import check_system
from iocbench.core.discretize import discrete_function
from iocbench.core.generate import generate_demos
from iocbench.core.metrics import weight_error
from iocbench.core.problem import Problem
from iocbench.methods.spioc import SpIOC
from iocbench.plugins import get_profile, get_system
from iocbench.systems.planar_reach import GOAL, SCALE


def test_contract():
    check_system("planar-reach")


def test_torque_is_the_integral_of_its_rate():
    system = get_system("planar-reach")
    f = discrete_function(system, 0.05)
    x = np.array([0.3, 1.5, 0.2, -0.1, 0.1, -0.05])
    u = np.array([0.4, -0.2])
    xn = np.asarray(f(x, u)).ravel()
    assert np.allclose(xn[4:6], x[4:6] + 0.05 * u, atol=1e-14)
    # the arm moves under the torque state, not under the input directly
    x0 = x.copy()
    x0[2:] = 0.0
    assert np.allclose(np.asarray(f(x0, np.zeros(2))).ravel()[:4], x0[:4])


def test_features_are_the_candidate_terms():
    system = get_system("planar-reach")
    xs, us = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    F = ca.Function("phi", [xs, us], [system.features(xs, us)])
    l1, l2 = system.params["l1"], system.params["l2"]
    q1, q2 = 0.4, 1.1
    x = np.array([q1, q2, 0.3, -0.2, 0.0, 0.0])
    u = np.array([0.5, 0.1])
    phi = np.asarray(F(x, u)).ravel()
    hand = np.array([l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2)])
    J = np.array(
        [
            [-l1 * np.sin(q1) - l2 * np.sin(q1 + q2), -l2 * np.sin(q1 + q2)],
            [l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l2 * np.cos(q1 + q2)],
        ]
    )
    assert np.isclose(phi[0], np.sum((hand - np.array(GOAL)) ** 2) / SCALE**2)
    assert np.isclose(phi[1], 0.3**2 + 0.2**2)
    assert phi[2] > 0  # velocity-product terms accelerate the arm at zero torque
    assert phi[3] == 0.0
    assert np.isclose(phi[4], 0.5**2 + 0.1**2)
    assert np.isclose(phi[5], np.sum((J @ x[2:4]) ** 2))


def test_demonstrations_reach_and_spioc_recovers_the_weights():
    system = get_system("planar-reach")
    demos = generate_demos(system, None, 0.05, 30, 5, 3)
    xs, us = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    F = ca.Function("phi", [xs, us], [system.features(xs, us)])
    start = SCALE * np.sqrt([float(F(demos.x[d, 0], [0, 0])[0]) for d in range(5)])
    end = SCALE * np.sqrt([float(F(demos.x[d, -1], [0, 0])[0]) for d in range(5)])
    assert np.all(start > 0.05) and np.all(end < 0.2 * start)  # [m]
    problem = Problem.build(system, demos)
    t = demos.t[0, :-1]
    est = SpIOC().fit(problem)
    assert weight_error(est.theta(t), system.true_theta(None, t))["max"] < 1e-6


def test_phase_profiles_switch():
    brake = get_profile("reach_brake")
    assert np.array_equal(brake(np.array([0.0, 0.99, 1.0, 2.0])), [2.0, 2.0, 6.0, 6.0])
    assert get_profile("reach_launch")(np.array([0.0, 1.5])).tolist() == [6.0, 2.0]
    step = get_profile("step2to6")
    assert step.switch_time == 3.0 and step(np.array([2.9, 3.0])).tolist() == [2.0, 6.0]
    system = get_system("planar-reach")
    theta = system.true_theta(brake, np.array([0.0, 1.5]))
    assert theta[:, system.weight_names.index("hand_vel")].tolist() == [2.0, 6.0]
