"""``python -m iocbench.study.worker RFD WFD``: a persistent cell worker on two inherited pipe fds
(see :class:`iocbench.study.isolate.Worker`).

The worker dies with the thread that started it, whatever kills that (SIGKILL, SIGTERM, Ctrl-C): on
Linux the kernel sends it SIGKILL then (``prctl(PR_SET_PDEATHSIG)``); everywhere a watchdog thread
exits as soon as its parent process is gone (the parent's pid, ``IOCBENCH_PARENT_PID``, no longer
being our parent). A parent that died before the prctl took effect is caught by the same check.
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


def main(argv: list[str]) -> int:
    expected = int(os.environ[PARENT_ENV]) if os.environ.get(PARENT_ENV, "").isdigit() else None
    die_with_parent()
    if parent_gone(expected):
        return 1
    watchdog(expected)
    from iocbench.study.isolate import _Duplex, worker_main

    worker_main(_Duplex(int(argv[0]), int(argv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
