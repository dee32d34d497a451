"""Every malformed input of issue 12 (and those like it), replayed through the
CLI in a subprocess: exit code 2, exactly one line on stderr naming the
problem, and nothing written (or the earlier results untouched).

The cases run concurrently (a few at a time) in one module-scoped fixture, so
the whole table costs about as much as its slowest few cases.
"""

import hashlib
import json
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor

import pytest

from _tiers import first_fast
from cosim.setup import scenario as scenario_mod, system as system_mod

COSIM = [sys.executable, "-m", "cosim"]
BENCH = (scenario_mod.SCENARIO_DIR / "bench.toml").read_text()
CONNECTIONS = (system_mod.SYSTEM_DIR / "default.toml").read_text().split("[components")[0]
SQUARE = '[reference]\ntype = "square"\nlow = 0.0\nhigh = 0.005\nperiod = 1.0\n'


def _zip_edit(src, dst, edit):
    """Copy the archive ``src`` to ``dst`` with each member's bytes passed through
    edit(name, data)."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for name in zi.namelist():
            zo.writestr(name, edit(name, zi.read(name)))


def _files(d, fmu_paths):
    """The input files the cases name, in folder ``d``."""
    (d / "a_file").write_text("not a folder\n")
    (d / "folder.toml").mkdir()
    (d / "folder.ssp").mkdir()
    (d / "binary.toml").write_bytes(bytes(range(128, 256)))
    texts = {
        "low_string.toml": BENCH.replace("low = 0.0164", 'low = "gear1"'),
        "parameters_5.toml": "stop_time = 1.0\nparameters = 5\n" + SQUARE,
        "disturbance_string.toml": 'stop_time = 1.0\ndisturbance = "none"\n' + SQUARE,
        "typo_section.toml": "stop_time = 1.0\n" + SQUARE + "[paramters.plant]\nR_a = 1.0\n",
        "typo_key.toml": "stop_time = 1.0\nstop_tme = 2.0\n" + SQUARE,
        "typo_reference.toml": "stop_time = 1.0\n" + SQUARE.replace("period", "peroid"),
        "unknown_type.toml": 'stop_time = 1.0\n[reference]\ntype = "sqaure"\n',
        "escape_name.toml": 'name = "../../x"\nstop_time = 1.0\n' + SQUARE,
        "fast_period.toml": "stop_time = 25.0\n" + SQUARE.replace("1.0", "1e-12"),
        "stop_string.toml": 'stop_time = "long"\n' + SQUARE,
        "no_reference.toml": "stop_time = 1.0\n",
        "bad_toml.toml": "stop_time = = 1\n",
        "fmu_5.toml": CONNECTIONS + "[components.plant]\nfmu = 5\n",
        "system_typo.toml":
            CONNECTIONS + '[components.plant]\nfmu = "ShiftActuatorPlant"\nfmux = 1\n',
        "system_section.toml": CONNECTIONS + '[component.plant]\nfmu = "ShiftActuatorPlant"\n',
        "bad_lib_system.toml": CONNECTIONS + '[components.controller]\nfmu = "{controller}"\n'
                               '[components.plant]\nfmu = "bad_lib.fmu"\n',
        "uncertainty_typo.toml": '[defaults]\nspred = 0.2\n[parameters]\n"plant.R_a" = {}\n',
        "uncertainty_type.toml": '[parameters]\n"plant.R_a" = { spread = "wide" }\n',
        "nested.toml": "stop_time = 1.0\nx = " + "[" * 5000 + "]" * 5000 + "\n",
        "big_integer.toml":
            "stop_time = 1.0\n" + SQUARE.replace("low = 0.0", "low = 1" + "0" * 400),
        "long_name.toml": f'name = "{"a" * 300}"\nstop_time = 1.0\n' + SQUARE,
        "newline_name.toml": 'name = "a\\nb"\nstop_time = 1.0\n' + SQUARE,
        "bel_name.toml": 'name = "a\\u0007b"\nstop_time = 1.0\n' + SQUARE,
        "edge_minus_inf.toml": "stop_time = 1.0\n" + SQUARE + "first_edge = -inf\n",
        "nan_time.toml": "stop_time = 1.0\n" + SQUARE + '[disturbance]\ntype = "step"\n'
                         "time = nan\nforce = 10.0\n",
        "bel_instance.toml": 'connections = [["reference.x_ref", "c\\u0007.x_ref"]]\n'
                             '[components."c\\u0007"]\nfmu = "FiniteTimeAdaptiveController"\n',
        "alias_inputs.toml": CONNECTIONS + '[components.controller]\nfmu = "alias_inputs.fmu"\n'
                             '[components.plant]\nfmu = "ShiftActuatorPlant"\n',
        "alias_causality.toml": CONNECTIONS + '[components.controller]\nfmu = "{controller}"\n'
                                '[components.plant]\nfmu = "alias_causality.fmu"\n',
    }
    for name, text in texts.items():
        (d / name).write_text(text)
    plant = fmu_paths["ShiftActuatorPlant"]
    _zip_edit(plant, d / "bad_lib.fmu",
              lambda n, b: b"corrupt" * 64 if n.endswith((".so", ".dll")) else b)
    data = plant.read_bytes()
    (d / "truncated.fmu").write_bytes(data[: len(data) // 2])
    subprocess.run([*COSIM, "export-ssp", str(d / "good.ssp")], check=True, capture_output=True)
    _zip_edit(d / "good.ssp", d / "bad_fmu.ssp",
              lambda n, b: b[: len(b) // 3] if n.endswith("ShiftActuatorPlant.fmu") else b)
    _zip_edit(d / "good.ssp", d / "ssd_not_xml.ssp",
              lambda n, b: b"this is not XML" if n.endswith(".ssd") else b)
    for name, step in (("no_step.ssp", b""), ("bad_step.ssp", b'baseStepSize="fast"')):
        _zip_edit(d / "good.ssp", d / name, lambda n, b, step=step: b.replace(
            b'baseStepSize="0.001"', step) if n.endswith(".ssd") else b)
    # value references shared by two inputs (v writes x), and by an output and a parameter
    _zip_edit(fmu_paths["FiniteTimeAdaptiveController"], d / "alias_inputs.fmu",
              lambda n, b: b.replace(b'name="v" valueReference="4"', b'name="v" valueReference="3"')
              if n == "modelDescription.xml" else b)
    _zip_edit(plant, d / "alias_causality.fmu",
              lambda n, b: b.replace(b'name="v" valueReference="3"', b'name="v" valueReference="8"')
              if n == "modelDescription.xml" else b)


# (id, argv after "cosim", words the one line must contain). Every case gets
# "--out OUT" appended unless it names its own, and OUT must hold no file after.
CASES = [
    ("stop-inf", ["run", "bench", "--stop-time", "inf"], "stop time must be a finite number"),
    ("stop-nan", ["run", "bench", "--stop-time", "nan"], "stop time must be a finite number"),
    ("stop-not-multiple", ["run", "bench", "--stop-time", "6.0005"], "not a whole number of steps"),
    ("step-zero", ["run", "bench", "--step", "0"], "step must be a positive number"),
    ("step-1e-9", ["run", "bench", "--step", "1e-9"],
     "2.5e+10 steps of 1e-09 s to 25 s is more than 1e+08 steps (CSV about "),
    ("csv-too-large", ["run", "bench", "--stop-time", "30000"],
     "GB (limit 2 GB): give --decimate N"),
    ("decimate-0", ["run", "bench", "--decimate", "0"], "--decimate must be a whole number"),
    ("out-is-a-file", ["run", "bench", "--out", "{d}/a_file"], "exists and is not a folder"),
    ("out-under-a-file", ["run", "bench", "--out", "{d}/a_file/sub"], "cannot write there"),
    ("out-unwritable", ["run", "bench", "--out", "/proc/cosim-nope"], "cannot write there"),
    ("compare-out-file", ["compare", "bench", "--out", "{d}/a_file"], "exists and is not a folder"),
    ("report-out-file", ["report", "--out", "{d}/a_file"], "exists and is not a folder"),
    ("study-out-file", ["montecarlo", "bench", "--samples", "2", "--out", "{d}/a_file"],
     "exists and is not a folder"),
    ("set-typo", ["run", "bench", "--set", "plant.R_aa=1"], "did you mean 'R_a'"),
    ("set-instance", ["run", "bench", "--set", "plnt.R_a=1"], "unknown instance 'plnt'"),
    ("set-out-of-range", ["run", "bench", "--set", "plant.R_a=-1"], "R_a = -1.0 is outside"),
    ("low-string", ["run", "{d}/low_string.toml"], "reference.low must be a number, got a string"),
    ("parameters-5", ["run", "{d}/parameters_5.toml"], "parameters must be a table, got a number"),
    ("disturbance-string", ["run", "{d}/disturbance_string.toml"], "disturbance must be a table"),
    ("stop-string", ["run", "{d}/stop_string.toml"], "stop_time must be a number"),
    ("bad-toml", ["run", "{d}/bad_toml.toml"], "invalid TOML"),
    ("section-typo", ["run", "{d}/typo_section.toml"],
     "unknown key 'paramters' (did you mean 'parameters'?)"),
    ("key-typo", ["run", "{d}/typo_key.toml"],
     "unknown key 'stop_tme' (did you mean 'stop_time'?)"),
    ("reference-typo", ["run", "{d}/typo_reference.toml"],
     "[reference] unknown key 'peroid' (did you mean 'period'?)"),
    ("reference-type", ["run", "{d}/unknown_type.toml"], "got 'sqaure' (did you mean 'square'?)"),
    ("name-escapes", ["run", "{d}/escape_name.toml"], "must be usable as a file name"),
    ("period-1e-12", ["run", "{d}/fast_period.toml"], "shorter than two steps"),
    ("fmu-5", ["run", "bench", "--system", "{d}/fmu_5.toml"],
     "components.plant.fmu must be a string"),
    ("system-key-typo", ["run", "bench", "--system", "{d}/system_typo.toml"],
     "unknown key 'fmux' (did you mean 'fmu'?)"),
    ("system-section-typo", ["run", "bench", "--system", "{d}/system_section.toml"],
     "unknown key 'component' (did you mean 'components'?)"),
    ("corrupt-shared-library", ["run", "bench", "--system", "{d}/bad_lib_system.toml"],
     "cannot load the FMU's shared library"),
    ("ssp-corrupt-fmu", ["run", "{d}/bad_fmu.ssp"],
     "resources/ShiftActuatorPlant.fmu is not an FMU"),
    ("ssp-ssd-not-xml", ["run", "{d}/ssd_not_xml.ssp"], "SystemStructure.ssd is not XML"),
    ("describe-truncated", ["describe", "{d}/truncated.fmu"], "is not an FMU (not a ZIP archive)"),
    ("describe-unknown", ["describe", "NoSuchFMU"], "no FMU source named 'NoSuchFMU'"),
    ("scheduler-not-an-address", ["montecarlo", "bench", "--samples", "2", "--scheduler",
                                  "not-an-address"], "not a Dask scheduler address"),
    ("workers-0", ["montecarlo", "bench", "--samples", "2", "--workers", "0"],
     "--workers must be >= 1"),
    ("study-stop-not-multiple", ["montecarlo", "bench", "--samples", "2", "--stop-time", "6.0005"],
     "not a whole number of steps"),
    ("study-bad-set", ["montecarlo", "bench", "--samples", "2", "--set", "plant.R_a=-1"],
     "the nominal run (ftac) cannot start"),
    ("sweep-bad-set", ["sweep", "bench", "--grid", "controller.beta=0.9,0.95", "--set",
                       "controller.beta=0.5"], "the nominal run (ftac) cannot start"),
    ("uncertainty-typo", ["montecarlo", "bench", "--samples", "2", "--uncertainty",
                          "{d}/uncertainty_typo.toml"],
     "unknown key 'spred' (did you mean 'spread'?)"),
    ("uncertainty-type", ["montecarlo", "bench", "--samples", "2", "--uncertainty",
                          "{d}/uncertainty_type.toml"], "spread must be a number, got a string"),
    ("validate-stop-inf", ["validate", "bench", "--stop-time", "inf"], "must be a finite number"),
    ("compare-stop-inf", ["compare", "bench", "--stop-time", "inf"], "must be a finite number"),
    ("scenario-is-a-folder", ["run", "{d}/folder.toml"],
     "folder.toml: cannot be read (Is a directory)"),
    ("system-is-a-folder", ["run", "bench", "--system", "{d}/folder.toml"], "cannot be read"),
    ("scenario-binary", ["run", "{d}/binary.toml"], "invalid TOML"),
    ("no-reference", ["run", "{d}/no_reference.toml"], "needs a [reference] table with type"),
    ("seed-negative", ["montecarlo", "bench", "--samples", "1", "--seed", "-1"],
     "--seed must be >= 0"),
    ("export-to-folder", ["export-ssp", "{d}/folder.ssp"], "is a folder"),
    ("export-unwritable", ["export-ssp", "/proc/cosim-nope/x.ssp"], "cannot write"),
    ("export-fast-period", ["export-ssp", "{d}/fast.ssp", "--scenario", "{d}/fast_period.toml"],
     "shorter than two steps"),
    ("build-unwritable", ["build", "ReferenceSource", "--out", "/proc/cosim-nope"],
     "cannot create the build folder"),
    # issue 19
    ("toml-nested", ["run", "{d}/nested.toml"], "invalid TOML (nested too deeply)"),
    ("toml-400-digits", ["run", "{d}/big_integer.toml"],
     "reference.low is an integer of 401 digits, beyond the range of a double"),
    ("name-300-characters", ["run", "{d}/long_name.toml"],
     "scenario name of 300 bytes is too long for a file name"),
    ("name-newline", ["run", "{d}/newline_name.toml"], "'a\\nb' holds control characters"),
    ("name-bel", ["run", "{d}/bel_name.toml"], "'a\\x07b' holds control characters"),
    ("instance-bel", ["run", "bench", "--system", "{d}/bel_instance.toml"],
     "instance name 'c\\x07' holds control characters"),
    ("first-edge-minus-inf", ["run", "{d}/edge_minus_inf.toml"],
     "first_edge must be a finite number of seconds, got -inf"),
    ("disturbance-time-nan", ["run", "{d}/nan_time.toml"],
     "time must be a finite number of seconds, got nan"),
    ("stop-1e-12", ["run", "bench", "--stop-time", "1e-12"], "less than one step of 0.001 s"),
    ("stop-not-multiple-relative", ["run", "bench", "--step", "1e-9", "--stop-time", "1.4e-9"],
     "not a whole number of steps of 1e-09 s"),
    ("rtf-5e-324", ["run", "bench", "--realtime", "--rtf", "5e-324", "--stop-time", "0.01"],
     "real-time factor must be at least"),
    ("tune-stop-1e300", ["tune", "ftac", "bench", "--stop-time", "1e300", "--budget", "1",
                         "--out", "{d}/out-tune-stop-1e300"], "more than 1e+08 steps"),
    ("ssp-no-step", ["run", "{d}/no_step.ssp"], "FixedStepAlgorithm's baseStepSize is missing"),
    ("ssp-step-not-a-number", ["run", "{d}/bad_step.ssp"],
     "baseStepSize must be a number, got 'fast'"),
    ("alias-inputs", ["run", "bench", "--system", "{d}/alias_inputs.toml"],
     "variables 'x' (input), 'v' (input) share the Real value reference 3"),
    ("alias-causality", ["run", "bench", "--system", "{d}/alias_causality.toml"],
     "variables 'v' (output), 'R_a' (parameter) share the Real value reference 8"),
]


WITH_OUT = ("run", "compare", "report", "sweep", "montecarlo")


@pytest.fixture(scope="module")
def replayed(request, tmp_path_factory, fmu_paths):
    """Replays the cases the session selected (all but one are slow)."""
    selected = {item.callspec.params["name"] for item in request.session.items
                if item.module is request.module
                and item.originalname == "test_malformed_input_gets_one_line_and_exit_2"}
    d = tmp_path_factory.mktemp("robustness")
    _files(d, fmu_paths)

    def one(case):
        name, argv, _ = case
        out = d / f"out-{name}"
        argv = [a.replace("{d}", str(d)) for a in argv]
        if "--out" not in argv and argv[0] in WITH_OUT:
            argv += ["--out", str(out)]
        proc = subprocess.run([*COSIM, *argv], capture_output=True, text=True, cwd=d,
                              timeout=300)
        return name, (proc, out)

    with ThreadPoolExecutor(4) as pool:
        results = dict(pool.map(one, [c for c in CASES if c[0] in selected]))
    return d, results


# the inner loop replays the first case and the last, the only one of `cosim build`
@pytest.mark.parametrize("name, argv, words", first_fast(CASES[:-1], unpack=True) + CASES[-1:],
                         ids=[c[0] for c in CASES])
def test_malformed_input_gets_one_line_and_exit_2(replayed, name, argv, words):
    d, results = replayed
    proc, out = results[name]
    errors = [line for line in proc.stderr.splitlines() if line.startswith("cosim: ")]
    assert proc.returncode == 2, proc.stderr
    assert len(errors) == 1 and errors[0].startswith("cosim: error: "), proc.stderr
    assert words in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    written = [p for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert written == [], written
    assert not (d / "results").exists() and not (d.parent / "x.csv").exists()


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_run_that_cannot_start_leaves_the_earlier_results(tmp_path, fmu_paths):
    out = tmp_path / "out"
    run = [*COSIM, "run", "bench", "--stop-time", "0.5", "--quiet", "--out", str(out)]
    assert subprocess.run(run, capture_output=True).returncode == 0
    before = {p.name: _digest(p) for p in out.iterdir()}
    assert sorted(before) == ["bench.csv", "bench.json"]
    for bad in (["--set", "plant.R_a=-1"], ["--step", "0.0007"], ["--set", "plant.nope=1"]):
        proc = subprocess.run(run + bad, capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr
        assert {p.name: _digest(p) for p in out.iterdir()} == before
    assert json.loads((out / "bench.json").read_text())["status"] == "ok"


@pytest.mark.slow
def test_default_folder_names_what_makes_the_run_different(tmp_path, fmu_paths):
    """Variants of a run never overwrite each other's results."""
    base = ["run", "bench", "--stop-time", "0.2", "--quiet"]
    variants = {
        "bench-ftac-stop=0.2": [],
        "bench-ftac-stop=0.2-plant.F_c=25": ["--set", "plant.F_c=25"],
        "bench-ftac-jacobi-stop=0.2-controller.k2=80-plant.F_c=25":
            ["--algorithm", "jacobi", "--set", "plant.F_c=25", "--set", "controller.k2=80"],
        "bench-pid-stop=0.2": ["--controller", "pid"],
    }
    for folder, extra in variants.items():
        proc = subprocess.run([*COSIM, *base, *extra], capture_output=True, text=True,
                              cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        side = json.loads((tmp_path / "results" / folder / "bench.json").read_text())
        assert side["status"] == "ok"
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == sorted(variants)


@pytest.mark.slow
def test_every_run_of_a_study_failing_exits_1(tmp_path, fmu_paths):
    scen = tmp_path / "short.toml"
    scen.write_text(BENCH.replace("stop_time = 25.0", "stop_time = 0.05"))
    proc = subprocess.run([*COSIM, "sweep", str(scen), "--grid", "plant.R_a=-1,-2", "--workers",
                           "8", "--quiet", "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert "every run of the sweep failed" in proc.stderr.splitlines()[-1]
    state = json.loads((tmp_path / "s" / "state.json").read_text())
    assert state["status"] == "complete" and state["finished_runs"] == 2


def test_workers_are_capped_at_the_runs_to_do(monkeypatch, tmp_path, fmu_paths):
    from contextlib import contextmanager

    from cosim.studies import study as study_mod
    from test_study import mc_study
    asked = []

    @contextmanager
    def no_cluster(workers=None, scheduler=None):
        asked.append(workers)
        raise RuntimeError("stop here")
        yield

    monkeypatch.setattr(study_mod, "dask_client", no_cluster)
    with pytest.raises(RuntimeError, match="stop here"):
        study_mod.execute(mc_study(2, controllers=["ftac"]), tmp_path, workers=8,
                          progress=False)
    assert asked == [2]
    assert not (tmp_path / "study.json").exists()


def test_resuming_with_other_fmus_is_refused(tmp_path, fmu_paths):
    from cosim.errors import UsageError
    from cosim.studies.study import ResultStore
    from test_study import mc_study
    study = mc_study(2, controllers=["ftac"])
    identity = study.identity()
    store = ResultStore(tmp_path, identity)
    store.open()
    (tmp_path / "runs" / "000000-ftac.json").write_text("{}")
    changed = json.loads(json.dumps(identity))
    changed["fmus"]["ShiftActuatorPlant"] = "0" * 64
    with pytest.raises(UsageError, match=r"other FMUs \(ShiftActuatorPlant changed since\)"):
        ResultStore(tmp_path, changed)
    fresh = ResultStore(tmp_path, changed, force=True)
    assert not fresh.done(0, "ftac")
    fresh.open()
    assert list((tmp_path / "runs").iterdir()) == []
    assert json.loads((tmp_path / "study.json").read_text())["fmus"] == changed["fmus"]
