"""Claims checked against results: helpers, the claims table and its markdown form.

Claim functions live in the modules of this package, registered by name
(:func:`iocbench.report.registry.claim`); a study file's ``[report]`` table lists the claims its
results decide. A claim is a :class:`~iocbench.report.claims.types.Claim` with a
:class:`~iocbench.report.claims.types.Verdict` ("holds", "partly", "does not hold", "no data"); the rules
(paired over independent draws, ties, floors, missing cells, Holm's correction across a claims table)
are in :mod:`iocbench.report.claims.stats` and each claim's ``basis`` states its own.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pandas as pd

from iocbench.report.claims.types import Claim, Verdict

COLUMNS = ["id", "claim", "measured", "verdict", "basis", "kind", "section", "quote", "p", "p_holm", "verdict_raw"]
KIND_TITLES = {"paper": "The paper's claims", "suite": "The suite's own checks"}
#: the level a verdict decided by a p-value is tested at, after Holm's correction across the table
ALPHA = 0.05


def verdict_of(flags: list[bool]) -> Verdict:
    if not flags:
        return Verdict.NODATA
    if all(flags):
        return Verdict.HOLDS
    return Verdict.PARTLY if any(flags) else Verdict.FAILS


def largest_p(pvalues: Iterable[float]) -> float:
    """The p-value of a claim that holds only if every one of its tests does (an intersection-union
    test: the largest of the tests' p-values, no correction needed within the claim); NaN without any."""
    finite = [float(p) for p in pvalues if p is not None and math.isfinite(float(p))]
    return max(finite) if finite else math.nan


def fmt(x) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def evaluate(specs: list[str], ctx) -> list[Claim]:
    """Run the claim functions named in ``specs`` (registered names or file.py:function) on ``ctx``;
    each result (a Claim or a dict of its fields, or a list of them) checked by :meth:`Claim.of`.

    A plugin claim (file.py:function) that raises or returns no claim (:func:`claim_problem`) and an
    unknown name are one warning line each, naming it, and left out; a registered claim that fails
    fails the build (a bug of the suite)."""
    from iocbench.report.claims.sources import annotate
    from iocbench.report.registry import get_claim

    out: list[Claim] = []
    for spec in specs:
        try:
            entry = get_claim(spec)
        except Exception as exc:  # noqa: BLE001 - an unknown name is one warning line, not a silent drop
            _claim_failed(spec, exc)
            continue
        try:
            result = entry.fn(ctx)
            items = result if isinstance(result, list) else [result]
            for c in items:
                why = claim_problem(c)
                if why:
                    raise TypeError(why)
            typed = [Claim.of(c) for c in items]
        except Exception as exc:  # noqa: BLE001 - a plugin's claim: one line naming it, the report goes on
            if ":" not in spec:
                raise  # a registered claim of the suite failing is a bug: the build fails
            _claim_failed(spec, exc)
            continue
        out.extend(annotate(c) for c in typed)
    return out


VERDICTS = tuple(v.value for v in Verdict)


def claim_problem(c) -> str | None:
    """Why ``c`` is no claim (a :class:`Claim`, or a dict with a string ``claim`` and a verdict of
    :data:`VERDICTS`)."""
    if isinstance(c, Claim):
        return None
    if not isinstance(c, dict):
        return f"returned {type(c).__name__}, not a claim dict (or a list of them)"
    if not isinstance(c.get("claim"), str):
        return f"returned a claim without a 'claim' text (got {c.get('claim')!r:.60})"
    if c.get("verdict") not in VERDICTS:
        return f"returned the verdict {c.get('verdict')!r:.60}; choose one of {list(VERDICTS)}"
    return None


def _claim_failed(spec: str, exc: BaseException) -> None:
    import warnings

    from iocbench.core.plaintext import printable

    warnings.warn(
        f"claim {spec!r} failed ({type(exc).__name__}: {printable(exc, 300)}); left out of the report", stacklevel=2
    )


def adjust(claims: list[Claim], alpha: float = ALPHA) -> list[Claim]:
    """The claims with Holm-adjusted p-values and the verdicts those decide (:meth:`Claim.adjusted`);
    one family per table the claims are shown in: the claims of one ``kind`` (the paper's claims, the
    suite's own checks: :data:`KIND_TITLES`). Claims without a p-value are unchanged."""
    from iocbench.report.claims.stats import holm

    out = list(claims)
    for kind in dict.fromkeys(c.kind for c in claims):
        idx = [i for i, c in enumerate(claims) if c.kind == kind]
        for i, q in zip(idx, holm([claims[i].p for i in idx])):
            if np.isfinite(q):
                out[i] = claims[i].adjusted(float(q), alpha)
    return out


def claims_table(claims: list[Claim] | list[dict] | pd.DataFrame, correct: bool = True) -> pd.DataFrame:
    """The claims table: one row per claim (:data:`COLUMNS`); ``correct``: Holm's correction across
    these claims, per kind (:func:`adjust`), decides the verdicts (re-applied from the raw p and raw
    verdict, so a table concatenated from corrected tables is corrected as one family)."""
    if isinstance(claims, pd.DataFrame):
        records = claims.to_dict("records")
    else:
        records = [c.row() if isinstance(c, Claim) else dict(c) for c in claims]
    typed = [Claim.of({k: _plain(k, v) for k, v in r.items() if k in COLUMNS}) for r in records]
    if correct:
        typed = adjust(typed)
    return pd.DataFrame([c.row() for c in typed], columns=COLUMNS)


def _plain(key: str, v):
    """A table cell as a Claim field: pandas' missing values as None (p-values, raw verdict) or ""."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None if key in ("p", "p_holm", "verdict_raw") else ""
    return v


def paper_claims(frames: dict, specs: dict | None = None, profile: str = "quick") -> pd.DataFrame:
    """The claims table of ``frames`` ({role: rows}): one row per claim with the measured numbers and
    a verdict. ``specs``: {role: [claim names]} (default: those the study files of ``profile`` list)."""
    from iocbench.report.registry import Context
    from iocbench.report.studies import claim_specs

    specs = claim_specs(profile) if specs is None else specs
    styles = Context(frames).styles
    return claims_table([c for role in specs for c in evaluate(specs[role], Context(frames, role, styles))])


def p_text(p, p_holm) -> str:
    """``0.0156 (0.0312)``: the raw p of the test deciding a claim and its Holm-adjusted p; "-" without."""
    p = math.nan if p is None else float(p)
    if not math.isfinite(p):
        return "-"
    q = math.nan if p_holm is None else float(p_holm)
    return f"{p:.3g} ({q:.3g})" if math.isfinite(q) else f"{p:.3g}"


def by_kind(claims: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """{"paper": the paper's claims, "suite": the suite's own checks} (rows without a kind: suite)."""
    kind = claims["kind"].fillna("suite") if "kind" in claims else pd.Series("suite", index=claims.index)
    return {k: claims[kind == k] for k in KIND_TITLES}


def counts_line(claims: pd.DataFrame) -> str:
    """``8 claims: 6 hold, 1 partly, 1 does not hold, 0 no data``."""
    got = claims["verdict"].value_counts() if not claims.empty else pd.Series(dtype=int)
    n = {v: int(got.get(v, 0)) for v in ("holds", "partly", "does not hold", "no data")}
    return (
        f"{len(claims)} claims: {n['holds']} hold, {n['partly']} partly, {n['does not hold']} do not hold, "
        f"{n['no data']} no data"
    )


def claims_markdown(claims: pd.DataFrame) -> str:
    """Two GitHub markdown tables, the paper's claims (each with the sentence and section it checks)
    and the suite's own checks, each headed by its verdict counts, with the raw and Holm-adjusted p of
    the claims a p-value decides (corrected across each table); for the README."""

    def cell(text) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    out = []
    for kind, rows in by_kind(claims).items():
        out += [f"**{KIND_TITLES[kind]}** ({counts_line(rows)})", ""]
        if kind == "paper":
            out += [
                "| The paper's sentence (section) | Checked as | Measured | Verdict | p (Holm-adjusted) |",
                "|---|---|---|---|---|",
            ]
            out += [
                f'| "{cell(r.quote)}" ({cell(r.section)}) | {cell(r.claim)} | {cell(r.measured)} | '
                f"**{cell(r.verdict)}** | {p_text(getattr(r, 'p', None), getattr(r, 'p_holm', None))} |"
                for r in rows.itertuples()
            ]
        else:
            out += ["| Check | Measured | Verdict | p (Holm-adjusted) |", "|---|---|---|---|"]
            out += [
                f"| {cell(r.claim)} | {cell(r.measured)} | **{cell(r.verdict)}** | "
                f"{p_text(getattr(r, 'p', None), getattr(r, 'p_holm', None))} |"
                for r in rows.itertuples()
            ]
        out.append("")
    return "\n".join(out).rstrip("\n")
