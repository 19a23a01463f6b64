"""Study texts shared by the run tests (local and Dask): loaded with iocbench.plugins.load_object."""

from pathlib import Path

PLUGINS = Path(__file__).resolve().parent

# 12 cells: 2 profiles x 2 coupled (Ts, N) x 3 seeds, one extra evaluation horizon; ~0.15 s per fit.
TINY = f"""
name = "tiny-test"
systems = ["spring1"]
profiles = ["nonlin1", "constant"]
"Ts, N" = [[0.1, 20], [0.05, 30]]
D_train = 3
D_val = 2
D_test = 2
seeds = 3
evaluate = {{N = [40]}}
[[methods]]
name = "{PLUGINS / "lsq.py"}:ConstantLSQ"
sleep = 0.15
"""

# one method raising, one hanging, one SIGKILLing its own process, two well-behaved cells
MISBEHAVE = f"""
name = "misbehave"
systems = ["spring1"]
profiles = ["nonlin1"]
Ts = 0.1
N = 20
D_train = 2
D_val = 2
D_test = 2
seeds = 1
[[methods]]
name = "{PLUGINS / "misbehave.py"}:Raises"
[[methods]]
name = "{PLUGINS / "misbehave.py"}:Hangs"
[[methods]]
name = "{PLUGINS / "misbehave.py"}:SelfKill"
[[methods]]
name = "{PLUGINS / "lsq.py"}:ConstantLSQ"
ridge = [0.0, 0.1]
"""
