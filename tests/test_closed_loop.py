"""The co-simulated closed loop: the master's wiring and orders against a
direct loop over the same cores, and the Core issue's acceptance criteria."""

import numpy as np
import pytest

from cosim.analysis.oracle import closed_loop
from cosim.analysis.runs import run_scenario
from cosim.setup import scenario as scenario_mod
from shiftact.ftac import FTACLaw
from shiftact.plant import ActuatorPlant


def direct_loop(scen, stop, delay):
    """Plant and law stepped in plain Python (the oracle); ``delay`` applies u_{k-1} (Jacobi)."""
    plant = ActuatorPlant(scen.parameters.get("plant"))
    law = FTACLaw()
    xs, us = [], []

    def record(t, out):
        xs.append(out["x"])
        us.append(law.out["u"])

    closed_loop(scen, plant, law, round(stop / scen.step), scen.step, record, delay=delay)
    return np.array(xs), np.array(us)


@pytest.mark.parametrize("algorithm,delay", [("gauss-seidel", 0), ("jacobi", 1)])
def test_cosimulation_equals_direct_loop(fmu_paths, algorithm, delay):
    scen = scenario_mod.load("square")
    stop = 6.5
    res, frame, _, _ = run_scenario(scen, stop_time=stop, algorithm=algorithm)
    assert res.status == "ok"
    xs, us = direct_loop(scen, stop, delay)
    # bit-identical: doubles pass through FMI unchanged and the cores are the same code
    np.testing.assert_array_equal(frame["plant.x"].to_numpy(), xs)
    np.testing.assert_array_equal(frame["controller.u"].to_numpy(), us)


def test_gauss_seidel_and_jacobi_differ_by_the_sampling_delay(fmu_paths):
    scen = scenario_mod.load("bench")
    gs = run_scenario(scen, stop_time=5.5)[1]["plant.x"].to_numpy()
    ja = run_scenario(scen, stop_time=5.5, algorithm="jacobi")[1]["plant.x"].to_numpy()
    assert np.max(np.abs(gs - ja)) > 1e-6      # one step of delay is visible in a shift
    assert abs(gs[-1] - ja[-1]) < 1e-4         # and both still reach gear 2


@pytest.fixture(scope="module")
def bench(fmu_paths):
    res, frame, summary, _ = run_scenario("bench")
    assert res.status == "ok"
    return frame, summary


def test_bench_reaches_every_gear_within_half_a_second(bench):
    frame, summary = bench
    steps = summary["steps"]
    assert [round(s["to"], 4) for s in steps] == [0.0466, 0.0164, 0.0466, 0.0164]
    for s in steps:
        assert s["max_error_after_0.5s"] < 1e-4
        assert s["settling_time"] < 0.5


def test_bench_holds_without_chatter(bench):
    _, summary = bench
    assert len(summary["hold"]) == 4
    for h in summary["hold"]:
        assert h["at_limit_share"] < 0.01
        assert h["u_std"] < 0.05


def test_paper_gains_chatter_at_1ms(fmu_paths):
    """The paper's set, sampled at 1 ms, saturates the duty while holding a gear
    (why the shipped defaults lower k2, k3: docs/deviations.md)."""
    _, _, summary, _ = run_scenario("bench", controller="ftac-paper", stop_time=8.0)
    assert summary["hold"][0]["at_limit_share"] > 0.5
