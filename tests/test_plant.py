"""The plant integrates its ODE accurately inside each communication step.

Reference: scipy's solve_ivp (DOP853, rtol 1e-10) of the same right-hand side,
restarted at every 1 ms step with the duty held, as a master would.
"""

import math
import random

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shiftact.plant import INTERFACE, ActuatorPlant

H = 1e-3
N = 1000
NEUTRAL = 0.5 * (0.0164 + 0.0466)


def duty_sequence(seed=7):
    """1 s of varying duty that sweeps the fork across both synchroniser windows."""
    rng = random.Random(seed)
    return [0.4 * math.cos(2 * math.pi * 1.5 * k * H) + 0.15 * rng.uniform(-1, 1)
            for k in range(N)]


def disturbance(k):
    return 40.0 if k * H >= 0.4 else 0.0


def reference_trace(duty, x0=NEUTRAL):
    ref = ActuatorPlant({"x0": x0})
    y = np.array([0.0, 0.0, x0])
    xs = []
    for k, u in enumerate(duty):
        f = disturbance(k)
        sol = solve_ivp(lambda t, s, u=u, f=f: ref.derivatives(s[0], s[1], s[2], u, f), (0.0, H), y,
                        method="DOP853", rtol=1e-10, atol=1e-13)
        y = sol.y[:, -1]
        xs.append(y[2])
    return np.array(xs)


@pytest.fixture(scope="module")
def reference():
    duty = duty_sequence()
    return duty, reference_trace(duty)


def test_sequence_exercises_the_load_model(reference):
    duty, xs = reference
    p = INTERFACE.defaults()
    g1_window = (p["x_gear1"] + p["sync_end"], p["x_gear1"] + p["sync_start"])
    g2_window = (p["x_gear2"] - p["sync_start"], p["x_gear2"] - p["sync_end"])
    assert np.any((xs > g1_window[0]) & (xs < g1_window[1]))
    assert np.any((xs > g2_window[0]) & (xs < g2_window[1]))


def test_core_matches_solve_ivp(reference):
    duty, xs = reference
    plant = ActuatorPlant({"x0": NEUTRAL})
    got = []
    for k, u in enumerate(duty):
        plant.step(u, disturbance(k), H)
        got.append(plant.x)
    assert np.max(np.abs(np.array(got) - xs)) <= 1e-9


def test_fmu_matches_solve_ivp(reference, fmu_paths):
    from cosim.engine.instance import FmuInstance
    duty, xs = reference
    fi = FmuInstance("plant", fmu_paths["ShiftActuatorPlant"])
    try:
        fi.initialize(0.0, 1.0, {"x0": NEUTRAL})
        inp, out = fi.port(["u", "F_dist"]), fi.port(["x"])
        got = []
        for k, u in enumerate(duty):
            inp.set([u, disturbance(k)])
            fi.do_step(k * H, H)
            got.append(out.get()[0])
    finally:
        fi.close()
    assert np.max(np.abs(np.array(got) - xs)) <= 1e-9


def test_duty_is_clipped():
    a, b = ActuatorPlant(), ActuatorPlant()
    a.step(3.0, 0.0, H)
    b.step(1.0, 0.0, H)
    assert a.get_state() [:3] == b.get_state()[:3]


def test_steady_state_speed_matches_the_linear_model():
    """No load, no friction: v_ss = b/(-a1) per unit duty (notes: ~0.30 m/s at 24 V)."""
    from shiftact.ftac import nominal_model
    p = {"F_c": 0.0, "c_v": 0.0, "F_sync": 0.0, "eta": 1.0, "x0": 0.0, "x_min": -10.0,
         "x_max": 10.0}
    plant = ActuatorPlant(p)
    for _ in range(2000):
        plant.step(1.0, 0.0, H)
    a1, a2, b = nominal_model(plant.params)
    assert plant.outputs()["v"] == pytest.approx(b / -a1, rel=1e-6)
    assert 0.25 < b / -a1 < 0.32


def test_end_stop_holds_the_fork():
    plant = ActuatorPlant({"x0": 0.0466})
    for _ in range(500):
        plant.step(1.0, 0.0, H)
    out = plant.outputs()
    p = plant.params
    # pushed into the stop at full duty: stall, penetration = stall force / k_stop
    assert abs(out["v"]) < 1e-4
    assert p["x_max"] < out["x"] < p["x_max"] + 2e-3
