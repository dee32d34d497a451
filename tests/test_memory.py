"""Bounded memory: a long run streams the trace to disk and computes its
summary as the rows come (cosim.analysis.streamed), so its peak RSS exceeds a
short run's by little. Before issue 12 the whole trace was kept, several times
over (about 430 bytes a row: +39 MB for these 90 000 extra rows); before issue
22 the summary's 12 columns stayed (96 bytes a row, +8.6 MB here)."""

import json
import os
import subprocess
import sys

COSIM = [sys.executable, "-m", "cosim"]
# One child per measurement: RUSAGE_CHILDREN's maxrss is the largest child so far.
PEAK = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
        "stdout=subprocess.DEVNULL); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
# Bytes a row at most: nothing is kept per row, but the peak RSS still moves between runs
# (0.1-0.2 MB, about 2 bytes a row, with the native FMUs on the Python loop; about 1 MB,
# 11-14 bytes a row, when the pythonfmu FMUs ran in this process too) while the traced
# Python memory stays flat (tests/test_streamed_summary.py measures that exactly). A
# quarter of the 96 bytes a row the summary's columns took before.
PER_ROW = 24


def peak_kib(stop, out):
    # Blocks of more than 128 kB from mmap, always: glibc would otherwise raise its
    # threshold after the first CSV chunk is freed and serve the later ones from a heap
    # that fragments, which adds about 1 MB of noise to the peak.
    env = dict(os.environ, MALLOC_MMAP_THRESHOLD_="131072")
    proc = subprocess.run([sys.executable, "-c", PEAK, *COSIM, "run", "bench", "--stop-time",
                           str(stop), "--fmus", "native", "--loop", "python", "--quiet",
                           "--out", str(out)],
                          capture_output=True, text=True, check=True, timeout=300, env=env)
    return int(proc.stdout)


# the fast one of the memory family (each run in its own process, the native FMUs on the
# master's Python loop, whose blocks have a fixed size: the kernel's chunks follow the
# machine's speed, which moves the peak by up to about 5 MB from run to run, with or
# without a long trace); tests/test_streamed_summary.py's traced Python-loop runs are
# the slow one. Neither runs the pythonfmu FMUs: their own memory is not the master's.
def test_long_run_peak_memory_stays_near_a_short_one(tmp_path, native_fmu_paths):
    # the short run is long enough for a whole CSV chunk (5000 rows, formatted at once:
    # about 7 MB for a moment) and a whole segment between edges (5 s)
    short = peak_kib(12, tmp_path / "short")
    long = peak_kib(102, tmp_path / "long")
    rows = json.loads((tmp_path / "long" / "bench.json").read_text())["rows"]
    extra = rows - json.loads((tmp_path / "short" / "bench.json").read_text())["rows"]
    assert extra == 90000
    with open(tmp_path / "long" / "bench.csv") as fh:   # the trace itself went to disk, whole
        assert sum(1 for _ in fh) == rows + 1
    assert (long - short) * 1024 < PER_ROW * extra, (short, long)
