"""Pages generated from the code and the committed records before Sphinx reads the sources.

- ``generated/study_keys.md``: every key a study file may have (the key sets of
  :mod:`iocbench.study.spec`, with types, defaults and meanings; a key of the code without an entry here
  stops the build, and so does an entry for a key the code does not have); the keys of the ``[report]``,
  ``[scoring]``, ``[demonstrator]`` and ``[observation]`` tables are read from the code's declarations
  of them (:data:`TABLE_KEYS`);
- ``generated/results_columns.md``: the columns of a study's stored results, from their declarations in
  :mod:`iocbench.scoring.columns` (a group without a title here stops the build);
- ``generated/performance.md``: every committed benchmark record (``results/reference/perf/*.json``), each
  number with the command that measured it.

The functions are pure (text in, text out) so that tests/test_docs_site.py checks them without Sphinx.
"""

from __future__ import annotations

import json
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent
GENERATED = DOCS / "generated"

#: {key: (TOML type, default, meaning)} of the top-level keys and axes of a study file
STUDY_KEYS = {
    "name": ("string `[A-Za-z0-9_-]+`", "required", "names the study and its results directory"),
    "description": ("string", '`""`', "one line shown in listings and as the report section's title"),
    "mode": (
        "string",
        '`"grid"`',
        "`grid`: the cartesian product of every axis; `ablation`: the base point and every axis varied alone "
        "(a method parameter given one value is fixed at it)",
    ),  # fmt: skip
    "systems": (
        "string or list of strings",
        "required",
        "system names, or `path/to/file.py:Class` relative to the study file (alias `system`)",
    ),  # fmt: skip
    "profiles": (
        "string or list of strings",
        "required",
        "weight profile names, or `path/to/file.py:function` (alias `profile`)",
    ),  # fmt: skip
    "Ts": ("number or list", "required", "sampling time [s], > 0"),
    "N": ("integer or list", "required", "horizon [steps], >= 2"),
    "D_train": ("integer or list", "required", "number of training demonstrations, >= 1"),
    "D_val": ("integer or list", "required", "number of validation demonstrations (model selection), >= 1"),
    "D_test": ("integer or list", "required", "number of held-out test demonstrations, >= 1"),
    "noise": (
        "number or list",
        "`0`",
        "standard deviation of the observation noise on every recorded state and input (their units), >= 0",
    ),  # fmt: skip
    "seeds": ("integer or list of integers", "`[0]`", "a count (`3` means seeds 0, 1, 2) or explicit seeds >= 0"),
    "methods": ("list of strings or of tables", "required", "`[[methods]]` tables (below), or plain method names"),
    "evaluate": (
        "table",
        "none",
        "also score every estimate on new demonstrations at other `Ts`, `N` or coupled "
        '`"Ts, N"` values (a missing key means the training value)',
    ),  # fmt: skip
    "pairing": (
        "string",
        '`"independent"`',
        "how cells share demonstrations: `independent`, every cell its own draw (seeds hashed from all its "
        "data parameters); `common`, common random numbers (every cell at one seed shares the draw of each role)",
    ),  # fmt: skip
    "cell_timeout": (
        "number [s]",
        "3600",
        "a cell's process is killed after this many seconds and stored as `timeout` (a solver that never "
        "returns cannot wedge a study); `iocbench run --cell-timeout` overrides it",
    ),  # fmt: skip
    "base": ("table", "none", "ablation mode only: the base value of every axis with several values"),
    "report": ("table", "none", "the study's section in the report (keys below)"),
    "scoring": ("table", "none", "the study's own metric plugins and the shipped metrics' options (keys below)"),
    "demonstrator": (
        "table, or a list of tables",
        'none (`kind = "optimal"`)',
        "scenario stage: who produces the demonstrations (below); a list of tables is one axis whose points are "
        'whole tables, keys that vary together (`demonstrator = [{kind = "optimal"}, {kind = "mpc", horizon = 5}]`)',
    ),
    "mismatch": (
        "table, or a list of tables",
        "none",
        "scenario stage: the demonstrations' plant, physical parameters x factor (below); a list of tables is one "
        "axis of whole tables (`mismatch = [{m1 = 1.0, m2 = 1.0}, {m1 = 1.2, m2 = 1.2}]`)",
    ),
    "observation": (
        "table, or a list of tables",
        "none (all observed)",
        "scenario stage: what of the demonstrations is observed (below); a list of tables is one axis of whole "
        "tables (`observation = [{}, {every = 2}, {missing = 0.1}]`, `{}` observing everything), so that keys "
        "naming one system's channels vary only where that system runs in an ablation",
    ),
    "data": (
        "string or list of strings",
        "none",
        "recorded demonstrations, an `.npz` file (from `iocbench demos` or `iocbench import`) relative to the "
        "study file; a top-level key, before any table; not with the stage tables; `noise` must be 0",
    ),  # fmt: skip
}

