"""Demonstration files: NPZ and tidy CSV, validated on load and written atomically.

NPZ schema (exactly these keys):
    x (D, N+1, n), u (D, N, m), t (D, N+1) float arrays [SI units, t in s];
    state_names (n,), input_names (m,) string arrays; Ts () float [s];
    optionally theta (D, N, q) float with weight_names (q,) string array (both or neither);
    optionally mask (D, N+1, n) bool: the observed state entries (in ``meta["mask"]``).
CSV schema (tidy, one row per demo and step):
    columns ``demo, k, t, <state names...>, <input names...>``; k = 0..N per demo, rows of a demo
    contiguous and ordered by k; the input cells are empty on the row k = N. Floats are written with
    ``repr`` (shortest round-trip form), so values survive a round trip bit for bit. The CSV holds no
    weights; Ts is passed explicitly or inferred from t (median step rounded to 12 significant
    digits, which recovers 0.1, 0.05, ... exactly).

Every problem raises :class:`DataError` (a ValueError) naming the file, the field and what is wrong.
"""

from __future__ import annotations

import csv
import io
import os
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, NoReturn

import numpy as np

from iocbench.atomic import atomic_path
from iocbench.core import limits
from iocbench.core.data import Demonstrations

if TYPE_CHECKING:
    from numpy.lib.npyio import NpzFile

    from iocbench.core.boundedread import StrPath
    from iocbench.system import System

#: (shape, dtype) of an NPZ member, from its .npy header
Header = tuple[tuple[int, ...], np.dtype[Any]]

REQUIRED_KEYS = ("x", "u", "t", "state_names", "input_names", "Ts")
OPTIONAL_KEYS = ("theta", "weight_names", "mask")
SUFFIXES = (".npz", ".csv")
T_RTOL = 1e-6
"""Allowed relative deviation of each time step t[k+1] - t[k] from Ts."""


class DataError(ValueError):
    """A demonstration file (or in-memory demonstrations) violates the schema."""


def _fail(source: object, field: str, what: str) -> NoReturn:
    raise DataError(f"{source}: field {field!r}: {what}")


# ---- validation (shared by both formats and by saving) -----------------------------------------
def _check_names(source: object, field: str, names: Iterable[Any]) -> tuple[str, ...]:
    names = tuple(names)
    for s in names:
        if not isinstance(s, str) or not s.strip():
            _fail(source, field, f"names must be non-empty strings, got {s!r}")
    dup = sorted({s for s in names if names.count(s) > 1})
    if dup:
        _fail(source, field, f"duplicate names {dup}")
    return names


