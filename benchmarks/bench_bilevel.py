"""Bilevel trajectory matching (methods/bilevel): fit time on sys1 (LQ forward) and sys2 (Ipopt forward).

sys1 / sys2, theta_m1, Ts = 0.1 s, N = 60, D = 10 training and 5 validation demos with observation
noise std 1e-2 (noise-free data would make the fit from the exact TTD-IOC start a single
iteration), start: TTD-IOC with its beta line search (0, 0.01, 0.02) fitted inside ``fit``,
estimated endpoints, one prox weight 3e-4 (the value the validation search picks on most sys1
seeds; the search itself multiplies the time by the grid size).
- ``BilevelFit.time_fit``: the whole fit (TTD-IOC start included) after one untimed warm-up fit.
"""

from . import SEED_TRAIN, SEED_VAL, TS, fit_or_skip, method_or_skip, system

N, D, D_VAL, NOISE = 60, 10, 5, 1e-2
PARAMS = {
    "init": "ttd-ioc",
    "init_params": {"beta_i": 0.0, "beta_f": 0.02, "beta_s": 0.01},
    "endpoints": "estimated",
    "prox_grid": [3e-4],
}


def _problem(system_name):
    from iocbench import plugins
    from iocbench.generate import generate_demos
    from iocbench.method import Problem

    s, prof = system(system_name), plugins.get_profile("theta_m1")
    train = generate_demos(s, prof, TS, N, D, seed=SEED_TRAIN, noise=NOISE)
    val = generate_demos(s, prof, TS, N, D_VAL, seed=SEED_VAL, noise=NOISE)
    return Problem.build(s, train, val)


class BilevelFit:
    params = (["sys1", "sys2"],)
    param_names = ["system"]
    timeout = 900
    number = 1
    repeat = (1, 3, 120.0)
    warmup_time = 0

    def setup(self, system_name):
        name = "bilevel"
        try:
            method_or_skip(name)
        except NotImplementedError:
            name = "iocbench.methods.bilevel:Bilevel"  # until discovery finds package plugins
        self.method = method_or_skip(name, **PARAMS)
        self.problem = _problem(system_name)
        fit_or_skip(self.method, self.problem)

    def time_fit(self, system_name):
        self.method.fit(self.problem)