#: what the study file's tables whose keys the code declares are for: {table: (the key set, intro)}
TABLE_KEYS = {
    "report": ("iocbench.study.spec:REPORT_KEYS", "The study's section in the report."),
    "scoring": (
        "iocbench.study.scoring:SCORING_KEYS",
        "Every registered metric (`metrics/`, entry points `iocbench.metrics`) scores every cell; this table adds "
        "the study's own (each declares the result columns it fills) and sets the shipped metrics' options.",
    ),
    "demonstrator": (
        "iocbench.scenario.demonstrator:KEYS",
        "Who produces the demonstrations: the generator's open-loop optimum (`optimal`), a receding-horizon "
        "controller of the true cost (`mpc`), or the optimal demonstrator re-planned every step with noise on "
        "the executed input (`noisy`). The true weights stay the scoring truth.",
    ),
    "observation": (
        "iocbench.scenario.observation:KEYS",
        "What of the demonstrations the methods see, applied in this order: noise, outliers, sub-sampling "
        "(`every`), the observed states and inputs, a missing segment. Unobserved entries are NaN with a mask; "
        "a method that cannot use what is observed gets the status `not applicable`. `noise` here replaces "
        "the study's `noise` (which must then be 0).",
    ),
}

SCENARIO_EXAMPLE = """\
name = "my_scenarios"
systems = "sys1"
profiles = "theta_m1"
Ts = 0.1
N = 30
D_train = 5
D_val = 2
D_test = 2
methods = ["spioc"]

[demonstrator]
kind = "mpc"
horizon = [5, 10]           # a list is a grid axis, named demonstrator.horizon

[mismatch]
m1 = 1.2                    # demonstrations from m1 x 1.2; the methods get the nominal model

[observation]
states = ["x1", "x2", "x3"] # positions only (a list-valued key: an axis is a list of lists)
every = [1, 2]              # keep every 2nd sample: Ts' = 0.2, N' = 15
noise = {x1 = 0.01, x2 = 0.01, x3 = 0.01}
"""

RECORDED_EXAMPLE = """\
name = "my_recordings"
data = "demos.npz"          # from iocbench import recorded.csv demos.npz --system sys1
systems = "sys1"
profiles = "theta_m1"       # still required: names the rows
Ts = 0.1                    # the file's
N = 30                      # the file's
D_train = 5                 # per seed, the file's demonstrations split at random into disjoint sets
D_val = 2
D_test = 2
methods = ["spioc", "ttd-ioc"]
"""

EXAMPLE = """\
name = "my_study"
description = "spIOC against TTD-IOC on my pendulum, with noise"
systems = ["my_pendulum.py:DampedPendulum", "sys1"]
profiles = ["theta_m1"]
Ts = 0.1
N = 30
D_train = [5, 10]           # a list is a grid axis
D_val = 3
D_test = 3
noise = [0.0, 0.01]
seeds = 2
pairing = "common"          # every cell at one seed gets the same demonstrations
evaluate = {"Ts, N" = [[0.05, 60]]}

[[methods]]
name = "spioc"

[[methods]]
name = "ttd-ioc"
label = "TTD-IOC"
E = [1, 2]                  # a method parameter; a list is a grid axis

[scoring]
transfer_tasks = 2          # the shipped transfer_error metric: 2 tasks per horizon

[report]
title = "My pendulum"
table = ["system", "noise"]
primary = "test_error"      # the leaderboard ranks by this score
"""


