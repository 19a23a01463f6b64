"""TTD-IOC fit with the default BLAS threading (what a user gets) against one BLAS thread.

The benchmark processes run OpenBLAS single-threaded (benchmarks/__init__.py), so both fits run in
child processes (benchmarks/fit_child.py) with the same interpreter: "default" with
OPENBLAS_NUM_THREADS, OMP_NUM_THREADS and MKL_NUM_THREADS removed from its environment, "one"
with all three set to 1. Case: sys1, theta_m1, Ts = 0.1 s, N = 60, D = 10 (5 validation demos),
E = 2, varpro; each child fits once untimed, then 3 timed fits, median reported.
``track_default_threads_ratio`` = t_default / t_one (> 1: the default threading is slower).
"""

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from . import BLAS_VARS, method_or_skip

CHILD = Path(__file__).with_name("fit_child.py")
SPEC = {"N": 60, "D": 10, "repeat": 3}


def child_env(threads: int | None) -> dict:
    """The parent's environment with the BLAS thread variables removed (threads=None) or set."""
    env = {k: v for k, v in os.environ.items() if k not in BLAS_VARS}
    if threads is not None:
        env.update({k: str(threads) for k in BLAS_VARS})
    return env


def run_child(threads: int | None, spec=SPEC) -> dict:
    """Run fit_child.py in a fresh interpreter; its JSON result plus the median fit seconds."""
    method_or_skip("ttd-ioc", E=2, solver="varpro")  # skip on checkouts without it, as the child needs it
    proc = subprocess.run(
        [sys.executable, str(CHILD), json.dumps(spec)], env=child_env(threads), capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise RuntimeError(f"fit_child.py failed ({proc.returncode}): {proc.stderr[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["median_s"] = statistics.median(out["fit_s"])
    return out


class TTDThreads:
    timeout = 900

    def setup_cache(self):
        return {"default": run_child(None), "one": run_child(1)}

    def track_default_threads_fit_seconds(self, cache):
        """Median TTD-IOC fit [s] with no BLAS thread variable set."""
        return cache["default"]["median_s"]

    track_default_threads_fit_seconds.unit = "seconds"

    def track_one_thread_fit_seconds(self, cache):
        """Median TTD-IOC fit [s] with OPENBLAS/OMP/MKL_NUM_THREADS=1."""
        return cache["one"]["median_s"]

    track_one_thread_fit_seconds.unit = "seconds"

    def track_default_threads_ratio(self, cache):
        """t_default / t_one of the median fit times."""
        return cache["default"]["median_s"] / cache["one"]["median_s"]

    track_default_threads_ratio.unit = "ratio"

    def track_default_blas_threads(self, cache):
        """Threads the default child's OpenBLAS reports (NaN-skipped if none was found)."""
        n = cache["default"]["blas_threads"]
        if n is None:
            raise NotImplementedError("no OpenBLAS found in the child process")
        return n

    track_default_blas_threads.unit = "threads"
