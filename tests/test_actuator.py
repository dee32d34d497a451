"""--sensing, --loads and --estimator: the system and parameter layer they
select, through every command that runs a scenario, the records they leave,
the SSP round trip with the estimator, and the FTAC on the real actuator."""

import json

import numpy as np
import pytest

from cosim.analysis.runs import run_scenario
from cosim.cli import main
from cosim.errors import UsageError
from cosim.setup import scenario as scenario_mod, ssp_export
from cosim.setup.actuator import IDEAL, POSITION_ESTIMATOR, Actuator
from cosim.setup.experiment import prepare
from cosim.setup.system import SYSTEM_DIR as SYSTEMS
from cosim.studies import sampling
from cosim.studies.study import Study
from shiftact.estimator import LEVANT
from shiftact.plant import REAL_LOADS, REAL_SENSORS

# One shift at 0.5 s from rest in gear 1, then 1.5 s holding gear 2 (hold phase
# from 1.5 s: cosim.analysis.metrics.HOLD_DELAY).
SHIFT = """
name = "shift"
stop_time = 2.5
step = 0.001
[reference]
type = "square"
low = 0.0164
high = 0.0466
period = 10.0
first_edge = 0.5
[disturbance]
type = "none"
[parameters.plant]
x0 = 0.0164
"""


@pytest.fixture(scope="module")
def shift(tmp_path_factory):
    path = tmp_path_factory.mktemp("actuator") / "shift.toml"
    path.write_text(SHIFT)
    return scenario_mod.load(path)


def _readers(connections, instance):
    return {src for src, dst in connections if dst.startswith(instance + ".")}


def test_position_sensing_wires_no_controller_input_to_the_plant_state(fmu_paths):
    exp = prepare("bench", actuator=Actuator("position", "real"), fmu_paths=fmu_paths)
    assert set(exp.system.components) == {"estimator", "controller", "plant"}
    reads = _readers(exp.system.connections, "controller")
    assert not any(src.startswith("plant.") for src in reads)
    assert {"estimator.x_hat", "estimator.v_hat", "estimator.a_hat"} <= reads
    assert ("plant.x_meas", "estimator.x_meas") in exp.system.connections
    # the layer: real loads and the bench sensor on the plant, the estimator's setup
    for name, value in dict(REAL_LOADS, **REAL_SENSORS).items():
        assert exp.parameters["plant"][name] == value
    assert exp.parameters["estimator"]["use_current"] == POSITION_ESTIMATOR["use_current"]
    assert exp.parameters["estimator"]["method"] == 0.0


def test_ideal_actuator_is_the_default_system_unchanged(fmu_paths):
    a = prepare("bench", fmu_paths=fmu_paths)
    b = prepare("bench", actuator=IDEAL, fmu_paths=fmu_paths)
    assert a.system.connections == b.system.connections
    assert a.parameters == b.parameters
    assert ("plant.v", "controller.v") in a.system.connections
    real = prepare("bench", actuator=Actuator("ideal", "real"), fmu_paths=fmu_paths)
    assert real.system.connections == a.system.connections
    assert real.parameters["plant"]["backlash"] == REAL_LOADS["backlash"]
    assert real.parameters["plant"]["sensor_noise"] == 0.0


def test_set_wins_over_the_actuator_layer(fmu_paths):
    exp = prepare("bench", overrides={"estimator": {"method": LEVANT}, "plant": {"backlash": 0.0}},
                  actuator=Actuator("position", "real"), fmu_paths=fmu_paths)
    assert exp.parameters["estimator"]["method"] == LEVANT
    assert exp.parameters["plant"]["backlash"] == 0.0
    lev = prepare("bench", actuator=Actuator("position", "ideal", "levant"), fmu_paths=fmu_paths)
    assert lev.parameters["estimator"]["method"] == LEVANT


def test_run_records_the_actuator_and_the_wiring(tmp_path, shift, fmu_paths, capsys):
    rc = main(["run", str(shift.source), "--sensing", "position", "--loads", "real",
               "--estimator", "levant", "--stop-time", "0.2", "--quiet", "--out", str(tmp_path)])
    assert rc == 0
    doc = json.loads((tmp_path / "shift.json").read_text())
    assert doc["actuator"] == {"sensing": "position", "loads": "real", "estimator": "levant"}
    assert ["estimator.v_hat", "controller.v"] in doc["connections"]
    assert doc["parameters"]["estimator"]["method"] == LEVANT
    assert doc["parameters"]["plant"]["J_sync"] == REAL_LOADS["J_sync"]


