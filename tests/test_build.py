"""Building: valid FMUs, complete model descriptions, rebuild only on change."""

import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from fmpy.validation import validate_fmu

from cosim.setup import fmus, native_fmus, native_header, scenario


@pytest.mark.parametrize("name", fmus.available())
def test_fmpy_finds_no_problem(fmu_paths, name):
    assert validate_fmu(str(fmu_paths[name])) == []


@pytest.mark.parametrize("name", fmus.available())
def test_model_description_is_complete(fmu_paths, name):
    with zipfile.ZipFile(fmu_paths[name]) as zf:
        root = ElementTree.fromstring(zf.read("modelDescription.xml"))
    units = {u.get("name") for u in root.iter("Unit")}
    assert {"m", "m/s"} <= units or name != "ShiftActuatorPlant"
    bench = scenario.load("bench")
    assert root.find("DefaultExperiment").attrib == {
        "startTime": "0.0", "stopTime": repr(bench.stop_time), "stepSize": "0.001"}   # the bench
    for attr in ("author", "version", "license", "description"):
        assert root.get(attr)
    outputs = [sv for sv in root.iter("ScalarVariable") if sv.get("causality") == "output"]
    assert len(root.find("ModelStructure/Outputs")) == len(outputs)
    assert len(root.find("ModelStructure/InitialUnknowns")) == len(outputs)
    itf = {v.name: v for v in native_header.interfaces()[name][1].variables}
    for sv in root.iter("ScalarVariable"):
        # Real with its unit; Integer (FMI 2.0 gives it no unit) for a whole-number parameter
        kind = itf[sv.get("name")].type
        assert [child.tag for child in sv] == [kind], sv.get("name")
        assert sv.get("description") and (kind == "Integer" or sv.find("Real").get("unit")), \
            sv.get("name")
    mm = [u for u in root.iter("Unit") if u.get("name") == "m"]
    assert not mm or mm[0].find("DisplayUnit").get("name") == "mm"


def test_rebuild_only_on_change(tmp_path):
    name = "ShiftActuatorPlant"
    path, rebuilt = fmus.build(name, build_dir=tmp_path)
    assert rebuilt and path.is_file()
    assert fmus.build(name, build_dir=tmp_path) == (path, False)
    assert fmus.build(name, build_dir=tmp_path, force=True) == (path, True)
    (tmp_path / f"{name}.fmu.sha256").write_text("stale\n")
    assert fmus.build(name, build_dir=tmp_path)[1] is True


def test_a_damaged_fmu_is_rebuilt_not_called_up_to_date(tmp_path, capfd):
    """The stamp hashes the sources and the built file: a truncated or altered
    FMU (sources unchanged) is rebuilt, and the new one opens."""
    from cosim.engine.instance import load
    name = "ReferenceSource"
    path, _ = fmus.build(name, build_dir=tmp_path)
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 2])                       # truncated
    assert fmus.build(name, build_dir=tmp_path)[1] is True
    assert "damaged" in capfd.readouterr().err
    assert load(path)[0].modelName == name
    with zipfile.ZipFile(path, "a") as zf:                          # altered, still a ZIP
        zf.writestr("extra.txt", "x")
    assert fmus.damaged(name, path, fmus._inputs_hash(name)).startswith("damaged: its digest")
    assert fmus.build(name, build_dir=tmp_path)[1] is True
    assert fmus.build(name, build_dir=tmp_path)[1] is False


def test_guid_is_deterministic(tmp_path):
    a, _ = fmus.build("ShiftActuatorPlant", build_dir=tmp_path / "a")
    b, _ = fmus.build("ShiftActuatorPlant", build_dir=tmp_path / "b")

    def read(p):
        return ElementTree.fromstring(zipfile.ZipFile(p).read("modelDescription.xml")).get("guid")

    assert read(a) == read(b)


@pytest.mark.slow
def test_build_fmus_py_and_cosim_build_are_one_command_line(fmu_paths):
    """Same options, same output: both parse with cosim.commands.build.add_arguments."""
    repo = Path(__file__).resolve().parents[1]

    def run(*argv):
        proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True,
                              cwd=repo, timeout=600)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    run("build_fmus.py", "ShiftActuatorPlant")          # builds the native twin if needed
    script = run("build_fmus.py", "ShiftActuatorPlant")
    assert script == (f"up to date: {fmu_paths['ShiftActuatorPlant']}\n"
                      f"up to date: {native_fmus.fmu_path('ShiftActuatorPlant')}\n")
    assert run("-m", "cosim", "build", "ShiftActuatorPlant") == script
    options = [run("build_fmus.py", "--help"), run("-m", "cosim", "build", "--help")]
    tail = [text.split("positional arguments:")[1] for text in options]
    assert tail[0] == tail[1]


def test_an_unknown_name_is_one_line_before_anything_builds(tmp_path, capsys):
    """cosim build checks every name before the first build (both flavours are
    built in one pass each, so a late name must not fail half-way)."""
    from cosim.cli import main
    assert main(["build", "ReferenceSource", "NoSuchFMU", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"cosim: error: no FMU source named 'NoSuchFMU' (have: "
                   f"{', '.join(fmus.available())})"]
    assert not list(tmp_path.iterdir())
