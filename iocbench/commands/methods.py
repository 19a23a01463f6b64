"""Method subcommands: ``methods`` (listing), ``fit`` (estimate to JSON), ``score`` (evaluate an estimate).

    iocbench methods [NAME ...] [--json | --markdown]
    iocbench fit --method NAME|file.py:Class [--param KEY=VALUE ...] --system S --data train.npz
                 [--val val.npz] [--normalize WEIGHT=VALUE] --out estimate.json
    iocbench score --estimate estimate.json --data val.npz [--system S] [--json]

``--param`` values are typed: JSON first (1, 2.5, true, null, [1, 2], "text"), then Python
literals (True, None, (1, 2)), else the bare string. ``score`` prints the validation error (paper
eq. (9)) and, when the data file carries the true weights, the weight-recovery error (``--json``: with
the estimate's standard errors). ``fit`` prints each weight with its standard error when the method gives one.
Exit codes: 0 ok; 1 the fit failed (the method raised, or returned a non-finite Theta_hat or objective;
no estimate is written, an old ``--out`` file is left untouched) or a forward solve of ``score``
failed (validation error inf); 2 bad input (one line naming it); 3 the method skips this problem
(its reason is printed). Training data need N >= 2 steps.
"""

from __future__ import annotations

import ast
import json
import math
import sys

from iocbench.commands import _args
from iocbench.commands._args import add_allow_path_plugins, help_texts, key_values
from iocbench.core.threads import blas_limited

#: per subcommand: (one-paragraph description, examples)
HELP = {
    "methods": (
        (
            "List the registered IOC methods with every hyperparameter and its default, and how each "
            "extends the estimated weights beyond the training instants. With NAME (a registered name or "
            "file.py:Class), every parameter of that method with its kind, allowed range or choices, unit "
            "and a one-line description. Any parameter can be set with `iocbench fit --param` or varied as "
            "a grid axis in a study file. --markdown prints the parameter reference page (docs/methods.md)."
        ),
        [
            "iocbench methods",
            "iocbench methods ttd-ioc",
            "iocbench methods --json",
            "iocbench methods --markdown > docs/methods.md",
        ],
    ),
    "fit": (
        (
            "Fit an IOC method to training demonstrations and write the estimate (JSON: the method, its "
            "parameters, the system, Theta_hat at the training instants and the method's model, readable "
            "by `iocbench score`, `plot`, `compare` and iocbench.load_estimate). With --val, methods that"
            " select a hyperparameter (TTD-IOC's beta line search) use those demonstrations, and the "
            "validation error is printed. The scale of the weights is fixed by one weight (--normalize)."
        ),
        [
            "iocbench fit --method ttd-ioc --param E=2 --system sys1 --data train.npz --val val.npz --out est.json",
            "iocbench fit --method spioc --system sys1 --data train.npz --out spioc.json",
            "iocbench fit --method my_method.py:RidgeConstant --system sys1 --data train.npz --out r.json",
        ],
    ),
    "score": (
        (
            "Score an estimate on demonstrations: the error on that data file (the paper's validation "
            "error e_v, eq. (9): forward-solve the optimal-control problem with the estimated weights "
            "from each demonstration's endpoints, RMS deviation of states and inputs, in their units) "
            "and, when the file carries the true weights, the weight error relative to max |Theta|. Exit "
            "status 1 if a forward solve failed."
        ),
        [
            "iocbench score --estimate est.json --data val.npz",
            "iocbench score --estimate est.json --data test.npz --json",
            "iocbench score --estimate pend.json --data pend.npz --system my_pendulum.py:DampedPendulum",
        ],
    ),
}


