"""How the suite runs in parallel (pytest-xdist); conftest.py re-exports these hooks.

- ``python -m pytest`` runs on ``-n auto --dist worksteal`` unless the command line says otherwise:
  ``-n 0`` or ``-p no:xdist`` runs in this process, ``-n N`` / ``--dist MODE`` are kept. A selection
  made only of node ids (``tests/test_x.py::test_y``: two workers that each import the package and
  collect cost more than one short test), a benchmark run (``--benchmark-enable``, which
  pytest-benchmark turns off under xdist), ``-s`` (workers do not show the output) and ``--trace`` /
  ``--pdb`` stay in this process. xdist workers run this hook too and never start workers of their own.
- ``auto`` is the CPUs this process may use (its affinity mask and, on Linux, the cgroup's CPU quota:
  a CI container on a big host), at most :data:`MAX_AUTO_WORKERS`; one CPU means no workers at all.
  ``PYTEST_XDIST_AUTO_NUM_WORKERS`` overrides it (xdist's own variable).
- Each worker orders its collection (the same on every worker, as xdist requires) so the tests marked
  ``slow`` come first, each group in pytest's order: worksteal hands each worker a contiguous share and
  an idle worker steals from the end of another's queue, so the long tests start while short ones are
  left to even out the end.
- The workers share the run's cache directory (:func:`use_run_cache_dir`), as the tests of a serial run
  do: a report figure one worker drew is a cache hit for the others (cache writes are atomic).
"""

from __future__ import annotations

import atexit
import math
import os
import shutil
import tempfile
from pathlib import Path

import pytest

MAX_AUTO_WORKERS = 8
"""Cap on ``-n auto``: each worker holds the package, CasADi and its own cell processes and Dask
clusters; past 8 workers the 60 s report tests bound the wall time, not the CPUs."""

CACHE_ENV = "IOCBENCH_CACHE_DIR"
_BENCHMARK_OPTIONS = ("benchmark_enable", "benchmark_only", "benchmark_autosave", "benchmark_save")


def usable_cpus() -> int:
    """The CPUs this process may run on: its affinity mask, lowered by a cgroup CPU quota if any."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    quota = _cgroup_cpu_quota()
    return max(1, min(n, quota) if quota is not None else n)


def _cgroup_cpu_quota(root: Path = Path("/sys/fs/cgroup")) -> int | None:
    """ceil(quota / period) from cgroup v2 ``cpu.max`` or v1 ``cpu/cpu.cfs_quota_us``; None if unlimited."""
    try:
        raw = (root / "cpu.max").read_text().split()
        return math.ceil(int(raw[0]) / int(raw[1])) if raw[0] != "max" else None
    except (OSError, ValueError, IndexError, ZeroDivisionError):
        pass
    try:
        quota = int((root / "cpu" / "cpu.cfs_quota_us").read_text())
        period = int((root / "cpu" / "cpu.cfs_period_us").read_text())
    except (OSError, ValueError):
        return None
    return math.ceil(quota / period) if quota > 0 and period > 0 else None


def _serial_by_default(config: pytest.Config) -> bool:
    """Node ids only, a benchmark run, ``-s`` or ``--trace``: workers would cost more than they save,
    turn the benchmarks off, hide the output or have no terminal for the debugger."""
    args = [a for a in config.args if not a.startswith("-")]
    if args and all("::" in a for a in args):
        return True
    if config.getoption("capture", default=None) == "no" or config.getoption("trace", default=False):
        return True
    return any(config.getoption(name, default=False) for name in _BENCHMARK_OPTIONS)


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config: pytest.Config) -> None:
    """Default to ``-n auto --dist worksteal`` (runs before xdist's own hook turns -n into workers)."""
    if not config.pluginmanager.hasplugin("xdist"):
        return  # -p no:xdist, or xdist not installed: the plain serial run
    if hasattr(config, "workerinput") or os.environ.get("PYTEST_XDIST_WORKER"):
        # an xdist worker runs this hook too: defaulting to -n auto there started workers of workers,
        # recursively (hundreds of processes). Workers never start workers.
        return
    if config.option.numprocesses is None and not _serial_by_default(config):
        config.option.numprocesses = "auto"
    if config.option.numprocesses and config.option.dist == "no":
        config.option.dist = "worksteal"


@pytest.hookimpl(optionalhook=True)  # an xdist hook: unknown under -p no:xdist
def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    """``-n auto``: the usable CPUs, at most MAX_AUTO_WORKERS; 0 (serial, no worker) on one CPU."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None  # xdist's own override decides
    n = min(usable_cpus(), MAX_AUTO_WORKERS)
    return n if n > 1 else 0


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """In an xdist worker: the ``slow`` tests first, each group in pytest's order (a stable sort)."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def use_run_cache_dir() -> Path | None:
    """Point IOCBENCH_CACHE_DIR at this test run's cache directory and return it (None: off).

    Unset (CI): a new temporary directory, made by the first process of the run (the serial run or the
    xdist controller) and removed when it exits; the workers inherit it, so a figure one worker drew is
    a cache hit for the others, as in a serial run (every cache write is atomic: a reader never sees a
    half-written entry). Set by the user: kept, workers included. Set empty: caching stays off.
    """
    current = os.environ.get(CACHE_ENV)
    if current is None:
        path = Path(tempfile.mkdtemp(prefix="iocbench-test-cache-"))
        atexit.register(shutil.rmtree, path, ignore_errors=True)
        os.environ[CACHE_ENV] = str(path)
        return path
    if not current.strip():
        return None
    return Path(current).expanduser()
