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

COLUMNS = ["id", "claim", "measured", "verdict", "basis"]


def verdict_of(flags: list[bool]) -> str:
    if not flags:
        return "no data"
    if all(flags):
        return "holds"
    return "partly" if any(flags) else "does not hold"


def fmt(x) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def evaluate(specs: list[str], ctx) -> list[dict]:
    """Run the claim functions named in ``specs`` (registered names or file.py:function) on ``ctx``."""
    from iocbench.report.registry import get_claim

    out = []
    for spec in specs:
        result = get_claim(spec).fn(ctx)
        out.extend(result if isinstance(result, list) else [result])
    return out


def claims_table(claims: list[dict]) -> pd.DataFrame:
    return pd.DataFrame(claims, columns=COLUMNS)


def paper_claims(frames: dict, specs: dict | None = None, profile: str = "quick") -> pd.DataFrame:
    """The claims table of ``frames`` ({role: rows}): one row per claim with the measured numbers and
    a verdict. ``specs``: {role: [claim names]} (default: those the study files of ``profile`` list)."""
    from iocbench.report.registry import Context
    from iocbench.report.studies import claim_specs

    ctx = Context(frames)
    specs = claim_specs(profile) if specs is None else specs
    return claims_table([c for role in specs for c in evaluate(specs[role], ctx)])


def claims_markdown(claims: pd.DataFrame) -> str:
    """The claims table as GitHub markdown (claim | measured | verdict), for the README."""

    def cell(text) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = ["| Claim (paper, Results and Discussion) | Measured | Verdict |", "|---|---|---|"]
    lines += [f"| {cell(r.claim)} | {cell(r.measured)} | **{cell(r.verdict)}** |" for r in claims.itertuples()]
    return "\n".join(lines)