def study_keys_page() -> str:
    """The study-file reference (Markdown); raises ValueError when the code and STUDY_KEYS disagree."""
    from iocbench.study import spec
    from iocbench.study.cellspec import PAIRINGS

    code_keys = {k for k in spec.TOP_KEYS} | {spec.ALIASES.get(a, a) for a in spec.AXES}
    code_keys = {({v: k for k, v in spec.ALIASES.items()}).get(k, k) for k in code_keys}
    documented = set(STUDY_KEYS)
    if code_keys != documented:
        raise ValueError(
            f"study keys of iocbench.study.spec and docs/_ext/iocbench_docs.py differ: undocumented "
            f"{sorted(code_keys - documented)}, documented but unknown {sorted(documented - code_keys)}"
        )
    required = {({v: k for k, v in spec.ALIASES.items()}).get(k, k) for k in spec.REQUIRED} | {"name"}
    for key, (_, default, _) in STUDY_KEYS.items():
        if (default == "required") != (key in required) and key != "methods":
            raise ValueError(f"study key {key!r}: required in the code is {key in required}, not in the docs")
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    rows += [f"| `{k}` | {t} | {d} | {m} |" for k, (t, d, m) in STUDY_KEYS.items()]
    tables = []
    if set(TABLE_KEYS) - documented:
        raise ValueError(f"TABLE_KEYS documents tables that are no study key: {sorted(set(TABLE_KEYS) - documented)}")
    for table, (where, intro) in TABLE_KEYS.items():
        tables += [f"## The `[{table}]` table", "", intro, f"Its keys are those of `{where.replace(':', '.')}`:", ""]
        tables += ["| key | meaning |", "|---|---|", *[f"| `{k}` | {_cell(m)} |" for k, m in _keys(where).items()], ""]
    style = ", ".join(f"`{s}`" for s in spec.STYLE)
    return "\n".join(
        [
            "# Study files",
            "",
            "A study is a TOML file; `iocbench studies` lists the shipped ones (`iocbench/shipped_studies/`), and",
            "any path works. It is read and checked before anything runs: an unknown key, a value out of range or",
            "a plugin that does not resolve ends the command with one line naming the file, the key and the value.",
            "This page is generated from the key sets of `iocbench.study.spec` when the documentation is built.",
            "",
            "## An example",
            "",
            "```toml",
            EXAMPLE.rstrip("\n"),
            "```",
            "",
            "## Top-level keys and axes",
            "",
            "Every axis key takes a scalar or a list; a list is a grid axis. A *coupled* key names several axes "
            'that vary together, `"Ts, N" = [[0.1, 20], [0.05, 40]]`, instead of the plain keys. Any other '
            "top-level key is a method parameter for every method that has it.",
            "",
            *rows,
            "",
            f"Modes: {', '.join(f'`{m}`' for m in spec.MODES)}. Grid mode runs the cartesian product of every axis, "
            "every method and its parameter grid, and every seed. Ablation mode runs the base point plus every "
            "axis varied alone, method parameters included (their base is the method's default); seeds stay full "
            "products.",
            "",
            "## Method tables",
            "",
            "Each `[[methods]]` table has a `name` (a registered method or `path/to/file.py:Class`, relative to "
            f"the study file), optionally the display keys {style} (one method has one look in every figure), "
            "and any of the method's parameters (see the parameter reference): a list is a grid axis, a "
            "list-valued parameter is written as a list of lists, `[[1, 2]]`.",
            "",
            f"Pairings: {', '.join(f'`{p}`' for p in PAIRINGS)}.",
            "",
            *tables,
            "## The `[mismatch]` table",
            "",
            "Keys are the system's physical parameters (`iocbench systems` lists them), values factors > 0: the",
            "demonstrations come from the system with each named parameter multiplied by its factor, and the",
            "methods get the nominal system. The factors must leave a valid system.",
            "",
            "## Scenario stages",
            "",
            "`[demonstrator]`, `[mismatch]` and `[observation]` change the data a cell's methods see (see",
            "`iocbench.scenario`); `data` replaces the generated demonstrations by recorded ones. Every value of a",
            "stage may be a list, a grid axis named `stage.key`; a list-valued key (`observation.states`) takes a",
            "list of lists as an axis, and a list of tables (`noise`, `outliers`) is an axis too. The cell's",
            "stages are stored in its `scenario` column (JSON). Every point is checked against every system of",
            "the study before any cell runs; scenario keys do not combine with `evaluate`.",
            "",
            "```toml",
            SCENARIO_EXAMPLE.rstrip("\n"),
            "```",
            "",
            "Recorded demonstrations (`iocbench import` makes the file from a CSV, see the command line page):",
            "",
            "```toml",
            RECORDED_EXAMPLE.rstrip("\n"),
            "```",
            "",
            "Without true weights in the file the weight errors are NaN with a reason; the prediction errors are",
            "scored on the held-out test demonstrations.",
            "",
        ]
    )


def _keys(where: str) -> dict[str, str]:
    """The {key: meaning} dict named ``module:ATTR`` (the code's own declaration of a table's keys)."""
    import importlib

    module, _, attr = where.partition(":")
    return dict(getattr(importlib.import_module(module), attr))


