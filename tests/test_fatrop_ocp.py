"""The stage-wise fatrop forward solver (iocbench.core.fatrop_ocp) against Ipopt: the same solutions (1e-6) on
every shipped system, a damped pendulum and a 13-state quadrotor (tests/plugins), from the demos'
endpoints and from hard starts; the same failure statuses (Ipopt's, by the fallback); warm starts;
the end of a system on a manifold (unit quaternion)."""

from pathlib import Path

import numpy as np
import pytest

import iocbench.core.fatrop_ocp as fatrop_ocp
from iocbench.core.generate import generate_demos
from iocbench.core.manifold import normal_directions
from iocbench.core.ocp import OCPSolution, fatrop_solver, ipopt_solver, solve_shortest_path
from iocbench.plugins import get_profile, get_system

pytestmark = pytest.mark.skipif(not fatrop_ocp.available(), reason="this CasADi build has no fatrop plugin")

TS = 0.1
PLUGINS = Path(__file__).parent / "plugins"
PENDULUM = f"{PLUGINS / 'damped_pendulum.py'}:DampedPendulum"
QUADROTOR = f"{PLUGINS / 'quadrotor.py'}:Quadrotor"
CASES = [("sys1", 20), ("sys2", 30), ("spring1", 30), (PENDULUM, 30)]


def _agree(a: OCPSolution, b: OCPSolution, tol=1e-6):
    assert a.ok and b.ok, (a.status, b.status)
    assert np.abs(a.X - b.X).max() < tol and np.abs(a.U - b.U).max() < tol


@pytest.mark.parametrize(("name", "N"), CASES)
def test_fatrop_matches_ipopt_from_demo_endpoints(name, N):
    system = get_system(name)
    dm = generate_demos(system, get_profile("theta_m1"), TS, N, 2, seed=4)
    for d in range(dm.D):
        x0, xN, theta = dm.x[d, 0], dm.x[d, -1], dm.theta[d]
        fa = solve_shortest_path(system, TS, x0, xN, theta, solver="fatrop")
        ip = solve_shortest_path(system, TS, x0, xN, theta, solver="ipopt")
        assert fa.solver == "fatrop" and ip.solver == "ipopt"
        _agree(fa, ip)
        np.testing.assert_allclose(fa.X[[0, -1]], [x0, xN], atol=1e-9)
        assert np.abs(fa.X - dm.x[d]).max() < 1e-6  # the demo is the optimum for its own endpoints


@pytest.mark.parametrize(("name", "N"), [("sys2", 30), (PENDULUM, 30)])
def test_auto_uses_fatrop_on_nonlinear_systems(name, N):
    system = get_system(name)
    dm = generate_demos(system, get_profile("theta_m1"), TS, N, 1, seed=2)
    sol = solve_shortest_path(system, TS, dm.x[0, 0], dm.x[0, -1], dm.theta[0])
    assert (sol.solver, sol.status) == ("fatrop", "ok")
    assert fatrop_solver(system, N, TS) is fatrop_solver(get_system(name), N, TS)  # cached


def test_hard_start_matches_ipopt():
    """Far from the equilibrium: both pendulums from 1 rad."""
    sys2 = get_system("sys2")
    theta = sys2.true_theta(get_profile("theta_m1"), TS * np.arange(40))
    x0, xN = np.array([1.0, 0.0, -1.0, 0.5]), np.zeros(4)
    fa = solve_shortest_path(sys2, TS, x0, xN, theta, solver="fatrop")
    _agree(fa, solve_shortest_path(sys2, TS, x0, xN, theta, solver="ipopt"))
    assert np.abs(fa.U).max() > 1.0  # a real manoeuvre