def validate_demos(
    demos: Demonstrations, source: object = "<demonstrations>", system: System | None = None
) -> Demonstrations:
    """Check shapes, finiteness, times and names (against ``system`` if given); return ``demos``.

    t must be strictly increasing per demo with every step within T_RTOL * Ts of Ts.
    """
    if not isinstance(demos, Demonstrations):
        raise DataError(f"{source}: expected Demonstrations, got {type(demos).__name__}")
    sn = _check_names(source, "state_names", demos.state_names)
    un = _check_names(source, "input_names", demos.input_names)
    if not sn:
        _fail(source, "state_names", "no states")
    if not un:
        _fail(source, "input_names", "no inputs")
    clash = sorted((set(sn) & set(un)) | ((set(sn) | set(un)) & {"demo", "k", "t"}))
    if clash:
        _fail(source, "state_names/input_names", f"names used twice or reserved (demo, k, t): {clash}")
    x, u, t = demos.x, demos.u, demos.t
    for key, arr, nd in (("x", x, 3), ("u", u, 3), ("t", t, 2)):
        if not isinstance(arr, np.ndarray) or arr.dtype.kind != "f":
            _fail(source, key, f"must be a float array, got {getattr(arr, 'dtype', type(arr))}")
        if arr.ndim != nd:
            _fail(source, key, f"must have {nd} dimensions, got shape {arr.shape}")
    D = x.shape[0]
    if D == 0:
        _fail(source, "x", "zero demonstrations")
    if u.shape[1] < 1:
        _fail(source, "u", f"zero steps (shape {u.shape})")
    N = u.shape[1]
    too_big = limits.check_points(D, N)
    if too_big:
        _fail(source, "x", too_big)
    want = {"x": (D, N + 1, len(sn)), "u": (D, N, len(un)), "t": (D, N + 1)}
    for key, arr in (("x", x), ("u", u), ("t", t)):
        if arr.shape != want[key]:
            _fail(
                source,
                key,
                f"shape {arr.shape}, expected {want[key]} "
                f"(D={D}, N={N}, n={len(sn)} state_names, m={len(un)} input_names)",
            )
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            _fail(
                source,
                key,
                f"{len(bad)} non-finite value(s), first at index {tuple(bad[0].tolist())}: "
                f"{float(arr[tuple(bad[0])])!r}",
            )
    Ts = demos.Ts
    if not isinstance(Ts, (float, int, np.floating, np.integer)) or not np.isfinite(Ts) or not Ts > 0:
        _fail(source, "Ts", f"must be a finite number > 0 s, got {Ts!r}")
    why = limits.check_real(float(Ts), limits.MIN_TS, limits.MAX_TS)  # the bounds of --Ts
    if why:
        _fail(source, "Ts", f"{why} (Ts in s)")
    dt = np.diff(t, axis=1)
    if np.any(dt <= 0):
        d, k = np.argwhere(dt <= 0)[0]
        _fail(
            source,
            "t",
            f"not strictly increasing in demo {d}: t[{k}]={float(t[d, k])!r}, t[{k + 1}]={float(t[d, k + 1])!r}",
        )
    off = np.abs(dt - Ts) > T_RTOL * Ts
    if np.any(off):
        d, k = np.argwhere(off)[0]
        _fail(source, "t", f"step t[{k + 1}]-t[{k}] = {float(dt[d, k])!r} in demo {d} differs from Ts={float(Ts)!r}")
    if (demos.theta is None) != (demos.weight_names is None):
        _fail(
            source,
            "theta" if demos.theta is None else "weight_names",
            "theta and weight_names come together (both or neither)",
        )
    if demos.theta is not None:
        assert demos.weight_names is not None  # checked above: both or neither
        wn = _check_names(source, "weight_names", demos.weight_names)
        th = demos.theta
        if not isinstance(th, np.ndarray) or th.dtype.kind != "f":
            _fail(source, "theta", f"must be a float array, got {getattr(th, 'dtype', type(th))}")
        if th.shape != (D, N, len(wn)):
            _fail(source, "theta", f"shape {th.shape}, expected {(D, N, len(wn))} (D, N, q={len(wn)} weight_names)")
        if not np.all(np.isfinite(th)):
            bad = np.argwhere(~np.isfinite(th))[0]
            _fail(source, "theta", f"non-finite value at index {tuple(bad.tolist())}")
    if system is not None:
        if sn != tuple(system.state_names):
            _fail(source, "state_names", f"{list(sn)} do not match system {system.name!r}: {list(system.state_names)}")
        if un != tuple(system.input_names):
            _fail(source, "input_names", f"{list(un)} do not match system {system.name!r}: {list(system.input_names)}")
        if demos.weight_names is not None and tuple(demos.weight_names) != tuple(system.weight_names):
            _fail(
                source,
                "weight_names",
                f"{list(demos.weight_names)} do not match system {system.name!r}: {list(system.weight_names)}",
            )
    return demos


# ---- atomic writing -------------------------------------------------------------------------------
def _atomic_write(path: Path, write: Callable[[IO[Any]], object], binary: bool) -> None:
    """Write via :func:`iocbench.atomic.atomic_path` (never a partial file, umask respected). The
    directory must exist: a typo in ``--out`` is an error, not a new directory tree."""
    if not path.parent.is_dir():
        raise DataError(f"{path}: directory {str(path.parent)!r} does not exist")
    with atomic_path(path) as tmp:
        options: dict[str, Any] = {} if binary else {"newline": "", "encoding": "utf-8"}
        with open(tmp, "wb" if binary else "w", **options) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise DataError(f"{path}: file type {path.suffix or '(none)'!r} not supported; use .npz or .csv")
    return suffix


