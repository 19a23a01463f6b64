"""SIGTERM and SIGINT end the process within seconds, even while the main thread is inside C code.

Python runs a signal handler only between bytecodes of the main thread, so a process inside one long
solver call (fatrop looping on an ill-conditioned problem) ignores SIGTERM and Ctrl-C until the call
returns, possibly never. The solvers release the GIL, so a watcher thread can act: Python's C-level
handler writes each signal's number to a wakeup pipe (:func:`signal.set_wakeup_fd`); the watcher
reads it and, when the main thread has not run its handler :data:`GRACE` seconds later, writes the
message to stderr and ends the process with ``os._exit`` (130 for SIGINT, 143 for SIGTERM). Finished
work is on disk already (results are written atomically, cell by cell); child processes die with
their parent (:mod:`iocbench.study.parentdeath`). Cost: one thread blocked on a pipe, nothing per
solve.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable

#: seconds the main thread has to run its own handler before the watcher ends the process
GRACE = 3.0
EXIT_CODES = {int(signal.SIGINT): 130, int(signal.SIGTERM): 143}

_handled = {"count": 0}


def handled() -> None:
    """Call from the main thread's SIGINT / SIGTERM handler: the signal reached Python, no forced exit."""
    _handled["count"] += 1


def _watch(read_fd: int, label: str) -> None:
    seen = 0
    try:
        while True:
            data = os.read(read_fd, 64)
            if not data:
                return  # uninstalled: the write end is closed
            for signum in data:
                if signum not in EXIT_CODES:
                    continue
                seen += 1
                deadline = time.monotonic() + GRACE
                while _handled["count"] < seen and time.monotonic() < deadline:
                    time.sleep(0.05)
                if _handled["count"] < seen:
                    name = signal.Signals(signum).name
                    msg = f"{label}: {name} during a solver call; ended (finished work is kept)\n"
                    try:
                        os.write(sys.stderr.fileno(), msg.encode())
                    except (OSError, ValueError):
                        pass
                    os._exit(EXIT_CODES[signum])
    finally:
        os.close(read_fd)


def install(label: str) -> Callable[[], None]:
    """Start the watcher (main thread only); returns the function that stops it and restores the pipe."""
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    previous = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    threading.Thread(target=_watch, args=(read_fd, label), name="iocbench-sigwatch", daemon=True).start()

    def uninstall() -> None:
        signal.set_wakeup_fd(previous)
        os.close(write_fd)

    return uninstall
