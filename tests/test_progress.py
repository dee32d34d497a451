"""The progress Meter of long phases (cosim.engine.progress), on a fake clock:
a log (not a terminal) gets a plain line at least every 10 s even while no
unit finishes, a terminal gets one line redrawn in place with the count, the
rate and an estimate, and a short phase leaves a log alone."""

import io
import re

from cosim.engine import progress


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _plain_lines(stream):
    return [line for line in stream.getvalue().splitlines() if line]


def test_a_log_gets_a_line_at_least_every_ten_seconds():
    clock, log = Clock(), io.StringIO()
    meter = progress.Meter("montecarlo", 100, stream=log, clock=clock, tty=False)
    stamps, seen = [], 0
    # 120 s: units now and then, then 50 s in which none finishes; a tick every second
    for second in range(1, 121):
        clock.t = float(second)
        if second < 40 and second % 3 == 0:
            meter.update(2)
        elif second > 90:
            meter.update(1)
        else:
            meter.tick()
        lines = _plain_lines(log)
        if len(lines) > seen:
            stamps.append(clock.t)
            seen = len(lines)
    meter.close()
    gaps = [b - a for a, b in zip([0.0] + stamps, stamps, strict=False)]
    assert stamps and max(gaps) <= 10.0
    assert "\r" not in log.getvalue()
    last = _plain_lines(log)[-1]
    assert last.startswith("montecarlo: 56/100 runs") and "runs/s" in last


def test_a_terminal_line_has_count_rate_and_estimate():
    clock, tty = Clock(), io.StringIO()
    meter = progress.Meter("tune", 400, stream=tty, clock=clock, tty=True)
    clock.t = 10.0
    meter.update(100, failed=3)
    text = tty.getvalue()
    assert text.startswith("\r  tune: 100/400 runs (3 failed), 10 runs/s, about 30 s left")
    meter.note("trial 1: settle 120 ms")
    assert "trial 1: settle 120 ms\n" in tty.getvalue()
    meter.close()
    assert tty.getvalue().endswith("\r")     # the line drawn in place is cleared
    assert "\n" not in re.sub(r"trial 1: settle 120 ms\n", "", tty.getvalue())


def test_a_short_or_quiet_phase_writes_nothing_to_a_log():
    clock, log = Clock(), io.StringIO()
    meter = progress.Meter("sweep", 4, stream=log, clock=clock, tty=False)
    clock.t = 1.0
    meter.update(4)
    meter.close()
    assert log.getvalue() == ""
    quiet = progress.Meter("sweep", 4, stream=log, clock=clock, tty=True, enabled=False)
    clock.t = 30.0
    quiet.update(4)
    quiet.close()
    assert log.getvalue() == ""


def test_the_first_line_is_due_after_the_callers_last_one():
    """A cluster that took 6 s to start after the caller's line: the meter's
    first plain line comes at its first tick, not 5 s later."""
    clock, log = Clock(), io.StringIO()
    clock.t = 6.0
    meter = progress.Meter("scorecard", 10, stream=log, clock=clock, tty=False, since=0.0)
    clock.t = 6.05
    meter.tick()
    assert _plain_lines(log) == ["scorecard: 0/10 runs, 0 s so far"]
    later = progress.Meter("scorecard", 10, stream=log, clock=clock, tty=False)
    clock.t = 7.0
    later.tick()
    assert len(_plain_lines(log)) == 1
