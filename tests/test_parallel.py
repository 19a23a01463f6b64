"""The suite's parallel defaults (tests/parallel.py): when it starts xdist workers and how many, the
slow tests first in every worker's collection, and a cache directory per worker."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import conftest
import parallel
import pytest

TESTS = Path(__file__).resolve().parent


def _config(args, numprocesses=None, dist="no", xdist=True, **options):
    return SimpleNamespace(
        args=list(args),
        option=SimpleNamespace(numprocesses=numprocesses, dist=dist),
        pluginmanager=SimpleNamespace(hasplugin=lambda name: xdist and name == "xdist"),
        getoption=lambda name, default=None: options.get(name, default),
    )


def test_conftest_registers_the_hooks():
    for name in ("pytest_cmdline_main", "pytest_xdist_auto_num_workers", "pytest_collection_modifyitems"):
        assert getattr(conftest, name) is getattr(parallel, name)


@pytest.mark.parametrize(
    "args, given, expected",
    [
        (["tests"], {}, ("auto", "worksteal")),
        (["tests/test_x.py", "-k", "fast"], {}, ("auto", "worksteal")),
        (["tests/test_x.py::test_y"], {}, (None, "no")),
        (["tests/test_x.py::test_y", "tests/test_z.py"], {}, ("auto", "worksteal")),
        (["tests"], {"numprocesses": 0}, (0, "no")),
        (["tests"], {"numprocesses": 3}, (3, "worksteal")),
        (["tests"], {"dist": "load"}, ("auto", "load")),
        (["tests/test_bench_core.py"], {"benchmark_enable": True}, (None, "no")),
        (["tests"], {"capture": "no"}, (None, "no")),
        (["tests"], {"capture": "fd"}, ("auto", "worksteal")),
        (["tests"], {"trace": True}, (None, "no")),
    ],
)
def test_parallel_unless_the_command_line_says_otherwise(monkeypatch, args, given, expected):
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)  # this test may itself run in a worker
    config = _config(args, **given)
    parallel.pytest_cmdline_main(config)
    assert (config.option.numprocesses, config.option.dist) == expected


def test_without_xdist_nothing_changes(monkeypatch):
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    config = _config(["tests"], xdist=False)
    parallel.pytest_cmdline_main(config)
    assert (config.option.numprocesses, config.option.dist) == (None, "no")


def test_a_worker_never_starts_workers(monkeypatch):
    """xdist workers run pytest_cmdline_main too: defaulting to -n auto there would fork recursively."""
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    config = _config(["tests"])
    config.workerinput = {"workerid": "gw0"}
    parallel.pytest_cmdline_main(config)
    assert (config.option.numprocesses, config.option.dist) == (None, "no")
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw0")
    config = _config(["tests"])
    parallel.pytest_cmdline_main(config)
    assert (config.option.numprocesses, config.option.dist) == (None, "no")


@pytest.mark.parametrize("cpus, workers", [(1, 0), (2, 2), (3, 3), (64, parallel.MAX_AUTO_WORKERS)])
def test_auto_is_the_usable_cpus_capped_and_serial_on_one(monkeypatch, cpus, workers):
    monkeypatch.delenv("PYTEST_XDIST_AUTO_NUM_WORKERS", raising=False)
    monkeypatch.setattr(parallel, "usable_cpus", lambda: cpus)
    assert parallel.pytest_xdist_auto_num_workers(None) == workers
    monkeypatch.setenv("PYTEST_XDIST_AUTO_NUM_WORKERS", "5")
    assert parallel.pytest_xdist_auto_num_workers(None) is None  # xdist's own provider reads it


@pytest.mark.parametrize(
    "files, quota",
    [
        ({"cpu.max": "max 100000\n"}, None),
        ({"cpu.max": "200000 100000\n"}, 2),
        ({"cpu.max": "150000 100000\n"}, 2),
        ({"cpu/cpu.cfs_quota_us": "-1\n", "cpu/cpu.cfs_period_us": "100000\n"}, None),
        ({"cpu/cpu.cfs_quota_us": "300000\n", "cpu/cpu.cfs_period_us": "100000\n"}, 3),
        ({}, None),
    ],
)
def test_cgroup_quota(tmp_path, files, quota):
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    assert parallel._cgroup_cpu_quota(tmp_path) == quota


def test_usable_cpus_is_at_most_the_affinity_mask():
    assert 1 <= parallel.usable_cpus() <= len(os.sched_getaffinity(0))


def test_workers_put_the_slow_tests_first_in_pytest_order(monkeypatch):
    def item(name, slow):
        return SimpleNamespace(name=name, get_closest_marker=lambda m: object() if slow and m == "slow" else None)

    items = [item("a", False), item("b", True), item("c", False), item("d", True), item("e", False)]
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    serial = list(items)
    parallel.pytest_collection_modifyitems(None, serial)
    assert [i.name for i in serial] == ["a", "b", "c", "d", "e"]  # a serial run keeps pytest's order
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw0")
    parallel.pytest_collection_modifyitems(None, items)
    assert [i.name for i in items] == ["b", "d", "a", "c", "e"]


@pytest.fixture
def cache_env(monkeypatch, tmp_path):
    monkeypatch.setattr(parallel.tempfile, "tempdir", str(tmp_path))
    for var in ("PYTEST_XDIST_WORKER", parallel.CACHE_ENV):
        monkeypatch.setenv(var, "")  # remembered, so what use_run_cache_dir sets is undone
        monkeypatch.delenv(var)
    return tmp_path


def test_unset_cache_dir_is_a_new_one_the_workers_share(cache_env, monkeypatch):
    controller = parallel.use_run_cache_dir()
    assert controller.parent == cache_env and os.environ[parallel.CACHE_ENV] == str(controller)
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw1")  # a worker inherits the controller's environment
    assert parallel.use_run_cache_dir() == controller and os.environ[parallel.CACHE_ENV] == str(controller)


def test_user_cache_dir_is_kept(cache_env, monkeypatch):
    monkeypatch.setenv(parallel.CACHE_ENV, str(cache_env / "mine"))
    assert parallel.use_run_cache_dir() == cache_env / "mine"
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw0")
    assert parallel.use_run_cache_dir() == cache_env / "mine"


def test_empty_cache_dir_stays_off(cache_env, monkeypatch):
    monkeypatch.setenv(parallel.CACHE_ENV, "")
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw0")
    assert parallel.use_run_cache_dir() is None and os.environ[parallel.CACHE_ENV] == ""


def test_this_run_never_uses_the_home_cache():
    value = os.environ[parallel.CACHE_ENV]
    assert value.strip() == "" or not Path(value).expanduser().resolve().is_relative_to(Path.home() / ".cache")


def _probe_run(tmp_path, *args):
    """A pytest run in a new process of one test with the hooks of parallel.py, reporting where it ran."""
    (tmp_path / "conftest.py").write_text(
        f"import sys\nsys.path.insert(0, {str(TESTS)!r})\n"
        "from parallel import pytest_cmdline_main, pytest_xdist_auto_num_workers  # noqa: F401\n"
        "def pytest_configure(config):  # a worker about to start workers of its own: stop, do not fork on\n"
        "    if hasattr(config, 'workerinput') and config.option.tx:\n"
        "        raise SystemExit('a worker would start workers')\n"
    )
    (tmp_path / "test_probe.py").write_text(
        textwrap.dedent(
            """
            import json, os
            def test_probe():
                with open("where.json", "w") as f:
                    json.dump({"worker": os.environ.get("PYTEST_XDIST_WORKER")}, f)
            """
        )
    )
    env = {**os.environ, "PYTEST_XDIST_AUTO_NUM_WORKERS": "1"}  # one worker is enough to see one
    for var in ("PYTEST_XDIST_WORKER", "PYTEST_XDIST_WORKER_COUNT", "PYTEST_XDIST_TESTRUNUID", "PYTEST_ADDOPTS"):
        env.pop(var, None)
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads((tmp_path / "where.json").read_text())["worker"]


def test_a_run_starts_workers_and_a_node_id_runs_in_process(tmp_path):
    assert _probe_run(tmp_path, "test_probe.py") == "gw0"
    assert _probe_run(tmp_path, "test_probe.py::test_probe") is None
    assert _probe_run(tmp_path, "-n", "0", "test_probe.py") is None
