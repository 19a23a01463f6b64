"""CLI: ``iocbench systems`` / ``profiles`` listings, ``iocbench demos`` for the registered systems and
for a user system defined in a file outside the package (tests/plugins/damped_pendulum.py)."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iocbench.cli import main
from iocbench.core.demofiles import load_demos
from iocbench.core.kkt import build_kkt
from iocbench.plugins import get_profile, get_system

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = "tests/plugins/damped_pendulum.py:DampedPendulum"


def test_systems_listing(capsys):
    assert main(["systems", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert {"sys1", "sys2", "spring1"} <= set(rows)
    assert rows["sys1"]["varying"] == "f3" and rows["sys2"]["varying"] == "tau2"
    assert rows["sys2"]["parameters"]["g"] == 9.81
    assert rows["sys1"]["weights"]["x2dot"] == 8.0
    assert rows["sys1"]["u_high"] == [None, None, None]  # unbounded -> null in JSON
    assert main(["systems"]) == 0
    text = capsys.readouterr().out
    assert "sys2:" in text and "k1=1" in text and "phi1 [rad]" in text


def test_profiles_listing(capsys):
    assert main(["profiles", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["theta_m1"]["formula"] == "4 + 1.5 cos(2t) + 1.5 cos(3t)"
    assert {"constant", "theta_m2", "theta_m3", "nonlin0", "nonlin4"} <= set(rows)
    assert main(["profiles"]) == 0
    assert re.search(r"^theta_m3 +theta\(t\) = 4 \+ exp\(0\.2 t\)$", capsys.readouterr().out, re.M)


@pytest.mark.parametrize(
    "sname,profile,suffix", [("sys2", "theta_m1", ".csv"), ("spring1", "nonlin3", ".npz"), ("sys1", "theta_m2", ".npz")]
)
def test_demos_command(tmp_path, sname, profile, suffix):
    out = tmp_path / f"demos{suffix}"
    assert (
        main(
            [
                "demos",
                "--system",
                sname,
                "--profile",
                profile,
                "--Ts",
                "0.1",
                "--N",
                "30",
                "--count",
                "4",
                "--seed",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    system = get_system(sname)
    demos = load_demos(out, system=system)
    assert (demos.D, demos.N, demos.Ts) == (4, 30, 0.1)
    if suffix == ".csv":  # CSV holds no weights: take the true ones from the system
        theta = np.broadcast_to(system.true_theta(get_profile(profile), demos.t[0, :-1]), (4, 30, system.q)).copy()
    else:
        theta = demos.theta
    assert build_kkt(system, demos).residual(theta)["relative"].max() < 1e-8


def test_demos_with_params_and_noise(tmp_path):
    out = tmp_path / "box.npz"
    assert (
        main(
            [
                "demos",
                "--system",
                "sys1",
                "--N",
                "20",
                "--count",
                "3",
                "--noise",
                "0.01",
                "--param",
                "u_low=-0.3,-0.3,-0.3",
                "--param",
                "u_high=0.3,0.3,0.3",
                "--param",
                "k2=1.5",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    demos = load_demos(out)
    assert np.abs(demos.u).max() < 0.3 + 0.1  # box (plus noise)
    assert demos.D == 3


@pytest.mark.parametrize(
    "args",
    [
        ["--system", "nosuch"],
        ["--system", "sys1", "--profile", "nosuch"],
        ["--system", "sys1", "--param", "k1=abc"],
        ["--system", "sys1", "--param", "kk=1"],
        ["--system", "sys1", "--Ts", "-0.1"],
        ["--system", "sys1", "--N", "0"],
        ["--system", "sys1", "--noise", "-1"],
        ["--system", "tests/plugins/nosuch.py:X"],
    ],
)
def test_demos_errors_write_nothing(tmp_path, capsys, args):
    out = tmp_path / "d.npz"
    assert main(["demos", *args, "--out", str(out)]) != 0
    err = capsys.readouterr().err.strip()
    assert err.startswith("iocbench demos: error:") and "\n" not in err
    assert os.listdir(tmp_path) == []
    assert main(["demos", "--system", "sys1", "--out", str(tmp_path / "d.txt")]) != 0
    assert os.listdir(tmp_path) == []


def test_user_system_from_file_through_cli(tmp_path):
    """A damped pendulum (Euler, features (x - goal)^2) defined outside the package."""
    out = tmp_path / "pend.npz"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "iocbench.cli",
            "demos",
            "--system",
            PLUGIN,
            "--profile",
            "theta_m1",
            "--Ts",
            "0.1",
            "--N",
            "40",
            "--count",
            "5",
            "--seed",
            "1",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    system = get_system(str(ROOT / PLUGIN))
    assert system.name == "damped_pendulum" and system.discretization_ == "euler"
    demos = load_demos(out, system=system)
    assert demos.state_names == ("theta", "omega") and demos.D == 5
    # the recorded trajectories follow the explicit Euler map
    p = system.params
    x, u = demos.x, demos.u[..., 0]
    xdot = np.stack([x[:, :-1, 1], -p["g"] / p["l"] * np.sin(x[:, :-1, 0]) - p["c"] * x[:, :-1, 1] + u], -1)
    np.testing.assert_allclose(x[:, 1:], x[:, :-1] + 0.1 * xdot, atol=1e-12)
    kkt = build_kkt(system, demos)
    rel = kkt.residual(demos.theta)["relative"]
    assert rel.max() < 1e-8, rel
    assert kkt.residual(np.ones_like(demos.theta))["relative"].min() > 1e3 * rel.max()
    # the goal enters the features: a pendulum with another goal does not explain these demos
    other = get_system(str(ROOT / PLUGIN), goal=-0.4)
    assert build_kkt(other, demos).residual(demos.theta)["relative"].min() > 1e3 * rel.max()


def test_user_profile_from_file(tmp_path):
    out = tmp_path / "ramp.npz"
    spec = str(ROOT / "tests/plugins/damped_pendulum.py") + ":ramp"
    assert main(["demos", "--system", "sys1", "--profile", spec, "--N", "20", "--count", "2", "--out", str(out)]) == 0
    demos = load_demos(out)
    np.testing.assert_array_equal(demos.theta[0, :, -1], 2.0 + 0.5 * demos.t[0, :-1])
    assert build_kkt(get_system("sys1"), demos).residual(demos.theta)["relative"].max() < 1e-8
