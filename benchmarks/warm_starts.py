"""fatrop warm starts from demonstrations (a script, not an asv benchmark; the numbers behind the
warm-start paragraph of iocbench/core/fatrop_ocp.py).

    python -m benchmarks.warm_starts

For sys2 (N = 30, 50), the damped pendulum of tests/plugins, the quadrotor, the rocket, the cart-pole
and the robot arm: 6 demonstrations (seed 1), clean and with observation noise 1e-2, each as the start
of one warm fatrop run (``FatropSolver._solve_from(..., warm=True)``, the nudged guess, no cold
fallback) at the demo's weights scaled by 1 + s z (z standard normal per weight, seed 5), s in
{0, 1e-3, 0.1, 0.3}. Prints the runs that succeeded and the largest number of iterations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

PENDULUM = f"{Path(__file__).resolve().parents[1] / 'tests' / 'plugins' / 'damped_pendulum.py'}:DampedPendulum"
CASES = [
    ("sys2", "theta_m1", 50),
    ("sys2", "theta_m1", 30),
    (PENDULUM, "theta_m1", 30),
    ("quadrotor", None, 25),
    ("rocket", None, 20),
    ("cartpole", None, 30),
    ("robotarm", None, 35),
]
SCALES = (0.0, 1e-3, 0.1, 0.3)


def main() -> None:
    from iocbench import plugins
    from iocbench.core.generate import generate_demos
    from iocbench.core.ocp import fatrop_solver

    total = succeeded = worst = 0
    for noise in (0.0, 1e-2):
        for name, profile, N in CASES:
            system = plugins.get_system(name)
            prof = plugins.get_profile(profile) if profile else None
            demos = generate_demos(system, prof, 0.1, N, 6, seed=1, noise=noise)
            solver, rng, ok, iters = fatrop_solver(system, N, 0.1), np.random.default_rng(5), 0, []
            for d in range(demos.D):
                for scale in SCALES:
                    theta = demos.theta[d] * (1 + scale * rng.standard_normal(system.q))
                    x0, xN = demos.x[d, 0], demos.x[d, -1]
                    sol = solver._solve_from(x0, xN, theta, demos.x[d], demos.u[d], warm=True)
                    ok += sol.ok
                    iters.append(sol.iterations)
            label = name.rsplit(":", 1)[-1]
            print(f"noise {noise:g} {label:14s} N={N}: {ok}/{len(iters)} ok, iterations <= {max(iters)}", flush=True)
            total, succeeded, worst = total + len(iters), succeeded + ok, max(worst, max(iters))
    print(f"all: {succeeded}/{total} warm runs succeeded, at most {worst} iterations")


if __name__ == "__main__":
    main()
