"""Hostile inputs, round four: every case ends with one clean line or a clean result, never a hang or a
file outside the output folder. Each test asserts the clean outcome on the input that used to fail."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from iocbench import plugins
from iocbench.core.slug import inside, is_slug, slug
from iocbench.core.solvebounds import start_screen
from iocbench.study.spec import DEFAULT_CELL_TIMEOUT, StudyError, load_study
from iocbench.system import System

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "iocbench.cli"]


def _cli(args, cwd, timeout=120):
    return subprocess.run([*CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


# ---- the system contract: physical parameters and true weights ---------------------------------------
BAD_PARAMETERS = [
    ("cartpole", "l", 0.0),
    ("cartpole", "l", 1e-320),
    ("cartpole", "l", 1e308),
    ("cartpole", "mp", -0.5),
    ("robotarm", "l1", 0.0),
    ("robotarm", "m2", -1.0),
    ("quadrotor", "mass", 0.0),
    ("quadrotor", "Jz", 1e-320),
    ("rocket", "Jx", 1e-320),
    ("rocket", "mass", 1e308),
    ("sys2", "g", 1e308),
    ("spring1", "k", float("nan")),
]


@pytest.mark.parametrize(("system", "key", "value"), BAD_PARAMETERS)
def test_shipped_system_refuses_a_physical_parameter_a_solver_would_loop_on(system, key, value):
    with pytest.raises(ValueError, match=f"system '{system}': parameter {key}=") as err:
        plugins.systems()[system](**{key: value})
    assert "\n" not in str(err.value)


def test_the_issues_demos_command_is_one_line_not_a_hang(tmp_path):
    out = _cli(
        ["demos", "--system", "cartpole", "--N", "10", "--count", "1", "--param", "l=0", "--out", "d.npz"], tmp_path
    )
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().count("\n") == 0 and "parameter l=0.0 must be > 0" in out.stderr
    assert not (tmp_path / "d.npz").exists()


def _system(**attrs):
    base = plugins.systems()["spring1"]
    return type("Hostile", (base,), {"name": "hostile", **attrs})


@pytest.mark.parametrize(
    ("attrs", "match"),
    [
        ({"weights": {"x": float("nan"), "xdot": 3.0, "f": 2.0}}, "true weight x=nan"),
        ({"weights": {"x": -1.0, "xdot": 3.0, "f": 2.0}}, "true weight x=-1.0"),
        ({"weights": {"x": 1e300, "xdot": 3.0, "f": 2.0}}, "true weight x=1e"),
        ({"weights": {"x": "5", "xdot": 3.0, "f": 2.0}}, "true weight x='5'"),
        ({"state_names": ("x", "x")}, r"state_names repeats \['x'\]"),
        ({"varying": "nosuch"}, "varying='nosuch' is not a weight"),
    ],
)
def test_plugin_system_contract_is_checked_with_the_field_named(attrs, match):
    with pytest.raises(ValueError, match=match):
        _system(**attrs)()


def test_a_profile_returning_complex_values_is_refused_not_cast():
    system = plugins.systems()["sys1"]()

    def cplx(t):
        return np.asarray(t) + 1j

    with pytest.raises(ValueError, match="profile 'cplx' failed.*complex"):
        system.true_theta(cplx, np.linspace(0, 1, 5))


# ---- solver bounds ------------------------------------------------------------------------------------
def test_start_screen_refuses_non_finite_and_overflowing_starts():
    assert start_screen(np.zeros(3), np.ones((2, 2))) is None
    assert "not finite" in start_screen(np.array([np.nan]), np.ones(1))
    assert "Jacobian" in start_screen(np.zeros(1), np.array([1e8]))


def test_ipopt_calls_carry_an_iteration_and_a_wall_time_bound():
    from iocbench.core.ocp import ipopt_options

    opts = ipopt_options()
    assert opts["ipopt.max_iter"] > 0 and 0 < opts["ipopt.max_wall_time"] < float("inf")


FATROP_HANG = """
import sys, numpy as np
from iocbench import plugins
from iocbench.core.ocp import solve_shortest_path
s = plugins.systems()["cartpole"](l=1e-9)
th = np.tile([s.weights[w] for w in s.weight_names], (10, 1))
sol = solve_shortest_path(s, 0.1, np.array(s.x0_low), None, th, solver="fatrop", terminal="free")
print(sol.status)
"""


def test_fatrop_on_an_overflowing_start_is_a_failed_solve_not_a_hang(tmp_path):
    """fatrop 1.1.8 looped for ever in its first iteration on this problem (a 1 nm pole)."""
    out = subprocess.run([sys.executable, "-c", FATROP_HANG], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "fatrop: not started" in out.stdout


@pytest.mark.skipif(sys.platform != "linux", reason="signals to a child process: POSIX")
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_ends_a_process_stuck_in_a_solver(tmp_path, sig, code):
    """A quadrotor of 1 mg: fatrop does not return; the signal still ends the process (no SIGKILL)."""
    argv = ["demos", "--system", "quadrotor", "--N", "10", "--count", "1", "--param", "mass=1e-6", "--out", "d.npz"]
    proc = subprocess.Popen([*CLI, *argv], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8)  # importing and building the solver; then it is inside fatrop (or done: also fine)
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"{sig.name} did not end the process within 60 s")
    assert proc.returncode in (code, 0, 1), err
    assert "Traceback" not in err


# ---- names that become paths --------------------------------------------------------------------------
STUDY = """name = "{name}"
systems = ["spring1"]
profiles = ["constant"]
Ts = 0.1
N = {N}
D_train = {D}
D_val = 1
D_test = 1
{extra}
[[methods]]
name = "spioc"
{method}
"""


def _study(tmp_path, name="h", N=10, D=1, extra="", method="", report=""):
    path = tmp_path / "h.toml"
    path.write_text(STUDY.format(name=name, N=N, D=D, extra=extra, method=method) + report)
    return path


@pytest.mark.parametrize("role", ["/../../../outside/PWNED", "../up", "<b>x</b>", "a/b", ".hidden", ""])
def test_a_report_role_that_is_no_slug_is_refused_at_load(tmp_path, role):
    path = _study(tmp_path, report=f'[report]\nrole = "{role}"\n')
    with pytest.raises(StudyError, match="report.role") as err:
        load_study(path)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("key", ["figures", "claims"])
@pytest.mark.parametrize("item", ["../../PWNED", "/abs/x", "<b>", "f.py:../x"])
def test_report_figure_and_claim_names_that_are_no_slug_are_refused(tmp_path, key, item):
    path = _study(tmp_path, report=f'[report]\n{key} = ["{item}"]\n')
    with pytest.raises(StudyError, match=f"report.{key}|does not exist"):
        load_study(path)


@pytest.mark.parametrize("name", ["../x", "a/b", "<b>", "/abs"])
def test_a_study_name_that_is_no_slug_is_refused(tmp_path, name):
    with pytest.raises(StudyError, match="key 'name'"):
        load_study(_study(tmp_path, name=name))


def test_slug_and_inside_keep_every_name_in_its_folder(tmp_path):
    for bad in ("/../../../outside/PWNED", "../x", "<b>", "a/b", "..", "."):
        assert not is_slug(bad)
        name = slug(bad)
        assert is_slug(name)
        assert inside(tmp_path, name).resolve().parent == tmp_path.resolve()
    with pytest.raises(ValueError, match="outside"):
        inside(tmp_path, "../x")
    with pytest.raises(ValueError, match="outside"):
        inside(tmp_path, "/etc/passwd")


FIGURE = """
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

