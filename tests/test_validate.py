"""cosim validate: the co-simulation against the monolithic solve_ivp reference."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.analysis import reference
from cosim.analysis.runs import run_scenario
from cosim.commands.validate import validate
from cosim.setup import scenario as scenario_mod

COSIM = str(Path(sys.executable).with_name("cosim"))


def test_bench_shift_matches_the_reference_to_a_nanometre():
    # 5.6 s of the bench scenario: the hold in gear 1 and the first shift at t = 5 s
    stats, result, _ = validate("bench", stop_time=5.6)
    assert result.status == "ok" and result.steps_done == 5600
    assert stats["plant.x"][0] <= 1e-9
    assert stats["plant.x"][0] > 0.0          # two different integrators: never exactly equal
    assert stats["plant.v"][0] <= 1e-6        # 1 um/s on a 0.3 m/s shift
    assert stats["controller.u"][0] <= 1e-5   # duty, per unit
    for name in reference.PLANT_OUTPUTS:
        assert f"plant.{name}" in stats


def test_the_comparison_detects_a_model_mismatch():
    """A 1 % different armature resistance in the reference only is caught."""
    scen = scenario_mod.load("slope")
    result, frame, _, _ = run_scenario(scen, stop_time=0.3)
    plant = dict(result.parameters["plant"], R_a=result.parameters["plant"]["R_a"] * 1.01)
    ref = reference.simulate(scen, plant, result.parameters["controller"], 0.3, 1e-3)
    assert reference.compare(frame, ref)["plant.x"][0] > 1e-8
    same = reference.simulate(scen, result.parameters["plant"],
                              result.parameters["controller"], 0.3, 1e-3)
    assert reference.compare(frame, same)["plant.x"][0] < 1e-11
    assert np.array_equal(frame["time"].to_numpy(), same[:, 0])


@pytest.mark.parametrize("tol,code,verdict", [("1e-9", 0, "PASS"), ("1e-18", 1, "FAIL")])
def test_command_exit_code_follows_the_threshold(tol, code, verdict):
    proc = subprocess.run([COSIM, "validate", "slope", "--stop-time", "0.3", "--tol", tol],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == code, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[-1].startswith("max |dx| = ") and lines[-1].endswith(verdict)
    assert any(line.startswith("plant.omega ") for line in lines)


def test_the_reference_refuses_the_extended_plant():
    with pytest.raises(reference.ReferenceError_, match="idealised plant with exact sensors"):
        reference.simulate(scenario_mod.load("bench"), {"F_s": 10.0}, {}, 0.01, 1e-3)
