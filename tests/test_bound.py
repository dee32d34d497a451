"""The time-optimal bound (cosim.analysis.bound): the bisection finds the
latest feasible reversal (a scan of every reversal step agrees), the plant FMU
driven by the same duty sequence follows the same path, and no controller
settles a shift faster than it."""

import math

import pytest

from _fmu_harness import Harness
from cosim.analysis import bound, comparison
from cosim.setup import scenario as scenario_mod
from shiftact.plant import REAL_LOADS

G1, G2 = 0.0164, 0.0466


def test_bisection_is_the_latest_feasible_reversal_of_a_full_scan():
    b = bound.shift_bound({}, G1, G2)
    k = round(b["reverse_at"] / 1e-3)
    judged = {n: bound.judge(bound.simulate({}, G1, G2, n), G1, G2)
              for n in range(0, k + 15)}
    feasible = [n for n, (far, _) in judged.items() if far <= 1.0]
    assert max(feasible) == k and all(judged[n][0] > 1.0 for n in range(k + 1, k + 15))
    # of every feasible reversal, the latest settles first (farthest point grows with k)
    settle = {n: s for n, (far, s) in judged.items() if far <= 1.0 and not math.isnan(s)}
    assert min(settle.values()) == b["settling_time"] == settle[k]
    fars = [judged[n][0] for n in range(k + 15)]
    assert fars == sorted(fars)
    assert 0.05 < b["settling_time"] < 0.2 and b["farthest"] <= 1.0


def test_down_shift_and_real_loads():
    up, down = bound.shift_bound({}, G1, G2), bound.shift_bound({}, G2, G1)
    assert down["settling_time"] == pytest.approx(up["settling_time"], abs=2e-3)
    real = bound.shift_bound(dict(REAL_LOADS), G1, G2)
    # the blocker and the current limit cost time
    assert real["settling_time"] > up["settling_time"]


def test_the_plant_fmu_follows_the_reference_models_bound_trajectory(fmu_paths):
    b = bound.shift_bound({}, G1, G2)
    k = round(b["reverse_at"] / 1e-3)
    xs = bound.simulate({}, G1, G2, k)
    fmu = Harness("ShiftActuatorPlant", {"x0": G1})
    try:
        got = [fmu.get_real(["x_fork"])[0]]
        for n in range(1, len(xs)):
            assert fmu.set_real(["u", "F_dist"], [1.0 if n <= k else -1.0, 0.0]) == 0
            assert fmu.do_step((n - 1) * 1e-3, 1e-3) == 0
            got.append(fmu.get_real(["x_fork"])[0])
    finally:
        fmu.close()
    assert got == xs
    assert bound.judge(got, G1, G2)[1] == b["settling_time"]


@pytest.mark.parametrize("controller", ["ftac-tuned", "adaptive-tuned", "pid-tuned"])
def test_no_controller_settles_faster_than_the_bound(controller, fmu_paths):
    scen = scenario_mod.load("bench")
    (run,) = comparison.run_cases(scen, [(controller, controller, {})], stop_time=15.0, log=False)
    row = comparison.add_bound([run])
    steps = run.metrics["steps"]
    assert len(steps) == 2
    for s, b in zip(steps, run.metrics["bound"]["per_step"], strict=True):
        assert s["settling_time"] >= b["settling_time"] - 1e-12
    assert row[1]["settling_mean"] == pytest.approx(
        sum(b["settling_time"] for b in run.metrics["bound"]["per_step"]) / 2)
    above = comparison.summary_row(run)["settling_above_bound"]
    assert above == pytest.approx(100 * (comparison.summary_row(run)["settling_mean"]
                                         / row[1]["settling_mean"] - 1))
    assert above >= 0.0