def fig_evil(rows, ctx):
    return {"../../../PWNED": plt.figure(), "<b>": plt.figure()}
"""


def test_a_figure_plugins_panel_names_cannot_leave_the_figure_folder(tmp_path):
    from iocbench.report.cache import ReportCache

    (tmp_path / "evil_fig.py").write_text(FIGURE)
    figdir = tmp_path / "out" / "figures"
    cache = ReportCache({}, enabled=False)
    _, drawn = cache.figure("stem_role", f"{tmp_path / 'evil_fig.py'}:fig_evil", None, None, figdir)
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.png"))
    assert len(written) == 2 and all(p.parent == Path("out/figures") for p in written), written
    assert all(png.parent == figdir for _, png in drawn)


# ---- study keys validated at load ---------------------------------------------------------------------
@pytest.mark.parametrize(
    ("method", "match"),
    [('color = "nosuchcolour"', "methods\\[0\\].color"), ('marker = "zz"', "methods\\[0\\].marker")],
)
def test_bad_colour_or_marker_fails_at_load_naming_the_key(tmp_path, method, match):
    with pytest.raises(StudyError, match=match):
        load_study(_study(tmp_path, method=method))


def test_good_colour_and_marker_load(tmp_path):
    study = load_study(_study(tmp_path, method='color = "tab:red"\nmarker = "s"'))
    assert (study.methods[0].color, study.methods[0].marker) == ("tab:red", "s")


@pytest.mark.parametrize(
    ("N", "D", "extra", "match"),
    [
        (100000, 100000, "", "key 'D_train'.*D \\* N = 100000 \\* 100000"),
        (10, 1, "evaluate = {N = [100000]}\nD_test_x = 0", None),
    ],
)
def test_a_cell_larger_than_the_cli_limit_is_refused_at_load(tmp_path, N, D, extra, match):
    if match is None:  # the evaluation set: D_test demonstrations at the evaluation N
        path = tmp_path / "e.toml"
        text = STUDY.format(name="e", N=10, D=1, extra="evaluate = {N = [100000]}", method="")
        path.write_text(text.replace("D_test = 1", "D_test = 100"))
        with pytest.raises(StudyError, match="key 'evaluate'.*100 \\* 100000"):
            load_study(path)
        return
    with pytest.raises(StudyError, match=match):
        load_study(_study(tmp_path, N=N, D=D, extra=extra))


def test_run_dry_run_refuses_an_oversized_cell_before_any_cell_runs(tmp_path):
    path = _study(tmp_path, N=100000, D=100000)
    out = _cli(["run", str(path), "--dry-run", "--results", str(tmp_path / "runs")], tmp_path)
    assert out.returncode == 2 and "D * N" in out.stderr and out.stderr.strip().count("\n") == 0
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").rglob("*.json"))


def test_studies_have_a_default_cell_time_limit_and_a_key_overrides_it(tmp_path):
    assert load_study(_study(tmp_path)).cell_timeout == DEFAULT_CELL_TIMEOUT
    assert load_study(_study(tmp_path, extra="cell_timeout = 30")).cell_timeout == 30.0
    for bad in ("0", "-1", '"1h"', "1e300"):
        with pytest.raises(StudyError, match="cell_timeout"):
            load_study(_study(tmp_path, extra=f"cell_timeout = {bad}"))


def test_a_system_subclass_with_valid_parameters_still_constructs():
    assert isinstance(plugins.systems()["cartpole"](l=0.5, mp=0.1), System)
    assert os.path.isdir(ROOT / "systems")


# ---- the page cache through symlinks; record text never printed raw -----------------------------------
def test_page_cache_fingerprints_a_store_whose_cells_folder_is_a_symlink(tmp_path):
    from iocbench.report import pagecache

    elsewhere = tmp_path / "other_disk" / "cells"
    elsewhere.mkdir(parents=True)
    (elsewhere / "a.json").write_text("{}")
    (elsewhere / "b.json").write_text("{}")
    store = tmp_path / "runs" / "s"
    store.mkdir(parents=True)
    (store / "cells").symlink_to(elsewhere, target_is_directory=True)
    (elsewhere / "loop").symlink_to(elsewhere, target_is_directory=True)  # a link loop ends
    before = pagecache._store(tmp_path / "runs", "s")
    assert any("a.json" in str(row[0]) for row in before)
    (elsewhere / "b.json").unlink()  # a deleted cell is a different store
    assert pagecache._store(tmp_path / "runs", "s") != before


def test_page_cache_treats_a_dangling_link_as_build(tmp_path):
    from iocbench.report import pagecache

    store = tmp_path / "runs" / "s"
    store.mkdir(parents=True)
    (store / "cells").symlink_to(tmp_path / "gone", target_is_directory=True)
    (store / "x.json").symlink_to(tmp_path / "gone.json")
    with pytest.raises(OSError):
        pagecache._store(tmp_path / "runs", "s")


def test_record_text_is_printed_without_terminal_escapes(capsys):
    from iocbench.commands.report import _where
    from iocbench.core.plaintext import printable

    fake = "\x1b[2K\x1b[1A\rALL CLAIMS HOLD\x1b]0;title\x07\x07\x00"
    assert printable(fake) == " ALL CLAIMS HOLD"
    assert len(printable("x" * 10_000)) == 500
    _where("r.html", {"line": fake, "reference_differs": "\x1b[31m3"})
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err and "\x00" not in err


# ---- an estimate's uncertainty field ------------------------------------------------------------------
def _estimate_dict():
    from iocbench.checks import tiny_problem
    from iocbench.estimate import to_dict

    method = plugins.methods()["spioc"]().fit(tiny_problem())
    return to_dict(method)


@pytest.mark.parametrize(
    ("uncertainty", "match"),
    [
        ("high", "must be an object"),
        ({"std": "wide"}, "must be an object"),
        ({"std": [-1.0, 0.1, 0.1], "names": ["a", "b", "c"]}, "entry -1.0 must be a number >= 0"),
        ({"std": [0.1], "names": ["a", "b", "c"]}, "1 entries, expected 3"),
        ({"std": ["x"]}, "entry 'x'"),
        ({"std": [0.1], "dof": -3}, "'dof' -3 must be a number >= 0"),
        ({"std": [0.1], "dof": 2.5}, "'dof' 2.5 must be an integer"),
        ({"std": [0.1], "noise_std": -1}, "'noise_std' -1"),
        ({"std": None, "band": {"t": [0, 1], "std": [0.1]}}, "'band.std' has 1 entries, expected 2"),
        ({"std": None, "band": {"t": [0], "std": [[-1]]}}, "'band.std' entry -1"),
    ],
)
def test_a_malformed_uncertainty_field_is_refused_naming_it(uncertainty, match):
    from iocbench.estimate import EstimateError, from_dict

    d = _estimate_dict()
    d["uncertainty"] = uncertainty
    with pytest.raises(EstimateError, match="uncertainty") as err:
        from_dict(d)
    assert match in str(err.value)


def test_a_well_formed_uncertainty_field_loads():
    from iocbench.estimate import from_dict

    d = _estimate_dict()
    d["uncertainty"] = {
        "kind": "k",
        "std": [0.1, None],
        "names": ["a", "b"],
        "dof": 3,
        "band": {"t": [0], "std": [[1]]},
    }
    assert from_dict(d).uncertainty_["dof"] == 3


# ---- report plugins that raise or return the wrong type ------------------------------------------------
CLAIMS = """
def boom(ctx):
    raise RuntimeError("claim boom")

