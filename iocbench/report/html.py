"""The self-contained HTML report: figures inlined as PNG data URIs, no scripts, no fonts, no network.

``build_report(frames, out, ...)`` takes the result rows of each study (by role), decides the claims
(:mod:`iocbench.report.claims`), draws every figure (:mod:`iocbench.report.figures`, also saved as SVG and
PNG beside the report) and renders the jinja2 templates in ``iocbench/report/templates/``: a header
(profile, commit, date, verdict counts), a sticky table of contents, one section per study in the
``[report]`` order of the study files (its claims, figures and tables together), then performance,
methods, systems, protocol and provenance.

Tables show method labels, numbers to 3 significant digits, parameters as key=value, no empty columns,
and tables longer than :data:`COLLAPSE_ROWS` rows collapsed (``<details>``).
"""

from __future__ import annotations

import base64
import datetime as _dt
import json
import math
import platform
import struct
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from iocbench import plugins
from iocbench.atomic import write_text_atomic
from iocbench.report import claims as claims_mod
from iocbench.report import figures as F
from iocbench.report.registry import Context, get_figure
from iocbench.report.rows import ok_rows

#: tables with more rows than this are collapsed by default
COLLAPSE_ROWS = 12
#: verdicts in the order the header counts them
VERDICTS = ("holds", "partly", "does not hold", "no data")
#: readable column names of the result tables
COLUMN_NAMES = {
    "method": "method",
    "system": "system",
    "profile": "profile",
    "param_E": "E",
    "param_solver": "solver",
    "eval_Ts": "evaluated at Ts [s]",
    "eval_N": "evaluated at N",
    "D_train": "training demos",
    "noise": "noise std",
    "N": "N [steps]",
    "Ts": "Ts [s]",
    "median val_error": "validation error (median)",
    "median test_error": "test error (median)",
    "median eval_error": "error at the new Ts / N (median)",
    "median weight_error_max": "max weight error (median)",
    "median fit_wall_s": "fit time [s] (median)",
    "seeds": "seeds",
}
INTERVAL = "test_error interval (low, high, coverage)"


# ---- small formatting helpers ------------------------------------------------------------------
def fmt_number(x) -> str:
    """3 significant digits; integers as integers; NaN/None as an en dash."""
    if x is None or (isinstance(x, float) and math.isnan(x)) or x is pd.NA:
        return "–"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        if float(x).is_integer() and abs(x) < 1e6:
            return str(int(x))
        return f"{float(x):.3g}"
    return str(x)


def key_values(params) -> str:
    """A parameter dict (or its JSON) as ``key=value, key=value``."""
    if isinstance(params, str):
        try:
            params = json.loads(params)
        except json.JSONDecodeError:
            return params
    if not isinstance(params, dict) or not params:
        return "–" if not params else str(params)
    return ", ".join(f"{k}={fmt_number(v) if isinstance(v, (int, float)) else v}" for k, v in params.items())


def _is_empty(series: pd.Series) -> bool:
    return series.map(lambda v: v is None or (isinstance(v, float) and math.isnan(v)) or str(v) in ("", "nan")).all()


def table_model(
    df: pd.DataFrame | None,
    caption: str = "",
    styles: dict | None = None,
    heading: str = "",
    note: str = "",
    table_id: str = "",
    collapse: int = COLLAPSE_ROWS,
) -> dict:
    """What the ``data_table`` template macro draws: readable columns, formatted cells, no empty columns,
    method ids shown as their labels, collapsed when longer than ``collapse`` rows."""
    df = pd.DataFrame() if df is None else df
    df = df[[c for c in df.columns if not _is_empty(df[c])]] if not df.empty else df
    if styles and "method" in df:
        df = df.assign(method=df["method"].map(lambda m: styles[m].label if m in styles else m))
    rows = []
    for rec in df.itertuples(index=False):
        cells = []
        for v in rec:
            num = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            cells.append({"text": fmt_number(v), "num": num})
        rows.append(cells)
    return {
        "columns": [COLUMN_NAMES.get(c, c) for c in df.columns],
        "rows": rows,
        "caption": caption,
        "collapsed": len(rows) > collapse,
        "heading": heading,
        "note": note,
        "id": table_id,
    }


def _png_size(path: Path) -> tuple[int, int]:
    with open(path, "rb") as fh:
        head = fh.read(24)
    return struct.unpack(">II", head[16:24])


#: CSS pixels per PNG pixel: every figure at one scale (the widest, two panels and a legend, fits the page),
#: so text has the same size in every figure
DISPLAY_SCALE = 0.7


