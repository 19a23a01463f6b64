"""Every column of a study's result rows, declared once: name, dtype, unit, direction, one-line doc.

The stored table's schema (:func:`schema`), ``iocbench results``, the leaderboard (:func:`rankable`,
:func:`lower_is_better`) and the columns glossary (:func:`glossary_rows`, :func:`glossary_markdown`)
read from :data:`COLUMNS`. A column family (``param_*``, ``hash_*``, ``prov_*``) is declared by its
prefix. A metric plugin (:class:`iocbench.metric.Metric`) names the columns it fills: the shipped
metrics' are declared here; a user's metric declares its own :class:`Column` objects.

dtype is one of ``float`` (NaN when missing), ``int``, ``str`` (None when missing), ``bool``
(None when missing); ``lower`` is True when smaller is better, False when larger is better, None
when the column is not a score.
"""

from __future__ import annotations

from dataclasses import dataclass

DTYPES = ("float", "int", "str", "bool")


@dataclass(frozen=True)
class Column:
    """One result column: ``name`` (a prefix ending in ``*`` for a family), ``dtype`` (:data:`DTYPES`),
    ``unit`` ("" when unitless), ``lower`` (smaller is better: True / False; None: not a score),
    ``doc`` (one line), ``group`` (the part of the row it belongs to)."""

    name: str
    dtype: str
    unit: str
    lower: bool | None
    doc: str
    group: str = "score"

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise ValueError(f"column {self.name!r}: dtype {self.dtype!r} is not one of {list(DTYPES)}")
        if not self.name or "\n" in self.doc:
            raise ValueError(f"column {self.name!r}: a name and a one-line doc are required")

    @property
    def missing(self):
        """The value of the column before it is scored (NaN for numbers, None otherwise)."""
        return float("nan") if self.dtype == "float" else None


def _cols(group: str, *specs: tuple[str, str, str, bool | None, str]) -> tuple[Column, ...]:
    return tuple(Column(name, dtype, unit, lower, doc, group) for name, dtype, unit, lower, doc in specs)


E9 = "state/input units"
REL = "relative"