# ---- NPZ ----------------------------------------------------------------------------------------
def save_npz(demos: Demonstrations, path: StrPath) -> Path:
    """Write ``demos`` to ``path`` (.npz, the schema above); returns the path."""
    path = Path(path)
    validate_demos(demos, path)
    arrays: dict[str, Any] = {  # Any: numpy's stubs type savez's **kwds as its keyword options
        "x": demos.x,
        "u": demos.u,
        "t": demos.t,
        "state_names": np.array(demos.state_names, dtype=str),
        "input_names": np.array(demos.input_names, dtype=str),
        "Ts": np.array(float(demos.Ts)),
    }
    if demos.theta is not None:
        arrays["theta"] = demos.theta
        arrays["weight_names"] = np.array(demos.weight_names, dtype=str)
    if demos.meta.get("mask") is not None:
        arrays["mask"] = np.asarray(demos.meta["mask"], dtype=bool)
    _atomic_write(path, lambda fh: np.savez(fh, **arrays), binary=True)
    return path


def _npy_header(source: object, data: NpzFile, key: str) -> Header:
    """(shape, dtype) an NPZ member claims, read from its .npy header before anything is allocated."""
    assert data.zip is not None  # open: the members are read inside the archive's with block
    try:
        info = data.zip.getinfo(f"{key}.npy")
        with data.zip.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                _fail(source, key, f"unsupported .npy format version {version}")
            offset = fh.tell()
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        _fail(source, key, f"corrupt entry ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})")
    why = limits.check_array(tuple(shape), dtype.itemsize, limits.array_budget())
    if why:
        _fail(source, key, why)
    if not dtype.hasobject and int(np.prod(shape, dtype=object)) * dtype.itemsize > info.file_size - offset:
        _fail(source, key, f"header claims shape {tuple(shape)} of {dtype} but the entry holds fewer bytes (truncated)")
    return tuple(shape), dtype


def _check_headers(source: object, headers: dict[str, Header]) -> None:
    """Before any array is read: every member's header is of the right kind and rank, all of them
    together fit in :func:`limits.array_budget`, and their shapes agree with each other (x (D, N+1, n),
    u (D, N, m), t (D, N+1), state_names (n,), input_names (m,), Ts (), theta (D, N, q), weight_names
    (q,)), with D N within ``limits.MAX_POINTS``. So a small file claiming (or inflating to) large or
    mismatched arrays is refused from its headers alone."""
    kinds = {k: "US" if k.endswith("_names") else "b" if k == "mask" else "fiu" for k in headers}
    ranks = {"x": 3, "u": 3, "t": 2, "Ts": 0, "theta": 3, "mask": 3, "state_names": 1, "input_names": 1}
    ranks["weight_names"] = 1
    for key, (shape, dtype) in headers.items():
        if dtype.kind not in kinds[key]:
            expected = {"US": "strings", "b": "booleans"}.get(kinds[key], "numbers")
            _fail(source, key, f"has dtype {dtype}, expected {expected}")
        if len(shape) != ranks[key]:
            what = {0: "be a scalar", 1: "be a 1-D string array"}.get(ranks[key], f"have {ranks[key]} dimensions")
            _fail(source, key, f"must {what}, got shape {shape}")
    total = sum(int(np.prod(shape, dtype=object)) * dtype.itemsize for shape, dtype in headers.values())
    budget = limits.array_budget()
    if total > budget:
        _fail(source, "x", f"the arrays claim {total} bytes together, exceeding the limit {budget} bytes")
    D, (n,), (m,) = headers["x"][0][0], headers["state_names"][0], headers["input_names"][0]
    if D == 0:
        _fail(source, "x", "zero demonstrations")
    N = headers["u"][0][1]
    too_big = limits.check_points(D, N)
    if too_big:
        _fail(source, "x", too_big)
    want = {"x": (D, N + 1, n), "u": (D, N, m), "t": (D, N + 1)}
    if "theta" in headers:
        q = headers["weight_names"][0][0]
        want["theta"] = (D, N, q)
    if "mask" in headers:
        want["mask"] = (D, N + 1, n)
    for key, shape in want.items():
        if headers[key][0] != shape:
            _fail(
                source, key, f"shape {headers[key][0]}, expected {shape} (from the headers: D={D}, N={N}, n={n}, m={m})"
            )