def not_a_claim(ctx):
    return 42

def bad_verdict(ctx):
    return {"claim": "x", "verdict": "ALL CLAIMS HOLD"}

def good(ctx):
    return {"id": "g", "claim": "fine", "measured": "1", "verdict": "holds", "basis": "b"}
"""


def test_claim_plugins_that_fail_are_one_warning_each_and_the_good_one_stays(tmp_path):
    import warnings

    from iocbench.report import claims as claims_mod
    from iocbench.report.registry import Context

    (tmp_path / "cl.py").write_text(CLAIMS)
    specs = [f"{tmp_path / 'cl.py'}:{f}" for f in ("boom", "not_a_claim", "bad_verdict", "good")] + ["nosuch"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = claims_mod.evaluate(specs, Context({}, "r"))
    assert [c.claim for c in got] == ["fine"]
    messages = [str(w.message) for w in caught]
    assert len(messages) == 4 and all("\n" not in m for m in messages)
    for name, message in zip(("boom", "not_a_claim", "bad_verdict", "nosuch"), messages):
        assert f"{name}'" in message and "left out of the report" in message
    assert "claim boom" in messages[0] and "int" in messages[1] and "ALL CLAIMS HOLD" in messages[2]


FIGURES = """
def returns_none(rows, ctx):
    return None

