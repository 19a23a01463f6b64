"""The cached import statements (iocbench.study.edgecache) give the cells the keys the uncached closure
gives: the same edges for every project file, the same keys for every shipped study's cells with the
cache off, cold, warm and damaged, new edges when a file's content changes; and reading a study's
results for a report imports neither the cell runner nor the study runner."""

import importlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import iocbench
from iocbench.plugins.scancache import FILENAME
from iocbench.study import edgecache, keys, modules
from iocbench.study.spec import load_study, shipped

ROOT = Path(iocbench.__file__).resolve().parent.parent


def project_files() -> dict[str, Path]:
    """{module name: file} of the package and its plugin folders."""
    out = {}
    for base, prefix in ((ROOT / "iocbench", "iocbench"), (ROOT / "methods", "iocbench.methods"),
                         (ROOT / "systems", "iocbench.systems"), (ROOT / "metrics", "iocbench.metrics")):  # fmt: skip
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("").parts
            if prefix == "iocbench" and rel[0] in ("methods", "systems", "metrics"):
                continue  # the plugin folders' symlinks: listed from their folders
            out[".".join([prefix, *[p for p in rel if p != "__init__"]])] = path
    return out


TRICKY = """
from __future__ import annotations
import typing
from typing import TYPE_CHECKING
from . import keys, no_such_module
from .grid import product
from .. import atomic as _a, params
from ..core import *
from iocbench.core import kkt, limits
if TYPE_CHECKING:
    import iocbench.report
    from iocbench.core import trig
else:
    import iocbench.core.lstsq
if typing.TYPE_CHECKING:
    from iocbench import api
try:
    import iocbench.core.qp
except ImportError:
    import iocbench.core.metrics
with open(__file__):
    from iocbench.study import cellspec
class K:
    import iocbench.profile
def f():
    import iocbench.core.generate
    from iocbench.study.spec import load_study
    if TYPE_CHECKING:
        import iocbench.cli
"""


#: the edges of TRICKY as module iocbench.study.tricky, computed by the closure's parser before the
#: statements could be cached (the parser is the same one now; this pins what it returned)
TRICKY_EDGES = [
    ("__future__", "full"), ("typing", "full"), ("iocbench.study.keys", "import"), ("iocbench.study", "full"),
    ("iocbench.study.grid", "full"), ("iocbench.atomic", "import"), ("iocbench.params", "import"),
    ("iocbench", "parent"), ("iocbench.core", "full"), ("iocbench.core.kkt", "import"),
    ("iocbench.core.limits", "import"), ("iocbench.core.lstsq", "import"), ("iocbench.core.qp", "import"),
    ("iocbench.study.cellspec", "import"), ("iocbench.profile", "import"), ("iocbench.core.generate", "import"),
    ("iocbench.study.spec", "full"), ("iocbench.core.metrics", "import"),
]  # fmt: skip
TRICKY_TOP = [
    ("iocbench.study.cellspec", "import"), ("iocbench.study", "full"), ("iocbench.core.qp", "import"),
    ("iocbench.core.lstsq", "import"), ("iocbench.core.kkt", "import"), ("iocbench.core.limits", "import"),
    ("iocbench.core", "full"), ("iocbench.atomic", "import"), ("iocbench.params", "import"), ("iocbench", "parent"),
    ("iocbench.study.grid", "full"), ("iocbench.study.keys", "import"), ("typing", "full"), ("__future__", "full"),
]  # fmt: skip


def _same(path: Path, name: str, is_pkg: bool, cached) -> None:
    """The edges from the cached statements (a JSON round trip) equal those parsed from the file."""
    for top_only in (False, True):
        want = list(modules.edges(modules.parse_file(path), name, is_pkg, top_only).items())
        assert list(modules.edges(cached(path), name, is_pkg, top_only).items()) == want, (name, top_only)


def test_cached_statements_give_the_parsed_edges_for_every_project_file_in_order(tmp_path):
    files = project_files()
    assert len(files) > 50
    cache = edgecache.ScanCache(edgecache.NAMESPACE, tmp_path)
    edgecache.CachedStatements(cache)(next(iter(files.values())))
    cache.save()
    cached = edgecache.CachedStatements(edgecache.ScanCache(edgecache.NAMESPACE, tmp_path))
    for name, path in files.items():
        _same(path, name, path.name == "__init__.py", cached)


def test_edges_of_type_checking_nested_relative_and_star_imports(tmp_path):
    path = tmp_path / "tricky.py"
    path.write_text(TRICKY)
    statements = modules.parse_file(path)
    assert list(modules.edges(statements, "iocbench.study.tricky", False).items()) == TRICKY_EDGES
    assert list(modules.edges(statements, "iocbench.study.tricky", False, top_only=True).items()) == TRICKY_TOP
    assert list(modules.edges(statements, "iocbench.study", True).items()) == TRICKY_EDGES
    full = dict(TRICKY_EDGES)
    assert "iocbench.report" not in full and "iocbench.core.trig" not in full and "iocbench.cli" not in full


def _all_keys() -> dict[str, list[str]]:
    modules.closure.cache_clear()
    keys.code_hashes.cache_clear()
    return {name: [c.key for c in load_study(name).cells()] for name in sorted(shipped())}


