"""
Your own system
===============

A system is a class in its own file: names and units of states and inputs, parameters, the true weights
(for synthetic data), the continuous-time dynamics as CasADi expressions and, optionally, the features the
cost weighs (default: the squares of states and inputs). Here it is defined in this script; in a file
``my_pendulum.py`` it is used by path (``--system my_pendulum.py:DampedPendulum``) or dropped into
``systems/`` to be registered.
"""

import casadi as ca
import numpy as np

import iocbench
from iocbench.checks import check_system
from iocbench.system import System


class DampedPendulum(System):
    """Hanging pendulum with viscous damping; the cost pulls theta to `goal` [rad]."""

    name = "damped_pendulum"
    state_names = ("theta", "omega")
    state_units = ("rad", "rad/s")
    input_names = ("tau",)
    input_units = ("N m",)
    parameters = {"m": 1.0, "l": 1.0, "g": 9.81, "c": 0.3, "goal": 0.4}
    weights = {"theta": 6.0, "omega": 1.0, "tau": 2.0}  # true weights (synthetic data)
    varying = "tau"  # the weight a profile makes time-varying
    x0_low, x0_high = (-0.8, -0.5), (0.8, 0.5)  # initial-state range for demos
    discretization = "euler"

    def dynamics(self, x, u):  # continuous time
        p = self.params
        return ca.vertcat(x[1], -p["g"] / p["l"] * ca.sin(x[0]) - p["c"] * x[1] + u[0] / (p["m"] * p["l"] ** 2))

    def features(self, x, u):
        return ca.vertcat((x - ca.vertcat(self.params["goal"], 0.0)) ** 2, u**2)


check_system(DampedPendulum)  # the contract: shapes, names, projection; raises naming what is wrong
system = DampedPendulum()

# %%
# Systems may be passed as objects wherever a name is accepted.
train = iocbench.generate_demos(system, "constant", Ts=0.1, N=30, count=4, seed=0)
est = iocbench.fit("spioc", system, train)
truth = [system.weights[w] for w in system.weight_names]
print("estimated", np.round(est.theta([0.0])[0], 6), "true", truth)
fig = iocbench.plot_fit(est, train, demo=0, system=system)
