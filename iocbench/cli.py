"""The ``iocbench`` command line (the top floor: nothing imports it).

Subcommands live in ``iocbench/commands/*.py``, each with ``register(subparsers)``; they are found by
discovery, so adding a command never edits this file.

Every expected error (bad input, a missing or unwritable file, a full disk, a plugin that fails to
import, running out of memory) ends the command with one line on stderr naming the culprit and a
non-zero status; ``--debug`` (or ``IOCBENCH_DEBUG=1``) shows the traceback instead. Ctrl-C ends with
status 130, SIGTERM with 143 (worker processes are killed either way), within seconds even while a
solver runs in C (:mod:`iocbench.core.sigwatch`).
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import pkgutil
import re
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, cast

from iocbench import commands
from iocbench._version import __version__
from iocbench.commands._args import check_bounds
from iocbench.core import sigwatch

if TYPE_CHECKING:
    from importlib.machinery import FileFinder

EXIT_USER = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143
#: errno values that are the machine's fault, not the input's (exit 1 rather than 2)
_ENVIRONMENT = {errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS}


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM so that cleanup (killing workers) runs."""


class _StoreOnce(argparse._StoreAction):
    """argparse's ``store``, refusing an option given twice (the second would silently win)."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given", set())
        if option_string and self.dest in given:
            parser.error(f"{option_string} given twice (again as {values!r}); give it once")
        given.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def error(self, message):  # one line; the usage is in --help
        self.exit(EXIT_USER, f"{self.prog}: error: {clip(message)} (see `{self.prog} --help`)\n")


USAGE_DESCRIPTION = """\
iocbench: a reproducible benchmark for inverse optimal control (IOC): learn the time-varying cost
weights Theta(t) of an optimal controller from its demonstrations, and compare IOC methods (TTD-IOC,
spIOC and every other method `iocbench methods` lists, or your own) on the same systems and grids.
Reproduces the figures of Rickenbach, Arcari, Zeilinger, "Time Dependent Inverse Optimal Control
using Trigonometric Basis Functions" (L4DC 2023) and checks its claims."""

USAGE_EPILOG = """\
a first session:
  iocbench reproduce                 # the paper's studies (quick profile, minutes) and the HTML report
  iocbench systems                   # what can be benchmarked; also: profiles, methods, studies
  iocbench demos --system sys1 --profile theta_m1 --count 10 --out train.npz
  iocbench demos --system sys1 --profile theta_m1 --count 5 --seed 1 --out val.npz
  iocbench fit --method ttd-ioc --param E=2 --system sys1 --data train.npz --val val.npz --out est.json
  iocbench score --estimate est.json --data val.npz
  iocbench plot --estimate est.json --data val.npz --out fit.png

`iocbench COMMAND --help` explains a command with examples. From Python: `import iocbench`
(generate_demos, fit, score, plot_fit, study_results, ...), or `python -m iocbench`."""


#: a subcommand name as command modules declare it (``sub.add_parser("name", ...)``)
_ADD_PARSER = re.compile(r"""\.add_parser\(\s*["']([\w-]+)["']""")


def command_modules() -> dict[str, str]:
    """{subcommand: module name in ``iocbench.commands``}, read from the modules' sources (no import)."""
    out: dict[str, str] = {}
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_") or info.ispkg:  # helpers, not commands
            continue
        finder = cast("FileFinder", info.module_finder)  # the commands package is a directory
        source = (Path(finder.path) / f"{info.name}.py").read_text(encoding="utf-8")
        for name in _ADD_PARSER.findall(source):
            out.setdefault(name, info.name)
    return out


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The CLI parser. ``command``: the subcommand about to run; only its module is imported then (a
    cold ``iocbench fit`` does not import and configure every other command). Unknown or None: all."""
    parser = _Parser(
        prog="iocbench",
        description=USAGE_DESCRIPTION,
        epilog=USAGE_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"iocbench {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show tracebacks of errors (also IOCBENCH_DEBUG=1; any position)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands", parser_class=_Parser)
    where = command_modules()
    names = [where[command]] if command in where else sorted(set(where.values()))
    for name in names:
        importlib.import_module(f"iocbench.commands.{name}").register(sub)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The subcommand of a command line: its first argument that is not an option (top-level options
    take no value)."""
    return next((a for a in argv if not a.startswith("-")), None)


