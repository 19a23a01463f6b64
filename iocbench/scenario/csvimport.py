"""``iocbench import``: recorded demonstrations from CSV, one row per sample.

Columns: ``demo, t, <the system's state names...>, <its input names...>`` (any order; exactly these).
A demo's rows are contiguous with increasing t [s] on a uniform grid Ts (given, or inferred from the
first demo); every demo has the same number of samples N+1. The inputs of a demo's last sample are
ignored (may be empty). An empty state cell is an unobserved entry: the file gets a ``mask``
(D, N+1, n) (the value stored there is 0). Every malformed row gives one line ``file:line: column
'c': value 'v': why``; :func:`read` raises :class:`ImportErrors` with all of them (the first
``MAX_ERRORS``).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from iocbench.core.data import Demonstrations
from iocbench.core.demofiles import T_RTOL, infer_Ts, validate_demos

#: errors listed at most (then a count of the rest)
MAX_ERRORS = 50


class ImportErrors(ValueError):
    """Malformed rows of a CSV file: ``lines`` one message per problem."""

    def __init__(self, lines: list[str]) -> None:
        self.lines = lines
        shown = lines[:MAX_ERRORS] + ([f"... and {len(lines) - MAX_ERRORS} more"] if len(lines) > MAX_ERRORS else [])
        super().__init__("\n".join(shown))


def read(path: str | Path, system: Any, Ts: float | None = None) -> Demonstrations:
    """The CSV's demonstrations for ``system`` (module docstring); ImportErrors on malformed rows."""
    path = Path(path)
    errors: list[str] = []
    states, inputs = list(system.state_names), list(system.input_names)
    want = ["demo", "t", *states, *inputs]
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise ImportErrors([f"{path}:1: empty file; expected the header {','.join(want)}"])
        header = [h.strip() for h in header]
        if sorted(header) != sorted(want) or len(set(header)) != len(header):
            raise ImportErrors(
                [f"{path}:1: header {header}: expected the columns {want} (system {system.name!r}), in any order"]
            )
        col = {h: i for i, h in enumerate(header)}
        demos: dict[int, list[tuple[int, float, list[float], list[bool], list[float]]]] = {}
        last = None
        for line, cells in enumerate(reader, start=2):
            if not cells or all(not c.strip() for c in cells):
                continue
            if len(cells) != len(header):
                errors.append(f"{path}:{line}: {len(cells)} cells: expected {len(header)} ({','.join(header)})")
                continue
            bad = len(errors)
            d = _int(cells[col["demo"]], path, line, errors)
            t = _float(cells[col["t"]], "t", path, line, errors, empty_ok=False)
            x, seen = [], []
            for s in states:
                v = _float(cells[col[s]], s, path, line, errors, empty_ok=True)
                x.append(0.0 if v is None else v)
                seen.append(v is not None)
            u = [_float(cells[col[s]], s, path, line, errors, empty_ok=True) for s in inputs]
            if len(errors) > bad or d is None or t is None:
                continue
            if d != last and d in demos:
                errors.append(f"{path}:{line}: column 'demo': value {d!r}: the rows of a demo must be contiguous")
                continue
            rows = demos.setdefault(d, [])
            if rows and not t > rows[-1][1]:
                errors.append(
                    f"{path}:{line}: column 't': value {cells[col['t']]!r}: not after the previous {rows[-1][1]!r}"
                )
                continue
            rows.append((line, t, x, seen, [math.nan if v is None else v for v in u]))
            last = d
    if not demos and not errors:
        errors.append(f"{path}: no data rows")
    lengths = {d: len(r) for d, r in demos.items()}
    if demos:
        first = next(iter(demos))
        Ts = infer_Ts(np.array([[r[1] for r in demos[first]]])) if Ts is None else float(Ts)
        for d, rows in demos.items():
            if lengths[d] != lengths[first]:
                errors.append(
                    f"{path}:{rows[0][0]}: column 'demo': value {d!r}: {lengths[d]} samples; demo {first!r} has "
                    f"{lengths[first]} (every demo needs the same number)"
                )
            if len(rows) < 3:
                errors.append(f"{path}:{rows[0][0]}: column 'demo': value {d!r}: {len(rows)} samples; at least 3")
            for (_, t0, *_), (ln, t1, *_) in zip(rows, rows[1:]):
                if abs((t1 - t0) - Ts) > T_RTOL * Ts:
                    errors.append(f"{path}:{ln}: column 't': value {t1!r}: step {t1 - t0!r} s is not Ts = {Ts!r} s")
            for ln, _, _, _, executed in rows[:-1]:
                for name, v in zip(inputs, executed):
                    if math.isnan(v):
                        errors.append(
                            f"{path}:{ln}: column {name!r}: value '': an input is required before the last sample"
                        )
    if errors:
        raise ImportErrors(errors)
    assert Ts is not None
    X = np.array([[r[2] for r in rows] for rows in demos.values()], float)
    mask = np.array([[r[3] for r in rows] for rows in demos.values()], bool)
    U = np.array([[r[4] for r in rows[:-1]] for rows in demos.values()], float)
    T = np.array([[r[1] for r in rows] for rows in demos.values()], float)
    meta: dict[str, Any] = {"file": str(path)}
    if not mask.all():
        meta["mask"] = mask
    out = Demonstrations(X, U, T, tuple(states), tuple(inputs), float(Ts), None, None, meta)
    return validate_demos(out, path, system)


def _int(cell: str, path: Path, line: int, errors: list[str]) -> int | None:
    try:
        return int(cell.strip())
    except ValueError:
        errors.append(f"{path}:{line}: column 'demo': value {cell!r}: not an integer")
        return None


def _float(cell: str, name: str, path: Path, line: int, errors: list[str], empty_ok: bool) -> float | None:
    if not cell.strip():
        if not empty_ok:
            errors.append(f"{path}:{line}: column {name!r}: value '': required")
        return None
    try:
        v = float(cell)
    except ValueError:
        errors.append(f"{path}:{line}: column {name!r}: value {cell!r}: not a number")
        return None
    if not math.isfinite(v):
        errors.append(f"{path}:{line}: column {name!r}: value {cell!r}: not finite")
        return None
    return v
