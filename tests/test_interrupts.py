"""Ctrl-C and SIGTERM stop every command cleanly (cosim.engine.interrupts).

A run interrupted at a random time exits 130 (SIGINT) or 143 (SIGTERM) and
leaves either nothing (the signal came before the run began) or a complete
trace (every row whole, time strictly k * h, as many rows as the JSON says)
with a JSON saying ``interrupted``, and no temporary file. Commands that write
results only when complete leave none; a study keeps its finished runs and
resumes.
"""

import json
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from _tiers import first_fast
from cosim.setup import scenario as scenario_mod
from cosim.studies.study import stored_rows

COSIM = [sys.executable, "-m", "cosim"]
REPEATS = 20          # per signal
EARLY = 4             # of which sent at a random time from the start
PARALLEL = 4


def _catches_sigterm(pid):
    """True once the process has a SIGTERM handler: cosim's (cosim.cli) are in.
    Before that a signal meets the interpreter's defaults, which are not ours."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            mask = next(line for line in fh if line.startswith("SigCgt:")).split()[1]
    except (OSError, StopIteration):
        return True   # gone already
    return bool(int(mask, 16) >> (signal.SIGTERM - 1) & 1)


def _interrupt(argv, delay, signum, cwd=None, started=None):
    """Run cosim with argv; ``delay`` s after its handlers are in (or after the
    path pattern ``started`` appears) send ``signum``; (exit code, stdout, stderr)."""
    proc = subprocess.Popen([*COSIM, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=cwd)
    _wait_for(lambda: _catches_sigterm(proc.pid))
    if started is not None:
        _wait_for(lambda: any(started.parent.glob(started.name)) or proc.poll() is not None)
    time.sleep(delay)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out, err


def _check_run(out_dir, signum, rc, err):
    """What an interrupted `cosim run` left; True when it left a trace."""
    assert rc == 128 + signum, err
    name = signal.Signals(signum).name
    assert err.strip().splitlines()[-1] == f"cosim: interrupted by {name}", err
    assert not list(out_dir.glob(".*")) if out_dir.exists() else True   # no temporary files
    csv, side = out_dir / "bench.csv", out_dir / "bench.json"
    if not side.exists():
        assert not csv.exists()
        return False
    doc = json.loads(side.read_text())
    assert doc["status"] == "interrupted" and doc["reason"] == f"interrupted by {name}"
    lines = csv.read_text().splitlines()
    width = len(lines[0].split(","))
    data = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert data.shape == (doc["steps_done"] + 1, width) and len(data) == doc["rows"]
    t = data[:, 0]
    assert np.all(np.diff(t) > 0)
    assert np.array_equal(t, np.arange(len(t)) * 0.001)
    return True


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_run_interrupted_at_random_times_leaves_a_complete_trace(tmp_path, fmu_paths, signum):
    """Most signals come a random 0-1.5 s after the run began writing its trace
    (its temporary CSV appeared); EARLY of them a random 0-1 s after the
    handlers are in, which may be while the modules import or the run is
    prepared."""
    rng = random.Random(signum)
    delays = [rng.uniform(0.0, 1.0 if i < EARLY else 1.5) for i in range(REPEATS)]

    def one(i):
        out = tmp_path / f"run{i}"
        early = i < EARLY
        rc, _, err = _interrupt(["run", "bench", "--stop-time", "1000", "--quiet", "--out",
                                 str(out)], delays[i], signum,
                                started=None if early else out / ".bench.csv.tmp-*")
        return _check_run(out, signum, rc, err) or early

    with ThreadPoolExecutor(PARALLEL) as pool:
        assert all(pool.map(one, range(REPEATS))), "a signal in the loop left no trace"


# the pythonfmu FMUs keep the signal at 2 s inside the runs of the first results: with the
# native ones, compare has its first tables whole by then and is interrupted in its
# scorecard, which keeps them (nothing done is lost; each file is whole or absent)
@pytest.mark.parametrize("command, signum", first_fast([
    (["compare", "bench", "--fmus", "python"], signal.SIGINT),
    (["validate", "bench"], signal.SIGTERM),
    (["report", "--stop-time", "3", "--fmus", "python"], signal.SIGINT),
], unpack=True))
def test_commands_writing_whole_results_leave_none_when_interrupted(tmp_path, fmu_paths,
                                                                     command, signum):
    out = tmp_path / "out"
    argv = command + (["--out", str(out)] if command[0] != "validate" else [])
    rc, _, err = _interrupt(argv, 2.0, signum, cwd=tmp_path)
    assert rc == 128 + signum, err
    assert err.strip().splitlines()[-1] == f"cosim: interrupted by {signal.Signals(signum).name}"
    assert "Traceback" not in err
    written = [p for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert written == []


def _wait_for(predicate, timeout=120):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


@pytest.mark.slow
def test_study_interrupted_keeps_finished_runs_and_resumes(tmp_path, fmu_paths):
    text = (scenario_mod.SCENARIO_DIR / "bench.toml").read_text()
    scen = tmp_path / "short.toml"
    scen.write_text(text.replace("stop_time = 25.0", "stop_time = 0.4"))
    out = tmp_path / "mc"
    # the pythonfmu FMUs: runs of tens of ms, a run a task (the native ones finish the 60
    # runs in about a second, in batches, before a signal could land in the middle)
    argv = [*COSIM, "montecarlo", str(scen), "--samples", "60", "--workers", "2", "--quiet",
            "--fmus", "python", "--out", str(out)]
    runs = out / "runs"

    def count():
        return len(list(stored_rows(runs))) if runs.exists() else 0

    seen = 0
    for signum in (signal.SIGINT, signal.SIGTERM):
        proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
        before = seen
        _wait_for(lambda before=before: count() > before)
        proc.send_signal(signum)
        err = proc.communicate(timeout=120)[1]
        assert proc.returncode == 128 + signum, err
        assert f"interrupted by {signal.Signals(signum).name}" in err
        assert "rerun the same command to resume" in err
        state = json.loads((out / "state.json").read_text())
        assert state["status"] == "interrupted" and state["total_runs"] == 60
        assert before < state["finished_runs"] == count() < 60
        seen = count()
    stamps = {p.name: p.stat().st_mtime_ns for p in runs.glob("*.json")}
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "state.json").read_text())["status"] == "complete"
    assert count() == 60
    assert {n: (runs / n).stat().st_mtime_ns for n in stamps} == stamps   # not redone
    assert {row["status"] for row in stored_rows(runs)} == {"ok"}
    assert Path(out / "results.parquet").exists()