PARAMETERS = _cols(
    "parameter",
    ("study", "str", "", None, "the study's name"),
    ("cell_id", "str", "", None, "sha256 of the cell's parameters (stable across code edits)"),
    ("key", "str", "", None, "sha256 of the parameters, the code the cell imports and the numeric packages' versions"),
    ("system", "str", "", None, "the system (registered name or path plugin)"),
    ("profile", "str", "", None, "the weight profile"),
    ("Ts", "float", "s", None, "sampling time of the demonstrations"),
    ("N", "int", "steps", None, "horizon of the training demonstrations"),
    ("D_train", "int", "demos", None, "training demonstrations"),
    ("D_val", "int", "demos", None, "validation demonstrations"),
    ("D_test", "int", "demos", None, "held-out test demonstrations"),
    ("noise", "float", E9, None, "standard deviation of the observation noise"),
    ("scenario", "str", "", None, "the cell's data stages (observation, demonstrator, mismatch, data: JSON; '' none)"),
    ("seed", "int", "", None, "the replicate's seed"),
    ("method", "str", "", None, "the method's registry name"),
    ("method_label", "str", "", None, "the method as figures and tables show it"),
    ("method_color", "str", "", None, "the method's matplotlib colour"),
    ("method_marker", "str", "", None, "the method's matplotlib marker"),
    ("method_spec", "str", "", None, "the method as the study names it"),
    ("method_params", "str", "", None, "the method's hyperparameters (JSON)"),
    ("param_*", "str", "", None, "one hyperparameter of the method (its value; JSON for lists and tables)"),
    ("hash_*", "str", "", None, "hash of one part of the code the cell ran (runner, method, system, profile, ...)"),
    ("seed_train", "int", "", None, "seed of the training demonstrations"),
    ("seed_val", "int", "", None, "seed of the validation demonstrations"),
    ("seed_test", "int", "", None, "seed of the test demonstrations"),
    ("row", "int", "", None, "0: the training point; 1...: the evaluation points"),
    ("evaluated_on", "str", "", None, '"test" (the training point on held-out demos) or "eval" (another Ts / N)'),
    ("eval_Ts", "float", "s", None, "sampling time the row is scored at"),
    ("eval_N", "int", "steps", None, "horizon the row is scored at"),
    ("seed_eval", "int", "", None, "seed of the row's evaluation demonstrations"),
)
OUTCOME = _cols(
    "outcome",
    ("status", "str", "", None, 'the run: "ok", "failed", "timeout", "skipped" or "not applicable"'),
    ("reason", "str", "", None, "why the run failed or was skipped"),
    ("traceback", "str", "", None, "the failed run's traceback"),
    ("method_status", "str", "", None, "the method's own status (diagnostics_['status'], e.g. max-iter, ABNORMAL)"),
    ("fit_converged", "bool", "", None, "the fit converged: method_status is none of max-iter, ABNORMAL, poor-fit..."),
    ("estimate", "str", "", None, "the estimate as JSON (iocbench-estimate/1, without wall time and provenance)"),
    ("score_reason", "str", "", None, "why an error is NaN (failed forward solves, e.g. 'not convex'), else ''"),
    ("metric_reason", "str", "", None, "why a metric plugin's value is NaN (e.g. 'regret: no true weights')"),
)
SCORES = _cols(
    "score",
    ("val_error", "float", E9, True, "paper eq. (9) on the (observed) validation demonstrations"),
    ("test_error", "float", E9, True, "paper eq. (9) on the noise-free held-out test demonstrations"),
    ("test_error_observed", "float", E9, True, "paper eq. (9) on the observed (noisy) test demonstrations"),
    ("test_error_truth", "float", E9, True, "paper eq. (9) of the true weights: the precision of the error itself"),
    ("error_floor", "float", E9, None, "the smallest error that means anything (10 x truth error, sqrt(eps) x RMS)"),
    ("noise_floor", "float", E9, None, "noise x sqrt(n + m): the floor of test_error_observed"),
    ("weight_error_max", "float", REL, True, "max |Theta_hat - Theta| at the test instants over max |Theta|"),
    ("weight_error_rms", "float", REL, True, "RMS |Theta_hat - Theta| at the test instants over max |Theta|"),
    ("weight_error_varying", "float", REL, True, "weight_error_max of the time-varying weight"),
    ("weight_error_const", "float", REL, True, "weight_error_max of the constant weights"),
    ("eval_error", "float", E9, True, "paper eq. (9) on the row's noise-free evaluation demonstrations"),
    ("eval_weight_error_max", "float", REL, True, "weight_error_max at the row's evaluation instants"),
    ("eval_weight_error_rms", "float", REL, True, "weight_error_rms at the row's evaluation instants"),
    ("iterations", "float", "", None, "the method's iterations (diagnostics_)"),
    ("objective", "float", "", None, "the method's final objective (diagnostics_)"),
)
#: the shipped metric plugins' columns (``metrics/``)
METRIC_COLUMNS = _cols(
    "metric",
    (
        "weight_error_scale_free",
        "float",
        REL,
        True,
        "max |c Theta_hat - Theta| / max |Theta| at the test instants, c > 0 the least-squares rescaling",
    ),
    (
        "regret",
        "float",
        REL,
        True,
        "(J_true(x_hat, u_hat) - J_true(x*, u*)) / J_true(x*, u*) on the test tasks' endpoints, mean over tasks",
    ),
    ("transfer_error", "float", E9, True, "paper eq. (9) on noise-free tasks of other initial states and horizons"),
)
IDENT = _cols(
    "identifiability",
    *[
        (f"ident_{k}_{s}", "float", "", None, f"{what} of the {kind} regressor at the estimate")
        for k, kind in (("const", "constant-weight"), ("model", "method's linearised"))
        for s, what in (
            ("rank", "numerical rank"),
            ("p", "number of coefficients"),
            ("cond", "condition number"),
            ("smin", "smallest relative singular value"),
        )
    ],
    ("ident_model_unseen_count", "float", "", None, "coefficients of the model no data can determine"),
    ("ident_const_null", "str", "", None, "undetermined coefficients of the constant-weight regressor"),
    ("ident_const_weak", "str", "", None, "weakly determined coefficients of the constant-weight regressor"),
    ("ident_model_null", "str", "", None, "undetermined coefficients of the method's model"),
    ("ident_model_null_weights", "str", "", None, "weights with undetermined coefficients"),
    ("ident_model_unseen", "str", "", None, "coefficients undetermined by construction (e.g. step 0's state weights)"),
    ("ident_model_weak", "str", "", None, "weakly determined coefficients of the method's model"),
    ("ident_model_weak_weights", "str", "", None, "weights with weakly determined coefficients"),
)
SELECTION = _cols(
    "selection",
    ("sel_param", "str", "", None, "the hyperparameter chosen on validation data (e.g. beta, window)"),
    ("sel_value", "str", "", None, "its chosen value"),
    ("sel_grid", "str", "", None, "its candidates (JSON)"),
    ("sel_at_edge", "str", "", None, '"low" / "high" when the chosen value is the first / last of the grid'),
)
UNCERTAINTY = _cols(
    "uncertainty",
    ("unc_kind", "str", "", None, "kind of the estimate's standard errors"),
    ("unc_noise_std", "float", E9, None, "residual standard deviation behind the standard errors"),
    ("unc_std", "str", "", None, "standard errors of the weights (JSON list; null = infinite)"),
    ("unc_coverage", "float", "", None, "share of the unc_n pairs with truth in Theta_hat +- 1.96 std"),
    ("unc_n", "float", "", None, "(instant, free weight) pairs with a finite standard error, behind unc_coverage"),
    ("unc_no_interval", "float", "", None, "pairs without an interval (std missing or infinite), never covering"),
    ("unc_undetermined", "str", "", None, "weights the standard errors call undetermined"),
    ("unc_poorly", "str", "", None, "weights the standard errors call poorly determined"),
)
TIMING = _cols(
    "timing",
    ("fit_wall_s", "float", "s", True, "wall time of the method's fit"),
    ("cell_wall_s", "float", "s", None, "wall time of the whole cell (data, fit, scores)"),
    ("started_at", "str", "", None, "when the cell started (UTC, ISO 8601)"),
    ("finished_at", "str", "", None, "when the cell finished (UTC, ISO 8601)"),
)
PROVENANCE = _cols(
    "provenance",
    ("prov_*", "str", "", None, "where the row was computed: versions, git commit, machine, host, CPUs"),
    ("prov_pid", "int", "", None, "the cell process's id"),
    ("cell", "int", "", None, "position of the cell in the study (added when the rows are read)"),
)

