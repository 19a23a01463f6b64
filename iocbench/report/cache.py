"""Incremental report builds: a figure or table is recomputed only when its input rows or its code changed.

An entry is keyed by the SHA-256 of: every study's result rows (content, not file times), the item's
name, the source of the report package (figures, styles, statistics, templates), of a user's file
defining a figure by path, and the matplotlib version (the registry tables: of the package and plugin
sources). A figure's entry holds its SVG and PNG files and a manifest (stems, caption); a table's its
JSON, under ``<cache dir>/report-build/<key>/``. ``<cache dir>`` is the source scans' one
(``$IOCBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/iocbench``, else ``~/.cache/iocbench``); an empty
``IOCBENCH_CACHE_DIR`` turns caching off. Changed content has another key, so an entry never goes
stale; the manifest is written last and atomically, so a half-written entry is never used. Entries
not used for :data:`MAX_AGE_DAYS` are removed.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from functools import cache
from pathlib import Path

import pandas as pd

from iocbench.atomic import atomic_path, write_text_atomic
from iocbench.core.slug import inside, slug

NAMESPACE = "report-build"
MANIFEST = "figures.json"
VALUE = "value.json"
MAX_AGE_DAYS = 30


def frame_digest(df: pd.DataFrame | None) -> str:
    """SHA-256 of a DataFrame's columns and values (row order included); list/dict cells by their text."""
    h = hashlib.sha256()
    if df is None or df.empty:
        return h.hexdigest()
    for col in df.columns:
        h.update(str(col).encode())
        s = df[col]
        try:
            values = pd.util.hash_pandas_object(s, index=False).to_numpy()
        except TypeError:  # unhashable cells (lists, dicts)
            values = pd.util.hash_pandas_object(s.astype(str), index=False).to_numpy()
        h.update(values.tobytes())
    return h.hexdigest()


def frames_digest(frames: dict) -> str:
    """SHA-256 over every study's rows, by role."""
    h = hashlib.sha256()
    for role in sorted(frames):
        h.update(role.encode() + b"\0" + frame_digest(frames[role]).encode())
    return h.hexdigest()


