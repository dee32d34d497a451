"""Every FMU outside Python: a C host (the system cc, dlopen) with the environment that
docs/hosts.md documents, whose embedded interpreter runs in a venv without
numpy/scipy/pandas; its trace must equal fmpy's."""

import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from cosim.setup import compilers, fmus, hosts
from cosim.setup.paths import HOSTS

HOST_SOURCE = str(HOSTS / "host.c")
STOP, STEP = 1.0, 0.001
# Start values that make every FMU do something within 1 s (any FMU with these
# variable names is exercised; the others keep their defaults).
EXERCISE = {"u": 0.35, "F_dist": -15.0, "x_ref": 0.0466, "x": 0.0164, "v": 0.01, "a": 0.5,
            "first_edge": 0.1, "period": 0.5, "F_step": 20.0, "t_F": 0.3}
MARKER = "host test venv: no numpy"


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = compilers.system()
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang) to compile fmu_sources/hosts/host.c")
    exe = tmp_path_factory.mktemp("c_host") / "host"
    subprocess.run([*cc, "-std=c11", "-Wall", "-Werror", "-O1", "-o", str(exe), HOST_SOURCE,
                    "-ldl"], check=True)
    return exe


@pytest.fixture(scope="module")
def bare_venv(tmp_path_factory):
    """A venv with nothing installed; a .pth marks that its site ran."""
    venv = tmp_path_factory.mktemp("nonumpy") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    site = next((venv / "lib").glob("python*/site-packages"))
    (site / "marker.pth").write_text(f"import sys; sys.stderr.write({MARKER!r} + '\\n')\n")
    for mod in ("numpy", "scipy", "pandas"):
        p = subprocess.run([str(venv / "bin" / "python"), "-c", f"import {mod}"],
                           capture_output=True, text=True)
        assert p.returncode != 0 and "No module named" in p.stderr
    return venv


@pytest.fixture(scope="module", params=fmus.available())
def fmu(request, tmp_path_factory):
    path = fmus.ensure([request.param])[request.param]
    unzipdir = tmp_path_factory.mktemp(request.param)
    with zipfile.ZipFile(path) as zf:
        zf.extractall(unzipdir)
    md = read_model_description(str(path), validate=False)
    starts = {v.name: EXERCISE[v.name] for v in md.modelVariables
              if v.name in EXERCISE and v.causality in ("input", "parameter")}
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    return path, unzipdir, md, starts, outputs


def _run_host(host, fmu, env):
    path, unzipdir, md, starts, outputs = fmu
    vr = {v.name: v.valueReference for v in md.modelVariables}
    argv = [str(host), str(unzipdir), md.coSimulation.modelIdentifier, md.guid, repr(STOP),
            repr(STEP), ",".join(str(v.valueReference) for v in outputs)]
    argv += [f"{vr[n]}={x!r}" for n, x in starts.items()]
    full_env = {k: v for k, v in os.environ.items()
                if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    full_env.update(env)
    return subprocess.run(argv, capture_output=True, text=True, env=full_env, timeout=120)


def test_c_host_runs_every_fmu_without_numpy_like_fmpy(host, bare_venv, fmu):
    path, _, md, starts, outputs = fmu
    proc = _run_host(host, fmu, hosts.environment(venv=bare_venv))
    assert proc.returncode == 0, proc.stderr
    assert MARKER in proc.stderr  # the FMU's interpreter ran in the numpy-free venv
    theirs = np.loadtxt(proc.stdout.splitlines(), delimiter=",")
    assert theirs.shape == (round(STOP / STEP) + 1, 1 + len(outputs))
    ref = simulate_fmu(str(path), stop_time=STOP, step_size=STEP, output_interval=STEP,
                       start_values=starts, output=[v.name for v in outputs])
    ours = np.column_stack([ref["time"]] + [ref[v.name] for v in outputs])
    assert ours.shape == theirs.shape
    # same communication points and step sizes as fmpy: the same bits
    np.testing.assert_array_equal(theirs, ours)
    moving = [v.name for j, v in enumerate(outputs) if np.ptp(ours[:, 1 + j]) > 0]
    assert moving, f"{md.modelName}: no output changed in {STOP} s; the exercise is too weak"


def test_without_libpython_the_host_cannot_load_the_fmu(host, fmu):
    """Why the documentation matters: the binary does not link libpython."""
    proc = _run_host(host, fmu, {})
    assert proc.returncode == 3
    assert "undefined symbol: " in proc.stderr and "Py" in proc.stderr
