"""Bounded work on every input (issue 19), replayed through the CLI in a
subprocess: a square wave whose first edge lies far in the past, a signal
while the summary is computed, ZIP bombs in .fmu and .ssp packages, an FMU
whose binary was built for another modelDescription."""

import json
import re
import resource
import signal
import subprocess
import sys
import time
import zipfile

import pytest

from cosim.engine import archive
from cosim.setup import flavours
from cosim.setup.system import SYSTEM_DIR

COSIM = [sys.executable, "-m", "cosim"]
FAR = ('stop_time = 2.0\n[reference]\ntype = "square"\nlow = 0.0164\nhigh = 0.02\n'
       'period = 1.0\nfirst_edge = -1e12\n')
BOMB_BYTES = archive.MAX_ENTRY_BYTES + 2 ** 20     # zeros: deflates to about 0.3 MB


def _cosim(*argv, cwd=None, limit_file_size=None, timeout=120):
    """Run cosim; with ``limit_file_size`` (bytes) no file it writes may grow past
    that (RLIMIT_FSIZE: the process dies of SIGXFSZ if it tries)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_file_size, limit_file_size))
    return subprocess.run([*COSIM, *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, preexec_fn=limit if limit_file_size else None)


def _one_line(proc, code=2):
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    lines = [line for line in proc.stderr.splitlines() if line.startswith("cosim: ")]
    assert len(lines) == 1 and lines[0].startswith("cosim: error: "), proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    return lines[0]


def _steps(out, name):
    doc = json.loads((out / f"{name}.json").read_text())
    assert doc["status"] == "ok", doc
    return [s["t_edge"] for s in doc["summary"]["steps"]]


def test_a_first_edge_far_in_the_past_costs_nothing(tmp_path, fmu_paths):
    """-1e12 s: the edges were walked from there in half periods (2e12 of them)
    during the summary, where no signal was acted on."""
    (tmp_path / "far.toml").write_text(FAR)
    proc = _cosim("run", str(tmp_path / "far.toml"), "--quiet", "--out", str(tmp_path / "o"),
                  timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert _steps(tmp_path / "o", "far") == [0.0, 0.5, 1.0, 1.5]
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["far.csv", "far.json"]


@pytest.mark.slow   # the fast case: test_a_first_edge_far_in_the_past_costs_nothing
def test_a_first_edge_far_in_the_past_through_an_ssp(tmp_path, fmu_paths):
    (tmp_path / "far.toml").write_text(FAR)
    ssp = tmp_path / "far.ssp"
    assert _cosim("export-ssp", str(ssp), "--scenario", str(tmp_path / "far.toml")).returncode == 0
    proc = _cosim("run", str(ssp), "--quiet", "--out", str(tmp_path / "o"), timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert _steps(tmp_path / "o", "far") == [0.0, 0.5, 1.0, 1.5]


SLOW_SUMMARY = """
import sys, time
from pathlib import Path
from cosim import cli
from cosim.analysis import runs
def slow(*args):
    Path(sys.argv[1]).write_text("")      # the summary has begun
    time.sleep(600)
