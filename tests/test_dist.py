"""The release bundle (cosim dist) holds what its README promises, in a form
other tools accept: fmpy validates every FMU, the SSP schemas every package
and parameter set, sha256sum its checksums, and its own C host, compiled from
the bundle, runs every native FMU of the bundle with nothing else (no Python,
an empty environment) and gives fmpy's trace bit for bit."""

import hashlib
import math
import subprocess
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.setup import compilers, dist, native_fmus
from cosim.setup.actuator import Actuator
from cosim.setup.registry import registry
from cosim.setup.ssp import NS, schema_errors
from shiftact.plant import CATALOGUE, CATALOGUE_LOADS, REAL_LOADS, REAL_SENSORS

BARE_ENV = {"PATH": "/usr/bin:/bin"}
STOP, STEP = 0.05, 0.001


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dist")
    entries = dist.write(folder / "bundle.zip")
    with zipfile.ZipFile(folder / "bundle.zip") as zf:
        zf.extractall(folder / "unpacked")
    return folder / "unpacked" / dist.BUNDLE, entries


def test_sha256sums_lists_every_other_file_with_its_digest(bundle):
    root, entries = bundle
    files = {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}
    assert files == set(entries)
    listed = dict(reversed(line.split("  ", 1))
                  for line in (root / "SHA256SUMS").read_text().splitlines())
    assert set(listed) == files - {"SHA256SUMS"}
    for name, digest in listed.items():
        assert hashlib.sha256((root / name).read_bytes()).hexdigest() == digest, name


def test_the_bundle_has_both_flavours_of_every_fmu_and_fmpy_validates_them(bundle):
    root, _ = bundle
    native = sorted(p.stem for p in (root / "fmus" / "native").glob("*.fmu"))
    assert native == native_fmus.available()
    assert sorted(p.stem for p in (root / "fmus" / "python").glob("*.fmu")) == native
    for fmu in (root / "fmus").rglob("*.fmu"):
        assert validate_fmu(str(fmu)) == [], fmu


def test_every_ssp_is_schema_valid_and_carries_the_native_fmus(bundle):
    root, _ = bundle
    assert sorted(p.stem for p in (root / "ssp").glob("*.ssp")) == sorted(s for s, *_ in dist.LOOPS)
    for ssp in (root / "ssp").glob("*.ssp"):
        with zipfile.ZipFile(ssp) as zf:
            assert schema_errors(zf.read("SystemStructure.ssd")) == [], ssp.name
            fmus = [n for n in zf.namelist() if n.endswith(".fmu")]
            for name in fmus:
                assert zf.read(name) == (root / "fmus" / "native" / name.split("/")[-1]) \
                    .read_bytes(), (ssp.name, name)
        assert ("StateEstimator" in str(fmus)) == ssp.stem.startswith("position")


def _ssv_values(path, md=None):
    """{name: value} of an SSV file; with ``md``, each value's element is the
    variable's type there (ssv:Integer for a whole-number parameter)."""
    tree = ET.parse(path)
    out = {}
    types = {v.name: v.type for v in md.modelVariables} if md else {}
    for p in tree.iter(f"{{{NS['ssv']}}}Parameter"):
        (value,) = list(p)
        kind = value.tag.split("}")[1]
        assert kind == types.get(p.get("name"), kind), (path.name, p.get("name"), kind)
        out[p.get("name")] = float(value.get("value"))
    return out


def test_parameter_sets_are_valid_ssv_with_exactly_the_layers_and_presets_values(bundle):
    root, _ = bundle
    folder = root / "parameters"
    for ssv in folder.glob("*.ssv"):
        assert schema_errors(ssv.read_bytes()) == [], ssv.name
    md = read_model_description(str(root / "fmus" / "native" / "ShiftActuatorPlant.fmu"))
    assert _ssv_values(folder / "ShiftActuatorPlant-real-loads.ssv", md) == REAL_LOADS
    assert _ssv_values(folder / "ShiftActuatorPlant-real-sensors.ssv", md) == REAL_SENSORS
    assert _ssv_values(folder / "ShiftActuatorPlant-catalogue.ssv", md) == CATALOGUE
    assert _ssv_values(folder / "ShiftActuatorPlant-catalogue-real-loads.ssv", md) == \
        CATALOGUE_LOADS
    assert _ssv_values(folder / "ShiftActuatorPlant-paper.ssv", md) == {
        v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    for preset, (fmu, values) in ((n, p.entry()) for n, p in registry().presets.items()):
        got = _ssv_values(folder / f"{fmu}-{preset}.ssv")
        assert got == values if values else len(got) > 3, preset
    # the laws' and the estimator's model of the catalogue motor: what --plant catalogue
    # gives their instances at 1 ms, for each FMU that has one (the PID has none)
    nominal = sorted(p.name.split("-")[0] for p in folder.glob("*-catalogue-nominal.ssv"))
    assert nominal == ["AdaptiveController", "FiniteTimeAdaptiveController", "StateEstimator"]
    for fmu in nominal:
        layer = Actuator("ideal", "ideal", plant="catalogue").layer(
            {"plant": "ShiftActuatorPlant", "other": fmu})
        got = _ssv_values(folder / f"{fmu}-catalogue-nominal.ssv")
        assert got == layer["other"] and got["R_a"] == CATALOGUE["R_a"], fmu
        # the laws' L_a: R_a T / (1 - exp(-R_a T / L_a)) at T = 1 ms, 0.324 mH
        l_eq = CATALOGUE["R_a"] * 1e-3 / -math.expm1(-CATALOGUE["R_a"] * 1e-3 / CATALOGUE["L_a"])
        assert got["L_a"] == (CATALOGUE["L_a"] if fmu == "StateEstimator" else l_eq), fmu


@pytest.mark.skipif(compilers.system() is None, reason="needs a C compiler for the bundle's host")
def test_the_bundles_c_host_runs_every_native_fmu_of_the_bundle_alone(bundle, tmp_path):
    root, _ = bundle
    exe = tmp_path / "host"
    subprocess.run([*compilers.system(), "-std=c11", "-O1", "-o", str(exe),
                    str(root / "host" / "host.c"), "-ldl"], check=True)
    for fmu in sorted((root / "fmus" / "native").glob("*.fmu")):
        folder = tmp_path / fmu.stem
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(folder)
        md = read_model_description(str(fmu))
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        proc = subprocess.run([str(exe), str(folder), fmu.stem, md.guid, repr(STOP), repr(STEP),
                               ",".join(str(v.valueReference) for v in outputs)],
                              capture_output=True, text=True, env=BARE_ENV, timeout=120)
        assert proc.returncode == 0, (fmu.name, proc.stderr)
        theirs = np.loadtxt(proc.stdout.strip().splitlines(), delimiter=",", ndmin=2)
        ref = simulate_fmu(str(folder), stop_time=STOP, step_size=STEP, output_interval=STEP,
                           output=[v.name for v in outputs])
        np.testing.assert_array_equal(
            theirs, np.column_stack([ref["time"]] + [ref[v.name] for v in outputs]))
