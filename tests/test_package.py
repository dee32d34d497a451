"""The package installs as a wheel: every module, data file and FMU source
is in it (the FMUs are built from the sources at first use)."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def expected_files():
    """Wheel paths of every file the installed package needs."""
    out = set()
    for path in (REPO / "cosim").rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts:
            out.add(path.relative_to(REPO).as_posix())
    for path in (REPO / "fmu_sources").rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts:
            rel = path.relative_to(REPO / "fmu_sources")
            wheel_dir = "" if rel.parts[0] == "shiftact" else "cosim/fmu_sources/"
            out.add(wheel_dir + rel.as_posix())
    return out


@pytest.mark.slow
def test_the_wheel_holds_every_module_and_fmu_source(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q",
                           "-w", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    (wheel,) = tmp_path.glob("*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = expected_files()
    assert {"cosim/commands/run.py", "cosim/fmu_sources/ShiftActuatorPlant.py",
            "cosim/fmu_sources/_isolated_import.py", "shiftact/plant.py",
            "cosim/scenarios/bench.toml"} <= expected
    assert sorted(expected - names) == []
    assert any(n.endswith("entry_points.txt") for n in names)