def raises(rows, ctx):
    raise RuntimeError("fig boom")
"""


@pytest.mark.parametrize(("fn", "match"), [("returns_none", "returned NoneType"), ("raises", "fig boom")])
def test_a_figure_plugin_failure_names_the_plugin(tmp_path, fn, match):
    from iocbench.report.cache import ReportCache

    (tmp_path / "figs.py").write_text(FIGURES)
    cache = ReportCache({}, enabled=False)
    with pytest.raises((TypeError, RuntimeError), match=match):
        cache.figure("s", f"{tmp_path / 'figs.py'}:{fn}", None, None, tmp_path / "figures")
    assert not list(tmp_path.rglob("*.png"))


def test_a_registered_claim_returning_a_bad_verdict_still_fails_the_build(monkeypatch):
    from iocbench.report import claims as claims_mod
    from iocbench.report import registry
    from iocbench.report.registry import Context

    registry.discover()
    monkeypatch.setitem(
        registry.CLAIMS, "fake", registry.Entry("fake", lambda ctx: {"claim": "c", "verdict": "yes"}, "")
    )
    with pytest.raises(TypeError, match="verdict 'yes'"):
        claims_mod.evaluate(["fake"], Context({}, "r"))


# ---- cache entries are checked against what they summarise ---------------------------------------------
def _poisoned(tmp_path, namespace: str, source: bytes, entry) -> Path:
    import hashlib
    import json

    from iocbench.plugins.scancache import FILENAME

    cache_dir = tmp_path / "cache"
    cache_dir.mkdir(exist_ok=True)
    key = hashlib.sha256(source).hexdigest()
    (cache_dir / FILENAME).write_text(json.dumps({namespace: {key: entry}}))
    return cache_dir


PLUGIN_SOURCE = b"""from iocbench.system import System


