"""Running anyone's FMU (`cosim run FILE.fmu`, `--system`) with the hostile
FMU of tests/_hostile.py: one test per class of misbehaviour, each through
the command line in a subprocess (exit code, the one line, what is on disk).

- a status that no fmi2Status has (-1) fails the run in every loop;
- a crash or an exit() of the FMU's, a hang inside fmi2DoStep with a signal,
  a helper process it leaves holding stdout: the master outlives it (the
  foreign run is in a supervised child), keeps the rows done and writes its
  JSON (cosim.engine.isolation); our own FMUs stay in process;
- FILE.fmu runs are checked and bounded as scenario runs are;
- Integer and Boolean ports in the stepping kernel's runs;
- CSV headers quoted as RFC 4180 says; --input and --set refuse what would
  wrap or shift; reading inputs is linear;
- describe shows Boolean and String start values.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

import _hostile
from cosim.setup import native_fmus

COSIM = [sys.executable, "-m", "cosim"]


def _cosim(*args, cwd=None, timeout=120):
    return subprocess.run([*COSIM, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _one_line(proc, code, text):
    assert proc.returncode == code, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cosim: error: ") and text in lines[0], \
        proc.stderr
    assert "internal error" not in proc.stderr


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def _system(folder, fmu, connections='[["reference.x_ref", "h.u"]]'):
    """A --system of the scenario's reference into the hostile FMU ``h``."""
    path = Path(folder) / "system.toml"
    path.write_text(f'connections = {connections}\n\n[components.h]\nfmu = "{Path(fmu).name}"\n')
    return path


# ---------------------------------------------------------------- statuses


def test_a_status_outside_0_to_5_fails_a_single_fmu_run(tmp_path):
    fmu = _hostile.build(tmp_path, "neg", defines={"HOSTILE_STATUS_AT": 3, "HOSTILE_STATUS": -1})
    proc = _cosim("run", fmu, "--stop-time", "0.01", "--out", tmp_path / "out")
    assert proc.returncode == 1, proc.stderr
    assert "status -1" in proc.stderr
    doc = json.loads((tmp_path / "out" / "neg_out.json").read_text())
    assert doc["status"] == "failed" and doc["steps_done"] == 2
    assert len(_rows(tmp_path / "out" / "neg_out.csv")) == 1 + 3


@pytest.mark.parametrize("loop", ["python", "kernel"])
def test_a_status_outside_0_to_5_fails_both_master_loops(loop, tmp_path):
    """Real ports only (nvars=3), so that the kernel runs it in C."""
    fmu = _hostile.build(tmp_path, "h", nvars=3,
                         defines={"HOSTILE_STATUS_AT": 3, "HOSTILE_STATUS": -1})
    proc = _cosim("run", "square", "--system", _system(tmp_path, fmu), "--fmus", "native",
                  "--loop", loop, "--stop-time", "0.01", "--out", tmp_path / "out")
    assert proc.returncode == 1, proc.stderr
    doc = json.loads((tmp_path / "out" / "square.json").read_text())
    assert doc["status"] == "failed" and "status -1" in doc["reason"]
    assert doc["steps_done"] == 2 and doc["rows"] == 3


# ---------------------------------------------------------------- crashes, exit(), hangs


@pytest.mark.parametrize("defect, detail", [
    ({"HOSTILE_CRASH_AT": 4}, {"signal": "SIGSEGV"}),
    ({"HOSTILE_EXIT_AT": 4}, {"exit_code": 3}),
])
def test_a_crashing_single_fmu_leaves_a_crashed_json_and_its_rows(defect, detail, tmp_path):
    """The FMU also prints a forged verdict on stdout: the master's is its own."""
    fmu = _hostile.build(tmp_path, "bad", defines={**defect, "HOSTILE_STDOUT": "status: ok\n"})
    proc = _cosim("run", fmu, "--stop-time", "0.01", "--out", tmp_path / "out")
    assert proc.returncode == 1, proc.stderr
    assert "cosim: error: run crashed: the FMU's process" in proc.stderr
    doc = json.loads((tmp_path / "out" / "bad_out.json").read_text())
    assert doc["status"] == "crashed" and doc["isolated"] is True
    assert {k: doc[k] for k in detail} == detail
    rows = _rows(tmp_path / "out" / "bad_out.csv")
    assert rows[0] == ["time", "x", "count"]
    assert [r[2] for r in rows[1:]] == ["0", "1", "2", "3"]     # every step done before step 4
    assert doc["steps_done"] == 3 and doc["rows"] == 4
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["bad_out.csv", "bad_out.json"]


