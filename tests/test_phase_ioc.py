"""phase-ioc (methods/phase_ioc.py): a weight that switches once, followed under observation noise.

The acceptance case: sys1 with f3's weight 2 before t = 3 s and 6 after (profile ``step2to6``), 10
training demonstrations, N = 60, Ts = 0.1 s, noise 0.01, defaults."""

import numpy as np

from iocbench.checks import check_method
from iocbench.core.generate import generate_demos
from iocbench.core.problem import Problem
from iocbench.methods.phase_ioc import PhaseIOC, PhaseModel
from iocbench.methods.spioc import SpIOC
from iocbench.plugins import get_profile, get_system


def test_follows_a_switching_weight_under_noise():
    system, prof = get_system("sys1"), get_profile("step2to6")
    problem = Problem.build(system, generate_demos(system, prof, 0.1, 60, 10, 1, noise=0.01))
    t = problem.train.t[0, :-1]
    truth = system.true_theta(prof, t)[:, system.weight_names.index("f3")]
    j = system.weight_names.index("f3")
    est = PhaseIOC().fit(problem)
    err = np.abs(est.theta(t)[:, j] - truth) / 6.0
    spioc = np.abs(SpIOC().fit(problem).theta(t)[:, j] - truth) / 6.0
    assert np.median(err) < 0.1, np.median(err)
    assert np.median(err) < np.median(spioc)
    assert abs(est.switch_time_ - 3.0) < 0.15
    assert est.diagnostics_["refits"] >= 1


def test_phase_model_jacobian_is_exact():
    m = PhaseModel(4, 1, 2.0, 0.5)
    p = np.array([1.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    t = np.array([0.0, 0.4, 0.5, 0.9])
    th = m.theta(p, t)
    assert th[:, 1].tolist() == [2.0] * 4
    assert th[0].tolist() == [1.0, 2.0, 3.0, 4.0] and th[2].tolist() == [5.0, 2.0, 6.0, 7.0]
    J = m.jacobian(p, t)
    assert np.allclose(np.einsum("tqp,p->tq", J, p) + m.theta(np.zeros(6), t), th)


def test_contract():
    check_method(PhaseIOC)
