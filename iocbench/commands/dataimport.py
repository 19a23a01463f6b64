"""``iocbench import``: a CSV of recorded demonstrations (one row per sample) to the .npz a study's
``data`` key reads. Every malformed row is one line on stderr (file:line, column, value); exit 2."""

from __future__ import annotations

import sys
from pathlib import Path

from iocbench.commands import _args
from iocbench.commands._args import help_texts
from iocbench.core import limits

HELP = {
    "import": (
        (
            "Read recorded demonstrations from CSV, one row per sample, columns demo, t, the system's states "
            "and its inputs (any order); check them against the system (names, a uniform grid, equal lengths, "
            "numbers) and write the .npz a study's data key reads. An empty state cell is unobserved (the "
            "file gets a mask). Every malformed row is reported, one line each."
        ),
        [
            "iocbench import recorded.csv demos.npz --system sys1",
            "iocbench import arm.csv arm.npz --system sys2 --Ts 0.05",
        ],
    )
}


def register(sub) -> None:
    p = sub.add_parser("import", help="recorded demonstrations from CSV to .npz", **help_texts(HELP, "import"))
    p.add_argument("input", help="input .csv (demo, t, states..., inputs...)")
    p.add_argument("output", help="output .npz")
    p.add_argument("--system", required=True, help="registered name or path/to/file.py:ClassName")
    _args.add_bounded(
        p, "--Ts", float, limits.MIN_TS, limits.MAX_TS, False, default=None, help="Ts [s] (default inferred)"
    )
    p.set_defaults(func=cmd_import)


def cmd_import(args) -> int:
    from iocbench.core.demofiles import save_npz
    from iocbench.plugins import get_system
    from iocbench.scenario.csvimport import ImportErrors, read

    dst = Path(args.output)
    if dst.suffix.lower() != ".npz":
        raise ValueError(f"output {args.output!r}: must end in .npz")
    if not dst.parent.is_dir():
        raise ValueError(f"output {args.output!r}: directory {str(dst.parent)!r} does not exist")
    system = get_system(args.system)
    try:
        demos = read(args.input, system, args.Ts)
    except ImportErrors as exc:
        for line in str(exc).splitlines():
            print(f"import: {line}", file=sys.stderr)
        return 2
    with _args.writing(dst):
        save_npz(demos, dst)
    masked = " (with a mask of the observed states)" if "mask" in demos.meta else ""
    print(f"wrote {dst}: {demos.D} demos, N={demos.N}, Ts={demos.Ts!r} s{masked}")
    return 0
