"""The self-contained HTML report: figures inlined as PNG data URIs, no scripts, no fonts, no network.

``build_report(frames, out, ...)`` takes the result rows of each study (by role), decides the claims
(:mod:`iocbench.report.claims`), draws every figure (:mod:`iocbench.report.figures`, also saved as SVG and
PNG beside the report) and renders the jinja2 templates in ``iocbench/report/templates/``: a header
(profile, commit, date, verdict counts of the paper's claims, a smoke-run banner), a sticky table of
contents, the leaderboards (:mod:`iocbench.report.board`), the quick run's verdicts beside the committed
reference's, the claims, one section per study in the ``[report]`` order of the study files (its
claims, figures and tables together), then performance, methods, systems, protocol and provenance.
Figures, claims and computed tables go through :mod:`iocbench.report.cache` (unchanged inputs: reused).

Tables show method labels, numbers to 3 significant digits, parameters as key=value, no empty columns,
a CSV download (a data URI, no script), every table at its full height (never in a vertical scroll box),
tables longer than :data:`iocbench.report.tables.COLLAPSE_ROWS` rows folded (``<details>``, printed in
full by the print stylesheet). Claims are one verdict line each, the rules that judge them folded under
them. Figures are numbered ``Fig. 1``, ``Fig. 2``, ... in page order; a figure the paper has says "the
paper's Fig. n" in its caption.
"""

from __future__ import annotations

import base64
import json
import struct
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from iocbench.atomic import write_text_atomic
from iocbench.report import claims as claims_mod
from iocbench.report.registry import Context
from iocbench.report.tables import (
    COLUMN_NAMES,
    cost_parameter_table,
    now_utc,
    provenance_table,
    registry_tables,
    status_table,
    study_plugins,
    summary_table,
    table_model,
)

#: verdicts in the order the header counts them
VERDICTS = ("holds", "partly", "does not hold", "no data")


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


def verdict_counts(claims: pd.DataFrame) -> dict[str, int]:
    """{verdict: number of claims} over :data:`VERDICTS` (zeros included)."""
    got = Counter(claims["verdict"]) if not claims.empty else Counter()
    return {v: int(got.get(v, 0)) for v in VERDICTS}


#: how a count reads with each verdict ("1 holds", "2 hold")
_PLURAL = {"holds": "hold", "does not hold": "do not hold"}


def pill_text(verdict: str, count: int) -> str:
    """``2 hold``, ``1 holds``, ``0 do not hold``, ``3 partly``, ``1 no data``."""
    return f"{count} {verdict if count == 1 else _PLURAL.get(verdict, verdict)}"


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


#: claim columns the verdict lines and the rules show by name; any other non-empty column of a claims row
#: (e.g. an adjusted p-value) is listed under the claim's rule as ``name: value``
_CLAIM_SHOWN = {"id", "claim", "quote", "section", "measured", "verdict", "basis", "kind", "p", "p_holm"}


def _cell(v) -> str:
    from iocbench.report.tables import fmt_number

    if v is None or (isinstance(v, float) and v != v):
        return ""
    return fmt_number(v) if not isinstance(v, str) else v


#: characters of the measured numbers shown on a claim's verdict line (the whole text is under its rule)
HEADLINE = 70


def headline(measured: str, width: int = HEADLINE) -> str:
    """The measured numbers' first clauses (up to a ``;``; a clause too short to say anything, such as
    ``median TTD vs spIOC``, takes the next one with it), cut at a word to ``width`` characters with an
    ellipsis; the whole text is shown under the claim's rule."""
    clauses = measured.split("; ")
    first, n = clauses[0], 1
    while len(first) < 30 and n < len(clauses):
        first, n = f"{first}; {clauses[n]}", n + 1
    cut = first if len(first) <= width else first[:width].rsplit(" ", 1)[0].rstrip(",:;(") + " …"
    return cut + (" …" if cut == first and n < len(clauses) else "")


