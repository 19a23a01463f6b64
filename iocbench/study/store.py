"""Results store: one small parquet file per finished cell, crash-safe.

Layout: ``ROOT/<study>/cells/<key>.parquet`` (ROOT default ``results/runs``, git-ignored; override
with ``IOCBENCH_RESULTS`` or the CLI's ``--results``) plus an optional ``ROOT/<study>/table.parquet``
made by :meth:`Store.compact`. A cell file is written to a hidden temp name, fsync'ed and
``os.replace``'d, so a crash at any moment leaves every finished cell intact and no half-written file
visible (temp files are ignored and removed by ``compact``). Rewriting a cell (``--retry-failed``,
``--force``) replaces its file; a cell file wins over the compacted table.

Concurrent runners on one store share the work: a runner computes a cell only while it holds the
cell's lock (``fcntl.flock`` on ``cells/.<key>.lock``, released by the kernel when its process dies,
so a killed runner leaves no stale claim), and only if the cell's stored file is still the one it
planned with (:meth:`Store.stamp`); a cell another runner is computing or has stored meanwhile is
left to it. Runners hold the store's lock (``ROOT/<study>/.store.lock``) shared from planning to
their last stored cell of that study, compaction holds it exclusively, so compaction never runs
beside a run (it is refused with :class:`StoreBusy` while one is going; a run waits for a compaction
to end) and no stored result is lost between compaction's read and its removal of the merged cell files.

A file that cannot be read (truncated, not parquet) is moved aside to ``ROOT/<study>/unreadable/``
with a warning naming it, holding the cell's lock (the compacted table: holding the store's lock), and
left out: the other rows are shown and the next ``run`` recomputes the missing cells.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import ModuleType

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from iocbench.atomic import atomic_path

#: threads reading a store's cell files (each read is ~5 ms of pyarrow, mostly outside the GIL)
READ_THREADS = 4

fcntl: ModuleType | None
try:
    import fcntl
except ImportError:  # not POSIX: no cross-process locks (one runner per store)
    fcntl = None


def _fsync_dir(path: Path) -> None:
    """Make a rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class StoreBusy(ValueError):
    """The store's lock is held by another process (a run while compacting); the message names the store."""


