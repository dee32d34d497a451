"""Accuracy of the plant's adaptive Dormand-Prince integrator against an
independent solver: scipy's DOP853 at rtol 1e-12 on the same ODE, restarted at
every 1 ms communication point with the duty held, as the FMU sees it."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shiftact.plant import ActuatorPlant

H = 1e-3
N = 1000            # 1 s
X_NEUTRAL = 0.0315  # m, between the gears: the motion crosses both synchroniser windows


def duty_sequence(seed, noise):
    """0.35 sin(2 pi 1.5 t) plus uniform noise: symmetric (+-0.15) or positive (0..0.15,
    which drives the fork into the upper end stop)."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * H
    w = rng.uniform(-1.0, 1.0, N) if noise == "symmetric" else rng.uniform(0.0, 1.0, N)
    return 0.35 * np.sin(2 * np.pi * 1.5 * t) + 0.15 * w


def reference(params, duty, force):
    plant = ActuatorPlant(params)   # only its ODE right-hand side is used
    y = np.array([plant.i, plant.w, plant.x])
    out = [y]
    for u, F in zip(duty, force, strict=True):
        sol = solve_ivp(lambda t, s, u=u, F=F: plant.derivatives(s[0], s[1], s[2], u, F), (0.0, H),
                        y, method="DOP853", rtol=1e-12, atol=1e-15)
        y = sol.y[:, -1]
        out.append(y)
    return np.array(out)


def integrate(params, duty, force):
    plant = ActuatorPlant(params)
    out = [(plant.i, plant.w, plant.x)]
    for u, F in zip(duty, force, strict=True):
        plant.step(float(u), float(F), H)
        out.append((plant.i, plant.w, plant.x))
    return np.array(out)


CASES = {
    "windows": ({"x0": X_NEUTRAL}, duty_sequence(1, "symmetric"), np.zeros(N)),
    "end stop": ({"x0": X_NEUTRAL}, duty_sequence(2, "positive"), np.zeros(N)),
    # a 150 N push from 0.4 s on, internal steps capped at 0.2 ms
    "disturbance, capped step": ({"x0": X_NEUTRAL, "max_substep": 2e-4},
                                 duty_sequence(3, "symmetric"),
                                 np.where(np.arange(N) * H >= 0.4, 150.0, 0.0)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_matches_tight_reference(case):
    params, duty, force = CASES[case]
    ref = reference(params, duty, force)
    got = integrate(params, duty, force)
    x = ref[:, 2]
    assert x.max() - x.min() > 0.01                       # it really moved
    assert np.max(np.abs(got[:, 2] - x)) <= 1e-9           # fork position, m
    assert np.max(np.abs(got[:, 1] - ref[:, 1])) <= 1e-4   # motor speed, rad/s
    assert np.max(np.abs(got[:, 0] - ref[:, 0])) <= 1e-5   # current, A
    if case == "end stop":
        assert x.max() > params.get("x_max", 0.0486)       # the contact was exercised


def test_restored_state_continues_identically():
    """The proposed internal step is part of the state: save, run, restore, rerun."""
    params, duty, force = CASES["windows"]
    plant = ActuatorPlant(params)
    for u in duty[:300]:
        plant.step(float(u), 0.0, H)
    saved = plant.get_state()
    first = []
    for u in duty[300:400]:
        plant.step(float(u), 0.0, H)
        first.append(plant.get_state())
    other = ActuatorPlant(params)
    other.set_state(saved)
    again = []
    for u in duty[300:400]:
        other.step(float(u), 0.0, H)
        again.append(other.get_state())
    assert again == first
