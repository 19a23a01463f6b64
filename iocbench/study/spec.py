"""Study files: parse, validate (before anything runs) and expand into cells.

A study is a TOML file (shipped ones live in ``iocbench/shipped_studies/*.toml``)::

    name = "tiny"                      # [A-Za-z0-9_-]+, names the results directory
    description = "..."                # optional
    mode = "grid"                      # "grid" (cartesian product, default) or "ablation"
    systems = ["spring1"]              # names or path/to/file.py:Class (relative to this file)
    profiles = ["nonlin1", "constant"] # names or path/to/file.py:function
    Ts = 0.1                           # [s]; a scalar or a list of values
    N = [20, 40]                       # horizon (steps), >= 2
    D_train = 3                        # numbers of training / validation / test demonstrations
    D_val = 2
    D_test = 2
    noise = 0.0                        # std of observation noise (state and input units), default 0
    seeds = 3                          # a count (0, 1, 2) or a list of non-negative ints
    pairing = "independent"            # default: every cell its own draw of demonstrations (seeds
                                       #   hashed from all its data parameters); "common": common random
                                       #   numbers, every cell at one seed shares the draw of each role
    "Ts, N" = [[0.1, 20], [0.05, 40]]  # coupled key: these vary together (instead of Ts, N)
    evaluate = {"Ts, N" = [[0.05, 20]]} # optional: also score the estimate on NEW demos there
    cell_timeout = 3600                # optional [s]: a cell's process is killed after it (stored as
                                       #   "timeout"); default DEFAULT_CELL_TIMEOUT, --cell-timeout overrides

    [base]                             # ablation mode only: the base point of every varied axis
    N = 20

    [[methods]]                        # one table per method (or methods = ["spioc", ...])
    name = "ttd-ioc"                   # name or path/to/file.py:Class (relative to this file)
    label = "TTD-IOC"                  # optional: display label, colour and marker (default:
    color = "tab:blue"                 #   the method's own); one method has one look everywhere
    marker = "o"
    E = [1, 2]                         # any parameter: a list is a grid axis; a list-valued one: [[1, 2]]

Scenario keys (:mod:`iocbench.scenario`; any value may be a list, a grid axis; stored in the cells'
``scenario`` column; checked against every system before any cell runs)::

    data = "demos.npz"                 # recorded demos (relative to this file; Ts and N must be the
                                       #   file's; profiles is still required and names the rows);
                                       #   a top-level key, before any table; not with the stages below
    [demonstrator]                     # kind = "optimal" (default), "mpc" (horizon = k steps) or
    kind = "mpc"                       #   "noisy" (actuation_noise = std, closed loop, re-planned)
    horizon = [5, 10]
    [mismatch]                         # demonstrations from these parameters x factor; methods get
    m1 = 1.2                           #   the nominal model
    [observation]                      # states = [...] observed (default all), inputs = true|false,
    states = ["x1", "x2", "x3"]        #   every = k, missing = f, noise = number or {channel = std},
    every = [1, 2]                     #   outliers = {fraction = f, scale = s}

A scenario stage may instead be a list of whole tables, one axis whose points vary their keys together
(``demonstrator = [{kind = "optimal"}, {kind = "mpc", horizon = 5}]``; ``{}``: the stage's nominal).

Grid mode: the cartesian product of all axes x methods x method grids x seeds. Ablation mode: the
base point plus every axis varied alone, method parameters included (their base is the method's
default; a parameter given one value is fixed at it); seeds stay full products; the scenario points
are checked only at the study points they run with.
``evaluate`` keys are ``Ts``, ``N`` or coupled ``"Ts, N"``; a missing one means "the training value".
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NoReturn

from iocbench import plugins
from iocbench.core import limits
from iocbench.core.slug import is_slug
from iocbench.method import Method
from iocbench.scenario import ScenarioError, studykeys
from iocbench.study import grid, keys, scoring
from iocbench.study.cellspec import PAIRINGS, Cell

SHIPPED_DIR = Path(__file__).resolve().parent.parent / "shipped_studies"

AXES = ("system", "profile", "Ts", "N", "D_train", "D_val", "D_test", "noise")
ALIASES = {"systems": "system", "profiles": "profile"}
REQUIRED = ("system", "profile", "Ts", "N", "D_train", "D_val", "D_test")
TOP_KEYS = {
    "name",
    "description",
    "mode",
    "seeds",
    "pairing",
    "methods",
    "evaluate",
    "base",
    "report",
    "scoring",
    "cell_timeout",
}
TOP_KEYS |= set(studykeys.STAGES)  # the scenario tables and ``data`` (parsed by _parse_scenario)
#: seconds a cell's process may run before it is killed and stored as "timeout" (a solver that never
#: returns must not wedge a study); a study's ``cell_timeout`` key and ``--cell-timeout`` override it
DEFAULT_CELL_TIMEOUT = 3600.0
MODES = ("grid", "ablation")
#: display keys of a method block (not parameters)
STYLE = ("label", "color", "marker")


class StudyError(ValueError):
    """An invalid study file; the message names the file, the key and the value."""


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_value(name: str, v) -> str | None:
    """Why ``v`` is impossible for parameter ``name`` (None if fine). Names are resolved elsewhere.
    Upper bounds are those of :mod:`iocbench.core.limits`."""
    if name in ("system", "profile"):
        return None if isinstance(v, str) and v else "must be a non-empty string"
    if name == "Ts":
        if not (_is_num(v) and v > 0):
            return "must be a number > 0 [s]"
        return limits.check_real(v, limits.MIN_TS, limits.MAX_TS)
    if name == "N":
        if not (_is_int(v) and v >= 2):
            return "must be an integer >= 2"
        return limits.check_int(v, 2, limits.MAX_N)
    if name in ("D_train", "D_val", "D_test"):
        if not (_is_int(v) and v >= 1):
            return "must be an integer >= 1"
        return limits.check_int(v, 1, limits.MAX_D)
    if name == "noise":
        if not (_is_num(v) and v >= 0):
            return "must be a finite number >= 0"
        return limits.check_real(v, 0, limits.MAX_NOISE)
    return "is not a study parameter"


def check_grid_size(axes: list, n_seeds: int) -> str | None:
    """Why the grid is too large to expand (None if fine): the product of the axis lengths and the
    seeds, before any cell is built."""
    n = n_seeds
    for _, points in axes:
        n *= len(points)
    return None if n <= limits.MAX_CELLS else f"the grid has {n} points, exceeding the limit {limits.MAX_CELLS}"


def resolve_spec(spec: str, base_dir: Path) -> str:
    """Make a ``file.py:Name`` spec absolute (relative to the study file, else to the cwd)."""
    where, sep, attr = spec.rpartition(":")
    if not sep or not where.endswith(".py"):
        return spec
    path = Path(where).expanduser()
    if not path.is_absolute():
        path = base_dir / path if (base_dir / path).exists() else Path.cwd() / path
    return f"{path.resolve()}:{attr}"


@dataclass
class MethodEntry:
    spec: str  # as written in the file
    resolved: str  # loadable spec (absolute path for file specs)
    cls: type[Method]
    label: str
    axes: list  # grid.Axis over the method's parameters
    color: str | None = None
    marker: str | None = None

    def points(self, ablate: bool) -> list[dict]:
        """The method's parameter grid: a full product, or one-at-a-time around its defaults (a parameter
        given one value is fixed at it, not varied around its default)."""
        if not self.axes:
            return [{}]
        if not ablate:
            return grid.product(self.axes)
        base = {
            names: points[0] if len(points) == 1 else tuple(self.cls.parameters.get(n) for n in names)
            for names, points in self.axes
        }
        return grid.ablation(self.axes, base)


@dataclass
class Study:
    name: str
    path: Path
    description: str
    mode: str
    axes: list  # grid.Axis over AXES (canonical names)
    base: dict  # ablation base: names tuple -> value tuple
    seeds: list[int]
    methods: list[MethodEntry]
    evaluate: list[dict]  # [{"Ts": v|None, "N": v|None}, ...]
    resolved: dict = field(default_factory=dict)  # system/profile spec -> loadable spec
    report: dict = field(default_factory=dict)  # the [report] table (see REPORT_KEYS), {} if none
    scoring: dict = field(default_factory=dict)  # the [scoring] table (iocbench.study.scoring), {} if none
    pairing: str = "independent"  # one of cellspec.PAIRINGS: how the cells' demonstration seeds derive
    cell_timeout: float = DEFAULT_CELL_TIMEOUT  # [s] per cell (key cell_timeout)

    def points(self) -> list[dict]:
        return grid.ablation(self.axes, self.base) if self.mode == "ablation" else grid.product(self.axes)

    def combos(self) -> list[tuple[dict, MethodEntry, dict]]:
        """(study point, method, method-parameter point) in a fixed order. In ablation mode a method
        axis is varied only at the study's base point, and a study axis only at the method's base."""
        out: list[tuple[dict, MethodEntry, dict]] = []
        ablate = self.mode == "ablation"
        for i, point in enumerate(self.points()):
            for m in self.methods:
                mpoints = m.points(ablate)
                out.extend((point, m, mp) for mp in (mpoints if not ablate or i == 0 else mpoints[:1]))
        return out

    def cells(self) -> list[Cell]:
        """Every cell in a fixed order, duplicates removed, with its ``cell_id`` and ``key`` (the code
        hashes read the files' import statements through :mod:`iocbench.study.edgecache`)."""
        from iocbench.study.edgecache import cached_edges

        with cached_edges():
            return self._cells()

    def _cells(self) -> list[Cell]:
        out, seen = [], set()
        for point, m, mp in self.combos():
            params = json.loads(json.dumps({**m.cls.parameters, **mp}, default=_nojson))
            uses = keys.used_methods(params, m.cls)
            Ts, N = float(point["Ts"]), int(point["N"])
            for seed in self.seeds:
                cell = Cell(
                    study=self.name,
                    system=point["system"],
                    profile=point["profile"],
                    Ts=Ts,
                    N=N,
                    D_train=int(point["D_train"]),
                    D_val=int(point["D_val"]),
                    D_test=int(point["D_test"]),
                    noise=float(point.get("noise", 0.0)),
                    seed=int(seed),
                    method=m.cls.name,
                    method_spec=m.spec,
                    method_label=m.label,
                    method_color=m.color,
                    method_marker=m.marker,
                    pairing=self.pairing,
                    method_params=params,
                    evaluate=_eval_points(self.evaluate, Ts, N),
                    system_ref=self.resolved[point["system"]],
                    profile_ref=self.resolved[point["profile"]],
                    method_ref=m.resolved,
                    scenario=studykeys.scenario_of(point, self.path.parent),
                )
                cell = scoring.with_scoring(cell, self.scoring)
                code = keys.code_hashes(cell.method_ref, cell.system_ref, cell.profile_ref, uses)
                code = {**code, **scoring.metric_code(self.scoring)}
                cell = replace(cell, code=code, cell_id=keys.cell_id(cell), key=keys.content_key(cell, code))
                if cell.cell_id not in seen:
                    seen.add(cell.cell_id)
                    out.append(cell)
        return out


def _nojson(obj):
    if isinstance(obj, tuple):
        return list(obj)
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"method parameter value {obj!r} is not JSON-able")


