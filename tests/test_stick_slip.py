"""Stick-slip friction (LuGre, shiftact.loads.lugre; docs/model.md, "Stick-slip
friction") on the fork and the motor: the breakaway force of a slow force ramp
against Coulomb plus stiction, the creep under a held force below it (against the
regularised law it replaces, which creeps), and the scorecard's de-energised hold
of every `-real` preset under its 50 N disengaging force. The solve_ivp reference
of the law is the "stick-slip" case of tests/test_real_loads.py."""

import numpy as np
import pytest

from cosim.analysis import comparison
from cosim.analysis.runs import run_scenario
from cosim.setup import scenario as scenario_mod
from cosim.setup.actuator import Actuator
from cosim.setup.registry import registry
from cosim.studies import scorecard
from shiftact.plant import REAL_LOADS, ActuatorPlant

H = 1e-3
NEUTRAL = 0.5 * (0.0164 + 0.0466)     # away from every window, detent and stop
FORK = {"F_c": 20.0, "F_s": REAL_LOADS["F_s"], "x_pre": REAL_LOADS["x_pre"], "x0": NEUTRAL}
# the motor's friction alone (no fork friction): it sticks the screw, the screw the fork
MOTOR = {"F_c": 0.0, "T_c": 4.1e-3, "x_pre": REAL_LOADS["x_pre"], "x0": NEUTRAL}
SLIDING = 5.0   # gross sliding: the fork moved this many pre-sliding displacements x_pre


def breakaway(params, rate, seconds=25.0):
    """F_dist of a slow ramp (rate N/s, the bridge off) when the fork has moved
    SLIDING x_pre, beyond the bristles' deflection: gross sliding."""
    plant = ActuatorPlant(params)
    for k in range(1, int(seconds / H) + 1):
        plant.step(0.0, rate * k * H, H)
        if abs(plant.x - NEUTRAL) > SLIDING * REAL_LOADS["x_pre"]:
            return rate * k * H
    return None


def test_breakaway_is_coulomb_plus_stiction_on_the_fork():
    assert breakaway(FORK, 2.0) == pytest.approx(FORK["F_c"] + FORK["F_s"], rel=0.05)
    # the regularised law it replaces slides at any force
    assert breakaway(dict(FORK, x_pre=0.0), 2.0) < 0.2 * (FORK["F_c"] + FORK["F_s"])


def test_breakaway_of_the_motor_friction_through_the_screw():
    """Pure Coulomb (no Stribeck peak) on the drive's 67 kg equivalent mass: sliding
    sets in gradually, so the ramp is slower (0.5 N/s: +1.5 %; at 2 N/s, +5 %)."""
    plant = ActuatorPlant(MOTOR)
    # forward screw form: the fork force F turns into F h/(2 pi eta) on the motor shaft
    expected = MOTOR["T_c"] * plant.params["eta"] / plant.lead
    assert breakaway(MOTOR, 0.5) == pytest.approx(expected, rel=0.05)
    assert breakaway(dict(MOTOR, x_pre=0.0), 0.5) < 0.2 * expected


@pytest.mark.parametrize("params", [FORK, MOTOR], ids=["fork", "motor"])
def test_no_creep_below_breakaway(params):
    """90 % of the breakaway force, held for 2 s: the fork stops within the pre-sliding
    displacement range (SLIDING x_pre: no gross sliding) and then moves slower than 1 um/s;
    the tanh law creeps far faster."""
    force = 0.9 * breakaway(params, 0.5 if params is MOTOR else 2.0)

    def hold(p):
        plant = ActuatorPlant(p)
        v = []
        for k in range(2000):
            plant.step(0.0, force * min(1.0, k / 100), H)
            v.append(plant.outputs()["v"])
        return np.array(v), plant.x - NEUTRAL

    v, moved = hold(params)
    assert np.abs(v[1000:]).max() < 1e-6
    assert 0.0 < moved < SLIDING * params["x_pre"]
    v_tanh, _ = hold(dict(params, x_pre=0.0))
    assert np.abs(v_tanh[1000:]).min() > 1e-5


REAL_PRESETS = tuple(n for n in registry().presets if n.endswith("-tuned-real"))
# the paper plant and the plant the -real set was tuned on (its presets' `plant`)
REAL_PLANT = registry().presets[registry().default_controller() + "-tuned-real"].plant
ACTUATORS = [(p, s) for p in ("paper", REAL_PLANT) for s in ("ideal", "position")]
# The known exceptions, strict: with exact state (not the position sensing it was tuned
# with) the cascade's gate switches the bridge off with the nut inside its 0.2 mm band and
# the fork up to half the backlash further, so the fork rests 0.23 mm (catalogue) and
# 0.35 mm (paper plant) from the gear, held there, the gear in; on its own actuator the PID
# rests 0.202 mm away: its gate's 0.146 mm offset plus 0.056 mm of drift under the push
# (the drift, deenergised_motion, stays under 0.2 mm for every case: issue 32's limit)
FAR = {("paper", "ideal"): {"cascade-tuned-real"}, (REAL_PLANT, "ideal"): {"cascade-tuned-real"},
       (REAL_PLANT, "position"): {"pid-tuned-real"}}