@pytest.mark.parametrize("loop", ["python", "kernel"])
def test_a_crashing_fmu_in_a_system_leaves_a_crashed_json_and_its_rows(loop, tmp_path):
    fmu = _hostile.build(tmp_path, "h", nvars=3, defines={"HOSTILE_CRASH_AT": 3})
    proc = _cosim("run", "square", "--system", _system(tmp_path, fmu), "--fmus", "native",
                  "--loop", loop, "--stop-time", "0.01", "--out", tmp_path / "out")
    assert proc.returncode == 1, proc.stderr
    doc = json.loads((tmp_path / "out" / "square.json").read_text())
    assert doc["status"] == "crashed" and doc["signal"] == "SIGSEGV"
    assert doc["steps_done"] == 2 and doc["rows"] == 3 and doc["summary"] is None
    rows = _rows(tmp_path / "out" / "square.csv")
    assert len(rows) == 1 + 3 and [float(r[0]) for r in rows[1:]] == [0, 0.001, 0.002]


@pytest.mark.parametrize("system", [False, True])
def test_an_fmu_that_exits_instantiating_leaves_a_crashed_json(system, tmp_path):
    """It prints a forged verdict and _exit(0)s in fmi2Instantiate."""
    fmu = _hostile.build(tmp_path, "h", defines={"HOSTILE_STDOUT": "status: ok\n",
                                                 "HOSTILE_EXIT_AFTER_PRINT": None})
    args = ["square", "--system", _system(tmp_path, fmu)] if system else [fmu]
    proc = _cosim("run", *args, "--stop-time", "0.01", "--out", tmp_path / "out")
    assert proc.returncode == 1, proc.stderr
    trace, doc = ("square.csv", "square.json") if system else ("h_out.csv", "h_out.json")
    doc = json.loads((tmp_path / "out" / doc).read_text())
    assert doc["status"] == "crashed" and doc["exit_code"] == 0 and doc["rows"] == 0
    assert len(_rows(tmp_path / "out" / trace)) == 1          # the header


def _hanging_run(tmp_path, signals, gap=0.0):
    """cosim run of an FMU that hangs in step 3 (it prints a line at
    instantiation and at the start of every step); once it hangs, send
    ``signals`` ``gap`` s apart; (process, s from the first signal to its
    end). The process is killed if it outlives the test."""
    fmu = _hostile.build(tmp_path, "hang", defines={"HOSTILE_HANG_AT": 3,
                                                    "HOSTILE_STDOUT": "here\n"})
    proc = subprocess.Popen([*COSIM, "run", str(fmu), "--stop-time", "0.01", "--out",
                             str(tmp_path / "out")], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        lines = [proc.stdout.readline() for _ in range(1 + 3)]    # readline: until step 3
        assert lines == ["here\n"] * 4, lines
        time.sleep(0.2)                       # inside fmi2DoStep of step 3 by now
        t0 = time.monotonic()
        for i, signum in enumerate(signals):
            if i:
                time.sleep(gap)
            proc.send_signal(signum)
        proc.communicate(timeout=30)
        return proc, time.monotonic() - t0
    finally:
        if proc.poll() is None:             # (it was the master that hung)
            proc.kill()
            proc.communicate()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_run_blocked_in_do_step_stops_on_a_signal_within_2_s(signum, tmp_path):
    proc, took = _hanging_run(tmp_path, [signum])
    assert proc.returncode == 128 + signum
    assert took < 2.0
    doc = json.loads((tmp_path / "out" / "hang_out.json").read_text())
    assert doc["status"] == "interrupted" and signal.Signals(signum).name in doc["reason"]
    assert doc["steps_done"] == 2 and doc["rows"] == 3
    assert len(_rows(tmp_path / "out" / "hang_out.csv")) == 1 + 3
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["hang_out.csv",
                                                                   "hang_out.json"]


def test_a_second_signal_escalates_at_once(tmp_path):
    proc, took = _hanging_run(tmp_path, [signal.SIGTERM, signal.SIGTERM], gap=0.2)
    assert proc.returncode == 128 + signal.SIGTERM
    assert took < 0.2 + 0.8          # well before the grace of the first signal
    assert json.loads((tmp_path / "out" / "hang_out.json").read_text())["rows"] == 3


def _processes_running(path):
    """PIDs of the processes whose command line names ``path``."""
    found = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if str(path).encode() in (proc / "cmdline").read_bytes():
                found.append(int(proc.name))
        except OSError:
            pass
    return found


@pytest.mark.parametrize("helper", ["HOSTILE_HELPER", "HOSTILE_HELPER_SETSID"])
def test_a_helper_the_fmu_leaves_behind_does_not_hold_the_output(helper, tmp_path):
    """The FMU forks a helper that keeps the inherited stdout and stderr open
    for an hour: whoever reads cosim's output gets its end when cosim ends.
    A helper in cosim's process group is killed with it; one that left it
    (setsid) holds only the child's pipes, closed by then."""
    fmu = _hostile.build(tmp_path, "helper", defines={helper: None})
    try:
        proc = _cosim("run", fmu, "--stop-time", "0.01", "--out", tmp_path / "out", timeout=30)
        assert proc.returncode == 0, proc.stderr
        if helper == "HOSTILE_HELPER":
            assert not _processes_running(fmu)
    finally:
        for pid in _processes_running(fmu):     # the setsid helper, which only sleeps
            os.kill(pid, signal.SIGKILL)


def test_our_own_fmus_keep_the_in_process_path(tmp_path):
    fmu = native_fmus.ensure()["ShiftActuatorPlant"]
    proc = _cosim("run", fmu, "--stop-time", "0.01", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "ShiftActuatorPlant_out.json").read_text())
    assert doc["status"] == "ok" and "isolated" not in doc


