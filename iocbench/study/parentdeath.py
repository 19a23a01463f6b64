"""A child process that dies with its parent, whatever kills the parent (SIGKILL, SIGTERM, Ctrl-C).

On Linux the kernel sends the child SIGKILL when the thread that started it exits
(``prctl(PR_SET_PDEATHSIG)``, via ctypes); everywhere a watchdog thread ends the child as soon as its
parent process is gone (the parent's pid, passed in ``IOCBENCH_PARENT_PID``, is no longer its parent).
A parent that died before the prctl took effect is caught by the same check. Used by the cell
workers (:mod:`iocbench.study.worker`); the parent side only sets the environment variable.
"""

from __future__ import annotations

import os
import sys
import threading

PARENT_ENV = "IOCBENCH_PARENT_PID"
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Ask the kernel for SIGKILL when our parent thread exits (Linux; a no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def expected_parent() -> int | None:
    """The parent pid the starter put in the environment (None if absent)."""
    value = os.environ.get(PARENT_ENV, "")
    return int(value) if value.isdigit() else None


def parent_gone(expected: int | None) -> bool:
    """Whether the process that started us has exited (we were re-parented)."""
    return expected is not None and os.getppid() != expected


def watchdog(expected: int | None, interval: float = 0.5) -> None:
    """A daemon thread that ends this process once the parent is gone."""

    def loop():
        stop = threading.Event()
        while not stop.wait(interval):
            if parent_gone(expected):
                os._exit(1)

    threading.Thread(target=loop, name="iocbench-parent-watchdog", daemon=True).start()


def arm() -> bool:
    """Both guards; False when the parent is already gone (the caller should exit)."""
    expected = expected_parent()
    die_with_parent()
    if parent_gone(expected):
        return False
    watchdog(expected)
    return True
