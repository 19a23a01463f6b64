"""spring1: a single mass on a spring-damper (the paper's sliding-window example).

States [x, xdot] (m, m/s), input [f] (N). Defaults (not in the paper): m = 1 kg, k = 1 N/m, d = 0.5 N s/m.
Weights (not in the paper): x 5, xdot 3, f varying (nominal 2).
Written in the composed form: a plant, a cost and data defaults (docs/systems.md).
"""

import casadi as ca

from iocbench.system import Cost, DataDefaults, Plant, System


class Spring1Plant(Plant):
    """m xddot = -k x - d xdot + f."""

    state_names = ("x", "xdot")
    state_units = ("m", "m/s")
    input_names = ("f",)
    input_units = ("N",)
    parameters = {"m": 1.0, "k": 1.0, "d": 0.5}
    positive = ("m",)

    def dynamics(self, x, u):
        p = self.params
        return ca.vertcat(x[1], (-p["k"] * x[0] - p["d"] * x[1] + u[0]) / p["m"])


class Spring1Cost(Cost):
    """x^2, xdot^2, f^2 (the default features) with f's weight varying."""

    weights = {"x": 5.0, "xdot": 3.0, "f": 2.0}
    varying = "f"


class Spring1(System):
    name = "spring1"
    plant_class = Spring1Plant
    cost_class = Spring1Cost
    defaults = DataDefaults(x0_low=(-1.0, -1.0), x0_high=(1.0, 1.0))
