"""Progress of long jobs on stderr: a tqdm bar in a terminal, else (CI logs, files) one plain
line every ``LINE_INTERVAL`` seconds and one at the end. ``set_quiet(True)`` (``cosim -q``)
silences every bar that is not explicitly enabled."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

LINE_INTERVAL = 5.0
"""Seconds between two progress lines when stderr is not a terminal."""

_quiet = False


def set_quiet(quiet: bool) -> None:
    global _quiet
    _quiet = quiet


class Lines:
    """tqdm's small interface (``update``, ``n``, ``total``, ``close``, a context manager)
    printing ``desc: n/total unit (p %), t s`` at most every ``interval`` s, and at the end
    (of a job shorter than ``interval`` only if ``final``)."""

    def __init__(self, total: float | None, desc: str, unit: str, interval: float | None = None,
                 final: bool = False) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, 0
        self._interval = LINE_INTERVAL if interval is None else interval
        self._start = self._last = time.monotonic()
        self._printed = None  # n of the last line printed
        self._closed = False
        self._final = final

    def update(self, n: float = 1) -> None:
        self.n += n
        now = time.monotonic()
        if now - self._last >= self._interval:
            self._last = now
            self._print(now)

    def _print(self, now: float) -> None:
        self._printed = self.n
        done = f"{self.n:g}/{self.total:g} {self.unit}" if self.total else f"{self.n:g} {self.unit}"
        share = f" ({100 * self.n / self.total:.0f} %)" if self.total else ""
        print(f"{self.desc}: {done}{share}, {now - self._start:.0f} s", file=sys.stderr, flush=True)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            long = self._final or time.monotonic() - self._start >= self._interval
            if long and self._printed != self.n:
                self._print(time.monotonic())

    def __enter__(self) -> "Lines":
        return self

    def __exit__(self, *_exc) -> None:
        self.close()


def bar(total: float | None, desc: str, unit: str = "it", enabled: bool | None = None):
    """A progress bar over ``total`` units; ``enabled`` None: unless quiet (and then, when
    stderr is not a terminal, jobs shorter than a line's interval print nothing)."""
    on = not _quiet if enabled is None else enabled
    if on and not sys.stderr.isatty():
        return Lines(total, desc, unit, final=enabled is True)
    return tqdm(total=total, desc=desc, unit=unit, disable=not on, file=sys.stderr, mininterval=0.2)