def _claim_rows(table: pd.DataFrame, hrefs: dict | None = None) -> list[dict]:
    """The template's claim rows: one line each (verdict, claim, measured) and the rule that judges it
    (quote, section, basis, and every further column the claims rows carry)."""
    out = []
    for _, r in table.iterrows():
        verdict = _cell(r.get("verdict")) or "no data"
        out.append(
            {
                "claim": _cell(r.get("claim")),
                "quote": _cell(r.get("quote")),
                "section": _cell(r.get("section")),
                "measured": _cell(r.get("measured")),
                "headline": headline(_cell(r.get("measured"))),
                "verdict": verdict,
                "p": claims_mod.p_text(r.get("p"), r.get("p_holm")),
                "basis": _cell(r.get("basis")),
                "css": verdict.replace(" ", "-"),
                "href": (hrefs or {}).get(r.get("id")),
                "extra": [
                    {"name": str(k), "value": _cell(v)}
                    for k, v in r.items()
                    if k not in _CLAIM_SHOWN and _cell(v) not in ("", "–")
                ],
            }
        )
    return out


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


class FigureNumbers:
    """``Fig. 1``, ``Fig. 2``, ... in the order the report shows its figures (leaderboards, study sections,
    performance); a figure the paper has keeps the paper's number in its caption (``the paper's Fig. 3``)."""

    def __init__(self) -> None:
        self.n = 0

    def next(self) -> str:
        self.n += 1
        return f"Fig. {self.n}"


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


class FigureProgress:
    """``figure k/n: name (drawn|cached, s)`` lines on a stream (None: silent)."""

    def __init__(self, total: int, stream=None):
        self.total, self.done, self.stream = total, 0, stream
        self.lock = threading.Lock()  # ticks come from the build and from the drawing pool's thread

    def tick(self, name: str, cached: bool, seconds: float) -> None:
        with self.lock:
            self.done += 1
            if self.stream is not None:
                how = "cached" if cached else f"drawn in {seconds:.1f} s"
                print(f"  figure {self.done}/{self.total}: {name} ({how})", file=self.stream, flush=True)


def _plugin_failed(kind: str, spec: str, exc: BaseException) -> None:
    """One warning line naming the figure plugin (path/to/file.py:function) that failed; it is left out
    and the report goes on (a registered figure of the suite that fails still fails the build)."""
    import warnings

    from iocbench.core.plaintext import printable

    warnings.warn(
        f"{kind} {spec!r} failed ({type(exc).__name__}: {printable(exc, 300)}); left out of the report", stacklevel=2
    )


def _drawer(cache, figdir: Path, bar: FigureProgress, pool=None):
    """draw(stem, spec, rows, ctx) -> (caption, [(suffix, png)]): from ``pool`` (a
    :class:`~iocbench.report.figurepool.FigurePool`, which ticks the progress itself) if it drew the figure,
    else through the cache, ticking the progress."""

    def draw(stem, spec, rows, ctx):
        got = pool.take(stem) if pool is not None else None
        if got is not None:
            cache.misses += 1
            return got
        t0, hits = time.perf_counter(), cache.hits
        out = cache.figure(stem, spec, rows, ctx, figdir)
        bar.tick(stem, cache.hits > hits, time.perf_counter() - t0)
        return out

    return draw


def _section_figures(study, frames: dict, ctx: Context, paper: bool) -> list[tuple]:
    """(stem, spec, rows, ctx) of every figure of ``study``'s section, in drawing order."""
    role = study.report["role"]
    rows, sctx = frames.get(role, pd.DataFrame()), Context(frames, role, ctx.styles, ctx.specs)
    out = []
    for spec in _figure_specs(study):
        name = spec.rpartition(":")[2]
        out.append((name if paper else f"{name}_{role}", spec, rows, sctx))
    return out


def _board_figures(study, frames: dict, ctx: Context) -> list[tuple]:
    """(stem, spec, rows, ctx) of the leaderboard figures of ``study`` (as :func:`_leaderboard` draws them)."""
    role = study.report["role"]
    rows, bctx = frames.get(role, pd.DataFrame()), Context(frames, role, ctx.styles, ctx.specs)
    from iocbench.report import board

    return [(f"{name}_{role}", name, rows, bctx) for name in board.FIGURES]


