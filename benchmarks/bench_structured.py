"""The structured forward solver (fatrop through CasADi, Ipopt fallback) on a user's system, against Ipopt.

One timed call solves the fixed-end shortest-path problem cold (straight-line start, no guess) from
the endpoints of each of D = 3 constant-weight demonstrations (seed 1), N = 50, Ts = 0.1 s:

- ``quadrotor_euler``: tests/plugins/quadrotor_euler.py, a 13-state quaternion quadrotor as users
  write it (explicit Euler, a quaternion norm the dynamics change at second order, no declared
  manifold); imported by path;
- ``sys2``: the shipped two-pendulum system (theta_m1 weights).

``auto`` is the default path (fatrop, Ipopt when fatrop does not succeed), ``ipopt`` Ipopt alone.
``track_fatrop_share`` counts the solves the default path left to fatrop, ``track_agreement`` the
largest state difference between the two paths (both should reach the demonstration).

The ratio in one run, outside asv: ``python -m benchmarks.bench_structured`` (the two paths
alternate call by call; prints the median per system and path, and the ratio Ipopt / default).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import TS, system

EULER = f"{Path(__file__).resolve().parents[1] / 'tests' / 'plugins' / 'quadrotor_euler.py'}:QuadrotorEuler"
N, D = 50, 3


def _problem(system_name: str):
    """(system, [(x0, xN, theta)] * D, demonstrations) of the module docstring."""
    from iocbench import plugins
    from iocbench.core.generate import generate_demos

    sysobj = system(EULER if system_name == "quadrotor_euler" else system_name)
    profile = None if system_name == "quadrotor_euler" else plugins.get_profile("theta_m1")
    dm = generate_demos(sysobj, profile, TS, N, D, seed=1)
    return sysobj, [(dm.x[d, 0], dm.x[d, -1], dm.theta[d]) for d in range(D)], dm


class StructuredForward:
    params = (["quadrotor_euler", "sys2"], ["auto", "ipopt"])
    param_names = ["system", "solver"]
    timeout = 600

    def setup(self, system_name, solver):
        from iocbench.core import fatrop_ocp
        from iocbench.core.ocp import solve_shortest_path

        if not fatrop_ocp.available():
            raise NotImplementedError("this CasADi build has no fatrop plugin")
        self.system, self.problems, self.dm = _problem(system_name)
        self.solver, self._solve = solver, solve_shortest_path
        for sol in self.solve():  # builds and warms the solvers
            if not sol.ok:
                raise RuntimeError(f"forward solve failed in setup: {sol.status}")

    def solve(self):
        return [self._solve(self.system, TS, x0, xN, th, solver=self.solver) for x0, xN, th in self.problems]

    def time_solve(self, system_name, solver):
        self.solve()

    def track_fatrop_share(self, system_name, solver):
        """Share of the D solves that the path left to fatrop (0 for ``ipopt``)."""
        return float(np.mean([sol.solver == "fatrop" for sol in self.solve()]))

    track_fatrop_share.unit = "share"

    def track_agreement(self, system_name, solver):
        """max |X - X_demo| over the D solves (the demonstration is the optimum for its own endpoints)."""
        return float(max(np.abs(sol.X - self.dm.x[d]).max() for d, sol in enumerate(self.solve())))

    track_agreement.unit = "state units"


def main(repeats: int = 15) -> None:
    """Print, per system, the median time of one call per path and the ratio Ipopt / default; the two
    paths alternate call by call, so that a load change on a shared machine hits both alike."""
    import time

    for name in StructuredForward.params[0]:
        benches = {solver: StructuredForward() for solver in StructuredForward.params[1]}
        runs: dict[str, list[float]] = {solver: [] for solver in benches}
        for solver, bench in benches.items():
            bench.setup(name, solver)
        for _ in range(repeats):
            for solver, bench in benches.items():
                start = time.perf_counter()
                bench.time_solve(name, solver)
                runs[solver].append(time.perf_counter() - start)
        times = {solver: float(np.median(r)) for solver, r in runs.items()}
        for solver, bench in benches.items():
            share, err = bench.track_fatrop_share(name, solver), bench.track_agreement(name, solver)
            ms = 1e3 * times[solver]
            print(f"{name:16s} {solver:6s} {ms:8.1f} ms  fatrop share {share:.2f}  max|X-demo| {err:.1e}")
        print(f"{name:16s} ratio ipopt/auto {times['ipopt'] / times['auto']:.2f}")


if __name__ == "__main__":
    main()
