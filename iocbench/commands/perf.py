"""``iocbench perf``: print the headline performance tables from asv's JSON results (iocbench.perf)."""

from __future__ import annotations

#: per subcommand: (one-paragraph description, examples)
HELP = {
    "perf": (
        (
            "Summarise asv benchmark results (written by `nox -s bench`): failures of the latest run, the"
            " TTD-IOC speed-up of variable projection over the paper's Ipopt formulation, and fitted "
            "log-log slopes of cost against N*D."
        ),
        [
            "iocbench perf",
            "iocbench perf --results .asv/results --strict",
        ],
    ),
}


def _texts(name: str) -> dict:
    """description, examples (epilog) and a formatter that keeps their line breaks, for ``add_parser``."""
    import argparse
    import shutil
    import textwrap

    description, examples = HELP[name]
    width = min(shutil.get_terminal_size((100, 24)).columns, 100) - 2
    return {
        "description": textwrap.fill(description, width),
        "epilog": "examples:\n" + "\n".join(f"  {line}" for line in examples),
        "formatter_class": argparse.RawDescriptionHelpFormatter,
    }


def register(sub) -> None:
    p = sub.add_parser("perf", help="summarise asv results: failures, TTD speed-up, scaling slopes", **_texts("perf"))
    p.add_argument("--results", default=".asv/results", help="asv results directory (default .asv/results)")
    p.add_argument("--strict", action="store_true", help="exit 1 if a benchmark of the latest run failed")
    p.set_defaults(func=cmd_perf)


def cmd_perf(args) -> int:
    import pandas as pd

    from iocbench import perf

    df = perf.load_results(args.results)
    tables = perf.summary(df)
    with pd.option_context("display.width", 160, "display.max_columns", 20, "display.precision", 4):
        for name, table in tables.items():
            print(f"== {name}")
            print(table.to_string())
            print()
    failed = perf.latest(df).query("status == 'failed'")
    for name in sorted(set(failed["benchmark"])):
        print(f"failed: {name}")
    return 1 if args.strict and not failed.empty else 0
