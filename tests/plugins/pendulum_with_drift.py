"""pendulum_with_drift: a user system with a state no input reaches, defined OUTSIDE the package (tests).

States [theta, omega, c] (rad, rad/s, 1): the damped pendulum of ``damped_pendulum.py`` beside this file
and a quantity c that decays on its own, c' = -k c (no input acts on it: its end value follows from
c(0), and a fixed end along it is a constraint no input can meet or miss). Input [tau] (N m).
Features ((theta - goal)^2, omega^2, c^2, tau^2); explicit Euler. Defaults: those of the damped
pendulum and k = 0.5 1/s.
"""

import casadi as ca

from iocbench.system import System


class PendulumWithDrift(System):
    name = "pendulum_with_drift"
    state_names = ("theta", "omega", "c")
    state_units = ("rad", "rad/s", "1")
    input_names = ("tau",)
    input_units = ("N m",)
    parameters = {"m": 1.0, "l": 1.0, "g": 9.81, "damping": 0.3, "goal": 0.4, "k": 0.5}
    weights = {"theta": 6.0, "omega": 1.0, "c": 1.0, "tau": 2.0}
    varying = "tau"
    x0_low = (-0.8, -0.5, 0.5)
    x0_high = (0.8, 0.5, 1.0)
    discretization = "euler"

    def dynamics(self, x, u):
        p = self.params
        acc = -p["g"] / p["l"] * ca.sin(x[0]) - p["damping"] * x[1] + u[0] / (p["m"] * p["l"] ** 2)
        return ca.vertcat(x[1], acc, -p["k"] * x[2])

    def features(self, x, u):
        return ca.vertcat((x[0] - self.params["goal"]) ** 2, x[1] ** 2, x[2] ** 2, u**2)
