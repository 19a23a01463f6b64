"""sys1: three stacked masses, spring-damper chain (paper eq. (15)).

States [x1, x1dot, x2, x2dot, x3, x3dot] (m, m/s), inputs [f1, f2, f3] (N).
The paper's second line reads ``k1 x1 + d1 x1dot``; a physical chain has ``k2 x1 + d2 x1dot``.
We implement the physical chain; with the defaults k1 = k2 and d1 = d2 both agree.
Defaults (not given in the paper): m = 1 kg, k = 1 N/m, d = 0.5 N s/m for every element.
Written in the composed form: a plant, a cost and data defaults (docs/systems.md).
"""

import casadi as ca

from iocbench.system import Cost, DataDefaults, Plant, System


class Sys1Plant(Plant):
    """The chain of three masses (module docstring)."""

    state_names = ("x1", "x1dot", "x2", "x2dot", "x3", "x3dot")
    state_units = ("m", "m/s", "m", "m/s", "m", "m/s")
    input_names = ("f1", "f2", "f3")
    input_units = ("N", "N", "N")
    parameters = {"m1": 1.0, "m2": 1.0, "m3": 1.0, "k1": 1.0, "k2": 1.0, "k3": 1.0, "d1": 0.5, "d2": 0.5, "d3": 0.5}
    positive = ("m1", "m2", "m3")

    def dynamics(self, x, u):
        p = self.params
        x1, v1, x2, v2, x3, v3 = (x[i] for i in range(6))
        a1 = (-(p["k1"] + p["k2"]) * x1 - (p["d1"] + p["d2"]) * v1 + p["k2"] * x2 + p["d2"] * v2 + u[0]) / p["m1"]
        a2 = (
            p["k2"] * x1
            + p["d2"] * v1
            - (p["k2"] + p["k3"]) * x2
            - (p["d2"] + p["d3"]) * v2
            + p["k3"] * x3
            + p["d3"] * v3
            + u[1]
        ) / p["m2"]
        a3 = (p["k3"] * x2 + p["d3"] * v2 - p["k3"] * x3 - p["d3"] * v3 + u[2]) / p["m3"]
        return ca.vertcat(v1, a1, v2, a2, v3, a3)


class Sys1Cost(Cost):
    """Squares of every state and input (the default features); paper Table "Cost parameters"; f3
    varies (nominal 4 used by profile `constant`)."""

    weights = {
        "x1": 7.0,
        "x1dot": 5.0,
        "x2": 6.0,
        "x2dot": 8.0,
        "x3": 6.5,
        "x3dot": 5.5,
        "f1": 2.0,
        "f2": 4.0,
        "f3": 4.0,
    }
    varying = "f3"


class Sys1(System):
    name = "sys1"
    plant_class = Sys1Plant
    cost_class = Sys1Cost
    defaults = DataDefaults(x0_low=(-1.0,) * 6, x0_high=(1.0,) * 6)
