"""Core subcommands: ``systems``, ``profiles`` (listings), ``demos`` (generate), ``convert`` (npz <-> csv).

Every error prints one line and exits non-zero; no file is written then (writes are atomic).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from iocbench.commands import _args
from iocbench.commands._args import help_texts
from iocbench.core import limits

#: per subcommand: (one-paragraph description, examples)
HELP = {
    "systems": (
        (
            "List the registered systems (files in systems/ and plugin packages): for each, its states "
            "and inputs with units, physical parameters, true cost weights (which one varies in time), "
            "initial-state range, input box and discretisation. Any system can also be given by path as "
            "path/to/file.py:ClassName."
        ),
        [
            "iocbench systems",
            "iocbench systems --json > systems.json",
        ],
    ),
    "profiles": (
        (
            "List the registered weight profiles: the true time-varying weight theta(t) [t in s] a "
            "demonstration generator puts on a system's varying weight (paper: theta_m1..m3; the "
            "sliding-window family nonlin0..4; constant). Any callable of t can be given by path as "
            "path/to/file.py:function."
        ),
        [
            "iocbench profiles",
            "iocbench profiles --json",
        ],
    ),
    "demos": (
        (
            "Generate synthetic demonstrations of an optimal controller (Bellman segments: solve N + N "
            "steps from a random x0 with a free end and keep the first N, which are optimal for their own"
            " endpoints) and write them to .npz (with the true weights) or .csv. Deterministic in --seed;"
            " --noise adds Gaussian observation noise to every recorded state and input."
        ),
        [
            "iocbench demos --system sys1 --profile theta_m1 --count 10 --out train.npz",
            "iocbench demos --system sys1 --profile theta_m1 --count 5 --seed 1 --noise 0.01 --out val.npz",
            "iocbench demos --system my_pendulum.py:DampedPendulum --param c=0.5 --count 10 --out pend.csv",
        ],
    ),
    "convert": (
        (
            "Read a demonstration file, validate it (shapes, finite values, increasing times, names "
            "against --system) and write it as .npz or .csv. The error names the file and the field that "
            "is wrong. CSV has no column for the true weights, so converting .npz to .csv drops them."
        ),
        [
            "iocbench convert train.npz train.csv",
            "iocbench convert recorded.csv recorded.npz --system sys1 --Ts 0.1",
        ],
    ),
}


def register(sub) -> None:
    p = sub.add_parser(
        "systems", help="list registered systems with parameters, weights and units", **help_texts(HELP, "systems")
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_systems)

    p = sub.add_parser(
        "profiles", help="list registered weight profiles with their formulas", **help_texts(HELP, "profiles")
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_profiles)

    p = sub.add_parser(
        "demos", help="generate synthetic demonstrations (Bellman segments) to .npz/.csv", **help_texts(HELP, "demos")
    )
    p.add_argument("--system", required=True, help="registered name or path/to/file.py:ClassName")
    p.add_argument("--profile", default="constant", help="registered name or path/to/file.py:function")
    _args.add_bounded(
        p,
        "--Ts",
        float,
        limits.MIN_TS,
        limits.MAX_TS,
        False,
        default=None,
        help="sampling time [s] (default: the system's data defaults, 0.1 unless it sets its own)",
    )
    _args.add_bounded(
        p,
        "--N",
        int,
        2,
        limits.MAX_N,
        default=None,
        help="steps per demonstration, >= 2 (default: the system's data defaults, 60 unless it sets its own)",
    )
    _args.add_bounded(p, "--count", int, 1, limits.MAX_D, default=10, help="number of demonstrations (default 10)")
    _args.add_bounded(p, "--seed", int, 0, limits.MAX_SEED, default=0, help="random seed >= 0 (default 0)")
    _args.add_bounded(
        p, "--noise", float, 0, limits.MAX_NOISE, default=0.0, help="std of Gaussian observation noise (default 0)"
    )
    _args.add_key_values(
        p, "--param", "system parameter, repeatable; u_low/u_high take comma lists, discretization takes rk4|euler"
    )
    p.add_argument("--out", required=True, help="output file, .npz or .csv")
    p.set_defaults(func=cmd_demos)

    p = sub.add_parser(
        "convert", help="validate a demonstration file and write it as .npz or .csv", **help_texts(HELP, "convert")
    )
    p.add_argument("input", help="input .npz or .csv")
    p.add_argument("output", help="output .npz or .csv")
    p.add_argument("--system", default=None, help="check names against this system (name or file.py:Class)")
    _args.add_bounded(
        p,
        "--Ts",
        float,
        limits.MIN_TS,
        limits.MAX_TS,
        False,
        default=None,
        help="Ts [s] of a CSV input (default inferred)",
    )
    p.set_defaults(func=cmd_convert)


# ---- listings -----------------------------------------------------------------------------------
def _system_rows() -> list[dict]:
    from iocbench.plugins import systems

    rows = []
    for name, cls in sorted(systems().items()):
        info = cls().describe()
        doc = cls.__doc__ or sys.modules[cls.__module__].__doc__ or ""
        info["doc"] = doc.strip().splitlines()[0].removeprefix(f"{name}: ") if doc.strip() else ""
        for key in ("u_low", "u_high"):  # JSON has no inf: null means unbounded
            info[key] = [v if math.isfinite(v) else None for v in info[key]]
        rows.append(info)
    return rows


def cmd_systems(args) -> int:
    rows = _system_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for r in rows:
        print(f"{r['name']}: {r['doc']}")
        print("  states: " + ", ".join(f"{k} [{v}]" for k, v in r["states"].items()))
        print("  inputs: " + ", ".join(f"{k} [{v}]" for k, v in r["inputs"].items()))
        print("  parameters: " + ", ".join(f"{k}={v:g}" for k, v in r["parameters"].items()))
        print(
            "  weights: "
            + ", ".join(f"{k}={v:g}" for k, v in r["weights"].items())
            + f" (time-varying: {r['varying']})"
        )
        box = (
            "none"
            if all(v is None for v in r["u_low"] + r["u_high"])
            else f"{[-math.inf if v is None else v for v in r['u_low']]} .. "
            f"{[math.inf if v is None else v for v in r['u_high']]}"
        )
        print(f"  x0 range: {r['x0_low']} .. {r['x0_high']}; input box: {box}; discretization: {r['discretization']}")
    return 0


def cmd_profiles(args) -> int:
    from iocbench.plugins import profiles

    rows = []
    for name, prof in profiles().items():
        doc = (prof.__doc__ or "").strip().splitlines()[0] if prof.__doc__ else ""
        rows.append({"name": name, "formula": prof.formula, "doc": doc})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        width = max(len(r["name"]) for r in rows)
        for r in rows:
            print(f"{r['name']:<{width}}  theta(t) = {r['formula']}")
    return 0


# ---- demos --------------------------------------------------------------------------------------
def _check_size(count: int, N: int) -> None:
    too_big = limits.check_points(count, N)
    if too_big:
        raise ValueError(f"--count {count} --N {N}: {too_big}")


def cmd_demos(args) -> int:
    from iocbench.core.demofiles import _suffix, save_demos
    from iocbench.core.generate import generate_demos
    from iocbench.plugins import get_profile, get_system

    out = Path(args.out)
    _suffix(out)  # reject the file type and a missing directory before any work
    if not out.parent.is_dir():
        raise ValueError(f"--out {args.out!r}: directory {str(out.parent)!r} does not exist")
    if out.is_dir():
        raise ValueError(f"--out {args.out!r}: is a directory")
    if args.N is not None:  # a request too large fails before the system is loaded
        _check_size(args.count, args.N)
    system = get_system(args.system, **_args.parse_params(args.param))
    Ts = system.data_defaults.Ts if args.Ts is None else args.Ts  # the system's data defaults fill the gaps
    N = system.data_defaults.N if args.N is None else args.N
    _check_size(args.count, N)
    profile = get_profile(args.profile)
    if profile is not None and not callable(profile):
        raise ValueError(f"--profile {args.profile!r} is not a callable of t")
    try:
        demos = generate_demos(system, profile, Ts, N, args.count, args.seed, noise=args.noise)
    except RuntimeError as exc:
        print(f"iocbench demos: error: {exc}", file=sys.stderr)
        return 1
    with _args.writing(out):
        save_demos(demos, out)
    print(
        f"wrote {out}: {demos.D} demos of {system.name}, N={demos.N}, Ts={demos.Ts:g} s, "
        f"profile {args.profile}, seed {args.seed}, noise {args.noise:g}"
    )
    return 0


# ---- convert ------------------------------------------------------------------------------------
def cmd_convert(args) -> int:
    from iocbench.core.demofiles import _suffix, load_demos, save_demos
    from iocbench.plugins import get_system

    src, dst = Path(args.input), Path(args.output)
    _suffix(dst)
    if not dst.parent.is_dir():
        raise ValueError(f"{args.output!r}: directory {str(dst.parent)!r} does not exist")
    if dst.is_dir():
        raise ValueError(f"{args.output!r}: is a directory")
    system = get_system(args.system) if args.system else None
    demos = load_demos(src, system=system, Ts=args.Ts)
    with _args.writing(dst):
        save_demos(demos, dst)
    note = ""
    if demos.theta is not None and dst.suffix.lower() == ".csv":
        note = " (true weights theta are not part of the CSV schema and were dropped)"
    print(f"wrote {dst}: {demos.D} demos, N={demos.N}, Ts={demos.Ts!r} s{note}")
    return 0
