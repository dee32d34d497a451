"""The baseline controllers: PID tuning and discrete law against independent
references (numpy polynomials, scipy.signal), and the conventional adaptive
controller as exactly the FTAC law with beta = 1."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_sources"))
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


def test_back_calculation_settles_the_integral_at_its_fixed_point():
    law = pid.PIDLaw()
    p = law.params
    e = 0.02                                      # 20 mm: the duty saturates
    for _ in range(3000):
        u = law.step(e, 0.0, H)
    assert u == p["u_max"]
    # dI/dt = Kp e/Ti + (u_max - Kp e - I)/Tt = 0
    i_star = p["u_max"] - p["Kp"] * e + p["Tt"] * p["Kp"] * e / p["Ti"]
    assert law.i == pytest.approx(i_star, rel=1e-6)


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
