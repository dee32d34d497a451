"""--fmus python|native through the command line: every command that runs FMUs
takes it, records it, and the native twins give the Python FMUs' results bit
for bit (the headline: the whole 25 s ``cosim run bench``)."""

import hashlib
import io
import json
import zipfile

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.commands import COMMANDS
from cosim.engine.instance import load
from cosim.engine.recording import write_rows
from cosim.setup import flavours, native_fmus
from cosim.setup.experiment import prepare
from cosim.studies.study import Study, local_cluster
from test_trace_identity import BENCH_SHA256, trace_hash

FLAVOURS = ("python", "native")


def _run(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    assert code == 0, out.err
    return out.out


@pytest.fixture(scope="module")
def bench_runs(tmp_path_factory, fmu_paths):
    """The full 25 s cosim run bench in both flavours: {flavour: folder}."""
    out = {}
    for flavour in FLAVOURS:
        out[flavour] = tmp_path_factory.mktemp(f"run_{flavour}")
        assert main(["run", "bench", "--fmus", flavour, "--out", str(out[flavour]),
                     "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_cosim_run_bench_is_bit_identical_in_both_flavours(bench_runs):
    csv = {f: (bench_runs[f] / "bench.csv").read_bytes() for f in FLAVOURS}
    assert csv["native"] == csv["python"]           # every value of every row, 25 s
    frame = pd.read_csv(io.BytesIO(csv["native"]))  # %.17g reads back exactly
    assert len(frame) == 25001 and trace_hash(frame) == BENCH_SHA256
    side = {f: json.loads((bench_runs[f] / "bench.json").read_text()) for f in FLAVOURS}
    assert side["python"]["fmus"] == "python" and side["native"]["fmus"] == "native"
    native = {n: load(p)[0].guid for n, p in native_fmus.ensure(
        ["ShiftActuatorPlant", "FiniteTimeAdaptiveController"]).items()}
    assert side["native"]["fmu_guids"] == {"plant": native["ShiftActuatorPlant"],
                                           "controller": native["FiniteTimeAdaptiveController"]}
    assert side["python"]["fmu_guids"] != side["native"]["fmu_guids"]
    assert side["native"]["summary"] == side["python"]["summary"]


# every command that runs our FMUs, and so takes --fmus (bench compares both by default)
TAKE_FMUS = {"run", "validate", "compare", "report", "sweep", "montecarlo", "tune",
             "export-ssp", "bench"}


def _fmus_default(command):
    """The --fmus default of ``command``'s parser (None when it has no --fmus)."""
    import argparse
    import importlib

    from cosim.commands import module_name
    sub = argparse.ArgumentParser().add_subparsers()
    importlib.import_module(module_name(command)).add_parser(sub)
    (parser,) = sub.choices.values()
    found = [a for a in parser._actions if "--fmus" in a.option_strings]
    return found[0].default if found else None, bool(found)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_defaults_to_the_native_twins(command):
    default, takes = _fmus_default(command)
    assert takes == (command in TAKE_FMUS)
    if command == "bench":
        assert default == "both"          # its rows compare the flavours
    elif takes:
        assert flavours.check(default) == "native"


def test_the_default_run_is_native_in_its_short_folder_python_one_flag_away(tmp_path,
                                                                            monkeypatch):
    """The default flavour's run keeps results/bench-ftac (CI's plain install reads
    it); --fmus native names the same run, --fmus python another folder."""
    monkeypatch.chdir(tmp_path)
    argv = ["run", "bench", "--stop-time", "0.05", "--quiet"]
    for extra in ([], ["--fmus", "native"], ["--fmus", "python"]):
        assert main(argv + extra) == 0
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == \
        ["bench-ftac-python-stop=0.05", "bench-ftac-stop=0.05"]
    side = {f: json.loads((tmp_path / "results" / folder / "bench.json").read_text())
            for f, folder in (("native", "bench-ftac-stop=0.05"),
                              ("python", "bench-ftac-python-stop=0.05"))}
    assert side["native"]["fmus"] == "native" and side["python"]["fmus"] == "python"
    assert side["native"]["summary"] == side["python"]["summary"]
    assert prepare("bench").flavour == "native"


def test_the_csv_writer_is_savetxts_text_for_awkward_values():
    """write_rows formats a block at once; its text must be np.savetxt(fmt="%.17g")'s,
    the writer before it, byte for byte."""
    rng = np.random.default_rng(3)
    awkward = [0.0, -0.0, 1e-300, -1e-300, 5e-324, -5e-324, 2.2250738585072009e-308,
               2.2250738585072014e-308, 1.0, -3.0, 2.0 ** 53, 1e16, 1e17, 123456789.0,
               0.1, 1 / 3, 4503599627370497 / 4, 1e308, 1.7976931348623157e308,
               float("inf"), -float("inf"), float("nan"), -float("nan"), 1e-5, 1e-4, 0.001]
    values = np.concatenate([awkward, rng.standard_normal(400) * 10.0 ** rng.integers(
        -320, 308, 400), rng.integers(-10 ** 6, 10 ** 6, 60).astype(float),
        np.frombuffer(rng.bytes(8 * 300), dtype="<f8")])   # any bit pattern, subnormals too
    block = values[: len(values) // 6 * 6].reshape(-1, 6)
    old, new = io.StringIO(), io.StringIO()
    np.savetxt(old, block, delimiter=",", fmt="%.17g")
    write_rows(new, block)
    assert new.getvalue() == old.getvalue()
    write_rows(new, block[:1])                      # one row, and a single column
    write_rows(new, block[:3, :1])
    np.savetxt(old, block[:1], delimiter=",", fmt="%.17g")
    np.savetxt(old, block[:3, :1], delimiter=",", fmt="%.17g")
    assert new.getvalue() == old.getvalue()


@pytest.mark.slow
def test_validate_and_compare_take_the_flag(tmp_path, capsys, fmu_paths):
    printed = {}
    for flavour in FLAVOURS:
        printed[flavour] = _run(capsys, ["validate", "bench", "--stop-time", "0.6", "--fmus",
                                         flavour]).splitlines()
        _run(capsys, ["compare", "bench", "--stop-time", "0.3", "--controllers", "ftac,pid",
                      "--fmus", flavour, "--samples", "2", "--workers", "1",
                      "--out", str(tmp_path / flavour)])
    timing = [i for i, line in enumerate(printed["python"]) if "co-simulation" in line]
    for lines in printed.values():   # the line with the wall times differs
        del lines[timing[0]]
    assert printed["native"] == printed["python"] and "PASS" in printed["native"][-1]
    for table in ("metrics.csv", "scorecard.csv"):
        assert (tmp_path / "native" / table).read_bytes() == \
            (tmp_path / "python" / table).read_bytes()


def test_export_ssp_packages_either_flavour(tmp_path, capsys):
    traces = {}
    for flavour in FLAVOURS:
        package = tmp_path / f"{flavour}.ssp"
        assert f"{flavour} FMUs" in _run(capsys, ["export-ssp", str(package), "--fmus", flavour])
        with zipfile.ZipFile(package) as zf:
            for name in ("ShiftActuatorPlant", "FiniteTimeAdaptiveController", "ReferenceSource"):
                fmu = zipfile.ZipFile(io.BytesIO(zf.read(f"resources/{name}.fmu")))
                native = f"sources/{name}_vars.h" in fmu.namelist()
                assert native == (flavour == "native"), (flavour, name)
        _run(capsys, ["run", str(package), "--stop-time", "5.4", "--out",
                      str(tmp_path / flavour), "--quiet"])
        traces[flavour] = (tmp_path / flavour / f"{flavour}.csv").read_bytes()
        assert json.loads((tmp_path / flavour / f"{flavour}.json").read_text())["fmus"] == \
            "package"
    assert traces["native"] == traces["python"]
    # a package carries its FMUs: --fmus with it is refused in one line
    assert main(["run", str(tmp_path / "native.ssp"), "--fmus", "native"]) == 2
    err = capsys.readouterr().err
    assert "--fmus does not apply to an .ssp package" in err and len(err.splitlines()) == 1


def test_study_workers_receive_the_flavours_files(fmu_paths):
    native = native_fmus.ensure(["ShiftActuatorPlant", "FiniteTimeAdaptiveController",
                                 "PIDController"])
    scen = prepare("bench").scenario
    samples = pd.DataFrame({"plant.R_a": [1.0]})
    for flavour, files in (("python", fmu_paths), ("native", native)):
        study = Study("montecarlo", scen, ["ftac", "pid"], samples, {}, flavour=flavour)
        assert study.fmu_files == {n: files[n] for n in study.fmu_files}
        assert study.settings["fmus"] == flavour
        digests = next(study.jobs())["fmus"]
        assert digests == {n: hashlib.sha256(files[n].read_bytes()).hexdigest()
                           for n in study.fmu_files}


@pytest.fixture(scope="module")
def scheduler():
    from distributed import Client
    with local_cluster(1) as cluster, Client(cluster) as client:
        yield client.scheduler.address


@pytest.mark.slow
def test_montecarlo_and_sweep_take_the_flag(tmp_path, capsys, scheduler, fmu_paths):
    tables = {}
    for flavour in FLAVOURS:
        for kind, extra in (("montecarlo", ["--samples", "2", "--seed", "5"]),
                            ("sweep", ["--grid", "controller.beta=0.85,0.9"])):
            out = tmp_path / f"{kind}-{flavour}"
            _run(capsys, [kind, "bench", "--stop-time", "5.3", "--fmus", flavour, "--scheduler",
                          scheduler, "--out", str(out), "--quiet", *extra])
            assert json.loads((out / "study.json").read_text())["settings"]["fmus"] == flavour
            table = pd.read_parquet(out / "results.parquet").drop(columns=["wall_time"])
            assert (table["status"] == "ok").all()
            tables[kind, flavour] = table
    for kind in ("montecarlo", "sweep"):
        pd.testing.assert_frame_equal(tables[kind, "native"], tables[kind, "python"])


@pytest.mark.slow
def test_a_study_from_before_the_flag_resumes(tmp_path, scheduler, capsys, fmu_paths):
    out = tmp_path / "mc"
    argv = ["montecarlo", "bench", "--stop-time", "0.2", "--samples", "1", "--scheduler",
            scheduler, "--out", str(out), "--quiet"]
    _run(capsys, argv + ["--fmus", "python"])
    manifest = json.loads((out / "study.json").read_text())
    del manifest["settings"]["fmus"]
    (out / "study.json").write_text(json.dumps(manifest))
    # the studies from before the flag ran on the pythonfmu FMUs: with them, the same study
    _run(capsys, argv + ["--fmus", "python"])
    assert main(argv) == 2                    # the default flavour, native: another study
    assert "holds a different study" in capsys.readouterr().err