def test_quadrotor_fixed_end_is_projected_on_the_reachable_directions_free_end_to_fatrop():
    """The quaternion's norm is conserved by the attitude dynamics (plain RK4, no manifold declared), so
    no input reaches it: the end constraint leaves out the coordinate that carries that direction (qw,
    found from the linearisation along the start), fatrop solves that, and its end agrees with xN in
    the held coordinates and, since the demo's end is on the sphere, in every one; with a free end (how
    demos are generated) fatrop solves it, also from 2 m and 30 degrees off."""
    quad = get_system(QUADROTOR)
    N = 12
    theta = quad.true_theta(None, TS * np.arange(N))
    dm = generate_demos(quad, None, TS, N, 2, seed=4)
    x0, xN = dm.x[1, 0], dm.x[1, -1]
    fs = fatrop_solver(quad, N, TS)
    rows = fs.end_constraint(*fatrop_ocp.start_point(x0, xN, N, quad.m, None), xN)
    assert rows == tuple(i for i in range(13) if i != 3)  # qw, the largest quaternion component, left out
    fa = solve_shortest_path(quad, TS, x0, xN, theta, solver="fatrop")
    assert (fa.solver, fa.status) == ("fatrop", "ok")
    assert np.abs(fa.X[-1, list(rows)] - xN[list(rows)]).max() < 1e-9  # the held part of the end
    assert np.abs(fa.X - dm.x[1]).max() < 1e-6
    _agree(fa, solve_shortest_path(quad, TS, x0, xN, theta, solver="ipopt"))
    half = np.radians(30) / 2
    for start in (dm.x[0, 0], np.r_[2.0, -2.0, 1.0, np.cos(half), np.sin(half), 0.0, 0.0, np.zeros(6)]):
        fa = solve_shortest_path(quad, TS, start, None, theta, terminal="free")
        assert fa.solver == "fatrop"
        _agree(fa, solve_shortest_path(quad, TS, start, None, theta, solver="ipopt", terminal="free"))


DRIFT = f"{PLUGINS / 'pendulum_with_drift.py'}:PendulumWithDrift"


def test_an_end_coordinate_no_input_reaches_is_left_out_and_the_rest_held():
    """c decays on its own: the detection leaves out exactly c; a target that is not the free-end
    optimum (theta 0.2 rad off) is reached in theta and omega, and c ends where its own dynamics take
    it, which is the target's c (so the solve is ok); a target with another c is a miss."""
    from iocbench.core.discretize import discrete_function

    system = get_system(DRIFT)
    N = 30
    theta = system.true_theta(None, TS * np.arange(N))
    x0 = np.array([0.5, 0.0, 0.8])
    f = discrete_function(system, TS)
    c_end = x0[2]
    for _ in range(N):
        c_end = float(np.asarray(f(np.r_[0.0, 0.0, c_end], [0.0])).ravel()[2])
    xN = np.array([-0.2, 0.0, c_end])
    fs = fatrop_solver(system, N, TS)
    assert fs.end_constraint(*fatrop_ocp.start_point(x0, xN, N, 1, None), xN) == (0, 1)
    fa = solve_shortest_path(system, TS, x0, xN, theta, solver="fatrop")
    assert (fa.solver, fa.status) == ("fatrop", "ok")
    np.testing.assert_allclose(fa.X[-1], xN, atol=1e-9)
    free = solve_shortest_path(system, TS, x0, None, theta, solver="fatrop", terminal="free")
    assert abs(free.X[-1, 0] - xN[0]) > 0.05  # the free end is elsewhere: theta_N was held
    missed = solve_shortest_path(system, TS, x0, xN + np.r_[0.0, 0.0, 0.1], theta, solver="fatrop")
    assert not missed.ok and missed.status.startswith("fatrop: end missed by 1.0e-01")
    np.testing.assert_allclose(missed.X[-1, :2], xN[:2], atol=1e-9)  # the reachable part still held


def test_projected_end_off_the_reachable_set_is_a_miss_and_goes_to_ipopt():
    """|q_N| = 1.05 on the RK4 quadrotor (norm conserved, |q_0| = 1): the solve holds the other
    coordinates but cannot reach the norm; that is reported as a miss, and auto reports Ipopt's
    verdict."""
    quad = get_system(QUADROTOR)
    N = 12
    dm = generate_demos(quad, None, TS, N, 1, seed=4)
    x0, xN, theta = dm.x[0, 0], dm.x[0, -1].copy(), dm.theta[0]
    xN[3:7] *= 1.05
    fa = solve_shortest_path(quad, TS, x0, xN, theta, solver="fatrop")
    assert not fa.ok and fa.status.startswith("fatrop: end missed by"), fa.status
    auto = solve_shortest_path(quad, TS, x0, xN, theta)
    assert auto.solver == "ipopt"


