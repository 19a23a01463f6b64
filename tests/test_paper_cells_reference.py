"""The faster TTD-IOC and sliding-window KF fits give the estimates of commit 8f902a8 (before the speed-up)
on the paper cells that benchmarks/bench_paper_cells.py times: the reference
``tests/data/paper_cells_reference.json`` was fitted by that commit installed in its own virtualenv
(``tests/data/make_paper_cells_reference.py``, which uses only APIs that existed there).

TTD-IOC: the same selected beta; at every beta of the line search Theta at the training instants within
1e-8 of max |Theta| and a scaled objective not above the old one by more than 1e-12 relative. One beta
is determined worse than 1e-8 by the data: on sys2, beta = 0.01 (relative), the objective is flat to
~1e-11 over ~1e-5 of Theta (the old fit's own three starts end ~1e-7 apart in W), so there the
estimate must lie within 1e-4 and its objective must not be worse. Sliding-window KF: the same
(window, stride, q_process, smoother) and the same Theta and validation error to rounding.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from iocbench.core import trig
from iocbench.core.generate import generate_demos
from iocbench.core.problem import Problem
from iocbench.plugins import get_profile, get_system, method_class

REFERENCE = json.loads((Path(__file__).parent / "data" / "paper_cells_reference.json").read_text())
TTD = {
    "ttd:paper_E_E4": ("sys1", {"E": 4, "omega_i": 0.5, "omega_f": 3.0, "omega_s": 0.5, "beta_f": 0.3, "beta_s": 0.15}),
    "ttd:compare_sys1": ("sys1", {"beta_f": 0.02, "beta_s": 0.01}),
    "ttd:compare_sys2": ("sys2", {"beta_f": 0.02, "beta_s": 0.01}),
}
KF = {
    "kf:compare_sys1": ("sys1", {"window_grid": [10, 30, 60], "q_grid": [0.001, 0.1]}),
    "kf:compare_sys2": ("sys2", {"window_grid": [10, 30, 60], "q_grid": [0.001, 0.1]}),
}
UNDETERMINED = {("ttd:compare_sys2", 0.01): 1e-4}  # (cell, beta): tolerance where the data determine less


def _problem(system_name):
    system, prof = get_system(system_name), get_profile("theta_m1")
    train = generate_demos(system, prof, 0.1, 60, 10, seed=1)
    val = generate_demos(system, prof, 0.1, 60, 5, seed=2)
    return Problem.build(system, train, val)


@pytest.mark.parametrize("cell", list(TTD))
def test_ttd_ioc_estimates_are_the_reference(cell):
    name, params = TTD[cell]
    ref = REFERENCE[cell]
    t = np.asarray(ref["t"])
    est = method_class("ttd-ioc")(**params).fit(_problem(name))
    assert est.beta_ == ref["beta"]
    scale = np.abs(ref["theta"]).max()
    np.testing.assert_allclose(est.theta(t), ref["theta"], rtol=0, atol=1e-8 * scale)
    assert [e["beta"] for e in est.per_beta_] == [e["beta"] for e in ref["per_beta"]]
    for new, old in zip(est.per_beta_, ref["per_beta"]):
        theta = trig.omega(np.asarray(new["frequencies"]), t) @ np.asarray(new["A"])
        tol = UNDETERMINED.get((cell, old["beta"]), 1e-8)
        np.testing.assert_allclose(theta, old["theta"], rtol=0, atol=tol * np.abs(old["theta"]).max())
        assert new["objective"] <= old["objective"] * (1 + 1e-12) + 1e-20


@pytest.mark.parametrize("cell", list(KF))
def test_sliding_window_kf_estimates_are_the_reference(cell):
    name, params = KF[cell]
    ref = REFERENCE[cell]
    t = np.asarray(ref["t"])
    est = method_class("sliding-window-kf")(**params).fit(_problem(name))
    assert [est.window_, est.stride_, est.q_process_, est.smoother_] == ref["choice"]
    np.testing.assert_allclose(est.theta(t), ref["theta"], rtol=1e-12, atol=1e-12 * np.abs(ref["theta"]).max())
    assert est.diagnostics_["val_error"] == pytest.approx(ref["val_error"], rel=1e-9)
