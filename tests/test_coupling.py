"""The coupling check (cosim.studies.coupling): a preset on its own plant under
Jacobi coupling, judged by its own tuning limits; a case that passes, one that
fails, and the failing figure against a separate `cosim run --algorithm jacobi`."""

import json

from cosim import cli
from cosim.setup.actuator import Actuator
from cosim.studies import coupling

STOP = 7.0   # one shift (at 5 s) and the hold before it: the check's shortest scenario


def test_a_preset_is_judged_on_its_own_plant_by_its_own_limits():
    actuator, scen, stop, limits = coupling.own_setting("ftac-tuned-real")
    assert actuator == Actuator(sensing="position", loads="real", plant="catalogue")
    assert (scen, stop) == ("bench", 12.0)
    bounds = {c.name: c.bound for c in limits}
    assert bounds == {"overshoot": 0.5e-3, "hold_at_limit": 0.01, "steady_error": 0.0002,
                      "bad_runs": 0.0, "engage_speed": 0.5, "peak_force": 3000.0,
                      "energy": 65.0}
    actuator, scen, stop, limits = coupling.own_setting("ftac-paper")   # never tuned
    assert (actuator, scen, stop) == (Actuator(), "bench", None)
    assert {c.name: c.bound for c in limits}["steady_error"] == 0.1e-3


def test_the_check_passes_a_tuned_preset_and_fails_the_papers_chattering_set(tmp_path,
                                                                            fmu_paths):
    good = coupling.check("ftac-tuned", tmp_path, stop_time=STOP, flavour="native", workers=1)
    assert good["passed"] and good["violated"] == []
    assert good["hold_at_limit_max"] < 0.01 and good["overshoot_max"] <= 0.5e-3
    bad = coupling.check("ftac-paper", tmp_path, stop_time=STOP, flavour="native", workers=1)
    assert not bad["passed"] and "hold_at_limit" in bad["violated"]
    # the figure it fails on, from a separate run with one step of delay (no load)
    out = tmp_path / "run"
    assert cli.main(["run", "bench", "--controller", "ftac-paper", "--algorithm", "jacobi",
                     "--stop-time", str(STOP), "--fmus", "native", "--quiet",
                     "--out", str(out)]) == 0
    holds = json.loads((out / "bench.json").read_text())["summary"]["hold"]
    assert max(h["at_limit_share"] for h in holds) <= bad["hold_at_limit_max"]
    assert max(h["at_limit_share"] for h in holds) > 0.5
    assert "| ftac-paper | exact x, v, a, ideal loads | no |" in coupling.table([good, bad])