runs.StreamingSummary.result = slow     # the summary's last part, after the run
sys.exit(cli.main(sys.argv[2:]))
"""


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_the_summary_ends_the_run_at_once(tmp_path, fmu_paths, signum):
    """The summary (made to take 10 minutes) is abandoned: exit 130/143 within
    seconds, the complete trace and a JSON saying interrupted, no temporary file."""
    out, flag = tmp_path / "o", tmp_path / "summary-started"
    proc = subprocess.Popen(
        [sys.executable, "-c", SLOW_SUMMARY, str(flag), "run", "bench", "--stop-time", "0.2",
         "--quiet", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    deadline = time.monotonic() + 120
    while not flag.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert flag.exists(), proc.communicate()
    sent = time.monotonic()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 10
    assert proc.returncode == 128 + signum, err
    name = signal.Signals(signum).name
    assert err.strip().splitlines()[-1] == f"cosim: interrupted by {name}"
    doc = json.loads((out / "bench.json").read_text())
    assert doc["status"] == "interrupted" and doc["reason"] == f"interrupted by {name}"
    assert doc["summary"] is None and doc["steps_done"] == 200
    assert len((out / "bench.csv").read_text().splitlines()) == 1 + 201
    assert sorted(p.name for p in out.iterdir()) == ["bench.csv", "bench.json"]


def _with_entries(src, dst, extra):
    """Copy the archive ``src`` to ``dst`` and add ``extra`` {name: size} entries
    of zeros, written in chunks (deflated, each a few hundred kB)."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
        for item in zi.infolist():
            zo.writestr(item, zi.read(item))
        for name, size in extra.items():
            with zo.open(name, "w", force_zip64=True) as fh:
                chunk = bytes(2 ** 20)
                for _ in range(size // len(chunk)):
                    fh.write(chunk)
    return dst


def _system(tmp_path, plant):
    text = (SYSTEM_DIR / "default.toml").read_text().replace(
        'fmu = "ShiftActuatorPlant"', f'fmu = "{plant}"')
    (tmp_path / "system.toml").write_text(text)
    return str(tmp_path / "system.toml")


LIMIT = 64 * 2 ** 20    # no file of a short run or of describe is near this


@pytest.fixture(scope="module")
def unneeded_bomb(fmu_paths, tmp_path_factory):
    """The plant's FMU with a 257 MiB entry it does not need (made once: 257 MiB
    deflated)."""
    return _with_entries(fmu_paths["ShiftActuatorPlant"],
                         tmp_path_factory.mktemp("unneeded") / "bomb.fmu",
                         {"documentation/zeros.bin": BOMB_BYTES})


def test_describe_reads_only_the_model_description(unneeded_bomb):
    """An .fmu holding a 257 MiB entry it does not need: describe used to unpack
    the whole archive (here it would die of SIGXFSZ)."""
    proc = _cosim("describe", str(unneeded_bomb), limit_file_size=LIMIT)
    assert proc.returncode == 0, (proc.returncode, proc.stderr)
    assert re.search(r"^\| `R_a` \| \d+ \| Real \| parameter \| fixed \| Ohm \|", proc.stdout, re.M)


def test_a_run_unpacks_only_what_an_fmu_needs(tmp_path, unneeded_bomb):
    proc = _cosim("run", "bench", "--stop-time", "0.01", "--quiet", "--out", str(tmp_path / "o"),
                  "--system", _system(tmp_path, unneeded_bomb), limit_file_size=LIMIT)
    assert proc.returncode == 0, (proc.returncode, proc.stderr)


def test_an_fmu_whose_needed_entry_is_a_bomb_is_refused(tmp_path, fmu_paths):
    _with_entries(fmu_paths["ShiftActuatorPlant"], tmp_path / "bomb.fmu",
                  {"resources/zeros.bin": BOMB_BYTES})
    line = _one_line(_cosim("run", "bench", "--stop-time", "0.01", "--quiet", "--out",
                            str(tmp_path / "o"), "--system", _system(tmp_path, "bomb.fmu"),
                            limit_file_size=LIMIT))
    assert re.search(r"bomb\.fmu: resources/zeros\.bin would unpack to 257 MiB, more than the "
                     r"256 MiB an entry may hold", line), line
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


@pytest.mark.slow   # the fast case: test_a_run_unpacks_only_what_an_fmu_needs
def test_an_ssp_unpacks_only_the_fmus_it_names(tmp_path, fmu_paths):
    good = tmp_path / "good.ssp"
    assert _cosim("export-ssp", str(good)).returncode == 0
    ssp = _with_entries(good, tmp_path / "bomb.ssp", {"extra/zeros.bin": BOMB_BYTES})
    proc = _cosim("run", str(ssp), "--stop-time", "0.01", "--quiet", "--out",
                  str(tmp_path / "o"), limit_file_size=LIMIT)
    assert proc.returncode == 0, (proc.returncode, proc.stderr)


def test_an_ssp_with_too_many_entries_is_refused(tmp_path, fmu_paths):
    good = tmp_path / "good.ssp"
    assert _cosim("export-ssp", str(good)).returncode == 0
    with zipfile.ZipFile(good, "a") as zf:
        for k in range(archive.MAX_ENTRIES):
            zf.writestr(f"extra/{k}", b"")
    line = _one_line(_cosim("run", str(good), "--stop-time", "0.01", "--quiet", "--out",
                            str(tmp_path / "o")))
    assert f"entries in the archive, more than the {archive.MAX_ENTRIES} a package may hold" \
        in line, line


def test_extraction_stops_at_the_total_limit(tmp_path, monkeypatch):
    from cosim.errors import CosimError
    path = tmp_path / "a.zip"
    with zipfile.ZipFile(path, "w") as zf:
        for k in range(3):
            zf.writestr(f"resources/{k}", bytes(1000))
    monkeypatch.setattr(archive, "MAX_TOTAL_BYTES", 2500)
    with archive.open_package(path, "a.zip", CosimError) as pkg:
        pkg.extract(["resources/0", "resources/1"], tmp_path / "x")
        with pytest.raises(CosimError, match=r"a\.zip: the entries needed would unpack to "):
            pkg.extract(["resources/2"], tmp_path / "x")
    assert sorted(p.name for p in (tmp_path / "x" / "resources").iterdir()) == ["0", "1"]


def test_the_fmus_own_guid_message_reaches_the_user(tmp_path):
    """A native FMU whose modelDescription GUID is not its binary's: fmi2Instantiate
    returns NULL with a message, which fmpy turned into a bare Exception (an
    internal error)."""
    native = flavours.ensure(["ShiftActuatorPlant"], "native")["ShiftActuatorPlant"]
    with zipfile.ZipFile(native) as zi, zipfile.ZipFile(tmp_path / "guid.fmu", "w") as zo:
        for item in zi.infolist():
            data = zi.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"',
                              data)
            zo.writestr(item, data)
    line = _one_line(_cosim("run", "bench", "--stop-time", "0.01", "--quiet", "--out",
                            str(tmp_path / "o"), "--system", _system(tmp_path, "guid.fmu")))
    assert "plant: fmi2Instantiate failed: fmi2Instantiate: GUID " \
           "{00000000-0000-0000-0000-000000000000} does not match this binary's" in line, line