@pytest.mark.parametrize("args, needle", [
    (["run", "bench", "--estimator", "levant"], "--estimator levant needs --sensing position"),
    (["validate", "bench", "--sensing", "position"], "cannot validate --sensing position"),
    (["validate", "bench", "--loads", "real"],
     "cannot validate --sensing position or --loads real"),
    (["run", "bench", "--sensing", "position", "--system", "cosim/systems/default.toml"],
     "needs a system with an 'estimator'"),
    # the same options on every other command that runs a scenario
    (["compare", "bench", "--estimator", "levant"], "needs --sensing position"),
    (["sweep", "bench", "--grid", "controller.k1=10", "--estimator", "levant"],
     "needs --sensing position"),
    (["montecarlo", "bench", "--samples", "2", "--estimator", "levant"],
     "needs --sensing position"),
    (["export-ssp", "x.ssp", "--estimator", "levant"], "needs --sensing position"),
    (["tune", "ftac", "bench", "--estimator", "levant"], "needs --sensing position"),
])
def test_refusals_are_one_line(args, needle, fmu_paths, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if "--system" in args:
        args = [str(SYSTEMS / a.split("/")[-1]) if a.endswith(".toml") else a for a in args]
    assert main(args + ["--stop-time", "0.01"] if args[0] == "run" else args) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err


def test_ssp_package_refuses_actuator_flags(tmp_path, shift, fmu_paths, capsys):
    ssp_export.export(tmp_path / "p.ssp", shift, actuator=Actuator("position", "ideal"))
    assert main(["run", str(tmp_path / "p.ssp"), "--loads", "real", "--quiet"]) == 2
    assert "do not apply to an .ssp package" in capsys.readouterr().err


def test_ssp_round_trip_with_position_sensing(tmp_path, shift, fmu_paths):
    act = Actuator("position", "real")
    path = tmp_path / "position.ssp"
    assert main(["export-ssp", str(path), "--scenario", str(shift.source), "--sensing",
                 "position", "--loads", "real"]) == 0
    _, direct, sa, _ = run_scenario(shift, stop_time=0.8, actuator=act)
    res, back, sb, _ = run_scenario(str(path), stop_time=0.8)
    assert res.parameters["estimator"]["use_current"] == 0.0
    assert res.parameters["plant"]["backlash"] == REAL_LOADS["backlash"]
    assert list(back.columns) == list(direct.columns)
    np.testing.assert_array_equal(back.to_numpy(), direct.to_numpy())
    assert json.dumps(sa) == json.dumps(sb)


def test_montecarlo_draws_the_noise_seed_per_sample(fmu_paths, shift):
    dists = [sampling.Dist("plant.R_a", "uniform", 0.4933, low=0.4, high=0.6)]
    a = sampling.draw(dists, 5, 3, noise_seed=True)
    b = sampling.draw(dists, 8, 3, noise_seed=True)
    plain = sampling.draw(dists, 5, 3)
    assert a[sampling.NOISE_SEED].nunique() == 5                  # one stream per sample
    assert (a[sampling.NOISE_SEED] == a[sampling.NOISE_SEED].round()).all()
    assert a.equals(b.iloc[:5])                                    # independent of n
    np.testing.assert_array_equal(a["plant.R_a"], plain["plant.R_a"])  # draws unchanged
    assert not a[sampling.NOISE_SEED].equals(sampling.draw(dists, 5, 4, noise_seed=True)
                                             [sampling.NOISE_SEED])
    study = Study("montecarlo", shift, ["ftac"], a, {}, actuator=Actuator("position", "real"))
    job = next(study.jobs())
    assert job["settings"]["actuator"] == {"sensing": "position", "loads": "real",
                                           "estimator": "kalman"}
    assert "StateEstimator" in study.fmu_files
    with pytest.raises(UsageError):
        Actuator("position", "heavy")


def _item5(frame, summary):
    steps, hold = summary["steps"], summary["hold"]
    return (steps[0]["settling_time"], steps[0]["overshoot"], hold[0]["at_limit_share"],
            hold[0]["ripple"])


@pytest.mark.parametrize("algorithm", ["gauss-seidel"])
def test_ftac_on_the_real_actuator_meets_the_shift_and_hold_limits(shift, fmu_paths, algorithm):
    """Issue 13 item 5 on one shift and 1 s of holding: 2 % settling <= 0.25 s,
    overshoot < 0.5 mm, < 1 % of hold samples at the duty limit, ripple < 0.05 mm."""
    res, frame, summary, _ = run_scenario(shift, algorithm=algorithm,
                                          actuator=Actuator("position", "real"))
    assert res.status == "ok"
    settle, over, at_limit, ripple = _item5(frame, summary)
    assert settle <= 0.25 and over < 0.5e-3 and at_limit < 0.01 and ripple < 0.05e-3
    # and the ripple is the fork's: with backlash the nut moves within the play
    assert np.ptp(frame["plant.x"] - frame["plant.x_fork"]) > 0


@pytest.mark.slow
def test_compare_and_tune_take_the_actuator(tmp_path, shift, fmu_paths, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", str(shift.source), "--controllers", "ftac,pid", "--sensing",
                 "position", "--loads", "real", "--stop-time", "0.3", "--out", str(out)]) == 0
    assert "hold_ripple_max" in (out / "metrics.md").read_text()
    # tune: the variants of a position-sensing run carry their own noise seeds
    from cosim.studies.study import draw_variants
    variants, _, _ = draw_variants(["ftac"], shift, 3, 0, actuator=Actuator("position", "real"))
    assert variants[sampling.NOISE_SEED].nunique() == 3
