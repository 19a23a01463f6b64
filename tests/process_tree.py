"""Stopping the helper processes a test started (Dask schedulers, nannies and workers) with everything
they started, quickly: SIGTERM, a short grace period, then SIGKILL for whatever is left of each tree."""

import subprocess

import psutil


def stop_trees(procs: list[subprocess.Popen], grace: float = 3.0) -> None:
    """Terminate ``procs`` (last started first) and every descendant; nothing is left running. A Dask
    nanny whose worker was just killed can sit out a SIGTERM for its whole restart, hence the kill."""
    trees = []
    for p in reversed(procs):
        try:
            kids = psutil.Process(p.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            kids = []
        trees.append((p, kids))
        p.terminate()
    for p, kids in trees:
        try:
            p.wait(grace)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        for k in kids:
            try:
                k.kill()
            except psutil.NoSuchProcess:
                pass
        psutil.wait_procs(kids, timeout=grace)
