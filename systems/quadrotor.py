"""quadrotor: a quadrotor flying to a goal and hovering, quaternion attitude, 13 states (docs/systems.md).

States [rx, ry, rz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz]: inertial position (m, z up) and velocity
(m/s), the attitude quaternion of the body w.r.t. the inertial frame (scalar first, unit norm) and the
body angular rate (rad/s). Inputs [f1, f2, f3, f4] (N): the thrusts of the four rotors along the body
z axis, at body positions 1 (l/2, 0, 0), 2 (0, -l/2, 0), 3 (-l/2, 0, 0), 4 (0, l/2, 0). Rigid body
(systems/_rigid_body.py) with
    F_I = C_IB(q) [0, 0, f1 + f2 + f3 + f4] + [0, 0, -m g],
    M_B = [(f4 - f2) l / 2, (f3 - f1) l / 2, (f1 - f2 + f3 - f4) c],
c the rotor torque-to-thrust coefficient. The task of Jin, Wang, Yang, Mou, "Pontryagin differentiable
programming", NeurIPS 2020; defaults theirs: J = diag(1, 1, 1) kg m^2, m = 1 kg, l = 0.4 m,
c = 0.01 m; g = 9.81 m/s^2. Discrete map: one RK4 step, then the quaternion projected to unit norm;
observed (noisy) states get their quaternion scaled to unit norm too (project_observed).
Features (theirs, grouped): |r - r_goal|^2, |v|^2, the geometric attitude error tr(I - C_IB(q)) to the
level attitude (= 4 (qx^2 + qy^2 + qz^2)), |omega|^2, |f|^2; goal r = 0. True weights r 1, v 1,
attitude 5, omega 1, thrust 0.1 (theirs); the attitude weight varies.
"""

import casadi as ca

from iocbench.system import System
from iocbench.systems._rigid_body import project_observed_quaternion, project_quaternion, rigid_body_rate, rotation


class Quadrotor(System):
    name = "quadrotor"
    state_names = ("rx", "ry", "rz", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
    state_units = ("m", "m", "m", "m/s", "m/s", "m/s", "1", "1", "1", "1", "rad/s", "rad/s", "rad/s")
    input_names = ("f1", "f2", "f3", "f4")
    input_units = ("N", "N", "N", "N")
    parameters = {"Jx": 1.0, "Jy": 1.0, "Jz": 1.0, "mass": 1.0, "l": 0.4, "c": 0.01, "g": 9.81}
    positive = ("Jx", "Jy", "Jz", "mass", "l")
    weights = {"r": 1.0, "v": 1.0, "attitude": 5.0, "omega": 1.0, "thrust": 0.1}
    varying = "attitude"
    # level start (the quaternion stays unit: its range is the identity), random position, velocity, rate
    x0_low = (-6.0, -6.0, 3.0, -1.0, -1.0, -1.0, 1.0, 0.0, 0.0, 0.0, -0.5, -0.5, -0.5)
    x0_high = (6.0, 6.0, 9.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5)

    def dynamics(self, x, u):
        p = self.params
        half = p["l"] / 2
        thrust = ca.vertcat(0, 0, u[0] + u[1] + u[2] + u[3])
        force = rotation(x[6:10]) @ thrust + ca.vertcat(0, 0, -p["mass"] * p["g"])
        moment = ca.vertcat((u[3] - u[1]) * half, (u[2] - u[0]) * half, (u[0] - u[1] + u[2] - u[3]) * p["c"])
        return rigid_body_rate(x, force, moment, p["mass"], (p["Jx"], p["Jy"], p["Jz"]))

    def discrete(self, x, u, Ts: float):
        """One RK4 (or Euler) step of :meth:`dynamics`, then the quaternion projected to unit norm."""
        return project_quaternion(super().discrete(x, u, Ts))

    def project_observed(self, x):
        """Observed states (..., 13) with the quaternion scaled to unit norm (noise makes it non-unit)."""
        return project_observed_quaternion(x)

    def features(self, x, u):
        """[|r|^2, |v|^2, tr(I - C_IB(q)), |omega|^2, |f|^2] (q = 5)."""
        r, v, omega = x[0:3], x[3:6], x[10:13]
        return ca.vertcat(ca.sumsqr(r), ca.sumsqr(v), 3 - ca.trace(rotation(x[6:10])), ca.sumsqr(omega), ca.sumsqr(u))
