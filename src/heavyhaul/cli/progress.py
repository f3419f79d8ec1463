"""Progress of long work: a bar on a terminal, periodic lines in a log (no TTY)."""

from __future__ import annotations

import os
import sys
import time

EVERY = float(os.environ.get("HEAVYHAUL_PROGRESS_EVERY", "30"))  # s between log lines


def duration(seconds: float) -> str:
    """``seconds`` as a person reads it: 40 s, 3 min 20 s, 1 h 05 min."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


def eta(done: float, total: float, elapsed: float, estimate: float | None = None) -> float | None:
    """Seconds left: from the rate so far once something is done, else the estimate."""
    if done > 0:
        return elapsed / done * (total - done)
    return estimate


class Reporter:
    """``update(done)`` of a job of ``total`` units: a rich bar with the time left on a
    terminal; without one (a log, CI), a line every ``every`` seconds and at the end.
    ``estimate``: the job's expected seconds, for the time left before the first unit."""

    def __init__(self, label: str, total: float, unit: str = "points",
                 estimate: float | None = None, stream=None, every: float = EVERY):
        self.label, self.total, self.unit, self.estimate = label, total, unit, estimate
        self.stream = stream or sys.stderr
        self.every, self.done = every, 0.0
        self.tty = self.stream.isatty()

    def __enter__(self):
        self.t0 = self.last = time.monotonic()
        if self.tty:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)
            cols = [TextColumn("{task.description}"), BarColumn()]
            cols += [MofNCompleteColumn()] if self.unit else []
            self.bar = Progress(*cols, TimeElapsedColumn(), TextColumn("left"),
                                TimeRemainingColumn(), transient=True,
                                console=Console(file=self.stream))
            self.bar.__enter__()
            self.task = self.bar.add_task(self.label, total=self.total)
        elif self.estimate is not None:  # something to say before the first unit is done
            self._line()
        return self

    def update(self, done: float) -> None:
        self.done = done
        if self.tty:
            self.bar.update(self.task, completed=done)
        elif time.monotonic() - self.last >= self.every or done >= self.total:
            self._line()

    def _line(self) -> None:
        self.last = now = time.monotonic()
        elapsed = now - self.t0
        count = (f"{self.done:g}/{self.total:g} {self.unit}" if self.unit
                 else f"{100 * self.done / self.total:.0f} %")
        left = eta(self.done, self.total, elapsed, self.estimate)
        tail = ", done" if self.done >= self.total else \
            "" if left is None else f", about {duration(left)} left"
        print(f"{self.label}: {count}, {duration(elapsed)} elapsed{tail}", file=self.stream,
              flush=True)

    def __exit__(self, *exc):
        if self.tty:
            self.bar.__exit__(*exc)
        elif self.done < self.total and exc[0] is None:
            self._line()
        return False
