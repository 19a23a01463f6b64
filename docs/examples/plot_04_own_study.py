"""
Your own study and its report
=============================

A study is a TOML file: systems, profiles, data sizes, noise and seeds (a list is a grid axis) and the
methods with their parameter grids. ``iocbench.api.run_study`` runs every cell that has no stored result
(so a second call runs nothing) and ``iocbench.api.build_report`` writes its report: the leaderboard, the
Friedman test with the critical-difference diagram, performance profiles and the result tables. The same
from the shell: ``iocbench run my_study.toml`` then ``iocbench report my_study.toml``.
"""

import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from iocbench.api import build_report, run_study

work = Path(tempfile.mkdtemp())
os.environ["IOCBENCH_CACHE_DIR"] = str(work / "cache")  # keep the figure cache of this example apart
study = work / "my_study.toml"
study.write_text(
    """
name = "my_study"
description = "constant weights against per-step weights on the single mass"
systems = ["spring1"]
profiles = ["nonlin1"]
Ts = 0.1
N = 20
D_train = 3
D_val = 2
D_test = 2
noise = [0.0, 0.01]
seeds = 2

[[methods]]
name = "spioc"

[[methods]]
name = "per-step-kkt"
"""
)
summary = run_study(study, results=work / "runs")
print(summary["total"], "cells,", summary["counts"])
print("run again:", run_study(study, results=work / "runs")["run"], "cells")

# %%
# The report is one self-contained HTML file with its figures beside it.
page = build_report(studies=[study], results=work / "runs", out=work / "my_study.html")
print(page.name, sorted(p.name for p in (work / "figures").glob("*.png")))

# %%
# Its critical-difference diagram, as the page shows it.
img = plt.imread(work / "figures" / "critical_difference_my_study.png")
fig, ax = plt.subplots(figsize=(8, 8 * img.shape[0] / img.shape[1]))
ax.imshow(img)
ax.set_axis_off()
