"""Fit time of TTD-IOC and the sliding-window KF on cells of the paper's quick profile, at each method's
defaults in the measured checkout (so the same benchmark times the old and the new inner solvers).

Data: noise-free demonstrations, Ts = 0.1 s, N = 60, D = 10 training and 5 validation demos
(seeds 1 and 2, the suite's convention), profile theta_m1. Cells (iocbench/shipped_studies):
- TTD-IOC ``paper_E_E4``: sys1, E = 4, frequency starts 0.5..3.0 step 0.5 (15 starts), beta line
  search 0, 0.15, 0.3 (paper_E_quick's E = 4 cell);
- TTD-IOC ``compare_sys1`` / ``compare_sys2``: E = 2 (default starts 0.5..2.5 step 1), beta 0, 0.01,
  0.02 (paper_compare_quick's TTD-IOC cells on theta_m1);
- sliding-window KF ``compare_sys1`` / ``compare_sys2``: windows 10, 30, 60, the default overlaps and
  smoother, q_process from {1e-3, 0.1} (paper_compare_quick's sliding-window KF cells).
One untimed fit in setup builds the solvers (CasADi functions, QP solvers) first.
"""

from . import SEED_TRAIN, SEED_VAL, demos, fit_or_skip, method_or_skip, system

N, D, D_VAL = 60, 10, 5
TTD_CELLS = {
    "paper_E_E4": ("sys1", {"E": 4, "omega_i": 0.5, "omega_f": 3.0, "omega_s": 0.5, "beta_f": 0.3, "beta_s": 0.15}),
    "compare_sys1": ("sys1", {"beta_f": 0.02, "beta_s": 0.01}),
    "compare_sys2": ("sys2", {"beta_f": 0.02, "beta_s": 0.01}),
}
KF_CELLS = {
    "compare_sys1": ("sys1", {"window_grid": [10, 30, 60], "q_grid": [0.001, 0.1]}),
    "compare_sys2": ("sys2", {"window_grid": [10, 30, 60], "q_grid": [0.001, 0.1]}),
}


def _problem(system_name):
    from iocbench.core.problem import Problem

    return Problem.build(
        system(system_name), demos(system_name, N, D, SEED_TRAIN), demos(system_name, N, D_VAL, SEED_VAL)
    )


class TTDPaperCells:
    params = (list(TTD_CELLS),)
    param_names = ["cell"]
    timeout = 1200
    number = 1
    repeat = (1, 3, 120.0)
    warmup_time = 0

    def setup(self, cell):
        system_name, params = TTD_CELLS[cell]
        self.method = method_or_skip("ttd-ioc", **params)
        self.problem = _problem(system_name)
        fit_or_skip(self.method, self.problem)

    def time_fit(self, cell):
        self.method.fit(self.problem)


class SlidingKFPaperCells:
    params = (list(KF_CELLS),)
    param_names = ["cell"]
    timeout = 1200
    number = 1
    repeat = (1, 3, 120.0)
    warmup_time = 0

    def setup(self, cell):
        system_name, params = KF_CELLS[cell]
        self.method = method_or_skip("sliding-window-kf", **params)
        self.problem = _problem(system_name)
        fit_or_skip(self.method, self.problem)

    def time_fit(self, cell):
        self.method.fit(self.problem)