def _leaderboard(study, rows: pd.DataFrame, ctx: Context, draw, cache, numbers: FigureNumbers) -> dict | None:
    """The leaderboard section model of one study (None without rows)."""
    from iocbench.report import board

    key = f"lb-{ctx.role}"
    model = cache.value(
        f"leaderboard_{ctx.role}",
        lambda: {
            "tables": board.leaderboard_tables(rows, key, study.report),
            "friedman": board.friedman_text(rows, study.report),
        },
    )
    tables = model["tables"]
    if not tables:
        return None
    figs = []
    for name in board.FIGURES:
        caption, drawn = draw(f"{name}_{ctx.role}", name, rows, ctx)
        for _suffix, png in drawn:
            figs.append(figure_model(png.stem, caption, png, numbers.next()))
    title = study.report.get("title") or study.description or study.name
    return {
        "id": f"leaderboard-{ctx.role}",
        "title": f"Leaderboard: {title}",
        "study": study.name,
        "tables": tables,
        "friedman": model["friedman"],
        "figures": figs,
    }


def _jsonable(claims: list[dict]) -> list[dict]:
    """Claim rows with plain values (numpy scalars as Python numbers, anything else as text)."""
    out = []
    for c in claims:
        row = {}
        for k, v in c.items():
            if hasattr(v, "item") and not isinstance(v, (str, bytes)):
                v = v.item()
            row[k] = v if v is None or isinstance(v, (str, int, float, bool)) else str(v)
        out.append(row)
    return out


def reference_comparison(claims: pd.DataFrame, reference: pd.DataFrame) -> dict:
    """This report's verdicts and measured numbers beside the committed reference's, by claim id,
    differences flagged; the template's ``comparison`` model."""
    ref = reference.set_index("id") if not reference.empty else pd.DataFrame(columns=["verdict", "measured"])
    rows = []
    for r in claims.itertuples(index=False):
        has = r.id in ref.index
        rv = ref.loc[r.id, "verdict"] if has else "not in the reference"
        rows.append(
            {
                "claim": r.claim,
                "verdict (this run)": r.verdict,
                "verdict (reference)": rv,
                "differs": "DIFFERS" if rv != r.verdict else "",
                "measured (this run)": r.measured,
                "measured (reference)": ref.loc[r.id, "measured"] if has else "–",
            }
        )
    df = pd.DataFrame(rows, columns=["claim", "verdict (this run)", "verdict (reference)", "differs",
                                     "measured (this run)", "measured (reference)"])  # fmt: skip
    n_diff = int((df["differs"] != "").sum())
    return {
        "title": "This run beside the committed quick reference",
        "note": f"{n_diff} of {len(df)} verdicts differ from the committed quick reference's "
        "(results/reference/quick, made by the same profile); a difference means the code or the machine "
        "changed a result beyond the tie tolerance.",
        "differ": n_diff,
        "table": table_model(
            df,
            "Verdicts and measured numbers: this run and the committed quick reference",
            table_id="reference-verdicts",
            collapse=60,
        ),  # fmt: skip
    }


def _run_name(study) -> str:
    """What ``iocbench run`` takes for the study: its shipped name, else its path."""
    from iocbench.study.spec import shipped

    return study.name if shipped().get(study.name) == study.path else str(study.path)


