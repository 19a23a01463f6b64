"""quadrotor_euler: a 13-state quaternion quadrotor as a user of the field writes it, defined OUTSIDE the
package (forward-solver tests and benchmarks): explicit Euler at the caller's Ts, a quaternion whose norm
the discrete dynamics do not keep, no ``project_observed`` hook (no declared manifold).

States [px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz]: position (m, world frame), attitude
quaternion (scalar first, body to world), velocity (m/s, world frame), body rates (rad/s). Inputs
[u1, u2, u3, u4]: rotor thrust deviations from hover (N), "+" layout. The continuous dynamics, features
and defaults are those of ``quadrotor.py`` beside this file (q = 16 weights); only the discretisation
differs: x_{k+1} = x_k + Ts f(x_k, u_k), under which |q_{k+1}|^2 = |q_k|^2 (1 + Ts^2 |w_k|^2 / 4).
"""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("_user_quadrotor_rk4", Path(__file__).with_name("quadrotor.py"))
assert _spec is not None and _spec.loader is not None
_rk4 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_rk4)


class QuadrotorEuler(_rk4.Quadrotor):
    name = "quadrotor_euler"
    discretization = "euler"