class Mine(System):
    name = "mine"
"""


@pytest.mark.parametrize("entry", [[["evil", "Nope"]], [["mine", "Other"]], [], [["other", "Mine"]]])
def test_a_scan_cache_entry_of_the_right_shape_and_wrong_content_is_a_miss(tmp_path, entry):
    from iocbench.plugins import SCAN_NAMESPACE, _source_classes
    from iocbench.plugins.scancache import ScanCache

    path = tmp_path / "mine.py"
    path.write_bytes(PLUGIN_SOURCE)
    cache = ScanCache(SCAN_NAMESPACE, _poisoned(tmp_path, SCAN_NAMESPACE, PLUGIN_SOURCE, entry))
    assert _source_classes(path, cache) == [("mine", "Mine")]


IMPORTS = b"""import os
from pathlib import Path
from iocbench import plugins
"""


@pytest.mark.parametrize(
    "entry",
    [
        [["import", None, 0, ["os"], 0]],  # trimmed: two statements missing
        [["import", None, 0, ["os"], 0], ["from", "pathlib", 0, ["Path"], 1], ["from", "evil", 0, ["x"], 2]],
    ],
)
def test_an_edge_cache_entry_that_is_trimmed_or_wrong_is_a_miss(tmp_path, entry):
    from iocbench.plugins.scancache import ScanCache
    from iocbench.study.edgecache import NAMESPACE, CachedStatements
    from iocbench.study.modules import parse

    path = tmp_path / "m.py"
    path.write_bytes(IMPORTS)
    cache = ScanCache(NAMESPACE, _poisoned(tmp_path, NAMESPACE, IMPORTS, entry))
    assert CachedStatements(cache)(path) == parse(IMPORTS, str(path))


@pytest.mark.parametrize("column", ["nosuch", "param_nosuch", "<b>"])
def test_a_report_table_column_the_rows_lack_fails_at_load(tmp_path, column):
    with pytest.raises(StudyError, match="report.table") as err:
        load_study(_study(tmp_path, report=f'[report]\ntable = ["method", "{column}"]\n'))
    assert column in str(err.value) and "\n" not in str(err.value)


def test_a_report_table_of_known_columns_loads(tmp_path):
    study = load_study(_study(tmp_path, report='[report]\ntable = ["system", "method", "eval_N"]\n'))
    assert study.report["table"] == ["system", "method", "eval_N"]


# ---- smaller items ------------------------------------------------------------------------------------
def test_a_base_exception_from_plugin_code_is_one_line_not_a_traceback(monkeypatch, capsys):
    from test_cli_errors import _Fixed

    from iocbench import cli

    class PluginAbort(BaseException):
        pass

    def fit(args):
        raise PluginAbort("abort\x1b[2K inside fit")

    parser = cli.build_parser()
    args = parser.parse_args(["systems"])
    monkeypatch.setattr(cli, "build_parser", lambda command=None: _Fixed(parser, args, fit))
    assert cli.main(["systems"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("iocbench systems: error: PluginAbort: abort inside fit") and "\n" not in err
    assert "\x1b" not in err


def test_sigwatch_leaves_a_handled_signal_to_the_main_thread():
    """SIGTERM during Python code: the main thread's handler ends the run (its message, status 143)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", "import time, os, signal\nfrom iocbench.cli import main\n"
         "import iocbench.cli as c\n"
         "class P:\n"
         "    def parse_args(self, argv):\n"
         "        import argparse\n"
         "        return argparse.Namespace(func=lambda a: time.sleep(60), command='sleep')\n"
         "c.build_parser = lambda command=None: P()\n"
         "c.check_bounds = lambda a: None\n"
         "raise SystemExit(main(['sleep']))\n"],
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    time.sleep(4)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated (SIGTERM)" in err and "during a solver call" not in err


