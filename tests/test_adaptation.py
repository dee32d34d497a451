"""What the FTAC's adaptation does (issue 13, item 6), measured on the bench
scenario with exact sensing and the shipped gains: do a1^, a2^, kappa^ move
towards the true values when the plant changes, and what do the adaptive terms
buy (settling, disturbance rejection) against gammas = 0. Figures:
docs/adaptation.md."""

import numpy as np
import pytest

import _position_loop as loop
from shiftact.ftac import FTACLaw, nominal_model
from shiftact.plant import INTERFACE

BASE = INTERFACE.defaults()
PLANTS = {
    "nominal": {},
    "J_equ x0.5": {"J_equ": 0.5 * BASE["J_equ"]},
    "R_a x1.5": {"R_a": 1.5 * BASE["R_a"]},
}
OFF = {f"gamma{j}": 0.0 for j in (1, 2, 3, 4)}
D_ONLY = {f"gamma{j}": 0.0 for j in (1, 2, 3)}
EDGES = [5.0, 10.0, 15.0, 20.0]


def _relative(tr):
    """Relative deviations of a1^, a2^, kappa^ from their priors over the run."""
    law = FTACLaw()
    return np.array([tr["a1_hat"] / law.a1_0 - 1, tr["a2_hat"] / law.a2_0 - 1,
                     tr["kappa_hat"] / law.kappa_0 - 1])


def _truth(change):
    law = FTACLaw()
    a1, a2, b = nominal_model(dict(BASE, **change))
    return np.array([a1 / law.a1_0 - 1, a2 / law.a2_0 - 1, 1 / b / law.kappa_0 - 1])


@pytest.fixture(scope="module")
def bench_runs():
    return {name: loop.run(25.0, change) for name, change in PLANTS.items()}


def test_estimates_do_not_identify_the_plant(bench_runs):
    """They move the same way whatever the change (a1^ up, a2^ down, kappa^ up), also on
    the nominal plant where the prior is the truth; only a1^ goes the right way, by a
    tenth of the change; a2^ and kappa^ go the wrong way for J_equ x0.5."""
    peaks = {}
    for name, tr in bench_runs.items():
        rel = _relative(tr)
        peaks[name] = rel[np.arange(3), np.argmax(np.abs(rel), axis=1)]
        assert np.all(np.abs(rel[:, -1]) < 0.3 * np.abs(peaks[name]))   # leaked back by 25 s
    signs = {name: tuple(np.sign(p)) for name, p in peaks.items()}
    assert set(signs.values()) == {(1.0, -1.0, 1.0)}
    assert np.all(np.abs(peaks["nominal"][[0, 2]]) > 0.05)              # moved off the truth
    truth = _truth(PLANTS["J_equ x0.5"])                                # +0.85, +0.26, -0.46
    assert np.sign(truth[1]) != np.sign(peaks["J_equ x0.5"][1])
    assert np.sign(truth[2]) != np.sign(peaks["J_equ x0.5"][2])
    for name in ("J_equ x0.5", "R_a x1.5"):
        assert 0.0 < peaks[name][0] < 0.5 * _truth(PLANTS[name])[0]


def test_adaptation_shortens_the_shifts_on_a_changed_plant():
    change = {"J_equ": 0.5 * BASE["J_equ"], "R_a": 1.5 * BASE["R_a"]}
    settle = {}
    for label, law in (("on", None), ("off", OFF), ("D only", D_ONLY)):
        steps, _ = loop.summary(loop.run(12.0, change, None, law), EDGES)
        settle[label] = steps[0]["settling_time"]
    assert settle["on"] < settle["off"] - 0.05           # measured 0.180 s vs 0.280 s
    assert settle["D only"] < settle["off"] - 0.05       # D^ alone: 0.184 s


def test_adaptation_rejects_the_disturbance():
    """square scenario, 100 N from t = 6 s: largest error after it, with and without."""
    worst = {}
    for label, law in (("on", None), ("off", OFF), ("D only", D_ONLY)):
        tr = loop.run(9.0, None, None, law, scenario="square")
        m = tr["t"] >= 6.0
        worst[label] = np.max(np.abs(tr["x"][m] - tr["x_ref"][m]))
    assert worst["on"] < worst["off"] / 3                # measured 0.048 mm vs 0.247 mm
    assert worst["D only"] < 1.1 * worst["on"]           # the D^ term does it
