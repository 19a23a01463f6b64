"""The asv and nox commands the documentation gives work as written on a machine that never ran them: a
fresh home directory (no ``~/.asv-machine.json``), asv's results in a temporary directory."""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "docs" / "install.md"


def asv_commands() -> list[str]:
    """The command lines of the ```bash block of docs/install.md's "asv by hand" section."""
    text = INSTALL.read_text()
    section = text[text.index("\n## asv by hand") :]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [line.split("  #")[0].strip() for line in block.splitlines() if line.strip()]


def test_the_documented_asv_steps_set_up_the_machine_first():
    lines = asv_commands()
    assert lines[0] == "asv machine --yes --config asv.existing.conf.json", lines
    assert lines[1].startswith("asv run --config asv.existing.conf.json -E existing --quick --bench "), lines
    readme = (ROOT / "README.md").read_text()
    assert lines[0] in readme and lines[1] in readme  # the README gives the same two steps
    assert "`dev` |" in readme and '".[dev]"' in readme  # and names the extra that brings nox


def _fresh(tmp_path):
    """A fresh home and a copy of asv.existing.conf.json whose output directories are in tmp_path."""
    conf = json.loads(re.sub(r"^\s*//.*$", "", (ROOT / "asv.existing.conf.json").read_text(), flags=re.M))
    conf.update(
        repo=str(ROOT),
        benchmark_dir=str(ROOT / "benchmarks"),
        results_dir=str(tmp_path / "results"),
        env_dir=str(tmp_path / "env"),
        html_dir=str(tmp_path / "html"),
    )
    config = tmp_path / "asv.existing.conf.json"
    config.write_text(json.dumps(conf))
    home = tmp_path / "home"
    home.mkdir()
    # the environment's python first on PATH: `-E existing` times the interpreter asv finds there
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    return config, {**os.environ, "HOME": str(home), "PATH": path}


def _argv(line: str, config: Path) -> list[str]:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True)
    words = shlex.split(line.replace("$(git rev-parse HEAD)", commit.stdout.strip()))
    words = [str(config) if w == "asv.existing.conf.json" else w for w in words]
    assert words[0] in ("asv", "iocbench"), line
    return [sys.executable, "-m", "asv" if words[0] == "asv" else "iocbench", *words[1:]]


@pytest.mark.slow
def test_the_documented_asv_commands_run_in_a_fresh_home(tmp_path):
    config, env = _fresh(tmp_path)
    machine, run, *rest = asv_commands()

    def sh(line):
        return subprocess.run(_argv(line, config), cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)

    before = sh(run)  # what the documentation's first step is for: without it asv refuses to run
    assert before.returncode != 0 and "No information stored about machine" in before.stdout + before.stderr
    done = sh(machine)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (Path(env["HOME"]) / ".asv-machine.json").is_file()
    done = sh(run)
    assert done.returncode == 0, done.stdout + done.stderr
    results = [p for p in (tmp_path / "results").rglob("*.json") if p.name not in ("machine.json", "benchmarks.json")]
    assert len(results) == 1, results
    timed = json.loads(results[0].read_text())["results"]
    assert list(timed) == ["bench_speed.TTDFast.time_fit"], list(timed)
    assert rest == ["iocbench perf"]
    perf = subprocess.run(
        [sys.executable, "-m", "iocbench", "perf", "--results", str(tmp_path / "results")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert perf.returncode == 0, perf.stdout + perf.stderr


def test_every_documented_nox_session_exists_in_a_fresh_home(tmp_path):
    """``nox -s NAME`` of the README and of every docs page names a session nox lists (nox is a test extra)."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    named = {m for p in pages for m in re.findall(r"nox -s ([\w-]+)", p.read_text())}
    assert {"tests", "docs", "bench", "lock"} <= named, named
    home = tmp_path / "home"
    home.mkdir()
    out = subprocess.run(
        [sys.executable, "-m", "nox", "--list", "-f", str(ROOT / "noxfile.py")],
        cwd=ROOT,
        env={**os.environ, "HOME": str(home)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    listed = set(re.findall(r"^[*-] ([\w-]+) ->", out.stdout, re.M))
    assert named <= listed, (named - listed, out.stdout)