def _eval_points(evaluate: list[dict], Ts: float, N: int) -> tuple[tuple[float, int], ...]:
    out: list[tuple[float, int]] = []
    for e in evaluate:
        pt = (float(Ts if e.get("Ts") is None else e["Ts"]), int(N if e.get("N") is None else e["N"]))
        if pt not in out and pt != (float(Ts), int(N)):  # the training point is row 0 already
            out.append(pt)
    return tuple(out)


# ---- loading -------------------------------------------------------------------------------
def shipped() -> dict[str, Path]:
    """Shipped study files by name (file stem)."""
    return {p.stem: p for p in sorted(SHIPPED_DIR.glob("*.toml"))}


def find_study(spec: str | Path) -> Path:
    path = Path(spec).expanduser()
    if path.is_file():
        return path
    if str(spec) in shipped():
        return shipped()[str(spec)]
    if path.exists():  # a directory, a FIFO, a device: named as such (a FIFO would block the reader)
        from iocbench.core import boundedread

        boundedread.check_regular(path, StudyError)
    raise StudyError(f"study {str(spec)!r}: no such file and not a shipped study; shipped: {sorted(shipped())}")


def read_toml(path: Path) -> dict:
    """The TOML data of a study file: a regular file of at most ``limits.MAX_STUDY_BYTES``, strict UTF-8,
    TOML (a nesting too deep for the parser included); StudyError naming the file otherwise."""
    from iocbench.core import boundedread

    data = boundedread.read_bytes(path, limits.MAX_STUDY_BYTES, "a study file", StudyError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StudyError(f"{path}: not valid UTF-8 (byte {exc.start}: {exc.reason})") from None
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise StudyError(f"{path}: not valid TOML: {str(exc) or 'nested too deeply'}") from None


def read_study_file(spec: str | Path) -> tuple[Path, dict]:
    """(path, TOML data) of a study named by a shipped name or a path (:func:`read_toml`)."""
    path = find_study(spec)
    return path, read_toml(path)


def path_plugins(data) -> list[str]:
    """Every ``file.py:Name`` plugin spec a study's TOML data names (whatever the key)."""
    if isinstance(data, dict):
        return [s for v in data.values() for s in path_plugins(v)]
    if isinstance(data, list):
        return [s for v in data for s in path_plugins(v)]
    if isinstance(data, str) and data.rpartition(":")[0].endswith(".py"):
        return [data]
    return []


def check_path_plugins(path: Path, named: list[str]) -> None:
    """StudyError unless every ``file.py:Name`` the study names exists and defines ``Name`` (read from
    the source, before anything is imported: a spec naming some other Python file runs none of it)."""
    from iocbench.plugins.source import defines

    for spec in named:
        resolved = resolve_spec(spec, path.parent)
        where = resolved.rpartition(":")[0]
        if not Path(where).is_file():
            raise StudyError(f"{path}: plugin {spec!r}: file {where!r} does not exist")
        if not defines(resolved):
            raise StudyError(f"{path}: plugin {spec!r}: {where!r} defines no top-level {resolved.rpartition(':')[2]!r}")


def load_study(spec: str | Path) -> Study:
    """Read and validate a study (a shipped name or a path). Raises StudyError.

    The one way every face (CLI, Python API, report) loads a study: the file is read strictly
    (:func:`read_study_file`) and its path plugins are checked from their source
    (:func:`check_path_plugins`) before :func:`parse_study` imports anything."""
    path, data = read_study_file(spec)
    path = path.resolve()
    check_path_plugins(path, path_plugins(data))
    return parse_study(data, path)


def parse_study(data: dict, path: Path) -> Study:
    def fail(key: str, value: Any, why: str) -> NoReturn:
        raise StudyError(f"{path}: key {key!r}: value {value!r}: {why}")

    base_dir = path.parent
    name = data.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        fail("name", name, "required; letters, digits, '_' and '-' only")
    mode = data.get("mode", "grid")
    if mode not in MODES:
        fail("mode", mode, f"choose one of {list(MODES)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        fail("description", description, "must be a string")

    axes, covered, shared = [], set(), {}
    for key, value in data.items():
        if key in TOP_KEYS:
            continue
        try:
            names, points = grid.parse_axis(key, value)
        except ValueError as exc:
            raise StudyError(f"{path}: {exc}") from None
        names = tuple(ALIASES.get(n, n) for n in names)
        if len(names) == 1 and names[0] not in AXES:
            shared[key] = value  # a method parameter for every method that has it (checked below)
            continue
        for n in names:
            if n not in AXES:
                fail(key, value, f"unknown key {n!r}; known: {sorted(TOP_KEYS | set(AXES) | set(ALIASES))}")
            if n in covered:
                fail(key, value, f"parameter {n!r} is given twice (plain and coupled keys overlap)")
            covered.add(n)
        for pt in points:
            for n, v in zip(names, pt):
                why = check_value(n, v)
                if why:
                    fail(key, v, f"{n} {why}")
        axes.append((names, points))
    for n in REQUIRED:
        if n not in covered:
            fail(n if n not in ("system", "profile") else n + "s", None, "required key is missing")

    # names of systems and profiles must resolve
    resolved = {}
    for names, points in axes:
        for pt in points:
            for n, v in zip(names, pt):
                if n in ("system", "profile") and v not in resolved:
                    resolved[v] = resolve_spec(v, base_dir)
                    try:
                        plugins.resolve(n, resolved[v])
                    except Exception as exc:  # noqa: BLE001 - a path plugin may raise anything
                        fail(n + "s", v, f"unknown {n}: {exc}")

    seeds = data.get("seeds", [0])
    if _is_int(seeds):
        if seeds < 1:
            fail("seeds", seeds, "a count of seeds must be >= 1")
        if seeds > limits.MAX_SEEDS:
            fail("seeds", seeds, f"a count of seeds exceeds the limit {limits.MAX_SEEDS}")
        seeds = list(range(seeds))
    if not isinstance(seeds, list) or not seeds:
        fail("seeds", seeds, "must be a count >= 1 or a non-empty list of integers >= 0")
    if len(seeds) > limits.MAX_SEEDS:
        fail("seeds", len(seeds), f"the number of seeds exceeds the limit {limits.MAX_SEEDS}")
    for s in seeds:
        if not _is_int(s) or s < 0:
            fail("seeds", s, "seeds must be integers >= 0")
        if s > limits.MAX_SEED:
            fail("seeds", s, f"a seed exceeds the limit {limits.MAX_SEED}")
    too_big = check_grid_size(axes, len(seeds))
    if too_big:
        fail("(grid)", None, too_big)
    if len(set(seeds)) != len(seeds):
        fail("seeds", seeds, "duplicate seeds")

    pairing = data.get("pairing", "independent")
    if not isinstance(pairing, str) or pairing not in PAIRINGS:
        fail("pairing", pairing, f"choose one of {list(PAIRINGS)}")
    base = _parse_base(data.get("base"), axes, mode, fail)
    _check_profiles(grid.ablation(axes, base) if mode == "ablation" else grid.product(axes), resolved, fail)
    evaluate = _parse_evaluate(data.get("evaluate"), fail)
    axes, base = _parse_scenario(data, path, axes, base, resolved, evaluate)
    too_big = check_grid_size(axes, len(seeds))
    if too_big:
        fail("(grid)", None, too_big)
    methods = _parse_methods(data.get("methods"), base_dir, fail, shared)
    method_points = sum(math.prod(len(points) for _, points in m.axes) for m in methods)
    too_big = check_grid_size(axes + [((), [()] * method_points)], len(seeds))
    if too_big:
        fail("methods", None, too_big + " (study axes x seeds x method parameter grids)")
    scoring_table = scoring.parse_scoring(data.get("scoring"), lambda v: resolve_spec(v, base_dir), fail)
    report = _parse_report(data.get("report"), name, fail)
    _check_ranking(report, scoring_table, fail)
    cell_timeout = data.get("cell_timeout", DEFAULT_CELL_TIMEOUT)
    why = limits.check_real(cell_timeout, 0, limits.MAX_TIMEOUT, lo_open=True)
    if why:
        fail("cell_timeout", cell_timeout, f"{why} [s]")
    study = Study(
        name,
        path,
        description,
        mode,
        axes,
        base,
        seeds,
        methods,
        evaluate,
        resolved,
        report,
        scoring_table,
        pairing,
        float(cell_timeout),
    )
    oversized = _cell_size_problem(study)
    if oversized:
        fail(*oversized)
    known = sorted(TABLE_COLUMNS | {f"param_{p}" for m in methods for p in m.cls.parameters})
    for column in report.get("table", []):
        if column not in known:
            fail("report.table", column, f"not a column the rows have; choose from {known}")
    # methods validate their hyperparameters in __init__ (no work there): try every combination
    for m in methods:
        for params in m.points(mode == "ablation"):
            try:
                m.cls(**params)
            except Exception as exc:  # noqa: BLE001 - a method's validation may raise anything
                fail(f"methods.{m.spec}", params, f"rejected by the method: {exc}")
    return study


#: keys of a study's [report] table: its section in the report (names only; the report resolves them)
REPORT_KEYS = {
    "role": "name other studies' claims and figures use for these rows (default: the study name)",
    "order": "position of the section in the report (number, default 100)",
    "title": "section title (default: the description)",
    "figures": "figure names (registered, or path/to/file.py:function) drawn from these rows",
    "claims": "claim names (registered, or path/to/file.py:function) these rows decide",
    "table": "columns the section's result table groups by",
    "metrics": "row columns the section's result table shows per group (median, and the interval for errors), "
    "e.g. test_error beside weight_error_max and the identifiability columns ident_*; default: the report's",
    "primary": "the result column the headline leaderboard ranks by (a score of iocbench.scoring.columns or of the "
    "study's [scoring] metrics); default weight_error_scale_free where the truth is known, else test_error",
    "nonconverged": '"failure" (default): a fit whose method_status says it did not converge ranks as a failure; '
    '"ranked": it is ranked by its values',
    "reproduction": "false keeps a shipped *_quick / *_full study out of its profile's reproduction (iocbench "
    "reproduce) while its own report (iocbench report STUDY) shows its section and claims; default true",
}


#: result-row columns a ``[report] table`` can group by (besides ``param_<p>`` of a listed method's parameter)
TABLE_COLUMNS = {*AXES, "study", "seed", "method", "method_label", "evaluated_on", "eval_Ts", "eval_N"}


def _cell_size_problem(study: Study) -> tuple[str, Any, str] | None:
    """(key, value, why) of the first cell whose data set exceeds the CLI's limit on D * N
    (:func:`iocbench.core.limits.check_points`), training, validation, test and evaluation sets alike."""
    seen: set[tuple] = set()
    for point in study.points():
        N = int(point["N"])
        sizes = [("D_train", point["D_train"], N), ("D_val", point["D_val"], N), ("D_test", point["D_test"], N)]
        sizes += [("evaluate", point["D_test"], int(e["N"])) for e in study.evaluate if e.get("N") is not None]
        for key, D, n in sizes:
            if (D, n) in seen:
                continue
            seen.add((D, n))
            why = limits.check_points(int(D), n)
            if why:
                return key, D, f"at N = {n}: {why} (one cell's data set)"
    return None


def _style_problem(key: str, value) -> str | None:
    """Why ``value`` is no matplotlib colour / marker (None if it is, or for a label)."""
    if value is None or key == "label":
        return None
    if key == "color":
        from matplotlib.colors import is_color_like

        return None if is_color_like(value) else "not a matplotlib colour (e.g. 'tab:blue', '#1f77b4')"
    from matplotlib.markers import MarkerStyle

    try:
        MarkerStyle(value)
    except (ValueError, TypeError):
        return "not a matplotlib marker (e.g. 'o', 's', '^')"
    return None


def _plugin_name_problem(value: str) -> str | None:
    """Why ``value`` is neither a registered name (a slug) nor ``path/to/file.py:function``."""
    path, colon, func = value.rpartition(":")
    if colon:
        return None if path and func.isidentifier() else "path/to/file.py:function needs a function name"
    return None if is_slug(value) else "a registered name is letters, digits, '_', '-' and '.'"


def _parse_report(report, name: str, fail) -> dict:
    if report is None:
        return {}
    if not isinstance(report, dict):
        fail("report", report, "must be a table")
    for key, value in report.items():
        if key not in REPORT_KEYS:
            fail(f"report.{key}", value, f"unknown key; known: {sorted(REPORT_KEYS)}")
        if key in ("figures", "claims", "table", "metrics") and not (
            isinstance(value, list) and all(isinstance(v, str) and v for v in value)
        ):
            fail(f"report.{key}", value, "must be a list of names")
        if key in ("role", "title", "primary", "nonconverged") and not (isinstance(value, str) and value):
            fail(f"report.{key}", value, "must be a non-empty string")
        if key == "role" and not is_slug(value):
            fail(f"report.{key}", value, "becomes file names: letters, digits, '_', '-' and '.' only")
        if key in ("figures", "claims"):
            for item in value:
                why = _plugin_name_problem(item)
                if why:
                    fail(f"report.{key}", item, why)
        if key == "order" and not _is_num(value):
            fail(f"report.{key}", value, "must be a number")
        if key == "reproduction" and not isinstance(value, bool):
            fail(f"report.{key}", value, "must be true or false")
    return {"role": name, "order": 100, "figures": [], "claims": [], "table": [], **report}


#: values of ``[report] nonconverged``
NONCONVERGED = ("failure", "ranked")


def _check_ranking(report: dict, scoring_table: dict, fail) -> None:
    """``[report] primary`` names a rankable result column; ``nonconverged`` is one of :data:`NONCONVERGED`."""
    from iocbench.scoring.columns import rankable

    if "primary" in report:
        extra = scoring.declared_columns(scoring_table)
        if report["primary"] not in rankable(extra):
            fail(
                "report.primary",
                report["primary"],
                f"not a rankable result column; choose one of {list(rankable(extra))}",
            )
    if "nonconverged" in report and report["nonconverged"] not in NONCONVERGED:
        fail("report.nonconverged", report["nonconverged"], f"choose one of {list(NONCONVERGED)}")


def _check_profiles(points: list[dict], resolved: dict, fail) -> None:
    """Every (system, profile) pair of the study's points gives true weights on its horizon (a vector
    profile naming a weight the system lacks, of the wrong shape, complex or non-finite: one line naming
    the key ``profiles`` and the value), before any cell runs."""
    import numpy as np

    seen = set()
    for point in points:
        key = (point["system"], point["profile"], float(point["Ts"]), int(point["N"]))
        if key in seen:
            continue
        seen.add(key)
        try:
            system = plugins.get_system(resolved[key[0]])
            profile = plugins.get_profile(resolved[key[1]])
        except Exception:  # noqa: BLE001 - a system or profile that cannot load is its cells' failure
            continue
        try:
            system.true_theta(profile, key[2] * np.arange(key[3] + 1))
        except Exception as exc:  # noqa: BLE001 - only the profile's own refusals are the study's error
            if str(exc).startswith("profile "):
                fail("profiles", key[1], f"on system {key[0]!r}: {exc}")


def _parse_base(base, axes, mode, fail) -> dict:
    if mode != "ablation":
        if base is not None:
            fail("base", base, 'only allowed with mode = "ablation"')
        return {}
    if base is not None and not isinstance(base, dict):
        fail("base", base, "must be a table")
    base = dict(base or {})
    out = {}
    for key, value in base.items():
        names = tuple(ALIASES.get(n, n) for n in grid.split_key(key))
        match = [a for a in axes if a[0] == names]
        if not match:
            fail(f"base.{key}", value, f"no axis {key!r} in this study; axes: {[', '.join(a[0]) for a in axes]}")
        pt = tuple(value) if len(names) > 1 and isinstance(value, list) else (value,)
        if len(pt) != len(names):
            fail(f"base.{key}", value, f"needs {len(names)} entries")
        for n, v in zip(names, pt):
            why = check_value(n, v)
            if why:
                fail(f"base.{key}", v, f"{n} {why}")
        out[names] = pt
    for names, points in axes:
        if names not in out:
            if len(points) > 1:
                fail("base", base, f"axis {', '.join(names)!r} has {len(points)} values: give its base value")
            out[names] = points[0]
    return out


def _parse_evaluate(ev, fail) -> list[dict]:
    if ev is None:
        return []
    if not isinstance(ev, dict) or not ev:
        fail("evaluate", ev, 'must be a non-empty table with keys Ts, N or "Ts, N"')
    axes = []
    for key, value in ev.items():
        try:
            names, points = grid.parse_axis(key, value)
        except ValueError as exc:
            fail(f"evaluate.{key}", value, str(exc))
        for n in names:
            if n not in ("Ts", "N"):
                fail(f"evaluate.{key}", value, f"unknown evaluation parameter {n!r}; use Ts, N")
        for pt in points:
            for n, v in zip(names, pt):
                why = check_value(n, v)
                if why:
                    fail(f"evaluate.{key}", v, f"{n} {why}")
        axes.append((names, points))
    if len({n for a in axes for n in a[0]}) != sum(len(a[0]) for a in axes):
        fail("evaluate", ev, "Ts or N given twice")
    return grid.product(axes)


def _parse_methods(methods, base_dir, fail, shared: dict) -> list[MethodEntry]:
    """The [[methods]] blocks. ``shared``: top-level keys that are not study axes; each must be a
    parameter of at least one method and becomes a grid axis of every method that has it (unless the
    method's block gives it)."""
    if methods is None:
        fail("methods", None, "required key is missing")
    if not isinstance(methods, list) or not methods:
        fail("methods", methods, "must be a non-empty list of names or [[methods]] tables")
    out = []
    for i, entry in enumerate(methods):
        if isinstance(entry, str):
            entry = {"name": entry}
        if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
            fail(f"methods[{i}]", entry, "needs a name (a registered method or path/to/file.py:Class)")
        spec = entry["name"]
        resolved = resolve_spec(spec, base_dir)
        try:
            cls = plugins.method_class(resolved)
        except Exception as exc:
            fail(f"methods[{i}].name", spec, f"unknown method: {exc}")
        style = {"label": cls.label or cls.name, "color": cls.color, "marker": cls.marker}
        for key in style:
            style[key] = entry.get(key, style[key])
            if style[key] is not None and not (isinstance(style[key], str) and style[key]):
                fail(f"methods[{i}].{key}", style[key], "must be a non-empty string")
            why = _style_problem(key, style[key]) if key in entry else None
            if why:
                fail(f"methods[{i}].{key}", style[key], why)
        axes, covered = [], set()
        for key, value in entry.items():
            if key in ("name", *STYLE):
                continue
            try:
                names, points = grid.parse_axis(key, value)
            except ValueError as exc:
                fail(f"methods[{i}] ({spec})", value, str(exc))
            for n in names:
                if n not in cls.parameters:
                    fail(
                        f"methods[{i}].{key}",
                        value,
                        f"unknown parameter {n!r} of method {cls.name!r}; known: {sorted(cls.parameters)}",
                    )
                if n in covered:
                    fail(f"methods[{i}].{key}", value, f"parameter {n!r} given twice")
                covered.add(n)
            axes.append((names, points))
        for key, value in shared.items():
            if key in cls.parameters and key not in covered:
                axes.append(grid.parse_axis(key, value))
        label = style["label"]
        assert label is not None  # starts as a str (cls.name at worst); replaced only by a checked string
        out.append(MethodEntry(spec, resolved, cls, label, axes, style["color"], style["marker"]))
    for key, value in shared.items():
        if not any(key in m.cls.parameters for m in out):
            known = sorted(TOP_KEYS | set(AXES) | set(ALIASES))
            fail(key, value, f"unknown key {key!r}: not a study key ({known}) nor a parameter of a listed method")
    return out


# ---- scenario keys (iocbench.scenario): their own block -----------------------------------------
def _parse_scenario(data: dict, path: Path, axes: list, base: dict, resolved: dict, evaluate: list):
    """(axes, base) with the scenario axes ([demonstrator], [mismatch], [observation], data) appended,
    every scenario point checked against every system and grid point (StudyError naming the file,
    the key and the value). An ablation varies them around their first value."""
    try:
        extra = studykeys.parse(data, path)
        if not extra:
            return axes, base
        systems = {spec: plugins.get_system(resolved[spec]) for spec in {p["system"] for p in grid.product(axes)}}
        pairs = None
        if data.get("mode") == "ablation":  # only the (study point, scenario point) pairs that run
            names = [n for names, _ in extra for n in names]
            full = grid.ablation(axes + extra, {**base, **{n: p[0] for n, p in extra}})
            pairs = [(pt, {n: pt[n] for n in names}) for pt in full]
        studykeys.validate(extra, grid.product(axes), systems, path, path.parent, evaluate, pairs)
    except ScenarioError as exc:
        raise StudyError(str(exc)) from None
    return axes + extra, {**base, **{names: points[0] for names, points in extra}}
