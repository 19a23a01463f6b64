"""Measurements behind docs/systems.md for the robot systems (a script, not an asv benchmark).

    python -m benchmarks.robot_demos [--demos 50] [--only demos|fixed-endpoint|continuity|noisy-endpoints]

Prints (1) the failure rate of the demo generator (``generate_demos``, one call per seed 0..demos-1)
per system and profile at the robotics study's Ts and N; (2) the fixed-endpoint forward problems on
10 demo segments (what the methods' validation and test errors solve) with the true weights and with
weights perturbed by a relative 1e-3 and 0.1 (Gaussian), for the quaternion systems with their
projected RK4 step and with plain RK4, from the straight line and from the demonstration; (3) the
largest relative change of a demonstration when every weight changes by 1 % (random signs; 10 initial
states); (4) the fixed-endpoint problems between observed (noisy) endpoints, raw and as the generator
returns them (unit quaternions: ``System.project_observed``), for the rocket also without its roll
torque.
"""

from __future__ import annotations

import argparse

import numpy as np

#: the robotics study's demo settings: (Ts [s], N)
HORIZON = {"cartpole": (0.1, 30), "robotarm": (0.1, 35), "quadrotor": (0.1, 25), "rocket": (0.1, 20)}
PROFILES = ("constant", "nonlin1", "theta_m1")


def failure_rates(count: int) -> None:
    from iocbench.core.generate import generate_demos
    from iocbench.plugins import get_profile, get_system

    for prof in PROFILES:
        for name, (Ts, N) in HORIZON.items():
            system, fails = get_system(name), 0
            for seed in range(count):
                try:
                    generate_demos(system, get_profile(prof), Ts, N, 1, seed=seed)
                except RuntimeError:
                    fails += 1
            print(f"demos {name:9s} {prof:9s} Ts={Ts} N={N}: {fails}/{count} failed", flush=True)


def plain_rk4(cls):
    """The system class with the base class's discrete map (RK4 without the quaternion projection)."""
    from iocbench.system import System

    return type(cls.__name__ + "RK4", (cls,), {"name": cls.name + "-rk4", "discrete": System.discrete})


def fixed_endpoint() -> None:
    from iocbench.core.generate import generate_demos
    from iocbench.core.ocp import OCPSolution, solve_shortest_path
    from iocbench.plugins import system_class

    for name in ("quadrotor", "rocket"):
        for cls in (system_class(name), plain_rk4(system_class(name))):
            system, (Ts, N) = cls(), HORIZON[name]
            demos = generate_demos(system, None, Ts, N, 10, seed=11)
            for start in ("straight line", "demo"):  # the solvers' default start; the validation error's
                rng = np.random.default_rng(0)
                out, gap = [], 0.0
                for scale in (0.0, 1e-3, 0.1):
                    fails = 0
                    for k in range(10):
                        theta = system.true_theta(None, demos.t[k, :-1]) * (1 + scale * rng.normal(size=system.q))
                        guess = OCPSolution(demos.x[k], demos.u[k], "demo", 0, "demo") if start == "demo" else None
                        x0, xN = demos.x[k, 0], demos.x[k, -1]
                        sol = solve_shortest_path(system, Ts, x0, xN, theta, terminal="fixed", guess=guess)
                        fails += not sol.ok
                        if scale == 0.0:
                            gap = max(gap, float(np.max(np.abs(sol.X - demos.x[k]))))
                    out.append(f"{fails}/10")
                print(
                    f"fixed-endpoint {cls.__name__:13s} from the {start:13s} failed (true, 1e-3, 0.1 perturbed "
                    f"weights): {', '.join(out)}; true weights: max |X - demo| = {gap:.1e}"
                )


def continuity() -> None:
    from iocbench.core.ocp import solve_shortest_path
    from iocbench.plugins import get_profile, get_system

    rng = np.random.default_rng(0)
    for prof in PROFILES:
        for name, (Ts, N) in HORIZON.items():
            system, worst = get_system(name), 0.0
            theta = system.true_theta(get_profile(prof), Ts * np.arange(2 * N))
            for seed in range(10):
                x0 = np.random.default_rng(seed).uniform(system.x0_low, system.x0_high)
                a = solve_shortest_path(system, Ts, x0, None, theta, terminal="free")
                signs = rng.choice([-1.0, 1.0], system.q)
                b = solve_shortest_path(system, Ts, x0, None, theta * (1 + 0.01 * signs), terminal="free")
                motion = np.max(np.abs(a.X[: N + 1] - x0))
                worst = max(worst, np.max(np.abs(a.X[: N + 1] - b.X[: N + 1])) / motion)
            print(f"continuity {name:9s} {prof:9s}: 1 % weight change moves the demo by <= {100 * worst:.2f} %")


def no_roll_torque(cls):
    """The rocket class with the roll torque input ignored by the dynamics (Jin et al.'s model)."""
    import casadi as ca

    def dynamics(self, x, u):
        return cls.dynamics(self, x, ca.vertcat(u[0:3], 0))

    return type(cls.__name__ + "NoRoll", (cls,), {"name": cls.name + "-noroll", "dynamics": dynamics})


def noisy_endpoints() -> None:
    """Fixed-endpoint problems between observed (noise 1e-3) endpoints: the raw noisy states (the same
    noise draw, without ``System.project_observed``) and the observed demos the generator returns
    (quaternions scaled to unit norm); for the rocket also without its roll torque."""
    from iocbench.core.generate import generate_demo_pair
    from iocbench.core.ocp import solve_shortest_path
    from iocbench.plugins import system_class

    for cls in (system_class("quadrotor"), system_class("rocket"), no_roll_torque(system_class("rocket"))):
        system = cls()
        Ts, N = HORIZON["rocket" if "rocket" in system.name else "quadrotor"]
        clean, observed = generate_demo_pair(system, None, Ts, N, 5, seed=2, noise=1e-3)
        raw = clean.with_noise(1e-3, np.random.default_rng(np.random.SeedSequence(2).spawn(2)[1]))
        ok = [0, 0]
        for k in range(5):
            theta = system.true_theta(None, observed.t[k, :-1])
            for j, demos in enumerate((raw, observed)):
                sol = solve_shortest_path(system, Ts, demos.x[k, 0], demos.x[k, -1], theta, terminal="fixed")
                ok[j] += sol.ok
        print(f"noisy endpoints {cls.__name__:13s} solved: {ok[0]}/5 raw, {ok[1]}/5 as observed (unit quaternions)")


PARTS = {
    "demos": failure_rates,
    "fixed-endpoint": fixed_endpoint,
    "continuity": continuity,
    "noisy-endpoints": noisy_endpoints,
}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", type=int, default=50, help="demonstrations per system and profile")
    parser.add_argument("--only", choices=sorted(PARTS), help="run one of the measurements")
    args = parser.parse_args(argv)
    for name, part in PARTS.items():
        if args.only in (None, name):
            part(args.demos) if name == "demos" else part()


if __name__ == "__main__":
    main()
