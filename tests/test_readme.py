"""The README's interface tables are what the FMUs declare."""

from pathlib import Path

from fmpy import read_model_description

from cosim.commands.describe import markdown

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_interface_tables_match_the_fmus(fmu_paths):
    for name in ("ShiftActuatorPlant", "FiniteTimeAdaptiveController"):
        table = markdown(read_model_description(str(fmu_paths[name]), validate=False))
        assert table in README, f"README table of {name} is stale: run cosim describe {name}"
