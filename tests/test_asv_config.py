"""The asv configurations, the nox bench sessions and the benchmark suite's shape (no asv run,
except the slow discovery test)."""

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

asv_config = pytest.importorskip("asv.config")  # asv is a test extra

ROOT = Path(__file__).resolve().parents[1]


def _load(name):
    return asv_config.Config.load(str(ROOT / name))


def test_main_config_builds_each_commit_in_its_own_virtualenv():
    conf = _load("asv.conf.json")
    assert conf.environment_type == "virtualenv"
    assert conf.pythons == ["3.11"] and conf.dvcs == "git" and conf.repo == "."
    assert any("pip wheel" in c and "{build_dir}" in c and "{build_cache_dir}" in c for c in conf.build_command)
    assert any("pip install {wheel_file}" in c for c in conf.install_command)
    assert conf.project_url not in ("", "#")
    assert (ROOT / conf.project_url.replace("../../", "")).is_file()  # relative to .asv/html


def test_existing_config_times_this_checkout_without_building():
    conf = _load("asv.existing.conf.json")
    assert conf.environment_type == "existing"
    assert conf.build_command == [] and conf.install_command == []


def test_both_configs_share_the_suite_and_the_git_ignored_results():
    main, existing = _load("asv.conf.json"), _load("asv.existing.conf.json")
    for conf in (main, existing):
        # paths relative to the configuration file's directory (asv runs from there)
        assert conf.benchmark_dir == "benchmarks" and (ROOT / conf.benchmark_dir / "__init__.py").is_file()
        assert conf.results_dir == ".asv/results"
        assert conf.branches == ["HEAD"]  # a clone of any branch has it
    assert main.env_dir != existing.env_dir
    assert ".asv/" in (ROOT / ".gitignore").read_text().split()


def _noxfile():
    return ast.parse((ROOT / "noxfile.py").read_text())


def test_noxfile_has_the_bench_sessions_and_keeps_the_others():
    names = set()
    for node in _noxfile().body:
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                if isinstance(dec, ast.Call) and ast.unparse(dec.func) == "nox.session":
                    kw = {k.arg: ast.literal_eval(k.value) for k in dec.keywords if k.arg == "name"}
                    names.add(kw.get("name", node.name))
    assert {"tests", "bench", "bench-history", "bench-compare", "reproduce", "report"} <= names
    text = (ROOT / "noxfile.py").read_text()
    assert "BENCH_FACTOR = 1.5" in text and '"--compare"' in text and '"continuous"' in text


def test_noxfile_docstring_names_no_issue_numbers():
    doc = ast.get_docstring(_noxfile())
    assert "bench-history" in doc and "bench-compare" in doc
    assert not re.search(r"issue\s*#?\d|#\d", doc, re.IGNORECASE)


def test_default_thread_child_gets_no_blas_variables():
    code = (
        "import json, os; os.environ.update(OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1', MKL_NUM_THREADS='1');"
        "from benchmarks import bench_threads as b; print(json.dumps([b.child_env(None), b.child_env(1)]))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    default, one = json.loads(out.stdout)
    blas = {"OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"}
    assert not blas & set(default)
    assert {k: one[k] for k in blas} == dict.fromkeys(blas, "1")


def test_asv_discovers_the_new_benchmarks(tmp_path):
    """asv's own discovery of benchmarks/ in this environment (imports every module, no run)."""
    conf = json.loads(re.sub(r"^\s*//.*$", "", (ROOT / "asv.existing.conf.json").read_text(), flags=re.M))
    conf.update(
        repo=str(ROOT),
        benchmark_dir=str(ROOT / "benchmarks"),
        results_dir=str(tmp_path / "results"),
        env_dir=str(tmp_path / "env"),
        html_dir=str(tmp_path / "html"),
    )
    path = tmp_path / "asv.conf.json"
    path.write_text(json.dumps(conf))
    # asv keeps its machine description in ~/.asv-machine.json: a home of its own, so the test passes on a
    # fresh machine (no such file) and never reads or writes the user's
    home = tmp_path / "home"
    home.mkdir()
    env = {**os.environ, "HOME": str(home)}
    asv = [sys.executable, "-m", "asv"]
    machine = ["machine", "--yes", "--machine", "iocbench-test", "--config", str(path)]
    proc = subprocess.run([*asv, *machine], cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (home / ".asv-machine.json").is_file()
    cmd = [*asv, "--config", str(path), "run", "--machine", "iocbench-test", "-E", f"existing:{sys.executable}"]
    proc = subprocess.run([*cmd, "--bench", "just-discover"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    found = json.loads((tmp_path / "results" / "benchmarks.json").read_text())
    assert found["bench_threads.TTDThreads.track_default_threads_ratio"]["unit"] == "ratio"
    assert found["bench_cli.ColdCLI.track_cli_cold_ratio"]["type"] == "track"
    assert found["bench_cli.ColdCLI.time_cli_fit_spioc"]["type"] == "time"
    assert found["bench_structured.StructuredForward.time_solve"]["param_names"] == ["system", "solver"]
    scaling = found["bench_scaling.TTDScaling.time_fit"]
    assert scaling["param_names"] == ["N", "D"]
    assert scaling["params"] == [["60", "250", "500"], ["10", "100", "1000"]]


def test_key_benchmark_regexes_select_exactly_the_key_cases():
    """asv's --bench matches ``name(param, ...)`` (repr strings) with re.search."""
    from iocbench.report import perf

    regexes = [re.compile(r) for r in perf.key_bench_regex()]
    assert len(regexes) == len(perf.KEY_BENCHMARKS) + 1  # + every method's fit
    assert all(r.pattern.strip() == r.pattern and "\n" not in r.pattern for r in regexes)

    def selected(name):
        return any(r.search(name) for r in regexes)

    assert selected("bench_kkt.KKTAssembly.time_build_kkt('sys1', 120, 20)")
    assert not selected("bench_kkt.KKTAssembly.time_build_kkt('sys1', 120, 10)")
    assert selected("bench_ttd.TTDSolvers.time_fit('ipopt-multipliers')")
    assert not selected("bench_ttd.TTDSolvers.time_fit('ipopt')")
    assert selected("bench_fit.FitMethods.time_fit('per-step-kkt', 'sys1', 60, 10)")
    assert selected("bench_fit.FitMethods.time_fit('a-new-method', 'sys1', 60, 10)")
    assert not selected("bench_fit.FitMethods.time_fit('spioc', 'sys1', 30, 10)")
    assert not selected("bench_fit.FitMethods.time_fit('spioc', 'sys2', 60, 10)")
    assert not selected("bench_cli.ColdCLI.time_import_baseline")
    assert selected("bench_forward.ValidationSolve.time_solve('quadrotor', 'auto', 'demo')")
    assert not selected("bench_forward.ValidationSolve.time_solve('quadrotor', 'ipopt', 'demo')")
    assert selected("bench_bilevel_defaults.BilevelNoisyConstant.time_fit('quadrotor')")
    out = subprocess.run(
        [sys.executable, "-m", "iocbench.cli", "perf", "--key-bench-regex"], capture_output=True, text=True, check=True
    )
    assert out.stdout.splitlines() == [r.pattern for r in regexes]
