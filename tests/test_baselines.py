"""The baseline controllers: PID tuning and discrete law against independent
references (numpy polynomials, scipy.signal), its conditional integration on
the bench at high gain (co-simulated FMUs), and the conventional adaptive
controller as exactly the FTAC law with beta = 1."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_sources"))
from cosim.analysis.runs import run_scenario  # noqa: E402
from cosim.setup import scenario as scenario_mod  # noqa: E402
from shiftact import adaptive, ftac, pid, plant  # noqa: E402

H = 1e-3


def test_default_pid_meets_its_crossover_and_phase_margin():
    a1, a2, b = ftac.nominal_model(plant.INTERFACE.defaults())
    p = pid.INTERFACE.defaults()
    kp, ti, td, n = p["Kp"], p["Ti"], p["Td"], p["N"]
    assert ti == pytest.approx(pid.TUNE_TI_WC / (math.sqrt(-a1) / 3.0))
    # open loop from numpy polynomials, half a sample of delay for the hold
    num_c = kp * np.polyadd(np.polymul([ti, 0.0], [td / n, 1.0]),
                            np.polyadd([td / n, 1.0], np.polymul([ti * td, 0.0], [1.0, 0.0])))
    den_c = np.polymul([ti, 0.0], [td / n, 1.0])
    den_p = np.polymul([1.0, 0.0], [1.0, -a2, -a1])
    w = np.logspace(0, 3, 20001)
    s = 1j * w
    L = np.polyval(num_c, s) / np.polyval(den_c, s) * b / np.polyval(den_p, s) * np.exp(-s * H / 2)
    k = np.nonzero(np.diff(np.sign(np.abs(L) - 1.0)))[0]
    assert k.size == 1                              # one gain crossover
    wc = w[k[0]]
    assert wc == pytest.approx(math.sqrt(-a1) / 3.0, rel=1e-3)
    pm = 180.0 + math.degrees(np.angle(L[k[0]]))
    assert pm == pytest.approx(60.0, abs=0.1)


def test_tune_refuses_an_unreachable_phase_margin():
    a1, a2, b = ftac.nominal_model(plant.INTERFACE.defaults())
    with pytest.raises(ValueError, match="phase margin"):
        pid.tune(a1, a2, b, wc=300.0, pm=math.radians(80.0))


def test_discrete_pid_matches_its_transfer_function():
    p = pid.INTERFACE.defaults()
    kp, ti, td, n = p["Kp"], p["Ti"], p["Td"], p["N"]
    law = pid.PIDLaw()
    t = np.arange(400) * H
    y = 1e-3 * np.sin(15.0 * t) + 2e-4 * t        # small: never saturates
    u = np.array([law.step(0.0, yk, H) for yk in y])
    assert np.max(np.abs(u)) < 1.0
    # u = P + I + D: P = kp e, I = forward Euler of kp/Ti e, D = backward Euler
    # of kp Td s/(1 + Td s/N) acting on -y; the first difference is taken as 0
    # (no kick when the controller starts)
    e = -y
    u_p = kp * e
    u_i = signal.lfilter([0.0, kp * H / ti], [1.0, -1.0], e)
    c = td + n * H
    dy = np.concatenate([[0.0], np.diff(y)])
    u_d = signal.lfilter([-kp * td * n / c], [1.0, -td / c], dy)
    assert u == pytest.approx(u_p + u_i + u_d, rel=1e-9, abs=1e-12)


def test_derivative_filter_is_scipys_backward_difference():
    """D alone: Kp Td s / (1 + Td s / N) acting on -x, discretised by scipy's
    backward difference, against the law's D state (x starts at 0: no kick)."""
    p = {"Kp": 300.0, "Td": 0.015, "N": 7.0}
    law = pid.PIDLaw(p)
    t = np.arange(300) * H
    x = 2e-3 * np.sin(40.0 * t) * np.exp(-3.0 * t)
    d = []
    for xk in x:
        law.step(0.0, xk, H)
        d.append(law.d)
    num, den, _ = signal.cont2discrete(([-p["Kp"] * p["Td"], 0.0], [p["Td"] / p["N"], 1.0]), H,
                                       method="backward_diff")
    assert d == pytest.approx(signal.lfilter(num.ravel(), den, x), rel=1e-9, abs=1e-12)


def test_derivative_on_measurement_gives_no_kick_at_a_setpoint_step():
    law = pid.PIDLaw()
    p = law.params
    for _ in range(100):
        law.step(0.02, 0.02, H)                   # at rest on the target
    i0 = law.i
    u = law.step(0.025, 0.02, H)                  # 5 mm step in x_ref, x unchanged
    assert law.d == 0.0
    assert u == p["Kp"] * (0.025 - 0.02) + i0     # proportional step only: no Td N / h spike
    assert p["Kp"] * p["Td"] * p["N"] / (p["Td"] + p["N"] * H) * 0.005 > 1.0   # the kick it
    # would be on the error: more than the whole duty range