def register(sub) -> None:
    p = sub.add_parser(
        "methods", help="list registered IOC methods with their parameters and defaults", **help_texts(HELP, "methods")
    )
    p.add_argument("names", nargs="*", metavar="NAME", help="methods to describe in full (default: all, briefly)")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print JSON instead of text")
    fmt.add_argument("--markdown", action="store_true", help="print the parameter reference page (Markdown)")
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser(
        "fit", help="fit an IOC method on demonstrations and write the estimate (JSON)", **help_texts(HELP, "fit")
    )
    p.add_argument("--method", required=True, help="registered name or path/to/file.py:ClassName")
    _args.add_key_values(p, "--param", "method hyperparameter, repeatable; typed (JSON or Python literal, else string)")
    p.add_argument("--system", required=True, help="registered name or path/to/file.py:ClassName")
    _args.add_key_values(p, "--system-param", "system parameter, repeatable (as for `iocbench demos --param`)")
    p.add_argument("--data", required=True, help="training demonstrations (.npz or .csv)")
    p.add_argument("--val", default=None, help="validation demonstrations (model selection)")
    p.add_argument(
        "--normalize",
        default=None,
        metavar="WEIGHT=VALUE",
        help="weight fixed for scale (default: first constant weight at its true value)",
    )
    p.add_argument("--out", required=True, help="output estimate .json")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser(
        "score", help="error (and weight error) of an estimate on a demonstration file", **help_texts(HELP, "score")
    )
    p.add_argument("--estimate", required=True, help="estimate .json written by `iocbench fit`")
    p.add_argument("--data", required=True, help="demonstrations (.npz or .csv) to score on")
    p.add_argument(
        "--system", default=None, help="override the system stored in the estimate (needed for file-defined systems)"
    )
    _args.add_key_values(p, "--system-param", "system parameter for --system, repeatable")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_allow_path_plugins(p)
    p.set_defaults(func=cmd_score)


# ---- parsing ------------------------------------------------------------------------------------
def parse_value(text: str):
    """Typed value of a ``--param`` string: JSON, else a Python literal, else the string itself."""
    text = text.strip()
    try:
        return json.loads(text)
    except (ValueError, RecursionError):  # JSONDecodeError, or an integer of more than 4300 digits
        pass
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        return text


def parse_method_params(items: list[str]) -> dict:
    """``KEY=VALUE`` strings -> method keyword arguments (typed by :func:`parse_value`)."""
    return {key: parse_value(value) for _, key, value in key_values(items, "--param")}


def _system(spec: str, items: list[str]):
    from iocbench.commands._args import parse_params
    from iocbench.plugins import get_system

    return get_system(spec, **parse_params(items, "--system-param"))


# ---- methods ------------------------------------------------------------------------------------
def method_row(cls) -> dict:
    """A method class described: name, class, parameters (defaults), specs, extension, summary."""
    doc = (cls.__doc__ or sys.modules[cls.__module__].__doc__ or "").strip()
    return {
        "name": cls.name,
        "class": f"{cls.__module__}:{cls.__qualname__}",
        "parameters": dict(cls.parameters),
        "specs": {
            k: {"default": cls.parameters[k], "kind": s.kind, "allowed": s.allowed(), "unit": s.unit, "doc": s.doc}
            for k, s in cls.parameter_specs.items()
        },
        "extension": cls.extension,
        "doc": doc.splitlines()[0] if doc else "",
    }


def method_rows(names: list[str] | None = None) -> list[dict]:
    """One dict per method (:func:`method_row`): the named ones (registered or ``file.py:Class``), else
    every registered method."""
    from iocbench.plugins import method_class, methods

    if names:
        return [method_row(method_class(n)) for n in names]
    return [method_row(cls) for _, cls in sorted(methods().items())]


def _spec_line(key: str, spec: dict) -> str:
    unit = f" [{spec['unit']}]" if spec["unit"] else ""
    what = f": {spec['doc']}" if spec["doc"] else ""
    return f"{key} = {json.dumps(spec['default'])}  ({spec['allowed']}{unit}){what}"


def parameters_markdown(rows: list[dict]) -> str:
    """The parameter reference page: per method its summary, extension rule and a table of parameters."""
    out = [
        "# Method parameters",
        "",
        "Generated by `iocbench methods --markdown` from each method's parameter specs; a test keeps it "
        "equal to the code. Set a parameter with `iocbench fit --param KEY=VALUE` or vary it in a study file.",
    ]
    for r in rows:
        out += ["", f"## `{r['name']}`", "", r["doc"], "", f"Away from the training instants: {r['extension']}.", ""]
        if not r["specs"]:
            out.append("No hyperparameters.")
            continue
        out += ["| parameter | default | allowed | unit | meaning |", "|---|---|---|---|---|"]
        for k, s in r["specs"].items():
            cells = [f"`{k}`", f"`{json.dumps(s['default'])}`", s["allowed"], s["unit"], s["doc"]]
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(out) + "\n"


