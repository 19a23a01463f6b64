"""Run a study: plan (resume), execute on a backend, store every finished cell at once.

Resume rule: a cell is run when its content key has no stored result; a stored ``failed`` or
``timeout`` result is rerun only with ``retry_failed``; ``force`` reruns everything. ``ok`` and
``skipped`` (a deterministic outcome of ``method.skip``) are final for that key. A failure is never
stored as ``ok``.
"""

from __future__ import annotations

import os
import sys

from iocbench.study import backends
from iocbench.study.progress import Progress
from iocbench.study.store import Store

FINAL = ("ok", "skipped")


def plan(study, store: Store, retry_failed: bool = False, force: bool = False):
    """(all cells, cells to run, {key: stored status})."""
    cells = study.cells()
    stored = store.statuses()
    todo = []
    for c in cells:
        st = stored.get(c["key"])
        if force or st is None or (retry_failed and st not in FINAL):
            todo.append(c)
    return cells, todo, stored


def choose_backend(workers: int | None, scheduler: str | None) -> tuple[str, int]:
    if scheduler and workers is not None:
        raise ValueError("give either --workers or --scheduler, not both")
    if scheduler:
        return "dask", 0
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 0:
        raise ValueError(f"--workers {workers}: must be >= 0 (0 = serial)")
    return ("serial" if workers == 0 else "local"), workers


def run_study(
    study,
    workers: int | None = None,
    scheduler: str | None = None,
    cell_timeout: float | None = None,
    retry_failed: bool = False,
    force: bool = False,
    root=None,
    progress: bool = True,
    stream=None,
) -> dict:
    """Run the cells of ``study`` that need it; returns {"total", "run", "counts", "store"}."""
    stream = stream if stream is not None else sys.stderr
    if cell_timeout is not None and not cell_timeout > 0:
        raise ValueError(f"--cell-timeout {cell_timeout!r}: must be > 0 seconds")
    backend, workers = choose_backend(workers, scheduler)
    store = Store(study.name, root)
    cells, todo, _ = plan(study, store, retry_failed, force)
    if backend == "serial" and cell_timeout is not None and progress:
        print(
            "warning: --workers 0 runs cells in this process; --cell-timeout cannot be enforced "
            "and a crashing cell stops the run",
            file=stream,
        )
    if backend == "serial":
        gen = backends.serial(todo)
    elif backend == "local":
        gen = backends.local(todo, min(workers, max(len(todo), 1)), cell_timeout)
    else:
        gen = backends.dask(todo, scheduler, cell_timeout)
    bar = Progress(len(todo), f"{study.name} ({backend})", stream, enabled=progress)
    if progress:
        print(
            f"{study.name}: {len(cells)} cells, {len(cells) - len(todo)} already stored, "
            f"{len(todo)} to run on {backend}" + (f" x{workers}" if backend == "local" else ""),
            file=stream,
            flush=True,
        )
    for cell, rows in gen:
        for r in rows:
            r["prov_backend"] = backend
        store.write(cell["key"], rows)
        bar.update(rows[0]["status"])
    bar.finish(f"; results in {store.dir}")
    return {"total": len(cells), "run": len(todo), "counts": dict(bar.counts), "store": store.dir}
