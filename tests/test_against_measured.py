"""cosim validate --against measured: published, measured shifts against the
real actuator (cosim.analysis.against_measured).

The comparison logic is checked on its own, the simulated value against the
run's trace read independently (the fork's crossing of 1 mm before the gear,
interpolated here), and the benches' data against what reaches the plant; the
figures' verdicts on today's plant are measured, not asserted (the plant is
still changing: docs/validation.md has today's table)."""

import json
import math

import numpy as np
import pytest

from cosim import cli
from cosim.analysis import against_measured as am, validation_table
from cosim.analysis.runs import run_scenario
from cosim.setup import scenario as scenario_mod
from cosim.setup.actuator import Actuator

ACTUATOR = Actuator(sensing="position", loads="real", plant="catalogue")
RPM = 2.0 * math.pi / 60.0


@pytest.mark.parametrize("simulated,ok", [
    (0.135 * 1.0999, True), (0.135 * 0.9001, True), (0.135, True),
    (0.135 * 1.1001, False), (0.135 * 0.8999, False), (float("nan"), False),
    (float("inf"), False)])
def test_a_figure_passes_within_its_relative_tolerance_only(simulated, ok):
    assert am.Row("t", "doi", 0.135, simulated, "s", 0.10).passed is ok


def test_rows_carry_the_published_figure_its_source_and_the_kind_tolerance():
    force = am.Figure("f", "https://doi.org/10.0/x", "s", "peak_force", 1000.0, "N", "force")
    r = am.row(force, 1140.0)
    assert r.tolerance == 0.15 and r.passed is True
    assert am.row(force, 1160.0).passed is False
    for fig in am.FIGURES:
        assert fig.source.startswith(("http://", "https://"))
        assert (fig.metric, fig.unit, am.row(fig, fig.published).tolerance) in (
            ("shift_time", "s", 0.10), ("peak_force", "N", 0.15))
    assert len(am.FIGURES) >= 3


@pytest.mark.parametrize("simulated,ok", [(1200.0, True), (5000.0, True), (1020.0, True),
                                          (1019.9, False), (float("nan"), False)])
def test_a_published_lower_bound_passes_above_it_less_the_tolerance(simulated, ok):
    r = am.Row("f", "doi", 1200.0, simulated, "N", 0.15, at_least=True)
    assert r.passed is ok and r.bound == "at least"
    assert am.Row("f", "doi", 1200.0, 5000.0, "N", 0.15).passed is False   # (a value: within)
    assert ">= 1200" in validation_table.render([r])


@pytest.mark.parametrize("fig", am.FIGURES, ids=lambda f: f"{f.scenario}-{f.metric}")
def test_each_bench_scenario_gives_the_plant_its_inertia_and_speed_difference(fig):
    scen = scenario_mod.load(am.scenario_file(fig.scenario))
    plant = scen.parameters["plant"]
    assert plant["J_in"] == 0.03
    rpm = 620.0 if "620" in fig.figure else 500.0
    assert plant["dw0"] == pytest.approx(rpm * RPM, rel=1e-12)
    assert len(scen.reference.edges(scen.stop_time)) == 1        # one shift per run


def _crossing(frame):
    """When the fork first comes within 1 mm of gear 2, after the edge at 0.1 s."""
    t = frame["time"].to_numpy()
    q = frame["plant.x_fork"].to_numpy() - (0.0466 - 1e-3)
    j = int(np.flatnonzero(q >= 0.0)[0])
    return t[j - 1] + (t[j] - t[j - 1]) * (-q[j - 1]) / (q[j] - q[j - 1]) - 0.1


@pytest.fixture(scope="module")
def measured_rows():
    return am.rows("catalogue", "position", flavour="native")


def test_the_simulated_figure_is_the_plant_fmus_first_shift(measured_rows):
    fig = am.FIGURES[0]
    result, frame, _, _ = run_scenario(am.scenario_file(fig.scenario),
                                       controller=am.default_controller(), flavour="native",
                                       actuator=ACTUATOR)
    assert result.status == "ok"
    assert result.parameters["plant"]["dw0"] == pytest.approx(620.0 * RPM, rel=1e-12)
    assert result.parameters["plant"]["R_a"] == Actuator(plant="catalogue").layer(
        {"plant": "ShiftActuatorPlant"}, 1e-3)["plant"]["R_a"]      # the catalogue motor
    assert measured_rows[0].simulated == pytest.approx(_crossing(frame), abs=1e-12)
    assert 0.05 < measured_rows[0].simulated < 0.5


def test_a_larger_speed_difference_lengthens_the_simulated_shift(measured_rows, tmp_path):
    """The benches' data reach the plant: the 500 r/min bench shifts sooner than
    the 620 r/min one, and the same bench from 900 r/min later still."""
    t620, t500 = (r.simulated for f, r in zip(am.FIGURES, measured_rows, strict=True)
                  if f.metric == "shift_time")
    assert t500 < t620
    text = am.scenario_file(am.FIGURES[0].scenario).read_text()
    fast = tmp_path / "fast.toml"
    fast.write_text(text.replace("dw0 = 64.92624817418906", f"dw0 = {900.0 * RPM!r}"))
    fig = am.Figure("shift time from 900 r/min", "https://example.org", str(fast),
                    "shift_time", 0.135, "s", "time")
    (row,) = am.rows("catalogue", "position", flavour="native", figures=(fig,))
    assert row.simulated > t620 + 0.005


def test_the_command_exits_1_when_a_figure_fails_and_writes_the_rows(measured_rows,
                                                                     monkeypatch, tmp_path):
    got = measured_rows[0].simulated
    fig = am.FIGURES[0]
    near = am.Figure(fig.figure, fig.source, fig.scenario, fig.metric, got * 1.05, "s", "time")
    far = am.Figure("too slow", fig.source, fig.scenario, fig.metric, got * 1.5, "s", "time")
    args = ["validate", "--against", "measured", "--plant", "catalogue", "--sensing",
            "position", "--json"]
    monkeypatch.setattr(am, "FIGURES", (near,))
    assert cli.main(args + [str(tmp_path / "ok.json")]) == 0
    monkeypatch.setattr(am, "FIGURES", (near, far))
    assert cli.main(args + [str(tmp_path / "bad.json")]) == 1
    rows = json.loads((tmp_path / "bad.json").read_text())
    assert [r["pass"] for r in rows] == [True, False]
    assert rows[0]["simulated"] == pytest.approx(got, rel=1e-12)
    assert all(tuple(r) == ("figure", "source", "published", "simulated", "unit",
                            "tolerance", "bound", "pass") for r in rows)
