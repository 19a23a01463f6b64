"""A figure and a claim that a study names by path in its [report] table (no edit to the report)."""

import matplotlib.pyplot as plt

from iocbench.report.rows import ok_rows


def fig_errors_by_seed(df, ctx):
    """Held-out test error of every cell against its seed (a figure given by path)."""
    ok = ok_rows(df)
    fig, ax = plt.subplots()
    for method, g in ok.groupby("method"):
        st = ctx.style(method)
        ax.plot(g["seed"], g["test_error"], marker=st.marker, color=st.color, label=st.label)
    ax.legend()
    return fig


def claim_every_cell_ok(ctx):
    """Every cell of the study finished."""
    df = ctx.rows
    n_ok = int((df["status"] == "ok").sum()) if not df.empty else 0
    verdict = "no data" if df.empty else ("holds" if n_ok == len(df) else "does not hold")
    return {
        "id": "every_cell_ok",
        "claim": "Every cell of the extension study finished",
        "measured": f"{n_ok} of {len(df)} rows ok",
        "verdict": verdict,
        "basis": "status of every row",
    }