def cmd_methods(args) -> int:
    rows = method_rows(args.names)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    if args.markdown:
        sys.stdout.write(parameters_markdown(rows))
        return 0
    for r in rows:
        print(f"{r['name']}: {r['doc']}")
        if args.names:
            print(f"  class: {r['class']}")
            for key, spec in r["specs"].items():
                print(f"  {_spec_line(key, spec)}")
            if not r["specs"]:
                print("  parameters: (none)")
        else:
            params = ", ".join(f"{k}={json.dumps(v)}" for k, v in r["parameters"].items()) or "(none)"
            print(f"  parameters: {params}")
        print(f"  extension: {r['extension']}")
    return 0


# ---- fit ----------------------------------------------------------------------------------------
@blas_limited  # the KKT build, the fit and the validation solves are small-matrix work: one BLAS thread
def cmd_fit(args) -> int:
    from pathlib import Path

    from numpy.linalg import LinAlgError

    from iocbench.core.demofiles import load_demos
    from iocbench.core.problem import Normalization, Problem
    from iocbench.plugins import method_class

    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out {args.out!r}: the estimate is written as .json")
    if not out.parent.is_dir():
        raise ValueError(f"--out {args.out!r}: directory {str(out.parent)!r} does not exist")
    if out.is_dir():
        raise ValueError(f"--out {args.out!r}: is a directory")
    method = method_class(args.method)(**parse_method_params(args.param))
    system = _system(args.system, args.system_param)
    train = load_demos(args.data, system)
    if train.N < 2:
        raise ValueError(f"--data {args.data!r}: N={train.N} steps per demonstration; fitting needs N >= 2")
    val = load_demos(args.val, system) if args.val else None
    norm = Normalization.parse(args.normalize) if args.normalize else None
    problem = Problem.build(system, train, val, norm)
    skip, reason = method.skip(problem)
    if skip:
        print(f"iocbench fit: method {method.name!r} skips this problem: {reason}", file=sys.stderr)
        return 3
    from iocbench.estimate import check_finite, save

    try:
        method.fit(problem)
    except (RuntimeError, ValueError, ArithmeticError, LinAlgError) as exc:  # a failed fit: one line, no estimate
        from iocbench.core.plaintext import failure

        print(f"iocbench fit: method {method.name!r} failed: {failure(exc)}", file=sys.stderr)
        return 1
    except SystemExit as exc:  # a plugin ending the interpreter is a failed fit, not a success without a file
        print(
            f"iocbench fit: method {method.name!r} failed: it called sys.exit({exc.code!r}) during fit; "
            "no estimate written",
            file=sys.stderr,
        )
        return 1
    except Exception as exc:  # noqa: BLE001 - a plugin's own bug (e.g. TypeError): one line; --debug shows it
        if getattr(args, "_debug", False):
            raise
        print(f"iocbench fit: method {method.name!r} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    try:
        check_finite(method)
    except ValueError as exc:
        print(f"iocbench fit: {exc}; no estimate written", file=sys.stderr)
        return 1
    val_error = problem.validation_error(method.theta) if val is not None else None
    if val_error is not None and not math.isfinite(val_error):
        print(
            f"iocbench fit: method {method.name!r} failed: validation error {val_error} on {args.val} "
            "(a forward solve with the estimate failed); no estimate written",
            file=sys.stderr,
        )
        return 1
    from iocbench.commands._args import writing
    from iocbench.estimate import EstimateError

    try:
        with writing(out):
            save(method, out)  # only once it reads back as `iocbench score` reads it
    except EstimateError as exc:
        print(f"iocbench fit: {exc}; no estimate written", file=sys.stderr)
        return 1
    diag = method.diagnostics_
    line = (
        f"wrote {out}: {method.name} on {system.name}, {train.D} demos, N={train.N}, "
        f"status {diag.get('status')}, {diag.get('wall_s', float('nan')):.3g} s"
    )
    if val_error is not None:
        line += f", validation error {val_error:.6g}"
    print(line)
    for text in uncertainty_lines(method):
        print(text)
    return 0


def uncertainty_lines(est) -> list[str]:
    """Each weight as value +- standard error (constant models) or its range and largest pointwise
    standard error (time-varying ones), flagged when poorly determined; [] without an uncertainty."""
    import numpy as np

    unc = getattr(est, "uncertainty_", None)
    if not unc:
        return []
    if unc.get("std") is None:
        return [f"  uncertainty ({unc.get('kind')}): none: {unc.get('note', 'not available')}"]
    names, theta = list(est.weight_names_), np.asarray(est.theta_, float)
    fixed = est.normalization_.weight
    poorly, lines = set(unc.get("poorly_determined", [])), []
    head = f"  uncertainty ({unc['kind']}, residual std {unc['noise_std']:.3g}): value +- standard error"
    band = unc.get("band")
    std = None if band else [np.inf if v is None else v for v in unc["std"]]
    band_std = None if not band else np.array([[np.inf if v is None else v for v in r] for r in band["std"]])
    for j, w in enumerate(names):
        if w == fixed:
            text = f"    {w} = {theta[0, j]:.6g} (fixed by the normalisation)"
        elif band_std is None:
            assert std is not None  # no band: std was built above
            text = f"    {w} = {theta[0, j]:.6g} +- {std[j]:.3g}"
        else:
            text = f"    {w} in [{theta[:, j].min():.6g}, {theta[:, j].max():.6g}] +- up to {band_std[:, j].max():.3g}"
        lines.append(text + ("  (poorly determined: 95 % interval wider than the value)" if w in poorly else ""))
    if unc.get("undetermined"):
        lines.append(f"    undetermined by the data (infinite standard error): {', '.join(unc['undetermined'])}")
    return [head, *lines]


# ---- score --------------------------------------------------------------------------------------
def score(est, system, demos) -> dict:
    """{"validation_error", "failed", "weight_error" (None without true weights)} of ``est`` on ``demos``."""
    from iocbench.core.metrics import validation_report, weight_error

    if tuple(est.weight_names_) != tuple(system.weight_names):
        raise ValueError(
            f"estimate weights {list(est.weight_names_)} do not match system "
            f"{system.name!r}: {list(system.weight_names)}"
        )
    import numpy as np

    t_all = np.unique(demos.t[:, :-1].ravel())
    try:
        theta = np.asarray(est.theta(t_all), dtype=float)
    except (ValueError, TypeError, IndexError, KeyError, AttributeError) as exc:
        raise ValueError(f"method {est.name!r}: the estimate's model cannot be evaluated: {exc}") from None
    if theta.shape != (t_all.size, system.q):
        raise ValueError(
            f"method {est.name!r}: the estimate gives Theta_hat of shape {theta.shape}, "
            f"expected {(t_all.size, system.q)}"
        )
    if not np.all(np.isfinite(theta)):
        raise FloatingPointError(
            f"method {est.name!r}: the estimate gives a non-finite Theta_hat at the data's times (a failed fit)"
        )
    rep = validation_report(system, demos, est.theta)
    result = {"validation_error": rep["error"], "failed": rep["failed"], "weight_error": None}
    if demos.theta is not None:
        t = demos.t[:, :-1].reshape(-1)
        result["weight_error"] = weight_error(est.theta(t), demos.theta.reshape(t.size, -1))
    return result


def _finite_or_null(obj):
    """``obj`` with every non-finite float as None (JSON null)."""
    if isinstance(obj, dict):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_null(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def cmd_score(args) -> int:
    from pathlib import Path

    from iocbench.core.demofiles import load_demos
    from iocbench.estimate import load as load_estimate
    from iocbench.estimate import system_from_description

    est = load_estimate(args.estimate, allow_path_plugins=args.allow_path_plugins)
    if args.system:
        system = _system(args.system, args.system_param)
    else:
        system = system_from_description(est.system_, args.estimate, allow_path_plugins=args.allow_path_plugins)
    demos = load_demos(args.data, system)
    try:
        res = score(est, system, demos)
    except FloatingPointError as exc:
        print(f"iocbench score: {exc}", file=sys.stderr)
        return 1
    if args.json:  # strict JSON: a non-finite error (a failed forward solve) is null
        record = {"method": est.name, "system": system.name, "data": args.data, "demos": demos.D, **res}
        record["uncertainty"] = getattr(est, "uncertainty_", None)
        print(json.dumps(_finite_or_null(record), allow_nan=False))
        return 0 if math.isfinite(res["validation_error"]) else 1
    print(
        f"{est.name} on {system.name}, {demos.D} demos: error on {Path(args.data).name} "
        f"{res['validation_error']:.6g} (e_v, the paper's validation error measure, eq. (9))"
        + (f"; {res['failed']} forward solves failed" if res["failed"] else "")
    )
    if res["weight_error"] is not None:
        w = res["weight_error"]
        print(f"weight error (relative to max |theta|): max {w['max']:.6g}, rms {w['rms']:.6g}")
    return 0 if math.isfinite(res["validation_error"]) else 1
