"""The progress line fits the terminal, moves while a cell runs (on a terminal) and ends with a summary."""

import io
import threading

from iocbench.study.progress import Progress


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_line_fits_the_width_and_drops_the_bar_first():
    for width in (40, 60, 80, 200):
        bar = Progress(10, "paper_compare_quick (local)", io.StringIO(), enabled=False, width=width)
        bar.update("ok")
        assert len(bar.line()) <= width - 1
        assert "1/10 done" in bar.line() or width < 60
    wide = Progress(10, "study", io.StringIO(), enabled=False, width=200)
    assert "[" in wide.line()
    narrow = Progress(10, "study", io.StringIO(), enabled=False, width=60)
    assert "[" not in narrow.line() and "0/10 done" in narrow.line()


def test_terminal_line_is_redrawn_while_no_cell_ends():
    stream = FakeTTY()
    drawn = threading.Event()
    bar = Progress(3, "tiny", stream, tick=0.01, width=120)
    original = bar._draw

    def draw():
        original()
        drawn.set()

    bar._draw = draw
    assert drawn.wait(5), "the ticker never redrew the line"
    bar.finish()
    text = stream.getvalue()
    assert "\r" in text and "0/3 done" in text and "tiny: 0 cells in" in text


def test_log_output_has_a_line_per_update_and_a_summary():
    stream = io.StringIO()
    bar = Progress(2, "tiny", stream, every=0.0, heartbeat=0, width=120)
    bar.update("ok")
    bar.update("failed")
    bar.finish("; results in x")
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("tiny") and "1/2 done" in lines[0]
    assert "2/2 done, 1 failed" in lines[1]
    assert lines[-1].startswith("tiny: 2 cells in ")
    assert "(ok 1, skipped 0, failed 1, timeout 0); results in x" in lines[-1]


def test_a_note_is_printed_above_the_bar_which_is_redrawn_below_it():
    stream = FakeTTY()
    bar = Progress(2, "2 studies (local)", stream, width=120, tick=100)
    bar.update("ok")
    bar.note("first: 1 cells in 0:00:01 (ok 1); results in R/first")
    out = stream.getvalue()
    before, note, after = out.rpartition("\r\x1b[K")[0], *out.rpartition("\r\x1b[K")[2].split("\n", 1)
    assert note == "first: 1 cells in 0:00:01 (ok 1); results in R/first"  # on a line of its own, the bar cleared
    assert "1/2 done" in before and after.startswith("\r2 studies (local)") and "1/2 done" in after
    bar.finish()
    log = io.StringIO()  # not a terminal: the note is one more line
    plain = Progress(2, "x", log, heartbeat=0)
    plain.note("hello")
    assert log.getvalue() == "hello\n"
