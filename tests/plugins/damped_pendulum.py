"""damped_pendulum: a user system defined OUTSIDE the package (used by tests as file.py:Class).

States [theta, omega] (rad, rad/s), input [tau] (N m); hanging pendulum with viscous damping,
explicit Euler discretisation. Features phi = ((theta - goal)^2, omega^2, tau^2): the cost pulls
the pendulum to the angle ``goal`` [rad] rather than to the origin.
Defaults: m = 1 kg, l = 1 m, g = 9.81 m/s^2, c = 0.3 1/s, goal = 0.4 rad.
"""

import casadi as ca
import numpy as np

from iocbench.system import System


class DampedPendulum(System):
    name = "damped_pendulum"
    state_names = ("theta", "omega")
    state_units = ("rad", "rad/s")
    input_names = ("tau",)
    input_units = ("N m",)
    parameters = {"m": 1.0, "l": 1.0, "g": 9.81, "c": 0.3, "goal": 0.4}
    weights = {"theta": 6.0, "omega": 1.0, "tau": 2.0}
    varying = "tau"
    x0_low = (-0.8, -0.5)
    x0_high = (0.8, 0.5)
    discretization = "euler"

    def dynamics(self, x, u):
        p = self.params
        return ca.vertcat(x[1], -p["g"] / p["l"] * ca.sin(x[0]) - p["c"] * x[1] + u[0] / (p["m"] * p["l"] ** 2))

    def features(self, x, u):
        goal = ca.vertcat(self.params["goal"], 0.0)
        return ca.vertcat((x - goal) ** 2, u**2)


def ramp(t):
    """A user weight profile: 2 + 0.5 t (any callable of t [s])."""
    return 2.0 + 0.5 * np.asarray(t, dtype=float)
