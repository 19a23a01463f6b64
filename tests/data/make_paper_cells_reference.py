"""Writes paper_cells_reference.json: the estimates of the paper cells of benchmarks/bench_paper_cells.py
(TTD-IOC and the sliding-window KF) as fitted by the checkout installed in the running Python, at the
unique training instants. The committed file was made with commit 8f902a8 installed in its own
virtualenv (pip install of that commit's tree), before the fits were made faster:

    python tests/data/make_paper_cells_reference.py tests/data/paper_cells_reference.json

Only APIs that existed at 8f902a8 are used. tests/test_paper_cells_reference.py compares against it.
"""

import json
import sys

import numpy as np

from iocbench.core.generate import generate_demos
from iocbench.core.problem import Problem
from iocbench.plugins import get_profile, get_system, method_class

N, D, D_VAL, TS = 60, 10, 5, 0.1
TTD = {
    "ttd:paper_E_E4": ("sys1", {"E": 4, "omega_i": 0.5, "omega_f": 3.0, "omega_s": 0.5, "beta_f": 0.3, "beta_s": 0.15}),
    "ttd:compare_sys1": ("sys1", {"beta_f": 0.02, "beta_s": 0.01}),
    "ttd:compare_sys2": ("sys2", {"beta_f": 0.02, "beta_s": 0.01}),
}
KF = {
    "kf:compare_sys1": ("sys1", {"window_grid": [10, 30, 60], "q_grid": [0.001, 0.1]}),
    "kf:compare_sys2": ("sys2", {"window_grid": [10, 30, 60], "q_grid": [0.001, 0.1]}),
}


def problem(system_name):
    system, prof = get_system(system_name), get_profile("theta_m1")
    train = generate_demos(system, prof, TS, N, D, seed=1)
    val = generate_demos(system, prof, TS, N, D_VAL, seed=2)
    return Problem.build(system, train, val)


def theta_of(W, A, t):
    from iocbench.core import trig

    return (trig.omega(np.asarray(W, float), t) @ np.asarray(A, float)).tolist()


def main(path):
    out = {}
    for key, (name, params) in TTD.items():
        prob = problem(name)
        est = method_class("ttd-ioc")(**params).fit(prob)
        t = np.unique(prob.train.t[:, :-1])
        out[key] = {
            "t": t.tolist(),
            "beta": est.beta_,
            "theta": est.theta(t).tolist(),
            "per_beta": [
                {"beta": e["beta"], "objective": e["objective"], "theta": theta_of(e["frequencies"], e["A"], t)}
                for e in est.per_beta_
            ],
        }
    for key, (name, params) in KF.items():
        prob = problem(name)
        est = method_class("sliding-window-kf")(**params).fit(prob)
        t = np.unique(prob.train.t[:, :-1])
        out[key] = {
            "t": t.tolist(),
            "choice": [est.window_, est.stride_, est.q_process_, est.smoother_],
            "theta": est.theta(t).tolist(),
            "val_error": est.diagnostics_["val_error"],
        }
    with open(path, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main(sys.argv[1])