def _mkdir(path: Path) -> None:
    """``path.mkdir(parents=True, exist_ok=True)``; a dangling symlink on the way (results kept on a disk
    that is not mounted) is a ValueError naming the link and its target instead of "File exists"."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        for part in (path, *path.parents):
            if part.is_symlink() and not part.exists():
                raise ValueError(
                    f"{part}: a symlink to {os.readlink(part)!r}, which does not exist; create it or remove the link"
                ) from None
        raise


def _unreadable_reason(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": ")


def default_root() -> Path:
    return Path(os.environ.get("IOCBENCH_RESULTS", "results/runs"))


class Store:
    def __init__(self, study: str, root: str | Path | None = None):
        self.study = study
        self.dir = Path(root if root is not None else default_root()) / study
        self.cells_dir = self.dir / "cells"
        self.table_path = self.dir / "table.parquet"
        self.lock_path = self.dir / ".store.lock"
        self.aside_dir = self.dir / "unreadable"
        self._exclusive = False  # this object holds the store's lock exclusively (compacting)

    def cell_path(self, key: str) -> Path:
        return self.cells_dir / f"{key}.parquet"

    def write(self, key: str, rows: list[dict]) -> Path:
        """Atomically store the rows of the cell ``key`` (on failure, e.g. a full disk, nothing is left)."""
        _mkdir(self.cells_dir)
        path = self.cell_path(key)
        _write_parquet(pd.DataFrame(rows), path)
        _fsync_dir(self.cells_dir)
        return path

    def stamp(self, key: str):
        """Identity of the stored cell file (None when absent): changes whenever it is rewritten."""
        try:
            st = self.cell_path(key).stat()
        except OSError:
            return None
        return (st.st_ino, st.st_mtime_ns, st.st_size)

    def lock(self, key: str):
        """A :class:`CellLock` held on ``key``, or None when another process holds it."""
        _mkdir(self.cells_dir)
        return CellLock.acquire(self.cells_dir / f".{key}.lock")

    def cell_files(self) -> list[Path]:
        return sorted(self.cells_dir.glob("*.parquet")) if self.cells_dir.is_dir() else []

    def store_lock(self, exclusive: bool, wait: bool = True):
        """The store's lock (a :class:`StoreLock`; shared for a run, exclusive for compaction), or None
        when ``wait`` is False and another process holds it in the other mode."""
        _mkdir(self.dir)
        return StoreLock.acquire(self.lock_path, exclusive, wait)

    def _read(self, path: Path, columns=None) -> pd.DataFrame | None:
        """The rows of a stored file, or None when it is gone or unreadable (then moved aside)."""
        table = self._read_table(path, columns)
        return None if table is None else table.to_pandas()

    def _read_table(self, path: Path, columns=None) -> pa.Table | None:
        """:meth:`_read` as an Arrow table."""
        try:
            return pq.read_table(path, columns=columns)
        except FileNotFoundError:
            return None
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a damaged file
            self._set_aside(path, exc, columns)
            return None

    def _set_aside(self, path: Path, exc: BaseException, columns) -> None:
        """Move the unreadable ``path`` to :attr:`aside_dir` with a warning, holding its lock (a cell
        file: the cell's, so a runner's rewrite is never moved; the table: the store's), after one
        more read under that lock."""
        is_table = path == self.table_path
        if is_table:
            lock = None if self._exclusive else self.store_lock(exclusive=True, wait=False)
            held = self._exclusive or lock is not None
        else:
            lock = self.lock(path.stem)
            held = lock is not None
        try:
            if not held:
                warnings.warn(
                    f"{path}: unreadable ({_unreadable_reason(exc)}); left out (a run holds it)", stacklevel=3
                )
                return
            try:
                pq.read_table(path, columns=columns)
                return  # rewritten meanwhile: readable now (the caller leaves it out of this one read)
            except FileNotFoundError:
                return
            except Exception as again:  # noqa: BLE001
                exc = again
            self.aside_dir.mkdir(parents=True, exist_ok=True)
            dest = self.aside_dir / f"{path.name}.{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}"
            os.replace(path, dest)
            what = "the compacted table; its cells are" if is_table else "the cell is"
            warnings.warn(
                f"{path}: unreadable stored result ({_unreadable_reason(exc)}); moved to {dest}; "
                f"{what} recomputed by the next `iocbench run`",
                stacklevel=3,
            )
        finally:
            if lock is not None:
                lock.release()

    def statuses(self) -> dict[str, str]:
        """key -> status of every stored (readable) cell."""
        out: dict[str, str] = {}
        if self.table_path.is_file():
            t = self._read(self.table_path, ["key", "status"])
            if t is not None:
                out.update(zip(t["key"], t["status"]))
        for p in self.cell_files():
            t = self._read(p, ["status"])
            if t is not None and len(t):
                out[p.stem] = t["status"].iloc[0]
        return out

    def load(self) -> pd.DataFrame:
        """All stored rows (cell files over the compacted table) as one DataFrame (text as Python strings:
        :func:`fast_frame`); unreadable files are moved aside (a warning names each) and their cells left out."""
        files = self.cell_files()
        with ThreadPoolExecutor(min(READ_THREADS, max(len(files), 1))) as pool:  # parquet reads release the GIL
            read = dict(zip((p.stem for p in files), pool.map(self._read_table, files)))
        parts = [t for t in read.values() if t is not None]
        loose = {k for k, t in read.items() if t is not None}
        if self.table_path.is_file():
            table = self._read_table(self.table_path)
            if table is not None:
                keep = [k not in loose for k in table.column("key").to_pylist()]  # a cell file wins
                parts.insert(0, table.filter(pa.array(keep, pa.bool_())))
        parts = [p for p in parts if p.num_rows]
        if not parts:
            return pd.DataFrame(columns=["key", "cell_id", "row", "status"])
        return fast_frame(concat_frames(parts))

    def compact(self) -> Path:
        """Merge every cell file into ``table.parquet`` (atomic), then remove the merged cell files;
        holds the store's lock exclusively (StoreBusy, naming the store, while a run holds it)."""
        lock = self.store_lock(exclusive=True, wait=False)
        if lock is None:
            raise StoreBusy(
                f"{self.dir}: a run is using this store (it holds {self.lock_path.name}); compact it after the run"
            )
        self._exclusive = True
        try:
            files = self.cell_files()
            df = uniform_columns(self.load())
            _write_parquet(df, self.table_path)
            _fsync_dir(self.dir)
            for p in files:
                with contextlib.suppress(FileNotFoundError):  # moved aside by load()
                    p.unlink()
            for p in self.cells_dir.glob(".*.tmp") if self.cells_dir.is_dir() else []:
                p.unlink()
            for p in self.cells_dir.glob(".*.lock") if self.cells_dir.is_dir() else []:
                cell = CellLock.acquire(p)  # only locks no runner holds
                if cell is not None:
                    cell.release()
        finally:
            self._exclusive = False
            lock.release()
        return self.table_path


def concat_frames(tables: list[pa.Table]) -> pd.DataFrame:
    """The rows of ``tables`` as one DataFrame, as ``pd.concat`` of their frames gives it (columns in
    order of appearance, missing values NaN), but joined in Arrow and converted once: one conversion
    per file cost ~6 ms (190 cell files of a quick reproduction: 1.7 s with the concat, 0.1 s this way).
    A column whose type differs between files (a parameter that is "select" in one cell and 1 in
    another) cannot be joined in Arrow: those columns alone go through pandas (object, values kept)."""
    try:
        return _missing_as_nan(pa.concat_tables(tables, promote_options="permissive").to_pandas(), tables)
    except (pa.ArrowTypeError, pa.ArrowInvalid):
        pass
    order = list(dict.fromkeys(n for t in tables for n in t.column_names))
    kinds: dict[str, set] = {}
    for t in tables:
        for f in t.schema:
            if not pa.types.is_null(f.type):
                kinds.setdefault(f.name, set()).add(f.type)
    mixed = [n for n in order if len(kinds.get(n, ())) > 1]
    rest = pa.concat_tables([t.drop_columns([n for n in mixed if n in t.column_names]) for t in tables],
                            promote_options="permissive").to_pandas()  # fmt: skip
    side = pd.concat(
        [t.select([n for n in mixed if n in t.column_names]).to_pandas().set_axis(range(t.num_rows)) for t in tables],
        ignore_index=True,
    ).reindex(columns=mixed)
    return _missing_as_nan(pd.concat([rest, side], axis=1)[order], tables)


def _missing_as_nan(df: pd.DataFrame, tables: list[pa.Table]) -> pd.DataFrame:
    """``df`` (the rows of ``tables`` in order) with NaN, as pandas fills them, in the rows of an object
    column (e.g. a flag with missing values) that come from a table without that column (Arrow gives None)."""
    starts = np.cumsum([0] + [t.num_rows for t in tables])
    for j, col in enumerate(df.columns):
        if not pd.api.types.is_object_dtype(df.dtypes.iloc[j]):
            continue
        rows = [np.arange(starts[i], starts[i + 1]) for i, t in enumerate(tables) if col not in t.column_names]
        if rows:
            df.iloc[np.concatenate(rows), j] = np.nan
    return df


#: ``infer_dtype`` results of a column whose values all have one type (or none): nothing to convert
_ONE_TYPE = frozenset({"string", "empty", "floating", "integer", "boolean", "bytes"})


def parquet_safe(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with every text column that mixes strings and other values (a method parameter that is
    "select" in one cell and 1 in another, ``param_stride``) as text: one parquet column has one type.
    Cells are stored one per file, so only tables of several cells need it."""
    out = df
    for col in [c for c in df.columns if df[c].dtype.kind == "O"]:
        # pandas' type inference (C) clears the common columns: all text, all numbers, all missing
        if pd.api.types.infer_dtype(df[col], skipna=True) in _ONE_TYPE:
            continue
        vals = df[col].dropna()
        if vals.map(type).nunique() > 1 and vals.map(lambda v: isinstance(v, str)).any():
            out = out if out is not df else df.copy()
            out[col] = df[col].map(lambda v: v if v is None or isinstance(v, str) or v != v else str(v))
    return out


def _write_parquet(df: pd.DataFrame, path: Path) -> None:
    with atomic_path(path) as tmp:
        parquet_safe(df).to_parquet(tmp, index=False)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())


def uniform_columns(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with every object column holding several Python types (a grid axis mixing strings and
    numbers, e.g. ``param_x = [1, "auto"]``) as text, so that it can be stored as one parquet column.
    Strings stay as they are, other values become their JSON text."""
    out = df.copy()
    for col in out.columns:
        if out[col].dtype != object:
            continue
        kinds = {type(v) for v in out[col] if v is not None and not (isinstance(v, float) and v != v)}
        if len(kinds) > 1:
            out[col] = [
                v if v is None or isinstance(v, str) else json.dumps(v.item() if hasattr(v, "item") else v)
                for v in out[col]
            ]
    return out


class CellLock:
    """An exclusive ``flock`` on a cell's lock file; the kernel drops it if the process dies."""

    def __init__(self, path: Path, fd: int):
        self.path = path
        self.fd: int | None = fd  # None once released

    @classmethod
    def acquire(cls, path: Path):
        """The lock, or None when another process holds it. The lock file may be removed by its holder
        on release, so a lock on a file no longer at ``path`` is dropped and taken again."""
        for _ in range(100):
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    os.close(fd)
                    return None
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except OSError:
                same = False
            if not same:  # removed (and maybe recreated) between our open and our lock
                os.close(fd)
                continue
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
            return cls(path, fd)
        return None

    def release(self) -> None:
        """Remove the lock file (while still holding it: a waiting runner rechecks the stored stamp) and
        unlock."""
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(self.fd)
        self.fd = None


class StoreLock:
    """A ``flock`` on the store's lock file, shared (runners) or exclusive (compaction); the kernel
    drops it when the process dies. The file is never removed."""

    def __init__(self, fd: int):
        self.fd: int | None = fd  # None once released

    @classmethod
    def acquire(cls, path: Path, exclusive: bool, wait: bool = True):
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        if fcntl is not None:
            mode = (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | (0 if wait else fcntl.LOCK_NB)
            try:
                fcntl.flock(fd, mode)
            except OSError:
                os.close(fd)
                return None
        return cls(fd)

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def study_results(study, root=None, all_rows: bool = False) -> pd.DataFrame:
    """The stored rows of the cells of ``study`` (a :class:`~iocbench.study.spec.Study`), in the
    study's cell order with a ``cell`` column (its index). ``all_rows`` keeps rows of cells that are no
    longer in the study or whose code changed (stale keys) too, after the current ones."""
    df = Store(study.name, root).load()
    order = {c.key: i for i, c in enumerate(study.cells())}
    df = df.assign(cell=df["key"].map(order))
    if not all_rows:
        df = df[df["cell"].notna()]
    df = df.sort_values(["cell", "row"], na_position="last", kind="stable").reset_index(drop=True)
    df["cell"] = df["cell"].astype("Int64")
    return fast_frame(df)


def fast_frame(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with its text columns as Python objects (pandas' Arrow-backed strings, as parquet gives
    them) and its columns consolidated into one block per type: the same values, but every row
    selection copies a few numpy blocks instead of one Arrow array per column (measured on a
    reproduction's 42-row, 133-column comparison study: 5.3 ms -> 0.4 ms per boolean selection; a
    report makes thousands)."""
    text = {c: object for c, t in df.dtypes.items() if isinstance(t, pd.StringDtype)}
    return (df.astype(text) if text else df).copy()


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` without timings and provenance columns (what must agree across backends and runs)."""
    from iocbench.scoring.columns import TIMING_COLUMNS

    drop = [c for c in df.columns if c in TIMING_COLUMNS or c.startswith("prov_")]
    return df.drop(columns=drop).reset_index(drop=True)