def _npz_array(source: object, data: NpzFile, key: str, kinds: str) -> np.ndarray:
    try:
        arr = data[key]
    except ValueError as exc:  # object arrays need pickle, which is refused
        _fail(source, key, f"unreadable ({exc})")
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        _fail(source, key, f"corrupt entry ({exc})")
    except MemoryError:
        _fail(source, key, "too large to load (out of memory)")
    if arr.dtype.kind not in kinds:
        _fail(source, key, f"has dtype {arr.dtype}, expected {'strings' if kinds == 'US' else 'numbers'}")
    return arr


def _npz_names(source: object, data: NpzFile, key: str) -> tuple[str, ...]:
    arr = _npz_array(source, data, key, "US")
    if arr.ndim != 1:
        _fail(source, key, f"must be a 1-D string array, got shape {arr.shape}")
    return tuple(str(s) for s in arr.tolist())


def _regular_file(path: Path) -> int:
    """Size of the demonstration file ``path``; DataError naming what it is when it is missing, a
    directory, a FIFO or a device (a FIFO would block the reader, /dev/zero never ends)."""
    from iocbench.core import boundedread

    try:
        return boundedread.check_regular(path, DataError)
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except OSError as exc:
        raise DataError(f"{path}: unreadable ({exc.strerror or exc})") from None


def load_npz(path: StrPath, system: System | None = None) -> Demonstrations:
    """Read and validate an NPZ demonstration file (see module docstring). All members' headers are
    checked together (:func:`_check_headers`) before any array is read; numeric arrays are converted
    to float in place when they already are float64 (no extra copy)."""
    path = Path(path)
    if _regular_file(path) == 0:
        raise DataError(f"{path}: empty file")
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise DataError(f"{path}: unreadable ({exc.strerror or exc})") from None
    with fh:
        magic = fh.read(4)
        if magic != b"PK\x03\x04":  # not a zip: never hand a bare .npy (or anything else) to np.load
            what = "a single .npy array?" if magic == b"\x93NUM" else "not a zip archive of .npy arrays"
            raise DataError(f"{path}: not a readable NPZ file ({what})")
        fh.seek(0)
        try:
            data = np.load(fh, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            why = "not a zip archive of .npy arrays" if "pickle" in str(exc) else str(exc).splitlines()[0]
            raise DataError(f"{path}: not a readable NPZ file ({why})") from None
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise DataError(f"{path}: not an NPZ archive (a single .npy array?)")
        with data:
            return validate_demos(_read_members(path, data), path, system)


def _read_members(path: Path, data: NpzFile) -> Demonstrations:
    keys = set(data.files)
    missing = [k for k in REQUIRED_KEYS if k not in keys]
    if missing:
        _fail(path, missing[0], f"missing (required keys: {list(REQUIRED_KEYS)}; found {sorted(keys)})")
    extra = sorted(keys - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS))
    if extra:
        _fail(path, extra[0], f"unexpected key (schema keys: {list(REQUIRED_KEYS + OPTIONAL_KEYS)})")
    if ("theta" in keys) != ("weight_names" in keys):
        _fail(path, "weight_names" if "theta" in keys else "theta", "missing: theta and weight_names come together")
    _check_headers(path, {k: _npy_header(path, data, k) for k in (*REQUIRED_KEYS, *OPTIONAL_KEYS) if k in keys})
    num = "fiu"
    x, u, t = (_npz_array(path, data, k, num).astype(float, copy=False) for k in ("x", "u", "t"))
    Ts = _npz_array(path, data, "Ts", num)
    sn, un = _npz_names(path, data, "state_names"), _npz_names(path, data, "input_names")
    theta: np.ndarray | None = None
    wn: tuple[str, ...] | None = None
    if "theta" in keys:
        theta = _npz_array(path, data, "theta", num).astype(float, copy=False)
        wn = _npz_names(path, data, "weight_names")
    meta: dict[str, Any] = {"file": str(path)}
    if "mask" in keys:
        meta["mask"] = np.asarray(data["mask"], dtype=bool)
    return Demonstrations(x, u, t, sn, un, float(Ts), theta, wn, meta)


