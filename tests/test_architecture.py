"""The layers of docs/design.md hold: imports point down only, and the package has no import cycle
(function-level imports included, so a cycle cannot hide behind a lazy import)."""

from functools import cache
from pathlib import Path

import pytest

import iocbench
from iocbench.study.modules import _imports

PKG = Path(iocbench.__file__).resolve().parent
ROOT = PKG.parent
FOLDERS = {
    "iocbench.methods": ROOT / "methods",
    "iocbench.systems": ROOT / "systems",
    "iocbench.metrics": ROOT / "metrics",
}

#: layer of each module (prefix match, longest first); docs/design.md, "Layers" is checked against it
LAYERS = {
    "iocbench._version": 1,
    "iocbench.system": 1,
    "iocbench.system_parts": 1,
    "iocbench.profile": 1,
    "iocbench.method": 1,
    "iocbench.metric": 1,
    "iocbench.scoring": 1,
    "iocbench.params": 1,
    "iocbench.pluginspec": 1,
    "iocbench.provenance": 1,
    "iocbench.atomic": 1,
    "iocbench.cachedir": 1,
    "iocbench.core": 2,
    "iocbench.plugins": 3,
    "iocbench.estimate": 3,
    "iocbench.checks": 3,
    "iocbench.methods": 3,
    "iocbench.metrics": 3,
    "iocbench.systems": 3,
    "iocbench.scenario": 3,
    "iocbench.study": 4,
    "iocbench.shipped_studies": 4,
    "iocbench.report": 5,
    "iocbench.commands": 5,
    "iocbench.cli": 5,
    "iocbench.api": 5,
    "iocbench.__main__": 5,
    "iocbench": 5,  # the package root re-exports the Python API lazily: a face
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PKG.rglob("*.py"):
        if any(path.is_relative_to(PKG / f) for f in ("methods", "systems", "metrics")):
            continue  # symlinked plugin folders in some layouts; taken from FOLDERS below
        rel = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(p for p in rel if p != "__init__")] = path
    for prefix, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("").parts
            out[".".join([prefix, *[p for p in rel if p != "__init__"]])] = path
    return out


MODULES = _modules()


@cache
def edges() -> dict[str, set[str]]:
    """{module: the package modules it imports}, parsed once per test process (read-only)."""
    graph = {}
    for name, path in MODULES.items():
        is_pkg = path.name == "__init__.py"
        deps = {m for m in _imports(path, name, is_pkg) if m in MODULES and m != name}
        # ``from pkg import sub`` also lists pkg: importing a parent package is not a dependency edge
        graph[name] = {d for d in deps if not name.startswith(d + ".")}
    return graph


def layer(name: str) -> int | None:
    best = max((p for p in LAYERS if name == p or name.startswith(p + ".")), key=len, default=None)
    return LAYERS[best] if best else None


def test_every_module_has_a_layer():
    assert [m for m in MODULES if layer(m) is None] == []


def test_imports_point_down():
    """No exemption, the root included: a module that imports the package root (``import iocbench``)
    depends on the faces it re-exports."""
    bad = []
    for name, deps in edges().items():
        for dep in deps:
            if layer(dep) > layer(name):
                bad.append(f"{name} (layer {layer(name)}) imports {dep} (layer {layer(dep)})")
    assert bad == []


def test_no_import_cycles():
    graph = edges()
    state, stack, cycles = {}, [], []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep) :] + [dep])
            elif dep not in state:
                visit(dep)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert cycles == []


@pytest.mark.parametrize("plugin_module", sorted(m for m in MODULES if layer(m) == 3 and ".methods." in m))
def test_methods_do_not_import_studies_or_faces(plugin_module):
    assert all(layer(d) <= 3 for d in edges()[plugin_module])


def test_design_doc_layer_table_matches_the_checked_layers():
    """docs/design.md's layer table names exactly the prefixes this test checks, each in its layer."""
    import re

    text = (ROOT / "docs" / "design.md").read_text()
    table = text[text.index("| layer | packages and modules |") :].split("\n\n")[0]
    documented = {}
    for row in table.splitlines()[2:]:
        number = int(re.match(r"\| (\d)\.", row).group(1))
        cell = row.split("|")[2]
        documented.update({name: number for name in re.findall(r"`(iocbench[\w.]*)`", cell)})
    documented = {k: v for k, v in documented.items() if k in LAYERS or layer(k) != v}  # sub-packages named
    assert documented == LAYERS


def test_contracts_import_no_engine_report_api_or_cli():
    """Importing the system or method contract loads only layer-1 modules."""
    import subprocess
    import sys

    code = "import sys, iocbench.system, iocbench.method; print(*sorted(m for m in sys.modules if 'iocbench' in m))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    out = [m for m in out if m.startswith("iocbench")]  # not the editable install's finder
    assert out and all(layer(m) == 1 or m == "iocbench" for m in out), out
