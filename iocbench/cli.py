"""The ``iocbench`` command line (the top floor: nothing imports it).

Subcommands live in ``iocbench/commands/*.py``, each with ``register(subparsers)``; they are found by
discovery, so adding a command never edits this file.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

import iocbench
from iocbench import commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="iocbench", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"iocbench {iocbench.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        importlib.import_module(f"iocbench.commands.{info.name}").register(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"iocbench: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    import warnings

    warnings.showwarning = _one_line_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:  # user errors: one clear line, no traceback
        print(f"iocbench {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