def build_report(
    frames: dict,
    out: Path,
    perf: dict | None = None,
    extra_provenance: dict | None = None,
    title: str = "iocbench: reproduction of TTD-IOC (L4DC 2023)",
    studies: list | None = None,
    summary: dict | None = None,
    paper: bool = True,
    leaderboards: list[str] | None = None,
    progress=None,
    cache: bool = True,
    banner: dict | None = None,
    reference_claims: pd.DataFrame | Callable[[], pd.DataFrame] | None = None,
    workers: int | None = None,
) -> Path:
    """Write the report to ``out`` (an .html path); figures go to ``out.parent / 'figures'``.

    ``frames``: {role: result rows}; ``studies``: the studies whose ``[report]`` tables lay out the
    sections (default: the quick reproduction's). Each section draws its figures, decides its claims
    and shows its result table, all by name from the study file. ``summary``: a dict to fill with
    {"verdicts": {verdict: count}, "line": one-line summary}. ``paper``: the paper reproduction (its
    claims and verdict counts head the report); ``leaderboards``: the roles that get a leaderboard at
    the top (default: the paper's comparison study, or every study when not ``paper``);
    ``progress``: a stream told about every figure; ``cache``: reuse figures whose rows and drawing
    code are unchanged (:mod:`iocbench.report.cache`); ``banner``: {"title", "text"} shown under the
    header; ``reference_claims``: the claims of the committed reference (or a function giving them, called
    while the figures are drawn), shown beside this report's (:func:`reference_comparison`) after the
    leaderboards; ``workers``: processes drawing the figures
    (default: the CPUs, at most 4; 1 draws them in this process; :mod:`iocbench.report.figurepool`).
    """
    from iocbench.report.cache import ReportCache
    from iocbench.report.figurepool import FigurePool, default_workers
    from iocbench.report.studies import report_studies

    out = Path(out)
    studies = report_studies("quick") if studies is None else studies
    figdir = out.parent / "figures"
    ctx = Context(frames, specs={k: v for s in studies for k, v in getattr(s, "resolved", {}).items() if ":" in v})
    if leaderboards is None:
        roles = [s.report["role"] for s in studies]
        leaderboards = [r for r in roles if r == "compare"] if paper else roles
    perf = perf or {}
    n_figs = sum(len(_figure_specs(s)) for s in studies) + len(perf.get("figures", {}))
    n_figs += 2 * sum(1 for s in studies if s.report["role"] in leaderboards)
    bar = FigureProgress(n_figs, progress)
    store = ReportCache(frames, enabled=cache)
    jobs = {study.name: _section_figures(study, frames, ctx, paper) for study in studies}
    first = [j for study in studies if study.report["role"] in leaderboards for j in _board_figures(study, frames, ctx)]
    with FigurePool(first + [j for js in jobs.values() for j in js], store, figdir,
                    default_workers() if workers is None else workers,
                    on_done=lambda stem, s: bar.tick(stem, False, s)) as pool:  # fmt: skip
        draw = _drawer(store, figdir, bar, pool)
        boards, numbers = [], FigureNumbers()
        for study in studies:
            role = study.report["role"]
            if role in leaderboards:
                bctx = Context(frames, role, ctx.styles, ctx.specs)
                b = _leaderboard(study, frames.get(role, pd.DataFrame()), bctx, draw, store, numbers)
                if b is not None:
                    boards.append(b)
        sections, all_claims, hrefs = [], [], {}
        toc = [{"id": b["id"], "title": b["title"]} for b in boards]
        if reference_claims is not None:
            toc.append({"id": "reference-comparison", "title": "Beside the committed reference"})
        claims_toc = len(toc)
        for study in studies:
            rep = study.report
            role = rep["role"]
            sid = f"study-{role}"
            rows = frames.get(role, pd.DataFrame())
            sctx = Context(frames, role, ctx.styles, ctx.specs)
            section_title = rep.get("title") or study.description
            drawn_figs = []
            for stem, spec, _rows, fctx in jobs[study.name]:
                try:
                    caption0, drawn = draw(stem, spec, rows, fctx)
                except Exception as exc:  # noqa: BLE001 - a plugin's figure: one line, the report goes on
                    if ":" not in spec:
                        raise  # a registered figure of the suite failing is a bug: the build fails
                    _plugin_failed("figure", spec, exc)
                    continue
                for suffix, png in drawn:
                    caption = f"{caption0} ({suffix})" if suffix else caption0
                    drawn_figs.append((png.stem, caption, png))
            figs = [figure_model(stem, cap, png, numbers.next()) for stem, cap, png in drawn_figs]
            specs = _claim_specs(study)
            sclaims = claims_mod.claims_table(
                store.value(
                    f"claims_{role}_{json.dumps(specs)}",
                    lambda specs=specs, sctx=sctx: _jsonable([c.row() for c in claims_mod.evaluate(specs, sctx)]),
                    ";".join(specs),
                ),
                correct=False,  # Holm's correction runs once, across each claims table of the report (below)
            )
            all_claims.append(sclaims)
            hrefs.update({cid: f"#{sid}" for cid in sclaims["id"]})
            sections.append(
                {
                    "id": sid,
                    "role": role,
                    "title": section_title,
                    "study": study.name,
                    "run": _run_name(study),
                    "description": study.description,
                    "claims": _claim_rows(sclaims),
                    "figures": figs,
                    "tables": store.value(
                        f"tables_{role}_{json.dumps([rep.get('table'), rep.get('metrics')])}",
                        lambda study=study, rows=rows: _study_tables(study, rows, frames, ctx.styles),
                    ),
                }
            )
            toc.append(
                {
                    "id": sid,
                    "title": section_title,
                    "children": [{"id": f["id"], "title": f"{f['number']}: {_short(f['caption'])}"} for f in figs],
                }
            )
        perf_figs = []
        if perf.get("figures"):
            from iocbench.report import figures as F
        for stem, (fig, caption) in perf.get("figures", {}).items():
            t0 = time.perf_counter()
            perf_figs.append(figure_model(stem, caption, F.save(fig, figdir / stem)[1], numbers.next()))
            bar.tick(stem, False, time.perf_counter() - t0)
        import markupsafe

        claims = claims_mod.claims_table(pd.concat(all_claims, ignore_index=True) if all_claims else [])
        start = 0  # each section shows its rows of the corrected tables (a family: the report's claims of one kind)
        for section, part in zip(sections, all_claims):
            section["claims"] = _claim_rows(claims.iloc[start : start + len(part)])
            start += len(part)
        if paper or not claims.empty:
            title_c = "The paper's claims" if paper else "Checks of the study files"
            toc.insert(claims_toc, {"id": "claims-section", "title": title_c})
        if callable(reference_claims):  # computed here, while the figure processes draw
            reference_claims = reference_claims()
        comparison = reference_comparison(claims, reference_claims) if reference_claims is not None else None
        counts = verdict_counts(claims)
        if summary is not None:
            line = "; ".join(
                f"{claims_mod.KIND_TITLES[k].lower()}: {verdict_summary(r)}"
                for k, r in claims_mod.by_kind(claims).items()
            )
            summary.update({"verdicts": counts, "line": line if paper else ""})
            summary["leaderboards"] = [b["id"] for b in boards]
            summary["no_data"] = [
                {"claim": r["claim"], "why": r["measured"] or r["basis"]}
                for r in _claim_rows(claims)
                if r["verdict"] == "no data"
            ]
            if comparison is not None:
                summary["reference_differs"] = comparison["differ"]
        from iocbench.report.cache import plugins_digest

        extra = study_plugins(studies)
        methods_m, systems_m = store.value(
            f"registry_{plugins_digest()}_{json.dumps([[s for s, _ in e] for e in extra])}",
            lambda: [
                table_model(t, c)
                for t, c in zip(registry_tables(*extra), ("Methods: registered and the studies' own", "Systems"))
            ],
        )
        toc += [{"id": "performance", "title": "Performance"}] if paper else []
        toc += [
            {"id": "methods", "title": "Methods"},
            {"id": "systems", "title": "Systems"},
            {"id": "protocol", "title": "Protocol"},
            {"id": "provenance", "title": "Provenance", "children": [{"id": "cell-status", "title": "Cell status"}]},
        ]
        toc = [{"children": [], **item} for item in toc]
        n_cells = sum(
            int(df["key"].nunique()) for df in frames.values() if df is not None and not df.empty and "key" in df
        )
        header = {
            "profile": (extra_provenance or {}).get("profile", "-"),
            "commit": _commit(frames),
            "date": now_utc(),
            "cells": n_cells,
            "studies": sum(1 for df in frames.values() if df is not None and not df.empty),
            "verdict_line": verdict_summary(claims).split(":")[0],
            "verdicts": [
                {"name": v, "count": counts[v], "text": pill_text(v, counts[v]), "css": v.replace(" ", "-")}
                for v in VERDICTS
            ],
            "groups": [
                {
                    "title": claims_mod.KIND_TITLES[kind],
                    "line": verdict_summary(rows).split(":")[0],
                    "verdicts": [
                        {"name": v, "count": n, "text": pill_text(v, n), "css": v.replace(" ", "-")}
                        for v, n in verdict_counts(rows).items()
                    ],
                }
                for kind, rows in claims_mod.by_kind(claims).items()
            ],
        }
        html = (
            _env()
            .get_template("report.html.j2")
            .render(
                title=title,
                header=header,
                toc=toc,
                paper=paper,
                banner=banner,
                comparison=comparison,
                leaderboards=boards,
                claims=_claim_rows(claims, hrefs),
                claim_groups=[
                    {"kind": kind, "title": claims_mod.KIND_TITLES[kind], "rows": _claim_rows(rows, hrefs)}
                    for kind, rows in claims_mod.by_kind(claims).items()
                ],
                sections=sections,
                performance={"html": markupsafe.escape(perf.get("html", "")), "figures": perf_figs, "show": paper},
                methods=methods_m,
                systems=systems_m,
                provenance=table_model(provenance_table(frames, extra_provenance), "Provenance", collapse=40),
                status=table_model(status_table(frames), "Cells by study and status"),
            )
        )
        out.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out, html)
        return out