def test_free_terminal_and_active_input_boxes_match_ipopt():
    """Free end (how demonstrations are generated) and g <= 0 active (sys1 with tight input boxes:
    the LQ path reports "constraints active" and auto goes on to fatrop)."""
    sys2 = get_system("sys2")
    theta = sys2.true_theta(get_profile("theta_m1"), TS * np.arange(30))
    x0 = np.array([0.3, -0.2, 0.1, 0.3])
    _agree(
        solve_shortest_path(sys2, TS, x0, None, theta, solver="fatrop", terminal="free"),
        solve_shortest_path(sys2, TS, x0, None, theta, solver="ipopt", terminal="free"),
    )
    boxed = get_system("sys1", u_low=[-1.2] * 3, u_high=[1.2] * 3)  # unconstrained optimum: |u| <= 1.63
    theta = boxed.true_theta(None, TS * np.arange(30))
    x0, xN = np.full(6, 0.5), np.zeros(6)
    auto = solve_shortest_path(boxed, TS, x0, xN, theta)
    ip = solve_shortest_path(boxed, TS, x0, xN, theta, solver="ipopt")
    assert auto.solver == "fatrop"
    _agree(auto, ip)
    assert np.abs(auto.U).max() > 1.2 - 1e-6  # the boxes are active
    assert auto.lam.shape == ip.lam.shape == (30, boxed.m * 2)
    np.testing.assert_allclose(auto.lam, ip.lam, atol=1e-6)


def test_failure_status_is_ipopts():
    """A negative weight has no minimiser, tight boxes no feasible point: auto reports Ipopt's status."""
    sys2 = get_system("sys2")
    theta = sys2.true_theta(get_profile("theta_m1"), TS * np.arange(30))
    theta[:, sys2.weight_names.index("tau1")] = -1.0
    x0, xN = np.array([0.2, 0.0, -0.2, 0.0]), np.zeros(4)
    auto = solve_shortest_path(sys2, TS, x0, xN, theta)
    ip = solve_shortest_path(sys2, TS, x0, xN, theta, solver="ipopt")
    assert not auto.ok and (auto.solver, auto.status) == ("ipopt", ip.status)
    boxed = get_system("sys1", u_low=[-0.5] * 3, u_high=[0.5] * 3)  # x(0) = 1 cannot reach 0 in 2 s
    theta = boxed.true_theta(None, TS * np.arange(20))
    auto = solve_shortest_path(boxed, TS, np.ones(6), np.zeros(6), theta)
    assert (auto.solver, auto.status) == ("ipopt", "Infeasible_Problem_Detected")


def test_fallback_to_ipopt_when_fatrop_fails(monkeypatch):
    sys2 = get_system("sys2")
    dm = generate_demos(sys2, get_profile("theta_m1"), TS, 20, 1, seed=3)
    x0, xN, theta = dm.x[0, 0], dm.x[0, -1], dm.theta[0]
    failing = OCPSolution(np.zeros((21, 4)), np.zeros((20, 2)), "fatrop: 1", 3, "fatrop")
    monkeypatch.setattr(fatrop_ocp.FatropSolver, "solve", lambda self, *a, **k: failing)
    sol = solve_shortest_path(sys2, TS, x0, xN, theta)
    assert (sol.solver, sol.status) == ("ipopt", "ok")
    assert np.abs(sol.X - dm.x[0]).max() < 1e-6
    assert solve_shortest_path(sys2, TS, x0, xN, theta, solver="fatrop") is failing  # no fallback asked