@pytest.mark.slow
def test_every_shipped_studys_keys_are_the_same_with_the_cache_off_cold_warm_and_damaged(tmp_path, monkeypatch):
    parsed = []
    real_parse = modules.parse
    monkeypatch.setattr(edgecache, "parse", lambda *a: parsed.append(a) or real_parse(*a))
    monkeypatch.setenv("IOCBENCH_CACHE_DIR", "")  # off: the closures parse as modules.py always did
    off = _all_keys()
    assert parsed == [] and sum(map(len, off.values())) > 100
    monkeypatch.setenv("IOCBENCH_CACHE_DIR", str(tmp_path))
    assert _all_keys() == off, "cold cache"
    cache_file = tmp_path / FILENAME
    entries = json.loads(cache_file.read_text())[edgecache.NAMESPACE]
    assert len(parsed) == len(entries) > 50  # each file parsed once
    parsed.clear()
    assert _all_keys() == off, "warm cache"
    assert parsed == []  # nothing parsed: every file's statements came from the cache
    cache_file.write_bytes(b'{"import-statements-1": {"trunc')  # a damaged file: ignored, rebuilt
    assert _all_keys() == off, "damaged cache file"
    assert len(parsed) == len(entries) and json.loads(cache_file.read_text())[edgecache.NAMESPACE] == entries
    parsed.clear()
    bad = {sha: [["from", "iocbench", -1, [], None]] if i % 2 else {"x": 1} for i, sha in enumerate(entries)}
    cache_file.write_text(json.dumps({edgecache.NAMESPACE: bad}))  # well-formed JSON, malformed entries
    assert _all_keys() == off, "malformed entries"
    assert len(parsed) == len(entries)
    assert modules.statements_of is modules.parse_file  # put back after each block


def test_malformed_entries_are_rejected():
    assert edgecache._valid(modules.parse(TRICKY.encode()))
    good = ["from", "iocbench.core", 0, ["kkt"], 3]
    rejected = [{}, [good[:4]], [["import", "x", 0, ["a"], None]], [["from", None, -1, [], None]]]
    rejected += [[["from", "a", 0, [""], None]], [["from", "a", 0, ["b"], "3"]], [["import", None, True, ["a"], 0]]]
    for bad in rejected:
        assert not edgecache._valid(bad), bad
    assert edgecache._valid([good])


@pytest.fixture
def package(tmp_path, monkeypatch):
    """An importable package ``edgepkg`` (a, b, c) under tmp_path; the closure's roots: ("edgepkg",)."""
    pkg = tmp_path / "edgepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("import edgepkg.b\n")
    (pkg / "b.py").write_text("X = 1\n")
    (pkg / "c.py").write_text("Y = 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    yield pkg
    for name in [m for m in sys.modules if m == "edgepkg" or m.startswith("edgepkg.")]:
        del sys.modules[name]


def test_editing_a_file_changes_the_edges_read_and_the_closure(package, tmp_path):
    cache_dir = tmp_path / "cache"

    def files():
        modules.closure.cache_clear()
        with edgecache.cached_edges(cache_dir) as drop_in:
            assert drop_in is not None
            got = {name for name, _ in modules.closure("edgepkg.a", ("edgepkg",))}
            return got, modules.edges(drop_in(package / "a.py"), "edgepkg.a", False)

    assert files() == ({"edgepkg", "edgepkg.a", "edgepkg.b"}, {"edgepkg.b": "import"})
    assert files()[0] == {"edgepkg", "edgepkg.a", "edgepkg.b"}  # warm cache
    (package / "a.py").write_text("import edgepkg.b\nimport edgepkg.c\n")  # new content, new SHA-256
    got, edges = files()
    assert got == {"edgepkg", "edgepkg.a", "edgepkg.b", "edgepkg.c"} and edges["edgepkg.c"] == "import"
    stored = json.loads((cache_dir / FILENAME).read_text())[edgecache.NAMESPACE]
    assert len(stored) == 5  # __init__, b, c and both versions of a
    modules.closure.cache_clear()


def test_the_cache_turned_off_leaves_the_closure_as_it_is(monkeypatch):
    monkeypatch.setenv("IOCBENCH_CACHE_DIR", "")
    original = modules.statements_of
    with edgecache.cached_edges() as drop_in:
        assert drop_in is None and modules.statements_of is original


def test_reading_results_for_a_report_imports_neither_the_cell_runner_nor_the_study_runner(tmp_path):
    """The report command's modules and reading a study's results: no ``iocbench.study.cell`` (the
    solvers' imports) or ``iocbench.study.runner`` (backends, dask) is imported."""
    code = textwrap.dedent(
        f"""
        import sys
        import iocbench.commands.report, iocbench.report.reproduce, iocbench.report.studyreport
        from iocbench.study import load_study, study_results
        study_results(load_study("tiny"), {str(tmp_path)!r})
        print(" ".join(sorted(m for m in sys.modules if m in ("iocbench.study.cell", "iocbench.study.runner",
                                                              "iocbench.study.backends", "dask"))))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.split() == []
