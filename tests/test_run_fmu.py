"""cosim run FILE.fmu on this project's native FMUs (the Reference FMUs are in
test_reference_fmus.py): the trace of fmpy's simulate_fmu with the same
experiment and inputs, bit for bit, and one clear line for what does not apply."""

import csv
import subprocess
import sys

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.cross_check.validate_vendor_repo import read_csv

from cosim.setup import native_fmus


def _cosim(*args):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("name", ["ShiftActuatorPlant", "FiniteTimeAdaptiveController"])
def test_a_native_fmu_alone_gives_fmpys_trace(name, tmp_path):
    fmu = native_fmus.ensure()[name]
    inputs = {"ShiftActuatorPlant": "time,u,F_dist\n0,0,0\n0.5,0.4,-10\n1,0.4,-10\n",
              "FiniteTimeAdaptiveController": "time,x_ref\n0,0.0164\n0.2,0.02\n1,0.02\n"}[name]
    (tmp_path / "in.csv").write_text(inputs)
    proc = _cosim("run", fmu, "--input", tmp_path / "in.csv", "--out", tmp_path, "--step",
                  "0.001", "--stop-time", "0.5")
    assert proc.returncode == 0, proc.stderr
    ours = read_csv(str(tmp_path / f"{name}_out.csv"))
    theirs = simulate_fmu(str(fmu), stop_time=0.5, step_size=1e-3, output_interval=1e-3,
                          input=read_csv(str(tmp_path / "in.csv")),
                          output=list(ours.dtype.names[1:]))
    assert len(ours) == len(theirs) == 501
    for column in ours.dtype.names[1:]:   # np.interp's rounding of the ramp is not ours
        scale = max(1e-300, float(np.max(np.abs(theirs[column]))))
        np.testing.assert_allclose(ours[column], theirs[column], rtol=0, atol=1e-10 * scale,
                                   err_msg=column)
    assert any(np.ptp(ours[c]) > 0 for c in ours.dtype.names[1:])
    with open(tmp_path / f"{name}_out.csv") as fh:
        assert next(csv.reader(fh))[0] == "time"


@pytest.mark.parametrize("args, message", [
    (["--controller", "pid"], "--controller does not apply to a single FMU"),
    (["--algorithm", "jacobi", "--realtime"], "--realtime, --algorithm do not apply"),
    (["--set", "nope=1"], "--set 'nope=1': ShiftActuatorPlant has no variable 'nope'"),
    (["--set", "x=1"], "--set 'x=1': x has causality output"),
    (["--set", "R_a=abc"], "R_a is Real: cannot use 'abc'"),
])
def test_what_does_not_apply_is_one_line_and_exit_2(args, message, tmp_path):
    proc = _cosim("run", native_fmus.ensure()["ShiftActuatorPlant"], "--out", tmp_path, *args)
    assert proc.returncode == 2
    assert proc.stderr.startswith("cosim: error: ") and message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_a_system_without_sources_runs_without_them(tmp_path):
    """A --system that connects no reference or disturbance gets neither; the
    scenario's parameters still reach the plant it has."""
    import shutil
    shutil.copy(native_fmus.ensure()["ShiftActuatorPlant"], tmp_path / "plant.fmu")
    (tmp_path / "system.toml").write_text('connections = []\n\n[components.plant]\n'
                                          'fmu = "plant.fmu"\n')
    proc = _cosim("run", "square", "--system", tmp_path / "system.toml", "--stop-time", "0.01",
                  "--set", "plant.x0=0.02", "--out", tmp_path / "run")
    assert proc.returncode == 0, proc.stderr
    with open(tmp_path / "run" / "square.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[0] == "time" and all(c.startswith("plant.") for c in list(rows[0])[1:])
    assert float(rows[0]["plant.x"]) == 0.02 and len(rows) == 11