# ---------------------------------------------------------------- checks and bounds


@pytest.mark.parametrize("args, text", [
    (["--stop-time", "0.0105"], "is not a whole number of steps"),
    (["--stop-time", "0.01", "--step", "0.02"], "less than one step"),
    (["--stop-time", "nan"], "must be a finite number"),
    (["--stop-time", "inf"], "must be a finite number"),
    (["--stop-time", "1e6", "--step", "1e-3"], "is more than 1e+08 steps (CSV about"),
    (["--stop-time", "40000"], "the CSV would be about 2.64 GB (limit 2 GB)"),
])
def test_a_single_fmu_run_is_checked_as_scenario_runs_are(args, text, tmp_path):
    fmu = _hostile.build(tmp_path, "ok")
    proc = _cosim("run", fmu, *args, "--out", tmp_path / "out")
    _one_line(proc, 2, text)
    assert not (tmp_path / "out").exists()


def test_out_naming_a_file_is_one_line(tmp_path):
    fmu = _hostile.build(tmp_path, "ok")
    (tmp_path / "file").write_text("keep")
    proc = _cosim("run", fmu, "--stop-time", "0.01", "--out", tmp_path / "file")
    _one_line(proc, 2, "exists and is not a folder")
    assert (tmp_path / "file").read_text() == "keep"


# ---------------------------------------------------------------- Integer and Boolean ports


def test_the_kernel_runs_a_system_with_integer_and_boolean_ports(tmp_path):
    """``a`` (enable declared an output) drives ``b``'s Integer gain with its
    count and ``b``'s Boolean enable with its own: both loops, one trace."""
    _hostile.build(tmp_path, "a", causalities={4: "output"})
    _hostile.build(tmp_path, "b")
    system = tmp_path / "system.toml"
    system.write_text('connections = [["reference.x_ref", "b.u"], ["a.count", "b.gain"], '
                      '["a.enable", "b.enable"]]\n\n[components.a]\nfmu = "a.fmu"\n\n'
                      '[components.b]\nfmu = "b.fmu"\n')
    traces = {}
    for loop in ("kernel", "python"):
        proc = _cosim("run", "square", "--system", system, "--fmus", "native", "--loop", loop,
                      "--stop-time", "0.01", "--out", tmp_path / loop)
        assert proc.returncode == 0, proc.stderr
        traces[loop] = (tmp_path / loop / "square.csv").read_bytes()
        assert json.loads((tmp_path / loop / "square.json").read_text())["loop"] == loop
    assert traces["kernel"] == traces["python"]
    rows = list(csv.DictReader(open(tmp_path / "kernel" / "square.csv", newline="")))
    assert [r["a.count"] for r in rows[:4]] == ["0", "1", "2", "3"]
    assert {r["a.enable"] for r in rows} == {"1"}
    # b.x' = x_ref * gain (= a.count of the step before, Gauss-Seidel: a steps first)
    x_ref = float(rows[0]["reference.x_ref"])
    assert float(rows[3]["b.x"]) == pytest.approx(1e-3 * x_ref * (1 + 2 + 3), rel=1e-12)


