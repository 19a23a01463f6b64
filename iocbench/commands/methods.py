"""Method subcommands: ``methods`` (listing), ``fit`` (estimate to JSON), ``score`` (evaluate an estimate).

    iocbench methods [--json]
    iocbench fit --method NAME|file.py:Class [--param KEY=VALUE ...] --system S --data train.npz
                 [--val val.npz] [--normalize WEIGHT=VALUE] --out estimate.json
    iocbench score --estimate estimate.json --data val.npz [--system S] [--json]

``--param`` values are typed: JSON first (1, 2.5, true, null, [1, 2], "text"), then Python
literals (True, None, (1, 2)), else the bare string. ``score`` prints the validation error (paper
eq. (9)) and, when the data file carries the true weights, the weight-recovery error.
Exit codes: 0 ok; 1 the fit failed or a forward solve of ``score`` failed (validation error inf);
2 bad input (one line naming it); 3 the method skips this problem (its reason is printed).
"""

from __future__ import annotations

import ast
import json
import math
import sys

from iocbench.threads import blas_limited


def register(sub) -> None:
    p = sub.add_parser("methods", help="list registered IOC methods with their parameters and defaults")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser("fit", help="fit an IOC method on demonstrations and write the estimate (JSON)")
    p.add_argument("--method", required=True, help="registered name or path/to/file.py:ClassName")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="method hyperparameter, repeatable; typed (JSON or Python literal, else string)",
    )
    p.add_argument("--system", required=True, help="registered name or path/to/file.py:ClassName")
    p.add_argument(
        "--system-param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="system parameter, repeatable (as for `iocbench demos --param`)",
    )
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

    p = sub.add_parser("score", help="validation error (and weight error) of an estimate on demonstrations")
    p.add_argument("--estimate", required=True, help="estimate .json written by `iocbench fit`")
    p.add_argument("--data", required=True, help="demonstrations (.npz or .csv) to score on")
    p.add_argument(
        "--system", default=None, help="override the system stored in the estimate (needed for file-defined systems)"
    )
    p.add_argument(
        "--system-param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="system parameter for --system, repeatable",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_score)


# ---- parsing ------------------------------------------------------------------------------------
def parse_value(text: str):
    """Typed value of a ``--param`` string: JSON, else a Python literal, else the string itself."""
    text = text.strip()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        pass
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        return text


def parse_method_params(items: list[str]) -> dict:
    """``KEY=VALUE`` strings -> method keyword arguments (typed by :func:`parse_value`)."""
    params = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--param {item!r}: expected KEY=VALUE")
        params[key] = parse_value(value)
    return params


def _system(spec: str, items: list[str]):
    from iocbench.commands.core import parse_params
    from iocbench.plugins import get_system

    return get_system(spec, **parse_params(items))


# ---- methods ------------------------------------------------------------------------------------
def method_rows() -> list[dict]:
    """One dict per registered method: name, class, parameters (defaults), extension, summary."""
    from iocbench.plugins import methods

    rows = []
    for name, cls in sorted(methods().items()):
        doc = (cls.__doc__ or sys.modules[cls.__module__].__doc__ or "").strip()
        rows.append(
            {
                "name": name,
                "class": f"{cls.__module__}:{cls.__qualname__}",
                "parameters": dict(cls.parameters),
                "extension": cls.extension,
                "doc": doc.splitlines()[0] if doc else "",
            }
        )
    return rows


def cmd_methods(args) -> int:
    rows = method_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for r in rows:
        print(f"{r['name']}: {r['doc']}")
        params = ", ".join(f"{k}={json.dumps(v)}" for k, v in r["parameters"].items()) or "(none)"
        print(f"  parameters: {params}")
        print(f"  extension: {r['extension']}")
    return 0


# ---- fit ----------------------------------------------------------------------------------------
@blas_limited  # the KKT build, the fit and the validation solves are small-matrix work: one BLAS thread
def cmd_fit(args) -> int:
    from pathlib import Path

    from iocbench.demofiles import load_demos
    from iocbench.plugins import method_class
    from iocbench.problem import Normalization, Problem

    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out {args.out!r}: the estimate is written as .json")
    method = method_class(args.method)(**parse_method_params(args.param))
    system = _system(args.system, args.system_param)
    train = load_demos(args.data, system)
    val = load_demos(args.val, system) if args.val else None
    norm = Normalization.parse(args.normalize) if args.normalize else None
    problem = Problem.build(system, train, val, norm)
    skip, reason = method.skip(problem)
    if skip:
        print(f"iocbench fit: method {method.name!r} skips this problem: {reason}", file=sys.stderr)
        return 3
    try:
        method.fit(problem)
    except RuntimeError as exc:  # a solver failure: one line, no estimate
        print(f"iocbench fit: method {method.name!r} failed: {exc}", file=sys.stderr)
        return 1
    from iocbench.estimate import check_finite, save

    check_finite(method)
    save(method, out)
    diag = method.diagnostics_
    line = (
        f"wrote {out}: {method.name} on {system.name}, {train.D} demos, N={train.N}, "
        f"status {diag.get('status')}, {diag.get('wall_s', float('nan')):.3g} s"
    )
    if val is not None:
        line += f", validation error {problem.validation_error(method.theta):.6g}"
    print(line)
    return 0


# ---- score --------------------------------------------------------------------------------------
def score(est, system, demos) -> dict:
    """{"validation_error", "failed", "weight_error" (None without true weights)} of ``est`` on ``demos``."""
    from iocbench.metrics import validation_report, weight_error

    if tuple(est.weight_names_) != tuple(system.weight_names):
        raise ValueError(
            f"estimate weights {list(est.weight_names_)} do not match system "
            f"{system.name!r}: {list(system.weight_names)}"
        )
    rep = validation_report(system, demos, est.theta)
    result = {"validation_error": rep["error"], "failed": rep["failed"], "weight_error": None}
    if demos.theta is not None:
        t = demos.t[:, :-1].reshape(-1)
        result["weight_error"] = weight_error(est.theta(t), demos.theta.reshape(t.size, -1))
    return result


def cmd_score(args) -> int:
    from iocbench.demofiles import load_demos
    from iocbench.estimate import load as load_estimate
    from iocbench.estimate import system_from_description

    est = load_estimate(args.estimate)
    system = _system(args.system, args.system_param) if args.system else system_from_description(est.system_)
    demos = load_demos(args.data, system)
    res = score(est, system, demos)
    if args.json:
        print(json.dumps({"method": est.name, "system": system.name, "demos": demos.D, **res}))
        return 0
    print(
        f"{est.name} on {system.name}, {demos.D} demos: validation error "
        f"{res['validation_error']:.6g}" + (f" ({res['failed']} forward solves failed)" if res["failed"] else "")
    )
    if res["weight_error"] is not None:
        w = res["weight_error"]
        print(f"weight error (relative to max |theta|): max {w['max']:.6g}, rms {w['rms']:.6g}")
    return 0 if math.isfinite(res["validation_error"]) else 1
