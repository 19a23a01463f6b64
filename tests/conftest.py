import sys
from pathlib import Path

import pytest

from iocbench.core.threads import set_single_thread_defaults

# One BLAS thread unless the user says otherwise: on 2 cores, multi-threaded OpenBLAS slowed the
# small dense solves of the methods 10x (the suite's parallelism is per process, not per BLAS call).
set_single_thread_defaults()

sys.path.insert(0, str(Path(__file__).parent))  # test helpers (report_fixtures, parallel) importable

from parallel import (  # noqa: E402,F401  the xdist defaults (parallel.py): hooks must live in a conftest
    pytest_cmdline_main,
    pytest_collection_modifyitems,
    pytest_xdist_auto_num_workers,
    use_run_cache_dir,
)

# The caches (source scans, report figures and pages) of this test run, its workers and their children:
# never the user's ~/.cache (parallel.use_run_cache_dir)
use_run_cache_dir()


@pytest.fixture(scope="module")
def acceptance_problem():
    """The acceptance case: sys1, theta_m1, Ts = 0.1 s, N = 60, 10 training demos (seed 1) and
    5 validation demos (seed 2), noise-free."""
    from iocbench.core.generate import generate_demos
    from iocbench.core.problem import Problem
    from iocbench.plugins import get_profile, get_system

    system, prof = get_system("sys1"), get_profile("theta_m1")
    return Problem.build(
        system, generate_demos(system, prof, 0.1, 60, 10, seed=1), generate_demos(system, prof, 0.1, 60, 5, seed=2)
    )


@pytest.fixture
def count_inner_solves(monkeypatch):
    """A function that makes TTD-IOC's inner lasso solve (``varpro.inner_solve``) count its calls and
    returns the list the calls are appended to (one entry per call)."""
    import iocbench.methods.ttd_ioc.varpro as varpro

    def start():
        calls = []
        inner = varpro.inner_solve

        def counting(*args, **kwargs):
            calls.append(1)
            return inner(*args, **kwargs)

        monkeypatch.setattr(varpro, "inner_solve", counting)
        return calls

    return start
