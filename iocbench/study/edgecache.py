"""The import statements of the project's files, remembered across processes by each file's SHA-256.

Computing the content keys of a study's cells (:mod:`iocbench.study.keys`) walks the static import
closure of every plugin (:mod:`iocbench.study.modules`), parsing each file; that cost a report, which
only reads stored results, 0.7-1.0 s of a 4 s rebuild. Within :func:`cached_edges`,
:data:`modules.statements_of` reads each file's statements (:func:`modules.parse`) from the source-scan
cache instead (:class:`iocbench.plugins.scancache.ScanCache`: its directory rules,
``IOCBENCH_CACHE_DIR``, atomic best-effort writes; an unreadable cache or a malformed entry is ignored
and parsed again).

What is cached is what the file's text says, so it cannot go stale: new content has another SHA-256.
Resolving the statements (relative imports, which names are submodules: :func:`modules.edges`) looks at
the installed files every time, so the keys are the same with the cache on or off (tested on every
shipped study's cells).
"""

from __future__ import annotations

import contextlib
import hashlib
import re
import threading
from collections.abc import Iterator
from pathlib import Path

from iocbench.plugins.scancache import ScanCache
from iocbench.study import modules
from iocbench.study.modules import Statement, parse

#: ScanCache namespace; change it when :func:`parse` changes what it returns
NAMESPACE = "import-statements-1"


#: an import statement at the start of a line (what :func:`parse` finds, give or take docstrings)
_IMPORT_LINE = re.compile(rb"^[ \t]*(?:import[ \t]|from[ \t]+[\w.]+[ \t]+import\b)", re.M)
_TOP_IMPORT_LINE = re.compile(rb"^(?:import[ \t]|from[ \t]+[\w.]+[ \t]+import\b)", re.M)


def _matches(entry: list, source: bytes) -> bool:
    """Whether ``entry`` says what ``source`` holds: every module and name it lists appears in the text,
    and it lists at least the unindented import lines and at most all import lines of the text."""
    for _kind, module, _level, names, _place in entry:
        for word in ([module] if module else []) + [n.partition(".")[0] for n in names if n != "*"]:
            if word.split(".")[-1].encode() not in source:
                return False
    top = len(_TOP_IMPORT_LINE.findall(source))  # unindented: run on import (docstrings indent theirs)
    return top <= len(entry) <= len(_IMPORT_LINE.findall(source))


def _valid(entry, source: bytes | None = None) -> bool:
    """A cached entry has the shape :func:`parse` returns and (given the ``source``) matches it
    (:func:`_matches`); anything else is scanned again, a miss and not an error."""
    if not isinstance(entry, list):
        return False
    for s in entry:
        if not (isinstance(s, list) and len(s) == 5 and s[0] in ("import", "from")):
            return False
        kind, module, level, names, place = s
        if not (module is None or isinstance(module, str)) or type(level) is not int or level < 0:
            return False
        if not (isinstance(names, list) and all(isinstance(n, str) and n for n in names)):
            return False
        if not (place is None or (type(place) is int and place >= 0)) or (kind == "import" and module is not None):
            return False
    return source is None or _matches(entry, source)


class CachedStatements:
    """A :data:`modules.statements_of` that reads each file's statements from ``cache`` (a ScanCache)."""

    def __init__(self, cache: ScanCache):
        self.cache = cache
        self._memo: dict[str, list[Statement]] = {}  # sha256 -> statements, this process

    def __call__(self, path: Path) -> list[Statement]:
        source = Path(path).read_bytes()
        sha = hashlib.sha256(source).hexdigest()
        if sha not in self._memo:
            self._memo[sha] = self.cache.get(source, lambda s: parse(s, str(path)), lambda e: _valid(e, source))
        return self._memo[sha]


_lock = threading.Lock()


@contextlib.contextmanager
def cached_edges(directory=None) -> Iterator[CachedStatements | None]:
    """Within the block, :mod:`modules` closures read each file's import statements through the cache
    (in ``directory``, default the source-scan cache's; off when that is turned off: then the closures
    parse as they always do); new entries are saved on leaving. Yields the drop-in, or None when off."""
    cache = ScanCache(NAMESPACE) if directory is None else ScanCache(NAMESPACE, directory)
    if cache.dir is None or not _lock.acquire(blocking=False):  # off, or another thread has it in place
        yield None
        return
    original = modules.statements_of
    drop_in = CachedStatements(cache)
    modules.statements_of = drop_in
    try:
        yield drop_in
    finally:
        modules.statements_of = original
        _lock.release()
        cache.save()
