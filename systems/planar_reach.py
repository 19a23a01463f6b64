"""planar-reach: a two-link arm reaching a hand target in the horizontal plane (the human-motion testbed).

The planar two-link reaching task that IOC studies of human arm movement share (e.g. Uno, Kawato and
Suzuki, "Formation and control of optimal trajectory in human multijoint arm movement: minimum
torque-change model", Biological Cybernetics 1989; Bečanović, Jovanović and Bonnet, IEEE-RAS Humanoids
2024, compare candidate cost terms on it). The arm is the robotarm system's Lagrangian model (uniform
rods, g = 0: a horizontal plane) with human-arm segments (Uno et al.'s lengths and masses: l1 = 0.25 m,
l2 = 0.35 m, m1 = 0.9 kg, m2 = 1.1 kg; the inertias are the rods' m l^2 / 12, not theirs).

Torque change needs the torque as a state: states [q1, q2, q1dot, q2dot, tau1, tau2] (rad, rad/s,
N m), inputs [tau1dot, tau2dot] (N m/s), the torque rates; tau_dot = u, so the torque is the integral
of the input and the arm's acceleration qddot(q, qdot, tau) a function of the state.

Candidate cost terms (q = 6 features, each summed over both joints or both hand coordinates):
    hand_error    |p(q) - p_goal|^2 / d^2  (1; p the hand position, p_goal = (0.05, 0.45) m, d = 0.1 m)
    joint_vel     |qdot|^2                 ((rad/s)^2)
    joint_acc     |qddot|^2                ((rad/s^2)^2)
    torque        |tau|^2                  ((N m)^2)
    torque_change |tau_dot|^2 = |u|^2      ((N m/s)^2; the minimum torque-change criterion)
    hand_vel      |J(q) qdot|^2            ((m/s)^2; the end-effector speed)
with p(q) = (l1 cos q1 + l2 cos(q1 + q2), l1 sin q1 + l2 sin(q1 + q2)) and J = dp/dq. The goal term makes
the free-terminal forward problem (the demonstrations' generator) a reach; the true weights below are
chosen so that every term matters over a reach of 1-2 s (not taken from a study). The weight of
``hand_vel`` varies (the phase profiles of ``systems/profiles/switching.py``); its nominal value 4.
Initial states: the hand 0.15-0.3 m from the goal, at rest up to small velocities and torques.
"""

import casadi as ca

from iocbench.system import System
from iocbench.systems.robotarm import RobotArm

GOAL = (0.05, 0.45)
SCALE = 0.1  # [m]: the hand error is measured in units of 10 cm, so its weight is of the others' order


class PlanarReach(System):
    name = "planar-reach"
    state_names = ("q1", "q2", "q1dot", "q2dot", "tau1", "tau2")
    state_units = ("rad", "rad", "rad/s", "rad/s", "N m", "N m")
    input_names = ("tau1dot", "tau2dot")
    input_units = ("N m/s", "N m/s")
    parameters = {"l1": 0.25, "m1": 0.9, "l2": 0.35, "m2": 1.1}
    positive = ("l1", "m1", "l2", "m2")
    weights = {
        "hand_error": 1.0,
        "joint_vel": 0.5,
        "joint_acc": 0.02,
        "torque": 2.0,
        "torque_change": 0.05,
        "hand_vel": 4.0,
    }
    varying = "hand_vel"
    x0_low = (0.1, 1.2, -0.1, -0.1, -0.02, -0.02)
    x0_high = (0.5, 1.8, 0.1, 0.1, 0.02, 0.02)

    def _arm(self) -> RobotArm:
        p = self.params
        return RobotArm(l1=p["l1"], m1=p["m1"], l2=p["l2"], m2=p["m2"], g=0.0)

    def dynamics(self, x, u):
        """[qdot, qddot(q, qdot, tau), u]: the arm driven by the torque states, the torques by u."""
        arm = self._arm().dynamics(x[0:4], x[4:6])
        return ca.vertcat(arm, u)

    def hand(self, x):
        """Hand position p(q) (2,) [m]."""
        l1, l2 = self.params["l1"], self.params["l2"]
        return ca.vertcat(l1 * ca.cos(x[0]) + l2 * ca.cos(x[0] + x[1]), l1 * ca.sin(x[0]) + l2 * ca.sin(x[0] + x[1]))

    def features(self, x, u):
        """[hand_error, joint_vel, joint_acc, torque, torque_change, hand_vel] (module docstring)."""
        p = self.hand(x)
        qddot = self._arm().dynamics(x[0:4], x[4:6])[2:4]
        v = ca.jtimes(p, x[0:2], x[2:4])  # J(q) qdot
        return ca.vertcat(
            ca.sumsqr(p - ca.DM(GOAL)) / SCALE**2,
            ca.sumsqr(x[2:4]),
            ca.sumsqr(qddot),
            ca.sumsqr(x[4:6]),
            ca.sumsqr(u),
            ca.sumsqr(v),
        )
