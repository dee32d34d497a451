"""Real-time pacing: absolute deadlines (no cumulative drift) and the overrun count."""

import pytest

from cosim.analysis.runs import run_scenario
from cosim.engine.pacing import Pacer


class FakeTime:
    """A clock that moves only when the loop computes or sleeps; each sleep
    wakes up `jitter` seconds late, as a real one does."""

    def __init__(self, jitter):
        self.now = 100.0
        self.jitter = jitter

    def clock(self):
        return self.now

    def sleep(self, dt):
        assert dt >= 0
        self.now += dt + self.jitter


def paced(costs, step, rtf, jitter):
    ft = FakeTime(jitter)
    pacer = Pacer(rtf, clock=ft.clock, sleep=ft.sleep)
    pacer.start(0.0, step)
    for k, cost in enumerate(costs):
        ft.now += cost
        pacer.wait((k + 1) * step)
    return pacer, ft


def test_wake_up_jitter_does_not_accumulate():
    h = 1e-3
    pacer, ft = paced([0.3 * h] * 25000, h, rtf=1.0, jitter=0.1 * h)
    r = pacer.report()
    assert r["overruns"] == 0
    # sleeping "one step" each time would have drifted by 25000 * jitter = 2.5 s
    assert r["final_lag_s"] == pytest.approx(0.1 * h)
    assert ft.now - 100.0 == pytest.approx(25.0 + 0.1 * h)


def test_overruns_are_counted_until_the_run_has_caught_up():
    h = 1e-3
    costs = [0.3 * h] * 20
    costs[9] = 3.5 * h                    # one slow step
    pacer, _ = paced(costs, h, rtf=1.0, jitter=0.1 * h)
    r = pacer.report()
    # step 10 starts 0.1 h after deadline 9 and ends 2.6 h after deadline 10;
    # the next ones, 0.3 h each, arrive 1.9 h, 1.2 h and 0.5 h late, step 14 is on time
    assert r["overruns"] == 4
    assert r["max_late_s"] == pytest.approx(2.6 * h)
    assert r["final_lag_s"] == pytest.approx(0.1 * h)


def test_rtf_scales_the_deadlines():
    h = 1e-3
    pacer, ft = paced([0.1 * h] * 100, h, rtf=4.0, jitter=0.0)
    assert pacer.report()["overruns"] == 0
    assert ft.now - 100.0 == pytest.approx(100 * h / 4.0)
    pacer, _ = paced([0.3 * h] * 100, h, rtf=4.0, jitter=0.0)   # 0.3 h > h / 4: every step late
    assert pacer.report()["overruns"] == 100


@pytest.mark.parametrize("rtf", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_rtf_is_refused(rtf):
    with pytest.raises(ValueError, match="real-time factor"):
        Pacer(rtf)


def test_paced_run_keeps_the_results_and_the_schedule():
    stop, rtf = 0.2, 0.5                               # 2 ms of wall clock per step
    free, f_free, _, _ = run_scenario("bench", stop_time=stop, keep=True)
    res, f_paced, _, _ = run_scenario("bench", stop_time=stop, keep=True, pacer=Pacer(rtf))
    assert res.status == "ok"
    assert f_paced.equals(f_free)                      # pacing changes no value
    r = res.realtime
    assert r["steps"] == 200 and r["rtf"] == rtf
    assert 0 <= r["overruns"] <= r["steps"]
    # released at absolute deadlines: never ahead of the schedule, the reported
    # lag is the wall clock's lag behind it, and (generous bound for a loaded
    # 2-core machine) it stays small
    assert res.stepping_time >= stop / rtf * (1 - 1e-6)
    assert res.stepping_time - stop / rtf == pytest.approx(r["final_lag_s"], abs=5e-3)
    assert 0.0 <= r["final_lag_s"] < 0.2


def test_cli_reports_pacing_in_summary_and_sidecar(tmp_path, capsys):
    import json

    from cosim import cli
    assert cli.main(["run", "bench", "--stop-time", "0.05", "--realtime", "--rtf", "1",
                     "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "realtime x1: " in out and " of 50 steps overran" in out
    side = json.loads((tmp_path / "bench.json").read_text())["realtime"]
    assert side["steps"] == 50 and side["rtf"] == 1.0 and side["step_s"] == 0.001
    assert (tmp_path / "bench.csv").read_text().count("\n") == 52   # header + 51 rows


def test_a_slow_schedule_sleeps_in_slices_and_stops_on_a_signal():
    """--rtf 1e-5 makes a step 100 s of wall clock: the pacer sleeps at most
    SLICE at a time and returns as soon as a signal is pending."""
    from cosim.engine import interrupts
    from cosim.engine.pacing import SLICE
    ft, naps = FakeTime(0.0), []

    def sleep(dt):
        naps.append(dt)
        ft.sleep(dt)
        if len(naps) == 3:
            interrupts.PENDING.signum = 15
    pacer = Pacer(1e-5, clock=ft.clock, sleep=sleep)
    pacer.start(0.0, 1e-3)
    try:
        pacer.wait(1e-3)
    finally:
        interrupts.PENDING.signum = None
    assert SLICE <= 0.2 and len(naps) == 3 and max(naps) <= SLICE


def test_cli_realtime_ends_promptly_on_sigterm_and_streams_the_trace(tmp_path):
    """A paced run stops within a slice of SIGTERM (not when its 30 s of wall
    clock are over) and writes its trace while it runs, not only at the end."""
    import os
    import signal
    import subprocess
    import sys
    import time
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", "bench", "--realtime",
                             "--rtf", "0.1", "--stop-time", "3", "--out", str(tmp_path),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    def streamed():   # the run's hidden temporary CSV (cosim.engine.files.temporary)
        found = list(tmp_path.glob(f".bench.csv.tmp-{proc.pid}-*"))
        return bool(found) and found[0].read_text().count("\n") > 100

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:   # 100 rows = 1 s paced
        if streamed():
            break
        time.sleep(0.1)
    assert streamed(), "the trace is not streamed"
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    # a paced step is 10 ms of wall clock; the exit (summary, files) comes on top
    assert time.monotonic() - t0 < 10
    assert (tmp_path / "bench.json").exists()


def test_cli_realtime_at_a_tiny_rtf_ends_on_sigterm(tmp_path):
    """--rtf 1e-5: the first step is due after 100 s; SIGTERM ends the run at once."""
    import os
    import signal
    import subprocess
    import sys
    import time
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", "bench", "--realtime",
                             "--rtf", "1e-5", "--stop-time", "1", "--out", str(tmp_path),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    # the run's hidden temporary CSV (cosim.engine.files.temporary: mkstemp adds a suffix)
    deadline = time.monotonic() + 120
    while (time.monotonic() < deadline and proc.poll() is None
           and not list(tmp_path.glob(f".bench.csv.tmp-{proc.pid}-*"))):
        time.sleep(0.05)
    assert proc.poll() is None and list(tmp_path.glob(f".bench.csv.tmp-{proc.pid}-*")), \
        "the run did not start its trace"
    time.sleep(0.5)                  # inside the first step's wait
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert time.monotonic() - t0 < 10          # not the 100 s step
