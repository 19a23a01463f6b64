"""cartpole: a cart on a rail with a point-mass pole, balanced upright and recentred (docs/systems.md).

States [x, theta, xdot, thetadot] (m, rad, m/s, rad/s), theta = 0 hanging down, pi upright; input [f]
(N), the horizontal force on the cart. Point-mass pole on a massless rod (the task of Jin, Wang, Yang,
Mou, "Pontryagin differentiable programming", NeurIPS 2020; equations as in Tedrake, "Underactuated
robotics"):
    xddot     = (f + mp sin(theta) (l thetadot^2 + g cos(theta))) / (mc + mp sin(theta)^2)
    thetaddot = (-f cos(theta) - mp l thetadot^2 sin(theta) cos(theta) - (mc + mp) g sin(theta))
                / (l (mc + mp sin(theta)^2))
Defaults (Jin et al.'s demonstrations): mc = 0.5 kg, mp = 0.5 kg, l = 1 m; g = 9.81 m/s^2.
Features: squared errors to the goal (x, theta, xdot, thetadot) = (0, pi, 0, 0) and f^2; true weights
x 1, theta 6, xdot 1, thetadot 1, f 0.1 (Jin et al.'s); theta varies (its nominal 6 lies in the range
of the shipped profiles).
Initial states: Jin et al. swing the pole up from hanging; that problem has several local minima
(swing one way or the other, or stay down: with the nominal weights the solver swings up, with
theta(t) = 3 + 1.5 sin t it stays down), so the demonstrated motion can jump under a small change of
the weights and a held-out error would measure the solver, not the estimate. The demonstrations here
start within 0.6 rad of the upright, where the minimiser moves continuously with the weights.
Written in the composed form: a plant, a cost and data defaults (docs/systems.md).
"""

import math

import casadi as ca

from iocbench.system import Cost, DataDefaults, Plant, System

GOAL = (0.0, math.pi, 0.0, 0.0)


class CartPolePlant(Plant):
    """The cart and the point-mass pole (module docstring)."""

    state_names = ("x", "theta", "xdot", "thetadot")
    state_units = ("m", "rad", "m/s", "rad/s")
    input_names = ("f",)
    input_units = ("N",)
    parameters = {"mc": 0.5, "mp": 0.5, "l": 1.0, "g": 9.81}
    positive = ("mc", "mp", "l")

    def dynamics(self, x, u):
        p = self.params
        mc, mp, ln, g = p["mc"], p["mp"], p["l"], p["g"]
        th, dth = x[1], x[3]
        s, c = ca.sin(th), ca.cos(th)
        den = mc + mp * s**2
        xdd = (u[0] + mp * s * (ln * dth**2 + g * c)) / den
        thdd = (-u[0] * c - mp * ln * dth**2 * s * c - (mc + mp) * g * s) / (ln * den)
        return ca.vertcat(x[2], x[3], xdd, thdd)


class CartPoleCost(Cost):
    """Squared errors to the upright goal and f^2 (Jin et al.'s weights); theta's weight varies."""

    weights = {"x": 1.0, "theta": 6.0, "xdot": 1.0, "thetadot": 1.0, "f": 0.1}
    varying = "theta"

    def features(self, x, u):
        """[(x - 0)^2, (theta - pi)^2, xdot^2, thetadot^2, f^2] (q = 5)."""
        return ca.vertcat(*[(x[i] - GOAL[i]) ** 2 for i in range(4)], u[0] ** 2)


class CartPole(System):
    name = "cartpole"
    plant_class = CartPolePlant
    cost_class = CartPoleCost
    # within 0.6 rad of the upright, off centre, moving
    defaults = DataDefaults(x0_low=(-1.0, math.pi - 0.6, -0.5, -0.5), x0_high=(1.0, math.pi + 0.6, 0.5, 0.5))