#: the title of each group of :mod:`iocbench.scoring.columns` (``Column.group``), in page order
COLUMN_GROUPS = {
    "parameter": "The cell's parameters",
    "outcome": "Status and reasons",
    "score": "Scores",
    "metric": "Metric plugins' scores",
    "identifiability": "Identifiability of the weights",
    "selection": "Hyperparameter selection",
    "uncertainty": "Standard errors and coverage",
    "timing": "Timing",
    "provenance": "Provenance",
}


def results_columns_page() -> str:
    """The results columns, generated from the declarations of :mod:`iocbench.scoring.columns` (name,
    dtype, unit, better, meaning) by group; ValueError when a declared group has no title here."""
    from iocbench.scoring import columns

    rows = columns.glossary_rows()
    unknown = sorted({r["group"] for r in rows} - set(COLUMN_GROUPS))
    if unknown:
        raise ValueError(f"column groups of iocbench.scoring.columns without a title in COLUMN_GROUPS: {unknown}")
    out = [
        "# Results columns",
        "",
        "One row per cell and evaluation (`row` 0 is the held-out test score, further rows the `evaluate`",
        "points), as `iocbench.study_results` returns them (a pandas DataFrame) and `iocbench results --csv`",
        "writes them. This page is generated from the column declarations of `iocbench.scoring.columns`",
        "(every row a cell writes is checked against the same declarations), so it lists what the code writes.",
        "A name ending in `*` is a family: `param_E` is the method parameter `E` of the cell. *better* says",
        "whether a smaller (`lower`) or larger (`higher`) value is better; a column without it is not a score",
        "(the leaderboard ranks only by scores). A study's own metrics (`[scoring] metrics`) add the columns",
        "they declare. `iocbench results --columns` prints the same table in a terminal.",
        "",
    ]
    for group, title in COLUMN_GROUPS.items():
        mine = [r for r in rows if r["group"] == group]
        if not mine:
            continue
        out += [f"## {title}", "", "| column | dtype | unit | better | meaning |", "|---|---|---|---|---|"]
        out += [f"| `{r['name']}` | {r['dtype']} | {r['unit']} | {r['better']} | {_cell(r['doc'])} |" for r in mine]
        out.append("")
    return "\n".join(out)


def _cell(v) -> str:
    if isinstance(v, float):
        v = f"{v:.3g}"
    return str(v).replace("|", "\\|").replace("\n", " ")


def performance_page(records: list[Path]) -> str:
    """Every committed benchmark record with the command that measured it (no number typed here)."""
    out = [
        "# Performance",
        "",
        "Generated from the committed benchmark records (`results/reference/perf/*.json`) when the",
        "documentation is built: each number below comes from the record's run, with the command that",
        "measured it and the machine it ran on. Nothing on this page is typed by hand; a record is",
        "replaced by running its command again.",
        "",
    ]
    if not records:
        return "\n".join(out + ["No benchmark record is committed.", ""])
    for path in records:
        rec = json.loads(path.read_text())
        if not isinstance(rec, dict):  # a bare list of rows
            rec = {"rows": rec}
        scalars = {k: v for k, v in rec.items() if not isinstance(v, (list, dict))}
        command = scalars.pop("command", None)
        out += [f"## `{path.name}`", ""]
        out += [f"Measured by `{command}`." if command else "The record names no command.", ""]
        out += ["| field | value |", "|---|---|"]
        out += [f"| {_cell(k)} | {_cell(v)} |" for k, v in scalars.items()]
        out.append("")
        for key, value in rec.items():
            if isinstance(value, list) and value and all(isinstance(r, dict) for r in value):
                cols = list(dict.fromkeys(c for r in value for c in r))
                out += [f"`{key}`:", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
                out += ["| " + " | ".join(_cell(r.get(c, "")) for c in cols) + " |" for r in value]
                out.append("")
            elif isinstance(value, list):
                out += [f"`{key}`: " + ", ".join(f"`{v}`" for v in value), ""]
            elif isinstance(value, dict):
                out += [f"`{key}`:", "", "| key | value |", "|---|---|"]
                out += [f"| {_cell(k)} | {_cell(v)} |" for k, v in value.items()]
                out.append("")
    return "\n".join(out)


def write_if_changed(path: Path, text: str) -> None:
    """Write ``text`` unless the file holds it already (Sphinx then rereads only what changed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)


def generate(_app=None) -> None:
    write_if_changed(GENERATED / "study_keys.md", study_keys_page())
    write_if_changed(GENERATED / "results_columns.md", results_columns_page())
    records = sorted((ROOT / "results" / "reference" / "perf").glob("*.json"))
    write_if_changed(GENERATED / "performance.md", performance_page(records))


def setup(app):
    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
