"""Process isolation of cells: a raising, hanging or crashing cell becomes one recorded row.

Two forms sharing :func:`iocbench.study.cell.execute_cell` and :func:`failure_rows`:
- :class:`Worker`: a persistent worker process (a fresh interpreter) fed cells over pipes; the parent
  kills it (SIGKILL, not cooperative) past the deadline and replaces it (local backend);
- :func:`run_in_subprocess`: one fresh ``python -m iocbench.study.child`` per cell with a timeout
  (the Dask backend's task: Dask worker processes are daemonic and cannot fork multiprocessing
  children, a subprocess works everywhere).
"""
from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection
from pathlib import Path

from iocbench.study.cell import _now, execute_cell, failure_rows

# One BLAS/OpenMP thread per cell process: cells are the unit of parallelism.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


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


def worker_main(conn) -> None:
    """Loop of a persistent worker: receive a cell, send back its rows; None or EOF ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent handles Ctrl-C and kills us
    while True:
        try:
            cell = conn.recv()
        except (EOFError, OSError):
            return
        if cell is None:
            return
        try:
            conn.send("started")            # the parent's clock for --cell-timeout starts now
        except (BrokenPipeError, OSError):
            return
        rows = execute_cell(cell)
        try:
            conn.send(rows)
        except (BrokenPipeError, OSError):
            return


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
    one cell at a time. A fresh interpreter (not fork/forkserver): nothing of the parent (its
    ``__main__``, threads, caches) leaks in, and it works inside daemonic processes too."""

    def __init__(self):
        p2c_r, p2c_w = os.pipe()
        c2p_r, c2p_w = os.pipe()
        self.proc = subprocess.Popen([sys.executable, "-m", "iocbench.study.worker", str(p2c_r), str(c2p_w)],
                                     pass_fds=(p2c_r, c2p_w), stdin=subprocess.DEVNULL,
                                     env={**os.environ, **THREAD_ENV})
        os.close(p2c_r)
        os.close(c2p_w)
        self.conn = _Duplex(c2p_r, p2c_w)
        self.cell = None
        self.deadline = None

    def submit(self, cell: dict, timeout: float | None) -> None:
        self.conn.send(cell)
        self.cell, self.timeout = cell, timeout
        self.started, self.t0, self.deadline = _now(), time.perf_counter(), None

    def _clock(self) -> None:
        """The worker has its imports done and the cell in hand: start the timeout clock."""
        self.started, self.t0 = _now(), time.perf_counter()
        self.deadline = None if self.timeout is None else time.monotonic() + self.timeout

    def poll(self) -> list[dict] | None:
        """The finished cell's rows, a failed/timeout row set if the process died or overran, or
        None while still running. After a failure row set the worker is dead (``alive`` False)."""
        dead = False
        while self.conn.poll():
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):    # the process died: its end of the pipe closed
                dead = True
                break
            if isinstance(msg, str) and msg == "started":
                self._clock()
                continue
            self.cell = None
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


def run_in_subprocess(cell: dict, timeout: float | None = None) -> list[dict]:
    """Run one cell in a fresh Python process, killed past ``timeout`` seconds. Never raises for the
    cell's own failures (they become rows)."""
    started, t0 = _now(), time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="iocbench-cell-") as tmp:
        inp, out = Path(tmp) / "cell.pkl", Path(tmp) / "rows.pkl"
        inp.write_bytes(pickle.dumps(cell))
        try:
            proc = subprocess.run([sys.executable, "-m", "iocbench.study.child", str(inp), str(out)],
                                  stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=timeout,
                                  env={**os.environ, **THREAD_ENV})
        except subprocess.TimeoutExpired:   # subprocess.run has SIGKILLed the child
            return failure_rows(cell, "timeout", timeout_reason(timeout), "", started, time.perf_counter() - t0)
        if proc.returncode == 0 and out.is_file():
            return pickle.loads(out.read_bytes())
        tail = proc.stderr.decode(errors="replace")[-2000:]
        return failure_rows(cell, "failed", exit_reason(proc.returncode), tail, started, time.perf_counter() - t0)
