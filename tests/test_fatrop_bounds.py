"""No fatrop call can hang: the commands on which fatrop 1.1.8 never returned end within 60 s with a
clean result or a one-line error, and a fatrop call that outlives its wall-time bound is a failed solve
with a status that the default path hands to Ipopt (iocbench.core.bounded_call)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import iocbench.core.fatrop_ocp as fatrop_ocp
from iocbench.core.generate import generate_demos
from iocbench.core.ocp import solve_shortest_path
from iocbench.plugins import get_system

pytestmark = pytest.mark.skipif(not fatrop_ocp.available(), reason="this CasADi build has no fatrop plugin")

EULER = f"{Path(__file__).parent / 'plugins' / 'quadrotor_euler.py'}:QuadrotorEuler"
CLI = [sys.executable, "-m", "iocbench"]

EULER_DEFAULT = f"""
import numpy as np
from iocbench.core.generate import generate_demos
from iocbench.core.ocp import solve_shortest_path
from iocbench.plugins import get_system
quad = get_system({EULER!r})
dm = generate_demos(quad, None, 0.1, 50, 3, seed=4)
for d in range(3):
    sol = solve_shortest_path(quad, 0.1, dm.x[d, 0], dm.x[d, -1], dm.theta[d])
    print(sol.solver, sol.status, float(np.abs(sol.X - dm.x[d]).max()))
"""


def test_the_euler_user_quadrotor_default_forward_solve_ends_at_the_demo():
    """fatrop never returned from the straight-line start here (the quaternion norm, which explicit
    Euler changes only at second order, made the end rows nearly dependent)."""
    out = subprocess.run([sys.executable, "-c", EULER_DEFAULT], capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split("\n")[:3]
    for line in lines:
        solver, status, err = line.split()
        assert status == "ok" and solver in ("fatrop", "ipopt") and float(err) < 1e-6, line


def test_a_one_milligram_quadrotor_demo_ends_within_a_minute(tmp_path):
    """fatrop looped in its inertia correction until a signal; now its call is abandoned after
    FATROP_WALL_TIME and Ipopt (bounded) decides: a demo file or a one-line error."""
    argv = ["demos", "--system", "quadrotor", "--N", "10", "--count", "1", "--param", "mass=1e-6", "--out", "d.npz"]
    out = subprocess.run([*CLI, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    if out.returncode == 0:
        assert (tmp_path / "d.npz").is_file()
    else:
        assert out.returncode == 1 and len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert out.stderr.startswith("iocbench demos: error:")


def test_a_fatrop_call_past_its_wall_time_is_a_failed_solve_and_auto_goes_to_ipopt(monkeypatch):
    quad = get_system(EULER)
    dm = generate_demos(quad, None, 0.1, 20, 1, seed=4)
    x0, xN, theta = dm.x[0, 0], dm.x[0, -1], dm.theta[0]
    monkeypatch.setattr(fatrop_ocp, "FATROP_WALL_TIME", 1e-6)  # no solve returns that fast
    fa = solve_shortest_path(quad, 0.1, x0, xN, theta, solver="fatrop")
    assert not fa.ok and fa.status == "fatrop: no result within 1e-06 s (abandoned)"
    assert np.all(np.isnan(fa.X))
    auto = solve_shortest_path(quad, 0.1, x0, xN, theta)
    assert (auto.solver, auto.status) == ("ipopt", "ok")
    assert np.abs(auto.X - dm.x[0]).max() < 1e-6
    monkeypatch.undo()
    again = solve_shortest_path(quad, 0.1, x0, xN, theta, solver="fatrop")  # a new solver object
    assert again.ok and np.abs(again.X - dm.x[0]).max() < 1e-6
