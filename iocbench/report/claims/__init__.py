"""Claims checked against results: helpers, the claims table and its markdown form.

Claim functions live in the modules of this package, registered by name
(:func:`iocbench.report.registry.claim`); a study file's ``[report]`` table lists the claims its
results decide. Verdicts: "holds", "partly", "does not hold", "no data"; the rules (paired over
seeds, ties, floors, missing cells) are in :mod:`iocbench.report.claims.stats` and each claim's
``basis`` states its own.
"""

from __future__ import annotations

import math

import pandas as pd

COLUMNS = ["id", "claim", "measured", "verdict", "basis", "kind", "section", "quote"]
KIND_TITLES = {"paper": "The paper's claims", "suite": "The suite's own checks"}


def verdict_of(flags: list[bool]) -> str:
    if not flags:
        return "no data"
    if all(flags):
        return "holds"
    return "partly" if any(flags) else "does not hold"


def fmt(x) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def evaluate(specs: list[str], ctx) -> list[dict]:
    """Run the claim functions named in ``specs`` (registered names or file.py:function) on ``ctx``.

    A plugin claim (file.py:function) that raises or returns no claim row (:func:`claim_problem`) and an
    unknown name are one warning line each, naming it, and left out; a registered claim that fails
    fails the build (a bug of the suite)."""
    from iocbench.report.claims.sources import annotate
    from iocbench.report.registry import get_claim

    out: list[dict] = []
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
        except Exception as exc:  # noqa: BLE001 - a plugin's claim: one line naming it, the report goes on
            if ":" not in spec:
                raise  # a registered claim of the suite failing is a bug: the build fails
            _claim_failed(spec, exc)
            continue
        out.extend(annotate(c) for c in items)
    return out


VERDICTS = ("holds", "partly", "does not hold", "no data")


def claim_problem(c) -> str | None:
    """Why ``c`` is no claim row (a dict with a string ``claim`` and a verdict of :data:`VERDICTS`)."""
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


def claims_table(claims: list[dict]) -> pd.DataFrame:
    return pd.DataFrame(claims, columns=COLUMNS)


def paper_claims(frames: dict, specs: dict | None = None, profile: str = "quick") -> pd.DataFrame:
    """The claims table of ``frames`` ({role: rows}): one row per claim with the measured numbers and
    a verdict. ``specs``: {role: [claim names]} (default: those the study files of ``profile`` list)."""
    from iocbench.report.registry import Context
    from iocbench.report.studies import claim_specs

    specs = claim_specs(profile) if specs is None else specs
    styles = Context(frames).styles
    return claims_table([c for role in specs for c in evaluate(specs[role], Context(frames, role, styles))])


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
    and the suite's own checks, each headed by its verdict counts; for the README."""

    def cell(text) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    out = []
    for kind, rows in by_kind(claims).items():
        out += [f"**{KIND_TITLES[kind]}** ({counts_line(rows)})", ""]
        if kind == "paper":
            out += ["| The paper's sentence (section) | Checked as | Measured | Verdict |", "|---|---|---|---|"]
            out += [
                f'| "{cell(r.quote)}" ({cell(r.section)}) | {cell(r.claim)} | {cell(r.measured)} | '
                f"**{cell(r.verdict)}** |"
                for r in rows.itertuples()
            ]
        else:
            out += ["| Check | Measured | Verdict |", "|---|---|---|"]
            out += [f"| {cell(r.claim)} | {cell(r.measured)} | **{cell(r.verdict)}** |" for r in rows.itertuples()]
        out.append("")
    return "\n".join(out).rstrip("\n")
