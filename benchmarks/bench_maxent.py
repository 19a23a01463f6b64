"""maxent-ioc (methods/maxent_ioc) and phase-ioc (methods/phase_ioc): fit time and weight error.

Cases (Ts as stated, training seed 1, ``generate_demos``):
- ``maxent``: maxent-ioc with its defaults on sys1 (constant weights, N = 60, D = 10, Ts = 0.1 s) and on
  planar-reach (constant weights, N = 20, D = 10, Ts = 0.1 s), noise 0 and 1e-2;
- ``phase``: phase-ioc with its defaults on sys1 with profile step2to6 (f3's weight 2 before t = 3 s and
  6 after), N = 60, D = 10, Ts = 0.1 s, noise 1e-2 (the switching case of tests/test_phase_ioc.py).
``track_weight_error``: the max relative weight error of the timed fit (maxent) or the median error
of the varying weight over the training instants relative to its largest value 6 (phase).
"""

import numpy as np

from . import fit_or_skip, method_or_skip, system

CASES = {
    "maxent-sys1": ("maxent-ioc", "sys1", "constant", 0.1, 60),
    "maxent-planar-reach": ("maxent-ioc", "planar-reach", "constant", 0.1, 20),
    "phase-sys1-step2to6": ("phase-ioc", "sys1", "step2to6", 0.1, 60),
}
NOISE = {"maxent-sys1": [0.0, 0.01], "maxent-planar-reach": [0.0, 0.01], "phase-sys1-step2to6": [0.01]}
D, SEED = 10, 1


def _problem(case, noise):
    from iocbench import plugins
    from iocbench.core.generate import generate_demos
    from iocbench.core.problem import Problem

    _, name, profile, Ts, N = CASES[case]
    s = system(name)
    try:
        prof = plugins.get_profile(profile)
    except Exception as exc:  # the profile is not in this checkout
        raise NotImplementedError(str(exc)) from None
    return s, prof, Problem.build(s, generate_demos(s, prof, Ts, N, D, SEED, noise=noise))


class NewFamilyFit:
    params = (list(CASES), [0.0, 0.01])
    param_names = ["case", "noise"]
    timeout = 900
    number = 1
    repeat = (1, 3, 60.0)
    warmup_time = 0

    def setup(self, case, noise):
        if noise not in NOISE[case]:
            raise NotImplementedError(f"{case} runs at noise {NOISE[case]}")
        self.method = method_or_skip(CASES[case][0])
        self.system, self.profile, self.problem = _problem(case, noise)
        fit_or_skip(self.method, self.problem)

    def time_fit(self, case, noise):
        self.method.fit(self.problem)

    def track_weight_error(self, case, noise):
        t = self.problem.train.t[0, :-1]
        est, truth = self.method.theta(t), self.system.true_theta(self.profile, t)
        if CASES[case][0] == "phase-ioc":
            j = self.system.weight_names.index(self.system.varying)
            return float(np.median(np.abs(est[:, j] - truth[:, j])) / 6.0)
        return float(np.max(np.abs(est - truth)) / np.max(np.abs(truth)))

    track_weight_error.unit = "1"
