"""sys2: two inverted pendulums coupled by a spring-damper at height a (paper eq. (16)).

States [phi1, phi1dot, phi2, phi2dot] (rad, rad/s), inputs [tau1, tau2] (N m).
F = k a (sin phi2 - sin phi1) + d a (cos phi2 phi2dot - cos phi1 phi1dot);
phi1ddot = g/l sin phi1 + a cos phi1 F + tau1/(m l^2), phi2ddot = g/l sin phi2 - a cos phi2 F + tau2/(m l^2)
(the paper's equation, implemented as written).
Defaults (not given in the paper): m = 1 kg, l = 1 m, g = 9.81 m/s^2, a = 0.5 m, k = 1 N/m, d = 0.5 N s/m.
Written in the composed form: a plant, a cost and data defaults (docs/systems.md).
"""

import casadi as ca

from iocbench.system import Cost, DataDefaults, Plant, System


class Sys2Plant(Plant):
    """The coupled inverted pendulums (module docstring)."""

    state_names = ("phi1", "phi1dot", "phi2", "phi2dot")
    state_units = ("rad", "rad/s", "rad", "rad/s")
    input_names = ("tau1", "tau2")
    input_units = ("N m", "N m")
    parameters = {"m": 1.0, "l": 1.0, "g": 9.81, "a": 0.5, "k": 1.0, "d": 0.5}
    positive = ("m", "l")

    def dynamics(self, x, u):
        p = self.params
        p1, w1, p2, w2 = (x[i] for i in range(4))
        F = p["k"] * p["a"] * (ca.sin(p2) - ca.sin(p1)) + p["d"] * p["a"] * (ca.cos(p2) * w2 - ca.cos(p1) * w1)
        inertia = p["m"] * p["l"] ** 2
        a1 = p["g"] / p["l"] * ca.sin(p1) + p["a"] * ca.cos(p1) * F + u[0] / inertia
        a2 = p["g"] / p["l"] * ca.sin(p2) - p["a"] * ca.cos(p2) * F + u[1] / inertia
        return ca.vertcat(w1, a1, w2, a2)


class Sys2Cost(Cost):
    """Squares of every state and input (the default features); paper Table "Cost parameters"; tau2
    varies (nominal 4 used by profile `constant`)."""

    weights = {"phi1": 7.0, "phi1dot": 5.0, "phi2": 10.0, "phi2dot": 5.0, "tau1": 4.0, "tau2": 4.0}
    varying = "tau2"


class Sys2(System):
    name = "sys2"
    plant_class = Sys2Plant
    cost_class = Sys2Cost
    defaults = DataDefaults(x0_low=(-0.3, -0.3, -0.3, -0.3), x0_high=(0.3, 0.3, 0.3, 0.3))
