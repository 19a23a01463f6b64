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
from iocbench.atomic import write_text_atomic
from iocbench.report import claims as claims_mod
from iocbench.report import figures as F
from iocbench.report.registry import Context, get_figure
from iocbench.report.rows import ok_rows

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


def claims_html(table: pd.DataFrame, row_class: str = "claim", table_id: str = "claims") -> str:
    """The claims as an HTML table; the summary uses row class ``claim``, sections another."""
    rows = []
    for _, r in table.iterrows():
        cls = r["verdict"].replace(" ", "-")
        rows.append(
            f'<tr class="{row_class} {cls}"><td>{html.escape(r["claim"])}</td><td>{html.escape(r["measured"])}'
            f'</td><td><b>{html.escape(r["verdict"])}</b></td><td class="small">{html.escape(r["basis"])}</td></tr>'
        )
    return (
        f'<table id="{table_id}"><thead><tr><th>claim (paper)</th><th>measured</th><th>verdict</th>'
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
    ok = ok_rows(df, "eval" if {"eval_Ts", "eval_N"} & set(by) else "test")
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
    ok = ok_rows(df)
    ok = ok[ok["profile"] == profile] if not ok.empty else ok
    styles = Context({"_": df}).styles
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
            row.update({f"{styles[m].label} (mean over t)": v[j] for m, v in est.items()})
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
Errors are the paper's validation error e_v (eq. (9): forward-solve the shortest-path problem with
the estimated Theta(t) from each demonstration's endpoints, RMS of state and input deviations). Weight errors
are max |Theta_hat - Theta| over the test instants relative to max |Theta|. The scale of Theta is fixed by
one weight (x1 / phi1 at its true value), the paper's A(:,1) = v_alpha. Ts/N transfer rows re-evaluate the
estimate trained at Ts = 0.1 s, N = 60 on new demonstrations at the other Ts or N.</p>"""


def _figure_specs(study) -> list[str]:
    from iocbench.study.spec import resolve_spec

    return [resolve_spec(f, study.path.parent) for f in study.report.get("figures", [])]


def _claim_specs(study) -> list[str]:
    from iocbench.study.spec import resolve_spec

    return [resolve_spec(c, study.path.parent) for c in study.report.get("claims", [])]


def build_report(
    frames: dict,
    out: Path,
    perf: dict | None = None,
    extra_provenance: dict | None = None,
    title: str = "iocbench: reproduction of TTD-IOC (L4DC 2023)",
    studies: list | None = None,
) -> Path:
    """Write the report to ``out`` (an .html path); figures go to ``out.parent / 'figures'``.

    ``frames``: {role: result rows}; ``studies``: the studies whose ``[report]`` tables lay out the
    sections (default: the quick reproduction's). Each section draws its figures, decides its claims
    and shows its result table, all by name from the study file.
    """
    from iocbench.report.studies import report_studies

    out = Path(out)
    studies = report_studies("quick") if studies is None else studies
    figdir = out.parent / "figures"
    ctx = Context(frames)
    sections, all_claims = [], []
    for study in studies:
        rep = study.report
        role = rep["role"]
        rows = frames.get(role, pd.DataFrame())
        sctx = Context(frames, role, ctx.styles)
        figs = []
        for spec in _figure_specs(study):
            entry = get_figure(spec)
            drawn = entry.fn(rows, sctx)
            for suffix, fig in drawn.items() if isinstance(drawn, dict) else [("", drawn)]:
                stem = f"{entry.name}_{suffix}" if suffix else entry.name
                figs.append((stem, f"{entry.caption} {suffix}".strip(), F.save(fig, figdir / stem)[1]))
        claims = claims_mod.evaluate(_claim_specs(study), sctx)
        all_claims += claims
        table = summary_table(rows, [b for b in rep.get("table", []) if b in rows.columns]) if not rows.empty else None
        sections.append((study, figs, claims, table))
    perf = perf or {}
    perf_figs = []
    for stem, (fig, caption) in perf.get("figures", {}).items():
        perf_figs.append((stem, caption, F.save(fig, figdir / stem)[1]))

    claims = claims_mod.claims_table(all_claims)
    methods_t, systems_t = registry_tables()
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>",
        "<p>Generated by <code>iocbench report</code> from stored study results. Every number and verdict "
        "below is computed from those results.</p>",
        "<h2 id='claims-section'>The paper's claims, checked</h2>",
        claims_html(claims),
    ]
    for study, figs, sclaims, table in sections:
        rep = study.report
        parts.append(
            f"<h2 id='study-{html.escape(rep['role'])}'>{html.escape(rep.get('title') or study.description)}</h2>"
        )
        parts.append(
            f"<p class='small'>study <code>{html.escape(study.name)}</code>: {html.escape(study.description)}</p>"
        )
        if sclaims:
            parts.append(claims_html(claims_mod.claims_table(sclaims), "section-claim", f"claims-{rep['role']}"))
        for stem, caption, png in figs:
            parts.append(
                f"<figure id='fig-{stem}'>{_img(png, caption)}<figcaption>{html.escape(caption)} "
                f"<span class='small'>(figures/{stem}.svg)</span></figcaption></figure>"
            )
        if table is not None and not table.empty:
            parts.append(_table(table))
        if rep["role"] == "compare" and not frames.get("compare", pd.DataFrame()).empty:
            parts += [
                "<h3>Cost parameters (paper Table 1) and recovered weights</h3>",
                _table(cost_parameter_table(frames["compare"])),
            ]
    parts += ["<h2>Cell status</h2>", _table(status_table(frames))]
    if perf.get("html") or perf_figs:
        parts += ["<h2>Performance</h2>", perf.get("html", "")]
        for stem, caption, png in perf_figs:
            parts.append(
                f"<figure id='fig-{stem}'>{_img(png, caption)}<figcaption>{html.escape(caption)}</figcaption></figure>"
            )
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
    write_text_atomic(out, "\n".join(parts))
    return out