#: every declared column, in the order of a stored row
COLUMNS: tuple[Column, ...] = (
    PARAMETERS + OUTCOME + SCORES + METRIC_COLUMNS + IDENT + SELECTION + UNCERTAINTY + TIMING + PROVENANCE
)
_BY_NAME = {c.name: c for c in COLUMNS}
_FAMILIES = tuple(c for c in COLUMNS if c.name.endswith("*"))
#: the timing columns (what differs between two runs of the same cell)
TIMING_COLUMNS = tuple(c.name for c in TIMING)


def column(name: str, extra: tuple[Column, ...] = ()) -> Column | None:
    """The declaration of ``name`` (a family's for ``param_x``, ``hash_x``, ``prov_x``; ``extra``: the
    columns of a study's own metrics), or None when it is not declared."""
    for c in extra:
        if c.name == name:
            return c
    if name in _BY_NAME:
        return _BY_NAME[name]
    return next((c for c in _FAMILIES if name.startswith(c.name[:-1])), None)


def names(group: str | None = None) -> tuple[str, ...]:
    """Names of the declared (non-family) columns, of one ``group`` or all."""
    return tuple(c.name for c in COLUMNS if not c.name.endswith("*") and (group is None or c.group == group))


def of_dtype(dtype: str, groups: tuple[str, ...] | None = None) -> tuple[str, ...]:
    """Declared (non-family) column names of ``dtype`` (in ``groups``, or all)."""
    return tuple(
        c.name
        for c in COLUMNS
        if c.dtype == dtype and not c.name.endswith("*") and (groups is None or c.group in groups)
    )


def rankable(extra: tuple[Column, ...] = ()) -> tuple[str, ...]:
    """Columns a leaderboard can rank by: the numeric scores where smaller is better (``lower`` True)."""
    return tuple(c.name for c in (*COLUMNS, *extra) if c.lower is True and c.dtype in ("float", "int"))


def lower_is_better(name: str, extra: tuple[Column, ...] = ()) -> bool:
    """True when smaller values of ``name`` are better; ValueError naming it when it is not a score."""
    c = column(name, extra)
    if c is None or c.lower is None:
        raise ValueError(f"column {name!r} is not a score; rankable columns: {list(rankable(extra))}")
    return bool(c.lower)


def check_row(row: dict, extra: tuple[Column, ...] = ()) -> None:
    """ValueError naming the first column of ``row`` that is not declared or whose value does not have
    its dtype (None and NaN stand for missing)."""
    for name, value in row.items():
        c = column(name, extra)
        if c is None:
            raise ValueError(f"result column {name!r} is not declared in iocbench.scoring.columns")
        if value is None or (isinstance(value, float) and value != value):
            continue
        ok = {
            "float": isinstance(value, (int, float)) and not isinstance(value, bool),
            "int": isinstance(value, int) and not isinstance(value, bool),
            "str": isinstance(value, (str, bool, int, float)),  # families hold scalars as themselves
            "bool": isinstance(value, bool),
        }[c.dtype]
        if not ok:
            raise ValueError(f"result column {name!r}: value {value!r} is not of dtype {c.dtype}")


def schema(extra: tuple[Column, ...] = ()) -> dict[str, str]:
    """{column: dtype} of the declared non-family columns (and ``extra``), in row order."""
    out = {c.name: c.dtype for c in COLUMNS if not c.name.endswith("*")}
    out.update({c.name: c.dtype for c in extra})
    return out


def glossary_rows(extra: tuple[Column, ...] = ()) -> list[dict[str, str]]:
    """One dict per declared column (name, group, dtype, unit, better, doc): the columns glossary."""
    better = {True: "lower", False: "higher", None: ""}
    return [
        {"name": c.name, "group": c.group, "dtype": c.dtype, "unit": c.unit, "better": better[c.lower], "doc": c.doc}
        for c in (*COLUMNS, *extra)
    ]


def glossary_markdown(extra: tuple[Column, ...] = ()) -> str:
    """The columns glossary as a Markdown table (for docs/)."""
    head = "| column | group | dtype | unit | better | meaning |\n| --- | --- | --- | --- | --- | --- |\n"
    cells = ("group", "dtype", "unit", "better")
    body = "".join(
        f"| `{r['name']}` | " + " | ".join(r[k] for k in cells) + f" | {r['doc'].replace('|', '/')} |\n"
        for r in glossary_rows(extra)
    )
    return head + body
