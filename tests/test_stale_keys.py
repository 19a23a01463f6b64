"""Result keys cannot go stale: in a copy of the project, run a small study, edit one file, and check
which cells the resumed run recomputes (exactly those whose code can import the edited file, or
that run a method they name in their parameters)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from project_copy import copy_project

STUDY = """
name = "stale"
systems = ["spring1"]
profiles = ["nonlin1"]
Ts = 0.1
N = 20
D_train = 3
D_val = 2
D_test = 2
seeds = 2
methods = ["ttd-ioc", "spioc", "bilevel"]
"""

PLAN = """
import json, sys
from iocbench.study import load_study
from iocbench.study.runner import plan
from iocbench.study.store import Store
study = load_study(sys.argv[1])
cells, todo, _ = plan(study, Store(study.name, sys.argv[2]), False, False)
print(json.dumps(sorted(c.method for c in todo)))
"""


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A copy of the package and its plugin folders, importable as ``iocbench`` from its root."""
    root = copy_project(tmp_path_factory.mktemp("project"))
    (root / "stale.toml").write_text(STUDY)
    return root


def _python(project, *args):
    env = {**os.environ, "PYTHONPATH": str(project)}
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=project, env=env)
    assert out.returncode == 0, out.stderr
    return out.stdout


def _todo(project, results):
    return json.loads(_python(project, "-c", PLAN, "stale.toml", str(results)).strip().splitlines()[-1])


def _edit(path: Path):
    path.write_text(path.read_text() + "\n# an edit that changes no behaviour\n")


@pytest.mark.slow
def test_editing_code_reruns_exactly_the_cells_that_import_it(project, tmp_path):
    results = tmp_path / "runs"
    code = "from iocbench.cli import main; raise SystemExit(main(['run', 'stale.toml', '--workers', '0', '--quiet', "
    code += "'--results', %r]))"
    _python(project, "-c", code % str(results))
    assert str(project) in _python(project, "-c", "import iocbench; print(iocbench.__file__)")
    assert _todo(project, results) == []

    _edit(project / "methods" / "ttd_ioc" / "varpro.py")  # TTD-IOC's solver, imported by no other method
    # ... but bilevel starts from a TTD-IOC fit (init="auto" fits spIOC and TTD-IOC through the registry)
    assert _todo(project, results) == ["bilevel", "bilevel", "ttd-ioc", "ttd-ioc"]

    _python(project, "-c", code % str(results))
    _edit(project / "iocbench" / "report" / "html.py")  # not imported by any cell
    assert _todo(project, results) == []

    _edit(project / "iocbench" / "core" / "kkt.py")  # the shared KKT structure: every cell
    assert _todo(project, results) == ["bilevel", "bilevel", "spioc", "spioc", "ttd-ioc", "ttd-ioc"]
