"""The progress of one phase of a build: how many of its units are done of how
many, the rate and an estimate of the time left, on stderr.

A phase may be a second (everything up to date) or minutes (zig's first build
of a target's C runtime, which is one unit of work that takes most of a
minute), so:

- on a terminal the line is redrawn in place, from SHOW_AFTER seconds on: a
  quick phase prints nothing;
- elsewhere (a CI log, a pipe) a plain line is printed at least every
  PLAIN_EVERY seconds, also while no unit finishes, so a log shows the
  phase is alive; a phase that printed any line closes with one more, and
  so does one that took SHOW_AFTER or more and ended without an exception.

A heartbeat thread redraws between units. The clock is a parameter, so the
tests drive a phase with a fake one.
"""

import sys
import threading
import time
from collections.abc import Callable
from typing import TextIO

SHOW_AFTER = 2.0     # s: a phase shorter than this shows nothing
PLAIN_EVERY = 10.0   # s: off a terminal, a line at least this often
REDRAW_EVERY = 0.5   # s: on a terminal, a redraw at most this often


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    return f"{seconds // 60} min {seconds % 60:02d} s" if seconds >= 60 else f"{seconds} s"


class Meter:
    """``with Meter("native FMUs", 24, "binaries") as m: ... m.advance()``."""

    def __init__(self, label: str, total: int, unit: str = "", stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic, tty: bool | None = None,
                 beat: float | None = None) -> None:
        self.label, self.total, self.unit = label, total, unit
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.clock = clock
        self.beat = beat if beat is not None else REDRAW_EVERY if self.tty else 1.0
        self.done = 0
        self.started = self.last = 0.0
        self.shown = False          # a line was printed
        self._width = 0             # of the terminal line drawn
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> "Meter":
        self.started = self.clock()
        self.last = self.started
        self._thread = threading.Thread(target=self._heartbeat, daemon=True,
                                        name=f"meter {self.label}")
        self._thread.start()
        return self

    def __exit__(self, exc_type, *exc) -> None:
        # A phase that failed and showed nothing stays silent: its error is then
        # the command's one line (a full disk, a signal), not "0/1 ... in 3 s".
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        with self._lock:
            now = self.clock()
            if self.shown or (exc_type is None and now - self.started >= SHOW_AFTER):
                self._print(self.status(now, final=True), final=True)

    def _heartbeat(self) -> None:
        while not self._stop.wait(self.beat):
            self.tick()

    def advance(self, n: int = 1) -> None:
        """``n`` more units done."""
        with self._lock:
            self.done += n
            self._show(self.clock())

    def tick(self) -> None:
        """Show the line if it is due (the heartbeat calls this)."""
        with self._lock:
            self._show(self.clock())

    def status(self, now: float, final: bool = False) -> str:
        """The line: done of total, the rate, the time left (or taken)."""
        elapsed = now - self.started
        head = f"{self.label}: {self.done}/{self.total}" + (f" {self.unit}" if self.unit else "")
        if final:
            return f"{head} in {_duration(elapsed)}"
        if not self.done or elapsed <= 0:
            return f"{head}, {_duration(elapsed)} so far (rate and time left after the first)"
        rate = self.done / elapsed
        left = (self.total - self.done) / rate
        per = f"{rate:.2f}/s" if rate >= 0.1 else f"{60 * rate:.2f}/min"
        return f"{head}, {per}, about {_duration(left)} left ({_duration(elapsed)} so far)"

    def _show(self, now: float) -> None:
        elapsed = now - self.started
        if self.tty:
            if elapsed >= SHOW_AFTER and (not self.shown or now - self.last >= REDRAW_EVERY):
                self._print(self.status(now))
                self.last = now
        elif now - self.last >= PLAIN_EVERY:
            self._print(self.status(now))
            self.last = now

    def _print(self, text: str, final: bool = False) -> None:
        if self.tty:
            pad = " " * max(0, self._width - len(text))
            self.stream.write(f"\r{text}{pad}" + ("\n" if final else ""))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self.shown = True
