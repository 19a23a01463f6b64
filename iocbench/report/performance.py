"""The report's performance section, computed from measured runs.

- the fast TTD-IOC solver (variable projection) against the paper-faithful joint Ipopt NLP on the same
  cells (study role "solvers"): fit time, speed-up, validation errors side by side;
- cost against N, D and E (study role "scaling", one-at-a-time around N = 60, D = 10, E = 2) on log-log
  axes with fitted slopes;
- the asv history (``.asv/results``, written by ``nox -s bench``) when present, read from asv's JSON
  (asv's own HTML loads scripts from the internet, so it is not embedded).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from iocbench.report import figures as F


def _ok(df):
    if df is None or df.empty:
        return pd.DataFrame()
    return df[(df["status"] == "ok") & (df["evaluated_on"] == "test")]


def solver_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per (system, profile, seed): fit time and validation error of each TTD solver, and the ratios."""
    ok = _ok(df)
    if ok.empty or "param_solver" not in ok:
        return pd.DataFrame()
    ok = ok[ok["method"] == "ttd-ioc"]
    wide = ok.pivot_table(
        index=["system", "profile", "seed"],
        columns="param_solver",
        values=["fit_wall_s", "val_error", "test_error"],
        aggfunc="first",
    )
    if ("fit_wall_s", "ipopt") not in wide or ("fit_wall_s", "varpro") not in wide:
        return pd.DataFrame()
    out = pd.DataFrame(
        {
            "ipopt fit [s]": wide[("fit_wall_s", "ipopt")],
            "varpro fit [s]": wide[("fit_wall_s", "varpro")],
            "speed-up (ipopt / varpro)": wide[("fit_wall_s", "ipopt")] / wide[("fit_wall_s", "varpro")],
            "ipopt val error": wide[("val_error", "ipopt")],
            "varpro val error": wide[("val_error", "varpro")],
            "val error ratio (varpro / ipopt)": wide[("val_error", "varpro")] / wide[("val_error", "ipopt")],
            "ipopt test error": wide[("test_error", "ipopt")],
            "varpro test error": wide[("test_error", "varpro")],
        }
    )
    return out.reset_index()


def scaling_table(df: pd.DataFrame) -> pd.DataFrame:
    """Tidy (method, N, D_train, E, N*D, fit_wall_s) of the scaling study's ok rows."""
    ok = _ok(df)
    if ok.empty:
        return pd.DataFrame()
    t = ok[["method", "N", "D_train", "param_E", "fit_wall_s"]].rename(columns={"param_E": "E"})
    t["N*D"] = t["N"] * t["D_train"]
    return t


def slopes(table: pd.DataFrame, base_N=60, base_D=10, base_E=2) -> pd.DataFrame:
    """Fitted log-log slope of fit time against N (D, E at base), D (N, E at base) and E, per method."""
    rows = []
    for method, g in table.groupby("method"):
        for axis, mask in (
            ("N", (g["D_train"] == base_D) & ((g["E"] == base_E) | g["E"].isna())),
            ("D_train", (g["N"] == base_N) & ((g["E"] == base_E) | g["E"].isna())),
            ("E", (g["N"] == base_N) & (g["D_train"] == base_D)),
        ):
            sub = g[mask].dropna(subset=[axis]).groupby(axis)["fit_wall_s"].median()
            if len(sub) >= 2:
                rows.append(
                    {
                        "method": method,
                        "against": axis,
                        "points": len(sub),
                        "slope": float(np.polyfit(np.log(sub.index.astype(float)), np.log(sub.values), 1)[0]),
                    }
                )
    return pd.DataFrame(rows)


def asv_table() -> pd.DataFrame:
    """The latest asv results (benchmark, params, value) if ``.asv/results`` exists, else empty."""
    try:
        from iocbench import perf

        return perf.latest(perf.load_results())
    except Exception:  # noqa: BLE001 - no asv results yet is normal
        return pd.DataFrame()


def performance_section(frames: dict) -> dict:
    """{"html": str, "figures": {stem: (Figure, caption)}} for :func:`iocbench.report.html.build_report`."""
    parts, figs = [], {}
    st = solver_table(frames.get("solvers"))
    parts.append("<h3>TTD-IOC: variable projection vs the paper's joint Ipopt NLP (same cells)</h3>")
    if st.empty:
        parts.append("<p>No solver-comparison results.</p>")
    else:
        parts.append(
            f"<p>Median speed-up {st['speed-up (ipopt / varpro)'].median():.1f}x; median validation "
            f"error ratio varpro / ipopt {st['val error ratio (varpro / ipopt)'].median():.3g}.</p>"
        )
        parts.append(st.to_html(index=False, border=0, float_format=lambda x: f"{x:.3g}"))
    sc = scaling_table(frames.get("scaling"))
    parts.append("<h3>Cost against N, D and E</h3>")
    if sc.empty:
        parts.append("<p>No scaling results.</p>")
    else:
        sl = slopes(sc)
        parts.append(sl.to_html(index=False, border=0, float_format=lambda x: f"{x:.2f}"))
        base = sc[(sc["E"].isna()) | (sc["E"] == 2)]
        figs["scaling_ND"] = (
            F.fig_loglog(base, "N*D", "fit_wall_s", "method", "fit time vs N*D (sys1)"),
            "Fit wall time [s] against N*D on log-log axes, slope fitted per method.",
        )
    asv = asv_table()
    parts.append("<h3>asv benchmarks (latest run)</h3>")
    if asv.empty:
        parts.append("<p>No asv results in .asv/results; run <code>nox -s bench</code>.</p>")
    else:
        parts.append(asv.to_html(index=False, border=0, float_format=lambda x: f"{x:.3g}"))
    return {"html": "\n".join(parts), "figures": figs}
