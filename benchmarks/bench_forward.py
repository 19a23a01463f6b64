"""Forward shortest-path solves (iocbench.core.ocp, the paper's time-dependent shortest-path problem).

One fixed-endpoint solve per call with the true theta_m1 weights; the solver for (system, N, Ts) is
built and warmed in setup. ``lq`` is the exact linear-quadratic fast path (sys1 only; sys2 is
nonlinear and skipped). Each call perturbs theta by 1e-12 relative so that the LQ solver refactorises
its KKT matrix (the cost of a new Theta, not of a cached factorisation).
"""

import numpy as np

from . import TS, demos, system


class ForwardSolve:
    params = (["sys1", "sys2"], ["ipopt", "lq"], [30, 60, 120])
    param_names = ["system", "solver", "N"]
    timeout = 300

    def setup(self, system_name, solver, N):
        from iocbench.core.ocp import lq_solver, solve_shortest_path

        self.system = system(system_name)
        if solver == "lq" and lq_solver(self.system, N, TS) is None:
            raise NotImplementedError(f"{system_name} is not linear-quadratic: no LQ path")
        dm = demos(system_name, N, 1, seed=1)
        self.x0, self.xN, self.theta = dm.x[0, 0], dm.x[0, -1], dm.theta[0]
        self.solver, self.k = solver, 0
        sol = solve_shortest_path(self.system, TS, self.x0, self.xN, self.theta, solver=solver)
        if not sol.ok:
            raise RuntimeError(f"forward solve failed in setup: {sol.status}")
        self._solve = solve_shortest_path

    def time_solve(self, system_name, solver, N):
        self.k += 1
        theta = self.theta * (1.0 + 1e-12 * self.k)
        self._solve(self.system, TS, self.x0, self.xN, theta, solver=self.solver)

    def track_state_error(self, system_name, solver, N):
        """Max |X_hat - X_demo| of the solve at the true weights (should be ~solver tolerance)."""
        sol = self._solve(self.system, TS, self.x0, self.xN, self.theta, solver=self.solver)
        dm = demos(system_name, N, 1, seed=1)
        return float(np.max(np.abs(sol.X - dm.x[0])))

    track_state_error.unit = "m or rad"


def _quadrotor():
    """The 13-state quaternion quadrotor of tests/plugins (plain RK4; the shipped systems/quadrotor.py
    renormalises its quaternion each step): the model these timings were first taken with."""
    from pathlib import Path

    from iocbench import plugins

    return plugins.get_system(f"{Path(__file__).resolve().parents[1] / 'tests' / 'plugins' / 'quadrotor.py'}:Quadrotor")


class ForwardSolveNonlinear:
    """Default (``auto``: fatrop, Ipopt fallback) vs ``ipopt`` side by side, N = 50, nonlinear systems.

    sys2 from a theta_m1 demo's endpoints; the quadrotor from a constant-weight demo's endpoints.
    ``fixed``: both endpoints (the validation error's solve; the quadrotor's quaternion norm is out of
    reach of the inputs, so ``auto`` goes to Ipopt there); ``free``: x_N free (how demos are generated).
    """

    params = (["sys2", "quadrotor"], ["auto", "ipopt"], ["fixed", "free"])
    param_names = ["system", "solver", "terminal"]
    timeout = 600
    N = 50

    def setup(self, system_name, solver, terminal):
        from iocbench import plugins
        from iocbench.core.generate import generate_demos
        from iocbench.core.ocp import solve_shortest_path

        self.system = _quadrotor() if system_name == "quadrotor" else system(system_name)
        profile = None if system_name == "quadrotor" else plugins.get_profile("theta_m1")
        dm = generate_demos(self.system, profile, TS, self.N, 1, seed=1)
        self.x0, self.theta = dm.x[0, 0], dm.theta[0]
        self.xN = dm.x[0, -1] if terminal == "fixed" else None
        self.solver, self.terminal, self._solve = solver, terminal, solve_shortest_path
        sol = self.solve()
        if not sol.ok:
            raise RuntimeError(f"forward solve failed in setup: {sol.status}")

    def solve(self):
        return self._solve(self.system, TS, self.x0, self.xN, self.theta, solver=self.solver, terminal=self.terminal)

    def time_solve(self, system_name, solver, terminal):
        self.solve()


class ValidationSolve:
    """The validation error's forward solve (iocbench.core.metrics.validation_report): fixed ends,
    N = 50, weights 30 % off the truth on their first entry (an estimate near the truth), the default
    (``auto``) against ``ipopt``, each from the straight line (``cold``) or from the demonstration
    (``demo``: what the validation error passes since it starts each solve there). Before that start,
    a user's validation error was ``ipopt``/``cold`` on the quadrotor: the Ipopt path.

    sys2 (theta_m1 demo) and the shipped 13-state quadrotor (systems/quadrotor.py: unit quaternion,
    constant weights; fatrop leaves the end's coordinate across the quaternion manifold out).
    """

    params = (["sys2", "quadrotor"], ["auto", "ipopt"], ["cold", "demo"])
    param_names = ["system", "solver", "start"]
    timeout = 600
    N = 50

    def setup(self, system_name, solver, start):
        from iocbench import plugins
        from iocbench.core.generate import generate_demos
        from iocbench.core.ocp import OCPSolution, solve_shortest_path

        self.system = system(system_name)
        profile = None if system_name == "quadrotor" else plugins.get_profile("theta_m1")
        dm = generate_demos(self.system, profile, TS, self.N, 1, seed=1)
        self.x0, self.xN = dm.x[0, 0], dm.x[0, -1]
        self.theta = dm.theta[0].copy()
        self.theta[:, 0] *= 1.3
        self.guess = OCPSolution(dm.x[0], dm.u[0], "demonstration", 0, "demonstration") if start == "demo" else None
        self.solver, self._solve = solver, solve_shortest_path
        sol = self.solve()
        if not sol.ok:
            raise RuntimeError(f"forward solve failed in setup: {sol.status}")

    def solve(self):
        return self._solve(self.system, TS, self.x0, self.xN, self.theta, solver=self.solver, guess=self.guess)

    def time_solve(self, system_name, solver, start):
        self.solve()

    def track_iterations(self, system_name, solver, start):
        """Solver iterations of the solve (fatrop: a warm run's and, if it failed, the cold run's)."""
        return self.solve().iterations

    track_iterations.unit = "iterations"