def figure_model(stem: str, caption: str, png: Path, number: str) -> dict:
    """An inlined figure shown at :data:`DISPLAY_SCALE` of its pixel size."""
    w, h = _png_size(png)
    scale = DISPLAY_SCALE
    alt = caption.split(". ")[0].rstrip(".")
    return {
        "id": f"fig-{stem}",
        "stem": stem,
        "caption": caption,
        "alt": f"Figure: {alt}",
        "src": "data:image/png;base64," + base64.b64encode(png.read_bytes()).decode(),
        "width": round(w * scale),
        "height": round(h * scale),
        "number": number,
    }


# ---- tables computed from the rows --------------------------------------------------------------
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


DEFAULT_METRICS = ("val_error", "test_error", "weight_error_max", "fit_wall_s")


def _labels(values) -> str:
    """Counts of the non-empty labels of a text column, e.g. ``high x3, low x1`` ("" when none)."""
    counts = pd.Series([v for v in values if isinstance(v, str) and v]).value_counts()
    return ", ".join(f"{k} x{n}" for k, n in counts.items())


def summary_table(df: pd.DataFrame, by: list[str], metrics=None) -> pd.DataFrame:
    """Median and seed count of the metrics per group (ok rows of the training point only), with a
    distribution-free interval for the median test error (:func:`median_ci`) when a group has more
    than one seed (the interval column is left out when no group has).

    ``metrics``: the columns to show (a study's ``[report] metrics``; default :data:`DEFAULT_METRICS`);
    numeric ones as medians, text ones (e.g. ``sel_at_edge``) as counts of their labels; columns the
    rows lack are left out."""
    evaluated = "eval" if {"eval_Ts", "eval_N"} & set(by) else "test"
    ok = ok_rows(df, evaluated)
    if ok.empty:
        return pd.DataFrame()
    if metrics is None:
        metrics = DEFAULT_METRICS
        if evaluated == "eval":
            metrics = ("eval_error",) + tuple(m for m in metrics if m != "val_error" and m != "test_error")
    metrics = [m for m in metrics if m in ok.columns]
    numeric = {m: pd.to_numeric(ok[m], errors="coerce") for m in metrics}
    g = ok.assign(**{m: v for m, v in numeric.items() if v.notna().any()}).groupby(by)
    out = pd.DataFrame(index=g.size().index)
    for m in metrics:
        if numeric[m].notna().any():
            out[f"median {m}"] = g[m].median()
        else:
            out[m] = g[m].agg(_labels)
    out["seeds"] = g.size()
    if "test_error" in metrics and (out["seeds"] > 1).any():
        ci = g["test_error"].apply(lambda v: median_ci(v.dropna()))
        out[INTERVAL] = [
            f"{lo:.3g} to {hi:.3g} ({cov:.0%})" if n > 1 else "–" for (lo, hi, cov), n in zip(ci, out["seeds"])
        ]
    return out.reset_index()


def status_table(frames: dict) -> pd.DataFrame:
    rows = []
    for role, df in frames.items():
        if df is None or df.empty:
            continue
        first = df[df["row"] == 0]
        for status, n in first["status"].value_counts().items():
            reasons = "; ".join(sorted(set(first[first["status"] == status]["reason"].astype(str)) - {"", "nan"}))
            rows.append({"study": role, "status": status, "cells": int(n), "reasons": reasons[:300]})
    return pd.DataFrame(rows)


def cost_parameter_table(df: pd.DataFrame, profile: str = "theta_m1", styles: dict | None = None) -> pd.DataFrame:
    """Paper Table 'Cost parameters' next to the recovered weights (mean of Theta_hat over the training
    instants, median over seeds) per method, for ``profile``."""
    ok = ok_rows(df)
    ok = ok[ok["profile"] == profile] if not ok.empty else ok
    styles = styles or Context({"_": df}).styles
    rows = []
    for system in sorted(ok["system"].unique()):
        sysobj = plugins.get_system(system)
        g = ok[ok["system"] == system]
        est = {
            m: np.median([np.mean(json.loads(e)["theta"], axis=0) for e in gm["estimate"]], axis=0)
            for m, gm in g.groupby("method")
        }
        for j, w in enumerate(sysobj.weight_names):
            row = {
                "system": system,
                "weight": f"{w} [{F.weight_unit(sysobj, w)}]",
                "paper": f"{profile}(t)" if w == sysobj.varying else sysobj.weights[w],
            }
            row.update({f"{styles[m].label} (mean over t)": v[j] for m, v in est.items()})
            rows.append(row)
    return pd.DataFrame(rows)


