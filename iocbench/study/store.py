"""Results store: one small parquet file per finished cell, crash-safe.

Layout: ``ROOT/<study>/cells/<key>.parquet`` (ROOT default ``results/runs``, git-ignored; override
with ``IOCBENCH_RESULTS`` or the CLI's ``--results``) plus an optional ``ROOT/<study>/table.parquet``
made by :meth:`Store.compact`. A cell file is written to a hidden temp name, fsync'ed and
``os.replace``'d, so a crash at any moment leaves every finished cell intact and no half-written file
visible (temp files are ignored and removed by ``compact``). Rewriting a cell (``--retry-failed``,
``--force``) replaces its file; a cell file wins over the compacted table.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

from iocbench.study.cell import TIMING_COLUMNS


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


def default_root() -> Path:
    return Path(os.environ.get("IOCBENCH_RESULTS", "results/runs"))


class Store:
    def __init__(self, study: str, root: str | Path | None = None):
        self.study = study
        self.dir = Path(root if root is not None else default_root()) / study
        self.cells_dir = self.dir / "cells"
        self.table_path = self.dir / "table.parquet"

    def cell_path(self, key: str) -> Path:
        return self.cells_dir / f"{key}.parquet"

    def write(self, key: str, rows: list[dict]) -> Path:
        """Atomically store the rows of the cell ``key``."""
        self.cells_dir.mkdir(parents=True, exist_ok=True)
        path = self.cell_path(key)
        tmp = self.cells_dir / f".{key}.{os.getpid()}.tmp"
        pd.DataFrame(rows).to_parquet(tmp, index=False)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(self.cells_dir)
        return path

    def cell_files(self) -> list[Path]:
        return sorted(self.cells_dir.glob("*.parquet")) if self.cells_dir.is_dir() else []

    def statuses(self) -> dict[str, str]:
        """key -> status of every stored cell."""
        out = {}
        if self.table_path.is_file():
            t = pq.read_table(self.table_path, columns=["key", "status"]).to_pandas()
            out.update(zip(t["key"], t["status"]))
        for p in self.cell_files():
            t = pq.read_table(p, columns=["status"]).to_pandas()
            out[p.stem] = t["status"].iloc[0]
        return out

    def load(self) -> pd.DataFrame:
        """All stored rows (cell files over the compacted table) as one DataFrame."""
        parts = [pd.read_parquet(p) for p in self.cell_files()]
        loose = {p.stem for p in self.cell_files()}
        if self.table_path.is_file():
            table = pd.read_parquet(self.table_path)
            parts.insert(0, table[~table["key"].isin(loose)])
        parts = [p for p in parts if len(p)]
        if not parts:
            return pd.DataFrame(columns=["key", "cell_id", "row", "status"])
        return pd.concat(parts, ignore_index=True)

    def compact(self) -> Path:
        """Merge every cell file into ``table.parquet`` (atomic), then remove the merged cell files."""
        files = self.cell_files()
        df = self.load()
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / f".table.{os.getpid()}.tmp"
        df.to_parquet(tmp, index=False)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, self.table_path)
        for p in files:
            p.unlink()
        for p in self.cells_dir.glob(".*.tmp") if self.cells_dir.is_dir() else []:
            p.unlink()
        return self.table_path


def study_results(study, root=None, all_rows: bool = False) -> pd.DataFrame:
    """The stored rows of the cells of ``study`` (a :class:`~iocbench.study.spec.Study`), in the
    study's cell order with a ``cell`` column (its index). ``all_rows`` keeps rows of cells that are no
    longer in the study or whose code changed (stale keys) too, after the current ones."""
    df = Store(study.name, root).load()
    order = {c["key"]: i for i, c in enumerate(study.cells())}
    df = df.assign(cell=df["key"].map(order))
    if not all_rows:
        df = df[df["cell"].notna()]
    df = df.sort_values(["cell", "row"], na_position="last", kind="stable").reset_index(drop=True)
    df["cell"] = df["cell"].astype("Int64")
    return df


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` without timings and provenance columns (what must agree across backends and runs)."""
    drop = [c for c in df.columns if c in TIMING_COLUMNS or c.startswith("prov_")]
    return df.drop(columns=drop).reset_index(drop=True)
