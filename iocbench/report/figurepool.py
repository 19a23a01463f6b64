"""A report's figures drawn in parallel: forked processes draw the figures the cache does not hold while
the build goes on with its tables and claims; the build then takes each figure from here.

Figures are independent (rows in, SVG and PNG files out), so they parallelise without changing a pixel.
The processes are forked (Linux) so they share the result rows instead of pickling them; where fork is
not available, or with one worker, nothing runs here and the build draws each figure itself.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

#: at most this many drawing processes by default (a report has ~30 figures of ~1 s each)
MAX_WORKERS = 4

# the jobs of the pool being started, read by the forked children (set before the fork, never pickled)
_JOBS: list[tuple] = []


def default_workers() -> int:
    """The CPUs this process may use, at most :data:`MAX_WORKERS`."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_WORKERS))


def _draw(index: int):
    stem, spec, rows, ctx, figdir, cache = _JOBS[index]
    t0 = time.perf_counter()
    caption, out = cache.figure(stem, spec, rows, ctx, figdir)
    return caption, out, time.perf_counter() - t0


def _ticker(stem: str, on_done):
    """A future's done-callback telling ``on_done(stem, seconds)`` that it drew (a failure is raised by take)."""

    def tick(fut: Future) -> None:
        if not fut.cancelled() and fut.exception() is None:
            on_done(stem, fut.result()[2])

    return tick


class FigurePool:
    """Draws ``jobs`` ((stem, spec, rows, ctx) each) into ``figdir`` through ``cache`` (a
    :class:`~iocbench.report.cache.ReportCache`) on ``workers`` processes; ``on_done(stem, seconds)`` is
    called as each one finishes. :meth:`take` returns a figure's (caption, [(suffix, PNG path)]), waiting
    for it if needed, or None for a figure it was not given (the caller draws it). Use as a context manager."""

    def __init__(self, jobs, cache, figdir: Path, workers: int, on_done=None):
        self.futures: dict[str, Future] = {}
        self.pool: ProcessPoolExecutor | None = None
        stems = [j[0] for j in jobs]
        # a stem asked for twice would be one file drawn twice: those stay with the caller
        misses = [j for j in jobs if stems.count(j[0]) == 1 and not cache.holds(j[0], j[1])]
        if workers <= 1 or len(misses) < 2 or "fork" not in multiprocessing.get_all_start_methods():
            return
        global _JOBS
        _JOBS = [(stem, spec, rows, ctx, Path(figdir), cache) for stem, spec, rows, ctx in misses]
        ctx_fork = multiprocessing.get_context("fork")
        self.pool = ProcessPoolExecutor(min(workers, len(misses)), mp_context=ctx_fork)
        for i, job in enumerate(misses):
            fut = self.pool.submit(_draw, i)
            if on_done is not None:
                fut.add_done_callback(_ticker(job[0], on_done))
            self.futures[job[0]] = fut
        _JOBS = []  # the children hold their copy

    def take(self, stem: str):
        fut = self.futures.pop(stem, None)
        if fut is None:
            return None
        caption, out, _seconds = fut.result()
        return caption, out

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