#: longest message echoed on stderr: a value from a file (a 1 MB state name) is cut in the middle
MAX_MESSAGE = 1000


def clip(text: str, limit: int = MAX_MESSAGE) -> str:
    """``text`` on one line, its middle cut (saying how much) when longer than ``limit`` characters."""
    text = str(text).replace("\n", " ")
    if len(text) <= limit:
        return text
    head, tail = limit * 3 // 5, limit // 5
    return f"{text[:head]} ...[{len(text) - head - tail} characters cut]... {text[-tail:]}"


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"iocbench: warning: {clip(message)}", file=sys.stderr)


def describe_error(exc: BaseException) -> tuple[str, int] | None:
    """(one-line message, exit status) of an expected error; None for a bug (shown with its traceback)."""
    if isinstance(exc, OSError):
        # a rename names the temporary file first and the target second: show the target
        where = exc.filename2 if getattr(exc, "filename2", None) is not None else exc.filename
        where = "" if where is None else where
        what = exc.strerror or str(exc)
        line = f"{where}: {what}" if where else what
        if exc.errno in _ENVIRONMENT:
            return line, EXIT_FAILED
        return line, EXIT_USER
    if isinstance(exc, MemoryError):
        return f"out of memory ({exc or 'an allocation failed'}); reduce the data or grid size", EXIT_FAILED
    if isinstance(exc, OverflowError):
        return f"a number is too large ({exc})", EXIT_USER
    if isinstance(exc, RecursionError):
        return f"input nested too deeply ({exc})", EXIT_USER
    if isinstance(exc, ValueError):  # DataError, StudyError, EstimateError, PluginError, UnicodeDecodeError
        return str(exc).strip().replace("\n", " "), EXIT_USER
    arrow = sys.modules.get("pyarrow")
    if arrow is not None and isinstance(exc, arrow.lib.ArrowException):
        return f"cannot store the table: {type(exc).__name__}: {exc}".replace("\n", " "), EXIT_FAILED
    return None


def _debug_requested(argv: list[str]) -> tuple[bool, list[str]]:
    env = os.environ.get("IOCBENCH_DEBUG", "").strip().lower() not in ("", "0", "false", "no")
    return env or "--debug" in argv, [a for a in argv if a != "--debug"]


def _on_sigterm(signum, frame):
    sigwatch.handled()
    raise Terminated()


def _on_sigint(signum, frame):
    sigwatch.handled()
    raise KeyboardInterrupt


def main(argv=None) -> int:
    import warnings

    argv = list(sys.argv[1:] if argv is None else argv)
    debug, argv = _debug_requested(argv)
    warnings.showwarning = _one_line_warning
    parser = build_parser(_command_of(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USER
    name = f"iocbench {args.command}"
    main_thread = __import__("threading").current_thread() is __import__("threading").main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    previous_int = signal.signal(signal.SIGINT, _on_sigint) if main_thread else None
    # a signal that arrives while the main thread is inside a solver's C code ends the process anyway
    unwatch = sigwatch.install(name) if main_thread else None
    try:
        check_bounds(args)
        args._debug = debug  # commands that turn a plugin's exception into one line re-raise it then
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"{name}: interrupted; finished work is kept (a study run resumes)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        print(f"{name}: terminated (SIGTERM); finished work is kept (a study run resumes)", file=sys.stderr)
        return EXIT_TERMINATED
    except BrokenPipeError:  # `iocbench ... | head`: the reader left; say nothing more
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    except Exception as exc:  # noqa: BLE001 - expected errors become one line; bugs keep their traceback
        found = describe_error(exc)
        if debug or found is None:
            raise
        print(f"{name}: error: {clip(found[0])}", file=sys.stderr)
        return found[1]
    except (SystemExit, GeneratorExit):
        raise
    except BaseException as exc:  # noqa: BLE001 - a plugin's own BaseException subclass (a method's fit)
        if debug:
            raise
        from iocbench.core.plaintext import printable

        print(
            f"{name}: error: {type(exc).__name__}: {clip(printable(exc))} (a BaseException from plugin code; "
            "--debug shows where)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
        if unwatch is not None:
            unwatch()


if __name__ == "__main__":
    sys.exit(main())
