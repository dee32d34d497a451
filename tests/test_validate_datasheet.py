"""`cosim validate --against datasheet`: each data-sheet figure simulated on the
plant FMU, against the sheet (the command's own verdict) and against the
linear motor's closed forms written out here (the simulation measures what it
says it measures), the JSON rows, and the verdict failing for a changed motor."""

import json
import math

import pytest

from cosim.analysis import datasheet
from cosim.analysis.validation_table import Row, all_passed, render
from cosim.cli import main
from shiftact.plant import CATALOGUE, INTERFACE

KEYS = {"figure", "source", "published", "simulated", "unit", "tolerance", "bound", "pass"}


@pytest.fixture(scope="module")
def simulated(native_fmu_paths):
    return datasheet.simulate("catalogue", flavour="native")


def test_every_figure_is_within_its_tolerance(simulated):
    rows = [Row(f.name, f.source, f.published, simulated[f.name], f.unit, f.tolerance)
            for f in datasheet.FIGURES["catalogue"]]
    assert all_passed(rows), render(rows)


def test_the_simulated_figures_are_the_linear_motors(simulated):
    """Closed forms of L di/dt = V - R i - K w, J dw/dt = K i - B w - T_F (w > 0):
    tau_e = L/R with the rotor held, first moment (L B + R J)/(R B + K^2) of the
    speed step, steady speed (V - R T_F/K)/(K + R B/K)."""
    p = INTERFACE.parameters(CATALOGUE)
    R, L, K, J, B, T_F, V = (p[n] for n in ("R_a", "L_a", "K_t", "J_equ", "B_equ", "T_c",
                                            "V_bat"))
    assert simulated["electrical time constant"] == pytest.approx(1e3 * L / R, rel=1e-4)
    # after the 20 ms of the stall test: V/R (1 - exp(-20 ms/tau_e)), 3.4e-6 short of V/R
    assert simulated["stall current"] == \
        pytest.approx(V / R * -math.expm1(-datasheet.STALL_TIME * R / L), rel=1e-7)
    w = (V - R * T_F / K) / (K + R * B / K)
    assert simulated["no-load speed"] == pytest.approx(w, rel=1e-6)
    assert simulated["no-load current"] == pytest.approx((T_F + B * w) / K, rel=1e-6)
    # the friction torque's tanh takes the first 0.1 ms to saturate: 0.2 % of the moment
    assert simulated["mechanical time constant"] == \
        pytest.approx(1e3 * (L * B + R * J) / (R * B + K * K), rel=3e-3)


def test_command_prints_the_table_and_writes_the_rows(tmp_path, native_fmu_paths, capsys):
    out = tmp_path / "rows.json"
    assert main(["validate", "--against", "datasheet", "--plant", "catalogue",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "5 of 5 figures within tolerance: PASS" in text
    rows = json.loads(out.read_text())
    assert [r["figure"] for r in rows] == [f.name for f in datasheet.FIGURES["catalogue"]]
    for row in rows:
        assert set(row) == KEYS and row["pass"] is True and row["bound"] == "within"
        assert row["source"].startswith("https://")
        assert abs(row["simulated"] - row["published"]) <= row["tolerance"] * row["published"]


def test_another_motor_fails_the_sheet(tmp_path, native_fmu_paths, capsys):
    """A 20 % higher resistance: the stall current and both time constants move off the
    sheet's and the command exits 1."""
    out = tmp_path / "rows.json"
    assert main(["validate", "--against", "datasheet", "--plant", "catalogue",
                 "--set", "plant.R_a=1.212", "--json", str(out)]) == 1
    assert "FAIL" in capsys.readouterr().out
    failed = {r["figure"] for r in json.loads(out.read_text()) if not r["pass"]}
    assert {"stall current", "electrical time constant", "mechanical time constant"} <= failed


@pytest.mark.parametrize("argv, says", [
    (["--plant", "paper"], "has no data sheet"),
    (["--plant", "catalogue", "--loads", "real"], "motor alone"),
    (["--plant", "catalogue", "--set", "controller.k1=1"], "plant.NAME=VALUE only"),
])
def test_usage_errors(argv, says, capsys):
    assert main(["validate", "--against", "datasheet", *argv]) == 2
    assert says in capsys.readouterr().err


def test_json_needs_against(capsys):
    assert main(["validate", "--json", "x.json"]) == 2
    assert "--json needs --against" in capsys.readouterr().err


def test_row_verdicts():
    ok = Row("f", "https://doi.org/x", 2.0, 2.09, "A", 0.05)
    assert ok.passed and ok.deviation == pytest.approx(0.045)
    assert not Row("f", "s", 2.0, 2.11, "A", 0.05).passed
    assert not Row("f", "s", 2.0, math.nan, "A", 0.05).passed
    assert Row("f", "s", 2.0, math.nan, "A", 0.05).record()["simulated"] is None
    assert not Row("f", "s", 0.0, 1e-9, "A", 0.05).passed
    text = render([ok, Row("g", "https://doi.org/y", 1.0, 3.0, "s", 0.1)])
    assert "[2] https://doi.org/y" in text and text.endswith("1 of 2 figures within "
                                                              "tolerance: FAIL")
