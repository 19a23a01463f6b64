"""rocket: 6-DoF powered landing of a rigid rocket with a gimballed thrust, 13 states (docs/systems.md).

States [rx, ry, rz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz]: inertial position (m; x is up, the
landing pad at the origin) and velocity (m/s), the attitude quaternion of the body w.r.t. the inertial
frame (scalar first, unit norm; identity = upright, body x along the rocket axis) and the body
angular rate (rad/s). Inputs [Tx, Ty, Tz, Mr]: the thrust vector T in the body frame (N), applied at
the tail r_T = [-l/2, 0, 0], and the roll torque Mr of reaction-control thrusters (N m) about the body
x axis. Rigid body (systems/_rigid_body.py) with constant mass (the fuel burnt during the landing is
neglected):
    F_I = C_IB(q) T + [-m g, 0, 0],   M_B = r_T x T + [Mr, 0, 0].
Jin et al.'s rocket has no roll torque: the thrust along a point of the axis exerts none, so with
Jy = Jz the roll rate is constant whatever the inputs, and a forward problem between two observed
states whose roll rates differ (observation noise) has no solution. Mr makes the roll controllable.
The task of Jin, Wang, Yang, Mou, "Pontryagin differentiable programming", NeurIPS 2020; defaults
theirs: J = diag(0.5, 1, 1) kg m^2, m = 1 kg, l = 1 m; g = 9.81 m/s^2. Discrete map: one RK4 step,
then the quaternion projected to unit norm;
observed (noisy) states get their quaternion scaled to unit norm too (project_observed).
Features (theirs, grouped): |r|^2, |v|^2, the tilt (e_y . C_IB e_x)^2 + (e_z . C_IB e_x)^2 (squared
sine of the angle between the rocket axis and the vertical), |omega|^2, the side thrust Ty^2 + Tz^2,
|T|^2, and Mr^2 (ours). True weights 4 times Jin et al.'s (r 4, v 4, tilt 200, omega 4, side thrust 4,
thrust 0.4) so that the varying velocity weight has its nominal value in the range of the shipped
profiles; roll torque 4.
"""

import casadi as ca

from iocbench.system import System
from iocbench.systems._rigid_body import project_observed_quaternion, project_quaternion, rigid_body_rate, rotation


class Rocket(System):
    name = "rocket"
    state_names = ("rx", "ry", "rz", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
    state_units = ("m", "m", "m", "m/s", "m/s", "m/s", "1", "1", "1", "1", "rad/s", "rad/s", "rad/s")
    input_names = ("Tx", "Ty", "Tz", "Mr")
    input_units = ("N", "N", "N", "N m")
    parameters = {"Jx": 0.5, "Jy": 1.0, "Jz": 1.0, "mass": 1.0, "l": 1.0, "g": 9.81}
    positive = ("Jx", "Jy", "Jz", "mass", "l")
    weights = {"r": 4.0, "v": 4.0, "tilt": 200.0, "omega": 4.0, "side_thrust": 4.0, "thrust": 0.4, "roll_torque": 4.0}
    varying = "v"
    # upright start (the quaternion stays unit: its range is the identity) above and beside the pad,
    # descending, with a small random body rate
    x0_low = (6.0, -8.0, -8.0, -1.0, -0.5, -0.5, 1.0, 0.0, 0.0, 0.0, -0.3, -0.3, -0.3)
    x0_high = (12.0, 8.0, 8.0, 0.0, 0.5, 0.5, 1.0, 0.0, 0.0, 0.0, 0.3, 0.3, 0.3)

    def dynamics(self, x, u):
        p = self.params
        thrust = u[0:3]
        force = rotation(x[6:10]) @ thrust + ca.vertcat(-p["mass"] * p["g"], 0, 0)
        moment = ca.cross(ca.vertcat(-p["l"] / 2, 0, 0), thrust) + ca.vertcat(u[3], 0, 0)
        return rigid_body_rate(x, force, moment, p["mass"], (p["Jx"], p["Jy"], p["Jz"]))

    def discrete(self, x, u, Ts: float):
        """One RK4 (or Euler) step of :meth:`dynamics`, then the quaternion projected to unit norm."""
        return project_quaternion(super().discrete(x, u, Ts))

    def project_observed(self, x):
        """Observed states (..., 13) with the quaternion scaled to unit norm (noise makes it non-unit)."""
        return project_observed_quaternion(x)

    def features(self, x, u):
        """[|r|^2, |v|^2, tilt, |omega|^2, Ty^2 + Tz^2, |T|^2, Mr^2] (q = 7)."""
        axis = rotation(x[6:10])[:, 0]  # the rocket axis (body x) in the inertial frame
        return ca.vertcat(
            ca.sumsqr(x[0:3]),
            ca.sumsqr(x[3:6]),
            axis[1] ** 2 + axis[2] ** 2,
            ca.sumsqr(x[10:13]),
            u[1] ** 2 + u[2] ** 2,
            ca.sumsqr(u[0:3]),
            u[3] ** 2,
        )
