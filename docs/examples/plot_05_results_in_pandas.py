"""
Reading the results in pandas
=============================

``iocbench.study_results`` returns a study's stored rows as a pandas DataFrame: one row per cell and
evaluation, with the cell's parameters, the scores (``val_error``, ``test_error``: the paper's validation
error on held-out demonstrations; ``weight_error_max``: relative to ``max |Theta|``), the fit time
``fit_wall_s`` [s], the selected hyperparameters (``sel_*``) and the provenance (``prov_*``). Here: the
committed quick reference of the paper's comparison study, shipped with the package.
"""

import matplotlib.pyplot as plt

import iocbench
from iocbench.report.studies import reference_root

# all_rows=True: also the rows computed by an earlier version of the code (the reference's); by default only
# the rows whose cell key matches the current code are returned, which a new checkout may not have yet
df = iocbench.study_results("paper_compare_quick", results=reference_root("quick"), all_rows=True)
print(df.shape)
cols = ["system", "profile", "method", "seed", "test_error", "weight_error_max", "fit_wall_s"]
print(df[cols].head().to_string(float_format="%.3g"))

# %%
# Medians per method and system, as in the report's tables.
ok = df[df["status"] == "ok"]
table = ok.groupby(["system", "method"])[["test_error", "weight_error_max", "fit_wall_s"]].median()
print(table.to_string(float_format="%.3g"))

# %%
# Prediction error against weight error, every cell: a small prediction error does not mean the weights
# were found.
fig, ax = plt.subplots(figsize=(6, 4))
for method, rows in ok.groupby("method"):
    ax.scatter(rows["weight_error_max"], rows["test_error"], label=method, s=18)
ax.set(xscale="log", yscale="log", xlabel="max weight error (relative)", ylabel="held-out test error")
ax.legend(fontsize=7)
fig.tight_layout()
