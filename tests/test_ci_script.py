""".ci/run stops at the first failing check: lint, format and type errors fail CI before the tests run,
and pytest's own exit status (5: no tests collected) fails it too. Run with stand-in tools on PATH."""

import os
import subprocess
from pathlib import Path

import pytest

CI = Path(__file__).resolve().parent.parent / ".ci" / "run"


def _run(tmp_path, fail: str | None, pytest_rc: int = 0):
    bin_dir, log = tmp_path / "bin", tmp_path / "calls.log"
    bin_dir.mkdir()
    for name in ("chromium", "pip", "mypy", "ruff", "python", "sphinx-build"):
        body = f'echo "{name} $*" >> "{log}"\n'
        if name == "python":  # what the tests run with: the bytecode cache setting
            body += f'[ "$2" = "pytest" ] && echo "bytecode-off=${{PYTHONDONTWRITEBYTECODE:-unset}}" >> "{log}"\n'
        if name == "ruff" and fail in ("check", "format"):
            body += f'[ "$1" = "{fail}" ] && exit 1\n'
        elif name == fail:
            body += "exit 1\n"
        if name == "python":
            body += f'[ "$1" = "-m" ] && [ "$2" = "pytest" ] && exit {pytest_rc}\n'
        (bin_dir / name).write_text(f"#!/bin/sh\n{body}exit 0\n")
        (bin_dir / name).chmod(0o755)
    env = {**os.environ, "PATH": f"{bin_dir}:/usr/bin:/bin", "PYTHONDONTWRITEBYTECODE": "1"}
    proc = subprocess.run(["bash", str(CI)], env=env, capture_output=True, text=True, timeout=60)
    return proc.returncode, log.read_text().splitlines() if log.exists() else []


@pytest.mark.parametrize("fail", ["check", "format", "mypy"])
def test_a_failing_check_fails_ci_before_the_tests(tmp_path, fail):
    rc, calls = _run(tmp_path, fail)
    assert rc != 0, calls
    assert not any(c.startswith("python -m pytest") for c in calls), calls  # the tests never started


def test_all_checks_passing_runs_the_readme_test_command(tmp_path):
    rc, calls = _run(tmp_path, None)
    assert rc == 0 and "python -m pytest" in calls, calls


def test_no_tests_collected_fails_ci(tmp_path):
    rc, calls = _run(tmp_path, None, pytest_rc=5)
    assert rc == 1 and "python -m pytest" in calls, calls


def test_every_install_uses_the_lock_and_the_tests_write_bytecode(tmp_path):
    rc, calls = _run(tmp_path, None)
    installs = [c for c in calls if " install " in f" {c} "]
    assert rc == 0 and len(installs) >= 2, calls
    assert all("-c constraints.txt" in c for c in installs), installs
    assert "bytecode-off=unset" in calls, calls  # the machine's PYTHONDONTWRITEBYTECODE=1 is not passed on


def test_ci_builds_the_docs_after_passing_tests_with_warnings_as_errors(tmp_path):
    rc, calls = _run(tmp_path, None)
    builds = [c for c in calls if c.startswith("sphinx-build ")]
    assert rc == 0 and builds == ["sphinx-build -W --keep-going -b html docs docs/_build/html"], calls
    assert calls.index(builds[0]) > max(i for i, c in enumerate(calls) if c.startswith("python -m pytest"))
    docs_install = [c for c in calls if " install " in f" {c} " and ".[test,docs]" in c]
    assert docs_install and calls.index(docs_install[0]) < calls.index(builds[0]), calls


def test_a_failing_docs_build_fails_ci(tmp_path):
    rc, calls = _run(tmp_path, "sphinx-build")
    assert rc != 0 and any(c.startswith("sphinx-build ") for c in calls), calls


def test_failing_tests_skip_the_docs_and_fail_ci(tmp_path):
    rc, calls = _run(tmp_path, None, pytest_rc=1)
    assert rc == 1 and not any(c.startswith("sphinx-build ") for c in calls), calls


def test_ci_and_nox_build_the_docs_with_the_same_command():
    import ast

    tree = ast.parse((CI.parent.parent / "noxfile.py").read_text())
    build = next(
        ast.literal_eval(n.value)
        for n in tree.body
        if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "DOCS_BUILD" for t in n.targets)
    )
    assert " ".join(build) in CI.read_text()


def test_the_readme_test_command_is_what_ci_runs():
    readme = (CI.parent.parent / "README.md").read_text()
    command = 'pip install -c constraints.txt -e ".[test]" && python -m pytest'
    assert command in readme
    assert command in CI.read_text()


def test_the_lock_pins_every_tool_ci_runs():
    lock = (CI.parent.parent / "constraints.txt").read_text().splitlines()
    pinned = {ln.split("==")[0].lower() for ln in lock if "==" in ln and not ln.startswith("#")}
    for tool in ("ruff", "mypy", "pytest", "playwright", "casadi", "numpy", "scipy", "pandas", "setuptools"):
        assert tool in pinned, tool
