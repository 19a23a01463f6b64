"""The documentation's worked examples run as written: docs/extending.md ("Adding a system", "Adding a
method", the profile) and the Python API example of docs/api.md.

Each ```python block whose first line is ``# <file>.py`` is written to that file in a temporary
directory, and the ```bash block after it is run line by line through ``iocbench.cli.main`` there;
then the files are used through the Python API and their results checked.
"""

import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from iocbench import load_estimate
from iocbench.checks import check_method
from iocbench.cli import main
from iocbench.core.generate import generate_demos
from iocbench.core.problem import Problem
from iocbench.plugins import get_profile, get_system, method_class

DOCS = Path(__file__).resolve().parent.parent / "docs"
EXTENDING = DOCS / "extending.md"
API_PAGE = DOCS / "api.md"
BLOCK = re.compile(r"```(python|bash)\n(.*?)```", re.S)


def examples() -> dict[str, tuple[str, list[str]]]:
    """{file name: (python source, [iocbench command lines of the following bash block])}."""
    blocks = BLOCK.findall(EXTENDING.read_text())
    out = {}
    for (lang, code), nxt in zip(blocks, blocks[1:] + [("", "")]):
        first = code.splitlines()[0]
        if lang == "python" and re.fullmatch(r"# [\w.]+\.py", first):
            lines = [ln for ln in nxt[1].splitlines() if ln.startswith("iocbench ")] if nxt[0] == "bash" else []
            out[first[2:]] = (code, lines)
    return out


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    for name, (code, _) in examples().items():
        (tmp_path / name).write_text(code)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_lines(lines):
    for line in lines:
        assert main(shlex.split(line)[1:]) == 0, line


def test_extending_page_has_both_examples():
    ex = examples()
    assert {"my_pendulum.py", "my_method.py"} <= set(ex)
    assert all(lines for _, lines in ex.values())


def test_system_example(workdir):
    run_lines(examples()["my_pendulum.py"][1])
    est = load_estimate(workdir / "pend.json")
    assert est.diagnostics_["status"] == "ok"
    system = get_system(str(workdir / "my_pendulum.py") + ":DampedPendulum")
    assert system.features(np.zeros(2), np.zeros(1)).shape == (3, 1)
    # the goal-shifted feature is what the demonstrations were generated with: constant weights
    # of the same system are recovered exactly
    demos = generate_demos(system, get_profile("constant"), 0.1, 40, 6, seed=0)
    fit = method_class("spioc")().fit(Problem.build(system, demos))
    np.testing.assert_allclose(fit.theta([0.0])[0], [6.0, 1.0, 2.0], rtol=1e-6)


def test_method_example(workdir):
    assert (
        main(["demos", "--system", "sys1", "--profile", "constant", "--count", "4", "--N", "30", "--out", "train.npz"])
        == 0
    )
    run_lines(examples()["my_method.py"][1])
    with pytest.raises(ValueError, match="allow_path_plugins"):  # the estimate names the user's file
        load_estimate(workdir / "r.json")
    est = load_estimate(workdir / "r.json", allow_path_plugins=True)
    sys1 = get_system("sys1")
    truth = [sys1.weights[w] for w in sys1.weight_names]
    np.testing.assert_allclose(est.theta([0.0, 1.0]), [truth, truth], rtol=1e-4)
    cls = method_class(str(workdir / "my_method.py") + ":RidgeConstant")
    with pytest.raises(ValueError, match=r"ridge=-1\.0"):
        cls(ridge=-1.0)
    check_method(cls)  # the page's own example passes the public contract check


def test_profile_example_is_a_profile():
    """The extending page's profile block defines a Profile that a system can use."""
    blocks = BLOCK.findall(EXTENDING.read_text())
    code = next(c for lang, c in blocks if lang == "python" and "@profile(" in c)
    namespace = {}
    exec(compile(code, "docs/extending.md profile example", "exec"), namespace)
    wave = namespace["my_wave"]
    assert wave.name == "my_wave" and wave.formula == "2 + 0.5 cos(t)"
    theta = get_system("sys1").true_theta(wave, [0.0, np.pi])
    np.testing.assert_allclose(theta[:, get_system("sys1").weight_names.index("f3")], [2.5, 1.5])


def api_example() -> str:
    """The ```python block of docs/api.md before its first section."""
    text = API_PAGE.read_text()
    section = text[: text.index("\n## ")]
    blocks = [code for lang, code in BLOCK.findall(section) if lang == "python"]
    assert len(blocks) == 1
    return blocks[0]


def test_python_api_example_runs_verbatim(tmp_path, monkeypatch, capsys):
    import iocbench

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("IOCBENCH_RESULTS", str(tmp_path / "runs"))
    exec(compile(api_example(), "docs/api.md (Python API)", "exec"), {"__name__": "docs_api"})
    out = capsys.readouterr().out
    assert "(10, 61, 6) (10, 60, 3) (10, 60, 9)" in out
    assert "ttd.json: error on val.npz" in out and "spioc.json: error on val.npz" in out
    assert "0 stored rows of study tiny" in out
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    assert iocbench.load_estimate(tmp_path / "spioc.json").name == "spioc"
    for name in iocbench.__all__:
        if name != "__version__":
            assert getattr(iocbench, name).__doc__, name  # every public function documented


def test_python_dash_m_iocbench_is_the_command():
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "iocbench", "--help"], capture_output=True, text=True, check=False)
    assert res.returncode == 0 and "usage: iocbench" in res.stdout and "reproduce" in res.stdout


def test_composed_system_example(workdir):
    """The composed form: two systems of one plant and two costs; demos of the data defaults' N and Ts."""
    from iocbench.checks import check_system
    from iocbench.core.demofiles import load_demos

    run_lines(examples()["my_pendulum_parts.py"][1])
    goal, lazy = (load_demos(workdir / f) for f in ("goal.npz", "lazy.npz"))
    assert (goal.N, goal.Ts, lazy.N) == (40, 0.1, 40)
    spec = str(workdir / "my_pendulum_parts.py")
    a, b = get_system(spec + ":GoalPendulum"), get_system(spec + ":LazyPendulum")
    check_system(a)
    check_system(b)
    assert type(a.plant) is type(b.plant) and a.plant.params == b.plant.params  # one plant, two costs
    assert a.weights != b.weights and not np.array_equal(goal.u, lazy.u)