def test_warm_start_saves_fatrop_iterations_and_gives_the_cold_solution():
    sys2 = get_system("sys2")
    theta = sys2.true_theta(get_profile("theta_m1"), TS * np.arange(30))
    x0, xN = np.array([0.8, 0.0, -0.6, 0.0]), np.zeros(4)
    cold = solve_shortest_path(sys2, TS, x0, xN, theta)
    near = theta.copy()
    near[:, 0] *= 1.3
    warm = solve_shortest_path(sys2, TS, x0, xN, near, guess=cold)
    again = solve_shortest_path(sys2, TS, x0, xN, near)
    assert warm.solver == again.solver == "fatrop"
    assert warm.iterations < again.iterations
    _agree(warm, again, 1e-8)
    ip_warm = ipopt_solver(sys2, 30, TS).solve(x0, xN, near, cold)
    assert ip_warm.iterations < ipopt_solver(sys2, 30, TS).solve(x0, xN, near).iterations
    _agree(ip_warm, again)
    short = OCPSolution(cold.X[:-1], cold.U[:-1], "ok", 1, "fatrop")  # another horizon: ignored
    _agree(solve_shortest_path(sys2, TS, x0, xN, near, guess=short, solver="ipopt"), again)


def test_warm_start_at_the_optimum_is_nudged_and_a_failed_warm_run_falls_back(monkeypatch):
    """From a start that is exactly the optimum fatrop 1.1.8 takes zero steps until max_iter (this demo,
    un-nudged); the nudged warm run converges in a few iterations; a warm run that fails is followed by
    the cold run."""
    sys2 = get_system("sys2")
    dm = generate_demos(sys2, get_profile("theta_m1"), TS, 50, 3, seed=1)
    x0, xN, theta = dm.x[1, 0], dm.x[1, -1], dm.theta[1]
    fs = fatrop_solver(sys2, 50, TS)
    at_optimum = OCPSolution(dm.x[1], dm.u[1], "demonstration", 0, "demonstration")
    monkeypatch.setattr(fatrop_ocp, "WARM_NUDGE", 0.0)
    stalled = fs._solve_from(x0, xN, theta, dm.x[1], dm.u[1], warm=True)
    assert not stalled.ok and stalled.iterations > 100  # the case exists
    monkeypatch.undo()
    warm = fs.solve(x0, xN, theta, guess=at_optimum)
    assert warm.ok and warm.iterations <= 3
    assert np.abs(warm.X - dm.x[1]).max() < 1e-6
    cold = fs.solve(x0, xN, theta)
    original = fatrop_ocp.FatropSolver._solve_from
    failing = OCPSolution(dm.x[1], dm.u[1], "fatrop: 1", 7, "fatrop")
    monkeypatch.setattr(
        fatrop_ocp.FatropSolver,
        "_solve_from",
        lambda self, *a, warm: failing if warm else original(self, *a, warm=warm),
    )
    again = fs.solve(x0, xN, theta, guess=at_optimum)
    assert again.ok and again.iterations == cold.iterations + 7
    _agree(again, cold, 1e-9)


ROBOTS = ["cartpole", "quadrotor", "robotarm", "rocket"]
MANIFOLD = ["quadrotor", "rocket"]  # unit quaternion: System.project_observed overridden


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_systems_default_from_the_demo_matches_ipopt(name):
    """The validation error's solve (auto, started from the demonstration) on every shipped robot: the
    demo, as Ipopt from the same start finds it; on a quaternion system fatrop alone finds it cold too
    (the end's coordinate the quaternion norm carries is left out, and reached)."""
    system = get_system(name)
    dm = generate_demos(system, None, TS, 30, 2, seed=4)
    for d in range(dm.D):
        x0, xN, theta = dm.x[d, 0], dm.x[d, -1], dm.theta[d]
        start = OCPSolution(dm.x[d], dm.u[d], "demonstration", 0, "demonstration")
        auto = solve_shortest_path(system, TS, x0, xN, theta, guess=start)
        ip = solve_shortest_path(system, TS, x0, xN, theta, solver="ipopt", guess=start)
        assert auto.solver == "fatrop"
        _agree(auto, ip)
        assert np.abs(auto.X - dm.x[d]).max() < 1e-6
        if name in MANIFOLD:
            cold = solve_shortest_path(system, TS, x0, xN, theta, solver="fatrop")
            _agree(cold, auto)


