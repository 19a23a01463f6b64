"""A small progress line on stderr: cells done/failed/remaining, ETA; a summary at the end.

On a terminal the line is redrawn in place; otherwise a line is printed at most every ``every``
seconds (and at the end), so logs stay short.
"""

from __future__ import annotations

import sys
import time
from collections import Counter


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    def __init__(self, total: int, label: str, stream=None, every: float = 5.0, enabled: bool = True):
        self.total, self.label, self.enabled, self.every = total, label, enabled, every
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.counts: Counter = Counter()
        self.t0 = time.monotonic()
        self._last = 0.0

    @property
    def done(self) -> int:
        return sum(self.counts.values())

    def line(self) -> str:
        done, elapsed = self.done, time.monotonic() - self.t0
        eta = _hms(elapsed / done * (self.total - done)) if done else "?"
        width = 20
        fill = int(width * done / self.total) if self.total else width
        bad = self.counts["failed"] + self.counts["timeout"]
        return (
            f"{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{self.total} done, "
            f"{bad} failed, {self.total - done} remaining, elapsed {_hms(elapsed)}, ETA {eta}"
        )

    def update(self, status: str) -> None:
        self.counts[status] += 1
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            self.stream.write("\r" + self.line())
            self.stream.flush()
        elif now - self._last >= self.every or self.done == self.total:
            self._last = now
            print(self.line(), file=self.stream, flush=True)

    def summary(self) -> str:
        parts = ", ".join(f"{s} {self.counts[s]}" for s in ("ok", "skipped", "failed", "timeout"))
        if self.counts["elsewhere"]:
            parts += f", elsewhere {self.counts['elsewhere']} (taken by another runner)"
        return f"{self.label}: {self.done} cells in {_hms(time.monotonic() - self.t0)} ({parts})"

    def finish(self, extra: str = "") -> None:
        if self.enabled:
            if self.tty:
                self.stream.write("\n")
            print(self.summary() + extra, file=self.stream, flush=True)
