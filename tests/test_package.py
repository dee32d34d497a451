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


def _plain_install_modules():
    """Top-level modules that a plain install (no extras) brings, by the
    distribution names pyproject's [project] dependencies list."""
    import re

    from cosim.setup.scenario import tomllib
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    return {re.split(r"[<>=;\[ ]", d, maxsplit=1)[0].lower() for d in deps}


def test_each_extra_names_modules_that_a_plain_install_lacks():
    """The table a command's one-line hint comes from: a study or report module
    that a plain install brings would make its hint a lie."""
    from cosim.commands import COMMANDS, EXTRAS, NEEDS
    assert set(NEEDS) <= set(COMMANDS) and {e for es in NEEDS.values() for e in es} <= set(EXTRAS)
    base = _plain_install_modules()
    assert not base & ({m for mods in EXTRAS.values() for m in mods} | {"dask"})
    assert {"run", "describe", "build"}.isdisjoint(NEEDS)


def test_a_command_whose_extra_is_missing_says_which_to_install(monkeypatch, capsys):
    import importlib.util

    from cosim import cli
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "optuna" else real(name, *a))
    assert cli.main(["tune", "ftac", "bench"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cosim: error: 'cosim tune' needs the optional dependencies of the 'studies' "
                   "extra (optuna missing): pip install 'shift-actuator-cosim[studies]'"]
    from cosim.commands import missing_extra
    assert missing_extra("describe") is None and missing_extra("run") is None


def test_a_command_lacking_two_extras_names_both_at_once(monkeypatch, capsys):
    """`cosim compare` needs the studies and the report extras: with neither,
    one line names both, and the one install it gives fixes both."""
    import importlib.util

    from cosim import cli
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in (
        "optuna", "matplotlib") else real(name, *a))
    assert cli.main(["compare", "bench"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cosim: error: 'cosim compare' needs the optional dependencies of the "
                   "'studies' and 'report' extras (optuna, matplotlib missing): "
                   "pip install 'shift-actuator-cosim[studies,report]'"]


def test_bench_without_libcosimpy_names_the_test_extra(monkeypatch, capsys):
    """`cosim bench --short` in a plain install: its libcosim rows need
    libcosimpy (the test extra), said in one line, before anything runs."""
    import importlib.util

    from cosim import cli
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "libcosimpy" else real(name, *a))
    assert cli.main(["bench", "--short"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cosim: error: 'cosim bench' needs the optional dependencies of the 'test' "
                   "extra (libcosimpy missing): pip install 'shift-actuator-cosim[test]'"]
