"""`--plant catalogue`: the catalogue motor, bridge and screw as a parameter layer
(docs/model.md, "Catalogue plant"), the issue's requirements on it (no-load current
under 15 % of stall, L_a/R_a under 2 ms, one motor constant) and the paper plant
staying the default that adds nothing."""

import json
import math

import pytest
from scipy.optimize import brentq

from cosim.cli import main
from cosim.setup.actuator import Actuator
from shiftact.plant import CATALOGUE, CATALOGUE_LOADS, INTERFACE, REAL_LOADS, ActuatorPlant

FREE = {"F_c": 0.0, "c_v": 0.0, "F_sync": 0.0, "x0": 0.03, "x_min": -1.0, "x_max": 1.0}


def no_load_current(params, seconds=0.5):
    """Armature current at full duty with nothing on the fork, after ``seconds``."""
    plant = ActuatorPlant(dict(params, **FREE))
    for _ in range(round(seconds / 1e-3)):
        plant.step(1.0, 0.0, 1e-3)
    return plant.outputs()


def test_paper_is_the_default_and_adds_nothing():
    a = Actuator()
    assert a.plant == "paper" and a.ideal and a.layer({"plant", "controller"}) == {}
    assert "plant" not in Actuator(loads="real").record()   # paper records stay as they were
    assert a.suffix() == "" and Actuator(plant="catalogue").suffix() == "-ideal-ideal-catalogue"


SYSTEM = {"plant": "ShiftActuatorPlant", "estimator": "StateEstimator",
          "controller": "FiniteTimeAdaptiveController", "reference": "ReferenceSource"}


def test_catalogue_layer_under_real_loads_and_sensors():
    layer = Actuator("position", "real", plant="catalogue").layer(SYSTEM)
    want = {**CATALOGUE, **REAL_LOADS, **CATALOGUE_LOADS}
    assert {k: layer["plant"][k] for k in want} == want
    assert set(CATALOGUE) <= set(INTERFACE.defaults())
    # the model-based law and the estimator are designed on the motor they drive
    for inst in ("controller", "estimator"):
        assert all(layer[inst][k] == CATALOGUE[k] for k in ("R_a", "L_a", "K_t", "K_e", "J_equ"))
    assert layer["estimator"]["method"] == 0.0 and "reference" not in layer
    pid = Actuator(plant="catalogue").layer({"plant": "ShiftActuatorPlant",
                                             "controller": "PIDController"})
    assert pid == {"plant": CATALOGUE}                      # no nominal model to set


def test_one_motor_constant():
    assert CATALOGUE["K_t"] == CATALOGUE["K_e"]


def test_catalogue_no_load_current_and_electrical_time_constant():
    p = INTERFACE.parameters(CATALOGUE)
    assert p["L_a"] / p["R_a"] < 2e-3
    out = no_load_current(CATALOGUE)
    stall = p["V_bat"] / p["R_a"]
    assert out["i"] < 0.15 * stall
    # independently: the steady state of V_bat - R_bat i = R i + V_drop tanh(i/i_drop) + K w,
    # K i = B w + T_c tanh(v/v_eps), solved for w by root finding (R at the winding's
    # temperature, which the 0.06 W copper loss barely raises)
    K, lead = p["K_t"], p["h"] / (2 * math.pi)
    R = p["R_a"] * (1 + p["alpha_R"] * (out["T_winding"] - p["T_ref"]))

    def residual(w):
        i = (p["B_equ"] * w + p["T_c"] * math.tanh(lead * w / p["v_eps"])) / K
        return (p["V_bat"] - p["R_bat"] * i - R * i - p["V_drop"] * math.tanh(i / p["i_drop"])
                - K * w)

    w = brentq(residual, 1.0, p["V_bat"] / K)
    assert out["omega"] == pytest.approx(w, rel=1e-6)
    # the paper's Table 1 fails the same check (63 % of stall at no load)
    paper = INTERFACE.parameters()
    assert no_load_current({})["i"] > 0.6 * paper["V_bat"] / paper["R_a"]


def test_run_records_the_catalogue_plant(tmp_path, fmu_paths, capsys):
    out = tmp_path / "run"
    assert main(["run", "bench", "--plant", "catalogue", "--stop-time", "0.05",
                 "--out", str(out)]) == 0
    doc = json.loads((out / "bench.json").read_text())
    assert doc["actuator"] == {"sensing": "ideal", "loads": "ideal", "plant": "catalogue"}
    assert doc["parameters"]["plant"]["L_a"] == CATALOGUE["L_a"]


def test_unknown_plant_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "bench", "--plant", "datasheet"])
    assert exc.value.code == 2
    assert "--plant" in capsys.readouterr().err


@pytest.mark.parametrize("command", [
    ["run", "bench"], ["compare", "bench"], ["report"], ["montecarlo", "bench"],
    ["sweep", "bench", "--grid", "controller.k1=10"], ["tune", "ftac", "bench"],
    ["validate", "bench"], ["export-ssp", "x.ssp"]])
def test_every_scenario_command_takes_the_plant(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main(command + ["--plant", "datasheet"])
    assert exc.value.code == 2
    assert "invalid choice: 'datasheet'" in capsys.readouterr().err


def test_validate_refuses_the_catalogue_plant(fmu_paths, capsys):
    assert main(["validate", "bench", "--plant", "catalogue"]) == 2
    err = capsys.readouterr().err.strip()
    assert "cannot validate" in err and "--plant catalogue" in err and "\n" not in err