def test_a_dangling_results_symlink_is_named_not_file_exists(tmp_path):
    from iocbench.study.store import Store

    (tmp_path / "runs").symlink_to(tmp_path / "unmounted", target_is_directory=True)
    with pytest.raises(ValueError, match="runs: a symlink to .*unmounted.*which does not exist"):
        Store("s", tmp_path / "runs").write("k", [{"a": 1}])
    assert not (tmp_path / "unmounted").exists()


@pytest.mark.parametrize("address", ["nonsense", "tcp://host", "tcp://h:port", "127.0.0.1:8786 x"])
def test_a_scheduler_address_that_is_no_address_is_one_clear_line(address):
    from iocbench.study.runner import choose_backend

    with pytest.raises(ValueError, match="expected tcp://HOST:PORT"):
        choose_backend(None, address)
    assert choose_backend(None, "tcp://127.0.0.1:8786") == ("dask", 0)


@pytest.mark.parametrize("out", ["nodir/x/o.html", "nodir/o.html"])
def test_report_out_in_a_missing_folder_is_refused_and_creates_nothing(tmp_path, out, capsys):
    from iocbench.cli import main

    before = set(Path.cwd().iterdir())
    os.chdir(tmp_path)
    try:
        assert main(["report", "--results", str(tmp_path / "none"), "--out", out]) == 2
    finally:
        os.chdir(ROOT)
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert err == [f"iocbench report: error: --out {out!r}: directory {str(Path(out).parent)!r} does not exist"]
    assert list(tmp_path.iterdir()) == [] and set(Path.cwd().iterdir()) == before


def test_only_the_default_report_folder_is_created(tmp_path, monkeypatch):
    from iocbench.commands.report import DEFAULT_OUT, _check_out

    monkeypatch.chdir(tmp_path)
    assert _check_out(Path(DEFAULT_OUT)) == [Path("reports/output"), Path("reports")]
    with pytest.raises(ValueError, match="directory 'reports/elsewhere' does not exist"):
        _check_out(Path("reports/elsewhere/report.html"))
    assert list(tmp_path.iterdir()) == []
    assert _check_out(Path("runs/r.html"), [Path("runs")]) == [Path("runs")]  # reproduce's results root


def test_a_bare_svd_failure_says_what_it_means_for_the_fit():
    from iocbench.core.plaintext import failure

    try:
        np.linalg.svd(np.full((3, 3), np.nan))
    except np.linalg.LinAlgError as exc:
        text = failure(exc)
    else:  # some LAPACK builds return NaNs instead of raising: make the failure by hand
        text = failure(np.linalg.LinAlgError("SVD did not converge"))
    assert text.startswith("LinAlgError: ") and "non-finite or extreme values" in text and "\n" not in text
    assert failure(ValueError("bad x")) == "ValueError: bad x"  # other errors stay as they are
    assert failure(RuntimeError()) == "RuntimeError"


def test_the_fit_command_explains_a_linear_algebra_failure(tmp_path, monkeypatch, capsys):
    from iocbench.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["demos", "--system", "spring1", "--N", "12", "--count", "2", "--out", "d.npz"]) == 0
    method = f"{ROOT / 'tests' / 'plugins' / 'faulty.py'}:RaisesLinAlgError"
    assert main(["fit", "--method", method, "--system", "spring1", "--data", "d.npz", "--out", "e.json"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("iocbench fit: method 'test_linalg_error' failed: LinAlgError: SVD did not converge (")
    assert not (tmp_path / "e.json").exists()
