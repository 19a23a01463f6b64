"""A progress line on stderr: cells done/failed/remaining, elapsed time and ETA; a summary at the end.

On a terminal the line is redrawn in place, fitted to the terminal's width, and a background thread redraws
it every ``tick`` seconds, so the elapsed time moves while a long cell runs. Otherwise (logs, pipes) a line is
printed when a cell ends, at most every ``every`` seconds, plus a "still running" line after ``heartbeat``
seconds without news, and one at the end, so logs stay short.
"""

from __future__ import annotations

import shutil
import sys
import threading
import time
import weakref
from collections import Counter


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _ticker(ref, stop: threading.Event, tick: float) -> None:
    """Redraw the bar every ``tick`` seconds until stopped or the Progress is gone (only a weak reference is
    held, so a run that dies without ``finish`` does not leave a thread drawing forever)."""
    while not stop.wait(tick):
        bar = ref()
        if bar is None:
            return
        bar._tick()
        del bar


class Progress:
    def __init__(
        self,
        total: int,
        label: str,
        stream=None,
        every: float = 5.0,
        enabled: bool = True,
        tick: float = 1.0,
        heartbeat: float = 60.0,
        width: int | None = None,
    ):
        self.total, self.label, self.enabled, self.every = total, label, enabled, every
        self.heartbeat, self.width = heartbeat, width
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.counts: Counter = Counter()
        self.t0 = time.monotonic()
        self._last = self._news = self.t0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        if enabled and total and (self.tty or heartbeat):
            threading.Thread(
                target=_ticker, args=(weakref.ref(self), self._stop, tick if self.tty else 1.0), daemon=True
            ).start()

    @property
    def done(self) -> int:
        return sum(self.counts.values())

    def columns(self) -> int:
        """The width the line must fit: the terminal's (or ``width``), at least 40."""
        return max(self.width or shutil.get_terminal_size((100, 24)).columns, 40)

    def line(self) -> str:
        """The progress line, at most :meth:`columns` - 1 characters (the bar shrinks first, then the label)."""
        done, elapsed = self.done, time.monotonic() - self.t0
        eta = _hms(elapsed / done * (self.total - done)) if done else "?"
        bad = self.counts["failed"] + self.counts["timeout"]
        stats = f"{done}/{self.total} done, {bad} failed, {self.total - done} left, elapsed {_hms(elapsed)}, ETA {eta}"
        room = self.columns() - 1
        label = self.label
        bar_width = min(20, room - len(label) - len(stats) - 4)
        if bar_width < 5:  # no room for a bar: drop it, then shorten the label
            bar = ""
            label = label if len(label) + len(stats) + 1 <= room else label[: max(room - len(stats) - 2, 0)] + "…"
        else:
            fill = int(bar_width * done / self.total) if self.total else bar_width
            bar = f" [{'#' * fill}{'.' * (bar_width - fill)}]"
        return f"{label}{bar} {stats}"[:room]

    def _draw(self) -> None:
        with self._lock:
            self.stream.write("\r" + self.line() + "\x1b[K")
            self.stream.flush()

    def _tick(self) -> None:
        if self._stop.is_set():
            return
        if self.tty:
            self._draw()
        elif self.heartbeat and time.monotonic() - self._news >= self.heartbeat:
            self._news = time.monotonic()
            with self._lock:
                print(self.line() + " (still running)", file=self.stream, flush=True)

    def update(self, status: str) -> None:
        self.counts[status] += 1
        if not self.enabled:
            return
        now = time.monotonic()
        self._news = now
        if self.tty:
            self._draw()
        elif now - self._last >= self.every or self.done == self.total:
            self._last = now
            with self._lock:
                print(self.line(), file=self.stream, flush=True)

    def note(self, text: str) -> None:
        """Print a line of news (e.g. a finished part of the work) above the bar, which is redrawn below it."""
        if not self.enabled:
            return
        with self._lock:
            if self.tty:
                self.stream.write("\r\x1b[K")
            print(text, file=self.stream, flush=True)
        if self.tty and not self._stop.is_set():
            self._draw()

    def summary(self) -> str:
        parts = ", ".join(f"{s} {self.counts[s]}" for s in ("ok", "skipped", "failed", "timeout"))
        if self.counts["not applicable"]:
            parts += f", not applicable {self.counts['not applicable']}"
        if self.counts["elsewhere"]:
            parts += f", elsewhere {self.counts['elsewhere']} (taken by another runner)"
        return f"{self.label}: {self.done} cells in {_hms(time.monotonic() - self.t0)} ({parts})"

    def finish(self, extra: str = "") -> None:
        self._stop.set()
        if self.enabled:
            with self._lock:
                if self.tty:
                    self.stream.write("\r\x1b[K" if self.done == 0 else "\n")
                print(self.summary() + extra, file=self.stream, flush=True)
