"""Execution backends: each is a generator ``(cells) -> (cell, rows)`` in completion order.

- :func:`serial`: in this process, in order (debugging; a timeout cannot be enforced and a crashing
  cell takes the run down with it);
- :func:`local`: ``workers`` persistent worker processes (:class:`~iocbench.study.isolate.Worker`),
  each cell with a deadline enforced by SIGKILL, dead workers replaced; a freed worker gets its next
  cell before the finished cell's rows are handed on (the caller's store write does not idle it);
- :func:`dask`: an existing Dask distributed scheduler; each task runs its cell in a persistent
  child process of the Dask worker with the same timeout and kill
  (:func:`~iocbench.study.isolate.run_isolated`); a task whose Dask worker dies is rescheduled by Dask.

``cells`` may be a lazy iterable: the local backend takes the next cell only when a worker is free
and the Dask backend keeps about two tasks per Dask thread in flight, so a runner claims (locks) cells
as it goes and concurrent runners share the work.
"""

from __future__ import annotations

import time
import traceback
import uuid
from multiprocessing.connection import wait
from typing import TYPE_CHECKING, cast

from iocbench.study.cell import execute_cell, failure_rows
from iocbench.study.isolate import Worker, run_isolated

if TYPE_CHECKING:
    from iocbench.study.cellspec import Cell

_END = object()


def serial(cells, timeout=None):
    for cell in cells:
        yield cell, execute_cell(cell)


def local(cells, workers: int, timeout: float | None = None):
    if workers < 1:
        raise ValueError(f"--workers {workers}: the local backend needs at least 1 worker")
    source, nxt = iter(cells), None
    idle: list[Worker] = []
    busy: list[Worker] = []

    def fill() -> None:  # a cell for every free worker slot, while there are cells
        nonlocal nxt
        while len(busy) < workers:
            if nxt is None:
                nxt = next(source, _END)
            if nxt is _END:
                return
            w = idle.pop() if idle else Worker()
            try:
                w.submit(cast("Cell", nxt), timeout)  # not _END (checked above): a cell
            except (BrokenPipeError, OSError):
                w.close(kill=True)
                continue
            nxt = None
            busy.append(w)

    try:
        while True:
            fill()
            if not busy:
                break
            deadlines = [w.deadline for w in busy if w.deadline is not None]
            wait_s = max(0.0, min(deadlines) - time.monotonic()) + 0.01 if deadlines else None
            wait([x for w in busy for x in w.waitables()], timeout=wait_s)
            finished = []
            for w in list(busy):
                cell = w.cell
                rows = w.poll()
                if rows is None:
                    continue
                busy.remove(w)
                if w.alive:
                    idle.append(w)
                finished.append((cell, rows))
            fill()  # the freed workers start their next cells before the caller stores these results
            yield from finished
    finally:
        for w in busy:
            w.close(kill=True)
        for w in idle:
            w.close()


def dask(cells, scheduler: str, timeout: float | None = None):
    from distributed import Client, as_completed

    try:
        client = Client(scheduler, timeout="30s")
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    try:
        futures, source, done = {}, iter(cells), as_completed()

        def submit_next() -> bool:
            cell = next(source, None)
            if cell is None:
                return False
            key = f"iocbench-cell-{cell.key}-{uuid.uuid4().hex[:8]}"
            fut = client.submit(run_isolated, cell, timeout, pure=False, key=key)
            futures[fut] = cell
            done.add(fut)
            return True

        window = max(2, 2 * sum(client.nthreads().values()))
        for _ in range(window):
            if not submit_next():
                break
        for fut in done:
            cell = futures.pop(fut)
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker after repeated worker deaths
                rows = failure_rows(
                    cell, "failed", f"dask task failed: {type(exc).__name__}: {exc}", traceback.format_exc()
                )
            fut.release()
            yield cell, rows
            submit_next()
    finally:
        client.close()
