"""The self-contained HTML report: figures inlined as PNG data URIs, no scripts, no fonts, no network.

``build_report(frames, out, ...)`` takes the result rows of each paper study (roles "compare", "E",
"transfer", "sliding", optional "solvers"), computes the claims table (:mod:`iocbench.report.claims`),
draws every figure (:mod:`iocbench.report.figures`, also saved as SVG and PNG beside the report) and
writes one HTML file.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import platform
from pathlib import Path

import numpy as np
import pandas as pd

from iocbench import plugins
from iocbench.report import claims as claims_mod
from iocbench.report import figures as F

CSS = """
body{font-family:sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #444}h2{margin-top:2em;border-bottom:1px solid #bbb}
table{border-collapse:collapse;font-size:0.85em;margin:0.6em 0}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:left}
th{background:#eee}figure{margin:1em 0}figcaption{font-size:0.9em;color:#444}img{max-width:100%}
.holds{background:#d9f2d9}.partly{background:#fff2cc}.does-not-hold{background:#f8d7da}.no-data{background:#eee}
code{background:#f4f4f4;padding:0 3px}.small{font-size:0.85em;color:#555}
"""


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


def _table(df: pd.DataFrame, **kw) -> str:
    return df.to_html(index=False, border=0, float_format=lambda x: f"{x:.3g}", escape=True, **kw)


def claims_html(table: pd.DataFrame) -> str:
    rows = []
    for _, r in table.iterrows():
        cls = r["verdict"].replace(" ", "-")
        rows.append(
            f'<tr class="claim {cls}"><td>{html.escape(r["claim"])}</td><td>{html.escape(r["measured"])}'
            f'</td><td><b>{html.escape(r["verdict"])}</b></td><td class="small">{html.escape(r["basis"])}</td></tr>'
        )
    return (
        '<table id="claims"><thead><tr><th>claim (paper)</th><th>measured</th><th>verdict</th>'
        "<th>how it is judged</th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
    )


def median_ci(values, level: float = 0.9) -> tuple[float, float, float]:
    """Distribution-free interval for the median from order statistics: (low, high, coverage).

    [x_(k), x_(n-k+1)] with the largest k whose binomial coverage 1 - 2 P(Bin(n, 1/2) < k) is at
    least ``level``; with too few values for that, the widest interval (min, max) and its coverage.
    """
    from scipy.stats import binom

    x = np.sort(np.asarray(values, dtype=float))
    n = x.size
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    k = 1
    while k + 1 <= (n + 1) // 2 and 1 - 2 * binom.cdf(k, n, 0.5) >= level:
        k += 1
    return float(x[k - 1]), float(x[n - k]), float(1 - 2 * binom.cdf(k - 1, n, 0.5))


def summary_table(
    df: pd.DataFrame, by: list[str], metrics=("val_error", "test_error", "weight_error_max", "fit_wall_s")
) -> pd.DataFrame:
    """Median and seed count of the metrics per group (ok rows of the training point only), with a
    distribution-free interval for the median test error (:func:`median_ci`)."""
    ok = df[(df["status"] == "ok") & (df["evaluated_on"] == "test")]
    if ok.empty:
        return pd.DataFrame()
    g = ok.groupby(by)
    out = g[list(metrics)].median().add_prefix("median ")
    out["seeds"] = g.size()
    if "test_error" in metrics:
        ci = g["test_error"].apply(lambda v: median_ci(v.dropna()))
        out["test_error interval (low, high, coverage)"] = [
            f"{lo:.3g}, {hi:.3g}, {cov:.0%}" if n > 1 else "one seed" for (lo, hi, cov), n in zip(ci, out["seeds"])
        ]
    return out.reset_index()


def status_table(frames: dict) -> pd.DataFrame:
    rows = []
    for role, df in frames.items():
        if df is None or df.empty:
            continue
        first = df[df["row"] == 0]
        for status, n in first["status"].value_counts().items():
            reasons = "; ".join(sorted(set(first[first["status"] == status]["reason"].astype(str)) - {""}))[:300]
            rows.append({"study": role, "status": status, "cells": int(n), "reasons": reasons})
    return pd.DataFrame(rows)


def cost_parameter_table(df: pd.DataFrame, profile: str = "theta_m1") -> pd.DataFrame:
    """Paper Table 'Cost parameters' next to the recovered weights (mean of Theta_hat over the training
    instants, median over seeds) per method, for ``profile``."""
    ok = df[(df["status"] == "ok") & (df["evaluated_on"] == "test") & (df["profile"] == profile)]
    rows = []
    for system in sorted(ok["system"].unique()):
        sysobj = plugins.get_system(system)
        g = ok[ok["system"] == system]
        est = {
            m: np.median([np.mean(json.loads(e)["theta"], axis=0) for e in gm["estimate"]], axis=0)
            for m, gm in g.groupby("method")
        }
        for j, w in enumerate(sysobj.weight_names):
            row = {"system": system, "weight": w, "paper": profile if w == sysobj.varying else sysobj.weights[w]}
            row.update({f"{F.LABELS.get(m, m)} (mean over t)": v[j] for m, v in est.items()})
            rows.append(row)
    return pd.DataFrame(rows)


def registry_tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    meths = [
        {
            "method": name,
            "parameters": json.dumps(cls.parameters),
            "extension": cls.extension,
            "doc": (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else "",
        }
        for name, cls in sorted(plugins.methods().items())
    ]
    syss = []
    for name, cls in sorted(plugins.systems().items()):
        s = cls()
        syss.append(
            {
                "system": name,
                "states": ", ".join(f"{a} [{u}]" for a, u in zip(s.state_names, s.state_units)),
                "inputs": ", ".join(f"{a} [{u}]" for a, u in zip(s.input_names, s.input_units)),
                "parameters": json.dumps(s.params),
                "weights": json.dumps(s.weights),
                "varying": s.varying,
                "x0 range": f"[{list(s.x0_low)}, {list(s.x0_high)}]",
            }
        )
    return pd.DataFrame(meths), pd.DataFrame(syss)


#: provenance columns that differ per worker process (kept in the results, not listed in the report)
PER_PROCESS = {"prov_pid"}


def provenance_table(frames: dict, extra: dict | None = None) -> pd.DataFrame:
    rows = {}
    for df in frames.values():
        if df is not None and not df.empty:
            for c in [c for c in df.columns if c.startswith("prov_") and c not in PER_PROCESS]:
                rows.setdefault(c[5:], set()).update(map(str, df[c].dropna().unique()))
    out = [{"item": k, "value": ", ".join(sorted(v))} for k, v in sorted(rows.items())]
    out.append({"item": "report generated", "value": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")})
    out.append(
        {"item": "report machine", "value": f"{platform.node()} {platform.machine()} {platform.python_version()}"}
    )
    for k, v in (extra or {}).items():
        out.append({"item": k, "value": str(v)})
    return pd.DataFrame(out)


PROTOCOL = """<p>Each grid cell is (system, profile, Ts, N, D_train/D_val/D_test, noise, seed, method,
method parameters). Demonstrations are Bellman segments: a forward problem over N + N steps with free
terminal state from x0 ~ U(x0 range), of which the first N steps are kept; times t_i = i Ts. Seeds derive
from the cell's data parameters, so all methods of a cell see the same demonstrations. Each method fits on
the training demonstrations through the shared KKT structure (terminal multiplier projected out,
lambda &ge; 0 for constraints active at the data); the validation demonstrations are used for model selection
(TTD-IOC's beta line search); <b>test</b> demonstrations, which no selection sees, give the held-out error.
Errors are the paper's validation error e_v (eq. validationerror: forward-solve the shortest-path problem with
the estimated Theta(t) from each demonstration's endpoints, RMS of state and input deviations). Weight errors
are max |Theta_hat - Theta| over the test instants relative to max |Theta|. The scale of Theta is fixed by
one weight (x1 / phi1 at its true value), the paper's A(:,1) = v_alpha. Ts/N transfer rows re-evaluate the
estimate trained at Ts = 0.1 s, N = 60 on new demonstrations at the other Ts or N.</p>"""


def build_report(
    frames: dict,
    out: Path,
    perf: dict | None = None,
    extra_provenance: dict | None = None,
    title: str = "iocbench: reproduction of TTD-IOC (L4DC 2023)",
) -> Path:
    """Write the report to ``out`` (an .html path); figures go to ``out.parent / 'figures'``."""
    out = Path(out)
    figdir = out.parent / "figures"
    figs = []

    def add(fig, stem, caption):
        png = F.save(fig, figdir / stem)[1]
        figs.append((stem, caption, png))

    compare = frames.get("compare", pd.DataFrame())
    add(
        F.fig_compare(compare),
        "compare",
        "Held-out error of every method on sys1 and sys2 for theta_m1..m3 "
        "(paper fig. 'Comparison between the validation errors'; log scale; dots are seeds, bars medians).",
    )
    add(
        F.fig_compare(compare, metric="val_error"),
        "compare_val",
        "The same on the validation demonstrations (which TTD-IOC's beta line search uses, as in the paper).",
    )
    add(
        F.fig_sliding_window(frames.get("sliding")),
        "sliding_window",
        "Sliding-window Kalman estimate as "
        "the nonlinearity of the profile grows (paper fig. 'the effect of increasing nonlinearity').",
    )
    add(
        F.fig_E(frames.get("E")),
        "effect_E",
        "Effect of the number of frequencies E when the truth has 2 (paper fig. 'The effect of varying E').",
    )
    add(
        F.fig_transfer(frames.get("transfer"), "Ts"),
        "transfer_Ts",
        "Estimates trained at Ts = 0.1 s, N = 60 "
        "evaluated on new demonstrations at other Ts (paper fig. 'varying in Ts').",
    )
    add(
        F.fig_transfer(frames.get("transfer"), "N"),
        "transfer_N",
        "The same for other horizons N (paper fig. 'varying in N').",
    )
    for system in ("sys1", "sys2"):
        add(
            F.fig_theta(compare, system),
            f"theta_{system}",
            f"Estimated vs true time-varying weight on {system} "
            "(seed 0; per-step and windowed estimates extended as each method states).",
        )
    add(F.fig_fit_time(compare), "fit_time", "Fit wall time of every method on the same cells.")
    add(
        F.fig_noise(frames.get("noise")),
        "noise",
        "Beyond the paper: every method under Gaussian observation "
        "noise on the recorded states and inputs (training, validation and test demos alike, so the error "
        "has a floor near the noise level), for several numbers of training demonstrations.",
    )
    perf = perf or {}
    for stem, (fig, caption) in perf.get("figures", {}).items():
        add(fig, stem, caption)

    claims = claims_mod.paper_claims(frames)
    methods_t, systems_t = registry_tables()
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>",
        "<p>Generated by <code>iocbench report</code> from stored study results. Every number and verdict "
        "below is computed from those results.</p>",
        "<h2 id='claims-section'>The paper's claims, checked</h2>",
        claims_html(claims),
        "<h2>Figures</h2>",
    ]
    for stem, caption, png in figs:
        parts.append(
            f"<figure id='fig-{stem}'>{_img(png, caption)}<figcaption>{html.escape(caption)} "
            f"<span class='small'>(figures/{stem}.svg)</span></figcaption></figure>"
        )
    parts.append("<h2>Cost parameters (paper Table) and recovered weights</h2>")
    if not compare.empty:
        parts.append(_table(cost_parameter_table(compare)))
    parts.append("<h2>Result tables</h2>")
    for role, by in (
        ("compare", ["system", "profile", "method"]),
        ("E", ["method", "E"]),
        ("sliding", ["method", "profile"]),
        ("solvers", ["system", "profile", "method", "param_solver"]),
        ("noise", ["D_train", "noise", "method"]),
    ):
        df = frames.get(role)
        if df is not None and not df.empty:
            by = [b for b in by if b in df.columns]
            parts += [f"<h3>{role}</h3>", _table(summary_table(df, by))]
    tr = frames.get("transfer")
    if tr is not None and not tr.empty:
        ok = tr[(tr["status"] == "ok")]
        t = ok.groupby(["profile", "method", "eval_Ts", "eval_N"])["eval_error"].median().reset_index()
        parts += ["<h3>transfer (error on new demonstrations at eval Ts / N)</h3>", _table(t)]
    parts += ["<h3>Cell status</h3>", _table(status_table(frames))]
    if perf.get("html"):
        parts += ["<h2>Performance</h2>", perf["html"]]
    parts += [
        "<h2>Methods</h2>",
        _table(methods_t),
        "<h2>Systems</h2>",
        _table(systems_t),
        "<h2>Protocol</h2>",
        PROTOCOL,
        "<h2>Provenance</h2>",
        _table(provenance_table(frames, extra_provenance)),
        "</body></html>",
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text("\n".join(parts), encoding="utf-8")
    tmp.replace(out)
    return out
