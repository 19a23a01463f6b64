"""Process isolation of cells: a raising, hanging or crashing cell becomes one recorded row.

Two forms sharing :func:`iocbench.study.cell.execute_cell` and :func:`failure_rows`:
- :class:`Worker`: a persistent worker process (forkserver context) fed cells over a pipe; the parent
  kills it (SIGKILL, not cooperative) past the deadline and replaces it (local backend);
- :func:`run_in_subprocess`: one fresh ``python -m iocbench.study.child`` per cell with a timeout
  (the Dask backend's task: Dask worker processes are daemonic and cannot fork multiprocessing
  children, a subprocess works everywhere).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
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
        rows = execute_cell(cell)
        try:
            conn.send(rows)
        except (BrokenPipeError, OSError):
            return


_CONTEXT = None


def context():
    """The forkserver context with the cell code preloaded (forks are then cheap)."""
    global _CONTEXT
    if _CONTEXT is None:
        for k, v in THREAD_ENV.items():      # inherited by the forkserver when it first starts
            os.environ.setdefault(k, v)
        _CONTEXT = mp.get_context("forkserver")
        _CONTEXT.set_forkserver_preload(["iocbench.study.cell"])
    return _CONTEXT


class Worker:
    """A persistent cell process with a pipe; at most one cell at a time."""

    def __init__(self):
        ctx = context()
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=worker_main, args=(child,), daemon=True, name="iocbench-cell")
        self.proc.start()
        child.close()
        self.cell = None
        self.deadline = None

    def submit(self, cell: dict, timeout: float | None) -> None:
        self.conn.send(cell)
        self.cell, self.started, self.t0 = cell, _now(), time.perf_counter()
        self.deadline = None if timeout is None else time.monotonic() + timeout

    def poll(self, timeout: float | None) -> list[dict] | None:
        """The finished cell's rows, a failed/timeout row set if the process died or overran, or
        None while still running. After a failure row set the worker is dead (``alive`` False)."""
        if self.conn.poll():
            try:
                rows = self.conn.recv()
                self.cell = None
                return rows
            except (EOFError, OSError):
                pass
        wall = time.perf_counter() - self.t0
        if not self.proc.is_alive() or self.proc.exitcode is not None:
            self.proc.join(5)
            rows = failure_rows(self.cell, "failed", exit_reason(self.proc.exitcode), "", self.started, wall)
            self.close(kill=True)
            return rows
        if self.deadline is not None and time.monotonic() >= self.deadline:
            self.close(kill=True)
            return failure_rows(self.cell, "timeout", timeout_reason(timeout), "", self.started, wall)
        return None

    @property
    def alive(self) -> bool:
        return self.proc.is_alive()

    def waitables(self) -> list:
        return [self.conn, self.proc.sentinel]

    def close(self, kill: bool = False) -> None:
        if not kill:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self.proc.join(2)
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5)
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
