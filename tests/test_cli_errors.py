"""Expected error classes become one line on stderr (no traceback) with their exit status:
MemoryError, an Arrow type error, OSError without a file name, RecursionError; bugs keep theirs."""

import errno

import pyarrow as pa
import pytest

from iocbench import cli
from iocbench.cli import describe_error, main


@pytest.mark.parametrize(
    "exc,status,text",
    [
        (MemoryError(), 1, "out of memory"),
        (pa.lib.ArrowTypeError("Expected bytes, got a 'int' object"), 1, "Expected bytes"),
        (OSError(errno.ENOSPC, "No space left on device", "out.json"), 1, "out.json: No space left"),
        (IsADirectoryError(errno.EISDIR, "Is a directory", "adir"), 2, "adir: Is a directory"),
        (NotADirectoryError(errno.ENOTDIR, "Not a directory", "f/x"), 2, "f/x: Not a directory"),
        (RecursionError("maximum recursion depth exceeded"), 2, "nested too deeply"),
        (ValueError("line\nbreak"), 2, "line break"),
    ],
)
def test_expected_errors_are_one_line(exc, status, text):
    line, code = describe_error(exc)
    assert code == status and text in line and "\n" not in line


def test_a_bug_is_not_hidden():
    assert describe_error(KeyError("x")) is None and describe_error(TypeError("x")) is None


def test_memory_error_from_a_command(monkeypatch, capsys):
    def boom(args):
        raise MemoryError()

    parser = cli.build_parser()
    args = parser.parse_args(["systems"])
    monkeypatch.setattr(cli, "build_parser", lambda command=None: _Fixed(parser, args, boom))
    assert main(["systems"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("iocbench systems: error: out of memory") and "\n" not in err


class _Fixed:
    """A parser returning fixed args whose command raises."""

    def __init__(self, parser, args, func):
        self.parser, self.args = parser, args
        self.args.func = func

    def parse_args(self, argv):
        return self.args

    def print_help(self):
        self.parser.print_help()


def test_interrupt_in_process_is_status_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    parser = cli.build_parser()
    monkeypatch.setattr(
        cli, "build_parser", lambda command=None: _Fixed(parser, parser.parse_args(["systems"]), interrupted)
    )
    assert main(["systems"]) == 130
    err = capsys.readouterr().err.strip()
    assert "interrupted" in err and "Traceback" not in err and "\n" not in err