def registry_tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    meths = [
        {
            "method": getattr(cls, "label", None) or name,
            "id": name,
            "model beyond the training instants": cls.extension,
            "parameters (defaults)": key_values(dict(cls.parameters)),
            "summary": (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else "",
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
                "parameters": key_values(s.params),
                "true weights": key_values(s.weights),
                "time-varying": s.varying,
                "x0 range": f"{list(s.x0_low)} .. {list(s.x0_high)}",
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
    out.append({"item": "report generated", "value": _now()})
    out.append(
        {"item": "report machine", "value": f"{platform.node()} {platform.machine()} {platform.python_version()}"}
    )
    for k, v in (extra or {}).items():
        out.append({"item": k, "value": str(v)})
    return pd.DataFrame(out)


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")


def verdict_counts(claims: pd.DataFrame) -> dict[str, int]:
    """{verdict: number of claims} over :data:`VERDICTS` (zeros included)."""
    got = Counter(claims["verdict"]) if not claims.empty else Counter()
    return {v: int(got.get(v, 0)) for v in VERDICTS}


def verdict_summary(claims: pd.DataFrame) -> str:
    """One line, e.g. ``7 claims: 6 hold, 1 partly, 0 do not hold, 0 no data``."""
    c = verdict_counts(claims)
    return (
        f"{sum(c.values())} claims: {c['holds']} hold, {c['partly']} partly, "
        f"{c['does not hold']} do not hold, {c['no data']} no data"
    )


def _commit(frames: dict) -> str:
    commits, dirty = set(), False
    for df in frames.values():
        if df is not None and not df.empty and "prov_git_commit" in df:
            commits |= {str(c) for c in df["prov_git_commit"].dropna().unique() if str(c)}
            if "prov_git_dirty" in df:
                dirty |= bool(df["prov_git_dirty"].fillna(False).astype(bool).any())
    if not commits:
        return "unknown"
    shown = ", ".join(sorted(c[:10] for c in commits))
    return shown + (" (with uncommitted changes)" if dirty else "")


def _claim_rows(table: pd.DataFrame, hrefs: dict | None = None) -> list[dict]:
    return [
        {
            "claim": r["claim"],
            "measured": r["measured"],
            "verdict": r["verdict"],
            "basis": r["basis"],
            "css": r["verdict"].replace(" ", "-"),
            "href": (hrefs or {}).get(r["id"]),
        }
        for _, r in table.iterrows()
    ]


def claims_html(table: pd.DataFrame, row_class: str = "claim", table_id: str = "claims") -> str:
    """The claims as an HTML table (the template macro ``claims_table``)."""
    macro = _env().get_template("macros.html.j2").module.claims_table
    return str(macro(_claim_rows(table), table_id, row_class))


def _figure_specs(study) -> list[str]:
    from iocbench.study.spec import resolve_spec

    return [resolve_spec(f, study.path.parent) for f in study.report.get("figures", [])]


def _claim_specs(study) -> list[str]:
    from iocbench.study.spec import resolve_spec

    return [resolve_spec(c, study.path.parent) for c in study.report.get("claims", [])]


def _env():
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("iocbench.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default_for_string=True, default=True),
        trim_blocks=False,
        lstrip_blocks=False,
        undefined=jinja2.StrictUndefined,
    )


def _paper_number(caption: str) -> str | None:
    """The paper's figure number a caption cites (``paper Fig. 3``), or None."""
    import re

    m = re.search(r"paper Fig\. (\d+)", caption)
    return m.group(1) if m else None


def _short(caption: str, words: int = 6) -> str:
    head = caption.split(" (")[0].split(";")[0].split(",")[0].rstrip(".")
    parts = head.split()
    return " ".join(parts[:words]) + (" ..." if len(parts) > words else "")


def _study_tables(study, rows: pd.DataFrame, frames: dict, styles: dict) -> list[dict]:
    rep = study.report
    if rows.empty:
        return []
    by = [b for b in rep.get("table", []) if b in rows.columns]
    table = summary_table(rows, by, rep.get("metrics") or None)
    one_seed = not table.empty and int(table["seeds"].max()) == 1
    if one_seed:
        table = table.drop(columns="seeds")
    note = (
        "One seed per cell in this profile: each number is one run, with no interval; the full profile "
        "gives several seeds and a distribution-free interval for the median."
        if one_seed
        else "Interval: distribution-free interval for the median test error from order statistics "
        "(coverage in brackets)."
    )
    out = [table_model(table, f"Results by {', '.join(COLUMN_NAMES.get(b, b) for b in by)}", styles, "Results", note)]
    if rep["role"] == "compare" and not frames.get("compare", pd.DataFrame()).empty:
        out.append(
            table_model(
                cost_parameter_table(frames["compare"], styles=styles),
                "True weights (paper table 'Cost parameters') and the recovered weights, mean of Theta_hat over "
                "the training instants, theta_m1",
                styles,
                "Cost parameters (paper Table 1) and recovered weights",
            )
        )
    return out


def build_report(
    frames: dict,
    out: Path,
    perf: dict | None = None,
    extra_provenance: dict | None = None,
    title: str = "iocbench: reproduction of TTD-IOC (L4DC 2023)",
    studies: list | None = None,
    summary: dict | None = None,
) -> Path:
    """Write the report to ``out`` (an .html path); figures go to ``out.parent / 'figures'``.

    ``frames``: {role: result rows}; ``studies``: the studies whose ``[report]`` tables lay out the
    sections (default: the quick reproduction's). Each section draws its figures, decides its claims
    and shows its result table, all by name from the study file. ``summary``: a dict to fill with
    {"verdicts": {verdict: count}, "line": one-line summary}.
    """
    from iocbench.report.studies import report_studies

    out = Path(out)
    studies = report_studies("quick") if studies is None else studies
    figdir = out.parent / "figures"
    ctx = Context(frames)
    extra = 0  # figures beyond the paper's are numbered A1, A2, ...
    sections, all_claims, hrefs, toc = [], [], {}, [{"id": "claims-section", "title": "The paper's claims"}]
    for study in studies:
        rep = study.report
        role = rep["role"]
        sid = f"study-{role}"
        rows = frames.get(role, pd.DataFrame())
        sctx = Context(frames, role, ctx.styles)
        section_title = rep.get("title") or study.description
        drawn_figs = []
        for spec in _figure_specs(study):
            entry = get_figure(spec)
            drawn = entry.fn(rows, sctx)
            for suffix, fig in drawn.items() if isinstance(drawn, dict) else [("", drawn)]:
                stem = f"{entry.name}_{suffix}" if suffix else entry.name
                caption = f"{entry.caption} ({suffix})" if suffix else entry.caption
                drawn_figs.append((stem, caption, F.save(fig, figdir / stem)[1]))
        figs = []
        for stem, caption, png in drawn_figs:
            paper = _paper_number(caption)
            if paper is None:
                extra += 1
            figs.append(figure_model(stem, caption, png, f"Fig. {paper}" if paper else f"Figure A{extra}"))
        sclaims = claims_mod.claims_table(claims_mod.evaluate(_claim_specs(study), sctx))
        all_claims.append(sclaims)
        hrefs.update({cid: f"#{sid}" for cid in sclaims["id"]})
        sections.append(
            {
                "id": sid,
                "role": role,
                "title": section_title,
                "study": study.name,
                "description": study.description,
                "claims": _claim_rows(sclaims),
                "figures": figs,
                "tables": _study_tables(study, rows, frames, ctx.styles),
            }
        )
        toc.append(
            {
                "id": sid,
                "title": section_title,
                "children": [{"id": f["id"], "title": f"{f['number']}: {_short(f['caption'])}"} for f in figs],
            }
        )
    perf = perf or {}
    perf_figs = [
        figure_model(stem, caption, F.save(fig, figdir / stem)[1], f"Figure A{extra + k + 1}")
        for k, (stem, (fig, caption)) in enumerate(perf.get("figures", {}).items())
    ]
    import markupsafe

    claims = pd.concat(all_claims, ignore_index=True) if all_claims else claims_mod.claims_table([])
    counts = verdict_counts(claims)
    if summary is not None:
        summary.update({"verdicts": counts, "line": verdict_summary(claims)})
    methods_t, systems_t = registry_tables()
    toc += [
        {"id": "performance", "title": "Performance"},
        {"id": "methods", "title": "Methods"},
        {"id": "systems", "title": "Systems"},
        {"id": "protocol", "title": "Protocol"},
        {"id": "provenance", "title": "Provenance", "children": [{"id": "cell-status", "title": "Cell status"}]},
    ]
    toc = [{"children": [], **item} for item in toc]
    n_cells = sum(int(df["key"].nunique()) for df in frames.values() if df is not None and not df.empty and "key" in df)
    header = {
        "profile": (extra_provenance or {}).get("profile", "-"),
        "commit": _commit(frames),
        "date": _now(),
        "cells": n_cells,
        "studies": sum(1 for df in frames.values() if df is not None and not df.empty),
        "verdict_line": verdict_summary(claims).split(":")[0],
        "verdicts": [{"name": v, "count": counts[v], "css": v.replace(" ", "-")} for v in VERDICTS],
    }
    html = (
        _env()
        .get_template("report.html.j2")
        .render(
            title=title,
            header=header,
            toc=toc,
            claims=_claim_rows(claims, hrefs),
            sections=sections,
            performance={"html": markupsafe.Markup(perf.get("html", "")), "figures": perf_figs},
            methods=table_model(methods_t, "Registered methods"),
            systems=table_model(systems_t, "Registered systems"),
            provenance=table_model(provenance_table(frames, extra_provenance), "Provenance", collapse=40),
            status=table_model(status_table(frames), "Cells by study and status"),
        )
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, html)
    return out
