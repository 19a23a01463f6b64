"""robotarm: a two-link planar arm reaching a joint-space goal (docs/systems.md).

States [q1, q2, q1dot, q2dot] (rad, rad/s): q1 the shoulder angle from the horizontal, q2 the elbow
angle relative to link 1; inputs [tau1, tau2] (N m), the joint torques. Uniform rods (centre of mass
at l_i / 2, inertia m_i l_i^2 / 12 about it); Lagrangian dynamics M(q) qddot + c(q, qdot) + G(q) = tau
with r_i = l_i / 2, I_i = m_i l_i^2 / 12, h = m2 l1 r2 sin(q2):
    M11 = m1 r1^2 + I1 + m2 (l1^2 + r2^2 + 2 l1 r2 cos q2) + I2,  M12 = m2 (r2^2 + l1 r2 cos q2) + I2,
    M22 = m2 r2^2 + I2;  c = [-h q2dot^2 - 2 h q1dot q2dot, h q1dot^2];
    G = [m1 r1 g cos q1 + m2 g (r2 cos(q1 + q2) + l1 cos q1), m2 g r2 cos(q1 + q2)].
The task of Jin, Wang, Yang, Mou, "Pontryagin differentiable programming", NeurIPS 2020: reach
(q1, q2) = (pi/2, 0) at rest. Defaults (theirs): l1 = l2 = 1 m, m1 = m2 = 1 kg, g = 0 m/s^2 (the arm
moves in a horizontal plane; set g = 9.81 for a vertical one).
Features: squared errors to the goal (pi/2, 0, 0, 0) and tau1^2, tau2^2; true weights 4 times Jin et
al.'s (q1 4, q2 4, q1dot 2, q2dot 2, tau1 0.04, tau2 0.04) so the varying q1 weight has its nominal
value in the range of the shipped profiles.
"""

import math

import casadi as ca

from iocbench.system import System

GOAL = (math.pi / 2, 0.0, 0.0, 0.0)


class RobotArm(System):
    name = "robotarm"
    state_names = ("q1", "q2", "q1dot", "q2dot")
    state_units = ("rad", "rad", "rad/s", "rad/s")
    input_names = ("tau1", "tau2")
    input_units = ("N m", "N m")
    parameters = {"l1": 1.0, "m1": 1.0, "l2": 1.0, "m2": 1.0, "g": 0.0}
    positive = ("l1", "m1", "l2", "m2")
    weights = {"q1": 4.0, "q2": 4.0, "q1dot": 2.0, "q2dot": 2.0, "tau1": 0.04, "tau2": 0.04}
    varying = "q1"
    # Jin et al.'s demonstrations start in this box (shoulder below the horizontal, elbow bent)
    x0_low = (-3 * math.pi / 4, -math.pi / 2, -0.5, -0.5)
    x0_high = (-math.pi / 4, math.pi / 2, 0.5, 0.5)

    def dynamics(self, x, u):
        p = self.params
        l1, m1, l2, m2, g = p["l1"], p["m1"], p["l2"], p["m2"], p["g"]
        q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
        r1, r2 = l1 / 2, l2 / 2
        i1, i2 = m1 * l1**2 / 12, m2 * l2**2 / 12
        m11 = m1 * r1**2 + i1 + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * ca.cos(q2)) + i2
        m12 = m2 * (r2**2 + l1 * r2 * ca.cos(q2)) + i2
        m22 = m2 * r2**2 + i2
        h = m2 * l1 * r2 * ca.sin(q2)
        b1 = (
            u[0]
            + h * w2**2
            + 2 * h * w1 * w2
            - m1 * r1 * g * ca.cos(q1)
            - m2 * g * (r2 * ca.cos(q1 + q2) + l1 * ca.cos(q1))
        )
        b2 = u[1] - h * w1**2 - m2 * g * r2 * ca.cos(q1 + q2)
        det = m11 * m22 - m12**2  # M is symmetric positive definite: solve the 2x2 system by Cramer's rule
        return ca.vertcat(w1, w2, (m22 * b1 - m12 * b2) / det, (m11 * b2 - m12 * b1) / det)

    def features(self, x, u):
        """[(q1 - pi/2)^2, q2^2, q1dot^2, q2dot^2, tau1^2, tau2^2] (q = 6)."""
        return ca.vertcat(*[(x[i] - GOAL[i]) ** 2 for i in range(4)], u[0] ** 2, u[1] ** 2)
