"""Process isolation of cells: a raising, hanging or crashing cell becomes one recorded row.

:class:`Worker` is a persistent worker process (a fresh interpreter, ``python -m
iocbench.study.worker``) fed cells over pipes; its parent kills it (SIGKILL, not cooperative) once
the cell's deadline passes, or notices its death, records the row and starts a new one. The local
backend drives several; :func:`run_isolated` (the Dask task) keeps one per Dask worker thread. A
subprocess rather than multiprocessing: Dask worker processes are daemonic and may not fork
multiprocessing children, and a fresh interpreter does not re-import the caller's ``__main__``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection, wait

from iocbench.core.bounded_call import abandoned_running
from iocbench.core.threads import single_thread_env
from iocbench.study.cell import _now, execute_cell, failure_rows
from iocbench.study.cellspec import Cell
from iocbench.study.parentdeath import PARENT_ENV

# One BLAS/OpenMP thread per cell process unless the user's environment says otherwise
# (single_thread_env): cells are the unit of parallelism (multi-threaded OpenBLAS on few cores slows
# small fits down a lot).


def exit_reason(code) -> str:
    if code is None:
        return "worker process vanished"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = str(-code)
        return f"cell process died from signal {name}"
    return f"cell process exited with code {code} before returning a result"


def timeout_reason(timeout) -> str:
    return f"exceeded --cell-timeout {timeout:g} s; the cell process was killed"


#: a worker that ends after its cell sends (RETIRE, rows) instead of the rows: one message, so the
#: parent has the rows before it can see the process gone
RETIRE = "retire"


def worker_main(conn) -> str | None:
    """Loop of a persistent worker: receive a cell, send back its rows; None or EOF ends it (None).

    A cell that left an abandoned solver call running (:func:`iocbench.core.bounded_call.abandoned_running`:
    a fatrop call past its wall time, still burning CPU on its thread) ends the worker: it sends
    (:data:`RETIRE`, rows) and returns :data:`RETIRE` (the caller then exits at once, without
    the interpreter's finalisation, which would free what that thread still uses); the parent starts a
    fresh worker for the next cell."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and kills us
    while True:
        try:
            cell = conn.recv()
        except (EOFError, OSError):
            return None
        if cell is None:
            return None
        try:
            conn.send("started")  # the parent's clock for --cell-timeout starts now
        except (BrokenPipeError, OSError):
            return None
        rows = execute_cell(cell)
        retire = abandoned_running() > 0
        try:
            conn.send((RETIRE, rows) if retire else rows)
        except (BrokenPipeError, OSError):
            return None
        if retire:
            return RETIRE


class _Duplex:
    """A reading and a writing :class:`multiprocessing.connection.Connection` as one object."""

    def __init__(self, rfd: int, wfd: int):
        self.r = Connection(rfd, writable=False)
        self.w = Connection(wfd, readable=False)

    def recv(self):
        return self.r.recv()

    def send(self, obj):
        self.w.send(obj)

    def poll(self, timeout=0.0):
        return self.r.poll(timeout)

    def close(self):
        self.r.close()
        self.w.close()


class Worker:
    """A persistent cell process (``python -m iocbench.study.worker``) fed over two pipes; at most
    one cell at a time; in its own process group, and it dies with the thread that started it. A
    fresh interpreter (not fork/forkserver): nothing of the parent (its
    ``__main__``, threads, caches) leaks in, and it works inside daemonic processes too."""

    def __init__(self):
        p2c_r, p2c_w = os.pipe()
        c2p_r, c2p_w = os.pipe()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "iocbench.study.worker", str(p2c_r), str(c2p_w)],
            pass_fds=(p2c_r, c2p_w),
            stdin=subprocess.DEVNULL,
            env={**single_thread_env(), PARENT_ENV: str(os.getpid())},
            # its own process group: a terminal's Ctrl-C goes to the runner only (even while the worker
            # is still starting up), which then kills its workers; kills of the runner are handled by
            # the worker itself (iocbench.study.worker: it dies with its parent)
            process_group=0,
        )
        os.close(p2c_r)
        os.close(c2p_w)
        self.conn = _Duplex(c2p_r, p2c_w)
        self.cell = None
        self.deadline = None
        self.retiring = False  # the worker said it ends after its cell (RETIRE): closed, not reused

    def submit(self, cell: Cell, timeout: float | None) -> None:
        self.conn.send(cell)
        self.cell, self.timeout = cell, timeout
        self.started, self.t0, self.deadline = _now(), time.perf_counter(), None

    def _clock(self) -> None:
        """The worker has its imports done and the cell in hand: start the timeout clock."""
        self.started, self.t0 = _now(), time.perf_counter()
        self.deadline = None if self.timeout is None else time.monotonic() + self.timeout

    def poll(self) -> list[dict] | None:
        """The finished cell's rows, a failed/timeout row set if the process died or overran, or
        None while still running. After a failure row set, or the rows of a worker that sent
        :data:`RETIRE` with them, the worker is dead (``alive`` False) and the caller starts a new one."""
        dead = False
        while self.conn.poll():
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):  # the process died: its end of the pipe closed
                dead = True
                break
            if isinstance(msg, str) and msg == "started":
                self._clock()
                continue
            self.cell = None
            if isinstance(msg, tuple) and len(msg) == 2 and msg[0] == RETIRE:
                # it ends now (an abandoned solver call burns CPU there): no next cell
                self.retiring, msg = True, msg[1]
                self.close(kill=True)
            return msg
        wall = time.perf_counter() - self.t0
        if dead or self.proc.poll() is not None:
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                pass
            rows = failure_rows(self.cell, "failed", exit_reason(self.proc.returncode), "", self.started, wall)
            self.close(kill=True)
            return rows
        if self.deadline is not None and time.monotonic() >= self.deadline:
            self.close(kill=True)
            return failure_rows(self.cell, "timeout", timeout_reason(self.timeout), "", self.started, wall)
        return None

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def waitables(self) -> list:
        return [self.conn.r]

    def close(self, kill: bool = False) -> None:
        if not kill:
            try:
                self.conn.send(None)
                self.proc.wait(2)
            except (BrokenPipeError, OSError, subprocess.TimeoutExpired):
                pass
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            pass
        self.conn.close()

    def run_submitted(self) -> list[dict]:
        """Block until the submitted cell's rows (or its failed/timeout rows). Every change of state
        (started, finished, died) arrives on the pipe, so waiting without a deadline is safe."""
        while True:
            wait_s = None if self.deadline is None else max(0.0, self.deadline - time.monotonic()) + 0.01
            wait(self.waitables(), timeout=wait_s)
            rows = self.poll()
            if rows is not None:
                return rows


_LOCAL = threading.local()


def run_isolated(cell: Cell, timeout: float | None = None) -> list[dict]:
    """Run one cell on this thread's persistent :class:`Worker` (started on first use, replaced after
    a kill): the Dask backend's task. Never raises for the cell's own failures (they become rows)."""
    worker = getattr(_LOCAL, "worker", None)
    if worker is None or not worker.alive:
        worker = _LOCAL.worker = Worker()
    try:
        worker.submit(cell, timeout)
    except (BrokenPipeError, OSError):  # died while idle: start a fresh one
        worker.close(kill=True)
        worker = _LOCAL.worker = Worker()
        worker.submit(cell, timeout)
    return worker.run_submitted()