IDLE_GATE = [None, 0.0, False]   # shiftact.hold.HoldGate's state before any step


def test_integral_held_outside_the_band_and_while_pushing_into_the_limit():
    law = pid.PIDLaw()
    p = law.params
    band = p["u_max"] / p["Kp"]
    law.step(1.5 * band, 0.0, H)                  # outside the proportional band: held
    assert law.i == 0.0
    law.set_state([0.0, 0.0, 0.0, 0.0, 0.0, IDLE_GATE])
    law.step(0.5 * band, 0.0, H)                  # inside, free: integrates forward Euler
    assert law.i == H * (p["Kp"] / p["Ti"] * (0.5 * band))
    law.set_state([1.8, 0.0, 0.0, 0.0, 0.0, IDLE_GATE])      # an integral beyond the limit
    assert law.step(0.5 * band, 0.0, H) == p["u_max"] and law.i == 1.8   # pushing further: held
    assert law.step(-0.5 * band, 0.0, H) == p["u_max"]                   # pulled back: integrates
    assert law.i == 1.8 + H * (p["Kp"] / p["Ti"] * (-0.5 * band))
    law.set_state([-1.8, 0.0, 0.0, 0.0, 0.0, IDLE_GATE])
    assert law.step(-0.5 * band, 0.0, H) == -p["u_max"] and law.i == -1.8


HIGH_GAIN = {"Kp": 300.0, "Td": 0.015}       # the PD of issue 14, plus the default integral


def bench_run(gains, load=0.0):
    """Summary and trace of the 25 s bench (four 30.2 mm shifts) with the PID FMU,
    under a constant load on the fork from t = 0."""
    scen = scenario_mod.load("bench")
    data = dict(scen.data, disturbance={"type": "step", "time": 0.0, "force": load})
    result, frame, summary, _ = run_scenario(scenario_mod.Scenario(data, scen.source), "pid",
                                             overrides={"controller": gains})
    assert result.status == "ok"
    return summary["steps"], frame


@pytest.mark.slow
def test_high_gain_pid_settles_without_overshoot_and_removes_a_load_offset(fmu_paths):
    """Kp 300/m, Td 15 ms: every bench shift settles in <= 0.18 s with <= 0.5 mm
    overshoot, the integral stays bounded through the saturated shifts (back-
    calculation drove it to about -3 duty here), and under 100 N the integral
    removes the offset that the same PD leaves (measured, not assumed)."""
    steps, frame = bench_run(HIGH_GAIN)
    assert len(steps) == 4
    assert max(s["settling_time"] for s in steps) <= 0.18
    assert max(s["overshoot"] for s in steps) <= 0.5e-3
    assert np.max(np.abs(frame["controller.u_i"])) < 0.05
    assert np.max(np.abs(frame["controller.u"])) == 1.0     # the shifts do saturate
    loaded, frame = bench_run(HIGH_GAIN, load=100.0)
    assert max(s["settling_time"] for s in loaded) <= 0.18
    assert max(s["overshoot"] for s in loaded) <= 0.5e-3
    assert max(abs(s["steady_state_error"]) for s in loaded) <= 0.1e-3
    assert np.max(np.abs(frame["controller.u_i"])) < 0.15
    pd_only, _ = bench_run(dict(HIGH_GAIN, Ti=1e12), load=100.0)
    assert min(abs(s["steady_state_error"]) for s in pd_only) > 0.2e-3


def test_pid_state_round_trip():
    a, b = pid.PIDLaw(), pid.PIDLaw()
    for k in range(50):
        a.step(0.02, 1e-4 * k, H)
    b.set_state(a.get_state())
    assert [a.step(0.02, 0.006, H) for _ in range(5)] == [b.step(0.02, 0.006, H) for _ in range(5)]


def test_adaptive_is_ftac_with_beta_one():
    names = set(adaptive.INTERFACE.by_name)
    assert names == set(ftac.INTERFACE.by_name) - {"beta", "delta"}
    conv = adaptive.make_law({"k2": 300.0})
    ref = ftac.FTACLaw({"k2": 300.0, "beta": 1.0, "delta": 0.37})  # delta has no effect at p = 1
    rng = np.random.default_rng(1)
    for _ in range(200):
        sample = rng.normal(size=6) * [0.01, 0.01, 1.0, 0.01, 0.05, 2.0] + [0.03, 0, 0, 0.03, 0, 0]
        assert conv.compute(*sample) == ref.compute(*sample)
        conv.adapt(H)
        ref.adapt(H)
        assert conv.theta == ref.theta
    with pytest.raises(KeyError, match="beta"):
        adaptive.make_law({"beta": 0.9})
    assert "beta" not in adaptive.PAPER_GAINS and adaptive.PAPER_GAINS["k2"] == 2000.0
