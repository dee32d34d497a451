"""FMI 2.0 compliance of every FMU we build: fmpy's validator, and each declared
capability flag proven by use (FMU state get/set, serialization into a fresh
process, variable communication step sizes)."""

import ctypes
import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from _fmu_harness import Harness, fmu_path
from _tiers import first_fast
from cosim.setup import fmus

NAMES = fmus.available()
HARNESS = Path(__file__).with_name("_fmu_harness.py")


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validator_finds_no_problem(name):
    assert validate_fmu(str(fmu_path(name))) == []


@pytest.mark.parametrize("name", NAMES)
def test_capability_flags_are_declared(name):
    cs = read_model_description(str(fmu_path(name))).coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize


@pytest.mark.parametrize("name", NAMES)
def test_state_restore_reruns_bit_identical(name):
    dut = Harness(name)
    dut.run(5.0)
    at_5 = dut.out_port.get()
    state = dut.get_state()
    first = dut.run(6.0)
    dut.set_state(state)
    assert dut.out_port.get() == at_5
    dut.t = 5.0
    again = dut.run(6.0)
    assert again == first            # exact float equality, every output, every step
    assert dut.raw("fmi2FreeFMUstate", ctypes.byref(state)) == 0
    dut.close()


@pytest.mark.parametrize("name", first_fast(NAMES))
def test_serialized_state_restores_in_a_fresh_process(name, tmp_path):
    dut = Harness(name)
    dut.run(5.0)
    data = dut.serialize(dut.get_state())
    expected = [[t, [repr(v) for v in y]] for t, y in dut.run(6.0)]
    dut.close()
    state_file = tmp_path / "state.bin"
    state_file.write_bytes(data)
    proc = subprocess.run([sys.executable, str(HARNESS), "restore", name, str(state_file), "5", "6",
                           "0.001"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == expected


def _on_grid(trace, grid=0.002):
    """Outputs at the multiples of ``grid`` (the communication points all runs share)."""
    return {round(t / grid): y for t, y in trace if abs(t / grid - round(t / grid)) < 1e-6}


def _deviation(a, b):
    """Largest output difference between two runs, relative to each output's range."""
    keys = sorted(set(a) & set(b))
    worst = 0.0
    for j in range(len(a[keys[0]])):
        scale = max(abs(a[k][j]) for k in keys) or 1.0
        worst = max(worst, max(abs(a[k][j] - b[k][j]) for k in keys) / scale)
    return worst, len(keys)


STEP_PATTERNS = {"1ms": [1e-3] * 300, "0.5ms": [5e-4] * 600, "2ms": [2e-3] * 150,
                 "mixed": [5e-4, 1e-3, 5e-4] * 150}


def _runs(name, params=None, patterns=STEP_PATTERNS):
    runs = {}
    for label, steps in patterns.items():
        dut = Harness(name, params)
        runs[label] = _on_grid(dut.run_steps(steps, hold=0.002))
        dut.close()
    return runs


# Not the estimator: differentiating a position held on a 2 ms grid sees a staircase,
# whose derivative depends on the sampling by nature; tests/test_estimator.py checks
# its step-size consistency on a signal sampled at every communication point instead.
@pytest.mark.parametrize("name", [n for n in NAMES if n not in ("ShiftActuatorPlant",
                                                                 "StateEstimator")])
def test_variable_step_sizes_are_consistent_with_1ms(name):
    """Inputs held on a 2 ms grid, outputs compared at the shared points. A
    sampled law integrates its states (estimates) over each step, so results
    may differ at first order in h, but must converge: halving the step from
    1 ms moves the result at most ~half as far as doubling it (1e-9 floor for
    rounding-level differences), and mixed steps stay within the 2 ms spread."""
    runs = _runs(name)
    dev = {label: _deviation(runs["1ms"], runs[label]) for label in ("0.5ms", "2ms", "mixed")}
    assert all(n == 150 for _, n in dev.values())
    d05, d2, dmix = dev["0.5ms"][0], dev["2ms"][0], dev["mixed"][0]
    assert d2 <= 0.1, dev
    assert d05 <= 0.6 * d2 + 1e-9, dev
    assert dmix <= d2 + 1e-9, dev


# Largest difference between step patterns the plant's integrator may show, per
# output (x, v, a, i, omega, F_fork): well inside its error bounds
# (shiftact.plant.ERROR_BOUNDS) and the 1e-9 m accuracy requirement on x.
PLANT_PATTERN_TOL = (1e-12, 1e-9, 1e-6, 1e-9, 1e-6, 1e-5)


def test_plant_is_step_size_independent():
    """The plant integrates adaptively inside each communication step (steps of
    at most max_substep), so with held inputs every step pattern is the same ODE
    solution within the integrator's accuracy, in absolute terms (the outputs'
    ranges here are tiny: the fork barely leaves stiction)."""
    runs = _runs("ShiftActuatorPlant")
    keys = sorted(runs["1ms"])
    for label in ("0.5ms", "2ms", "mixed"):
        assert set(runs[label]) == set(keys)
        for j, tol in enumerate(PLANT_PATTERN_TOL):
            worst = max(abs(runs["1ms"][k][j] - runs[label][k][j]) for k in keys)
            assert worst <= tol, (label, j, worst)


def test_controller_without_adaptation_is_step_size_independent():
    """With the estimates frozen the law is static: constant inputs give the same
    duty whatever the step pattern, bit for bit."""
    frozen = {f"gamma{j}": 0.0 for j in (1, 2, 3, 4)}
    runs = _runs("FiniteTimeAdaptiveController", frozen)
    assert runs["2ms"] == {k: runs["1ms"][k] for k in runs["2ms"]}
    # mixed ends each 2 ms block with a 0.5 ms step sampled at t0 + 1.5 ms, same inputs
    assert runs["mixed"] == {k: runs["1ms"][k] for k in runs["mixed"]}