# ---- CSV ----------------------------------------------------------------------------------------
def save_csv(demos: Demonstrations, path: StrPath) -> Path:
    """Write ``demos`` to ``path`` as tidy CSV (theta is not part of the CSV schema); returns the path."""
    path = Path(path)
    validate_demos(demos, path)
    D, N, m = demos.D, demos.N, demos.m

    def write(fh: IO[str]) -> None:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["demo", "k", "t", *demos.state_names, *demos.input_names])
        for d in range(D):
            for k in range(N + 1):
                us = [repr(float(v)) for v in demos.u[d, k]] if k < N else [""] * m
                w.writerow([d, k, repr(float(demos.t[d, k])), *(repr(float(v)) for v in demos.x[d, k]), *us])

    _atomic_write(path, write, binary=False)
    return path


def infer_Ts(t: np.ndarray) -> float:
    """Ts [s] from times t (D, N+1): the median step rounded to 12 significant digits."""
    return float(f"{np.median(np.diff(t, axis=1)):.12g}")


def _int_cell(source: object, col: str, line: int, cell: str) -> int:
    try:
        return int(cell)
    except ValueError:
        _fail(source, col, f"line {line}: {cell!r} is not an integer")


def load_csv(path: StrPath, system: System | None = None, Ts: float | None = None) -> Demonstrations:
    """Read and validate a tidy CSV demonstration file; Ts [s] explicit or inferred from t."""
    from iocbench.core import boundedread

    path = Path(path)
    _regular_file(path)
    try:  # at most a sixteenth of the RAM, read once (a file growing meanwhile is cut at the limit)
        data = boundedread.read_bytes(path, limits.array_budget() // 4, "a CSV file", DataError)
        text = data.decode("utf-8-sig")  # tolerate a BOM (spreadsheets)
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: unreadable ({exc})") from None
    max_rows = limits.MAX_POINTS + limits.MAX_D + 1  # D (N+1) data rows and the header
    rows: list[list[str]] = []
    try:
        for row in csv.reader(io.StringIO(text)):
            rows.append(row)
            if len(rows) > max_rows:  # bounded before the rows of a huge file are all held
                raise DataError(
                    f"{path}: more than {max_rows - 1} data rows, exceeding the limit (D N <= {limits.MAX_POINTS})"
                )
    except csv.Error as exc:
        raise DataError(f"{path}: not a readable CSV file ({exc})") from None
    del text, data
    if not rows or not any(c.strip() for c in rows[0]):
        raise DataError(f"{path}: empty file (no header)")
    header = rows[0]
    if header[:3] != ["demo", "k", "t"]:
        _fail(path, "header", f"must start with columns demo, k, t; got {header[:3]}")
    names = header[3:]
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        _fail(path, "header", f"duplicate columns {dup}")
    if any(not c.strip() for c in names):
        _fail(path, "header", f"empty column name in {header}")
    body = [(i + 2, r) for i, r in enumerate(rows[1:]) if r]  # skip blank lines; i+2 = file line
    if not body:
        _fail(path, "demo", "zero demonstrations (no data rows)")
    for line, r in body:
        if len(r) != len(header):
            _fail(path, "row", f"line {line}: {len(r)} fields, header has {len(header)}")
    # group rows by demo (contiguous), check k = 0..N
    groups: list[tuple[int, list[tuple[int, list[str]]]]] = []  # (demo, [(file line, row), ...])
    seen: set[int] = set()
    for line, r in body:
        d = _int_cell(path, "demo", line, r[0])
        if not groups or groups[-1][0] != d:
            if d in seen:
                _fail(path, "demo", f"line {line}: rows of demo {d} are not contiguous")
            seen.add(d)
            groups.append((d, []))
        groups[-1][1].append((line, r))
    for d, grp in groups:
        ks = [_int_cell(path, "k", line, r[1]) for line, r in grp]
        if ks != list(range(len(ks))):
            bad = next(i for i, k in enumerate(ks) if k != i)
            _fail(
                path, "k", f"demo {d}, line {grp[bad][0]}: k={ks[bad]}, expected {bad} (k must run 0..N contiguously)"
            )
        if len(ks) < 2:
            _fail(path, "k", f"demo {d} has a single row; needs k = 0..N with N >= 1")
    lengths = {len(g) for _, g in groups}
    if len(lengths) > 1:
        sizes = {d: len(g) - 1 for d, g in groups}
        _fail(path, "k", f"demos have different lengths N (ragged): {sizes}")
    # split states / inputs: inputs are the columns empty on row k = N
    last = [g[-1] for _, g in groups]
    if system is not None:
        expect = list(system.state_names) + list(system.input_names)
        if names != expect:
            _fail(
                path,
                "header",
                f"columns {names} do not match system {system.name!r}: "
                f"states {list(system.state_names)} then inputs {list(system.input_names)}",
            )
        n = system.n
    else:
        empty = [[r[3 + j].strip() == "" for _, r in last] for j in range(len(names))]
        for j, flags in enumerate(empty):
            if any(flags) and not all(flags):
                _fail(
                    path,
                    names[j],
                    f"empty on row k=N of demo {groups[flags.index(True)][0]} but not of "
                    f"demo {groups[flags.index(False)][0]} (inputs are empty on row k=N)",
                )
        empty_last = [all(col) for col in empty]
        n = empty_last.index(True) if True in empty_last else len(names)
        if not all(empty_last[n:]):
            j = n + empty_last[n:].index(False)
            _fail(
                path,
                names[j],
                f"has a value on row k=N but follows input column {names[n]!r} "
                "(states first, then inputs; inputs are empty on row k=N)",
            )
    m = len(names) - n
    if n == 0:
        _fail(path, "header", "no state columns")
    if m == 0:
        _fail(path, "header", "no input columns (inputs are the columns left empty on row k=N)")
    D, N = len(groups), lengths.pop() - 1
    t = np.empty((D, N + 1))
    x = np.empty((D, N + 1, n))
    u = np.empty((D, N, m))
    for di, (d, grp) in enumerate(groups):
        for k, (line, r) in enumerate(grp):
            for j, cell in enumerate(r[2:]):
                col = header[2 + j]
                if k == N and j > n:
                    if cell.strip():
                        _fail(path, col, f"line {line}: input on row k=N of demo {d} must be empty, got {cell!r}")
                    continue
                try:
                    v = float(cell)
                except ValueError:
                    _fail(path, col, f"line {line}: {cell!r} is not a number")
                if not np.isfinite(v):
                    _fail(path, col, f"line {line}: {cell!r} is not finite")
                if j == 0:
                    t[di, k] = v
                elif j <= n:
                    x[di, k, j - 1] = v
                else:
                    u[di, k, j - 1 - n] = v
    if Ts is None:
        if np.any(np.diff(t, axis=1) <= 0):
            validate_demos(Demonstrations(x, u, t, tuple(names[:n]), tuple(names[n:]), 1.0), path)
        Ts = infer_Ts(t)
    demos = Demonstrations(x, u, t, tuple(names[:n]), tuple(names[n:]), float(Ts), None, None, {"file": str(path)})
    return validate_demos(demos, path, system)


# ---- dispatch -----------------------------------------------------------------------------------
def load_demos(path: StrPath, system: System | None = None, Ts: float | None = None) -> Demonstrations:
    """Load ``.npz`` or ``.csv`` demonstrations, validated (against ``system`` if given).

    Ts [s] applies to CSV only (NPZ stores it); None infers it from t.
    """
    path = Path(path)
    if _suffix(path) == ".npz":
        if Ts is not None:
            raise DataError(f"{path}: field 'Ts': stored in NPZ files; do not pass it")
        return load_npz(path, system)
    return load_csv(path, system, Ts)


def save_demos(demos: Demonstrations, path: StrPath) -> Path:
    """Write ``demos`` to ``.npz`` or ``.csv`` atomically (nothing is written when invalid)."""
    path = Path(path)
    return save_npz(demos, path) if _suffix(path) == ".npz" else save_csv(demos, path)