@cache
def package_source_digest() -> str:
    """SHA-256 of every Python file and template of iocbench.report (what draws and styles figures)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.suffix in (".py", ".j2", ".css") and "__pycache__" not in path.parts:
            h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


@cache
def plugins_digest() -> str:
    """SHA-256 of the iocbench package's and the plugin folders' Python files and of the installed
    plugin entry points: what the registered methods and systems tables show."""
    import iocbench
    import iocbench.methods
    import iocbench.systems
    from iocbench import plugins

    h = hashlib.sha256()
    roots = [*iocbench.__path__, *iocbench.methods.__path__, *iocbench.systems.__path__]
    for root in sorted(dict.fromkeys(str(Path(r).resolve()) for r in roots)):
        for path in sorted(Path(root).rglob("*.py")):
            if "__pycache__" not in path.parts:
                h.update(path.as_posix().encode() + b"\0" + path.read_bytes())
    for kind in ("method", "system"):
        h.update(repr(sorted(plugins.index(kind).items())).encode())
    return h.hexdigest()


def spec_digest(spec: str) -> str:
    """SHA-256 of what draws a figure or decides a claim named ``spec``: the report package, the
    matplotlib version and, for ``path/to/file.py:function``, that file's bytes (``spec`` may join
    several names with ';')."""
    from importlib.metadata import version

    h = hashlib.sha256(package_source_digest().encode() + version("matplotlib").encode() + spec.encode())
    for one in spec.split(";"):  # several specs joined by ';' (a section's claims)
        where = one.rpartition(":")[0] if ":" in one else ""
        if where.endswith(".py"):
            try:
                h.update(Path(where).expanduser().read_bytes())
            except OSError:
                h.update(b"missing")
    return h.hexdigest()


def cache_root() -> Path | None:
    from iocbench.plugins.scancache import cache_dir

    d = cache_dir()
    return None if d is None else d / NAMESPACE


def _file_stem(stem: str, suffix: str) -> str:
    """The file stem of a figure (``stem``, ``stem_suffix`` for a panel): a slug, so that no name a study
    or a figure plugin chose writes outside the figure folder (:mod:`iocbench.core.slug`)."""
    return slug(f"{stem}_{suffix}" if suffix else stem)


class ReportCache:
    """Figures and computed tables of one build, reused across builds when their inputs are unchanged.

    ``figure(stem, spec, rows, ctx, figdir)``: (caption, [(stem suffix, PNG path in ``figdir``)]) of the
    figure ``spec`` draws from ``rows``; ``value(name, compute)``: ``compute()`` (a JSON value) or its
    stored result. ``hits`` / ``misses`` count what happened. On a hit nothing is imported or drawn."""

    def __init__(self, frames: dict, directory=None, enabled: bool = True):
        self.dir = (Path(directory) if directory is not None else cache_root()) if enabled else None
        self.frames_key = frames_digest(frames)
        self.hits = self.misses = 0

    def key(self, name: str, spec: str) -> str:
        return hashlib.sha256(f"{self.frames_key}\0{name}\0{spec_digest(spec)}".encode()).hexdigest()[:32]

    def holds(self, stem: str, spec: str) -> bool:
        """Whether :meth:`figure` would find the figure stored (a complete entry)."""
        return self.dir is not None and (self.dir / self.key(stem, spec) / MANIFEST).is_file()

    def figure(self, stem: str, spec: str, rows, ctx, figdir: Path) -> tuple[str, list[tuple[str, Path]]]:
        from iocbench.report.registry import get_figure

        figdir = Path(figdir)
        entry = self.dir / self.key(stem, spec) if self.dir is not None else None
        if entry is not None and (entry / MANIFEST).is_file():
            try:
                meta = json.loads((entry / MANIFEST).read_text(encoding="utf-8"))
                out = [(s, self._copy(entry, _file_stem(stem, s), figdir)) for s in meta["suffixes"]]
                (entry / MANIFEST).touch()
                self.hits += 1
                return meta["caption"], out
            except (OSError, ValueError, TypeError, KeyError):
                pass  # unreadable entry: draw again
        from iocbench.report import figures as F

        self.misses += 1
        fig_entry = get_figure(spec)
        drawn = fig_entry.fn(rows, ctx)
        items = list(drawn.items()) if isinstance(drawn, dict) else [("", drawn)]
        from matplotlib.figure import Figure

        wrong = [type(fig).__name__ for _, fig in items if not isinstance(fig, Figure)]
        if wrong:
            raise TypeError(
                f"figure {spec!r} returned {wrong[0]}; a figure function returns a matplotlib Figure or a dict "
                "{suffix: Figure}"
            )
        out = []
        for suffix, fig in items:
            out.append((suffix, F.save(fig, inside(figdir, _file_stem(stem, suffix)))[1]))
        if entry is not None:
            try:
                entry.mkdir(parents=True, exist_ok=True)
                for _, png in out:
                    for path in (png.with_suffix(".svg"), png):
                        with atomic_path(entry / path.name) as tmp:  # another build may be reading it
                            shutil.copyfile(path, tmp)
                meta = {"suffixes": [s for s, _ in out], "caption": fig_entry.caption}
                write_text_atomic(entry / MANIFEST, json.dumps(meta))
            except OSError:
                pass  # best effort: a read-only cache only costs the speed
            self.prune()
        return fig_entry.caption, out

    def value(self, name: str, compute, spec: str = ""):
        """``compute()`` (JSON-able), or what it returned for the same rows and code before."""
        entry = self.dir / self.key(name, spec) if self.dir is not None else None
        if entry is not None and (entry / VALUE).is_file():
            try:
                got = json.loads((entry / VALUE).read_text(encoding="utf-8"))
                (entry / VALUE).touch()
                self.hits += 1
                return got
            except (OSError, ValueError):
                pass
        self.misses += 1
        got = compute()
        if entry is not None:
            try:
                entry.mkdir(parents=True, exist_ok=True)
                write_text_atomic(entry / VALUE, json.dumps(got))
            except (OSError, TypeError, ValueError):
                pass
        return got

    @staticmethod
    def _copy(entry: Path, stem: str, figdir: Path) -> Path:
        figdir.mkdir(parents=True, exist_ok=True)
        for ext in (".svg", ".png"):
            shutil.copyfile(entry / f"{stem}{ext}", inside(figdir, f"{stem}{ext}"))
        return figdir / f"{stem}.png"

    def prune(self) -> None:
        """Remove entries not used for MAX_AGE_DAYS (best effort)."""
        if self.dir is None or not self.dir.is_dir():
            return
        cutoff = time.time() - MAX_AGE_DAYS * 86400
        for entry in self.dir.iterdir():
            try:
                used = max(p.stat().st_mtime for p in entry.iterdir() if p.name in (MANIFEST, VALUE))
            except (OSError, ValueError):
                continue
            if used < cutoff:
                shutil.rmtree(entry, ignore_errors=True)