@pytest.mark.native
@pytest.mark.parametrize("plant, sensing", ACTUATORS)
def test_deenergised_hold_keeps_the_gear_in_with_every_real_preset(plant, sensing, fmu_paths):
    """The scorecard's de-energised hold (bridge off once the gear is in, 50 N towards
    neutral one second into the first hold, 4 s long): the gear stays in, the fork
    comes to rest under the force less than 0.2 mm from the gear and stays there;
    with the regularised friction the same force walks it ~5 mm out (issue 32).
    The scorecard's peak |e| also counts the offset the controller left before the
    force (up to hold_band plus half the backlash; docs/model.md)."""
    assert len(REAL_PRESETS) == 4   # the four tuned laws
    far = set()
    scen, t_force = scorecard.disengage_step(scenario_mod.load("bench"), 16.0)
    cases = [(n, n, {"hold_off": 1.0}) for n in REAL_PRESETS]
    runs = comparison.run_cases(scen, cases, actuator=Actuator(loads="real", plant=plant,
                                                               sensing=sensing),
                                flavour="native", log=False)
    for r in runs:
        assert r.status == "ok", r.status
        got = scorecard.deenergised_metrics(r, t_force)
        t, x = r.col("time"), r.col("plant.x_fork")
        e = x - r.col("reference.x_ref")
        under = (t >= t_force - 1e-9) & (t < scen.stop_time - 1e-9)
        assert got["deenergised_gear_in"] == 1.0, r.label
        # the force pushes the fork to where detent and friction hold it, less than
        # 0.2 mm from the gear, and there it sticks: over the last 3 s no creep (< 1 um/s)
        held = under & (t >= t_force + 1.0)
        if np.abs(e[held]).max() >= 0.2e-3:
            far.add(r.label)
        # issue 32's drift limit on the plant the set was tuned for (on the paper plant a
        # fork left past the gear moves back towards it by up to 0.37 mm, and stays close)
        assert plant != REAL_PLANT or got["deenergised_motion"] < 0.2e-3, r.label
        assert np.ptp(x[held]) < 3 * 1e-6, r.label
    assert far == FAR.get((plant, sensing), set()), (plant, sensing, far)


@pytest.mark.native
def test_deenergised_motion_leaves_out_the_offset_the_gate_switched_off_at():
    """A weak proportional law (Kp 80 /m, no integral to speak of) stops short
    of gear 2, on the neutral side; with hold_band 1 mm and hold_settle 0.3 s the
    gate switches the bridge off there (at 5.71 s), ~0.9 mm from the gear. There detent and
    stick-slip friction hold the fork against the 50 N push: it gives a few
    hundredths of a millimetre (compliance and pre-sliding, within 0.1 s) and
    sticks. The drift (peak |e|) reports the offset, the motion does not; the
    motion is numpy's on the kept fork position, and the streamed summary of the
    Python loop's run has the kernel run's motion bit for bit."""
    scen, t_force = scorecard.disengage_step(scenario_mod.load("bench"), 16.0)
    weak = {"hold_off": 1.0, "hold_band": 1e-3, "hold_settle": 0.3, "Kp": 80.0, "Ti": 1e3,
            "Td": 0.02}
    actuator = Actuator(loads="real", plant="catalogue")
    (r,) = comparison.run_cases(scen, [("weak", "pid-tuned-real", weak)], actuator=actuator,
                                flavour="native", log=False)
    assert r.status == "ok", r.status
    t, x = r.col("time"), r.col("plant.x_fork")
    u, e = r.col("controller.u"), x - r.col("reference.x_ref")
    k = int(np.flatnonzero(t >= t_force - 1e-9)[0])
    assert (u[(t > t_force - 0.2) & (t < scen.stop_time)] == 0.0).all()   # off before
    assert e[k] < -0.5e-3                         # short of the gear, towards neutral
    got = scorecard.deenergised_metrics(r, t_force)
    under = (t >= t_force - 1e-9) & (t < scen.stop_time - 1e-9)
    assert got["deenergised_motion"] == np.max(np.abs(x[under] - x[k]))
    assert got["deenergised_drift"] > 0.5e-3 and got["deenergised_gear_in"] == 1.0
    assert got["deenergised_motion"] < 0.05e-3 < 0.1 * got["deenergised_drift"]
    assert np.ptp(x[under & (t >= t_force + 0.1)]) < 1e-6   # then it sticks
    _, frame, summary, _ = run_scenario(scen, controller="pid-tuned-real", keep=False,
                                        overrides={"controller": weak}, flavour="native",
                                        actuator=actuator, loop="python")
    assert frame is None
    assert [h["motion"] for h in summary["hold"]] == [h["motion"] for h in r.metrics["hold"]]
