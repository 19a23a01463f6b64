"""Bilevel with its defaults (both weight models from every cheap start, the model chosen on the
validation demos) on noisy constant weights: fit time and max weight error.

sys1 / sys2, profile constant, Ts = 0.1 s, N = 30, 5 training demos (seed 3) and 5 validation demos
(seed 4), observation noise std 1e-2 on both; the weight error is max |Theta_hat - Theta| relative to
max |Theta| at the training instants (measured on the 2-core VM under load: sys1 0.0103 in 10 s,
sys2 0.196 in 23 s; the trig model alone on sys1: 0.81).
"""

from . import TS, fit_or_skip, method_or_skip, system

N, D, NOISE, SEED_TRAIN, SEED_VAL = 30, 5, 1e-2, 3, 4


def _problem(system_name, N=N, D=D, D_val=D):
    """Noisy constant-weight training (seed 3) and validation (seed 4) demos of the system."""
    from iocbench import plugins
    from iocbench.core.generate import generate_demos
    from iocbench.core.problem import Problem

    s, prof = system(system_name), plugins.get_profile("constant")
    train = generate_demos(s, prof, TS, N, D, seed=SEED_TRAIN, noise=NOISE)
    val = generate_demos(s, prof, TS, N, D_val, seed=SEED_VAL, noise=NOISE)
    return Problem.build(s, train, val)


class BilevelDefaults:
    params = (["sys1", "sys2"],)
    param_names = ["system"]
    timeout = 900
    number = 1
    repeat = (1, 2, 120.0)
    warmup_time = 0

    def setup(self, system_name):
        self.method = method_or_skip("bilevel")
        self.problem = _problem(system_name)

    def time_fit(self, system_name):
        self.method.fit(self.problem)

    def track_weight_error(self, system_name):
        from iocbench.core.metrics import weight_error

        fit_or_skip(self.method, self.problem)
        t = self.problem.train.t[0, :-1]
        return weight_error(self.method.theta(t), self.problem.train.theta[0])["max"]

    track_weight_error.unit = "max relative weight error"


class BilevelNoisyConstant:
    """Bilevel with the constant weight model from spIOC's estimate on noisy constant weights, estimated
    endpoints, the prox weight selected on the validation demos (the default grid): the fit time whose
    parts are forward solves and trajectory sensitivities.

    sys2: N = 30, 5 training demos (seed 3) and 5 validation demos (seed 4); the shipped quadrotor
    (unit quaternion: the estimated endpoints are projected onto it): N = 25, 5 + 3 demos. Noise std
    1e-2 on both, Ts = 0.1 s.
    """

    params = (["sys2", "quadrotor"],)
    param_names = ["system"]
    timeout = 900
    number = 1
    repeat = (1, 3, 120.0)
    warmup_time = 0
    CASES = {"sys2": (30, 5, 5), "quadrotor": (25, 5, 3)}

    def setup(self, system_name):
        self.problem = _problem(system_name, *self.CASES[system_name])
        self.method = method_or_skip("bilevel", model="constant", init="spioc")
        fit_or_skip(self.method, self.problem)  # builds the forward solvers (not timed)

    def time_fit(self, system_name):
        self.method.fit(self.problem)

    def track_weight_error(self, system_name):
        from iocbench.core.metrics import weight_error

        t = self.problem.train.t[0, :-1]
        return weight_error(self.method.theta(t), self.problem.train.theta[0])["max"]

    track_weight_error.unit = "max relative weight error"
