"""The speed numbers of the acceptance case (tests/conftest.py), measured in one process (a script, not asv).

    python benchmarks/speed_report.py [--repeat 5] [--skip-paper] [--skip-scale]

Case: sys1, theta_m1, Ts = 0.1 s, N = 60, 10 training demos (seed 1), 5 validation demos (seed 2),
noise-free, method defaults (TTD-IOC E = 2, 3 frequency starts). Prints, with the load average:

1. TTD-IOC varpro fit (feature Gram recomputed every fit, as for a fresh problem) and per-step KKT
   under one BLAS thread and under all cores (threadpoolctl around the call, interleaved; medians);
   the ratio all-cores / one-thread (the fits limit BLAS themselves, so this should be ~1);
2. the paper's Ipopt NLP verbatim (``solver=ipopt, ipopt_form=multipliers``) and the projected Ipopt
   form, one fit each after a warm-up fit, against the median of 5 varpro fits (one thread, fresh Gram)
   timed right after it (same load): the speed-up; the weights of
   the three solvers at the training instants, and the validation errors;
3. TTD-IOC fit time for D in (10, 100, 1000) at N = 60 and N in (60, 250, 500) at D = 10 (problem built
   beforehand, Gram recomputed, median of 3) and the log-log slopes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np


def _problem(N=60, D=10, Dval=5):
    from iocbench.core.generate import generate_demos
    from iocbench.core.problem import Problem
    from iocbench.plugins import get_profile, get_system

    s, prof = get_system("sys1"), get_profile("theta_m1")
    return Problem.build(s, generate_demos(s, prof, 0.1, N, D, seed=1), generate_demos(s, prof, 0.1, N, Dval, seed=2))


def _fresh_fit(method, problem):
    problem.kkt.__dict__.pop("_feature_gram", None)
    t0 = time.perf_counter()
    method.fit(problem)
    return time.perf_counter() - t0


def _load() -> str:
    a = os.getloadavg()
    return f"load {a[0]:.2f} {a[1]:.2f} {a[2]:.2f}"


def main(argv=None) -> int:
    from threadpoolctl import threadpool_limits

    from iocbench.plugins import method_class

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--skip-scale", action="store_true")
    a = ap.parse_args(argv)
    cores = os.cpu_count() or 1
    problem = _problem()
    t = problem.train.t[0, :-1]
    print(f"machine: {cores} cores; {_load()}")
    TTD, PS = method_class("ttd-ioc"), method_class("per-step-kkt")
    varpro = {}
    for name, est in (("ttd-ioc varpro", TTD(E=2)), ("per-step-kkt", PS())):
        est.fit(problem)
        one, many = [], []
        for _ in range(a.repeat):
            with threadpool_limits(limits=1, user_api="blas"):
                one.append(_fresh_fit(est, problem))
            with threadpool_limits(limits=cores, user_api="blas"):
                many.append(_fresh_fit(est, problem))
        m1, mm = statistics.median(one), statistics.median(many)
        varpro[name] = (est, m1)
        print(
            f"{name:16s} one BLAS thread {m1 * 1e3:7.1f} ms, {cores} threads {mm * 1e3:7.1f} ms, "
            f"ratio {mm / m1:.2f} (medians of {a.repeat}, interleaved; {_load()})"
        )
    if not a.skip_paper:
        est_v = varpro["ttd-ioc varpro"][0]
        th_v = est_v.theta(t)
        for label, params in (
            ("paper Ipopt (multipliers)", {"solver": "ipopt", "ipopt_form": "multipliers"}),
            ("Ipopt (nu projected)", {"solver": "ipopt"}),
        ):
            est = TTD(E=2, **params)
            est.fit(problem)  # warm-up: the NLP is built once per shape
            t0 = time.perf_counter()
            est.fit(problem)
            dt = time.perf_counter() - t0
            t_v = statistics.median(_fresh_fit(est_v, problem) for _ in range(a.repeat))  # same moment
            dth = float(np.abs(est.theta(t) - th_v).max() / np.abs(th_v).max())
            val = problem.validation_error(est.theta)
            print(
                f"{label:28s} {dt:7.2f} s, varpro right after {t_v * 1e3:.1f} ms: speed-up {dt / t_v:5.0f}x  "
                f"max |theta - theta_varpro| / max|theta| {dth:.1e}  validation error {val:.1e}  ({_load()})"
            )
        print(f"varpro validation error {problem.validation_error(est_v.theta):.1e}")
    if not a.skip_scale:
        rows = []
        for D, N in ((10, 60), (100, 60), (1000, 60), (10, 250), (10, 500)):
            p = _problem(N, D, 2)
            est = TTD(E=2)
            est.fit(p)
            ts = [_fresh_fit(est, p) for _ in range(3)]
            rows.append((D, N, statistics.median(ts), est.per_beta_[0]["starts"][0]["rows"]))
            print(f"TTD-IOC D={D:5d} N={N:4d}: {rows[-1][2]:7.3f} s (median of 3, rows {rows[-1][3]}; {_load()})")
        d = [r for r in rows if r[1] == 60]
        n = [r for r in rows if r[0] == 10]
        sd = np.polyfit(np.log([r[0] for r in d]), np.log([r[2] for r in d]), 1)[0]
        sn = np.polyfit(np.log([r[1] for r in n]), np.log([r[2] for r in n]), 1)[0]
        print(f"log-log slope in D (N = 60): {sd:.2f}; in N (D = 10): {sn:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
