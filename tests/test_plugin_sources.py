"""A method is found from each of its three sources (a file in methods/, a path, an entry point);
each appears in `iocbench methods`, runs in a study, passes check_method and gets its own colour."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from project_copy import ROOT, copy_project

HERE = Path(__file__).resolve().parent
DIST = HERE / "plugins" / "entrypoint_dist"
TINY = HERE / "plugins" / "tiny_method.py"


def _env(project=None):
    """The environment of a subprocess: the entry-point distribution importable and, given ``project``
    (a :func:`project_copy.copy_project` copy), the package imported from that copy."""
    env = dict(os.environ)
    first = [str(project)] if project is not None else []
    env["PYTHONPATH"] = os.pathsep.join([*first, str(DIST), env.get("PYTHONPATH", "")])
    return env


def _iocbench(*args, cwd, env=None):
    return subprocess.run(
        [sys.executable, "-m", "iocbench.cli", *args], capture_output=True, text=True, cwd=cwd, env=env or _env()
    )


@pytest.fixture
def folder_plugin(tmp_path):
    """tiny_method.py as a new file in the methods/ folder of a copy of the project: (name, the copy's
    root). The checkout's methods/ is left alone: tests running meanwhile list and scan it."""
    project = copy_project(tmp_path / "project")
    text = (
        TINY.read_text().replace('name = "tiny-lsq"', 'name = "folder-lsq"').replace("class TinyLSQ", "class FolderLSQ")
    )
    (project / "methods" / "zz_folder_plugin.py").write_text(text)
    return "folder-lsq", project


STUDY = """
name = "three_sources"
systems = ["spring1", "ep-mass"]
profiles = ["constant", "ep_wave"]
Ts = 0.1
N = 20
D_train = 3
D_val = 2
D_test = 2
methods = ["spioc", "folder-lsq", "ep-constant", "{tiny}:TinyLSQ"]
"""


@pytest.mark.slow
def test_method_from_each_source_lists_runs_checks_and_has_its_own_colour(tmp_path, folder_plugin):
    name, project = folder_plugin
    env = _env(project)
    listing = _iocbench("methods", "--json", cwd=tmp_path, env=env)
    assert listing.returncode == 0, listing.stderr
    names = {m["name"] for m in json.loads(listing.stdout)}
    assert {name, "ep-constant"} <= names and "tiny-lsq" not in names
    for cmd in (["systems"], ["profiles"]):
        out = _iocbench(*cmd, cwd=tmp_path, env=env)
        assert out.returncode == 0 and ("ep-mass" in out.stdout or "ep_wave" in out.stdout), out.stderr

    study = tmp_path / "three.toml"
    study.write_text(STUDY.format(tiny=TINY))
    run = _iocbench("run", str(study), "--workers", "0", "--results", str(tmp_path / "runs"), cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr
    code = f"""
import json, sys
from iocbench.study import load_study, study_results
from iocbench.checks import check_method
from iocbench.report.figures.paper import fig_compare
from iocbench.report.registry import Context
df = study_results(load_study({str(study)!r}), {str(tmp_path / "runs")!r})
for spec in ("folder-lsq", "ep-constant", {str(TINY) + ":TinyLSQ"!r}):
    check_method(spec)
ctx = Context({{"compare": df}}, "compare")
fig = fig_compare(df, ctx)
colours = {{m: ctx.style(m).color for m in df["method"].unique()}}
lines = [ln for ax in fig.axes for ln in ax.get_lines() if not ln.get_label().startswith("_")]
drawn = {{ln.get_label(): ln.get_color() for ln in lines}}
status, methods = sorted(set(df["status"])), sorted(df["method"].unique())
import iocbench
package = iocbench.__file__
print(json.dumps({{"status": status, "methods": methods, "colours": colours, "drawn": drawn, "package": package}}))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert Path(got["package"]).is_relative_to(project)  # the copy's package, not the checkout's
    assert got["status"] == ["ok"]
    assert got["methods"] == sorted(["spioc", "folder-lsq", "ep-constant", "tiny-lsq"])
    assert len(set(got["colours"].values())) == 4  # one colour per method
    assert set(got["drawn"].values()) == set(got["colours"].values())


def test_entry_point_plugins_resolve_in_process(monkeypatch):
    """The plugin index reads entry points of installed distributions (here: a dist-info on sys.path)."""
    from iocbench import plugins

    monkeypatch.syspath_prepend(str(DIST))
    plugins.refresh()
    try:
        assert plugins.index("method")["ep-constant"] == "ep_plugins:EPConstant"
        assert plugins.method_class("ep-constant").name == "ep-constant"
        assert plugins.get_system("ep-mass").n == 2
        assert plugins.get_profile("ep_wave")(0.0) == 2.5
    finally:
        plugins.refresh()


def test_a_wrong_kind_from_an_entry_point_is_refused(tmp_path, monkeypatch):
    from iocbench import plugins

    dist = tmp_path / "bad-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: bad\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[iocbench.methods]\nnot-a-method = os:getcwd\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    plugins.refresh()
    try:
        with pytest.raises(plugins.PluginError, match="not a method plugin"):
            plugins.method_class("not-a-method")
    finally:
        plugins.refresh()


def test_source_scan_skips_only_files_that_cannot_declare_a_plugin(tmp_path):
    """The text prefilter of the plugin index never hides a class with a literal ``name``: on every
    shipped plugin file and on unusual spellings it gives what a full parse gives."""
    import ast

    from iocbench import plugins

    def full_parse(path):
        tree = ast.parse(path.read_bytes())
        return [
            (plugins._literal_name(n), n.name)
            for n in tree.body
            if isinstance(n, ast.ClassDef) and n.bases and plugins._literal_name(n)
        ]

    files = [*(ROOT / "methods").rglob("*.py"), *(ROOT / "systems").rglob("*.py")]
    spellings = {
        "annotated.py": 'class A(object):\n    name: str = "annotated"\n',
        "chained.py": 'class A(object):\n    label = name = "chained"\n',
        "continued.py": 'class A(object):\n    name \\\n        = "continued"\n',
        "one_line.py": 'class A(object): name = "one-line"\n',
        "none.py": 'class A(object):\n    label = "no name"\n    def f(self):\n        return self.__name__ == 1\n',
    }
    for fname, text in spellings.items():
        (tmp_path / fname).write_text(text)
        files.append(tmp_path / fname)
    found = 0
    for path in files:
        assert plugins._source_classes(path) == full_parse(path), path
        found += bool(full_parse(path))
    assert found >= 4 + 7  # the four spellings and the shipped methods/systems are all seen
    assert plugins._source_classes(tmp_path / "none.py") == []


def test_a_path_plugin_is_imported_without_writing_bytecode_beside_it(tmp_path):
    """With Python's bytecode cache on (the default; this suite may run with PYTHONDONTWRITEBYTECODE
    set), importing a user's plugin file by path leaves its folder as it was: no ``__pycache__``."""
    (tmp_path / "mine.py").write_text("from iocbench.system import System\nVALUE = 42\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    code = "import sys; from iocbench import plugins; print(plugins.load_object(sys.argv[1]))"
    out = subprocess.run(
        [sys.executable, "-c", code, f"{tmp_path / 'mine.py'}:VALUE"], env=env, capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.strip() == "42", out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.py"]
