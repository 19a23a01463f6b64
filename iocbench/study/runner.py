"""Run a study: plan (resume), execute on a backend, store every finished cell at once.

Resume rule: a cell is run when its content key has no stored result; a stored ``failed`` or
``timeout`` result is rerun only with ``retry_failed``; ``force`` reruns everything. ``ok`` and
``skipped`` (a deterministic outcome of ``method.skip``) are final for that key. A failure is never
stored as ``ok``.

Several runners may work on one store at once: a cell is handed to the backend only once this runner
holds its lock and its stored file is unchanged since planning (:meth:`Store.lock`), so every cell is
computed once; cells another runner has taken are counted as ``elsewhere``.
"""

from __future__ import annotations

import os
import re
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TextIO

from iocbench.core import limits
from iocbench.core.plaintext import printable
from iocbench.study import backends
from iocbench.study.cellspec import Cell, RunOptions
from iocbench.study.progress import Progress
from iocbench.study.store import Store, StoreLock

if TYPE_CHECKING:
    from iocbench.study.spec import Study

FINAL = ("ok", "skipped", "not applicable")


def plan(
    study: Study, store: Store, retry_failed: bool = False, force: bool = False
) -> tuple[list[Cell], list[Cell], dict[str, str]]:
    """(all cells, cells to run, {key: stored status})."""
    cells, todo, stored, _ = plan_stamped(study, store, retry_failed, force)
    return cells, todo, stored


def plan_stamped(
    study: Study, store: Store, retry_failed: bool = False, force: bool = False
) -> tuple[list[Cell], list[Cell], dict[str, str], dict[str, Any]]:
    """:func:`plan` plus the stamp of every cell to run, taken *before* the statuses are read: a cell
    another runner stores after that moment has a different stamp when this runner claims it."""
    cells = study.cells()
    stamps = {c.key: store.stamp(c.key) for c in cells}
    stored = store.statuses()
    todo = []
    for c in cells:
        st = stored.get(c.key)
        if force or st is None or (retry_failed and st not in FINAL):
            todo.append(c)
    return cells, todo, stored, {c.key: stamps[c.key] for c in todo}


def choose_backend(workers: int | None, scheduler: str | None) -> tuple[str, int]:
    if scheduler and workers is not None:
        raise ValueError("give either --workers or --scheduler, not both")
    if scheduler:
        if not re.fullmatch(r"[a-z][a-z0-9+.-]*://\S+:\d{1,5}/?", scheduler):
            raise ValueError(
                f"--scheduler {printable(scheduler, 200)!r}: not a Dask scheduler address; expected "
                "tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786)"
            )
        return "dask", 0
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 0:
        raise ValueError(f"--workers {workers}: must be >= 0 (0 = serial)")
    if workers > limits.MAX_WORKERS:
        raise ValueError(f"--workers {workers}: exceeds the limit {limits.MAX_WORKERS}")
    return ("serial" if workers == 0 else "local"), workers


def run_study(study: Study, options: RunOptions | None = None, stream: TextIO | None = None) -> dict[str, Any]:
    """Run the cells of ``study`` that need it (``options``: :class:`RunOptions`, default: one process
    per core, resuming); returns {"total", "run", "counts", "store"}. Holds the store's lock shared from
    planning to the last stored cell (a compaction waits; one in progress is waited for)."""
    return run_studies([study], options, stream)[0]


def run_studies(studies: list[Study], options: RunOptions | None = None, stream: TextIO | None = None) -> list[dict]:
    """Run several studies as one stream of cells on one backend (each study's cells in its order, the
    studies one after the other): a worker that finishes a study's last cell starts the next study's
    first while the others still run, so no study leaves workers idle at its end. Returns one
    :func:`run_study` summary per study, in order. Each store's lock is held shared from planning until
    the study's last cell is stored (then a compaction of that study can run while the others go on)."""
    options = options or RunOptions()
    workers, scheduler, cell_timeout = options.workers, options.scheduler, options.cell_timeout
    stream = stream if stream is not None else sys.stderr
    if cell_timeout is not None:
        why = limits.check_real(cell_timeout, 0, limits.MAX_TIMEOUT, lo_open=True)
        if why:
            raise ValueError(f"--cell-timeout {cell_timeout!r}: {why} [s]")
    backend, workers = choose_backend(workers, scheduler)
    stores = [Store(study.name, options.root) for study in studies]
    with ExitStack() as stack:
        locks = [stack.enter_context(store.store_lock(exclusive=False)) for store in stores]
        return _run(list(zip(studies, stores, locks)), backend, workers, options, stream)


@dataclass(eq=False)
class _Plan:
    """One study of a run: its store and the store's shared lock, its cells, the ones to run with their
    stamps, its progress."""

    study: Study
    store: Store
    store_lock: StoreLock
    cells: list[Cell]
    todo: list[Cell]
    stamps: dict
    bar: Progress

    @property
    def left(self) -> int:
        """Cells of ``todo`` not yet accounted for (stored, or taken by another runner)."""
        return len(self.todo) - self.bar.done


