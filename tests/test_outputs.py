"""A study's results come from that study, and outputs survive a full disk,
kill -9 and hostile folders (cosim.engine.files), replayed through the CLI in
subprocesses: the folder lock with two real processes, resuming with changed
input files, disk full on a small tmpfs (root only: mounting needs it; skipped
otherwise), what kill -9 leaves, planted symlinks, and the one-line errors of
places that cannot be written."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

from _tiers import first_fast
from cosim.setup import scenario as scenario_mod, system as system_mod
from cosim.studies.study import draw_variants

COSIM = [sys.executable, "-m", "cosim"]
BENCH = (scenario_mod.SCENARIO_DIR / "bench.toml").read_text()
SHORT = ["--stop-time", "0.2", "--quiet"]


def _cosim(argv, **kw):
    return subprocess.run([*COSIM, *map(str, argv)], capture_output=True, text=True,
                          timeout=600, **kw)


def _one_line(proc, code, words):
    """Exit ``code`` and exactly one 'cosim: error:' line holding ``words``."""
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("cosim: ")]
    assert proc.returncode == code, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("cosim: error: "), proc.stderr
    assert words in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    return lines[0]


def _wait_for(predicate, timeout=120):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


def _temporaries(folder):
    return [p for p in Path(folder).rglob("*") if ".tmp" in p.name]


@contextmanager
def _slow_run(out, env=None, stop=60):
    """A `cosim run` paced to the wall clock (so it lasts) writing into
    ``out``; yields the process once its temporary CSV exists (it then holds
    the folder)."""
    proc = subprocess.Popen([*COSIM, "run", "bench", "--stop-time", str(stop), "--realtime",
                             "--quiet", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        _wait_for(lambda: list(Path(out).glob(".bench.csv.tmp-*")) or proc.poll() is not None)
        assert proc.poll() is None, proc.communicate()[1]
        yield proc
    finally:
        if proc.poll() is None and sys.exc_info()[0] is not None:
            proc.kill()
        proc.stdout_text, proc.stderr = proc.communicate(timeout=120)


# ---------------------------------------------------------------- the lock

def test_a_second_process_on_a_folder_in_use_gets_one_line_naming_the_holder(tmp_path,
                                                                             fmu_paths, capsys):
    """While one cosim writes into a folder, every other command that would
    write there refuses with exit 2 and names the holder; the holder's
    results are its own. The second process is this one (cosim.cli.main: no
    interpreter start-up per command; `python -m cosim`'s own exit path and stderr are
    the subject of the other tests here and of tests/test_robustness.py)."""
    from cosim import cli
    out = tmp_path / "out"
    others = {
        "run": ["run", "bench", *SHORT],
        "montecarlo": ["montecarlo", "bench", "--samples", "1", "--workers", "1", *SHORT],
        "sweep": ["sweep", "bench", "--grid", "plant.F_c=20,25", "--workers", "1", *SHORT],
        "compare": ["compare", "bench", "--no-scorecard", "--stop-time", "0.2"],
        "report": ["report", "--stop-time", "0.2", "--samples", "0"],
        "tune": ["tune", "ftac", "bench", "--budget", "1", "--samples", "1", "--quiet"],
    }
    procs = {}
    with _slow_run(out) as holder:
        for name, argv in others.items():
            code = cli.main([*argv, "--out", str(out)])
            procs[name] = SimpleNamespace(returncode=code, stderr=capsys.readouterr().err)
        assert holder.poll() is None   # (the refusals all came while it held the folder)
        holder.send_signal(signal.SIGINT)
    for name, proc in procs.items():
        line = _one_line(proc, 2, f"{out} is in use by another cosim process (pid "
                                  f"{holder.pid}: cosim run bench --stop-time 60")
        assert "wait for it to end, or use another --out" in line, name
    assert holder.returncode == 130
    assert sorted(p.name for p in out.iterdir()) == ["bench.csv", "bench.json"]
    side = json.loads((out / "bench.json").read_text())
    assert side["status"] == "interrupted" and side["stop_time"] == 60


@pytest.mark.slow   # the lock's fast case: test_a_second_process_on_a_folder_in_use_...
def test_two_studies_started_together_in_one_folder_do_not_mix(tmp_path, fmu_paths):
    """The case of issue 19: two Monte Carlo studies with different seeds in
    one --out. One runs, the other is refused; every row is the winner's."""
    out = tmp_path / "mc"
    argv = [*COSIM, "montecarlo", "bench", "--samples", "3", "--workers", "1", *SHORT,
            "--out", str(out)]
    procs = {seed: subprocess.Popen(argv + ["--seed", str(seed)], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for seed in (1, 2)}
    done = {seed: (p.communicate(timeout=600), p.returncode) for seed, p in procs.items()}
    codes = sorted(code for _, code in done.values())
    assert codes == [0, 2], done
    winner = next(seed for seed, (_, code) in done.items() if code == 0)
    loser = 3 - winner
    (_, err), _ = done[loser]
    assert f"is in use by another cosim process (pid {procs[winner].pid}: cosim montecarlo" \
        in err, err
    study = json.loads((out / "study.json").read_text())
    assert study["design"]["seed"] == winner
    drawn = draw_variants(["ftac"], scenario_mod.load("bench"), 3, winner)[0]
    rows = pd.read_csv(out / "results.csv")
    assert len(rows) == 3
    for name in drawn.columns:   # every row holds the winner's draws
        assert rows[name].tolist() == drawn[name].tolist(), name


# ---------------------------------------------------------------- resuming

@pytest.mark.slow   # the fast case: tests/test_study.py's test_a_changed_input_file_is_...
def test_a_resumed_study_refuses_changed_input_files(tmp_path, fmu_paths):
    """The preset file's values, the --system file's content and the scenario
    file's content are part of the study: a change is a different study. A
    rerun with fewer samples reports its own runs. Temporary names planted as
    symlinks are never followed."""
    preset = tmp_path / "mine.toml"
    preset.write_text('name = "mine"\ncontroller = "ftac"\n[parameters]\nk2 = 150.0\n')
    system = tmp_path / "system.toml"
    system.write_text((system_mod.SYSTEM_DIR / "default.toml").read_text())
    scen = tmp_path / "short.toml"
    scen.write_text(BENCH.replace("stop_time = 25.0", "stop_time = 0.2"))
    out = tmp_path / "mc"
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    (out / "runs").mkdir(parents=True)
    for planted in ("state.json.tmp", "study.tmp", "runs/000000-mine.tmp"):
        (out / planted).symlink_to(victim)
    argv = ["montecarlo", scen, "--controller", preset, "--system", system, "--workers", "1",
            "--quiet", "--out", out]
    first = _cosim(argv + ["--samples", "2"])
    assert first.returncode == 0, first.stderr
    assert victim.read_text() == "precious\n"
    again = _cosim(argv + ["--samples", "1"])
    assert again.returncode == 0, again.stderr
    state = json.loads((out / "state.json").read_text())
    assert (state["finished_runs"], state["total_runs"]) == (1, 1)

    def changed(path, old, new, what):
        text = path.read_text()
        path.write_text(text.replace(old, new))
        _one_line(_cosim(argv + ["--samples", "2"]), 2,
                  f"{out} holds a different study ({what} differs)")
        path.write_text(text)

    changed(preset, "k2 = 150.0", "k2 = 160.0", "controllers")
    changed(system, "[components", "# a comment changes the file\n[components", "settings")
    changed(scen, "description = \"", "description = \"edited: ", "scenario")
    rows = sorted(p.name for p in (out / "runs").glob("*.json"))
    assert rows == ["000000-mine.json", "000001-mine.json"]


def test_an_edited_copy_of_a_built_in_scenario_gets_its_own_folder(tmp_path, fmu_paths):
    copy = tmp_path / "square.toml"
    copy.write_text((scenario_mod.SCENARIO_DIR / "square.toml").read_text()
                    .replace("high = 0.005", "high = 0.004"))
    assert "high = 0.004" in copy.read_text()
    same = tmp_path / "same.toml"
    same.write_text((scenario_mod.SCENARIO_DIR / "square.toml").read_text())
    for scenario in ("square", copy, same):
        proc = _cosim(["run", scenario, *SHORT], cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
    folders = sorted(p.name for p in (tmp_path / "results").iterdir())
    assert len(folders) == 2 and "square-ftac-stop=0.2" in folders, folders
    edited = next(f for f in folders if f != "square-ftac-stop=0.2")
    assert edited.startswith("square-scenario=square@") and edited.endswith("-ftac-stop=0.2")
    side = json.loads((tmp_path / "results" / edited / "square.json").read_text())
    assert side["scenario_file"] == str(copy)
    side = json.loads((tmp_path / "results" / "square-ftac-stop=0.2" / "square.json")
                      .read_text())
    assert side["scenario_file"] == str(same)   # the unedited copy is the same run


# ---------------------------------------------------------------- disk full, kill -9

@contextmanager
def _tmpfs(path, options):
    """A tmpfs mounted at ``path`` for the block (skipped unless root)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    path.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                          capture_output=True, text=True)
    if proc.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=True)


def _whole(path):
    """Every file under a final name is complete."""
    data = path.read_bytes()
    assert data, f"{path} is empty"
    if path.suffix == ".png":
        assert data.endswith(b"IEND\xaeB`\x82"), f"{path} is cut"
    elif path.suffix == ".svg":
        assert data.rstrip().endswith(b"</svg>"), f"{path} is cut"
    elif path.suffix == ".json":
        json.loads(data)
    elif path.suffix == ".parquet":
        pd.read_parquet(path)
    elif path.suffix == ".html":
        assert data.rstrip().endswith(b"</html>"), f"{path} is cut"


@pytest.mark.parametrize("argv, size", first_fast([
    (["run", "bench", "--quiet"], "256k"),
    (["compare", "bench", "--no-scorecard", "--stop-time", "0.3"], "128k"),
    (["montecarlo", "bench", "--samples", "2", "--workers", "1", "--stop-time", "0.3",
      "--quiet"], "120k"),
    (["report", "--stop-time", "0.2", "--samples", "0"], "300k"),
], unpack=True), ids=["run", "compare", "montecarlo", "report"])
def test_disk_full_is_one_line_and_leaves_no_partial_file(tmp_path, fmu_paths, argv, size):
    with _tmpfs(tmp_path / "small", f"size={size}") as small:
        out = small / "out"
        proc = _cosim(argv + ["--out", out])
        line = _one_line(proc, 1, "no space left on device")
        assert line.startswith(f"cosim: error: cannot write {out}/"), line
        assert _temporaries(small) == []
        for path in out.rglob("*"):
            if path.is_file():
                _whole(path)


def test_what_kill_9_leaves_is_removed_by_the_next_run(tmp_path, fmu_paths):
    """A run killed with SIGKILL leaves its temporary CSV and its unpack folder;
    the next run into that folder removes the one, the next cosim process
    the other, and a process's own unpack folder goes at its exit."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    env = dict(os.environ, TMPDIR=str(scratch))
    out = tmp_path / "out"
    with _slow_run(out, env) as killed:
        killed.kill()
        killed.wait()
    assert list(out.glob(".bench.csv.tmp-*"))
    assert [p.name.startswith(f"cosim-{killed.pid}-") for p in scratch.iterdir()] == [True]
    proc = _cosim(["run", "bench", *SHORT, "--out", out], env=env)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["bench.csv", "bench.json"]
    assert list(scratch.iterdir()) == []


# ---------------------------------------------------------------- places that cannot be written

def test_places_that_cannot_be_written_get_one_line(tmp_path, fmu_paths):
    with _tmpfs(tmp_path / "ro", "ro,size=64k") as ro:
        tune = _cosim(["tune", "ftac", "bench", "--budget", "1", "--samples", "1", "--quiet",
                       "--out", ro / "t"])
        _one_line(tune, 2, "cannot write there (Read-only file system)")
        ssp = _cosim(["export-ssp", ro / "x.ssp"])
        _one_line(ssp, 2, f"cannot write {ro}/x.ssp: read-only file system")
    out = tmp_path / "out"
    (out / "bench.json").mkdir(parents=True)
    folder = _cosim(["run", "bench", *SHORT, "--out", out])
    _one_line(folder, 2, f"{out}/bench.json is a folder")
    assert [p.name for p in out.iterdir()] == ["bench.json"]

    gone = tmp_path / "gone"
    with _slow_run(gone, stop=2) as proc:
        shutil.rmtree(gone)
    _one_line(proc, 2, "no such file or directory")
    assert not gone.exists()
