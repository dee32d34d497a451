"""Progress on stderr: ``Progress``, a line as an observer of the master's
loop (about 50 updates per run, cleared when the loop stops), and ``Meter``,
the progress of a phase of many units (the runs of a study, the trials of a
tuning run): units done of the total, a rate and an estimate of the time
left.

One Meter serves the studies and the builds. It redraws one line in place
at most every TTY_EVERY seconds on a terminal, from QUIET_START seconds on
(a quick phase shows nothing), and writes a plain line at least every
PLAIN_EVERY seconds when the stream is not one (a log, CI), so that a long
phase is never silent. It reads the time from ``clock`` only (tests give it
a fake one); the caller's waiting loop, or the Meter's own heartbeat thread
(``beat``), calls ``tick()`` at least once a second, so a line is due even
while no unit finishes.
"""

import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import IO

import numpy as np


class Progress:
    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.n = self.every = self.k = 0

    def begin(self, t0: float, step: float, steps: int, values: Sequence[float]) -> None:
        self.n, self.every, self.k = steps, max(1, steps // 50), 0

    def rows(self, block: np.ndarray) -> None:
        before, self.k = self.k, self.k + len(block)
        if self.k // self.every != before // self.every:
            print(f"\r  {100 * self.k // self.n:3d}%  t = {block[-1, 0]:8.3f} s", end="",
                  file=self.stream, flush=True)

    def end(self) -> None:
        print("\r" + " " * 40 + "\r", end="", file=self.stream, flush=True)


TTY_EVERY = 0.5     # s between redraws of the line on a terminal
PLAIN_EVERY = 5.0   # s between plain lines otherwise (a wait ticks every second or less)
QUIET_START = 2.0   # s: a phase that ends sooner shows nothing, on a terminal or off it
BEAT = 1.0          # s between a heartbeat's ticks (a build blocked in one compiler run)


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    return f"{seconds // 60} min {seconds % 60:02d} s" if seconds >= 60 else f"{seconds} s"


class Meter:
    """The progress of ``total`` units of a phase called ``label``.

    ``update(n)`` counts finished units (``failed``: how many of all so far
    did not succeed, shown when not 0), ``tick()`` writes a line if one is
    due, ``note(text)`` writes a line of its own (above the redrawn one on a
    terminal), ``close()`` ends the phase: the line drawn in place is
    cleared, and a log that got a plain line (or a phase of QUIET_START or
    more that did not fail) gets a last one. ``enabled=False``: silent (``--quiet``).
    ``tty``: whether the stream is a terminal (default: ask it). ``since``:
    the ``clock`` time of the caller's last line, when it was written before
    this phase began (e.g. before the seconds of starting a cluster): the
    first plain line is due PLAIN_EVERY after it. ``beat``: seconds between
    the ticks of a heartbeat thread, for a caller that blocks inside one
    unit (a compiler run of a minute: zig's first build of a C runtime); it
    runs between ``__enter__`` and ``close()``. Without it the caller's own
    waiting loop ticks.
    """

    def __init__(self, label: str, total: int, unit: str = "runs",
                 stream: IO[str] | None = None, clock: Callable[[], float] = time.monotonic,
                 tty: bool | None = None, enabled: bool = True,
                 since: float | None = None, beat: float | None = None) -> None:
        self.label, self.total, self.unit = label, total, unit
        self.stream = sys.stderr if stream is None else stream
        self.clock, self.enabled, self.beat = clock, enabled, beat
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.done = self.failed = 0
        self.start = clock()
        self.last = self.start if since is None else min(since, self.start)
        self._drawn = 0       # width of the line drawn in place (terminal)
        self._plain = False   # a plain line was written
        self._lock = threading.RLock()    # the heartbeat and the caller both write
        self._stop = threading.Event()
        self._heart: threading.Thread | None = None

    def __enter__(self) -> "Meter":
        if self.beat is not None and self.enabled:
            self._heart = threading.Thread(target=self._heartbeat, daemon=True,
                                           name=f"meter {self.label}")
            self._heart.start()
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        # A phase that failed and showed nothing stays silent: its error is then
        # the command's one line (a full disk, a signal), not "0/1 ... in 3 s".
        self.close(failed=exc_type is not None)

    def _heartbeat(self) -> None:
        while not self._stop.wait(self.beat):
            self.tick()

    def text(self) -> str:
        """'label: done/total unit (f failed), r unit/s, about t left'; once
        every unit is done, 'label: total/total unit in t'."""
        elapsed = self.clock() - self.start
        parts = [f"{self.label}: {self.done}/{self.total} {self.unit}"]
        if self.failed:
            parts[0] += f" ({self.failed} failed)"
        if self.done >= self.total:
            return f"{parts[0]} in {_duration(elapsed)}"
        if self.done and elapsed > 0:
            rate = self.done / elapsed
            parts.append(f"{rate:.3g} {self.unit}/s" if rate >= 0.1 else
                         f"{60 * rate:.3g} {self.unit}/min")
            parts.append(f"about {_duration((self.total - self.done) / rate)} left")
        else:
            parts.append(f"{_duration(elapsed)} so far")
        return ", ".join(parts)

    def update(self, n: int = 1, failed: int | None = None) -> None:
        with self._lock:
            self.done += n
            if failed is not None:
                self.failed = failed
            self.tick()

    def tick(self) -> None:
        """Write the line if it is due (see the module's docstring)."""
        with self._lock:
            if not self.enabled:
                return
            now = self.clock()
            if self.tty:
                if now - self.start >= QUIET_START and now - self.last >= TTY_EVERY:
                    self._draw()
                    self.last = now
            elif now - self.last >= PLAIN_EVERY:
                self._line(self.text())
                self.last, self._plain = now, True

    def note(self, text: str) -> None:
        with self._lock:
            if not self.enabled:
                return
            self._clear()
            self._line(text)
            if self.tty:
                self._draw()

    def close(self, failed: bool = False) -> None:
        """End the phase; ``failed``: no last line unless a plain one was written."""
        self._stop.set()
        if self._heart is not None and self._heart is not threading.current_thread():
            self._heart.join()
        with self._lock:
            if not self.enabled:
                return
            if self.tty:
                self._clear()
            elif self._plain or (not failed and self.clock() - self.start >= QUIET_START):
                self._line(self.text())
            self.enabled = False

    def _draw(self) -> None:
        text = "  " + self.text()
        pad = max(0, self._drawn - len(text))
        print("\r" + text + " " * pad, end="", file=self.stream, flush=True)
        self._drawn = len(text)

    def _clear(self) -> None:
        if self._drawn:
            print("\r" + " " * self._drawn + "\r", end="", file=self.stream, flush=True)
            self._drawn = 0

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)