def _run(pairs, backend: str, workers: int, options: RunOptions, stream) -> list[dict]:
    progress, single = options.progress, len(pairs) == 1
    plans = []
    for study, store, store_lock in pairs:
        cells, todo, _, stamps = plan_stamped(study, store, options.retry_failed, options.force)
        # one study: its own live bar; several: one bar for the run, a summary line per study
        bar = Progress(len(todo), f"{study.name} ({backend})", stream, enabled=progress and single)
        plans.append(_Plan(study, store, store_lock, cells, todo, stamps, bar))
    if backend == "serial" and options.cell_timeout is not None and progress:
        print(
            "warning: --workers 0 runs cells in this process; --cell-timeout cannot be enforced "
            "and a crashing cell stops the run",
            file=stream,
        )
    n_todo = sum(len(p.todo) for p in plans)
    label = f"{len(plans)} studies ({backend})"
    overall = plans[0].bar if single else Progress(n_todo, label, stream, enabled=progress)
    held: dict = {}  # id(cell) -> (plan, its lock)
    claimed = _claim_all(plans, held, overall, single)
    n = min(workers, max(n_todo, 1))
    # --cell-timeout, else the studies' own limit (iocbench.study.spec.DEFAULT_CELL_TIMEOUT by default)
    timeout = options.cell_timeout
    if timeout is None:
        timeout = max(p.study.cell_timeout for p in plans)
    if backend == "serial":
        gen = backends.serial(claimed)
    elif backend == "local":
        gen = backends.local(claimed, n, timeout)
    else:
        assert options.scheduler is not None  # choose_backend picks dask only with a scheduler
        gen = backends.dask(claimed, options.scheduler, timeout)
    if progress:
        for p in plans:
            print(
                f"{p.study.name}: {len(p.cells)} cells, {len(p.cells) - len(p.todo)} already stored, "
                f"{len(p.todo)} to run on {backend}" + (f" x{workers}" if backend == "local" else ""),
                file=stream,
                flush=True,
            )
    for p in plans:
        if not p.left:
            _study_done(p, overall, single)
    try:
        for cell, rows in gen:
            plan, _ = held[id(cell)]  # popped once stored: a failed write leaves it to the release below
            for r in rows:
                r["prov_backend"] = backend
            try:
                plan.store.write(cell.key, rows)
            except OSError as exc:  # a full disk: name the cell file
                if exc.filename is None and exc.errno is not None:
                    raise OSError(exc.errno, exc.strerror, str(plan.store.cell_path(cell.key))) from None
                raise
            held.pop(id(cell))[1].release()
            _account(plan, rows[0]["status"], overall, single)
    finally:
        gen.close()  # kills the workers of an interrupted run
        for _, lock in held.values():
            lock.release()
    if single:
        plans[0].bar.finish(f"; results in {plans[0].store.dir}")
    else:
        overall.finish()
    return [
        {"total": len(p.cells), "run": len(p.todo), "counts": dict(p.bar.counts), "store": p.store.dir} for p in plans
    ]


def _account(plan: _Plan, status: str, overall: Progress, single: bool) -> None:
    """Count one cell of ``plan`` as ``status`` (its bar and, with several studies, the run's)."""
    plan.bar.update(status)
    if not single:
        overall.update(status)
    if not plan.left:
        _study_done(plan, overall, single)


def _study_done(plan: _Plan, overall: Progress, single: bool) -> None:
    """Every cell of ``plan`` is accounted for: its store's lock is released (this run writes there no
    more) and, in a several-study run, its summary line is printed above the run's bar."""
    plan.store_lock.release()
    if not single:
        plan.bar.finish()
        overall.note(plan.bar.summary() + f"; results in {plan.store.dir}")


def _claim_all(plans: list[_Plan], held: dict, overall: Progress, single: bool):
    """The cells of every plan, in order, that this runner gets to compute (:func:`_claim`)."""
    for plan in plans:
        started = False
        for cell, lock in _claim(plan.todo, plan.store, plan.stamps):
            if lock is None:  # another runner is computing it or has stored it
                _account(plan, "elsewhere", overall, single)
                continue
            if not started:  # the study's time counts from its first cell
                plan.bar.t0, started = time.monotonic(), True
            held[id(cell)] = (plan, lock)
            yield cell


def _claim(todo, store: Store, stamps: dict):
    """(cell, lock) for every cell of ``todo`` in turn, claimed lazily (when a worker is free): the lock
    is None when another runner is computing the cell or has stored it since planning."""
    for cell in todo:
        key = cell.key
        lock = store.lock(key)
        if lock is None:  # another runner is computing it
            yield cell, None
            continue
        if store.stamp(key) != stamps[key]:  # another runner stored it since we planned
            lock.release()
            yield cell, None
            continue
        yield cell, lock
