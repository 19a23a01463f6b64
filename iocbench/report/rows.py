"""Selecting result rows: the one filter every figure, table and claim uses."""

from __future__ import annotations

import pandas as pd


def ok_rows(df: pd.DataFrame | None, evaluated_on: str | None = "test") -> pd.DataFrame:
    """Rows of cells that finished (``status == "ok"``), of one evaluation kind (``"test"``: the
    training point scored on held-out test demos; ``"eval"``: re-scored at other Ts / N; None: both)."""
    if df is None or df.empty:
        return pd.DataFrame()
    out = df[df["status"] == "ok"]
    if evaluated_on is not None and "evaluated_on" in out:
        out = out[out["evaluated_on"] == evaluated_on]
    return out