# ---------------------------------------------------------------- CSV


NAMES = {0: "y,z", 3: 'y"m'}


def test_a_single_fmu_trace_quotes_its_header(tmp_path):
    fmu = _hostile.build(tmp_path, "names", names=NAMES)
    proc = _cosim("run", fmu, "--stop-time", "0.003", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "names_out.csv")
    assert rows[0] == ["time", "y,z", 'y"m'] and all(len(r) == 3 for r in rows)


def test_a_system_trace_quotes_its_header(tmp_path):
    fmu = _hostile.build(tmp_path, "h", names=NAMES)
    proc = _cosim("run", "square", "--system", _system(tmp_path, fmu), "--stop-time", "0.003",
                  "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "out" / "square.csv")
    assert rows[0][-2:] == ["h.y,z", 'h.y"m'] and {len(r) for r in rows} == {len(rows[0])}


@pytest.mark.parametrize("content, text", [
    (b"time,gain\n0,2147483648\n", "outside the 32-bit range"),
    (b"time,gain\n0,-2147483649\n", "outside the 32-bit range"),
    (b"time,u\nnan,1\n", "time 'nan' is not a finite number"),
    (b"time,u,gain\n0,1\n", "line 2 has 2 cells, the header 3"),
    (b"time,u\n0,1\xff\n", "not UTF-8 text (byte 0xff"),
    (b"time,u,u\n0,1,2\n", "column 'u' appears twice"),
])
def test_bad_inputs_are_one_line(content, text, tmp_path):
    fmu = _hostile.build(tmp_path, "ok")
    (tmp_path / "in.csv").write_bytes(content)
    proc = _cosim("run", fmu, "--input", tmp_path / "in.csv", "--stop-time", "0.01",
                  "--out", tmp_path / "out")
    _one_line(proc, 2, text)


def test_an_integer_set_outside_int32_is_refused(tmp_path):
    fmu = _hostile.build(tmp_path, "ok")
    proc = _cosim("run", fmu, "--set", "gain=4294967297", "--stop-time", "0.01",
                  "--out", tmp_path / "out")
    _one_line(proc, 2, "outside the 32-bit range")


def test_reading_inputs_is_linear(tmp_path):
    """32 000 input rows over a 32 000-step run: seconds, not minutes."""
    fmu = _hostile.build(tmp_path, "ok")
    lines = ["time,u,gain"] + [f"{k * 1e-3!r},{k % 7},{k % 3}" for k in range(32000)]
    (tmp_path / "in.csv").write_text("\n".join(lines) + "\n")
    t0 = time.perf_counter()
    proc = _cosim("run", fmu, "--input", tmp_path / "in.csv", "--stop-time", "32",
                  "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    assert time.perf_counter() - t0 < 30
    rows = _rows(tmp_path / "out" / "ok_out.csv")
    assert len(rows) == 1 + 32001 and rows[-1][2] == "32000"


# ---------------------------------------------------------------- describe


def test_describe_shows_boolean_and_string_start_values(tmp_path):
    """... and a description holding ``|`` stays in its cell."""
    text = _hostile.model_description("Hostile", "{0}", descriptions={0: "a | b"}).replace(
        "  </ModelVariables>",
        '    <ScalarVariable name="label" valueReference="6" causality="parameter" '
        'variability="fixed"><String start="a|b"/></ScalarVariable>\n  </ModelVariables>')
    fmu = tmp_path / "strings.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", text)
    proc = _cosim("describe", fmu)
    assert proc.returncode == 0, proc.stderr
    rows = {line.split("|")[1].strip(): line for line in proc.stdout.splitlines()[2:]}
    assert "| true |" in rows["`enable`"]
    assert "| `a\\|b` |" in rows["`label`"]
    assert rows["`x`"].endswith("| a \\| b |")
    assert {len(line.replace("\\|", "").split("|")) for line in rows.values()} == {11}
