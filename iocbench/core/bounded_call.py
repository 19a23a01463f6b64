"""A wall-clock bound on one call into C code that may never return (fatrop's inertia correction).

fatrop (1.1.8) bounds its iterations (``max_iter``) but not the loop inside one iteration that raises
the primal regularisation delta_w until the KKT matrix has the right inertia: that loop has no upper
limit on delta_w, so on a KKT matrix no finite delta_w makes acceptable (numerically: a nearly
rank-deficient equality Jacobian, or Riccati factors that overflow) it runs until delta_w is infinite
and then for ever. No callback runs inside it (the CasADi plugin has no iteration callback), and a
subprocess per solve costs more than the solve (a fork of the loaded interpreter takes longer than a
forward solve of the benchmark), so the call runs on a long-lived worker thread of this process
(CasADi releases the GIL while it solves) and the caller waits at most ``wall_time`` seconds; the
hand-off is a queue and an event (``python -m benchmarks.bench_structured`` times the default path
against Ipopt).

When the wait times out the worker is abandoned: it keeps the objects of its call (which the caller
must never use again), it runs at the lowest scheduling priority (nice 19) so it only takes CPU no one
else wants, and it ends with the process; the next call starts a new worker. Each calling thread has
its own worker, and a process that forked (Dask, multiprocessing) starts its own (threads do not
survive a fork). :func:`abandoned_running` counts the abandoned calls still running: a study's cell
worker process ends after a cell that left one (``iocbench.study.isolate.worker_main``), so the CPU it
burns does not outlive that cell.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable
from typing import Any

_Job = tuple[Callable[[], Any], list[Any], threading.Event]


class _Worker:
    def __init__(self) -> None:
        self.pid = os.getpid()
        self.jobs: queue.SimpleQueue[_Job] = queue.SimpleQueue()
        self.abandoned = False
        self.keep: Any = None  # what an abandoned call uses
        self.thread = threading.Thread(target=self._run, name="iocbench-bounded-call", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            call, box, done = self.jobs.get()
            try:
                box.append((True, call()))
            except BaseException as exc:  # noqa: BLE001 - handed to the caller, raised there
                box.append((False, exc))
            done.set()
            if self.abandoned:
                return


#: (process id, caller thread id) -> that caller's worker: callers on several threads do not queue
#: behind each other (a queued call would spend its wall time waiting)
_workers: dict[tuple[int, int], _Worker] = {}
_lock = threading.Lock()
#: workers given up on, kept referenced so that what their call uses stays alive
ABANDONED: list[_Worker] = []


def _worker() -> _Worker:
    key = (os.getpid(), threading.get_ident())
    with _lock:
        w = _workers.get(key)
        if w is None or w.abandoned or not w.thread.is_alive():
            w = _workers[key] = _Worker()
        return w


def _lower_priority(native_id: int | None) -> None:
    """nice 19 for one thread (Linux: setpriority on a thread id affects that thread only)."""
    if native_id is None:
        return
    try:
        os.setpriority(os.PRIO_PROCESS, native_id, 19)
    except (OSError, AttributeError):  # not permitted, or not Linux: the thread keeps its priority
        pass


def _abandon(w: _Worker, keep: Any) -> None:
    with _lock:
        w.abandoned, w.keep = True, keep
        ABANDONED.append(w)
        for key in [k for k, v in _workers.items() if v is w]:
            del _workers[key]
    _lower_priority(w.thread.native_id)


def abandoned_running() -> int:
    """The number of abandoned calls of this process still running (their threads alive)."""
    with _lock:
        return sum(1 for w in ABANDONED if w.pid == os.getpid() and w.thread.is_alive())


def call_bounded(call: Callable[[], Any], wall_time: float, keep: Any = None) -> tuple[bool, Any]:
    """(True, call()) when ``call`` returns within ``wall_time`` [s]; (False, None) when it does not.

    An exception of ``call`` is raised here. After a timeout the worker (and ``keep``, the objects
    the call uses) stays referenced in :data:`ABANDONED`; the caller must not use those objects again.
    """
    if not wall_time > 0:
        raise ValueError(f"wall_time={wall_time!r} must be > 0 seconds")
    w = _worker()
    box: list[Any] = []
    done = threading.Event()
    w.jobs.put((call, box, done))
    try:
        finished = done.wait(wall_time)
    except BaseException:  # Ctrl-C while waiting: the call goes on, unowned
        _abandon(w, keep)
        raise
    if not finished:
        _abandon(w, keep)
        return False, None
    ok, value = box[0]
    if not ok:
        raise value
    return True, value