def test_quaternion_hard_start_reaches_the_optimum_ipopt_accepts():
    """Start-to-hover, 2 m and 30 degrees off: fatrop's cold solution is a minimum Ipopt stays at (one
    iteration, 1e-6), and fatrop from Ipopt's cold solution (stopped 1e-4 away in a flat valley, at a
    higher cost) comes back to it."""
    quad = get_system("quadrotor")
    N = 30
    theta = quad.true_theta(None, TS * np.arange(N))
    half = np.radians(30) / 2
    x0 = np.r_[2.0, -2.0, 1.0, np.zeros(3), np.cos(half), np.sin(half), 0.0, 0.0, np.zeros(3)]
    xN = np.r_[np.zeros(6), 1.0, np.zeros(6)]
    fa = solve_shortest_path(quad, TS, x0, xN, theta, solver="fatrop")
    ip = solve_shortest_path(quad, TS, x0, xN, theta, solver="ipopt")
    assert fa.ok and ip.ok and np.abs(fa.U).max() > 1.0
    _agree(solve_shortest_path(quad, TS, x0, xN, theta, solver="ipopt", guess=fa), fa)
    _agree(solve_shortest_path(quad, TS, x0, xN, theta, solver="fatrop", guess=ip), fa)
    np.testing.assert_allclose(fa.X[-1], xN, atol=1e-9)


def test_end_off_the_quaternion_manifold_gets_ipopts_status():
    """|q_N| = 1.05 is reached by no trajectory: fatrop leaves that coordinate out, misses it, and auto
    reports Ipopt's verdict on the fixed-end problem."""
    quad = get_system("quadrotor")
    dm = generate_demos(quad, None, TS, 20, 1, seed=4)
    x0, xN, theta = dm.x[0, 0], dm.x[0, -1].copy(), dm.theta[0]
    xN[6:10] *= 1.05
    fa = solve_shortest_path(quad, TS, x0, xN, theta, solver="fatrop")
    assert not fa.ok and fa.status.startswith("fatrop: end missed by")
    auto = solve_shortest_path(quad, TS, x0, xN, theta)
    ip = solve_shortest_path(quad, TS, x0, xN, theta, solver="ipopt")
    assert (auto.solver, auto.status) == ("ipopt", ip.status) and not ip.ok


def test_normal_directions_of_the_unit_quaternion():
    quad = get_system("quadrotor")
    x = generate_demos(quad, None, TS, 10, 1, seed=2).x[0, -1]
    normal = normal_directions(quad, x)
    assert normal.shape == (13, 1)
    expected = np.zeros(13)
    expected[6:10] = x[6:10] / np.linalg.norm(x[6:10])
    assert abs(abs(normal[:, 0] @ expected) - 1) < 1e-8  # the quaternion itself
    assert normal_directions(get_system("sys2"), np.zeros(4)).shape == (4, 0)
    assert normal_directions(get_system(QUADROTOR), x).shape == (13, 0)  # no manifold declared


def test_unknown_solver_is_refused():
    sys2 = get_system("sys2")
    with pytest.raises(ValueError, match="solver='newton': choose 'auto', 'fatrop', 'ipopt' or 'lq'"):
        solve_shortest_path(sys2, TS, np.zeros(4), np.zeros(4), np.ones((5, 6)), solver="newton")


def test_the_euler_user_quadrotor_does_not_keep_the_quaternion_norm_and_declares_no_manifold():
    """tests/plugins/quadrotor_euler.py is the user-written case of the structured solver's open problem:
    explicit Euler grows |q| by (1 + Ts^2 |w|^2 / 4)^(1/2) per step and no manifold is declared."""
    from iocbench.core.discretize import discrete_function

    quad = get_system(f"{PLUGINS / 'quadrotor_euler.py'}:QuadrotorEuler")
    assert quad.n == 13 and quad.discretization_ == "euler" and normal_directions(quad, np.eye(13)[3]).shape == (13, 0)
    x = np.r_[0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0.4, -0.2, 0.3]
    nxt = np.asarray(discrete_function(quad, 0.1)(x, np.zeros(4))).ravel()
    w2 = float(x[10:] @ x[10:])
    np.testing.assert_allclose(np.linalg.norm(nxt[3:7]), np.sqrt(1 + 0.1**2 * w2 / 4), rtol=1e-12)
