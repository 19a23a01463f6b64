"""Fit speed where a user sees it: TTD-IOC's fast path, its scaling in D and N, per-step KKT, threads.

Case (the acceptance case of tests/conftest.py): sys1, theta_m1, Ts = 0.1 s, N = 60, D = 10 training demos (seed 1)
and 5 validation demos (seed 2), noise-free, method defaults (TTD-IOC: E = 2, varpro, 3 frequency
starts, beta = 0, Theta >= 0).

- ``TTDFast.time_fit``: one TTD-IOC fit including the one-time feature Gram of the KKT structure (dropped
  before every fit, as for a fresh problem); ``time_fit_cached_gram``: a refit on the same structure.
- ``TTDScale.time_fit``: the same fit for D in (10, 100, 1000) at N = 60 and N in (60, 250, 500) at
  D = 10 (Gram dropped before every fit); the log-log slopes in D and N come from these.
- ``PerStep.time_fit``: per-step KKT on the case (feature Gram dropped before every fit).
- ``Speedup.track_speedup_vs_paper``: fit time of the paper's Ipopt NLP verbatim (``solver=ipopt,
  ipopt_form=multipliers``) over the varpro fit time, both fitted in this one process on the same
  data after one warm-up fit each (varpro: median of 5).
- ``Threads.track_default_over_one_thread``: fit time with BLAS allowed all cores over fit time with one
  BLAS thread (threadpoolctl around the call; medians of 5), for TTD-IOC and per-step KKT: <= 1 means
  the environment's threading never hurts a fit.
"""

import os
import statistics
import time

from . import SEED_TRAIN, SEED_VAL, crop, demos, fit_or_skip, method_or_skip, system

N_CASE, D_CASE, D_VAL = 60, 10, 5
SCALE_CASES = ["D=10,N=60", "D=100,N=60", "D=1000,N=60", "D=10,N=250", "D=10,N=500"]


def _problem(N=N_CASE, D=D_CASE, train=None):
    from iocbench.core.problem import Problem

    train = demos("sys1", N, D, SEED_TRAIN) if train is None else train
    return Problem.build(system("sys1"), train, demos("sys1", N, D_VAL, SEED_VAL))


def _drop_gram(problem):
    """Forget the KKT structure's cached feature Gram, so the next fit pays its precomputation."""
    problem.kkt.__dict__.pop("_feature_gram", None)


def _median_time(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


class TTDFast:
    timeout = 300
    number = 1
    repeat = (3, 10, 60.0)
    warmup_time = 0

    def setup(self):
        self.method = method_or_skip("ttd-ioc", E=2)
        self.problem = _problem()
        fit_or_skip(self.method, self.problem)  # builds the cached QP solvers

    def time_fit(self):
        _drop_gram(self.problem)
        self.method.fit(self.problem)

    def time_fit_cached_gram(self):
        self.method.fit(self.problem)


class TTDScale:
    params = (SCALE_CASES,)
    param_names = ["case"]
    timeout = 900
    number = 1
    repeat = (1, 3, 120.0)
    warmup_time = 0

    def setup_cache(self):
        return {"D": demos("sys1", N_CASE, 1000, SEED_TRAIN), "N": demos("sys1", 500, D_CASE, SEED_TRAIN)}

    def setup(self, cache, case):
        D, N = (int(part.split("=")[1]) for part in case.split(","))
        train = crop(cache["N"], N, D) if N > N_CASE else crop(cache["D"], N, D)
        self.method = method_or_skip("ttd-ioc", E=2)
        self.problem = _problem(N, D, train)
        fit_or_skip(self.method, self.problem)

    def time_fit(self, cache, case):
        _drop_gram(self.problem)
        self.method.fit(self.problem)


class PerStep:
    timeout = 300
    number = 1
    repeat = (3, 10, 60.0)
    warmup_time = 0

    def setup(self):
        self.method = method_or_skip("per-step-kkt")
        self.problem = _problem()
        fit_or_skip(self.method, self.problem)

    def time_fit(self):
        _drop_gram(self.problem)  # per-step KKT preconditions with the feature Gram: a fresh problem pays it
        self.method.fit(self.problem)


class Speedup:
    timeout = 1800

    def setup_cache(self):
        problem = _problem()
        varpro = method_or_skip("ttd-ioc", E=2, solver="varpro")
        paper = method_or_skip("ttd-ioc", E=2, solver="ipopt", ipopt_form="multipliers")
        fit_or_skip(varpro, problem), fit_or_skip(paper, problem)  # warm-up: QP and NLP solvers built

        def fresh_varpro():
            _drop_gram(problem)
            varpro.fit(problem)

        t_varpro = _median_time(fresh_varpro)
        t_paper = _median_time(lambda: paper.fit(problem), repeat=1)
        return {"varpro_s": t_varpro, "paper_s": t_paper, "load": os.getloadavg()[0]}

    def track_speedup_vs_paper(self, cache):
        return cache["paper_s"] / cache["varpro_s"]

    track_speedup_vs_paper.unit = "ratio"

    def track_varpro_seconds(self, cache):
        return cache["varpro_s"]

    track_varpro_seconds.unit = "seconds"

    def track_paper_seconds(self, cache):
        return cache["paper_s"]

    track_paper_seconds.unit = "seconds"


class Threads:
    params = (["ttd-ioc", "per-step-kkt"],)
    param_names = ["method"]
    timeout = 600

    def setup(self, method):
        try:
            from threadpoolctl import threadpool_limits
        except ImportError as exc:
            raise NotImplementedError(f"threadpoolctl not available: {exc}") from None
        self.limits = threadpool_limits
        self.method = method_or_skip(method)
        self.problem = _problem()
        fit_or_skip(self.method, self.problem)

    def _fit(self):
        _drop_gram(self.problem)
        self.method.fit(self.problem)

    def track_default_over_one_thread(self, method):
        cores = os.cpu_count() or 1
        one, many = [], []
        for _ in range(5):  # interleaved, so load changes hit both alike
            with self.limits(limits=1, user_api="blas"):
                one.append(_median_time(self._fit, 1))
            with self.limits(limits=cores, user_api="blas"):
                many.append(_median_time(self._fit, 1))
        return statistics.median(many) / statistics.median(one)

    track_default_over_one_thread.unit = "ratio"
