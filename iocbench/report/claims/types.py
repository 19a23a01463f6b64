"""The typed values of the claims machinery: a :class:`Verdict` (one of four, nothing else) and a
:class:`Claim` (one row of a claims table).

A claim function returns a :class:`Claim` (or a dict with the same fields, converted and checked by
:meth:`Claim.of`). ``p`` is the raw p-value of the test that decided the verdict at the 5 % level
(NaN when no p-value decides it, e.g. a threshold on a median); ``p_holm`` its Holm-adjusted value
across the claims table it is in (the claims of its kind: :func:`iocbench.report.claims.adjust`), set by
:meth:`Claim.adjusted`. ``verdict_raw`` is the verdict at the raw p, ``verdict`` the one the table shows.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any


class Verdict(StrEnum):
    """A claim's verdict; equal to its text ("holds" == Verdict.HOLDS)."""

    HOLDS = "holds"
    PARTLY = "partly"
    FAILS = "does not hold"
    NODATA = "no data"

    @classmethod
    def of(cls, value: Any, where: str = "claim") -> Verdict:
        """``value`` as a Verdict; ValueError naming ``where`` and the value otherwise (one line)."""
        try:
            return cls(value)
        except ValueError:
            raise ValueError(f"{where}: verdict {value!r} is not one of {[v.value for v in cls]}") from None


def _p(value: Any, name: str, where: str) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        raise ValueError(f"{where}: {name} {value!r} is not a number")
    p = float(value)
    if not (math.isnan(p) or 0.0 <= p <= 1.0):
        raise ValueError(f"{where}: {name} {value!r} is not a p-value in [0, 1] (or NaN)")
    return p


@dataclass(frozen=True)
class Claim:
    """One checked claim: what it says, what was measured, the verdict and how it is judged."""

    id: str
    claim: str
    measured: str
    verdict: Verdict
    basis: str
    kind: str = ""  # "paper" or "suite" (set by iocbench.report.claims.sources.annotate when empty)
    section: str = ""
    quote: str = ""
    p: float = math.nan
    p_holm: float = math.nan
    verdict_raw: Verdict | None = None

    def __post_init__(self):
        where = f"claim {self.id!r}"
        for name in ("id", "claim", "measured", "basis", "kind", "section", "quote"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{where}: {name} {getattr(self, name)!r} is not a string")
        object.__setattr__(self, "verdict", Verdict.of(self.verdict, where))
        raw = self.verdict if self.verdict_raw is None else Verdict.of(self.verdict_raw, where)
        object.__setattr__(self, "verdict_raw", raw)
        object.__setattr__(self, "p", _p(self.p, "p", where))
        object.__setattr__(self, "p_holm", _p(self.p_holm, "p_holm", where))

    @classmethod
    def of(cls, value: Claim | dict) -> Claim:
        """A Claim from a claim function's result (a Claim, or a dict of its fields; an unknown key or a
        bad value is a ValueError naming the claim)."""
        if isinstance(value, Claim):
            return value
        if not isinstance(value, dict):
            raise ValueError(f"a claim function returned {type(value).__name__} {value!r}, not a Claim or a dict")
        known = {f.name for f in dataclasses.fields(cls)}
        extra = sorted(set(value) - known)
        if extra:
            raise ValueError(f"claim {value.get('id')!r}: unknown fields {extra}; known: {sorted(known)}")
        missing = [k for k in ("id", "claim", "measured", "verdict", "basis") if k not in value]
        if missing:
            raise ValueError(f"claim {value.get('id')!r}: missing fields {missing}")
        return cls(**value)

    def adjusted(self, p_holm: float, alpha: float) -> Claim:
        """This claim with its Holm-adjusted p: a verdict "holds" (decided at ``alpha`` by the raw p)
        becomes "partly" when the adjusted p exceeds ``alpha``."""
        raw = self.verdict_raw or self.verdict
        verdict = Verdict.PARTLY if raw == Verdict.HOLDS and p_holm > alpha else raw
        return dataclasses.replace(self, p_holm=p_holm, verdict=verdict, verdict_raw=raw)

    def row(self) -> dict[str, Any]:
        """The claims-table row: plain values (verdicts as their text)."""
        out = dataclasses.asdict(self)
        out["verdict"] = str(self.verdict)
        out["verdict_raw"] = str(self.verdict_raw)
        return out
